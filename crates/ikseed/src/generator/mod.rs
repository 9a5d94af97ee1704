//! The IK seed generator: a genetic algorithm over the trunk and mobile-base variables that
//! maximises the minimum goodness over all targets of a scenario, avoiding collisions.
//!
//! For one gene: decode it into the trunk variables of every seeded step; bring each hand target
//! into its arm-base frame; ask the arm-initial-guess provider for candidates; score each by
//! goodness over the step's online variables; drop colliding ones; take the best per target, and
//! the minimum over all targets as the fitness.
//!
//! The modules, one job each:
//! - this one: the public API ([`SeedGenerator`], its options, events, outputs and errors), the
//!   fitness and the GA run;
//! - `setup`: compiling a scenario against its robot ([`SeedGenerator::new`]);
//! - `plan`: the compiled arms, steps and targets, and the decoding of a gene;
//! - `listing`: a gene's map queries, shared or taken from the cache;
//! - `search`: one target's search (streamed, replayed, best first) and a step's score;
//! - `joint`: the joint choice of a two-handed step whose best candidates collide;
//! - `list_cache`: the cache of complete candidate lists;
//! - `verifier`: whether a candidate counts (collisions, reach), with its [`VerifierConfig`];
//! - `diagnose`: feasibility over sampled genes;
//! - `cache_files`: the map and collision-matrix cache files and the collision checker.

mod cache_files;
mod diagnose;
mod joint;
mod list_cache;
mod listing;
mod plan;
mod search;
mod setup;
mod verifier;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use ikseed_collision::CollisionChecker;
use ikseed_ga::{Cmaes, CmaesConfig, Ga, GaConfig, GaResult, GenerationReport};
use ikseed_kinematics::{Lifter, Model, VarId};
use ikseed_reach::MapError;

pub use cache_files::scenario_mesh_loader;
pub use diagnose::DIAGNOSIS_CANDIDATES;
use list_cache::ListCache;
use listing::ListingScratch;
use plan::{ArmSlot, COPY_FAILURE_SCALE, MARGIN_LEVELS, RobustStep, StepPlan, infeasible, short_margin};
use search::SearchScratch;
pub use verifier::VerifierConfig;
use verifier::{CandidateVerifier, VerifierScratch};

use crate::scenario::{FitnessKind, Optimizer, Scenario};

/// Errors of setting up or running the seed generator; each names the scenario field, joint,
/// link or file at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SeedError {
    /// The scenario file.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The robot model.
    #[error(transparent)]
    Model(#[from] ikseed_kinematics::ModelError),
    /// The arm descriptions.
    #[error(transparent)]
    Arm(#[from] ikseed_reach::ArmError),
    /// A reachability map (opening or reading).
    #[error(transparent)]
    Map(#[from] ikseed_reach::MapError),
    /// A reachability-map build.
    #[error(transparent)]
    Build(#[from] ikseed_reach::BuildError),
    /// The collision layer.
    #[error(transparent)]
    Collision(#[from] ikseed_collision::CollisionError),
    /// The goodness layer.
    #[error(transparent)]
    Goodness(#[from] ikseed_goodness::GoodnessError),
    /// The GA configuration.
    #[error(transparent)]
    Ga(#[from] ikseed_ga::GaError),
    /// The scenario does not fit the robot: an unknown joint, an arm that does not exist, a
    /// range outside the joint limits, a target no gene can reach.
    #[error("{}: {field}: {message}", path.display())]
    Invalid {
        /// The scenario file.
        path: PathBuf,
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A file or folder of the map cache.
    #[error("{}: {error}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

/// Options that are not part of the scenario.
#[derive(Clone, Debug, Default)]
pub struct GeneratorOptions {
    /// Where reachability maps and collision matrices are cached. `None`: the scenario's
    /// `map.cache`, else `$IKSEED_CACHE_DIR`, else `$XDG_CACHE_HOME/ikseed`, else
    /// `~/.cache/ikseed`.
    pub cache_dir: Option<PathBuf>,
    /// Overrides the scenario's GA seed.
    pub rng_seed: Option<u64>,
    /// Overrides the scenario's number of generations.
    pub generations: Option<usize>,
    /// Overrides the scenario's snapshot generations.
    pub snapshots: Option<Vec<usize>>,
    /// The memory of the candidate-list cache, in MiB (`None`: 32 MiB; `Some(0)` turns it off).
    /// The cache only saves work: results are the same to the bit with any size.
    pub candidate_cache_mib: Option<usize>,
    /// Overrides the scenario's optimiser (`[optimizer]`).
    pub optimizer: Option<Optimizer>,
    /// Genes to start from (one per gene, in [`SeedGenerator::genes`] order; moved into their
    /// ranges), e.g. an earlier run's best after a target moved a little: the GA puts them in
    /// its initial population; CMA-ES starts its search there with a step of at most 0.005 of
    /// the ranges and no uniform draws or restarts.
    pub warm_start: Option<Vec<f64>>,
    /// Overrides the scenario's fitness kind (`[fitness] kind`).
    pub fitness: Option<FitnessKind>,
    /// Compiles the robust fitness's checks even when the run maximises the paper's fitness, so
    /// that [`SeedGenerator::fitness_of`] can score a gene both ways (the evaluation's report);
    /// the run is the same.
    pub robust_copies: bool,
}

/// What the generator reports while it sets up (map builds can take a while).
#[derive(Clone, Debug)]
pub enum SetupEvent {
    /// A cached file is used.
    Cached {
        /// What it is.
        what: String,
        /// The file.
        path: PathBuf,
    },
    /// A map build started.
    BuildingMap {
        /// The arm.
        arm: String,
        /// The number of samples.
        samples: u64,
        /// The file being written.
        path: PathBuf,
    },
    /// A map build's progress: `done` of `total` in the current stage.
    MapProgress {
        /// The stage's name.
        stage: String,
        /// Samples done.
        done: u64,
        /// Samples in the stage.
        total: u64,
    },
    /// A cached file is damaged or unreadable and is made again (the new one replaces it
    /// atomically).
    Rebuilding {
        /// What it is.
        what: String,
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The collision matrix is being generated from random states.
    GeneratingAcm {
        /// The number of random states.
        samples: usize,
    },
    /// Something the ecosystem's loaders tolerate was loaded with a warning (a `<mimic>` on a
    /// fixed joint, an SRDF for another robot name); `[robot] strict = true` makes it an error.
    Warning {
        /// The file.
        path: PathBuf,
        /// What was tolerated.
        message: String,
    },
}

/// One gene: a variable, its range, and the seeded step it belongs to (`None`: every step).
#[derive(Clone, Debug, PartialEq)]
pub struct GeneSlot {
    /// The variable.
    pub var: VarId,
    /// Its name.
    pub name: String,
    /// The range.
    pub range: (f64, f64),
    /// The index (into the scenario's steps) of the step it belongs to, or `None` when shared.
    pub step: Option<usize>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct StepOutcome {
    /// The index of the step in the scenario.
    pub step: usize,
    /// Its name.
    pub name: String,
    /// The full robot state (every variable of the model), `None` when a target had no
    /// collision-free candidate.
    pub state: Option<Vec<f64>>,
    /// The goodness of each target (0 without a candidate).
    pub goodness: Vec<f64>,
    /// The number of candidates the provider gave each target.
    pub candidates: Vec<usize>,
}

/// The seeds of one gene: the state per seeded step and the fitness.
#[derive(Clone, Debug, PartialEq)]
pub struct Seeds {
    /// The genes.
    pub genes: Vec<f64>,
    /// The fitness the run maximised: with the paper's fitness, the minimum over all targets of
    /// the weighted goodness when every target has a collision-free candidate, otherwise minus
    /// the share of targets that have none (in [-1, 0)), so that the GA climbs toward feasible
    /// genes; with the robust fitness, that minimum and the copies' goodness when every copy has
    /// the full reach margin, in [-1e-3, 0) when some copy's margin is short, and the paper's
    /// value minus 1e-3 when a target has no candidate.
    pub fitness: f64,
    /// The paper's fitness of the same genes (equal to `fitness` when the run maximised it).
    pub paper_fitness: f64,
    /// One outcome per seeded step, in scenario order.
    pub steps: Vec<StepOutcome>,
}

/// How often random genes reach one target ([`SeedGenerator::diagnose`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TargetDiagnosis {
    /// The step's name.
    pub step: String,
    /// The arm.
    pub arm: String,
    /// The number of random genes tried.
    pub samples: usize,
    /// Genes that give the target at least one candidate.
    pub reached: usize,
    /// Genes that give it a collision-free candidate (other arms of the step at rest) from which
    /// the exact target is reachable (when the scenario checks that).
    pub collision_free: usize,
    /// Candidates examined (up to [`DIAGNOSIS_CANDIDATES`] per gene, until a valid one).
    pub candidates: usize,
    /// Of those, the ones rejected because they collide.
    pub colliding: usize,
    /// Of those, the collision-free ones rejected by the reach check (the exact target is not
    /// reachable from them within the joint limits).
    pub unreachable: usize,
    /// The link (or environment object) pairs the colliding candidates collide in, most frequent
    /// first (at most 5): (first, second, candidates).
    pub colliding_pairs: Vec<(String, String, usize)>,
}

/// The best state of a generation, kept for the evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The generation.
    pub generation: usize,
    /// Its seeds.
    pub seeds: Seeds,
}

/// The output of a GA run.
#[derive(Clone, Debug)]
pub struct SeedRun {
    /// The best seeds found.
    pub best: Seeds,
    /// The generation that found them.
    pub best_generation: usize,
    /// The best fitness of every generation (generation 0 first).
    pub history: Vec<f64>,
    /// The snapshots at the scenario's requested generations.
    pub snapshots: Vec<Snapshot>,
    /// Fitness evaluations made.
    pub evaluations: usize,
    /// The GA's own result.
    pub ga: GaResult,
}

/// Per-thread scratch space of a fitness evaluation.
#[derive(Debug)]
pub struct Scratch {
    q: Vec<f64>,
    /// The share of every arm's query radius the fitness uses: 1, or CMA-ES's coarse search's
    /// `coarse_radius` while it evaluates.
    radius_share: f64,
    /// The order in which steps are scored: `(key, step)`, lowest key first.
    order: Vec<(f64, usize)>,
    /// The chosen candidates of a step's targets, row after row.
    chosen: Vec<f64>,
    listing: ListingScratch,
    search: SearchScratch,
    verify: VerifierScratch,
    /// Per seeded step, the state of its chosen candidates (kept when the robust fitness's checks
    /// are compiled: its copies' IK starts there).
    step_states: Vec<Vec<f64>>,
    /// The robust fitness's IK workspaces (per seeded step), solution and goodness workspace.
    ik: Vec<ikseed_ik::IkWorkspace>,
    ik_out: Vec<f64>,
    ik_goodness: ikseed_goodness::GoodnessWorkspace,
}

/// The largest CMA-ES step, as a share of the gene ranges, of a warm start: small, because the
/// earlier best is near the new one and CMA-ES grows its step when it needs to (front grasp with
/// its targets moved 2 cm, GA seeds 1 to 5: 99.5% of the GA's final after a median of 37
/// evaluations at 0.005, 37 at 0.01, 49 at 0.02, 181 at 0.05; moved 5 cm: 49, 61 and, at 0.05,
/// 265).
pub const WARM_SIGMA: f64 = 0.005;

/// The weight of the goodness estimate against the candidate count in the order of the steps
/// (see [`SeedGenerator::fitness_above`]).
const ORDER_GAMMA: f64 = 8.0;

/// The compiled scenario: robot, providers, collision checker, gene layout.
#[derive(Debug)]
pub struct SeedGenerator {
    scenario: Scenario,
    model: Arc<Model>,
    arms: Vec<ArmSlot>,
    verifier: CandidateVerifier,
    rest: Vec<f64>,
    genes: Vec<GeneSlot>,
    lifter: Option<(Lifter, f64)>,
    steps: Vec<StepPlan>,
    /// The robust fitness's checks, one per seeded step (empty when not compiled).
    robust: Vec<RobustStep>,
    generations: usize,
    rng_seed: u64,
    warm_start: Option<Vec<f64>>,
    lists: Mutex<ListCache>,
    /// The first map error a query met (a block damaged behind a valid checksum): the target
    /// counted as unreached, and [`run`](Self::run) reports it.
    map_error: Mutex<Option<MapError>>,
}

/// The default cache folder for maps and collision matrices.
pub fn default_cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("IKSEED_CACHE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("ikseed");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache").join("ikseed");
    }
    PathBuf::from(".ikseed-cache")
}

impl SeedGenerator {
    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The robot model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The genes.
    pub fn genes(&self) -> &[GeneSlot] {
        &self.genes
    }

    /// The collision checker, if the scenario checks collisions.
    pub fn checker(&self) -> Option<&CollisionChecker> {
        self.verifier.checker()
    }

    /// The settings of the candidate verifier (from the scenario's `[map]` table).
    pub fn verifier_config(&self) -> VerifierConfig {
        self.verifier.config()
    }

    /// The rest state: every variable that is neither a gene nor chosen by the provider.
    pub fn rest_state(&self) -> &[f64] {
        &self.rest
    }

    /// The GA configuration of this scenario (the paper's PyGAD setting with the scenario's
    /// population, parents, generations and seed).
    pub fn ga_config(&self) -> GaConfig {
        let mut c = GaConfig::pygad_paper(self.genes.iter().map(|g| g.range).collect());
        c.population = self.scenario.population;
        c.parents = self.scenario.parents;
        c.generations = self.generations;
        c.seed = self.rng_seed;
        c.stall_generations = self.scenario.stall_generations;
        c.initial = self.warm_start_genes().into_iter().collect();
        c
    }

    /// The CMA-ES configuration of this scenario (`[optimizer] method = "cmaes"`, or the
    /// defaults), seeded by the GA seed; with a warm start, its search starts there. The run
    /// searches coarse first ([`CmaesSpec::coarse_radius`](crate::CmaesSpec::coarse_radius),
    /// `coarse_evaluations`) unless it starts warm or every arm is a pose map.
    pub fn cmaes_config(&self) -> CmaesConfig {
        let spec = match &self.scenario.optimizer {
            Optimizer::Cmaes(spec) => spec.clone(),
            Optimizer::Ga => crate::scenario::CmaesSpec::default(),
        };
        let mut c = spec.config(self.genes.iter().map(|g| g.range).collect(), self.rng_seed);
        // Infeasible genes have fitness -(share of targets without a candidate): plateaus. With
        // the robust fitness a gene that reaches every target but not the full margin is in
        // [-0.001, 0), graded by its margin and goodness: a start.
        c.start_above = Some(match self.scenario.fitness.kind {
            FitnessKind::Paper => 0.0,
            FitnessKind::Robust => -COPY_FAILURE_SCALE,
        });
        if !self.arms.iter().any(|a| a.coarse) {
            // Every arm a pose map: the coarse fitness would be the fitness.
            c.coarse_evaluations = 0;
        }
        if let Some(w) = self.warm_start_genes() {
            c.initial = vec![w];
            c.initial_samples = 0;
            c.sigma0 = c.sigma0.min(WARM_SIGMA);
            c.restarts = 0;
            // Near the earlier best already: no coarse search.
            c.coarse_evaluations = 0;
        }
        c
    }

    /// Sets the random seed of the next runs (overrides the scenario's `ga.seed` and
    /// [`GeneratorOptions::rng_seed`]), e.g. for several runs of one compiled scenario.
    pub fn set_rng_seed(&mut self, seed: u64) {
        self.rng_seed = seed;
    }

    /// Sets (or clears) the genes the run starts from ([`GeneratorOptions::warm_start`]).
    ///
    /// # Errors
    ///
    /// [`SeedError::Invalid`] when their number is not the scenario's number of genes.
    pub fn set_warm_start(&mut self, genes: Option<Vec<f64>>) -> Result<(), SeedError> {
        if let Some(w) = &genes
            && w.len() != self.genes.len()
        {
            return Err(SeedError::Invalid {
                path: self.scenario.path.clone(),
                field: "gene".into(),
                message: format!("the warm start has {} genes, the scenario {}", w.len(), self.genes.len()),
            });
        }
        self.warm_start = genes;
        Ok(())
    }

    /// The warm start's genes, each moved into its range.
    fn warm_start_genes(&self) -> Option<Vec<f64>> {
        let w = self.warm_start.as_ref()?;
        Some(
            w.iter()
                .zip(&self.genes)
                .map(|(&x, g)| if x.is_nan() { g.range.0 } else { x.clamp(g.range.0, g.range.1) })
                .collect(),
        )
    }

    /// Fresh per-thread scratch space.
    pub fn scratch(&self) -> Scratch {
        let targets = self.num_targets();
        Scratch {
            q: self.rest.clone(),
            radius_share: 1.0,
            order: Vec::with_capacity(self.steps.len()),
            chosen: Vec::new(),
            listing: ListingScratch::new(targets),
            search: SearchScratch::new(targets, self.steps[0].targets[0].goodness.workspace()),
            verify: self.verifier.scratch(&self.rest),
            step_states: vec![Vec::new(); self.steps.len()],
            ik: self.robust.iter().map(|r| r.solver.workspace()).collect(),
            ik_out: Vec::new(),
            ik_goodness: self.steps[0].targets[0].goodness.workspace(),
        }
    }

    /// The fitness of a gene: the minimum over all targets of the best collision-free goodness.
    ///
    /// Every target's candidates are listed first; the steps are then scored, the one likely
    /// to be the minimum first (from the goodness of each target's first batch of candidates,
    /// weighed against the list lengths), and a target stops searching at the first
    /// collision-free candidate that reaches the minimum found so far (it cannot lower the
    /// minimum). The result is the same as an exhaustive search ([`seeds`](Self::seeds)), to the
    /// bit, except in one corner: the exhaustive search tries at most 48 candidates per target,
    /// best first, while the early stop checks every candidate above the minimum found so far,
    /// in map order, then at most 48 below it; when candidates above the minimum fail their
    /// checks the two may try different candidates (so the step order, a function of the gene,
    /// can change a value there).
    pub fn fitness(&self, genes: &[f64], s: &mut Scratch) -> f64 {
        self.fitness_above(genes, s, f64::NEG_INFINITY)
    }

    /// [`fitness`](Self::fitness) for a caller that only needs it exactly when it is at least
    /// `cutoff` (the GA's [`Ga::run_with_cutoff`]): below, it returns some value below `cutoff`.
    ///
    /// A positive cutoff lets the search skip every candidate whose goodness is below it (no
    /// collision or reach check: a target whose chosen candidate is below the cutoff makes the
    /// fitness so) and stop at the first target or step found below it. Where the online
    /// variables allow (the trunk before the arm base, the arm's joints, wrist axes through the
    /// wrist centre), a map sample whose goodness bound is below the cutoff is skipped before its
    /// wrist is solved (see the `bound` module): its candidates would be skipped anyway. The
    /// candidates at or above the cutoff come in the same order as in the exhaustive search, so
    /// whenever the fitness is at least `cutoff` the same candidates are chosen and the value is
    /// the same, to the bit. A cutoff of 0 or below changes nothing.
    pub fn fitness_above(&self, genes: &[f64], s: &mut Scratch, cutoff: f64) -> f64 {
        self.fitness_of_kind(self.scenario.fitness.kind == FitnessKind::Robust, genes, s, cutoff)
    }

    /// The fitness of a gene of either kind, whatever the run maximises: `None` for the robust
    /// fitness when its checks were not compiled (a paper-fitness scenario without
    /// [`GeneratorOptions::robust_copies`]).
    pub fn fitness_of(&self, kind: FitnessKind, genes: &[f64], s: &mut Scratch) -> Option<f64> {
        match kind {
            FitnessKind::Paper => Some(self.fitness_of_kind(false, genes, s, f64::NEG_INFINITY)),
            FitnessKind::Robust if !self.robust.is_empty() => {
                Some(self.fitness_of_kind(true, genes, s, f64::NEG_INFINITY))
            }
            FitnessKind::Robust => None,
        }
    }

    /// The fitness kind the run maximises.
    pub fn fitness_kind(&self) -> FitnessKind {
        self.scenario.fitness.kind
    }

    /// The number of perturbed copies the robust fitness solves IK for, over all seeded steps
    /// (0 when its checks were not compiled).
    pub fn num_copies(&self) -> usize {
        self.robust.iter().map(|r| r.copies.len()).sum()
    }

    /// The paper's fitness (`robust` false) or the robust one, exact when at least `cutoff`.
    fn fitness_of_kind(&self, robust: bool, genes: &[f64], s: &mut Scratch, cutoff: f64) -> f64 {
        if !robust {
            return self.paper_fitness(genes, s, cutoff, false);
        }
        let paper = self.paper_fitness(genes, s, cutoff, true);
        self.robust_from_paper(paper, s, cutoff)
    }

    /// The robust fitness of a gene whose paper fitness is `paper`, its steps' chosen states in
    /// the scratch; exact when at least `cutoff` (below it, a value below it).
    fn robust_from_paper(&self, paper: f64, s: &mut Scratch, cutoff: f64) -> f64 {
        let cutoff = if cutoff > 0.0 { cutoff } else { f64::NEG_INFINITY };
        if paper <= 0.0 {
            // A target without a candidate: below every gene that reaches them all.
            paper - COPY_FAILURE_SCALE
        } else if paper < cutoff {
            paper
        } else {
            self.copies_fitness(paper, s, cutoff)
        }
    }

    /// The robust fitness of a gene whose paper fitness `paper` is positive and whose steps'
    /// chosen states are in the scratch. Each copy's margin is the largest level `l` of
    /// [`MARGIN_LEVELS`] at which the evaluation's local IK from the step's state reaches the
    /// copy's targets moved by `l / L` of its offset with every target's goodness above 0 at the
    /// solution (no joint at its limit), tried from the full offset down (local IK is not
    /// monotone in the offset: a copy may be reached at 3/4 and not at 1/2). With every copy at the
    /// full margin, the fitness is the minimum of `paper` and of each copy's weighted goodness at
    /// its solution; otherwise [`short_margin`] of the smallest margin. Exact when at least
    /// `cutoff` (a positive cutoff needs the full margin, so only the full offsets are tried).
    fn copies_fitness(&self, paper: f64, s: &mut Scratch, cutoff: f64) -> f64 {
        let mut fitness = paper;
        let mut margin = MARGIN_LEVELS;
        for (k, (plan, check)) in self.steps.iter().zip(&self.robust).enumerate() {
            for (c, levels) in check.copies.iter().enumerate() {
                // From the full offset down to the first level reached (a copy's margin is the
                // largest level reached: local IK is not monotone in the offset); under a positive
                // cutoff only the full margin counts.
                let lowest = if cutoff > 0.0 { MARGIN_LEVELS } else { 1 };
                let mut reached = 0;
                for level in (lowest..=MARGIN_LEVELS).rev() {
                    let q = &s.step_states[k];
                    s.ik_out.resize(q.len(), 0.0);
                    let solved = check
                        .solver
                        .solve_stream(q, &levels[level - 1], c as u64, &mut s.ik[k], &mut s.ik_out)
                        .is_ok_and(|r| r.converged());
                    if !solved {
                        continue;
                    }
                    let mut value = f64::INFINITY;
                    for target in &plan.targets {
                        let g = target.goodness.evaluate(&s.ik_out, &mut s.ik_goodness).unwrap_or(0.0);
                        value = value.min(target.weight * g);
                    }
                    if value > 0.0 {
                        reached = level;
                        if level == MARGIN_LEVELS {
                            fitness = fitness.min(value);
                        }
                        break;
                    }
                }
                margin = margin.min(reached);
                if cutoff > 0.0 && (margin < MARGIN_LEVELS || fitness < cutoff) {
                    // Below the cutoff: a short margin is negative.
                    return if margin < MARGIN_LEVELS { short_margin(margin, paper) } else { fitness };
                }
            }
        }
        if margin < MARGIN_LEVELS { short_margin(margin, paper) } else { fitness }
    }

    /// The paper's fitness (with `capture`, every step's chosen candidates exhaustively the best,
    /// as [`seeds`](Self::seeds) chooses them, and the step's state kept in the scratch).
    fn paper_fitness(&self, genes: &[f64], s: &mut Scratch, cutoff: f64, capture: bool) -> f64 {
        let cutoff = if cutoff > 0.0 { cutoff } else { f64::NEG_INFINITY };
        let unreached = self.list_candidates(genes, s, true, cutoff > 0.0);
        if unreached > 0 && cutoff > 0.0 {
            // At least `unreached` targets fail: the fitness is at most this, below the cutoff.
            return infeasible(unreached, self.num_targets());
        }
        let mut order = std::mem::take(&mut s.order);
        order.clear();
        let mut first = 0;
        for (k, plan) in self.steps.iter().enumerate() {
            let hits = &s.listing.hits[first..first + plan.targets.len()];
            if hits.iter().all(|&n| n > 0) {
                order.push((hits.iter().sum::<usize>() as f64, k));
            }
            first += plan.targets.len();
        }
        if order.len() > 1 {
            // The first step is searched in full, the others only until a candidate reaches the
            // minimum so far: the cheapest order puts first the step likely to be the minimum,
            // unless its list is much longer. Each step's goodness is estimated from the first
            // batch of each target's candidates (kept for the search, so not computed twice);
            // the key `ln(count) + gamma ln(estimate)` trades the two, as the odds that another
            // step is lower against the ratio of the list lengths. The order changes no value
            // except in the corner described at `fitness`.
            for o in order.iter_mut() {
                let estimate = self.first_batch_estimate(o.1, genes, s);
                o.0 = o.0.ln() + ORDER_GAMMA * estimate.max(f64::MIN_POSITIVE).ln();
            }
        }
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut fitness = f64::INFINITY;
        let mut failed = unreached;
        for &(_, k) in &order {
            // Once a target has failed only feasibility counts: no goodness floor; the robust
            // fitness needs every step's best candidates (its copies start from them).
            let floor = if capture {
                f64::INFINITY
            } else if failed > 0 {
                0.0
            } else {
                fitness
            };
            let f = self.score_step(k, genes, s, floor, cutoff, None);
            if f <= 0.0 {
                failed += 1;
            }
            fitness = fitness.min(f);
            if fitness < cutoff {
                break;
            }
        }
        s.order = order;
        if failed > 0 { infeasible(failed, self.num_targets()) } else { fitness }
    }

    /// The number of targets of all seeded steps.
    pub fn num_targets(&self) -> usize {
        self.steps.iter().map(|p| p.targets.len()).sum()
    }

    /// The first error a map query met since the last call, if any. Maps are opened with every
    /// block's checksum verified, so this only happens for a block damaged behind a valid
    /// checksum (a faulty writer): its queries count as finding no sample, so
    /// [`fitness`](Self::fitness) and [`seeds`](Self::seeds) go on, and [`run`](Self::run)
    /// returns the error instead of a result.
    pub fn take_map_error(&self) -> Option<MapError> {
        self.map_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take()
    }

    /// The seeds of a gene: the chosen state, goodness and candidate count of every seeded step
    /// (an exhaustive search of every target).
    pub fn seeds(&self, genes: &[f64], s: &mut Scratch) -> Seeds {
        // Every target queried (the outcome reports the provider's candidate counts).
        let unreached = self.list_candidates(genes, s, false, false);
        let mut steps = Vec::new();
        let mut fitness = f64::INFINITY;
        let mut failed = 0;
        let mut first = 0;
        for (k, plan) in self.steps.iter().enumerate() {
            let mut out = StepOutcome {
                step: plan.index,
                name: plan.name.clone(),
                state: None,
                goodness: vec![0.0; plan.targets.len()],
                candidates: vec![0; plan.targets.len()],
            };
            let reached = s.listing.hits[first..first + plan.targets.len()].iter().all(|&n| n > 0);
            let f = if reached {
                self.score_step(k, genes, s, f64::INFINITY, f64::NEG_INFINITY, Some(&mut out))
            } else {
                0.0
            };
            if reached && f <= 0.0 {
                failed += 1;
            }
            fitness = fitness.min(f);
            steps.push(out);
            first += plan.targets.len();
        }
        let failed = failed + unreached;
        let paper = if failed > 0 { infeasible(failed, self.num_targets()) } else { fitness };
        let fitness = match self.scenario.fitness.kind {
            FitnessKind::Robust => self.robust_from_paper(paper, s, f64::NEG_INFINITY),
            FitnessKind::Paper => paper,
        };
        Seeds { genes: genes.to_vec(), fitness, paper_fitness: paper, steps }
    }

    /// Runs the GA. `progress` is called after every generation with the generation and the best
    /// fitness so far.
    pub fn run(&self, progress: &mut dyn FnMut(usize, f64)) -> Result<SeedRun, SeedError> {
        self.run_with_reports(&mut |r| {
            progress(r.generation, r.best_fitness);
            std::ops::ControlFlow::Continue(())
        })
    }

    /// Runs the scenario's optimiser (the GA, or CMA-ES: [`Optimizer`]), calling `report` after
    /// every generation or iteration with the optimiser's report (its evaluations and best
    /// genes too); [`ControlFlow::Break`](std::ops::ControlFlow::Break) stops the run there,
    /// with the best found so far.
    pub fn run_with_reports(
        &self,
        report: &mut dyn FnMut(&GenerationReport<'_>) -> std::ops::ControlFlow<()>,
    ) -> Result<SeedRun, SeedError> {
        let wanted: Vec<usize> = self.scenario.snapshots.clone();
        let mut snapshot_genes: Vec<(usize, Vec<f64>)> = Vec::new();
        let mut callback = |r: &GenerationReport<'_>| {
            if wanted.contains(&r.generation) {
                snapshot_genes.push((r.generation, r.best_genes.to_vec()));
            }
            if self.map_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).is_some() {
                return std::ops::ControlFlow::Break(());
            }
            report(r)
        };
        let init = || self.scratch();
        let fitness = |s: &mut Scratch, genes: &[f64], cutoff| self.fitness_above(genes, s, cutoff);
        let result = match &self.scenario.optimizer {
            Optimizer::Ga => Ga::new(self.ga_config())?.run_with_cutoff(init, fitness, &mut callback),
            Optimizer::Cmaes(spec) => {
                // The coarse search's fitness: every query within a share of its radius.
                let coarse = |s: &mut Scratch, genes: &[f64], cutoff| {
                    s.radius_share = spec.coarse_radius;
                    let value = self.fitness_above(genes, s, cutoff);
                    s.radius_share = 1.0;
                    value
                };
                Cmaes::new(self.cmaes_config())?.run_coarse_to_fine(init, coarse, fitness, &mut callback)
            }
        };
        let mut s = self.scratch();
        let best = self.seeds(&result.best_genes, &mut s);
        let snapshots = snapshot_genes
            .into_iter()
            .map(|(generation, genes)| Snapshot { generation, seeds: self.seeds(&genes, &mut s) })
            .collect();
        if let Some(e) = self.take_map_error() {
            return Err(e.into());
        }
        Ok(SeedRun {
            best,
            best_generation: result.best_generation,
            history: result.history.clone(),
            snapshots,
            evaluations: result.evaluations,
            ga: result,
        })
    }

    /// The trunk state of scenario step `step` (which must be seeded) for `genes`: the rest
    /// state with the genes and the lifter coupling applied. `None` when the lifter coupling
    /// has no solution.
    pub fn trunk_state(&self, genes: &[f64], step: usize) -> Option<Vec<f64>> {
        let mut q = self.rest.clone();
        self.decode(genes, step, &mut q).then_some(q)
    }

    /// The arm variables the provider chooses, over all arms of the scenario.
    pub fn arm_variables(&self) -> Vec<VarId> {
        let mut v: Vec<VarId> =
            self.arms.iter().flat_map(|a| a.provider.arm().state_variables().iter().copied()).collect();
        v.sort();
        v.dedup();
        v
    }

    /// The names of all variables, in configuration order.
    pub fn variable_names(&self) -> Vec<String> {
        self.model.variable_names().map(str::to_string).collect()
    }
}
