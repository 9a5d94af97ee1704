//! Every malformed-URDF case gives its typed error, naming the joint or link, and never panics;
//! what kinematics does not need (transmissions naming absent joints, unresolvable meshes,
//! gazebo tags) is not an error.

use std::f64::consts::FRAC_PI_2;

use ikseed_kinematics::{Chain, LoadOptions, Model, ModelError, VirtualBase};

fn load(body: &str) -> Result<Model, ModelError> {
    Model::from_urdf_str(&format!(r#"<robot name="t">{body}</robot>"#), &LoadOptions::default())
}

fn rev(name: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>{extra}</joint>"#
    )
}

/// One case: URDF body, a predicate on the error, and words its message must contain.
fn check(body: &str, is: fn(&ModelError) -> bool, words: &[&str]) {
    check_err(load(body).expect_err(body), body, is, words);
}

/// A case that is an error only in strict mode (tests/tolerance.rs checks the warnings).
fn check_strict(body: &str, is: fn(&ModelError) -> bool, words: &[&str]) {
    let strict = LoadOptions { strict: true, ..LoadOptions::default() };
    let urdf = format!(r#"<robot name="t">{body}</robot>"#);
    check_err(Model::from_urdf_str(&urdf, &strict).expect_err(body), body, is, words);
    assert!(load(body).is_ok(), "tolerated without strict: {body}");
}

fn check_err(err: ModelError, body: &str, is: fn(&ModelError) -> bool, words: &[&str]) {
    assert!(is(&err), "wrong error {err:?} for {body}");
    let msg = err.to_string();
    for w in words {
        assert!(msg.contains(w), "message '{msg}' should name '{w}'");
    }
}

#[test]
fn malformed_urdfs_give_their_errors() {
    let links = r#"<link name="a"/><link name="b"/><link name="c"/>"#;
    check("<link", |e| matches!(e, ModelError::Parse(_)), &["malformed"]);
    check("", |e| matches!(e, ModelError::NoLinks), &["no links"]);
    check(r#"<link name="a"/><link name="a"/>"#, |e| matches!(e, ModelError::DuplicateLink(_)), &["'a'"]);
    check(
        &format!("{links}{}{}", rev("j", "a", "b", ""), rev("j", "b", "c", "")),
        |e| matches!(e, ModelError::DuplicateJoint(_)),
        &["'j'"],
    );
    check(
        &format!("{links}{}", rev("j1", "nowhere", "b", "")),
        |e| matches!(e, ModelError::MissingLink { role: "parent", .. }),
        &["'j1'", "'nowhere'", "parent"],
    );
    check(
        &format!("{links}{}", rev("j1", "a", "ghost", "")),
        |e| matches!(e, ModelError::MissingLink { role: "child", .. }),
        &["'j1'", "'ghost'", "child"],
    );
    check(
        &format!("{links}{}{}", rev("j1", "a", "c", ""), rev("j2", "b", "c", "")),
        |e| matches!(e, ModelError::MultipleParents { .. }),
        &["'c'", "'j1'", "'j2'"],
    );
    check(
        &format!("{links}{}", rev("j1", "a", "b", "")),
        |e| matches!(e, ModelError::MultipleRoots(_)),
        &["'a'", "'c'"],
    );
    check(
        &format!("{links}{}{}{}", rev("j1", "a", "b", ""), rev("j2", "b", "c", ""), rev("j3", "c", "a", "")),
        |e| matches!(e, ModelError::Cycle(_)),
        &["cycle"],
    );
    // A cycle beside a proper root: the unreachable links are reported.
    check(
        &format!(
            r#"<link name="r"/><link name="x"/>{links}{}{}{}{}"#,
            rev("j0", "r", "x", ""),
            rev("j1", "a", "b", ""),
            rev("j2", "b", "c", ""),
            rev("j3", "c", "a", "")
        ),
        |e| matches!(e, ModelError::Cycle(_)),
        &["cycle"],
    );
    // A number that is not one is named with its joint or link, element, attribute and line.
    let body = r#"<link name="a"/><link name="b"/>
<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="abc" upper="1" effort="1" velocity="1"/></joint>"#;
    check(body, |e| matches!(e, ModelError::Parse(_)), &["joint 'j1'", "<limit> lower=\"abc\"", "line 3"]);
    let body = r#"<link name="a"><visual><origin xyz="0 0"/><geometry><sphere radius="1"/></geometry></visual></link>"#;
    check(body, |e| matches!(e, ModelError::Parse(_)), &["link 'a'", "<origin> xyz=\"0 0\" is not 3 numbers"]);
    // URDF requires <limit> on revolute and prismatic joints; without one the joint would be
    // locked at 0.
    for kind in ["revolute", "prismatic"] {
        let body = format!(
            r#"<link name="a"/><link name="b"/><joint name="nolimit" type="{kind}"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>"#
        );
        check(&body, |e| matches!(e, ModelError::MissingLimit(_)), &["'nolimit'", "<limit>"]);
    }
    check_strict(
        &format!("{links}{}{}", rev("j1", "a", "b", ""), rev("j2", "b", "c", r#"<mimic joint="nope"/>"#)),
        |e| matches!(e, ModelError::MimicUnknownJoint { .. }),
        &["'j2'", "'nope'"],
    );
    check(
        &format!(
            "{links}{}{}",
            rev("j1", "a", "b", r#"<mimic joint="j2"/>"#),
            rev("j2", "b", "c", r#"<mimic joint="j1"/>"#)
        ),
        |e| matches!(e, ModelError::MimicCycle(_)),
        &["cycle"],
    );
    check(
        &format!("{links}{}{}", rev("j1", "a", "b", r#"<mimic joint="j1"/>"#), rev("j2", "b", "c", "")),
        |e| matches!(e, ModelError::MimicCycle(_)),
        &["'j1'"],
    );
    check_strict(
        &format!(
            r#"{links}<joint name="f" type="fixed"><parent link="a"/><child link="b"/></joint>{}"#,
            rev("j2", "b", "c", r#"<mimic joint="f"/>"#)
        ),
        |e| matches!(e, ModelError::MimicSourceNotSingleDof { .. }),
        &["'j2'", "'f'"],
    );
    check(
        &format!(
            r#"{links}<joint name="j" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 1"/><limit lower="1" upper="-1" effort="1" velocity="1"/></joint>"#
        ),
        |e| matches!(e, ModelError::InvalidLimits { .. }) || matches!(e, ModelError::Parse(_)),
        &["j"],
    );
    check(
        &format!(
            r#"{links}<joint name="j" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 1"/><limit lower="NaN" upper="1" effort="1" velocity="1"/></joint>"#
        ),
        |e| matches!(e, ModelError::InvalidLimits { .. }),
        &["'j'"],
    );
    check(
        &format!(
            r#"{links}<joint name="j" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
        ),
        |e| matches!(e, ModelError::ZeroAxis(_)),
        &["'j'"],
    );
    check(
        &format!(
            r#"{links}<joint name="j" type="prismatic"><parent link="a"/><child link="b"/>
            <axis xyz="0 NaN 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
        ),
        |e| matches!(e, ModelError::ZeroAxis(_)),
        &["'j'"],
    );
    check(
        &format!(
            r#"{links}<joint name="j" type="fixed"><origin xyz="0 inf 0"/><parent link="a"/><child link="b"/></joint>"#
        ),
        |e| matches!(e, ModelError::NonFinite { field: "origin", .. }),
        &["'j'", "origin"],
    );
    // A mimic whose own limits cannot be met by its source's range.
    check(
        &format!(
            r#"{links}{}<joint name="m" type="revolute"><parent link="b"/><child link="c"/>
            <axis xyz="0 0 1"/><limit lower="5" upper="6" effort="1" velocity="1"/><mimic joint="j1"/></joint>"#,
            rev("j1", "a", "b", "")
        ),
        |e| matches!(e, ModelError::InvalidLimits { .. }),
        &["'m'"],
    );
}

#[test]
fn what_kinematics_does_not_need_is_not_an_error() {
    let body = format!(
        r#"<link name="a"><collision><geometry><mesh filename="package://nowhere/missing.dae"/></geometry></collision></link>
        <link name="b"/>{}
        <transmission name="t"><type>x</type><joint name="absent_joint"/><actuator name="m"/></transmission>
        <gazebo reference="a"><material>Gazebo/Grey</material></gazebo>"#,
        rev("j", "a", "b", "")
    );
    let m = load(&body).unwrap();
    assert_eq!(m.num_variables(), 1);
    assert_eq!(m.link(m.link_id("a").unwrap()).collisions.len(), 1);
}

#[test]
fn files_and_queries_name_what_is_wrong() {
    let err = Model::from_urdf_file("/no/such/robot.urdf", &LoadOptions::default()).unwrap_err();
    assert!(matches!(err.root(), ModelError::Io(_)));
    assert!(err.to_string().contains("/no/such/robot.urdf"), "{err}");

    let dir = std::env::temp_dir().join(format!("ikseed-kin-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.urdf");
    std::fs::write(&path, r#"<robot name="b"><link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#).unwrap();
    let err = Model::from_urdf_file(&path, &LoadOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("broken.urdf") && msg.contains("'zz'") && msg.contains("'j'"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();

    let m = load(&format!(
        r#"<link name="a"/><link name="b"/><link name="c"/>{}{}"#,
        rev("j1", "a", "b", ""),
        rev("j2", "a", "c", "")
    ))
    .unwrap();
    assert!(matches!(m.link_id("x"), Err(ModelError::UnknownLink(n)) if n == "x"));
    assert!(matches!(m.joint_id("x"), Err(ModelError::UnknownJoint(n)) if n == "x"));
    assert!(matches!(m.variable_id("x"), Err(ModelError::UnknownVariable(n)) if n == "x"));
    let err = Chain::from_names(&m, "b", "c").unwrap_err();
    assert!(matches!(err, ModelError::NotBelow { .. }) && err.to_string().contains("'c' is not below link 'b'"));
    assert!(matches!(m.check_len(&[0.0]), Err(ModelError::WrongLength { expected: 2, got: 1 })));
    assert!(m.configuration_from_named(&[0.0, 0.0], [("nope", 1.0)]).is_err());
}

#[test]
fn virtual_base_options() {
    let body = format!(r#"<link name="a"/><link name="b"/>{}"#, rev("j", "a", "b", ""));
    let urdf = format!(r#"<robot name="t">{body}</robot>"#);
    let m = Model::from_urdf_str(
        &urdf,
        &LoadOptions { virtual_base: Some(VirtualBase::planar()), ..LoadOptions::default() },
    )
    .unwrap();
    let names: Vec<&str> = m.variable_names().collect();
    assert_eq!(names, ["base_x_joint", "base_y_joint", "base_theta_joint", "j"]);
    assert_eq!(m.link(m.root()).name, "world");
    // theta is continuous; x and y carry the configured limit.
    assert!(m.variable(m.variable_id("base_theta_joint").unwrap()).is_unbounded());
    assert_eq!(m.variable(m.variable_id("base_x_joint").unwrap()).upper, 10.0);
    // A URDF fixed to a bare `world` root (ROS arm descriptions) keeps it: the base's joints go
    // between it and the URDF's joints from it, with the same kinematics.
    let fixed = format!(
        r#"<robot name="t"><link name="world"/><link name="b"/><link name="c"/>
           <joint name="world_joint" type="fixed"><parent link="world"/><child link="b"/><origin xyz="0.1 0 0.2"/></joint>
           {}</robot>"#,
        rev("j", "b", "c", "")
    );
    let m = Model::from_urdf_str(
        &fixed,
        &LoadOptions { virtual_base: Some(VirtualBase::planar()), ..LoadOptions::default() },
    )
    .unwrap();
    assert_eq!(m.link(m.root()).name, "world");
    assert_eq!(m.variable_names().collect::<Vec<_>>(), ["base_x_joint", "base_y_joint", "base_theta_joint", "j"]);
    let q = m
        .configuration_from_named(&m.zero_configuration(), [("base_x_joint", 0.5), ("base_theta_joint", FRAC_PI_2)])
        .unwrap();
    let b = Chain::from_names(&m, "world", "b").unwrap().fk(&q).translation;
    assert!((b - ikseed_kinematics::glam::DVec3::new(0.5, 0.1, 0.2)).length() < 1e-12, "{b}");
    // A link named `world` that is not a bare root clashes, and an empty base is an error.
    let clash =
        format!(r#"<robot name="t"><link name="a"/><link name="world"/>{}</robot>"#, rev("j", "a", "world", ""));
    let e = Model::from_urdf_str(
        &clash,
        &LoadOptions { virtual_base: Some(VirtualBase::planar()), ..LoadOptions::default() },
    )
    .unwrap_err();
    assert!(matches!(e, ModelError::VirtualBase(ref s) if s.contains("'world'")), "{e}");
    let none = VirtualBase { x: false, y: false, z: false, theta: false, ..VirtualBase::planar() };
    let e =
        Model::from_urdf_str(&urdf, &LoadOptions { virtual_base: Some(none), ..LoadOptions::default() }).unwrap_err();
    assert!(matches!(e, ModelError::VirtualBase(_)));
}

#[test]
fn fingerprints_tell_models_apart() {
    let a = load(&format!(r#"<link name="a"/><link name="b"/>{}"#, rev("j", "a", "b", ""))).unwrap();
    let a2 = load(&format!(r#"<link name="a"/><link name="b"/>{}"#, rev("j", "a", "b", ""))).unwrap();
    let b = load(&format!(
        r#"<link name="a"/><link name="b"/>{}"#,
        rev("j", "a", "b", "").replace("upper=\"1\"", "upper=\"1.5\"")
    ))
    .unwrap();
    assert_eq!(a.fingerprint(), a2.fingerprint());
    assert_ne!(a.fingerprint(), b.fingerprint());
}
