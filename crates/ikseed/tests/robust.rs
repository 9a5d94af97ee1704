//! The robust fitness (`[fitness] kind = "robust"`) and per-target weights: the fitness equals
//! the exhaustive search and an independent recomputation (the evaluation's local IK from each
//! step's seed to every perturbed copy and fractions of it, the goodness at the solution, the
//! reach margin), never exceeds the paper's
//! fitness, stays exact above the GA's cutoffs with and without the candidate-list cache, and
//! gives the same run on any thread count; a weight scales its target's goodness in the minimum.

use std::path::PathBuf;

use ikseed::goodness::GoodnessEvaluator;
use ikseed::ik::{IkConfig, IkSolver, IkTip, Target};
use ikseed::kinematics::glam::{DAffine3, DQuat, DVec3};
use ikseed::kinematics::{Chain, VarSubset};
use ikseed::scenario::TargetFrame;
use ikseed::{FitnessKind, GeneratorOptions, Scenario, SeedGenerator};
use rand::{Rng, SeedableRng};

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

fn options() -> GeneratorOptions {
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ikseed-maps");
    GeneratorOptions { cache_dir: Some(cache), ..GeneratorOptions::default() }
}

fn robust() -> GeneratorOptions {
    GeneratorOptions { fitness: Some(FitnessKind::Robust), ..options() }
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(data().join("scenarios").join(name)).unwrap()
}

/// Genes near `best` (each within 2% of its range), and every fourth one uniform.
fn genes_near(g: &SeedGenerator, best: &[f64], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            g.genes()
                .iter()
                .zip(best)
                .map(|(slot, x)| {
                    if i % 4 == 0 {
                        return rng.random_range(slot.range.0..=slot.range.1);
                    }
                    let w = 0.02 * (slot.range.1 - slot.range.0);
                    (x + rng.random_range(-w..=w)).clamp(slot.range.0, slot.range.1)
                })
                .collect()
        })
        .collect()
}

/// The robust fitness recomputed from the public API alone: for every seeded step, local IK
/// over its online variables (100 iterations, no restarts, as the evaluation's local mode) from
/// the seed to each face copy of its targets at 1.5 times the perturbation, and at 3/4, 1/2 and
/// 1/4 of that when it fails or a target's goodness at the solution is 0 (a joint at its limit);
/// the smallest such fraction over the copies is the margin. With the full margin, the minimum of
/// the paper's fitness and of every weighted goodness at the full copies' solutions; else the
/// short-margin tier: `-(4 - m) W + W paper / (1 + paper)` with `W = 0.001 / 4`.
fn reference_robust(g: &SeedGenerator, seeds: &ikseed::Seeds) -> f64 {
    let sc = g.scenario();
    let model = g.model();
    let arms = ikseed::reach::ArmsFile::read(&sc.arms).unwrap();
    let p = sc.perturbation.as_ref().unwrap();
    let mut value = seeds.paper_fitness;
    let mut margin = 4;
    for outcome in &seeds.steps {
        let spec = &sc.steps[outcome.step];
        let q = outcome.state.as_ref().unwrap();
        let mut online = Vec::new();
        for entry in &spec.online {
            match entry.strip_prefix("arm:") {
                Some(a) => online.extend(
                    ikseed::reach::Arm::new(model, arms.arm(a).unwrap()).unwrap().state_variables().iter().copied(),
                ),
                None => online.push(model.variable_id(entry).unwrap()),
            }
        }
        online.sort();
        online.dedup();
        let mut tips = Vec::new();
        let mut evaluators = Vec::new();
        let mut poses = Vec::new();
        for t in &spec.targets {
            let arm = ikseed::reach::Arm::new(model, arms.arm(&t.arm).unwrap()).unwrap();
            let tip = match t.frame {
                TargetFrame::Hand => arm.hand_link(),
                TargetFrame::Grasp => arm.grasp_link().unwrap(),
            };
            let chain = Chain::from_root(model, tip).unwrap();
            let cols: Vec<_> = online.iter().copied().filter(|v| chain.variables().contains(v)).collect();
            evaluators.push((
                GoodnessEvaluator::new(model, sc.measure, vec![(chain.clone(), VarSubset::new(model, &cols).unwrap())])
                    .unwrap(),
                t.weight,
            ));
            tips.push(IkTip::new(chain));
            poses.push(DAffine3::from_rotation_translation(
                DQuat::from_xyzw(t.quat[0], t.quat[1], t.quat[2], t.quat[3]),
                DVec3::from_array(t.xyz),
            ));
        }
        let config = IkConfig { max_iterations: 100, restarts: false, ..IkConfig::default() };
        let solver = IkSolver::new(model, tips, VarSubset::new(model, &online).unwrap(), config).unwrap();
        let mut ws = solver.workspace();
        let mut out = vec![0.0; q.len()];
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let mut reached = 0;
                for level in (1..=4).rev() {
                    let mut d = DVec3::ZERO;
                    d[axis] = sign * 1.5 * p.position * level as f64 / 4.0;
                    let targets: Vec<Target> = poses
                        .iter()
                        .map(|pose| {
                            let mut moved = *pose;
                            moved.translation += d;
                            Target::Pose(moved)
                        })
                        .collect();
                    if !solver.solve_stream(q, &targets, 0, &mut ws, &mut out).unwrap().converged() {
                        continue;
                    }
                    let v = evaluators
                        .iter()
                        .map(|(e, w)| w * e.evaluate(&out, &mut e.workspace()).unwrap())
                        .fold(f64::INFINITY, f64::min);
                    if v > 0.0 {
                        reached = level;
                        if level == 4 {
                            value = value.min(v);
                        }
                        break;
                    }
                }
                margin = margin.min(reached);
            }
        }
    }
    if margin == 4 {
        value
    } else {
        let w = 0.001 / 4.0;
        let paper = seeds.paper_fitness;
        -((4 - margin) as f64) * w + w * paper / (1.0 + paper)
    }
}

/// Front grasp: the robust fitness equals the exhaustive search, to the bit, and the reference
/// recomputation (to rounding: its goodness chains start at the root); it never exceeds the
/// paper's fitness; above a cutoff it is exact, below it is below, with and without the cache.
#[test]
fn robust_fitness_is_exact_and_below_the_paper_fitness() {
    let g = SeedGenerator::new(scenario("front-grasp.toml"), &robust(), &|_| {}).unwrap();
    assert_eq!(g.fitness_kind(), FitnessKind::Robust);
    assert_eq!(g.num_copies(), 12, "six faces for each of the two seeded steps");
    let uncached = SeedGenerator::new(
        scenario("front-grasp.toml"),
        &GeneratorOptions { candidate_cache_mib: Some(0), ..robust() },
        &|_| {},
    )
    .unwrap();
    // The paper-fitness generator with the checks compiled scores both kinds alike.
    let both = SeedGenerator::new(
        scenario("front-grasp.toml"),
        &GeneratorOptions { robust_copies: true, ..options() },
        &|_| {},
    )
    .unwrap();
    let paper_only = SeedGenerator::new(scenario("front-grasp.toml"), &options(), &|_| {}).unwrap();
    // Genes whose copies are all reached at their full offset (a fixture input, from a robust
    // run of GA seed 2), so that genes near them have the full margin and short ones.
    let best = [
        0.16854272862939101,
        1.1088119191818242,
        0.06229417006143256,
        0.33054662627098497,
        0.08548529048622201,
        0.26698681943435026,
    ];
    let (mut s, mut su, mut sb, mut sp) = (g.scratch(), uncached.scratch(), both.scratch(), paper_only.scratch());
    let (mut positive, mut short, mut checked) = (0, 0, 0);
    for genes in genes_near(&g, &best, 60, 5) {
        let f = g.fitness(&genes, &mut s);
        let seeds = g.seeds(&genes, &mut s);
        assert_eq!(f.to_bits(), seeds.fitness.to_bits(), "{genes:?}");
        let paper = paper_only.fitness(&genes, &mut sp);
        assert_eq!(seeds.paper_fitness.to_bits(), paper.to_bits(), "{genes:?}");
        assert!(f <= paper, "robust {f:e} above the paper's {paper:e}: {genes:?}");
        assert_eq!(g.fitness_of(FitnessKind::Paper, &genes, &mut s), Some(paper));
        assert_eq!(both.fitness_of(FitnessKind::Robust, &genes, &mut sb).map(f64::to_bits), Some(f.to_bits()));
        assert_eq!(both.fitness(&genes, &mut sb).to_bits(), paper.to_bits(), "the run's kind stays the paper's");
        assert_eq!(paper_only.fitness_of(FitnessKind::Robust, &genes, &mut sp), None);
        if paper > 0.0 {
            let r = reference_robust(&g, &seeds);
            checked += 1;
            assert!((r - f).abs() <= 1e-9 * r.abs().max(1e-9), "robust {f:e}, reference {r:e}: {genes:?}");
            if f < 0.0 {
                short += 1;
                assert!((-1e-3..0.0).contains(&f), "a short margin: {f:e} should be in [-1e-3, 0)");
            }
        } else {
            assert!(f < -1e-3, "a target without a candidate ranks below every short margin: {f:e}");
        }
        positive += usize::from(f > 0.0);
        let mut cutoffs = [f, 0.5 * f, 1.01 * f + 1e-9, 1e-7, 1e-5, 0.0, -1.0];
        cutoffs.sort_by(|a, b| b.total_cmp(a));
        for (o, scratch, what) in [(&g, &mut s, "cached"), (&uncached, &mut su, "no cache")] {
            for &cutoff in &cutoffs {
                let cut = o.fitness_above(&genes, scratch, cutoff);
                if f >= cutoff {
                    assert_eq!(cut.to_bits(), f.to_bits(), "{what}: cutoff {cutoff:e}, {genes:?}");
                } else {
                    assert!(cut < cutoff, "{what}: {cut:e} not below the cutoff {cutoff:e} (fitness {f:e})");
                }
            }
        }
    }
    assert!(
        positive >= 5 && short >= 5 && checked >= 20,
        "{positive} positive, {short} short, {checked} recomputed of 60"
    );
}

/// A robust GA run is the same on 1 and 2 threads, without the candidate-list cache, and as the
/// exact-fitness run (no cutoff); its best seeds' paper fitness is recorded beside.
#[test]
fn robust_runs_are_deterministic() {
    let opts = GeneratorOptions { generations: Some(12), ..robust() };
    let g = SeedGenerator::new(scenario("front-grasp.toml"), &opts, &|_| {}).unwrap();
    let run_on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| g.run(&mut |_, _| {}).unwrap())
    };
    let (a, b) = (run_on(1), run_on(2));
    assert_eq!(a.ga, b.ga);
    assert_eq!(a.best, b.best);
    let uncached = GeneratorOptions { candidate_cache_mib: Some(0), ..opts.clone() };
    let plain =
        SeedGenerator::new(scenario("front-grasp.toml"), &uncached, &|_| {}).unwrap().run(&mut |_, _| {}).unwrap();
    assert_eq!(plain.ga, a.ga, "the candidate-list cache changed the run");
    let exact = ikseed::ga::Ga::new(g.ga_config()).unwrap().run_with_scratch(|| g.scratch(), |s, x| g.fitness(x, s));
    assert_eq!(a.ga, exact, "the cutoff changed the run");
    assert!(a.best.fitness <= a.best.paper_fitness);
    let mut s = g.scratch();
    let paper = SeedGenerator::new(scenario("front-grasp.toml"), &options(), &|_| {}).unwrap();
    assert_eq!(paper.fitness(&a.best.genes, &mut paper.scratch()).to_bits(), a.best.paper_fitness.to_bits());
    assert_eq!(g.seeds(&a.best.genes, &mut s), a.best);
}

/// The bundled scenario `name` with `weight = w` on the first target of arm `arm` (written to a
/// temporary folder, its robot paths made absolute).
fn weighted(name: &str, arm: &str, w: f64) -> Scenario {
    let text = std::fs::read_to_string(data().join("scenarios").join(name)).unwrap();
    let needle = format!("arm = \"{arm}\"\n");
    assert!(text.contains(&needle), "{name} has targets for {arm}");
    let robots = format!("\"{}/", data().join("robots").display());
    let text = text.replacen(&needle, &format!("arm = \"{arm}\"\nweight = {w}\n"), 1).replace("\"../robots/", &robots);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(name);
    std::fs::write(&file, text).unwrap();
    Scenario::load(&file).unwrap()
}

/// The best genes of `ikseed seed` on front grasp (GA seed 1), a fixture input.
const FRONT_GRASP_BEST: [f64; 6] = [
    0.26385166562732776,
    1.1458381507962825,
    -0.29136022920795734,
    0.25965853480393153,
    0.24080743404344512,
    0.29904884787509334,
];

/// A weight scales its target's goodness in the minimum, in the single search and in the joint
/// choice of a two-handed step (pouring), exactly above every cutoff; a weight of 1 changes
/// nothing.
#[test]
fn weights_scale_their_targets() {
    let cases: [(&str, &str, f64, Vec<f64>); 4] = [
        ("front-grasp.toml", "right", 0.5, FRONT_GRASP_BEST.to_vec()),
        ("front-grasp.toml", "right", 2.0, FRONT_GRASP_BEST.to_vec()),
        (
            "pouring.toml",
            "left",
            3.0,
            vec![
                0.1894877169953657,
                0.00511131668471887,
                -0.03903268858090814,
                0.07772879862605353,
                0.20447024965913577,
            ],
        ),
        ("front-grasp.toml", "right", 1.0, FRONT_GRASP_BEST.to_vec()),
    ];
    for (name, arm, w, centre) in cases {
        let g = SeedGenerator::new(weighted(name, arm, w), &options(), &|_| {}).unwrap();
        let plain = SeedGenerator::new(scenario(name), &options(), &|_| {}).unwrap();
        let (mut s, mut sp) = (g.scratch(), plain.scratch());
        let (mut feasible, mut corners) = (0, 0);
        for genes in genes_near(&g, &centre, 40, 9) {
            let seeds = g.seeds(&genes, &mut s);
            let f = g.fitness(&genes, &mut s);
            if f.to_bits() != seeds.fitness.to_bits() {
                // The corner documented at `SeedGenerator::fitness`: the exhaustive search tries
                // the 48 best candidates of a target, the pruned one every candidate above the
                // minimum so far; when the 48 best collide, only the pruned one finds a seed.
                assert!(f > 0.0 && seeds.steps.iter().any(|st| st.state.is_none()), "{name} w {w}: {genes:?}");
                corners += 1;
                continue;
            }
            let unweighted = plain.seeds(&genes, &mut sp);
            if w == 1.0 {
                assert_eq!(seeds, unweighted, "{name}: weight 1 is no weight");
            }
            if f > 0.0 {
                feasible += 1;
                // The minimum over the targets of weight times goodness (of the weighted
                // scenario's choice, which may differ from the unweighted one's in a two-handed
                // step where the weights trade one hand against the other).
                let sc = g.scenario();
                let want = seeds
                    .steps
                    .iter()
                    .flat_map(|st| st.goodness.iter().zip(&sc.steps[st.step].targets).map(|(x, t)| t.weight * x))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(want.to_bits(), f.to_bits(), "{name} w {w}: {genes:?}");
                for cutoff in [f, 0.5 * f, 1.01 * f + 1e-9, 1e-6] {
                    let cut = g.fitness_above(&genes, &mut s, cutoff);
                    if f >= cutoff {
                        assert_eq!(cut.to_bits(), f.to_bits(), "{name} w {w}: cutoff {cutoff:e}");
                    } else {
                        assert!(cut < cutoff, "{name} w {w}: {cut:e} not below {cutoff:e}");
                    }
                }
            } else {
                assert_eq!(f.to_bits(), unweighted.fitness.to_bits(), "feasibility does not depend on weights");
            }
        }
        assert!(feasible >= 5, "{name} w {w}: only {feasible} feasible genes");
        assert!(corners <= 4, "{name} w {w}: {corners} genes in the 48-candidate corner");
    }
}
