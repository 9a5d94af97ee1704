//! The configuration of a run: genes and their bounds, operators, sizes, stop criteria, seed.

use crate::GaError;

/// How the parents that mate are chosen from the current population.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Selection {
    /// Steady-state selection (PyGAD's `"sss"`): the best `parents` individuals, best first.
    SteadyState,
    /// Tournament selection: each parent is the best of `size` individuals drawn uniformly with
    /// replacement (PyGAD's `"tournament"` with `K_tournament = size`).
    Tournament {
        /// The number of contestants in each tournament; at least 1.
        size: usize,
    },
    /// Rank selection (PyGAD's `"rank"`): each parent is drawn with replacement with a probability
    /// proportional to its rank, `population` for the best down to 1 for the worst.
    Rank,
}

/// How a child is made from its two parents.
///
/// As in PyGAD, child `k` of a generation mates parents `k mod P` and `(k + 1) mod P` of the
/// selected list of `P` parents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossover {
    /// Single-point crossover (PyGAD's `"single_point"`): a point `p` is drawn uniformly in
    /// `0..genes`; the child takes genes `..p` from the first parent and `p..` from the second.
    SinglePoint,
    /// Uniform crossover (PyGAD's `"uniform"`): every gene comes from either parent with
    /// probability one half.
    Uniform,
    /// Blend crossover BLX-α: every gene is drawn uniformly in `[min - α d, max + α d]` of the
    /// parents' two values (`d` their distance), intersected with the gene's bounds.
    Blend {
        /// The extension α of the parents' interval on each side, as a share of its width; finite
        /// and at least 0.
        alpha: f64,
    },
    /// Simulated binary crossover in PyGAD's bounded form (PyGAD's `"sbx"`), with distribution
    /// index η (larger keeps the child closer to its parents; PyGAD's default is 30).
    Sbx {
        /// The distribution index η; finite and greater than 0.
        eta: f64,
    },
}

/// How the chosen genes of a child are mutated (see [`MutationGenes`] for which genes).
///
/// Every mutated gene ends inside its bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mutation {
    /// The gene is replaced by a value drawn uniformly within its bounds.
    ///
    /// This is what PyGAD's `"random"` mutation does when the gene ranges are given as a
    /// continuous `gene_space={'low': lo, 'high': hi}`: it then draws the new value from the space
    /// (by replacement), whatever `mutation_by_replacement` says.
    RandomReplace,
    /// A value drawn uniformly in `[min, max]` is added to the gene, and the sum is clamped to the
    /// gene's bounds.
    ///
    /// This is PyGAD's `"random"` mutation without a gene space (its default `min = -1`,
    /// `max = 1`), except that PyGAD does not clamp there: without a gene space it has no bounds
    /// and lets genes leave the initial range.
    RandomAdd {
        /// The lower end of the added value.
        min: f64,
        /// The upper end of the added value; at least `min`.
        max: f64,
    },
    /// A normal value with standard deviation `sigma × (hi − lo)` is added to the gene, and the
    /// sum is clamped to the gene's bounds.
    Gaussian {
        /// The standard deviation as a share of the gene's range; finite and at least 0.
        sigma: f64,
    },
}

/// Which genes of each child are mutated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MutationGenes {
    /// A fixed share of the genes, in percent, chosen uniformly without repetition: as in PyGAD's
    /// `mutation_percent_genes`, `floor(percent × genes / 100)` genes, but at least 1.
    Percent(f64),
    /// A fixed number of genes, chosen uniformly without repetition (PyGAD's `mutation_num_genes`).
    Count(usize),
    /// Each gene independently with this probability (PyGAD's `mutation_probability`).
    Probability(f64),
}

impl MutationGenes {
    /// Returns the fixed number of genes mutated per child among `genes` (at most `genes`), or
    /// `None` when each gene is mutated independently with a probability.
    #[must_use]
    pub fn count(self, genes: usize) -> Option<usize> {
        match self {
            // Truncation as in PyGAD's `int(percentage * num_genes / 100)`, at least 1 (NaN
            // truncates to 0), and at most `genes`.
            Self::Percent(p) => Some((((p * genes as f64) / 100.0) as usize).max(1).min(genes)),
            Self::Count(k) => Some(k.min(genes)),
            Self::Probability(_) => None,
        }
    }
}

/// The full configuration of a genetic-algorithm run, which maximises a fitness function.
///
/// The fields are public: start from a preset such as [`GaConfig::pygad_paper`] and change what
/// differs. [`Ga::new`](crate::Ga::new) validates the result.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct GaConfig {
    /// The inclusive bounds `(lo, hi)` of every gene; `lo == hi` freezes a gene.
    pub bounds: Vec<(f64, f64)>,
    /// The number of individuals in every generation; at least 2.
    pub population: usize,
    /// The number of parents selected to mate in every generation; in `1..=population`.
    pub parents: usize,
    /// The number of generations after the initial population.
    pub generations: usize,
    /// The parent selection.
    pub selection: Selection,
    /// The crossover.
    pub crossover: Crossover,
    /// The mutation.
    pub mutation: Mutation,
    /// Which genes of a child are mutated.
    pub mutation_genes: MutationGenes,
    /// The number of best individuals copied unchanged into the next generation (their fitness is
    /// reused, not recomputed); in `0..=population`.
    pub elitism: usize,
    /// Stop once this many generations in a row did not strictly improve the best fitness found
    /// (PyGAD's `stop_criteria="saturate_K"`); `None` runs all generations.
    pub stall_generations: Option<usize>,
    /// The seed of the random number generator; equal seeds give bit-identical runs.
    pub seed: u64,
    /// Individuals put first in the initial population (each with one value per gene, inside the
    /// bounds); the rest of the initial population is drawn uniformly within the bounds.
    pub initial: Vec<Vec<f64>>,
}

impl GaConfig {
    /// Returns the setting of the paper: PyGAD's defaults with 50 solutions per generation, 10
    /// parents mating and 300 generations, on genes bounded by `bounds`.
    ///
    /// That is steady-state selection, single-point crossover, PyGAD's `"random"` mutation of 10 %
    /// of the genes (at least one), `keep_elitism = 1`, no early stop, seed 0, and an initial
    /// population drawn uniformly within the bounds. Because the paper gives PyGAD gene ranges,
    /// the mutation is [`Mutation::RandomReplace`], which is what PyGAD does for a gene with a
    /// continuous `gene_space` range; set [`Mutation::RandomAdd`] `{ min: -1.0, max: 1.0 }` for
    /// PyGAD's behaviour without a gene space (plus clamping).
    #[must_use]
    pub fn pygad_paper(bounds: Vec<(f64, f64)>) -> Self {
        Self {
            bounds,
            population: 50,
            parents: 10,
            generations: 300,
            selection: Selection::SteadyState,
            crossover: Crossover::SinglePoint,
            mutation: Mutation::RandomReplace,
            mutation_genes: MutationGenes::Percent(10.0),
            elitism: 1,
            stall_generations: None,
            seed: 0,
            initial: Vec::new(),
        }
    }

    /// Returns the number of genes of every individual.
    #[must_use]
    pub fn genes(&self) -> usize {
        self.bounds.len()
    }

    /// Returns the number of fitness evaluations of a run that is not stopped early:
    /// `population + generations × (population − elitism)`, saturating at `usize::MAX`.
    #[must_use]
    pub fn max_evaluations(&self) -> usize {
        self.generations.saturating_mul(self.population.saturating_sub(self.elitism)).saturating_add(self.population)
    }

    /// Checks the configuration and returns the first problem found.
    ///
    /// # Errors
    ///
    /// Returns the [`GaError`] that describes the first invalid setting.
    pub fn validate(&self) -> Result<(), GaError> {
        let genes = self.genes();
        if genes == 0 {
            return Err(GaError::NoGenes);
        }
        validate_bounds(&self.bounds)?;
        let population = self.population;
        if population < 2 {
            return Err(GaError::PopulationTooSmall { population });
        }
        if population.checked_mul(genes).is_none_or(|n| n > isize::MAX as usize / 8) {
            return Err(GaError::PopulationTooLarge { population, genes });
        }
        if self.parents == 0 {
            return Err(GaError::NoParents);
        }
        if self.parents > population {
            return Err(GaError::TooManyParents { parents: self.parents, population });
        }
        if self.elitism > population {
            return Err(GaError::TooMuchElitism { elitism: self.elitism, population });
        }
        if let Selection::Tournament { size: 0 } = self.selection {
            return Err(GaError::EmptyTournament);
        }
        match self.crossover {
            Crossover::Blend { alpha } if !(alpha.is_finite() && alpha >= 0.0) => {
                return Err(GaError::InvalidBlendAlpha(alpha));
            }
            Crossover::Sbx { eta } if !(eta.is_finite() && eta > 0.0) => {
                return Err(GaError::InvalidSbxEta(eta));
            }
            _ => {}
        }
        match self.mutation {
            Mutation::RandomAdd { min, max } if !(min.is_finite() && max.is_finite() && min <= max) => {
                return Err(GaError::InvalidMutationRange { min, max });
            }
            Mutation::Gaussian { sigma } if !(sigma.is_finite() && sigma >= 0.0) => {
                return Err(GaError::InvalidGaussianSigma(sigma));
            }
            _ => {}
        }
        match self.mutation_genes {
            MutationGenes::Percent(p) if !(p > 0.0 && p <= 100.0) => {
                return Err(GaError::InvalidMutationPercent(p));
            }
            MutationGenes::Count(count) if count == 0 || count > genes => {
                return Err(GaError::InvalidMutationCount { count, genes });
            }
            MutationGenes::Probability(p) if !(0.0..=1.0).contains(&p) => {
                return Err(GaError::InvalidMutationProbability(p));
            }
            _ => {}
        }
        if self.stall_generations == Some(0) {
            return Err(GaError::ZeroStallGenerations);
        }
        if self.initial.len() > population {
            return Err(GaError::TooManyInitialIndividuals { given: self.initial.len(), population });
        }
        validate_initial(&self.initial, &self.bounds)
    }
}

/// Every gene's bounds finite, with a finite range, and not inverted.
pub(crate) fn validate_bounds(bounds: &[(f64, f64)]) -> Result<(), GaError> {
    for (gene, &(lo, hi)) in bounds.iter().enumerate() {
        if !lo.is_finite() || !hi.is_finite() || !(hi - lo).is_finite() {
            return Err(GaError::NonFiniteBounds { gene, lo, hi });
        }
        if lo > hi {
            return Err(GaError::InvertedBounds { gene, lo, hi });
        }
    }
    Ok(())
}

/// Every given individual with one value per gene, inside the bounds.
pub(crate) fn validate_initial(initial: &[Vec<f64>], bounds: &[(f64, f64)]) -> Result<(), GaError> {
    let genes = bounds.len();
    for (individual, genes_of) in initial.iter().enumerate() {
        if genes_of.len() != genes {
            return Err(GaError::InitialIndividualLength { individual, len: genes_of.len(), expected: genes });
        }
        for (gene, (&value, &(lo, hi))) in genes_of.iter().zip(bounds).enumerate() {
            // `!(lo <= value)` also rejects NaN.
            if !(lo <= value && value <= hi) {
                return Err(GaError::InitialGeneOutOfBounds { individual, gene, value, lo, hi });
            }
        }
    }
    Ok(())
}
