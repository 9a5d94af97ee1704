#![doc = include_str!("../README.md")]

pub mod acm;
mod bvh;
pub mod checker;
pub mod env;
pub mod error;
pub mod generate;
pub mod hull;
pub mod mesh;
mod narrow;
pub mod shape;

pub use acm::{AllowedCollisionMatrix, Entry, Reason, adjacent_links};
pub use checker::{
    Body, BodyPair, CheckerBuilder, CheckerOptions, CollisionChecker, CollisionWorkspace, ObjectId, Proximity,
    moving_links,
};
pub use env::{EnvObject, Environment};
pub use error::CollisionError;
pub use generate::{
    AcmOptions, DEFAULT_ACM_SAMPLES, GeneratedAcm, PairStatistics, default_configuration, generate_acm,
};
pub use mesh::MeshLoader;
pub use shape::CollisionShape;

use ikseed_kinematics::{LinkId, Model};

/// The id of every link, indexed by [`LinkId::index`] (the root's and each joint's child's).
pub(crate) fn link_ids(model: &Model) -> Vec<LinkId> {
    let mut ids = vec![model.root(); model.links().len()];
    for j in model.joints() {
        ids[j.child.index()] = j.child;
    }
    ids
}
