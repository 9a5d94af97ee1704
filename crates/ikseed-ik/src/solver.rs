//! The solver: damped least squares (Levenberg-Marquardt) over a subset of a model's variables,
//! for one or several tips at once, inside the joint limits, with seeded random restarts.

use std::time::{Duration, Instant};

use ikseed_kinematics::math::log3;
use ikseed_kinematics::{Chain, JacobianFrame, Model, VarKind, VarSubset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{Bounds, IkConfig, IkTip, Target};
use crate::error::IkError;
use crate::linalg::{cholesky, cholesky_fixed, cholesky_solve, cholesky_solve_fixed};

/// Why a solve stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum IkStatus {
    /// Every tip is within the tolerances.
    Converged,
    /// The iteration budget ran out first.
    IterationBudget,
    /// The wall-time budget ran out first.
    TimeBudget,
    /// Without restarts and with [`IkConfig::stop_on_stall`]: the error stopped halving for
    /// [`IkConfig::stall_iterations`] steps in a row, so the solve gave up.
    Stalled,
}

impl IkStatus {
    /// A short lowercase name: `converged`, `iterations`, `timeout`, `stalled`.
    pub fn as_str(&self) -> &'static str {
        match self {
            IkStatus::Converged => "converged",
            IkStatus::IterationBudget => "iterations",
            IkStatus::TimeBudget => "timeout",
            IkStatus::Stalled => "stalled",
        }
    }
}

/// The outcome of one solve. The configuration itself is written into the caller's buffer.
///
/// When the solve did not converge, the configuration is the best one found (the lowest
/// weighted error over all attempts) and the errors are that configuration's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkReport {
    /// Converged, or which budget ran out.
    pub status: IkStatus,
    /// The largest absolute component of any tip's position error (m).
    pub position_error: f64,
    /// The largest absolute component of any tip's rotation error `log3(R*^T R)` (rad); 0 when
    /// every target is a position.
    pub rotation_error: f64,
    /// The iterations (steps) used, over all attempts.
    pub iterations: u32,
    /// The random restarts used.
    pub restarts: u32,
    /// The solve's own wall time.
    pub elapsed: Duration,
}

impl IkReport {
    /// True when the solve converged.
    pub fn converged(&self) -> bool {
        self.status == IkStatus::Converged
    }
}

/// One compiled tip.
#[derive(Clone, Debug)]
struct Tip {
    chain: Chain,
    link: String,
    /// Square roots of the weights: the residual and Jacobian rows are scaled by them.
    sp: f64,
    sr: f64,
}

/// A numerical IK solver for a fixed set of tips and active variables.
///
/// Build it once per problem shape ([`IkSolver::new`]); it is immutable and `Sync`, so one
/// solver serves every thread. Each thread owns an [`IkWorkspace`]; a solve allocates nothing.
///
/// **The iteration** (measured against its alternatives in `benches/ik.rs`) is
/// Levenberg-Marquardt on the stacked, weighted errors of all tips: with `e` the position error
/// and the world-frame rotation vector of each tip, `J` the geometric Jacobians over the active
/// variables, `W` the weights and `E = 1/2 e^T W e`, the step solves
/// `(J^T W J + lambda I) dq = J^T W e` (or its dual `dq = J^T (J J^T + lambda W^-1)^-1 e`,
/// whichever is smaller) by a Cholesky factorisation, with `lambda` from [`Damping`](crate::Damping)
/// (`Damping::DEFAULT`: `0.1 E + 1e-9`). Joint limits are hard: every step ends inside them
/// ([`Bounds`], by default an active set); continuous joints are free. When an attempt stalls
/// (its error has not halved in [`IkConfig::stall_iterations`] steps in a row) or uses up
/// [`IkConfig::attempt_iterations`], the solve restarts from a random configuration drawn from a
/// seeded ChaCha8 stream. Without restarts, [`IkConfig::stop_on_stall`] makes a stalled solve
/// give up instead of spending the rest of its budget (a quick reachability test).
///
/// **Success** is TRAC-IK's test, as `ikseed_kinematics::math::pose_error_inf` computes it: for
/// every tip, every component of `p - p*` within the position tolerance and every component of
/// `log3(R*^T R)` within the rotation tolerance.
///
/// Variables outside the active subset are never written: they stay at the seed's values to the
/// bit.
#[derive(Clone, Debug)]
pub struct IkSolver {
    tips: Vec<Tip>,
    active: VarSubset,
    /// Per active variable: limits, and the restart span.
    lower: Vec<f64>,
    upper: Vec<f64>,
    span: Vec<f64>,
    names: Vec<String>,
    num_vars: usize,
    config: IkConfig,
}

/// Caller-owned scratch space of an [`IkSolver`]: make one per thread with
/// [`IkSolver::workspace`] and reuse it for every solve.
#[derive(Clone, Debug)]
pub struct IkWorkspace {
    q: Vec<f64>,
    best: Vec<f64>,
    delta: Vec<f64>,
    jac: Vec<[f64; 6]>,
    /// The weighted, stacked Jacobian, row-major: `m` rows of one entry per active variable.
    rows: Vec<f64>,
    /// The same with the held variables' columns zeroed.
    masked: Vec<f64>,
    res: Vec<f64>,
    mat: Vec<f64>,
    rhs: Vec<f64>,
    resid: Vec<f64>,
    free: Vec<usize>,
    held: Vec<bool>,
    rlo: Vec<f64>,
    rhi: Vec<f64>,
}

/// The errors at the current configuration.
#[derive(Clone, Copy, Debug)]
struct Eval {
    /// The weighted half squared error `E`.
    e: f64,
    pos: f64,
    rot: f64,
    ok: bool,
}

impl IkSolver {
    /// A solver for `tips` moving the variables of `active`. Errors on no tips, no active
    /// variables, a tip none of them moves, invalid weights or configuration, or a chain or
    /// subset made for another model.
    pub fn new(model: &Model, tips: Vec<IkTip>, active: VarSubset, config: IkConfig) -> Result<IkSolver, IkError> {
        config.validate()?;
        let nv = model.num_variables();
        if tips.is_empty() {
            return Err(IkError::NoTips);
        }
        if active.is_empty() {
            return Err(IkError::NoActiveVariables);
        }
        if active.model_len() != nv {
            return Err(IkError::ModelMismatch {
                what: "active variable subset".into(),
                expected: nv,
                got: active.model_len(),
            });
        }
        let mut compiled = Vec::with_capacity(tips.len());
        for (i, tip) in tips.into_iter().enumerate() {
            if tip.chain.model_len() != nv {
                return Err(IkError::ModelMismatch {
                    what: format!("chain of tip {i}"),
                    expected: nv,
                    got: tip.chain.model_len(),
                });
            }
            let link = model.link(tip.chain.tip()).name.clone();
            for (which, value) in [("position", tip.position_weight), ("rotation", tip.rotation_weight)] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(IkError::InvalidWeight { tip: i, link, which, value });
                }
            }
            if !tip.chain.variables().iter().any(|v| active.column(*v).is_some()) {
                return Err(IkError::TipNotMoved { tip: i, link });
            }
            compiled.push(Tip {
                sp: tip.position_weight.sqrt(),
                sr: tip.rotation_weight.sqrt(),
                chain: tip.chain,
                link,
            });
        }
        let vars = active.vars();
        let lower = vars.iter().map(|v| model.variable(*v).lower).collect();
        let upper = vars.iter().map(|v| model.variable(*v).upper).collect();
        let span = vars
            .iter()
            .map(|v| match model.variable(*v).kind {
                VarKind::Revolute => config.restart_span_revolute,
                VarKind::Prismatic => config.restart_span_prismatic,
            })
            .collect();
        Ok(IkSolver {
            tips: compiled,
            active,
            lower,
            upper,
            span,
            names: model.variable_names().map(str::to_string).collect(),
            num_vars: nv,
            config,
        })
    }

    /// A solver for tips given by link names, all from the same `base` link, moving the named
    /// variables (URDF joint names), with unit weights.
    pub fn from_names<S: AsRef<str>, T: AsRef<str>>(
        model: &Model,
        base: &str,
        tips: &[S],
        active: &[T],
        config: IkConfig,
    ) -> Result<IkSolver, IkError> {
        let tips = tips
            .iter()
            .map(|t| Ok(IkTip::new(Chain::from_names(model, base, t.as_ref())?)))
            .collect::<Result<Vec<_>, IkError>>()?;
        let active = VarSubset::from_names(model, active)?;
        Self::new(model, tips, active, config)
    }

    /// The configuration.
    pub fn config(&self) -> &IkConfig {
        &self.config
    }

    /// The active variables, in column order.
    pub fn active(&self) -> &VarSubset {
        &self.active
    }

    /// The number of tips (and of targets per solve).
    pub fn num_tips(&self) -> usize {
        self.tips.len()
    }

    /// The number of variables of the model (the length of a seed).
    pub fn num_variables(&self) -> usize {
        self.num_vars
    }

    /// A workspace for this solver.
    pub fn workspace(&self) -> IkWorkspace {
        let n = self.active.len();
        let m = 6 * self.tips.len();
        let k = n.max(m);
        IkWorkspace {
            q: vec![0.0; self.num_vars],
            best: vec![0.0; n],
            delta: vec![0.0; n],
            jac: vec![[0.0; 6]; n * self.tips.len()],
            rows: vec![0.0; n * m],
            masked: vec![0.0; n * m],
            res: vec![0.0; m],
            mat: vec![0.0; k * k],
            rhs: vec![0.0; k],
            resid: vec![0.0; m],
            free: Vec::with_capacity(n),
            held: vec![false; n],
            rlo: vec![0.0; n],
            rhi: vec![0.0; n],
        }
    }

    fn check(&self, seed: &[f64], targets: &[Target], out: &[f64]) -> Result<(), IkError> {
        if seed.len() != self.num_vars {
            return Err(IkError::WrongLength {
                what: "seed (one value per variable)",
                expected: self.num_vars,
                got: seed.len(),
            });
        }
        if out.len() != self.num_vars {
            return Err(IkError::WrongLength {
                what: "output configuration (one value per variable)",
                expected: self.num_vars,
                got: out.len(),
            });
        }
        if targets.len() != self.tips.len() {
            return Err(IkError::WrongLength {
                what: "targets (one per tip)",
                expected: self.tips.len(),
                got: targets.len(),
            });
        }
        if let Some((i, &x)) = seed.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(IkError::NonFiniteSeed { variable: self.names[i].clone(), value: x });
        }
        for (i, (t, tip)) in targets.iter().zip(&self.tips).enumerate() {
            if !t.is_valid() {
                return Err(IkError::InvalidTarget { tip: i, link: tip.link.clone() });
            }
        }
        Ok(())
    }

    /// Solves from `seed` (a full configuration) for one target per tip and writes the result
    /// into `out` (a full configuration: the seed with the active variables replaced). The
    /// random restarts draw from stream 0 of [`IkConfig::rng_seed`].
    ///
    /// An unreachable target is not an error: the report says the solve did not converge.
    /// Errors on a seed or output of the wrong length, a non-finite seed value (naming the
    /// variable), or a wrong number of targets or a non-finite target (naming the tip).
    pub fn solve(
        &self,
        seed: &[f64],
        targets: &[Target],
        ws: &mut IkWorkspace,
        out: &mut [f64],
    ) -> Result<IkReport, IkError> {
        self.solve_stream(seed, targets, 0, ws, out)
    }

    /// [`IkSolver::solve`] with the restarts drawing from random stream `stream` (a batch uses
    /// the job's index, so that results do not depend on how jobs are spread over threads).
    pub fn solve_stream(
        &self,
        seed: &[f64],
        targets: &[Target],
        stream: u64,
        ws: &mut IkWorkspace,
        out: &mut [f64],
    ) -> Result<IkReport, IkError> {
        self.check(seed, targets, out)?;
        self.fit(ws);
        let report = self.run(seed, targets, stream, ws);
        out.copy_from_slice(&ws.q);
        Ok(report)
    }

    /// A random seed: `base` (a full configuration) with every active variable drawn uniformly
    /// from the range a restart would draw it from (its limits, or within the restart span of
    /// `base`'s value where the limits are wider than twice the span), from the ChaCha8 stream
    /// `(rng_seed, stream)`. The same arguments give the same seed.
    pub fn random_seed(&self, base: &[f64], rng_seed: u64, stream: u64, out: &mut [f64]) -> Result<(), IkError> {
        if base.len() != self.num_vars || out.len() != self.num_vars {
            return Err(IkError::WrongLength {
                what: "random seed base and output (one value per variable)",
                expected: self.num_vars,
                got: if base.len() != self.num_vars { base.len() } else { out.len() },
            });
        }
        if let Some((i, &x)) = base.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(IkError::NonFiniteSeed { variable: self.names[i].clone(), value: x });
        }
        out.copy_from_slice(base);
        let mut rng = ChaCha8Rng::seed_from_u64(rng_seed);
        rng.set_stream(stream);
        for (i, v) in self.active.vars().iter().enumerate() {
            let (lo, hi) = self.restart_range(i, base[v.index()]);
            out[v.index()] = lo + (hi - lo) * rng.random::<f64>();
        }
        Ok(())
    }

    /// The range a restart draws active variable `i` from, around the seed value `s`.
    #[inline]
    fn restart_range(&self, i: usize, s: f64) -> (f64, f64) {
        let (lo, hi, span) = (self.lower[i], self.upper[i], self.span[i]);
        if hi - lo <= 2.0 * span {
            (lo, hi)
        } else {
            let s = s.clamp(lo, hi);
            ((s - span).max(lo), (s + span).min(hi))
        }
    }

    /// Resizes a workspace made for another solver (allocates only then).
    fn fit(&self, ws: &mut IkWorkspace) {
        let n = self.active.len();
        let m = 6 * self.tips.len();
        if ws.q.len() != self.num_vars || ws.best.len() != n || ws.res.len() != m {
            *ws = self.workspace();
        }
    }

    #[inline]
    fn evaluate(&self, targets: &[Target], ws: &mut IkWorkspace) -> Eval {
        let n = self.active.len();
        let mut row = 0;
        let (mut e, mut pos, mut rot) = (0.0, 0.0f64, 0.0f64);
        for (t, (tip, target)) in self.tips.iter().zip(targets).enumerate() {
            let jac = &mut ws.jac[t * n..(t + 1) * n];
            let pose = tip.chain.jacobian(&ws.q, &self.active, JacobianFrame::Base, jac);
            match target {
                Target::Pose(goal) => {
                    // Exactly `pose_error_inf`'s arithmetic, so that success here is success
                    // for any verifier that uses it.
                    let dp = pose.translation - goal.translation;
                    let v = log3(&(goal.matrix3.transpose() * pose.matrix3));
                    pos = pos.max(dp.abs().max_element());
                    rot = rot.max(v.abs().max_element());
                    e += 0.5 * (tip.sp * tip.sp * dp.length_squared() + tip.sr * tip.sr * v.length_squared());
                    // R = R* exp(v), so exp(-R* v) R = R*: the world-frame rotation to go is -R* v.
                    let w = goal.matrix3 * v;
                    let r = &mut ws.res[row..row + 6];
                    r[0] = -tip.sp * dp.x;
                    r[1] = -tip.sp * dp.y;
                    r[2] = -tip.sp * dp.z;
                    r[3] = -tip.sr * w.x;
                    r[4] = -tip.sr * w.y;
                    r[5] = -tip.sr * w.z;
                    row += 6;
                }
                Target::Position(goal) => {
                    let dp = pose.translation - *goal;
                    pos = pos.max(dp.abs().max_element());
                    e += 0.5 * tip.sp * tip.sp * dp.length_squared();
                    let r = &mut ws.res[row..row + 3];
                    r[0] = -tip.sp * dp.x;
                    r[1] = -tip.sp * dp.y;
                    r[2] = -tip.sp * dp.z;
                    row += 3;
                }
            }
        }
        let ok = pos <= self.config.position_tolerance && rot <= self.config.rotation_tolerance;
        Eval { e, pos, rot, ok }
    }

    /// Copies the weighted Jacobian rows of every tip into `ws.rows`; returns `m`.
    #[inline]
    fn stack_jacobian(&self, targets: &[Target], ws: &mut IkWorkspace) -> usize {
        let n = self.active.len();
        let mut row = 0;
        for (t, (tip, target)) in self.tips.iter().zip(targets).enumerate() {
            let rows = target.rows();
            let jac = &ws.jac[t * n..(t + 1) * n];
            for k in 0..rows {
                let s = if k < 3 { tip.sp } else { tip.sr };
                let dst = &mut ws.rows[(row + k) * n..(row + k + 1) * n];
                for (d, col) in dst.iter_mut().zip(jac) {
                    *d = s * col[k];
                }
            }
            row += rows;
        }
        row
    }

    /// Solves the damped least-squares problem over the free (not held) columns: writes the
    /// step of every free variable into `ws.delta`, and for every held variable the sign-carrying
    /// multiplier `c_i^T (r - C dq)` (positive: the error would fall if it moved up).
    fn solve_free(&self, ws: &mut IkWorkspace, m: usize, mut lambda: f64) {
        let n = self.active.len();
        ws.free.clear();
        for i in 0..n {
            if !ws.held[i] {
                ws.free.push(i);
            }
        }
        loop {
            let ok = if ws.free.len() >= m {
                match m {
                    3 => dual_fixed::<3>(ws, n, lambda),
                    // Seven- and eight-joint arms with one pose target: every length known.
                    6 if n == 7 => dual_fixed_n::<6, 7>(ws, lambda),
                    6 if n == 8 => dual_fixed_n::<6, 8>(ws, lambda),
                    6 => dual_fixed::<6>(ws, n, lambda),
                    9 => dual_fixed::<9>(ws, n, lambda),
                    12 => dual_fixed::<12>(ws, n, lambda),
                    _ => dual_dyn(ws, n, m, lambda),
                }
            } else {
                primal_dyn(ws, n, m, lambda)
            };
            if ok {
                return;
            }
            // Not numerically positive definite (a NaN or a hopeless scale): damp harder.
            lambda = (lambda * 100.0).max(1e-9);
            if lambda.is_nan() || lambda >= 1e12 {
                for d in ws.delta.iter_mut() {
                    *d = 0.0;
                }
                return;
            }
        }
    }

    /// One iteration from the current configuration (whose errors and Jacobians are in `ws`).
    fn step(&self, targets: &[Target], ws: &mut IkWorkspace, e: f64) {
        let m = self.stack_jacobian(targets, ws);
        // A floor far below any useful damping keeps the normal equations definite.
        let lambda = self.config.damping.lambda(e).max(1e-15);
        let n = self.active.len();
        let vars = self.active.vars();
        let active_set = self.config.bounds == Bounds::ActiveSet;
        // Warm start: the variables held at the last step stay held while they sit at a limit.
        for i in 0..n {
            if ws.held[i] {
                let x = ws.q[vars[i].index()];
                ws.held[i] = active_set && (x <= self.lower[i] || x >= self.upper[i]);
            }
        }
        for _round in 0..2 * n + 2 {
            self.solve_free(ws, m, lambda);
            if !active_set {
                break;
            }
            // Hold the free variables at a limit whose step points out of it.
            let mut changed = false;
            for i in 0..n {
                if !ws.held[i] {
                    let (x, d) = (ws.q[vars[i].index()], ws.delta[i]);
                    if (x <= self.lower[i] && d < 0.0) || (x >= self.upper[i] && d > 0.0) {
                        ws.held[i] = true;
                        changed = true;
                    }
                }
            }
            if changed {
                continue;
            }
            // Then release the held ones whose multiplier points back inside.
            for i in 0..n {
                if ws.held[i] {
                    let (x, t) = (ws.q[vars[i].index()], ws.delta[i]);
                    if (x <= self.lower[i] && t > 0.0) || (x >= self.upper[i] && t < 0.0) {
                        ws.held[i] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        for (i, v) in vars.iter().enumerate() {
            if !ws.held[i] {
                let x = &mut ws.q[v.index()];
                *x = (*x + ws.delta[i]).clamp(self.lower[i], self.upper[i]);
            }
        }
    }

    /// The restart ranges for this seed.
    fn restart_ranges(&self, seed: &[f64], ws: &mut IkWorkspace) {
        for (i, v) in self.active.vars().iter().enumerate() {
            (ws.rlo[i], ws.rhi[i]) = self.restart_range(i, seed[v.index()]);
        }
    }

    fn run(&self, seed: &[f64], targets: &[Target], stream: u64, ws: &mut IkWorkspace) -> IkReport {
        let start = Instant::now();
        let cfg = &self.config;
        let vars = self.active.vars();
        ws.q.copy_from_slice(seed);
        for (i, v) in vars.iter().enumerate() {
            let x = &mut ws.q[v.index()];
            *x = x.clamp(self.lower[i], self.upper[i]);
        }
        let mut rng: Option<ChaCha8Rng> = None;
        let mut best = Eval { e: f64::INFINITY, pos: f64::INFINITY, rot: f64::INFINITY, ok: false };
        let (mut iterations, mut restarts) = (0u32, 0u32);
        let status = 'solve: loop {
            // One attempt from the configuration in `ws.q`.
            for h in ws.held.iter_mut() {
                *h = false;
            }
            let mut attempt = 0u32;
            let mut reference = f64::INFINITY;
            let mut since = 0u32;
            loop {
                let ev = self.evaluate(targets, ws);
                if ev.e < best.e || !best.e.is_finite() {
                    best = ev;
                    for (b, v) in ws.best.iter_mut().zip(vars) {
                        *b = ws.q[v.index()];
                    }
                }
                if ev.ok {
                    best = ev;
                    break 'solve IkStatus::Converged;
                }
                if iterations >= cfg.max_iterations {
                    break 'solve IkStatus::IterationBudget;
                }
                if let Some(limit) = cfg.timeout
                    && start.elapsed() >= limit
                {
                    break 'solve IkStatus::TimeBudget;
                }
                if ev.e < 0.5 * reference {
                    reference = ev.e;
                    since = 0;
                } else {
                    since += 1;
                }
                if cfg.restarts && (attempt >= cfg.attempt_iterations || since >= cfg.stall_iterations) {
                    break;
                }
                if !cfg.restarts && cfg.stop_on_stall && since >= cfg.stall_iterations {
                    break 'solve IkStatus::Stalled;
                }
                self.step(targets, ws, ev.e);
                iterations += 1;
                attempt += 1;
            }
            // Restart from a random configuration.
            if restarts == 0 {
                self.restart_ranges(seed, ws);
            }
            let rng = rng.get_or_insert_with(|| {
                let mut r = ChaCha8Rng::seed_from_u64(cfg.rng_seed);
                r.set_stream(stream);
                r
            });
            for (i, v) in vars.iter().enumerate() {
                let u: f64 = rng.random();
                ws.q[v.index()] = ws.rlo[i] + (ws.rhi[i] - ws.rlo[i]) * u;
            }
            restarts += 1;
        };
        if status != IkStatus::Converged {
            for (b, v) in ws.best.iter().zip(vars) {
                ws.q[v.index()] = *b;
            }
        }
        IkReport {
            status,
            position_error: best.pos,
            rotation_error: best.rot,
            iterations,
            restarts,
            elapsed: start.elapsed(),
        }
    }
}

/// A dot product with four accumulators (vectorisable; the same summation order everywhere).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0f64; 4];
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    for (x, y) in ca.iter().zip(cb) {
        for l in 0..4 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// The rows of the stacked Jacobian to use for the Gram matrix: the rows themselves when no
/// variable is held, else a copy with the held columns zeroed.
#[inline]
fn gram_rows(ws: &mut IkWorkspace, n: usize, m: usize) -> bool {
    if ws.free.len() == n {
        return false;
    }
    ws.masked[..m * n].copy_from_slice(&ws.rows[..m * n]);
    for i in 0..n {
        if ws.held[i] {
            for a in 0..m {
                ws.masked[a * n + i] = 0.0;
            }
        }
    }
    true
}

/// The dual step `dq = C^T (C C^T + lambda I)^-1 r` over the free columns, for `M` rows, and the
/// multipliers `c_i^T y` of the held ones.
#[inline]
fn dual_fixed<const M: usize>(ws: &mut IkWorkspace, n: usize, lambda: f64) -> bool {
    let masked = gram_rows(ws, n, M);
    let IkWorkspace { rows, masked: zeroed, res, delta, .. } = ws;
    let src: &[f64] = if masked { &zeroed[..M * n] } else { &rows[..M * n] };
    let rows = &rows[..M * n];
    dual_step::<M>(|a| &src[a * n..(a + 1) * n], |a| &rows[a * n..(a + 1) * n], res, &mut delta[..n], lambda)
}

/// [`dual_fixed`] for `N` columns: the same step on rows whose length the compiler knows (the
/// same operations in the same order, so the same bits).
#[inline]
fn dual_fixed_n<const M: usize, const N: usize>(ws: &mut IkWorkspace, lambda: f64) -> bool {
    let masked = gram_rows(ws, N, M);
    let IkWorkspace { rows, masked: zeroed, res, delta, .. } = ws;
    let (src, _) = if masked { zeroed[..M * N].as_chunks::<N>() } else { rows[..M * N].as_chunks::<N>() };
    let (rows, _) = rows[..M * N].as_chunks::<N>();
    dual_step::<M>(|a| &src[a], |a| &rows[a], res, &mut delta[..N], lambda)
}

/// The dual step of [`dual_fixed`] from its rows: `src(a)`, row `a` of the Gram matrix's factor
/// (the held columns zeroed), and `rows(a)`, row `a` of the stacked Jacobian.
#[inline(always)]
fn dual_step<'a, const M: usize>(
    src: impl Fn(usize) -> &'a [f64],
    rows: impl Fn(usize) -> &'a [f64],
    res: &[f64],
    delta: &mut [f64],
    lambda: f64,
) -> bool {
    let mut b = [[0.0f64; M]; M];
    for a in 0..M {
        for k in 0..=a {
            b[a][k] = dot(src(a), src(k));
        }
        b[a][a] += lambda;
    }
    if !cholesky_fixed(&mut b) {
        return false;
    }
    let mut y: [f64; M] = res[..M].try_into().expect("M residual rows");
    cholesky_solve_fixed(&b, &mut y);
    delta.fill(0.0);
    for a in 0..M {
        axpy(y[a], rows(a), delta);
    }
    true
}

/// [`dual_fixed`] for any number of rows, on the workspace's flat buffers.
fn dual_dyn(ws: &mut IkWorkspace, n: usize, m: usize, lambda: f64) -> bool {
    let masked = gram_rows(ws, n, m);
    let src = if masked { &ws.masked[..m * n] } else { &ws.rows[..m * n] };
    let b = &mut ws.mat[..m * m];
    for a in 0..m {
        let ra = &src[a * n..(a + 1) * n];
        for k in 0..=a {
            b[a * m + k] = dot(ra, &src[k * n..(k + 1) * n]);
        }
        b[a * m + a] += lambda;
    }
    if !cholesky(b, m) {
        return false;
    }
    let y = &mut ws.rhs[..m];
    y.copy_from_slice(&ws.res[..m]);
    cholesky_solve(b, m, y);
    let delta = &mut ws.delta[..n];
    delta.fill(0.0);
    for a in 0..m {
        axpy(y[a], &ws.rows[a * n..(a + 1) * n], delta);
    }
    true
}

/// The primal step `(C^T C + lambda I) dq = C^T r` over the free columns (fewer free columns
/// than rows), and the multipliers `c_i^T (r - C dq)` of the held ones.
fn primal_dyn(ws: &mut IkWorkspace, n: usize, m: usize, lambda: f64) -> bool {
    let nf = ws.free.len();
    let rows = &ws.rows[..m * n];
    let a = &mut ws.mat[..nf * nf];
    for p in 0..nf {
        let ip = ws.free[p];
        for r in 0..=p {
            let ir = ws.free[r];
            a[p * nf + r] = (0..m).map(|k| rows[k * n + ip] * rows[k * n + ir]).sum();
        }
        a[p * nf + p] += lambda;
        ws.rhs[p] = (0..m).map(|k| rows[k * n + ip] * ws.res[k]).sum();
    }
    if !cholesky(a, nf) {
        return false;
    }
    cholesky_solve(a, nf, &mut ws.rhs[..nf]);
    // The residual after the step, for the multipliers of the held variables.
    let u = &mut ws.resid[..m];
    u.copy_from_slice(&ws.res[..m]);
    for p in 0..nf {
        let i = ws.free[p];
        let d = ws.rhs[p];
        ws.delta[i] = d;
        for (k, uu) in u.iter_mut().enumerate() {
            *uu -= d * rows[k * n + i];
        }
    }
    for i in 0..n {
        if ws.held[i] {
            ws.delta[i] = (0..m).map(|k| rows[k * n + i] * u[k]).sum();
        }
    }
    true
}

/// `y += a x`.
#[inline(always)]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yy, xx) in y.iter_mut().zip(x) {
        *yy += a * xx;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A workspace with `m` rows of `n` columns of pseudo-random entries and residuals, the
    /// columns in `held` held.
    fn workspace(m: usize, n: usize, held: &[usize], seed: u64) -> IkWorkspace {
        let mut x = seed;
        let mut next = || {
            // SplitMix64, to [-1, 1).
            x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let rows = (0..m * n).map(|_| next()).collect();
        let res = (0..m).map(|_| next()).collect();
        let held: Vec<bool> = (0..n).map(|i| held.contains(&i)).collect();
        IkWorkspace {
            q: Vec::new(),
            best: Vec::new(),
            delta: vec![f64::NAN; n],
            jac: Vec::new(),
            rows,
            masked: vec![0.0; m * n],
            res,
            mat: vec![0.0; m * m],
            rhs: vec![0.0; m],
            resid: vec![0.0; m],
            free: (0..n).filter(|i| !held[*i]).collect(),
            held,
            rlo: Vec::new(),
            rhi: Vec::new(),
        }
    }

    /// The fixed-length dual steps are the general ones, to the bit, with and without held
    /// columns.
    #[test]
    fn fixed_length_dual_steps_equal_the_general_ones_to_the_bit() {
        for seed in 0..50u64 {
            for held in [&[][..], &[3], &[0, 7], &[1, 2, 5]] {
                for lambda in [1e-12, 1e-4, 0.3] {
                    let mut a = workspace(6, 8, held, seed);
                    let mut b = workspace(6, 8, held, seed);
                    assert_eq!(dual_fixed::<6>(&mut a, 8, lambda), dual_fixed_n::<6, 8>(&mut b, lambda));
                    assert_eq!(
                        a.delta.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        b.delta.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                    );
                    let held7: Vec<usize> = held.iter().copied().filter(|&i| i < 7).collect();
                    let mut a = workspace(6, 7, &held7, seed);
                    let mut b = workspace(6, 7, &held7, seed);
                    assert_eq!(dual_fixed::<6>(&mut a, 7, lambda), dual_fixed_n::<6, 7>(&mut b, lambda));
                    assert_eq!(
                        a.delta.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        b.delta.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                    );
                    assert!(a.delta.iter().all(|x| x.is_finite()));
                }
            }
        }
    }
}
