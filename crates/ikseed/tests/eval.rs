//! The evaluation: a small run in the test suite, the paper's step rule, determinism across
//! thread counts, and the baselines.

use std::path::PathBuf;

use ikseed::eval::{Evaluator, IkMode, baseline, seed_set};
use ikseed::{GeneratorOptions, Scenario, SeedGenerator};

fn generator(generations: usize) -> SeedGenerator {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data");
    let scenario = Scenario::load(data.join("scenarios/front-grasp.toml")).unwrap();
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ikseed-maps");
    let options =
        GeneratorOptions { cache_dir: Some(cache), generations: Some(generations), ..GeneratorOptions::default() };
    SeedGenerator::new(scenario, &options, &|_| {}).unwrap()
}

#[test]
fn a_small_evaluation_obeys_the_step_rule_and_is_deterministic() {
    let g = generator(15);
    let run = g.run(&mut |_, _| {}).unwrap();
    assert!(run.best.fitness > 0.0);
    let mut seeds = vec![seed_set(&g, "best", &run.best)];
    seeds.push(baseline(&g, "mid", 1).expect("mid baseline"));
    seeds.push(baseline(&g, "random", 1).expect("random baseline"));
    let mode = IkMode::Local { max_iterations: 100 };
    let ev = Evaluator::new(&g, mode, 1).unwrap();
    let report = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| ev.run(&seeds, 60, 5, mode).unwrap())
    };
    let (a, b) = (report(1), report(2));
    assert_eq!(a, b, "the same report on 1 and 2 threads");
    assert_eq!(a, report(2), "and on a second run");
    for s in &a.seeds {
        // Step rule: a later step is attempted exactly when the one before succeeded.
        assert_eq!(s.steps[0].attempts, 60, "{}", s.name);
        assert_eq!(s.steps[1].attempts, s.steps[0].successes, "{}", s.name);
        assert_eq!(s.trajectories.successes, s.steps[1].successes, "{}", s.name);
        assert_eq!(s.trajectories.attempts, 60);
        assert_eq!(s.total.attempts, s.steps.iter().map(|t| t.attempts).sum::<u64>());
        assert_eq!(s.total.successes, s.steps.iter().map(|t| t.successes).sum::<u64>());
        let (lo, hi) = s.trajectories.wilson95();
        assert!(lo <= s.trajectories.rate() && s.trajectories.rate() <= hi);
    }
    // The generated seed beats a random robot state by far (the paper's claim, coarsely).
    let best = a.seeds[0].trajectories.rate();
    let random = a.seeds[2].trajectories.rate();
    assert!(best >= 0.8 && best > random + 0.3, "best {best} vs random {random}");
    // Another perturbation seed gives other trials (the mid-range seed succeeds about half the
    // time, so its tallies move).
    let c = ev.run(&seeds[1..2], 60, 6, mode).unwrap();
    assert_ne!(c.seeds[0].steps, a.seeds[1].steps, "different perturbations, different outcomes");
}

#[test]
fn without_perturbation_the_seed_solves_its_own_targets() {
    // The front-grasp seeds put the wrist centre within 1 cm of the target and the orientation
    // exactly: a local solve converges from there (to the IK layer's 1e-5 tolerance).
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data");
    let text = std::fs::read_to_string(data.join("scenarios/front-grasp.toml")).unwrap();
    let text = text.replace("position = 0.07\nrotation_deg = 5.0", "position = 0.0\nrotation_deg = 0.0");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("still.toml");
    std::fs::write(&p, text.replace("../robots/", &format!("{}/", data.join("robots").display()))).unwrap();
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ikseed-maps");
    let options = GeneratorOptions { cache_dir: Some(cache), generations: Some(15), ..GeneratorOptions::default() };
    let g = SeedGenerator::new(Scenario::load(&p).unwrap(), &options, &|_| {}).unwrap();
    let run = g.run(&mut |_, _| {}).unwrap();
    let mode = IkMode::Local { max_iterations: 100 };
    let r = Evaluator::new(&g, mode, 1).unwrap().run(&[seed_set(&g, "best", &run.best)], 5, 1, mode).unwrap();
    assert_eq!(r.seeds[0].trajectories.successes, 5, "{:?}", r.seeds[0]);
}

/// A robot whose arm has continuous joints (PR2's forearm and wrist rolls are): every baseline is
/// made with finite values in [-pi, pi] (0 for `mid`), the map samples the continuous arm joint
/// over one turn, and every baseline is evaluated. Before, `random` drew from an infinite range
/// (a panic) and `mid` was NaN (a silent 0% row).
#[test]
fn continuous_arm_joints_get_finite_baselines_and_are_evaluated() {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data");
    let dir = tempfile::tempdir().unwrap();
    let urdf = std::fs::read_to_string(data.join("robots/seednoid/seednoid.urdf")).unwrap();
    let mut edited = urdf.clone();
    for joint in ["r_shoulder_y_joint", "r_wrist_y_joint"] {
        let from = format!("<joint name=\"{joint}\" type=\"revolute\">");
        assert!(edited.contains(&from), "{joint}");
        edited = edited.replacen(&from, &format!("<joint name=\"{joint}\" type=\"continuous\">"), 1);
    }
    std::fs::write(dir.path().join("seednoid.urdf"), edited).unwrap();
    std::fs::copy(data.join("robots/seednoid/arms.toml"), dir.path().join("arms.toml")).unwrap();
    let text = std::fs::read_to_string(data.join("scenarios/front-grasp.toml")).unwrap();
    let text = text.replace("../robots/seednoid/", "").replace("step_deg = 2.0", "step_deg = 10.0");
    let p = dir.path().join("continuous.toml");
    std::fs::write(&p, text).unwrap();
    let options = GeneratorOptions {
        cache_dir: Some(dir.path().join("cache")),
        generations: Some(3),
        ..GeneratorOptions::default()
    };
    let g = SeedGenerator::new(Scenario::load(&p).unwrap(), &options, &|_| {}).unwrap();
    let model = g.model();
    let continuous: Vec<usize> =
        ["r_shoulder_y_joint", "r_wrist_y_joint"].iter().map(|n| model.variable_id(n).unwrap().index()).collect();
    assert!(continuous.iter().all(|&i| model.variables()[i].is_unbounded()));
    let run = g.run(&mut |_, _| {}).unwrap();
    let mut seeds = vec![seed_set(&g, "best", &run.best)];
    // (`zero` is refused here: 0 is outside the lifter gene's range; it says so.)
    assert!(baseline(&g, "zero", 3).unwrap_err().contains("ankle_joint"));
    for kind in ["random", "mid"] {
        let b = baseline(&g, kind, 3).unwrap_or_else(|e| panic!("{kind}: {e}"));
        for q in b.states.iter().flatten() {
            assert!(q.iter().all(|x| x.is_finite()), "{kind}: {q:?}");
            for &i in &continuous {
                let x = q[i];
                assert!((-std::f64::consts::PI..=std::f64::consts::PI).contains(&x), "{kind}: {x}");
                if kind == "mid" {
                    assert_eq!(x, 0.0);
                }
            }
        }
        seeds.push(b);
    }
    let mode = IkMode::Local { max_iterations: 100 };
    let report = Evaluator::new(&g, mode, 1).unwrap().run(&seeds, 8, 1, mode).unwrap();
    assert_eq!(report.seeds.len(), 3);
    assert!(report.seeds.iter().all(|s| s.trajectories.attempts == 8));
    // A seed with a value that is not finite is an error naming it, not a row of failures.
    let mut bad = seeds[2].clone();
    bad.name = "broken".into();
    bad.states.iter_mut().flatten().next().unwrap()[continuous[0]] = f64::NAN;
    let e = Evaluator::new(&g, mode, 1).unwrap().run(&[bad], 8, 1, mode).unwrap_err().to_string();
    assert!(e.contains("seed 'broken'") && e.contains("r_shoulder_y_joint") && e.contains("NaN"), "{e}");
}
