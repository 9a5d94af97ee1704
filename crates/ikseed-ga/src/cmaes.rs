//! CMA-ES with restarts: the covariance matrix adaptation evolution strategy (Hansen's
//! `(mu/mu_w, lambda)` form, "The CMA Evolution Strategy: A Tutorial", 2016), for a few real
//! genes with box bounds, maximising like the GA, deterministic for any thread count, with the
//! same cutoff contract ([`Ga::run_with_cutoff`](crate::Ga::run_with_cutoff)).
//!
//! The genes are scaled to `[0, 1]` each (a frozen gene, `lo == hi`, is left out); a sample
//! outside the box is moved onto it and the strategy learns from the moved point (so every point
//! it learns from was evaluated). A run starts from the best of a set of initial points (the
//! given ones and uniform draws), and ends when its step size has shrunk below
//! [`CmaesConfig::tol_x`] or its best value has not risen by more than [`CmaesConfig::tol_fun`]
//! (relative) for [`CmaesConfig::stall_iterations`] iterations: it has converged. It then
//! restarts with twice the population from new uniform draws (IPOP-CMA-ES, Auger and Hansen
//! 2005) while [`CmaesConfig::restarts`] and the evaluation budget allow.
//!
//! [`Cmaes::run_coarse_to_fine`] takes a second, cheaper fitness (a coarse one, such as a lower
//! fidelity of the same model): the restarted search above runs on it within
//! [`CmaesConfig::coarse_evaluations`], and one run on the real fitness refines its best from a
//! step of [`CmaesConfig::refine_sigma`] until converged.

use std::ops::ControlFlow;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::engine::{Best, GUESS_MARGIN, evaluate};
use crate::operators::{is_better, sort_best_first, standard_normal, uniform};
use crate::{GaError, GaResult, GenerationReport, StopReason};

/// The most rounds of initial draws of a run with [`CmaesConfig::start_above`].
pub const START_ROUNDS: usize = 10;

/// The configuration of a CMA-ES run, which maximises a fitness function.
///
/// Start from [`CmaesConfig::new`] and change what differs; [`Cmaes::new`] validates it.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct CmaesConfig {
    /// The inclusive bounds `(lo, hi)` of every gene; `lo == hi` freezes a gene.
    pub bounds: Vec<(f64, f64)>,
    /// The samples per iteration (lambda) of the first run; at least 4. Each restart doubles it.
    pub population: usize,
    /// The samples each iteration learns from (mu) in the first run, the best ones; in
    /// `1..population`, doubled with the population at each restart. `None`: half the
    /// population (Hansen's default). Fewer learn greedier and cost less with a cutoff (the
    /// values of the others are never needed exactly).
    pub parents: Option<usize>,
    /// The initial step size, as a share of every gene's range; in `(0, 1]`.
    pub sigma0: f64,
    /// Points drawn uniformly within the bounds (besides [`initial`](Self::initial)) whose best
    /// is the first run's starting mean; each restart draws as many again.
    pub initial_samples: usize,
    /// Points evaluated first (each with one value per gene, inside the bounds): a warm start
    /// from earlier results.
    pub initial: Vec<Vec<f64>>,
    /// Converged when the step size times the largest standard deviation of the search
    /// distribution is below this share of the genes' ranges; at least 0.
    pub tol_x: f64,
    /// Converged when the best value of the run has not risen by more than this share of its
    /// magnitude for [`stall_iterations`](Self::stall_iterations) iterations; at least 0.
    pub tol_fun: f64,
    /// See [`tol_fun`](Self::tol_fun); at least 1.
    pub stall_iterations: usize,
    /// Restarts after the first run converges (each with twice the population).
    pub restarts: usize,
    /// A run starts only from a point whose value is above this (for a fitness whose low values
    /// are plateaus, as infeasible points often are): while none of its starting points is,
    /// `initial_samples` more are drawn, at most [`START_ROUNDS`] times in all. `None`: any.
    pub start_above: Option<f64>,
    /// The budget: no iteration starts that could take the evaluations beyond it.
    pub max_evaluations: usize,
    /// [`Cmaes::run_coarse_to_fine`]'s budget for the restarted search on the coarse fitness
    /// (within [`max_evaluations`](Self::max_evaluations), below it); 0 runs on the real fitness
    /// only, as [`Cmaes::run_with_cutoff`].
    pub coarse_evaluations: usize,
    /// [`Cmaes::run_coarse_to_fine`]'s initial step, as a share of the ranges, of the run on the
    /// real fitness from the coarse search's best (no restarts); in `(0, 1]`.
    pub refine_sigma: f64,
    /// The seed of the random number generator; equal seeds give bit-identical runs.
    pub seed: u64,
}

impl CmaesConfig {
    /// The defaults for `bounds`: 16 samples per iteration, a step size of 0.2 of the ranges, 100
    /// initial draws, converged at a step of 1e-3 of the ranges or after 20 iterations without
    /// a rise of 1e-4 of the best value, 2 restarts, a budget of 5000 evaluations, seed 0; no
    /// coarse search (`coarse_evaluations` 0), a refining step of 0.02 when one is set.
    #[must_use]
    pub fn new(bounds: Vec<(f64, f64)>) -> Self {
        CmaesConfig {
            bounds,
            population: 16,
            parents: None,
            sigma0: 0.2,
            initial_samples: 100,
            initial: Vec::new(),
            tol_x: 1e-3,
            tol_fun: 1e-4,
            stall_iterations: 20,
            restarts: 2,
            start_above: None,
            max_evaluations: 5000,
            coarse_evaluations: 0,
            refine_sigma: 0.02,
            seed: 0,
        }
    }

    /// Checks the configuration and returns the first problem found.
    ///
    /// # Errors
    ///
    /// The [`GaError`] of the first invalid setting.
    pub fn validate(&self) -> Result<(), GaError> {
        if self.bounds.is_empty() {
            return Err(GaError::NoGenes);
        }
        crate::config::validate_bounds(&self.bounds)?;
        let genes = self.bounds.len();
        if self.population < 4
            || self.population.checked_mul(genes << self.restarts.min(32)).is_none_or(|n| n > 1 << 28)
        {
            return Err(GaError::InvalidSetting(format!(
                "CMA-ES: the population must be at least 4 (and, doubled at each of {} restarts, fit in memory), not {}",
                self.restarts, self.population
            )));
        }
        if let Some(mu) = self.parents
            && !(1..self.population).contains(&mu)
        {
            return Err(GaError::InvalidSetting(format!(
                "CMA-ES: parents must be at least 1 and below the population {}, not {mu}",
                self.population
            )));
        }
        let check =
            |ok: bool, what: &str| if ok { Ok(()) } else { Err(GaError::InvalidSetting(format!("CMA-ES: {what}"))) };
        check(self.sigma0 > 0.0 && self.sigma0 <= 1.0, &format!("sigma0 must be in (0, 1], not {}", self.sigma0))?;
        check(
            self.tol_x >= 0.0 && self.tol_x.is_finite(),
            &format!("tol_x must be finite and at least 0, not {}", self.tol_x),
        )?;
        check(
            self.tol_fun >= 0.0 && self.tol_fun.is_finite(),
            &format!("tol_fun must be finite and at least 0, not {}", self.tol_fun),
        )?;
        check(self.stall_iterations >= 1, "stall_iterations must be at least 1")?;
        check(self.max_evaluations >= 1, "max_evaluations must be at least 1")?;
        check(
            self.coarse_evaluations < self.max_evaluations,
            &format!(
                "coarse_evaluations ({}) must be below max_evaluations ({}), which leaves the refining run its share",
                self.coarse_evaluations, self.max_evaluations
            ),
        )?;
        check(
            self.refine_sigma > 0.0 && self.refine_sigma <= 1.0,
            &format!("refine_sigma must be in (0, 1], not {}", self.refine_sigma),
        )?;
        check(
            self.initial_samples.saturating_add(self.initial.len()) >= 1,
            "there must be at least one initial point (initial_samples or initial)",
        )?;
        check(
            self.initial_samples.checked_mul(genes).is_some_and(|n| n <= 1 << 28),
            &format!("{} initial samples of {genes} genes do not fit in memory", self.initial_samples),
        )?;
        crate::config::validate_initial(&self.initial, &self.bounds)
    }
}

/// A validated CMA-ES configuration, ready to run any number of times.
#[derive(Debug, Clone)]
pub struct Cmaes {
    config: CmaesConfig,
}

impl Cmaes {
    /// Validates `config`.
    ///
    /// # Errors
    ///
    /// The [`GaError`] of the first invalid setting ([`CmaesConfig::validate`]).
    pub fn new(config: CmaesConfig) -> Result<Self, GaError> {
        config.validate()?;
        Ok(Cmaes { config })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &CmaesConfig {
        &self.config
    }

    /// Maximises `fitness`, evaluated in parallel on the current rayon pool.
    pub fn run<F>(&self, fitness: F) -> GaResult
    where
        F: Fn(&[f64]) -> f64 + Sync,
    {
        self.run_with_cutoff(|| (), |(): &mut (), x, _| fitness(x), |_| ControlFlow::Continue(()))
    }

    /// Runs with a fitness told a cutoff below which its exact value cannot matter, as
    /// [`Ga::run_with_cutoff`](crate::Ga::run_with_cutoff): the strategy learns from the best
    /// half of each iteration's samples only (by rank and position), so the cutoff is the worst
    /// of the best half known so far (at first a guess from the last iteration, as the GA's), and
    /// for the starting points, of which only the best is used, the best known so far; the run
    /// is the same, to the bit, as with the exact fitness, for any thread count.
    /// `callback` is called after the initial points (iteration 0) and after every iteration;
    /// [`ControlFlow::Break`] stops the run. The result's `history` holds the best value of
    /// each iteration, `generations` the iterations, `stop` why it ended.
    pub fn run_with_cutoff<S, I, F, C>(&self, init: I, fitness: F, callback: C) -> GaResult
    where
        S: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, &[f64], f64) -> f64 + Sync,
        C: FnMut(&GenerationReport<'_>) -> ControlFlow<()>,
    {
        run_phase(&self.config, &init, &fitness, callback)
    }

    /// Coarse to fine: the restarted search of [`run_with_cutoff`](Self::run_with_cutoff) on
    /// `coarse`, a cheaper fitness of the same genes (ideally one that ranks them as `fine`
    /// does), within [`CmaesConfig::coarse_evaluations`]; then one run on `fine` from the
    /// coarse best (its first point), with a step of [`CmaesConfig::refine_sigma`] and no
    /// restarts, until it converges or the rest of [`CmaesConfig::max_evaluations`] is spent.
    /// Both fitnesses take a cutoff as in `run_with_cutoff`. With `coarse_evaluations` 0 it is
    /// `run_with_cutoff` on `fine`.
    ///
    /// The reports of the coarse search say so ([`GenerationReport::coarse`]; their values are
    /// `coarse`'s), the refining run's continue their iteration and evaluation counts. The
    /// result's best genes and fitness are always `fine`'s (a run stopped in the coarse search
    /// evaluates its best on `fine` once); its history holds the coarse search's values first
    /// ([`GaResult::coarse_generations`] of them). Deterministic as `run_with_cutoff`.
    pub fn run_coarse_to_fine<S, I, FC, F, C>(&self, init: I, coarse: FC, fine: F, mut callback: C) -> GaResult
    where
        S: Send,
        I: Fn() -> S + Sync,
        FC: Fn(&mut S, &[f64], f64) -> f64 + Sync,
        F: Fn(&mut S, &[f64], f64) -> f64 + Sync,
        C: FnMut(&GenerationReport<'_>) -> ControlFlow<()>,
    {
        let c = &self.config;
        if c.coarse_evaluations == 0 {
            return run_phase(c, &init, &fine, callback);
        }
        let first = CmaesConfig { max_evaluations: c.coarse_evaluations, ..c.clone() };
        let mut stopped = false;
        let rough = run_phase(&first, &init, &coarse, |r| {
            let flow = callback(&GenerationReport { coarse: true, ..*r });
            stopped |= flow.is_break();
            flow
        });
        let offset = rough.history.len();
        if stopped {
            let mut s = init();
            let value = fine(&mut s, &rough.best_genes, f64::NEG_INFINITY);
            return GaResult {
                best_fitness: value,
                evaluations: rough.evaluations + 1,
                coarse_generations: offset,
                stop: StopReason::Callback,
                ..rough
            };
        }
        let second = CmaesConfig {
            initial: vec![rough.best_genes.clone()],
            initial_samples: 0,
            sigma0: c.refine_sigma,
            restarts: 0,
            start_above: None,
            max_evaluations: c.max_evaluations - rough.evaluations,
            coarse_evaluations: 0,
            seed: c.seed ^ REFINE_SEED,
            ..c.clone()
        };
        // The refining run's iterations follow the coarse search's.
        let (done, generations) = (rough.evaluations, rough.generations + 1);
        let refined = run_phase(&second, &init, &fine, |r| {
            callback(&GenerationReport {
                generation: r.generation + generations,
                best_generation: r.best_generation + generations,
                evaluations: r.evaluations + done,
                ..*r
            })
        });
        let mut history = rough.history;
        history.extend_from_slice(&refined.history);
        GaResult {
            best_generation: refined.best_generation + generations,
            history,
            evaluations: refined.evaluations + done,
            generations: refined.generations + generations,
            coarse_generations: offset,
            ..refined
        }
    }
}

/// Mixed into the seed of [`Cmaes::run_coarse_to_fine`]'s refining run.
const REFINE_SEED: u64 = 0x5DEE_CE66_D1CE_4E5B;

/// One restarted CMA-ES search with configuration `c`.
fn run_phase<S, I, F, C>(c: &CmaesConfig, init: &I, fitness: &F, mut callback: C) -> GaResult
where
    S: Send,
    I: Fn() -> S + Sync,
    F: Fn(&mut S, &[f64], f64) -> f64 + Sync,
    C: FnMut(&GenerationReport<'_>) -> ControlFlow<()>,
{
    let genes = c.bounds.len();
    let free: Vec<usize> = (0..genes).filter(|&g| c.bounds[g].1 > c.bounds[g].0).collect();
    let n = free.len();
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    let slot_count = (4 * rayon::current_num_threads()).max(1);
    let mut slots: Vec<Option<S>> = (0..slot_count).map(|_| None).collect();
    // Scaled coordinates in [0, 1] (free genes only) to genes.
    let to_genes = |y: &[f64], out: &mut [f64]| {
        for (g, o) in out.iter_mut().enumerate() {
            *o = c.bounds[g].0;
        }
        for (k, &g) in free.iter().enumerate() {
            let (lo, hi) = c.bounds[g];
            out[g] = (lo + y[k] * (hi - lo)).clamp(lo, hi);
        }
    };
    let mut evaluations = 0;
    let mut best_fitness = f64::NAN;
    let mut best_genes = vec![0.0; genes];
    let mut best_generation = 0;
    let mut history = Vec::new();
    let mut iteration = 0;
    let mut stop = StopReason::Completed;
    let mut lambda = c.population;
    let mut cut = Vec::new();

    for run in 0..=c.restarts {
        // Until this run converges: a budget that ends it (or the next run) completes the run.
        stop = StopReason::Completed;
        // The starting points: the given ones (first run only), then uniform draws; more
        // draws while none is above `start_above`.
        let given: &[Vec<f64>] = if run == 0 { &c.initial } else { &[] };
        let mut start = vec![0.0; genes];
        let mut start_value = f64::NAN;
        let mut drawn = 0;
        for round in 0..START_ROUNDS {
            let want = if round == 0 { given.len() + c.initial_samples } else { c.initial_samples };
            let count = want.min(c.max_evaluations.saturating_sub(evaluations));
            if count == 0 {
                break;
            }
            let mut points = vec![0.0; count * genes];
            for (i, p) in points.chunks_exact_mut(genes).enumerate() {
                match given.get(i).filter(|_| round == 0) {
                    Some(g) => p.copy_from_slice(g),
                    None => {
                        for (x, &(lo, hi)) in p.iter_mut().zip(&c.bounds) {
                            *x = uniform(&mut rng, lo, hi);
                        }
                    }
                }
            }
            let mut values = vec![f64::NAN; count];
            cut.resize(count.max(lambda), false);
            // Only the best starting point is used: the best so far is the cutoff.
            let known: &[f64] = if drawn > 0 { std::slice::from_ref(&start_value) } else { &[] };
            let best_start = Best::new(1);
            let cutoff = Some((best_start.reset(known), f64::NEG_INFINITY));
            evaluate(&mut slots, init, fitness, genes, &points, &mut values, &mut cut, cutoff);
            evaluations += count;
            drawn += count;
            let mut order: Vec<usize> = (0..count).collect();
            sort_best_first(&mut order, &values);
            if drawn == count || is_better(values[order[0]], start_value) {
                start_value = values[order[0]];
                start.copy_from_slice(&points[order[0] * genes..(order[0] + 1) * genes]);
            }
            if c.start_above.is_none_or(|t| start_value > t) {
                break;
            }
        }
        if drawn == 0 {
            break;
        }
        if run == 0 || is_better(start_value, best_fitness) {
            best_fitness = start_value;
            best_genes.copy_from_slice(&start);
            best_generation = iteration;
        }
        history.push(start_value);
        let mean: Vec<f64> = free
            .iter()
            .map(|&g| {
                let (lo, hi) = c.bounds[g];
                ((start[g] - lo) / (hi - lo)).clamp(0.0, 1.0)
            })
            .collect();
        let report = GenerationReport {
            generation: iteration,
            best_fitness,
            best_genes: &best_genes,
            best_generation,
            generation_best_fitness: start_value,
            evaluations,
            coarse: false,
        };
        if callback(&report).is_break() {
            stop = StopReason::Callback;
            break;
        }
        if n == 0 {
            break;
        }
        let mu = c.parents.map_or(lambda / 2, |m| m << run);
        let mut state = State::new(mean, c.sigma0, lambda, mu);
        let mut run_best = start_value;
        let mut run_best_at = 0;
        let mut samples = vec![0.0; lambda * n];
        let mut sample_genes = vec![0.0; lambda * genes];
        let mut sample_values = vec![f64::NAN; lambda];
        let best_half = Best::new(state.mu);
        // The first cutoff of an iteration: the last one's worst value it learnt from,
        // lowered by a margin (as the GA's guess; a wrong guess costs evaluations again, never
        // a value).
        let mut guess = f64::NEG_INFINITY;
        let mut k = 0;
        let converged = loop {
            if evaluations + lambda > c.max_evaluations {
                break false;
            }
            k += 1;
            iteration += 1;
            state.sample(&mut rng, &mut samples);
            for (y, x) in samples.chunks_exact(n).zip(sample_genes.chunks_exact_mut(genes)) {
                to_genes(y, x);
            }
            let known = Some((best_half.reset(&[]), guess));
            evaluate(&mut slots, init, fitness, genes, &sample_genes, &mut sample_values, &mut cut, known);
            evaluations += lambda;
            let mut order: Vec<usize> = (0..lambda).collect();
            sort_best_first(&mut order, &sample_values);
            let top = sample_values[order[0]];
            history.push(top);
            if is_better(top, best_fitness) {
                best_fitness = top;
                best_genes.copy_from_slice(&sample_genes[order[0] * genes..(order[0] + 1) * genes]);
                best_generation = iteration;
            }
            if top > run_best + c.tol_fun * run_best.abs() {
                run_best_at = k;
            }
            if is_better(top, run_best) {
                run_best = top;
            }
            // A flat fitness over the best half says nothing of the direction: a larger step
            // (Hansen's rule) to leave the plateau.
            let kth = sample_values[order[state.mu - 1]];
            guess = if kth.is_finite() { kth - GUESS_MARGIN * kth.abs() } else { f64::NEG_INFINITY };
            let flat = sample_values[order[0]] == kth;
            state.update(&order, flat);
            let report = GenerationReport {
                generation: iteration,
                best_fitness,
                best_genes: &best_genes,
                best_generation,
                generation_best_fitness: top,
                evaluations,
                coarse: false,
            };
            if callback(&report).is_break() {
                stop = StopReason::Callback;
                break false;
            }
            if state.spread() < c.tol_x || k - run_best_at >= c.stall_iterations || !state.is_finite() {
                break true;
            }
        };
        if !converged {
            break;
        }
        stop = StopReason::Converged;
        lambda *= 2;
    }
    GaResult {
        best_genes,
        best_fitness,
        best_generation,
        history,
        evaluations,
        generations: iteration,
        stop,
        coarse_generations: 0,
    }
}

/// The search distribution of one run, in scaled coordinates.
struct State {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: Vec<f64>,
    sigma: f64,
    /// The covariance, row-major `n x n`, and its eigendecomposition `B diag(d^2) B^T`.
    cov: Vec<f64>,
    b: Vec<f64>,
    d: Vec<f64>,
    pc: Vec<f64>,
    ps: Vec<f64>,
    /// The unscaled steps `B D z` of the last samples (moved onto the box), row after row.
    steps: Vec<f64>,
    iterations: usize,
}

impl State {
    fn new(mean: Vec<f64>, sigma: f64, lambda: usize, mu: usize) -> State {
        let n = mean.len();
        let nf = n as f64;
        let raw: Vec<f64> = (0..mu).map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln()).collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let mut eye = vec![0.0; n * n];
        for i in 0..n {
            eye[i * n + i] = 1.0;
        }
        State {
            n,
            lambda,
            mu,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            mean,
            sigma,
            cov: eye.clone(),
            b: eye,
            d: vec![1.0; n],
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            steps: vec![0.0; lambda * n],
            iterations: 0,
        }
    }

    /// Draws `lambda` points `mean + sigma B D z`, each moved onto `[0, 1]^n`, into `out`.
    fn sample(&mut self, rng: &mut ChaCha8Rng, out: &mut [f64]) {
        let n = self.n;
        let mut z = vec![0.0; n];
        for k in 0..self.lambda {
            for zi in z.iter_mut() {
                *zi = standard_normal(rng);
            }
            let x = &mut out[k * n..(k + 1) * n];
            for i in 0..n {
                let y: f64 = (0..n).map(|j| self.b[i * n + j] * self.d[j] * z[j]).sum();
                x[i] = (self.mean[i] + self.sigma * y).clamp(0.0, 1.0);
                // The step the strategy learns from: to the point it evaluated.
                self.steps[k * n + i] = (x[i] - self.mean[i]) / self.sigma;
            }
        }
    }

    /// The update from the last samples, `order` their indices best first.
    fn update(&mut self, order: &[usize], flat: bool) {
        let n = self.n;
        self.iterations += 1;
        let mut yw = vec![0.0; n];
        for (w, &k) in self.weights.iter().zip(order) {
            for i in 0..n {
                yw[i] += w * self.steps[k * n + i];
            }
        }
        for i in 0..n {
            self.mean[i] = (self.mean[i] + self.sigma * yw[i]).clamp(0.0, 1.0);
        }
        // C^{-1/2} yw = B D^{-1} B^T yw.
        let bt_yw: Vec<f64> =
            (0..n).map(|j| (0..n).map(|i| self.b[i * n + j] * yw[i]).sum::<f64>() / self.d[j]).collect();
        let cs_factor = (self.cs * (2.0 - self.cs) * self.mueff).sqrt();
        for i in 0..n {
            let inv_sqrt: f64 = (0..n).map(|j| self.b[i * n + j] * bt_yw[j]).sum();
            self.ps[i] = (1.0 - self.cs) * self.ps[i] + cs_factor * inv_sqrt;
        }
        let ps_norm = self.ps.iter().map(|p| p * p).sum::<f64>().sqrt();
        let decay = 1.0 - (1.0 - self.cs).powi(2 * self.iterations as i32);
        let hsig = ps_norm / decay.max(f64::MIN_POSITIVE).sqrt() / self.chi_n < 1.4 + 2.0 / (n as f64 + 1.0);
        let cc_factor = (self.cc * (2.0 - self.cc) * self.mueff).sqrt();
        for i in 0..n {
            self.pc[i] = (1.0 - self.cc) * self.pc[i] + if hsig { cc_factor * yw[i] } else { 0.0 };
        }
        let keep = 1.0 - self.c1 - self.cmu + if hsig { 0.0 } else { self.c1 * self.cc * (2.0 - self.cc) };
        for i in 0..n {
            for j in 0..=i {
                let mut rank_mu = 0.0;
                for (w, &k) in self.weights.iter().zip(order) {
                    rank_mu += w * self.steps[k * n + i] * self.steps[k * n + j];
                }
                let v = keep * self.cov[i * n + j] + self.c1 * self.pc[i] * self.pc[j] + self.cmu * rank_mu;
                self.cov[i * n + j] = v;
                self.cov[j * n + i] = v;
            }
        }
        self.sigma *= ((self.cs / self.damps) * (ps_norm / self.chi_n - 1.0)).exp();
        if flat {
            self.sigma *= (0.2 + self.cs / self.damps).exp();
        }
        self.sigma = self.sigma.min(1.0);
        let (b, d2) = jacobi_eigen(&self.cov, n);
        self.b = b;
        self.d = d2.iter().map(|&e| e.max(1e-300).sqrt()).collect();
    }

    /// The step size times the largest standard deviation of the distribution.
    fn spread(&self) -> f64 {
        let n = self.n;
        self.sigma * (0..n).map(|i| self.cov[i * n + i]).fold(0.0f64, f64::max).sqrt()
    }

    fn is_finite(&self) -> bool {
        self.sigma.is_finite() && self.sigma > 0.0 && self.cov.iter().all(|c| c.is_finite())
    }
}

/// The eigenvectors (the columns of the row-major `B`) and eigenvalues of the symmetric
/// row-major `n x n` matrix `a`, by cyclic Jacobi rotations (exact to rounding for the few
/// genes of a search; deterministic).
fn jacobi_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut m = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _ in 0..64 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i * n + j].powi(2))
            .sum();
        let scale: f64 = (0..n).map(|i| m[i * n + i].powi(2)).sum();
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (m[q * n + q] - m[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let mkp = m[k * n + p];
                    let mkq = m[k * n + q];
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let mpk = m[p * n + k];
                    let mqk = m[q * n + k];
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let eig = (0..n).map(|i| m[i * n + i]).collect();
    (v, eig)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_reconstructs_a_symmetric_matrix() {
        let n = 4;
        let a = [4.0, 1.0, 0.5, 0.0, 1.0, 3.0, 0.2, 0.1, 0.5, 0.2, 2.0, 0.3, 0.0, 0.1, 0.3, 1.0];
        let (v, e) = jacobi_eigen(&a, n);
        for i in 0..n {
            for j in 0..n {
                let r: f64 = (0..n).map(|k| v[i * n + k] * e[k] * v[j * n + k]).sum();
                assert!((r - a[i * n + j]).abs() < 1e-12, "({i}, {j}): {r} vs {}", a[i * n + j]);
            }
        }
    }
}
