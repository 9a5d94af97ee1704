//! The compiled scenario's plan: the arms with their providers, the seeded steps and their
//! targets (frames, goodness, bound), and the decoding of a gene into the trunk state of a step.

use glam::DAffine3;
use ikseed_goodness::GoodnessEvaluator;
use ikseed_ik::{IkSolver, Target};
use ikseed_kinematics::{Chain, LinkId, VarId};
use ikseed_reach::ArmInitialGuessProvider;

use super::SeedGenerator;
use crate::bound::BoundPlan;

/// A target compiled against the robot.
#[derive(Debug)]
pub(super) struct TargetPlan {
    pub(super) arm: usize,
    /// Targets of one class (same arm, goodness tip and online variables) with the same trunk
    /// state and hand pose have the same candidate list, goodness included.
    pub(super) list_class: usize,
    /// The hand link's pose demanded by the target, in the world frame.
    pub(super) hand_world: DAffine3,
    /// Goodness of this target over its online variables.
    pub(super) goodness: GoodnessEvaluator,
    /// The arm's state variables, in provider order.
    pub(super) arm_vars: Vec<VarId>,
    /// The arm's name.
    pub(super) name: String,
    /// The goodness bound that lets a search with a cutoff skip samples before their wrist is
    /// solved (`None` when the measure has no bound or the online variables are not of the kinds
    /// it handles).
    pub(super) bound: Option<BoundPlan>,
    /// The target's weight: its value in the fitness is the weight times its goodness.
    pub(super) weight: f64,
    /// The link IK puts on the target (the hand or grasp link) and the target's pose for it,
    /// in the world frame.
    pub(super) tip: LinkId,
    pub(super) target: DAffine3,
}

/// A seeded step.
#[derive(Debug)]
pub(super) struct StepPlan {
    /// The step's index in the scenario.
    pub(super) index: usize,
    /// The index of this step's first target in the global target order (of the scratch buffers).
    pub(super) first: usize,
    pub(super) name: String,
    pub(super) targets: Vec<TargetPlan>,
    /// The variables IK moves online in this step, sorted.
    pub(super) online: Vec<VarId>,
}

/// The robust fitness's checks of a seeded step: its local IK and the perturbed copies of its
/// targets, each at the fractions `1/L, ..., L/L` of its offset (`copies[c][l - 1]`: one target
/// per tip, in target order, at level `l` of [`MARGIN_LEVELS`]).
#[derive(Debug)]
pub(super) struct RobustStep {
    pub(super) solver: IkSolver,
    pub(super) copies: Vec<Vec<Vec<Target>>>,
}

/// The levels of the robust fitness's reach margin: a copy's offset is tried at `l / L` of it
/// for `l = L, L - 1, ..., 1`.
pub(super) const MARGIN_LEVELS: usize = 4;

/// An arm with its provider.
#[derive(Debug)]
pub(super) struct ArmSlot {
    pub(super) name: String,
    pub(super) provider: ArmInitialGuessProvider,
    /// World -> arm base.
    pub(super) base_chain: Chain,
    /// The provider's query radius (m): the scenario's `map.radius`, or `map.pose_radius` for a
    /// pose-map arm.
    pub(super) radius: f64,
    /// Whether CMA-ES's coarse search shrinks its radius (a spherical-wrist arm; a pose map's
    /// samples are too sparse: within half its radius most targets lose every candidate).
    pub(super) coarse: bool,
}

impl SeedGenerator {
    /// Writes the trunk state of seeded step `step` for gene `genes` into `q` (which starts from
    /// the rest state). Returns false when the lifter coupling has no solution.
    pub(super) fn decode(&self, genes: &[f64], step: usize, q: &mut [f64]) -> bool {
        q.copy_from_slice(&self.rest);
        for (g, slot) in genes.iter().zip(&self.genes) {
            if slot.step.is_none_or(|s| s == step) {
                q[slot.var.index()] = *g;
            }
        }
        if let Some((lifter, x0)) = &self.lifter {
            let a = q[lifter.ankle().index()];
            let Some(k) = lifter.knee_for_x(a, *x0) else { return false };
            let kv = self.model.variable(lifter.knee());
            if k < kv.lower - 1e-12 || k > kv.upper + 1e-12 {
                return false;
            }
            q[lifter.knee().index()] = k.clamp(kv.lower, kv.upper);
        }
        true
    }

    /// Target `g` in the global target order.
    pub(super) fn target(&self, g: usize) -> &TargetPlan {
        let k = self.steps.partition_point(|p| p.first + p.targets.len() <= g);
        &self.steps[k].targets[g - self.steps[k].first]
    }

    /// Puts the arm variables of a target back to rest.
    pub(super) fn rest_arm(&self, target: &TargetPlan, q: &mut [f64]) {
        for v in &target.arm_vars {
            q[v.index()] = self.rest[v.index()];
        }
    }
}

/// Row `c` of a flat buffer of rows of `width` values.
pub(super) fn row(flat: &[f64], width: usize, c: u32) -> &[f64] {
    let c = c as usize;
    &flat[c * width..(c + 1) * width]
}

/// Writes `values` into the variables `vars` of `q`.
pub(super) fn apply(q: &mut [f64], vars: &[VarId], values: &[f64]) {
    for (v, x) in vars.iter().zip(values) {
        q[v.index()] = *x;
    }
}

/// The fitness of a gene with `failed` of its `targets` targets without a collision-free
/// candidate: minus their share, in [-1, 0), so that the GA climbs toward feasible genes.
pub(super) fn infeasible(failed: usize, targets: usize) -> f64 {
    -(failed as f64) / targets as f64
}

/// The robust fitness of a gene that reaches every target (`paper > 0`) with reach margin
/// `level` of [`MARGIN_LEVELS`] (below the top: some copy is reached, with every joint off its
/// limits, only at a smaller fraction of its offset, or not at all): in the tier `[-(L - level)
/// W, -(L - level - 1) W)` of width `W = COPY_FAILURE_SCALE / L`, ordered by the paper fitness
/// within it (`paper / (1 + paper)`, below 1). So a larger margin always ranks higher, and every
/// such gene ranks below a gene with the full margin (positive) and above a gene without a
/// candidate for some target (its paper fitness minus [`COPY_FAILURE_SCALE`]).
pub(super) fn short_margin(level: usize, paper: f64) -> f64 {
    let width = COPY_FAILURE_SCALE / MARGIN_LEVELS as f64;
    -((MARGIN_LEVELS - level) as f64) * width + width * (paper / (1.0 + paper)) * (1.0 - 1e-9)
}

/// See [`short_margin`].
pub(super) const COPY_FAILURE_SCALE: f64 = 1e-3;
