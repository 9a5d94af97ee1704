//! The candidate verifier: whether a candidate counts. A candidate counts when it is free of
//! collisions (self and environment, with the scenario's margin) and, when the scenario checks
//! it, the exact target is reachable from it by a short local IK over its arm's joints (the map
//! radius also admits samples whose target needs joints beyond their limits). A collision query
//! that fails counts as a collision: a candidate is never accepted on an error.

use glam::DAffine3;
use ikseed_collision::{CollisionChecker, CollisionWorkspace};
use ikseed_ik::{IkConfig, IkSolver, IkTip, IkWorkspace, Target};
use ikseed_kinematics::{Chain, LinkId, Model, VarId, VarSubset};

use crate::scenario::Scenario;

/// The verifier's settings, from the scenario's `[map]` table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerifierConfig {
    /// Whether the exact target must be reachable from a candidate (`map.verify_reach`).
    pub reach: bool,
    /// The local IK's iteration budget (`map.verify_iterations`).
    pub iterations: u32,
    /// The local IK stops when this many iterations in a row gain nothing.
    pub stall_iterations: u32,
}

impl Default for VerifierConfig {
    fn default() -> Self {
        VerifierConfig { reach: true, iterations: 25, stall_iterations: 8 }
    }
}

impl VerifierConfig {
    /// The settings of a scenario.
    pub fn from_scenario(scenario: &Scenario) -> VerifierConfig {
        VerifierConfig {
            reach: scenario.verify_reach,
            iterations: scenario.verify_iterations,
            ..VerifierConfig::default()
        }
    }

    /// The reach check of one target (`None` when the scenario does not check reach): the local
    /// IK over `arm_vars` on the chain from the arm's base link to `tip`, toward `target_world`.
    pub(super) fn reach_check(
        &self,
        model: &Model,
        base_chain: &Chain,
        tip: LinkId,
        arm_vars: &[VarId],
        target_world: DAffine3,
    ) -> Result<Option<ReachCheck>, ReachCheckError> {
        if !self.reach {
            return Ok(None);
        }
        let config = IkConfig {
            max_iterations: self.iterations,
            restarts: false,
            stop_on_stall: true,
            stall_iterations: self.stall_iterations,
            ..IkConfig::default()
        };
        let tip_chain = Chain::new(model, base_chain.tip(), tip).map_err(ReachCheckError::Model)?;
        let subset = VarSubset::new(model, arm_vars).map_err(ReachCheckError::Model)?;
        let solver = IkSolver::new(model, vec![IkTip::new(tip_chain)], subset, config).map_err(ReachCheckError::Ik)?;
        Ok(Some(ReachCheck { solver, base: base_chain.clone(), target_world }))
    }
}

/// Why a reach check could not be made.
#[derive(Debug)]
pub(super) enum ReachCheckError {
    Model(ikseed_kinematics::ModelError),
    Ik(ikseed_ik::IkError),
}

/// The reach check of one target.
#[derive(Debug)]
pub(super) struct ReachCheck {
    solver: IkSolver,
    /// World -> arm base: the trunk is held, so the target is posed in the arm's base frame once.
    base: Chain,
    /// The target frame in the world.
    target_world: DAffine3,
}

/// Checks candidates: the collision checker, its restriction to each arm's pairs, and every
/// target's reach check (in the global target order).
#[derive(Debug)]
pub(super) struct CandidateVerifier {
    config: VerifierConfig,
    checker: Option<CollisionChecker>,
    /// Per arm: the checker restricted to the pairs its joints move (`restricted_to_variables`),
    /// for a target searched alone: the other pairs do not change between its candidates.
    arm_checkers: Vec<Option<CollisionChecker>>,
    reach: Vec<Option<ReachCheck>>,
}

/// A verifier's per-thread scratch space.
#[derive(Debug)]
pub(super) struct VerifierScratch {
    collision: Option<CollisionWorkspace>,
    ik: Vec<Option<IkWorkspace>>,
    ik_out: Vec<f64>,
}

impl CandidateVerifier {
    /// A verifier from a checker (`None`: collisions are not checked), the state variables of
    /// every arm, and the reach checks of the targets.
    pub(super) fn new(
        config: VerifierConfig,
        checker: Option<CollisionChecker>,
        arm_variables: &[&[VarId]],
        reach: Vec<Option<ReachCheck>>,
    ) -> CandidateVerifier {
        let arm_checkers =
            arm_variables.iter().map(|vars| checker.as_ref().map(|c| c.restricted_to_variables(vars))).collect();
        CandidateVerifier { config, checker, arm_checkers, reach }
    }

    /// The settings.
    pub(super) fn config(&self) -> VerifierConfig {
        self.config
    }

    /// The collision checker, if collisions are checked.
    pub(super) fn checker(&self) -> Option<&CollisionChecker> {
        self.checker.as_ref()
    }

    /// Fresh scratch space; `q` is a state of the model (it sizes the IK's output).
    pub(super) fn scratch(&self, q: &[f64]) -> VerifierScratch {
        VerifierScratch {
            collision: self.checker.as_ref().map(|c| c.workspace()),
            ik: self.reach.iter().map(|r| r.as_ref().map(|r| r.solver.workspace())).collect(),
            ik_out: q.to_vec(),
        }
    }

    /// True when `q` is free of collisions (or they are not checked).
    pub(super) fn collision_free(&self, q: &[f64], ws: &mut VerifierScratch) -> bool {
        match (&self.checker, ws.collision.as_mut()) {
            (Some(c), Some(w)) => !c.in_collision(q, w).unwrap_or(true),
            _ => true,
        }
    }

    /// True when target `g`'s exact pose is reachable from `q` (or reach is not checked).
    pub(super) fn reaches(&self, g: usize, q: &[f64], ws: &mut VerifierScratch) -> bool {
        match (&self.reach[g], ws.ik[g].as_mut()) {
            (Some(r), Some(iws)) => {
                let target = Target::Pose(r.base.fk(q).inverse() * r.target_world);
                r.solver.solve(q, std::slice::from_ref(&target), iws, &mut ws.ik_out).is_ok_and(|r| r.converged())
            }
            _ => true,
        }
    }

    /// True when `q` is free of collisions and target `g` is reachable from it.
    pub(super) fn accepts(&self, g: usize, q: &[f64], ws: &mut VerifierScratch) -> bool {
        self.collision_free(q, ws) && self.reaches(g, q, ws)
    }

    /// The check of target `g` of arm `arm` searched alone (the other arms at rest): see
    /// [`AloneCheck`].
    pub(super) fn alone(&self, arm: usize, g: usize) -> AloneCheck<'_> {
        AloneCheck { verifier: self, arm: self.arm_checkers[arm].as_ref(), g, others_free: None }
    }

    /// Calls `pair` with the names of the bodies of every colliding pair of `q`; true when there
    /// is none (a failed query counts as a collision, with no pair).
    pub(super) fn collisions(&self, q: &[f64], ws: &mut VerifierScratch, mut pair: impl FnMut(&str, &str)) -> bool {
        match (&self.checker, ws.collision.as_mut()) {
            (Some(c), Some(w)) => match c.colliding_pairs(q, w) {
                Ok([]) => true,
                Ok(hits) => {
                    for h in hits {
                        pair(c.body_name(h.first), c.body_name(h.second));
                    }
                    false
                }
                Err(_) => false,
            },
            _ => true,
        }
    }
}

/// The check of the candidates of one target searched alone. Only its arm moves between them:
/// the pairs it moves are checked for each, the others (trunk, environment, the other arms at
/// rest) once, with the first candidate whose own pairs are free. A candidate is accepted iff it
/// would be by [`CandidateVerifier::accepts`].
pub(super) struct AloneCheck<'a> {
    verifier: &'a CandidateVerifier,
    arm: Option<&'a CollisionChecker>,
    g: usize,
    others_free: Option<bool>,
}

impl AloneCheck<'_> {
    /// True when candidate state `q` is free of collisions and its target is reachable from it.
    pub(super) fn accepts(&mut self, q: &[f64], ws: &mut VerifierScratch) -> bool {
        let v = self.verifier;
        let free = match (&v.checker, self.arm, ws.collision.as_mut()) {
            (Some(c), Some(a), Some(w)) => {
                self.others_free != Some(false)
                    && !a.in_collision(q, w).unwrap_or(true)
                    && *self.others_free.get_or_insert_with(|| !c.in_collision(q, w).unwrap_or(true))
            }
            _ => true,
        };
        free && v.reaches(self.g, q, ws)
    }
}
