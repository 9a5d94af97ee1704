//! `ikseed.Scenario`, the seed generator and the evaluation: `generate_seeds` gives the text of
//! `seeds.json` and `evaluate` that of `results.json`, as `ikseed seed` and `ikseed eval` write
//! them (the Python package wraps them in `Seeds` and lists of dicts).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ikseed::eval::{EvalPlan, Evaluator, SeedSet, seeds_from_json};
use ikseed::generator::SetupEvent;
use ikseed::output::{EvalEntry, EvalResults, SeedsDocument};
use ikseed::{GeneratorOptions, Scenario, SeedGenerator};
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{self, Invalid};
use crate::long::{self, Stop};
use crate::toml_value::to_toml_document;

/// A scenario: a robot, time steps with hand targets, the genes, the online joints and the
/// settings of goodness, the GA, the maps, collision and the evaluation (`docs/scenarios.md`).
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "Scenario", frozen)]
pub struct PyScenario {
    /// The scenario.
    pub scenario: Scenario,
}

/// The path a scenario made from text stands for: `name` in `base_dir` (relative paths resolve
/// against `base_dir`; without it, against the current folder).
fn source(base_dir: Option<PathBuf>, name: &str) -> PathBuf {
    match base_dir {
        Some(d) => d.join(name),
        None => PathBuf::from(name),
    }
}

#[pymethods]
impl PyScenario {
    /// Reads a scenario file; relative paths in it resolve from its folder.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyScenario> {
        Ok(PyScenario { scenario: Scenario::load(&path).map_err(errors::scenario)? })
    }

    /// A scenario from a dict of the TOML file's fields (`{"name": ..., "robot": {...}, "step":
    /// [...]}`), checked as a file is; relative paths resolve against `base_dir` (default: the
    /// current folder) and errors name `<dict>`.
    #[staticmethod]
    #[pyo3(signature = (fields, base_dir=None))]
    fn from_dict(fields: &Bound<'_, PyDict>, base_dir: Option<PathBuf>) -> PyResult<PyScenario> {
        let text = to_toml_document(fields, "<dict>")?;
        let path = source(base_dir, "<dict>");
        Ok(PyScenario { scenario: Scenario::parse(&text, &path).map_err(errors::scenario)? })
    }

    /// A scenario from TOML text; relative paths resolve against `base_dir` (default: the
    /// current folder) and errors name `<string>`.
    #[staticmethod]
    #[pyo3(signature = (text, base_dir=None))]
    fn from_toml(text: &str, base_dir: Option<PathBuf>) -> PyResult<PyScenario> {
        let path = source(base_dir, "<string>");
        Ok(PyScenario { scenario: Scenario::parse(text, &path).map_err(errors::scenario)? })
    }

    /// The same scenario with another candidate radius (m), checked as `map.radius` is.
    fn with_radius(&self, radius: f64) -> PyResult<PyScenario> {
        let mut scenario = self.scenario.clone();
        scenario.set_radius(radius).map_err(errors::scenario)?;
        Ok(PyScenario { scenario })
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.scenario.name
    }

    /// Its description.
    #[getter]
    fn description(&self) -> &str {
        &self.scenario.description
    }

    /// The file it came from (`<dict>` or `<string>` when made from one).
    #[getter]
    fn path(&self) -> PathBuf {
        self.scenario.path.clone()
    }

    /// The robot's URDF.
    #[getter]
    fn urdf(&self) -> PathBuf {
        self.scenario.urdf.clone()
    }

    /// The arms file.
    #[getter]
    fn arms(&self) -> PathBuf {
        self.scenario.arms.clone()
    }

    /// The provider's candidate radius (m).
    #[getter]
    fn radius(&self) -> f64 {
        self.scenario.radius
    }

    /// The GA's generations.
    #[getter]
    fn generations(&self) -> usize {
        self.scenario.generations
    }

    /// The GA's population.
    #[getter]
    fn population(&self) -> usize {
        self.scenario.population
    }

    /// The GA's random seed.
    #[getter]
    fn rng_seed(&self) -> u64 {
        self.scenario.rng_seed
    }

    /// The generations whose best is kept as a snapshot.
    #[getter]
    fn snapshots(&self) -> Vec<usize> {
        self.scenario.snapshots.clone()
    }

    /// The time steps' names.
    #[getter]
    fn steps(&self) -> Vec<String> {
        self.scenario.steps.iter().map(|s| s.name.clone()).collect()
    }

    /// The names of the steps that get a seed.
    #[getter]
    fn seeded_steps(&self) -> Vec<String> {
        self.scenario.seeded_steps().map(|k| self.scenario.steps[k].name.clone()).collect()
    }

    /// The measure that scores candidates.
    #[getter]
    fn measure(&self) -> &'static str {
        self.scenario.measure.name()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario('{}', {} steps, {})",
            self.scenario.name,
            self.scenario.steps.len(),
            self.scenario.path.display()
        )
    }
}

/// Compiles a scenario as `ikseed seed` and `ikseed eval` do; the setup's warnings (what the
/// loaders tolerated) are collected for the caller to show.
fn compile(
    scenario: Scenario,
    options: &GeneratorOptions,
    warnings: &Mutex<Vec<String>>,
) -> Result<SeedGenerator, PyErr> {
    let events = |e: SetupEvent| {
        if let SetupEvent::Warning { path, message } = e {
            warnings
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(format!("{}: {message}", path.display()));
        }
    };
    SeedGenerator::new(scenario, options, &events).map_err(|e| errors::seed(e, Invalid::Scenario))
}

fn warn(py: Python<'_>, warnings: Mutex<Vec<String>>) -> PyResult<()> {
    let category = py.get_type::<PyUserWarning>();
    for w in warnings.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner) {
        PyErr::warn(py, &category, &std::ffi::CString::new(w)?, 1)?;
    }
    Ok(())
}

/// Runs the GA of a compiled scenario, reporting every generation to `progress`.
fn run_ga(generator: &SeedGenerator, progress: Option<&Py<PyAny>>, stop: &Stop) -> Result<ikseed::SeedRun, PyErr> {
    generator
        .run(&mut |generation, best| {
            stop.call(progress, (generation, best));
            stop.check();
        })
        .map_err(|e| errors::seed(e, Invalid::Seeds))
}

/// The optimiser an `optimizer=` argument names (`"ga"`, or `"cmaes"` with the scenario's
/// CMA-ES settings when it has them).
fn optimizer_named(sc: &Scenario, optimizer: Option<&str>) -> PyResult<Option<ikseed::Optimizer>> {
    match optimizer {
        None => Ok(None),
        Some("ga") => Ok(Some(ikseed::Optimizer::Ga)),
        Some("cmaes") => Ok(Some(match &sc.optimizer {
            ikseed::Optimizer::Cmaes(spec) => ikseed::Optimizer::Cmaes(spec.clone()),
            _ => ikseed::Optimizer::Cmaes(ikseed::CmaesSpec::default()),
        })),
        Some(other) => Err(PyValueError::new_err(format!("optimizer '{other}' is not one of \"ga\", \"cmaes\""))),
    }
}

/// The fitness kind a `fitness=` argument names.
fn fitness_kind(fitness: Option<&str>) -> PyResult<Option<ikseed::FitnessKind>> {
    match fitness {
        None => Ok(None),
        Some("paper") => Ok(Some(ikseed::FitnessKind::Paper)),
        Some("robust") => Ok(Some(ikseed::FitnessKind::Robust)),
        Some(other) => Err(PyValueError::new_err(format!("fitness '{other}' is not one of \"paper\", \"robust\""))),
    }
}

fn with_radius(scenario: &Scenario, radius: Option<f64>) -> PyResult<Scenario> {
    let mut sc = scenario.clone();
    if let Some(r) = radius {
        sc.set_radius(r).map_err(errors::scenario)?;
    }
    Ok(sc)
}

/// The text of `seeds.json` for a run of the seed generator on `scenario`, started from the best
/// genes of the seeds.json text `warm_start` (named by `warm_start_path`) when given.
#[pyfunction]
#[pyo3(signature = (scenario, rng_seed=None, threads=None, generations=None, radius=None, cache_dir=None,
                    candidate_cache_mib=None, progress=None, optimizer=None, fitness=None, warm_start=None,
                    warm_start_path=None))]
#[allow(clippy::too_many_arguments)]
pub fn generate_seeds_json(
    py: Python<'_>,
    scenario: &PyScenario,
    rng_seed: Option<u64>,
    threads: Option<usize>,
    generations: Option<usize>,
    radius: Option<f64>,
    cache_dir: Option<PathBuf>,
    candidate_cache_mib: Option<usize>,
    progress: Option<Py<PyAny>>,
    optimizer: Option<&str>,
    fitness: Option<&str>,
    warm_start: Option<String>,
    warm_start_path: Option<PathBuf>,
) -> PyResult<String> {
    let fitness = fitness_kind(fitness)?;
    let sc = with_radius(&scenario.scenario, radius)?;
    let optimizer = optimizer_named(&sc, optimizer)?;
    let options = GeneratorOptions {
        cache_dir,
        rng_seed,
        generations,
        snapshots: None,
        candidate_cache_mib,
        optimizer,
        warm_start: None,
        fitness,
        robust_copies: false,
    };
    let warnings = Mutex::new(Vec::new());
    let text = long::run(py, threads, |stop| -> PyResult<String> {
        let mut generator = compile(sc, &options, &warnings)?;
        if let Some(text) = &warm_start {
            let path = warm_start_path.clone().unwrap_or_else(|| PathBuf::from("<warm start>"));
            ikseed::output::warm_start_genes(&generator, text, &path)
                .and_then(|genes| generator.set_warm_start(Some(genes)))
                .map_err(|e| errors::seed(e, Invalid::Seeds))?;
        }
        let run = run_ga(&generator, progress.as_ref(), stop)?;
        let doc = SeedsDocument::new(&generator, &run);
        serde_json::to_string_pretty(&doc).map_err(|e| errors::SeedError::new_err(e.to_string()))
    })??;
    warn(py, warnings)?;
    Ok(text)
}

/// The text of `results.json` for the evaluation of `ikseed eval`: seeds from a seeds.json
/// text (`seeds`, named by `seeds_path`) or from a GA run (its snapshots at `generations`),
/// with the baselines, in each IK mode.
#[pyfunction]
#[pyo3(signature = (scenario, seeds=None, seeds_path=None, trials=1000, rng_seed=1, generations=None,
                    baselines=vec!["random".to_string(), "mid".to_string(), "zero".to_string()], mode="both",
                    local_iters=100, full_iters=2000, radius=None, threads=None, cache_dir=None, progress=None,
                    fitness=None, ga_seeds=Vec::new(), optimizer=None))]
pub fn evaluate_json(
    py: Python<'_>,
    scenario: &PyScenario,
    seeds: Option<String>,
    seeds_path: Option<PathBuf>,
    trials: usize,
    rng_seed: u64,
    generations: Option<Vec<String>>,
    baselines: Vec<String>,
    mode: &str,
    local_iters: u32,
    full_iters: u32,
    radius: Option<f64>,
    threads: Option<usize>,
    cache_dir: Option<PathBuf>,
    progress: Option<Py<PyAny>>,
    fitness: Option<&str>,
    ga_seeds: Vec<u64>,
    optimizer: Option<&str>,
) -> PyResult<String> {
    const MAX_TRIALS: usize = 1_000_000;
    let fitness = fitness_kind(fitness)?;
    if seeds.is_some() && !ga_seeds.is_empty() {
        return Err(PyValueError::new_err("ga_seeds: the seeds given are evaluated, not GA runs"));
    }
    EvalPlan::check_ga_seeds(&ga_seeds)
        .map_err(|e| PyValueError::new_err(e.to_string().replacen("ga-seeds", "ga_seeds", 1)))?;
    if !(1..=MAX_TRIALS).contains(&trials) {
        return Err(PyValueError::new_err(format!("trials must be from 1 to {MAX_TRIALS}, got {trials}")));
    }
    if seeds.is_some() && generations.is_some() {
        return Err(PyValueError::new_err("generations: the seeds given are evaluated, not a GA run's generations"));
    }
    let sc = with_radius(&scenario.scenario, radius)?;
    if sc.perturbation.is_none() {
        return Err(errors::ScenarioError::new_err(format!(
            "{}: no [perturbation]: every trial would solve the same targets (see docs/scenarios.md)",
            sc.path.display()
        )));
    }
    if local_iters == 0 || full_iters == 0 {
        return Err(PyValueError::new_err("local_iters and full_iters must be at least 1"));
    }
    let plan = EvalPlan::new(&sc, generations.as_deref(), &baselines, mode, local_iters, full_iters)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut options = plan.generator_options(rng_seed, cache_dir);
    options.fitness = fitness;
    options.optimizer = optimizer_named(&sc, optimizer)?;
    let warnings = Mutex::new(Vec::new());
    let seeds_path = seeds_path.unwrap_or_else(|| PathBuf::from("<seeds>"));
    let text = long::run(py, threads, |stop| -> PyResult<String> {
        let mut generator = compile(sc, &options, &warnings)?;
        let mut sets: Vec<SeedSet> = match &seeds {
            Some(text) => seeds_from_json(&generator, text, Path::new(&seeds_path))
                .map_err(|e| errors::seed(e, Invalid::Seeds))?,
            None => plan.runs_sets(&mut generator, &ga_seeds, |g, _| run_ga(g, progress.as_ref(), stop))?,
        };
        let skipped = plan.add_baselines(&generator, rng_seed, &mut sets);
        warnings.lock().unwrap_or_else(std::sync::PoisonError::into_inner).extend(skipped);
        let mut results: EvalResults = Vec::new();
        for m in &plan.modes {
            let evaluator = Evaluator::new(&generator, *m, rng_seed).map_err(|e| errors::seed(e, Invalid::Scenario))?;
            let report = evaluator.run(&sets, trials, rng_seed, *m).map_err(|e| errors::seed(e, Invalid::Seeds))?;
            results.push(EvalEntry::new(&report, generator.scenario().radius));
            stop.check();
        }
        serde_json::to_string_pretty(&results).map_err(|e| errors::SeedError::new_err(e.to_string()))
    })??;
    warn(py, warnings)?;
    Ok(text)
}
