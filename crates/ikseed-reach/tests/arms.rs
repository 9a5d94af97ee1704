//! Arm descriptions: the bundled file, and errors that name the file, arm, field, joint or link.

mod common;

use std::collections::BTreeMap;

use ikseed_reach::{Arm, ArmDescription, ArmsFile, BuildOptions, Completion, CompletionKind, JointGrid, MapBuilder};

fn right() -> ArmDescription {
    ArmsFile::read(common::arms_path()).unwrap().arm("right").unwrap().clone()
}

/// Resolving `edit(right arm)` fails with a message containing every `want`.
fn check(edit: impl FnOnce(&mut ArmDescription), want: &[&str]) {
    let mut d = right();
    edit(&mut d);
    let e = Arm::new(common::model(), &d).unwrap_err().to_string();
    for w in want {
        assert!(e.contains(w), "expected '{w}' in: {e}");
    }
}

#[test]
fn the_bundled_arms_resolve() {
    let file = ArmsFile::read(common::arms_path()).unwrap();
    assert_eq!(file.robot.as_deref(), Some(common::arms_path().parent().unwrap().join("seednoid.urdf").as_path()));
    assert_eq!(file.arms.iter().map(|a| a.name.as_str()).collect::<Vec<_>>(), ["right", "left"]);
    for name in ["right", "left"] {
        let arm = common::arm(name);
        assert_eq!(arm.joints().len(), 4);
        assert_eq!(arm.state_variables().len(), 8);
        let names: Vec<&str> = arm.state_joint_names().collect();
        assert_eq!(names[5], format!("{}_wrist_p_joint", &name[..1]));
        assert!(arm.hand_to_grasp().is_some());
        // The hand is 0.04 m below the wrist centre.
        assert!(
            (arm.completion().center_in_hand() - ikseed_kinematics::glam::DVec3::new(0.0, 0.0, 0.04)).length() < 1e-12
        );
    }
    // The description survives its TOML form (the map header embeds it).
    let d = right();
    assert_eq!(ArmDescription::from_toml(&d.to_toml()).unwrap(), d);
    // The default completion is the spherical wrist, written out or not: maps built before the
    // key existed keep their header's arm description.
    assert_eq!(d.completion, CompletionKind::SphericalWrist);
    assert!(!d.to_toml().contains("completion"));
    let explicit = d.to_toml().replacen("name = \"right\"", "name = \"right\"\ncompletion = \"spherical-wrist\"", 1);
    assert!(explicit.contains("completion"));
    assert_eq!(ArmDescription::from_toml(&explicit).unwrap(), d);
    assert!(matches!(common::arm("right").completion(), Completion::SphericalWrist(_)));
}

#[test]
fn names_that_do_not_fit_the_robot_are_reported() {
    check(|d| d.base_link = "torso".into(), &["arm 'right'", "base_link", "'torso'"]);
    check(|d| d.arm_joints[2] = "r_shoulder_q_joint".into(), &["arm_joints", "'r_shoulder_q_joint'"]);
    check(|d| d.arm_joints.swap(0, 1), &["arm_joints", "out of chain order"]);
    check(
        |d| {
            d.arm_joints.pop();
        },
        &["arm_joints", "'r_elbow_joint'", "not listed"],
    );
    check(|d| d.arm_joints.push("l_elbow_joint".into()), &["'l_elbow_joint'", "not between"]);
    check(|d| d.arm_joints.clear(), &["arm_joints", "0 joints"]);
    check(|d| d.lower_arm_link = "l_elbow_link".into(), &["'l_shoulder_p_joint'", "not listed"]);
    check(|d| d.wrist_center_link = "r_forearm_link".into(), &["wrist_center_link", "from the wrist's centre"]);
    check(|d| d.grasp_link = Some("l_eef_grasp_link".into()), &["grasp_link", "not below"]);
    // A pose-map arm has no wrist fields; a spherical-wrist arm needs them.
    check(|d| d.completion = CompletionKind::PoseMap, &["lower_arm_link", "pose-map arm has no wrist"]);
    check(
        |d| {
            d.completion = CompletionKind::PoseMap;
            d.lower_arm_link.clear();
            d.wrist_center_link.clear();
        },
        &["wrist_joints", "pose-map arm has no wrist"],
    );
    check(|d| d.wrist_center_link.clear(), &["wrist_center_link", "is missing", "pose-map"]);
    check(|d| d.held_wrist_joints = BTreeMap::new(), &["wrist_joints", "4 wrist joints are not held"]);
    check(|d| d.held_wrist_joints = BTreeMap::from([("r_wrist_p_joint".into(), 0.5)]), &["outside", "0.087"]);
    check(|d| d.held_wrist_joints = BTreeMap::from([("r_elbow_joint".into(), 0.0)]), &["not one of the wrist_joints"]);
    check(
        |d| {
            d.wrist_joints.remove(1);
            d.held_wrist_joints.clear();
        },
        &["wrist_joints", "'r_wrist_p_joint'", "neither a wrist joint nor held"],
    );
}

#[test]
fn malformed_files_name_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let write = |text: &str| {
        let p = dir.path().join("arms.toml");
        std::fs::write(&p, text).unwrap();
        p
    };
    let text = std::fs::read_to_string(common::arms_path()).unwrap();
    for (broken, want) in [
        (text.replacen("arm_joints =", "arm_joints_typo =", 1), "arm_joints_typo"),
        (text.replacen("name = \"left\"", "name = \"right\"", 1), "two arms are named 'right'"),
        (text.replacen("hand_link = \"r_hand_link\"", "hand_link = 3", 1), "hand_link"),
        ("robot = \"x.urdf\"\n".to_string(), "no arm"),
        ("[[arm]\n".to_string(), "line 1"),
        // A completion this version does not have is refused, naming the kinds it has.
        (text.replacen("name = \"right\"", "name = \"right\"\ncompletion = \"screw\"", 1), "spherical-wrist"),
        (text.replacen("name = \"right\"", "name = \"right\"\ncompletion = \"screw\"", 1), "pose-map"),
    ] {
        let p = write(&broken);
        let e = ArmsFile::read(&p).unwrap_err().to_string();
        assert!(e.contains("arms.toml") && e.contains(want), "expected '{want}' in: {e}");
    }
    let e = ArmsFile::read(dir.path().join("missing.toml")).unwrap_err().to_string();
    assert!(e.contains("missing.toml"), "{e}");
    let file = ArmsFile::read(common::arms_path()).unwrap();
    let e = file.arm("middle").unwrap_err().to_string();
    assert!(e.contains("'middle'") && e.contains("right, left") && e.contains("arms.toml"), "{e}");
}

#[test]
fn the_grid_includes_both_limits_and_never_exceeds_the_step() {
    let cases = [(-1.535, 0.261, 2f64.to_radians(), 52), (-3.0, 0.0, 2f64.to_radians(), 86), (0.0, 1.0, 0.25, 5)];
    for (lo, hi, step, n) in cases {
        let g = JointGrid::from_step(lo, hi, step).unwrap();
        assert_eq!(g.count, n, "[{lo}, {hi}] step {step}");
        assert_eq!(g.value(0), lo);
        assert_eq!(g.value(n - 1), hi);
        assert!(g.step() >= step && g.step() < step * (1.0 + 1.0 / (n - 1) as f64));
        for k in 1..n {
            assert!(g.value(k) > g.value(k - 1));
        }
    }
    // A range just below a multiple of the step keeps its last point; a tiny range has both ends.
    assert_eq!(JointGrid::from_step(0.0, 1.0 - 1e-12, 0.25).unwrap().count, 5);
    assert_eq!(JointGrid::from_step(0.0, 0.1, 0.25).unwrap().count, 2);
    assert_eq!(JointGrid::from_step(0.5, 0.5, 0.25).unwrap().count, 1);
    for bad in [(1.0, 0.0, 0.1), (0.0, 1.0, 0.0), (0.0, f64::INFINITY, 0.1), (0.0, 1.0, f64::NAN)] {
        assert!(JointGrid::from_step(bad.0, bad.1, bad.2).is_none(), "{bad:?}");
    }
    // The Seednoid's right arm at 2 degrees.
    let b = MapBuilder::new(&common::arm("right"), &BuildOptions::default()).unwrap();
    assert_eq!(b.joints().iter().map(|j| j.grid.count).collect::<Vec<_>>(), [52, 45, 68, 86]);
    assert_eq!(b.num_samples(), 52 * 45 * 68 * 86);
}

#[test]
fn bad_build_options_are_reported() {
    let arm = common::arm("right");
    let bad = [
        BuildOptions { step_rad: 0.0, ..Default::default() },
        BuildOptions { cell_size: f64::NAN, ..Default::default() },
        BuildOptions { subdivisions: 17, ..Default::default() },
        BuildOptions { memory_budget: 10, ..Default::default() },
        BuildOptions { step_rad: 1e-4, ..Default::default() },
    ];
    for o in bad {
        let e = MapBuilder::new(&arm, &o).unwrap_err();
        assert!(!e.to_string().is_empty());
    }
    assert!(matches!(
        MapBuilder::new(&arm, &BuildOptions { step_rad: 1e-4, ..Default::default() }).unwrap_err(),
        ikseed_reach::BuildError::TooManySamples { .. }
    ));
}

/// Cells so small that the counting sweep's per-cell counts would not fit the memory budget are
/// refused before anything is allocated or written, naming the option.
#[test]
fn cells_too_small_for_the_arm_are_refused() {
    let arm = common::arm("right");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tiny-cells.ikmap");
    let o = BuildOptions { step_rad: 20f64.to_radians(), cell_size: 1e-4, ..Default::default() };
    let e = MapBuilder::new(&arm, &o).unwrap().build(&out, &|_| {}).unwrap_err();
    assert!(matches!(e, ikseed_reach::BuildError::Option { option: "cell_size", .. }), "{e}");
    assert!(e.to_string().contains("too small for this arm"), "{e}");
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no temporary file is left");
    // The same budget takes 1 cm cells.
    let o = BuildOptions { cell_size: 0.01, ..o };
    MapBuilder::new(&arm, &o).unwrap().build(&out, &|_| {}).unwrap();
    assert!(out.exists());
}
