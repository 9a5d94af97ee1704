#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod cmaes;
mod config;
mod engine;
mod error;
mod operators;

pub use cmaes::{Cmaes, CmaesConfig};
pub use config::{Crossover, GaConfig, Mutation, MutationGenes, Selection};
pub use engine::{Ga, GaResult, GenerationReport, StopReason};
pub use error::GaError;
/// The rayon this crate evaluates fitness on, so that callers can run it on a pool of their
/// chosen size (`ikseed_ga::rayon::ThreadPoolBuilder::new().num_threads(n).build()?.install(...)`)
/// without depending on rayon themselves.
pub use rayon;
