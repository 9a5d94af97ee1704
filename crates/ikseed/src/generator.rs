//! The IK seed generator: a genetic algorithm over the trunk and mobile-base variables that
//! maximises the minimum goodness over all targets of a scenario, avoiding collisions.
//!
//! For one gene: decode it into the trunk variables of every seeded step; bring each hand target
//! into its arm-base frame; ask the arm-initial-guess provider for candidates; score each by
//! goodness over the step's online variables; drop colliding ones; take the best per target, and
//! the minimum over all targets as the fitness.

use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};

use glam::{DAffine3, DQuat, DVec3};
use ikseed_collision::{
    AcmOptions, AllowedCollisionMatrix, CollisionChecker, CollisionWorkspace, Environment, MeshLoader,
};
use ikseed_ga::{Ga, GaConfig, GaResult};
use ikseed_goodness::{GoodnessEvaluator, GoodnessParams, GoodnessWorkspace, Measure};
use ikseed_ik::{IkConfig, IkSolver, IkTip, IkWorkspace, Target};
use ikseed_kinematics::{Chain, Lifter, LinkId, LoadOptions, Model, VarId, VarSubset};
use ikseed_reach::{
    Arm, ArmInitialGuessProvider, ArmsFile, BuildOptions, MapBuilder, MapError, ProviderWorkspace, ReachabilityMap,
    SampleView,
};

use crate::bound::{BoundPlan, BoundState, below};
use crate::scenario::{GeneScope, LifterMode, Scenario, TargetFrame};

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

/// A target compiled against the robot.
#[derive(Debug)]
struct TargetPlan {
    arm: usize,
    /// Targets of one class (same arm, goodness tip and online variables) with the same trunk
    /// state and hand pose have the same candidate list, goodness included.
    list_class: usize,
    /// The hand link's pose demanded by the target, in the world frame.
    hand_world: DAffine3,
    /// Goodness of this target over its online variables.
    goodness: GoodnessEvaluator,
    /// The arm's state variables, in provider order.
    arm_vars: Vec<VarId>,
    name: String,
    /// A short local IK over the arm's joints, on the chain from the arm's base link to the
    /// target's link, that checks the exact target is reachable from a candidate (`None` when
    /// the scenario turns the check off).
    verifier: Option<IkSolver>,
    /// The target pose of the verifier (the target frame in the world).
    target_world: DAffine3,
    /// The goodness bound that lets a search with a cutoff skip samples before their wrist is
    /// solved (`None` when the online variables are not of the kinds it handles).
    bound: Option<BoundPlan>,
}

impl TargetPlan {
    /// True when the target's exact pose is reachable from `q` by the verifier's short local
    /// IK (or the check is off). The trunk is held, so the target is posed in the arm's base
    /// frame once, from `base` (world -> arm base).
    fn reaches(&self, base: &Chain, q: &[f64], ws: Option<&mut IkWorkspace>, out: &mut [f64]) -> bool {
        match (&self.verifier, ws) {
            (Some(v), Some(ws)) => {
                let target = Target::Pose(base.fk(q).inverse() * self.target_world);
                v.solve(q, std::slice::from_ref(&target), ws, out).is_ok_and(|r| r.converged())
            }
            _ => true,
        }
    }
}

#[derive(Debug)]
struct StepPlan {
    index: usize,
    /// The index of this step's first target in the global target order (of the scratch buffers).
    first: usize,
    name: String,
    targets: Vec<TargetPlan>,
}

/// An arm with its provider.
#[derive(Debug)]
struct ArmSlot {
    name: String,
    provider: ArmInitialGuessProvider,
    /// World -> arm base.
    base_chain: Chain,
}

/// The result of one step for a gene.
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
    /// The fitness: the minimum goodness over all targets when every target has a
    /// collision-free candidate; otherwise minus the share of targets that have none (in
    /// [-1, 0)), so that the GA climbs toward feasible genes.
    pub fitness: f64,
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

/// The most candidates [`SeedGenerator::diagnose`] examines per gene and target.
pub const DIAGNOSIS_CANDIDATES: usize = 64;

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
    /// The provider's query of every target of every seeded step (global target order).
    queries: Vec<ProviderWorkspace>,
    /// The candidates of the targets of multi-target steps, row after row.
    states: Vec<Vec<f64>>,
    scored: Vec<Vec<(f64, u32)>>,
    /// The order in which steps are scored: `(key, step)`, lowest key first.
    order: Vec<(f64, usize)>,
    /// Per target: the goodness of the first batch of its candidates (how many, and their
    /// values), when the step order's estimate computed them for the current gene and the
    /// target's search has not used them yet.
    first_batch: Vec<Option<(usize, [f64; BATCH])>>,
    /// The chosen candidates of a step's targets, row after row.
    chosen: Vec<f64>,
    /// The map samples each target's last query found.
    hits: Vec<usize>,
    /// Per target: the hand pose in its arm's base frame, and the target whose query it shares
    /// (itself, or an earlier target of the same arm with the same pose bit for bit, such as a
    /// hand that holds still while the other one moves).
    hands: Vec<DAffine3>,
    query_of: Vec<usize>,
    /// Per target: the key of its candidate list (class, trunk state and hand pose bits), and the
    /// list when it was found in the generator's cache (no query was made then).
    keys: Vec<Vec<u64>>,
    lists: Vec<Option<Arc<CandidateList>>>,
    /// A candidate list being recorded while it streams from the provider.
    rec_values: Vec<f64>,
    rec_goodness: Vec<f64>,
    /// The check outcomes of the list being recorded (1 yes, 2 no, 0 not asked), and the list
    /// position of each row of a target's kept candidates.
    rec_accepted: Vec<u8>,
    /// The samples the list being recorded skipped (see [`CandidateList::skipped`]).
    rec_skipped: Vec<(u32, u64, f64)>,
    row_index: Vec<u32>,
    /// The reach check's workspaces, per target, and its output buffer.
    ik: Vec<Option<IkWorkspace>>,
    ik_out: Vec<f64>,
    goodness: GoodnessWorkspace,
    /// The configurations of a batch of candidates being scored, and their arm values.
    lanes: [Vec<f64>; BATCH],
    pending: Vec<f64>,
    collision: Option<CollisionWorkspace>,
    bound: BoundState,
}

/// How many candidates of a target are scored together.
const BATCH: usize = 4;

/// The weight of the goodness estimate against the candidate count in the order of the steps
/// (see [`SeedGenerator::fitness_above`]).
const ORDER_GAMMA: f64 = 8.0;

/// How many map samples of a list have their goodness bound computed before the list may stop:
/// it goes on while at least a third of them are skipped (a bound costs about half of what a
/// skipped sample saves; ad-hoc runs with 8 to 32 here and a half or a third, `docs/benchmarks.md`).
const BOUND_TRIAL: usize = 32;

/// How many candidates of a target are tried against collisions before giving up on it.
const MAX_COLLISION_TRIES: usize = 48;

/// The default memory of the candidate-list cache, in MiB.
const LIST_CACHE_MIB: usize = 32;

/// The complete candidate list of one target for one trunk state, in provider order: each
/// candidate's arm values and goodness. It is a pure function of its key, so replaying it gives
/// the same decisions, to the bit, as streaming the provider and computing the goodness again.
#[derive(Debug)]
struct CandidateList {
    /// The map samples the query found.
    hits: usize,
    /// Row after row, `width` values per candidate.
    values: Vec<f64>,
    goodness: Vec<f64>,
    /// Per candidate, whether it passed the collision and reach checks, once some search asked:
    /// 0 not yet, 1 yes, 2 no. The checks are pure functions of the key and the candidate (the
    /// other arms are at rest), so any thread may fill them in.
    accepted: Vec<AtomicU8>,
    /// The map samples the recording search skipped, their goodness bound below its cutoff
    /// (never in the first batch): `(position, linear index, bound)`, the position being the
    /// number of candidates before the sample's. A replay with a lower cutoff solves those
    /// whose bound reaches it, in their place, so any search may replay any list.
    skipped: Vec<(u32, u64, f64)>,
}

/// The candidate lists computed recently, shared by the threads, oldest evicted first. GA
/// children often repeat a parent's trunk state for some steps (a quarter of the front-grasp step
/// evaluations), and a hand that holds still over several steps repeats its list within a gene.
#[derive(Debug, Default)]
struct ListCache {
    map: HashMap<Vec<u64>, Arc<CandidateList>>,
    order: VecDeque<Vec<u64>>,
    /// The `f64`s stored, and the most it may store.
    stored: usize,
    capacity: usize,
}

impl CandidateList {
    /// Its size in `f64`s (the check outcomes rounded up to whole `f64`s).
    fn size(&self) -> usize {
        self.values.len() + self.goodness.len() + self.accepted.len().div_ceil(8) + 3 * self.skipped.len()
    }
}

impl ListCache {
    fn get(&self, key: &[u64]) -> Option<Arc<CandidateList>> {
        self.map.get(key).cloned()
    }

    fn insert(&mut self, key: &[u64], list: CandidateList) {
        if self.map.contains_key(key) {
            return;
        }
        let size = list.size();
        if size > self.capacity {
            return;
        }
        while self.stored + size > self.capacity {
            let Some(old) = self.order.pop_front() else { return };
            if let Some(l) = self.map.remove(&old) {
                self.stored -= l.size();
            }
        }
        self.stored += size;
        self.order.push_back(key.to_vec());
        self.map.insert(key.to_vec(), Arc::new(list));
    }
}

/// The iteration budget of the reach check: from a candidate within the map radius a reachable
/// target converges in a handful of iterations.
const VERIFY_ITERATIONS: u32 = 25;

/// The compiled scenario: robot, providers, collision checker, gene layout.
#[derive(Debug)]
pub struct SeedGenerator {
    scenario: Scenario,
    model: Arc<Model>,
    arms: Vec<ArmSlot>,
    checker: Option<CollisionChecker>,
    /// Per arm: the checker restricted to the pairs its joints move (`restricted_to_variables`),
    /// for a target searched alone: the other pairs do not change between its candidates.
    arm_checkers: Vec<Option<CollisionChecker>>,
    rest: Vec<f64>,
    genes: Vec<GeneSlot>,
    lifter: Option<(Lifter, f64)>,
    steps: Vec<StepPlan>,
    generations: usize,
    rng_seed: u64,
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
    /// Compiles a scenario: loads the robot and arm descriptions, opens (or builds and caches)
    /// the reachability maps, builds the collision checker, and checks every name, range and
    /// target against the robot. Errors before the GA starts on anything it cannot use, including
    /// a target that no sampled gene brings within reach.
    pub fn new(
        scenario: Scenario,
        options: &GeneratorOptions,
        events: &(dyn Fn(SetupEvent) + Sync),
    ) -> Result<SeedGenerator, SeedError> {
        let path = scenario.path.clone();
        let invalid = |field: String, message: String| SeedError::Invalid { path: path.clone(), field, message };
        if let Some(g) = options.generations.filter(|&g| g > crate::scenario::MAX_GENERATIONS) {
            return Err(invalid(
                "ga.generations".into(),
                format!("the override {g} is beyond the most generations, {}", crate::scenario::MAX_GENERATIONS),
            ));
        }
        let load = LoadOptions { virtual_base: scenario.virtual_base.clone(), strict: scenario.strict };
        let model = Arc::new(Model::from_urdf_file(&scenario.urdf, &load)?);
        for message in model.warnings() {
            events(SetupEvent::Warning { path: scenario.urdf.clone(), message: message.clone() });
        }
        let arms_file = ArmsFile::read(&scenario.arms)?;
        arms_file.check_robot(&scenario.urdf).map_err(|e| invalid("robot.arms".into(), e.to_string()))?;
        let cache = options.cache_dir.clone().or_else(|| scenario.map_cache.clone()).unwrap_or_else(default_cache_dir);
        if let Some(arm) = scenario.map_files.keys().find(|a| arms_file.arm(a).is_err()) {
            let known: Vec<&str> = arms_file.arms.iter().map(|a| a.name.as_str()).collect();
            return Err(invalid(
                format!("map.files.{arm}"),
                format!("no arm '{arm}' in {} (arms: {known:?})", scenario.arms.display()),
            ));
        }

        // Variables by name, with the field that names them.
        let var = |field: &str, name: &str| {
            model.variable_id(name).map_err(|_| {
                let base_joint = ["base_x_joint", "base_y_joint", "base_z_joint", "base_theta_joint"].contains(&name);
                let hint = if model.joint_id(name).is_ok() {
                    "is a fixed or mimic joint, not a variable".to_string()
                } else if base_joint && scenario.virtual_base.is_none() {
                    format!(
                        "the robot '{}' has no joint '{name}': to add a mobile base in front of its root link, set \
                         `virtual_base = \"planar\"` (x, y, theta) or \"xyz-theta\" in the scenario's [robot] table \
                         (or pass --virtual-base planar)",
                        model.name()
                    )
                } else {
                    format!("the robot '{}' has no joint '{name}'", model.name())
                };
                invalid(field.to_string(), format!("'{name}' {hint}"))
            })
        };

        // The rest state: 0 (or the middle of the range when 0 is outside it), then the fixed
        // values, which must lie inside the limits.
        let mut rest: Vec<f64> = model
            .variables()
            .iter()
            .map(|v| if v.lower <= 0.0 && 0.0 <= v.upper { 0.0 } else { 0.5 * (v.lower + v.upper) })
            .collect();
        // The arms file's rest pose, for the joints that nothing else sets (an idle arm, a head).
        for (name, value) in arms_file.rest_values() {
            let field = format!("rest.{name} ({})", scenario.arms.display());
            let v = var(&field, name)?;
            let vv = model.variable(v);
            if value < vv.lower || value > vv.upper {
                return Err(invalid(
                    field,
                    format!("{value} is outside the joint's limits [{}, {}]", vv.lower, vv.upper),
                ));
            }
            rest[v.index()] = value;
        }
        for (name, &value) in &scenario.fixed {
            let v = var(&format!("trunk.fixed.{name}"), name)?;
            let vv = model.variable(v);
            if value < vv.lower || value > vv.upper {
                return Err(invalid(
                    format!("trunk.fixed.{name}"),
                    format!("{value} is outside the joint's limits [{}, {}]", vv.lower, vv.upper),
                ));
            }
            rest[v.index()] = value;
        }

        // Seeded steps and the gene layout.
        let seeded: Vec<usize> = scenario.seeded_steps().collect();
        let mut genes = Vec::new();
        for (i, g) in scenario.genes.iter().enumerate() {
            let field = format!("gene[{i}] ({})", g.joint);
            let v = var(&field, &g.joint)?;
            let vv = model.variable(v);
            if g.range.0 < vv.lower - 1e-12 || g.range.1 > vv.upper + 1e-12 {
                return Err(invalid(
                    format!("{field}.range"),
                    format!(
                        "[{}, {}] is not inside the joint's limits [{}, {}]",
                        g.range.0, g.range.1, vv.lower, vv.upper
                    ),
                ));
            }
            match g.scope {
                GeneScope::Shared => genes.push(GeneSlot { var: v, name: g.joint.clone(), range: g.range, step: None }),
                GeneScope::PerStep => {
                    for &s in &seeded {
                        genes.push(GeneSlot {
                            var: v,
                            name: format!("{}@{}", g.joint, scenario.steps[s].name),
                            range: g.range,
                            step: Some(s),
                        })
                    }
                }
            }
        }
        if genes.is_empty() {
            return Err(invalid("gene".into(), "the scenario has no [[gene]]: there is nothing to optimise".into()));
        }

        // The lifter coupling.
        let lifter = match scenario.lifter {
            LifterMode::Free => None,
            LifterMode::HeightOnly => {
                let spec = arms_file.trunk.lifter.clone().ok_or_else(|| {
                    invalid("trunk.lifter".into(), format!("{} describes no [trunk] lifter", scenario.arms.display()))
                })?;
                let lifter = Lifter::from_names(&model, &spec.ankle, &spec.knee, &spec.base_link, &spec.top_link)?;
                if scenario.genes.iter().any(|g| g.joint == spec.knee) || scenario.fixed.contains_key(&spec.knee) {
                    return Err(invalid(
                        "trunk.lifter".into(),
                        format!(
                            "with lifter = \"height-only\" the knee '{}' follows the ankle: it cannot be a gene or fixed",
                            spec.knee
                        ),
                    ));
                }
                let x0 = lifter.forward(0.0, 0.0).0;
                Some((lifter, x0))
            }
        };

        // Arms used by the targets, with their providers.
        let mut arms: Vec<ArmSlot> = Vec::new();
        let arm_index = |name: &str, field: &str, arms: &mut Vec<ArmSlot>| -> Result<usize, SeedError> {
            if let Some(i) = arms.iter().position(|a| a.name == name) {
                return Ok(i);
            }
            let desc = arms_file.arm(name).map_err(|_| {
                let known: Vec<&str> = arms_file.arms.iter().map(|a| a.name.as_str()).collect();
                invalid(field.to_string(), format!("no arm '{name}' in {} (arms: {known:?})", scenario.arms.display()))
            })?;
            let arm = Arm::new(&model, desc)
                .map_err(|e| invalid(format!("robot.arms ({})", scenario.arms.display()), e.to_string()))?;
            let map = match scenario.map_files.get(name) {
                Some(file) => open_map_file(&arm, &scenario, file)?,
                None => open_or_build_map(&arm, &scenario, &cache, events)?,
            };
            let base_chain = Chain::new(&model, model.root(), arm.base_link())?;
            let provider = ArmInitialGuessProvider::new(arm, map)?;
            arms.push(ArmSlot { name: name.to_string(), provider, base_chain });
            Ok(arms.len() - 1)
        };

        // Steps.
        let mut steps = Vec::new();
        let mut classes: Vec<(usize, LinkId, Vec<VarId>)> = Vec::new();
        for &s in &seeded {
            let spec = &scenario.steps[s];
            // Online variables.
            let mut online: Vec<VarId> = Vec::new();
            for entry in &spec.online {
                let field = format!("step[{s}].online");
                if let Some(arm) = entry.strip_prefix("arm:") {
                    let i = arm_index(arm, &field, &mut arms)?;
                    online.extend(arms[i].provider.arm().state_variables());
                } else {
                    online.push(var(&field, entry)?);
                }
            }
            online.sort();
            online.dedup();
            let mut targets = Vec::new();
            for (k, t) in spec.targets.iter().enumerate() {
                let field = format!("step[{s}].target[{k}]");
                let a = arm_index(&t.arm, &format!("{field}.arm"), &mut arms)?;
                let arm = arms[a].provider.arm();
                let target = DAffine3::from_rotation_translation(
                    DQuat::from_xyzw(t.quat[0], t.quat[1], t.quat[2], t.quat[3]),
                    DVec3::from_array(t.xyz),
                );
                let (tip, hand_world): (LinkId, DAffine3) = match t.frame {
                    TargetFrame::Hand => (arm.hand_link(), target),
                    TargetFrame::Grasp => {
                        let (Some(g), Some(off)) = (arm.grasp_link(), arm.hand_to_grasp()) else {
                            return Err(invalid(
                                format!("{field}.frame"),
                                format!("arm '{}' has no grasp_link in {}", t.arm, scenario.arms.display()),
                            ));
                        };
                        (g, target * off.inverse())
                    }
                };
                let arm_vars = arm.state_variables().to_vec();
                let chain = goodness_chain(&model, tip, &online)?;
                let cols: Vec<VarId> = online.iter().copied().filter(|v| chain.variables().contains(v)).collect();
                if cols.is_empty() {
                    return Err(invalid(
                        format!("step[{s}].online"),
                        format!("no online variable moves the target of arm '{}'", t.arm),
                    ));
                }
                let class = (a, tip, cols.clone());
                let list_class = classes.iter().position(|c| *c == class).unwrap_or_else(|| {
                    classes.push(class);
                    classes.len() - 1
                });
                let bound =
                    BoundPlan::new(&model, arm, &arms[a].base_chain, tip, &cols, &rest, scenario.d_max, scenario.w);
                let cols = VarSubset::new(&model, &cols)?;
                let goodness = GoodnessEvaluator::new(
                    &model,
                    Measure::Goodness(GoodnessParams { d_max: scenario.d_max, w: scenario.w }),
                    vec![(chain, cols)],
                )?;
                let verifier = if scenario.verify_reach {
                    let config = IkConfig {
                        max_iterations: VERIFY_ITERATIONS,
                        restarts: false,
                        stop_on_stall: true,
                        stall_iterations: 8,
                        ..IkConfig::default()
                    };
                    let tip_chain = Chain::new(&model, arm.base_link(), tip)?;
                    Some(
                        IkSolver::new(&model, vec![IkTip::new(tip_chain)], VarSubset::new(&model, &arm_vars)?, config)
                            .map_err(|e| invalid(field.clone(), e.to_string()))?,
                    )
                } else {
                    None
                };
                targets.push(TargetPlan {
                    arm: a,
                    list_class,
                    hand_world,
                    goodness,
                    arm_vars,
                    name: t.arm.clone(),
                    verifier,
                    target_world: target,
                    bound,
                });
            }
            let first = steps.iter().map(|p: &StepPlan| p.targets.len()).sum();
            steps.push(StepPlan { index: s, first, name: spec.name.clone(), targets });
        }

        // Collision checking.
        let checker = if scenario.collision {
            let mut env = Environment::new();
            if !scenario.environment_toml.is_empty() {
                env = Environment::from_toml_str(&scenario.environment_toml, &scenario.path)?;
                // Relative mesh names resolve from the scenario's folder, as its other paths.
                env.set_base_dir(scenario.path.parent().map(Path::to_path_buf).unwrap_or_default());
            }
            Some(build_checker(&model, env, &scenario, &cache, events)?)
        } else {
            None
        };

        // An arm's joints come from its provider: a gene or a fixed value on one would be
        // overwritten by every candidate.
        let genes_and_fixed =
            (scenario.genes.iter().enumerate().map(|(i, g)| (format!("gene[{i}] ({})", g.joint), &g.joint)))
                .chain(scenario.fixed.keys().map(|name| (format!("trunk.fixed.{name}"), name)));
        for (field, joint) in genes_and_fixed {
            let Ok(v) = model.variable_id(joint) else { continue };
            if let Some(slot) = arms.iter().find(|a| a.provider.arm().state_variables().contains(&v)) {
                return Err(invalid(
                    field,
                    format!(
                        "'{joint}' is a joint of arm '{}', whose joints the arm-initial-guess provider chooses; genes and fixed values are for trunk and base variables",
                        slot.name
                    ),
                ));
            }
        }
        let arm_checkers = arms
            .iter()
            .map(|a| checker.as_ref().map(|c| c.restricted_to_variables(a.provider.arm().state_variables())))
            .collect();
        let mut scenario = scenario;
        if let Some(snaps) = &options.snapshots {
            scenario.snapshots = snaps.clone();
        }
        let generator = SeedGenerator {
            generations: options.generations.unwrap_or(scenario.generations),
            rng_seed: options.rng_seed.unwrap_or(scenario.rng_seed),
            scenario,
            model,
            arms,
            checker,
            arm_checkers,
            rest,
            genes,
            lifter,
            steps,
            lists: Mutex::new(ListCache {
                capacity: options.candidate_cache_mib.unwrap_or(LIST_CACHE_MIB).saturating_mul(1 << 17),
                ..ListCache::default()
            }),
            map_error: Mutex::new(None),
        };
        generator.check_reachable()?;
        Ok(generator)
    }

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
        self.checker.as_ref()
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
        c
    }

    /// Fresh per-thread scratch space.
    pub fn scratch(&self) -> Scratch {
        let targets: usize = self.steps.iter().map(|s| s.targets.len()).sum();
        Scratch {
            q: self.rest.clone(),
            queries: (0..targets).map(|_| ProviderWorkspace::new()).collect(),
            states: vec![Vec::new(); targets],
            scored: vec![Vec::new(); targets],
            order: Vec::with_capacity(self.steps.len()),
            first_batch: vec![None; targets],
            chosen: Vec::new(),
            hits: vec![0; targets],
            hands: vec![DAffine3::IDENTITY; targets],
            query_of: (0..targets).collect(),
            keys: vec![Vec::new(); targets],
            lists: vec![None; targets],
            rec_values: Vec::new(),
            rec_goodness: Vec::new(),
            rec_accepted: Vec::new(),
            rec_skipped: Vec::new(),
            row_index: Vec::new(),
            ik: self
                .steps
                .iter()
                .flat_map(|s| s.targets.iter().map(|t| t.verifier.as_ref().map(|v| v.workspace())))
                .collect(),
            ik_out: self.rest.clone(),
            goodness: self.steps[0].targets[0].goodness.workspace(),
            lanes: std::array::from_fn(|_| Vec::new()),
            pending: Vec::new(),
            collision: self.checker.as_ref().map(|c| c.workspace()),
            bound: BoundState::default(),
        }
    }

    /// Writes the trunk state of seeded step `step` for gene `genes` into `q` (which starts from
    /// the rest state). Returns false when the lifter coupling has no solution.
    fn decode(&self, genes: &[f64], step: usize, q: &mut [f64]) -> bool {
        q.copy_from_slice(&self.rest);
        for (g, slot) in genes.iter().zip(&self.genes) {
            if slot.step.is_none_or(|s| s == step) {
                q[slot.var.index()] = *g;
            }
        }
        if let Some((lifter, x0)) = &self.lifter {
            let a = q[lifter.ankle().index()];
            let Some(k) = lifter.knee_for_x(a, *x0) else { return false };
            let kv = self.model.variable(lifter.knee());
            if k < kv.lower - 1e-12 || k > kv.upper + 1e-12 {
                return false;
            }
            q[lifter.knee().index()] = k.clamp(kv.lower, kv.upper);
        }
        true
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
        let cutoff = if cutoff > 0.0 { cutoff } else { f64::NEG_INFINITY };
        let unreached = self.list_candidates(genes, s, true, cutoff > 0.0);
        if unreached > 0 && cutoff > 0.0 {
            // At least `unreached` targets fail: the fitness is at most this, below the cutoff.
            return -(unreached as f64) / self.num_targets() as f64;
        }
        let mut order = std::mem::take(&mut s.order);
        order.clear();
        let mut first = 0;
        for (k, plan) in self.steps.iter().enumerate() {
            let hits = &s.hits[first..first + plan.targets.len()];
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
            // Once a target has failed only feasibility counts: no goodness floor.
            let floor = if failed > 0 { 0.0 } else { fitness };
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
        if failed > 0 { -(failed as f64) / self.num_targets() as f64 } else { fitness }
    }

    /// An estimate of step `k`'s goodness for a gene whose candidates are listed: the minimum
    /// over its targets of the best goodness among the first batch of candidates (taken from
    /// the list found in the cache when the candidates were listed, else computed and kept in
    /// `s.first_batch` for the target's search).
    fn first_batch_estimate(&self, k: usize, genes: &[f64], s: &mut Scratch) -> f64 {
        let plan = &self.steps[k];
        if !self.decode(genes, plan.index, &mut s.q) {
            return 0.0;
        }
        let mut value = f64::INFINITY;
        for (t, target) in plan.targets.iter().enumerate() {
            let gt = plan.first + t;
            // The list found when the candidates were listed (no second look into the shared cache).
            let values = match s.lists[gt].clone() {
                Some(list) => {
                    let m = list.goodness.len().min(BATCH);
                    let mut g = [0.0; BATCH];
                    g[..m].copy_from_slice(&list.goodness[..m]);
                    (m, g)
                }
                None => {
                    let lanes = &mut s.lanes;
                    for lane in lanes.iter_mut() {
                        lane.clear();
                        lane.extend_from_slice(&s.q);
                    }
                    // The trunk is walked once for the target's candidates.
                    let _ = target.goodness.hold(&s.q, &target.arm_vars, &mut s.goodness);
                    let mut m = 0;
                    self.arms[target.arm].provider.for_each_candidate(&s.queries[s.query_of[gt]], |values| {
                        apply(&mut lanes[m], &target.arm_vars, values);
                        m += 1;
                        if m < BATCH { std::ops::ControlFlow::Continue(()) } else { std::ops::ControlFlow::Break(()) }
                    });
                    let g = self.score_batch(target, &s.lanes, m, &mut s.goodness);
                    s.first_batch[gt] = Some((m, g));
                    (m, g)
                }
            };
            value = value.min(values.1[..values.0].iter().fold(0.0, |a: f64, &b| a.max(b)));
        }
        value
    }

    /// The goodness of the first `m` lanes (as [`GoodnessEvaluator::evaluate_many`]; a
    /// configuration the measure rejects scores 0, as alone).
    fn score_batch(
        &self,
        target: &TargetPlan,
        lanes: &[Vec<f64>; BATCH],
        m: usize,
        ws: &mut GoodnessWorkspace,
    ) -> [f64; BATCH] {
        let mut g = [0.0; BATCH];
        let refs: [&[f64]; BATCH] = std::array::from_fn(|l| lanes[l].as_slice());
        if target.goodness.evaluate_many(&refs[..m], ws, &mut g[..m]).is_err() {
            for (gl, lane) in g.iter_mut().zip(&refs[..m]) {
                *gl = target.goodness.evaluate(lane, ws).unwrap_or(0.0);
            }
        }
        g
    }

    /// The cached candidate list with this key, if any.
    fn cached_list(&self, key: &[u64]) -> Option<Arc<CandidateList>> {
        self.lists.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get(key)
    }

    /// The candidate list of target `g` to replay, if there is one: found when its candidates
    /// were listed, or cached since (by another target of this gene or another thread).
    fn replay_list(&self, s: &Scratch, g: usize) -> Option<Arc<CandidateList>> {
        s.lists[g].clone().or_else(|| self.cached_list(&s.keys[g]))
    }

    /// Calls `visit(i, values, goodness)` for the candidates of a cached list in provider order
    /// with the candidates of its skipped samples whose bound reaches `cutoff` solved and scored
    /// in their place (`i` is `usize::MAX` for those: they have no slot in the list), until
    /// `visit` breaks. `lanes` hold the target's state. Returns `Break` when `visit` did.
    #[allow(clippy::too_many_arguments)]
    fn replay(
        &self,
        list: &CandidateList,
        target: &TargetPlan,
        hand: &DAffine3,
        cutoff: f64,
        lanes: &mut [Vec<f64>; BATCH],
        ws: &mut GoodnessWorkspace,
        mut visit: impl FnMut(usize, &[f64], f64) -> std::ops::ControlFlow<()>,
    ) -> std::ops::ControlFlow<()> {
        let width = target.arm_vars.len();
        let provider = &self.arms[target.arm].provider;
        let mut skipped = list.skipped.iter().peekable();
        let len = list.goodness.len();
        for i in 0..=len {
            while let Some(&(_, linear, bound)) = skipped.next_if(|e| e.0 as usize == i) {
                if below(bound, cutoff) {
                    continue;
                }
                // A sample has at most two candidates (the wrist's branches).
                let mut states = [[0.0; ikseed_reach::MAX_STATE]; 2];
                let mut m = 0;
                provider.for_each_candidate_of_sample(hand, linear, |values| {
                    states[m][..width].copy_from_slice(values);
                    apply(&mut lanes[m], &target.arm_vars, values);
                    m += 1;
                    if m < 2 { std::ops::ControlFlow::Continue(()) } else { std::ops::ControlFlow::Break(()) }
                });
                let g = self.score_batch(target, lanes, m, ws);
                for (state, &gl) in states.iter().zip(&g).take(m) {
                    visit(usize::MAX, &state[..width], gl)?;
                }
            }
            if i < len {
                visit(i, &list.values[i * width..(i + 1) * width], list.goodness[i])?;
            }
        }
        std::ops::ControlFlow::Continue(())
    }

    /// Target `g` in the global target order.
    fn target(&self, g: usize) -> &TargetPlan {
        let k = self.steps.partition_point(|p| p.first + p.targets.len() <= g);
        &self.steps[k].targets[g - self.steps[k].first]
    }

    /// The number of targets of all seeded steps.
    pub fn num_targets(&self) -> usize {
        self.steps.iter().map(|p| p.targets.len()).sum()
    }

    /// The number of map samples near the wrist centre of `hand` (in the arm's base frame). A
    /// map error counts as none and is kept for [`take_map_error`](Self::take_map_error).
    fn query(&self, slot: &ArmSlot, hand: &DAffine3, ws: &mut ProviderWorkspace) -> usize {
        slot.provider.query(hand, self.scenario.radius, ws).unwrap_or_else(|e| {
            self.map_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get_or_insert(e);
            0
        })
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
            let reached = s.hits[first..first + plan.targets.len()].iter().all(|&n| n > 0);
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
        let fitness = if failed > 0 { -(failed as f64) / self.num_targets() as f64 } else { fitness };
        Seeds { genes: genes.to_vec(), fitness, steps }
    }

    /// Queries the map of every target for a gene (the wrists are solved later, lazily).
    /// Returns the number of targets with no map sample near their wrist centre (all the targets
    /// of a step whose lifter coupling fails count). With `use_cache`, a target whose candidate
    /// list is in the generator's cache takes it instead of a query. With `stop_unreached`, it
    /// returns 1 at the first unreached target (the caller only needs to know there is one).
    fn list_candidates(&self, genes: &[f64], s: &mut Scratch, use_cache: bool, stop_unreached: bool) -> usize {
        let mut g = 0;
        let mut unreached = 0;
        for plan in &self.steps {
            let ok = self.decode(genes, plan.index, &mut s.q);
            for target in &plan.targets {
                s.query_of[g] = g;
                s.lists[g] = None;
                s.first_batch[g] = None;
                let n = if ok {
                    let slot = &self.arms[target.arm];
                    let base = slot.base_chain.fk(&s.q);
                    let hand = base.inverse() * target.hand_world;
                    s.hands[g] = hand;
                    let bits = |a: &DAffine3| a.to_cols_array().map(f64::to_bits);
                    // The list's key: its class, the trunk state (the arms at rest) and the hand.
                    let key = &mut s.keys[g];
                    key.clear();
                    key.push(target.list_class as u64);
                    key.extend(s.q.iter().map(|x| x.to_bits()));
                    key.extend(bits(&hand));
                    if use_cache {
                        s.lists[g] = self.cached_list(&s.keys[g]);
                    }
                    let same = (0..g).find(|&e| {
                        s.query_of[e] == e
                            && s.hits[e] > 0
                            && s.lists[e].is_none()
                            && self.target(e).arm == target.arm
                            && bits(&s.hands[e]) == bits(&hand)
                    });
                    match (&s.lists[g], same) {
                        (Some(list), _) => list.hits,
                        (None, Some(e)) => {
                            s.query_of[g] = e;
                            s.hits[e]
                        }
                        (None, None) => self.query(slot, &hand, &mut s.queries[g]),
                    }
                } else {
                    0
                };
                s.hits[g] = n;
                unreached += (n == 0) as usize;
                if stop_unreached && n == 0 {
                    return unreached;
                }
                g += 1;
            }
        }
        unreached
    }

    /// Scores seeded step `k` (its candidates already listed): the minimum over its targets of
    /// the chosen candidate's goodness. With `floor` finite, a target may stop at any
    /// collision-free candidate whose goodness reaches `floor`. `record` receives the chosen
    /// state and goodness (and makes the search exhaustive). Candidates below `cutoff` are
    /// skipped: the value is exact when it is at least `cutoff`, and below it otherwise
    /// ([`fitness_above`](Self::fitness_above)).
    fn score_step(
        &self,
        k: usize,
        genes: &[f64],
        s: &mut Scratch,
        floor: f64,
        cutoff: f64,
        mut record: Option<&mut StepOutcome>,
    ) -> f64 {
        let plan = &self.steps[k];
        let first = self.steps[k].first;
        if !self.decode(genes, plan.index, &mut s.q) {
            return 0.0;
        }
        let floor = if record.is_some() { f64::INFINITY } else { floor };
        let mut q = std::mem::take(&mut s.q);
        // Each target alone (the step's other arms at rest): its best collision-free candidate.
        // Candidates are scored in provider order; one that reaches `floor` and is free ends the
        // search (the target cannot lower the minimum). Otherwise the scored candidates are
        // checked for collisions best first, which usually takes one check.
        let mut value = f64::INFINITY;
        let mut chosen = std::mem::take(&mut s.chosen);
        chosen.clear();
        for (t, target) in plan.targets.iter().enumerate() {
            let provider = &self.arms[target.arm].provider;
            let width = target.arm_vars.len();
            let at = chosen.len();
            chosen.resize(at + width, 0.0);
            let gt = first + t;
            // The list replayed from the cache (not while recording an outcome: that reports the
            // provider's counts).
            let cached = if record.is_none() { self.replay_list(s, gt) } else { None };
            let recording = cached.is_none() && record.is_none();
            // With a cutoff, the samples whose goodness bound is below it are skipped before their
            // wrist is solved: their candidates would be skipped anyway.
            let bound = target.bound.as_ref().filter(|_| cached.is_none() && record.is_none() && cutoff > 0.0);
            if let Some(b) = bound {
                b.prepare(&self.arms[target.arm].base_chain, &q, &s.hands[gt], &mut s.bound);
            }
            let rec_values = &mut s.rec_values;
            let rec_goodness = &mut s.rec_goodness;
            let rec_accepted = &mut s.rec_accepted;
            let rec_skipped = &mut s.rec_skipped;
            let row_index = &mut s.row_index;
            rec_skipped.clear();
            rec_values.clear();
            rec_goodness.clear();
            rec_accepted.clear();
            row_index.clear();
            let checker = self.checker.as_ref();
            let gws = &mut s.goodness;
            let mut cws = s.collision.as_mut();
            let mut iws = s.ik[first + t].as_mut();
            let ik_out = &mut s.ik_out;
            let flat = &mut s.states[first + t];
            let scored = &mut s.scored[first + t];
            // A candidate counts when it is collision-free and the exact target is reachable from
            // it (the map radius admits samples whose target needs joints beyond their limits).
            let base = &self.arms[target.arm].base_chain;
            let arm_checker = self.arm_checkers[target.arm].as_ref();
            // Only this arm moves between the candidates: the pairs it moves are checked for
            // each, the others (trunk, environment, the other arms at rest) once, with the first
            // candidate whose own pairs are free. A candidate is free iff both are, as with the
            // full check.
            let mut others_free: Option<bool> = None;
            let mut accept = |q: &[f64]| -> bool {
                let free = match (checker, arm_checker, cws.as_deref_mut()) {
                    (Some(c), Some(a), Some(ws)) => {
                        others_free != Some(false)
                            && !a.in_collision(q, ws).unwrap_or(true)
                            && *others_free.get_or_insert_with(|| !c.in_collision(q, ws).unwrap_or(true))
                    }
                    _ => true,
                };
                free && target.reaches(base, q, iws.as_deref_mut(), ik_out)
            };
            // The checks of candidate `i` of the list: from the replayed list's outcomes when
            // known, else computed (and kept, in the replayed list or in the recording).
            let memo = cached.as_deref().map(|l| l.accepted.as_slice());
            let mut accept_at = |q: &[f64], i: usize| -> bool {
                // A candidate replayed from a skipped sample has no slot (`i` past the list).
                let slot = memo.and_then(|m| m.get(i));
                if let Some(a) = slot {
                    match a.load(Ordering::Relaxed) {
                        1 => return true,
                        2 => return false,
                        _ => {}
                    }
                }
                let ok = accept(q);
                let code = if ok { 1 } else { 2 };
                if let Some(a) = slot {
                    a.store(code, Ordering::Relaxed);
                } else if memo.is_none() && recording {
                    if rec_accepted.len() <= i {
                        rec_accepted.resize(i + 1, 0);
                    }
                    rec_accepted[i] = code;
                }
                ok
            };
            flat.clear();
            scored.clear();
            let mut early: Option<f64> = None;
            // The batch lanes start from this target's state (its arm's values set per candidate).
            let lanes = &mut s.lanes;
            for lane in lanes.iter_mut() {
                lane.clear();
                lane.extend_from_slice(&q);
            }
            // The trunk is walked once for the target's candidates.
            let _ = target.goodness.hold(&q, &target.arm_vars, gws);
            let mut visit = |i: usize, values: &[f64], g: f64| {
                apply(&mut q, &target.arm_vars, values);
                if g <= 0.0 || g < cutoff {
                    return std::ops::ControlFlow::Continue(());
                }
                if g >= floor {
                    if accept_at(&q, i) {
                        early = Some(g);
                        chosen[at..at + width].copy_from_slice(values);
                        return std::ops::ControlFlow::Break(());
                    }
                    return std::ops::ControlFlow::Continue(());
                }
                scored.push((g, (flat.len() / width) as u32));
                flat.extend_from_slice(values);
                row_index.push(i as u32);
                std::ops::ControlFlow::Continue(())
            };
            let mut complete = true;
            let count = match &cached {
                Some(list) => {
                    let flow = self.replay(list, target, &s.hands[gt], cutoff, lanes, gws, &mut visit);
                    complete = flow.is_continue();
                    list.goodness.len()
                }
                None => {
                    // The candidates are scored four at a time (`GoodnessEvaluator::evaluate_many`,
                    // the same values as one by one), then visited in provider order. A visit
                    // that ends the search leaves the rest of its batch unvisited.
                    // The first batch may have been scored already by the step order's estimate.
                    let mut known = s.first_batch[gt].take();
                    let mut i = 0;
                    let mut flush = |pending: &[f64], m: usize| -> std::ops::ControlFlow<()> {
                        let g = match known.take() {
                            Some((km, kg)) if km == m && i == 0 => kg,
                            _ => {
                                for (lane, values) in lanes.iter_mut().zip(pending.chunks_exact(width)).take(m) {
                                    apply(lane, &target.arm_vars, values);
                                }
                                self.score_batch(target, lanes, m, gws)
                            }
                        };
                        for (values, &gl) in pending.chunks_exact(width).zip(&g).take(m) {
                            if recording {
                                rec_values.extend_from_slice(values);
                                rec_goodness.push(gl);
                            }
                            let flow = visit(i, values, gl);
                            i += 1;
                            if flow.is_break() {
                                return flow;
                            }
                        }
                        std::ops::ControlFlow::Continue(())
                    };
                    let pending = &mut s.pending;
                    pending.resize(BATCH * width, 0.0);
                    let mut m = 0;
                    // The first batch is never skipped: it is the step order's estimate. A skipped
                    // sample is recorded in its place, for replays with a lower cutoff. A list
                    // whose bounds rarely fall below the cutoff (a target far above the fitness)
                    // stops computing them, which changes no candidate, only the time.
                    let seen = std::cell::Cell::new(0usize);
                    let bound_state = &mut s.bound;
                    let (mut bounded, mut skipped) = (0usize, 0usize);
                    let keep = |view: &SampleView<'_>| match bound {
                        Some(b) if seen.get() >= BATCH && (bounded < BOUND_TRIAL || 3 * skipped >= bounded) => {
                            let value = b.bound(bound_state, view);
                            let kept = !below(value, cutoff);
                            bounded += 1;
                            skipped += usize::from(!kept);
                            if !kept && recording {
                                rec_skipped.push((seen.get() as u32, view.linear, value));
                            }
                            kept
                        }
                        _ => true,
                    };
                    let ws = &s.queries[s.query_of[gt]];
                    let mut emit = |values: &[f64]| {
                        seen.set(seen.get() + 1);
                        pending[m * width..(m + 1) * width].copy_from_slice(values);
                        m += 1;
                        if m < BATCH {
                            return std::ops::ControlFlow::Continue(());
                        }
                        m = 0;
                        let flow = flush(pending, BATCH);
                        complete &= flow.is_continue();
                        flow
                    };
                    let produced = match bound {
                        Some(_) => provider.for_each_candidate_where(ws, keep, &mut emit),
                        None => provider.for_each_candidate(ws, &mut emit),
                    };
                    if complete && m > 0 {
                        complete &= flush(pending, m).is_continue();
                    }
                    produced
                }
            };
            let best = match early {
                Some(g) => g,
                None => {
                    scored.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
                    let mut found = 0.0;
                    for &(g, c) in scored.iter().take(MAX_COLLISION_TRIES) {
                        let values = row(flat, width, c);
                        apply(&mut q, &target.arm_vars, values);
                        if accept_at(&q, row_index[c as usize] as usize) {
                            found = g;
                            chosen[at..at + width].copy_from_slice(values);
                            break;
                        }
                    }
                    found
                }
            };
            if recording && complete {
                let mut accepted: Vec<AtomicU8> = (0..count).map(|_| AtomicU8::new(0)).collect();
                for (a, &code) in accepted.iter_mut().zip(&s.rec_accepted) {
                    *a.get_mut() = code;
                }
                // Copies of exactly their length (the cache counts lengths); the recording
                // buffers stay, grown to the longest list so far.
                let list = CandidateList {
                    hits: s.hits[gt],
                    values: s.rec_values.clone(),
                    goodness: s.rec_goodness.clone(),
                    accepted,
                    skipped: s.rec_skipped.clone(),
                };
                self.lists.lock().unwrap_or_else(std::sync::PoisonError::into_inner).insert(&s.keys[gt], list);
            }
            // Back to rest for the next target's search.
            for v in &target.arm_vars {
                q[v.index()] = self.rest[v.index()];
            }
            if let Some(r) = record.as_deref_mut() {
                r.candidates[t] = count;
                r.goodness[t] = best;
            }
            value = value.min(best);
            if best <= 0.0 || best < cutoff {
                break;
            }
        }
        if value > 0.0 && value >= cutoff {
            // Together: usually the choices do not collide with each other; when they do, search
            // the pairs.
            let mut at = 0;
            for target in &plan.targets {
                let width = target.arm_vars.len();
                apply(&mut q, &target.arm_vars, &chosen[at..at + width]);
                at += width;
            }
            let together_free = plan.targets.len() == 1
                || match (&self.checker, s.collision.as_mut()) {
                    (Some(c), Some(ws)) => !c.in_collision(&q, ws).unwrap_or(true),
                    _ => true,
                };
            if together_free {
                if let Some(r) = record.as_deref_mut() {
                    r.state = Some(q.clone());
                }
            } else {
                value = self.score_pairs(plan, first, s, &mut q, floor, cutoff, record);
            }
        }
        s.chosen = chosen;
        // Back to the rest values for the arms, ready for the next step.
        let value = value.max(0.0);
        for target in &plan.targets {
            for v in &target.arm_vars {
                q[v.index()] = self.rest[v.index()];
            }
        }
        s.q = q;
        value
    }

    /// The exhaustive joint choice of a multi-target step whose individually best candidates
    /// collide with each other: every candidate of every target scored, then
    /// [`choose_jointly`](Self::choose_jointly). Candidates below `cutoff` are left out: the
    /// lists keep the order of the exhaustive ones, only shorter, so a choice at or above
    /// `cutoff` is the same.
    fn score_pairs(
        &self,
        plan: &StepPlan,
        first: usize,
        s: &mut Scratch,
        q: &mut [f64],
        floor: f64,
        cutoff: f64,
        mut record: Option<&mut StepOutcome>,
    ) -> f64 {
        for (t, target) in plan.targets.iter().enumerate() {
            let gt = first + t;
            let cached = if record.is_none() { self.replay_list(s, gt) } else { None };
            let provider = &self.arms[target.arm].provider;
            let flat = &mut s.states[gt];
            flat.clear();
            let width = target.arm_vars.len();
            let scored = &mut s.scored[gt];
            scored.clear();
            // The trunk is walked once for the target's candidates.
            let _ = target.goodness.hold(q, &target.arm_vars, &mut s.goodness);
            if let Some(list) = cached {
                // The same candidates in the same order, with their goodness (those of skipped
                // samples solved again where their bound reaches the cutoff).
                let lanes = &mut s.lanes;
                for lane in lanes.iter_mut() {
                    lane.clear();
                    lane.extend_from_slice(q);
                }
                let _ = self.replay(&list, target, &s.hands[gt], cutoff, lanes, &mut s.goodness, |_, values, g| {
                    if g > 0.0 && g >= cutoff {
                        scored.push((g, (flat.len() / width) as u32));
                    }
                    flat.extend_from_slice(values);
                    std::ops::ControlFlow::Continue(())
                });
            } else {
                provider.for_each_candidate(&s.queries[s.query_of[gt]], |values| {
                    flat.extend_from_slice(values);
                    std::ops::ControlFlow::Continue(())
                });
                for (c, values) in flat.chunks_exact(width).enumerate() {
                    apply(q, &target.arm_vars, values);
                    let g = target.goodness.evaluate(q, &mut s.goodness).unwrap_or(0.0);
                    if g > 0.0 && g >= cutoff {
                        scored.push((g, c as u32));
                    }
                }
            }
            if scored.is_empty() {
                return 0.0;
            }
            scored.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        }
        if let Some(r) = record.as_deref_mut() {
            r.goodness.iter_mut().for_each(|g| *g = 0.0);
        }
        self.choose_jointly(plan, first, s, q, floor, record)
    }

    /// True when the target's exact pose is reachable from `q` by the short local IK (or the
    /// check is off).
    fn reaches(&self, target: &TargetPlan, q: &[f64], ws: &mut Option<IkWorkspace>, out: &mut [f64]) -> bool {
        target.reaches(&self.arms[target.arm].base_chain, q, ws.as_mut(), out)
    }

    /// Chooses one scored candidate per target of a multi-target step: without collisions the
    /// best of each; with collisions, for two targets a branch and bound over both lists (best
    /// first, at most [`MAX_COLLISION_TRIES`] each), for more the best free one of each target
    /// given the choices before it.
    fn choose_jointly(
        &self,
        plan: &StepPlan,
        first: usize,
        s: &mut Scratch,
        q: &mut [f64],
        floor: f64,
        record: Option<&mut StepOutcome>,
    ) -> f64 {
        let n = plan.targets.len();
        let mut chosen: Vec<(f64, u32)> = Vec::with_capacity(n);
        let value = match (&self.checker, s.collision.as_mut()) {
            (Some(checker), Some(ws)) if n == 2 => {
                let (ta, tb) = (&plan.targets[0], &plan.targets[1]);
                let mut best = 0.0;
                let mut pair: Option<((f64, u32), (f64, u32))> = None;
                'outer: for &(ga, ca) in s.scored[first].iter().take(MAX_COLLISION_TRIES) {
                    if ga <= best {
                        break;
                    }
                    apply(q, &ta.arm_vars, row(&s.states[first], ta.arm_vars.len(), ca));
                    for &(gb, cb) in s.scored[first + 1].iter().take(MAX_COLLISION_TRIES) {
                        if gb <= best {
                            break;
                        }
                        apply(q, &tb.arm_vars, row(&s.states[first + 1], tb.arm_vars.len(), cb));
                        if !checker.in_collision(q, ws).unwrap_or(true)
                            && self.reaches(ta, q, &mut s.ik[first], &mut s.ik_out)
                            && self.reaches(tb, q, &mut s.ik[first + 1], &mut s.ik_out)
                        {
                            best = ga.min(gb);
                            pair = Some(((ga, ca), (gb, cb)));
                            if best >= floor {
                                break 'outer;
                            }
                            break;
                        }
                    }
                }
                if let Some((a, b)) = pair {
                    chosen.push(a);
                    chosen.push(b);
                }
                best
            }
            (Some(checker), Some(ws)) => {
                let mut value = f64::INFINITY;
                for (t, target) in plan.targets.iter().enumerate() {
                    let mut found = None;
                    for &(g, c) in s.scored[first + t].iter().take(MAX_COLLISION_TRIES) {
                        apply(q, &target.arm_vars, row(&s.states[first + t], target.arm_vars.len(), c));
                        if !checker.in_collision(q, ws).unwrap_or(true)
                            && self.reaches(target, q, &mut s.ik[first + t], &mut s.ik_out)
                        {
                            found = Some((g, c));
                            break;
                        }
                    }
                    match found {
                        Some(x) => {
                            value = value.min(x.0);
                            chosen.push(x);
                        }
                        None => {
                            value = 0.0;
                            chosen.clear();
                            break;
                        }
                    }
                }
                value
            }
            _ => {
                chosen.extend((0..n).map(|t| s.scored[first + t][0]));
                chosen.iter().map(|x| x.0).fold(f64::INFINITY, f64::min)
            }
        };
        if let Some(r) = record
            && chosen.len() == n
        {
            for (t, (target, &(g, c))) in plan.targets.iter().zip(&chosen).enumerate() {
                apply(q, &target.arm_vars, row(&s.states[first + t], target.arm_vars.len(), c));
                r.goodness[t] = g;
            }
            r.state = Some(q.to_vec());
        }
        value
    }

    /// Runs the GA. `progress` is called after every generation with the generation and the best
    /// fitness so far.
    pub fn run(&self, progress: &mut dyn FnMut(usize, f64)) -> Result<SeedRun, SeedError> {
        let ga = Ga::new(self.ga_config())?;
        let wanted: Vec<usize> = self.scenario.snapshots.clone();
        let mut snapshot_genes: Vec<(usize, Vec<f64>)> = Vec::new();
        let result = ga.run_with_cutoff(
            || self.scratch(),
            |s: &mut Scratch, genes: &[f64], cutoff| self.fitness_above(genes, s, cutoff),
            |report| {
                if wanted.contains(&report.generation) {
                    snapshot_genes.push((report.generation, report.best_genes.to_vec()));
                }
                progress(report.generation, report.best_fitness);
                if self.map_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).is_some() {
                    return std::ops::ControlFlow::Break(());
                }
                std::ops::ControlFlow::Continue(())
            },
        );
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

    /// Errors when some target gets no candidate for any of a spread of genes (the corners and
    /// centre of the gene box and 512 seeded random genes): the scenario cannot be solved.
    fn check_reachable(&self) -> Result<(), SeedError> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
        let n = self.genes.len();
        let mut samples: Vec<Vec<f64>> = vec![self.genes.iter().map(|g| 0.5 * (g.range.0 + g.range.1)).collect()];
        for _ in 0..512 {
            samples.push(self.genes.iter().map(|g| rng.random_range(g.range.0..=g.range.1)).collect());
        }
        if n <= 10 {
            for mask in 0..(1u32 << n) {
                samples.push(
                    self.genes
                        .iter()
                        .enumerate()
                        .map(|(i, g)| if mask >> i & 1 == 1 { g.range.1 } else { g.range.0 })
                        .collect(),
                );
            }
        }
        let mut s = self.scratch();
        for (k, plan) in self.steps.iter().enumerate() {
            let first = self.steps[k].first;
            for (t, target) in plan.targets.iter().enumerate() {
                let slot = &self.arms[target.arm];
                let mut reached = false;
                for genes in &samples {
                    if !self.decode(genes, plan.index, &mut s.q) {
                        continue;
                    }
                    let base = slot.base_chain.fk(&s.q);
                    let hand = base.inverse() * target.hand_world;
                    let ws = &mut s.queries[first + t];
                    if slot.provider.query(&hand, self.scenario.radius, ws)? > 0
                        && slot.provider.for_each_candidate(ws, |_| std::ops::ControlFlow::Break(())) > 0
                    {
                        reached = true;
                        break;
                    }
                }
                if !reached {
                    return Err(SeedError::Invalid {
                        path: self.scenario.path.clone(),
                        field: format!("step[{}].target[{t}]", plan.index),
                        message: format!(
                            "the target of arm '{}' in step '{}' is out of reach for every one of {} sampled genes (the gene ranges cannot bring it within the arm's reachability map)",
                            target.name,
                            plan.name,
                            samples.len()
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// Feasibility of each target over `samples` seeded random genes: how many genes give it any
    /// candidate, and how many a collision-free one (with the step's other arms at rest). What
    /// `ikseed seed` prints when no gene is feasible, to show which target is the problem.
    pub fn diagnose(&self, samples: usize, seed: u64) -> Vec<TargetDiagnosis> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut s = self.scratch();
        let mut out: Vec<TargetDiagnosis> = self
            .steps
            .iter()
            .flat_map(|p| {
                p.targets.iter().map(|t| TargetDiagnosis {
                    step: p.name.clone(),
                    arm: t.name.clone(),
                    samples,
                    reached: 0,
                    collision_free: 0,
                    candidates: 0,
                    colliding: 0,
                    unreachable: 0,
                    colliding_pairs: Vec::new(),
                })
            })
            .collect();
        let mut pairs: Vec<HashMap<(String, String), usize>> = vec![HashMap::new(); out.len()];
        for _ in 0..samples {
            let genes: Vec<f64> = self.genes.iter().map(|g| rng.random_range(g.range.0..=g.range.1)).collect();
            let mut g = 0;
            for plan in &self.steps {
                let ok = self.decode(&genes, plan.index, &mut s.q);
                for target in &plan.targets {
                    if ok {
                        let slot = &self.arms[target.arm];
                        let base = slot.base_chain.fk(&s.q);
                        let hand = base.inverse() * target.hand_world;
                        self.query(slot, &hand, &mut s.queries[g]);
                        let mut q = s.q.clone();
                        let mut any = false;
                        let mut free = false;
                        let mut examined = 0usize;
                        let d = &mut out[g];
                        let counts = &mut pairs[g];
                        let (ik, ik_out) = (&mut s.ik[g], &mut s.ik_out);
                        slot.provider.for_each_candidate(&s.queries[g], |values| {
                            any = true;
                            examined += 1;
                            d.candidates += 1;
                            apply(&mut q, &target.arm_vars, values);
                            let clear = match (&self.checker, s.collision.as_mut()) {
                                (Some(c), Some(ws)) => match c.colliding_pairs(&q, ws) {
                                    Ok([]) => true,
                                    Ok(hits) => {
                                        for h in hits {
                                            let names =
                                                (c.body_name(h.first).to_string(), c.body_name(h.second).to_string());
                                            *counts.entry(names).or_default() += 1;
                                        }
                                        false
                                    }
                                    Err(_) => false,
                                },
                                _ => true,
                            };
                            if !clear {
                                d.colliding += 1;
                            }
                            free = clear && self.reaches(target, &q, ik, ik_out);
                            if clear && !free {
                                d.unreachable += 1;
                            }
                            if free || examined >= DIAGNOSIS_CANDIDATES {
                                std::ops::ControlFlow::Break(())
                            } else {
                                std::ops::ControlFlow::Continue(())
                            }
                        });
                        out[g].reached += any as usize;
                        out[g].collision_free += free as usize;
                    }
                    g += 1;
                }
            }
        }
        for (d, counts) in out.iter_mut().zip(pairs) {
            let mut v: Vec<(String, String, usize)> = counts.into_iter().map(|((a, b), n)| (a, b, n)).collect();
            v.sort_by(|x, y| y.2.cmp(&x.2).then_with(|| (&x.0, &x.1).cmp(&(&y.0, &y.1))));
            v.truncate(5);
            d.colliding_pairs = v;
        }
        out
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

/// Row `c` of a flat buffer of rows of `width` values.
fn row(flat: &[f64], width: usize, c: u32) -> &[f64] {
    let c = c as usize;
    &flat[c * width..(c + 1) * width]
}

fn apply(q: &mut [f64], vars: &[VarId], values: &[f64]) {
    for (v, x) in vars.iter().zip(values) {
        q[v.index()] = *x;
    }
}

/// The chain for a target's goodness: from the parent link of the online joint nearest the root
/// (the measure does not depend on the base frame, and a shorter chain is cheaper) to the tip.
fn goodness_chain(model: &Model, tip: LinkId, online: &[VarId]) -> Result<Chain, SeedError> {
    let full = Chain::from_root(model, tip)?;
    let path = model.joints_between(model.root(), tip)?;
    let mut base = model.root();
    for j in path {
        let joint = model.joint(j);
        let moves = match joint.mimic {
            Some(m) => model.joint(m.source).variables.iter().any(|v| online.contains(v)),
            None => joint.variables.iter().any(|v| online.contains(v)),
        };
        if moves {
            base = joint.parent;
            break;
        }
    }
    if base == model.root() { Ok(full) } else { Ok(Chain::new(model, base, tip)?) }
}

use ikseed_fs::fnv1a64;

/// A name from a URDF or an arms file as a part of a cache file's name: letters, digits, `-`, `_`
/// and `.` kept, anything else (a path separator, a control character) made `_`, at most 48
/// characters. The name is only a hint for people; the hashes beside it make the key.
fn file_name_part(name: &str) -> String {
    let part: String = name
        .chars()
        .take(48)
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect();
    if part.is_empty() || part.chars().all(|c| c == '.') { "_".into() } else { part }
}

/// The cache file name of an arm's map: the robot and arm (sanitised), the model's fingerprint,
/// the arm description's hash, the grid in readable form, and a hash of the grid's exact
/// parameters (the bits of every value that defines it), so that grids that differ in any bit
/// never share a file.
fn map_cache_name(arm: &Arm, options: &BuildOptions) -> String {
    let arm_hash = fnv1a64(arm.description().to_toml().into_bytes());
    let exact = [
        options.step_rad.to_bits(),
        options.step_m.to_bits(),
        options.cell_size.to_bits(),
        options.subdivisions as u64,
    ];
    let grid_hash = fnv1a64(exact.iter().flat_map(|x| x.to_le_bytes()));
    format!(
        "{}-{}-{:016x}-{arm_hash:016x}-{:.4}deg-{:.1}mm-{grid_hash:016x}.ikmap",
        file_name_part(arm.robot_name()),
        file_name_part(arm.name()),
        arm.model_fingerprint(),
        options.step_rad.to_degrees(),
        options.cell_size * 1000.0
    )
}

/// Why a cached map does not fit the map the scenario asks for (`None` when it does): another
/// model, arm or grid (a file copied under another's name, or a key collision).
fn cached_map_mismatch(map: &ReachabilityMap, builder: &MapBuilder, options: &BuildOptions) -> Option<String> {
    let h = map.header();
    if h.fingerprint != builder.fingerprint() || h.arm_toml != builder.arm_toml() {
        return Some("it was built for another robot model or arm description".into());
    }
    if h.cell_size.to_bits() != options.cell_size.to_bits() || h.subdivisions != options.subdivisions {
        return Some(format!(
            "its cells are {} m in {} subdivisions, the scenario's {} m in {}",
            h.cell_size, h.subdivisions, options.cell_size, options.subdivisions
        ));
    }
    if h.joints.len() != builder.joints().len() {
        return Some("it samples other joints".into());
    }
    for (ours, want) in h.joints.iter().zip(builder.joints()) {
        if ours != want {
            return Some(format!(
                "joint '{}' is sampled at {} values over [{}, {}], the scenario's grid has {} over [{}, {}]",
                want.name,
                ours.grid.count,
                ours.grid.lower,
                ours.grid.upper,
                want.grid.count,
                want.grid.lower,
                want.grid.upper
            ));
        }
    }
    None
}

/// The line that ends a cached collision matrix: the FNV-1a hash of everything before it.
fn acm_checksum_line(body: &str) -> String {
    format!("<!-- ikseed cache checksum fnv1a64 {:016x} -->\n", fnv1a64(body.bytes()))
}

/// The body of a cached collision matrix whose checksum line matches, or why not.
fn checked_acm_body(text: &str) -> Result<&str, String> {
    let trimmed = text.strip_suffix('\n').unwrap_or(text);
    let at = trimmed.rfind('\n').map_or(0, |i| i + 1);
    let (body, last) = text.split_at(at);
    if last.starts_with("<!-- ikseed cache checksum") && last == acm_checksum_line(body) {
        Ok(body)
    } else {
        Err("its checksum does not match its contents (the file was changed or damaged)".into())
    }
}

fn ensure_dir(dir: &Path) -> Result<(), SeedError> {
    std::fs::create_dir_all(dir).map_err(|error| {
        let error = if dir.exists() && !dir.is_dir() {
            std::io::Error::other("it is a file, not a folder (the map cache is a folder)")
        } else {
            error
        };
        SeedError::Io { path: dir.to_path_buf(), error }
    })
}

/// Opens the cached map of an arm, or builds it (atomically) on first use.
/// The map builder of an arm at the scenario's grid (its options checked, the grid made).
fn scenario_builder(arm: &Arm, scenario: &Scenario) -> Result<(MapBuilder, BuildOptions), SeedError> {
    let options = BuildOptions { step_rad: scenario.map_step, cell_size: scenario.map_cell, ..BuildOptions::default() };
    let builder = MapBuilder::new(arm, &options).map_err(|e| SeedError::Invalid {
        path: scenario.path.clone(),
        field: "map".into(),
        message: e.to_string(),
    })?;
    Ok((builder, options))
}

/// Opens a map the scenario names (`[map] files`, built by `ikseed map build`), checked as a
/// cached one is: every block's checksum, and a grid, cell size, model and arm that are the
/// scenario's. A map that does not fit is an error naming the file (it is the user's, never
/// rebuilt).
fn open_map_file(arm: &Arm, scenario: &Scenario, file: &Path) -> Result<ReachabilityMap, SeedError> {
    let (builder, options) = scenario_builder(arm, scenario)?;
    let field = format!("map.files.{}", arm.name());
    let invalid = |message: String| SeedError::Invalid { path: scenario.path.clone(), field: field.clone(), message };
    let map = ReachabilityMap::open(file)
        .and_then(|map| map.verify_checksums().map(|()| map))
        .map_err(|e| invalid(e.to_string()))?;
    if let Some(why) = cached_map_mismatch(&map, &builder, &options) {
        return Err(invalid(format!(
            "{}: {why} (build it with `ikseed map build --step-deg {} --cell {}` for this arm, or remove the key)",
            file.display(),
            scenario.map_step.to_degrees(),
            scenario.map_cell
        )));
    }
    Ok(map)
}

fn open_or_build_map(
    arm: &Arm,
    scenario: &Scenario,
    cache: &Path,
    events: &(dyn Fn(SetupEvent) + Sync),
) -> Result<ReachabilityMap, SeedError> {
    ensure_dir(cache)?;
    // The options are checked (and the grid made) before any file is named or opened.
    let (builder, options) = scenario_builder(arm, scenario)?;
    let path = cache.join(map_cache_name(arm, &options));
    let what = format!("reachability map of arm '{}'", arm.name());
    if path.exists() {
        // Every block's checksum up front (a few milliseconds): damage found here is rebuilt,
        // where a query would only meet it in the middle of the GA. So is a map whose grid is not
        // the scenario's.
        let checked = ReachabilityMap::open(&path)
            .and_then(|map| map.verify_checksums().map(|()| map))
            .map_err(|e| e.to_string())
            .and_then(|map| match cached_map_mismatch(&map, &builder, &options) {
                None => Ok(map),
                Some(why) => Err(why),
            });
        match checked {
            Ok(map) => {
                events(SetupEvent::Cached { what, path });
                return Ok(map);
            }
            Err(reason) => {
                // The build replaces it atomically.
                events(SetupEvent::Rebuilding { what, path: path.clone(), reason });
            }
        }
    }
    events(SetupEvent::BuildingMap { arm: arm.name().to_string(), samples: builder.num_samples(), path: path.clone() });
    builder.build(&path, &|p| {
        events(SetupEvent::MapProgress { stage: p.stage.to_string(), done: p.done, total: p.total })
    })?;
    Ok(ReachabilityMap::open(&path)?)
}

/// The mesh loader of a scenario: its `[robot] mesh_path` folders, then `ROS_PACKAGE_PATH`.
pub fn scenario_mesh_loader(scenario: &Scenario) -> MeshLoader {
    let mut loader = MeshLoader::new();
    for dir in &scenario.mesh_path {
        loader.add_search_path(dir);
    }
    loader
}

/// The collision checker: adjacent pairs and, cached per model, the pairs an automatic matrix
/// (MoveIt Setup Assistant's method) finds never or always colliding; with `[collision] srdf`,
/// the SRDF's pairs beside them (or instead, with `generate_matrix = false`); every check with
/// the scenario's `[collision] margin`.
fn build_checker(
    model: &Arc<Model>,
    env: Environment,
    scenario: &Scenario,
    cache: &Path,
    events: &(dyn Fn(SetupEvent) + Sync),
) -> Result<CollisionChecker, SeedError> {
    let mut acm =
        match &scenario.srdf {
            Some(srdf) => {
                let (acm, warnings) = AllowedCollisionMatrix::from_srdf_file_with(srdf, model, scenario.strict)
                    .map_err(|e| SeedError::Invalid {
                        path: scenario.path.clone(),
                        field: "collision.srdf".into(),
                        message: e.to_string(),
                    })?;
                for message in warnings {
                    events(SetupEvent::Warning { path: srdf.clone(), message });
                }
                acm
            }
            None => AllowedCollisionMatrix::new(),
        };
    let mut loader = scenario_mesh_loader(scenario);
    if scenario.generate_matrix {
        let (generated, l) = generated_matrix(model, loader, cache, events)?;
        acm.merge(&generated);
        loader = l;
    } else {
        acm.merge(&AllowedCollisionMatrix::adjacent(model));
    }
    Ok(CollisionChecker::builder(model.clone())
        .mesh_loader(loader)
        .allowed(acm)
        .environment(env)
        .margin(scenario.collision_margin)
        .build()?)
}

/// The generated allowed-collision matrix of a model, cached.
fn generated_matrix(
    model: &Arc<Model>,
    loader: MeshLoader,
    cache: &Path,
    events: &(dyn Fn(SetupEvent) + Sync),
) -> Result<(AllowedCollisionMatrix, MeshLoader), SeedError> {
    ensure_dir(cache)?;
    // The matrix depends on the collision shapes as well as on the kinematics.
    let h = fnv1a64(model.links().iter().flat_map(|link| format!("{}{:?}", link.name, link.collisions).into_bytes()));
    let path = cache.join(format!("{}-{:016x}-{h:016x}.acm.srdf", file_name_part(model.name()), model.fingerprint()));
    // The file ends with a checksum line: a file that was cut or edited is made again.
    let read = ikseed_fs::read_text(&path)
        .map_err(|e| e.to_string())
        .and_then(|text| checked_acm_body(&text).map(str::to_owned))
        .and_then(|body| AllowedCollisionMatrix::from_srdf_str(&body, &path, model).map_err(|e| e.to_string()));
    let mut loader = loader;
    let acm = match read {
        Ok(acm) if path.exists() => {
            events(SetupEvent::Cached { what: "collision matrix".into(), path });
            acm
        }
        read => {
            if let (Err(reason), true) = (read, path.exists()) {
                events(SetupEvent::Rebuilding { what: "collision matrix".into(), path: path.clone(), reason });
            }
            let (plain, l) = CollisionChecker::builder(model.clone())
                .mesh_loader(loader)
                .allowed(AllowedCollisionMatrix::adjacent(model))
                .build_keeping_loader()?;
            loader = l;
            // The default of `ikseed collide acm` too.
            let options = AcmOptions::default();
            events(SetupEvent::GeneratingAcm { samples: options.samples });
            let generated = ikseed_collision::generate_acm(&plain, &options, &|_| {})?;
            // The cache is an optimisation: a failed write (a read-only folder) is not an error.
            let mut text = generated.matrix.to_srdf(model.name());
            text += &acm_checksum_line(&text);
            let _ = ikseed_fs::write_atomic(&path, text.as_bytes());
            generated.matrix
        }
    };
    Ok((acm, loader))
}
