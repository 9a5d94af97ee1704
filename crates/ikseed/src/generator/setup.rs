//! Compiling a scenario against its robot ([`SeedGenerator::new`]): the model and arm
//! descriptions loaded, the rest state, the gene layout, the lifter coupling, the arms with
//! their maps and providers, the seeded steps with their targets (frames, measure, bound, reach
//! check), the collision checker; every name, range and target checked, each error naming its
//! scenario field.

use std::path::Path;
use std::sync::{Arc, Mutex};

use glam::{DAffine3, DQuat, DVec3};
use ikseed_collision::Environment;
use ikseed_goodness::{GoodnessEvaluator, Measure};
use ikseed_ik::{IkSolver, IkTip, Target};
use ikseed_kinematics::{Chain, Lifter, LinkId, LoadOptions, Model, VarId, VarSubset};
use ikseed_reach::{Arm, ArmInitialGuessProvider, ArmsFile, CompletionKind};

use super::cache_files::{build_checker, open_map_file, open_or_build_map};
use super::list_cache::{LIST_CACHE_MIB, ListCache};
use super::plan::{ArmSlot, MARGIN_LEVELS, RobustStep, StepPlan, TargetPlan};
use super::verifier::{CandidateVerifier, ReachCheck, ReachCheckError, VerifierConfig};
use super::{GeneSlot, GeneratorOptions, SeedError, SeedGenerator, SetupEvent, default_cache_dir};
use crate::bound::BoundPlan;
use crate::eval::{IkMode, Perturbation, perturb};
use crate::scenario::{FitnessKind, GeneScope, LifterMode, MAX_GENERATIONS, Scenario, TargetFrame};

/// What the setup steps share: the scenario, its robot and its arms file.
struct Ctx<'a> {
    scenario: &'a Scenario,
    model: &'a Model,
    arms_file: &'a ArmsFile,
}

impl Ctx<'_> {
    /// An error in a scenario field.
    fn invalid(&self, field: impl Into<String>, message: impl Into<String>) -> SeedError {
        SeedError::Invalid { path: self.scenario.path.clone(), field: field.into(), message: message.into() }
    }

    /// The variable a scenario field names, or an error that says what the name is instead.
    fn var(&self, field: &str, name: &str) -> Result<VarId, SeedError> {
        let model = self.model;
        model.variable_id(name).map_err(|_| {
            let base_joint = ["base_x_joint", "base_y_joint", "base_z_joint", "base_theta_joint"].contains(&name);
            let hint = if model.joint_id(name).is_ok() {
                "is a fixed or mimic joint, not a variable".to_string()
            } else if base_joint && self.scenario.virtual_base.is_none() {
                format!(
                    "the robot '{}' has no joint '{name}': to add a mobile base in front of its root link, set \
                     `virtual_base = \"planar\"` (x, y, theta) or \"xyz-theta\" in the scenario's [robot] table \
                     (or pass --virtual-base planar)",
                    model.name()
                )
            } else {
                format!("the robot '{}' has no joint '{name}'", model.name())
            };
            self.invalid(field, format!("'{name}' {hint}"))
        })
    }

    /// The variable of `field` set to `value`, which must lie inside its limits.
    fn set(&self, rest: &mut [f64], field: String, name: &str, value: f64) -> Result<(), SeedError> {
        let v = self.var(&field, name)?;
        let vv = self.model.variable(v);
        if value < vv.lower || value > vv.upper {
            return Err(
                self.invalid(field, format!("{value} is outside the joint's limits [{}, {}]", vv.lower, vv.upper))
            );
        }
        rest[v.index()] = value;
        Ok(())
    }

    /// The names of the arms file's arms, for errors.
    fn arm_names(&self) -> Vec<&str> {
        self.arms_file.arms.iter().map(|a| a.name.as_str()).collect()
    }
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
        if let Some(g) = options.generations.filter(|&g| g > MAX_GENERATIONS) {
            return Err(SeedError::Invalid {
                path: scenario.path.clone(),
                field: "ga.generations".into(),
                message: format!("the override {g} is beyond the most generations, {MAX_GENERATIONS}"),
            });
        }
        let load = LoadOptions { virtual_base: scenario.virtual_base.clone(), strict: scenario.strict };
        let model = Arc::new(Model::from_urdf_file(&scenario.urdf, &load)?);
        for message in model.warnings() {
            events(SetupEvent::Warning { path: scenario.urdf.clone(), message: message.clone() });
        }
        let arms_file = ArmsFile::read(&scenario.arms)?;
        let cx = Ctx { scenario: &scenario, model: &model, arms_file: &arms_file };
        arms_file.check_robot(&scenario.urdf).map_err(|e| cx.invalid("robot.arms", e.to_string()))?;
        let cache = options.cache_dir.clone().or_else(|| scenario.map_cache.clone()).unwrap_or_else(default_cache_dir);
        if let Some(arm) = scenario.map_files.keys().find(|a| arms_file.arm(a).is_err()) {
            return Err(cx.invalid(
                format!("map.files.{arm}"),
                format!("no arm '{arm}' in {} (arms: {:?})", scenario.arms.display(), cx.arm_names()),
            ));
        }

        let rest = rest_state(&cx)?;
        let genes = gene_layout(&cx)?;
        let lifter = lifter(&cx)?;
        let mut arms = ArmSet { slots: Vec::new(), cache: &cache, events };
        let config = VerifierConfig::from_scenario(&scenario);
        let kind = options.fitness.unwrap_or(scenario.fitness.kind);
        let unperturbed = scenario.perturbation.as_ref().is_none_or(|p| p.position == 0.0 && p.rotation == 0.0);
        if kind == FitnessKind::Robust && unperturbed {
            // The scenario's own table is checked when it is read; this is the override.
            return Err(cx.invalid(
                "fitness.kind",
                "the robust fitness perturbs the targets as [perturbation] says: the scenario has no perturbation",
            ));
        }
        let (steps, reach) = compile_steps(&cx, &mut arms, &rest, &config)?;
        let robust = if kind == FitnessKind::Robust || options.robust_copies {
            compile_robust(&cx, &steps)?
        } else {
            Vec::new()
        };
        let arms = arms.slots;
        check_arm_genes(&cx, &arms)?;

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
        let arm_vars: Vec<&[VarId]> = arms.iter().map(|a| a.provider.arm().state_variables()).collect();
        let verifier = CandidateVerifier::new(config, checker, &arm_vars, reach);

        let mut scenario = scenario;
        scenario.fitness.kind = kind;
        if let Some(snaps) = &options.snapshots {
            scenario.snapshots = snaps.clone();
        }
        if let Some(optimizer) = &options.optimizer {
            scenario.optimizer = optimizer.clone();
        }
        if let Some(w) = &options.warm_start
            && w.len() != genes.len()
        {
            return Err(SeedError::Invalid {
                path: scenario.path.clone(),
                field: "gene".into(),
                message: format!("the warm start has {} genes, the scenario {}", w.len(), genes.len()),
            });
        }
        let generator = SeedGenerator {
            generations: options.generations.unwrap_or(scenario.generations),
            rng_seed: options.rng_seed.unwrap_or(scenario.rng_seed),
            scenario,
            model,
            arms,
            verifier,
            rest,
            genes,
            lifter,
            steps,
            robust,
            warm_start: options.warm_start.clone(),
            lists: Mutex::new(ListCache::with_mib(options.candidate_cache_mib.unwrap_or(LIST_CACHE_MIB))),
            map_error: Mutex::new(None),
        };
        generator.check_reachable()?;
        Ok(generator)
    }
}

/// The rest state: 0 (or the middle of the range when 0 is outside it), then the arms file's rest
/// pose for the joints that nothing else sets (an idle arm, a head), then the scenario's fixed
/// values; each set value must lie inside the limits.
fn rest_state(cx: &Ctx<'_>) -> Result<Vec<f64>, SeedError> {
    let mut rest: Vec<f64> = cx
        .model
        .variables()
        .iter()
        .map(|v| if v.lower <= 0.0 && 0.0 <= v.upper { 0.0 } else { 0.5 * (v.lower + v.upper) })
        .collect();
    for (name, value) in cx.arms_file.rest_values() {
        cx.set(&mut rest, format!("rest.{name} ({})", cx.scenario.arms.display()), name, value)?;
    }
    for (name, &value) in &cx.scenario.fixed {
        cx.set(&mut rest, format!("trunk.fixed.{name}"), name, value)?;
    }
    Ok(rest)
}

/// The genes: a shared gene once, a per-step gene once per seeded step; each range inside its
/// joint's limits.
fn gene_layout(cx: &Ctx<'_>) -> Result<Vec<GeneSlot>, SeedError> {
    let scenario = cx.scenario;
    let seeded: Vec<usize> = scenario.seeded_steps().collect();
    let mut genes = Vec::new();
    for (i, g) in scenario.genes.iter().enumerate() {
        let field = format!("gene[{i}] ({})", g.joint);
        let v = cx.var(&field, &g.joint)?;
        let vv = cx.model.variable(v);
        if g.range.0 < vv.lower - 1e-12 || g.range.1 > vv.upper + 1e-12 {
            return Err(cx.invalid(
                format!("{field}.range"),
                format!("[{}, {}] is not inside the joint's limits [{}, {}]", g.range.0, g.range.1, vv.lower, vv.upper),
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
        return Err(cx.invalid("gene", "the scenario has no [[gene]]: there is nothing to optimise"));
    }
    Ok(genes)
}

/// The lifter coupling (`lifter = "height-only"`): the lifter and the height its top holds.
fn lifter(cx: &Ctx<'_>) -> Result<Option<(Lifter, f64)>, SeedError> {
    let scenario = cx.scenario;
    match scenario.lifter {
        LifterMode::Free => Ok(None),
        LifterMode::HeightOnly => {
            let spec = cx.arms_file.trunk.lifter.clone().ok_or_else(|| {
                cx.invalid("trunk.lifter", format!("{} describes no [trunk] lifter", scenario.arms.display()))
            })?;
            let lifter = Lifter::from_names(cx.model, &spec.ankle, &spec.knee, &spec.base_link, &spec.top_link)?;
            if scenario.genes.iter().any(|g| g.joint == spec.knee) || scenario.fixed.contains_key(&spec.knee) {
                return Err(cx.invalid(
                    "trunk.lifter",
                    format!(
                        "with lifter = \"height-only\" the knee '{}' follows the ankle: it cannot be a gene or fixed",
                        spec.knee
                    ),
                ));
            }
            let x0 = lifter.forward(0.0, 0.0).0;
            Ok(Some((lifter, x0)))
        }
    }
}

/// The arms the targets use, each with its map and provider, made on first use.
struct ArmSet<'a> {
    slots: Vec<ArmSlot>,
    cache: &'a Path,
    events: &'a (dyn Fn(SetupEvent) + Sync),
}

impl ArmSet<'_> {
    /// The index of arm `name` (named by `field`), its map opened or built on first use.
    fn index(&mut self, cx: &Ctx<'_>, name: &str, field: &str) -> Result<usize, SeedError> {
        if let Some(i) = self.slots.iter().position(|a| a.name == name) {
            return Ok(i);
        }
        let scenario = cx.scenario;
        let desc = cx.arms_file.arm(name).map_err(|_| {
            cx.invalid(field, format!("no arm '{name}' in {} (arms: {:?})", scenario.arms.display(), cx.arm_names()))
        })?;
        let arm = Arm::new(cx.model, desc)
            .map_err(|e| cx.invalid(format!("robot.arms ({})", scenario.arms.display()), e.to_string()))?;
        let map = match scenario.map_files.get(name) {
            Some(file) => open_map_file(&arm, scenario, file)?,
            None => open_or_build_map(&arm, scenario, self.cache, self.events)?,
        };
        let base_chain = Chain::new(cx.model, cx.model.root(), arm.base_link())?;
        let mut provider = ArmInitialGuessProvider::new(arm, map)?;
        let (radius, coarse) = match provider.arm().completion().kind() {
            CompletionKind::PoseMap => {
                provider.set_pose_angle(scenario.pose_angle)?;
                (scenario.pose_radius, false)
            }
            _ => (scenario.radius, true),
        };
        self.slots.push(ArmSlot { name: name.to_string(), provider, base_chain, radius, coarse });
        Ok(self.slots.len() - 1)
    }
}

/// The seeded steps and their targets, and the reach check of every target (global order).
fn compile_steps(
    cx: &Ctx<'_>,
    arms: &mut ArmSet<'_>,
    rest: &[f64],
    config: &VerifierConfig,
) -> Result<(Vec<StepPlan>, Vec<Option<ReachCheck>>), SeedError> {
    let (scenario, model) = (cx.scenario, cx.model);
    let mut steps: Vec<StepPlan> = Vec::new();
    let mut reach = Vec::new();
    let mut classes: Vec<(usize, LinkId, Vec<VarId>)> = Vec::new();
    for s in scenario.seeded_steps() {
        let spec = &scenario.steps[s];
        // Online variables.
        let mut online: Vec<VarId> = Vec::new();
        for entry in &spec.online {
            let field = format!("step[{s}].online");
            if let Some(arm) = entry.strip_prefix("arm:") {
                let i = arms.index(cx, arm, &field)?;
                online.extend(arms.slots[i].provider.arm().state_variables());
            } else {
                online.push(cx.var(&field, entry)?);
            }
        }
        online.sort();
        online.dedup();
        let mut targets = Vec::new();
        for (k, t) in spec.targets.iter().enumerate() {
            let field = format!("step[{s}].target[{k}]");
            let a = arms.index(cx, &t.arm, &format!("{field}.arm"))?;
            let slot = &arms.slots[a];
            let arm = slot.provider.arm();
            let target = DAffine3::from_rotation_translation(
                DQuat::from_xyzw(t.quat[0], t.quat[1], t.quat[2], t.quat[3]),
                DVec3::from_array(t.xyz),
            );
            let (tip, hand_world): (LinkId, DAffine3) = match t.frame {
                TargetFrame::Hand => (arm.hand_link(), target),
                TargetFrame::Grasp => {
                    let (Some(g), Some(off)) = (arm.grasp_link(), arm.hand_to_grasp()) else {
                        return Err(cx.invalid(
                            format!("{field}.frame"),
                            format!("arm '{}' has no grasp_link in {}", t.arm, scenario.arms.display()),
                        ));
                    };
                    (g, target * off.inverse())
                }
            };
            let arm_vars = arm.state_variables().to_vec();
            let chain = goodness_chain(model, tip, &online)?;
            let cols: Vec<VarId> = online.iter().copied().filter(|v| chain.variables().contains(v)).collect();
            if cols.is_empty() {
                return Err(cx.invalid(
                    format!("step[{s}].online"),
                    format!("no online variable moves the target of arm '{}'", t.arm),
                ));
            }
            let class = (a, tip, cols.clone());
            let list_class = classes.iter().position(|c| *c == class).unwrap_or_else(|| {
                classes.push(class);
                classes.len() - 1
            });
            // Only the paper's measure has a bound; the others are searched without one.
            let bound = match scenario.measure {
                Measure::Goodness(p) => BoundPlan::new(model, arm, &slot.base_chain, tip, &cols, rest, p.d_max, p.w),
                _ => None,
            };
            let cols = VarSubset::new(model, &cols)?;
            let goodness = GoodnessEvaluator::new(model, scenario.measure, vec![(chain, cols)])?;
            reach.push(config.reach_check(model, &slot.base_chain, tip, &arm_vars, target).map_err(|e| match e {
                ReachCheckError::Model(e) => SeedError::from(e),
                ReachCheckError::Ik(e) => cx.invalid(field.clone(), e.to_string()),
            })?);
            targets.push(TargetPlan {
                arm: a,
                list_class,
                hand_world,
                goodness,
                arm_vars,
                name: t.arm.clone(),
                bound,
                weight: t.weight,
                tip,
                target,
            });
        }
        let first = steps.iter().map(|p| p.targets.len()).sum();
        steps.push(StepPlan { index: s, first, name: spec.name.clone(), targets, online });
    }
    Ok((steps, reach))
}

/// The robust fitness's checks of every seeded step: the local IK of the evaluation (the step's
/// online variables, [`FitnessSpec`](crate::scenario::FitnessSpec)'s iteration budget, no
/// restarts) and, for each of the copies' offsets, the step's targets moved by its fractions
/// `1/L, ..., L/L` ([`MARGIN_LEVELS`]), as one trial of the evaluation moves them (a copy that
/// moves none of the step's targets is left out).
fn compile_robust(cx: &Ctx<'_>, steps: &[StepPlan]) -> Result<Vec<RobustStep>, SeedError> {
    let (scenario, model) = (cx.scenario, cx.model);
    let Some(spec) = scenario.perturbation.as_ref() else { return Ok(Vec::new()) };
    let offsets = scenario.fitness.copy_offsets(Some(spec));
    // The evaluation's local mode (no restarts: the seed of their draws is never used).
    let config = IkMode::Local { max_iterations: scenario.fitness.iterations }.config(0);
    let mut out = Vec::new();
    for plan in steps {
        let field = format!("step[{}]", plan.index);
        let tips = plan
            .targets
            .iter()
            .map(|t| Ok(IkTip::new(Chain::from_root(model, t.tip)?)))
            .collect::<Result<Vec<_>, SeedError>>()?;
        let solver = IkSolver::new(model, tips, VarSubset::new(model, &plan.online)?, config.clone())
            .map_err(|e| cx.invalid(field.clone(), e.to_string()))?;
        let mut copies = Vec::new();
        for (d, r) in &offsets {
            let at = |f: f64| -> Vec<DAffine3> {
                let p = Perturbation { offset: DVec3::from_array(*d) * f, rpy: DVec3::from_array(*r) * f };
                plan.targets
                    .iter()
                    .map(|t| {
                        if spec.moves(&t.name) {
                            perturb(&t.target, &p, spec.mode, plan.index, scenario.steps.len())
                        } else {
                            t.target
                        }
                    })
                    .collect()
            };
            if at(1.0).iter().zip(&plan.targets).any(|(a, t)| *a != t.target) {
                let levels = (1..=MARGIN_LEVELS)
                    .map(|l| at(l as f64 / MARGIN_LEVELS as f64).into_iter().map(Target::Pose).collect())
                    .collect();
                copies.push(levels);
            }
        }
        out.push(RobustStep { solver, copies });
    }
    Ok(out)
}

/// An arm's joints come from its provider: a gene or a fixed value on one would be overwritten by
/// every candidate.
fn check_arm_genes(cx: &Ctx<'_>, arms: &[ArmSlot]) -> Result<(), SeedError> {
    let scenario = cx.scenario;
    let genes_and_fixed =
        (scenario.genes.iter().enumerate().map(|(i, g)| (format!("gene[{i}] ({})", g.joint), &g.joint)))
            .chain(scenario.fixed.keys().map(|name| (format!("trunk.fixed.{name}"), name)));
    for (field, joint) in genes_and_fixed {
        let Ok(v) = cx.model.variable_id(joint) else { continue };
        if let Some(slot) = arms.iter().find(|a| a.provider.arm().state_variables().contains(&v)) {
            return Err(cx.invalid(
                field,
                format!(
                    "'{joint}' is a joint of arm '{}', whose joints the arm-initial-guess provider chooses; genes and fixed values are for trunk and base variables",
                    slot.name
                ),
            ));
        }
    }
    Ok(())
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
