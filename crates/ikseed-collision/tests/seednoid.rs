//! The bundled Seednoid: known poses (KINEMATICS.md section 4), the arm folded into the torso, a
//! hand inside a table, the automatic matrix, restricted checkers, threads, and agreement with
//! parry's pairwise queries on random states.

mod common;

use std::sync::Arc;

use common::*;
use ikseed_collision::shape::pose_from_affine;
use ikseed_collision::{
    AcmOptions, Body, CollisionChecker, Environment, Reason, adjacent_links, generate_acm, moving_links,
};
use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::testing::configuration;
use ikseed_kinematics::{LinkId, VarSubset};
use parry3d_f64::query;
use proptest::prelude::*;

fn names(v: &[(String, String)]) -> Vec<(&str, &str)> {
    v.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect()
}

#[test]
fn zero_and_reset_poses_are_collision_free_with_the_known_clearances() {
    let m = model();
    for c in [checker(false), checker(true)] {
        let mut ws = c.workspace();
        for q in [m.zero_configuration(), reset_pose()] {
            assert!(!c.in_collision(&q, &mut ws).unwrap());
            assert!(c.colliding_pairs(&q, &mut ws).unwrap().is_empty());
        }
        // The smallest clearance of the zero pose: thumb and index finger, 2.0 mm (the URDF's
        // README, from an independent separating-plane computation).
        let d = c.min_distance(&m.zero_configuration(), &mut ws).unwrap().unwrap();
        let pair = (c.body_name(d.pair.first), c.body_name(d.pair.second));
        assert!(pair.1.ends_with("_indexend_link") && pair.0.ends_with("_thumb_link"), "{pair:?}");
        assert!((d.distance - 0.0020).abs() < 0.0001, "{}", d.distance);
        let [p, q] = d.points.unwrap();
        assert!((p.distance(q) - d.distance).abs() < 1e-12);
    }
    // Without the finger pairs (2 mm apart by design), the zero pose's next clearances are the
    // README's 9-10 mm ones: the lifter top against the waist and hip, the wrist parts against
    // the hand (its 8 mm wheel base to lifter base pair is adjacent through the geometry-less
    // `wheels_top_link`, so not checked).
    let mut acm = acm();
    for side in ["r", "l"] {
        acm.allow(&format!("{side}_thumb_link"), &format!("{side}_indexend_link"), Reason::User);
    }
    let c = CollisionChecker::builder(m.clone()).allowed(acm).build().unwrap();
    let mut ws = c.workspace();
    let d = c.min_distance(&m.zero_configuration(), &mut ws).unwrap().unwrap();
    let pair = (c.body_name(d.pair.first), c.body_name(d.pair.second));
    assert!(d.distance > 0.0089 && d.distance < 0.0105, "{} {pair:?}", d.distance);
}

#[test]
fn an_arm_folded_into_the_torso_collides() {
    let c = checker(false);
    // Shoulder pitched forward, turned inwards, elbow bent: the forearm capsule crosses the torso.
    let q = config_deg(&[("r_shoulder_p_joint", -30.0), ("r_shoulder_y_joint", 90.0), ("r_elbow_joint", -110.0)]);
    let mut ws = c.workspace();
    assert!(c.in_collision(&q, &mut ws).unwrap());
    let pairs = pair_names(&c, &q);
    assert!(names(&pairs).contains(&("body_link", "r_forearm_link")), "{pairs:?}");
    assert!(names(&pairs).contains(&("body_link", "r_elbow_link")), "{pairs:?}");
    assert_eq!(c.min_distance(&q, &mut ws).unwrap().unwrap().distance, 0.0);
    // The same fold with the elbow straight stays clear of the torso.
    let straight = config_deg(&[("r_shoulder_p_joint", -30.0), ("r_shoulder_y_joint", 90.0)]);
    assert!(!names(&pair_names(&c, &straight)).iter().any(|p| p.0 == "body_link"));
}

#[test]
fn a_hand_inside_a_table_collides_with_it_and_nothing_else_does() {
    let m = model();
    let q = m.zero_configuration();
    let mut fk = m.fk_buffer();
    m.fk_all(&q, &mut fk);
    let hand = fk.link(m.link_id("r_hand_link").unwrap()).translation;
    let table_at = |z: f64| {
        let mut env = Environment::new();
        env.add_box("table", DVec3::new(0.3, 0.12, 0.04), DAffine3::from_translation(DVec3::new(hand.x, hand.y, z)));
        CollisionChecker::builder(m.clone()).allowed(acm()).environment(env).build().unwrap()
    };
    // The hand box reaches 0.05 below the hand frame: a thin table top through it.
    let c = table_at(hand.z - 0.03);
    let pairs = pair_names(&c, &q);
    assert!(names(&pairs).contains(&("r_hand_link", "table")), "{pairs:?}");
    assert!(pairs.iter().all(|(_, b)| b == "table"), "the zero pose has no self collision: {pairs:?}");
    assert!(pairs.iter().all(|(a, _)| a.starts_with("r_")), "only the right arm reaches it: {pairs:?}");
    let mut ws = c.workspace();
    let d = c.min_distance(&q, &mut ws).unwrap().unwrap();
    assert_eq!(d.distance, 0.0);
    assert_eq!(c.body_name(d.pair.second), "table");
    // Lowered well below the fingers, the same table is clear: the closest pair is the fingers'
    // 2 mm again.
    let c = table_at(hand.z - 0.40);
    let mut ws = c.workspace();
    assert!(!c.in_collision(&q, &mut ws).unwrap());
    let d = c.min_distance(&q, &mut ws).unwrap().unwrap();
    assert!(matches!(d.pair.second, Body::Link(_)) && (d.distance - 0.0020).abs() < 0.0001, "{d:?}");
}

#[test]
fn the_automatic_matrix_disables_adjacent_and_never_pairs_but_not_hand_torso() {
    let g = generated();
    let allowed = |a: &str, b: &str| g.matrix.is_allowed(a, b);
    let reason = |a: &str, b: &str| match g.matrix.entry(a, b) {
        Some(ikseed_collision::Entry::Allowed(r)) => Some(r.clone()),
        _ => None,
    };
    // Adjacent: through a joint, and through links without geometry (MoveIt's rule).
    for (a, b) in [
        ("r_shoulder_link", "r_shoulder_center"),
        ("wheel_base_link", "lifter_base_link"), // through wheels_top_link
        ("hip_sphere_link", "body_link"),        // through hip_center
        ("r_forearm_link", "r_hand_yaw_link"),   // through r_wrist_center
        ("leg_base_link", "lifter_top_link"),
        ("lifter_top_link", "waist_link"),
    ] {
        assert_eq!(reason(a, b), Some(Reason::Adjacent), "{a} {b}");
    }
    // Never: parts that cannot reach each other.
    for (a, b) in [
        ("wheel_base_link", "head_link"),
        ("wheels_rear_left_mecanum", "r_shoulder_link"),
        ("neck_link", "leg_shank_link"),
    ] {
        assert_eq!(reason(a, b), Some(Reason::Never), "{a} {b}");
    }
    // Hands and forearms can hit the torso, the hip and each other: these stay checked.
    for (a, b) in [
        ("body_link", "r_hand_link"),
        ("body_link", "r_forearm_link"),
        ("hip_sphere_link", "l_forearm_link"),
        ("r_thumb_link", "r_indexend_link"),
    ] {
        assert!(!allowed(a, b), "{a} {b}");
        let stats = g.pairs.iter().find(|p| (p.first == a && p.second == b) || (p.first == b && p.second == a));
        assert!(stats.unwrap().collisions > 0, "{a} {b}");
    }
    // The counts explain every decision.
    assert_eq!(g.samples, 20_000);
    for p in &g.pairs {
        match &p.reason {
            Some(Reason::Never) => assert_eq!(p.collisions, 0),
            Some(Reason::Always) => assert_eq!(p.collisions, 20_000),
            None => assert!(p.collisions > 0 && p.collisions < 20_000),
            r => panic!("unexpected {r:?} for {p:?}"),
        }
    }
    assert_eq!(g.count(&Reason::Adjacent), adjacent_links(&model()).len());
    assert_eq!(g.count(&Reason::Default), 0, "the default pose is collision-free");
    assert!(g.count(&Reason::Never) > 300, "{}", g.count(&Reason::Never));
}

#[test]
fn generation_is_deterministic_on_any_number_of_threads() {
    let robot = CollisionChecker::builder(model()).build().unwrap();
    let opts = AcmOptions { samples: 3000, seed: 11, ..AcmOptions::default() };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| generate_acm(&robot, &opts, &|_| {}).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    // Another seed gives other counts.
    let other = generate_acm(&robot, &AcmOptions { seed: 12, ..opts.clone() }, &|_| {}).unwrap();
    assert_ne!(one.pairs, other.pairs);
    // Progress reports every sample once.
    let done = std::sync::atomic::AtomicUsize::new(0);
    generate_acm(&robot, &opts, &|n| {
        done.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(done.into_inner(), 3000);
}

#[test]
fn the_default_pose_and_always_pairs_follow_the_options() {
    let robot = CollisionChecker::builder(model()).build().unwrap();
    // A default configuration with the right arm in the torso: its pairs become "Default".
    let folded = config_deg(&[("r_shoulder_p_joint", -30.0), ("r_shoulder_y_joint", 90.0), ("r_elbow_joint", -110.0)]);
    let opts = AcmOptions { samples: 500, default_configuration: Some(folded), ..AcmOptions::default() };
    let g = generate_acm(&robot, &opts, &|_| {}).unwrap();
    assert_eq!(g.matrix.entry("body_link", "r_forearm_link"), Some(&ikseed_collision::Entry::Allowed(Reason::Default)));
    // A low threshold marks the frequently colliding finger pair "always".
    let g = generate_acm(&robot, &AcmOptions { samples: 500, always_fraction: 0.2, ..AcmOptions::default() }, &|_| {})
        .unwrap();
    let p = g.pairs.iter().find(|p| p.first == "r_hand_link" && p.second == "r_indexend_link").unwrap();
    assert!(p.collisions >= 100, "{p:?}");
    assert_eq!(p.reason, Some(Reason::Always));
    assert!(generate_acm(&robot, &AcmOptions { always_fraction: 0.0, ..AcmOptions::default() }, &|_| {}).is_err());
}

#[test]
fn restricting_to_an_arm_skips_pairs_it_cannot_change() {
    let c = checker(true);
    let m = model();
    let right = VarSubset::from_names(&m, &ikseed_kinematics::testing::SEEDNOID_RIGHT_ARM).unwrap();
    let moving = moving_links(&m, right.vars());
    let moving_names: Vec<&str> = moving.iter().map(|l| m.link(*l).name.as_str()).collect();
    assert!(moving_names.contains(&"r_upperarm_link") && moving_names.contains(&"r_thumb_tip_link"));
    assert!(moving_names.contains(&"r_shoulder_link"), "the child of r_shoulder_p_joint moves");
    assert!(!moving_names.iter().any(|n| n.starts_with("l_") || *n == "body_link" || *n == "head_link"));
    let arm = c.restricted_to_variables(right.vars());
    // The left arm in the torso: the whole-robot checker sees it, the right-arm checker does not.
    let q = config_deg(&[("l_shoulder_p_joint", -30.0), ("l_shoulder_y_joint", -90.0), ("l_elbow_joint", -110.0)]);
    let mut ws = c.workspace(); // workspaces are shared with restricted checkers
    assert!(c.in_collision(&q, &mut ws).unwrap());
    assert!(!arm.in_collision(&q, &mut ws).unwrap());
    // The lifter moves everything above it, so nothing is skipped for it.
    let lifter = moving_links(&m, &[m.variable_id("ankle_joint").unwrap()]);
    assert!(lifter.contains(&m.link_id("head_link").unwrap()) && lifter.contains(&m.link_id("leg_knee_link").unwrap()));
    assert!(!lifter.contains(&m.link_id("wheel_base_link").unwrap()));
}

/// The Seednoid's states for property tests: everything inside the limits, the base at 0.
fn seednoid_state() -> impl Strategy<Value = Vec<f64>> {
    let m = model();
    let base: Vec<usize> =
        m.variables().iter().enumerate().filter(|(_, v)| v.name.starts_with("base_")).map(|(i, _)| i).collect();
    configuration(&m).prop_map(move |mut q| {
        for &i in &base {
            q[i] = 0.0;
        }
        q
    })
}

/// Brute force over every checked pair with parry's own queries: (minimum distance, any
/// intersection).
fn parry_brute_force(c: &CollisionChecker, q: &[f64]) -> (f64, bool) {
    let mut ws = c.workspace();
    c.in_collision(q, &mut ws).unwrap();
    let placed: Vec<(LinkId, parry3d_f64::math::Pose, parry3d_f64::shape::SharedShape)> = c
        .placed_shapes(&ws)
        .map(|(l, s, _)| {
            let (local, shape) = s.to_parry();
            (l, pose_from_affine(ws.link_poses().link(l)) * local, shape)
        })
        .collect();
    let mut best = f64::INFINITY;
    let mut any = false;
    type Pose = parry3d_f64::math::Pose;
    type Shape = dyn parry3d_f64::shape::Shape;
    let mut visit = |p1: &Pose, s1: &Shape, p2: &Pose, s2: &Shape| {
        best = best.min(query::distance(p1, s1, p2, s2).unwrap().distance);
        any |= query::intersection_test(p1, s1, p2, s2).unwrap().intersecting;
    };
    for &(la, lb) in c.checked_link_pairs() {
        for (_, p1, s1) in placed.iter().filter(|x| x.0 == la) {
            for (_, p2, s2) in placed.iter().filter(|x| x.0 == lb) {
                visit(p1, &**s1, p2, &**s2);
            }
        }
    }
    for (id, _) in c.objects() {
        let (p2, s2) = c.object_shape(id).to_parry();
        for (l, p1, s1) in &placed {
            if c.checks_object(*l, id) {
                visit(p1, &**s1, &p2, &*s2);
            }
        }
    }
    (best, any)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// On random states, the queries agree with each other and with parry's pairwise queries over
    /// every checked pair.
    #[test]
    fn queries_agree_with_parry_on_random_states(q in seednoid_state()) {
        let c = checker(true);
        let mut ws = c.workspace();
        let hit = c.in_collision(&q, &mut ws).unwrap();
        let pairs = c.colliding_pairs(&q, &mut ws).unwrap().to_vec();
        let d = c.min_distance(&q, &mut ws).unwrap().unwrap();
        prop_assert_eq!(hit, !pairs.is_empty());
        prop_assert_eq!(hit, d.distance == 0.0);
        let (want, any) = parry_brute_force(&c, &q);
        // parry's capsules are within ~1e-5 (see tests/shapes.rs); ours are exact.
        prop_assert!((d.distance - want).abs() < 2e-5, "{} vs parry {want}", d.distance);
        if want > 1e-6 {
            prop_assert!(!hit && !any);
        } else if any && want == 0.0 {
            prop_assert!(hit);
        }
    }

    /// A checker restricted to the right arm reports exactly the colliding pairs that involve a
    /// link the arm moves.
    #[test]
    fn restricted_checkers_report_the_pairs_of_their_links(q in seednoid_state()) {
        let c = checker(true);
        let m = model();
        let vars: Vec<_> = ["r_shoulder_p_joint", "r_shoulder_y_joint", "r_elbow_joint", "r_wrist_r_joint"]
            .iter()
            .map(|n| m.variable_id(n).unwrap())
            .collect();
        let moving = moving_links(&m, &vars);
        let arm = c.restricted_to_variables(&vars);
        let mut ws = c.workspace();
        let all = c.colliding_pairs(&q, &mut ws).unwrap().to_vec();
        let mine = arm.colliding_pairs(&q, &mut ws).unwrap().to_vec();
        let involves = |b: Body| matches!(b, Body::Link(l) if moving.contains(&l));
        let want: Vec<_> = all.into_iter().filter(|p| involves(p.first) || involves(p.second)).collect();
        prop_assert_eq!(mine, want);
    }
}

#[test]
fn one_checker_serves_many_threads_with_the_same_answers() {
    fn assert_sync<T: Sync + Send>() {}
    assert_sync::<CollisionChecker>();
    let c = Arc::new(checker(true));
    let m = model();
    let qs: Vec<Vec<f64>> = (0..200)
        .map(|i| {
            let unit: Vec<f64> =
                (0..m.num_variables()).map(|k| ((i * 7919 + k * 104_729) % 1000) as f64 / 1000.0).collect();
            let mut q = m.zero_configuration();
            m.configuration_from_unit(&unit, &mut q);
            for (k, v) in m.variables().iter().enumerate() {
                if v.name.starts_with("base_") {
                    q[k] = 0.0;
                }
            }
            q
        })
        .collect();
    let answers = |c: &CollisionChecker| {
        let mut ws = c.workspace();
        qs.iter()
            .map(|q| (c.in_collision(q, &mut ws).unwrap(), c.min_distance(q, &mut ws).unwrap().unwrap().distance))
            .collect::<Vec<_>>()
    };
    let serial = answers(&c);
    assert!(serial.iter().any(|a| a.0) && serial.iter().any(|a| !a.0), "a mixed set of states");
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4).map(|_| scope.spawn(|| answers(&c))).collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), serial);
        }
    });
}
