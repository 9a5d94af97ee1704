//! Evaluation counts, elitism, initial individuals, stop criteria, callback and NaN handling.

use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use ikseed_ga::{Ga, GaConfig, Mutation, StopReason};

fn sphere6(x: &[f64]) -> f64 {
    // The fitness of bench_pygad.py: -|x - c|² with c = linspace(-0.5, 0.5, 6).
    -x.iter().enumerate().map(|(i, v)| (v - (-0.5 + 0.2 * i as f64)).powi(2)).sum::<f64>()
}

#[test]
fn the_pygad_preset_makes_14750_evaluations() {
    let config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
    assert_eq!((config.population, config.parents, config.generations, config.elitism), (50, 10, 300, 1));
    assert_eq!(config.max_evaluations(), 14_750);
    let calls = AtomicUsize::new(0);
    let result = Ga::new(config).unwrap().run(|x| {
        calls.fetch_add(1, Ordering::Relaxed);
        sphere6(x)
    });
    assert_eq!(calls.into_inner(), 14_750);
    assert_eq!(result.evaluations, 14_750);
    assert_eq!(result.generations, 300);
    assert_eq!(result.history.len(), 301);
    assert_eq!(result.stop, StopReason::Completed);
}

#[test]
fn evaluations_follow_the_elitism() {
    for elitism in [0, 1, 5, 20] {
        let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 3]);
        config.population = 20;
        config.generations = 7;
        config.elitism = elitism;
        let calls = AtomicUsize::new(0);
        let result = Ga::new(config).unwrap().run(|x| {
            calls.fetch_add(1, Ordering::Relaxed);
            sphere6(x)
        });
        assert_eq!(calls.into_inner(), 20 + 7 * (20 - elitism), "elitism {elitism}");
        assert_eq!(result.evaluations, 20 + 7 * (20 - elitism));
    }
}

#[test]
fn with_elitism_the_history_never_gets_worse_and_ends_at_the_best() {
    let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
    config.seed = 4;
    let result = Ga::new(config).unwrap().run(sphere6);
    assert!(result.history.windows(2).all(|w| w[1] >= w[0]));
    assert_eq!(result.history.last().copied(), Some(result.best_fitness));
    assert_eq!(sphere6(&result.best_genes), result.best_fitness);
    // The generation of the best is the first one whose best reached it.
    let first = result.history.iter().position(|&f| f == result.best_fitness).unwrap();
    assert_eq!(result.best_generation, first);
    assert!(result.best_generation > 0);
}

#[test]
fn the_best_so_far_survives_without_elitism() {
    let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
    config.elitism = 0;
    config.seed = 8;
    let result = Ga::new(config).unwrap().run(sphere6);
    let max = result.history.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(result.best_fitness, max);
    assert_eq!(result.history[result.best_generation], max);
    assert_eq!(sphere6(&result.best_genes), max);
}

#[test]
fn initial_individuals_are_evaluated_first_and_the_best_one_is_kept() {
    let optimum: Vec<f64> = (0..6).map(|i| -0.5 + 0.2 * f64::from(i)).collect();
    let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
    config.generations = 20;
    config.initial = vec![vec![1.5; 6], optimum.clone()];
    let seen = Mutex::new(Vec::new());
    let result = Ga::new(config).unwrap().run_with_callback(
        || (),
        |(): &mut (), x| {
            seen.lock().unwrap().push(x.to_vec());
            sphere6(x)
        },
        |_| ControlFlow::Continue(()),
    );
    let seen = seen.into_inner().unwrap();
    assert!(seen[..50].contains(&vec![1.5; 6]));
    assert!(seen[..50].contains(&optimum));
    // The seeded optimum is the best possible individual; elitism keeps it.
    assert_eq!(result.best_fitness, 0.0);
    assert_eq!(result.best_genes, optimum);
    assert_eq!(result.best_generation, 0);
}

#[test]
fn the_callback_sees_every_generation_and_can_stop_the_run() {
    let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
    config.generations = 50;
    let ga = Ga::new(config).unwrap();
    let mut generations = Vec::new();
    let mut best = Vec::new();
    let result = ga.run_with_callback(
        || (),
        |(): &mut (), x| sphere6(x),
        |report| {
            generations.push(report.generation);
            best.push(report.best_fitness);
            assert_eq!(sphere6(report.best_genes), report.best_fitness);
            assert_eq!(report.evaluations, 50 + 49 * report.generation);
            if report.generation == 12 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        },
    );
    assert_eq!(generations, (0..=12).collect::<Vec<_>>());
    assert_eq!(result.stop, StopReason::Callback);
    assert_eq!(result.generations, 12);
    assert_eq!(result.evaluations, 50 + 12 * 49);
    assert_eq!(result.history, best);

    // A stop at generation 0 evaluates the initial population only.
    let result = ga.run_with_callback(|| (), |(): &mut (), x| sphere6(x), |_| ControlFlow::Break(()));
    assert_eq!((result.generations, result.evaluations, result.history.len()), (0, 50, 1));
}

#[test]
fn a_stall_stops_the_run() {
    let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
    config.generations = 100_000;
    config.stall_generations = Some(15);
    config.mutation = Mutation::RandomAdd { min: -0.01, max: 0.01 };
    // A plateau: every individual has the same fitness, so nothing ever improves.
    let result = Ga::new(config.clone()).unwrap().run(|_| 1.0);
    assert_eq!(result.stop, StopReason::Stalled);
    assert_eq!(result.generations, 15);
    assert_eq!(result.best_generation, 0);

    // On a real problem it stops 15 generations after the last improvement.
    let result = Ga::new(config).unwrap().run(sphere6);
    assert_eq!(result.stop, StopReason::Stalled);
    assert_eq!(result.generations, result.best_generation + 15);
    assert!(result.history[result.best_generation] > result.history[result.best_generation - 1]);
}

#[test]
fn nan_fitness_counts_as_worst() {
    // Individuals with a first gene above 0 get NaN: the best must have a first gene <= 0.
    let mut config = GaConfig::pygad_paper(vec![(-1.0, 1.0); 3]);
    config.generations = 40;
    let result = Ga::new(config).unwrap().run(|x| if x[0] > 0.0 { f64::NAN } else { -(x[1] * x[1]) });
    assert!(!result.best_fitness.is_nan());
    assert!(result.best_genes[0] <= 0.0);
    assert!(result.history.iter().all(|f| !f.is_nan()));

    // When everything is NaN, the run still completes.
    let result = Ga::new(GaConfig::pygad_paper(vec![(-1.0, 1.0); 3])).unwrap().run(|_| f64::NAN);
    assert!(result.best_fitness.is_nan());
    assert_eq!(result.evaluations, 14_750);
}

#[test]
fn frozen_genes_never_move() {
    let mut config = GaConfig::pygad_paper(vec![(0.5, 0.5), (-1.0, 1.0), (2.0, 2.0)]);
    config.generations = 30;
    let result = Ga::new(config).unwrap().run(|x| {
        assert_eq!((x[0], x[2]), (0.5, 2.0));
        -x[1] * x[1]
    });
    assert_eq!((result.best_genes[0], result.best_genes[2]), (0.5, 2.0));
}

#[test]
fn the_share_of_mutated_genes_follows_pygad() {
    use ikseed_ga::MutationGenes;
    // PyGAD: int(percent * genes / 100), at least 1.
    for (percent, genes, expected) in [(10.0, 6, 1), (10.0, 25, 2), (10.0, 29, 2), (50.0, 7, 3), (100.0, 4, 4)] {
        assert_eq!(MutationGenes::Percent(percent).count(genes), Some(expected), "{percent}% of {genes}");
    }
    assert_eq!(MutationGenes::Count(3).count(5), Some(3));
    assert_eq!(MutationGenes::Probability(0.5).count(5), None);

    // In a run, the preset's mutation changes exactly that many genes of each child: with a single
    // parent mating, a child is a copy of it before the mutation, and a replacement drawn in
    // [0, 10] is never exactly the 5 that every gene starts at.
    let mut config = GaConfig::pygad_paper(vec![(0.0, 10.0); 25]);
    config.initial = vec![vec![5.0; 25]; 2];
    config.population = 2;
    config.parents = 1;
    config.elitism = 1;
    config.generations = 1;
    let changed = Mutex::new(Vec::new());
    Ga::new(config).unwrap().run(|x| {
        changed.lock().unwrap().push(x.iter().filter(|&&v| v != 5.0).count());
        0.0
    });
    // Two initial individuals unchanged, then one child with 2 mutated genes.
    assert_eq!(changed.into_inner().unwrap(), [0, 0, 2]);
}
