//! The algorithm finds the known optima of standard test functions, within a stated tolerance,
//! with fixed seeds.

use ikseed_ga::{Crossover, Ga, GaConfig, GaResult, Mutation, MutationGenes, Selection};

/// Minimises `f` by maximising `-f`, and returns the run.
fn minimise(config: GaConfig, f: impl Fn(&[f64]) -> f64 + Sync) -> GaResult {
    let ga = Ga::new(config).expect("valid configuration");
    ga.run(|x| -f(x))
}

/// The largest distance of a coordinate of `x` from the optimum `x_star`.
fn max_error(x: &[f64], x_star: &[f64]) -> f64 {
    x.iter().zip(x_star).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| (v - 0.3) * (v - 0.3)).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2)).sum()
}

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64 + x.iter().map(|v| v * v - 10.0 * (std::f64::consts::TAU * v).cos()).sum::<f64>()
}

fn ackley(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let square = x.iter().map(|v| v * v).sum::<f64>() / n;
    let cosine = x.iter().map(|v| (std::f64::consts::TAU * v).cos()).sum::<f64>() / n;
    -20.0 * (-0.2 * square.sqrt()).exp() - cosine.exp() + 20.0 + std::f64::consts::E
}

/// A configuration tuned for precise convergence: tournament selection, SBX, and a Gaussian
/// mutation of standard deviation `sigma` (a share of the range) of each gene with probability
/// `probability`.
fn tuned(bounds: Vec<(f64, f64)>, seed: u64, sigma: f64, probability: f64) -> GaConfig {
    let mut config = GaConfig::pygad_paper(bounds);
    config.seed = seed;
    config.population = 80;
    config.parents = 40;
    config.generations = 600;
    config.elitism = 2;
    config.selection = Selection::Tournament { size: 3 };
    config.crossover = Crossover::Sbx { eta: 20.0 };
    config.mutation = Mutation::Gaussian { sigma };
    config.mutation_genes = MutationGenes::Probability(probability);
    config
}

#[test]
fn the_pygad_preset_finds_the_sphere_optimum() {
    for seed in [1, 2, 3] {
        let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
        config.seed = seed;
        let result = minimise(config, sphere);
        // The preset's replacement mutation is coarse; 300 generations still get close.
        let error = max_error(&result.best_genes, &[0.3; 6]);
        assert!(error < 0.1, "seed {seed}: {:?} is {error} from the optimum", result.best_genes);
        assert!(-result.best_fitness < 0.02, "seed {seed}: sphere value {}", -result.best_fitness);
    }
}

#[test]
fn the_pygad_preset_with_additive_mutation_finds_the_sphere_optimum() {
    for seed in [1, 2, 3] {
        let mut config = GaConfig::pygad_paper(vec![(-2.0, 2.0); 6]);
        config.seed = seed;
        config.mutation = Mutation::RandomAdd { min: -1.0, max: 1.0 };
        let result = minimise(config, sphere);
        let error = max_error(&result.best_genes, &[0.3; 6]);
        assert!(error < 0.1, "seed {seed}: {:?} is {error} from the optimum", result.best_genes);
    }
}

#[test]
fn every_operator_combination_improves_on_the_sphere() {
    let selections = [Selection::SteadyState, Selection::Tournament { size: 3 }, Selection::Rank];
    let crossovers =
        [Crossover::SinglePoint, Crossover::Uniform, Crossover::Blend { alpha: 0.5 }, Crossover::Sbx { eta: 15.0 }];
    let mutations =
        [Mutation::RandomReplace, Mutation::RandomAdd { min: -0.5, max: 0.5 }, Mutation::Gaussian { sigma: 0.05 }];
    for selection in selections {
        for crossover in crossovers {
            for mutation in mutations {
                let mut config = GaConfig::pygad_paper(vec![(-5.0, 5.0); 4]);
                config.seed = 42;
                config.generations = 150;
                config.selection = selection;
                config.crossover = crossover;
                config.mutation = mutation;
                let result = minimise(config, sphere);
                let error = max_error(&result.best_genes, &[0.3; 4]);
                assert!(
                    error < 0.5,
                    "{selection:?} {crossover:?} {mutation:?}: {:?} is {error} from the optimum",
                    result.best_genes
                );
                // The history never gets worse with elitism, and it improved on generation 0.
                assert!(result.history.windows(2).all(|w| w[1] >= w[0]));
                assert!(result.best_fitness > result.history[0]);
            }
        }
    }
}

#[test]
fn rosenbrock_in_two_to_four_dimensions() {
    // 4-D Rosenbrock also has a local minimum near (-0.78, 0.61, 0.38, 0.15), which a larger
    // population avoids.
    for (dimensions, population, generations, tolerance) in
        [(2, 80, 2500, 1e-3), (3, 80, 2500, 1e-2), (4, 200, 1000, 0.1)]
    {
        for seed in [1, 2] {
            let mut config = tuned(vec![(-2.048, 2.048); dimensions], seed, 0.002, 0.5);
            config.population = population;
            config.parents = population / 2;
            config.generations = generations;
            let result = minimise(config, rosenbrock);
            let error = max_error(&result.best_genes, &vec![1.0; dimensions]);
            assert!(
                error < tolerance,
                "{dimensions}-D, seed {seed}: {:?} is {error} from (1, ..., 1), f = {}",
                result.best_genes,
                -result.best_fitness
            );
        }
    }
}

#[test]
fn rastrigin_finds_the_global_optimum() {
    for (dimensions, seed) in [(2, 7), (3, 8), (3, 9)] {
        let result = minimise(tuned(vec![(-5.12, 5.12); dimensions], seed, 0.05, 0.2), rastrigin);
        let error = max_error(&result.best_genes, &vec![0.0; dimensions]);
        // Within 0.01 of 0: the nearest local optima are about 1 away.
        assert!(error < 1e-2, "{dimensions}-D, seed {seed}: {:?} is {error} from 0", result.best_genes);
    }
}

#[test]
fn ackley_finds_the_global_optimum() {
    for seed in [10, 11] {
        let result = minimise(tuned(vec![(-32.768, 32.768); 4], seed, 0.02, 0.2), ackley);
        let error = max_error(&result.best_genes, &[0.0; 4]);
        assert!(error < 1e-2, "seed {seed}: {:?} is {error} from 0", result.best_genes);
    }
}
