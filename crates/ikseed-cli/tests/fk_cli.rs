//! `ikseed fk`: full-precision output that matches the library's FK to the bit, and clear errors
//! for unknown joints and links.

use std::path::{Path, PathBuf};
mod common;

use common::ikseed;

use ikseed::kinematics::math::pose_to_xyz_quat;
use ikseed::kinematics::{Chain, LoadOptions, Model};

fn seednoid() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots/seednoid/seednoid.urdf")
}

/// `ikseed fk --robot ROBOT --links LINKS --joints JOINTS`: (success, stdout, stderr).
fn fk(robot: &Path, links: &str, joints: &Path) -> (bool, String, String) {
    ikseed(&["fk", "--robot", robot.to_str().unwrap(), "--links", links, "--joints", joints.to_str().unwrap()])
}

#[test]
fn fk_prints_every_link_at_full_precision() {
    let dir = tempfile::tempdir().unwrap();
    let joints = dir.path().join("q.csv");
    std::fs::write(
        &joints,
        "r_elbow_joint,ankle_joint,waist_y_joint,base_y_joint\n0,0,0,0\n-1.2,0.5,0.1,0.3\n-0.3,1.1,-0.7,-2\n",
    )
    .unwrap();
    let robot = seednoid();
    let (ok, stdout, stderr) = fk(&robot, "r_hand_link,body_link,l_eef_grasp_link", &joints);
    assert!(ok, "{stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].starts_with("r_hand_link_x,r_hand_link_y,r_hand_link_z,r_hand_link_qx"));
    let model = Model::from_urdf_file(&robot, &LoadOptions::default()).unwrap();
    let rows = [[0.0, 0.0, 0.0, 0.0], [-1.2, 0.5, 0.1, 0.3], [-0.3, 1.1, -0.7, -2.0]];
    for (line, row) in lines[1..].iter().zip(rows) {
        let names = ["r_elbow_joint", "ankle_joint", "waist_y_joint", "base_y_joint"];
        let q = model.configuration_from_named(&model.zero_configuration(), names.into_iter().zip(row)).unwrap();
        let want: Vec<f64> = ["r_hand_link", "body_link", "l_eef_grasp_link"]
            .iter()
            .flat_map(|l| pose_to_xyz_quat(&Chain::from_names(&model, "world", l).unwrap().fk(&q)))
            .collect();
        let got: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(got.len(), 21);
        for (a, b) in got.iter().zip(&want) {
            assert_eq!(a.to_bits(), b.to_bits(), "{line}");
        }
    }
}

#[test]
fn fk_names_unknown_joints_links_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let robot = seednoid();
    let bad_joint = dir.path().join("bad.csv");
    std::fs::write(&bad_joint, "r_elbow,ankle_joint\n0,0\n").unwrap();
    let (ok, _, stderr) = fk(&robot, "r_hand_link", &bad_joint);
    assert!(!ok && stderr.contains("'r_elbow'") && stderr.contains("bad.csv"), "{stderr}");
    let mimic = dir.path().join("mimic.csv");
    std::fs::write(&mimic, "ankle_joint_mimic\n0\n").unwrap();
    let (ok, _, stderr) = fk(&robot, "r_hand_link", &mimic);
    assert!(!ok && stderr.contains("mimic"), "{stderr}");
    let good = dir.path().join("good.csv");
    std::fs::write(&good, "ankle_joint\n0\n").unwrap();
    let (ok, _, stderr) = fk(&robot, "r_hand_link,body_link,r_hand_link", &good);
    assert!(!ok && stderr.contains("'r_hand_link' is given twice"), "{stderr}");
    let (ok, _, stderr) = fk(&robot, "r_hand", &good);
    assert!(!ok && stderr.contains("no link 'r_hand'"), "{stderr}");
    let (ok, _, stderr) = fk(Path::new("/no/robot.urdf"), "r_hand_link", &good);
    assert!(!ok && stderr.contains("/no/robot.urdf"), "{stderr}");
    let ragged = dir.path().join("ragged.csv");
    std::fs::write(&ragged, "ankle_joint,knee_joint\n0\n").unwrap();
    let (ok, _, stderr) = fk(&robot, "r_hand_link", &ragged);
    assert!(!ok && stderr.contains("line 2"), "{stderr}");
    // A value that is not finite is named, not turned into a row of NaN poses.
    let nan = dir.path().join("nan.csv");
    std::fs::write(&nan, "ankle_joint,r_elbow_joint\n0,0\n0,nan\n").unwrap();
    let (ok, _, stderr) = fk(&robot, "r_hand_link", &nan);
    assert!(!ok && stderr.contains("nan.csv: line 3: variable 'r_elbow_joint' is NaN"), "{stderr}");
}
