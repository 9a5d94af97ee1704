//! Shared helpers of the ikseed benchmarks: the bundled robots, seeded random configurations and
//! the criterion settings every layer uses.

use std::path::PathBuf;
use std::time::Duration;

use criterion::Criterion;
use ikseed_kinematics::{LoadOptions, Model};
use rand::{Rng, SeedableRng};

/// The workspace's `data/` folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("data")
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
