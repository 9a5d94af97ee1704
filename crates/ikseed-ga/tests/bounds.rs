//! Every gene of every individual ever evaluated lies inside its bounds, for random bounds and
//! configurations.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use ikseed_ga::{Crossover, Ga, GaConfig, Mutation, MutationGenes, Selection};
use proptest::prelude::*;

fn selections() -> impl Strategy<Value = Selection> {
    prop_oneof![
        Just(Selection::SteadyState),
        (1usize..6).prop_map(|size| Selection::Tournament { size }),
        Just(Selection::Rank),
    ]
}

fn crossovers() -> impl Strategy<Value = Crossover> {
    prop_oneof![
        Just(Crossover::SinglePoint),
        Just(Crossover::Uniform),
        (0.0..3.0f64).prop_map(|alpha| Crossover::Blend { alpha }),
        (0.01..50.0f64).prop_map(|eta| Crossover::Sbx { eta }),
    ]
}

fn mutations() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        Just(Mutation::RandomReplace),
        (-1e3..1e3f64, 0.0..1e3f64).prop_map(|(min, width)| Mutation::RandomAdd { min, max: min + width }),
        (0.0..5.0f64).prop_map(|sigma| Mutation::Gaussian { sigma }),
    ]
}

fn mutation_genes() -> impl Strategy<Value = MutationGenes> {
    prop_oneof![
        (0.1..=100.0f64).prop_map(MutationGenes::Percent),
        (1usize..4).prop_map(MutationGenes::Count),
        (0.0..=1.0f64).prop_map(MutationGenes::Probability),
    ]
}

/// A random valid configuration; `shares` place the parents, elites and initial individuals.
fn configs() -> impl Strategy<Value = GaConfig> {
    (
        prop::collection::vec((-1e4..1e4f64, prop_oneof![Just(0.0), 1e-9..1e-3f64, 1e-3..1e4f64]), 3..8),
        2usize..30,
        (0.0..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64),
        0usize..40,
        (selections(), crossovers(), mutations(), mutation_genes()),
        any::<u64>(),
    )
        .prop_map(|(genes, population, shares, generations, operators, seed)| {
            let bounds: Vec<(f64, f64)> = genes.iter().map(|&(lo, width)| (lo, lo + width)).collect();
            let share = |s: f64, max: usize| {
                let n = (s * max as f64) as usize;
                n.min(max)
            };
            let mut config = GaConfig::pygad_paper(bounds.clone());
            config.population = population;
            config.parents = share(shares.0, population).max(1);
            config.elitism = share(shares.1, population);
            config.generations = generations;
            (config.selection, config.crossover, config.mutation, config.mutation_genes) = operators;
            if let MutationGenes::Count(k) = config.mutation_genes {
                config.mutation_genes = MutationGenes::Count(k.min(bounds.len()));
            }
            config.seed = seed;
            // Initial individuals on the bounds (the corners are the likeliest to escape).
            config.initial = (0..share(shares.2, population))
                .map(|i| bounds.iter().map(|&(lo, hi)| if i % 2 == 0 { lo } else { hi }).collect())
                .collect();
            config
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn every_evaluated_gene_is_inside_its_bounds(config in configs()) {
        let bounds = config.bounds.clone();
        let outside = AtomicBool::new(false);
        let calls = AtomicUsize::new(0);
        let ga = Ga::new(config.clone()).expect("the strategy makes valid configurations");
        let result = ga.run(|x| {
            calls.fetch_add(1, Ordering::Relaxed);
            if x.len() != bounds.len() || x.iter().zip(&bounds).any(|(&v, &(lo, hi))| !(lo <= v && v <= hi)) {
                outside.store(true, Ordering::Relaxed);
            }
            -x.iter().map(|v| v * v).sum::<f64>()
        });
        prop_assert!(!outside.load(Ordering::Relaxed), "a gene left its bounds");
        prop_assert!(result.best_genes.iter().zip(&bounds).all(|(&v, &(lo, hi))| lo <= v && v <= hi));
        prop_assert_eq!(calls.load(Ordering::Relaxed), config.max_evaluations());
        prop_assert_eq!(result.evaluations, config.max_evaluations());
        prop_assert_eq!(result.history.len(), config.generations + 1);
    }
}
