//! The generation loop: initial population, selection, crossover, mutation, elitism, parallel
//! fitness evaluation, stop criteria and the per-generation callback.

use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::GaError;
use crate::config::{GaConfig, MutationGenes, Selection};
use crate::operators::{crossover, fitness_cmp, is_better, mutate, select, sort_best_first, uniform};

/// A validated genetic-algorithm configuration, ready to run any number of times.
///
/// The algorithm maximises the fitness; a NaN fitness counts as worse than any other value.
#[derive(Debug, Clone)]
pub struct Ga {
    config: GaConfig,
    /// The fixed number of genes mutated per child, if the mutation is not per-gene random.
    mutation_count: Option<usize>,
    /// The per-gene mutation probability, used when `mutation_count` is `None`.
    mutation_probability: f64,
}

/// What the per-generation callback learns after each generation.
#[derive(Debug, Clone, Copy)]
#[non_exhaustive]
pub struct GenerationReport<'a> {
    /// The generation just evaluated: 0 for the initial population, then 1 to
    /// [`GaConfig::generations`].
    pub generation: usize,
    /// The best fitness found so far, in this generation or an earlier one.
    pub best_fitness: f64,
    /// The genes of the best individual found so far.
    pub best_genes: &'a [f64],
    /// The generation in which the best individual so far was first found.
    pub best_generation: usize,
    /// The best fitness in this generation's population (equal to `best_fitness` with elitism).
    pub generation_best_fitness: f64,
    /// The number of fitness evaluations so far.
    pub evaluations: usize,
    /// Whether the values are those of a coarse fitness
    /// ([`Cmaes::run_coarse_to_fine`](crate::Cmaes::run_coarse_to_fine)'s first search), not of
    /// the fitness the run returns.
    pub coarse: bool,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// All configured generations ran.
    Completed,
    /// [`GaConfig::stall_generations`] generations in a row did not improve the best fitness.
    Stalled,
    /// The per-generation callback returned [`ControlFlow::Break`].
    Callback,
    /// A CMA-ES run converged and no restart was left within the budget
    /// ([`Cmaes`](crate::Cmaes)).
    Converged,
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct GaResult {
    /// The genes of the best individual found.
    pub best_genes: Vec<f64>,
    /// Its fitness.
    pub best_fitness: f64,
    /// The generation in which it was first found (0 is the initial population).
    pub best_generation: usize,
    /// The best fitness of every generation's population, the initial population first (so it
    /// holds `generations + 1` values, like PyGAD's `best_solutions_fitness`).
    pub history: Vec<f64>,
    /// The number of fitness evaluations.
    pub evaluations: usize,
    /// The number of generations run after the initial population.
    pub generations: usize,
    /// Why the run ended.
    pub stop: StopReason,
    /// How many leading entries of `history` are values of a coarse fitness
    /// ([`Cmaes::run_coarse_to_fine`](crate::Cmaes::run_coarse_to_fine)); 0 otherwise.
    pub coarse_generations: usize,
}

impl Ga {
    /// Validates `config` and returns a runnable genetic algorithm.
    ///
    /// # Errors
    ///
    /// Returns the [`GaError`] of the first invalid setting (see [`GaConfig::validate`]).
    pub fn new(config: GaConfig) -> Result<Self, GaError> {
        config.validate()?;
        let mutation_count = config.mutation_genes.count(config.genes());
        let mutation_probability = match config.mutation_genes {
            MutationGenes::Probability(p) => p,
            _ => 0.0,
        };
        Ok(Self { config, mutation_count, mutation_probability })
    }

    /// Returns the configuration.
    #[must_use]
    pub fn config(&self) -> &GaConfig {
        &self.config
    }

    /// Runs the algorithm, maximising `fitness`, evaluated in parallel on the current rayon pool
    /// (the global one when called from outside rayon; see [`Ga::run_with_scratch`]).
    pub fn run<F>(&self, fitness: F) -> GaResult
    where
        F: Fn(&[f64]) -> f64 + Sync,
    {
        self.run_with_scratch(|| (), |(): &mut (), genes| fitness(genes))
    }

    /// Runs the algorithm with a fitness function that keeps scratch space made by `init`.
    ///
    /// The scratch values are created lazily, at most a few per rayon thread for the whole run
    /// (four times the pool's thread count at most), and reused across generations; each is used
    /// by one thread at a time. The fitness must not depend on what earlier calls left in the
    /// scratch, or the determinism guarantee is lost.
    ///
    /// Called from outside rayon, the whole run moves onto one thread of the global pool (the
    /// caller waits), so that the generations do not each pay a hand-off to the pool.
    pub fn run_with_scratch<S, I, F>(&self, init: I, fitness: F) -> GaResult
    where
        S: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, &[f64]) -> f64 + Sync,
    {
        let run = || self.run_with_callback(&init, &fitness, |_| ControlFlow::Continue(()));
        if rayon::current_thread_index().is_some() {
            run()
        } else {
            // `scope` runs its closure on a worker of the global pool when called from outside.
            rayon::scope(|_| run())
        }
    }

    /// Runs the algorithm like [`Ga::run_with_scratch`], and calls `callback` on the calling
    /// thread after the evaluation of each generation, the initial population (generation 0)
    /// included; the run stops early when `callback` returns [`ControlFlow::Break`].
    ///
    /// The whole run, callback included, stays on the calling thread. Called from outside rayon,
    /// each generation hands its evaluations to the global pool and waits for them; with a very
    /// cheap fitness, call it inside `pool.install(...)` to avoid that.
    pub fn run_with_callback<S, I, F, C>(&self, init: I, fitness: F, callback: C) -> GaResult
    where
        S: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, &[f64]) -> f64 + Sync,
        C: FnMut(&GenerationReport<'_>) -> ControlFlow<()>,
    {
        self.run_inner(&init, &|s: &mut S, genes: &[f64], _| fitness(s, genes), callback, false)
    }

    /// Runs the algorithm like [`Ga::run_with_callback`] with a fitness that is told, on each
    /// call, a **cutoff** below which its exact value cannot matter, and may stop early there.
    ///
    /// The fitness is called as `fitness(scratch, genes, cutoff)`. When the true fitness is at
    /// least `cutoff` it must return it exactly; when it is below, it may return any value below
    /// `cutoff` (for example a bound found part-way). `cutoff` is `-inf` when every value counts.
    ///
    /// With [`Selection::SteadyState`] only the best `max(parents, elitism)` individuals of a
    /// generation are ever used (as parents, elites and in the report), so the cutoff is the
    /// worst of the best `max(parents, elitism)` fitness values known so far in the generation
    /// (the elites', then those evaluated exactly). From the second generation on, it is at
    /// first a guess instead, the last generation's `max(parents, elitism)`-th best lowered by
    /// 10% of its magnitude, so that the first calls of a generation are cut too; when the
    /// generation's values turn out below the guess, the calls it cut are made again with the
    /// known values' cutoff (the fitness is then called more than once for some individuals).
    /// An individual among the generation's true best is never left below its cutoff, so every
    /// value the algorithm uses is exact, and the run is the same, to the bit, as
    /// [`Ga::run_with_callback`] with the exact fitness, for any thread count.
    /// With the other selections every value counts and the cutoff is always `-inf`.
    ///
    /// ```
    /// use std::ops::ControlFlow;
    /// use ikseed_ga::{Ga, GaConfig};
    ///
    /// // A fitness that is a minimum over terms stops at the first term below the cutoff.
    /// let terms = |x: &[f64]| [-(x[0] - 1.0).powi(2), -(x[1] + 2.0).powi(2), -x[0].abs().min(9.0) * 1e-3];
    /// let mut config = GaConfig::pygad_paper(vec![(-5.0, 5.0); 2]);
    /// config.seed = 3;
    /// let ga = Ga::new(config)?;
    /// let exact = ga.run_with_callback(|| (), |_: &mut (), x| terms(x).into_iter().fold(f64::INFINITY, f64::min), |_| ControlFlow::Continue(()));
    /// let cut = ga.run_with_cutoff(
    ///     || (),
    ///     |_: &mut (), x, cutoff| {
    ///         let mut f = f64::INFINITY;
    ///         for t in terms(x) {
    ///             f = f.min(t);
    ///             if f < cutoff {
    ///                 break; // below the cutoff: any value below it will do
    ///             }
    ///         }
    ///         f
    ///     },
    ///     |_| ControlFlow::Continue(()),
    /// );
    /// assert_eq!(exact, cut);
    /// # Ok::<(), ikseed_ga::GaError>(())
    /// ```
    pub fn run_with_cutoff<S, I, F, C>(&self, init: I, fitness: F, callback: C) -> GaResult
    where
        S: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, &[f64], f64) -> f64 + Sync,
        C: FnMut(&GenerationReport<'_>) -> ControlFlow<()>,
    {
        let cutoff = matches!(self.config.selection, Selection::SteadyState);
        self.run_inner(&init, &fitness, callback, cutoff)
    }

    fn run_inner<S, I, F, C>(&self, init: &I, fitness: &F, mut callback: C, use_cutoff: bool) -> GaResult
    where
        S: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, &[f64], f64) -> f64 + Sync,
        C: FnMut(&GenerationReport<'_>) -> ControlFlow<()>,
    {
        let c = &self.config;
        // The number of best individuals whose values the algorithm uses (with a cutoff).
        let best = use_cutoff.then(|| Best::new(c.parents.max(c.elitism)));
        let n = c.genes();
        let population = c.population;
        let elitism = c.elitism;
        let offspring = population - elitism;
        let mut rng = ChaCha8Rng::seed_from_u64(c.seed);

        // The initial population: the given individuals first, then uniform within the bounds,
        // individual after individual, gene after gene.
        let mut genes = vec![0.0; population * n];
        for (i, genes_of) in genes.chunks_exact_mut(n).enumerate() {
            if let Some(given) = c.initial.get(i) {
                genes_of.copy_from_slice(given);
            } else {
                for (x, &(lo, hi)) in genes_of.iter_mut().zip(&c.bounds) {
                    *x = uniform(&mut rng, lo, hi);
                }
            }
        }
        let mut fitness_of = vec![f64::NAN; population];
        let slot_count = (4 * rayon::current_num_threads()).clamp(1, population);
        let mut slots: Vec<Option<S>> = (0..slot_count).map(|_| None).collect();
        let mut cut = vec![false; population];
        let known = best.as_ref().map(|b| (b.reset(&[]), f64::NEG_INFINITY));
        evaluate(&mut slots, init, fitness, n, &genes, &mut fitness_of, &mut cut, known);
        let mut evaluations = population;

        // Every buffer of the loop, allocated once.
        let mut next_genes = vec![0.0; population * n];
        let mut next_fitness = vec![f64::NAN; population];
        let mut order: Vec<usize> = (0..population).collect();
        let mut rank = vec![0; population];
        let mut parents = vec![0; c.parents];
        let mut gene_scratch = vec![0; n];
        // Capped so that a huge generation count with an early stop cannot exhaust memory.
        let mut history = Vec::with_capacity(c.generations.min(1 << 16) + 1);

        sort_best_first(&mut order, &fitness_of);
        let mut best_fitness = fitness_of[order[0]];
        let mut best_genes = individual(&genes, n, order[0]).to_vec();
        let mut best_generation = 0;
        history.push(best_fitness);
        let report = GenerationReport {
            generation: 0,
            best_fitness,
            best_genes: &best_genes,
            best_generation,
            generation_best_fitness: best_fitness,
            evaluations,
            coarse: false,
        };
        let mut stop = StopReason::Completed;
        let mut completed = 0;
        if callback(&report).is_break() {
            stop = StopReason::Callback;
        }

        let mut stall = 0;
        let mut generation = 0;
        while stop == StopReason::Completed && generation < c.generations {
            generation += 1;
            for (position, &i) in order.iter().enumerate() {
                rank[i] = position;
            }
            select(c.selection, &order, &rank, &mut rng, &mut parents);

            // The elites, best first, keep their genes and their fitness.
            for (e, &i) in order[..elitism].iter().enumerate() {
                next_genes[e * n..(e + 1) * n].copy_from_slice(individual(&genes, n, i));
                next_fitness[e] = fitness_of[i];
            }
            for k in 0..offspring {
                let p1 = individual(&genes, n, parents[k % parents.len()]);
                let p2 = individual(&genes, n, parents[(k + 1) % parents.len()]);
                let child = &mut next_genes[(elitism + k) * n..(elitism + k + 1) * n];
                crossover(c.crossover, p1, p2, &c.bounds, &mut rng, child);
                mutate(
                    c.mutation,
                    self.mutation_count,
                    self.mutation_probability,
                    &c.bounds,
                    &mut rng,
                    &mut gene_scratch,
                    child,
                );
            }
            let (elites, children) = next_fitness.split_at_mut(elitism);
            // A guess of this generation's k-th best value, as a first cutoff: the last
            // generation's, lowered by a margin (children are often a little worse).
            let guess = best.as_ref().map_or(f64::NEG_INFINITY, |b| {
                let last = fitness_of[order[b.k.clamp(1, population) - 1]];
                last - GUESS_MARGIN * last.abs()
            });
            let known = best.as_ref().map(|b| (b.reset(elites), guess));
            evaluate(&mut slots, init, fitness, n, &next_genes[elitism * n..], children, &mut cut, known);
            evaluations += offspring;
            std::mem::swap(&mut genes, &mut next_genes);
            std::mem::swap(&mut fitness_of, &mut next_fitness);

            sort_best_first(&mut order, &fitness_of);
            let generation_best = fitness_of[order[0]];
            history.push(generation_best);
            if is_better(generation_best, best_fitness) {
                best_fitness = generation_best;
                best_genes.copy_from_slice(individual(&genes, n, order[0]));
                best_generation = generation;
                stall = 0;
            } else {
                stall += 1;
            }
            completed = generation;
            let report = GenerationReport {
                generation,
                best_fitness,
                best_genes: &best_genes,
                best_generation,
                generation_best_fitness: generation_best,
                evaluations,
                coarse: false,
            };
            if callback(&report).is_break() {
                stop = StopReason::Callback;
            } else if c.stall_generations.is_some_and(|k| stall >= k) {
                stop = StopReason::Stalled;
            }
        }

        GaResult {
            best_genes,
            best_fitness,
            best_generation,
            history,
            evaluations,
            generations: completed,
            stop,
            coarse_generations: 0,
        }
    }
}

/// Returns the genes of individual `i` of a flat population of `n` genes per individual.
fn individual(genes: &[f64], n: usize, i: usize) -> &[f64] {
    &genes[i * n..(i + 1) * n]
}

/// Evaluates the flat population `genes` (of `n` genes per individual) into `out`, in parallel.
/// Every fitness lands at its individual's index, so the result does not depend on the number
/// of threads; each task has its own scratch slot (created on first use).
///
/// Without `best`, the individuals are cut into at most `slots.len()` contiguous chunks, one task
/// each: the cheapest hand-out for cheap fitness functions.
///
/// With `best = Some((best, guess))`, each evaluation is given as its cutoff (see
/// [`Ga::run_with_cutoff`]) the larger of the worst of the best values known so far and `guess`
/// (the last generation's k-th best), and its value joins them when it is exact (at least the
/// cutoff it was given). If the generation's k-th best then turns out below `guess`, the
/// evaluations cut above it did not all have a safe cutoff: they are evaluated again with the
/// known values' cutoff alone. Either way every value at or above the generation's true k-th
/// best is exact. Here one task per thread claims the individuals one at a time, in index
/// order: each evaluation then knows the values of nearly all the individuals before it, as on
/// one thread (with contiguous chunks a second thread starts in the middle knowing none, so its
/// cutoffs are weaker and cut less), and no thread waits at the generation's end for another's
/// whole chunk. `cut` (as long as `out`) is scratch.
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate<S, I, F>(
    slots: &mut [Option<S>],
    init: &I,
    fitness: &F,
    n: usize,
    genes: &[f64],
    out: &mut [f64],
    cut: &mut [bool],
    best: Option<(&Best, f64)>,
) where
    S: Send,
    I: Fn() -> S + Sync,
    F: Fn(&mut S, &[f64], f64) -> f64 + Sync,
{
    if out.is_empty() {
        return;
    }
    let cut = &mut cut[..out.len()];
    let Some((best, guess)) = best else {
        let per_chunk = out.len().div_ceil(slots.len());
        out.par_chunks_mut(per_chunk).zip(genes.par_chunks(per_chunk * n)).zip(slots.par_iter_mut()).for_each(
            |((out, genes), slot)| {
                let scratch = slot.get_or_insert_with(init);
                for (o, g) in out.iter_mut().zip(genes.chunks_exact(n)) {
                    *o = fitness(scratch, g, f64::NEG_INFINITY);
                }
            },
        );
        return;
    };
    let tasks = rayon::current_num_threads().clamp(1, slots.len());
    let pass = |out: &mut [f64], cut: &mut [bool], slots: &mut [Option<S>], guess: f64, again: bool| {
        let len = out.len();
        let next = AtomicUsize::new(0);
        // The results, written as they come (each claimed index by one task only).
        let results = Mutex::new((out, cut));
        slots[..tasks].par_iter_mut().for_each(|slot| {
            let scratch = slot.get_or_insert_with(init);
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= len {
                    break;
                }
                if again && !lock(&results).1[i] {
                    continue;
                }
                let cutoff = best.cutoff().max(guess);
                let f = fitness(scratch, &genes[i * n..(i + 1) * n], cutoff);
                let below = f < cutoff;
                if !below {
                    best.insert(f);
                }
                let mut r = lock(&results);
                r.0[i] = f;
                r.1[i] = below;
            }
        });
    };
    let guess = if guess.is_nan() { f64::NEG_INFINITY } else { guess };
    pass(out, cut, slots, guess, false);
    if guess > f64::NEG_INFINITY && best.cutoff() < guess && cut.iter().any(|&c| c) {
        pass(out, cut, slots, f64::NEG_INFINITY, true);
    }
}

/// Locks a mutex whose holder cannot leave it inconsistent (a panic only propagates).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// How far below the last generation's k-th best value the first cutoff of a generation is
/// set, relative to its magnitude (see [`evaluate`]). It changes no result, only the work: a
/// higher guess cuts more evaluations short, and more often has to evaluate them again. On the
/// bundled seed-generator scenarios the generation's k-th best falls more than 10% below the
/// last one's in about 7% of the generations of front grasp and 25% of pouring.
pub(crate) const GUESS_MARGIN: f64 = 0.1;

/// The best `k` fitness values known so far in a generation, worst last, shared by the
/// evaluating threads.
pub(crate) struct Best {
    k: usize,
    values: Mutex<Vec<f64>>,
}

impl Best {
    pub(crate) fn new(k: usize) -> Self {
        Best { k, values: Mutex::new(Vec::with_capacity(k + 1)) }
    }

    /// Starts a generation whose `known` values (the elites') are already known.
    pub(crate) fn reset(&self, known: &[f64]) -> &Self {
        lock(&self.values).clear();
        for &f in known {
            self.insert(f);
        }
        self
    }

    /// The worst of the best `k` values, or `-inf` while fewer are known (or it is NaN).
    fn cutoff(&self) -> f64 {
        let values = lock(&self.values);
        match values.get(self.k - 1) {
            Some(&f) if !f.is_nan() => f,
            _ => f64::NEG_INFINITY,
        }
    }

    fn insert(&self, f: f64) {
        let mut values = lock(&self.values);
        let at = values.partition_point(|&v| fitness_cmp(v, f) != std::cmp::Ordering::Less);
        if at < self.k {
            values.insert(at, f);
            values.truncate(self.k);
        }
    }
}
