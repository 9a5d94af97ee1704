//! FK -> IK -> FK round trips on every bundled chain, the hard joint limits, untouched inactive
//! variables, determinism (same seed, batch = sequential, 1 vs 2 threads) and bad input.

use ikseed_ik::{
    Bounds, Damping, IkConfig, IkError, IkJob, IkReport, IkSolver, IkStatus, IkTip, IkWorkspace, Target, rayon,
};
use ikseed_kinematics::glam::{DAffine3, DQuat, DVec3};
use ikseed_kinematics::math::pose_error_inf;
use ikseed_kinematics::testing::{configuration, panda, seednoid};
use ikseed_kinematics::{Chain, LoadOptions, Model, VarSubset};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use ikseed_kinematics::testing::{SEEDNOID_LEFT_ARM as L_ARM, SEEDNOID_RIGHT_ARM as R_ARM};
const TRUNK: [&str; 5] = ["waist_y_joint", "waist_p_joint", "waist_r_joint", "ankle_joint", "knee_joint"];
const BASE: [&str; 3] = ["base_x_joint", "base_y_joint", "base_theta_joint"];

/// A bundled chain to solve: the solver, the tips, and how to make test targets.
struct Case {
    name: &'static str,
    model: Model,
    solver: IkSolver,
    chains: Vec<Chain>,
    position_only: bool,
}

fn case(
    name: &'static str,
    model: Model,
    base: &str,
    tips: &[&str],
    active: &[&str],
    position_only: bool,
    config: IkConfig,
) -> Case {
    let chains: Vec<Chain> = tips.iter().map(|t| Chain::from_names(&model, base, t).unwrap()).collect();
    let solver = IkSolver::new(
        &model,
        chains.iter().cloned().map(IkTip::new).collect(),
        VarSubset::from_names(&model, active).unwrap(),
        config,
    )
    .unwrap();
    Case { name, model, solver, chains, position_only }
}

fn cases(config: IkConfig) -> Vec<Case> {
    let panda_joints: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    let panda_joints: Vec<&str> = panda_joints.iter().map(String::as_str).collect();
    let arm_trunk_base: Vec<&str> = R_ARM.iter().chain(&TRUNK).chain(&BASE).copied().collect();
    let two_hands: Vec<&str> = R_ARM.iter().chain(&L_ARM).chain(&TRUNK).copied().collect();
    let c = || config.clone();
    vec![
        case("panda", panda(), "panda_link0", &["panda_link8"], &panda_joints, false, c()),
        case("panda tcp", panda(), "panda_link0", &["panda_hand_tcp"], &panda_joints, false, c()),
        case("seednoid right arm", seednoid(), "body_link", &["r_hand_link"], &R_ARM, false, c()),
        case("seednoid left grasp", seednoid(), "body_link", &["l_eef_grasp_link"], &L_ARM, false, c()),
        case("seednoid arm + trunk + base", seednoid(), "world", &["r_hand_link"], &arm_trunk_base, false, c()),
        case("seednoid two hands", seednoid(), "world", &["r_hand_link", "l_hand_link"], &two_hands, false, c()),
        case("seednoid wrist centre, position", seednoid(), "body_link", &["r_wrist_center"], &R_ARM[..4], true, c()),
    ]
}

impl Case {
    /// A random in-limit configuration of the active variables over `rest`.
    fn random(&self, rng: &mut ChaCha8Rng, rest: &[f64]) -> Vec<f64> {
        let mut q = rest.to_vec();
        for v in self.solver.active().vars() {
            let var = self.model.variable(*v);
            let (lo, hi) = self.model.sampling_range(var);
            let (lo, hi) = if var.kind == ikseed_kinematics::VarKind::Prismatic && hi - lo > 1.0 {
                (-0.3, 0.3) // the virtual base: near the origin
            } else {
                (lo, hi)
            };
            q[v.index()] = lo + (hi - lo) * rng.random::<f64>();
        }
        q
    }

    fn targets(&self, q: &[f64]) -> Vec<Target> {
        self.chains
            .iter()
            .map(|c| if self.position_only { Target::Position(c.fk(q).translation) } else { Target::Pose(c.fk(q)) })
            .collect()
    }

    /// The independent check: active variables inside the limits and every tip within 1e-5.
    fn verify(&self, q: &[f64], targets: &[Target]) -> bool {
        self.solver.active().vars().iter().all(|v| {
            let var = self.model.variable(*v);
            q[v.index()] >= var.lower && q[v.index()] <= var.upper
        }) && self.chains.iter().zip(targets).all(|(c, t)| match t {
            Target::Pose(goal) => {
                let (ep, er) = pose_error_inf(&c.fk(q), goal);
                ep <= 1e-5 && er <= 1e-5
            }
            Target::Position(p) => (c.fk(q).translation - *p).abs().max_element() <= 1e-5,
        })
    }
}

#[test]
fn fk_ik_fk_round_trips_on_every_bundled_chain() {
    for case in cases(IkConfig { rng_seed: 11, ..IkConfig::default() }) {
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let rest = case.model.mid_configuration();
        let mut ws = case.solver.workspace();
        let mut out = vec![0.0; case.model.num_variables()];
        let n = 200;
        let mut solved = 0;
        for i in 0..n {
            let truth = case.random(&mut rng, &rest);
            let seed = case.random(&mut rng, &rest);
            let targets = case.targets(&truth);
            let r = case.solver.solve_stream(&seed, &targets, i, &mut ws, &mut out).unwrap();
            let ok = case.verify(&out, &targets);
            assert_eq!(ok, r.converged(), "{}: target {i}: report {r:?} disagrees with the check", case.name);
            if ok {
                assert!(r.position_error <= 1e-5 && r.rotation_error <= 1e-5);
            }
            solved += ok as usize;
        }
        // 100% is what this seed gives; allow one miss so that the test checks the solver, not
        // the luck of one draw.
        assert!(solved >= n as usize - 1, "{}: only {solved} of {n} solved", case.name);
    }
}

#[test]
fn a_seed_at_the_solution_converges_without_iterating() {
    for case in cases(IkConfig::default()) {
        let q = case.model.mid_configuration();
        let targets = case.targets(&q);
        let mut out = vec![0.0; q.len()];
        let r = case.solver.solve(&q, &targets, &mut case.solver.workspace(), &mut out).unwrap();
        assert_eq!((r.status, r.iterations, r.restarts), (IkStatus::Converged, 0, 0), "{}", case.name);
        assert_eq!(out, q);
    }
}

fn random_pose(rng: &mut ChaCha8Rng, centre: DVec3, radius: f64) -> DAffine3 {
    let mut u = || rng.random::<f64>() * 2.0 - 1.0;
    let p = centre + DVec3::new(u(), u(), u()) * radius;
    let q = DQuat::from_xyzw(u(), u(), u(), u()).normalize();
    DAffine3::from_rotation_translation(q, p)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Any seed (even outside the limits) and any target, reachable or not: the active variables
    /// end inside their limits, the others are the seed's to the bit, and the report's errors are
    /// those of the returned configuration.
    #[test]
    fn results_stay_inside_limits_and_inactive_variables_are_untouched(
        q in configuration(&seednoid()),
        noise in proptest::collection::vec(-0.5f64..0.5, 48),
        key in any::<u64>(),
    ) {
        let config = IkConfig { max_iterations: 150, rng_seed: key, ..IkConfig::default() };
        let model = seednoid();
        let arm_trunk: Vec<&str> = R_ARM.iter().chain(&TRUNK).copied().collect();
        let solver = IkSolver::from_names(&model, "world", &["r_hand_link", "l_hand_link"], &arm_trunk, config).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(key);
        // A seed pushed outside the limits by the noise, and random targets around the robot.
        let seed: Vec<f64> = q.iter().zip(&noise).map(|(x, n)| x + n).collect();
        let targets = [
            Target::Pose(random_pose(&mut rng, DVec3::new(0.3, -0.3, 1.1), 0.6)),
            Target::Position(random_pose(&mut rng, DVec3::new(0.3, 0.3, 1.1), 0.6).translation),
        ];
        let mut out = vec![f64::NAN; seed.len()];
        let r = solver.solve(&seed, &targets, &mut solver.workspace(), &mut out).unwrap();
        let active = solver.active();
        for (i, var) in model.variables().iter().enumerate() {
            let id = model.variable_id(&var.name).unwrap();
            if active.column(id).is_some() {
                prop_assert!(out[i] >= var.lower && out[i] <= var.upper, "{} = {} outside [{}, {}]", var.name, out[i], var.lower, var.upper);
            } else {
                prop_assert_eq!(out[i].to_bits(), seed[i].to_bits(), "inactive {} moved", var.name);
            }
        }
        let right = Chain::from_names(&model, "world", "r_hand_link").unwrap();
        let left = Chain::from_names(&model, "world", "l_hand_link").unwrap();
        let Target::Pose(goal) = targets[0] else { unreachable!() };
        let Target::Position(goal_l) = targets[1] else { unreachable!() };
        let (ep, er) = pose_error_inf(&right.fk(&out), &goal);
        let epl = (left.fk(&out).translation - goal_l).abs().max_element();
        prop_assert_eq!(r.position_error, ep.max(epl));
        prop_assert_eq!(r.rotation_error, er);
        prop_assert!(r.converged() == (r.position_error <= 1e-5 && r.rotation_error <= 1e-5));
        prop_assert!(r.iterations <= 150);
    }

    /// The same on the Panda, with every bounds policy and damping law.
    #[test]
    fn panda_results_stay_inside_limits(q in configuration(&panda()), t in configuration(&panda()), which in 0usize..4) {
        let model = panda();
        let (bounds, damping) = [
            (Bounds::ActiveSet, Damping::DEFAULT),
            (Bounds::Clamp, Damping::DEFAULT),
            (Bounds::ActiveSet, Damping::sugihara(1e-3)),
            (Bounds::Clamp, Damping::chan(1.0)),
        ][which];
        let config = IkConfig { bounds, damping, max_iterations: 300, ..IkConfig::default() };
        let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
        let solver = IkSolver::from_names(&model, "panda_link0", &["panda_link8"], &names, config).unwrap();
        let chain = Chain::from_names(&model, "panda_link0", "panda_link8").unwrap();
        let mut out = vec![0.0; 7];
        let r = solver.solve(&q, &[Target::Pose(chain.fk(&t))], &mut solver.workspace(), &mut out).unwrap();
        prop_assert!(model.within_limits(&out, 0.0), "{out:?}");
        if r.converged() {
            let (ep, er) = pose_error_inf(&chain.fk(&out), &chain.fk(&t));
            prop_assert!(ep <= 1e-5 && er <= 1e-5);
        }
    }
}

/// Solves a batch of Seednoid two-hand problems, returning the jobs' data and the solver.
fn two_hand_batch(n: usize, config: IkConfig) -> (IkSolver, Vec<Vec<f64>>, Vec<Vec<Target>>) {
    let case = cases(config).into_iter().find(|c| c.name == "seednoid two hands").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let rest = case.model.mid_configuration();
    let mut seeds = Vec::new();
    let mut targets = Vec::new();
    for _ in 0..n {
        let truth = case.random(&mut rng, &rest);
        targets.push(case.targets(&truth));
        seeds.push(case.random(&mut rng, &rest));
    }
    (case.solver, seeds, targets)
}

fn same(a: &[Result<ikseed_ik::IkSolution, IkError>], b: &[Result<ikseed_ik::IkSolution, IkError>]) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let (x, y) = (x.as_ref().unwrap(), y.as_ref().unwrap());
        let bits = |q: &[f64]| q.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x.q), bits(&y.q), "job {i}: configurations differ");
        let strip =
            |r: &IkReport| (r.status, r.position_error.to_bits(), r.rotation_error.to_bits(), r.iterations, r.restarts);
        assert_eq!(strip(&x.report), strip(&y.report), "job {i}: reports differ");
    }
}

#[test]
fn batches_are_deterministic_in_order_and_independent_of_the_thread_count() {
    let (solver, seeds, targets) = two_hand_batch(64, IkConfig { rng_seed: 99, ..IkConfig::default() });
    let jobs: Vec<IkJob<'_>> = seeds.iter().zip(&targets).map(|(s, t)| IkJob { seed: s, targets: t }).collect();
    let sequential = solver.solve_batch_sequential(&jobs);
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let one = pool(1).install(|| solver.solve_batch(&jobs));
    let two = pool(2).install(|| solver.solve_batch(&jobs));
    same(&sequential, &one);
    same(&sequential, &two);
    // Job i of the batch is the single solve with stream i, and solving twice gives the same.
    let mut ws = solver.workspace();
    let mut q = vec![0.0; solver.num_variables()];
    for (i, job) in jobs.iter().enumerate() {
        let r = solver.solve_stream(job.seed, job.targets, i as u64, &mut ws, &mut q).unwrap();
        let s = sequential[i].as_ref().unwrap();
        assert_eq!(q, s.q);
        assert_eq!((r.status, r.iterations, r.restarts), (s.report.status, s.report.iterations, s.report.restarts));
    }
    // Restarts happened in this batch, so the seed of the RNG matters: another seed changes some
    // result (the same seed gave the same bits above).
    assert!(sequential.iter().any(|r| r.as_ref().unwrap().report.restarts > 0));
    let (other, _, _) = two_hand_batch(0, IkConfig { rng_seed: 100, ..IkConfig::default() });
    let reseeded = other.solve_batch(&jobs);
    assert!(
        reseeded.iter().zip(&sequential).any(|(a, b)| a.as_ref().unwrap().q != b.as_ref().unwrap().q),
        "a different rng_seed should change at least one restarted solve"
    );
}

#[test]
fn a_bad_job_gets_its_error_and_the_others_are_unaffected() {
    let (solver, seeds, targets) = two_hand_batch(4, IkConfig::default());
    let short = vec![0.0; 3];
    let jobs = vec![
        IkJob { seed: &seeds[0], targets: &targets[0] },
        IkJob { seed: &short, targets: &targets[1] },
        IkJob { seed: &seeds[2], targets: &targets[2][..1] },
        IkJob { seed: &seeds[3], targets: &targets[3] },
    ];
    let out = solver.solve_batch(&jobs);
    assert!(out[0].as_ref().unwrap().report.converged());
    assert!(out[1].as_ref().unwrap_err().to_string().contains("seed"));
    assert!(out[2].as_ref().unwrap_err().to_string().contains("targets (one per tip): expected 2, got 1"));
    assert!(out[3].as_ref().unwrap().report.converged());
}

#[test]
fn unreachable_targets_are_results_with_their_remaining_error() {
    let model = panda();
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    let config = IkConfig { max_iterations: 200, ..IkConfig::default() };
    let solver = IkSolver::from_names(&model, "panda_link0", &["panda_link8"], &names, config).unwrap();
    let far = Target::Position(DVec3::new(3.0, 0.0, 0.5)); // the Panda reaches about 0.86 m
    let mid = model.mid_configuration();
    let mut out = vec![0.0; 7];
    let mut ws = solver.workspace();
    let r = solver.solve(&mid, &[far], &mut ws, &mut out).unwrap();
    assert_eq!(r.status, IkStatus::IterationBudget);
    assert_eq!(r.iterations, 200);
    assert!(r.restarts > 0);
    // The best configuration found: stretched towards the target, about 2.1 m short along x.
    assert!(r.position_error > 2.0 && r.position_error < 2.3, "{r:?}");
    assert!(model.within_limits(&out, 0.0));
    // Without restarts, one attempt: no restart is counted.
    let solo = IkSolver::from_names(
        &model,
        "panda_link0",
        &["panda_link8"],
        &names,
        IkConfig { restarts: false, max_iterations: 50, ..IkConfig::default() },
    )
    .unwrap();
    let r = solo.solve(&mid, &[far], &mut ws, &mut out).unwrap();
    assert_eq!((r.status, r.iterations, r.restarts), (IkStatus::IterationBudget, 50, 0));
    // Asked to stop on a stall, the same hopeless solve gives up within a few steps, keeping the
    // best configuration it found; a reachable target from the same seed still converges.
    let quick = IkSolver::from_names(
        &model,
        "panda_link0",
        &["panda_link8"],
        &names,
        IkConfig { restarts: false, stop_on_stall: true, max_iterations: 50, ..IkConfig::default() },
    )
    .unwrap();
    let r = quick.solve(&mid, &[far], &mut ws, &mut out).unwrap();
    assert_eq!((r.status, r.restarts), (IkStatus::Stalled, 0));
    assert!(r.iterations < 20, "{r:?}");
    assert!(r.position_error > 2.0 && r.position_error < 2.3, "{r:?}");
    let chain = ikseed_kinematics::Chain::from_names(&model, "panda_link0", "panda_link8").unwrap();
    let near = Target::Pose(chain.fk(&{
        let mut q = mid.clone();
        q[0] += 0.05;
        q[3] -= 0.05;
        q
    }));
    let r = quick.solve(&mid, &[near], &mut ws, &mut out).unwrap();
    assert_eq!(r.status, IkStatus::Converged, "{r:?}");
    // A wall-time budget stops a hopeless solve.
    let timed = IkSolver::from_names(
        &model,
        "panda_link0",
        &["panda_link8"],
        &names,
        IkConfig {
            max_iterations: u32::MAX,
            timeout: Some(std::time::Duration::from_millis(2)),
            ..IkConfig::default()
        },
    )
    .unwrap();
    let r = timed.solve(&mid, &[far], &mut ws, &mut out).unwrap();
    assert_eq!(r.status, IkStatus::TimeBudget);
    assert!(r.elapsed >= std::time::Duration::from_millis(2));
}

const PLANAR: &str = r#"<robot name="planar2">
  <link name="base"/><link name="upper"/><link name="lower"/><link name="hand"/><link name="other"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="0" upper="3" effort="1" velocity="1"/></joint>
  <joint name="hand_joint" type="fixed"><parent link="lower"/><child link="hand"/>
    <origin xyz="0.4 0 0"/></joint>
  <joint name="other_joint" type="continuous"><parent link="base"/><child link="other"/><axis xyz="0 0 1"/></joint>
</robot>"#;

#[test]
fn golden_two_link_arm_matches_the_closed_form() {
    // With the elbow limited to [0, 3] the planar 2R arm has one solution per reachable point:
    // cos(q2) = (x^2 + y^2 - l1^2 - l2^2) / (2 l1 l2), q1 = atan2(y, x) - atan2(l2 s2, l1 + l2 c2).
    let model = Model::from_urdf_str(PLANAR, &LoadOptions::default()).unwrap();
    let solver = IkSolver::from_names(&model, "base", &["hand"], &["shoulder", "elbow"], IkConfig::default()).unwrap();
    let mut ws: IkWorkspace = solver.workspace();
    let mut out = vec![0.0; 3];
    let idx = |name: &str| model.variable_id(name).unwrap().index();
    let (s, e, o) = (idx("shoulder"), idx("elbow"), idx("other_joint"));
    for (x, y) in [(0.6, 0.3), (-0.2, 0.7), (0.1, -0.5), (0.85, 0.0)] {
        let (l1, l2) = (0.5f64, 0.4f64);
        let c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        let q2 = c2.acos();
        let q1 = y.atan2(x) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        let mut seed = [0.0; 3];
        (seed[e], seed[o]) = (1.5, 0.25);
        let r = solver.solve(&seed, &[Target::Position(DVec3::new(x, y, 0.0))], &mut ws, &mut out).unwrap();
        assert!(r.converged(), "({x}, {y}): {r:?}");
        assert!((out[s] - q1).abs() < 1e-4 && (out[e] - q2).abs() < 1e-4, "({x}, {y}): {out:?} vs ({q1}, {q2})");
        assert_eq!(out[o].to_bits(), 0.25f64.to_bits(), "the inactive joint");
    }
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let model = Model::from_urdf_str(PLANAR, &LoadOptions::default()).unwrap();
    let config = IkConfig::default();
    let msg = |e: IkError| e.to_string();
    let err = |r: Result<IkSolver, IkError>| msg(r.unwrap_err());
    let names = ["shoulder", "elbow"];
    assert!(err(IkSolver::from_names(&model, "base", &["nowhere"], &names, config.clone())).contains("'nowhere'"));
    assert!(err(IkSolver::from_names(&model, "base", &["hand"], &["wrist"], config.clone())).contains("'wrist'"));
    let not_below = err(IkSolver::from_names(&model, "hand", &["other"], &names, config.clone()));
    assert!(not_below.contains("'other' is not below link 'hand'"), "{not_below}");
    assert!(
        err(IkSolver::from_names(&model, "base", &["other"], &names, config.clone())).contains("none of the active")
    );
    let none: [&str; 0] = [];
    assert!(err(IkSolver::from_names(&model, "base", &none, &names, config.clone())).contains("at least one tip"));
    assert!(
        err(IkSolver::from_names(&model, "base", &["hand"], &none, config.clone())).contains("no active variables")
    );
    let chain = Chain::from_names(&model, "base", "hand").unwrap();
    let active = VarSubset::from_names(&model, &names).unwrap();
    let weighted = |p, r| {
        IkSolver::new(&model, vec![IkTip::new(chain.clone()).with_weights(p, r)], active.clone(), config.clone())
    };
    assert!(err(weighted(0.0, 1.0)).contains("tip 0 ('hand'): the position weight"));
    assert!(err(weighted(1.0, f64::NAN)).contains("rotation weight"));
    for (bad, field) in [
        (IkConfig { position_tolerance: 0.0, ..config.clone() }, "position_tolerance"),
        (IkConfig { rotation_tolerance: f64::INFINITY, ..config.clone() }, "rotation_tolerance"),
        (IkConfig { max_iterations: 0, ..config.clone() }, "max_iterations"),
        (IkConfig { attempt_iterations: 0, ..config.clone() }, "attempt_iterations"),
        (IkConfig { stall_iterations: 0, ..config.clone() }, "stall_iterations"),
        (IkConfig { damping: Damping { gain: -1.0, floor: 0.0 }, ..config.clone() }, "damping.gain"),
        (IkConfig { damping: Damping { gain: 1.0, floor: f64::NAN }, ..config.clone() }, "damping.floor"),
        (IkConfig { restart_span_prismatic: 0.0, ..config.clone() }, "restart_span_prismatic"),
    ] {
        let e = err(IkSolver::new(&model, vec![IkTip::new(chain.clone())], active.clone(), bad));
        assert!(e.contains(field), "{e}");
    }
    // Another model's chain or subset.
    let other = panda();
    let pchain = Chain::from_names(&other, "panda_link0", "panda_link8").unwrap();
    assert!(
        err(IkSolver::new(&model, vec![IkTip::new(pchain)], active.clone(), config.clone())).contains("chain of tip 0")
    );
    let pactive = VarSubset::all(&other);
    assert!(err(IkSolver::new(&model, vec![IkTip::new(chain.clone())], pactive, config.clone())).contains("active"));

    // Bad input to a solve.
    let solver = IkSolver::from_names(&model, "base", &["hand"], &names, config).unwrap();
    let mut ws = solver.workspace();
    let mut out = vec![0.0; 3];
    let good = Target::Position(DVec3::new(0.5, 0.3, 0.0));
    let solve = |seed: &[f64], t: &[Target], out: &mut Vec<f64>, ws: &mut IkWorkspace| {
        msg(solver.solve(seed, t, ws, out).unwrap_err())
    };
    assert!(
        solve(&[0.0, 0.0], &[good], &mut out, &mut ws).contains("seed (one value per variable): expected 3, got 2")
    );
    let mut nan_seed = [0.0; 3];
    nan_seed[model.variable_id("elbow").unwrap().index()] = f64::NAN;
    assert!(solve(&nan_seed, &[good], &mut out, &mut ws).contains("'elbow'"));
    assert!(solve(&[0.0; 3], &[good, good], &mut out, &mut ws).contains("targets (one per tip): expected 1, got 2"));
    let nan = Target::Position(DVec3::new(0.5, f64::NAN, 0.0));
    assert!(solve(&[0.0; 3], &[nan], &mut out, &mut ws).contains("tip 0 ('hand')"));
    let sheared = DAffine3::from_cols_array(&[1.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    assert!(solve(&[0.0; 3], &[Target::Pose(sheared)], &mut out, &mut ws).contains("proper rotation"));
    let mut short = vec![0.0; 2];
    assert!(solve(&[0.0; 3], &[good], &mut short, &mut ws).contains("output configuration"));
    // A workspace made for another solver is resized, not trusted.
    let big = cases(IkConfig::default()).remove(0).solver;
    let mut foreign = big.workspace();
    assert!(solver.solve(&[0.0, 0.0, 1.0], &[good], &mut foreign, &mut out).unwrap().converged());
}

#[test]
fn random_seeds_are_deterministic_inside_the_limits_and_leave_inactive_variables() {
    let model = seednoid();
    let active: Vec<&str> = R_ARM.iter().chain(&TRUNK).chain(&BASE).copied().collect();
    let solver = IkSolver::from_names(&model, "world", &["r_hand_link"], &active, IkConfig::default()).unwrap();
    let base = model.mid_configuration();
    let (mut a, mut b, mut c) = (base.clone(), base.clone(), base.clone());
    solver.random_seed(&base, 1, 7, &mut a).unwrap();
    solver.random_seed(&base, 1, 7, &mut b).unwrap();
    solver.random_seed(&base, 1, 8, &mut c).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    for (i, var) in model.variables().iter().enumerate() {
        let id = model.variable_id(&var.name).unwrap();
        if solver.active().column(id).is_some() {
            assert!(a[i] >= var.lower && a[i] <= var.upper, "{}", var.name);
            if var.name == "base_x_joint" || var.name == "base_theta_joint" {
                // Limits wider than twice the restart span: within the span of the base value.
                let span = if var.name == "base_x_joint" { 0.5 } else { std::f64::consts::PI };
                assert!((a[i] - base[i]).abs() <= span, "{} = {}", var.name, a[i]);
            }
        } else {
            assert_eq!(a[i].to_bits(), base[i].to_bits(), "{}", var.name);
        }
    }
    let mut nan = base.clone();
    nan[3] = f64::NAN;
    assert!(solver.random_seed(&nan, 1, 0, &mut a).unwrap_err().to_string().contains(&model.variables()[3].name));
    assert!(solver.random_seed(&base[..3], 1, 0, &mut a).is_err());
    assert_eq!(
        [IkStatus::Converged, IkStatus::IterationBudget, IkStatus::TimeBudget, IkStatus::Stalled].map(|s| s.as_str()),
        ["converged", "iterations", "timeout", "stalled"]
    );
}
