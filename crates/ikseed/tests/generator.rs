//! The seed generator: its fitness equals an exhaustive, independent recomputation; the seeds
//! it returns are inside the limits, collision-free and reach their targets' wrist centres; runs
//! are deterministic for any thread count; every bundled scenario runs; bad scenarios are
//! rejected before the GA starts.

use std::path::{Path, PathBuf};

use ikseed::collision::CollisionChecker;
use ikseed::generator::SetupEvent;
use ikseed::goodness::{GoodnessEvaluator, Measure};
use ikseed::kinematics::{Chain, VarSubset};
use ikseed::{GeneratorOptions, Scenario, SeedGenerator};
use rand::{Rng, SeedableRng};

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

/// Maps are cached per test process in the target folder, so tests build them once.
fn options() -> GeneratorOptions {
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ikseed-maps");
    GeneratorOptions { cache_dir: Some(cache), ..GeneratorOptions::default() }
}

fn load(name: &str) -> SeedGenerator {
    let scenario = Scenario::load(data().join("scenarios").join(name)).unwrap();
    SeedGenerator::new(scenario, &options(), &|_: SetupEvent| {}).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn random_genes(g: &SeedGenerator, rng: &mut impl Rng) -> Vec<f64> {
    g.genes().iter().map(|s| rng.random_range(s.range.0..=s.range.1)).collect()
}

/// The pruned fitness (steps reordered, early stops) is the exhaustive one, to the bit, and so is
/// the fitness above a cutoff whenever it reaches the cutoff: with the candidate lists streamed
/// from the provider (no cache: the samples whose goodness bound is below the cutoff skipped), and
/// replayed from lists recorded at a higher cutoff (the skipped samples solved again in their
/// place where the lower cutoff needs them).
#[test]
fn fitness_equals_the_exhaustive_search() {
    for name in ["front-grasp.toml", "pouring.toml"] {
        let g = load(name);
        let scenario = || Scenario::load(data().join("scenarios").join(name)).unwrap();
        let uncached = GeneratorOptions { candidate_cache_mib: Some(0), ..options() };
        let mut others: Vec<(SeedGenerator, &str)> = vec![
            (SeedGenerator::new(scenario(), &uncached, &|_| {}).unwrap(), "no cache"),
            (SeedGenerator::new(scenario(), &options(), &|_| {}).unwrap(), "cutoffs in descending order"),
        ];
        let mut other_scratch: Vec<_> = others.iter().map(|(o, _)| o.scratch()).collect();
        others.push((load(name), "cached"));
        other_scratch.push(others[2].0.scratch());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut s = g.scratch();
        // Random genes (mostly infeasible: negative fitness) and genes near a feasible one (mostly
        // feasible): for front grasp the best of a short run; for pouring, which needs about a
        // hundred generations to become feasible, the best genes of a full `ikseed seed` run
        // (seed 1) as a fixture input.
        let best = if name == "pouring.toml" {
            vec![
                0.1894877169953657,
                0.00511131668471887,
                -0.03903268858090814,
                0.07772879862605353,
                0.20447024965913577,
            ]
        } else {
            let scenario = Scenario::load(data().join("scenarios").join(name)).unwrap();
            let opts = GeneratorOptions { generations: Some(40), ..options() };
            SeedGenerator::new(scenario, &opts, &|_| {}).unwrap().run(&mut |_, _| {}).unwrap().best.genes
        };
        let mut feasible = 0;
        for i in 0..80 {
            let genes: Vec<f64> = if i % 4 == 0 {
                random_genes(&g, &mut rng)
            } else {
                g.genes()
                    .iter()
                    .zip(&best)
                    .map(|(slot, x)| {
                        let w = 0.01 * (slot.range.1 - slot.range.0);
                        (x + rng.random_range(-w..=w)).clamp(slot.range.0, slot.range.1)
                    })
                    .collect()
            };
            let f = g.fitness(&genes, &mut s);
            // Again, now with the candidate lists in the cache.
            assert_eq!(g.fitness(&genes, &mut s).to_bits(), f.to_bits(), "{name}: cached {genes:?}");
            let seeds = g.seeds(&genes, &mut s);
            assert_eq!(f.to_bits(), seeds.fitness.to_bits(), "{name}: {genes:?}");
            // With a cutoff: exact at or above it, below it otherwise.
            let mut cutoffs = [f, 0.5 * f, 1.01 * f + 1e-9, 1e-7, 1e-5, 0.0, -1.0];
            cutoffs.sort_by(|a, b| b.total_cmp(a));
            // The last generator already has the complete lists: `g.fitness` above filled them.
            let _ = others[2].0.fitness(&genes, &mut other_scratch[2]);
            for ((o, what), scratch) in others.iter().zip(other_scratch.iter_mut()) {
                for &cutoff in &cutoffs {
                    let cut = o.fitness_above(&genes, scratch, cutoff);
                    if f >= cutoff {
                        assert_eq!(cut.to_bits(), f.to_bits(), "{name}, {what}: cutoff {cutoff:e}, {genes:?}");
                    } else {
                        assert!(
                            cut < cutoff,
                            "{name}, {what}: {cut:e} not below the cutoff {cutoff:e} (fitness {f:e})"
                        );
                    }
                }
                assert_eq!(o.fitness(&genes, scratch).to_bits(), f.to_bits(), "{name}, {what}: after the cutoffs");
            }
            if f > 0.0 {
                feasible += 1;
                let worst = seeds.steps.iter().flat_map(|st| st.goodness.iter().copied()).fold(f64::INFINITY, f64::min);
                assert_eq!(worst.to_bits(), f.to_bits(), "{name}: the fitness is the minimum goodness");
            } else {
                assert!((-1.0..0.0).contains(&f), "{name}: infeasible fitness {f}");
            }
        }
        assert!(feasible >= 10, "{name}: only {feasible} of 80 genes near the best are feasible");
    }
}

/// An independent recomputation of a seed's goodness and collision state, from the model alone.
fn check_seed(g: &SeedGenerator, checker: Option<&CollisionChecker>, step: usize, state: &[f64], goodness: &[f64]) {
    let sc = g.scenario();
    let model = g.model();
    assert!(model.within_limits(state, 1e-12), "step {step}: a seed outside the limits");
    if let Some(c) = checker {
        let mut ws = c.workspace();
        assert!(!c.in_collision(state, &mut ws).unwrap(), "step {step}: the seed collides");
    }
    let spec = &sc.steps[step];
    let arms = ikseed::reach::ArmsFile::read(&sc.arms).unwrap();
    for (t, target) in spec.targets.iter().enumerate() {
        let arm = ikseed::reach::Arm::new(model, arms.arm(&target.arm).unwrap()).unwrap();
        // Online variables that move this target, by name.
        let mut online: Vec<_> = spec
            .online
            .iter()
            .flat_map(|e| match e.strip_prefix("arm:") {
                Some(a) => ikseed::reach::Arm::new(model, arms.arm(a).unwrap()).unwrap().state_variables().to_vec(),
                None => vec![model.variable_id(e).unwrap()],
            })
            .collect();
        online.sort();
        online.dedup();
        let tip = arm.grasp_link().unwrap();
        let chain = Chain::from_root(model, tip).unwrap();
        online.retain(|v| chain.variables().contains(v));
        let eval =
            GoodnessEvaluator::new(model, sc.measure, vec![(chain.clone(), VarSubset::new(model, &online).unwrap())])
                .unwrap();
        let f = eval.evaluate(state, &mut eval.workspace()).unwrap();
        assert!(
            (f - goodness[t]).abs() <= 1e-12 * f.abs().max(1e-30),
            "step {step} target {t}: {f} vs {}",
            goodness[t]
        );
        let want = glam_pose(target.xyz, target.quat);
        let got = chain.fk(state);
        let (pos_err, rot_err) = ikseed::kinematics::math::pose_error_inf(&got, &want);
        if arm.completion().kind() == ikseed::reach::CompletionKind::PoseMap {
            // A pose map's completion reaches the exact target (IK's tolerances).
            assert!(pos_err <= 1e-5 && rot_err <= 1e-5, "step {step} target {t}: errors {pos_err}, {rot_err}");
            continue;
        }
        // The wrist centre is within the map radius of the one the target demands, and the
        // orientation is exact.
        assert!(rot_err < 1e-9, "step {step} target {t}: rotation error {rot_err}");
        let centre = arm.completion().center_in_hand();
        let hand = Chain::from_root(model, arm.hand_link()).unwrap().fk(state);
        let hand_want = want * arm.hand_to_grasp().unwrap().inverse();
        let d = (hand.transform_point3(centre) - hand_want.transform_point3(centre)).length();
        assert!(d <= sc.radius + 1e-12, "step {step} target {t}: wrist centre {d} m off");
    }
}

/// A GA run of `g` on `threads` threads.
fn run_on(g: &SeedGenerator, threads: usize) -> ikseed::SeedRun {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| g.run(&mut |_, _| {}).unwrap())
}

fn glam_pose(xyz: [f64; 3], q: [f64; 4]) -> ikseed::kinematics::glam::DAffine3 {
    use ikseed::kinematics::glam::{DAffine3, DQuat, DVec3};
    DAffine3::from_rotation_translation(DQuat::from_xyzw(q[0], q[1], q[2], q[3]), DVec3::from_array(xyz))
}

/// A short GA run: the returned seeds check out independently, and 1 and 2 threads, the exact
/// fitness and a generator without the candidate-list cache all give the same run.
#[test]
fn short_runs_are_valid_and_deterministic() {
    for name in ["front-grasp.toml", "can-front.toml", "pouring.toml"] {
        let scenario = Scenario::load(data().join("scenarios").join(name)).unwrap();
        let opts = GeneratorOptions { generations: Some(20), ..options() };
        let g = SeedGenerator::new(scenario, &opts, &|_| {}).unwrap();
        let (a, b) = (run_on(&g, 1), run_on(&g, 2));
        assert_eq!(a.history, b.history, "{name}");
        // Without the candidate-list cache (and so without its hits) the run is the same.
        let uncached = GeneratorOptions { candidate_cache_mib: Some(0), ..opts.clone() };
        let scenario = Scenario::load(data().join("scenarios").join(name)).unwrap();
        let plain = SeedGenerator::new(scenario, &uncached, &|_| {}).unwrap().run(&mut |_, _| {}).unwrap();
        assert_eq!(plain.ga, a.ga, "{name}: the candidate-list cache changed the run");
        // The run (whose fitness stops below the GA's cutoff) is the exact-fitness run.
        let exact =
            ikseed::ga::Ga::new(g.ga_config()).unwrap().run_with_scratch(|| g.scratch(), |s, x| g.fitness(x, s));
        assert_eq!(a.ga, exact, "{name}: the cutoff changed the run");
        assert_eq!(a.best, b.best, "{name}");
        if name == "pouring.toml" {
            // Pouring needs about a hundred generations to become feasible: it is here for its
            // cup hand, whose candidate list repeats over the steps of a gene.
            continue;
        }
        assert!(a.best.fitness > 0.0, "{name}: no feasible seed in 20 generations");
        assert!(a.history.windows(2).all(|w| w[1] >= w[0]), "{name}: elitism keeps the best");
        for step in &a.best.steps {
            let state = step.state.as_ref().unwrap();
            check_seed(&g, g.checker(), step.step, state, &step.goodness);
        }
        assert!(
            (a.best.fitness
                - a.best.steps.iter().flat_map(|s| s.goodness.iter().copied()).fold(f64::INFINITY, f64::min))
            .abs()
                == 0.0
        );
    }
}

/// A spherical-wrist arm described as a pose map (the Seednoid's right arm: every joint up to the
/// hand sampled at 30 degrees, the held wrist pitch too; `front-grasp-pose-map.toml`): its seeds reach their
/// exact targets inside the limits and free of collisions, the run is the same on 1 and 2
/// threads and with the exact fitness, and its best fitness over a short run is close to the
/// spherical wrist's (`docs/results.md` compares their seeds in the evaluation).
#[test]
fn a_spherical_wrist_arm_as_a_pose_map() {
    let opts = GeneratorOptions { generations: Some(30), ..options() };
    let scenario = Scenario::load(data().join("scenarios/front-grasp-pose-map.toml")).unwrap();
    let g = SeedGenerator::new(scenario, &opts, &|_| {}).unwrap();
    let (a, b) = (run_on(&g, 1), run_on(&g, 2));
    assert_eq!(a.ga, b.ga, "the thread count changed the run");
    let exact = ikseed::ga::Ga::new(g.ga_config()).unwrap().run_with_scratch(|| g.scratch(), |s, x| g.fitness(x, s));
    assert_eq!(a.ga, exact, "the cutoff changed the run");
    assert!(a.best.fitness > 0.0, "no feasible seed in 30 generations");
    for step in &a.best.steps {
        check_seed(&g, g.checker(), step.step, step.state.as_ref().unwrap(), &step.goodness);
    }
    let spherical =
        SeedGenerator::new(Scenario::load(data().join("scenarios/front-grasp.toml")).unwrap(), &opts, &|_| {})
            .unwrap()
            .run(&mut |_, _| {})
            .unwrap();
    // Pose maps only: CMA-ES searches no coarser (their samples are too sparse).
    assert_eq!(g.cmaes_config().coarse_evaluations, 0);
    let ratio = a.best.fitness / spherical.best.fitness;
    assert!(ratio > 0.7, "pose map {} against the spherical wrist's {}", a.best.fitness, spherical.best.fitness);
}

/// Another measure (`[goodness] measure`) scores the candidates: the seeds' goodness is that
/// measure's, recomputed from the model; it has no goodness bound, so its search is unpruned,
/// and the GA's cutoff still changes nothing (the run is the exact-fitness run, on 1 or 2
/// threads).
#[test]
fn another_measure_scores_the_seeds() {
    for measure in [Measure::Yoshikawa, Measure::TracIkManip1 { k: 1.0 }] {
        let mut scenario = Scenario::load(data().join("scenarios").join("front-grasp.toml")).unwrap();
        scenario.measure = measure;
        let opts = GeneratorOptions { generations: Some(15), ..options() };
        let g = SeedGenerator::new(scenario, &opts, &|_| {}).unwrap();
        let (a, b) = (run_on(&g, 1), run_on(&g, 2));
        assert_eq!(a.ga, b.ga, "{measure:?}: the thread count changed the run");
        let exact =
            ikseed::ga::Ga::new(g.ga_config()).unwrap().run_with_scratch(|| g.scratch(), |s, x| g.fitness(x, s));
        assert_eq!(a.ga, exact, "{measure:?}: the cutoff changed the run");
        assert!(a.best.fitness > 0.0, "{measure:?}: no feasible seed in 15 generations");
        for step in &a.best.steps {
            check_seed(&g, g.checker(), step.step, step.state.as_ref().unwrap(), &step.goodness);
        }
        // The paper's measure gives other values for the same state: the measure is used.
        let paper = load("front-grasp.toml");
        let mut s = paper.scratch();
        let f = paper.seeds(&a.best.genes, &mut s).fitness;
        assert!(f > 0.0 && (f - a.best.fitness).abs() > 1e-3 * f, "{measure:?}: {f} vs {}", a.best.fitness);
    }
}

/// A smaller candidate radius (`Scenario::set_radius`, `ikseed seed --radius`) gives each target
/// of the same genes a subset of the candidates (the query is a distance filter), and so at most
/// as many; on some targets strictly fewer, or the override did not reach the provider.
#[test]
fn a_smaller_radius_gives_each_target_a_subset_of_the_candidates() {
    let wide = load("front-grasp.toml");
    let mut scenario = Scenario::load(data().join("scenarios").join("front-grasp.toml")).unwrap();
    scenario.set_radius(0.005).unwrap();
    let narrow = SeedGenerator::new(scenario, &options(), &|_| {}).unwrap();
    let (mut sw, mut sn) = (wide.scratch(), narrow.scratch());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut fewer, mut some) = (0, 0);
    for _ in 0..1000 {
        let genes = random_genes(&wide, &mut rng);
        let (a, b) = (wide.seeds(&genes, &mut sw), narrow.seeds(&genes, &mut sn));
        for (x, y) in a.steps.iter().zip(&b.steps) {
            for (&n, &m) in x.candidates.iter().zip(&y.candidates) {
                assert!(m <= n, "genes {genes:?}, step '{}': {m} candidates within 5 mm, {n} within 1 cm", x.name);
                fewer += usize::from(m < n);
                some += usize::from(n > 0);
            }
        }
    }
    assert!(some > 50 && fewer * 2 > some, "{fewer} of {some} targets with candidates had fewer within 5 mm");
}

/// The seeds of a feasible pouring gene (both hands, four seeded via-points) check out
/// independently.
#[test]
fn pouring_seeds_check_out() {
    let g = load("pouring.toml");
    let genes =
        [0.1894877169953657, 0.00511131668471887, -0.03903268858090814, 0.07772879862605353, 0.20447024965913577];
    let seeds = g.seeds(&genes, &mut g.scratch());
    assert!(seeds.fitness > 0.0, "the fixture gene is feasible");
    assert_eq!(seeds.steps.len(), 4);
    for step in &seeds.steps {
        check_seed(&g, g.checker(), step.step, step.state.as_ref().unwrap(), &step.goodness);
    }
}

#[test]
fn every_bundled_scenario_runs() {
    let dir = data().join("scenarios");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    assert!(names.len() >= 6);
    for path in names.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
        let scenario = Scenario::load(path).unwrap();
        let opts = GeneratorOptions { generations: Some(3), ..options() };
        let g = SeedGenerator::new(scenario, &opts, &|_| {}).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let run = g.run(&mut |_, _| {}).unwrap();
        assert_eq!(run.history.len(), 4, "{}", path.display());
        assert!((-1.0..=1.0).contains(&run.best.fitness), "{}: fitness {}", path.display(), run.best.fitness);
    }
}

fn bad(text_edit: impl Fn(&str) -> String, want: &str) {
    let path = data().join("scenarios/front-grasp.toml");
    let text = text_edit(&std::fs::read_to_string(&path).unwrap());
    let dir = tempfile::tempdir().unwrap();
    // Keep the relative robot paths valid: write beside the bundled scenarios' robots.
    let p = dir.path().join("bad.toml");
    let text = text.replace("../robots/", &format!("{}/", data().join("robots").display()));
    std::fs::write(&p, text).unwrap();
    let err = match Scenario::load(&p) {
        Err(e) => e.to_string(),
        Ok(s) => match SeedGenerator::new(s, &options(), &|_| {}) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted a bad scenario (want '{want}')"),
        },
    };
    assert!(err.contains(want) && err.contains("bad.toml"), "want '{want}' in: {err}");
}

#[test]
fn bad_scenarios_are_rejected_before_the_ga() {
    bad(|t| t.replace("joint = \"base_y_joint\"", "joint = \"base_q_joint\""), "no joint 'base_q_joint'");
    bad(|t| t.replace("joint = \"base_y_joint\"", "joint = \"ankle_joint_mimic\""), "fixed or mimic joint");
    bad(|t| t.replace("range = [0.1, 1.4]", "range = [0.1, 2.4]"), "not inside the joint's limits");
    bad(|t| t.replace("arm = \"right\"", "arm = \"middle\""), "no arm 'middle'");
    // The Seednoid's arms with another robot.
    bad(|t| t.replace("seednoid/seednoid.urdf", "panda/panda.urdf"), "are described for the robot");
    bad(|t| t.replace("waist_r_joint = 0.0 }", "waist_r_joint = 0.5 }"), "outside the joint's limits");
    // A target far out of reach for every gene.
    bad(|t| t.replace("xyz = [0.7, 0.0, 0.85]", "xyz = [3.0, 0.0, 0.85]"), "out of reach");
    bad(
        |t| t.replace("online = [\"waist_y_joint\", \"waist_p_joint\", \"arm:right\"]", "online = [\"neck_y_joint\"]"),
        "no online variable moves",
    );
    // The provider chooses the arm's joints: a gene or a fixed value on one would be overwritten.
    bad(
        |t| {
            t.replace(
                "joint = \"base_y_joint\"\nrange = [-1.0, 1.0]",
                "joint = \"r_elbow_joint\"\nrange = [-1.0, -0.5]",
            )
        },
        "is a joint of arm 'right'",
    );
    bad(
        |t| t.replace("waist_r_joint = 0.0 }", "waist_r_joint = 0.0, r_elbow_joint = -1.0 }"),
        "trunk.fixed.r_elbow_joint",
    );
    // An arms file that does not fit the robot: the error names that file.
    let dir = tempfile::tempdir().unwrap();
    let arms = dir.path().join("my-arms.toml");
    let text = std::fs::read_to_string(data().join("robots/seednoid/arms.toml")).unwrap();
    std::fs::write(&arms, text.replacen("base_link = \"body_link\"", "base_link = \"bdy_link\"", 1)).unwrap();
    // A cache "folder" that is a file.
    let not_a_folder = dir.path().join("cache-file");
    std::fs::write(&not_a_folder, "x").unwrap();
    let scenario = Scenario::load(data().join("scenarios/front-grasp.toml")).unwrap();
    let opts = GeneratorOptions { cache_dir: Some(not_a_folder.clone()), ..options() };
    let e = SeedGenerator::new(scenario, &opts, &|_| {}).expect_err("a file as the cache").to_string();
    assert!(e.contains("cache-file") && e.contains("not a folder"), "{e}");
    // An edited arms file gets maps of its own (the cache is keyed by the arm's description).
    let edited = dir.path().join("edited-arms.toml");
    let held = "held_wrist_joints = { r_wrist_p_joint = 0.0 }";
    assert!(text.contains(held));
    // (Its `robot` made absolute: a copy elsewhere must still name a robot file that exists.)
    let robot = format!("robot = \"{}\"", data().join("robots/seednoid/seednoid.urdf").display());
    let edited_text = text.replacen(held, "held_wrist_joints = { r_wrist_p_joint = 0.01 }", 1).replacen(
        "robot = \"seednoid.urdf\"",
        &robot,
        1,
    );
    std::fs::write(&edited, edited_text).unwrap();
    let mut scenario = Scenario::load(data().join("scenarios/front-grasp.toml")).unwrap();
    let maps_of = |scenario: &Scenario| {
        let events = std::sync::Mutex::new(Vec::new());
        SeedGenerator::new(scenario.clone(), &options(), &|e| events.lock().unwrap().push(e)).unwrap();
        events
            .into_inner()
            .unwrap()
            .into_iter()
            .filter_map(|e| match e {
                SetupEvent::Cached { path, .. } | SetupEvent::BuildingMap { path, .. } => Some(path),
                _ => None,
            })
            .filter(|p| p.extension().is_some_and(|x| x == "ikmap"))
            .collect::<Vec<_>>()
    };
    let bundled = maps_of(&scenario);
    scenario.arms = edited;
    let own = maps_of(&scenario);
    assert!(bundled.len() == 1 && own.len() == 1 && bundled != own, "{bundled:?} {own:?}");
    let arms_line = format!("arms = \"{}\"", arms.display());
    bad(move |t| t.replace("arms = \"../robots/seednoid/arms.toml\"", &arms_line), "my-arms.toml");
    let _ = Path::new("");
}

/// Two generators filling the same empty cache at once (maps and collision matrix) both succeed:
/// cache files are written through unique temporary files and renamed into place.
#[test]
fn concurrent_generators_share_a_fresh_cache() {
    let cache = tempfile::tempdir().unwrap();
    let path = data().join("scenarios/front-grasp.toml");
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..2)
            .map(|_| {
                scope.spawn(|| {
                    let scenario = Scenario::load(&path).unwrap();
                    let opts =
                        GeneratorOptions { cache_dir: Some(cache.path().to_path_buf()), ..GeneratorOptions::default() };
                    SeedGenerator::new(scenario, &opts, &|_| {}).map(|g| g.genes().len())
                })
            })
            .collect();
        for h in handles {
            assert_eq!(h.join().unwrap().unwrap(), 6);
        }
    });
    let leftovers: Vec<_> = std::fs::read_dir(cache.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

/// A copy of the test cache (maps and collision matrix) in a fresh folder, and the right arm's
/// map in it.
fn copied_cache() -> (tempfile::TempDir, PathBuf) {
    // The files front grasp uses (the test cache is filled on the way).
    let scenario = Scenario::load(data().join("scenarios/front-grasp.toml")).unwrap();
    let used = std::sync::Mutex::new(Vec::new());
    SeedGenerator::new(scenario, &options(), &|e| {
        if let SetupEvent::Cached { path, .. } | SetupEvent::BuildingMap { path, .. } = e {
            used.lock().unwrap().push(path);
        }
    })
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut right = None;
    for p in used.into_inner().unwrap() {
        let copy = dir.path().join(p.file_name().unwrap());
        std::fs::copy(&p, &copy).unwrap();
        if copy.extension().is_some_and(|x| x == "ikmap") {
            right = Some(copy);
        }
    }
    (dir, right.expect("the right arm's map"))
}

/// A cached map with flipped bits (what storage can do to a file) is found at setup, reported
/// and made again; the run is the one from the intact cache.
#[test]
fn a_damaged_cached_map_is_rebuilt_at_setup() {
    let (dir, right) = copied_cache();
    let mut bytes = std::fs::read(&right).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0x10; // inside some cell block
    std::fs::write(&right, &bytes).unwrap();
    let scenario = Scenario::load(data().join("scenarios/front-grasp.toml")).unwrap();
    let opts = GeneratorOptions { cache_dir: Some(dir.path().to_path_buf()), generations: Some(3), ..options() };
    let events = std::sync::Mutex::new(Vec::new());
    let g = SeedGenerator::new(scenario.clone(), &opts, &|e| events.lock().unwrap().push(e)).unwrap();
    let events = events.into_inner().unwrap();
    let rebuilt = events.iter().any(
        |e| matches!(e, SetupEvent::Rebuilding { path, reason, .. } if *path == right && reason.contains("checksum")),
    );
    assert!(rebuilt, "no rebuild reported: {events:?}");
    assert!(events.iter().any(|e| matches!(e, SetupEvent::BuildingMap { path, .. } if *path == right)));
    ikseed::reach::ReachabilityMap::open(&right).unwrap().verify().unwrap();
    let intact = GeneratorOptions { generations: Some(3), ..options() };
    let want = SeedGenerator::new(scenario, &intact, &|_| {}).unwrap().run(&mut |_, _| {}).unwrap();
    assert_eq!(g.run(&mut |_, _| {}).unwrap().ga, want.ga);
}

/// Blocks that do not decode behind valid checksums (a faulty writer, not storage) are met by the
/// queries; the generator reports the map error, naming the file and the cell, instead of
/// taking the damaged cells for empty ones (which would read as "out of reach").
#[test]
fn a_map_that_does_not_decode_is_an_error_naming_the_file() {
    let (dir, right) = copied_cache();
    let mut bytes = std::fs::read(&right).unwrap();
    let u64_at = |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap()) as usize;
    let (dir_at, data_at) = (u64_at(&bytes, 48), u64_at(&bytes, 56));
    for e in (dir_at..data_at).step_by(32) {
        // The first sub-cell length becomes a varint that never ends within the table.
        let off = u64_at(&bytes, e + 8);
        bytes[off] = 0xff;
    }
    ikseed::reach::format::recompute_checksums(&mut bytes);
    std::fs::write(&right, &bytes).unwrap();
    ikseed::reach::ReachabilityMap::open(&right).unwrap().verify_checksums().unwrap();
    let scenario = Scenario::load(data().join("scenarios/front-grasp.toml")).unwrap();
    let opts = GeneratorOptions { cache_dir: Some(dir.path().to_path_buf()), ..options() };
    let err = SeedGenerator::new(scenario, &opts, &|_| {}).expect_err("a map error");
    let text = err.to_string();
    assert!(matches!(err, ikseed::SeedError::Map(_)), "{text}");
    assert!(text.contains(&right.display().to_string()) && text.contains("cell"), "{text}");
}

/// A collision object's mesh file resolves from the scenario's folder, as the scenario's other
/// paths do.
#[test]
fn scenario_meshes_resolve_from_the_scenario_folder() {
    let dir = tempfile::tempdir().unwrap();
    let tet = "solid t\n\
        facet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\nendloop\nendfacet\n\
        facet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 0 0 0.1\nvertex 0.1 0 0\nendloop\nendfacet\n\
        facet normal -1 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0.1 0\nvertex 0 0 0.1\nendloop\nendfacet\n\
        facet normal 1 1 1\nouter loop\nvertex 0.1 0 0\nvertex 0 0 0.1\nvertex 0 0.1 0\nendloop\nendfacet\n\
        endsolid t\n";
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/tet.stl"), tet).unwrap();
    let text = std::fs::read_to_string(data().join("scenarios/front-grasp.toml")).unwrap();
    let text = text.replace("../robots/", &format!("{}/", data().join("robots").display()));
    let text = text.replacen(
        "[[step]]",
        "[[collision.object]]\nname = \"tet\"\nshape = \"mesh\"\nfile = \"meshes/tet.stl\"\nxyz = [3.0, 0.0, 0.0]\n\n[[step]]",
        1,
    );
    let path = dir.path().join("with-mesh.toml");
    std::fs::write(&path, text).unwrap();
    let opts = GeneratorOptions { generations: Some(1), ..options() };
    let g = SeedGenerator::new(Scenario::load(&path).unwrap(), &opts, &|_| {}).unwrap_or_else(|e| panic!("{e}"));
    assert!(g.checker().is_some());
}

/// CMA-ES on a bundled scenario: the same run, to the bit, on one and two threads; its seeds are
/// those of its best genes ([`SeedGenerator::seeds`]); it stops when converged or at its budget;
/// and a warm start from its best genes begins there (its first report is at least as good).
#[test]
fn cmaes_runs_are_deterministic_and_start_warm() {
    use ikseed::{CmaesSpec, Optimizer};
    let scenario = Scenario::load(data().join("scenarios").join("front-grasp.toml")).unwrap();
    let spec = CmaesSpec { max_evaluations: 600, ..CmaesSpec::default() };
    let opts = GeneratorOptions { optimizer: Some(Optimizer::Cmaes(spec)), ..options() };
    let g = SeedGenerator::new(scenario.clone(), &opts, &|_| {}).unwrap();
    let on = |threads: usize| {
        let pool = ikseed::ga::rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| g.run(&mut |_, _| {}).unwrap())
    };
    let (a, b) = (on(1), on(2));
    assert_eq!(a.best, b.best);
    assert_eq!(
        a.history.iter().map(|f| f.to_bits()).collect::<Vec<_>>(),
        b.history.iter().map(|f| f.to_bits()).collect::<Vec<_>>()
    );
    assert!(a.evaluations <= 600, "{}", a.evaluations);
    // The coarse search comes first (half the budget at most), its values in the history's
    // first entries; the best is the fitness of the best genes at the full radius.
    assert!(a.ga.coarse_generations > 1 && a.ga.coarse_generations < a.history.len(), "{:?}", a.ga);
    assert_eq!(g.cmaes_config().coarse_evaluations, 300);
    // The coarse search is CMA-ES on the fitness at half the radius: the same values as such a
    // run on a scenario whose radius is half, to the bit.
    let mut narrow = scenario.clone();
    narrow.set_radius(0.5 * scenario.radius).unwrap();
    let narrow = SeedGenerator::new(narrow, &opts, &|_| {}).unwrap();
    let mut rough = g.cmaes_config();
    (rough.max_evaluations, rough.coarse_evaluations) = (rough.coarse_evaluations, 0);
    let rough = ikseed::ga::Cmaes::new(rough).unwrap().run_with_cutoff(
        || narrow.scratch(),
        |s, x, cutoff| narrow.fitness_above(x, s, cutoff),
        |_| std::ops::ControlFlow::Continue(()),
    );
    let bits = |h: &[f64]| h.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&rough.history), bits(&a.history[..a.ga.coarse_generations]));
    assert!(a.best.fitness > 0.0, "feasible seeds within 600 evaluations: {}", a.best.fitness);
    assert_eq!(a.best, g.seeds(&a.best.genes, &mut g.scratch()));
    // The warm start: its first point is the given genes.
    let mut warm = SeedGenerator::new(scenario.clone(), &opts, &|_| {}).unwrap();
    warm.set_warm_start(Some(a.best.genes.clone())).unwrap();
    let mut first = None;
    let w = warm
        .run_with_reports(&mut |r| {
            first.get_or_insert((r.generation, r.evaluations, r.best_fitness));
            std::ops::ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(first, Some((0, 1, a.best.fitness)));
    // The robust fitness searches coarse first too (the copies' IK starting from the states the
    // coarse listing chose), and its best is the robust fitness at the full radius.
    let robust = GeneratorOptions { fitness: Some(ikseed::FitnessKind::Robust), ..opts.clone() };
    let robust = SeedGenerator::new(scenario.clone(), &robust, &|_| {}).unwrap();
    assert_eq!(robust.cmaes_config().coarse_evaluations, 300);
    let r = robust.run(&mut |_, _| {}).unwrap();
    assert!(r.ga.coarse_generations > 1 && r.ga.coarse_generations < r.history.len(), "{:?}", r.ga);
    let full = robust.fitness(&r.best.genes, &mut robust.scratch());
    assert_eq!((r.best.fitness.to_bits(), r.best.fitness < a.best.fitness), (full.to_bits(), true));
    // Near the earlier best already: no coarse search.
    assert_eq!((warm.cmaes_config().coarse_evaluations, w.ga.coarse_generations), (0, 0));
    assert!(w.best.fitness >= a.best.fitness);
    assert!(warm.set_warm_start(Some(vec![0.0])).unwrap_err().to_string().contains("warm start has 1 genes"));
}

/// `[optimizer]` tables: CMA-ES settings are read and checked, and refused with the GA.
#[test]
fn optimizer_tables_are_checked() {
    use ikseed::Optimizer;
    let text = std::fs::read_to_string(data().join("scenarios/front-grasp.toml")).unwrap();
    let dir = data().join("scenarios");
    let with = |table: &str| {
        let t = text.replace("[ga]", &format!("[optimizer]\n{table}\n\n[ga]"));
        let p = std::env::temp_dir().join(format!("ikseed-optimizer-{}.toml", std::process::id()));
        std::fs::write(&p, t.replace("../robots/", &format!("{}/../robots/", dir.display()))).unwrap();
        let r = Scenario::load(&p);
        let _ = std::fs::remove_file(&p);
        r
    };
    match with("method = \"cmaes\"\npopulation = 16\nparents = 4\nsigma = 0.3").unwrap().optimizer {
        Optimizer::Cmaes(s) => assert_eq!((s.population, s.parents, s.sigma), (16, Some(4), 0.3)),
        o => panic!("{o:?}"),
    }
    assert_eq!(with("method = \"ga\"").unwrap().optimizer, Optimizer::Ga);
    match with("method = \"cmaes\"\ncoarse_radius = 0.25\ncoarse_evaluations = 400\nrefine_sigma = 0.05")
        .unwrap()
        .optimizer
    {
        Optimizer::Cmaes(s) => {
            assert_eq!((s.coarse_radius, s.coarse_evaluations, s.refine_sigma), (0.25, 400, 0.05));
            assert_eq!(s.config(vec![(0.0, 1.0)], 0).coarse_evaluations, 400);
        }
        o => panic!("{o:?}"),
    }
    // A share of 1 is the fitness itself: no coarse search.
    match with("method = \"cmaes\"\ncoarse_radius = 1.0").unwrap().optimizer {
        Optimizer::Cmaes(s) => assert_eq!(s.config(vec![(0.0, 1.0)], 0).coarse_evaluations, 0),
        o => panic!("{o:?}"),
    }
    for (table, expect) in [
        ("method = \"nelder-mead\"", "optimizer.method"),
        ("population = 16", "optimizer.population: is a CMA-ES setting"),
        ("method = \"cmaes\"\npopulation = 2", "population must be at least 4"),
        ("method = \"cmaes\"\nparents = 16", "parents must be at least 1 and below the population 16"),
        ("method = \"cmaes\"\nsigma = 2.0", "sigma0 must be in (0, 1]"),
        ("method = \"cmaes\"\nmax_evaluations = 100000000000", "optimizer.max_evaluations"),
        ("method = \"cmaes\"\npopsize = 3", "popsize"),
        ("method = \"cmaes\"\ninitial_samples = 2000000", "optimizer.initial_samples"),
        ("method = \"cmaes\"\ntol_x = -1.0", "tol_x"),
        ("method = \"cmaes\"\ncoarse_radius = 0.0", "optimizer.coarse_radius: must be a share"),
        ("method = \"cmaes\"\ncoarse_radius = 1.5", "optimizer.coarse_radius"),
        ("method = \"cmaes\"\ncoarse_evaluations = 5000", "optimizer.coarse_evaluations: 5000 leaves nothing"),
        ("method = \"cmaes\"\nrefine_sigma = 0.0", "refine_sigma must be in (0, 1]"),
        ("coarse_radius = 0.5", "optimizer.coarse_radius: is a CMA-ES setting"),
    ] {
        let e = with(table).unwrap_err().to_string();
        assert!(e.contains(expect), "{table}: {e}");
    }
}
