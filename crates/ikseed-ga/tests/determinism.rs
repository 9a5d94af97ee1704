//! Runs are bit-identical for any thread count and for equal seeds, and differ between seeds.

use std::ops::ControlFlow;
use std::sync::Mutex;

use ikseed_ga::{Crossover, Ga, GaConfig, GaResult, Mutation, MutationGenes, Selection};

/// A fitness with many local optima, so that runs can diverge.
fn bumpy(x: &[f64]) -> f64 {
    -x.iter().enumerate().map(|(i, v)| (v - 0.1 * i as f64).powi(2) + 0.3 * (5.0 * v).sin()).sum::<f64>()
}

fn configs() -> Vec<GaConfig> {
    let mut preset = GaConfig::pygad_paper(vec![(-3.0, 3.0); 6]);
    preset.seed = 123;
    let mut other = GaConfig::pygad_paper(vec![(-1.0, 4.0), (0.0, 0.0), (-2.0, 2.0), (10.0, 11.0)]);
    other.seed = 9;
    other.generations = 120;
    other.selection = Selection::Tournament { size: 4 };
    other.crossover = Crossover::Sbx { eta: 5.0 };
    other.mutation = Mutation::Gaussian { sigma: 0.1 };
    other.mutation_genes = MutationGenes::Probability(0.3);
    other.elitism = 3;
    let mut rank = other.clone();
    rank.selection = Selection::Rank;
    rank.crossover = Crossover::Blend { alpha: 0.4 };
    rank.mutation = Mutation::RandomAdd { min: -0.2, max: 0.3 };
    rank.mutation_genes = MutationGenes::Count(2);
    rank.elitism = 0;
    vec![preset, other, rank]
}

/// Runs `config` on a pool of `threads` threads, with scratch space, recording every callback.
fn run_on(threads: usize, config: &GaConfig) -> (GaResult, Vec<(usize, u64, Vec<u64>)>) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
    let ga = Ga::new(config.clone()).expect("valid configuration");
    let reports = Mutex::new(Vec::new());
    let result = pool.install(|| {
        ga.run_with_callback(
            || vec![0.0; 16],
            |scratch: &mut Vec<f64>, x| {
                scratch[..x.len()].copy_from_slice(x);
                bumpy(&scratch[..x.len()])
            },
            |report| {
                let genes = report.best_genes.iter().map(|g| g.to_bits()).collect();
                reports.lock().unwrap().push((report.generation, report.best_fitness.to_bits(), genes));
                ControlFlow::Continue(())
            },
        )
    });
    (result, reports.into_inner().unwrap())
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn one_and_two_threads_give_bit_identical_runs() {
    for config in configs() {
        let (one, one_reports) = run_on(1, &config);
        let (two, two_reports) = run_on(2, &config);
        let (three, _) = run_on(3, &config);
        assert_eq!(bits(&one.best_genes), bits(&two.best_genes));
        assert_eq!(one.best_fitness.to_bits(), two.best_fitness.to_bits());
        assert_eq!(bits(&one.history), bits(&two.history));
        assert_eq!(one, two);
        assert_eq!(one, three);
        assert_eq!(one_reports, two_reports);
        assert_eq!(one_reports.len(), config.generations + 1);
    }
}

#[test]
fn the_same_seed_gives_the_same_run_and_another_seed_another_run() {
    for config in configs() {
        let ga = Ga::new(config.clone()).unwrap();
        let first = ga.run(bumpy);
        let second = ga.run(bumpy);
        assert_eq!(bits(&first.best_genes), bits(&second.best_genes));
        assert_eq!(bits(&first.history), bits(&second.history));

        let mut reseeded = config.clone();
        reseeded.seed = config.seed + 1;
        let third = Ga::new(reseeded).unwrap().run(bumpy);
        assert_ne!(bits(&first.history), bits(&third.history));
        assert_ne!(bits(&first.best_genes), bits(&third.best_genes));
    }
}

#[test]
fn the_scratch_form_and_the_plain_form_agree() {
    for config in configs() {
        let ga = Ga::new(config.clone()).unwrap();
        let plain = ga.run(bumpy);
        let scratch = ga.run_with_scratch(
            || 0usize,
            |calls: &mut usize, x| {
                *calls += 1;
                bumpy(x)
            },
        );
        assert_eq!(plain, scratch);
        let (observed, _) = run_on(2, &config);
        assert_eq!(plain, observed);
    }
}

/// Runs `config` with [`Ga::run_with_cutoff`] on `threads` threads and a fitness that, below the
/// cutoff, returns an arbitrary lower value (a hash of the genes, pushed far below): the run must
/// equal the exact one. Returns the result, how many calls were cut, and how many calls there
/// were in all.
fn run_cut(threads: usize, config: &GaConfig) -> (GaResult, usize, usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
    let ga = Ga::new(config.clone()).expect("valid configuration");
    let cut = std::sync::atomic::AtomicUsize::new(0);
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let result = pool.install(|| {
        ga.run_with_cutoff(
            || (),
            |(): &mut (), x, cutoff| {
                calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let f = bumpy(x);
                if f < cutoff {
                    cut.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let noise = x.iter().fold(0u64, |h, v| h.rotate_left(7) ^ v.to_bits()) % 1000;
                    return cutoff - 1.0 - noise as f64;
                }
                f
            },
            |_| ControlFlow::Continue(()),
        )
    });
    (result, cut.into_inner(), calls.into_inner())
}

#[test]
fn a_fitness_cut_below_the_cutoff_gives_the_exact_run_for_any_thread_count() {
    let mut again = 0;
    for config in configs() {
        let exact = Ga::new(config.clone()).unwrap().run(bumpy);
        let (one, cut_one, calls) = run_cut(1, &config);
        let (two, _, _) = run_cut(2, &config);
        let (three, _, _) = run_cut(3, &config);
        assert_eq!(exact, one);
        assert_eq!(exact, two);
        assert_eq!(exact, three);
        if config.selection == Selection::SteadyState {
            // Most children of a steady-state run are worse than the best ten known.
            assert!(cut_one > exact.evaluations / 4, "only {cut_one} of {} calls cut", exact.evaluations);
            // Calls cut by a first cutoff guessed too high are made again.
            again += calls - exact.evaluations;
        } else {
            // Every value counts with the other selections: the cutoff is always -inf.
            assert_eq!(cut_one, 0);
            assert_eq!(calls, exact.evaluations);
        }
    }
    assert!(again > 0, "no generation's guessed cutoff was too high: the second pass is not tested");
}

/// A run's first generations do not depend on how many follow (the seed generator's `eval`
/// stops at the last snapshot it needs), and a run of no generation is its initial population.
#[test]
fn a_shorter_run_is_a_prefix_of_a_longer_one() {
    for config in configs() {
        let long = Ga::new(config.clone()).unwrap().run(bumpy);
        for generations in [0, 1, 17] {
            let mut short = config.clone();
            short.generations = generations;
            let short = Ga::new(short).unwrap().run(bumpy);
            assert_eq!(short.generations, generations);
            assert_eq!(bits(&short.history), bits(&long.history[..=generations]));
            let best = short.history.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(short.best_fitness.to_bits(), best.to_bits());
        }
    }
}
