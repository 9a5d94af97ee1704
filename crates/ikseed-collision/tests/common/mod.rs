//! Shared helpers of the collision tests: the bundled Seednoid with its automatic matrix, the
//! table of the benchmarks, named configurations.

#![allow(dead_code)]

use std::sync::{Arc, OnceLock};

use ikseed_collision::{AcmOptions, AllowedCollisionMatrix, CollisionChecker, Environment, GeneratedAcm, generate_acm};
use ikseed_kinematics::Model;
use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::testing::seednoid;

/// The bundled Seednoid, shared.
pub fn model() -> Arc<Model> {
    static M: OnceLock<Arc<Model>> = OnceLock::new();
    M.get_or_init(|| Arc::new(seednoid())).clone()
}

/// The automatic matrix of the Seednoid (20 000 samples, seed 0), generated once per test binary.
pub fn generated() -> &'static GeneratedAcm {
    static G: OnceLock<GeneratedAcm> = OnceLock::new();
    G.get_or_init(|| {
        let robot = CollisionChecker::builder(model()).build().expect("Seednoid shapes");
        generate_acm(&robot, &AcmOptions { samples: 20_000, ..AcmOptions::default() }, &|_| {}).expect("matrix")
    })
}

/// The automatic matrix.
pub fn acm() -> AllowedCollisionMatrix {
    generated().matrix.clone()
}

/// A table top 1.2 m wide (y), 0.8 m deep (x), 0.04 m thick, its surface 0.7 m high and its front
/// edge 0.30 m in front of `base_link`.
pub fn table() -> Environment {
    let mut env = Environment::new();
    env.add_box("table", DVec3::new(0.8, 1.2, 0.04), DAffine3::from_translation(DVec3::new(0.70, 0.0, 0.68)));
    env
}

/// The Seednoid checker with the automatic matrix, and optionally the table.
pub fn checker(with_table: bool) -> CollisionChecker {
    let b = CollisionChecker::builder(model()).allowed(acm());
    let b = if with_table { b.environment(table()) } else { b };
    b.build().expect("checker")
}

/// A configuration from the zero configuration and `(variable, degrees)` pairs.
pub fn config_deg(named: &[(&str, f64)]) -> Vec<f64> {
    let m = model();
    m.configuration_from_named(&m.zero_configuration(), named.iter().map(|(n, d)| (*n, d.to_radians())))
        .expect("variables of the Seednoid")
}

/// The reset pose of KINEMATICS.md section 4.
pub fn reset_pose() -> Vec<f64> {
    config_deg(&[
        ("r_shoulder_p_joint", -14.0),
        ("r_shoulder_r_joint", -1.5),
        ("r_shoulder_y_joint", -17.0),
        ("r_elbow_joint", -135.0),
        ("l_shoulder_p_joint", -14.0),
        ("l_shoulder_r_joint", 1.5),
        ("l_shoulder_y_joint", 17.0),
        ("l_elbow_joint", -135.0),
        ("neck_p_joint", 25.0),
        ("ankle_joint", 30.0),
        ("knee_joint", -30.0),
    ])
}

/// Names of the colliding pairs, each sorted, in checker order.
pub fn pair_names(checker: &CollisionChecker, q: &[f64]) -> Vec<(String, String)> {
    let mut ws = checker.workspace();
    checker
        .colliding_pairs(q, &mut ws)
        .expect("valid configuration")
        .iter()
        .map(|p| (checker.body_name(p.first).to_string(), checker.body_name(p.second).to_string()))
        .collect()
}
