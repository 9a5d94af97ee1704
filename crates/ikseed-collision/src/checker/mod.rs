//! The collision checker: compiled robot and environment shapes, the pairs to check, and the
//! queries (in collision?, all colliding pairs, minimum distance) for a robot configuration.
//!
//! The checker is immutable and `Sync`; each thread owns a [`CollisionWorkspace`]. A query
//! computes the forward kinematics of every link into the workspace, places each shape's
//! bounding sphere, culls every pair whose spheres are apart (self pairs from a precomputed list,
//! environment objects through a static bounding-volume hierarchy), and runs the exact narrow
//! phase only on the pairs that remain. Nothing allocates after the workspace is made.
//!
//! This module holds the public types and the checker's accessors; `compile` builds a checker
//! ([`CheckerBuilder`]), `restrict` derives the checkers that check fewer pairs, `query` runs the
//! queries and `workspace` holds the per-thread [`CollisionWorkspace`].

mod compile;
mod query;
mod restrict;
mod workspace;

use std::sync::Arc;

use glam::{DAffine3, DVec3};
use ikseed_kinematics::{LinkId, Model};

use crate::bvh::{Aabb, Bvh};
use crate::shape::CollisionShape;

pub use compile::CheckerBuilder;
pub use restrict::moving_links;
pub use workspace::CollisionWorkspace;

/// The index of an environment object in a [`CollisionChecker`] (the order of the
/// [`Environment`](crate::env::Environment) it was built with).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectId(pub(crate) u32);

impl ObjectId {
    /// The index as a `usize`.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A thing that can collide: a robot link or an environment object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    /// A link of the robot.
    Link(LinkId),
    /// An environment object.
    Object(ObjectId),
}

/// Two bodies that collide (or are closest). For a self pair both are links, the smaller id
/// first; for an environment pair `first` is the link and `second` the object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BodyPair {
    /// The first body.
    pub first: Body,
    /// The second body.
    pub second: Body,
}

/// The result of a minimum-distance query: the closest pair of bodies and how far apart they are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proximity {
    /// The distance in metres; 0 when the pair touches or overlaps.
    pub distance: f64,
    /// The closest pair.
    pub pair: BodyPair,
    /// The closest points on the first and the second body (root frame) when they are apart;
    /// `None` when they touch or overlap.
    pub points: Option<[DVec3; 2]>,
}

/// Options of a [`CollisionChecker`].
#[derive(Clone, Debug, PartialEq)]
pub struct CheckerOptions {
    /// Pairs closer than this (m) count as colliding in [`CollisionChecker::in_collision`] and
    /// [`CollisionChecker::colliding_pairs`] (a safety padding); 0 means touching or overlapping.
    /// Distances are reported unpadded.
    pub margin: f64,
}

impl Default for CheckerOptions {
    fn default() -> Self {
        CheckerOptions { margin: 0.0 }
    }
}

/// A pair of robot shapes to check, and the link pair it belongs to.
#[derive(Clone, Copy, Debug)]
struct ShapePair {
    a: u32,
    b: u32,
    link_pair: u32,
    /// The squared sum of the two bounding radii and the margin: the sphere test's threshold.
    reach2: f64,
}

/// What a checker and the checkers restricted from it share: the compiled shapes.
#[derive(Debug)]
struct Shared {
    id: u64,
    /// Robot shapes, grouped by link in link order.
    robot: Vec<CollisionShape>,
    /// The link of each robot shape.
    robot_link: Vec<LinkId>,
    /// Environment shapes (one per object), in the root frame.
    env: Vec<CollisionShape>,
    env_names: Vec<String>,
    /// Each environment shape's pose (its compiled core frame) in the root frame.
    env_pose: Vec<DAffine3>,
    /// Each environment shape's axis-aligned box in the root frame.
    env_box: Vec<Aabb>,
    bvh: Bvh,
    /// The cluster of each robot shape: kinematically close links grouped (see
    /// `compile::clusters_of_links`), so that whole blocks of pairs are culled by one box test.
    shape_cluster: Vec<u16>,
    /// The number of clusters.
    clusters: usize,
}

/// A run of shape pairs whose shapes belong to clusters `ca` and `cb`.
#[derive(Clone, Copy, Debug)]
struct Block {
    ca: u16,
    cb: u16,
    start: u32,
    end: u32,
}

/// Checks a robot against itself and its environment. Immutable and `Sync`: share one between
/// threads and give each thread a [`CollisionWorkspace`] from [`CollisionChecker::workspace`].
///
/// Which pairs are checked: every pair of links that both have geometry, except adjacent links
/// ([`adjacent_links`](crate::acm::adjacent_links)) and pairs the
/// [`AllowedCollisionMatrix`](crate::acm::AllowedCollisionMatrix) allows; and every link with
/// geometry against every environment object, except pairs the matrix allows. Environment objects
/// are not checked against each other.
#[derive(Clone, Debug)]
pub struct CollisionChecker {
    model: Arc<Model>,
    shared: Arc<Shared>,
    link_pairs: Arc<Vec<(LinkId, LinkId)>>,
    pairs: Arc<Vec<ShapePair>>,
    /// `pairs` in runs of one cluster pair.
    blocks: Arc<Vec<Block>>,
    /// For each robot shape, whether it is checked against the environment at all.
    env_active: Arc<Vec<bool>>,
    /// `robot shape * num objects + object`: true when that pair is allowed (skipped).
    env_allowed: Arc<Vec<bool>>,
    options: CheckerOptions,
}

impl CollisionChecker {
    /// The robot model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The options.
    pub fn options(&self) -> &CheckerOptions {
        &self.options
    }

    /// The compiled shapes of a link, in `<collision>` order (empty for a link without geometry).
    pub fn link_shapes(&self, link: LinkId) -> &[CollisionShape] {
        let s = &self.shared;
        let start = s.robot_link.partition_point(|l| *l < link);
        let end = s.robot_link.partition_point(|l| *l <= link);
        &s.robot[start..end]
    }

    /// The number of environment objects.
    pub fn num_objects(&self) -> usize {
        self.shared.env.len()
    }

    /// The environment objects: their ids and names, in order.
    pub fn objects(&self) -> impl ExactSizeIterator<Item = (ObjectId, &str)> + '_ {
        self.shared.env_names.iter().enumerate().map(|(i, n)| (ObjectId(i as u32), n.as_str()))
    }

    /// An environment object by name.
    pub fn object_id(&self, name: &str) -> Option<ObjectId> {
        self.shared.env_names.iter().position(|n| n == name).map(|i| ObjectId(i as u32))
    }

    /// The compiled shape of an environment object (in the root frame).
    pub fn object_shape(&self, object: ObjectId) -> &CollisionShape {
        &self.shared.env[object.index()]
    }

    /// The name of a link or object.
    pub fn body_name(&self, body: Body) -> &str {
        match body {
            Body::Link(l) => &self.model.link(l).name,
            Body::Object(o) => &self.shared.env_names[o.index()],
        }
    }

    /// The link pairs this checker checks (smaller id first), in the order queries visit them.
    pub fn checked_link_pairs(&self) -> &[(LinkId, LinkId)] {
        &self.link_pairs
    }

    /// The number of shape pairs checked against each other within the robot.
    pub fn num_shape_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// True when the link and the object are checked against each other.
    pub fn checks_object(&self, link: LinkId, object: ObjectId) -> bool {
        let s = &self.shared;
        let n_env = s.env.len();
        let range = self.link_shape_range(link);
        range.into_iter().any(|i| self.env_active[i] && !self.env_allowed[i * n_env + object.index()])
    }

    fn link_shape_range(&self, link: LinkId) -> std::ops::Range<usize> {
        let s = &self.shared;
        s.robot_link.partition_point(|l| *l < link)..s.robot_link.partition_point(|l| *l <= link)
    }
}
