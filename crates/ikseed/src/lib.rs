#![doc = include_str!("../README.md")]

/// Self and environment collision checking (`ikseed-collision`).
pub use ikseed_collision as collision;
/// Checked file input and atomic output (`ikseed-fs`).
pub use ikseed_fs as fs;
/// The generic genetic algorithm (`ikseed-ga`).
pub use ikseed_ga as ga;
/// Goodness and other manipulability measures (`ikseed-goodness`).
pub use ikseed_goodness as goodness;
/// Numerical IK from a seed (`ikseed-ik`).
pub use ikseed_ik as ik;
/// Robot models, FK, Jacobians and analytic sub-solvers (`ikseed-kinematics`).
pub use ikseed_kinematics as kinematics;
/// Reachability maps and the arm-initial-guess provider (`ikseed-reach`).
pub use ikseed_reach as reach;
/// Pictures of bodies and frames: SVG, binary glTF and scene JSON (`ikseed-viz`).
pub use ikseed_viz as viz;

mod bound;
pub mod eval;
pub mod generator;
pub mod output;
pub mod plot;
pub mod scenario;
pub mod view;

pub use generator::{GeneratorOptions, SeedError, SeedGenerator, SeedRun, Seeds};
pub use scenario::{CmaesSpec, CopySet, FitnessKind, FitnessSpec, Optimizer, Scenario, ScenarioError};
