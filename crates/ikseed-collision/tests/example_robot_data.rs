//! Optional cross-check on example-robot-data's unmodified files (the robots Pinocchio's
//! examples load): TALOS's URDFs keep a `<mimic>` on fixed gripper joints, the UR3's SRDF says
//! `ur5`, the SRDF of the whole TALOS names links its arm-only URDF lacks. Each loads with
//! warnings and is refused in strict mode; the meshes resolve from the files' own folders.
//!
//! The `robots` folder is `IKSEED_EXAMPLE_ROBOT_DATA`, or found in the virtual environment
//! `/tmp/erd` (`pip install example-robot-data`); without either the test says so and checks
//! nothing. Nothing of it is copied into the repository.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ikseed_collision::{AllowedCollisionMatrix, CollisionChecker, CollisionError, MeshLoader};
use ikseed_kinematics::{LoadOptions, Model, ModelError};

fn robots() -> Option<PathBuf> {
    ikseed_kinematics::testing::example_robot_data()
}

fn strict() -> LoadOptions {
    LoadOptions { strict: true, ..LoadOptions::default() }
}

fn load(path: &Path) -> Model {
    Model::from_urdf_file(path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn example_robot_data_loads_with_warnings_and_strict_mode_refuses_it() {
    let Some(robots) = robots() else {
        eprintln!("skipped: example-robot-data not installed (set IKSEED_EXAMPLE_ROBOT_DATA to its robots folder)");
        return;
    };

    // TALOS: twelve fixed gripper joints with a <mimic>, ignored with a warning each.
    let talos_path = robots.join("talos_data/robots/talos_reduced.urdf");
    let talos = load(&talos_path);
    assert_eq!(talos.warnings().len(), 12, "{:?}", talos.warnings());
    assert_eq!(
        talos.warnings()[0],
        "joint 'gripper_left_inner_double_joint' is fixed: its <mimic> of 'gripper_left_joint' is ignored"
    );
    for w in talos.warnings() {
        assert!(w.starts_with("joint 'gripper_") && w.ends_with("_joint' is ignored") && w.contains("is fixed"), "{w}");
    }
    assert!(talos.link_id("arm_left_7_link").is_ok() && talos.variable_id("gripper_left_joint").is_ok());
    let e = Model::from_urdf_file(&talos_path, &strict()).unwrap_err();
    assert!(matches!(e.root(), ModelError::MimicNotSingleDof(j) if j == "gripper_left_inner_double_joint"), "{e}");
    assert!(e.to_string().starts_with(&talos_path.display().to_string()), "{e}");

    // The arm-only URDF has the same arm: the same hand pose relative to the shoulder.
    let arm = load(&robots.join("talos_data/robots/talos_left_arm.urdf"));
    assert_eq!(arm.warnings().len(), 6);
    // (Its root is `arm_left_1_link`: the joints below it.)
    let joints: Vec<String> = (2..=7).map(|i| format!("arm_left_{i}_joint")).collect();
    let values = [0.4, -0.5, -1.2, 0.6, -0.2, 0.1];
    let named = || joints.iter().map(String::as_str).zip(values);
    let relative = |m: &Model| {
        let q = m.configuration_from_named(&m.zero_configuration(), named()).unwrap();
        let base = m.link_pose(&q, m.link_id("arm_left_1_link").unwrap());
        base.inverse() * m.link_pose(&q, m.link_id("arm_left_7_link").unwrap())
    };
    let (a, b) = (relative(&talos), relative(&arm));
    assert!((a.translation - b.translation).length() < 1e-12 && a.matrix3.abs_diff_eq(b.matrix3, 1e-12), "{a:?} {b:?}");

    // The whole robot's SRDF on the arm: its other links' entries are skipped, one warning each.
    let talos_srdf = robots.join("talos_data/srdf/talos.srdf");
    let (acm, warnings) = AllowedCollisionMatrix::from_srdf_file_with(&talos_srdf, &arm, false).unwrap();
    assert!(!acm.is_empty() && !warnings.is_empty());
    for w in &warnings {
        assert!(w.starts_with(&talos_srdf.display().to_string()) && w.contains("the robot 'talos' has no link"), "{w}");
    }
    let e = AllowedCollisionMatrix::from_srdf_file_with(&talos_srdf, &arm, true).unwrap_err();
    assert!(matches!(e, CollisionError::SrdfUnknownLink { .. }), "{e}");
    // With the whole robot's SRDF, the TALOS checker builds (its meshes resolve from the
    // URDF's own ancestor folder `example-robot-data`, with no search path).
    let (acm, warnings) = AllowedCollisionMatrix::from_srdf_file_with(&talos_srdf, &talos, true).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let talos = Arc::new(talos);
    let checker = CollisionChecker::builder(talos.clone())
        .allowed(acm)
        .mesh_loader(MeshLoader::without_ros_package_path())
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    let mut ws = checker.workspace();
    let _ = checker.in_collision(&talos.zero_configuration(), &mut ws).unwrap();

    // The UR3 with the SRDF that says `ur5`.
    let ur3 = Arc::new(load(&robots.join("ur_description/urdf/ur3_gripper.urdf")));
    assert!(ur3.warnings().is_empty(), "{:?}", ur3.warnings());
    let srdf = robots.join("ur_description/srdf/ur3_gripper.srdf");
    let (acm, warnings) = AllowedCollisionMatrix::from_srdf_file_with(&srdf, &ur3, false).unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("the SRDF describes robot 'ur5', but the URDF is robot 'ur3'"), "{}", warnings[0]);
    assert!(!acm.is_empty());
    let e = AllowedCollisionMatrix::from_srdf_file_with(&srdf, &ur3, true).unwrap_err();
    assert!(matches!(e, CollisionError::Srdf { .. }) && e.to_string().contains("robot 'ur5'"), "{e}");
    CollisionChecker::builder(ur3.clone())
        .allowed(acm)
        .mesh_loader(MeshLoader::without_ros_package_path())
        .build()
        .unwrap_or_else(|e| panic!("{e}"));

    // Every URDF of the collection loads, but an empty one (a `<robot>` without links).
    let mut urdfs = Vec::new();
    let mut dirs = vec![robots.clone()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap().filter_map(Result::ok) {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "urdf") {
                urdfs.push(p);
            }
        }
    }
    urdfs.sort();
    let mut loaded = 0;
    for p in &urdfs {
        match Model::from_urdf_file(p, &LoadOptions::default()) {
            Ok(_) => loaded += 1,
            Err(e) => assert!(matches!(e.root(), ModelError::NoLinks), "{e}"),
        }
    }
    eprintln!("example-robot-data: {loaded} of {} URDFs load (the others have no link)", urdfs.len());
    assert!(loaded + 1 >= urdfs.len(), "{loaded} of {}", urdfs.len());
}
