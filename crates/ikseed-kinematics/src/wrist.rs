//! The analytic spherical-wrist solver: three revolute joints whose axes meet in one point.
//!
//! Given the orientation of the lower-arm link (the link before the wrist) and the target
//! orientation of the hand, it returns both branches of the three wrist angles. Other wrist
//! joints (such as the Seednoid's nearly fixed `wrist_p`) are held at given values and fold into
//! constant rotations. The solver is general in the axes: Z-X-Z, Z-Y-X or any other triple whose
//! consecutive axes are not parallel.

use glam::{DAffine3, DMat3, DVec3};

use crate::error::ModelError;
use crate::math::{rotation_about, sin_cos};
use crate::model::{JointId, JointKind, LinkId, Model, VarId};

/// Up to two wrist solutions (the two branches), angles in (-pi, pi].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WristSolutions {
    sols: [[f64; 3]; 2],
    len: u8,
    /// True when the first and third axes line up (the wrist singularity): the angles of joints
    /// 1 and 3 are then only determined in sum, and joint 1 was set to the hint.
    pub singular: bool,
}

impl WristSolutions {
    /// The solutions, as `[joint1, joint2, joint3]` each.
    pub fn as_slice(&self) -> &[[f64; 3]] {
        &self.sols[..self.len as usize]
    }

    /// The number of solutions (0, 1 or 2).
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when there is no solution.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The hand orientation prepared for many solves against different lower-arm orientations
/// ([`SphericalWrist::prepare_hand`]): the hand-dependent half of the solve, computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreparedHand {
    /// `H A3^T (A1 A2)^T` (times `C^T` for an Euler-type wrist).
    q: DMat3,
    /// `q b3` (other wrists): with the lower arm, the middle angle's check.
    qp: DVec3,
}

/// The frame that turns an Euler-type wrist (first and last axes equal at zero angles, the middle
/// one orthogonal to them: Z-X-Z, Z-Y-Z, X-Y-X, ...) into Z-X-Z: `C u = z`, `C b2 = x`.
#[derive(Clone, Copy, Debug)]
struct EulerFrame {
    /// `A0 C^T`: folds into the lower-arm orientation.
    a0ct: DMat3,
    /// `(A1 A2 A3)^T C^T`, the hand side.
    hand: DMat3,
    /// `b3 . u` (+1 or -1): the last axis runs with or against the first.
    s3: f64,
}

/// A spherical wrist of a model: `R_lower * A0 * Rot(a1, t1) * A1 * Rot(a2, t2) * A2 * Rot(a3, t3) * A3 = R_hand`.
#[derive(Clone, Debug)]
pub struct SphericalWrist {
    lower_arm: LinkId,
    hand: LinkId,
    joints: [JointId; 3],
    vars: [VarId; 3],
    a0: DMat3,
    a3: DMat3,
    /// a1 in the frame after A0.
    u: DVec3,
    /// Axis 2 in the frame after A0 (A1 a2).
    b2: DVec3,
    /// Axis 3 in the frame after A0 (A1 A2 a3).
    b3: DVec3,
    /// A1 A2: the rotation between the first and last wrist joint frames at zero angles.
    a12: DMat3,
    center_in_lower: DVec3,
    center_in_hand: DVec3,
    lower_to_hand_zero: DAffine3,
    euler: Option<EulerFrame>,
    /// The frame `C` of a Tait-Bryan wrist (three mutually orthogonal axes at zero angles:
    /// Z-X-Y, TALOS's), built as for an Euler-type wrist (`C u = z`, `C b2 = x`; then
    /// `C b3 = s3 y`): its closed form ([`SphericalWrist::solve_tait`]).
    tait: Option<EulerFrame>,
    /// A wrist that is not of the Euler type but whose middle axis is orthogonal to the first and
    /// the last (Tait-Bryan: Z-X-Y, TALOS's): `A0 u` and the phase `phi` with
    /// `u . (G b3) = cos(t2 - phi)`, so that the middle angle is checked before a solve.
    middle: Option<MiddlePhase>,
}

/// The middle angle of a wrist whose middle axis `b2` is orthogonal to the first `u` and the last
/// `b3`: `G b3 = R(u, t1) R(b2, t2) b3`, so `u . G b3 = u . R(b2, t2) b3 = (u . b3) cos t2 +
/// (u . (b2 x b3)) sin t2 = cos(t2 - phi)` (`u` and `b3` are unit vectors in the plane normal to
/// `b2`): one dot product tells whether any middle angle within the limits can solve the wrist.
#[derive(Clone, Copy, Debug)]
struct MiddlePhase {
    /// `A0 u`, to dot with the lower-arm orientation.
    a0u: DVec3,
    phi: f64,
}

/// Tolerance for the axes meeting in a point (m).
const INTERSECTION_TOL: f64 = 1e-9;

impl SphericalWrist {
    /// Builds the solver for the joints between `lower_arm` and `hand`: `wrist` are the three
    /// moving wrist joints in chain order; `held` gives a value for every other moving joint on
    /// that path. Errors when the path has other moving joints, a wrist joint is not a revolute
    /// joint, two consecutive axes are parallel, or the axes do not meet in one point.
    pub fn new(
        model: &Model,
        lower_arm: LinkId,
        hand: LinkId,
        wrist: [JointId; 3],
        held: &[(JointId, f64)],
    ) -> Result<SphericalWrist, ModelError> {
        let path = model.joints_between(lower_arm, hand)?;
        let mut acc = DAffine3::IDENTITY;
        let mut consts: Vec<DAffine3> = Vec::new();
        let mut axes: Vec<DVec3> = Vec::new();
        let mut found = Vec::new();
        for jid in path {
            let j = model.joint(jid);
            if let Some(k) = wrist.iter().position(|&w| w == jid) {
                if !matches!(j.kind, JointKind::Revolute | JointKind::Continuous) || j.mimic.is_some() {
                    return Err(ModelError::Mechanism(format!(
                        "wrist joint '{}' must be a revolute or continuous joint that is not a mimic",
                        j.name
                    )));
                }
                if found.len() != k {
                    return Err(ModelError::Mechanism(format!("wrist joint '{}' is out of chain order", j.name)));
                }
                found.push(jid);
                consts.push(acc * j.origin);
                axes.push(j.axis);
                acc = DAffine3::IDENTITY;
                continue;
            }
            match j.kind {
                JointKind::Fixed => acc *= j.origin,
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                    let value = match held.iter().find(|(h, _)| *h == jid) {
                        Some(&(_, v)) => v,
                        None => match j.mimic {
                            Some(m) => {
                                let src = held.iter().find(|(h, _)| *h == m.source).map(|&(_, v)| v).ok_or_else(|| {
                                    ModelError::Mechanism(format!(
                                        "joint '{}' between the lower arm and the hand is neither a wrist joint nor held",
                                        j.name
                                    ))
                                })?;
                                m.multiplier * src + m.offset
                            }
                            None => {
                                return Err(ModelError::Mechanism(format!(
                                    "joint '{}' between the lower arm and the hand is neither a wrist joint nor held",
                                    j.name
                                )));
                            }
                        },
                    };
                    let motion = if j.kind == JointKind::Prismatic {
                        DAffine3::from_translation(j.axis * value)
                    } else {
                        let (s, c) = sin_cos(value);
                        DAffine3::from_mat3(rotation_about(j.axis, s, c))
                    };
                    acc = acc * j.origin * motion;
                }
                _ => {
                    return Err(ModelError::Mechanism(format!(
                        "joint '{}' between the lower arm and the hand is a multi-DOF joint",
                        j.name
                    )));
                }
            }
        }
        if found.len() != 3 {
            let names: Vec<&str> = wrist.iter().map(|&w| model.joint(w).name.as_str()).collect();
            return Err(ModelError::Mechanism(format!(
                "the wrist joints {names:?} are not all on the path from '{}' to '{}'",
                model.link(lower_arm).name,
                model.link(hand).name
            )));
        }
        consts.push(acc);
        // Axis lines at zero wrist angles, in the lower-arm frame.
        let mut frame = DAffine3::IDENTITY;
        let mut lines = Vec::new();
        for k in 0..3 {
            frame *= consts[k];
            lines.push((frame.translation, (frame.matrix3 * axes[k]).normalize()));
        }
        let lower_to_hand_zero = frame * consts[3];
        for k in 0..3 {
            let d1 = lines[k].1;
            let d2 = lines[(k + 1) % 3].1;
            if k < 2 && d1.cross(d2).length() < 1e-6 {
                return Err(ModelError::Mechanism(format!(
                    "the axes of wrist joints '{}' and '{}' are parallel",
                    model.joint(wrist[k]).name,
                    model.joint(wrist[k + 1]).name
                )));
            }
        }
        // Least-squares meeting point: sum (I - d d^T) c = sum (I - d d^T) p.
        let mut m = DMat3::ZERO;
        let mut rhs = DVec3::ZERO;
        for (p, d) in &lines {
            let proj = DMat3::IDENTITY - DMat3::from_cols(*d * d.x, *d * d.y, *d * d.z);
            m += proj;
            rhs += proj * *p;
        }
        let center = m.inverse() * rhs;
        for (k, (p, d)) in lines.iter().enumerate() {
            let off = (center - *p) - *d * d.dot(center - *p);
            if off.length() > INTERSECTION_TOL {
                return Err(ModelError::Mechanism(format!(
                    "the axis of wrist joint '{}' misses the wrist centre by {:.3e} m: not a spherical wrist",
                    model.joint(wrist[k]).name,
                    off.length()
                )));
            }
        }
        let a0 = consts[0].matrix3;
        let a1 = consts[1].matrix3;
        let a2 = consts[2].matrix3;
        let a3 = consts[3].matrix3;
        let vars = [
            model.joint(wrist[0]).variables[0],
            model.joint(wrist[1]).variables[0],
            model.joint(wrist[2]).variables[0],
        ];
        let (u, b2, b3) = (axes[0], a1 * axes[1], a1 * a2 * axes[2]);
        let euler = (u.cross(b3).length() < 1e-12 && u.dot(b2).abs() < 1e-12).then(|| {
            // Rows of C: b2, u x b2, u.
            let c = DMat3::from_cols(b2, u.cross(b2), u).transpose();
            EulerFrame {
                a0ct: a0 * c.transpose(),
                hand: (a1 * a2 * a3).transpose() * c.transpose(),
                s3: b3.dot(u).signum(),
            }
        });
        let middle = (euler.is_none() && u.dot(b2).abs() < 1e-12 && b2.dot(b3).abs() < 1e-12)
            .then(|| MiddlePhase { a0u: a0 * u, phi: u.dot(b2.cross(b3)).atan2(u.dot(b3)) });
        let tait = (middle.is_some() && u.dot(b3).abs() < 1e-12).then(|| {
            let c = DMat3::from_cols(b2, u.cross(b2), u).transpose();
            EulerFrame {
                a0ct: a0 * c.transpose(),
                hand: (a1 * a2 * a3).transpose() * c.transpose(),
                s3: b3.dot(u.cross(b2)).signum(),
            }
        });
        Ok(SphericalWrist {
            euler,
            tait,
            middle,
            lower_arm,
            hand,
            joints: wrist,
            vars,
            a0,
            a3,
            u: axes[0],
            b2: a1 * axes[1],
            b3: a1 * a2 * axes[2],
            a12: a1 * a2,
            center_in_lower: center,
            center_in_hand: lower_to_hand_zero.inverse().transform_point3(center),
            lower_to_hand_zero,
        })
    }

    /// Builds the solver from joint and link names.
    pub fn from_names(
        model: &Model,
        lower_arm: &str,
        hand: &str,
        wrist: [&str; 3],
        held: &[(&str, f64)],
    ) -> Result<SphericalWrist, ModelError> {
        let w = [model.joint_id(wrist[0])?, model.joint_id(wrist[1])?, model.joint_id(wrist[2])?];
        let h = held.iter().map(|(n, v)| Ok((model.joint_id(n)?, *v))).collect::<Result<Vec<_>, ModelError>>()?;
        Self::new(model, model.link_id(lower_arm)?, model.link_id(hand)?, w, &h)
    }

    /// The lower-arm link.
    pub fn lower_arm(&self) -> LinkId {
        self.lower_arm
    }

    /// The hand link.
    pub fn hand(&self) -> LinkId {
        self.hand
    }

    /// The three wrist joints.
    pub fn joints(&self) -> [JointId; 3] {
        self.joints
    }

    /// The variables of the three wrist joints.
    pub fn variables(&self) -> [VarId; 3] {
        self.vars
    }

    /// The wrist centre in the lower-arm link frame.
    pub fn center_in_lower_arm(&self) -> DVec3 {
        self.center_in_lower
    }

    /// The wrist centre in the hand link frame: `hand_pose * center_in_hand` is the wrist centre
    /// a hand pose demands.
    pub fn center_in_hand(&self) -> DVec3 {
        self.center_in_hand
    }

    /// The pose of the hand relative to the lower-arm link at wrist angles `t` (held joints at
    /// their values).
    pub fn forward(&self, t: [f64; 3]) -> DMat3 {
        let r = |a: DVec3, x: f64| {
            let (s, c) = sin_cos(x);
            rotation_about(a, s, c)
        };
        // A0 R(u) A1 R(a2) A2 R(a3) A3 = A0 R(u) R(b2) R(b3) A1 A2 A3.
        self.a0 * r(self.u, t[0]) * r(self.b2, t[1]) * r(self.b3, t[2]) * self.a12 * self.a3
    }

    /// The first wrist joint's axis in the lower-arm frame and the last one's in the hand frame.
    /// Both are constant (each joint turns about its own axis): in any frame they are the
    /// lower-arm and the hand rotation times these.
    pub fn outer_axes(&self) -> (DVec3, DVec3) {
        (self.a0 * self.u, self.a3.transpose() * (self.a12.transpose() * self.b3))
    }

    /// True for an Euler-type wrist (the first and last axes equal at zero angles, the middle
    /// one orthogonal to them). The middle axis is then orthogonal to the other two in every
    /// configuration: their normalised cross product, up to its sign.
    pub fn is_euler(&self) -> bool {
        self.euler.is_some()
    }

    /// The pose of the hand relative to the lower-arm link at zero wrist angles.
    pub fn zero_offset(&self) -> DAffine3 {
        self.lower_to_hand_zero
    }

    /// Both branches of the wrist angles that turn the lower-arm orientation `lower` into the
    /// hand orientation `hand` (both in the same frame). At the singularity joint 1 takes
    /// `hint1`. An orientation the wrist cannot reach exactly (possible only when consecutive
    /// axes are not orthogonal) gives no solution.
    pub fn solve(&self, lower: &DMat3, hand: &DMat3, hint1: f64) -> WristSolutions {
        self.solve_prepared(lower, &self.prepare_hand(hand), hint1)
    }

    /// The hand-dependent half of [`solve`](Self::solve), for solving one hand orientation
    /// against many lower-arm orientations (the arm-initial-guess provider's case).
    #[inline]
    pub fn prepare_hand(&self, hand: &DMat3) -> PreparedHand {
        match self.euler.as_ref().or(self.tait.as_ref()) {
            Some(e) => PreparedHand { q: *hand * e.hand, qp: DVec3::ZERO },
            None => {
                let q = *hand * self.a3.transpose() * self.a12.transpose();
                PreparedHand { q, qp: q * self.b3 }
            }
        }
    }

    /// [`solve`](Self::solve) with a prepared hand orientation. Euler-type wrists (the first and
    /// last axes equal at zero angles and the middle one orthogonal to them, as the Seednoid's
    /// Z-X-Z) use a closed form: one matrix product, a square root, three `atan2` and one
    /// `sin_cos`; Tait-Bryan wrists (Z-X-Y) one of the same cost; other wrists the general
    /// two-rotation subproblem.
    #[inline]
    pub fn solve_prepared(&self, lower: &DMat3, hand: &PreparedHand, hint1: f64) -> WristSolutions {
        if let Some(e) = &self.euler {
            return self.solve_euler(e, lower, hand, hint1, &WristLimits::UNBOUNDED);
        }
        if let Some(e) = &self.tait {
            return self.solve_tait(e, lower, hand, hint1, &WristLimits::UNBOUNDED);
        }
        self.solve_general(lower, hand, hint1, None)
    }

    /// The general two-rotation solve; with `limits`, each branch stops at its first angle
    /// outside them (each angle moved into its range as [`angle_within`] does), so a branch the
    /// limits reject costs no more than its angles up to that one. The angles it returns are the
    /// same, to the bit, as solving without limits and then filtering.
    #[inline(always)]
    fn solve_general(
        &self,
        lower: &DMat3,
        hand: &PreparedHand,
        hint1: f64,
        limits: Option<&[(f64, f64); 3]>,
    ) -> WristSolutions {
        let within = |t: f64, k: usize| match limits {
            Some(l) => angle_within(t, l[k].0, l[k].1),
            None => Some(t),
        };
        // R(u,t1) R(b2,t2) R(b3,t3) = A0^T L^T H A3^T (A1 A2)^T =: G.
        let g = self.a0.transpose() * lower.transpose() * hand.q;
        let (u, v, p) = (self.u, self.b2, self.b3);
        let q = g * p;
        let k = u.dot(v);
        let den = 1.0 - k * k;
        let (uq, vp) = (u.dot(q), v.dot(p));
        let alpha = (uq - k * vp) / den;
        let beta = (vp - k * uq) / den;
        let uxv = u.cross(v);
        // gamma^2 three ways; near the singularity gamma is tiny and the direct formula cancels
        // badly, so take the one that subtracts the smallest term. With |c x u| = |q x u| and
        // |c x v| = |p x v|: gamma^2 = |q x u|^2 / (1 - k^2) - beta^2 = |p x v|^2 / (1 - k^2) - alpha^2.
        let s2 = uxv.length_squared();
        let gamma2 = if beta * beta <= alpha * alpha {
            q.cross(u).length_squared() / s2 - beta * beta
        } else {
            p.cross(v).length_squared() / s2 - alpha * alpha
        };
        let gamma2 = if gamma2.is_finite() {
            gamma2
        } else {
            (p.length_squared() - alpha * alpha - beta * beta - 2.0 * alpha * beta * k) / s2
        };
        let mut out = WristSolutions { sols: [[0.0; 3]; 2], len: 0, singular: false };
        if gamma2 < -1e-9 {
            return out;
        }
        let gamma = gamma2.max(0.0).sqrt();
        let branches: &[f64] = if gamma == 0.0 { &[1.0] } else { &[1.0, -1.0] };
        for &sign in branches {
            let c = u * alpha + v * beta + uxv * (gamma * sign);
            let t2 = subproblem1(v, p, c);
            // Rotate c to q about u.
            let cp = c - u * u.dot(c);
            let qp = q - u * u.dot(q);
            let singular = cp.length() < 1e-9 || qp.length() < 1e-9;
            out.singular |= singular;
            let Some(a2) = within(wrap(t2), 1) else { continue };
            let t1 = if singular { hint1 } else { u.dot(cp.cross(qp)).atan2(cp.dot(qp)) };
            let Some(a1) = within(wrap(t1), 0) else { continue };
            // The rest of the rotation is about b3.
            let r1 = rot(u, t1);
            let r2 = rot(v, t2);
            let m = r2.transpose() * r1.transpose() * g;
            let w = p.any_orthonormal_vector();
            let t3 = p.dot(w.cross(m * w)).atan2(w.dot(m * w));
            let Some(a3) = within(wrap(t3), 2) else { continue };
            out.sols[out.len as usize] = [a1, a2, a3];
            out.len += 1;
        }
        out
    }
}

impl SphericalWrist {
    /// The solutions of [`solve_prepared`](Self::solve_prepared) that lie inside the joint
    /// limits, in the same order, each angle replaced by its representative inside its range
    /// ([`angle_within`]): the same values, to the bit, as solving and then filtering. An
    /// Euler-type wrist checks as it goes: the middle angle's cosine first (one dot product,
    /// against the bounds [`WristLimits::new`] derived), then each angle as soon as it is known,
    /// so a sample whose wrist cannot reach the hand costs a fraction of a solve; a Tait-Bryan
    /// wrist the same with the middle angle's sine (against [`limits`](Self::limits)' range).
    #[inline]
    pub fn solve_within(&self, lower: &DMat3, hand: &PreparedHand, hint1: f64, limits: &WristLimits) -> WristSolutions {
        let lim = &limits.limits;
        if let Some(e) = &self.tait {
            return self.solve_tait(e, lower, hand, hint1, limits);
        }
        let Some(e) = &self.euler else {
            if !self.middle_within(lower, hand, limits) {
                return WristSolutions { sols: [[0.0; 3]; 2], len: 0, singular: false };
            }
            return self.solve_general(lower, hand, hint1, Some(lim));
        };
        self.solve_euler(e, lower, hand, hint1, limits)
    }
}

impl SphericalWrist {
    /// False when [`solve_within`](Self::solve_within) certainly finds no solution, from the
    /// first check it makes (an Euler-type wrist's middle-angle cosine against the limits: one
    /// dot product); true otherwise. For a cheap test before work that only a solvable wrist
    /// needs.
    #[inline]
    pub fn may_solve_within(&self, lower: &DMat3, hand: &PreparedHand, limits: &WristLimits) -> bool {
        match (&self.euler, &self.tait) {
            (Some(e), _) => middle_cosine_within(e, lower, hand, limits).is_some(),
            (None, Some(e)) => middle_sine_within(e, lower, hand, limits).is_some(),
            (None, None) => self.middle_within(lower, hand, limits),
        }
    }

    /// The limits of the three free joints prepared for [`solve_within`](Self::solve_within):
    /// [`WristLimits::new`], and for a wrist whose middle axis is orthogonal to the others
    /// without being of the Euler type, the range of `u . G b3` that middle angles within their
    /// limits give (see `MiddlePhase`), so that a wrist that cannot reach the hand costs one dot
    /// product there too.
    pub fn limits(&self, limits: [(f64, f64); 3]) -> WristLimits {
        let mut out = WristLimits::new(limits);
        if let Some(m) = &self.middle {
            out.middle_dot = cos_range(limits[1].0 - m.phi, limits[1].1 - m.phi);
        }
        out
    }

    /// False when no middle angle within the limits solves the wrist (the check of a wrist with a
    /// `MiddlePhase` and limits from [`limits`](Self::limits)); true otherwise.
    #[inline(always)]
    fn middle_within(&self, lower: &DMat3, hand: &PreparedHand, limits: &WristLimits) -> bool {
        match (&self.middle, limits.middle_dot) {
            (Some(m), Some((lo, hi))) => {
                let s = (*lower * m.a0u).dot(hand.qp);
                s >= lo && s <= hi
            }
            _ => true,
        }
    }
}

/// `[min, max]` of `cos` over `[a, b]`, widened by `1e-9` (rounding: the exact check follows);
/// `None` when it is all of `[-1, 1]` (nothing to check) or the interval is not finite.
fn cos_range(a: f64, b: f64) -> Option<(f64, f64)> {
    use std::f64::consts::{PI, TAU};
    if !(a.is_finite() && b.is_finite()) || b - a >= TAU {
        return None;
    }
    if a > b {
        // An empty range: nothing solves.
        return Some((f64::INFINITY, f64::NEG_INFINITY));
    }
    // A multiple of 2 pi (a maximum of cos) or an odd multiple of pi (a minimum) inside [a, b].
    let holds = |offset: f64| ((a - offset) / TAU).ceil() * TAU + offset <= b;
    let hi = if holds(0.0) { 1.0 } else { a.cos().max(b.cos()) };
    let lo = if holds(PI) { -1.0 } else { a.cos().min(b.cos()) };
    (lo > -1.0 || hi < 1.0).then_some((lo - 1e-9, hi + 1e-9))
}

/// An Euler-type wrist's middle-angle cosine `m33` (entry (3, 3) of `M`, see `solve_euler`), when
/// it lies within the bounds the limits admit for either branch.
#[inline(always)]
fn middle_cosine_within(e: &EulerFrame, lower: &DMat3, hand: &PreparedHand, limits: &WristLimits) -> Option<f64> {
    let m33 = (*lower * e.a0ct.z_axis).dot(hand.q.z_axis);
    (m33 >= limits.middle_cos.0 && m33 <= limits.middle_cos.1).then_some(m33)
}

/// A Tait-Bryan wrist's middle-angle sine `m32` (entry (3, 2) of `M`, see `solve_tait`), when
/// `s3 m32 = u . G b3` lies within the range the limits admit (`WristLimits::middle_dot`, from
/// [`SphericalWrist::limits`]; no check without it).
#[inline(always)]
fn middle_sine_within(e: &EulerFrame, lower: &DMat3, hand: &PreparedHand, limits: &WristLimits) -> Option<f64> {
    let m32 = (*lower * e.a0ct.z_axis).dot(hand.q.y_axis);
    match limits.middle_dot {
        Some((lo, hi)) => (e.s3 * m32 >= lo && e.s3 * m32 <= hi).then_some(m32),
        None => Some(m32),
    }
}

/// The joint limits `(lower, upper)` of a wrist's three free joints, in solution order,
/// prepared for [`SphericalWrist::solve_within`]: with the bounds that the cosine of an
/// Euler-type wrist's middle angle must keep for either branch to be inside its limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WristLimits {
    limits: [(f64, f64); 3],
    /// `[cos(t_max) - 1e-9, cos(t_min) + 1e-9]` for the hull `[t_min, t_max]` of the middle
    /// angles in `[0, pi]` that a branch admits (the first takes `t`, the second `-t`); empty
    /// (`lower > upper`) when none does. The margin covers rounding: the exact check follows.
    middle_cos: (f64, f64),
    /// For a wrist with a `MiddlePhase` ([`SphericalWrist::limits`]): the range of
    /// `u . G b3`; `None`: no check.
    middle_dot: Option<(f64, f64)>,
}

impl WristLimits {
    /// No limits: every solution, its angles in (-pi, pi] as solved.
    pub const UNBOUNDED: WristLimits = WristLimits {
        limits: [(f64::NEG_INFINITY, f64::INFINITY); 3],
        middle_cos: (f64::NEG_INFINITY, f64::INFINITY),
        middle_dot: None,
    };

    /// The prepared limits. Any range is accepted; an empty one (`lower > upper`) admits no
    /// solution.
    pub fn new(limits: [(f64, f64); 3]) -> WristLimits {
        use std::f64::consts::{PI, TAU};
        let (lo, hi) = limits[1];
        let (mut tmin, mut tmax) = (f64::INFINITY, f64::NEG_INFINITY);
        // Every shift that `angle_within` tries (and one more each way): a superset of the
        // admitted middle angles, so the bounds never reject a solution the exact check keeps.
        for k in -3..=3 {
            let shift = k as f64 * TAU;
            for (a, b) in [(lo - shift, hi - shift), (shift - hi, shift - lo)] {
                let (a, b) = (a.max(0.0), b.min(PI));
                if a <= b {
                    tmin = tmin.min(a);
                    tmax = tmax.max(b);
                }
            }
        }
        let middle_cos =
            if tmin <= tmax { (tmax.cos() - 1e-9, tmin.cos() + 1e-9) } else { (f64::INFINITY, f64::NEG_INFINITY) };
        WristLimits { limits, middle_cos, middle_dot: None }
    }

    /// The limits, in solution order.
    pub fn limits(&self) -> [(f64, f64); 3] {
        self.limits
    }
}

impl SphericalWrist {
    /// The closed form of an Euler-type wrist: with `M = C G C^T = Rz(t1) Rx(t2) Rz(s3 t3)`,
    /// `t2 = atan2(+-sqrt(m13^2 + m23^2), m33)`, `t1 = atan2(m13, -m23)` (the hint at the
    /// singularity), and `t3` from what remains after `t1`: the first row of
    /// `Rz(-t1) M = Rx(t2) Rz(s3 t3)` is `(cos, -sin, 0)` of `s3 t3`, which absorbs any error of
    /// `t1` near the singularity. The second branch is `(t1 + pi, -t2, t3 + pi)`. Only the
    /// solutions inside `limits` are returned (each angle moved into its range, as
    /// [`angle_within`]); the middle angle's cosine is checked first, then each angle as it comes.
    #[inline]
    fn solve_euler(
        &self,
        e: &EulerFrame,
        lower: &DMat3,
        hand: &PreparedHand,
        hint1: f64,
        limits: &WristLimits,
    ) -> WristSolutions {
        let lim = &limits.limits;
        let none = WristSolutions { sols: [[0.0; 3]; 2], len: 0, singular: false };
        // M = (L A0 C^T)^T (H (A1 A2 A3)^T C^T): entry (i, j) is column i of P = L A0 C^T dotted
        // with column j of Q. Each angle is checked against the limits as soon as it is known.
        let q = hand.q;
        let Some(m33) = middle_cosine_within(e, lower, hand, limits) else { return none };
        let p1 = *lower * e.a0ct.x_axis;
        let p2 = *lower * e.a0ct.y_axis;
        let m13 = p1.dot(q.z_axis);
        let m23 = p2.dot(q.z_axis);
        let sb = (m13 * m13 + m23 * m23).sqrt();
        let t2 = sb.atan2(m33);
        let w2 = [
            angle_within(wrap(t2), lim[1].0, lim[1].1),
            if t2 != 0.0 { angle_within(wrap(-t2), lim[1].0, lim[1].1) } else { None },
        ];
        if w2 == [None, None] {
            return none;
        }
        let singular = sb < 1e-12;
        let t1 = if singular { hint1 } else { m13.atan2(-m23) };
        let w1 = first_angles(&w2, t1, lim[0]);
        if w1 == [None, None] {
            return none;
        }
        let m11 = p1.dot(q.x_axis);
        let m12 = p1.dot(q.y_axis);
        let m21 = p2.dot(q.x_axis);
        let m22 = p2.dot(q.y_axis);
        let (s1, c1) = sin_cos(t1);
        let n11 = c1 * m11 + s1 * m21;
        let n12 = c1 * m12 + s1 * m22;
        let t3 = e.s3 * (-n12).atan2(n11);
        branches(&w1, &w2, t3, lim[2], singular)
    }
}

impl SphericalWrist {
    /// The closed form of a Tait-Bryan wrist: with `M = C G C^T = Rz(t1) Rx(t2) Ry(s3 t3)`,
    /// whose last row is `(-c2 sin(s3 t3), sin t2, c2 cos(s3 t3))` and second column
    /// `(-s1 c2, c1 c2, sin t2)`: `t2 = atan2(m32, +-sqrt(m12^2 + m22^2))`, `t1 = atan2(-m12, m22)`
    /// (the hint at the singularity, `t2 = +-pi/2`), and `s3 t3` from what remains after `t1`: the
    /// first row of `Rz(-t1) M = Rx(t2) Ry(s3 t3)` is `(cos, 0, sin)` of `s3 t3`. The second branch
    /// is `(t1 + pi, pi - t2, t3 + pi)`. Only the solutions inside `limits` are returned (each
    /// angle moved into its range, as [`angle_within`]); the middle angle's sine is checked first
    /// (against [`SphericalWrist::limits`]' range), then each angle as it comes.
    #[inline]
    fn solve_tait(
        &self,
        e: &EulerFrame,
        lower: &DMat3,
        hand: &PreparedHand,
        hint1: f64,
        limits: &WristLimits,
    ) -> WristSolutions {
        let lim = &limits.limits;
        let none = WristSolutions { sols: [[0.0; 3]; 2], len: 0, singular: false };
        let q = hand.q;
        let Some(m32) = middle_sine_within(e, lower, hand, limits) else { return none };
        let p1 = *lower * e.a0ct.x_axis;
        let p2 = *lower * e.a0ct.y_axis;
        let m12 = p1.dot(q.y_axis);
        let m22 = p2.dot(q.y_axis);
        let cb = (m12 * m12 + m22 * m22).sqrt();
        let w2 = [
            angle_within(m32.atan2(cb), lim[1].0, lim[1].1),
            if cb != 0.0 { angle_within(m32.atan2(-cb), lim[1].0, lim[1].1) } else { None },
        ];
        if w2 == [None, None] {
            return none;
        }
        let singular = cb < 1e-12;
        let t1 = if singular { hint1 } else { (-m12).atan2(m22) };
        let w1 = first_angles(&w2, t1, lim[0]);
        if w1 == [None, None] {
            return none;
        }
        let m11 = p1.dot(q.x_axis);
        let m13 = p1.dot(q.z_axis);
        let m21 = p2.dot(q.x_axis);
        let m23 = p2.dot(q.z_axis);
        let (s1, c1) = sin_cos(t1);
        let n11 = c1 * m11 + s1 * m21;
        let n13 = c1 * m13 + s1 * m23;
        let t3 = e.s3 * n13.atan2(n11);
        branches(&w1, &w2, t3, lim[2], singular)
    }
}

/// The first angle of a closed form's two branches (`t1`, `t1 + pi`) moved into its limits, for
/// the branches whose middle angle `w2` is within its own.
#[inline(always)]
fn first_angles(w2: &[Option<f64>; 2], t1: f64, lim: (f64, f64)) -> [Option<f64>; 2] {
    let pi = std::f64::consts::PI;
    [
        w2[0].and_then(|_| angle_within(wrap(t1), lim.0, lim.1)),
        w2[1].and_then(|_| angle_within(wrap(t1 + pi), lim.0, lim.1)),
    ]
}

/// A closed form's solutions: the branches (last angle `t3`, `t3 + pi`) whose three angles are
/// within their limits, in branch order.
#[inline(always)]
fn branches(w1: &[Option<f64>; 2], w2: &[Option<f64>; 2], t3: f64, lim: (f64, f64), singular: bool) -> WristSolutions {
    let pi = std::f64::consts::PI;
    let mut out = WristSolutions { sols: [[0.0; 3]; 2], len: 0, singular };
    for (b, t3b) in [wrap(t3), wrap(t3 + pi)].into_iter().enumerate() {
        if let (Some(a), Some(m), Some(c)) = (w1[b], w2[b], angle_within(t3b, lim.0, lim.1)) {
            out.sols[out.len as usize] = [a, m, c];
            out.len += 1;
        }
    }
    out
}

fn rot(a: DVec3, t: f64) -> DMat3 {
    let (s, c) = sin_cos(t);
    rotation_about(a, s, c)
}

/// The angle about unit axis `a` that turns `p` into `c` (their components normal to `a`).
fn subproblem1(a: DVec3, p: DVec3, c: DVec3) -> f64 {
    let pp = p - a * a.dot(p);
    let cp = c - a * a.dot(c);
    a.dot(pp.cross(cp)).atan2(pp.dot(cp))
}

/// Wraps an angle into (-pi, pi].
pub fn wrap(t: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // `t % TAU` is exact, and `t` itself below one turn: the library call only beyond.
    let mut x = if t.abs() < TAU { t } else { t % TAU };
    if x > PI {
        x -= TAU;
    } else if x <= -PI {
        x += TAU;
    }
    x
}

/// The representative of angle `t` (modulo 2 pi) inside `[lower, upper]`, the one closest to
/// `t` itself, if any.
pub fn angle_within(t: f64, lower: f64, upper: f64) -> Option<f64> {
    use std::f64::consts::TAU;
    if t >= lower && t <= upper {
        return Some(t);
    }
    let mut best: Option<f64> = None;
    for k in [-2.0, -1.0, 1.0, 2.0] {
        let x = t + k * TAU;
        if x >= lower && x <= upper && best.is_none_or(|b| (x - t).abs() < (b - t).abs()) {
            best = Some(x);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LoadOptions, Model};

    fn seednoid_wrist() -> SphericalWrist {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/robots/seednoid/seednoid.urdf");
        let m = Model::from_urdf_file(path, &LoadOptions::default()).unwrap();
        SphericalWrist::from_names(
            &m,
            "r_elbow_link",
            "r_hand_link",
            ["r_wrist_y_joint", "r_wrist_r_joint", "r_hand_y_joint"],
            &[("r_wrist_p_joint", 0.0)],
        )
        .unwrap()
    }

    /// The Tait-Bryan closed form and the general subproblem solver give the same solutions, on
    /// wrists whose last axis runs either way.
    #[test]
    fn tait_bryan_fast_path_matches_the_general_solver() {
        for (axis3, flip) in [("0 1 0", 1.0), ("0 -1 0", -1.0)] {
            let urdf = format!(
                r#"<robot name="tb">
  <link name="arm"/><link name="a"/><link name="b"/><link name="c"/><link name="hand"/>
  <joint name="w1" type="continuous"><parent link="arm"/><child link="a"/>
    <origin xyz="0 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="w2" type="continuous"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/></joint>
  <joint name="w3" type="continuous"><parent link="b"/><child link="c"/><axis xyz="{axis3}"/></joint>
  <joint name="f" type="fixed"><parent link="c"/><child link="hand"/><origin xyz="0 0 0.05" rpy="0 0.4 0"/></joint>
</robot>"#
            );
            let m = Model::from_urdf_str(&urdf, &LoadOptions::default()).unwrap();
            let w = SphericalWrist::from_names(&m, "arm", "hand", ["w1", "w2", "w3"], &[]).unwrap();
            assert!(w.euler.is_none() && w.tait.is_some(), "a Z-X-Y wrist takes the Tait-Bryan path");
            assert_eq!(w.tait.unwrap().s3, flip);
            let mut general = w.clone();
            general.tait = None;
            let mut x = 0.377f64;
            let mut next = || {
                x = (x * 997.0 + 0.311).fract();
                x * 6.2 - 3.1
            };
            for i in 0..2000 {
                let half_pi = std::f64::consts::FRAC_PI_2;
                let t2 = match i % 10 {
                    0 => half_pi + next() * 1e-7,
                    1 => -half_pi + next() * 1e-7,
                    2 => half_pi,
                    _ => next(),
                };
                let t = [next(), t2, next()];
                let lower = DMat3::from_euler(glam::EulerRot::ZYX, next(), next() / 2.0, next());
                let hand = lower * w.forward(t);
                let a = w.solve(&lower, &hand, 0.1);
                let b = general.solve(&lower, &hand, 0.1);
                assert!(!a.is_empty(), "{t:?}");
                assert_eq!(a.len(), b.len(), "{t:?}");
                for s in a.as_slice() {
                    let err = crate::math::log3(&(w.forward(*s).transpose() * w.forward(t))).length();
                    assert!(err < 1e-9, "{t:?} -> {s:?}: {err:e}");
                    if !a.singular {
                        assert!(
                            b.as_slice().iter().any(|g| (0..3).all(|k| wrap(g[k] - s[k]).abs() < 1e-6)),
                            "{s:?} not among {:?}",
                            b.as_slice()
                        );
                    }
                }
            }
        }
    }

    /// The Euler closed form and the general subproblem solver give the same solutions.
    #[test]
    fn euler_fast_path_matches_the_general_solver() {
        let w = seednoid_wrist();
        assert!(w.euler.is_some(), "the Seednoid's Z-X-Z wrist takes the Euler path");
        let mut general = w.clone();
        general.euler = None;
        let mut x = 0.123f64;
        let mut next = || {
            x = (x * 997.0 + 0.311).fract();
            x * 6.2 - 3.1
        };
        for i in 0..2000 {
            let t = [next(), if i % 10 == 0 { next() * 1e-7 } else { next() }, next()];
            let lower = DMat3::from_euler(glam::EulerRot::ZYX, next(), next() / 2.0, next());
            let hand = lower * w.forward(t);
            let a = w.solve(&lower, &hand, 0.1);
            let b = general.solve(&lower, &hand, 0.1);
            assert_eq!(a.len(), b.len(), "{t:?}");
            for s in a.as_slice() {
                let err = crate::math::log3(&(w.forward(*s).transpose() * w.forward(t))).length();
                assert!(err < 1e-9, "{t:?} -> {s:?}: {err:e}");
                assert!(
                    b.as_slice().iter().any(|g| (0..3).all(|k| wrap(g[k] - s[k]).abs() < 1e-6)),
                    "{s:?} not among {:?}",
                    b.as_slice()
                );
            }
        }
    }
}
