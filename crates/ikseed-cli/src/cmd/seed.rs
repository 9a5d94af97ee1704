//! `ikseed seed`: run the IK seed generator on a scenario.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use ikseed::generator::SetupEvent;
use ikseed::plot::{Plot, Series};
use ikseed::{GeneratorOptions, Scenario, SeedGenerator, SeedRun};
use indicatif::{ProgressBar, ProgressStyle};

use crate::io::write_all_atomic;

/// Generate IK seeds for a scenario: a genetic algorithm over the trunk and mobile-base joints
/// that maximises the minimum goodness over all targets, avoiding collisions.
///
/// Writes `seeds.json` (the best full robot state per seeded step by joint name, its fitness and
/// per-target goodness, the best fitness of every generation, and snapshots of the best at the
/// scenario's snapshot generations), `history.csv` (generation, best fitness), `fitness.svg`
/// (the best fitness per generation), `poses.svg` (the robot in each seeded state from the front,
/// the side and above, with the targets) and `scene.glb` (the same as a binary glTF scene per
/// seeded step, for Blender or any glTF viewer) into `--out`, all or none, and prints a summary. The reachability maps
/// the scenario needs are built on first use and cached (see `--map-cache`).
#[derive(Debug, Args)]
pub struct SeedArgs {
    /// The scenario (TOML; see docs/scenarios.md). Bundled: data/scenarios/*.toml.
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// The output folder [default: out/NAME, NAME being the scenario's name].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The GA's random seed (overrides the scenario's `ga.seed`).
    #[arg(long, value_name = "N")]
    pub rng_seed: Option<u64>,
    /// Worker threads for the fitness evaluations [default: all cores]. Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// The number of generations (overrides the scenario's `ga.generations`; the GA only: CMA-ES
    /// stops when converged or at `[optimizer] max_evaluations`).
    #[arg(long, value_name = "N")]
    pub generations: Option<usize>,
    /// The provider's candidate radius in metres (overrides the scenario's `map.radius`; the
    /// paper's is 0.01). Smaller is faster and finds fewer candidates: front grasp at 0.007 takes
    /// about 0.4x the time of 0.01 (docs/benchmarks.md). The cached maps serve any radius.
    /// Pose-map arms use `map.pose_radius` instead.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// Where reachability maps and collision matrices are cached [default: $IKSEED_CACHE_DIR,
    /// else $XDG_CACHE_HOME/ikseed, else ~/.cache/ikseed].
    #[arg(long, value_name = "DIR")]
    pub map_cache: Option<PathBuf>,
    /// Memory for the cache of recent candidate lists, in MiB [default: 32]; 0 turns it off.
    /// Results do not depend on it.
    #[arg(long, value_name = "MIB")]
    pub candidate_cache_mib: Option<usize>,
    /// The optimiser (overrides the scenario's `[optimizer] method`): `ga`, the paper's GA
    /// (the `[ga]` table), or `cmaes`, CMA-ES with restarts that stops when converged, searching
    /// first with the maps queried within half their radius, then refining at the full radius
    /// (the `[optimizer]` table's settings, or their defaults; docs/scenarios.md).
    #[arg(long, value_enum, value_name = "METHOD")]
    pub optimizer: Option<OptimizerArg>,
    /// Start from the best genes of an earlier run's seeds.json (same robot and genes; the
    /// scenario may differ, e.g. a target moved): CMA-ES searches near them (a step of 0.005 of
    /// the ranges, no restarts), the GA puts them in its first population.
    #[arg(long, value_name = "SEEDS")]
    pub warm_start: Option<PathBuf>,
    /// What the optimiser maximises (overrides the scenario's `[fitness] kind`): `paper`, the
    /// minimum goodness over the targets, or `robust`, the same minimum over the targets and
    /// perturbed copies of them drawn from `[perturbation]` (`[fitness] copies` and `scale`;
    /// docs/scenarios.md).
    #[arg(long, value_enum, value_name = "KIND")]
    pub fitness: Option<FitnessArg>,
    /// The robot options that override the scenario's `[robot]` table.
    #[command(flatten)]
    pub robot: ScenarioRobotArgs,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The values of `--fitness`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FitnessArg {
    /// The paper's fitness.
    Paper,
    /// The robust fitness, over perturbed copies of the targets.
    Robust,
}

impl From<FitnessArg> for ikseed::FitnessKind {
    fn from(f: FitnessArg) -> Self {
        match f {
            FitnessArg::Paper => ikseed::FitnessKind::Paper,
            FitnessArg::Robust => ikseed::FitnessKind::Robust,
        }
    }
}

/// The values of `--optimizer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OptimizerArg {
    /// The paper's genetic algorithm.
    Ga,
    /// CMA-ES with restarts.
    Cmaes,
}

impl OptimizerArg {
    /// The optimiser, keeping the scenario's CMA-ES settings when it names CMA-ES.
    pub fn optimizer(self, scenario: &Scenario) -> ikseed::Optimizer {
        match (self, &scenario.optimizer) {
            (OptimizerArg::Ga, _) => ikseed::Optimizer::Ga,
            (OptimizerArg::Cmaes, ikseed::Optimizer::Cmaes(spec)) => ikseed::Optimizer::Cmaes(spec.clone()),
            (OptimizerArg::Cmaes, _) => ikseed::Optimizer::Cmaes(ikseed::CmaesSpec::default()),
        }
    }
}

/// Flags of `seed` and `eval` that override a scenario's `[robot]` table.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioRobotArgs {
    /// Add a virtual mobile base in front of the URDF's root link (overrides `[robot]
    /// virtual_base`; `virtual_base_origin` still places it).
    #[arg(long, value_enum, value_name = "KIND")]
    pub virtual_base: Option<crate::io::VirtualBaseArg>,
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning (as `[robot] strict = true`).
    #[arg(long)]
    pub strict: bool,
    /// A folder to look in for `package://` and relative mesh names, before the scenario's
    /// `[robot] mesh_path` and `ROS_PACKAGE_PATH`; may be repeated.
    #[arg(long, value_name = "DIR")]
    pub mesh_path: Vec<PathBuf>,
}

impl ScenarioRobotArgs {
    /// Applies the flags to a loaded scenario.
    pub fn apply(&self, scenario: &mut Scenario) {
        if let Some(vb) = self.virtual_base {
            let origin = scenario.virtual_base.as_ref().map(|v| v.origin);
            scenario.virtual_base = crate::io::virtual_base(vb);
            if let (Some(v), Some(o)) = (scenario.virtual_base.as_mut(), origin) {
                v.origin = o;
            }
        }
        scenario.strict |= self.strict;
        let mut paths = self.mesh_path.clone();
        paths.append(&mut scenario.mesh_path);
        scenario.mesh_path = paths;
    }
}

/// Runs `ikseed seed`.
pub fn run(args: SeedArgs) -> Result<()> {
    let pool = crate::cmd::rayon_pool(args.threads)?;
    pool.install(|| run_in_pool(&args))
}

/// Compiles a scenario with progress reporting on stderr (map builds can take a while).
pub fn compile(scenario: Scenario, options: &GeneratorOptions, quiet: bool) -> Result<SeedGenerator> {
    let bar: Mutex<Option<ProgressBar>> = Mutex::new(None);
    let events = |e: SetupEvent| {
        // Warnings are shown even with --quiet (it hides progress, not problems).
        if let SetupEvent::Warning { path, message } = &e {
            crate::out::note!("warning: {}: {message}", path.display());
            return;
        }
        if quiet {
            return;
        }
        let mut bar = bar.lock().expect("progress bar lock");
        match e {
            SetupEvent::Cached { what, path } => crate::out::note!("using the cached {what}: {}", path.display()),
            SetupEvent::BuildingMap { arm, samples, path } => {
                crate::out::note!(
                    "building the reachability map of arm '{arm}' ({samples} samples) -> {}",
                    path.display()
                );
                let b = ProgressBar::new(samples);
                b.set_style(
                    ProgressStyle::with_template("  {msg:12} [{bar:40}] {percent:>3}% {elapsed_precise}")
                        .expect("template")
                        .progress_chars("=> "),
                );
                *bar = Some(b);
            }
            SetupEvent::MapProgress { stage, done, total } => {
                if let Some(b) = bar.as_ref() {
                    b.set_length(total.max(1));
                    b.set_position(done);
                    let last = done >= total && stage.starts_with("filling");
                    b.set_message(stage);
                    if last {
                        b.finish_and_clear();
                    }
                }
            }
            SetupEvent::Rebuilding { what, path, reason } => {
                crate::out::note!("the cached {what} is damaged, making it again ({}): {reason}", path.display())
            }
            SetupEvent::Warning { .. } => {}
            SetupEvent::GeneratingAcm { samples } => {
                crate::out::note!(
                    "generating the allowed-collision matrix from {samples} random states (cached afterwards)"
                )
            }
        }
    };
    let generator = SeedGenerator::new(scenario, options, &events)?;
    if let Some(b) = bar.lock().expect("progress bar lock").take() {
        b.finish_and_clear();
    }
    Ok(generator)
}

fn run_in_pool(args: &SeedArgs) -> Result<()> {
    let mut scenario = Scenario::load(&args.scenario)?;
    args.robot.apply(&mut scenario);
    if let Some(r) = args.radius {
        scenario.set_radius(r).context("--radius")?;
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&scenario.name));
    // Before the work: an unwritable folder is found now, not after the GA.
    crate::io::check_out_dir(&out)?;
    let options = GeneratorOptions {
        cache_dir: args.map_cache.clone(),
        rng_seed: args.rng_seed,
        generations: args.generations,
        snapshots: None,
        candidate_cache_mib: args.candidate_cache_mib,
        optimizer: args.optimizer.map(|o| o.optimizer(&scenario)),
        warm_start: None,
        fitness: args.fitness.map(Into::into),
        robust_copies: false,
    };
    // The warm start's file is read before the work.
    let warm = match &args.warm_start {
        Some(p) => Some((p, std::fs::read_to_string(p).with_context(|| format!("--warm-start {}", p.display()))?)),
        None => None,
    };
    let t0 = Instant::now();
    let mut generator = compile(scenario, &options, args.quiet)?;
    if let Some((path, text)) = warm {
        let genes = ikseed::output::warm_start_genes(&generator, &text, path)?;
        generator.set_warm_start(Some(genes))?;
    }
    // The robot's geometry for the pictures, before the GA: a mesh that cannot be read is found
    // now, not after the work.
    let view = ikseed::view::SeedView::new(generator.scenario(), generator.model().clone())?;
    let setup = t0.elapsed();
    let cmaes = matches!(generator.scenario().optimizer, ikseed::Optimizer::Cmaes(_));
    let (len, template) = if cmaes {
        (
            generator.cmaes_config().max_evaluations,
            "CMA-ES {bar:40} {pos}/{len} evaluations (stops when converged), best fitness {msg} ({elapsed_precise})",
        )
    } else {
        (
            generator.ga_config().generations,
            "GA {bar:40} {pos}/{len} generations, best fitness {msg} ({elapsed_precise})",
        )
    };
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(len as u64) };
    bar.set_style(ProgressStyle::with_template(template).expect("template").progress_chars("=> "));
    let t1 = Instant::now();
    let run = generator.run_with_reports(&mut |r| {
        bar.set_position(if cmaes { r.evaluations } else { r.generation } as u64);
        let phase = if r.coarse { " (coarse search)" } else { "" };
        bar.set_message(format!("{:.4e}{phase}", r.best_fitness));
        std::ops::ControlFlow::Continue(())
    })?;
    bar.finish_and_clear();
    let ga_time = t1.elapsed();
    write_outputs(&generator, &view, &run, &out)?;
    crate::out::print(&summary(&generator, &run, setup.as_secs_f64(), ga_time.as_secs_f64(), &out))?;
    if run.best.paper_fitness <= 0.0 {
        // The outputs are written (they hold the diagnosis), but no seed is feasible: a script
        // must not take this run for a success.
        return Err(anyhow::Error::new(crate::out::NoFeasibleSeed { fitness: run.best.fitness }));
    }
    Ok(())
}

fn write_outputs(generator: &SeedGenerator, view: &ikseed::view::SeedView, run: &SeedRun, out: &Path) -> Result<()> {
    let doc = ikseed::output::SeedsDocument::new(generator, run);
    let seeds = serde_json::to_string_pretty(&doc)?;
    // CMA-ES's coarse search (its leading entries) has a column of its own: its values are a
    // lower fitness, not the run's.
    let coarse = run.ga.coarse_generations;
    let mut csv =
        String::from(if coarse > 0 { "generation,best_fitness,coarse\n" } else { "generation,best_fitness\n" });
    for (g, f) in run.history.iter().enumerate() {
        if coarse > 0 {
            writeln!(csv, "{g},{f:?},{}", u8::from(g < coarse)).expect("String");
        } else {
            writeln!(csv, "{g},{f:?}").expect("String");
        }
    }
    let points = |range: std::ops::Range<usize>| -> Vec<(f64, f64)> {
        run.history[range.clone()].iter().zip(range).map(|(f, g)| (g as f64, *f)).collect()
    };
    let line = |label: &str, points| Series { label: label.into(), points, line: true, error_bars: None };
    let mut series = Vec::new();
    if coarse > 0 {
        series.push(line("coarse search (a lower fitness)", points(0..coarse)));
    }
    series.push(line("best so far", points(coarse..run.history.len())));
    let plot = Plot {
        title: format!("{}: best fitness per generation", generator.scenario().name),
        x_label: "generation".into(),
        y_label: "fitness (minimum goodness over all targets)".into(),
        series,
        markers: run
            .snapshots
            .iter()
            .map(|s| (s.generation as f64, format!("gen {}", s.generation)))
            .chain(std::iter::once((run.best_generation as f64, format!("best (gen {})", run.best_generation))))
            .collect(),
        y_from_zero: true,
    };
    let scene = view.run_scene(run)?;
    let poses = ikseed::viz::svg::render(&scene, &Default::default())?;
    let glb = ikseed::viz::glb::render(&scene)?;
    // All or none: a failure leaves an earlier run's outputs as they were.
    write_all_atomic(
        out,
        &[
            ("seeds.json", seeds.as_bytes()),
            ("history.csv", csv.as_bytes()),
            ("fitness.svg", plot.to_svg().as_bytes()),
            ("poses.svg", poses.as_bytes()),
            ("scene.glb", &glb),
        ],
    )
}

/// The diagnosis of infeasible targets, one block per target: how often random genes reach it,
/// and why the candidates were rejected, with the colliding pairs by name.
pub fn diagnosis_text(diagnoses: &[ikseed::generator::TargetDiagnosis]) -> String {
    let mut s = String::new();
    for d in diagnoses {
        let pct = |n: usize, of: usize| if of == 0 { 0.0 } else { 100.0 * n as f64 / of as f64 };
        let _ = writeln!(
            s,
            "  step '{}', arm '{}': {:.1}% of genes reach it, {:.1}% with a valid candidate",
            d.step,
            d.arm,
            pct(d.reached, d.samples),
            pct(d.collision_free, d.samples)
        );
        if d.reached < d.samples {
            let _ = writeln!(
                s,
                "    {} of {} genes: out of reach (no map sample within the radius of the wrist centre the target demands)",
                d.samples - d.reached,
                d.samples
            );
        }
        if d.candidates > 0 {
            let _ = writeln!(
                s,
                "    {} candidates examined: {} colliding, {} rejected by the reach check, {} valid",
                d.candidates,
                d.colliding,
                d.unreachable,
                d.candidates - d.colliding - d.unreachable
            );
        }
        for (a, b, n) in &d.colliding_pairs {
            let _ = writeln!(s, "      {a} - {b}: in {n} colliding candidates");
        }
    }
    s
}

fn summary(generator: &SeedGenerator, run: &SeedRun, setup_s: f64, ga_s: f64, out: &Path) -> String {
    let mut s = String::new();
    let sc = generator.scenario();
    let (unit, how) = match (&sc.optimizer, run.ga.stop) {
        (ikseed::Optimizer::Ga, _) => ("generation", ""),
        (_, ikseed::ga::StopReason::Converged) => ("CMA-ES iteration", ", converged"),
        _ => ("CMA-ES iteration", ", budget used"),
    };
    let _ = writeln!(
        s,
        "scenario '{}': best fitness {:.4e} found in {unit} {} of {} ({} evaluations{how}, {:.2} s; setup {:.2} s)",
        sc.name, run.best.fitness, run.best_generation, run.ga.generations, run.evaluations, ga_s, setup_s
    );
    if generator.fitness_kind() == ikseed::FitnessKind::Robust {
        let _ = writeln!(
            s,
            "  robust fitness: the paper's, and the reach margin and goodness of local IK from each step's seed to {} perturbed copies of its targets ({} at {} x [perturbation]); the paper's fitness of the best: {:.4e}",
            generator.num_copies(),
            sc.fitness.copies.name(),
            sc.fitness.scale,
            run.best.paper_fitness
        );
        if run.best.fitness <= 0.0 && run.best.paper_fitness > 0.0 {
            let _ = writeln!(
                s,
                "  warning: the best seeds reach every target, but local IK from them reaches some perturbed copies only part of the way, or with a joint at its limit (robust fitness {:.4e}: a short margin): IK may fail where the perturbation reaches that far; a smaller [fitness] scale, wider gene ranges or more online joints may help{}",
                run.best.fitness,
                if run.ga.coarse_generations > 0 {
                    // docs/results.md: at the full radius every front-grasp run reached the full
                    // margin, at about four and a half times the time (docs/benchmarks.md).
                    ", and so may CMA-ES without its coarse search ([optimizer] coarse_radius = 1; slower)"
                } else {
                    ""
                }
            );
        }
    }
    for snap in &run.snapshots {
        let _ = writeln!(s, "  generation {:>4}: fitness {:.4e}", snap.generation, snap.seeds.fitness);
    }
    let missed: Vec<String> = sc
        .snapshots
        .iter()
        .filter(|g| !run.snapshots.iter().any(|s| s.generation == **g))
        .map(|g| g.to_string())
        .collect();
    if !missed.is_empty() {
        let _ =
            writeln!(s, "  (no snapshot at generation {}: the run ended at {})", missed.join(", "), run.ga.generations);
    }
    for step in &run.best.steps {
        let goodness: Vec<String> = step.goodness.iter().map(|g| format!("{g:.3e}")).collect();
        let _ = writeln!(
            s,
            "  step '{}': goodness [{}], candidates {:?}{}",
            step.name,
            goodness.join(", "),
            step.candidates,
            if step.state.is_none() { " (no collision-free seed)" } else { "" }
        );
    }
    let genes: Vec<String> =
        generator.genes().iter().zip(&run.best.genes).map(|(g, x)| format!("{} = {x:.4}", g.name)).collect();
    let _ = writeln!(s, "  genes: {}", genes.join(", "));
    if run.best.paper_fitness <= 0.0 || run.best.steps.iter().any(|st| st.state.is_none()) {
        let _ = writeln!(
            s,
            "no gene reached every target without collision. How often 2000 random genes reach each target, and why candidates were rejected:"
        );
        s.push_str(&diagnosis_text(&generator.diagnose(2000, 7)));
    }
    let _ = writeln!(s, "wrote {}/seeds.json, history.csv, fitness.svg, poses.svg, scene.glb", out.display());
    s
}
