//! Seed-generator benchmarks: whole GA runs of the bundled front-grasp and pouring scenarios at
//! the paper's setting (50 solutions x 300 generations), map loading included (the maps are
//! opened from the cache inside the measured call), map building excluded (the cache is filled
//! before measuring). Two more runs show the trade-off of a smaller map radius: front grasp with
//! candidates within 7 mm and within 5 mm of the wrist centre instead of the paper's 1 cm (fewer
//! candidates per query; their best fitness is printed beside the 1 cm one; `ikseed seed
//! --radius` sets it for a user's run).

use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed::{GeneratorOptions, Scenario, SeedGenerator};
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
    for (id, file, radius) in [
        ("front_grasp_50x300", "front-grasp.toml", None),
        ("pouring_50x300", "pouring.toml", None),
        ("front_grasp_50x300_radius_7mm", "front-grasp.toml", Some(0.007)),
        ("front_grasp_50x300_radius_5mm", "front-grasp.toml", Some(0.005)),
    ] {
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
            "{id}: best fitness {:.4e} in generation {} ({} evaluations)",
            run.best.fitness, run.best_generation, run.evaluations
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
    for robot in ["pr2", "talos", "tiago"] {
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

criterion_group!(seed, benches, your_robots);
criterion_main!(seed);
