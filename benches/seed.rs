//! Seed-generator benchmarks: whole GA runs of the bundled front-grasp and pouring scenarios at
//! the paper's setting (50 solutions x 300 generations), map loading included (the maps are
//! opened from the cache inside the measured call), map building excluded (the cache is filled
//! before measuring). Two more runs show the trade-off of a smaller map radius: front grasp with
//! candidates within 7 mm and within 5 mm of the wrist centre instead of the paper's 1 cm (fewer
//! candidates per query; their best fitness is printed beside the 1 cm one; `ikseed seed
//! --radius` sets it for a user's run). And both scenarios with the robust fitness (`--fitness
//! robust`: the evaluation's local IK from every step's seed to six perturbed copies of its
//! targets), with the GA and with CMA-ES (`--optimizer cmaes`, until converged or its budget),
//! beside the paper's fitness in the same run. And the bundled dual-Panda's scenarios, whose arms
//! are pose maps (issue 25).

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed::{FitnessKind, GeneratorOptions, Optimizer, Scenario, SeedGenerator};
use ikseed_benches::data_dir;

fn options() -> GeneratorOptions {
    GeneratorOptions {
        cache_dir: Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-maps")),
        ..GeneratorOptions::default()
    }
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(data_dir().join("scenarios").join(name)).expect("scenario")
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("seed");
    g.sample_size(10).warm_up_time(Duration::from_millis(100)).measurement_time(Duration::from_secs(20));
    let robust = Some(FitnessKind::Robust);
    let cmaes = || Some(Optimizer::Cmaes(ikseed::CmaesSpec::default()));
    for (id, file, radius, fitness, optimizer) in [
        ("front_grasp_50x300", "front-grasp.toml", None, None, None),
        ("pouring_50x300", "pouring.toml", None, None, None),
        ("front_grasp_50x300_radius_7mm", "front-grasp.toml", Some(0.007), None, None),
        ("front_grasp_50x300_radius_5mm", "front-grasp.toml", Some(0.005), None, None),
        ("front_grasp_50x300_robust", "front-grasp.toml", None, robust, None),
        ("pouring_50x300_robust", "pouring.toml", None, robust, None),
        ("front_grasp_cmaes_robust", "front-grasp.toml", None, robust, cmaes()),
        ("pouring_cmaes_robust", "pouring.toml", None, robust, cmaes()),
        ("dual_panda_front_grasp_50x300", "dual-panda-front-grasp.toml", None, None, None),
        ("dual_panda_box_lift_50x300", "dual-panda-box-lift.toml", None, None, None),
    ] {
        let options = || GeneratorOptions { fitness, optimizer: optimizer.clone(), ..options() };
        let scenario = |file: &str| {
            let mut s = scenario(file);
            if let Some(r) = radius {
                s.set_radius(r).expect("radius");
            }
            s
        };
        // Fill the cache (map builds are excluded from the measurement).
        let warm = SeedGenerator::new(scenario(file), &options(), &|_| {}).expect("generator");
        let run = warm.run(&mut |_, _| {}).expect("run");
        eprintln!(
            "{id}: best fitness {:.4e} (the paper's {:.4e}) in generation {} ({} evaluations)",
            run.best.fitness, run.best.paper_fitness, run.best_generation, run.evaluations
        );
        g.bench_function(id, |b| {
            b.iter(|| {
                let generator = SeedGenerator::new(scenario(file), &options(), &|_| {}).expect("generator");
                generator.run(&mut |_, _| {}).expect("run")
            })
        });
    }
    g.finish();
}

/// The front grasp on three robots ikseed did not write (example-robot-data 6.0.0, unmodified
/// URDFs, `data/your-robot`): warm (maps and collision matrix cached, as the Seednoid's runs
/// above) and cold (a fresh cache every run: the map built and the collision matrix generated,
/// the first run a new user makes). Skipped, saying so, without the package.
fn your_robots(c: &mut Criterion) {
    let tmp = std::env::temp_dir().join(format!("ikseed-bench-your-robot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let Some(dir) = ikseed_benches::your_robot_dir(&tmp) else {
        eprintln!("skipped: example-robot-data not installed (docs/your-robot.md)");
        return;
    };
    let mut g = c.benchmark_group("seed");
    g.sample_size(10).warm_up_time(Duration::from_millis(100)).measurement_time(Duration::from_secs(20));
    for robot in ikseed_benches::YOUR_ROBOTS {
        let file = dir.join(robot).join("front-grasp.toml");
        let load = || Scenario::load(&file).expect("scenario");
        let warm = SeedGenerator::new(load(), &options(), &|_| {}).expect("generator");
        let run = warm.run(&mut |_, _| {}).expect("run");
        eprintln!("{robot}_front_grasp: best fitness {:.4e} in generation {}", run.best.fitness, run.best_generation);
        g.bench_function(format!("{robot}_front_grasp_50x300_warm"), |b| {
            b.iter(|| {
                let generator = SeedGenerator::new(load(), &options(), &|_| {}).expect("generator");
                generator.run(&mut |_, _| {}).expect("run")
            })
        });
        let cold = tmp.join("cold-cache");
        g.bench_function(format!("{robot}_front_grasp_50x300_cold"), |b| {
            b.iter(|| {
                let _ = std::fs::remove_dir_all(&cold);
                let options = GeneratorOptions { cache_dir: Some(cold.clone()), ..GeneratorOptions::default() };
                let generator = SeedGenerator::new(load(), &options, &|_| {}).expect("generator");
                generator.run(&mut |_, _| {}).expect("run")
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&tmp);
}

criterion_group!(seed, benches, your_robots, time_to_quality);
criterion_main!(seed);

/// The GA seeds of the time-to-quality comparison.
const TTQ_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// The share of the paper-setting GA's final fitness a method must reach.
const QUALITY: f64 = 0.995;

/// One run's best fitness against wall time (after setup): `(seconds, best, evaluations,
/// coarse)` at every generation or iteration, stopped at the first report of the real fitness
/// (not CMA-ES's coarse search) at `stop_at` or above.
fn trace(generator: &SeedGenerator, stop_at: Option<f64>) -> Trace {
    let t0 = Instant::now();
    let mut points = Vec::new();
    generator
        .run_with_reports(&mut |r| {
            points.push((t0.elapsed().as_secs_f64(), r.best_fitness, r.evaluations, r.coarse));
            if stop_at.is_some_and(|t| !r.coarse && r.best_fitness >= t) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .expect("run");
    points
}

/// The generator of `scenario` with GA seed `seed`, the optimiser and the warm start given.
fn generator_for(scenario: &Scenario, seed: u64, optimizer: Optimizer, warm: Option<Vec<f64>>) -> SeedGenerator {
    let options = GeneratorOptions { rng_seed: Some(seed), optimizer: Some(optimizer), ..options() };
    let mut g = SeedGenerator::new(scenario.clone(), &options, &|_| {}).expect("generator");
    g.set_warm_start(warm).expect("warm start");
    g
}

/// Benchmarks `run(seed)` once per sample (it returns the time it measured: the run, not the
/// setup before it), the samples taking the seeds in turn (ten samples: each seed twice, so the
/// median is the median seed's).
fn bench_over_seeds(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: &str,
    run: &dyn Fn(u64) -> Duration,
) {
    let turn = std::cell::Cell::new(0usize);
    g.bench_function(id, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let seed = TTQ_SEEDS[turn.get() % TTQ_SEEDS.len()];
                turn.set(turn.get() + 1);
                total += run(seed);
            }
            total
        })
    });
}

/// The wall time of a run of `generator` (stopped at `stop_at`), its setup done before.
fn timed(generator: SeedGenerator, stop_at: Option<f64>) -> Duration {
    let t0 = Instant::now();
    trace(&generator, stop_at);
    t0.elapsed()
}

/// Time to quality (issue #28): for the bundled front grasp and pouring and the held-out robots'
/// front grasps, the wall time (setup excluded) at which CMA-ES first reaches 99.5% of the
/// paper-setting GA's final fitness of the same seed, beside that GA's whole run, over GA seeds
/// 1-5; and a warm start after the front grasp's targets moved 2 cm sideways, from the original
/// scenario's best genes, beside the GA's whole run on the moved scenario; and CMA-ES's whole run
/// with the robust fitness on front grasp and pouring, beside the same GA. Writes the best
/// fitness against wall time of seed 1 to `docs/pictures/time-to-quality.svg`.
fn time_to_quality(c: &mut Criterion) {
    // Its references take minutes and it rewrites a picture of the docs: a filter that cannot
    // match its ids (`-- 'seed/front_grasp_50x300'`) skips it whole.
    let filters: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if !filters.is_empty() && filters.iter().all(|f| !f.contains("ttq") && !"seed/ttq_".starts_with(f.as_str())) {
        eprintln!("time to quality: skipped, the filter {filters:?} names none of its benchmarks");
        return;
    }
    let mut g = c.benchmark_group("seed");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_millis(10))
        .sampling_mode(criterion::SamplingMode::Flat);
    let tmp = std::env::temp_dir().join(format!("ikseed-bench-ttq-{}", std::process::id()));
    let mut cases: Vec<(String, Scenario)> =
        vec![("front_grasp".into(), scenario("front-grasp.toml")), ("pouring".into(), scenario("pouring.toml"))];
    match ikseed_benches::your_robot_dir(&tmp) {
        Some(dir) => {
            for robot in ["pr2", "talos", "tiago"] {
                let s = Scenario::load(dir.join(robot).join("front-grasp.toml")).expect("scenario");
                cases.push((format!("{robot}_front_grasp"), s));
            }
        }
        None => eprintln!("skipped the held-out robots: example-robot-data not installed (docs/your-robot.md)"),
    }
    let cmaes = || Optimizer::Cmaes(ikseed::CmaesSpec::default());
    // CMA-ES on the real fitness only (no coarse search): what the coarse search gains.
    let fine_only = || Optimizer::Cmaes(ikseed::CmaesSpec { coarse_radius: 1.0, ..ikseed::CmaesSpec::default() });
    let mut plots = Vec::new();
    for (id, sc) in &cases {
        // The references: the GA's final fitness per seed, and both methods' traces.
        let mut finals = Vec::new();
        for &seed in &TTQ_SEEDS {
            let ga = trace(&generator_for(sc, seed, Optimizer::Ga, None), None);
            let cm = trace(&generator_for(sc, seed, cmaes(), None), None);
            let target = QUALITY * ga.last().expect("a report").1;
            let reached = cm.iter().find(|p| !p.3 && p.1 >= target);
            eprintln!(
                "{id} seed {seed}: GA {:.4e} in {:.2} s; CMA-ES {:.4e} in {:.2} s ({} evaluations), {}",
                ga.last().unwrap().1,
                ga.last().unwrap().0,
                cm.last().unwrap().1,
                cm.last().unwrap().0,
                cm.last().unwrap().2,
                match reached {
                    Some(p) => format!("99.5% at {:.3} s ({} evaluations)", p.0, p.2),
                    None => "never reached 99.5%".into(),
                }
            );
            finals.push(ga.last().unwrap().1);
            if seed == 1 && (id == "front_grasp" || id == "pouring") {
                plots.push((id.replace('_', " "), ga, cm));
            }
        }
        bench_over_seeds(&mut g, &format!("ttq_{id}_ga_whole_run"), &|seed| {
            timed(generator_for(sc, seed, Optimizer::Ga, None), None)
        });
        let finals = &finals;
        bench_over_seeds(&mut g, &format!("ttq_{id}_cmaes_to_99.5"), &|seed| {
            let i = TTQ_SEEDS.iter().position(|&s| s == seed).unwrap();
            timed(generator_for(sc, seed, cmaes(), None), Some(QUALITY * finals[i]))
        });
        // The whole CMA-ES run, until converged: what an online caller waits for.
        bench_over_seeds(&mut g, &format!("ttq_{id}_cmaes_whole_run"), &|seed| {
            timed(generator_for(sc, seed, cmaes(), None), None)
        });
        if id == "front_grasp" || id == "pouring" {
            bench_over_seeds(&mut g, &format!("ttq_{id}_cmaes_fine_only_to_99.5"), &|seed| {
                let i = TTQ_SEEDS.iter().position(|&s| s == seed).unwrap();
                timed(generator_for(sc, seed, fine_only(), None), Some(QUALITY * finals[i]))
            });
            // CMA-ES maximising the robust fitness, its whole run: the seeds that succeed most
            // often (docs/results.md), beside the paper's GA and fitness.
            let mut robust = sc.clone();
            robust.fitness.kind = FitnessKind::Robust;
            bench_over_seeds(&mut g, &format!("ttq_{id}_cmaes_robust_whole_run"), &|seed| {
                timed(generator_for(&robust, seed, cmaes(), None), None)
            });
        }
    }
    // The warm start: every front-grasp target 2 cm to the left.
    let original = &cases[0].1;
    let mut moved = original.clone();
    for step in &mut moved.steps {
        for t in &mut step.targets {
            t.xyz[1] += 0.02;
        }
    }
    let mut warm = Vec::new();
    for &seed in &TTQ_SEEDS {
        let best = generator_for(original, seed, Optimizer::Ga, None).run(&mut |_, _| {}).expect("run").best.genes;
        let fin = trace(&generator_for(&moved, seed, Optimizer::Ga, None), None).last().unwrap().1;
        let w = trace(&generator_for(&moved, seed, cmaes(), Some(best.clone())), None);
        let reached = w.iter().find(|p| !p.3 && p.1 >= QUALITY * fin);
        eprintln!(
            "front_grasp moved 2 cm, seed {seed}: GA {fin:.4e}; warm CMA-ES {:.4e} ({} evaluations), {}",
            w.last().unwrap().1,
            w.last().unwrap().2,
            match reached {
                Some(p) => format!("99.5% at {:.3} s ({} evaluations)", p.0, p.2),
                None => "never reached 99.5%".into(),
            }
        );
        warm.push((best, fin));
    }
    bench_over_seeds(&mut g, "ttq_front_grasp_moved_2cm_ga_whole_run", &|seed| {
        timed(generator_for(&moved, seed, Optimizer::Ga, None), None)
    });
    let warm = &warm;
    bench_over_seeds(&mut g, "ttq_front_grasp_moved_2cm_warm_cmaes_to_99.5", &|seed| {
        let i = TTQ_SEEDS.iter().position(|&s| s == seed).unwrap();
        timed(generator_for(&moved, seed, cmaes(), Some(warm[i].0.clone())), Some(QUALITY * warm[i].1))
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&tmp);
    let svg = ttq_svg(&plots);
    let out = data_dir().join("../docs/pictures/time-to-quality.svg");
    std::fs::write(&out, svg).expect("write the plot");
    eprintln!("wrote {}", out.display());
}

/// Best fitness against wall time, one panel per scenario, the GA and CMA-ES in each.
/// `(seconds, best fitness, evaluations, coarse)` at every report of a run (`coarse`: a value of
/// CMA-ES's coarse search, a lower fitness).
type Trace = Vec<(f64, f64, usize, bool)>;

fn ttq_svg(plots: &[(String, Trace, Trace)]) -> String {
    use std::fmt::Write;
    let (w, h, pad) = (420.0, 260.0, 48.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"11\">\n",
        w * plots.len() as f64
    );
    for (k, (name, ga, cm)) in plots.iter().enumerate() {
        let x0 = k as f64 * w;
        let tmax = ga.iter().chain(cm).map(|p| p.0).fold(0.0f64, f64::max).max(1e-3);
        let fmax = ga.iter().chain(cm).map(|p| p.1).fold(f64::MIN_POSITIVE, f64::max);
        // The top tenth of the fitness range, where the methods differ.
        let fmin = 0.9 * fmax;
        let px = |t: f64| x0 + pad + (w - 1.5 * pad) * t / tmax;
        let py = |f: f64| h - pad - (h - 1.6 * pad) * ((f.max(fmin) - fmin) / (fmax - fmin));
        let _ = writeln!(s, "<text x=\"{}\" y=\"16\" font-weight=\"bold\">{name}, GA seed 1</text>", x0 + pad);
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>",
            x0 + pad,
            py(fmax),
            w - 1.5 * pad,
            py(fmin) - py(fmax)
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">wall time (s), setup excluded; 0 to {tmax:.2}</text>",
            x0 + w / 2.0,
            h - 12.0
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{fmax:.3e}</text>",
            x0 + pad - 2.0,
            py(fmax) + 4.0
        );
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{fmin:.3e}</text>", x0 + pad - 2.0, py(fmin));
        let y995 = py(0.995 * ga.last().map_or(0.0, |p| p.1));
        let _ = writeln!(
            s,
            "<line x1=\"{}\" x2=\"{}\" y1=\"{y995:.1}\" y2=\"{y995:.1}\" stroke=\"#888\" stroke-dasharray=\"4 3\"/><text x=\"{}\" y=\"{}\" fill=\"#555\">99.5% of the GA's final</text>",
            x0 + pad,
            x0 + w - 0.5 * pad,
            x0 + pad + 4.0,
            y995 + 13.0
        );
        // CMA-ES's coarse search (its values are a lower fitness) dotted, then its refinement.
        let coarse: Trace = cm.iter().copied().filter(|p| p.3).collect();
        let fine: Trace = cm.iter().copied().filter(|p| !p.3).collect();
        if !coarse.is_empty() {
            let pts: Vec<String> = coarse.iter().map(|p| format!("{:.1},{:.1}", px(p.0), py(p.1))).collect();
            let _ = writeln!(
                s,
                "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1.5\" stroke-dasharray=\"2 2\" points=\"{}\"/><text x=\"{}\" y=\"{}\" fill=\"#1f77b4\">CMA-ES coarse search (half the radius; a lower fitness), dotted</text>",
                pts.join(" "),
                x0 + pad + 4.0,
                py(fmin) - 44.0
            );
        }
        for (trace, color, label, dy) in
            [(ga, "#d62728", "GA (paper setting)", 0.0), (&fine, "#1f77b4", "CMA-ES", 14.0)]
        {
            let pts: Vec<String> = trace.iter().map(|p| format!("{:.1},{:.1}", px(p.0), py(p.1))).collect();
            let _ = writeln!(
                s,
                "<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"1.5\" points=\"{}\"/>",
                pts.join(" ")
            );
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{}\" fill=\"{color}\">{label}: {} evaluations, {:.2} s</text>",
                x0 + pad + 90.0,
                py(fmin) - 22.0 + dy,
                trace.last().map_or(0, |p| p.2),
                trace.last().map_or(0.0, |p| p.0)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}
