//! `ikseed eval`: the paper's evaluation of seeds under perturbed targets.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use ikseed::eval::{EvalPlan, EvalReport, Evaluator, SeedSet, Tally};
use ikseed::plot::{Plot, Series};
use ikseed::{FitnessKind, Scenario};
use indicatif::ProgressBar;

use crate::cmd::rayon_pool;
use crate::cmd::seed::compile;
use crate::io::write_all_atomic;

/// Evaluate seeds as the paper does: perturb the scenario's targets, solve IK step by step from
/// each seed, and report the success ratio per time step, in total and for whole trajectories,
/// with 95% Wilson intervals, seeds side by side (the layout of the paper's Tables I to IV).
///
/// The seeds are the generator's best states at the `--generations` snapshots (the GA runs
/// first, with the scenario's settings; without `best`, only up to the last snapshot) and the
/// `--baselines`. Each trial draws one perturbation
/// from the scenario's `[perturbation]`; the first step starts from its seed, each later step from
/// its own seed where it has one and otherwise from the previous solution; after a failed step the
/// trial stops. Two IK modes: `local` (one local solve with `--local-iters` iterations and no
/// restarts: this measures the seed) and `full` (the solver with random restarts within
/// `--full-iters` iterations). Writes `results.md`, `results.json` and `success-vs-fitness.svg` to
/// `--out`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The scenario (TOML; see docs/scenarios.md).
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Trials per seed.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub trials: usize,
    /// The random seed of the perturbations (and of the GA, the random baseline and IK restarts).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub rng_seed: u64,
    /// Generator snapshots to evaluate: generation numbers and `best` [default: the scenario's
    /// `ga.snapshots` and `best`]. Without `best` the GA stops at the last one.
    #[arg(long, value_delimiter = ',', value_name = "G1,G2,...")]
    pub generations: Option<Vec<String>>,
    /// Baseline seeds: `random`, `mid`, `zero` (comma-separated; `none` for none).
    #[arg(long, value_delimiter = ',', default_value = "random,mid,zero", value_name = "B1,B2,...")]
    pub baselines: Vec<String>,
    /// IK modes: `local`, `full` or `both`.
    #[arg(long, default_value = "both", value_name = "MODE")]
    pub mode: String,
    /// The iteration budget of a local solve.
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub local_iters: u32,
    /// The total iteration budget of a full solve (with restarts).
    #[arg(long, default_value_t = 2000, value_name = "N")]
    pub full_iters: u32,
    /// The provider's candidate radius in metres (overrides the scenario's `map.radius`, as for
    /// `ikseed seed`).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// The output folder [default: out/NAME/eval, NAME being the scenario's name].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads [default: all cores]. Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Where reachability maps are cached (as for `ikseed seed`).
    #[arg(long, value_name = "DIR")]
    pub map_cache: Option<PathBuf>,
    /// Evaluate the seeds of this `seeds.json` (written by `ikseed seed` for this scenario and
    /// robot: its snapshots and best) instead of running the GA; `--generations` does not apply.
    #[arg(long, value_name = "FILE", conflicts_with = "generations")]
    pub seeds: Option<PathBuf>,
    /// Run the generator once per GA seed given (comma-separated) and evaluate the snapshots
    /// and best of every run, with the rank correlation of each fitness kind and success pooled
    /// over them; the perturbations still come from `--rng-seed`.
    #[arg(long, value_delimiter = ',', value_name = "S1,S2,...", conflicts_with = "seeds")]
    pub ga_seeds: Vec<u64>,
    /// What the generator maximises (overrides the scenario's `[fitness] kind`, as for `ikseed
    /// seed`). Both kinds are reported for every generated seed whatever it is.
    #[arg(long, value_enum, value_name = "KIND")]
    pub fitness: Option<crate::cmd::seed::FitnessArg>,
    /// The generator's optimiser (overrides the scenario's `[optimizer] method`, as for `ikseed
    /// seed`): `ga` or `cmaes` (its snapshots are iterations).
    #[arg(long, value_enum, value_name = "METHOD")]
    pub optimizer: Option<crate::cmd::seed::OptimizerArg>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// The robot options that override the scenario's `[robot]` table.
    #[command(flatten)]
    pub robot: crate::cmd::seed::ScenarioRobotArgs,
}

/// The most trials per seed `ikseed eval` runs (the paper used 1000; the outcomes are kept in
/// memory).
const MAX_TRIALS: usize = 1_000_000;

/// Runs `ikseed eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let pool = rayon_pool(args.threads)?;
    pool.install(|| run_in_pool(&args))
}

fn run_in_pool(args: &EvalArgs) -> Result<()> {
    anyhow::ensure!(
        (1..=MAX_TRIALS).contains(&args.trials),
        "--trials must be from 1 to {MAX_TRIALS}, got {}",
        args.trials
    );
    let mut scenario = Scenario::load(&args.scenario)?;
    args.robot.apply(&mut scenario);
    if let Some(r) = args.radius {
        scenario.set_radius(r).context("--radius")?;
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&scenario.name).join("eval"));
    anyhow::ensure!(!out.exists() || out.is_dir(), "--out {}: it is a file, not a folder", out.display());
    let Some(p) = &scenario.perturbation else {
        bail!(
            "{}: no [perturbation]: every trial would solve the same targets (see docs/scenarios.md)",
            args.scenario.display()
        );
    };
    let perturbation = format!(
        "perturbation: position +-{} m, rotation +-{} deg, {:?}{}",
        p.position,
        p.rotation.to_degrees(),
        p.mode,
        if p.arms.is_empty() { String::new() } else { format!(", arms {}", p.arms.join(", ")) }
    )
    .to_lowercase();
    EvalPlan::check_ga_seeds(&args.ga_seeds).map_err(|e| anyhow::anyhow!("--{e}"))?;
    anyhow::ensure!(args.local_iters >= 1, "--local-iters must be at least 1");
    anyhow::ensure!(args.full_iters >= 1, "--full-iters must be at least 1");
    // The generations, baselines and modes, checked before the GA runs.
    let plan = EvalPlan::new(
        &scenario,
        args.generations.as_deref(),
        &args.baselines,
        &args.mode,
        args.local_iters,
        args.full_iters,
    )
    .map_err(|e| anyhow::anyhow!("--{e}"))?;
    let generations: Vec<String> = match &args.generations {
        Some(g) => g.clone(),
        None => scenario.snapshots.iter().map(|g| g.to_string()).chain(["best".to_string()]).collect(),
    };
    let mut options = plan.generator_options(args.rng_seed, args.map_cache.clone());
    options.fitness = args.fitness.map(Into::into);
    options.optimizer = args.optimizer.map(|o| o.optimizer(&scenario));
    // Before the work: an unwritable folder is found now, not after the GA and the trials.
    crate::io::check_out_dir(&out)?;
    let seeds_text = match &args.seeds {
        Some(p) => Some(ikseed::fs::read_text(p).with_context(|| format!("--seeds: cannot read {}", p.display()))?),
        None => None,
    };
    let mut generator = compile(scenario, &options, args.quiet)?;
    let mut ga_s = 0.0;
    let mut seeds: Vec<SeedSet> = if let (Some(text), Some(p)) = (&seeds_text, &args.seeds) {
        ikseed::eval::seeds_from_json(&generator, text, p).context("--seeds")?
    } else {
        plan.runs_sets(&mut generator, &args.ga_seeds, |generator, ga_seed| {
            if !args.quiet {
                let what = match generator.scenario().optimizer {
                    ikseed::Optimizer::Ga => format!("{} generations", generator.ga_config().generations),
                    ikseed::Optimizer::Cmaes(_) => {
                        format!("CMA-ES, at most {} evaluations", generator.cmaes_config().max_evaluations)
                    }
                };
                crate::out::note!(
                    "running the seed generator ({what}{})",
                    ga_seed.map(|g| format!(", GA seed {g}")).unwrap_or_default()
                );
            }
            let t0 = Instant::now();
            let run = generator.run(&mut |_, _| {});
            ga_s += t0.elapsed().as_secs_f64();
            run
        })?
    };
    for why in plan.add_baselines(&generator, args.rng_seed, &mut seeds) {
        crate::out::note!("{why}");
    }
    // Seeds the generator could not make feasible are evaluated too (they fail at once).
    let mut reports = Vec::new();
    for mode in &plan.modes {
        let evaluator = Evaluator::new(&generator, *mode, args.rng_seed)?;
        let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new_spinner() };
        bar.set_message(format!("{} trials x {} seeds, IK mode {}", args.trials, seeds.len(), mode.name()));
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        let t = Instant::now();
        let report = evaluator.run(&seeds, args.trials, args.rng_seed, *mode)?;
        bar.finish_and_clear();
        if !args.quiet {
            crate::out::note!("IK mode {}: {:.2} s", mode.name(), t.elapsed().as_secs_f64());
        }
        reports.push(report);
    }
    let md = markdown(&reports, ga_s, args, &generations, &perturbation);
    // All three or none: a failure leaves an earlier evaluation's outputs as they were.
    write_all_atomic(
        &out,
        &[
            ("results.md", md.as_bytes()),
            (
                "results.json",
                serde_json::to_string_pretty(&results_json(&reports, generator.scenario().radius))?.as_bytes(),
            ),
            ("success-vs-fitness.svg", plot(&reports).to_svg().as_bytes()),
        ],
    )?;
    crate::out::print(&format!("{md}wrote {}/results.md, results.json, success-vs-fitness.svg\n", out.display()))?;
    Ok(())
}

fn cell(t: &Tally) -> String {
    if t.attempts == 0 {
        return "-".into();
    }
    let (lo, hi) = t.wilson95();
    format!("{:.1}% ({}/{}) [{:.1}, {:.1}]", 100.0 * t.rate(), t.successes, t.attempts, 100.0 * lo, 100.0 * hi)
}

/// The correlation of fitness and whole-trajectory success over the generator's seeds.
fn markdown(reports: &[EvalReport], ga_s: f64, args: &EvalArgs, generations: &[String], perturbation: &str) -> String {
    let mut s = String::new();
    let Some(first) = reports.first() else { return s };
    let _ = writeln!(s, "# Evaluation: {}\n", first.scenario);
    // The command that reproduces these tables (the threads, folders and progress do not change them).
    let _ = writeln!(
        s,
        "`ikseed eval --scenario {}{}{}{}{} --trials {} --rng-seed {} --generations {} --baselines {} --mode {} --local-iters {} --full-iters {}`; GA {:.2} s; {perturbation}. Cells: success % (successes/attempts) [95% Wilson interval].\n",
        args.scenario.display(),
        args.radius.map(|r| format!(" --radius {r}")).unwrap_or_default(),
        args.fitness.map(|f| format!(" --fitness {}", ikseed::output::kind_name(f.into()))).unwrap_or_default(),
        args.optimizer
            .map(|o| format!(
                " --optimizer {}",
                if o == crate::cmd::seed::OptimizerArg::Cmaes { "cmaes" } else { "ga" }
            ))
            .unwrap_or_default(),
        if args.ga_seeds.is_empty() {
            String::new()
        } else {
            format!(" --ga-seeds {}", args.ga_seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(","))
        },
        first.trials,
        args.rng_seed,
        generations.join(","),
        args.baselines.join(","),
        args.mode,
        args.local_iters,
        args.full_iters,
        ga_s
    );
    for r in reports {
        let _ = writeln!(s, "## IK mode: {} ({:?})\n", r.mode.name(), r.mode);
        let kinds: Vec<FitnessKind> = [FitnessKind::Paper, FitnessKind::Robust]
            .into_iter()
            .filter(|k| r.seeds.iter().any(|seed| seed.by_kind.iter().any(|e| e.0 == *k)))
            .collect();
        let of = |seed: &ikseed::eval::SeedResult, k: FitnessKind| {
            seed.fitness_of(k).map_or("-".to_string(), |f| format!("{f:.3e}"))
        };
        if r.seeds.len() > 8 {
            // Many seeds (several GA runs): a row per seed.
            let _ = write!(s, "| seed | fitness |");
            for k in &kinds {
                let _ = write!(s, " {} fitness |", ikseed::output::kind_name(*k));
            }
            for name in &r.step_names {
                let _ = write!(s, " {name} |");
            }
            let _ = writeln!(s, " **IK in total** | **whole trajectory** |");
            let _ = writeln!(s, "|---|---|{}", "---|".repeat(kinds.len() + r.step_names.len() + 2));
            for seed in &r.seeds {
                let _ = write!(s, "| {} | {} |", seed.name, seed.fitness.map_or("-".into(), |f| format!("{f:.3e}")));
                for k in &kinds {
                    let _ = write!(s, " {} |", of(seed, *k));
                }
                for t in &seed.steps {
                    let _ = write!(s, " {} |", cell(t));
                }
                let _ = writeln!(s, " {} | {} |", cell(&seed.total), cell(&seed.trajectories));
            }
            let _ = writeln!(s);
        } else {
            let _ = write!(s, "| time step |");
            for seed in &r.seeds {
                let _ = write!(s, " {} |", seed.name);
            }
            let _ = writeln!(s);
            let _ = writeln!(s, "|---|{}", "---|".repeat(r.seeds.len()));
            let _ = write!(s, "| fitness |");
            for seed in &r.seeds {
                let _ = write!(s, " {} |", seed.fitness.map_or("-".into(), |f| format!("{f:.3e}")));
            }
            let _ = writeln!(s);
            for k in &kinds {
                let _ = write!(s, "| {} fitness |", ikseed::output::kind_name(*k));
                for seed in &r.seeds {
                    let _ = write!(s, " {} |", of(seed, *k));
                }
                let _ = writeln!(s);
            }
            for (k, name) in r.step_names.iter().enumerate() {
                let _ = write!(s, "| {name} |");
                for seed in &r.seeds {
                    let _ = write!(s, " {} |", cell(&seed.steps[k]));
                }
                let _ = writeln!(s);
            }
            let _ = write!(s, "| **IK in total** |");
            for seed in &r.seeds {
                let _ = write!(s, " {} |", cell(&seed.total));
            }
            let _ = writeln!(s);
            let _ = write!(s, "| **whole trajectory** |");
            for seed in &r.seeds {
                let _ = write!(s, " {} |", cell(&seed.trajectories));
            }
            let _ = writeln!(s, "\n");
        }
        for k in &kinds {
            match ikseed::output::correlation_of_kind(r, *k) {
                Some(c) => {
                    let _ = writeln!(
                        s,
                        "Spearman's rank correlation of the {} fitness and whole-trajectory success over the {} generator seeds that reach every target{}: rho = {:.3}{}.\n",
                        ikseed::output::kind_name(*k),
                        c.n,
                        if args.ga_seeds.len() > 1 {
                            format!(" (pooled over {} GA runs)", args.ga_seeds.len())
                        } else {
                            String::new()
                        },
                        c.spearman,
                        p_text(c.p_one_sided, c.n)
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "(Fewer than three generator seeds reach every target: no rank correlation of the {} fitness.)\n",
                        ikseed::output::kind_name(*k)
                    );
                }
            }
        }
        if kinds.is_empty() {
            match ikseed::output::correlation(r) {
                Some(ikseed::output::Correlation { n, p_one_sided: p, spearman: rho }) => {
                    let _ = writeln!(
                        s,
                        "Spearman's rank correlation of fitness and whole-trajectory success over the {n} generator seeds: rho = {rho:.3}{}.\n",
                        p_text(p, n)
                    );
                }
                None => {
                    let _ = writeln!(s, "(Fewer than three feasible generator seeds: no rank correlation.)\n");
                }
            }
        }
    }
    s
}

/// The p-value's words: exact for up to 8 seeds, a permutation estimate beyond.
fn p_text(p: Option<f64>, n: usize) -> String {
    match p {
        Some(p) => format!(
            ", {} one-sided permutation p = {} ({})",
            if n <= 8 { "exact" } else { "estimated (100 000 shuffles)" },
            if p < 1e-3 { format!("{p:.1e}") } else { format!("{p:.3}") },
            if p < 0.05 { "the positive sign is significant at 5%" } else { "not significant at 5%" }
        ),
        None => String::new(),
    }
}

/// `results.json`: the reports, each with the provider's candidate radius (m) the seeds were
/// generated with.
fn results_json(reports: &[EvalReport], radius: f64) -> ikseed::output::EvalResults {
    reports.iter().map(|r| ikseed::output::EvalEntry::new(r, radius)).collect()
}

fn plot(reports: &[EvalReport]) -> Plot {
    let series = reports
        .iter()
        .map(|r| {
            let mut pts: Vec<(f64, f64, (f64, f64))> = r
                .seeds
                .iter()
                .filter_map(|s| {
                    s.fitness.filter(|f| *f > 0.0).map(|f| {
                        let (lo, hi) = s.trajectories.wilson95();
                        (f, 100.0 * s.trajectories.rate(), (100.0 * lo, 100.0 * hi))
                    })
                })
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            Series {
                label: format!("IK {}", r.mode.name()),
                points: pts.iter().map(|p| (p.0, p.1)).collect(),
                line: true,
                error_bars: Some(pts.iter().map(|p| p.2).collect()),
            }
        })
        .collect();
    Plot {
        title: format!(
            "{}: whole-trajectory IK success vs seed fitness",
            reports.first().map_or("", |r| r.scenario.as_str())
        ),
        x_label: "fitness of the seed (minimum goodness)".into(),
        y_label: "whole-trajectory success % (95% Wilson)".into(),
        series,
        markers: Vec::new(),
        y_from_zero: false,
    }
}
