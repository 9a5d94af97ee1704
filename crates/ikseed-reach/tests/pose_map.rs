//! Pose maps (`completion = "pose-map"`): an arm without a spherical wrist (the bundled Panda,
//! seven joints, `data/robots/panda/arms.toml`). A query's candidates reach their target inside the limits and come from
//! samples within the radius and angle (checked against a brute-force scan of every sample with
//! the model's FK); no such sample, no candidate; the file is the same for any thread count; a
//! map of another arm, or of the same arm described as the other kind, is refused.

use ikseed_kinematics::glam::DAffine3;
use ikseed_kinematics::math::log3;
use ikseed_kinematics::testing::robots_dir;
use ikseed_kinematics::{Chain, LoadOptions, Model};
use ikseed_reach::{
    Arm, ArmDescription, ArmInitialGuessProvider, ArmStates, BuildOptions, CompletionKind, MapBuilder,
    ProviderWorkspace, ReachabilityMap,
};

fn panda() -> (Model, Arm) {
    let model = Model::from_urdf_file(robots_dir().join("panda/panda.urdf"), &LoadOptions::default()).unwrap();
    let arms = ikseed_reach::ArmsFile::read(robots_dir().join("panda/arms.toml")).unwrap();
    arms.check_robot(&robots_dir().join("panda/panda.urdf")).unwrap();
    let arm = Arm::new(&model, arms.arm("panda").unwrap()).unwrap();
    (model, arm)
}

fn build(arm: &Arm, step_deg: f64, threads: usize, path: &std::path::Path) {
    let options = BuildOptions { step_rad: step_deg.to_radians(), ..BuildOptions::default() };
    let builder = MapBuilder::new(arm, &options).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| builder.build(path, &|_| {})).unwrap();
}

/// A small deterministic generator of numbers in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn pose_map_arm_resolves_with_every_joint_sampled() {
    let (model, arm) = panda();
    assert_eq!(arm.completion().kind(), CompletionKind::PoseMap);
    assert_eq!(arm.joints().len(), 7);
    assert_eq!(arm.state_variables().len(), 7, "no wrist joints");
    assert_eq!(arm.lower_arm_link(), arm.hand_link(), "the hand is the lower-arm link");
    assert!(arm.completion().spherical_wrist().is_none());
    // The map indexes the TCP: 0.1034 m along the hand's z.
    let p = arm.completion().center_in_hand();
    assert!((p.z - 0.1034).abs() < 1e-12 && p.x.abs() < 1e-12 && p.y.abs() < 1e-12, "{p}");
    // The description's TOML (what a map header embeds) reads back the same.
    let back = ArmDescription::from_toml(&arm.description().to_toml()).unwrap();
    assert_eq!(&back, arm.description());
    assert!(Arm::new(&model, &back).is_ok());
}

#[test]
fn pose_map_candidates_reach_their_target_from_samples_within_radius_and_angle() {
    let (model, arm) = panda();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("panda.ikmap");
    build(&arm, 45.0, 2, &path);
    let hand_chain = Chain::new(&model, arm.base_link(), arm.hand_link()).unwrap();
    let vars = arm.state_variables().to_vec();
    let point = arm.completion().center_in_hand();
    let mut provider = ArmInitialGuessProvider::new(arm, ReachabilityMap::open(&path).unwrap()).unwrap();
    let angle = 40f64.to_radians();
    provider.set_pose_angle(angle).unwrap();
    assert_eq!(provider.pose_angle(), Some(angle));
    let radius = 0.08;
    let kin = provider.map().kinematics();
    // Every sample's hand pose by the model's FK (a brute-force reference).
    let mut q = model.zero_configuration();
    let mut values = [0.0; 7];
    let samples: Vec<DAffine3> = (0..kin.num_samples())
        .map(|lin| {
            kin.values(lin, &mut values);
            for (v, x) in vars.iter().zip(values) {
                q[v.index()] = x;
            }
            hand_chain.fk(&q)
        })
        .collect();
    let within = |lin: u64, hand: &DAffine3| {
        let s = &samples[lin as usize];
        let d = (s.transform_point3(point) - hand.transform_point3(point)).length();
        let a = log3(&(hand.matrix3.transpose() * s.matrix3)).length();
        (d <= radius + 1e-9, a <= angle + 1e-9)
    };
    let (mut ws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
    let mut rng = 0x5eed_u64;
    let (mut with, mut empty) = (0, 0);
    for _ in 0..40 {
        for v in &vars {
            let var = model.variable(*v);
            q[v.index()] = var.lower + (var.upper - var.lower) * uniform(&mut rng);
        }
        let hand = hand_chain.fk(&q);
        let n = provider.candidates(&hand, radius, &mut ws, &mut states).unwrap();
        assert_eq!(n, states.len());
        // Each state reaches the target (TRAC-IK's tolerances) inside the limits.
        for s in states.iter() {
            for (v, &x) in vars.iter().zip(s) {
                let var = model.variable(*v);
                q[v.index()] = x;
                assert!(x >= var.lower && x <= var.upper, "{x} outside [{}, {}]", var.lower, var.upper);
            }
            let got = hand_chain.fk(&q);
            assert!((got.translation - hand.translation).abs().max_element() <= 1e-5);
            assert!(log3(&(hand.matrix3.transpose() * got.matrix3)).abs().max_element() <= 1e-5);
        }
        // Each state's sample is within the radius and the angle (brute force), and the states
        // are those of `for_each_candidate`, in order.
        let mut from = Vec::new();
        provider.for_each_candidate_where(
            &ws,
            |view| {
                from.push(view.linear);
                true
            },
            |_| std::ops::ControlFlow::Continue(()),
        );
        assert_eq!(from.len(), n);
        for &lin in &from {
            assert_eq!(within(lin, &hand), (true, true), "sample {lin}");
        }
        let mut listed = Vec::new();
        provider.for_each_candidate(&ws, |s| {
            listed.extend_from_slice(s);
            std::ops::ControlFlow::Continue(())
        });
        assert_eq!(listed, states.as_flat());
        // The map's hits are exactly the samples within the radius.
        let mut hits: Vec<u64> = ws.samples().iter().map(|c| c.linear).collect();
        hits.sort_unstable();
        let brute: Vec<u64> = (0..kin.num_samples()).filter(|&lin| within(lin, &hand).0).collect();
        assert_eq!(hits, brute);
        // No sample within both: no candidate.
        if !brute.iter().any(|&lin| within(lin, &hand).1) {
            assert_eq!(n, 0);
            empty += 1;
        }
        with += usize::from(n > 0);
        // A sample's own completion is one of the query's states, or converges elsewhere.
        if let Some(&lin) = from.first() {
            let mut one = Vec::new();
            provider.for_each_candidate_of_sample(&hand, lin, |s| {
                one.extend_from_slice(s);
                std::ops::ControlFlow::Continue(())
            });
            assert_eq!(one, states.get(0), "the first state is its sample's completion");
        }
    }
    assert!(with >= 20, "only {with} of 40 reachable poses have candidates ({empty} have no sample near)");
}

#[test]
fn pose_map_is_the_same_file_for_any_thread_count() {
    let (_, arm) = panda();
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("one.ikmap"), dir.path().join("two.ikmap"));
    build(&arm, 50.0, 1, &a);
    build(&arm, 50.0, 3, &b);
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "1 and 3 threads differ");
    let map = ReachabilityMap::open(&a).unwrap();
    assert_eq!(map.header().completion_kind().unwrap(), CompletionKind::PoseMap);
    map.verify().unwrap();
}

#[test]
fn maps_of_another_arm_are_refused() {
    let (_, arm) = panda();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("panda.ikmap");
    build(&arm, 50.0, 2, &path);
    // The Seednoid's spherical-wrist arm with the Panda's pose map: another arm.
    let seednoid = ikseed_kinematics::testing::seednoid();
    let arms = ikseed_reach::ArmsFile::read(robots_dir().join("seednoid/arms.toml")).unwrap();
    let right = Arm::new(&seednoid, arms.arm("right").unwrap()).unwrap();
    let e = ArmInitialGuessProvider::new(right, ReachabilityMap::open(&path).unwrap()).unwrap_err().to_string();
    assert!(e.contains("panda.ikmap") && e.contains("'right'") && e.contains("panda_joint1"), "{e}");
    // The same arm of the same robot described both ways: neither kind's map serves the other.
    let pose_right = ArmDescription::from_toml(
        &std::fs::read_to_string(robots_dir().join("seednoid/arms-pose-map.toml"))
            .unwrap()
            .split("[[arm]]")
            .nth(1)
            .map(|a| format!("[[arm]]{a}"))
            .unwrap(),
    )
    .unwrap();
    let pose_right = Arm::new(&seednoid, &pose_right).unwrap();
    let spherical_right = Arm::new(&seednoid, arms.arm("right").unwrap()).unwrap();
    let (sph, pm) = (dir.path().join("right-spherical.ikmap"), dir.path().join("right-pose.ikmap"));
    build(&spherical_right, 20.0, 2, &sph);
    build(&pose_right, 60.0, 2, &pm);
    for (arm, path) in [(pose_right.clone(), &sph), (spherical_right.clone(), &pm)] {
        let e = ArmInitialGuessProvider::new(arm, ReachabilityMap::open(path).unwrap()).unwrap_err().to_string();
        assert!(e.contains("'right'") && e.contains("the map samples") && e.contains("r_wrist_y_joint"), "{e}");
    }
    assert_eq!(
        ReachabilityMap::open(&sph).unwrap().header().completion_kind().unwrap(),
        CompletionKind::SphericalWrist
    );
    assert!(ArmInitialGuessProvider::new(pose_right, ReachabilityMap::open(&pm).unwrap()).is_ok());
    // A pose map's angle is checked; a spherical-wrist arm has none.
    let mut p = ArmInitialGuessProvider::new(arm, ReachabilityMap::open(&path).unwrap()).unwrap();
    for bad in [0.0, -1.0, 4.0, f64::NAN] {
        let e = p.set_pose_angle(bad).unwrap_err().to_string();
        assert!(e.contains("angle"), "{e}");
    }
    assert_eq!(p.pose_angle(), Some(ikseed_reach::provider::DEFAULT_POSE_ANGLE));
}
