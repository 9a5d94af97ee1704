#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
mod evaluator;
mod gram;
mod linalg;
mod measure;

pub use error::GoodnessError;
pub use evaluator::GoodnessEvaluator;
pub use gram::{Gram6, GramColumns};
pub use measure::{GoodnessParams, GoodnessWorkspace, Measure, limit_distance};
