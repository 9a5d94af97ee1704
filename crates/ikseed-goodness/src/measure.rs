//! The measures: the paper's goodness value and the classic manipulability measures it is
//! compared with, computed from a Jacobian and the joint values and limits of its columns.

use ikseed_kinematics::ChainPrefix;

use crate::error::GoodnessError;
use crate::linalg::{K_MAX, r_factor, singular_values, volume as mgs_volume, volume4};

/// The parameters of the paper's goodness value (Method, "Goodness of the initial guess").
///
/// `d_i = min(q_max - q_i, q_i - q_min, d_max)` is the distance of variable `i` to its nearer
/// limit, clipped at `d_max`; `w` is the ratio of expected orientation to position corrections
/// (`w = 1`: 0.01 m corresponds to 0.01 rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoodnessParams {
    /// The clipping distance `d_max`, in radians for revolute variables and metres for
    /// prismatic ones. The paper uses 0.25.
    pub d_max: f64,
    /// The position/orientation ratio `w`: the rotation rows of the Jacobian are divided by it.
    /// The paper uses 1.
    pub w: f64,
}

impl GoodnessParams {
    /// The paper's values: `d_max = 0.25`, `w = 1`.
    pub const PAPER: GoodnessParams = GoodnessParams { d_max: 0.25, w: 1.0 };

    /// An error unless `d_max` and `w` are positive and finite.
    pub fn validate(&self) -> Result<(), GoodnessError> {
        positive("d_max", self.d_max)?;
        positive("w", self.w)
    }
}

impl Default for GoodnessParams {
    fn default() -> Self {
        Self::PAPER
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), GoodnessError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(GoodnessError::InvalidParameter { name, value }) }
}

/// A scalar measure of how well a configuration can move a tip.
///
/// Every measure works on the geometric Jacobian `J` (6 x n: linear rows, then angular rows)
/// over a chosen subset of `n` variables. Where a measure is a volume it is the **product of the
/// singular values** of its matrix: `sqrt(det(A A^T))` (6 x 6) when `n >= 6`, and
/// `sqrt(det(A^T A))` (n x n) when `n < 6`, the volume of the n-dimensional ellipsoid (the
/// 6 x 6 Gram matrix of fewer than six columns is singular, so its determinant would be 0 for
/// every configuration). The measures are invariant to the order of the variables and to the
/// frame the Jacobian is expressed in (a rotation of linear and angular rows alike).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Measure {
    /// The paper's goodness value `f = sqrt(det(J~ J~^T))` with `J~ = W_x^-1 J W_q`,
    /// `W_q = diag(d_i)`, `d_i = min(q_max - q_i, q_i - q_min, d_max)` and
    /// `W_x = diag(1, 1, 1, w, w, w)`. A variable without a limit on one side ignores that side
    /// (a continuous joint or a free virtual-base DOF gets `d_i = d_max`); a variable at or beyond
    /// a limit makes `f = 0`.
    ///
    /// It is homogeneous in the `d_i` of degree `min(n, 6)`: when every `d_i = d_max`, scaling
    /// `d_max` by `s` scales `f` by `s^min(n, 6)`. For `n >= 6` scaling `w` by `s` scales `f` by
    /// `s^-3` (the three rotation rows are divided by `w`); for `n < 6` there is no such law.
    Goodness(GoodnessParams),
    /// Yoshikawa's manipulability `sqrt(det(J J^T))` (T. Yoshikawa, "Manipulability of Robotic
    /// Mechanisms", IJRR 4(2), 1985), with the product-of-singular-values convention for `n < 6`.
    /// Joint limits play no part.
    Yoshikawa,
    /// The inverse condition number `sigma_min / sigma_max` of `J` (1 for an isotropic
    /// Jacobian, 0 at a singularity). Units mix: use it on chains of one kind of joint.
    InverseCondition,
    /// TRAC-IK's `Manip1` score (`trac_ik_lib/src/trac_ik.cpp`, `manipPenalty * manipValue1`,
    /// after Tsai, "Workspace Geometric Characterization and Manipulability of Industrial
    /// Robots", 1986): Yoshikawa's measure times the joint-limit penalty
    /// `1 - exp(-k * prod_i (q_i - l_i)(u_i - q_i) / (u_i - l_i)^2)`, the product over the
    /// variables with both limits finite (TRAC-IK skips continuous joints), clamped at 0.
    /// TRAC-IK uses `k = 1`. TRAC-IK only scores in-limit solutions; here a variable outside its
    /// limits gives 0.
    TracIkManip1 {
        /// The penalty's gain (TRAC-IK: 1).
        k: f64,
    },
    /// TRAC-IK's `Manip2` score: the inverse condition number times the same joint-limit
    /// penalty as [`Measure::TracIkManip1`].
    TracIkManip2 {
        /// The penalty's gain (TRAC-IK: 1).
        k: f64,
    },
}

impl Measure {
    /// The measure's name in scenarios (`[goodness] measure`): `paper`, `yoshikawa`,
    /// `inverse-condition`, `manip1` or `manip2`.
    ///
    /// ```
    /// use ikseed_goodness::Measure;
    /// assert_eq!(Measure::default().name(), "paper");
    /// assert_eq!(Measure::TracIkManip1 { k: 1.0 }.name(), "manip1");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            Measure::Goodness(_) => "paper",
            Measure::Yoshikawa => "yoshikawa",
            Measure::InverseCondition => "inverse-condition",
            Measure::TracIkManip1 { .. } => "manip1",
            Measure::TracIkManip2 { .. } => "manip2",
        }
    }
}

impl Default for Measure {
    fn default() -> Self {
        Measure::Goodness(GoodnessParams::PAPER)
    }
}

impl Measure {
    /// The paper's goodness value with its parameters (`d_max = 0.25`, `w = 1`).
    pub const PAPER: Measure = Measure::Goodness(GoodnessParams::PAPER);

    /// An error unless the measure's parameters are positive and finite.
    pub fn validate(&self) -> Result<(), GoodnessError> {
        match self {
            Measure::Goodness(p) => p.validate(),
            Measure::Yoshikawa | Measure::InverseCondition => Ok(()),
            Measure::TracIkManip1 { k } | Measure::TracIkManip2 { k } => positive("k", *k),
        }
    }

    /// The measure of a Jacobian `jac` (one `[vx, vy, vz, wx, wy, wz]` column per variable) at
    /// the variable values `q` with limits `lower` and `upper` (one entry per column; infinite
    /// for a side without a limit). Allocates nothing once `ws` has room for `jac.len()`
    /// columns.
    ///
    /// ```
    /// use ikseed_goodness::{GoodnessParams, GoodnessWorkspace, Measure};
    /// // Two prismatic columns along x and y, 0.1 and 1.0 from their nearest limit.
    /// let jac = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]];
    /// let (q, lo, hi) = ([0.1, 0.0], [0.0, -1.0], [1.0, 1.0]);
    /// let mut ws = GoodnessWorkspace::new(2);
    /// let f = Measure::PAPER.of_jacobian(&jac, &q, &lo, &hi, &mut ws)?;
    /// assert!((f - 0.1 * 0.25).abs() < 1e-15); // d = (0.1, min(1, 0.25))
    /// assert_eq!(Measure::Yoshikawa.of_jacobian(&jac, &q, &lo, &hi, &mut ws)?, 1.0);
    /// # Ok::<(), ikseed_goodness::GoodnessError>(())
    /// ```
    pub fn of_jacobian(
        &self,
        jac: &[[f64; 6]],
        q: &[f64],
        lower: &[f64],
        upper: &[f64],
        ws: &mut GoodnessWorkspace,
    ) -> Result<f64, GoodnessError> {
        let n = jac.len();
        for (what, len) in [("joint values", q.len()), ("lower limits", lower.len()), ("upper limits", upper.len())] {
            if len != n {
                return Err(GoodnessError::WrongLength { what, expected: n, got: len });
            }
        }
        if let Some((i, &x)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(GoodnessError::NonFinite { variable: format!("column {i}"), value: x });
        }
        self.validate()?;
        ws.reserve(n);
        Ok(self.eval(jac, q, lower, upper, &mut ws.scratch))
    }

    /// [`Measure::of_jacobian`] without the checks.
    #[inline]
    pub(crate) fn eval(&self, jac: &[[f64; 6]], q: &[f64], lower: &[f64], upper: &[f64], ws: &mut Scratch) -> f64 {
        match self.joint_factor(q, lower, upper, ws) {
            Some(f) => self.eval_with(jac, f, ws),
            None => 0.0,
        }
    }

    /// The part of the measure that needs only the joint values (the evaluator's hot path calls
    /// it before the Jacobian): `None` when the measure is 0 whatever the Jacobian (no variable,
    /// or a variable at or beyond a limit for the limit-aware measures), else the factor that
    /// [`Measure::eval_with`] takes. For the paper's goodness it leaves the limit distances in
    /// `ws`.
    #[inline]
    pub(crate) fn joint_factor(&self, q: &[f64], lower: &[f64], upper: &[f64], ws: &mut Scratch) -> Option<f64> {
        let n = q.len();
        if n == 0 {
            return None;
        }
        match *self {
            Measure::Goodness(GoodnessParams { d_max, .. }) => {
                let d = &mut ws.d[..n];
                for i in 0..n {
                    let di = limit_distance(q[i], lower[i], upper[i], d_max);
                    if di.is_nan() || di <= 0.0 {
                        return None;
                    }
                    d[i] = di;
                }
                Some(1.0)
            }
            Measure::Yoshikawa | Measure::InverseCondition => Some(1.0),
            Measure::TracIkManip1 { k } | Measure::TracIkManip2 { k } => match trac_ik_penalty(q, lower, upper, k) {
                0.0 => None,
                p => Some(p),
            },
        }
    }

    /// The measure of `jac` given [`Measure::joint_factor`]'s factor (and, for the paper's
    /// goodness, the limit distances it left in `ws`).
    #[inline]
    pub(crate) fn eval_with(&self, jac: &[[f64; 6]], factor: f64, ws: &mut Scratch) -> f64 {
        let n = jac.len();
        match *self {
            Measure::Goodness(GoodnessParams { w, .. }) => {
                let iw = 1.0 / w;
                mgs_volume(jac, &ws.d[..n], &[1.0, 1.0, 1.0, iw, iw, iw], &mut ws.vecs)
            }
            Measure::Yoshikawa => volume(jac, ws),
            Measure::InverseCondition => inverse_condition(jac, ws),
            Measure::TracIkManip1 { .. } => factor * volume(jac, ws),
            Measure::TracIkManip2 { .. } => factor * inverse_condition(jac, ws),
        }
    }
}

/// The product of the singular values of `jac`, unscaled.
impl Measure {
    /// [`eval_with`](Self::eval_with) of four Jacobians at once, for the paper's goodness: lane
    /// `l` has the Jacobian `jacs[l]` and the limit distances `d[l]` (what
    /// [`joint_factor`](Self::joint_factor) left in the scratch). Each value equals
    /// `eval_with`'s, to the bit. `None` for the other measures and for column counts outside
    /// `6..=16` (the caller evaluates the lanes one by one).
    #[inline]
    pub(crate) fn eval_with4(&self, jacs: [&[[f64; 6]]; 4], d: [&[f64]; 4]) -> Option<[f64; 4]> {
        match *self {
            Measure::Goodness(GoodnessParams { w, .. }) => {
                let iw = 1.0 / w;
                volume4(jacs, d, &[1.0, 1.0, 1.0, iw, iw, iw])
            }
            _ => None,
        }
    }
}

#[inline]
fn volume(jac: &[[f64; 6]], ws: &mut Scratch) -> f64 {
    mgs_volume(jac, &ws.ones[..jac.len()], &[1.0; 6], &mut ws.vecs)
}

fn inverse_condition(jac: &[[f64; 6]], ws: &mut Scratch) -> f64 {
    let (k, _) = r_factor(jac, None, &[1.0; 6], &mut ws.vecs, &mut ws.r);
    let mut sv = [0.0; K_MAX];
    singular_values(&ws.r, k, &mut sv);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for &s in &sv[..k] {
        lo = lo.min(s);
        hi = hi.max(s);
    }
    // Fewer than six columns: the condition number of the n columns (the rank they span).
    if hi > 0.0 { lo / hi } else { 0.0 }
}

/// TRAC-IK's joint-limit penalty `max(0, 1 - exp(-k prod))`, 0 when a variable is outside its
/// limits.
fn trac_ik_penalty(q: &[f64], lower: &[f64], upper: &[f64], k: f64) -> f64 {
    let mut prod = 1.0;
    for i in 0..q.len() {
        let (l, u) = (lower[i], upper[i]);
        if q[i] < l || q[i] > u {
            return 0.0;
        }
        if !(l.is_finite() && u.is_finite()) {
            continue;
        }
        let range = u - l;
        if range > 0.0 {
            prod *= (q[i] - l) * (u - q[i]) / (range * range);
        } else {
            // A variable whose limits coincide is always at a limit.
            return 0.0;
        }
    }
    (1.0 - (-k * prod).exp()).max(0.0)
}

/// The paper's limit distance `d = min(upper - q, q - lower, d_max)`. A side without a limit
/// (infinite) does not count, so an unbounded variable gets `d_max`; a value at or outside a
/// limit gives `d <= 0`.
///
/// ```
/// use ikseed_goodness::limit_distance;
/// assert_eq!(limit_distance(0.9, -1.0, 1.0, 0.25), 0.09999999999999998);
/// assert_eq!(limit_distance(0.0, f64::NEG_INFINITY, f64::INFINITY, 0.25), 0.25);
/// assert!(limit_distance(1.5, -1.0, 1.0, 0.25) < 0.0);
/// ```
#[inline]
pub fn limit_distance(q: f64, lower: f64, upper: f64, d_max: f64) -> f64 {
    // `f64::min` would drop a NaN operand; the explicit comparisons keep -inf limits harmless
    // (q - -inf = inf) and let a NaN q propagate.
    let a = upper - q;
    let b = q - lower;
    let m = if a < b { a } else { b };
    if m < d_max || m.is_nan() { m } else { d_max }
}

/// Caller-owned scratch space for the measures: the Jacobian, the gathered joint values, the
/// distances and the vectors the factorisation works on. Make one per thread and reuse it; it
/// grows (once) when it meets a subset larger than it was made for, and never allocates
/// otherwise.
#[derive(Clone, Debug)]
pub struct GoodnessWorkspace {
    pub(crate) jac: Vec<[f64; 6]>,
    /// Four Jacobians and four sets of limit distances, for batches (grown on first use).
    pub(crate) jac4: Vec<[f64; 6]>,
    pub(crate) d4: Vec<f64>,
    pub(crate) values: Vec<f64>,
    pub(crate) scratch: Scratch,
    /// Per tip: the walk down its chain's held joints ([`GoodnessEvaluator::hold`]).
    ///
    /// [`GoodnessEvaluator::hold`]: crate::GoodnessEvaluator::hold
    pub(crate) prefixes: Vec<ChainPrefix>,
}

/// The part of a workspace the kernels write.
#[derive(Clone, Debug)]
pub(crate) struct Scratch {
    pub(crate) d: Vec<f64>,
    ones: Vec<f64>,
    vecs: Vec<f64>,
    r: [[f64; K_MAX]; K_MAX],
}

impl GoodnessWorkspace {
    /// A workspace with room for Jacobians of up to `max_columns` variables.
    pub fn new(max_columns: usize) -> Self {
        let mut ws = GoodnessWorkspace {
            jac: Vec::new(),
            jac4: Vec::new(),
            d4: Vec::new(),
            values: Vec::new(),
            prefixes: Vec::new(),
            scratch: Scratch { d: Vec::new(), ones: Vec::new(), vecs: Vec::new(), r: [[0.0; K_MAX]; K_MAX] },
        };
        ws.reserve(max_columns);
        ws
    }

    /// The number of columns the workspace has room for.
    pub fn capacity(&self) -> usize {
        self.jac.len()
    }

    /// Makes room for `n` columns (allocates only when `n` exceeds the capacity).
    pub fn reserve(&mut self, n: usize) {
        if n > self.jac.len() {
            self.jac.resize(n, [0.0; 6]);
            self.values.resize(n, 0.0);
            self.scratch.d.resize(n, 0.0);
            self.scratch.ones.resize(n, 1.0);
            self.scratch.vecs.resize(6 * n.max(K_MAX), 0.0);
        }
    }
}
