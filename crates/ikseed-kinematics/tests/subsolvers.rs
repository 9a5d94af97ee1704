//! Round trips of the analytic sub-solvers: the spherical wrist (random wrist angles -> hand
//! rotation -> both solutions -> the same rotation, near and at the singularity) and the
//! parallelogram lifter.

// 1.5707 is the limit the Seednoid's URDF writes for its quarter-turn joints, not pi/2.
#![allow(clippy::approx_constant)]

use ikseed_kinematics::glam::{DMat3, DVec3};
use ikseed_kinematics::math::log3;
use ikseed_kinematics::testing::{panda, seednoid};
use ikseed_kinematics::wrist::{angle_within, wrap};
use ikseed_kinematics::{Chain, Lifter, LoadOptions, Model, ModelError, SphericalWrist, WristLimits};
use proptest::prelude::*;

fn right_wrist(m: &Model) -> SphericalWrist {
    SphericalWrist::from_names(
        m,
        "r_elbow_link",
        "r_hand_link",
        ["r_wrist_y_joint", "r_wrist_r_joint", "r_hand_y_joint"],
        &[("r_wrist_p_joint", 0.0)],
    )
    .unwrap()
}

/// The hand rotation relative to the lower arm for wrist angles `t`, by the model's own FK.
fn hand_rotation(m: &Model, t: [f64; 3], names: [&str; 3], lower: &str, hand: &str) -> DMat3 {
    let named = names.iter().copied().zip(t);
    let q = m.configuration_from_named(&m.zero_configuration(), named).unwrap();
    Chain::from_names(m, lower, hand).unwrap().fk(&q).matrix3
}

fn rot_err(a: &DMat3, b: &DMat3) -> f64 {
    log3(&(a.transpose() * *b)).length()
}

fn same_angle(a: f64, b: f64) -> bool {
    wrap(a - b).abs() < 1e-7
}

const NAMES: [&str; 3] = ["r_wrist_y_joint", "r_wrist_r_joint", "r_hand_y_joint"];

fn round_trip(t: [f64; 3], expect_original: bool) -> Result<(), TestCaseError> {
    let m = seednoid();
    let w = right_wrist(&m);
    let target = hand_rotation(&m, t, NAMES, "r_elbow_link", "r_hand_link");
    // The solver's own forward map agrees with the model's FK.
    prop_assert!(rot_err(&w.forward(t), &target) < 1e-12);
    // Express both in an arbitrary common frame: the lower arm somewhere in the world.
    let lower = DMat3::from_euler(glam::EulerRot::ZYX, 0.7, -0.3, 2.1);
    let sols = w.solve(&lower, &(lower * target), 0.25);
    prop_assert!(!sols.is_empty());
    let mut found = false;
    for s in sols.as_slice() {
        let r = w.forward(*s);
        prop_assert!(rot_err(&r, &target) < 1e-9, "solution {s:?} of {t:?}: error {}", rot_err(&r, &target));
        found |= same_angle(s[0], t[0]) && same_angle(s[1], t[1]) && same_angle(s[2], t[2]);
    }
    if expect_original {
        prop_assert_eq!(sols.len(), 2);
        prop_assert!(found, "the original angles {t:?} are among {:?}", sols.as_slice());
        // The two branches of a Z-X-Z wrist: (t1 + pi, -t2, t3 + pi).
        let [a, b] = [sols.as_slice()[0], sols.as_slice()[1]];
        prop_assert!(same_angle(a[0] + std::f64::consts::PI, b[0]) && same_angle(-a[1], b[1]));
    }
    Ok(())
}

use ikseed_kinematics::glam;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn wrist_round_trip(t1 in -3.1f64..3.1, t2 in 0.01f64..3.1, sign in prop::bool::ANY, t3 in -3.1f64..3.1) {
        let t2 = if sign { t2 } else { -t2 };
        round_trip([t1, t2, t3], true)?;
    }

    #[test]
    fn wrist_round_trip_near_singular(t1 in -3.1f64..3.1, e in -1e-6f64..1e-6, t3 in -3.1f64..3.1) {
        // Near wrist_r = 0 the first and last axes nearly line up; the rotation must still be
        // reproduced exactly, whatever split of t1 + t3 the solver picks.
        round_trip([t1, e, t3], false)?;
    }

    #[test]
    fn solving_within_limits_is_solving_then_filtering(
        t in prop::array::uniform3(-3.1f64..3.1),
        near_singular in prop::bool::weighted(0.1),
        lower_euler in prop::array::uniform3(-3.1f64..3.1),
        centre in prop::array::uniform3(-4.0f64..4.0),
        width in prop::array::uniform3(0.0f64..7.0),
        kind in 0u8..3,
    ) {
        // Random ranges: narrow to wider than a turn, some beyond +-pi (the check moves angles
        // by whole turns), some empty-free. The early checks must keep exactly the solutions
        // that survive the per-angle check after a full solve, with the same bits.
        let limits: [(f64, f64); 3] = std::array::from_fn(|k| (centre[k] - width[k] / 2.0, centre[k] + width[k] / 2.0));
        // The Seednoid's Euler-type wrist, an oblique one, and a Tait-Bryan one (whose middle
        // angle is checked before the solve).
        let w = match kind {
            0 => right_wrist(&seednoid()),
            1 => SphericalWrist::from_names(&oblique_wrist(), "arm", "hand", ["w1", "w2", "w3"], &[]).unwrap(),
            _ => SphericalWrist::from_names(&tait_bryan_wrist(), "arm", "hand", ["w1", "w2", "w3"], &[]).unwrap(),
        };
        // Near the singularity: the first and last axes line up (Euler: t2 = 0; Tait-Bryan:
        // t2 = pi/2).
        let t = match (near_singular, kind) {
            (true, 2) => [t[0], std::f64::consts::FRAC_PI_2 + t[1] * 1e-7, t[2]],
            (true, _) => [t[0], t[1] * 1e-7, t[2]],
            _ => t,
        };
        let lower = DMat3::from_euler(glam::EulerRot::ZYX, lower_euler[0], lower_euler[1] / 2.0, lower_euler[2]);
        let hand = lower * w.forward(t);
        let prepared = w.prepare_hand(&hand);
        let all = w.solve_prepared(&lower, &prepared, 0.1);
        let expected: Vec<[u64; 3]> = all
            .as_slice()
            .iter()
            .filter_map(|s| {
                let a: Option<Vec<f64>> = (0..3).map(|k| angle_within(s[k], limits[k].0, limits[k].1)).collect();
                a.map(|a| [a[0].to_bits(), a[1].to_bits(), a[2].to_bits()])
            })
            .collect();
        // The wrist's own prepared limits and the plain ones give the same solutions.
        for prepared_limits in [w.limits(limits), WristLimits::new(limits)] {
            let within = w.solve_within(&lower, &prepared, 0.1, &prepared_limits);
            let got: Vec<[u64; 3]> = within.as_slice().iter().map(|s| s.map(f64::to_bits)).collect();
            prop_assert_eq!(&got, &expected, "limits {:?}, all {:?}", limits, all.as_slice());
            // The cheap first check never rejects a wrist with solutions.
            if !w.may_solve_within(&lower, &prepared, &prepared_limits) {
                prop_assert!(got.is_empty(), "rejected, yet {:?}", got);
            }
        }
    }

    #[test]
    fn general_wrist_round_trip(t1 in -3.1f64..3.1, t2 in -3.1f64..3.1, t3 in -3.1f64..3.1) {
        let m = oblique_wrist();
        let names = ["w1", "w2", "w3"];
        let w = SphericalWrist::from_names(&m, "arm", "hand", names, &[]).unwrap();
        let target = hand_rotation(&m, [t1, t2, t3], names, "arm", "hand");
        let sols = w.solve(&DMat3::IDENTITY, &target, 0.0);
        prop_assert!(!sols.is_empty());
        for s in sols.as_slice() {
            prop_assert!(rot_err(&w.forward(*s), &target) < 1e-9);
        }
    }

    #[test]
    fn lifter_round_trip(a in 0.0f64..1.5707, k in -1.5707f64..0.0) {
        let m = seednoid();
        let lifter = Lifter::from_names(&m, "ankle_joint", "knee_joint", "lifter_base_link", "lifter_top_link").unwrap();
        let (x, z) = lifter.forward(a, k);
        // Agrees with the model's FK through the mimic joints.
        let q = m.configuration_from_named(&m.zero_configuration(), [("ankle_joint", a), ("knee_joint", k)]).unwrap();
        let top = Chain::from_names(&m, "lifter_base_link", "lifter_top_link").unwrap().fk(&q);
        prop_assert!((top.translation - DVec3::new(x, 0.0, z)).length() < 1e-12);
        // KINEMATICS.md's closed form.
        prop_assert!((x + 0.25 * (a.sin() + k.sin())).abs() < 1e-12);
        prop_assert!((z - 0.225 - 0.25 * (a.cos() + k.cos())).abs() < 1e-12);
        let sols = lifter.inverse_within_limits(x, z);
        prop_assert!(sols.iter().any(|&(a2, k2)| (a2 - a).abs() < 1e-7 && (k2 - k).abs() < 1e-7), "{a} {k} -> {sols:?}");
        for (a2, k2) in lifter.inverse(x, z) {
            let (x2, z2) = lifter.forward(a2, k2);
            prop_assert!((x2 - x).abs() < 1e-12 && (z2 - z).abs() < 1e-12);
        }
        // Height only: the knee that keeps x at 0 is -ankle. The knee is an arcsine, whose
        // rounding grows like 1 / cos(a) towards a = pi/2 (1.3e-15 / cos(a) covers it).
        let kn = lifter.knee_for_x(a, 0.0).unwrap();
        prop_assert!((kn + a).abs() < 1e-12 + 1.3e-15 / a.cos(), "{a}: {kn}");
    }
}

#[test]
fn lifter_knee_near_the_vertical() {
    // The case proptest found: the arcsine's rounding near a = pi/2 exceeds 1e-12.
    let m = seednoid();
    let lifter = Lifter::from_names(&m, "ankle_joint", "knee_joint", "lifter_base_link", "lifter_top_link").unwrap();
    for a in [1.570611536226823, 1.5707, 1.5, 0.0] {
        let kn = lifter.knee_for_x(a, 0.0).unwrap();
        assert!((kn + a).abs() < 1e-12 + 1.3e-15 / f64::cos(a), "{a}: {kn} ({:e})", kn + a);
    }
}

#[test]
fn wrist_exactly_singular() {
    for (t1, t3) in [(0.0, 0.0), (0.3, -1.2), (2.9, 2.9)] {
        round_trip([t1, 0.0, t3], false).unwrap();
        let m = seednoid();
        let w = right_wrist(&m);
        let target = w.forward([t1, 0.0, t3]);
        let sols = w.solve(&DMat3::IDENTITY, &target, 0.25);
        assert!(sols.singular);
        // Joint 1 takes the hint, joint 3 the rest of the turn.
        assert!(sols.as_slice().iter().any(|s| same_angle(s[0], 0.25) && same_angle(s[2], t1 + t3 - 0.25)));
    }
}

#[test]
fn wrist_centre_is_where_the_axes_meet() {
    let m = seednoid();
    let w = right_wrist(&m);
    // In the lower-arm frame the centre is the wrist_center link's origin (zero pose):
    let q = m.zero_configuration();
    let c = Chain::from_names(&m, "r_elbow_link", "r_wrist_center").unwrap().fk(&q).translation;
    assert!((w.center_in_lower_arm() - c).length() < 1e-12);
    // and in the hand frame it is 0.04 m up the hand's z axis.
    assert!((w.center_in_hand() - DVec3::new(0.0, 0.0, 0.04)).length() < 1e-12);
}

#[test]
fn panda_last_joints_are_not_a_spherical_wrist() {
    let m = panda();
    let err = SphericalWrist::from_names(
        &m,
        "panda_link4",
        "panda_link7",
        ["panda_joint5", "panda_joint6", "panda_joint7"],
        &[],
    )
    .unwrap_err();
    assert!(matches!(err, ModelError::Mechanism(ref s) if s.contains("not a spherical wrist")), "{err}");
    // A joint on the path that is neither a wrist joint nor held is named.
    let m = seednoid();
    let err = SphericalWrist::from_names(&m, "r_elbow_link", "r_hand_link", NAMES, &[]).unwrap_err();
    assert!(err.to_string().contains("r_wrist_p_joint"), "{err}");
}

#[test]
fn lifter_rejects_other_mechanisms() {
    let m = seednoid();
    let err = Lifter::from_names(&m, "waist_y_joint", "waist_p_joint", "waist_link", "hip_center").unwrap_err();
    assert!(err.to_string().contains("parallelogram"), "{err}");
}

/// The Seednoid's wrist limits (wrist_r in [-0.436, 1.484]) reject a middle angle beyond them
/// (1.6 rad fits neither 1.6 nor -1.6; the middle-cosine bound rejects it before the solve) and
/// keep one just inside.
#[test]
fn solving_within_limits_rejects_an_out_of_range_middle_angle() {
    let m = seednoid();
    let w = right_wrist(&m);
    let limits = WristLimits::new([(-1.5707, 1.5707), (-0.436, 1.484), (-2.0, 2.0)]);
    let lower = DMat3::from_euler(glam::EulerRot::ZYX, 0.4, -0.2, 1.0);
    // Of the two branches, (0.2, t2, 0.5) and (0.2 + pi, -t2, 0.5 + pi), the second always has
    // wrist_y outside +-1.5707: the solution itself survives when t2 is within wrist_r's limits.
    for (t2, expect) in [(1.6, 0), (1.48, 1), (0.3, 1), (-0.3, 1), (-0.43, 1), (-0.45, 0), (-1.6, 0)] {
        let hand = w.prepare_hand(&(lower * w.forward([0.2, t2, 0.5])));
        let got = w.solve_within(&lower, &hand, 0.0, &limits);
        assert_eq!(got.len(), expect, "t2 = {t2}: {:?}", got.as_slice());
        if expect == 1 {
            let s = got.as_slice()[0];
            assert!(same_angle(s[0], 0.2) && same_angle(s[1], t2) && same_angle(s[2], 0.5), "{s:?}");
        }
    }
    assert_eq!(limits.limits()[1], (-0.436, 1.484));
}

#[test]
fn angle_helpers() {
    use std::f64::consts::PI;
    assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
    assert!((wrap(-PI) - PI).abs() < 1e-12);
    assert_eq!(angle_within(0.5, 0.0, 1.0), Some(0.5));
    assert!((angle_within(0.5 - 2.0 * PI, 0.0, 1.0).unwrap() - 0.5).abs() < 1e-12);
    assert_eq!(angle_within(2.0, -1.0, 1.0), None);
}

/// A Tait-Bryan wrist (Z-X-Y, as TALOS's), with rotated joint frames, meeting at (0, 0, 0.2).
fn tait_bryan_wrist() -> Model {
    let urdf = r#"<robot name="tait_bryan">
  <link name="arm"/><link name="w1l"/><link name="w2l"/><link name="w3l"/><link name="hand"/>
  <joint name="w1" type="revolute"><parent link="arm"/><child link="w1l"/>
    <origin xyz="0 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="w2" type="revolute"><parent link="w1l"/><child link="w2l"/>
    <axis xyz="1 0 0"/><limit lower="-1.4" upper="1.4" effort="1" velocity="1"/></joint>
  <joint name="w3" type="revolute"><parent link="w2l"/><child link="w3l"/>
    <axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" effort="1" velocity="1"/></joint>
  <joint name="flange" type="fixed"><parent link="w3l"/><child link="hand"/>
    <origin xyz="0 0 0.05" rpy="0 0.4 0"/></joint>
</robot>"#;
    Model::from_urdf_str(urdf, &LoadOptions::default()).unwrap()
}

/// The middle angle's check of a Tait-Bryan wrist rejects wrists whose middle angle is outside
/// its limits, and only those: for hands made by angles inside and outside the middle limits,
/// `may_solve_within` is false only when no solution is within them, and false for most hands
/// whose middle angle is far outside (the check does its job).
#[test]
fn a_tait_bryan_wrist_checks_its_middle_angle_first() {
    use rand::{Rng, SeedableRng};
    let m = tait_bryan_wrist();
    let w = SphericalWrist::from_names(&m, "arm", "hand", ["w1", "w2", "w3"], &[]).unwrap();
    assert!(!w.is_euler());
    let limits = [(-2.5, 2.5), (-0.6, 0.9), (-2.0, 2.0)];
    let prepared_limits = w.limits(limits);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (mut rejected_far, mut far) = (0, 0);
    for _ in 0..2000 {
        let t = [rng.random_range(-2.5..2.5), rng.random_range(-1.5..1.5), rng.random_range(-2.0..2.0)];
        let hand = w.prepare_hand(&w.forward(t));
        let may = w.may_solve_within(&DMat3::IDENTITY, &hand, &prepared_limits);
        let sols = w.solve_within(&DMat3::IDENTITY, &hand, 0.0, &WristLimits::new(limits));
        assert!(may || sols.is_empty(), "{t:?}: rejected, yet {:?}", sols.as_slice());
        // Far outside: the other branch's middle angle (pi - t2) is outside too.
        if t[1] < -0.7 || (t[1] > 1.0 && std::f64::consts::PI - t[1] > 0.9) {
            far += 1;
            rejected_far += usize::from(!may);
        }
    }
    assert!(far > 100 && rejected_far == far, "{rejected_far} of {far} rejected");
}

/// A wrist with oblique, non-orthogonal axes meeting at (0.1, 0, 0.3) of `arm`.
fn oblique_wrist() -> Model {
    let urdf = r#"<robot name="oblique">
  <link name="arm"/><link name="w1l"/><link name="w2l"/><link name="w3l"/><link name="hand"/>
  <joint name="w1" type="continuous"><parent link="arm"/><child link="w1l"/>
    <origin xyz="0.1 0 0.3" rpy="0.2 0.1 0"/><axis xyz="0 0.2 1"/></joint>
  <joint name="w2" type="continuous"><parent link="w1l"/><child link="w2l"/>
    <origin xyz="0 0 0" rpy="0 0 0.7"/><axis xyz="1 0 0"/></joint>
  <joint name="w3" type="continuous"><parent link="w2l"/><child link="w3l"/>
    <axis xyz="0 1 0.1"/></joint>
  <joint name="flange" type="fixed"><parent link="w3l"/><child link="hand"/>
    <origin xyz="0 0 0.05" rpy="0.3 0 0"/></joint>
</robot>"#;
    Model::from_urdf_str(urdf, &LoadOptions::default()).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The first wrist axis turns with the lower arm and the last with the hand (the model's
    /// Jacobian columns, in the lower-arm frame); for the Seednoid's Euler-type wrist the middle
    /// axis is orthogonal to both.
    #[test]
    fn outer_axes_turn_with_the_lower_arm_and_the_hand(t1 in -3.1f64..3.1, t2 in -3.1f64..3.1, t3 in -3.1f64..3.1) {
        let m = seednoid();
        let w = right_wrist(&m);
        prop_assert!(w.is_euler());
        let names = ["r_wrist_y_joint", "r_wrist_r_joint", "r_hand_y_joint"];
        let q = m.configuration_from_named(&m.zero_configuration(), names.iter().copied().zip([t1, t2, t3])).unwrap();
        let chain = Chain::from_names(&m, "r_elbow_link", "r_hand_link").unwrap();
        let cols = ikseed_kinematics::VarSubset::from_names(&m, &names).unwrap();
        let mut jac = [[0.0; 6]; 3];
        let hand = chain.jacobian(&q, &cols, ikseed_kinematics::JacobianFrame::Base, &mut jac);
        let axis = |c: &[f64; 6]| DVec3::new(c[3], c[4], c[5]);
        let (first, last) = w.outer_axes();
        prop_assert!((axis(&jac[0]) - first).length() < 1e-12, "first axis");
        prop_assert!((axis(&jac[2]) - hand.matrix3 * last).length() < 1e-12, "last axis");
        prop_assert!(axis(&jac[1]).dot(first).abs() < 1e-12 && axis(&jac[1]).dot(hand.matrix3 * last).abs() < 1e-12);
    }
}

#[test]
fn an_oblique_wrist_is_not_of_euler_type() {
    let w = SphericalWrist::from_names(&oblique_wrist(), "arm", "hand", ["w1", "w2", "w3"], &[]).unwrap();
    assert!(!w.is_euler());
    let (first, last) = w.outer_axes();
    assert!((first.length() - 1.0).abs() < 1e-12 && (last.length() - 1.0).abs() < 1e-12);
}
