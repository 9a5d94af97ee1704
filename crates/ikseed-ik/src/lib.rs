#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod batch;
mod config;
mod error;
pub mod linalg;
mod solver;

pub use batch::{IkJob, IkSolution};
pub use config::{Bounds, Damping, IkConfig, IkTip, Target};
pub use error::IkError;
/// The rayon that [`IkSolver::solve_batch`] runs on, so that callers can choose the pool size
/// (`ikseed_ik::rayon::ThreadPoolBuilder::new().num_threads(n).build()?.install(...)`) without
/// depending on rayon themselves.
pub use rayon;
pub use solver::{IkReport, IkSolver, IkStatus, IkWorkspace};
