//! The parallelogram lifter: two revolute joints (ankle, knee) whose mimic joints keep the top of
//! the lifter parallel to its base, so that the pair acts as an (x, z) stage.
//!
//! The mechanism is identified from the model itself by FK and then verified: the top must stay
//! parallel to the base and follow `x = x0 + A sin(a) + B sin(k)`, `z = z0 + C cos(a) + D cos(k)`
//! with `|A| = C` and `|B| = D` (links pointing up at zero), at random joint values.

use glam::DVec3;

use crate::chain::Chain;
use crate::error::ModelError;
use crate::model::{JointKind, LinkId, Model, VarId};

/// A parallelogram lifter of a model.
///
/// ```no_run
/// # use ikseed_kinematics::{Lifter, LoadOptions, Model};
/// let model = Model::from_urdf_file("data/robots/seednoid/seednoid.urdf", &LoadOptions::default())?;
/// let lifter = Lifter::from_names(&model, "ankle_joint", "knee_joint", "lifter_base_link", "lifter_top_link")?;
/// let (x, z) = lifter.forward(0.5, -0.5);
/// let back = lifter.inverse(x, z);
/// assert!(back.iter().any(|&(a, k)| (a - 0.5).abs() < 1e-9 && (k + 0.5).abs() < 1e-9));
/// # Ok::<(), ikseed_kinematics::ModelError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Lifter {
    ankle: VarId,
    knee: VarId,
    base: LinkId,
    top: LinkId,
    x0: f64,
    z0: f64,
    y0: f64,
    /// Link lengths (C and D).
    l1: f64,
    l2: f64,
    /// Signs of A and B.
    s1: f64,
    s2: f64,
    limits: [(f64, f64); 2],
}

impl Lifter {
    /// Identifies the lifter between `base` and `top` driven by the variables `ankle` and `knee`.
    pub fn new(model: &Model, ankle: VarId, knee: VarId, base: LinkId, top: LinkId) -> Result<Lifter, ModelError> {
        let chain = Chain::new(model, base, top)?;
        let vars = chain.variables();
        if vars.len() != 2 || !vars.contains(&ankle) || !vars.contains(&knee) {
            return Err(ModelError::Mechanism(format!(
                "the lifter from '{}' to '{}' must be moved by exactly '{}' and '{}'",
                model.link(base).name,
                model.link(top).name,
                model.variable(ankle).name,
                model.variable(knee).name
            )));
        }
        for v in [ankle, knee] {
            let j = model.joint(model.variable(v).joint);
            if !matches!(j.kind, JointKind::Revolute | JointKind::Continuous) {
                return Err(ModelError::Mechanism(format!("lifter joint '{}' is not revolute", j.name)));
            }
        }
        let mut q = model.zero_configuration();
        let mut at = |a: f64, k: f64| {
            q[ankle.index()] = a;
            q[knee.index()] = k;
            chain.fk(&q)
        };
        let h = std::f64::consts::FRAC_PI_2;
        let p00 = at(0.0, 0.0).translation;
        let pa = at(h, 0.0).translation;
        let pk = at(0.0, h).translation;
        let c = p00.z - pa.z;
        let d = p00.z - pk.z;
        let a = pa.x - p00.x;
        let b = pk.x - p00.x;
        let x0 = p00.x;
        let z0 = p00.z - c - d;
        let fits = c > 1e-6 && d > 1e-6 && (a.abs() - c).abs() < 1e-9 && (b.abs() - d).abs() < 1e-9;
        let lifter = Lifter {
            ankle,
            knee,
            base,
            top,
            x0,
            z0,
            y0: p00.y,
            l1: c,
            l2: d,
            s1: a.signum(),
            s2: b.signum(),
            limits: [
                (model.variable(ankle).lower, model.variable(ankle).upper),
                (model.variable(knee).lower, model.variable(knee).upper),
            ],
        };
        // Verify at a spread of joint values.
        let mut worst = if fits { 0.0f64 } else { f64::INFINITY };
        for i in 0..25 {
            let a = -1.3 + 0.11 * i as f64;
            let k = 1.1 - 0.09 * i as f64;
            let pose = at(a, k);
            let (x, z) = lifter.forward(a, k);
            let rot_err =
                (pose.matrix3 - glam::DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |m, e| m.max(e.abs()));
            let pos_err = (pose.translation - DVec3::new(x, lifter.y0, z)).length();
            worst = worst.max(rot_err).max(pos_err);
        }
        if worst > 1e-9 {
            return Err(ModelError::Mechanism(format!(
                "the joints '{}' and '{}' between '{}' and '{}' do not form a parallelogram lifter (model error {worst:.2e})",
                model.variable(ankle).name,
                model.variable(knee).name,
                model.link(base).name,
                model.link(top).name
            )));
        }
        Ok(lifter)
    }

    /// Identifies the lifter from joint and link names.
    pub fn from_names(model: &Model, ankle: &str, knee: &str, base: &str, top: &str) -> Result<Lifter, ModelError> {
        Self::new(model, model.variable_id(ankle)?, model.variable_id(knee)?, model.link_id(base)?, model.link_id(top)?)
    }

    /// The ankle variable.
    pub fn ankle(&self) -> VarId {
        self.ankle
    }

    /// The knee variable.
    pub fn knee(&self) -> VarId {
        self.knee
    }

    /// The lifter base link.
    pub fn base(&self) -> LinkId {
        self.base
    }

    /// The lifter top link.
    pub fn top(&self) -> LinkId {
        self.top
    }

    /// The link lengths `(ankle-to-knee, knee-to-top)`.
    pub fn lengths(&self) -> (f64, f64) {
        (self.l1, self.l2)
    }

    /// The (x, z) of the top relative to the base for ankle `a` and knee `k`.
    #[inline]
    pub fn forward(&self, a: f64, k: f64) -> (f64, f64) {
        let (sa, ca) = crate::math::sin_cos(a);
        let (sk, ck) = crate::math::sin_cos(k);
        (self.x0 + self.s1 * self.l1 * sa + self.s2 * self.l2 * sk, self.z0 + self.l1 * ca + self.l2 * ck)
    }

    /// Both branches `(ankle, knee)` that put the top at (x, z), without regard to limits; empty
    /// when (x, z) is out of reach.
    pub fn inverse(&self, x: f64, z: f64) -> Vec<(f64, f64)> {
        let (dx, dz) = (x - self.x0, z - self.z0);
        let r = (dx * dx + dz * dz).sqrt();
        let (l1, l2) = (self.l1, self.l2);
        if r > l1 + l2 + 1e-12 || r < (l1 - l2).abs() - 1e-12 || r == 0.0 {
            return Vec::new();
        }
        let phi = dx.atan2(dz);
        let cos_d = ((l1 * l1 + r * r - l2 * l2) / (2.0 * l1 * r)).clamp(-1.0, 1.0);
        let delta = cos_d.acos();
        let mut out = Vec::with_capacity(2);
        for sign in [1.0, -1.0] {
            let alpha = phi + sign * delta;
            let (v2x, v2z) = (dx - l1 * alpha.sin(), dz - l1 * alpha.cos());
            let kappa = v2x.atan2(v2z);
            let sol = (self.s1 * alpha, self.s2 * kappa);
            if delta == 0.0 && !out.is_empty() {
                break;
            }
            out.push(sol);
        }
        out
    }

    /// The branches of [`inverse`](Self::inverse) inside the joint limits.
    pub fn inverse_within_limits(&self, x: f64, z: f64) -> Vec<(f64, f64)> {
        let [(alo, ahi), (klo, khi)] = self.limits;
        self.inverse(x, z)
            .into_iter()
            .filter(|&(a, k)| a >= alo - 1e-12 && a <= ahi + 1e-12 && k >= klo - 1e-12 && k <= khi + 1e-12)
            .map(|(a, k)| (a.clamp(alo, ahi), k.clamp(klo, khi)))
            .collect()
    }

    /// The knee angle that keeps the top at x-offset `x` for ankle `a` (the branch with the knee
    /// link pointing up), if any: how a scenario moves the lifter "only in height".
    pub fn knee_for_x(&self, a: f64, x: f64) -> Option<f64> {
        let s = (x - self.x0 - self.s1 * self.l1 * a.sin()) / (self.s2 * self.l2);
        (s.abs() <= 1.0).then(|| s.asin())
    }
}
