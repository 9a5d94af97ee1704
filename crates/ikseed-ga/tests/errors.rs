//! Every invalid configuration is rejected with its own error, and never panics.

use ikseed_ga::{Crossover, Ga, GaConfig, GaError, Mutation, MutationGenes, Selection};

fn valid() -> GaConfig {
    GaConfig::pygad_paper(vec![(-1.0, 1.0), (0.0, 2.0), (5.0, 5.0)])
}

fn error_of(change: impl FnOnce(&mut GaConfig)) -> GaError {
    let mut config = valid();
    change(&mut config);
    let error = config.validate().expect_err("the configuration is invalid");
    // `Ga::new` reports the same error, and its message is a sentence.
    assert_eq!(Ga::new(config).expect_err("invalid").to_string(), error.to_string());
    assert!(!error.to_string().is_empty());
    error
}

#[test]
fn the_valid_configuration_is_accepted() {
    assert_eq!(valid().validate(), Ok(()));
    assert!(Ga::new(valid()).is_ok());
}

#[test]
fn invalid_bounds_are_rejected() {
    assert_eq!(error_of(|c| c.bounds.clear()), GaError::NoGenes);
    let nan = error_of(|c| c.bounds[1] = (f64::NAN, 1.0));
    assert!(matches!(nan, GaError::NonFiniteBounds { gene: 1, hi, .. } if hi == 1.0));
    let nan_hi = error_of(|c| c.bounds[0].1 = f64::NAN);
    assert!(matches!(nan_hi, GaError::NonFiniteBounds { gene: 0, .. }));
    let infinite = error_of(|c| c.bounds[2] = (0.0, f64::INFINITY));
    assert!(matches!(infinite, GaError::NonFiniteBounds { gene: 2, .. }));
    let overflow = error_of(|c| c.bounds[0] = (-f64::MAX, f64::MAX));
    assert!(matches!(overflow, GaError::NonFiniteBounds { gene: 0, .. }));
    assert_eq!(error_of(|c| c.bounds[1] = (3.0, 2.0)), GaError::InvertedBounds { gene: 1, lo: 3.0, hi: 2.0 });
}

#[test]
fn invalid_sizes_are_rejected() {
    assert_eq!(error_of(|c| c.population = 1), GaError::PopulationTooSmall { population: 1 });
    assert_eq!(error_of(|c| c.population = 0), GaError::PopulationTooSmall { population: 0 });
    let huge = error_of(|c| {
        c.population = usize::MAX / 2;
        c.parents = 1;
    });
    assert!(matches!(huge, GaError::PopulationTooLarge { genes: 3, .. }));
    assert_eq!(error_of(|c| c.parents = 0), GaError::NoParents);
    assert_eq!(error_of(|c| c.parents = 51), GaError::TooManyParents { parents: 51, population: 50 });
    assert_eq!(error_of(|c| c.elitism = 51), GaError::TooMuchElitism { elitism: 51, population: 50 });
    // The limits themselves are valid.
    let mut edge = valid();
    edge.parents = 50;
    edge.elitism = 50;
    edge.population = 50;
    assert_eq!(edge.validate(), Ok(()));
}

#[test]
fn invalid_operator_parameters_are_rejected() {
    assert_eq!(error_of(|c| c.selection = Selection::Tournament { size: 0 }), GaError::EmptyTournament);
    for alpha in [-0.1, f64::NAN, f64::INFINITY] {
        let error = error_of(|c| c.crossover = Crossover::Blend { alpha });
        assert!(matches!(error, GaError::InvalidBlendAlpha(a) if a.to_bits() == alpha.to_bits()));
    }
    for eta in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let error = error_of(|c| c.crossover = Crossover::Sbx { eta });
        assert!(matches!(error, GaError::InvalidSbxEta(e) if e.to_bits() == eta.to_bits()));
    }
    for (min, max) in [(1.0, -1.0), (f64::NAN, 1.0), (-1.0, f64::INFINITY)] {
        let error = error_of(|c| c.mutation = Mutation::RandomAdd { min, max });
        assert!(matches!(error, GaError::InvalidMutationRange { .. }));
    }
    for sigma in [-0.1, f64::NAN, f64::INFINITY] {
        let error = error_of(|c| c.mutation = Mutation::Gaussian { sigma });
        assert!(matches!(error, GaError::InvalidGaussianSigma(_)));
    }
    for percent in [0.0, -5.0, 100.5, f64::NAN] {
        let error = error_of(|c| c.mutation_genes = MutationGenes::Percent(percent));
        assert!(matches!(error, GaError::InvalidMutationPercent(_)));
    }
    assert_eq!(
        error_of(|c| c.mutation_genes = MutationGenes::Count(0)),
        GaError::InvalidMutationCount { count: 0, genes: 3 }
    );
    assert_eq!(
        error_of(|c| c.mutation_genes = MutationGenes::Count(4)),
        GaError::InvalidMutationCount { count: 4, genes: 3 }
    );
    for p in [-0.01, 1.01, f64::NAN] {
        let error = error_of(|c| c.mutation_genes = MutationGenes::Probability(p));
        assert!(matches!(error, GaError::InvalidMutationProbability(_)));
    }
    assert_eq!(error_of(|c| c.stall_generations = Some(0)), GaError::ZeroStallGenerations);
}

#[test]
fn invalid_initial_individuals_are_rejected() {
    assert_eq!(
        error_of(|c| c.initial = vec![vec![0.0, 1.0, 5.0]; 51]),
        GaError::TooManyInitialIndividuals { given: 51, population: 50 }
    );
    assert_eq!(
        error_of(|c| c.initial = vec![vec![0.0, 1.0, 5.0], vec![0.0, 1.0]]),
        GaError::InitialIndividualLength { individual: 1, len: 2, expected: 3 }
    );
    assert_eq!(
        error_of(|c| c.initial = vec![vec![0.0, 2.5, 5.0]]),
        GaError::InitialGeneOutOfBounds { individual: 0, gene: 1, value: 2.5, lo: 0.0, hi: 2.0 }
    );
    let nan = error_of(|c| c.initial = vec![vec![0.0, 1.0, 5.0], vec![f64::NAN, 1.0, 5.0]]);
    assert!(matches!(nan, GaError::InitialGeneOutOfBounds { individual: 1, gene: 0, .. }));
    // A full population of valid individuals, on the bounds, is accepted.
    let mut full = valid();
    full.initial = vec![vec![-1.0, 2.0, 5.0]; 50];
    assert_eq!(full.validate(), Ok(()));
}
