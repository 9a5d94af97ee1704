//! `ikseed robot inspect`: the arms it finds, the draft arms file it writes (which `ikseed map
//! build` must accept as it is), its reports on arms without a spherical wrist, and bad input.

use std::path::{Path, PathBuf};
mod common;

use common::ikseed;

use ikseed::reach::ArmsFile;

fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots").join(path)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `ikseed robot inspect URDF --write-arms FILE [extra]`: the report, after checking success.
fn inspect_and_write(urdf: &Path, arms: &Path, extra: &[&str]) -> String {
    let mut args = vec!["robot", "inspect", s(urdf), "--write-arms", s(arms)];
    args.extend_from_slice(extra);
    let (ok, stdout, stderr) = ikseed(&args);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stderr.contains("wrote"), "{stderr}");
    stdout
}

/// `ikseed map build` of one arm of a drafted arms file, on a coarse grid.
fn build_map(urdf: &Path, arms: &Path, arm: &str, dir: &Path, extra: &[&str]) {
    let out = dir.join(format!("{arm}.ikmap"));
    let mut args =
        vec!["map", "build", "--robot", s(urdf), "--arms", s(arms), "--arm", arm, "--out", s(&out), "--step-deg", "20"];
    args.extend_from_slice(extra);
    let (ok, stdout, stderr) = ikseed(&args);
    assert!(ok, "map build of arm '{arm}' from {}:\n{stdout}\n{stderr}", arms.display());
    assert!(std::fs::metadata(&out).unwrap().len() > 0);
}

/// The bundled Seednoid: both arms as data/robots/seednoid/arms.toml describes them, field by
/// field; the draft's robot is the URDF relative to its folder; it builds a map.
#[test]
fn seednoid_draft_matches_the_bundled_arms_and_builds_a_map() {
    let urdf = data("seednoid/seednoid.urdf");
    // Under the target folder, so that the draft and the URDF share a path and `robot` is relative.
    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let arms = dir.path().join("drafts/seednoid-arms.toml");
    let report = inspect_and_write(&urdf, &arms, &[]);
    assert!(report.contains("arms found: 2: right (usable as it is), left (usable as it is)"), "{report}");
    assert!(report.contains("lifter         ankle ankle_joint, knee knee_joint"), "{report}");

    let draft = ArmsFile::read(&arms).unwrap();
    let bundled = ArmsFile::read(data("seednoid/arms.toml")).unwrap();
    assert_eq!(draft.arms.len(), bundled.arms.len());
    for want in &bundled.arms {
        let got = draft.arm(&want.name).unwrap();
        assert_eq!(got.base_link, want.base_link);
        assert_eq!(got.lower_arm_link, want.lower_arm_link);
        assert_eq!(got.wrist_center_link, want.wrist_center_link);
        assert_eq!(got.hand_link, want.hand_link);
        assert_eq!(got.grasp_link, want.grasp_link);
        assert_eq!(got.arm_joints, want.arm_joints);
        assert_eq!(got.wrist_joints, want.wrist_joints);
        assert_eq!(got.held_wrist_joints, want.held_wrist_joints);
    }
    // `robot` is written relative to the draft's folder and names the same file.
    let text = std::fs::read_to_string(&arms).unwrap();
    let robot_line = text.lines().find(|l| l.starts_with("robot = ")).unwrap();
    assert!(robot_line.starts_with("robot = \"../"), "{robot_line}");
    assert!(robot_line.ends_with("data/robots/seednoid/seednoid.urdf\""), "{robot_line}");
    draft.check_robot(&urdf).unwrap();
    // The trunk as the bundled file has it.
    for line in [
        "lifter = { ankle = \"ankle_joint\", knee = \"knee_joint\", base_link = \"lifter_base_link\", top_link = \"lifter_top_link\" }",
        "waist = [\"waist_y_joint\", \"waist_p_joint\", \"waist_r_joint\"]",
        "virtual_base = { x = \"base_x_joint\", y = \"base_y_joint\", z = \"base_z_joint\", theta = \"base_theta_joint\" }",
    ] {
        assert!(text.lines().any(|l| l == line), "{line} in\n{text}");
    }
    build_map(&urdf, &arms, "right", dir.path(), &[]);
}

/// The bundled Panda: no spherical wrist, the miss distances reported, and a pose-map arm
/// drafted that `ikseed map build` accepts.
#[test]
fn panda_has_no_spherical_wrist_and_gets_a_pose_map() {
    let urdf = data("panda/panda.urdf");
    let (ok, stdout, stderr) = ikseed(&["robot", "inspect", s(&urdf)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("arms found: 1: panda_link7"), "{stdout}");
    assert!(stdout.contains("proposed as a pose map"), "{stdout}");
    assert!(
        stdout.contains("no three consecutive wrist axes meet: joints panda_joint5, panda_joint6, panda_joint7 miss by 2.933e-2, 2.933e-2, 5.867e-2 m"),
        "{stdout}"
    );
    assert!(stdout.contains("panda_joint6 / panda_joint7 8.800e-2 m"), "{stdout}");
    let dir = tempfile::tempdir().unwrap();
    let arms = dir.path().join("arms.toml");
    let (ok, _, stderr) = ikseed(&["robot", "inspect", s(&urdf), "--write-arms", s(&arms)]);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(&arms).unwrap();
    assert!(text.contains("completion = \"pose-map\"") && text.contains("hand_link = \"panda_link7\""), "{text}");
    let out = dir.path().join("panda.ikmap");
    let (ok, _, stderr) =
        ikseed(&["map", "build", "--robot", s(&urdf), "--arm", s(&arms), "--step-deg", "60", "--out", s(&out)]);
    assert!(ok && out.exists(), "{stderr}");
}

const TRUNK: &str = r#"<robot name="twins">
  <link name="base"/><link name="torso"/>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="torso"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
  <link name="head"/>
  <joint name="neck" type="revolute"><parent link="torso"/><child link="head"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
ARMS</robot>"#;

/// A 6-DOF arm `p` (`left_` or `right_`) on the torso: shoulder yaw and pitch, elbow, then a
/// wrist whose three axes meet 0.3 m below the elbow, at the origin of its second wrist link
/// (no link is named as a wrist centre), the last joint continuous, and a fixed tool frame.
fn arm(p: &str, y: f64) -> String {
    let joints = [
        ("torso", "shoulder_yaw", "revolute", format!("0 {y} 0.2"), "0 0 1"),
        (&*format!("{p}shoulder_yaw"), "shoulder_pitch", "revolute", "0 0 0".into(), "0 1 0"),
        (&*format!("{p}shoulder_pitch"), "elbow", "revolute", "0 0 -0.3".into(), "0 1 0"),
        (&*format!("{p}elbow"), "forearm_yaw", "revolute", "0 0 -0.1".into(), "0 0 1"),
        (&*format!("{p}forearm_yaw"), "wrist_pitch", "revolute", "0 0 -0.2".into(), "0 1 0"),
        (&*format!("{p}wrist_pitch"), "wrist_roll", "continuous", "0 0 0".into(), "1 0 0"),
    ]
    .map(|(parent, child, kind, xyz, axis)| (parent.to_string(), child, kind, xyz, axis));
    let mut out = String::new();
    for (parent, child, kind, xyz, axis) in joints {
        let limit = if kind == "continuous" { "" } else { r#"<limit lower="-2" upper="2" effort="1" velocity="1"/>"# };
        out.push_str(&format!(
            "  <link name=\"{p}{child}\"/><joint name=\"{p}{child}_joint\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{p}{child}\"/><origin xyz=\"{xyz}\"/><axis xyz=\"{axis}\"/>{limit}</joint>\n"
        ));
    }
    out.push_str(&format!(
        "  <link name=\"{p}tool_frame\"/><joint name=\"{p}tool_joint\" type=\"fixed\"><parent link=\"{p}wrist_roll\"/><child link=\"{p}tool_frame\"/><origin xyz=\"0.1 0 0\"/></joint>\n"
    ));
    out
}

/// A small dual-arm robot written here: both arms proposed and named left and right, the
/// continuous joint listed, and the draft builds a map of each arm, also with a virtual base.
#[test]
fn a_dual_arm_urdf_gives_a_draft_that_builds_both_maps() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = dir.path().join("twins.urdf");
    std::fs::write(&urdf, TRUNK.replace("ARMS", &(arm("left_", 0.2) + &arm("right_", -0.2)))).unwrap();
    let arms = dir.path().join("twins-arms.toml");
    let report = inspect_and_write(&urdf, &arms, &[]);
    assert!(report.contains("arms found: 2: left (usable as it is), right (usable as it is)"), "{report}");
    assert!(report.contains("continuous joints  left_wrist_roll_joint"), "{report}");
    assert!(
        report
            .lines()
            .any(|l| l.trim_start().starts_with("left_wrist_roll_joint ")
                && l.ends_with("continuous           no limits")),
        "{report}"
    );
    assert!(report.contains("the origin of 'left_wrist_pitch' is there"), "{report}");
    assert!(report.contains("waist          lift"), "{report}");
    let draft = ArmsFile::read(&arms).unwrap();
    let names: Vec<&str> = draft.arms.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["left", "right"]);
    for a in &draft.arms {
        let p = format!("{}_", a.name);
        assert_eq!(a.base_link, "torso");
        assert_eq!(a.lower_arm_link, format!("{p}elbow"));
        assert_eq!(a.wrist_center_link, format!("{p}wrist_pitch"));
        assert_eq!(a.hand_link, format!("{p}wrist_roll"));
        assert_eq!(a.grasp_link.as_deref(), Some(format!("{p}tool_frame").as_str()));
        assert_eq!(
            a.arm_joints,
            ["shoulder_yaw_joint", "shoulder_pitch_joint", "elbow_joint"].map(|j| format!("{p}{j}"))
        );
        assert_eq!(
            a.wrist_joints,
            ["forearm_yaw_joint", "wrist_pitch_joint", "wrist_roll_joint"].map(|j| format!("{p}{j}"))
        );
        assert!(a.held_wrist_joints.is_empty());
    }
    let text = std::fs::read_to_string(&arms).unwrap();
    assert!(text.contains("robot = \"twins.urdf\""), "{text}");
    assert!(text.contains("# continuous (no limits): left_wrist_roll_joint"), "{text}");
    assert!(text.contains("[trunk]\nwaist = [\"lift\"]"), "{text}");
    build_map(&urdf, &arms, "left", dir.path(), &[]);
    build_map(&urdf, &arms, "right", dir.path(), &[]);

    // With a virtual base: reported as added, commented out in the draft, the map still builds.
    let arms_vb = dir.path().join("vb/arms.toml");
    let report = inspect_and_write(&urdf, &arms_vb, &["--virtual-base", "planar"]);
    assert!(report.contains("(added at loading, not in the URDF)"), "{report}");
    let text = std::fs::read_to_string(&arms_vb).unwrap();
    assert!(text.contains("robot = \"../twins.urdf\""), "{text}");
    assert!(text.contains("# virtual_base = { x = \"base_x_joint\""), "{text}");
    build_map(&urdf, &arms_vb, "right", dir.path(), &["--virtual-base", "planar"]);
}

/// Bad input: an unknown --base is named; a URDF without an arm is an error after its report;
/// nothing is written.
#[test]
fn bad_bases_and_armless_robots_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = dir.path().join("twins.urdf");
    std::fs::write(&urdf, TRUNK.replace("ARMS", &arm("left_", 0.2))).unwrap();
    let (ok, _, stderr) = ikseed(&["robot", "inspect", s(&urdf), "--base", "shoulder"]);
    assert!(!ok && stderr.contains("--base 'shoulder'") && stderr.contains("no link 'shoulder'"), "{stderr}");
    // A base inside the arm: the arm is what is left below it, while five joints are.
    let (ok, stdout, stderr) = ikseed(&["robot", "inspect", s(&urdf), "--base", "left_shoulder_yaw"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("base link 'left_shoulder_yaw' (given with --base)"), "{stdout}");
    assert!(stdout.contains("arm_joints         left_shoulder_pitch_joint, left_elbow_joint ("), "{stdout}");
    let (ok, stdout, stderr) = ikseed(&["robot", "inspect", s(&urdf), "--base", "left_elbow"]);
    assert!(!ok, "{stdout}");
    assert!(stderr.contains("no arm: no chain below 'left_elbow'"), "{stderr}");

    let armless = dir.path().join("armless.urdf");
    std::fs::write(&armless, TRUNK.replace("ARMS", "")).unwrap();
    let arms = dir.path().join("arms.toml");
    let (ok, stdout, stderr) = ikseed(&["robot", "inspect", s(&armless), "--write-arms", s(&arms)]);
    assert!(!ok, "{stdout}");
    assert!(stdout.contains("chains from 'base'") && stdout.contains("arms found: 0"), "{stdout}");
    assert!(stderr.contains("armless.urdf: no arm: no chain below 'base' has 5 or more"), "{stderr}");
    assert!(!arms.exists());
    let (ok, _, stderr) = ikseed(&["robot", "inspect", s(&dir.path().join("missing.urdf"))]);
    assert!(!ok && stderr.contains("missing.urdf"), "{stderr}");
}

use ikseed_kinematics::testing::example_robot_data;

/// PR2, TALOS and TIAGo++ from example-robot-data: two arms each, with spherical wrists, whose
/// drafts build maps. (Their files are read where they are installed, never copied.)
#[test]
fn example_robot_data_arms_are_found_and_build_maps() {
    let Some(erd) = example_robot_data() else {
        println!("skipped: example-robot-data not installed");
        return;
    };
    let robots = [
        (
            "pr2_description/urdf/pr2.urdf",
            ["right", "left"],
            "torso_lift_link",
            ["r_wrist_flex_link", "l_wrist_flex_link"],
        ),
        (
            "talos_data/robots/talos_full_v2.urdf",
            ["left", "right"],
            "torso_2_link",
            ["arm_left_5_link", "arm_right_5_link"],
        ),
        (
            "talos_data/robots/talos_reduced.urdf",
            ["left", "right"],
            "torso_2_link",
            ["arm_left_5_link", "arm_right_5_link"],
        ),
        (
            "tiago_description/robots/tiago_dual.urdf",
            ["left", "right"],
            "torso_lift_link",
            ["arm_left_6_link", "arm_right_6_link"],
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (i, (file, names, base, centres)) in robots.iter().enumerate() {
        let urdf = erd.join(file);
        if !urdf.is_file() {
            println!("skipped: {} is not installed", urdf.display());
            continue;
        }
        let (loads, _, stderr) = ikseed(&["robot", "inspect", s(&urdf)]);
        if !loads && file.ends_with("talos_reduced.urdf") && stderr.contains("mimic") {
            println!("skipped: {file} does not load yet (mimics on fixed joints): {stderr}");
            continue;
        }
        let arms = dir.path().join(format!("{i}/arms.toml"));
        let report = inspect_and_write(&urdf, &arms, &[]);
        let want = format!("arms found: 2: {} (usable as it is), {} (usable as it is)", names[0], names[1]);
        assert!(report.contains(&want), "{file}:\n{report}");
        let draft = ArmsFile::read(&arms).unwrap();
        draft.check_robot(&urdf).unwrap();
        assert_eq!(draft.arms.len(), 2, "{file}");
        for (a, centre) in draft.arms.iter().zip(centres) {
            assert_eq!(a.base_link, *base, "{file}");
            assert_eq!(a.wrist_center_link, *centre, "{file}");
            assert_eq!(a.wrist_joints.len(), 3, "{file}");
            assert!(a.grasp_link.is_some(), "{file}");
            build_map(&urdf, &arms, &a.name, dir.path(), &[]);
        }
    }
}
