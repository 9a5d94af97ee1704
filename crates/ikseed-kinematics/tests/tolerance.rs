//! What urdfdom (the URDF reader of Pinocchio, KDL and MoveIt) loads, ikseed loads too, with a
//! warning naming the joint or link (`Model::warnings`); with `LoadOptions::strict` each is an
//! error naming it. A clean URDF has no warning and the same model (fingerprint) either way.

use ikseed_kinematics::testing::{panda, seednoid};
use ikseed_kinematics::{JointKind, LoadOptions, Model, ModelError};

const LINKS: &str = r#"<link name="a"/><link name="b"/><link name="c"/><link name="d"/>"#;

fn urdf(body: &str) -> String {
    format!(r#"<robot name="t">{LINKS}{body}</robot>"#)
}

fn lenient(body: &str) -> Model {
    Model::from_urdf_str(&urdf(body), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}: {body}"))
}

fn strict(body: &str) -> ModelError {
    let options = LoadOptions { strict: true, ..LoadOptions::default() };
    Model::from_urdf_str(&urdf(body), &options).expect_err(body)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, extra: &str) -> String {
    let limit = if matches!(kind, "revolute" | "prismatic") {
        r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#
    } else {
        ""
    };
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
        <origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>{limit}{extra}</joint>"#
    )
}

#[test]
fn a_mimic_on_a_fixed_joint_is_ignored_with_a_warning() {
    // TALOS's grippers: fixed joints that keep the <mimic> of the full model's gripper joints.
    let with = format!(
        "{}{}{}",
        joint("j1", "revolute", "a", "b", ""),
        joint("f", "fixed", "b", "c", r#"<limit lower="-1" upper="0" effort="1" velocity="1"/><mimic joint="j1"/>"#),
        joint("j2", "revolute", "c", "d", "")
    );
    let without = with.replace(r#"<mimic joint="j1"/>"#, "");
    let m = lenient(&with);
    assert_eq!(m.warnings(), ["joint 'f' is fixed: its <mimic> of 'j1' is ignored"]);
    let f = m.joint(m.joint_id("f").unwrap());
    assert!(f.kind == JointKind::Fixed && f.mimic.is_none() && f.variables.is_empty());
    assert_eq!(m.variable_names().collect::<Vec<_>>(), ["j1", "j2"]);
    assert_eq!(m.fingerprint(), lenient(&without).fingerprint(), "the same model as without the <mimic>");
    let e = strict(&with);
    assert!(matches!(&e, ModelError::MimicNotSingleDof(j) if j == "f"), "{e:?}");
    assert!(e.to_string().contains("'f'"), "{e}");
    // A planar joint with a <mimic> stays an error: ignoring it would free three variables.
    let planar = format!(
        "{}{}",
        joint("j1", "revolute", "a", "b", ""),
        joint("p", "planar", "b", "c", r#"<mimic joint="j1"/>"#)
    );
    let e =
        Model::from_urdf_str(&urdf(&format!("{planar}{}", joint("x", "fixed", "c", "d", ""))), &LoadOptions::default())
            .unwrap_err();
    assert!(matches!(&e, ModelError::MimicNotSingleDof(j) if j == "p"), "{e:?}");
}

#[test]
fn a_mimic_of_an_unknown_or_fixed_joint_is_ignored_and_the_joint_is_a_variable() {
    // example-robot-data's alex_psyonic_hands.urdf: `Left_index_q2` mimics `index_q1`, which
    // the file calls `Left_index_q1`. MoveIt ignores such a <mimic> (the joint moves on its own).
    let unknown = format!(
        "{}{}{}",
        joint("j1", "revolute", "a", "b", ""),
        joint("j2", "revolute", "b", "c", r#"<mimic joint="nope" multiplier="2"/>"#),
        joint("x", "fixed", "c", "d", "")
    );
    let m = lenient(&unknown);
    assert_eq!(
        m.warnings(),
        ["joint 'j2' mimics 'nope', which does not exist: its <mimic> is ignored and 'j2' is a variable of its own"]
    );
    assert_eq!(m.variable_names().collect::<Vec<_>>(), ["j1", "j2"]);
    assert!(m.joint(m.joint_id("j2").unwrap()).mimic.is_none());
    assert_eq!(m.fingerprint(), lenient(&unknown.replace(r#"<mimic joint="nope" multiplier="2"/>"#, "")).fingerprint());
    let e = strict(&unknown);
    assert!(
        matches!(&e, ModelError::MimicUnknownJoint { joint, source_joint } if joint == "j2" && source_joint == "nope"),
        "{e:?}"
    );

    // A mimic of a fixed joint, and one of a fixed joint whose own <mimic> is ignored: the
    // ignored <mimic> is not followed to 'j1', and the warnings come in file order.
    let of_fixed = format!(
        "{}{}{}",
        joint("j3", "revolute", "c", "d", r#"<mimic joint="f"/>"#),
        joint("j1", "revolute", "a", "b", ""),
        joint("f", "fixed", "b", "c", r#"<mimic joint="j1"/>"#)
    );
    let m = lenient(&of_fixed);
    assert_eq!(
        m.warnings(),
        [
            "joint 'j3' mimics 'f', which is a fixed joint: its <mimic> is ignored and 'j3' is a variable of its own",
            "joint 'f' is fixed: its <mimic> of 'j1' is ignored",
        ]
    );
    assert_eq!(m.variable_names().collect::<Vec<_>>(), ["j1", "j3"]);
    let e = strict(&of_fixed);
    // The first in the order of the checks: the fixed joint's own <mimic>.
    assert!(matches!(&e, ModelError::MimicNotSingleDof(j) if j == "f"), "{e:?}");
    let e = strict(&of_fixed.replace(r#"<mimic joint="j1"/>"#, ""));
    assert!(
        matches!(&e, ModelError::MimicSourceNotSingleDof { joint, source_joint } if joint == "j3" && source_joint == "f"),
        "{e:?}"
    );
    // A mimic of a mimic of a real joint still resolves to it; a cycle is still an error.
    let chain = format!(
        "{}{}{}",
        joint("j1", "revolute", "a", "b", ""),
        joint("m1", "revolute", "b", "c", r#"<mimic joint="j1" multiplier="2"/>"#),
        joint("m2", "revolute", "c", "d", r#"<mimic joint="m1" multiplier="3"/>"#)
    );
    let m = lenient(&chain);
    assert!(m.warnings().is_empty());
    let mimic = m.joint(m.joint_id("m2").unwrap()).mimic.unwrap();
    assert_eq!((m.joint(mimic.source).name.as_str(), mimic.multiplier), ("j1", 6.0));
    let cycle = format!(
        "{}{}{}",
        joint("j1", "revolute", "a", "b", r#"<mimic joint="m2"/>"#),
        joint("m1", "revolute", "b", "c", r#"<mimic joint="j1"/>"#),
        joint("m2", "revolute", "c", "d", r#"<mimic joint="m1"/>"#)
    );
    let e = Model::from_urdf_str(&urdf(&cycle), &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, ModelError::MimicCycle(_)), "{e:?}");
}

#[test]
fn a_written_limit_of_zeros_locks_the_joint_with_a_warning_and_a_missing_one_is_an_error() {
    // SolidWorks' URDF exporter writes this placeholder (example-robot-data's double pendulum).
    let zeros = r#"<limit lower="0" upper="0" effort="0" velocity="0"/>"#;
    let body = |kind: &str, limit: &str| {
        format!(
            r#"{}<joint name="z" type="{kind}"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/>{limit}</joint>{}"#,
            joint("j1", "revolute", "a", "b", ""),
            joint("x", "fixed", "c", "d", "")
        )
    };
    for kind in ["revolute", "prismatic"] {
        let m = lenient(&body(kind, zeros));
        assert_eq!(
            m.warnings(),
            [
                r#"joint 'z' has <limit lower="0" upper="0" effort="0" velocity="0">: it is locked at 0 (give it its real limits, or type="continuous")"#
            ]
        );
        let v = m.variable(m.variable_id("z").unwrap());
        assert_eq!((v.lower, v.upper), (0.0, 0.0));
        let e = strict(&body(kind, zeros));
        assert!(matches!(&e, ModelError::ZeroLimit(j) if j == "z"), "{e:?}");
        // Without a <limit> it is an error in both modes (urdfdom refuses it too).
        for e in [
            strict(&body(kind, "")),
            Model::from_urdf_str(&urdf(&body(kind, "")), &LoadOptions::default()).unwrap_err(),
        ] {
            assert!(matches!(&e, ModelError::MissingLimit(j) if j == "z"), "{e:?}");
        }
    }
    // A parsed robot carries no text to tell them apart: both are refused.
    let robot = urdf_rs::read_from_string(&urdf(&body("revolute", zeros))).unwrap();
    let e = Model::from_urdf_robot(&robot, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, ModelError::MissingLimit(_)), "{e:?}");
}

#[test]
fn a_texture_without_a_filename_is_ignored_with_a_warning() {
    // iCub and Romeo in example-robot-data write `<texture />` in their materials.
    let body = format!(
        r#"<material name="top"><color rgba="1 0 0 1"/><texture/></material>{}{}{}"#,
        joint("j1", "revolute", "a", "b", ""),
        joint("j2", "revolute", "b", "c", ""),
        joint("x", "fixed", "c", "d", "")
    );
    let text = urdf(&body).replace(
        r#"<link name="b"/>"#,
        r#"<link name="b"><visual><geometry><box size="1 1 1"/></geometry><material name="m"><texture /></material></visual>
        <collision><geometry><sphere radius="0.1"/></geometry></collision></link>"#,
    );
    let m = Model::from_urdf_str(&text, &LoadOptions::default()).unwrap();
    assert_eq!(m.warnings(), ["link 'b' and 1 other link or material: their <texture> has no filename and is ignored"]);
    assert_eq!(m.link(m.link_id("b").unwrap()).collisions.len(), 1);
    let clean = text.replace("<texture/>", "").replace("<texture />", "");
    let c = Model::from_urdf_str(&clean, &LoadOptions::default()).unwrap();
    assert!(c.warnings().is_empty());
    assert_eq!(m.fingerprint(), c.fingerprint());
    let e = Model::from_urdf_str(&text, &LoadOptions { strict: true, ..LoadOptions::default() }).unwrap_err();
    assert!(matches!(&e, ModelError::TextureWithoutFilename(o) if o == "link 'b'"), "{e:?}");
    // One alone is named alone.
    let one = text.replace("<texture/>", "");
    let m = Model::from_urdf_str(&one, &LoadOptions::default()).unwrap();
    assert_eq!(m.warnings(), ["link 'b': its <texture> has no filename and is ignored"]);
    // A mesh without a filename is still malformed (urdfdom refuses it too), textures or not.
    let mesh = text.replace(r#"<sphere radius="0.1"/>"#, "<mesh/>");
    let e = Model::from_urdf_str(&mesh, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, ModelError::Parse(_)), "{e:?}");
}

#[test]
fn warnings_come_in_file_order_links_first() {
    let zeros = r#"<limit lower="0" upper="0" effort="0" velocity="0"/>"#;
    let body = format!(
        r#"{}<joint name="z" type="revolute"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/>{zeros}</joint>{}"#,
        joint("f", "fixed", "a", "b", r#"<mimic joint="z"/>"#),
        joint("m", "revolute", "c", "d", r#"<mimic joint="ghost"/>"#)
    );
    let text = urdf(&body).replace(r#"<link name="d"/>"#, r#"<link name="d"><visual><geometry><box size="1 1 1"/></geometry><material name="m"><texture/></material></visual></link>"#);
    let m = Model::from_urdf_str(&text, &LoadOptions::default()).unwrap();
    let starts: Vec<&str> = m.warnings().iter().map(|w| &w[..w.find(' ').unwrap() + 4]).collect();
    assert_eq!(starts, ["link 'd'", "joint 'f'", "joint 'z'", "joint 'm'"], "{:?}", m.warnings());
}

#[test]
fn clean_urdfs_have_no_warnings_and_load_alike_in_strict_mode() {
    let strict = LoadOptions { strict: true, ..LoadOptions::default() };
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/robots");
    for (model, file) in [(seednoid(), "seednoid/seednoid.urdf"), (panda(), "panda/panda.urdf")] {
        assert!(model.warnings().is_empty(), "{file}: {:?}", model.warnings());
        let s = Model::from_urdf_file(data.join(file), &strict).unwrap();
        assert_eq!(s.fingerprint(), model.fingerprint(), "{file}");
        assert!(s.warnings().is_empty());
    }
}

#[test]
fn files_keep_their_warnings_and_strict_errors_name_the_file() {
    let dir = tempfile_dir();
    let path = dir.join("talos_like.urdf");
    let body = format!(
        "{}{}{}",
        joint("j1", "revolute", "a", "b", ""),
        joint("gripper_inner_joint", "fixed", "b", "c", r#"<mimic joint="j1"/>"#),
        joint("x", "fixed", "c", "d", "")
    );
    std::fs::write(&path, urdf(&body)).unwrap();
    let m = Model::from_urdf_file(&path, &LoadOptions::default()).unwrap();
    assert_eq!(m.warnings(), ["joint 'gripper_inner_joint' is fixed: its <mimic> of 'j1' is ignored"]);
    let e = Model::from_urdf_file(&path, &LoadOptions { strict: true, ..LoadOptions::default() }).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with(&path.display().to_string()) && msg.contains("'gripper_inner_joint'"), "{msg}");
    assert!(matches!(e.root(), ModelError::MimicNotSingleDof(_)));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ikseed-kin-tolerance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
