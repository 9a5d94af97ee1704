//! Shared test support (feature `proptest`): the bundled robots and proptest strategies for
//! configurations inside the joint limits. Every layer's property tests use these, so that a
//! "random configuration" means the same thing everywhere.

use std::path::PathBuf;

use proptest::prelude::*;

use crate::{LoadOptions, Model};

/// The Seednoid's right-arm joints, shoulder to hand (the order of `arms.toml`).
pub const SEEDNOID_RIGHT_ARM: [&str; 8] = [
    "r_shoulder_p_joint",
    "r_shoulder_r_joint",
    "r_shoulder_y_joint",
    "r_elbow_joint",
    "r_wrist_y_joint",
    "r_wrist_p_joint",
    "r_wrist_r_joint",
    "r_hand_y_joint",
];

/// The Seednoid's left-arm joints, shoulder to hand.
pub const SEEDNOID_LEFT_ARM: [&str; 8] = [
    "l_shoulder_p_joint",
    "l_shoulder_r_joint",
    "l_shoulder_y_joint",
    "l_elbow_joint",
    "l_wrist_y_joint",
    "l_wrist_p_joint",
    "l_wrist_r_joint",
    "l_hand_y_joint",
];

/// The workspace's `data/robots` folder.
pub fn robots_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots")
}

/// The robots folder of example-robot-data 6.0.0 (PyPI), for the cross-checks and benchmarks on
/// robots ikseed did not write: `$IKSEED_EXAMPLE_ROBOT_DATA`, else `data/your-robot/erd` (the
/// link `docs/your-robot.md` makes), else the venvs that `.ci/run`'s guide (`/tmp/erd`) and the
/// peers' setup (`/tmp/peers/venv`) make. `None` when none is there (the callers say they skip).
pub fn example_robot_data() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("IKSEED_EXAMPLE_ROBOT_DATA") {
        return Some(PathBuf::from(dir)).filter(|d| d.is_dir());
    }
    let linked = robots_dir().join("../your-robot/erd");
    if linked.is_dir() {
        return Some(linked);
    }
    let mut libs: Vec<PathBuf> = ["/tmp/erd/lib", "/tmp/peers/venv/lib"]
        .iter()
        .filter_map(|l| std::fs::read_dir(l).ok())
        .flat_map(|d| d.filter_map(|e| Some(e.ok()?.path())))
        .collect();
    libs.sort();
    libs.into_iter().map(|p| p.join("site-packages/cmeel.prefix/share/example-robot-data/robots")).find(|d| d.is_dir())
}

/// The bundled Seednoid URDF's path.
pub fn seednoid_path() -> PathBuf {
    robots_dir().join("seednoid/seednoid.urdf")
}

/// The bundled Panda URDF's path.
pub fn panda_path() -> PathBuf {
    robots_dir().join("panda/panda.urdf")
}

/// The bundled Seednoid (with its virtual base, written in the URDF).
pub fn seednoid() -> Model {
    Model::from_urdf_file(seednoid_path(), &LoadOptions::default()).expect("the bundled Seednoid loads")
}

/// The bundled Panda.
pub fn panda() -> Model {
    Model::from_urdf_file(panda_path(), &LoadOptions::default()).expect("the bundled Panda loads")
}

/// Uniform configurations inside the limits of `model` (unbounded variables in [-pi, pi] or
/// [-1, 1] m).
pub fn configuration(model: &Model) -> impl Strategy<Value = Vec<f64>> + use<> {
    let ranges: Vec<(f64, f64)> = model.variables().iter().map(|v| model.sampling_range(v)).collect();
    ranges.into_iter().map(|(lo, hi)| if hi > lo { (lo..=hi).boxed() } else { Just(lo).boxed() }).collect::<Vec<_>>()
}

/// Configurations strictly inside the limits, at least `margin` (rad or m) from every bound
/// where the range allows it: for finite differences that must not cross a limit.
pub fn configuration_with_margin(model: &Model, margin: f64) -> impl Strategy<Value = Vec<f64>> + use<> {
    let ranges: Vec<(f64, f64)> = model
        .variables()
        .iter()
        .map(|v| {
            let (lo, hi) = model.sampling_range(v);
            if hi - lo > 2.0 * margin { (lo + margin, hi - margin) } else { (0.5 * (lo + hi), 0.5 * (lo + hi)) }
        })
        .collect();
    ranges.into_iter().map(|(lo, hi)| if hi > lo { (lo..=hi).boxed() } else { Just(lo).boxed() }).collect::<Vec<_>>()
}
