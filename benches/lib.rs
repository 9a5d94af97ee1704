#![doc = include_str!("README.md")]

use std::path::PathBuf;
use std::time::Duration;

use criterion::Criterion;
use ikseed_kinematics::{LoadOptions, Model};
use rand::{Rng, SeedableRng};

/// The workspace's `data/` folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("data")
}

pub use ikseed_kinematics::testing::example_robot_data;

/// The robots of `data/your-robot` (example-robot-data 6.0.0): PR2, TALOS and TIAGo++ with
/// spherical wrists, the UR5 and the xArm7 as pose maps on a virtual base.
pub const YOUR_ROBOTS: [&str; 5] = ["pr2", "talos", "tiago", "ur5", "xarm7"];

/// `data/your-robot` with its `erd` link to [`example_robot_data`]: the folder itself when the
/// link is there, else a copy in `dir` with the link made. `None` when the package is absent.
pub fn your_robot_dir(dir: &std::path::Path) -> Option<PathBuf> {
    let erd = example_robot_data()?;
    let ours = data_dir().join("your-robot");
    if ours.join("erd").is_dir() {
        return Some(ours);
    }
    for robot in YOUR_ROBOTS {
        std::fs::create_dir_all(dir.join(robot)).ok()?;
        for f in std::fs::read_dir(ours.join(robot)).ok()?.flatten() {
            std::fs::copy(f.path(), dir.join(robot).join(f.file_name())).ok()?;
        }
    }
    #[cfg(unix)]
    std::os::unix::fs::symlink(&erd, dir.join("erd")).ok()?;
    Some(dir.to_path_buf())
}

/// The bundled Seednoid.
pub fn seednoid() -> Model {
    Model::from_urdf_file(data_dir().join("robots/seednoid/seednoid.urdf"), &LoadOptions::default()).expect("Seednoid")
}

/// The bundled Panda.
pub fn panda() -> Model {
    Model::from_urdf_file(data_dir().join("robots/panda/panda.urdf"), &LoadOptions::default()).expect("Panda")
}

/// `n` uniform random configurations inside the limits (seeded, so every run measures the same).
pub fn random_configurations(model: &Model, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut unit = vec![0.0; model.num_variables()];
    (0..n)
        .map(|_| {
            for u in unit.iter_mut() {
                *u = rng.random::<f64>();
            }
            let mut q = model.zero_configuration();
            model.configuration_from_unit(&unit, &mut q);
            q
        })
        .collect()
}

/// Criterion tuned for this shared 2-core machine: short but stable runs.
pub fn criterion() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(50)
        .configure_from_args()
}
