//! How a map sample becomes a full arm state: the **arm completion**. The map samples some of an
//! arm's joints and indexes each sample by a point of the arm; a completion solves the rest for a
//! hand pose. The map build, the provider and the goodness bound reach it only through
//! [`Completion`]:
//! - [`Completion::SphericalWrist`] (the paper's): the map samples the joints up to the lower
//!   arm and indexes each sample by its wrist centre; the three wrist joints are solved
//!   analytically, both branches, inside the limits.
//! - [`Completion::PoseMap`], for any arm: the map samples *every* arm joint up to the hand link
//!   (at a coarse step) and indexes each sample by a point of the hand (the grasp link's origin
//!   when the arm has one); a query keeps the samples within a position radius and an angle of
//!   the target's hand pose, and [`PoseMap::complete`] moves each to the exact pose by a short
//!   local IK over the arm's joints, inside the limits.

use ikseed_ik::{IkConfig, IkSolver, IkTip, IkWorkspace, Target};
use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::{Chain, LinkId, Model, SphericalWrist, VarId, VarSubset};
use serde::{Deserialize, Serialize};

/// The completion an arms file asks for (`completion = "..."` in an `[[arm]]` table).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum CompletionKind {
    /// Three free wrist joints whose axes meet in a point, solved analytically (the paper's).
    #[default]
    SphericalWrist,
    /// Every arm joint sampled, samples indexed by their hand pose, each completed to the
    /// exact target by a local IK: for any arm.
    PoseMap,
}

impl CompletionKind {
    /// True for the default kind (an arms file may leave it out).
    pub fn is_default(&self) -> bool {
        *self == CompletionKind::default()
    }

    /// The default grid step of its maps (degrees): the paper's 2 degrees, a pose map's
    /// [`DEFAULT_POSE_STEP_DEG`].
    pub fn default_step_deg(&self) -> f64 {
        match self {
            CompletionKind::SphericalWrist => 2.0,
            CompletionKind::PoseMap => DEFAULT_POSE_STEP_DEG,
        }
    }

    /// The default query radius (m): the paper's 1 cm around the wrist centre, a pose map's
    /// [`DEFAULT_POSE_RADIUS`] around the grasp point.
    pub fn default_radius(&self) -> f64 {
        match self {
            CompletionKind::SphericalWrist => 0.01,
            CompletionKind::PoseMap => DEFAULT_POSE_RADIUS,
        }
    }

    /// Its name in arms files.
    pub fn name(&self) -> &'static str {
        match self {
            CompletionKind::SphericalWrist => "spherical-wrist",
            CompletionKind::PoseMap => "pose-map",
        }
    }
}

/// An arm's completion, resolved against the model.
#[derive(Clone, Debug)]
#[non_exhaustive]
// One per arm; the wrist is read for every candidate, so it stays inline rather than boxed.
#[allow(clippy::large_enum_variant)]
pub enum Completion {
    /// A spherical wrist: both branches of its analytic solution, inside the joint limits.
    SphericalWrist(SphericalWrist),
    /// A pose map: a local IK from each sample near the target.
    PoseMap(PoseMap),
}

impl Completion {
    /// The kind.
    pub fn kind(&self) -> CompletionKind {
        match self {
            Completion::SphericalWrist(_) => CompletionKind::SphericalWrist,
            Completion::PoseMap(_) => CompletionKind::PoseMap,
        }
    }

    /// The point the map indexes samples by, in the lower-arm link's frame (the wrist centre; for
    /// a pose map, whose lower-arm link is the hand link, the hand point).
    pub fn center_in_lower_arm(&self) -> DVec3 {
        match self {
            Completion::SphericalWrist(w) => w.center_in_lower_arm(),
            Completion::PoseMap(p) => p.point,
        }
    }

    /// The same point in the hand link's frame: where a hand pose puts it.
    pub fn center_in_hand(&self) -> DVec3 {
        match self {
            Completion::SphericalWrist(w) => w.center_in_hand(),
            Completion::PoseMap(p) => p.point,
        }
    }

    /// The spherical wrist, when the completion is one.
    pub fn spherical_wrist(&self) -> Option<&SphericalWrist> {
        match self {
            Completion::SphericalWrist(w) => Some(w),
            Completion::PoseMap(_) => None,
        }
    }

    /// The pose map's completion, when the completion is one.
    pub fn pose_map(&self) -> Option<&PoseMap> {
        match self {
            Completion::PoseMap(p) => Some(p),
            Completion::SphericalWrist(_) => None,
        }
    }
}

/// A pose map's default grid step (degrees): every joint of a seven-joint arm such as the Panda
/// at 30 degrees is about 7e6 samples, a 4 MB file built in a fraction of a second.
pub const DEFAULT_POSE_STEP_DEG: f64 = 30.0;

/// A pose map's default query radius (m) around the target's grasp point, with
/// [`crate::provider::DEFAULT_POSE_ANGLE`] (measured on the Panda: `docs/results.md`).
pub const DEFAULT_POSE_RADIUS: f64 = 0.05;

/// The iteration budget of a pose-map completion: a sample within the query's radius and angle
/// converges in a handful of steps, one that does not stalls and gives up early.
pub const POSE_MAP_IK_ITERATIONS: u32 = 40;

/// A pose map's completion: the local IK over the arm's joints, on the chain from the arm-base
/// link to the hand link, to TRAC-IK's tolerances (1e-5 m and rad per component), with hard
/// joint limits; deterministic (no random restarts).
#[derive(Clone, Debug)]
pub struct PoseMap {
    solver: IkSolver,
    /// The point the map indexes, in the hand frame.
    point: DVec3,
    /// The arm's joints as model variables, in sampled order.
    vars: Vec<VarId>,
    num_vars: usize,
}

/// Scratch space of [`PoseMap::complete`]; one per thread.
#[derive(Clone, Debug)]
pub struct PoseMapWorkspace {
    ik: IkWorkspace,
    q: Vec<f64>,
    out: Vec<f64>,
}

impl PoseMap {
    /// The completion of the arm whose joints `vars` (in chain order) move the chain
    /// `base -> hand`, indexed at `point` in the hand frame.
    pub(crate) fn new(
        model: &Model,
        base: LinkId,
        hand: LinkId,
        vars: &[VarId],
        point: DVec3,
    ) -> Result<PoseMap, String> {
        let chain = Chain::new(model, base, hand).map_err(|e| e.to_string())?;
        let subset = VarSubset::new(model, vars).map_err(|e| e.to_string())?;
        let config = IkConfig {
            max_iterations: POSE_MAP_IK_ITERATIONS,
            restarts: false,
            stop_on_stall: true,
            ..IkConfig::default()
        };
        let solver = IkSolver::new(model, vec![IkTip::new(chain)], subset, config).map_err(|e| e.to_string())?;
        Ok(PoseMap { solver, point, vars: vars.to_vec(), num_vars: model.num_variables() })
    }

    /// The point the map indexes samples by, in the hand frame.
    pub fn point(&self) -> DVec3 {
        self.point
    }

    /// Fresh scratch space.
    pub fn workspace(&self) -> PoseMapWorkspace {
        PoseMapWorkspace { ik: self.solver.workspace(), q: vec![0.0; self.num_vars], out: vec![0.0; self.num_vars] }
    }

    /// Completes a sample: from the arm joint values `start` (sampled order) toward `hand` (the
    /// hand link's pose in the arm-base frame), writing the arm joint values into `out`. True
    /// when the IK converged (the state reaches `hand` within the tolerances, inside the limits).
    pub fn complete(&self, start: &[f64], hand: &DAffine3, ws: &mut PoseMapWorkspace, out: &mut [f64]) -> bool {
        for (v, &x) in self.vars.iter().zip(start) {
            ws.q[v.index()] = x;
        }
        let target = Target::Pose(*hand);
        let converged = self
            .solver
            .solve(&ws.q, std::slice::from_ref(&target), &mut ws.ik, &mut ws.out)
            .is_ok_and(|r| r.converged());
        for (o, v) in out.iter_mut().zip(&self.vars) {
            *o = ws.out[v.index()];
        }
        converged
    }
}
