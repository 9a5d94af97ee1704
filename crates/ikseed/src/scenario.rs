//! Scenarios: what the seed generator is asked to do, read from a TOML file.
//!
//! A scenario names the robot and its arm descriptions, the time steps and their hand targets
//! (pre-grasp and grasp, both arms, the via-points of a trajectory), the gene design (which
//! trunk variables the genetic algorithm chooses, their ranges, and whether one value serves
//! every step or each step has its own), the variables IK may move online at each step (on which
//! goodness is computed), and the parameters of goodness, the GA, the reachability maps,
//! collision checking and the evaluation's perturbations. `docs/scenarios.md` documents the
//! format; the bundled scenarios are in `data/scenarios/`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ikseed_collision::env::{exact, exact_opt};
use ikseed_goodness::{GoodnessParams, Measure};
use serde::Deserialize;

/// Errors of reading a scenario file (the semantic checks against the robot are
/// errors of the seed generator).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read the scenario: {error}", path.display())]
    Io {
        /// The scenario file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// The TOML is malformed or has a wrong, missing or unknown field.
    #[error("{}: {message}", path.display())]
    Toml {
        /// The scenario file.
        path: PathBuf,
        /// The parser's message, with the line, column and field.
        message: String,
    },
    /// A field has a value the scenario cannot use.
    #[error("{}: {field}: {message}", path.display())]
    Invalid {
        /// The scenario file.
        path: PathBuf,
        /// The field, e.g. `gene[2].range` or `step[1].target[0].arm`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// Which frame of the arm a target pose is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetFrame {
    /// The arm's hand link (`hand_link` in the arm description).
    Hand,
    /// The arm's grasp frame (`grasp_link` in the arm description).
    Grasp,
}

/// How the lifter's knee follows its ankle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LifterMode {
    /// The knee is like any other variable: a gene, fixed, or at rest.
    #[default]
    Free,
    /// The knee follows the ankle so that the lifter top stays above the lifter base (x = 0):
    /// the lifter only changes the height (the paper's front-grasp setting).
    HeightOnly,
}

/// Whether a gene's value is shared by every seeded step or chosen per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GeneScope {
    /// One value for every step (the base moves once).
    #[default]
    Shared,
    /// One value per seeded step (the waist at pre-grasp and at grasp).
    PerStep,
}

/// How the evaluation perturbs the targets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PerturbationMode {
    /// One random offset per trial moves every perturbed target alike (the object moved).
    #[default]
    Object,
    /// The offset grows linearly from zero at the first step to the full offset at the last (the
    /// motion bends gradually toward the perturbed goal, as the paper's pouring experiment).
    Ramp,
}

/// One gene of the GA: a trunk variable and its range.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneSpec {
    /// The variable (a URDF joint name).
    pub joint: String,
    /// Its range (rad or m).
    pub range: (f64, f64),
    /// Shared or per step.
    pub scope: GeneScope,
}

/// One hand target of a step.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetSpec {
    /// The arm (a name of the arm description).
    pub arm: String,
    /// Hand or grasp frame.
    pub frame: TargetFrame,
    /// Position in the world frame (m).
    pub xyz: [f64; 3],
    /// Orientation in the world frame as a unit quaternion `[x, y, z, w]`.
    pub quat: [f64; 4],
    /// The target's weight in the fitness (`weight`, default 1): the fitness is the minimum over
    /// targets of weight times goodness, so a weight below 1 asks more goodness of this target.
    pub weight: f64,
}

/// One time step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepSpec {
    /// A name for reports.
    pub name: String,
    /// Whether the seed generator produces a seed for this step (and includes it in the fitness).
    pub seed: bool,
    /// The variables IK moves online at this step; goodness is computed over them. `arm:NAME`
    /// entries are expanded to that arm's joints.
    pub online: Vec<String>,
    /// The hand targets.
    pub targets: Vec<TargetSpec>,
}

/// The largest map radius a scenario may ask for (m): the candidates within it are all scored.
pub const MAX_RADIUS: f64 = 0.5;

/// Why `radius` cannot be a map radius (`Err`: the message).
/// The names `[goodness] measure` accepts.
pub const MEASURE_NAMES: [&str; 5] = ["paper", "yoshikawa", "inverse-condition", "manip1", "manip2"];

/// The `[goodness]` table as a measure. A parameter the chosen measure does not have is an error,
/// not ignored.
fn measure(
    raw: &RawGoodness,
    positive: &dyn Fn(&str, f64) -> Result<f64, ScenarioError>,
    invalid: &dyn Fn(String, String) -> ScenarioError,
) -> Result<Measure, ScenarioError> {
    let name = raw.measure.as_str();
    let unused = |field: &str, value: Option<f64>| match value {
        Some(_) => {
            Err(invalid(format!("goodness.{field}"), format!("the measure \"{name}\" has no parameter {field}")))
        }
        None => Ok(()),
    };
    let d_max = positive("goodness.d_max", raw.d_max.unwrap_or_else(default_d_max))?;
    let w = positive("goodness.w", raw.w.unwrap_or_else(default_w))?;
    let k = || positive("goodness.k", raw.k.unwrap_or(1.0));
    let measure = match name {
        "paper" => {
            unused("k", raw.k)?;
            Measure::Goodness(GoodnessParams { d_max, w })
        }
        "manip1" | "manip2" => {
            unused("d_max", raw.d_max)?;
            unused("w", raw.w)?;
            if name == "manip1" { Measure::TracIkManip1 { k: k()? } } else { Measure::TracIkManip2 { k: k()? } }
        }
        "yoshikawa" | "inverse-condition" => {
            unused("d_max", raw.d_max)?;
            unused("w", raw.w)?;
            unused("k", raw.k)?;
            if name == "yoshikawa" { Measure::Yoshikawa } else { Measure::InverseCondition }
        }
        _ => {
            return Err(invalid(
                "goodness.measure".into(),
                format!("unknown measure \"{name}\" (measures: {})", MEASURE_NAMES.join(", ")),
            ));
        }
    };
    Ok(measure)
}

fn check_radius(radius: f64) -> Result<(), String> {
    if !(radius.is_finite() && radius > 0.0) {
        Err(format!("{radius} must be positive"))
    } else if radius > MAX_RADIUS {
        Err(format!("{radius} m is beyond {MAX_RADIUS} m (every sample within it is scored)"))
    } else {
        Ok(())
    }
}

/// The largest GA population a scenario may ask for.
pub const MAX_POPULATION: usize = 1_000_000;

/// The most GA generations a scenario may ask for.
pub const MAX_GENERATIONS: usize = 1_000_000;

/// The largest map grid step a scenario may ask for (degrees): a joint's range is sampled at
/// least at its two ends, so a step beyond half a turn samples nothing more.
pub const MAX_STEP_DEG: f64 = 180.0;

/// The smallest map grid step a scenario may ask for (degrees): 360 000 values a turn, far
/// finer than any map that fits in memory.
pub const MIN_STEP_DEG: f64 = 1e-3;

/// The perturbation of the evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct PerturbationSpec {
    /// Uniform position offset bound per axis (m).
    pub position: f64,
    /// Uniform rotation offset bound per roll, pitch, yaw (rad).
    pub rotation: f64,
    /// Object or ramp.
    pub mode: PerturbationMode,
    /// The arms whose targets are perturbed (all when empty).
    pub arms: Vec<String>,
}

impl PerturbationSpec {
    /// Whether the targets of arm `arm` are perturbed (`arms` empty: every arm's).
    pub fn moves(&self, arm: &str) -> bool {
        self.arms.is_empty() || self.arms.iter().any(|a| a == arm)
    }
}

/// A scenario, with its paths resolved relative to the file.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The file it came from.
    pub path: PathBuf,
    /// Its name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The robot's URDF.
    pub urdf: PathBuf,
    /// The arm descriptions.
    pub arms: PathBuf,
    /// The virtual mobile base added in front of the URDF's root link (`[robot] virtual_base`,
    /// placed by `virtual_base_origin`), if any.
    pub virtual_base: Option<ikseed_kinematics::VirtualBase>,
    /// Extra folders where `package://` and relative mesh names are looked up (`[robot]
    /// mesh_path`, resolved against the scenario's folder), before `ROS_PACKAGE_PATH`.
    pub mesh_path: Vec<PathBuf>,
    /// Refuse what the ecosystem's loaders tolerate (`[robot] strict`).
    pub strict: bool,
    /// Maps built by `ikseed map build` to use instead of cached ones, by arm (`[map] files`).
    pub map_files: BTreeMap<String, PathBuf>,
    /// Reachability-map grid step (rad).
    pub map_step: f64,
    /// Reachability-map cell size (m).
    pub map_cell: f64,
    /// Candidate radius of the arm-initial-guess provider (m).
    pub radius: f64,
    /// A pose-map arm's grid step (rad, `[map] pose_step_deg`).
    pub pose_step: f64,
    /// A pose-map arm's position radius (m, `[map] pose_radius`): samples whose hand point is
    /// farther from the target's are not completed.
    pub pose_radius: f64,
    /// A pose-map arm's angle (rad, `[map] pose_angle_deg`): samples whose hand orientation is
    /// farther from the target's are not completed.
    pub pose_angle: f64,
    /// Whether a candidate must reach its exact target by a short local IK over its arm's joints
    /// (the map radius also admits samples whose target lies just beyond the joint limits).
    pub verify_reach: bool,
    /// The local IK's iteration budget for that check (`[map] verify_iterations`).
    pub verify_iterations: u32,
    /// Where maps are cached (`None`: the default cache folder).
    pub map_cache: Option<PathBuf>,
    /// The measure that scores candidates (`[goodness] measure`; the paper's by default, its
    /// `d_max` and `w` inside).
    pub measure: Measure,
    /// GA population.
    pub population: usize,
    /// GA parents mating.
    pub parents: usize,
    /// GA generations.
    pub generations: usize,
    /// GA stop after this many generations without improvement.
    pub stall_generations: Option<usize>,
    /// GA random seed.
    pub rng_seed: u64,
    /// Generations whose best state is kept as a snapshot (for the evaluation).
    pub snapshots: Vec<usize>,
    /// The optimiser over the genes (`[optimizer]`; the paper's GA by default).
    pub optimizer: Optimizer,
    /// Variables held at fixed values.
    pub fixed: BTreeMap<String, f64>,
    /// The lifter's knee coupling.
    pub lifter: LifterMode,
    /// The genes.
    pub genes: Vec<GeneSpec>,
    /// Whether candidates are checked for collisions.
    pub collision: bool,
    /// The clearance every collision check demands (m; `[collision] margin`, default 0).
    pub collision_margin: f64,
    /// A MoveIt SRDF whose `<disable_collisions>` pairs are allowed (`[collision] srdf`).
    pub srdf: Option<PathBuf>,
    /// Whether ikseed generates its allowed-collision matrix (`[collision] generate_matrix`,
    /// default true); with an SRDF and `false`, the SRDF's pairs replace it.
    pub generate_matrix: bool,
    /// Environment objects, as the collision layer's TOML (`[[object]]` tables), or empty.
    pub environment_toml: String,
    /// The time steps.
    pub steps: Vec<StepSpec>,
    /// The evaluation's perturbation.
    pub perturbation: Option<PerturbationSpec>,
    /// What the optimiser maximises (`[fitness]`; the paper's by default).
    pub fitness: FitnessSpec,
}

/// The largest target weight a scenario may give.
pub const MAX_WEIGHT: f64 = 1e6;

/// The largest multiple of the perturbation's bounds the robust fitness's copies may reach.
pub const MAX_COPY_SCALE: f64 = 4.0;

/// What the optimiser maximises (`[fitness] kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FitnessKind {
    /// The paper's: the minimum over the targets of the best collision-free goodness.
    #[default]
    Paper,
    /// The paper's fitness, and for each seeded step and each perturbed copy of its targets
    /// (`copies`, drawn from `[perturbation]` as one trial of the evaluation moves them) the local
    /// IK of the evaluation from the step's seed, at the copy's full offset and, short of it, at
    /// 3/4, 1/2 and 1/4 of it: with every copy reached in full (no joint at its limit), the
    /// minimum of the paper's fitness and of the weighted goodness at every copy's solution;
    /// otherwise negative, one tier per margin level (docs/scenarios.md).
    Robust,
}

/// The perturbed copies of the robust fitness (`[fitness] copies`), each an offset of every
/// perturbed target as one trial of the evaluation applies it (in `ramp` mode scaled along the
/// steps): `p` the perturbation's position bound and `r` its rotation bound, both times `scale`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CopySet {
    /// Six copies: the position moved by `+-p` along x, y and z in turn, the orientation kept.
    #[default]
    Faces,
    /// Eight copies: the box's corners, the position moved by `(sx p, sy p, sz p)` and the
    /// orientation turned by `(sx r, sy r, sz r)` in roll, pitch and yaw, for every sign triple.
    Corners,
}

impl CopySet {
    /// The copies' offsets `(position, roll-pitch-yaw)` for a perturbation of bounds `p` (m)
    /// and `r` (rad).
    pub fn offsets(self, p: f64, r: f64) -> Vec<([f64; 3], [f64; 3])> {
        match self {
            CopySet::Faces => (0..6)
                .map(|i| {
                    let mut d = [0.0; 3];
                    d[i / 2] = if i % 2 == 0 { p } else { -p };
                    (d, [0.0; 3])
                })
                .collect(),
            CopySet::Corners => (0..8)
                .map(|i| {
                    let s = [0, 1, 2].map(|a| if i >> a & 1 == 0 { 1.0 } else { -1.0 });
                    ([s[0] * p, s[1] * p, s[2] * p], [s[0] * r, s[1] * r, s[2] * r])
                })
                .collect(),
        }
    }

    /// Its name in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            CopySet::Faces => "faces",
            CopySet::Corners => "corners",
        }
    }
}

/// The fitness of a scenario (`[fitness]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitnessSpec {
    /// The kind.
    pub kind: FitnessKind,
    /// The robust fitness's copies.
    pub copies: CopySet,
    /// The copies' offsets as a multiple of the perturbation's bounds (`scale`, default 1.5: a
    /// face copy at the bound itself says nothing of the box's edges and corners, up to 1.7
    /// times farther, where the evaluation's failures are; docs/results.md compares).
    pub scale: f64,
    /// The iteration budget of a copy's local IK (`iterations`, default 100: the evaluation's
    /// local mode).
    pub iterations: u32,
}

impl Default for FitnessSpec {
    fn default() -> Self {
        FitnessSpec { kind: FitnessKind::Paper, copies: CopySet::Faces, scale: 1.5, iterations: 100 }
    }
}

impl FitnessSpec {
    /// The copies' offsets for `perturbation` (none without one).
    pub fn copy_offsets(&self, perturbation: Option<&PerturbationSpec>) -> Vec<([f64; 3], [f64; 3])> {
        match perturbation {
            Some(p) => self.copies.offsets(p.position * self.scale, p.rotation * self.scale),
            None => Vec::new(),
        }
    }
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFitness {
    kind: Option<String>,
    copies: Option<String>,
    scale: Option<f64>,
    iterations: Option<u32>,
}

impl RawFitness {
    fn compile(&self, perturbation: Option<&PerturbationSpec>) -> Result<FitnessSpec, (String, String)> {
        let kind = match self.kind.as_deref().unwrap_or("paper") {
            "paper" => FitnessKind::Paper,
            "robust" => FitnessKind::Robust,
            other => return Err(("fitness.kind".into(), format!("'{other}' is not one of \"paper\", \"robust\""))),
        };
        let copies = match self.copies.as_deref().unwrap_or("faces") {
            "faces" => CopySet::Faces,
            "corners" => CopySet::Corners,
            other => {
                return Err(("fitness.copies".into(), format!("'{other}' is not one of \"faces\", \"corners\"")));
            }
        };
        let scale = self.scale.unwrap_or(FitnessSpec::default().scale);
        if !(scale.is_finite() && scale > 0.0 && scale <= MAX_COPY_SCALE) {
            return Err((
                "fitness.scale".into(),
                format!("{scale} is not a share of the perturbation above 0 and at most {MAX_COPY_SCALE}"),
            ));
        }
        let iterations = self.iterations.unwrap_or(FitnessSpec::default().iterations);
        if !(1..=MAX_VERIFY_ITERATIONS).contains(&iterations) {
            return Err((
                "fitness.iterations".into(),
                format!("{iterations} is not an iteration budget from 1 to {MAX_VERIFY_ITERATIONS}"),
            ));
        }
        if kind == FitnessKind::Robust {
            match perturbation {
                None => {
                    return Err((
                        "fitness.kind".into(),
                        "\"robust\" perturbs the targets as [perturbation] says: add a [perturbation] table".into(),
                    ));
                }
                Some(p) if p.position == 0.0 && p.rotation == 0.0 => {
                    return Err((
                        "fitness.kind".into(),
                        "\"robust\" needs a [perturbation] with a position or rotation above 0".into(),
                    ));
                }
                _ => {}
            }
        }
        Ok(FitnessSpec { kind, copies, scale, iterations })
    }
}

/// The optimiser of a scenario's genes (`[optimizer] method`).
#[derive(Clone, Debug, PartialEq)]
pub enum Optimizer {
    /// The paper's genetic algorithm, set by the `[ga]` table (`method = "ga"`).
    Ga,
    /// CMA-ES with restarts (`method = "cmaes"`), from the `[optimizer]` table's settings; the
    /// `[ga]` table's `seed` seeds it and its `snapshots` name iterations.
    Cmaes(CmaesSpec),
}

/// The CMA-ES settings of `[optimizer]` (see `ikseed_ga::CmaesConfig`, whose defaults they
/// take).
#[derive(Clone, Debug, PartialEq)]
pub struct CmaesSpec {
    /// Samples per iteration of the first run (`population`).
    pub population: usize,
    /// The samples each iteration learns from, the best ones (`parents`; `None`: half).
    pub parents: Option<usize>,
    /// The initial step size, as a share of each gene's range (`sigma`).
    pub sigma: f64,
    /// Uniform draws whose best starts the search (`initial_samples`).
    pub initial_samples: usize,
    /// The evaluation budget (`max_evaluations`).
    pub max_evaluations: usize,
    /// Restarts after convergence, each with twice the population (`restarts`).
    pub restarts: usize,
    /// Converged below this step, as a share of the ranges (`tol_x`).
    pub tol_x: f64,
    /// Converged when the best rose by no more than this share for `stall_iterations`
    /// iterations (`tol_fun`).
    pub tol_fun: f64,
    /// See `tol_fun` (`stall_iterations`).
    pub stall_iterations: usize,
    /// The coarse search's query radius, as a share of the scenario's (`coarse_radius`, in
    /// `(0, 1]`; 1 turns the coarse search off): CMA-ES's restarted search runs on the fitness
    /// with every map queried within this share of its radius (fewer candidates, a cheaper and
    /// lower fitness), then refines its best at the full radius (`ikseed_ga::Cmaes::run_coarse_to_fine`).
    pub coarse_radius: f64,
    /// The coarse search's budget (`coarse_evaluations`; 0 turns it off), at most half of
    /// `max_evaluations` (a larger one is taken as that half; a scenario that names one at or
    /// above `max_evaluations` is refused).
    pub coarse_evaluations: usize,
    /// The refining run's first step, as a share of each gene's range (`refine_sigma`).
    pub refine_sigma: f64,
}

/// The default [`CmaesSpec::coarse_radius`]: front grasp, pouring and the held-out robots' front
/// grasps reach 99.5% of the paper GA's final fitness for GA seeds 1 to 5 (`docs/benchmarks.md`,
/// time to quality; `docs/ARCHITECTURE.md` compares other settings).
pub const DEFAULT_COARSE_RADIUS: f64 = 0.5;

/// The default [`CmaesSpec::coarse_evaluations`].
pub const DEFAULT_COARSE_EVALUATIONS: usize = 1200;

impl Default for CmaesSpec {
    fn default() -> Self {
        let c = ikseed_ga::CmaesConfig::new(Vec::new());
        CmaesSpec {
            population: c.population,
            parents: c.parents,
            sigma: c.sigma0,
            initial_samples: c.initial_samples,
            max_evaluations: c.max_evaluations,
            restarts: c.restarts,
            tol_x: c.tol_x,
            tol_fun: c.tol_fun,
            stall_iterations: c.stall_iterations,
            coarse_radius: DEFAULT_COARSE_RADIUS,
            coarse_evaluations: DEFAULT_COARSE_EVALUATIONS,
            refine_sigma: c.refine_sigma,
        }
    }
}

impl CmaesSpec {
    /// Whether the run searches coarse first (`coarse_radius` below 1 and a coarse budget).
    pub fn coarse(&self) -> bool {
        self.coarse_radius < 1.0 && self.coarse_evaluations > 0
    }

    /// The optimiser's configuration over genes bounded by `bounds`, seeded by `seed` (with the
    /// coarse budget only when [`coarse`](Self::coarse)).
    pub fn config(&self, bounds: Vec<(f64, f64)>, seed: u64) -> ikseed_ga::CmaesConfig {
        let mut c = ikseed_ga::CmaesConfig::new(bounds);
        c.population = self.population;
        c.parents = self.parents;
        c.sigma0 = self.sigma;
        c.initial_samples = self.initial_samples;
        c.max_evaluations = self.max_evaluations;
        c.restarts = self.restarts;
        c.tol_x = self.tol_x;
        c.tol_fun = self.tol_fun;
        c.stall_iterations = self.stall_iterations;
        c.coarse_evaluations = if self.coarse() { self.coarse_evaluations.min(self.max_evaluations / 2) } else { 0 };
        c.refine_sigma = self.refine_sigma;
        c.seed = seed;
        c
    }
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawOptimizer {
    method: Option<String>,
    population: Option<usize>,
    parents: Option<usize>,
    sigma: Option<f64>,
    initial_samples: Option<usize>,
    max_evaluations: Option<usize>,
    restarts: Option<usize>,
    tol_x: Option<f64>,
    tol_fun: Option<f64>,
    stall_iterations: Option<usize>,
    coarse_radius: Option<f64>,
    coarse_evaluations: Option<usize>,
    refine_sigma: Option<f64>,
}

/// The largest evaluation budget a scenario may give CMA-ES.
pub const MAX_EVALUATIONS: usize = 10_000_000;

impl RawOptimizer {
    fn compile(&self) -> Result<Optimizer, (String, String)> {
        let method = self.method.as_deref().unwrap_or("ga");
        let given: Vec<&str> = [
            ("population", self.population.is_some()),
            ("parents", self.parents.is_some()),
            ("sigma", self.sigma.is_some()),
            ("initial_samples", self.initial_samples.is_some()),
            ("max_evaluations", self.max_evaluations.is_some()),
            ("restarts", self.restarts.is_some()),
            ("tol_x", self.tol_x.is_some()),
            ("tol_fun", self.tol_fun.is_some()),
            ("stall_iterations", self.stall_iterations.is_some()),
            ("coarse_radius", self.coarse_radius.is_some()),
            ("coarse_evaluations", self.coarse_evaluations.is_some()),
            ("refine_sigma", self.refine_sigma.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, g)| g.then_some(k))
        .collect();
        match method {
            "ga" => match given.first() {
                Some(k) => Err((
                    format!("optimizer.{k}"),
                    "is a CMA-ES setting: with method = \"ga\" the [ga] table sets the GA".into(),
                )),
                None => Ok(Optimizer::Ga),
            },
            "cmaes" => {
                let d = CmaesSpec::default();
                let spec = CmaesSpec {
                    population: self.population.unwrap_or(d.population),
                    parents: self.parents.or(d.parents),
                    sigma: self.sigma.unwrap_or(d.sigma),
                    initial_samples: self.initial_samples.unwrap_or(d.initial_samples),
                    max_evaluations: self.max_evaluations.unwrap_or(d.max_evaluations),
                    restarts: self.restarts.unwrap_or(d.restarts),
                    tol_x: self.tol_x.unwrap_or(d.tol_x),
                    tol_fun: self.tol_fun.unwrap_or(d.tol_fun),
                    stall_iterations: self.stall_iterations.unwrap_or(d.stall_iterations),
                    coarse_radius: self.coarse_radius.unwrap_or(d.coarse_radius),
                    coarse_evaluations: self.coarse_evaluations.unwrap_or(d.coarse_evaluations),
                    refine_sigma: self.refine_sigma.unwrap_or(d.refine_sigma),
                };
                if !(spec.coarse_radius > 0.0 && spec.coarse_radius <= 1.0) {
                    return Err((
                        "optimizer.coarse_radius".into(),
                        format!(
                            "must be a share of the map radius in (0, 1] (1 turns the coarse search off), not {}",
                            spec.coarse_radius
                        ),
                    ));
                }
                if self.coarse_evaluations.is_some() && spec.coarse_evaluations >= spec.max_evaluations {
                    return Err((
                        "optimizer.coarse_evaluations".into(),
                        format!(
                            "{} leaves nothing of max_evaluations ({}) for the refining run",
                            spec.coarse_evaluations, spec.max_evaluations
                        ),
                    ));
                }
                if spec.max_evaluations > MAX_EVALUATIONS {
                    return Err((
                        "optimizer.max_evaluations".into(),
                        format!("{} is beyond the largest budget, {MAX_EVALUATIONS}", spec.max_evaluations),
                    ));
                }
                if spec.population > MAX_POPULATION {
                    return Err((
                        "optimizer.population".into(),
                        format!("{} is beyond the largest population, {MAX_POPULATION}", spec.population),
                    ));
                }
                if spec.initial_samples > MAX_POPULATION {
                    return Err((
                        "optimizer.initial_samples".into(),
                        format!("{} is beyond the most draws, {MAX_POPULATION}", spec.initial_samples),
                    ));
                }
                spec.config(vec![(0.0, 1.0)], 0).validate().map_err(|e| ("optimizer".to_string(), e.to_string()))?;
                Ok(Optimizer::Cmaes(spec))
            }
            other => Err(("optimizer.method".into(), format!("'{other}' is not one of \"ga\", \"cmaes\""))),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    description: String,
    robot: RawRobot,
    #[serde(default)]
    map: RawMap,
    #[serde(default)]
    goodness: RawGoodness,
    #[serde(default)]
    ga: RawGa,
    #[serde(default)]
    optimizer: RawOptimizer,
    #[serde(default)]
    fitness: RawFitness,
    #[serde(default)]
    trunk: RawTrunk,
    #[serde(default, rename = "gene")]
    genes: Vec<RawGene>,
    #[serde(default)]
    collision: RawCollision,
    #[serde(rename = "step")]
    steps: Vec<RawStep>,
    perturbation: Option<RawPerturbation>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    urdf: PathBuf,
    arms: PathBuf,
    virtual_base: Option<String>,
    virtual_base_origin: Option<[f64; 3]>,
    #[serde(default)]
    mesh_path: Vec<PathBuf>,
    #[serde(default)]
    strict: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    #[serde(default = "default_step_deg")]
    step_deg: f64,
    #[serde(default = "default_cell")]
    cell: f64,
    #[serde(default = "default_radius")]
    radius: f64,
    #[serde(default = "default_true")]
    verify_reach: bool,
    #[serde(default = "default_verify_iterations")]
    verify_iterations: u32,
    #[serde(default = "default_pose_step_deg")]
    pose_step_deg: f64,
    #[serde(default = "default_pose_radius")]
    pose_radius: f64,
    #[serde(default = "default_pose_angle_deg")]
    pose_angle_deg: f64,
    cache: Option<PathBuf>,
    #[serde(default)]
    files: BTreeMap<String, PathBuf>,
}

fn default_step_deg() -> f64 {
    2.0
}
fn default_cell() -> f64 {
    0.05
}
fn default_radius() -> f64 {
    0.01
}
/// A pose map's default grid step (degrees).
fn default_pose_step_deg() -> f64 {
    ikseed_reach::completion::DEFAULT_POSE_STEP_DEG
}
/// A pose map's default position radius (m).
fn default_pose_radius() -> f64 {
    ikseed_reach::completion::DEFAULT_POSE_RADIUS
}
/// A pose map's default angle (degrees).
fn default_pose_angle_deg() -> f64 {
    ikseed_reach::provider::DEFAULT_POSE_ANGLE.to_degrees()
}
/// The reach check's default budget: from a candidate within the map radius a reachable target
/// converges in a handful of iterations.
fn default_verify_iterations() -> u32 {
    25
}
/// The most iterations the reach check may be given.
pub const MAX_VERIFY_ITERATIONS: u32 = 10_000;

impl Default for RawMap {
    fn default() -> Self {
        RawMap {
            step_deg: default_step_deg(),
            cell: default_cell(),
            radius: default_radius(),
            verify_reach: true,
            verify_iterations: default_verify_iterations(),
            pose_step_deg: default_pose_step_deg(),
            pose_radius: default_pose_radius(),
            pose_angle_deg: default_pose_angle_deg(),
            cache: None,
            files: BTreeMap::new(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGoodness {
    #[serde(default = "default_measure")]
    measure: String,
    d_max: Option<f64>,
    w: Option<f64>,
    k: Option<f64>,
}

fn default_measure() -> String {
    "paper".into()
}

fn default_d_max() -> f64 {
    0.25
}
fn default_w() -> f64 {
    1.0
}

impl Default for RawGoodness {
    fn default() -> Self {
        RawGoodness { measure: default_measure(), d_max: None, w: None, k: None }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGa {
    #[serde(default = "default_population")]
    population: usize,
    #[serde(default = "default_parents")]
    parents: usize,
    #[serde(default = "default_generations")]
    generations: usize,
    stall_generations: Option<usize>,
    #[serde(default = "default_seed")]
    seed: u64,
    #[serde(default)]
    snapshots: Vec<usize>,
}

fn default_population() -> usize {
    50
}
fn default_parents() -> usize {
    10
}
fn default_generations() -> usize {
    300
}
fn default_seed() -> u64 {
    1
}

impl Default for RawGa {
    fn default() -> Self {
        RawGa {
            population: default_population(),
            parents: default_parents(),
            generations: default_generations(),
            stall_generations: None,
            seed: default_seed(),
            snapshots: Vec::new(),
        }
    }
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawTrunk {
    #[serde(default)]
    fixed: BTreeMap<String, f64>,
    #[serde(default)]
    fixed_deg: BTreeMap<String, f64>,
    #[serde(default)]
    lifter: LifterMode,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGene {
    joint: String,
    #[serde(default, deserialize_with = "exact_opt")]
    range: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "exact_opt")]
    range_deg: Option<[f64; 2]>,
    #[serde(default)]
    scope: GeneScope,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCollision {
    #[serde(default = "default_true")]
    enabled: bool,
    #[serde(default)]
    margin: f64,
    srdf: Option<PathBuf>,
    #[serde(default = "default_true")]
    generate_matrix: bool,
    #[serde(default, rename = "object")]
    objects: Vec<toml::Spanned<toml::Table>>,
}

impl Default for RawCollision {
    fn default() -> Self {
        RawCollision { enabled: true, margin: 0.0, srdf: None, generate_matrix: true, objects: Vec::new() }
    }
}

/// The largest collision margin a scenario may ask for (m).
pub const MAX_COLLISION_MARGIN: f64 = 1.0;

/// The virtual base a `[robot] virtual_base` value names (`--virtual-base` takes the same).
pub fn virtual_base_named(name: &str) -> Option<Option<ikseed_kinematics::VirtualBase>> {
    match name {
        "none" => Some(None),
        "planar" => Some(Some(ikseed_kinematics::VirtualBase::planar())),
        "xyz-theta" => Some(Some(ikseed_kinematics::VirtualBase::xyz_theta())),
        _ => None,
    }
}

fn default_true() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStep {
    name: Option<String>,
    #[serde(default = "default_true")]
    seed: bool,
    online: Vec<String>,
    #[serde(rename = "target")]
    targets: Vec<RawTarget>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    arm: String,
    #[serde(default = "default_frame")]
    frame: TargetFrame,
    #[serde(deserialize_with = "exact")]
    xyz: [f64; 3],
    #[serde(default, deserialize_with = "exact_opt")]
    rpy: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact_opt")]
    rpy_deg: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact_opt")]
    quat: Option<[f64; 4]>,
    weight: Option<f64>,
}

fn default_frame() -> TargetFrame {
    TargetFrame::Grasp
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPerturbation {
    position: f64,
    #[serde(default)]
    rotation_deg: f64,
    #[serde(default)]
    mode: PerturbationMode,
    #[serde(default)]
    arms: Vec<String>,
}

impl Scenario {
    /// Reads a scenario file; relative paths in it resolve from its folder.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = ikseed_fs::read_text(path).map_err(|error| ScenarioError::Io { path: path.into(), error })?;
        Self::parse(&text, path)
    }

    /// Sets the provider's candidate radius (m), checked as the file's `map.radius` is: a
    /// caller's override (`ikseed seed --radius`). The maps do not depend on it.
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios");
    /// let mut scenario = ikseed::Scenario::load(dir.join("front-grasp.toml"))?;
    /// assert_eq!(scenario.radius, 0.01); // the paper's 1 cm
    /// scenario.set_radius(0.007)?;
    /// assert_eq!(scenario.radius, 0.007);
    /// assert!(scenario.set_radius(-1.0).is_err());
    /// assert_eq!(scenario.radius, 0.007); // a refused value changes nothing
    /// # Ok(())
    /// # }
    /// ```
    pub fn set_radius(&mut self, radius: f64) -> Result<(), ScenarioError> {
        check_radius(radius).map_err(|message| ScenarioError::Invalid {
            path: self.path.clone(),
            field: "map.radius".into(),
            message,
        })?;
        self.radius = radius;
        Ok(())
    }

    /// Parses scenario text; `path` names the file in errors and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario =
            toml::from_str(text).map_err(|e| ScenarioError::Toml { path: path.into(), message: e.to_string() })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let invalid = |field: String, message: String| ScenarioError::Invalid { path: path.into(), field, message };
        let finite = |field: &str, x: f64| -> Result<f64, ScenarioError> {
            if x.is_finite() { Ok(x) } else { Err(invalid(field.into(), format!("{x} is not a finite number"))) }
        };
        let positive = |field: &str, x: f64| -> Result<f64, ScenarioError> {
            if x.is_finite() && x > 0.0 { Ok(x) } else { Err(invalid(field.into(), format!("{x} must be positive"))) }
        };
        // The name becomes the default output folder (`out/<name>`): one plain path component.
        let name = raw.name.as_str();
        if name.is_empty() || name == "." || name == ".." || name.contains(['/', '\\', '\0']) {
            return Err(invalid(
                "name".into(),
                format!("{name:?} cannot name an output folder (no path separators, not empty, '.' or '..')"),
            ));
        }
        positive("map.step_deg", raw.map.step_deg)?;
        if !(MIN_STEP_DEG..=MAX_STEP_DEG).contains(&raw.map.step_deg) {
            return Err(invalid(
                "map.step_deg".into(),
                format!("{}° is not a grid step from {MIN_STEP_DEG}° to {MAX_STEP_DEG}°", raw.map.step_deg),
            ));
        }
        positive("map.cell", raw.map.cell)?;
        if !(ikseed_reach::format::MIN_CELL..=ikseed_reach::format::MAX_CELL).contains(&raw.map.cell) {
            return Err(invalid(
                "map.cell".into(),
                format!("{} m is not a cell size from 0.1 mm to 1 km", raw.map.cell),
            ));
        }
        check_radius(raw.map.radius).map_err(|message| invalid("map.radius".into(), message))?;
        check_radius(raw.map.pose_radius).map_err(|message| invalid("map.pose_radius".into(), message))?;
        if !(MIN_STEP_DEG..=MAX_STEP_DEG).contains(&raw.map.pose_step_deg) {
            return Err(invalid(
                "map.pose_step_deg".into(),
                format!("{}° is not a grid step from {MIN_STEP_DEG}° to {MAX_STEP_DEG}°", raw.map.pose_step_deg),
            ));
        }
        if !(raw.map.pose_angle_deg > 0.0 && raw.map.pose_angle_deg <= 180.0) {
            return Err(invalid(
                "map.pose_angle_deg".into(),
                format!("{}° is not an angle above 0° and at most 180°", raw.map.pose_angle_deg),
            ));
        }
        if !(1..=MAX_VERIFY_ITERATIONS).contains(&raw.map.verify_iterations) {
            return Err(invalid(
                "map.verify_iterations".into(),
                format!("{} is not an iteration budget from 1 to {MAX_VERIFY_ITERATIONS}", raw.map.verify_iterations),
            ));
        }
        let measure = measure(&raw.goodness, &positive, &invalid)?;

        let mut fixed = BTreeMap::new();
        for (k, v) in &raw.trunk.fixed {
            fixed.insert(k.clone(), finite(&format!("trunk.fixed.{k}"), *v)?);
        }
        for (k, v) in &raw.trunk.fixed_deg {
            if fixed.insert(k.clone(), finite(&format!("trunk.fixed_deg.{k}"), *v)?.to_radians()).is_some() {
                return Err(invalid(format!("trunk.fixed_deg.{k}"), "also given in trunk.fixed".into()));
            }
        }

        let mut genes = Vec::new();
        for (i, g) in raw.genes.iter().enumerate() {
            let field = format!("gene[{i}] ({})", g.joint);
            let range = match (g.range, g.range_deg) {
                (Some(r), None) => r,
                (None, Some(r)) => [r[0].to_radians(), r[1].to_radians()],
                _ => return Err(invalid(field, "give exactly one of `range` (rad or m) and `range_deg`".into())),
            };
            if !(range[0].is_finite() && range[1].is_finite()) {
                return Err(invalid(format!("{field}.range"), format!("[{}, {}] is not finite", range[0], range[1])));
            }
            if range[0] >= range[1] {
                return Err(invalid(
                    format!("{field}.range"),
                    format!(
                        "[{}, {}] is empty; a range needs lower < upper (use trunk.fixed for a fixed value)",
                        range[0], range[1]
                    ),
                ));
            }
            if fixed.contains_key(&g.joint) {
                return Err(invalid(field, "the joint is also in trunk.fixed".into()));
            }
            if genes.iter().any(|x: &GeneSpec| x.joint == g.joint) {
                return Err(invalid(field, "the joint has two genes".into()));
            }
            genes.push(GeneSpec { joint: g.joint.clone(), range: (range[0], range[1]), scope: g.scope });
        }

        if raw.steps.is_empty() {
            return Err(invalid("step".into(), "a scenario needs at least one [[step]]".into()));
        }
        let mut steps = Vec::new();
        for (i, s) in raw.steps.iter().enumerate() {
            if s.targets.is_empty() {
                return Err(invalid(format!("step[{i}].target"), "a step needs at least one [[step.target]]".into()));
            }
            let mut targets = Vec::new();
            for (k, t) in s.targets.iter().enumerate() {
                let field = format!("step[{i}].target[{k}]");
                for (c, x) in t.xyz.iter().enumerate() {
                    finite(&format!("{field}.xyz[{c}]"), *x)?;
                }
                let quat = match (t.rpy, t.rpy_deg, t.quat) {
                    (Some(r), None, None) => quat_from_rpy(r),
                    (None, Some(r), None) => quat_from_rpy([r[0].to_radians(), r[1].to_radians(), r[2].to_radians()]),
                    (None, None, Some(q)) => {
                        let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
                        if !(n.is_finite() && n > 1e-9) {
                            return Err(invalid(format!("{field}.quat"), "not a valid quaternion".into()));
                        }
                        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
                    }
                    (None, None, None) => [0.0, 0.0, 0.0, 1.0],
                    _ => return Err(invalid(field, "give at most one of `rpy`, `rpy_deg` and `quat`".into())),
                };
                if quat.iter().any(|x| !x.is_finite()) {
                    return Err(invalid(field, "the orientation is not finite".into()));
                }
                if targets.iter().any(|x: &TargetSpec| x.arm == t.arm) {
                    return Err(invalid(
                        format!("{field}.arm"),
                        format!("arm '{}' has two targets in this step", t.arm),
                    ));
                }
                let weight = t.weight.unwrap_or(1.0);
                if !(weight.is_finite() && weight > 0.0 && weight <= MAX_WEIGHT) {
                    return Err(invalid(
                        format!("{field}.weight"),
                        format!("{weight} is not a weight above 0 and at most {MAX_WEIGHT}"),
                    ));
                }
                targets.push(TargetSpec { arm: t.arm.clone(), frame: t.frame, xyz: t.xyz, quat, weight });
            }
            if s.online.is_empty() {
                return Err(invalid(format!("step[{i}].online"), "name the variables IK may move online".into()));
            }
            let name = s.name.clone().unwrap_or_else(|| format!("step {i}"));
            if let Some(other) = steps.iter().position(|x: &StepSpec| x.name == name) {
                return Err(invalid(
                    format!("step[{i}].name"),
                    format!("'{name}' is the name of step[{other}] too (genes and outputs are named after steps)"),
                ));
            }
            steps.push(StepSpec { name, seed: s.seed, online: s.online.clone(), targets });
        }
        if !steps.iter().any(|s| s.seed) {
            return Err(invalid("step".into(), "no step has seed = true: there is nothing to generate".into()));
        }
        if !steps[0].seed {
            return Err(invalid(
                "step[0].seed".into(),
                "the first step needs a seed: IK over the scenario (ikseed eval) starts from it".into(),
            ));
        }
        if let Some(&g) = raw.ga.snapshots.iter().find(|&&g| g > raw.ga.generations) {
            return Err(invalid(
                "ga.snapshots".into(),
                format!("generation {g} is past the last one, {} (ga.generations)", raw.ga.generations),
            ));
        }
        if raw.ga.population < 2 || raw.ga.parents == 0 || raw.ga.parents > raw.ga.population {
            return Err(invalid(
                "ga".into(),
                format!(
                    "population {} and parents {} (need population >= 2, 1 <= parents <= population)",
                    raw.ga.population, raw.ga.parents
                ),
            ));
        }
        if raw.ga.generations > MAX_GENERATIONS {
            return Err(invalid(
                "ga.generations".into(),
                format!("{} is beyond the most generations, {MAX_GENERATIONS}", raw.ga.generations),
            ));
        }
        if raw.ga.population > MAX_POPULATION {
            return Err(invalid(
                "ga.population".into(),
                format!("{} is beyond the largest population, {MAX_POPULATION}", raw.ga.population),
            ));
        }
        let optimizer = raw.optimizer.compile().map_err(|(field, message)| invalid(field, message))?;
        if raw.ga.stall_generations == Some(0) {
            return Err(invalid(
                "ga.stall_generations".into(),
                "must be at least 1 (leave it out to run every generation)".into(),
            ));
        }
        let perturbation = match &raw.perturbation {
            None => None,
            Some(p) => {
                if !(p.position.is_finite() && p.position >= 0.0) {
                    return Err(invalid("perturbation.position".into(), "must be >= 0".into()));
                }
                if !(p.rotation_deg.is_finite() && p.rotation_deg >= 0.0) {
                    return Err(invalid("perturbation.rotation_deg".into(), "must be >= 0".into()));
                }
                for (i, arm) in p.arms.iter().enumerate() {
                    if !steps.iter().any(|s| s.targets.iter().any(|t| t.arm == *arm)) {
                        let mut arms: Vec<&str> =
                            steps.iter().flat_map(|s| s.targets.iter().map(|t| t.arm.as_str())).collect();
                        arms.sort_unstable();
                        arms.dedup();
                        return Err(invalid(
                            format!("perturbation.arms[{i}]"),
                            format!("no target is for arm '{arm}' (the targets' arms: {arms:?})"),
                        ));
                    }
                }
                Some(PerturbationSpec {
                    position: p.position,
                    rotation: p.rotation_deg.to_radians(),
                    mode: p.mode,
                    arms: p.arms.clone(),
                })
            }
        };
        let fitness = raw.fitness.compile(perturbation.as_ref()).map_err(|(field, message)| invalid(field, message))?;
        let mut environment_toml = String::new();
        // Each object checked here, where its place in the file is known.
        let mut names: Vec<String> = Vec::new();
        for (i, o) in raw.collision.objects.iter().enumerate() {
            let line = text[..o.span().start.min(text.len())].matches('\n').count() + 1;
            let field = format!("collision.object[{i}]");
            let obj = ikseed_collision::env::EnvObject::from_toml_table(o.get_ref())
                .map_err(|m| invalid(field.clone(), format!("line {line}: {m}")))?;
            if names.contains(&obj.name) {
                return Err(invalid(field, format!("line {line}: the object name '{}' is used twice", obj.name)));
            }
            names.push(obj.name);
        }
        if !raw.collision.objects.is_empty() {
            let mut t = toml::Table::new();
            t.insert(
                "object".into(),
                toml::Value::Array(
                    raw.collision.objects.iter().map(|o| toml::Value::Table(o.get_ref().clone())).collect(),
                ),
            );
            environment_toml = toml::to_string(&t).map_err(|e| invalid("collision.object".into(), e.to_string()))?;
        }
        let mut virtual_base = match raw.robot.virtual_base.as_deref() {
            None => None,
            Some(v) => virtual_base_named(v).ok_or_else(|| {
                invalid("robot.virtual_base".into(), format!("'{v}' is not \"none\", \"planar\" or \"xyz-theta\""))
            })?,
        };
        if let Some(o) = raw.robot.virtual_base_origin {
            if let Some((i, x)) = o.iter().enumerate().find(|(_, x)| !x.is_finite() || x.abs() > 1e3) {
                return Err(invalid(
                    format!("robot.virtual_base_origin[{i}]"),
                    format!("{x} is not a finite offset within 1 km"),
                ));
            }
            match virtual_base.as_mut() {
                Some(vb) => vb.origin = o,
                None => {
                    return Err(invalid(
                        "robot.virtual_base_origin".into(),
                        "needs a virtual base: add `virtual_base = \"planar\"` (or \"xyz-theta\")".into(),
                    ));
                }
            }
        }
        if !(raw.collision.margin.is_finite() && (0.0..=MAX_COLLISION_MARGIN).contains(&raw.collision.margin)) {
            return Err(invalid(
                "collision.margin".into(),
                format!("{} m is not a clearance from 0 to {MAX_COLLISION_MARGIN} m", raw.collision.margin),
            ));
        }
        if raw.collision.srdf.is_none() && !raw.collision.generate_matrix {
            return Err(invalid(
                "collision.generate_matrix".into(),
                "false needs an `srdf`: without one, only adjacent links would be allowed to touch".into(),
            ));
        }
        Ok(Scenario {
            path: path.to_path_buf(),
            name: raw.name,
            description: raw.description,
            urdf: dir.join(raw.robot.urdf),
            arms: dir.join(raw.robot.arms),
            virtual_base,
            mesh_path: raw.robot.mesh_path.iter().map(|p| dir.join(p)).collect(),
            strict: raw.robot.strict,
            map_files: raw.map.files.iter().map(|(k, v)| (k.clone(), dir.join(v))).collect(),
            map_step: raw.map.step_deg.to_radians(),
            map_cell: raw.map.cell,
            radius: raw.map.radius,
            pose_step: raw.map.pose_step_deg.to_radians(),
            pose_radius: raw.map.pose_radius,
            pose_angle: raw.map.pose_angle_deg.to_radians(),
            verify_reach: raw.map.verify_reach,
            verify_iterations: raw.map.verify_iterations,
            map_cache: raw.map.cache.map(|c| dir.join(c)),
            measure,
            population: raw.ga.population,
            parents: raw.ga.parents,
            generations: raw.ga.generations,
            stall_generations: raw.ga.stall_generations,
            rng_seed: raw.ga.seed,
            snapshots: raw.ga.snapshots,
            optimizer,
            fixed,
            lifter: raw.trunk.lifter,
            genes,
            collision: raw.collision.enabled,
            collision_margin: raw.collision.margin,
            srdf: raw.collision.srdf.map(|p| dir.join(p)),
            generate_matrix: raw.collision.generate_matrix,
            environment_toml,
            steps,
            perturbation,
            fitness,
        })
    }

    /// The indices of the steps the generator seeds.
    pub fn seeded_steps(&self) -> impl Iterator<Item = usize> + '_ {
        self.steps.iter().enumerate().filter(|(_, s)| s.seed).map(|(i, _)| i)
    }
}

/// The quaternion `[x, y, z, w]` of URDF roll, pitch, yaw.
pub fn quat_from_rpy(rpy: [f64; 3]) -> [f64; 4] {
    let q = glam::DQuat::from_euler(glam::EulerRot::ZYX, rpy[2], rpy[1], rpy[0]);
    [q.x, q.y, q.z, q.w]
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "t"
[robot]
urdf = "r.urdf"
arms = "arms.toml"
[[gene]]
joint = "base_y_joint"
range = [-1.0, 1.0]
[[step]]
online = ["arm:right"]
[[step.target]]
arm = "right"
xyz = [0.5, 0.0, 0.8]
rpy_deg = [0.0, 90.0, 0.0]
"#;

    fn parse(s: &str) -> Result<Scenario, ScenarioError> {
        Scenario::parse(s, Path::new("/data/s/scn.toml"))
    }

    #[test]
    fn defaults_and_paths() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.urdf, PathBuf::from("/data/s/r.urdf"));
        assert_eq!((s.population, s.parents, s.generations), (50, 10, 300));
        assert_eq!(s.measure, Measure::Goodness(GoodnessParams { d_max: 0.25, w: 1.0 }));
        assert_eq!((s.radius, s.map_cell), (0.01, 0.05));
        assert_eq!(s.pose_radius, 0.05);
        assert!((s.pose_step - 30f64.to_radians()).abs() < 1e-15 && (s.pose_angle - 30f64.to_radians()).abs() < 1e-15);
        assert!((s.map_step - 2f64.to_radians()).abs() < 1e-15);
        assert_eq!(s.steps[0].targets[0].frame, TargetFrame::Grasp);
        let q = s.steps[0].targets[0].quat;
        // A 90 degree pitch: (0, sin 45, 0, cos 45).
        assert!((q[1] - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15 && (q[3] - q[1]).abs() < 1e-15);
        assert!(s.collision && s.environment_toml.is_empty());
    }

    #[test]
    fn the_goodness_table_chooses_the_measure() {
        let with =
            |table: &str| parse(&MINIMAL.replace("[[step]]", &format!("[goodness]\n{table}\n[[step]]"))).unwrap();
        assert_eq!(parse(MINIMAL).unwrap().measure, Measure::Goodness(GoodnessParams { d_max: 0.25, w: 1.0 }));
        assert_eq!(with("d_max = 0.5\nw = 2.0").measure, Measure::Goodness(GoodnessParams { d_max: 0.5, w: 2.0 }));
        assert_eq!(with("measure = \"yoshikawa\"").measure, Measure::Yoshikawa);
        assert_eq!(with("measure = \"inverse-condition\"").measure, Measure::InverseCondition);
        assert_eq!(with("measure = \"manip1\"").measure, Measure::TracIkManip1 { k: 1.0 });
        assert_eq!(with("measure = \"manip2\"\nk = 3.0").measure, Measure::TracIkManip2 { k: 3.0 });
        // Every name the scenario accepts is the measure's own name.
        for name in MEASURE_NAMES {
            assert_eq!(with(&format!("measure = \"{name}\"")).measure.name(), name);
        }
        assert_eq!(parse(MINIMAL).unwrap().verify_iterations, 25);
        let s = parse(&MINIMAL.replace("[[step]]", "[map]\nverify_iterations = 40\n[[step]]")).unwrap();
        assert_eq!(s.verify_iterations, 40);
    }

    #[test]
    fn a_radius_override_is_checked_as_the_file_is() {
        let mut s = parse(MINIMAL).unwrap();
        s.set_radius(0.007).unwrap();
        assert_eq!(s.radius, 0.007);
        for bad in [0.0, -0.01, f64::NAN, f64::INFINITY, MAX_RADIUS * 1.01] {
            let e = s.set_radius(bad).unwrap_err().to_string();
            assert!(e.contains("map.radius") && e.contains("/data/s/"), "{bad}: {e}");
            assert_eq!(s.radius, 0.007, "a refused {bad} changed the radius");
            // The same values in the file are refused with the same message.
            let text = MINIMAL.replace("[[step]]", &format!("[map]\nradius = {bad:?}\n[[step]]"));
            if let Ok(file) = toml::from_str::<toml::Value>(&text).map(|_| text) {
                let from_file = parse(&file).unwrap_err().to_string();
                assert_eq!(from_file, e, "{bad}");
            }
        }
        s.set_radius(MAX_RADIUS).unwrap();
    }

    #[test]
    fn bad_scenarios_name_the_field() {
        // The minimal scenario with `tables` (TOML) before its step.
        let before_step = |tables: &str| MINIMAL.replace("[[step]]", &format!("{tables}[[step]]"));
        let cases: Vec<(String, &str)> = vec![
            (MINIMAL.replace("range = [-1.0, 1.0]", "range = [1.0, 1.0]"), "gene[0] (base_y_joint).range"),
            (MINIMAL.replace("range = [-1.0, 1.0]", "range = [1.0, 1.0]\nrange_deg = [0.0, 1.0]"), "exactly one"),
            (MINIMAL.replace("online = [\"arm:right\"]", "online = []"), "step[0].online"),
            (MINIMAL.replace("xyz = [0.5, 0.0, 0.8]", "xyz = [0.5, nan, 0.8]"), "step[0].target[0].xyz[1]"),
            (MINIMAL.replace("name = \"t\"", "name = \"t\"\nbogus = 1"), "unknown field `bogus`"),
            (before_step("[ga]\npopulation = 5\nparents = 9\n"), "parents 9"),
            (MINIMAL.replace("[[step]]\n", "[[step]]\nseed = false\n"), "nothing to generate"),
            (
                MINIMAL
                    .replace("rpy_deg = [0.0, 90.0, 0.0]", "rpy_deg = [0.0, 90.0, 0.0]\nquat = [0.0, 0.0, 0.0, 1.0]"),
                "at most one",
            ),
            (MINIMAL.replace("[[gene]]", "[trunk]\nfixed = { base_y_joint = 0.0 }\n[[gene]]"), "also in trunk.fixed"),
            // Extra elements of a fixed-size list are an error, not dropped.
            (MINIMAL.replace("xyz = [0.5, 0.0, 0.8]", "xyz = [0.5, 0.0, 0.8, 9.0]"), "invalid length 4"),
            (MINIMAL.replace("range = [-1.0, 1.0]", "range = [-1.0, 0.0, 1.0]"), "invalid length 3"),
            (MINIMAL.replace("rpy_deg = [0.0, 90.0, 0.0]", "rpy_deg = [0.0, 90.0, 0.0, 90.0]"), "invalid length 4"),
            (MINIMAL.replace("range = [-1.0, 1.0]", "range = [-inf, 1.0]"), "is not finite"),
            (MINIMAL.replace("name = \"t\"", "name = \"../../evil\""), "cannot name an output folder"),
            (MINIMAL.replace("name = \"t\"", "name = \"\""), "cannot name an output folder"),
            (before_step("[map]\nradius = 1000.0\n"), "map.radius"),
            (before_step("[map]\npose_radius = 0.0\n"), "map.pose_radius: 0 must be positive"),
            (before_step("[map]\npose_step_deg = 0.0\n"), "map.pose_step_deg: 0° is not a grid step"),
            (before_step("[map]\npose_angle_deg = 181.0\n"), "map.pose_angle_deg: 181° is not an angle"),
            (before_step("[map]\npose_angle_deg = nan\n"), "map.pose_angle_deg"),
            (before_step("[ga]\npopulation = 1000000000000\n"), "ga.population"),
            (before_step("[ga]\nstall_generations = 0\n"), "ga.stall_generations"),
            (before_step("[map]\nverify_iterations = 0\n"), "map.verify_iterations: 0 is not an iteration budget"),
            (before_step("[goodness]\nmeasure = \"volume\"\n"), "goodness.measure: unknown measure \"volume\""),
            (before_step("[goodness]\nmeasure = \"yoshikawa\"\nd_max = 0.3\n"), "goodness.d_max: the measure"),
            (before_step("[goodness]\nmeasure = \"manip2\"\nw = 2.0\n"), "goodness.w: the measure"),
            (before_step("[goodness]\nk = 2.0\n"), "goodness.k: the measure \"paper\" has no parameter k"),
            (before_step("[goodness]\nmeasure = \"manip1\"\nk = -1.0\n"), "goodness.k"),
            (before_step("[goodness]\nd_max = 0.0\n"), "goodness.d_max"),
            (before_step("[ga]\ngenerations = 5\nsnapshots = [3, 9]\n"), "ga.snapshots"),
            (
                MINIMAL.replace("[[step]]\n", "[[step]]\nseed = false\n")
                    + "[[step]]\nname = \"b\"\nonline = [\"arm:right\"]\n[[step.target]]\narm = \"right\"\nxyz = [0.5, 0.0, 0.8]\n",
                "step[0].seed",
            ),
            (
                format!(
                    "{MINIMAL}[[step]]\nname = \"step 0\"\nonline = [\"arm:right\"]\n[[step.target]]\narm = \"right\"\nxyz = [0.5, 0.0, 0.8]\n"
                ),
                "step[1].name",
            ),
            (format!("{MINIMAL}[perturbation]\nposition = 0.01\narms = [\"lefty\"]\n"), "perturbation.arms[0]"),
            (
                MINIMAL.replace("xyz = [0.5, 0.0, 0.8]", "xyz = [0.5, 0.0, 0.8]\nweight = 0.0"),
                "step[0].target[0].weight",
            ),
            (
                MINIMAL.replace("xyz = [0.5, 0.0, 0.8]", "xyz = [0.5, 0.0, 0.8]\nweight = inf"),
                "step[0].target[0].weight",
            ),
            (before_step("[fitness]\nkind = \"robust\"\n"), "fitness.kind: \"robust\" perturbs the targets"),
            (
                format!("{}[perturbation]\nposition = 0.0\n", before_step("[fitness]\nkind = \"robust\"\n")),
                "a position or rotation above 0",
            ),
            (before_step("[fitness]\nkind = \"sturdy\"\n"), "fitness.kind: 'sturdy' is not one of"),
            (before_step("[fitness]\ncopies = \"edges\"\n"), "fitness.copies: 'edges'"),
            (before_step("[fitness]\nscale = 0.0\n"), "fitness.scale"),
            (before_step("[fitness]\nscale = 5.0\n"), "fitness.scale"),
            (before_step("[fitness]\niterations = 0\n"), "fitness.iterations"),
            (before_step("[fitness]\nquantile = 0.1\n"), "unknown field `quantile`"),
            // Collision objects are checked where they are written.
            (
                before_step("[[collision.object]]\nname = \"t\"\nshape = \"box\"\nsize = [-1.0, 1.0, 1.0]\n"),
                "collision.object[0]: line 9: object 't': 'size'",
            ),
            (
                before_step(
                    "[[collision.object]]\nname = \"t\"\nshape = \"ball\"\n[[collision.object]]\nname = \"t\"\nshape = \"box\"\nsize = [1.0, 1.0, 1.0]\n",
                ),
                "unknown shape 'ball'",
            ),
            (
                before_step(
                    "[[collision.object]]\nname = \"t\"\nshape = \"sphere\"\nradius = 0.1\n[[collision.object]]\nname = \"t\"\nshape = \"sphere\"\nradius = 0.2\n",
                ),
                "collision.object[1]: line 13: the object name 't' is used twice",
            ),
        ];
        for (text, want) in cases {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("scn.toml"), "want '{want}' in: {e}");
        }
        let e = Scenario::load("/no/such/scenario.toml").unwrap_err().to_string();
        assert!(e.contains("/no/such/scenario.toml"), "{e}");
    }

    #[test]
    fn the_fitness_table_and_weights() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.fitness, FitnessSpec::default());
        assert_eq!((s.fitness.kind, s.fitness.scale, s.steps[0].targets[0].weight), (FitnessKind::Paper, 1.5, 1.0));
        let text = MINIMAL.replace("xyz = [0.5, 0.0, 0.8]", "xyz = [0.5, 0.0, 0.8]\nweight = 0.5").replace(
            "[[step]]",
            "[fitness]\nkind = \"robust\"\ncopies = \"corners\"\nscale = 0.5\niterations = 40\n[[step]]",
        ) + "[perturbation]\nposition = 0.02\nrotation_deg = 4.0\n";
        let s = parse(&text).unwrap();
        let f = s.fitness;
        assert_eq!((f.kind, f.copies, f.scale, f.iterations), (FitnessKind::Robust, CopySet::Corners, 0.5, 40));
        assert_eq!(s.steps[0].targets[0].weight, 0.5);
        // The copies: the box's corners at half the bounds, the rotation's signs the position's.
        let offsets = f.copy_offsets(s.perturbation.as_ref());
        assert_eq!(offsets.len(), 8);
        let r = 2.0f64.to_radians();
        assert!(offsets.iter().all(|(d, a)| {
            d.iter().zip(a).all(|(x, y)| x.abs() == 0.01 && (y.abs() - r).abs() < 1e-15 && x.signum() == y.signum())
        }));
        let mut signs: Vec<[bool; 3]> = offsets.iter().map(|(d, _)| d.map(|x| x > 0.0)).collect();
        signs.sort();
        signs.dedup();
        assert_eq!(signs.len(), 8, "every corner once");
        // The faces: one axis at a time, both signs, no rotation.
        let faces = CopySet::Faces.offsets(0.1, 0.2);
        assert_eq!(faces.len(), 6);
        for (i, (d, a)) in faces.iter().enumerate() {
            assert_eq!(*a, [0.0; 3]);
            assert_eq!(d[i / 2], if i % 2 == 0 { 0.1 } else { -0.1 });
            assert_eq!(d.iter().filter(|x| **x != 0.0).count(), 1);
        }
        assert!(FitnessSpec::default().copy_offsets(None).is_empty());
    }

    #[test]
    fn environment_objects_pass_through_as_collision_toml() {
        let text = MINIMAL.replace(
            "[[step]]",
            "[[collision.object]]\nname = \"table\"\nshape = \"box\"\nsize = [1.0, 1.0, 0.1]\nxyz = [1.0, 0.0, 0.7]\n[[step]]",
        );
        let s = parse(&text).unwrap();
        assert!(
            s.environment_toml.contains("[[object]]") && s.environment_toml.contains("table"),
            "{}",
            s.environment_toml
        );
    }
}
