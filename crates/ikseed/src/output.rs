//! The documents ikseed writes, as typed values: `seeds.json` ([`SeedsDocument`], from a GA
//! run) and `results.json` ([`EvalResults`], from an evaluation). Their keys are declared in
//! alphabetical order, the order the files have always had, so that a document's bytes are a
//! function of its content alone.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::eval::{EvalReport, Tally, spearman};
use crate::generator::{SeedError, SeedGenerator, SeedRun, Seeds, StepOutcome};
use crate::scenario::{FitnessKind, Optimizer};
use ikseed_ga::StopReason;

/// The `format` of `seeds.json`.
pub const SEEDS_FORMAT: &str = "ikseed-seeds-1";

/// `seeds.json`: the best seeds of a run, the snapshots, the history and what made them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedsDocument {
    /// The best seeds.
    pub best: SeedsEntry,
    /// The generation that found them.
    pub best_generation: usize,
    /// The fitness the run maximised, with its copies (`{"kind": "robust", "copies": "faces",
    /// "scale": 1}`); absent for the paper's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fitness: Option<FitnessEntry>,
    /// [`SEEDS_FORMAT`].
    pub format: String,
    /// The GA's setting.
    pub ga: GaEntry,
    /// The best fitness of every generation.
    pub history: Vec<f64>,
    /// The map's grid and the provider's radius.
    pub map: MapEntry,
    /// The model's fingerprint (hexadecimal): seeds are refused for another version of the URDF.
    pub model_fingerprint: String,
    /// The robot's name.
    pub robot: String,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file.
    pub scenario_file: String,
    /// The snapshots at the scenario's generations.
    pub snapshots: Vec<SeedsEntry>,
    /// Every variable of the model, in configuration order.
    pub variables: Vec<String>,
}

/// A robust run's fitness (`[fitness]`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitnessEntry {
    /// The copy set.
    pub copies: String,
    /// `"robust"`.
    pub kind: String,
    /// The copies' share of the perturbation box.
    pub scale: f64,
}

/// The seeds of one gene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedsEntry {
    /// The fitness the run maximised.
    pub fitness: f64,
    /// The generation (snapshots only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generation: Option<usize>,
    /// The genes, in gene order.
    pub genes: Vec<GeneEntry>,
    /// The paper's fitness of the genes, when the run maximised another.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper_fitness: Option<f64>,
    /// One entry per seeded step.
    pub steps: Vec<StepEntry>,
}

/// A gene's value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GeneEntry {
    /// The gene (`joint`, or `joint@step` for a per-step gene).
    pub name: String,
    /// Its value.
    pub value: f64,
}

/// A seeded step's outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepEntry {
    /// The arms of its targets, in target order.
    pub arms: Vec<String>,
    /// The provider's candidate count per target.
    pub candidates: Vec<usize>,
    /// The chosen candidate's goodness per target (0 without one).
    pub goodness: Vec<f64>,
    /// The step's name.
    pub name: String,
    /// The full robot state by joint name (`null` when a target had no candidate).
    pub state: Option<BTreeMap<String, f64>>,
    /// The step's index in the scenario.
    pub step: usize,
}

/// The optimiser's setting of a run (the GA's, or CMA-ES's with `method`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GaEntry {
    /// Fitness evaluations made.
    pub evaluations: usize,
    /// Generations (CMA-ES: iterations) run.
    pub generations: usize,
    /// `"cmaes"` for CMA-ES; absent for the paper's GA.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Parents mating (CMA-ES: the samples it learns from per iteration, of the first run).
    pub parents: usize,
    /// Population (CMA-ES: samples per iteration of the first run).
    pub population: usize,
    /// CMA-ES's coarse search: the share of the map radius it queried within, and how many
    /// leading entries of `history` are its values (a lower fitness); absent without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coarse: Option<CoarseEntry>,
    /// The random seed.
    pub seed: u64,
    /// Why a CMA-ES run ended: `"converged"` (every restart converged) or `"budget"`
    /// (`max_evaluations`); absent for the GA.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop: Option<String>,
}

/// CMA-ES's coarse search in a run ([`GaEntry::coarse`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CoarseEntry {
    /// The leading entries of `history` that are the coarse search's.
    pub generations: usize,
    /// Its share of the map radius.
    pub radius_share: f64,
}

/// The reachability maps' grid and the provider's radius.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapEntry {
    /// Cell size (m).
    pub cell: f64,
    /// Candidate radius (m).
    pub radius: f64,
    /// Grid step (degrees).
    pub step_deg: f64,
}

impl SeedsDocument {
    /// The document of a run of `generator`.
    pub fn new(generator: &SeedGenerator, run: &SeedRun) -> SeedsDocument {
        let names = generator.variable_names();
        let sc = generator.scenario();
        SeedsDocument {
            best: SeedsEntry::new(generator, &names, &run.best, None),
            best_generation: run.best_generation,
            fitness: (generator.fitness_kind() == FitnessKind::Robust).then(|| FitnessEntry {
                copies: sc.fitness.copies.name().into(),
                kind: "robust".into(),
                scale: sc.fitness.scale,
            }),
            format: SEEDS_FORMAT.into(),
            ga: match &sc.optimizer {
                Optimizer::Ga => GaEntry {
                    evaluations: run.evaluations,
                    generations: run.ga.generations,
                    method: None,
                    parents: sc.parents,
                    population: sc.population,
                    coarse: None,
                    seed: generator.ga_config().seed,
                    stop: None,
                },
                Optimizer::Cmaes(spec) => GaEntry {
                    evaluations: run.evaluations,
                    generations: run.ga.generations,
                    method: Some("cmaes".into()),
                    parents: spec.parents.unwrap_or(spec.population / 2),
                    population: spec.population,
                    coarse: (run.ga.coarse_generations > 0).then_some(CoarseEntry {
                        generations: run.ga.coarse_generations,
                        radius_share: spec.coarse_radius,
                    }),
                    seed: generator.ga_config().seed,
                    stop: Some(
                        match run.ga.stop {
                            StopReason::Converged => "converged",
                            StopReason::Callback => "stopped",
                            _ => "budget",
                        }
                        .into(),
                    ),
                },
            },
            history: run.history.clone(),
            map: MapEntry { cell: sc.map_cell, radius: sc.radius, step_deg: sc.map_step.to_degrees() },
            model_fingerprint: format!("{:016x}", generator.model().fingerprint()),
            robot: generator.model().name().to_string(),
            scenario: sc.name.clone(),
            scenario_file: sc.path.display().to_string(),
            snapshots: run
                .snapshots
                .iter()
                .map(|s| SeedsEntry::new(generator, &names, &s.seeds, Some(s.generation)))
                .collect(),
            variables: names,
        }
    }
}

impl SeedsEntry {
    /// The entry of `seeds`; `names` are the model's variables.
    pub fn new(generator: &SeedGenerator, names: &[String], seeds: &Seeds, generation: Option<usize>) -> SeedsEntry {
        SeedsEntry {
            fitness: seeds.fitness,
            generation,
            genes: generator
                .genes()
                .iter()
                .zip(&seeds.genes)
                .map(|(g, &value)| GeneEntry { name: g.name.clone(), value })
                .collect(),
            paper_fitness: (generator.fitness_kind() == FitnessKind::Robust).then_some(seeds.paper_fitness),
            steps: seeds.steps.iter().map(|s| StepEntry::new(generator, names, s)).collect(),
        }
    }
}

impl StepEntry {
    fn new(generator: &SeedGenerator, names: &[String], s: &StepOutcome) -> StepEntry {
        StepEntry {
            arms: generator.scenario().steps[s.step].targets.iter().map(|t| t.arm.clone()).collect(),
            candidates: s.candidates.clone(),
            goodness: s.goodness.clone(),
            name: s.name.clone(),
            state: s.state.as_ref().map(|q| names.iter().cloned().zip(q.iter().copied()).collect()),
            step: s.step,
        }
    }
}

/// `results.json`: one entry per IK mode evaluated.
pub type EvalResults = Vec<EvalEntry>;

/// The evaluation of one IK mode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalEntry {
    /// The rank correlation of fitness and whole-trajectory success over the seeds with a
    /// positive fitness (`null` for fewer than three).
    pub correlation: Option<Correlation>,
    /// The same for the fitness of each kind (`paper`, `robust`), over the seeds whose paper
    /// fitness is positive (every target reached), pooled over every generator run evaluated.
    pub correlation_by_kind: BTreeMap<String, Correlation>,
    /// The IK mode.
    pub mode: String,
    /// The provider's candidate radius the seeds were generated with (m).
    pub radius: f64,
    /// The scenario's name.
    pub scenario: String,
    /// One entry per seed.
    pub seeds: Vec<SeedEvalEntry>,
    /// The step names.
    pub steps: Vec<String>,
    /// The number of trials.
    pub trials: usize,
}

/// Spearman's rank correlation with its one-sided permutation p-value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Correlation {
    /// The number of seeds.
    pub n: usize,
    /// The one-sided p-value (`null` when it cannot be computed).
    pub p_one_sided: Option<f64>,
    /// Spearman's rho.
    pub spearman: f64,
}

/// One seed's success counts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedEvalEntry {
    /// Its fitness (`null` for a baseline without one).
    pub fitness: Option<f64>,
    /// Its fitness of each kind (`paper`, and `robust` when computed; empty for a baseline).
    pub fitness_by_kind: BTreeMap<String, f64>,
    /// The seed's name.
    pub name: String,
    /// Per step.
    pub steps: Vec<TallyEntry>,
    /// Over all steps.
    pub total: TallyEntry,
    /// Whole trajectories.
    pub trajectories: TallyEntry,
}

/// Successes of attempts, with the rate and its 95% Wilson interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TallyEntry {
    /// Attempts.
    pub attempts: u64,
    /// Successes over attempts.
    pub rate: f64,
    /// Successes.
    pub successes: u64,
    /// The 95% Wilson score interval of the rate.
    pub wilson95: [f64; 2],
}

impl From<&Tally> for TallyEntry {
    fn from(t: &Tally) -> TallyEntry {
        let (lo, hi) = t.wilson95();
        TallyEntry { attempts: t.attempts, rate: t.rate(), successes: t.successes, wilson95: [lo, hi] }
    }
}

impl EvalEntry {
    /// The entry of a report of seeds generated with candidate radius `radius`.
    pub fn new(r: &EvalReport, radius: f64) -> EvalEntry {
        EvalEntry {
            correlation: correlation(r),
            correlation_by_kind: [FitnessKind::Paper, FitnessKind::Robust]
                .into_iter()
                .filter_map(|k| Some((kind_name(k).to_string(), correlation_of_kind(r, k)?)))
                .collect(),
            mode: r.mode.name().to_string(),
            radius,
            scenario: r.scenario.clone(),
            seeds: r
                .seeds
                .iter()
                .map(|s| SeedEvalEntry {
                    fitness: s.fitness,
                    fitness_by_kind: s.by_kind.iter().map(|&(k, f)| (kind_name(k).to_string(), f)).collect(),
                    name: s.name.clone(),
                    steps: s.steps.iter().map(TallyEntry::from).collect(),
                    total: (&s.total).into(),
                    trajectories: (&s.trajectories).into(),
                })
                .collect(),
            steps: r.step_names.clone(),
            trials: r.trials,
        }
    }
}

/// Spearman's rho of fitness against whole-trajectory success over a report's seeds with a
/// positive fitness, with its p-value; `None` for fewer than three such seeds.
pub fn correlation(r: &EvalReport) -> Option<Correlation> {
    correlation_of(
        r.seeds.iter().filter_map(|s| s.fitness.filter(|f| *f > 0.0).map(|f| (f, s.trajectories.rate()))).collect(),
    )
}

/// Spearman's rho of `(fitness, success)` points with its p-value; `None` for fewer than three.
fn correlation_of(pts: Vec<(f64, f64)>) -> Option<Correlation> {
    if pts.len() < 3 {
        return None;
    }
    let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
    let (spearman, p_one_sided) = spearman(&x, &y);
    Some(Correlation { n: x.len(), p_one_sided, spearman })
}

/// The name of a fitness kind in documents (`paper`, `robust`).
pub fn kind_name(kind: FitnessKind) -> &'static str {
    match kind {
        FitnessKind::Paper => "paper",
        FitnessKind::Robust => "robust",
    }
}

/// Spearman's rho of the fitness of `kind` against whole-trajectory success over a report's
/// seeds whose paper fitness is positive (every target reached: the robust fitness of such a
/// seed may be negative when a copy's margin is short, and counts), with its p-value; `None` for
/// fewer than three such seeds.
pub fn correlation_of_kind(r: &EvalReport, kind: FitnessKind) -> Option<Correlation> {
    correlation_of(
        r.seeds
            .iter()
            .filter(|s| s.fitness_of(FitnessKind::Paper).is_some_and(|f| f > 0.0))
            .filter_map(|s| Some((s.fitness_of(kind)?, s.trajectories.rate())))
            .collect(),
    )
}

/// The genes of a `seeds.json`'s best seeds, in the order of `genes` (matched by name), for a
/// warm start ([`SeedGenerator::set_warm_start`]): the robot must be the generator's and every
/// gene must be there (the scenario may differ, as after a target moved). Errors name `path`
/// and the field or gene.
pub fn warm_start_genes(generator: &SeedGenerator, text: &str, path: &std::path::Path) -> Result<Vec<f64>, SeedError> {
    let invalid =
        |field: &str, message: String| SeedError::Invalid { path: path.to_path_buf(), field: field.into(), message };
    let doc: serde_json::Value = serde_json::from_str(text).map_err(|e| invalid("", format!("not JSON: {e}")))?;
    if doc["format"] != SEEDS_FORMAT {
        return Err(invalid("format", format!("{} is not \"{SEEDS_FORMAT}\"", doc["format"])));
    }
    let robot = generator.model().name();
    if doc["robot"] != robot {
        return Err(invalid("robot", format!("the seeds were made for robot {}, not '{robot}'", doc["robot"])));
    }
    let given =
        doc["best"]["genes"].as_array().ok_or_else(|| invalid("best.genes", "missing, or not a list".into()))?;
    let mut by_name = BTreeMap::new();
    for (i, g) in given.iter().enumerate() {
        let (Some(name), Some(value)) = (g["name"].as_str(), g["value"].as_f64()) else {
            return Err(invalid(&format!("best.genes[{i}]"), "needs a name and a numeric value".into()));
        };
        if !value.is_finite() {
            return Err(invalid(&format!("best.genes[{i}]"), format!("gene '{name}' is not finite")));
        }
        by_name.insert(name.to_string(), value);
    }
    let names: Vec<String> = generator.genes().iter().map(|g| g.name.clone()).collect();
    if let Some(extra) = by_name.keys().find(|k| !names.contains(k)) {
        return Err(invalid(
            "best.genes",
            format!("gene '{extra}' is not a gene of scenario '{}'", generator.scenario().name),
        ));
    }
    names
        .iter()
        .map(|n| by_name.get(n).copied().ok_or_else(|| invalid("best.genes", format!("gene '{n}' is missing"))))
        .collect()
}
