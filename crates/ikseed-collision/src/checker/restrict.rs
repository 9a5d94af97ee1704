//! Restricting a checker: the checkers that share its shapes and check fewer pairs (those of
//! some moving links, or every self pair for the matrix generator), and the links that a set of
//! variables moves.

use std::sync::Arc;

use ikseed_kinematics::{LinkId, Model, VarId};

use crate::acm::AllowedCollisionMatrix;

use super::compile::make_blocks;
use super::{CheckerOptions, CollisionChecker, ShapePair};

impl CollisionChecker {
    /// A checker of the same shapes that checks every non-adjacent self pair and no environment
    /// pair (the matrix generator's view).
    pub(crate) fn unrestricted(&self, options: CheckerOptions) -> CollisionChecker {
        Self::with_matrix(self.model.clone(), self.shared.clone(), &AllowedCollisionMatrix::new(), false, options)
            .expect("an empty matrix names nothing")
    }

    /// A checker that only checks pairs in which at least one link is in `links`: for a motion
    /// that moves only those links, the other pairs cannot change. It shares this checker's
    /// shapes (and its workspaces).
    pub fn restricted_to(&self, links: &[LinkId]) -> CollisionChecker {
        let mut keep = vec![false; self.model.links().len()];
        for l in links {
            if let Some(k) = keep.get_mut(l.index()) {
                *k = true;
            }
        }
        let s = &self.shared;
        let pairs: Vec<ShapePair> = self
            .pairs
            .iter()
            .copied()
            .filter(|p| keep[s.robot_link[p.a as usize].index()] || keep[s.robot_link[p.b as usize].index()])
            .collect();
        let env_active = self.env_active.iter().enumerate().map(|(i, &a)| a && keep[s.robot_link[i].index()]).collect();
        CollisionChecker {
            model: self.model.clone(),
            shared: self.shared.clone(),
            link_pairs: self.link_pairs.clone(),
            blocks: Arc::new(make_blocks(&pairs, &s.shape_cluster)),
            pairs: Arc::new(pairs),
            env_active: Arc::new(env_active),
            env_allowed: self.env_allowed.clone(),
            options: self.options.clone(),
        }
    }

    /// A checker restricted to the links that `vars` move ([`moving_links`]).
    pub fn restricted_to_variables(&self, vars: &[VarId]) -> CollisionChecker {
        self.restricted_to(&moving_links(&self.model, vars))
    }
}

/// The links whose pose in the root frame changes when any of `vars` changes: the links below
/// any joint that owns one of the variables or mimics a joint that does. Sorted by id.
pub fn moving_links(model: &Model, vars: &[VarId]) -> Vec<LinkId> {
    let moves_joint = |j: &ikseed_kinematics::Joint| {
        let owner = match j.mimic {
            Some(m) => model.joint(m.source),
            None => j,
        };
        owner.variables.iter().any(|v| vars.contains(v))
    };
    let ids = crate::link_ids(model);
    let mut out: Vec<LinkId> = ids
        .iter()
        .copied()
        .filter(|&l| {
            let mut cur = Some(l);
            while let Some(c) = cur {
                let link = model.link(c);
                if let Some(j) = link.parent_joint
                    && moves_joint(model.joint(j))
                {
                    return true;
                }
                cur = link.parent;
            }
            false
        })
        .collect();
    out.sort();
    out
}
