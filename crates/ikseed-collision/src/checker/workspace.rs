//! The per-thread scratch space of the queries ([`CollisionWorkspace`]): link poses, shape
//! poses computed on demand, bounding-sphere centres, cluster boxes and candidate lists.

use glam::{DAffine3, DVec3};
use ikseed_kinematics::FkBuffer;

use super::{BodyPair, CollisionChecker, Shared};

impl CollisionChecker {
    /// A workspace for the queries of this checker (and of the checkers restricted from it).
    /// Make one per thread and reuse it.
    pub fn workspace(&self) -> CollisionWorkspace {
        let n = self.shared.robot.len();
        let candidates = self.pairs.len() + n * self.shared.env.len();
        CollisionWorkspace {
            id: self.shared.id,
            fk: self.model.fk_buffer(),
            pose: vec![DAffine3::IDENTITY; n],
            pose_generation: vec![0; n],
            cluster: vec![(DVec3::ZERO, DVec3::ZERO); self.shared.clusters],
            generation: 0,
            centre: vec![DVec3::ZERO; n],
            candidates: Vec::with_capacity(candidates),
            hits: Vec::with_capacity(self.link_pairs.len() + n * self.shared.env.len()),
            stack: vec![0; self.shared.bvh.stack_size().max(1)],
        }
    }
}

/// Per-thread scratch space of a [`CollisionChecker`]: link poses, shape poses and the
/// candidate lists of the queries. Made by [`CollisionChecker::workspace`].
#[derive(Clone, Debug)]
pub struct CollisionWorkspace {
    pub(super) id: u64,
    pub(super) fk: FkBuffer,
    /// Shape core poses, valid where `pose_generation` equals `generation`.
    pub(super) pose: Vec<DAffine3>,
    pub(super) pose_generation: Vec<u64>,
    /// Counts the queries, so that a pose computed for an older query is recomputed.
    pub(super) generation: u64,
    pub(super) centre: Vec<DVec3>,
    /// Each cluster's axis-aligned box (of its shapes' bounding spheres) for the current query.
    pub(super) cluster: Vec<(DVec3, DVec3)>,
    pub(super) candidates: Vec<(f64, u32)>,
    pub(super) hits: Vec<BodyPair>,
    pub(super) stack: Vec<u32>,
}

impl CollisionWorkspace {
    /// The core pose of robot shape `i` for the current query, computed on first use.
    #[inline]
    pub(super) fn pose_of(&mut self, s: &Shared, i: usize) -> DAffine3 {
        if self.pose_generation[i] != self.generation {
            self.pose[i] = *self.fk.link(s.robot_link[i]) * s.robot[i].local;
            self.pose_generation[i] = self.generation;
        }
        self.pose[i]
    }

    /// The link poses of the last query (forward kinematics of every link).
    pub fn link_poses(&self) -> &FkBuffer {
        &self.fk
    }
}
