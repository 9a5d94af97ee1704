//! What a solve is asked to do: tips and their targets, tolerances, budgets, restarts and the
//! iteration's damping.

use std::time::Duration;

use ikseed_kinematics::Chain;
use ikseed_kinematics::glam::{DAffine3, DVec3};

use crate::error::IkError;

/// The target of one tip: a full pose, or a position only (the tip's orientation is free).
///
/// Poses and positions are in the frame of the tip's chain base (the model's root link for a
/// chain from the root).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Position and orientation of the tip (with the chain's tool offset).
    Pose(DAffine3),
    /// Position of the tip only.
    Position(DVec3),
}

impl Target {
    /// The number of error rows the target contributes: 6 for a pose, 3 for a position.
    pub fn rows(&self) -> usize {
        match self {
            Target::Pose(_) => 6,
            Target::Position(_) => 3,
        }
    }

    /// True when every number is finite and a pose's rotation is orthonormal with determinant
    /// +1 (to 1e-6).
    pub fn is_valid(&self) -> bool {
        match self {
            Target::Position(p) => p.is_finite(),
            Target::Pose(t) => {
                let m = t.matrix3;
                if !(t.translation.is_finite() && m.is_finite()) {
                    return false;
                }
                let rtr = m.transpose() * m;
                let id = ikseed_kinematics::glam::DMat3::IDENTITY;
                (rtr - id).to_cols_array().iter().all(|d| d.abs() < 1e-6) && (m.determinant() - 1.0).abs() < 1e-6
            }
        }
    }
}

/// One tip of an IK problem: a chain (from any base link down to the tip, with an optional tool
/// offset) and the weights of its position and rotation errors.
///
/// The weights scale the squared errors the iteration minimises (metres and radians: with both
/// at 1, 1 mm counts like 1 mrad). They do not change the success test, which holds every tip to
/// the tolerances of [`IkConfig`].
#[derive(Clone, Debug)]
pub struct IkTip {
    /// The chain whose tip (with tool) must reach the target.
    pub chain: Chain,
    /// The weight of the squared position error (1/m^2).
    pub position_weight: f64,
    /// The weight of the squared rotation error (1/rad^2).
    pub rotation_weight: f64,
}

impl IkTip {
    /// A tip with both weights 1.
    pub fn new(chain: Chain) -> IkTip {
        IkTip { chain, position_weight: 1.0, rotation_weight: 1.0 }
    }

    /// The same tip with these weights.
    pub fn with_weights(mut self, position: f64, rotation: f64) -> IkTip {
        self.position_weight = position;
        self.rotation_weight = rotation;
        self
    }
}

/// The damping `lambda = gain * E + floor` of the Levenberg-Marquardt step
/// `(J^T W J + lambda I) dq = J^T W e`, a function of the weighted squared error
/// `E = 1/2 e^T W e`.
///
/// Damping proportional to the error is heavy far from the target (short, safe steps) and
/// vanishes near it, where the step becomes Gauss-Newton's and converges quadratically. Sugihara
/// (T. Sugihara, "Solvability-Unconcerned Inverse Kinematics by the Levenberg-Marquardt
/// Method", IEEE T-RO 27(5), 2011) proves convergence for `gain = 1` and a small positive floor
/// even when the target is unreachable; Robotics Toolbox's `ik_LM` (`method="chan"`) uses
/// `gain = 1`, `floor = 0`. The default, measured best in `benches/ik.rs`, is a lighter
/// `gain = 0.1` with a tiny floor that keeps the step bounded at singular configurations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damping {
    /// The factor of the error `E` (m^2 and rad^2, weighted).
    pub gain: f64,
    /// The constant part.
    pub floor: f64,
}

impl Damping {
    /// ikseed's default: `lambda = 0.1 E + 1e-9`.
    pub const DEFAULT: Damping = Damping { gain: 0.1, floor: 1e-9 };

    /// Sugihara's `lambda = E + w_n` (he uses `w_n = 1e-3`).
    pub fn sugihara(floor: f64) -> Damping {
        Damping { gain: 1.0, floor }
    }

    /// Chan and Lawrence's `lambda = k E` (Robotics Toolbox `ik_LM`'s default, `k = 1`).
    pub fn chan(k: f64) -> Damping {
        Damping { gain: k, floor: 0.0 }
    }

    /// The damping at weighted squared error `e`.
    #[inline]
    pub fn lambda(&self, e: f64) -> f64 {
        self.gain * e + self.floor
    }
}

impl Default for Damping {
    fn default() -> Self {
        Damping::DEFAULT
    }
}

/// How a step that would leave the joint limits is brought back inside them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounds {
    /// Clamp every active variable into its limits after the step (projection).
    Clamp,
    /// Active set: a variable at a limit whose step points outwards is held there for this
    /// iteration and the step is recomputed over the others (then clamped).
    ActiveSet,
}

/// Tolerances, budgets and the iteration's choices.
///
/// The defaults are those measured best in `benches/ik.rs`.
#[derive(Clone, Debug, PartialEq)]
pub struct IkConfig {
    /// Success needs every component of every tip's position error `|p - p*|` at or below this
    /// (m). Default 1e-5, as TRAC-IK.
    pub position_tolerance: f64,
    /// Success needs every component of every tip's rotation error `log3(R*^T R)` at or below
    /// this (rad). Default 1e-5.
    pub rotation_tolerance: f64,
    /// The iteration budget of one solve, over all its restarts.
    pub max_iterations: u32,
    /// An optional wall-time budget of one solve. With it, results depend on the machine's
    /// speed; without it, a solve is deterministic.
    pub timeout: Option<Duration>,
    /// Restart from a random configuration when an attempt stalls or uses up
    /// [`IkConfig::attempt_iterations`]; off: one attempt from the seed.
    pub restarts: bool,
    /// The iteration budget of one attempt when restarts are on.
    pub attempt_iterations: u32,
    /// An attempt restarts early when its error has not halved in this many iterations in a row.
    pub stall_iterations: u32,
    /// Without restarts: end the solve (status `Stalled`) once it stalls, as defined by
    /// [`IkConfig::stall_iterations`], rather than run out the iteration budget. A quick
    /// reachability test wants this: a target that is reachable from a close seed converges
    /// fast, and one that is not stops improving within a few steps. Ignored with restarts.
    pub stop_on_stall: bool,
    /// The seed of the random restarts. A solve's restarts draw from the ChaCha8 stream
    /// `(rng_seed, stream)`, the stream being the index of the job in a batch.
    pub rng_seed: u64,
    /// A restart draws each active variable uniformly from its limits when their span is at
    /// most twice this (rad), otherwise from the seed's value plus or minus this, within the
    /// limits (continuous joints: the seed's value plus or minus this).
    pub restart_span_revolute: f64,
    /// The same for prismatic variables (m): a mobile base with 10 m limits restarts within
    /// this distance of the seed.
    pub restart_span_prismatic: f64,
    /// The damping law.
    pub damping: Damping,
    /// The joint-limit handling.
    pub bounds: Bounds,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            position_tolerance: 1e-5,
            rotation_tolerance: 1e-5,
            max_iterations: 2000,
            timeout: None,
            restarts: true,
            attempt_iterations: 60,
            stall_iterations: 4,
            stop_on_stall: false,
            rng_seed: 0,
            restart_span_revolute: std::f64::consts::PI,
            restart_span_prismatic: 0.5,
            damping: Damping::DEFAULT,
            bounds: Bounds::ActiveSet,
        }
    }
}

impl IkConfig {
    /// An error naming the first field out of its range.
    pub fn validate(&self) -> Result<(), IkError> {
        let positive = |field: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(IkError::InvalidConfig { field, expected: "a positive finite number", value })
            }
        };
        positive("position_tolerance", self.position_tolerance)?;
        positive("rotation_tolerance", self.rotation_tolerance)?;
        positive("restart_span_revolute", self.restart_span_revolute)?;
        positive("restart_span_prismatic", self.restart_span_prismatic)?;
        if self.max_iterations == 0 {
            return Err(IkError::InvalidConfig { field: "max_iterations", expected: "at least 1", value: 0.0 });
        }
        if self.restarts && self.attempt_iterations == 0 {
            return Err(IkError::InvalidConfig { field: "attempt_iterations", expected: "at least 1", value: 0.0 });
        }
        if (self.restarts || self.stop_on_stall) && self.stall_iterations == 0 {
            return Err(IkError::InvalidConfig { field: "stall_iterations", expected: "at least 1", value: 0.0 });
        }
        let Damping { gain, floor } = self.damping;
        if !(gain.is_finite() && gain >= 0.0) {
            return Err(IkError::InvalidConfig {
                field: "damping.gain",
                expected: "a finite number >= 0",
                value: gain,
            });
        }
        if !(floor.is_finite() && floor >= 0.0) {
            return Err(IkError::InvalidConfig {
                field: "damping.floor",
                expected: "a finite number >= 0",
                value: floor,
            });
        }
        Ok(())
    }
}
