//! The error returned for an invalid genetic-algorithm configuration.

/// Everything that can be wrong with a [`GaConfig`](crate::GaConfig).
///
/// [`Ga::new`](crate::Ga::new) checks the whole configuration before any run, so a run itself
/// never fails and never panics because of its configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GaError {
    /// The configuration has no genes: the list of bounds is empty.
    #[error("there are no genes: the list of gene bounds is empty")]
    NoGenes,
    /// A setting of an optimiser other than the GA is out of its range (the message names it).
    #[error("{0}")]
    InvalidSetting(String),
    /// A bound of a gene is NaN or infinite, or its range `hi - lo` overflows.
    #[error("gene {gene} has a non-finite bound or range: [{lo}, {hi}]")]
    NonFiniteBounds {
        /// The index of the gene.
        gene: usize,
        /// Its lower bound.
        lo: f64,
        /// Its upper bound.
        hi: f64,
    },
    /// The lower bound of a gene is greater than its upper bound.
    #[error("gene {gene} has inverted bounds: lower bound {lo} > upper bound {hi}")]
    InvertedBounds {
        /// The index of the gene.
        gene: usize,
        /// Its lower bound.
        lo: f64,
        /// Its upper bound.
        hi: f64,
    },
    /// The population holds fewer than two individuals.
    #[error("the population must hold at least 2 individuals, not {population}")]
    PopulationTooSmall {
        /// The configured population size.
        population: usize,
    },
    /// The population (individuals times genes) does not fit in memory addresses.
    #[error("a population of {population} individuals of {genes} genes is too large")]
    PopulationTooLarge {
        /// The configured population size.
        population: usize,
        /// The number of genes.
        genes: usize,
    },
    /// No parent mates: the number of parents is zero.
    #[error("the number of parents mating must be at least 1")]
    NoParents,
    /// More parents mate than the population holds.
    #[error("{parents} parents cannot be selected from a population of {population}")]
    TooManyParents {
        /// The configured number of parents mating.
        parents: usize,
        /// The configured population size.
        population: usize,
    },
    /// More elites are kept than the population holds.
    #[error("{elitism} elites cannot be kept in a population of {population}")]
    TooMuchElitism {
        /// The configured number of elites.
        elitism: usize,
        /// The configured population size.
        population: usize,
    },
    /// A tournament has no contestants.
    #[error("the tournament size must be at least 1")]
    EmptyTournament,
    /// The BLX-α parameter is negative or not finite.
    #[error("the blend crossover alpha must be finite and >= 0, not {0}")]
    InvalidBlendAlpha(f64),
    /// The SBX distribution index is not positive or not finite.
    #[error("the SBX distribution index eta must be finite and > 0, not {0}")]
    InvalidSbxEta(f64),
    /// The range of the additive random mutation is inverted or not finite.
    #[error("the additive random mutation range [{min}, {max}] must be finite with min <= max")]
    InvalidMutationRange {
        /// The lower end of the added value.
        min: f64,
        /// The upper end of the added value.
        max: f64,
    },
    /// The Gaussian mutation's standard deviation is negative or not finite.
    #[error("the Gaussian mutation sigma must be finite and >= 0, not {0}")]
    InvalidGaussianSigma(f64),
    /// The share of mutated genes is not in `(0, 100]` percent.
    #[error("the percentage of mutated genes must be in (0, 100], not {0}")]
    InvalidMutationPercent(f64),
    /// The number of mutated genes is zero or exceeds the number of genes.
    #[error("the number of mutated genes must be in 1..={genes}, not {count}")]
    InvalidMutationCount {
        /// The configured number of mutated genes.
        count: usize,
        /// The number of genes.
        genes: usize,
    },
    /// The per-gene mutation probability is not in `[0, 1]`.
    #[error("the per-gene mutation probability must be in [0, 1], not {0}")]
    InvalidMutationProbability(f64),
    /// The stall criterion stops after zero generations, which is meaningless.
    #[error("the number of generations without improvement before stopping must be at least 1")]
    ZeroStallGenerations,
    /// More initial individuals are given than the population holds.
    #[error("{given} initial individuals do not fit in a population of {population}")]
    TooManyInitialIndividuals {
        /// The number of given initial individuals.
        given: usize,
        /// The configured population size.
        population: usize,
    },
    /// A given initial individual has the wrong number of genes.
    #[error("initial individual {individual} has {len} genes, expected {expected}")]
    InitialIndividualLength {
        /// The index of the individual in the given list.
        individual: usize,
        /// Its number of genes.
        len: usize,
        /// The configured number of genes.
        expected: usize,
    },
    /// A gene of a given initial individual is NaN or outside its bounds.
    #[error("gene {gene} of initial individual {individual} is {value}, outside [{lo}, {hi}]")]
    InitialGeneOutOfBounds {
        /// The index of the individual in the given list.
        individual: usize,
        /// The index of the gene.
        gene: usize,
        /// The offending value.
        value: f64,
        /// The gene's lower bound.
        lo: f64,
        /// The gene's upper bound.
        hi: f64,
    },
}
