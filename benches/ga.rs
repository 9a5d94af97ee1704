//! The genetic algorithm's own overhead per generation, beside PyGAD's.
//!
//! The problem is the one of `shared/bench/peers/bench_pygad.py`: 50 solutions, 300 generations,
//! 6 genes, fitness −‖x − c‖² with c = linspace(−0.5, 0.5, 6), PyGAD's defaults (steady-state
//! selection of 10 parents, single-point crossover, random mutation of 10 % of the genes,
//! keep_elitism 1), genes in [−2, 2] (PyGAD's init range there). The fitness costs a few
//! nanoseconds, so a whole run measures the GA machinery; per generation = time / 300.

use std::hint::black_box;
use std::ops::ControlFlow;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed_ga::{Ga, GaConfig, Mutation, rayon};

const GENES: usize = 6;

fn sphere6(x: &[f64]) -> f64 {
    -x.iter().enumerate().map(|(i, v)| (v - (-0.5 + 0.2 * i as f64)).powi(2)).sum::<f64>()
}

fn preset() -> GaConfig {
    let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); GENES]);
    config.seed = 1;
    config
}

fn bench_ga(c: &mut Criterion) {
    let mut group = c.benchmark_group("ga");
    group.sample_size(20).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));

    // The preset as is: the mutation replaces a gene within its range (PyGAD with a gene space).
    // Called from outside rayon, `run` moves the whole run onto a worker of the global pool.
    let ga = Ga::new(preset()).expect("valid preset");
    group.bench_function("pygad_preset_50x300_sphere6", |b| b.iter(|| black_box(ga.run(sphere6))));

    // With a callback, the run stays on the calling thread (outside rayon), so every generation
    // hands its evaluations to the global pool and waits for them.
    group.bench_function("pygad_preset_50x300_sphere6_callback", |b| {
        b.iter(|| {
            black_box(ga.run_with_callback(
                || (),
                |(): &mut (), x| sphere6(x),
                |r| {
                    black_box(r.best_fitness);
                    ControlFlow::Continue(())
                },
            ))
        })
    });

    // The same from inside a 2-thread pool: the calling thread takes part in the evaluation.
    let two_threads = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a thread pool");
    group.bench_function("pygad_preset_50x300_sphere6_2threads_install", |b| {
        b.iter(|| two_threads.install(|| black_box(ga.run(sphere6))))
    });

    // The same on a single rayon thread: the serial overhead, without any thread hand-off.
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a thread pool");
    group.bench_function("pygad_preset_50x300_sphere6_1thread", |b| {
        b.iter(|| one_thread.install(|| black_box(ga.run(sphere6))))
    });

    // PyGAD's additive random mutation (no gene space, as in bench_pygad.py), clamped to [-2, 2].
    let mut additive = preset();
    additive.mutation = Mutation::RandomAdd { min: -1.0, max: 1.0 };
    let additive = Ga::new(additive).expect("valid configuration");
    group.bench_function("pygad_additive_50x300_sphere6_1thread", |b| {
        b.iter(|| one_thread.install(|| black_box(additive.run(sphere6))))
    });

    group.finish();
}

criterion_group!(benches, bench_ga);
criterion_main!(benches);
