//! Measures of whole robot states: one or several tips (chains and the variables whose motion
//! counts), evaluated from a configuration vector, and their minimum.

use ikseed_kinematics::{Chain, ChainPrefix, JacobianFrame, Model, VarId, VarSubset};

use crate::error::GoodnessError;
use crate::measure::{GoodnessWorkspace, Measure};

/// One tip of a [`GoodnessEvaluator`], compiled: its chain, its columns and their limits.
#[derive(Clone, Debug)]
struct Tip {
    chain: Chain,
    cols: VarSubset,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Tip {
    /// The base-frame Jacobian at `q` into `out`, from the walk `prefix` keeps when there is one
    /// ([`GoodnessEvaluator::hold`]).
    #[inline]
    fn jacobian(&self, prefix: Option<&ChainPrefix>, q: &[f64], out: &mut [[f64; 6]]) {
        match prefix {
            Some(pre) => self.chain.jacobian_prefixed(pre, q, &self.cols, JacobianFrame::Base, out),
            None => self.chain.jacobian(q, &self.cols, JacobianFrame::Base, out),
        };
    }
}

/// A measure over one or several tips of a model, evaluated on full configuration vectors.
///
/// The paper scores a robot state by the minimum goodness over all its targets (both hands,
/// every time step of a scenario): [`GoodnessEvaluator::evaluate`] returns that minimum over the
/// evaluator's tips; [`GoodnessEvaluator::evaluate_each`] gives the value of every tip. Each tip
/// is a [`Chain`] (from any base link; the measures do not depend on the frame) and the
/// [`VarSubset`] of variables whose motion counts: the joints IK may move online. A variable of
/// the subset that does not move the tip gives a zero column (no motion; with fewer than six
/// variables the volume is then 0) but still counts for the limit distances.
///
/// The evaluator is immutable and `Sync`: share it between threads and give each thread its
/// own [`GoodnessWorkspace`] ([`GoodnessEvaluator::workspace`]).
///
/// ```
/// use ikseed_goodness::{GoodnessEvaluator, Measure};
/// use ikseed_kinematics::{Chain, LoadOptions, Model, VarSubset};
/// let urdf = r#"<robot name="planar2">
///   <link name="base"/><link name="upper"/><link name="lower"/>
///   <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
///     <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
/// </robot>"#;
/// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
/// let chain = Chain::from_names(&model, "base", "lower")?;
/// let cols = VarSubset::from_names(&model, &["shoulder", "elbow"])?;
/// let yoshikawa = GoodnessEvaluator::new(&model, Measure::Yoshikawa, vec![(chain, cols)])?;
/// let mut ws = yoshikawa.workspace();
/// // A two-link arm whose second link has zero length: the columns are (0, 0.5, 0, 0, 0, 1) and
/// // (0, 0, 0, 0, 0, 1), and the product of their singular values is 0.5.
/// let f = yoshikawa.evaluate(&[0.0, 1.0], &mut ws)?;
/// assert!((f - 0.5).abs() < 1e-15);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct GoodnessEvaluator {
    measure: Measure,
    tips: Vec<Tip>,
    names: Vec<String>,
    num_vars: usize,
    max_cols: usize,
}

impl GoodnessEvaluator {
    /// An evaluator of `measure` over the given tips of `model`. Errors on an invalid parameter,
    /// no tips, an empty subset, or a chain or subset made for another model.
    pub fn new(
        model: &Model,
        measure: Measure,
        tips: impl IntoIterator<Item = (Chain, VarSubset)>,
    ) -> Result<GoodnessEvaluator, GoodnessError> {
        measure.validate()?;
        let nv = model.num_variables();
        let mut compiled = Vec::new();
        for (i, (chain, cols)) in tips.into_iter().enumerate() {
            let link = model.links().get(chain.tip().index()).map_or_else(String::new, |l| l.name.clone());
            if chain.model_len() != nv {
                return Err(GoodnessError::ModelMismatch {
                    tip: i,
                    link,
                    what: "chain",
                    expected: nv,
                    got: chain.model_len(),
                });
            }
            if cols.model_len() != nv {
                return Err(GoodnessError::ModelMismatch {
                    tip: i,
                    link,
                    what: "variable subset",
                    expected: nv,
                    got: cols.model_len(),
                });
            }
            if cols.is_empty() {
                return Err(GoodnessError::EmptySubset { tip: i, link });
            }
            let lower = cols.vars().iter().map(|v| model.variable(*v).lower).collect();
            let upper = cols.vars().iter().map(|v| model.variable(*v).upper).collect();
            compiled.push(Tip { chain, cols, lower, upper });
        }
        if compiled.is_empty() {
            return Err(GoodnessError::NoTips);
        }
        let max_cols = compiled.iter().map(|t| t.cols.len()).max().unwrap_or(0);
        Ok(GoodnessEvaluator {
            measure,
            tips: compiled,
            names: model.variable_names().map(str::to_string).collect(),
            num_vars: nv,
            max_cols,
        })
    }

    /// The measure.
    pub fn measure(&self) -> Measure {
        self.measure
    }

    /// The number of tips.
    pub fn num_tips(&self) -> usize {
        self.tips.len()
    }

    /// A workspace sized for this evaluator.
    pub fn workspace(&self) -> GoodnessWorkspace {
        GoodnessWorkspace::new(self.max_cols)
    }

    fn check(&self, q: &[f64], ws: &mut GoodnessWorkspace) -> Result<(), GoodnessError> {
        if q.len() != self.num_vars {
            return Err(GoodnessError::WrongLength { what: "configuration", expected: self.num_vars, got: q.len() });
        }
        if let Some((i, &x)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(GoodnessError::NonFinite { variable: self.names[i].clone(), value: x });
        }
        ws.reserve(self.max_cols);
        Ok(())
    }

    /// Keeps in `ws` the walk down each tip's chain at `q` as far as the first joint that one
    /// of `varying` moves, for the evaluations that follow: a configuration with the same
    /// values on those joints starts its Jacobian there (a seed generator scoring many arm
    /// states at one trunk state walks the trunk once). Values are the same, to the bit, with
    /// or without it; a configuration that differs on a held joint, or an evaluator other than
    /// this one using `ws`, walks from the base as usual. Errors as
    /// [`evaluate`](Self::evaluate) on a bad `q`.
    ///
    /// ```
    /// use ikseed_goodness::{GoodnessEvaluator, Measure};
    /// use ikseed_kinematics::{Chain, LoadOptions, Model, VarSubset};
    /// let urdf = r#"<robot name="planar3">
    ///   <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
    ///   <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    ///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    ///   <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    ///     <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    ///   <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
    ///     <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    /// </robot>"#;
    /// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
    /// let chain = Chain::from_names(&model, "base", "c")?;
    /// let eval = GoodnessEvaluator::new(&model, Measure::Yoshikawa, vec![(chain, VarSubset::all(&model))])?;
    /// let mut ws = eval.workspace();
    /// let before = eval.evaluate(&[0.3, 1.0, -0.5], &mut ws)?;
    /// // j1 stays at 0.3 for a while: walk it once.
    /// let varying = [model.variable_id("j2")?, model.variable_id("j3")?];
    /// eval.hold(&[0.3, 0.0, 0.0], &varying, &mut ws)?;
    /// assert_eq!(eval.evaluate(&[0.3, 1.0, -0.5], &mut ws)?, before);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn hold(&self, q: &[f64], varying: &[VarId], ws: &mut GoodnessWorkspace) -> Result<(), GoodnessError> {
        self.check(q, ws)?;
        ws.prefixes.resize_with(self.tips.len(), Default::default);
        for (tip, prefix) in self.tips.iter().zip(ws.prefixes.iter_mut()) {
            tip.chain.prefix(q, &tip.cols, |v| varying.contains(&v), prefix);
        }
        Ok(())
    }

    #[inline]
    fn eval_tip(&self, t: usize, q: &[f64], ws: &mut GoodnessWorkspace) -> f64 {
        let tip = &self.tips[t];
        let n = tip.cols.len();
        for (slot, v) in ws.values[..n].iter_mut().zip(tip.cols.vars()) {
            *slot = q[v.index()];
        }
        // The joint-value part first: a measure that is 0 whatever the Jacobian (the paper's
        // goodness with a variable at a limit) skips computing it.
        let Some(factor) = self.measure.joint_factor(&ws.values[..n], &tip.lower, &tip.upper, &mut ws.scratch) else {
            return 0.0;
        };
        tip.jacobian(ws.prefixes.get(t), q, &mut ws.jac[..n]);
        self.measure.eval_with(&ws.jac[..n], factor, &mut ws.scratch)
    }

    /// The minimum of the measure over the tips at configuration `q` (a full configuration
    /// vector of the model). Allocates nothing. Errors when `q` has the wrong length or a
    /// non-finite value, naming the variable.
    pub fn evaluate(&self, q: &[f64], ws: &mut GoodnessWorkspace) -> Result<f64, GoodnessError> {
        self.check(q, ws)?;
        let mut best = f64::INFINITY;
        for t in 0..self.tips.len() {
            let f = self.eval_tip(t, q, ws);
            if f < best {
                best = f;
            }
            if best <= 0.0 {
                break;
            }
        }
        Ok(best)
    }

    /// [`evaluate`](Self::evaluate) of several configurations, written into `out` (one value per
    /// configuration, each equal to `evaluate`'s to the bit): the Jacobians and the paper's
    /// goodness are computed four configurations at a time, side by side, faster than one by one
    /// (`paper_batch4` in `cargo xtask bench --layer goodness`; `docs/benchmarks.md`). This is the
    /// call for scoring many candidates of one target. An invalid configuration is an error
    /// (naming it) and leaves `out` unspecified.
    ///
    /// ```
    /// use ikseed_goodness::{GoodnessEvaluator, Measure};
    /// use ikseed_kinematics::{Chain, LoadOptions, Model, VarSubset};
    /// let urdf = r#"<robot name="planar2">
    ///   <link name="base"/><link name="upper"/><link name="lower"/>
    ///   <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    ///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    ///   <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    ///     <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    /// </robot>"#;
    /// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
    /// let chain = Chain::from_names(&model, "base", "lower")?;
    /// let cols = VarSubset::from_names(&model, &["shoulder", "elbow"])?;
    /// let eval = GoodnessEvaluator::new(&model, Measure::PAPER, vec![(chain, cols)])?;
    /// let mut ws = eval.workspace();
    /// let (a, b, c) = ([0.0, 1.0], [0.5, -2.0], [2.9, 0.3]);
    /// let mut out = [0.0; 3];
    /// eval.evaluate_many(&[&a, &b, &c], &mut ws, &mut out)?;
    /// for (q, f) in [a, b, c].iter().zip(out) {
    ///     assert_eq!(f.to_bits(), eval.evaluate(q, &mut ws)?.to_bits());
    /// }
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn evaluate_many(
        &self,
        qs: &[&[f64]],
        ws: &mut GoodnessWorkspace,
        out: &mut [f64],
    ) -> Result<(), GoodnessError> {
        if out.len() != qs.len() {
            return Err(GoodnessError::WrongLength {
                what: "output (one per configuration)",
                expected: qs.len(),
                got: out.len(),
            });
        }
        for q in qs {
            self.check(q, ws)?;
        }
        out.fill(f64::INFINITY);
        for t in 0..self.tips.len() {
            for (q4, o4) in qs.chunks(4).zip(out.chunks_mut(4)) {
                self.eval_tip4(t, q4, ws, o4);
            }
        }
        Ok(())
    }

    /// Up to four lanes of [`eval_tip`](Self::eval_tip), each folded into its running minimum
    /// `out[l]` as [`evaluate`](Self::evaluate) folds its tips (a lane already at or below 0 is
    /// settled and skipped).
    fn eval_tip4(&self, t: usize, qs: &[&[f64]], ws: &mut GoodnessWorkspace, out: &mut [f64]) {
        let tip = &self.tips[t];
        let n = tip.cols.len();
        if ws.jac4.len() < 4 * n {
            ws.jac4.resize(4 * n, [0.0; 6]);
            ws.d4.resize(4 * n, 0.0);
        }
        let fold = |o: &mut f64, f: f64| {
            if f < *o {
                *o = f;
            }
        };
        let mut live = [false; 4];
        let mut factor = [0.0; 4];
        for (l, q) in qs.iter().enumerate() {
            if out[l] <= 0.0 {
                continue;
            }
            for (slot, v) in ws.values[..n].iter_mut().zip(tip.cols.vars()) {
                *slot = q[v.index()];
            }
            match self.measure.joint_factor(&ws.values[..n], &tip.lower, &tip.upper, &mut ws.scratch) {
                None => fold(&mut out[l], 0.0),
                Some(f) => {
                    factor[l] = f;
                    live[l] = true;
                    ws.d4[l * n..(l + 1) * n].copy_from_slice(&ws.scratch.d[..n]);
                }
            }
        }
        let Some(first) = live.iter().position(|&x| x) else { return };
        // Lanes without a Jacobian borrow the first live lane's (their values are ignored).
        let lane = |l: usize| if live[l] { l } else { first };
        let batched = live.iter().filter(|&&x| x).count() > 1;
        if batched {
            let q4: [&[f64]; 4] = std::array::from_fn(|l| qs[lane(l)]);
            let (a, rest) = ws.jac4[..4 * n].split_at_mut(n);
            let (b, rest) = rest.split_at_mut(n);
            let (c, d) = rest.split_at_mut(n);
            match ws.prefixes.get(t) {
                Some(pre) => tip.chain.jacobian4_prefixed(pre, q4, &tip.cols, [a, b, c, d]),
                None => tip.chain.jacobian4(q4, &tip.cols, [a, b, c, d]),
            }
        } else {
            tip.jacobian(ws.prefixes.get(t), qs[first], &mut ws.jac4[first * n..(first + 1) * n]);
        }
        let jacs: [&[[f64; 6]]; 4] = std::array::from_fn(|l| &ws.jac4[lane(l) * n..(lane(l) + 1) * n]);
        let ds: [&[f64]; 4] = std::array::from_fn(|l| &ws.d4[lane(l) * n..(lane(l) + 1) * n]);
        let batch = if batched { self.measure.eval_with4(jacs, ds) } else { None };
        match batch {
            Some(values) => {
                for l in 0..qs.len() {
                    if live[l] {
                        fold(&mut out[l], values[l]);
                    }
                }
            }
            None => {
                for l in 0..qs.len() {
                    if live[l] {
                        ws.scratch.d[..n].copy_from_slice(&ws.d4[l * n..(l + 1) * n]);
                        let f = self.measure.eval_with(&ws.jac4[l * n..(l + 1) * n], factor[l], &mut ws.scratch);
                        fold(&mut out[l], f);
                    }
                }
            }
        }
    }

    /// The measure of every tip at `q`, written into `out` (one entry per tip, in order).
    pub fn evaluate_each(&self, q: &[f64], ws: &mut GoodnessWorkspace, out: &mut [f64]) -> Result<(), GoodnessError> {
        if out.len() != self.tips.len() {
            return Err(GoodnessError::WrongLength {
                what: "output (one per tip)",
                expected: self.tips.len(),
                got: out.len(),
            });
        }
        self.check(q, ws)?;
        for (t, o) in out.iter_mut().enumerate() {
            *o = self.eval_tip(t, q, ws);
        }
        Ok(())
    }
}
