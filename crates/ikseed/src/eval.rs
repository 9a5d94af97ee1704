//! The paper's evaluation: how often numerical IK succeeds from a seed when the targets are
//! perturbed as the real world perturbs them, per time step and over whole trajectories, with 95%
//! Wilson intervals, for seeds of different fitness side by side.
//!
//! A trial draws one perturbation (the scenario's `[perturbation]`), then solves IK time step by
//! time step over that step's online variables, the trunk held where the seed put it. The first
//! step starts from its seed; each later step from its own seed where it has one, and otherwise
//! from the previous step's solution. Once a step fails, the later steps of that trial are not
//! attempted (the paper's rule). Success is the IK layer's: every position and rotation component
//! within 1e-5 and the joints inside their limits.

use glam::{DAffine3, DMat3, DQuat, DVec3};
use ikseed_ik::{IkConfig, IkSolver, IkTip, Target};
use ikseed_kinematics::{Chain, Model, VarSubset};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::generator::{GeneratorOptions, SeedError, SeedGenerator, SeedRun, Seeds};
use crate::scenario::{FitnessKind, PerturbationMode, PerturbationSpec, Scenario, TargetFrame};

/// How IK is run in the evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkMode {
    /// One local solve from the seed with a fixed iteration budget and no restarts: this
    /// measures the seed.
    Local {
        /// The iteration budget.
        max_iterations: u32,
    },
    /// The solver's full mode, with random restarts within an iteration budget.
    Full {
        /// The total iteration budget.
        max_iterations: u32,
    },
}

impl IkMode {
    /// The IK layer's configuration of this mode, its restarts drawn from `rng_seed`.
    pub fn config(&self, rng_seed: u64) -> IkConfig {
        match *self {
            IkMode::Local { max_iterations } => {
                IkConfig { max_iterations, restarts: false, rng_seed, ..IkConfig::default() }
            }
            IkMode::Full { max_iterations } => {
                IkConfig { max_iterations, restarts: true, rng_seed, ..IkConfig::default() }
            }
        }
    }

    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            IkMode::Local { .. } => "local",
            IkMode::Full { .. } => "full",
        }
    }
}

/// One seed to evaluate: a robot state per seeded step.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedSet {
    /// The name in reports ("gen 7", "best", "random", ...).
    pub name: String,
    /// The generator's fitness, if the seed came from it.
    pub fitness: Option<f64>,
    /// One full state per scenario step that has a seed (`None` for the others).
    pub states: Vec<Option<Vec<f64>>>,
    /// The fitness of each kind of the seed's genes ([`fitness_by_kind`]; empty for a
    /// baseline).
    pub by_kind: Vec<(FitnessKind, f64)>,
}

/// The fitness of each kind of `genes`: the paper's, and the robust one when the generator
/// compiled its copies ([`GeneratorOptions::robust_copies`], which the evaluation's plan sets).
pub fn fitness_by_kind(generator: &SeedGenerator, genes: &[f64]) -> Vec<(FitnessKind, f64)> {
    let mut s = generator.scratch();
    [FitnessKind::Paper, FitnessKind::Robust]
        .into_iter()
        .filter_map(|k| generator.fitness_of(k, genes, &mut s).map(|f| (k, f)))
        .collect()
}

/// Successes and attempts, with the Wilson interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Tally {
    /// Successes.
    pub successes: u64,
    /// Attempts.
    pub attempts: u64,
}

impl Tally {
    /// The success rate (0 without attempts).
    pub fn rate(&self) -> f64 {
        if self.attempts == 0 { 0.0 } else { self.successes as f64 / self.attempts as f64 }
    }

    /// The 95% Wilson score interval of the success rate.
    pub fn wilson95(&self) -> (f64, f64) {
        wilson(self.successes, self.attempts, 1.959_963_984_540_054)
    }
}

/// The Wilson score interval for `k` successes in `n` trials at normal quantile `z`.
pub fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n = n as f64;
    let p = k as f64 / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At k = 0 and k = n the interval touches 0 or 1 exactly (the formula rounds to 1 - 1e-16).
    let lo = if k == 0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if k as f64 == n { 1.0 } else { (centre + half).min(1.0) };
    (lo, hi)
}

/// The results of one seed in one IK mode.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedResult {
    /// The seed's name.
    pub name: String,
    /// Its fitness, if any.
    pub fitness: Option<f64>,
    /// Its fitness of each kind (as [`SeedSet::by_kind`]).
    pub by_kind: Vec<(FitnessKind, f64)>,
    /// Per step.
    pub steps: Vec<Tally>,
    /// All steps together.
    pub total: Tally,
    /// Whole trajectories (every step of a trial solved).
    pub trajectories: Tally,
}

impl SeedResult {
    /// Its fitness of `kind`, if it has one.
    pub fn fitness_of(&self, kind: FitnessKind) -> Option<f64> {
        self.by_kind.iter().find(|e| e.0 == kind).map(|e| e.1)
    }
}

/// A full evaluation report.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalReport {
    /// The scenario's name.
    pub scenario: String,
    /// The step names.
    pub step_names: Vec<String>,
    /// The number of trials.
    pub trials: usize,
    /// The IK mode.
    pub mode: IkMode,
    /// One result per seed, in the order given.
    pub seeds: Vec<SeedResult>,
}

/// One trial's perturbation: a position offset and a rotation, and how it is applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// The position offset (m).
    pub offset: DVec3,
    /// Roll, pitch and yaw of the rotation offset (rad).
    pub rpy: DVec3,
}

/// The perturbation of trial `trial` of a run with `rng_seed`: uniform in the scenario's bounds,
/// drawn from its own ChaCha stream so that a trial's perturbation does not depend on the others
/// (nor on the thread that runs it).
pub fn sample_perturbation(spec: &PerturbationSpec, rng_seed: u64, trial: u64) -> Perturbation {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed);
    rng.set_stream(trial);
    let mut u = |b: f64| if b > 0.0 { rng.random_range(-b..=b) } else { 0.0 };
    let offset = DVec3::new(u(spec.position), u(spec.position), u(spec.position));
    let rpy = DVec3::new(u(spec.rotation), u(spec.rotation), u(spec.rotation));
    Perturbation { offset, rpy }
}

/// Applies a perturbation to a target pose at step `step` of `steps`: the position moves by the
/// offset and the orientation turns by the rotation (in the world frame, about the target's own
/// position); in `ramp` mode both are scaled by `step / (steps - 1)`.
pub fn perturb(pose: &DAffine3, p: &Perturbation, mode: PerturbationMode, step: usize, steps: usize) -> DAffine3 {
    let s = match mode {
        PerturbationMode::Object => 1.0,
        PerturbationMode::Ramp => {
            if steps > 1 {
                step as f64 / (steps - 1) as f64
            } else {
                1.0
            }
        }
    };
    let r = DMat3::from_euler(glam::EulerRot::ZYX, p.rpy.z * s, p.rpy.y * s, p.rpy.x * s);
    DAffine3::from_mat3_translation(r * pose.matrix3, pose.translation + p.offset * s)
}

/// A compiled step of the evaluation.
struct EvalStep {
    solver: IkSolver,
    /// The unperturbed target of each tip, and whether it is perturbed.
    targets: Vec<(DAffine3, bool)>,
}

/// The evaluator of one scenario.
pub struct Evaluator<'a> {
    generator: &'a SeedGenerator,
    steps: Vec<EvalStep>,
    perturbation: PerturbationSpec,
}

impl std::fmt::Debug for Evaluator<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Evaluator").field("steps", &self.steps.len()).finish_non_exhaustive()
    }
}

impl<'a> Evaluator<'a> {
    /// Compiles the IK problem of every step of the generator's scenario in `mode`.
    pub fn new(generator: &'a SeedGenerator, mode: IkMode, rng_seed: u64) -> Result<Evaluator<'a>, SeedError> {
        let sc = generator.scenario();
        let model = generator.model();
        let invalid = |field: &str, message: String| SeedError::Invalid {
            path: sc.path.clone(),
            field: field.to_string(),
            message,
        };
        let perturbation = sc.perturbation.clone().unwrap_or(PerturbationSpec {
            position: 0.0,
            rotation: 0.0,
            mode: PerturbationMode::Object,
            arms: Vec::new(),
        });
        let arms = ikseed_reach::ArmsFile::read(&sc.arms)?;
        let mut steps = Vec::new();
        for (k, spec) in sc.steps.iter().enumerate() {
            let mut online = Vec::new();
            let mut tips = Vec::new();
            let mut targets = Vec::new();
            for entry in &spec.online {
                match entry.strip_prefix("arm:") {
                    Some(a) => {
                        online.extend(ikseed_reach::Arm::new(model, arms.arm(a)?)?.state_variables().iter().copied())
                    }
                    None => online.push(
                        model
                            .variable_id(entry)
                            .map_err(|_| invalid(&format!("step[{k}].online"), format!("no variable '{entry}'")))?,
                    ),
                }
            }
            online.sort();
            online.dedup();
            for t in &spec.targets {
                let arm = ikseed_reach::Arm::new(model, arms.arm(&t.arm)?)?;
                let tip = match t.frame {
                    TargetFrame::Hand => arm.hand_link(),
                    TargetFrame::Grasp => arm.grasp_link().ok_or_else(|| {
                        invalid(&format!("step[{k}].target"), format!("arm '{}' has no grasp_link", t.arm))
                    })?,
                };
                tips.push(IkTip::new(Chain::from_root(model, tip)?));
                let pose = DAffine3::from_rotation_translation(
                    DQuat::from_xyzw(t.quat[0], t.quat[1], t.quat[2], t.quat[3]),
                    DVec3::from_array(t.xyz),
                );
                let perturbed = perturbation.moves(&t.arm);
                targets.push((pose, perturbed));
            }
            let solver = IkSolver::new(model, tips, VarSubset::new(model, &online)?, mode.config(rng_seed))
                .map_err(|e| invalid(&format!("step[{k}]"), e.to_string()))?;
            steps.push(EvalStep { solver, targets });
        }
        if sc.steps.first().is_some_and(|s| !s.seed) {
            return Err(invalid("step[0].seed", "the first step needs a seed: IK has nothing to start from".into()));
        }
        Ok(Evaluator { generator, steps, perturbation })
    }

    /// Runs `trials` trials of every seed (in parallel over trials; the result does not depend
    /// on the thread count). A seed with a state of the wrong length or a value that is not
    /// finite is an error naming the seed, step and variable: never a row of failures.
    pub fn run(&self, seeds: &[SeedSet], trials: usize, rng_seed: u64, mode: IkMode) -> Result<EvalReport, SeedError> {
        let model = self.generator.model();
        let sc = self.generator.scenario();
        for seed in seeds {
            for (k, state) in seed.states.iter().enumerate() {
                let Some(q) = state else { continue };
                let invalid = |message: String| SeedError::Invalid {
                    path: sc.path.clone(),
                    field: format!("seed '{}', step '{}'", seed.name, sc.steps.get(k).map_or("?", |s| s.name.as_str())),
                    message,
                };
                if q.len() != model.num_variables() {
                    return Err(invalid(format!("{} values for {} variables", q.len(), model.num_variables())));
                }
                if let Some((i, x)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                    return Err(invalid(format!("variable '{}' is {x}", model.variables()[i].name)));
                }
            }
        }
        let n = self.steps.len();
        let results = seeds
            .iter()
            .map(|seed| {
                let per_trial: Vec<(Vec<Option<bool>>, bool)> = (0..trials as u64)
                    .into_par_iter()
                    .map_init(
                        || {
                            (
                                self.steps.iter().map(|s| s.solver.workspace()).collect::<Vec<_>>(),
                                Vec::new(),
                                Vec::new(),
                            )
                        },
                        |(ws, q, out), trial| self.trial(seed, rng_seed, trial, ws, q, out),
                    )
                    .collect();
                let mut steps = vec![Tally::default(); n];
                let mut total = Tally::default();
                let mut trajectories = Tally::default();
                for (outcome, whole) in &per_trial {
                    for (k, o) in outcome.iter().enumerate() {
                        if let Some(ok) = o {
                            steps[k].attempts += 1;
                            total.attempts += 1;
                            if *ok {
                                steps[k].successes += 1;
                                total.successes += 1;
                            }
                        }
                    }
                    trajectories.attempts += 1;
                    trajectories.successes += *whole as u64;
                }
                SeedResult {
                    name: seed.name.clone(),
                    fitness: seed.fitness,
                    by_kind: seed.by_kind.clone(),
                    steps,
                    total,
                    trajectories,
                }
            })
            .collect();
        Ok(EvalReport {
            scenario: self.generator.scenario().name.clone(),
            step_names: self.generator.scenario().steps.iter().map(|s| s.name.clone()).collect(),
            trials,
            mode,
            seeds: results,
        })
    }

    /// One trial: the outcome of every step (`None`: not attempted) and whether the whole
    /// trajectory succeeded.
    fn trial(
        &self,
        seed: &SeedSet,
        rng_seed: u64,
        trial: u64,
        ws: &mut [ikseed_ik::IkWorkspace],
        q: &mut Vec<f64>,
        out: &mut Vec<f64>,
    ) -> (Vec<Option<bool>>, bool) {
        let p = sample_perturbation(&self.perturbation, rng_seed, trial);
        let n = self.steps.len();
        let mut outcome = vec![None; n];
        let mut targets: Vec<Target> = Vec::new();
        for (k, step) in self.steps.iter().enumerate() {
            match &seed.states[k] {
                Some(s) => {
                    q.clear();
                    q.extend_from_slice(s);
                }
                None if k == 0 => return (outcome, false),
                None => {}
            }
            targets.clear();
            targets.extend(step.targets.iter().map(|(pose, perturbed)| {
                Target::Pose(if *perturbed { perturb(pose, &p, self.perturbation.mode, k, n) } else { *pose })
            }));
            out.resize(q.len(), 0.0);
            let ok = match step.solver.solve_stream(q, &targets, trial, &mut ws[k], out) {
                Ok(report) => report.converged(),
                Err(_) => false,
            };
            outcome[k] = Some(ok);
            if !ok {
                return (outcome, false);
            }
            std::mem::swap(q, out);
        }
        (outcome, true)
    }
}

/// The most GA runs one evaluation makes ([`EvalPlan::runs_sets`]; `ikseed eval --ga-seeds`).
pub const MAX_GA_RUNS: usize = 1000;

/// What an evaluation runs, checked before any work (`ikseed eval` and the Python package's
/// `evaluate` both make one): the generations of a GA run to evaluate (numbers, or `best`; by
/// default the scenario's snapshots and the best), the baselines (`random`, `mid`, `zero`;
/// `none` or empty for none; none twice) and the IK modes (`local`, `full` or `both`).
///
/// ```
/// # use ikseed::eval::EvalPlan;
/// # let scenario = ikseed::Scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/scenarios/front-grasp.toml")).unwrap();
/// let plan = EvalPlan::new(&scenario, Some(&["7".into(), "best".into()]), &["random".into()], "both", 30, 200).unwrap();
/// assert_eq!((plan.snapshots.clone(), plan.best, plan.modes.len()), (vec![7], true, 2));
/// let e = EvalPlan::new(&scenario, Some(&["seven".into()]), &[], "local", 30, 200).unwrap_err();
/// assert_eq!(e.to_string(), "generations: 'seven' is not a number or 'best'");
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct EvalPlan {
    /// The GA generations whose best seeds are evaluated.
    pub snapshots: Vec<usize>,
    /// Whether the run's best seeds are evaluated too.
    pub best: bool,
    /// The baselines, in the order given.
    pub baselines: Vec<String>,
    /// The IK modes.
    pub modes: Vec<IkMode>,
}

/// An option of an [`EvalPlan`] that cannot be used: `option` is `generations`, `baselines`,
/// `mode` or `ga-seeds` (a caller adds its own spelling, such as `--`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{option}: {message}")]
pub struct PlanError {
    /// The option.
    pub option: &'static str,
    /// What is wrong.
    pub message: String,
}

impl EvalPlan {
    /// The plan for `scenario`; `generations` `None` takes its snapshots and the best.
    pub fn new(
        scenario: &Scenario,
        generations: Option<&[String]>,
        baselines: &[String],
        mode: &str,
        local_iters: u32,
        full_iters: u32,
    ) -> Result<EvalPlan, PlanError> {
        let err = |option: &'static str, message: String| PlanError { option, message };
        let default: Vec<String> = scenario.snapshots.iter().map(|g| g.to_string()).chain(["best".into()]).collect();
        let (mut snapshots, mut best) = (Vec::new(), false);
        for g in generations.unwrap_or(&default) {
            match g.trim() {
                "best" => best = true,
                x => {
                    let n: usize =
                        x.parse().map_err(|_| err("generations", format!("'{x}' is not a number or 'best'")))?;
                    if n > scenario.generations {
                        return Err(err(
                            "generations",
                            format!(
                                "generation {n} is past the scenario's last, {} (ga.generations in {})",
                                scenario.generations,
                                scenario.path.display()
                            ),
                        ));
                    }
                    snapshots.push(n);
                }
            }
        }
        let mut names: Vec<String> = Vec::new();
        for b in baselines.iter().map(|b| b.trim()).filter(|b| *b != "none" && !b.is_empty()) {
            if !matches!(b, "random" | "mid" | "zero") {
                return Err(err("baselines", format!("unknown baseline '{b}' (random, mid, zero, none)")));
            }
            if names.iter().any(|n| n == b) {
                return Err(err("baselines", format!("'{b}' is given twice")));
            }
            names.push(b.to_string());
        }
        let (local, full) =
            (IkMode::Local { max_iterations: local_iters }, IkMode::Full { max_iterations: full_iters });
        let modes = match mode {
            "local" => vec![local],
            "full" => vec![full],
            "both" => vec![local, full],
            m => return Err(err("mode", format!("'{m}' is not local, full or both"))),
        };
        Ok(EvalPlan { snapshots, best, baselines: names, modes })
    }

    /// The generator options of the plan's GA run: the snapshots, and without `best` a run only
    /// up to the last of them (the earlier generations of a run do not depend on how many
    /// follow).
    pub fn generator_options(&self, rng_seed: u64, cache_dir: Option<std::path::PathBuf>) -> GeneratorOptions {
        GeneratorOptions {
            cache_dir,
            rng_seed: Some(rng_seed),
            generations: (!self.best).then(|| self.snapshots.iter().copied().max().unwrap_or(0)),
            snapshots: Some(self.snapshots.clone()),
            robust_copies: true,
            ..GeneratorOptions::default()
        }
    }

    /// The seed sets of a GA run: its snapshots (`gen N`), then its best (`best (gen N)`) when
    /// the plan asks for it.
    pub fn run_sets(&self, generator: &SeedGenerator, run: &SeedRun) -> Vec<SeedSet> {
        let mut sets: Vec<SeedSet> =
            run.snapshots.iter().map(|s| seed_set(generator, &format!("gen {}", s.generation), &s.seeds)).collect();
        if self.best {
            sets.push(seed_set(generator, &format!("best (gen {})", run.best_generation), &run.best));
        }
        sets
    }

    /// Checks the GA seeds of an evaluation over several runs ([`runs_sets`](Self::runs_sets)):
    /// at most [`MAX_GA_RUNS`], none twice.
    ///
    /// ```
    /// # use ikseed::eval::EvalPlan;
    /// assert!(EvalPlan::check_ga_seeds(&[1, 2, 3]).is_ok());
    /// let e = EvalPlan::check_ga_seeds(&[1, 2, 1]).unwrap_err();
    /// assert_eq!(e.to_string(), "ga-seeds: 1 is given twice (at 1 and 3): the runs would be the same");
    /// ```
    pub fn check_ga_seeds(ga_seeds: &[u64]) -> Result<(), PlanError> {
        let err = |message: String| PlanError { option: "ga-seeds", message };
        if ga_seeds.len() > MAX_GA_RUNS {
            return Err(err(format!("at most {MAX_GA_RUNS} runs, got {}", ga_seeds.len())));
        }
        if let Some((i, s)) = ga_seeds.iter().enumerate().find(|(i, s)| ga_seeds[..*i].contains(s)) {
            let first = ga_seeds.iter().position(|x| x == s).unwrap_or(0);
            return Err(err(format!(
                "{s} is given twice (at {} and {}): the runs would be the same",
                first + 1,
                i + 1
            )));
        }
        Ok(())
    }

    /// The seed sets of one GA run per seed of `ga_seeds`, each named `GA s: gen N` and `GA s:
    /// best (gen N)` ([`run_sets`](Self::run_sets)), in order; with no seeds, one run with the
    /// generator's own seed, named as `run_sets` names them. `run` makes a run (it is given the
    /// GA seed, `None` for the generator's own), so a caller can report progress and time it.
    pub fn runs_sets<E>(
        &self,
        generator: &mut SeedGenerator,
        ga_seeds: &[u64],
        mut run: impl FnMut(&SeedGenerator, Option<u64>) -> Result<SeedRun, E>,
    ) -> Result<Vec<SeedSet>, E> {
        if ga_seeds.is_empty() {
            let r = run(generator, None)?;
            return Ok(self.run_sets(generator, &r));
        }
        let mut sets = Vec::new();
        for &seed in ga_seeds {
            generator.set_rng_seed(seed);
            let r = run(generator, Some(seed))?;
            sets.extend(self.run_sets(generator, &r).into_iter().map(|mut set| {
                set.name = format!("GA {seed}: {}", set.name);
                set
            }));
        }
        Ok(sets)
    }

    /// Appends the plan's baselines to `sets`; returns why each one that cannot be made was
    /// skipped (`baseline 'mid' skipped: ...`).
    pub fn add_baselines(&self, generator: &SeedGenerator, rng_seed: u64, sets: &mut Vec<SeedSet>) -> Vec<String> {
        let mut skipped = Vec::new();
        for b in &self.baselines {
            match baseline(generator, b, rng_seed) {
                Ok(s) => sets.push(s),
                Err(why) => skipped.push(format!("baseline '{b}' skipped: {why}")),
            }
        }
        skipped
    }
}

/// The seed sets of a generator run: its snapshots and best, as `seeds.json` gives them.
pub fn seed_set(generator: &SeedGenerator, name: &str, seeds: &Seeds) -> SeedSet {
    let n = generator.scenario().steps.len();
    let mut states = vec![None; n];
    for s in &seeds.steps {
        states[s.step] = s.state.clone();
    }
    SeedSet {
        name: name.to_string(),
        fitness: Some(seeds.fitness),
        states,
        by_kind: fitness_by_kind(generator, &seeds.genes),
    }
}

/// The seed sets of a `seeds.json` written by `ikseed seed` (format `ikseed-seeds-1`): its
/// snapshots, named `gen N`, and its best, named `best (gen N)`, as [`seed_set`] makes them from
/// a run. Seeds made for another scenario (its name), robot (its name and, when the file records
/// it, its model fingerprint) or variable list are refused, as is any value that is missing, not
/// a number or not finite; errors name the file and the field.
pub fn seeds_from_json(
    generator: &SeedGenerator,
    text: &str,
    path: &std::path::Path,
) -> Result<Vec<SeedSet>, SeedError> {
    let mut sets = seed_sets_from_json(generator.scenario(), generator.model(), text, path)?;
    // The fitness of each kind, from the genes when the file has every one of them.
    let doc: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
    let entries = doc["snapshots"].as_array().into_iter().flatten().chain(std::iter::once(&doc["best"]));
    for (set, entry) in sets.iter_mut().zip(entries) {
        let given: Vec<(&str, f64)> = entry["genes"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|g| Some((g["name"].as_str()?, g["value"].as_f64().filter(|x| x.is_finite())?)))
            .collect();
        let genes: Option<Vec<f64>> = generator
            .genes()
            .iter()
            .map(|slot| given.iter().find(|(n, _)| *n == slot.name).map(|&(_, v)| v.clamp(slot.range.0, slot.range.1)))
            .collect();
        if let Some(genes) = genes {
            set.by_kind = fitness_by_kind(generator, &genes);
        }
    }
    Ok(sets)
}

/// [`seeds_from_json`] for a scenario and its robot model (loaded with the scenario's virtual
/// base), without a generator: what `ikseed view` draws.
pub fn seed_sets_from_json(
    sc: &Scenario,
    model: &Model,
    text: &str,
    path: &std::path::Path,
) -> Result<Vec<SeedSet>, SeedError> {
    let invalid =
        |field: &str, message: String| SeedError::Invalid { path: path.to_path_buf(), field: field.into(), message };
    let doc: serde_json::Value = serde_json::from_str(text).map_err(|e| invalid("", format!("not JSON: {e}")))?;
    if doc["format"] != "ikseed-seeds-1" {
        return Err(invalid("format", format!("{} is not \"ikseed-seeds-1\"", doc["format"])));
    }
    if doc["scenario"] != sc.name.as_str() {
        return Err(invalid(
            "scenario",
            format!("the seeds were made for scenario {}, not '{}'", doc["scenario"], sc.name),
        ));
    }
    if doc["robot"] != model.name() {
        return Err(invalid(
            "robot",
            format!("the seeds were made for robot {}, not '{}'", doc["robot"], model.name()),
        ));
    }
    if let Some(fp) = doc.get("model_fingerprint").and_then(|f| f.as_str()) {
        let ours = format!("{:016x}", model.fingerprint());
        if fp != ours {
            return Err(invalid(
                "model_fingerprint",
                format!(
                    "the seeds were made for another version of robot '{}' ({fp}, the URDF now gives {ours})",
                    model.name()
                ),
            ));
        }
    }
    let names: Vec<String> = model.variable_names().map(str::to_string).collect();
    let vars: Vec<&str> =
        doc["variables"].as_array().map(|v| v.iter().filter_map(|x| x.as_str()).collect()).unwrap_or_default();
    if vars != names.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(invalid(
            "variables",
            "the seeds' variables are not the robot's (another robot or virtual base)".into(),
        ));
    }
    let set = |v: &serde_json::Value, name: String, field: &str| -> Result<SeedSet, SeedError> {
        let fitness = v["fitness"]
            .as_f64()
            .ok_or_else(|| invalid(&format!("{field}.fitness"), "missing or not a number".into()))?;
        let mut states = vec![None; sc.steps.len()];
        for (i, st) in v["steps"].as_array().into_iter().flatten().enumerate() {
            let f = format!("{field}.steps[{i}]");
            let k = st["step"].as_u64().map(|k| k as usize).filter(|&k| k < sc.steps.len());
            let Some(k) = k else { return Err(invalid(&f, "no valid `step` index".into())) };
            if st["name"] != sc.steps[k].name.as_str() {
                return Err(invalid(
                    &f,
                    format!("step {k} is named {}, the scenario's is '{}'", st["name"], sc.steps[k].name),
                ));
            }
            if st["state"].is_null() {
                continue;
            }
            let mut q = vec![0.0; names.len()];
            for (j, n) in names.iter().enumerate() {
                let x = st["state"][n.as_str()].as_f64().filter(|x| x.is_finite());
                q[j] =
                    x.ok_or_else(|| invalid(&format!("{f}.state.{n}"), "missing, not a number or not finite".into()))?;
            }
            states[k] = Some(q);
        }
        Ok(SeedSet { name, fitness: Some(fitness), states, by_kind: Vec::new() })
    };
    let mut out = Vec::new();
    for (i, snap) in doc["snapshots"].as_array().into_iter().flatten().enumerate() {
        let g = snap["generation"]
            .as_u64()
            .ok_or_else(|| invalid(&format!("snapshots[{i}].generation"), "missing".into()))?;
        out.push(set(snap, format!("gen {g}"), &format!("snapshots[{i}]"))?);
    }
    let g = doc["best_generation"].as_u64().ok_or_else(|| invalid("best_generation", "missing".into()))?;
    out.push(set(&doc["best"], format!("best (gen {g})"), "best")?);
    Ok(out)
}

/// The baseline seeds: `random` (uniform genes decoded into the trunk, every arm joint uniform in
/// its limits, a continuous joint in [-pi, pi]), `mid` (mid-range genes, arms at the middle of
/// their limits, a continuous joint at 0) and `zero` (every
/// variable at 0, where 0 is inside the limits and the gene ranges). The error says why a
/// baseline cannot be made: an unknown kind, the gene or joint whose range keeps 0 out, or a trunk
/// state the genes do not decode to.
pub fn baseline(generator: &SeedGenerator, kind: &str, rng_seed: u64) -> Result<SeedSet, String> {
    let model = generator.model();
    let sc = generator.scenario();
    let genes: Vec<f64> = match kind {
        "random" => {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed ^ 0xba5e);
            generator.genes().iter().map(|g| rng.random_range(g.range.0..=g.range.1)).collect()
        }
        "mid" => generator.genes().iter().map(|g| 0.5 * (g.range.0 + g.range.1)).collect(),
        "zero" => {
            if let Some(g) = generator.genes().iter().find(|g| !(g.range.0 <= 0.0 && 0.0 <= g.range.1)) {
                return Err(format!("0 is outside gene '{}' ([{}, {}])", g.name, g.range.0, g.range.1));
            }
            vec![0.0; generator.genes().len()]
        }
        other => return Err(format!("unknown baseline '{other}' (random, mid, zero)")),
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed ^ 0xa2a5);
    let mut states = vec![None; sc.steps.len()];
    for k in sc.seeded_steps() {
        let mut q = generator
            .trunk_state(&genes, k)
            .ok_or_else(|| format!("the lifter coupling has no solution for the {kind} genes"))?;
        for v in generator.arm_variables() {
            let var = model.variable(v);
            // Unbounded (continuous) joints sample [-pi, pi] and sit at 0 in the middle.
            let (lo, hi) = model.sampling_range(var);
            q[v.index()] = match kind {
                "random" => rng.random_range(lo..=hi),
                "mid" if var.is_unbounded() => 0.0,
                "mid" => 0.5 * (lo + hi),
                _ => {
                    if var.lower <= 0.0 && 0.0 <= var.upper {
                        0.0
                    } else {
                        return Err(format!("0 is outside joint '{}' ([{}, {}])", var.name, var.lower, var.upper));
                    }
                }
            };
        }
        if let Some((i, x)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(format!("variable '{}' would be {x}", model.variables()[i].name));
        }
        states[k] = Some(q);
    }
    Ok(SeedSet { name: kind.to_string(), fitness: None, states, by_kind: Vec::new() })
}

/// The shuffles of the permutation test of [`spearman`] beyond 8 points.
pub const PERMUTATIONS: u64 = 100_000;

/// Spearman's rank correlation of `x` and `y` (average ranks for ties) and the one-sided
/// permutation p-value of a correlation at least this large: exact for up to 8 points, beyond
/// that estimated from [`PERMUTATIONS`] seeded shuffles as `(k + 1) / (n + 1)` (the same for
/// the same data); `None` for fewer than 2 points.
pub fn spearman(x: &[f64], y: &[f64]) -> (f64, Option<f64>) {
    fn ranks(v: &[f64]) -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            let avg = (i + j) as f64 / 2.0 + 1.0;
            for k in i..=j {
                r[idx[k]] = avg;
            }
            i = j + 1;
        }
        r
    }
    fn pearson(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        if va == 0.0 || vb == 0.0 { 0.0 } else { cov / (va * vb).sqrt() }
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let rho = pearson(&rx, &ry);
    if x.len() < 2 {
        return (rho, None);
    }
    if x.len() > 8 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5ea7_7a11);
        let mut shuffled = ry.clone();
        let mut count = 0u64;
        for _ in 0..PERMUTATIONS {
            for i in (1..shuffled.len()).rev() {
                shuffled.swap(i, rng.random_range(0..=i));
            }
            count += u64::from(pearson(&rx, &shuffled) >= rho - 1e-12);
        }
        return (rho, Some((count + 1) as f64 / (PERMUTATIONS + 1) as f64));
    }
    // Every permutation of y's ranks: the share at least as correlated.
    let mut perm: Vec<usize> = (0..ry.len()).collect();
    let (mut count, mut total) = (0u64, 0u64);
    loop {
        let shuffled: Vec<f64> = perm.iter().map(|&i| ry[i]).collect();
        total += 1;
        if pearson(&rx, &shuffled) >= rho - 1e-12 {
            count += 1;
        }
        // Next permutation (lexicographic).
        let Some(i) = (0..perm.len() - 1).rev().find(|&i| perm[i] < perm[i + 1]) else { break };
        let j = (i + 1..perm.len()).rev().find(|&j| perm[j] > perm[i]).expect("exists");
        perm.swap(i, j);
        perm[i + 1..].reverse();
    }
    (rho, Some(count as f64 / total as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        // 95/100: (0.8882, 0.9785); 0/10: (0, 0.2775); 10/10: (0.7225, 1).
        let (lo, hi) = wilson(95, 100, 1.959963984540054);
        assert!((lo - 0.88826).abs() < 1e-4 && (hi - 0.97845).abs() < 1e-4, "{lo} {hi}");
        let (lo, hi) = wilson(0, 10, 1.959963984540054);
        assert!(lo == 0.0 && (hi - 0.27753).abs() < 1e-4);
        let (lo, hi) = wilson(10, 10, 1.959963984540054);
        assert!((lo - 0.72247).abs() < 1e-4 && hi == 1.0);
        assert_eq!(Tally { successes: 3, attempts: 4 }.rate(), 0.75);
    }

    #[test]
    fn perturbations_stay_in_range_and_are_deterministic() {
        let spec = PerturbationSpec {
            position: 0.07,
            rotation: 5f64.to_radians(),
            mode: PerturbationMode::Object,
            arms: vec![],
        };
        let mut seen_big = false;
        for t in 0..2000 {
            let p = sample_perturbation(&spec, 3, t);
            assert_eq!(p, sample_perturbation(&spec, 3, t));
            assert!(p.offset.abs().max_element() <= 0.07 && p.rpy.abs().max_element() <= 5f64.to_radians());
            seen_big |= p.offset.abs().max_element() > 0.06;
        }
        assert!(seen_big, "the samples cover the range");
        assert_ne!(sample_perturbation(&spec, 3, 0), sample_perturbation(&spec, 4, 0));
        // Ramp: nothing at the first step, everything at the last.
        let p = Perturbation { offset: DVec3::new(0.03, -0.02, 0.01), rpy: DVec3::ZERO };
        let pose = DAffine3::from_translation(DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(perturb(&pose, &p, PerturbationMode::Ramp, 0, 13), pose);
        let last = perturb(&pose, &p, PerturbationMode::Ramp, 12, 13);
        assert!((last.translation - (pose.translation + p.offset)).length() < 1e-15);
        let mid = perturb(&pose, &p, PerturbationMode::Ramp, 6, 13);
        assert!((mid.translation - (pose.translation + p.offset * 0.5)).length() < 1e-15);
    }

    #[test]
    fn spearman_and_its_permutation_test() {
        let (rho, p) = spearman(&[1.0, 2.0, 3.0, 4.0], &[0.1, 0.2, 0.3, 0.4]);
        assert!((rho - 1.0).abs() < 1e-12 && (p.unwrap() - 1.0 / 24.0).abs() < 1e-12);
        let (rho, p) = spearman(&[1.0, 2.0, 3.0, 4.0], &[0.4, 0.3, 0.2, 0.1]);
        assert!((rho + 1.0).abs() < 1e-12 && p.unwrap() == 1.0);
        let (rho, _) = spearman(&[1.0, 2.0, 3.0], &[1.0, 1.0, 2.0]);
        assert!((rho - 0.8660254).abs() < 1e-6, "{rho}");
        // Beyond 8 points the p-value is estimated from seeded shuffles: the same every time, at
        // its floor (1 / (shuffles + 1)) for a perfect order of 12 points, whose exact p is
        // 1 / 12!, near 1 for the reverse, and near the exact share for a mixed order.
        let x: Vec<f64> = (0..12).map(f64::from).collect();
        let (rho, p) = spearman(&x, &x);
        assert!((rho - 1.0).abs() < 1e-12 && p.unwrap() <= 2.0 / (PERMUTATIONS + 1) as f64, "{p:?}");
        assert_eq!(spearman(&x, &x), (rho, p));
        let rev: Vec<f64> = x.iter().rev().copied().collect();
        assert!(spearman(&x, &rev).1.unwrap() > 0.999);
        // 9 points whose y ranks are x's with the first two and last two swapped: rho = 1 - 6 *
        // 4 / (9 * 80) = 0.9667; a permutation of 9 ranks correlates this well with a
        // probability of a few in 10 000 (counted below over the 9! permutations).
        let x9: Vec<f64> = (0..9).map(f64::from).collect();
        let y9 = [1.0, 0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 7.0];
        let (rho9, p9) = spearman(&x9, &y9);
        assert!((rho9 - (1.0 - 24.0 / 720.0)).abs() < 1e-12, "{rho9}");
        let exact = exact_share(&y9);
        let p9 = p9.unwrap();
        assert!((p9 - exact).abs() < 3.0 * (exact / PERMUTATIONS as f64).sqrt() + 2e-5, "{p9} vs {exact}");
    }

    /// The share of the permutations of 0..n whose rank correlation with 0..n is at least that
    /// of `y` (a permutation of 0..n), by enumeration.
    fn exact_share(y: &[f64]) -> f64 {
        let n = y.len();
        let d2 = |p: &[usize]| p.iter().enumerate().map(|(i, &v)| (i as f64 - v as f64).powi(2)).sum::<f64>();
        let target = y.iter().enumerate().map(|(i, &v)| (i as f64 - v).powi(2)).sum::<f64>();
        let mut perm: Vec<usize> = (0..n).collect();
        let (mut count, mut total) = (0u64, 0u64);
        loop {
            total += 1;
            count += u64::from(d2(&perm) <= target + 1e-9);
            let Some(i) = (0..n - 1).rev().find(|&i| perm[i] < perm[i + 1]) else { break };
            let j = (i + 1..n).rev().find(|&j| perm[j] > perm[i]).unwrap();
            perm.swap(i, j);
            perm[i + 1..].reverse();
        }
        count as f64 / total as f64
    }
}
