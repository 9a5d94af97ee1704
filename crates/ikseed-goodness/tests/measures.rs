//! The measures against independent references: faer's SVD of the explicitly scaled Jacobian,
//! closed forms on small robots, and the scaling and invariance laws, on random configurations
//! of the bundled Seednoid and Panda.

use faer::Mat;
use ikseed_goodness::{GoodnessError, GoodnessEvaluator, GoodnessParams, GoodnessWorkspace, Measure, limit_distance};
use ikseed_kinematics::glam::DVec3;
use ikseed_kinematics::testing::{configuration, panda, seednoid};
use ikseed_kinematics::{Chain, JacobianFrame, LoadOptions, Model, VarSubset};
use proptest::prelude::*;

/// The Seednoid chains and subsets of the paper's use: one arm (8 joints, body_link base), arm +
/// waist (11), arm + waist + lifter + base (17, from world), the map's 4 arm joints (n < 6), and
/// the left arm with 5 joints.
fn seednoid_cases(model: &Model) -> Vec<(Chain, VarSubset, &'static str)> {
    let arm = ikseed_kinematics::testing::SEEDNOID_RIGHT_ARM;
    let waist = ["waist_y_joint", "waist_p_joint", "waist_r_joint"];
    let trunk = ["ankle_joint", "knee_joint", "base_x_joint", "base_y_joint", "base_z_joint", "base_theta_joint"];
    let arm_waist: Vec<&str> = arm.iter().chain(&waist).copied().collect();
    let all: Vec<&str> = arm_waist.iter().chain(&trunk).copied().collect();
    let subset = |names: &[&str]| VarSubset::from_names(model, names).unwrap();
    let chain = |base: &str, tip: &str| Chain::from_names(model, base, tip).unwrap();
    vec![
        (chain("body_link", "r_hand_link"), subset(&arm), "right arm (8)"),
        (chain("world", "r_hand_link"), subset(&arm_waist), "right arm + waist (11)"),
        (chain("world", "r_eef_grasp_link"), subset(&all), "right arm + trunk + base (17)"),
        (chain("body_link", "r_elbow_link"), subset(&arm[..4]), "map joints (4)"),
        (
            chain("world", "l_hand_link"),
            subset(&["l_shoulder_p_joint", "l_elbow_joint", "l_wrist_y_joint", "l_wrist_r_joint", "waist_y_joint"]),
            "left arm, 5 joints",
        ),
    ]
}

fn panda_cases(model: &Model) -> Vec<(Chain, VarSubset, &'static str)> {
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    let chain = Chain::from_names(model, "panda_link0", "panda_link8").unwrap();
    vec![
        (chain.clone(), VarSubset::from_names(model, &names).unwrap(), "panda (7)"),
        (chain.clone(), VarSubset::from_names(model, &names[..6]).unwrap(), "panda (6)"),
        (chain, VarSubset::from_names(model, &[&names[0], &names[2], &names[3], &names[5]]).unwrap(), "panda (4)"),
    ]
}

fn jacobian(chain: &Chain, cols: &VarSubset, q: &[f64]) -> Vec<[f64; 6]> {
    let mut jac = vec![[0.0; 6]; cols.len()];
    chain.jacobian(q, cols, JacobianFrame::Base, &mut jac);
    jac
}

/// The singular values of `diag(1,1,1,1/w,1/w,1/w) J diag(d)`, by faer.
fn faer_singular_values(jac: &[[f64; 6]], d: Option<&[f64]>, w: f64) -> Vec<f64> {
    let m = Mat::<f64>::from_fn(6, jac.len(), |r, c| {
        let row = if r < 3 { 1.0 } else { 1.0 / w };
        jac[c][r] * row * d.map_or(1.0, |d| d[c])
    });
    m.as_ref().singular_values().expect("faer's SVD converges")
}

fn reference_goodness(model: &Model, chain: &Chain, cols: &VarSubset, q: &[f64], p: GoodnessParams) -> f64 {
    let d: Vec<f64> = cols
        .vars()
        .iter()
        .map(|v| {
            let var = model.variable(*v);
            let x = q[v.index()];
            // Written out independently of `limit_distance`.
            let mut d = p.d_max;
            if var.upper.is_finite() {
                d = d.min(var.upper - x);
            }
            if var.lower.is_finite() {
                d = d.min(x - var.lower);
            }
            d.max(0.0)
        })
        .collect();
    // The paper's convention: a variable at (or beyond) a limit makes the state worthless, even
    // when the other columns still span six dimensions.
    if d.contains(&0.0) {
        return 0.0;
    }
    faer_singular_values(&jacobian(chain, cols, q), Some(&d), p.w).iter().product()
}

fn evaluator(model: &Model, measure: Measure, chain: &Chain, cols: &VarSubset) -> GoodnessEvaluator {
    GoodnessEvaluator::new(model, measure, vec![(chain.clone(), cols.clone())]).unwrap()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) || a == b
}

/// Hadamard's bound on the product of the singular values of `W_x^-1 J diag(d)`: the product of
/// its `min(n, 6)` row norms (n >= 6) or column norms (n < 6). Every volume is at most this.
fn hadamard(jac: &[[f64; 6]], d: Option<&[f64]>, w: f64) -> f64 {
    let entry = |r: usize, c: usize| jac[c][r] * if r < 3 { 1.0 } else { 1.0 / w } * d.map_or(1.0, |d| d[c]);
    if jac.len() >= 6 {
        (0..6).map(|r| (0..jac.len()).map(|c| entry(r, c).powi(2)).sum::<f64>().sqrt()).product()
    } else {
        (0..jac.len()).map(|c| (0..6).map(|r| entry(r, c).powi(2)).sum::<f64>().sqrt()).product()
    }
}

/// `a` and `b` agree within `rel` relative, or within 1e-13 of the Hadamard bound `h`: at a
/// numerically singular configuration the smallest singular value is only known to about
/// `eps * sigma_max` (by any method), so the volume is only known to about `eps * h`.
fn close_or_singular(a: f64, b: f64, rel: f64, h: f64) -> bool {
    close(a, b, rel) || (a - b).abs() <= 1e-13 * h
}

fn check_against_svd(model: &Model, cases: &[(Chain, VarSubset, &str)], q: &[f64]) -> Result<(), TestCaseError> {
    for (chain, cols, name) in cases {
        let mut ws = GoodnessWorkspace::new(1); // too small on purpose: it must grow
        for p in [GoodnessParams::PAPER, GoodnessParams { d_max: 0.6, w: 0.3 }, GoodnessParams { d_max: 0.05, w: 4.0 }]
        {
            let f = evaluator(model, Measure::Goodness(p), chain, cols).evaluate(q, &mut ws).unwrap();
            let r = reference_goodness(model, chain, cols, q, p);
            let h = hadamard(&jacobian(chain, cols, q), None, p.w) * p.d_max.powi(cols.len().min(6) as i32);
            prop_assert!(close_or_singular(f, r, 1e-9, h), "{name} {p:?}: goodness {f:e} vs faer {r:e}");
        }
        let jac = jacobian(chain, cols, q);
        let h = hadamard(&jac, None, 1.0);
        let sv = faer_singular_values(&jac, None, 1.0);
        let y = evaluator(model, Measure::Yoshikawa, chain, cols).evaluate(q, &mut ws).unwrap();
        let yr: f64 = sv.iter().product();
        prop_assert!(close_or_singular(y, yr, 1e-9, h), "{name}: Yoshikawa {y:e} vs faer {yr:e}");
        let ic = evaluator(model, Measure::InverseCondition, chain, cols).evaluate(q, &mut ws).unwrap();
        let smax = sv.iter().copied().fold(0.0, f64::max);
        let icr = sv.iter().copied().fold(f64::INFINITY, f64::min) / smax;
        // sigma_min is known to about eps * sigma_max, so 1/cond to about eps.
        prop_assert!(close(ic, icr, 1e-9) || (ic - icr).abs() <= 1e-13, "{name}: 1/cond {ic:e} vs faer {icr:e}");
        // TRAC-IK's penalty, written out.
        let mut prod = 1.0;
        for v in cols.vars() {
            let var = model.variable(*v);
            if var.lower.is_finite() && var.upper.is_finite() {
                let x = q[v.index()];
                prod *= (x - var.lower) * (var.upper - x) / ((var.upper - var.lower) * (var.upper - var.lower));
            }
        }
        let penalty = (1.0 - (-2.0 * prod).exp()).max(0.0);
        let m1 = evaluator(model, Measure::TracIkManip1 { k: 2.0 }, chain, cols).evaluate(q, &mut ws).unwrap();
        prop_assert!(close_or_singular(m1, penalty * yr, 1e-9, h), "{name}: Manip1 {m1:e} vs {:e}", penalty * yr);
        let m2 = evaluator(model, Measure::TracIkManip2 { k: 2.0 }, chain, cols).evaluate(q, &mut ws).unwrap();
        prop_assert!(close(m2, penalty * icr, 1e-9) || (m2 - penalty * icr).abs() <= 1e-13, "{name}: Manip2 {m2:e}");
    }
    Ok(())
}

/// A copy of `cols` in a shuffled order.
fn shuffled(model: &Model, cols: &VarSubset, key: u64) -> VarSubset {
    let mut vars = cols.vars().to_vec();
    // A deterministic permutation from the key (Fisher-Yates with a tiny LCG).
    let mut s = key | 1;
    for i in (1..vars.len()).rev() {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        vars.swap(i, (s >> 33) as usize % (i + 1));
    }
    VarSubset::new(model, &vars).unwrap()
}

fn check_laws(model: &Model, cases: &[(Chain, VarSubset, &str)], q: &[f64], key: u64) -> Result<(), TestCaseError> {
    let mut ws = GoodnessWorkspace::new(0);
    for (chain, cols, name) in cases {
        let n = cols.len();
        let f = |p: GoodnessParams, cols: &VarSubset, q: &[f64], ws: &mut GoodnessWorkspace| {
            evaluator(model, Measure::Goodness(p), chain, cols).evaluate(q, ws).unwrap()
        };
        let base = f(GoodnessParams::PAPER, cols, q, &mut ws);
        let h = hadamard(&jacobian(chain, cols, q), None, 1.0) * 0.25f64.powi(n.min(6) as i32);
        // Order of the variables.
        let perm = f(GoodnessParams::PAPER, &shuffled(model, cols, key), q, &mut ws);
        prop_assert!(close_or_singular(base, perm, 1e-9, h), "{name}: order changes goodness {base:e} -> {perm:e}");
        // w: for n >= 6, f(s w) = s^-3 f(w).
        if n >= 6 {
            for s in [0.5, 3.0] {
                let fw = f(GoodnessParams { d_max: 0.25, w: s }, cols, q, &mut ws);
                let hw = h * s.powi(-3).max(1.0);
                prop_assert!(close_or_singular(fw, base * s.powi(-3), 1e-9, hw), "{name}: w = {s}: {fw:e}");
            }
        }
        // d_max: below every distance to a limit, every d_i = d_max and f ~ d_max^min(n, 6).
        let dmin = cols
            .vars()
            .iter()
            .map(|v| {
                let var = model.variable(*v);
                limit_distance(q[v.index()], var.lower, var.upper, f64::INFINITY)
            })
            .fold(f64::INFINITY, f64::min);
        let d0 = (0.5 * dmin).min(0.25);
        if d0 > 1e-6 {
            let f0 = f(GoodnessParams { d_max: d0, w: 1.0 }, cols, q, &mut ws);
            let y = evaluator(model, Measure::Yoshikawa, chain, cols).evaluate(q, &mut ws).unwrap();
            let deg = n.min(6) as i32;
            prop_assert!(
                close_or_singular(f0, y * d0.powi(deg), 1e-9, h * (d0 / 0.25).powi(deg)),
                "{name}: all d_i = d_max: {f0:e} vs {:e}",
                y * d0.powi(deg)
            );
            let f1 = f(GoodnessParams { d_max: 0.5 * d0, w: 1.0 }, cols, q, &mut ws);
            let h0 = h * (d0 / 0.25).powi(deg);
            prop_assert!(
                close_or_singular(f1, f0 * 0.5f64.powi(deg), 1e-9, h0),
                "{name}: d_max/2 gives {f1:e}, f0 {f0:e}"
            );
        }
        // At and beyond each limit of each variable: exactly 0.
        let i = (key as usize) % n;
        let v = cols.vars()[i];
        let var = model.variable(v);
        let mut at = q.to_vec();
        for bound in [var.lower, var.upper] {
            if bound.is_finite() {
                for x in [bound, bound + (bound - q[v.index()]).signum() * 1e-3] {
                    at[v.index()] = x;
                    prop_assert_eq!(f(GoodnessParams::PAPER, cols, &at, &mut ws), 0.0, "{} at {}", var.name, x);
                }
            }
        }
        // The frame of the Jacobian does not matter: the same tip from the model's root.
        let from_root = Chain::from_root(model, chain.tip()).unwrap();
        let fr = evaluator(model, Measure::PAPER, &from_root, cols).evaluate(q, &mut ws).unwrap();
        prop_assert!(close_or_singular(fr, base, 1e-9, h), "{name}: base frame changes goodness {base:e} -> {fr:e}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn seednoid_measures_match_faer_svd(q in configuration(&seednoid())) {
        let model = seednoid();
        check_against_svd(&model, &seednoid_cases(&model), &q)?;
    }

    #[test]
    fn panda_measures_match_faer_svd(q in configuration(&panda())) {
        let model = panda();
        check_against_svd(&model, &panda_cases(&model), &q)?;
    }

    #[test]
    fn seednoid_scaling_order_limits_and_frame(q in configuration(&seednoid()), key in any::<u64>()) {
        let model = seednoid();
        check_laws(&model, &seednoid_cases(&model), &q, key)?;
    }

    #[test]
    fn panda_scaling_order_limits_and_frame(q in configuration(&panda()), key in any::<u64>()) {
        let model = panda();
        check_laws(&model, &panda_cases(&model), &q, key)?;
    }

    #[test]
    fn minimum_over_tips_is_the_smallest_tip(q in configuration(&seednoid())) {
        let model = seednoid();
        let cases = seednoid_cases(&model);
        let tips: Vec<(Chain, VarSubset)> = cases.iter().map(|(c, s, _)| (c.clone(), s.clone())).collect();
        let all = GoodnessEvaluator::new(&model, Measure::PAPER, tips).unwrap();
        let mut ws = all.workspace();
        let mut each = vec![0.0; cases.len()];
        all.evaluate_each(&q, &mut ws, &mut each).unwrap();
        for ((chain, cols, name), e) in cases.iter().zip(&each) {
            let single = evaluator(&model, Measure::PAPER, chain, cols).evaluate(&q, &mut ws).unwrap();
            prop_assert_eq!(single.to_bits(), e.to_bits(), "{}", name);
        }
        let min = each.iter().copied().fold(f64::INFINITY, f64::min);
        prop_assert_eq!(all.evaluate(&q, &mut ws).unwrap(), min);
    }
}

/// `evaluate_many` against `evaluate`, bit for bit, for every case and for the evaluator of all
/// of them (the minimum over tips): batches of `qs.len()` configurations (four side by side, then
/// the rest), with the variables of `at_limit` moved to a limit in the configurations that
/// `key` picks, so that lanes drop out of a batch at the joint-limit test.
fn check_many(
    model: &Model,
    cases: &[(Chain, VarSubset, &str)],
    qs: &[Vec<f64>],
    key: u64,
) -> Result<(), TestCaseError> {
    let mut qs = qs.to_vec();
    for (i, q) in qs.iter_mut().enumerate() {
        if key >> (i % 64) & 1 == 1 {
            let index = (key as usize >> 8).wrapping_add(i) % model.num_variables();
            let v = &model.variables()[index];
            let limit = if i % 2 == 0 { v.lower } else { v.upper };
            if limit.is_finite() {
                q[index] = limit;
            }
        }
    }
    let refs: Vec<&[f64]> = qs.iter().map(Vec::as_slice).collect();
    let tips: Vec<(Chain, VarSubset)> = cases.iter().map(|(c, s, _)| (c.clone(), s.clone())).collect();
    let mut evaluators: Vec<(GoodnessEvaluator, &str)> =
        cases.iter().map(|(c, s, name)| (evaluator(model, Measure::PAPER, c, s), *name)).collect();
    evaluators.push((GoodnessEvaluator::new(model, Measure::PAPER, tips.clone()).unwrap(), "every tip"));
    evaluators.push((GoodnessEvaluator::new(model, Measure::Yoshikawa, tips).unwrap(), "every tip, Yoshikawa"));
    for (eval, name) in &evaluators {
        let mut ws = eval.workspace();
        let mut out = vec![f64::NAN; qs.len()];
        eval.evaluate_many(&refs, &mut ws, &mut out).unwrap();
        for (i, q) in qs.iter().enumerate() {
            let one = eval.evaluate(q, &mut ws).unwrap();
            prop_assert_eq!(
                out[i].to_bits(),
                one.to_bits(),
                "{}: configuration {} of {}: {:e} vs {:e}",
                name,
                i,
                qs.len(),
                out[i],
                one
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn seednoid_batches_equal_single_evaluations(
        qs in prop::collection::vec(configuration(&seednoid()), 1..=9),
        key in any::<u64>(),
    ) {
        let model = seednoid();
        check_many(&model, &seednoid_cases(&model), &qs, key)?;
    }

    #[test]
    fn panda_batches_equal_single_evaluations(
        qs in prop::collection::vec(configuration(&panda()), 1..=9),
        key in any::<u64>(),
    ) {
        let model = panda();
        check_many(&model, &panda_cases(&model), &qs, key)?;
    }
}

#[test]
fn a_bad_configuration_in_a_batch_is_an_error_naming_it() {
    let model = panda();
    let (chain, cols, _) = panda_cases(&model).remove(0);
    let eval = evaluator(&model, Measure::PAPER, &chain, &cols);
    let mut ws = eval.workspace();
    let good = vec![0.1; 7];
    let mut bad = good.clone();
    bad[3] = f64::NAN;
    let mut out = [0.0; 2];
    let err = eval.evaluate_many(&[&good, &bad], &mut ws, &mut out).unwrap_err();
    assert!(err.to_string().contains("panda_joint4"), "{err}");
    let err = eval.evaluate_many(&[&good], &mut ws, &mut out).unwrap_err();
    assert!(err.to_string().contains("one per configuration"), "{err}");
}

const PLANAR: &str = r#"<robot name="planar2">
  <link name="base"/><link name="upper"/><link name="lower"/><link name="hand"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="2" effort="1" velocity="1"/></joint>
  <joint name="hand_joint" type="fixed"><parent link="lower"/><child link="hand"/>
    <origin xyz="0.4 0 0"/></joint>
</robot>"#;

/// x, y, z slides then a Z-Y-X wrist whose axes meet at the tip, and a continuous joint.
const CARTESIAN: &str = r#"<robot name="cartesian">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/><link name="tip"/>
  <joint name="x" type="prismatic"><parent link="base"/><child link="a"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="y" type="prismatic"><parent link="a"/><child link="b"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="z" type="prismatic"><parent link="b"/><child link="c"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="rz" type="continuous"><parent link="c"/><child link="d"/><axis xyz="0 0 1"/></joint>
  <joint name="ry" type="revolute"><parent link="d"/><child link="e"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="rx" type="revolute"><parent link="e"/><child link="tip"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>"#;

#[test]
fn golden_planar_two_link_arm() {
    // Columns (-l1 s1 - l2 s12, l1 c1 + l2 c12, 0, 0, 0, 1) and (-l2 s12, l2 c12, 0, 0, 0, 1):
    // the squared 2x2 minors sum to l1^2 l2^2 sin^2 q2 + l1^2, so Yoshikawa's measure is
    // l1 sqrt(1 + l2^2 sin^2 q2), whatever q1.
    let model = Model::from_urdf_str(PLANAR, &LoadOptions::default()).unwrap();
    let chain = Chain::from_names(&model, "base", "hand").unwrap();
    let cols = VarSubset::from_names(&model, &["shoulder", "elbow"]).unwrap();
    let yosh = evaluator(&model, Measure::Yoshikawa, &chain, &cols);
    let good = evaluator(&model, Measure::PAPER, &chain, &cols);
    let mut ws = yosh.workspace();
    for (q1, q2) in [(0.0f64, 0.0f64), (0.7, 1.2), (-2.0, -2.5), (2.9, 1.9)] {
        let want = 0.5 * (1.0 + 0.16 * q2.sin().powi(2)).sqrt();
        let y = yosh.evaluate(&[q1, q2], &mut ws).unwrap();
        assert!((y - want).abs() < 1e-15, "q = ({q1}, {q2}): {y} vs {want}");
        let d = [limit_distance(q1, -3.0, 3.0, 0.25), limit_distance(q2, -3.0, 2.0, 0.25)];
        let g = good.evaluate(&[q1, q2], &mut ws).unwrap();
        assert!((g - want * d[0] * d[1]).abs() < 1e-15, "goodness at ({q1}, {q2}): {g}");
    }
    // The elbow at its upper limit, and beyond it.
    assert_eq!(good.evaluate(&[0.0, 2.0], &mut ws).unwrap(), 0.0);
    assert_eq!(good.evaluate(&[0.0, 2.5], &mut ws).unwrap(), 0.0);
}

#[test]
fn golden_cartesian_robot_with_a_wrist() {
    // At the wrist centre the Jacobian is [I 0; 0 [z, Rz y, Rz Ry x]]: Yoshikawa's measure is
    // |det [z, Rz y, Rz Ry x]| = |cos(ry)|; the continuous joint rz always has d = d_max.
    let model = Model::from_urdf_str(CARTESIAN, &LoadOptions::default()).unwrap();
    let chain = Chain::from_names(&model, "base", "tip").unwrap();
    let cols = VarSubset::all(&model);
    let mut ws = GoodnessWorkspace::new(6);
    for (q, w) in [([0.1, -0.2, 0.3, 2.0, 0.4, -0.3], 1.0), ([0.9, 0.0, -0.95, -7.0, -1.2, 1.9], 0.5)] {
        let y = evaluator(&model, Measure::Yoshikawa, &chain, &cols).evaluate(&q, &mut ws).unwrap();
        assert!((y - q[4].cos().abs()).abs() < 1e-15, "{q:?}: {y}");
        let p = GoodnessParams { d_max: 0.25, w };
        let g = evaluator(&model, Measure::Goodness(p), &chain, &cols).evaluate(&q, &mut ws).unwrap();
        let lim = [(-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), (f64::NEG_INFINITY, f64::INFINITY), (-1.5, 1.5), (-2.0, 2.0)];
        let d: f64 = q.iter().zip(lim).map(|(&x, (lo, hi))| limit_distance(x, lo, hi, 0.25)).product();
        let want = q[4].cos().abs() * d / (w * w * w);
        assert!((g - want).abs() < 1e-15 * want.max(1.0), "{q:?}, w {w}: {g} vs {want}");
        let ic = evaluator(&model, Measure::InverseCondition, &chain, &cols).evaluate(&q, &mut ws).unwrap();
        assert!(ic > 0.0 && ic <= 1.0);
    }
    // The gimbal singularity ry = pi/2 would be outside the limits; at ry = 1.5 the measure is
    // cos(1.5) and the inverse condition number is small but positive.
    let q = [0.0, 0.0, 0.0, 0.0, 1.5 - 1e-9, 0.0];
    let y = evaluator(&model, Measure::Yoshikawa, &chain, &cols).evaluate(&q, &mut ws).unwrap();
    assert!((y - (1.5f64 - 1e-9).cos()).abs() < 1e-15);
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let model = Model::from_urdf_str(PLANAR, &LoadOptions::default()).unwrap();
    let chain = Chain::from_names(&model, "base", "hand").unwrap();
    let cols = VarSubset::from_names(&model, &["shoulder", "elbow"]).unwrap();
    let good = evaluator(&model, Measure::PAPER, &chain, &cols);
    let mut ws = good.workspace();
    let check = |e: GoodnessError, want: &str| {
        let msg = e.to_string();
        assert!(msg.contains(want), "'{msg}' should contain '{want}'");
    };
    check(good.evaluate(&[0.0], &mut ws).unwrap_err(), "configuration: expected 2 values, got 1");
    check(good.evaluate(&[0.0, f64::NAN], &mut ws).unwrap_err(), "'elbow'");
    check(good.evaluate(&[f64::INFINITY, 0.0], &mut ws).unwrap_err(), "'shoulder'");
    check(good.evaluate_each(&[0.0, 0.0], &mut ws, &mut []).unwrap_err(), "one per tip");
    for (measure, name) in [
        (Measure::Goodness(GoodnessParams { d_max: 0.0, w: 1.0 }), "'d_max'"),
        (Measure::Goodness(GoodnessParams { d_max: 0.25, w: f64::NAN }), "'w'"),
        (Measure::TracIkManip1 { k: -1.0 }, "'k'"),
    ] {
        check(GoodnessEvaluator::new(&model, measure, vec![(chain.clone(), cols.clone())]).unwrap_err(), name);
    }
    check(GoodnessEvaluator::new(&model, Measure::PAPER, Vec::new()).unwrap_err(), "at least one tip");
    let empty = VarSubset::new(&model, &[]).unwrap();
    check(GoodnessEvaluator::new(&model, Measure::PAPER, vec![(chain.clone(), empty)]).unwrap_err(), "'hand'");
    // A chain and a subset of another model.
    let other = panda();
    let pchain = Chain::from_names(&other, "panda_link0", "panda_link8").unwrap();
    check(GoodnessEvaluator::new(&model, Measure::PAPER, vec![(pchain, cols.clone())]).unwrap_err(), "chain");
    let pcols = VarSubset::all(&other);
    check(GoodnessEvaluator::new(&model, Measure::PAPER, vec![(chain, pcols)]).unwrap_err(), "variable subset");
    // The low-level entry point checks its lengths and values too.
    let jac = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]];
    check(Measure::PAPER.of_jacobian(&jac, &[0.0, 1.0], &[0.0], &[1.0], &mut ws).unwrap_err(), "joint values");
    check(Measure::PAPER.of_jacobian(&jac, &[f64::NAN], &[0.0], &[1.0], &mut ws).unwrap_err(), "column 0");
}

/// Columns of a random 6 x n Jacobian: the first `lin` with a linear part, the others angular only.
fn random_columns(n: usize, lin: usize, seed: u64) -> Vec<[f64; 6]> {
    let mut x = seed | 1;
    let mut next = move || {
        // xorshift64*, mapped to [-1, 1).
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    (0..n).map(|c| std::array::from_fn(|r| if r < 3 && c >= lin { 0.0 } else { next() })).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// The Gram matrix's volume is the product of the singular values (faer's SVD), whether a
    /// column with no linear part is added whole or as an angular term; an added `s I` never
    /// lowers it and bounds the term `s w w^T` of any unit `w`.
    #[test]
    fn gram_volume_is_the_product_of_singular_values(n in 6usize..11, lin in 4usize..7, seed in any::<u64>(), s in 0.01f64..1.0) {
        let lin = lin.min(n);
        let cols = random_columns(n, lin, seed);
        let sv = faer_singular_values(&cols, None, 1.0);
        let reference: f64 = sv.iter().product();
        let mut whole = ikseed_goodness::Gram6::new();
        let mut split = ikseed_goodness::Gram6::new();
        for (c, col) in cols.iter().enumerate() {
            let v = DVec3::new(col[0], col[1], col[2]);
            let w = DVec3::new(col[3], col[4], col[5]);
            whole.add_column(v, w);
            if c < lin {
                split.add_column(v, w);
            } else {
                split.add_angular(w, 1.0);
            }
        }
        for i in 0..6 {
            for j in 0..6 {
                let direct: f64 = cols.iter().map(|c| c[i] * c[j]).sum();
                prop_assert!((whole.get(i, j) - direct).abs() <= 1e-12 * (1.0 + direct.abs()), "entry ({i}, {j})");
            }
        }
        // Ill-conditioned draws may be refused (None); a value must then be right.
        for (g, what) in [(whole, "whole"), (split, "split")] {
            if let Some(v) = g.volume() {
                prop_assert!(close(v, reference, 1e-8), "{what}: {v:e} against {reference:e}");
            } else {
                prop_assert!(sv[5] < 1e-6 * sv[0], "{what}: refused a well-conditioned matrix ({sv:?})");
            }
        }
        let w = DVec3::new(cols[0][3], cols[0][4], cols[0][5]).normalize();
        let (mut with_term, mut with_identity) = (split, split);
        with_term.add_angular(w, s);
        with_identity.add_angular_identity(s);
        if let (Some(a), Some(b), Some(c)) = (split.volume(), with_term.volume(), with_identity.volume()) {
            prop_assert!(a <= b * (1.0 + 1e-12) && b <= c * (1.0 + 1e-12), "{a:e} <= {b:e} <= {c:e}");
        }
    }
}

#[test]
fn gram_volume_refuses_a_singular_matrix() {
    let mut g = ikseed_goodness::Gram6::new();
    // Five columns: rank 5.
    for col in random_columns(5, 5, 7) {
        g.add_column(DVec3::new(col[0], col[1], col[2]), DVec3::new(col[3], col[4], col[5]));
    }
    assert_eq!(g.volume(), None);
    // No linear part at all: the linear block is zero.
    let mut g = ikseed_goodness::Gram6::new();
    g.add_angular_identity(1.0);
    assert_eq!(g.volume(), None);
}
