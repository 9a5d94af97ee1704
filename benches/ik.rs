//! Numerical IK benchmarks, with the protocol of `shared/bench/PEERS.md`: random in-limit
//! configurations -> FK -> targets; random in-limit seeds; success = every active variable inside
//! its limits and every position and rotation component within 1e-5 (checked here, independently
//! of the solver's own flag, with `Chain::fk` and `pose_error_inf`).
//!
//! Before the criterion loop the binary prints, for every problem and every solver variant, the
//! success rate and the mean / median / p95 time per solve over the whole target set, measured
//! one solve at a time on one thread. `IKSEED_IK_REPORT=only` prints the report and skips
//! criterion; `IKSEED_IK_REPORT=off` skips the report. `IKSEED_IK_PROBLEMS=panda,seednoid_arm` limits
//! both to the named problems.
//!
//! Problems:
//! - `panda`: `panda_link0` -> `panda_link8`, 7 joints, the peers' 1000 targets and random seeds
//!   from `/tmp/peers/out/targets.csv` when present (`make_targets.py 1000 42`), else 1000
//!   targets made the same way with our FK and a fixed seed.
//! - `seednoid_arm`: `body_link` -> `r_hand_link`, the 8 right-arm joints.
//! - `seednoid_arm_trunk_base`: `world` -> `r_hand_link`, active = the 8 arm joints, the 3 waist
//!   joints, the 2 lifter joints and the planar virtual base (`base_x`, `base_y`, `base_theta`);
//!   `base_z` is held at 0 (the floor).
//! - `seednoid_two_hands`: `world` -> `r_hand_link` and `l_hand_link` at once, active = both arms
//!   (16), the waist (3) and the lifter (2); the base is fixed.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed_benches::{panda, random_configurations, seednoid};
use ikseed_ik::linalg;
use ikseed_ik::{Bounds, Damping, IkConfig, IkJob, IkSolver, IkTip, IkWorkspace, Target};
use ikseed_kinematics::math::{pose_error_inf, pose_from_xyz_quat};
use ikseed_kinematics::{Chain, Model, VarSubset};
use rand::{Rng, SeedableRng};

const TOL: f64 = 1e-5;
const PEERS_TARGETS: &str = "/tmp/peers/out/targets.csv";

/// One benchmark problem: a solver shape, its tips, and the target set (seeds and targets).
struct Problem {
    name: &'static str,
    model: Model,
    tips: Vec<Chain>,
    active: VarSubset,
    seeds: Vec<Vec<f64>>,
    targets: Vec<Vec<Target>>,
    source: String,
}

impl Problem {
    fn solver(&self, config: IkConfig) -> IkSolver {
        let tips = self.tips.iter().cloned().map(IkTip::new).collect();
        IkSolver::new(&self.model, tips, self.active.clone(), config).expect("solver")
    }

    /// The independent success check: active variables inside the limits (1e-9 slack, as the
    /// peers' verifier) and every tip's error components within 1e-5.
    fn verify(&self, q: &[f64], targets: &[Target]) -> bool {
        let inside = self.active.vars().iter().all(|v| {
            let var = self.model.variable(*v);
            q[v.index()] >= var.lower - 1e-9 && q[v.index()] <= var.upper + 1e-9
        });
        inside
            && self.tips.iter().zip(targets).all(|(chain, t)| match t {
                Target::Pose(goal) => {
                    let (ep, er) = pose_error_inf(&chain.fk(q), goal);
                    ep <= TOL && er <= TOL
                }
                Target::Position(goal) => (chain.fk(q).translation - *goal).abs().max_element() <= TOL,
            })
    }
}

/// The peers' Panda targets and random seeds, or the same protocol with our FK.
fn panda_problem() -> Problem {
    let model = panda();
    let chain = Chain::from_names(&model, "panda_link0", "panda_link8").expect("panda chain");
    let active = VarSubset::new(&model, chain.variables()).expect("panda joints");
    let (seeds, targets, source) = match std::fs::read_to_string(PEERS_TARGETS) {
        Ok(text) => {
            let mut seeds = Vec::new();
            let mut targets = Vec::new();
            let mut lines = text.lines();
            let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
            let col = |name: &str| header.iter().position(|h| *h == name).expect("peers' column");
            let pose_cols = ["px", "py", "pz", "qx", "qy", "qz", "qw"].map(col);
            let seed_cols: Vec<usize> = (0..7).map(|j| col(&format!("s{j}"))).collect();
            for line in lines.filter(|l| !l.trim().is_empty()) {
                let v: Vec<f64> = line.split(',').map(|c| c.trim().parse().expect("a number")).collect();
                let pose = pose_from_xyz_quat(&pose_cols.map(|c| v[c])).expect("a pose");
                targets.push(vec![Target::Pose(pose)]);
                seeds.push(seed_cols.iter().map(|&c| v[c]).collect());
            }
            (seeds, targets, format!("{PEERS_TARGETS} (the peers' targets and random seeds)"))
        }
        Err(_) => {
            let truth = random_configurations(&model, 1000, 42);
            let seeds = random_configurations(&model, 1000, 4242);
            let targets = truth.iter().map(|q| vec![Target::Pose(chain.fk(q))]).collect();
            (seeds, targets, "1000 random targets from our FK (ChaCha8 seeds 42 and 4242)".into())
        }
    };
    Problem { name: "panda", model, tips: vec![chain], active, seeds, targets, source }
}

/// A Seednoid problem: targets = FK of random in-limit configurations of the active variables
/// (the others at their seed values: the mid configuration with the base at the origin), seeds
/// = random in-limit configurations of the active variables.
fn seednoid_problem(name: &'static str, base: &str, tips: &[&str], active: &[&str], n: usize) -> Problem {
    let model = seednoid();
    let chains: Vec<Chain> = tips.iter().map(|t| Chain::from_names(&model, base, t).expect("chain")).collect();
    let active = VarSubset::from_names(&model, active).expect("active joints");
    let mut rest = model.mid_configuration();
    for v in ["base_x_joint", "base_y_joint", "base_z_joint", "base_theta_joint"] {
        rest[model.variable_id(v).expect("base joint").index()] = 0.0;
    }
    let mix = |random: &[f64]| {
        let mut q = rest.clone();
        for v in active.vars() {
            q[v.index()] = random[v.index()];
        }
        // The planar base within 0.5 m and 1 rad of the origin (the restart span), as a scenario
        // would place it.
        for (j, s) in [("base_x_joint", 0.05), ("base_y_joint", 0.05), ("base_theta_joint", 1.0 / std::f64::consts::PI)]
        {
            let i = model.variable_id(j).expect("base joint").index();
            q[i] *= s;
        }
        q
    };
    let truth: Vec<Vec<f64>> = random_configurations(&model, n, 7).iter().map(|q| mix(q)).collect();
    let seeds: Vec<Vec<f64>> = random_configurations(&model, n, 77).iter().map(|q| mix(q)).collect();
    let targets = truth.iter().map(|q| chains.iter().map(|c| Target::Pose(c.fk(q))).collect()).collect();
    Problem {
        name,
        model,
        tips: chains,
        active,
        seeds,
        targets,
        source: format!("{n} random targets from our FK (ChaCha8 seeds 7 and 77)"),
    }
}

use ikseed_kinematics::testing::{SEEDNOID_LEFT_ARM as L_ARM, SEEDNOID_RIGHT_ARM as R_ARM};
const WAIST_LIFTER: [&str; 5] = ["waist_y_joint", "waist_p_joint", "waist_r_joint", "ankle_joint", "knee_joint"];
const PLANAR_BASE: [&str; 3] = ["base_x_joint", "base_y_joint", "base_theta_joint"];

fn problems() -> Vec<Problem> {
    let arm_trunk_base: Vec<&str> = R_ARM.iter().chain(&WAIST_LIFTER).chain(&PLANAR_BASE).copied().collect();
    let two_hands: Vec<&str> = R_ARM.iter().chain(&L_ARM).chain(&WAIST_LIFTER).copied().collect();
    vec![
        panda_problem(),
        seednoid_problem("seednoid_arm", "body_link", &["r_hand_link"], &R_ARM, 1000),
        seednoid_problem("seednoid_arm_trunk_base", "world", &["r_hand_link"], &arm_trunk_base, 1000),
        seednoid_problem("seednoid_two_hands", "world", &["r_hand_link", "l_hand_link"], &two_hands, 1000),
    ]
}

/// The solver variants measured against each other (the first is the default).
fn variants() -> Vec<(&'static str, IkConfig)> {
    let d = IkConfig::default();
    let damping = |gain, floor| IkConfig { damping: Damping { gain, floor }, ..d.clone() };
    vec![
        ("default", d.clone()),
        ("clamp_only", IkConfig { bounds: Bounds::Clamp, ..d.clone() }),
        ("sugihara_E+1e-3", IkConfig { damping: Damping::sugihara(1e-3), ..d.clone() }),
        ("rtb_chan_E", IkConfig { damping: Damping::chan(1.0), ..d.clone() }),
        ("gain_0.03", damping(0.03, 1e-9)),
        ("gain_0.3", damping(0.3, 1e-9)),
        ("floor_1e-6", damping(0.1, 1e-6)),
        ("stall_2", IkConfig { stall_iterations: 2, ..d.clone() }),
        ("stall_6", IkConfig { stall_iterations: 6, ..d.clone() }),
        ("stall_11", IkConfig { stall_iterations: 11, ..d.clone() }),
        ("attempt_30", IkConfig { attempt_iterations: 30, ..d.clone() }),
        ("no_restarts_100", IkConfig { restarts: false, max_iterations: 100, ..d.clone() }),
    ]
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// Solves the whole target set once, one solve at a time, and prints one table row.
fn report_row(problem: &Problem, label: &str, config: IkConfig) {
    let solver = problem.solver(config);
    let mut ws: IkWorkspace = solver.workspace();
    let mut q = vec![0.0; problem.model.num_variables()];
    let (mut ok, mut iters, mut restarts) = (0usize, 0u64, 0u64);
    let mut times = Vec::with_capacity(problem.seeds.len());
    for (i, (seed, targets)) in problem.seeds.iter().zip(&problem.targets).enumerate() {
        let r = solver.solve_stream(seed, targets, i as u64, &mut ws, &mut q).expect("valid input");
        times.push(r.elapsed.as_secs_f64() * 1e6);
        iters += r.iterations as u64;
        restarts += r.restarts as u64;
        let verified = problem.verify(&q, targets);
        assert_eq!(verified, r.converged(), "{}: target {i}: the solver's flag disagrees with the check", problem.name);
        ok += verified as usize;
    }
    let n = times.len() as f64;
    let mean = times.iter().sum::<f64>() / n;
    times.sort_by(f64::total_cmp);
    println!(
        "| {} | {} | {:.1}% | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |",
        problem.name,
        label,
        100.0 * ok as f64 / n,
        mean,
        percentile(&times, 0.5),
        percentile(&times, 0.95),
        iters as f64 / n,
        restarts as f64 / n,
    );
}

fn report(problems: &[Problem]) {
    println!("\nIK report: one thread, one solve at a time, success = inside limits and all components <= 1e-5");
    for p in problems {
        println!("{}: {} targets: {}", p.name, p.seeds.len(), p.source);
    }
    println!("| problem | variant | success | mean us | median us | p95 us | mean iterations | mean restarts |");
    println!("|---|---|---|---|---|---|---|---|");
    for p in problems {
        for (label, config) in variants() {
            report_row(p, label, config);
        }
    }
    println!();
}

fn bench_ik(c: &mut Criterion) {
    let only = std::env::var("IKSEED_IK_PROBLEMS").unwrap_or_default();
    let problems: Vec<Problem> =
        problems().into_iter().filter(|p| only.is_empty() || only.split(',').any(|o| o == p.name)).collect();
    let mode = std::env::var("IKSEED_IK_REPORT").unwrap_or_default();
    if mode != "off" {
        report(&problems);
    }
    if mode == "only" {
        return;
    }
    let mut group = c.benchmark_group("ik");
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
    for p in &problems {
        for (label, config) in variants().into_iter().take(4) {
            let solver = p.solver(config);
            let mut ws = solver.workspace();
            let mut q = vec![0.0; p.model.num_variables()];
            let mut i = 0usize;
            group.bench_function(format!("{}/{label}/per_solve", p.name), |b| {
                b.iter(|| {
                    i = (i + 1) % p.seeds.len();
                    black_box(solver.solve_stream(&p.seeds[i], &p.targets[i], i as u64, &mut ws, &mut q).ok());
                })
            });
        }
    }
    // Throughput of the parallel batch API on every core, per batch of the whole target set.
    if let Some(p) = problems.iter().find(|p| p.name == "panda") {
        let solver = p.solver(IkConfig::default());
        let jobs: Vec<IkJob<'_>> = p.seeds.iter().zip(&p.targets).map(|(s, t)| IkJob { seed: s, targets: t }).collect();
        group.bench_function(format!("panda/default/batch_of_{}_all_threads", jobs.len()), |b| {
            b.iter(|| black_box(solver.solve_batch(&jobs)))
        });
    }
    group.finish();
}

/// The damped normal matrix of one IK iteration with `m` rows, `S S^T + lambda I` of a random
/// `m x 14` stacked Jacobian, row-major, and a right-hand side.
fn normal_equations(m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(m as u64);
    let n = 14;
    let s: Vec<f64> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut a = vec![0.0; m * m];
    for r in 0..m {
        for c in 0..m {
            a[r * m + c] = (0..n).map(|k| s[r * n + k] * s[c * n + k]).sum::<f64>() + if r == c { 1e-3 } else { 0.0 };
        }
    }
    (a, (0..m).map(|i| i as f64 + 1.0).collect())
}

/// The IK's own Cholesky solve beside faer's, at the sizes of one and two tips (6 and 12 rows):
/// the reason the IK keeps its own kernels (docs/ARCHITECTURE.md, "faer is the test oracle").
fn bench_linalg(c: &mut Criterion) {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt;
    use faer::{Mat, Par};
    let mut group = c.benchmark_group("ik");
    for m in [6usize, 12] {
        let (a, b) = normal_equations(m);
        group.bench_function(format!("linalg/{m}x{m}/ikseed_cholesky"), |bench| {
            let (mut f, mut x) = (a.clone(), b.clone());
            bench.iter(|| {
                f.copy_from_slice(black_box(&a));
                x.copy_from_slice(black_box(&b));
                assert!(linalg::cholesky(&mut f, m));
                linalg::cholesky_solve(&f, m, &mut x);
                black_box(&x);
            })
        });
        if m == 6 {
            group.bench_function("linalg/6x6/ikseed_cholesky_fixed", |bench| {
                bench.iter(|| {
                    let mut f = [[0.0; 6]; 6];
                    for (r, row) in f.iter_mut().enumerate() {
                        row.copy_from_slice(&black_box(&a)[r * 6..r * 6 + 6]);
                    }
                    let mut x: [f64; 6] = black_box(&b)[..6].try_into().expect("6 values");
                    assert!(linalg::cholesky_fixed(&mut f));
                    linalg::cholesky_solve_fixed(&f, &mut x);
                    black_box(&x);
                })
            });
        }
        group.bench_function(format!("linalg/{m}x{m}/faer_llt_in_place"), |bench| {
            let (mut f, mut x) = (Mat::<f64>::zeros(m, m), Mat::<f64>::zeros(m, 1));
            let scratch = llt::factor::cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default())
                .or(llt::solve::solve_in_place_scratch::<f64>(m, 1, Par::Seq));
            let mut buf = MemBuffer::new(scratch);
            bench.iter(|| {
                let (a, b) = (black_box(&a), black_box(&b));
                for r in 0..m {
                    for c in 0..m {
                        f[(r, c)] = a[r * m + c];
                    }
                    x[(r, 0)] = b[r];
                }
                llt::factor::cholesky_in_place(
                    f.as_mut(),
                    Default::default(),
                    Par::Seq,
                    MemStack::new(&mut buf),
                    Default::default(),
                )
                .expect("positive definite");
                llt::solve::solve_in_place(f.as_ref(), x.as_mut(), Par::Seq, MemStack::new(&mut buf));
                black_box(&x);
            })
        });
        group.bench_function(format!("linalg/{m}x{m}/faer_llt_solve"), |bench| {
            let f = Mat::from_fn(m, m, |r, c| a[r * m + c]);
            let x = Mat::from_fn(m, 1, |r, _| b[r]);
            use faer::linalg::solvers::Solve;
            bench.iter(|| {
                let l = black_box(&f).llt(faer::Side::Lower).expect("positive definite");
                black_box(l.solve(black_box(&x)));
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_ik, bench_linalg);
criterion_main!(benches);
