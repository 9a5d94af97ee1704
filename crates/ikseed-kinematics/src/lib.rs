#![doc = include_str!("../README.md")]

pub mod chain;
pub mod error;
pub mod fk;
pub mod geometry;
pub mod lifter;
pub mod math;
pub mod model;
#[cfg(feature = "proptest")]
pub mod testing;
pub mod wrist;

pub use chain::{Chain, ChainPrefix, JacobianFrame, VarSubset};
pub use error::ModelError;
pub use fk::FkBuffer;
pub use geometry::{Geometry, Shape};
pub use glam;
pub use lifter::Lifter;
pub use model::{
    Joint, JointId, JointKind, Link, LinkId, LoadOptions, Mimic, Model, VarId, VarKind, Variable, VirtualBase,
};
pub use wrist::{PreparedHand, SphericalWrist, WristLimits, WristSolutions};
