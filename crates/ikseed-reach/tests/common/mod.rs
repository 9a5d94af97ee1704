//! Shared fixtures of the integration tests: the bundled Seednoid, its right arm, and maps built
//! once per test binary into a temporary directory.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ikseed_kinematics::Model;
use ikseed_kinematics::testing::{robots_dir, seednoid};
use ikseed_reach::{Arm, ArmsFile, BuildOptions, MapBuilder};

/// The bundled Seednoid's arms file.
pub fn arms_path() -> PathBuf {
    robots_dir().join("seednoid/arms.toml")
}

/// The Seednoid, loaded once.
pub fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(seednoid)
}

/// A Seednoid arm resolved against the bundled model.
pub fn arm(name: &str) -> Arm {
    let arms = ArmsFile::read(arms_path()).expect("the bundled arms file reads");
    Arm::new(model(), arms.arm(name).expect("bundled arm")).expect("the bundled arm resolves")
}

/// Options with the given step in degrees and 5 cm cells.
pub fn options(step_deg: f64) -> BuildOptions {
    BuildOptions { step_rad: step_deg.to_radians(), ..BuildOptions::default() }
}

/// A directory that lives as long as the test binary.
pub fn scratch() -> &'static Path {
    static D: OnceLock<tempfile::TempDir> = OnceLock::new();
    D.get_or_init(|| tempfile::tempdir().expect("a temporary directory")).path()
}

/// Builds the right arm's map at `step_deg` into the scratch directory (once per step).
pub fn right_map(step_deg: f64) -> PathBuf {
    static BUILT: OnceLock<std::sync::Mutex<Vec<(u64, PathBuf)>>> = OnceLock::new();
    let built = BUILT.get_or_init(Default::default);
    let mut built = built.lock().unwrap();
    if let Some((_, p)) = built.iter().find(|(s, _)| *s == step_deg.to_bits()) {
        return p.clone();
    }
    let path = scratch().join(format!("right-{step_deg}.map"));
    MapBuilder::new(&arm("right"), &options(step_deg)).unwrap().build(&path, &|_| {}).unwrap();
    built.push((step_deg.to_bits(), path.clone()));
    path
}
