//! The arm-initial-guess provider: round trips from random arm configurations through the map
//! and the wrist solver, checked with the model's own FK.

mod common;

use ikseed_kinematics::glam::DAffine3;
use ikseed_kinematics::math::log3;
use ikseed_kinematics::testing::configuration_with_margin;
use ikseed_kinematics::{Chain, Model};
use ikseed_reach::{Arm, ArmInitialGuessProvider, ArmStates, ProviderWorkspace, ReachabilityMap};
use proptest::prelude::*;

fn provider(step_deg: f64) -> ArmInitialGuessProvider {
    let map = ReachabilityMap::open(common::right_map(step_deg)).unwrap();
    ArmInitialGuessProvider::new(common::arm("right"), map).unwrap()
}

/// The full configuration of an arm state (other variables from `base`).
fn with_state(model: &Model, arm: &Arm, base: &[f64], state: &[f64]) -> Vec<f64> {
    let mut q = base.to_vec();
    for (v, x) in arm.state_variables().iter().zip(state) {
        q[v.index()] = *x;
    }
    assert!(model.within_limits(&q, 1e-12), "a candidate outside the joint limits: {state:?}");
    q
}

/// A random in-limit configuration of the right arm (wrist pitch held at 0) and its hand pose.
fn target(model: &Model, q: &mut [f64]) -> DAffine3 {
    q[model.variable_id("r_wrist_p_joint").unwrap().index()] = 0.0;
    Chain::from_names(model, "body_link", "r_hand_link").unwrap().fk(q)
}

/// The 8-degree provider, the mid configuration (wrist pitch 0), its hand pose, and the
/// candidates within 4 cm of it (in the workspace and the states, and how many).
type Listed = (ArmInitialGuessProvider, Vec<f64>, DAffine3, ProviderWorkspace, ArmStates, usize);
fn mid_candidates() -> Listed {
    let model = common::model();
    let p = provider(8.0);
    let mut q = model.mid_configuration();
    let hand = target(model, &mut q);
    let (mut ws, mut all) = (ProviderWorkspace::new(), ArmStates::new());
    let n = p.candidates(&hand, 0.04, &mut ws, &mut all).unwrap();
    (p, q, hand, ws, all, n)
}

fn check_round_trip(p: &ArmInitialGuessProvider, q: &[f64], radius: f64) -> Result<ArmStates, TestCaseError> {
    let model = common::model();
    let mut q = q.to_vec();
    let hand = target(model, &mut q);
    let (mut ws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
    let n = p.candidates(&hand, radius, &mut ws, &mut states).unwrap();
    prop_assert_eq!(n, states.len());
    prop_assert_eq!(states.width(), 8);
    let hand_chain = Chain::from_names(model, "body_link", "r_hand_link").unwrap();
    let centre_chain = Chain::from_names(model, "body_link", "r_wrist_center").unwrap();
    let want_centre = hand.transform_point3(p.arm().completion().center_in_hand());
    for s in states.iter() {
        let qc = with_state(model, p.arm(), &q, s);
        let pose = hand_chain.fk(&qc);
        let rot = log3(&(hand.matrix3.transpose() * pose.matrix3)).length();
        prop_assert!(rot < 1e-9, "orientation off by {rot:e} rad");
        let d = (centre_chain.fk(&qc).translation - want_centre).length();
        prop_assert!(d <= radius + 1e-12, "wrist centre {d} m from the target's");
        prop_assert!((pose.translation - hand.translation).length() <= radius + 1e-9);
        prop_assert_eq!(s[5], 0.0, "the held wrist pitch");
    }
    Ok(states)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn every_candidate_reaches_the_target(q in configuration_with_margin(common::model(), 0.0)) {
        let p = provider(8.0);
        check_round_trip(&p, &q, 0.03)?;
    }

    /// On a finer grid the sample nearest to the original arm joints is a candidate, and its
    /// wrist solution is close to the original wrist angles.
    #[test]
    fn the_nearest_grid_sample_is_a_candidate(q in configuration_with_margin(common::model(), 0.2)) {
        let model = common::model();
        let p = provider(4.0);
        let wr = q[model.variable_id("r_wrist_r_joint").unwrap().index()];
        prop_assume!(wr.abs() > 0.3, "away from the wrist singularity");
        // The nearest grid point moves the wrist centre by at most the levers times half a step.
        let states = check_round_trip(&p, &q, 0.06)?;
        let vars = p.arm().state_variables();
        let grids = p.map().kinematics().joints();
        let nearest: Vec<f64> = grids.iter().zip(vars).map(|(j, v)| j.grid.value(j.grid.nearest(q[v.index()]))).collect();
        let found = states.iter().find(|s| s[..4] == nearest[..]);
        prop_assert!(found.is_some(), "the nearest grid sample {:?} is not among {} candidates", nearest, states.len());
        let s = found.unwrap();
        for (k, j) in grids.iter().enumerate() {
            prop_assert!((s[k] - q[vars[k].index()]).abs() <= j.grid.step() / 2.0 + 1e-12);
        }
        for k in [4, 6, 7] {
            let d = (s[k] - q[vars[k].index()]).abs();
            prop_assert!(d < 0.35, "wrist joint {} moved {} rad", k, d);
        }
    }
}

#[test]
fn grasp_poses_compose_the_fixed_hand_to_grasp_transform() {
    let model = common::model();
    let p = provider(8.0);
    let mut q = model.mid_configuration();
    let hand = target(model, &mut q);
    let grasp = Chain::from_names(model, "body_link", "r_eef_grasp_link").unwrap().fk(&q);
    let (mut ws, mut a, mut b) = (ProviderWorkspace::new(), ArmStates::new(), ArmStates::new());
    p.candidates(&hand, 0.03, &mut ws, &mut a).unwrap();
    p.candidates_for_grasp(&grasp, 0.03, &mut ws, &mut b).unwrap();
    assert!(!a.is_empty(), "the mid configuration is reachable");
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b.iter()) {
        for (u, v) in x.iter().zip(y) {
            assert!((u - v).abs() < 1e-9, "{x:?} vs {y:?}");
        }
    }
}

#[test]
fn unreachable_poses_give_no_candidates() {
    let p = provider(8.0);
    let (mut ws, mut s) = (ProviderWorkspace::new(), ArmStates::new());
    let far = DAffine3::from_translation(ikseed_kinematics::glam::DVec3::new(3.0, 0.0, 0.0));
    assert_eq!(p.candidates(&far, 0.01, &mut ws, &mut s).unwrap(), 0);
    assert!(s.is_empty() && ws.samples().is_empty());
}

#[test]
fn the_left_arm_rejects_the_right_arms_map() {
    let map = ReachabilityMap::open(common::right_map(8.0)).unwrap();
    let e = ArmInitialGuessProvider::new(common::arm("left"), map).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e.root(), ikseed_reach::MapError::WrongArm { .. }), "{msg}");
    assert!(msg.contains("r_shoulder_p_joint") && msg.contains("l_shoulder_p_joint"), "{msg}");
}

#[test]
fn lazy_listing_matches_the_full_list_and_stops_early() {
    let (p, _, hand, mut ws, all, n) = mid_candidates();
    assert!(n > 2, "{n} candidates");
    let samples = p.query(&hand, 0.04, &mut ws).unwrap();
    assert_eq!(samples, ws.samples().len());
    assert!(samples * 2 >= n, "at most two wrist branches per sample");
    let mut seen = Vec::new();
    let count = p.for_each_candidate(&ws, |s| {
        seen.extend_from_slice(s);
        std::ops::ControlFlow::Continue(())
    });
    assert_eq!((count, seen.as_slice()), (n, all.as_flat()));
    let mut calls = 0;
    let stopped = p.for_each_candidate(&ws, |_| {
        calls += 1;
        if calls == 2 { std::ops::ControlFlow::Break(()) } else { std::ops::ControlFlow::Continue(()) }
    });
    assert_eq!((stopped, calls), (2, 2));
    // A fresh workspace has no query: no candidates.
    assert_eq!(p.for_each_candidate(&ProviderWorkspace::new(), |_| std::ops::ControlFlow::Continue(())), 0);
}

/// `for_each_candidate_where` gives the states of the samples it keeps, in order, which are those
/// of `for_each_candidate_of_sample`; `keep` sees the sample's joint values, joint frames and
/// lower-arm pose as the model's FK gives them.
#[test]
fn filtered_listing_keeps_the_chosen_samples_in_order() {
    let model = common::model();
    let (p, q, hand, ws, all, _) = mid_candidates();
    let samples: Vec<u64> = ws.samples().iter().map(|c| c.linear).collect();
    let per_sample = |linear: u64| {
        let mut out = Vec::new();
        p.for_each_candidate_of_sample(&hand, linear, |s| {
            out.extend_from_slice(s);
            std::ops::ControlFlow::Continue(())
        });
        out
    };
    let whole: Vec<f64> = samples.iter().flat_map(|&l| per_sample(l)).collect();
    assert_eq!(whole, all.as_flat(), "sample by sample, the same states");
    assert_eq!(p.for_each_candidate_of_sample(&hand, u64::MAX, |_| std::ops::ControlFlow::Continue(())), 0);
    let even: Vec<f64> = samples.iter().filter(|&&l| l % 2 == 0).flat_map(|&l| per_sample(l)).collect();
    assert!(!even.is_empty() && even.len() < whole.len());
    let arm = p.arm();
    let links: Vec<Chain> = arm
        .joints()
        .iter()
        .map(|j| {
            let child = model.joint(model.joint_id(&j.name).unwrap()).child;
            Chain::new(model, arm.base_link(), child).unwrap()
        })
        .collect();
    let lower_chain = Chain::new(model, arm.base_link(), arm.lower_arm_link()).unwrap();
    let (mut shown, mut got) = (0, Vec::new());
    p.for_each_candidate_where(
        &ws,
        |view| {
            shown += 1;
            let mut qs = q.clone();
            for (j, x) in arm.joints().iter().zip(view.values) {
                qs[j.var.index()] = *x;
            }
            assert_eq!(view.frames.len(), arm.joints().len());
            for ((j, chain), f) in arm.joints().iter().zip(&links).zip(view.frames) {
                let want = chain.fk(&qs);
                assert!((f.translation - want.translation).length() < 1e-12, "joint '{}' origin", j.name);
                assert!((f.matrix3 * j.axis - want.matrix3 * j.axis).length() < 1e-12, "joint '{}' axis", j.name);
            }
            let lower = lower_chain.fk(&qs);
            assert!((view.lower.translation - lower.translation).length() < 1e-12);
            assert!(view.lower.matrix3.abs_diff_eq(lower.matrix3, 1e-12));
            view.linear % 2 == 0
        },
        |s| {
            got.extend_from_slice(s);
            std::ops::ControlFlow::Continue(())
        },
    );
    assert_eq!(got, even);
    assert!(shown > 0 && shown <= samples.len());
}
