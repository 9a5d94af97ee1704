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
        pool.install(|| ev.run(&seeds, 60, 5, mode))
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
    let c = ev.run(&seeds[1..2], 60, 6, mode);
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
    let r = Evaluator::new(&g, mode, 1).unwrap().run(&[seed_set(&g, "best", &run.best)], 5, 1, mode);
    assert_eq!(r.seeds[0].trajectories.successes, 5, "{:?}", r.seeds[0]);
}
