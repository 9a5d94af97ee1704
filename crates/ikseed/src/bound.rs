//! An upper bound of a map sample's goodness, computed before its wrist is solved, so that the
//! seed generator can skip the samples that cannot reach the GA's cutoff.
//!
//! The goodness is `sqrt(det(J~ J~^T))` with `J~ = W_x^-1 J W_q` ([`Measure::Goodness`]), and
//! for six or more columns it does not depend on the point or the frame the Jacobian is taken
//! at. At the sample's wrist centre the columns of the wrist joints (whose axes all pass through
//! it) have no linear part, so `J~ J~^T` is the sum of the outer products of the other columns,
//! which the sample fixes (its sampled joints, and the step's trunk), plus `d_j^2 / w^2 w_j w_j^T`
//! on the angular block for each wrist joint `j`. An Euler-type (Z-X-Z) or Tait-Bryan (Z-X-Y)
//! wrist's axes are known without solving it: the first turns with the lower arm, the last with
//! the hand, and the middle one is orthogonal to both. (On an Euler wrist, also the middle
//! angle's limit distance is known up to its sign; on a Tait-Bryan one it is bounded by
//! `min(d_max, half the range)`.) Only the wrist angles' limit distances `d_j` need the solve: the first
//! and last are at most `min(d_max, half the range)`, the middle angle is known up to its sign
//! (its cosine is the first and last axes' dot product) so its distance is at most the larger of
//! the two branches', and a larger positive semi-definite term never lowers the determinant. So
//! the bound is exact when the wrist joints are far from their limits. A held wrist joint turns
//! with the frame of the free joint before it: its axis is a fixed combination of two known axes
//! (the first and middle ones when it sits between them), the same for both branches up to its
//! sign where the branches' frames differ by a half turn about an axis the held one is
//! orthogonal to; otherwise (or for a wrist that is not of Euler type) it adds its `d^2 / w^2 I`.
//!
//! [`Measure::Goodness`]: ikseed_goodness::Measure::Goodness

use glam::{DAffine3, DMat3, DVec3};
use ikseed_goodness::{GramColumns, limit_distance};
use ikseed_kinematics::wrist::angle_within;
use ikseed_kinematics::{Chain, JacobianFrame, LinkId, Model, VarId, VarSubset};
use ikseed_reach::{Arm, ArmJointKind, SampleView, WristSlot};

/// Relative margin of the bound over the goodness value computed the usual way (a modified
/// Gram-Schmidt on the whole Jacobian): both round differently, by about the condition number
/// times the machine epsilon.
const BOUND_MARGIN: f64 = 1e-6;

/// True when a sample with this bound certainly has no candidate at or above `cutoff` (with the
/// margin; never for a NaN bound).
pub(crate) fn below(bound: f64, cutoff: f64) -> bool {
    bound * (1.0 + BOUND_MARGIN) < cutoff
}

/// What a target's bound needs from the robot, fixed at setup.
#[derive(Debug)]
pub(crate) struct BoundPlan {
    /// The online variables that move the arm's base (the trunk), and their limits.
    trunk: VarSubset,
    trunk_limits: Vec<(f64, f64)>,
    /// Per sampled arm joint.
    arm: Vec<ArmColumn>,
    /// Per free wrist joint (solution order): the largest limit distance when online, else 0.
    wrist: [f64; 3],
    /// The held online wrist joints whose axis is known: where, and their limit distance.
    held: Vec<(HeldAxis, f64)>,
    /// The sum of the other held online wrist joints' squared limit distances.
    held_other: f64,
    /// The first wrist axis in the lower-arm frame, the last in the hand frame.
    first_axis: DVec3,
    last_axis: DVec3,
    /// Whether the middle wrist axis is orthogonal to the first and the last (an Euler or a
    /// Tait-Bryan wrist): its direction is then known from theirs.
    middle_axis_known: bool,
    /// For an Euler-type wrist whose middle joint is online.
    middle: Option<MiddleJoint>,
    d_max: f64,
    inv_w: f64,
}

/// The middle joint of an Euler-type wrist, when it is online.
#[derive(Clone, Copy, Debug)]
struct MiddleJoint {
    /// The sign that makes `sign w1 . w3` the cosine of the middle angle.
    sign: f64,
    lower: f64,
    upper: f64,
    /// The cosines of the middle angle for which a branch is at least `d_max` from both limits
    /// (one interval per branch, `(lo, hi)`, empty when `lo > hi`): its limit distance is then
    /// the largest there is, known without the arc cosine.
    far: [(f64, f64); 2],
}

/// A sampled arm joint as the bound sees it.
#[derive(Clone, Copy, Debug)]
struct ArmColumn {
    /// Its limits when it is online (`None`: not online, no column).
    limits: Option<(f64, f64)>,
    kind: ArmJointKind,
    /// The unit axis in the joint frame.
    axis: DVec3,
}

/// Where a held wrist joint's axis comes from, in the arm-base frame.
#[derive(Clone, Copy, Debug)]
enum HeldAxis {
    /// Before the first free joint: the lower-arm rotation times this.
    Lower(DVec3),
    /// After the last free joint: the hand rotation times this.
    Hand(DVec3),
    /// Between the first and the middle free joint: `c0 w1 + c1 w2 + c2 w1 x w2`.
    First([f64; 3]),
    /// Between the middle and the last free joint: `c0 w2 + c1 w3 + c2 w2 x w3`.
    Middle([f64; 3]),
}

/// The bound's per-step part: the trunk's columns at the arm base and the last wrist axis.
#[derive(Debug, Default)]
pub(crate) struct BoundState {
    /// Per trunk variable: the arm base's linear velocity at its origin, the angular velocity
    /// (both in the arm-base frame) and the limit distance.
    trunk: Vec<(DVec3, DVec3, f64)>,
    jac: Vec<[f64; 6]>,
    last_axis: DVec3,
    /// The hand rotation in the arm-base frame.
    hand: DMat3,
    /// False when a trunk variable sits at a limit: every goodness is 0.
    alive: bool,
    /// The columns of the sample being bounded (kept to be reused).
    cols: GramColumns,
}

impl BoundPlan {
    /// The plan for a target of `arm` whose goodness is over `online` (the variables that move
    /// its tip), or `None` when some online variable is of a kind the bound does not handle
    /// (not in the trunk before the arm base, not an arm joint, a held wrist joint whose axis
    /// misses the wrist centre), or there are fewer than six.
    pub(crate) fn new(
        model: &Model,
        arm: &Arm,
        base_chain: &Chain,
        tip: LinkId,
        online: &[VarId],
        rest: &[f64],
        d_max: f64,
        w: f64,
    ) -> Option<BoundPlan> {
        if online.len() < 6 || !(d_max > 0.0 && w > 0.0) {
            return None;
        }
        // The bound is the spherical wrist's: another completion has none (yet).
        let wr = arm.completion().spherical_wrist()?;
        let n = arm.joints().len();
        let state = arm.state_variables();
        let free = wr.variables();
        let mut trunk = Vec::new();
        let mut arm_limits: Vec<ArmColumn> =
            arm.joints().iter().map(|j| ArmColumn { limits: None, kind: j.kind, axis: j.axis }).collect();
        let mut wrist = [0.0; 3];
        let mut held = Vec::new();
        let mut held_other = 0.0;
        // The variables that move the tip beyond the arm base: a trunk variable must not.
        let arm_chain = Chain::new(model, arm.base_link(), tip).ok()?;
        let wrist_chain = Chain::new(model, arm.lower_arm_link(), arm.hand_link())
            .ok()?
            .with_tool(DAffine3::from_translation(wr.center_in_hand()));
        for &v in online {
            let var = model.variable(v);
            let in_base = base_chain.variables().contains(&v);
            match state.iter().position(|&s| s == v) {
                Some(_) if in_base => return None,
                Some(i) if i < n => arm_limits[i].limits = Some((var.lower, var.upper)),
                Some(i) => match arm.wrist_slots().get(i - n)? {
                    WristSlot::Free(k) => {
                        if free.get(*k) != Some(&v) {
                            return None;
                        }
                        let half = 0.5 * (var.upper - var.lower);
                        wrist[*k] = if half.is_finite() { d_max.min(half) } else { d_max };
                    }
                    WristSlot::Held(value) => {
                        // Its column has no linear part at the wrist centre only if its axis
                        // passes through it (then in every configuration: the free axes do).
                        // The angular parts at the rest state, in the lower-arm frame.
                        let mut col = [[0.0; 6]; 4];
                        let cols = VarSubset::new(model, &[free[0], free[1], free[2], v]).ok()?;
                        let hand = wrist_chain.jacobian(rest, &cols, JacobianFrame::Base, &mut col);
                        if col[3][..3].iter().any(|x| x.abs() > 1e-9) {
                            return None;
                        }
                        let ang = |c: &[f64; 6]| DVec3::new(c[3], c[4], c[5]);
                        let (a, h) = ([ang(&col[0]), ang(&col[1]), ang(&col[2])], ang(&col[3]));
                        let d = limit_distance(*value, var.lower, var.upper, d_max);
                        let before =
                            arm.wrist_slots()[..i - n].iter().filter(|s| matches!(s, WristSlot::Free(_))).count();
                        let coeffs = |x: DVec3, y: DVec3| [h.dot(x), h.dot(y), h.dot(x.cross(y))];
                        let euler = wr.is_euler();
                        let axis = match before {
                            0 => Some(HeldAxis::Lower(h)),
                            3 => Some(HeldAxis::Hand(hand.matrix3.transpose() * h)),
                            // The branches' frames after the first free joint differ by a half
                            // turn about its axis, after the middle one about the last axis.
                            1 if euler => Some(coeffs(a[0], a[1])).filter(|c| c[0].abs() < 1e-9).map(HeldAxis::First),
                            2 if euler => Some(coeffs(a[1], a[2])).filter(|c| c[1].abs() < 1e-9).map(HeldAxis::Middle),
                            _ => None,
                        };
                        match axis {
                            Some(axis) if (h.length() - 1.0).abs() < 1e-9 => held.push((axis, d)),
                            _ => held_other += d * d,
                        }
                    }
                },
                None if in_base && !arm_chain.variables().contains(&v) => trunk.push(v),
                None => return None,
            }
        }
        let trunk_limits = trunk.iter().map(|&v| (model.variable(v).lower, model.variable(v).upper)).collect();
        // The middle axis is the first and last axes' normalised cross product (up to its sign)
        // in every configuration when it is orthogonal to both: an Euler wrist (Z-X-Z) and a
        // Tait-Bryan one (TALOS's Z-X-Y) alike. Rotations about the first axis keep its angle
        // with the middle one, rotations about the middle axis keep its angle with the last.
        let middle_axis_known = wr.is_euler() || {
            let cols = VarSubset::new(model, &[free[0], free[1], free[2]]).ok()?;
            let mut col = [[0.0; 6]; 3];
            wrist_chain.jacobian(rest, &cols, JacobianFrame::Base, &mut col);
            let [a0, a1, a2] = col.map(|c| DVec3::new(c[3], c[4], c[5]));
            let unit = |a: DVec3| (a.length() - 1.0).abs() < 1e-9;
            unit(a0) && unit(a1) && unit(a2) && a0.dot(a1).abs() < 1e-9 && a1.dot(a2).abs() < 1e-9
        };
        let (first_axis, last_axis) = wr.outer_axes();
        // At zero wrist angles the middle angle's cosine is 1.
        let s3 = first_axis.dot(wr.zero_offset().matrix3 * last_axis).signum();
        let middle = (wr.is_euler() && wrist[1] > 0.0).then(|| {
            let v = model.variable(free[1]);
            let far = [1.0, -1.0].map(|branch: f64| far_cosines(branch, v.lower, v.upper, d_max));
            MiddleJoint { sign: s3, lower: v.lower, upper: v.upper, far }
        });
        Some(BoundPlan {
            trunk: VarSubset::new(model, &trunk).ok()?,
            trunk_limits,
            arm: arm_limits,
            wrist,
            held,
            held_other,
            first_axis,
            last_axis,
            middle_axis_known,
            middle,
            d_max,
            inv_w: 1.0 / w,
        })
    }

    /// Prepares `st` for a step: the trunk state `q` (the model's variables) and the hand pose
    /// in the arm-base frame.
    pub(crate) fn prepare(&self, base_chain: &Chain, q: &[f64], hand: &DAffine3, st: &mut BoundState) {
        st.jac.clear();
        st.jac.resize(self.trunk.len(), [0.0; 6]);
        base_chain.jacobian(q, &self.trunk, JacobianFrame::Tip, &mut st.jac);
        st.trunk.clear();
        st.alive = true;
        for ((c, &v), &(lo, hi)) in st.jac.iter().zip(self.trunk.vars()).zip(&self.trunk_limits) {
            let d = limit_distance(q[v.index()], lo, hi, self.d_max);
            st.alive &= d > 0.0;
            st.trunk.push((DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5]), d));
        }
        st.last_axis = hand.matrix3 * self.last_axis;
        st.hand = hand.matrix3;
    }

    /// An upper bound of the goodness of every candidate of the sample `view` (both wrist
    /// branches): `+inf` when none can be given (a singular or ill-conditioned Gram matrix).
    pub(crate) fn bound(&self, st: &mut BoundState, view: &SampleView<'_>) -> f64 {
        if !st.alive {
            return 0.0;
        }
        let p = view.centre;
        let iw = self.inv_w;
        let g = &mut st.cols;
        g.clear();
        for &(v0, om, d) in &st.trunk {
            g.push((v0 + om.cross(p)) * d, om * (d * iw));
        }
        for (k, col) in self.arm.iter().enumerate() {
            let Some((lo, hi)) = col.limits else { continue };
            let d = limit_distance(view.values[k], lo, hi, self.d_max);
            if d.is_nan() {
                return f64::INFINITY;
            }
            if d <= 0.0 {
                // At (or beyond) a limit: every candidate of the sample has goodness 0.
                return 0.0;
            }
            let f = &view.frames[k];
            let om = f.matrix3 * col.axis;
            match col.kind {
                ArmJointKind::Revolute => g.push(om.cross(p - f.translation) * d, om * (d * iw)),
                ArmJointKind::Prismatic => g.push(om * d, DVec3::ZERO),
            }
        }
        let w1 = view.lower.matrix3 * self.first_axis;
        let w3 = st.last_axis;
        // The middle axis (either sign), when the wrist's type and configuration tell it.
        let c = w1.cross(w3);
        let l2 = c.length_squared();
        let w2 = (self.middle_axis_known && l2 > 1e-12).then(|| c / l2.sqrt());
        // Any unit axis `w` has `w w^T <= I`.
        let mut identity = self.held_other;
        for &(axis, e) in &self.held {
            let w = match (axis, w2) {
                (HeldAxis::Lower(a), _) => Some(view.lower.matrix3 * a),
                (HeldAxis::Hand(a), _) => Some(st.hand * a),
                (HeldAxis::First(k), Some(w2)) => Some(w1 * k[0] + w2 * k[1] + w1.cross(w2) * k[2]),
                (HeldAxis::Middle(k), Some(w2)) => Some(w2 * k[0] + w3 * k[1] + w2.cross(w3) * k[2]),
                _ => None,
            };
            match w {
                Some(w) => g.push_angular(w, e * iw),
                None => identity += e * e,
            }
        }
        if self.wrist[0] > 0.0 {
            g.push_angular(w1, self.wrist[0] * iw);
        }
        if self.wrist[1] > 0.0 {
            // The middle angle is known up to its sign (the branches): its limit distance is
            // the larger of the two branches' (with a little slack for the arc cosine's
            // rounding), and a sample with neither branch inside the limits has no candidate.
            let middle_d = match self.middle {
                Some(MiddleJoint { sign, lower: lo, upper: hi, far }) => {
                    const SLACK: f64 = 1e-6;
                    let x = (sign * w1.dot(w3)).clamp(-1.0, 1.0);
                    if far.iter().any(|&(a, b)| x >= a && x <= b) {
                        // A branch far from both limits: the largest distance (what the arc
                        // cosine's way gives, `min(d_max + SLACK, wrist[1])`). A rounding near
                        // the interval's ends can only make it larger than that way's, which
                        // keeps the bound a bound.
                        self.wrist[1]
                    } else {
                        let t = x.acos();
                        let e = [t, -t]
                            .into_iter()
                            .filter_map(|a| angle_within(a, lo - SLACK, hi + SLACK))
                            .map(|a| limit_distance(a.clamp(lo, hi), lo, hi, self.d_max) + SLACK)
                            .fold(f64::NEG_INFINITY, f64::max);
                        if e == f64::NEG_INFINITY {
                            return 0.0;
                        }
                        e.min(self.wrist[1])
                    }
                }
                None => self.wrist[1],
            };
            match w2 {
                Some(w2) => g.push_angular(w2, middle_d * iw),
                None => identity += middle_d * middle_d,
            }
        }
        if self.wrist[2] > 0.0 {
            g.push_angular(w3, self.wrist[2] * iw);
        }
        if identity > 0.0 {
            g.add_angular_identity(identity * iw * iw);
        }
        g.gram().volume().unwrap_or(f64::INFINITY)
    }
}

/// The cosines `x` of the middle angle `t = acos(x)` in `[0, pi]` whose branch `sign * t` is at
/// least `d_max` from both limits `lo`, `hi` (directly, without a turn of 2 pi), as `(lo, hi)`
/// in `x` (empty when `lo > hi`), shrunk by a margin far above the arc cosine's rounding.
fn far_cosines(sign: f64, lo: f64, hi: f64, d_max: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    const MARGIN: f64 = 1e-9;
    // `sign * t` in `[lo + d_max, hi - d_max]`, as an interval of `t`.
    let (a, b) = if sign > 0.0 { (lo + d_max, hi - d_max) } else { (d_max - hi, -(lo + d_max)) };
    let (a, b) = (a.max(0.0), b.min(PI));
    if a.is_nan() || b.is_nan() || a > b {
        return (1.0, 0.0);
    }
    // The cosine falls on [0, pi]; the margin only where the interval ends inside it.
    let x_hi = if a > 0.0 { a.cos() - MARGIN } else { 1.0 };
    let x_lo = if b < PI { b.cos() + MARGIN } else { -1.0 };
    (x_lo, x_hi)
}

#[cfg(test)]
mod tests {
    use std::ops::ControlFlow;
    use std::path::PathBuf;

    use ikseed_goodness::{GoodnessEvaluator, GoodnessParams, Measure};
    use ikseed_kinematics::LoadOptions;
    use ikseed_reach::{
        ArmInitialGuessProvider, ArmsFile, BuildOptions, MapBuilder, ProviderWorkspace, ReachabilityMap,
    };
    use rand::{Rng, SeedableRng};

    use super::*;

    /// The far cosines, against a brute-force check of the angles: a cosine inside a branch's
    /// interval has that branch at least `d_max` from both limits, and a branch farther than that
    /// by a micro-radian has its cosine inside.
    #[test]
    fn the_far_cosines_are_those_of_the_angles_far_from_the_limits() {
        let d_max = 0.25;
        for (lo, hi) in [(-0.436, 1.484), (-1.5, 1.5), (0.3, 2.9), (-3.0, -2.2), (-0.1, 0.1), (f64::NEG_INFINITY, 1.0)]
        {
            for (sign, far) in [1.0, -1.0].map(|sign| (sign, far_cosines(sign, lo, hi, d_max))) {
                for k in 0..=20_000 {
                    let t = std::f64::consts::PI * k as f64 / 20_000.0;
                    let a = sign * t;
                    let inside = t.cos() >= far.0 && t.cos() <= far.1;
                    if inside {
                        assert!(limit_distance(a, lo, hi, d_max) >= d_max - 1e-12, "[{lo}, {hi}], {a}: not far");
                    }
                    if a >= lo + d_max + 1e-6 && a <= hi - d_max - 1e-6 {
                        assert!(inside, "[{lo}, {hi}], {a}: far but outside {far:?}");
                    }
                }
            }
        }
    }

    fn data() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots/seednoid")
    }

    /// The bound is at least the goodness of every candidate of a sample (both branches), and
    /// equal to it, to rounding, when the wrist joints are far from their limits: the wrist's
    /// axes, the held joint's and the trunk's columns are then exactly those of the Jacobian.
    /// The front-grasp setting: the waist's yaw and pitch and the right arm online, goodness at
    /// the grasp link.
    #[test]
    fn the_bound_holds_and_is_exact_away_from_the_wrist_limits() {
        let model = Model::from_urdf_file(data().join("seednoid.urdf"), &LoadOptions::default()).unwrap();
        let arms = ArmsFile::read(data().join("arms.toml")).unwrap();
        let arm = Arm::new(&model, arms.arm("right").unwrap()).unwrap();
        let plan =
            check_bound(&model, &arm, &["waist_y_joint", "waist_p_joint"], &["base_y_joint", "ankle_joint"], 100);
        assert!(!plan.held.is_empty() && plan.held_other == 0.0, "the held wrist joint's axis is known");
    }

    /// A TALOS-like arm (written here): a waist, four arm joints and a Z-X-Y (Tait-Bryan) wrist,
    /// whose middle axis is orthogonal to the others but whose first and last are not parallel.
    /// The bound holds, and is exact away from the wrist limits, with the middle axis's
    /// direction known.
    #[test]
    fn the_bound_holds_on_a_tait_bryan_wrist() {
        let j = |name: &str, parent: &str, child: &str, xyz: &str, axis: &str| {
            // Asymmetric limits on the middle wrist joint, so that the bound is tested where a
            // branch's limit distance depends on its sign.
            let lim = if name == "w6" {
                r#"<limit lower="-0.5" upper="1.3" effort="1" velocity="1"/>"#
            } else {
                r#"<limit lower="-1.1" upper="1.1" effort="1" velocity="1"/>"#
            };
            format!(
                r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>{lim}</joint>"#
            )
        };
        let links = ["pelvis", "torso1", "torso", "s1", "s2", "upper", "fore", "w1", "w2", "hand", "grasp"];
        let mut urdf = String::from("<robot name=\"tb\">");
        for l in links {
            urdf += &format!("<link name=\"{l}\"/>");
        }
        urdf += &j("t1", "pelvis", "torso1", "0 0 0.1", "0 0 1");
        urdf += &j("t2", "torso1", "torso", "0 0 0", "0 1 0");
        urdf += &j("a1", "torso", "s1", "0 -0.2 0.3", "0 1 0");
        urdf += &j("a2", "s1", "s2", "0 -0.05 0", "1 0 0");
        urdf += &j("a3", "s2", "upper", "0 0 0", "0 0 1");
        urdf += &j("a4", "upper", "fore", "0.02 0 -0.27", "0 1 0");
        urdf += &j("w5", "fore", "w1", "-0.02 0 -0.26", "0 0 1");
        urdf += &j("w6", "w1", "w2", "0 0 0", "1 0 0");
        urdf += &j("w7", "w2", "hand", "0 0 0", "0 1 0");
        urdf += r#"<joint name="g" type="fixed"><parent link="hand"/><child link="grasp"/><origin xyz="0 0 -0.1"/></joint></robot>"#;
        let model = Model::from_urdf_str(&urdf, &LoadOptions::default()).unwrap();
        let arms = ArmsFile::parse(
            r#"[[arm]]
name = "right"
base_link = "torso"
lower_arm_link = "fore"
wrist_center_link = "w1"
hand_link = "hand"
grasp_link = "grasp"
arm_joints = ["a1", "a2", "a3", "a4"]
wrist_joints = ["w5", "w6", "w7"]
"#,
        )
        .unwrap();
        let arm = Arm::new(&model, arms.arm("right").unwrap()).unwrap();
        assert!(!arm.completion().spherical_wrist().unwrap().is_euler());
        let plan = check_bound(&model, &arm, &["t1", "t2"], &[], 100);
        assert!(plan.middle_axis_known, "the middle axis is orthogonal to the others");
    }

    /// The bound is at least the goodness of every candidate of the samples near random reachable
    /// hand poses of `arm`, with `online_trunk` and the arm online (`random_trunk` drawn too),
    /// and equal to it, to rounding, for more than `min_exact` candidates away from the wrist
    /// limits. Returns the plan.
    fn check_bound(
        model: &Model,
        arm: &Arm,
        online_trunk: &[&str],
        random_trunk: &[&str],
        min_exact: usize,
    ) -> BoundPlan {
        let model = model.clone();
        let arm = arm.clone();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("right.ikmap");
        let options = BuildOptions { step_rad: 6f64.to_radians(), ..BuildOptions::default() };
        MapBuilder::new(&arm, &options).unwrap().build(&path, &|_| {}).unwrap();
        let provider = ArmInitialGuessProvider::new(arm.clone(), ReachabilityMap::open(&path).unwrap()).unwrap();
        let tip = arm.grasp_link().unwrap();
        let base_chain = Chain::new(&model, model.root(), arm.base_link()).unwrap();
        let mut online: Vec<VarId> = online_trunk.iter().map(|n| model.variable_id(n).unwrap()).collect();
        online.extend(arm.state_variables());
        online.sort();
        let rest: Vec<f64> = model.zero_configuration();
        let p = GoodnessParams::PAPER;
        let plan = BoundPlan::new(&model, &arm, &base_chain, tip, &online, &rest, p.d_max, p.w).expect("a bound plan");
        let chain = Chain::from_root(&model, tip).unwrap();
        let evaluator = GoodnessEvaluator::new(
            &model,
            Measure::Goodness(p),
            vec![(chain, VarSubset::new(&model, &online).unwrap())],
        )
        .unwrap();
        let mut gws = evaluator.workspace();
        let tip_chain = Chain::new(&model, arm.base_link(), arm.hand_link()).unwrap();
        let free = arm.completion().spherical_wrist().unwrap().variables();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut ws = ProviderWorkspace::new();
        let mut st = BoundState::default();
        let (mut candidates, mut exact) = (0, 0);
        for _ in 0..40 {
            let mut q = rest.clone();
            for name in online_trunk.iter().chain(random_trunk) {
                let v = model.variable(model.variable_id(name).unwrap());
                let (lo, hi) = model.sampling_range(v);
                q[model.variable_id(name).unwrap().index()] = rng.random_range(lo..=hi);
            }
            for v in arm.state_variables() {
                let var = model.variable(*v);
                q[v.index()] = rng.random_range(var.lower..=var.upper);
            }
            // A reachable hand pose (in the arm-base frame), its map samples within 5 cm.
            let hand = tip_chain.fk(&q);
            let mut trunk = q.clone();
            for v in arm.state_variables() {
                trunk[v.index()] = rest[v.index()];
            }
            plan.prepare(&base_chain, &trunk, &hand, &mut st);
            provider.query(&hand, 0.05, &mut ws).unwrap();
            let bound = std::cell::Cell::new(0.0);
            provider.for_each_candidate_where(
                &ws,
                |view| {
                    bound.set(plan.bound(&mut st, view));
                    true
                },
                |values| {
                    let mut c = trunk.clone();
                    for (v, x) in arm.state_variables().iter().zip(values) {
                        c[v.index()] = *x;
                    }
                    let g = evaluator.evaluate(&c, &mut gws).unwrap();
                    let b = bound.get();
                    assert!(g <= b * (1.0 + 1e-9), "goodness {g:e} above its bound {b:e}");
                    candidates += 1;
                    let far = free.iter().enumerate().all(|(k, v)| {
                        let var = model.variable(*v);
                        limit_distance(c[v.index()], var.lower, var.upper, p.d_max) >= plan.wrist[k]
                    });
                    if far && b.is_finite() {
                        assert!((b - g).abs() <= 1e-7 * g, "far from the wrist limits: bound {b:e}, goodness {g:e}");
                        exact += 1;
                    }
                    ControlFlow::Continue(())
                },
            );
        }
        assert!(candidates > 1000 && exact > min_exact, "{candidates} candidates, {exact} away from the wrist limits");
        plan
    }
}
