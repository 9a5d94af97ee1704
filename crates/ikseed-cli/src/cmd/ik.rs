//! `ikseed ik batch`: numerical IK for a CSV of target poses, from given or generated seeds.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use ikseed::ik::rayon::prelude::*;
use ikseed::ik::{IkConfig, IkReport, IkSolver, IkTip, Target};
use ikseed::kinematics::glam::DVec3;
use ikseed::kinematics::math::pose_from_xyz_quat;
use ikseed::kinematics::{Chain, Model, VarId, VarSubset};
use indicatif::{ProgressBar, ProgressStyle};

use crate::io::{Table, VirtualBaseArg, load_robot, num, write_atomic};

/// Numerical inverse kinematics.
#[derive(Debug, Args)]
pub struct IkArgs {
    #[command(subcommand)]
    pub command: IkCommand,
}

const BATCH_EXAMPLES: &str = "\
Examples:
  # The Panda from random seeds:
  ikseed ik batch --robot data/robots/panda/panda.urdf --base panda_link0 --tip panda_link8 \\
      --targets targets.csv --seed random --out results.csv

  # The peers' /tmp/peers/out/targets.csv (id, q0..q6, px..qw, s0..s6) with its random seeds:
  ikseed ik batch --robot data/robots/panda/panda.urdf --base panda_link0 --tip panda_link8 \\
      --targets /tmp/peers/out/targets.csv --seed-columns s0,s1,s2,s3,s4,s5,s6 --ignore-columns 'q*'

  # Both Seednoid hands at once with both arms, the waist and the lifter (columns
  # r_hand_link_px, ..., l_hand_link_qw); the base and the neck stay at the seed:
  J=r_shoulder_p_joint,r_shoulder_r_joint,r_shoulder_y_joint,r_elbow_joint,r_wrist_y_joint
  J=$J,r_wrist_p_joint,r_wrist_r_joint,r_hand_y_joint,l_shoulder_p_joint,l_shoulder_r_joint
  J=$J,l_shoulder_y_joint,l_elbow_joint,l_wrist_y_joint,l_wrist_p_joint,l_wrist_r_joint
  J=$J,l_hand_y_joint,waist_y_joint,waist_p_joint,waist_r_joint,ankle_joint,knee_joint
  ikseed ik batch --robot data/robots/seednoid/seednoid.urdf --base world \\
      --tip r_hand_link --tip l_hand_link --active $J --targets hands.csv --seed mid";

/// The `ik` subcommands.
#[derive(Debug, Subcommand)]
pub enum IkCommand {
    /// Solve a CSV of target poses and write one result row per target.
    ///
    /// TARGETS CSV. A header, then one row per target. For one tip the pose columns are
    /// `px,py,pz,qx,qy,qz,qw` (the tip pose in the --base link's frame, metres and a quaternion x, y,
    /// z, w; normalised); they may also be prefixed with the tip link's name, `<tip>_px, ...`, which
    /// is required with several --tip (for example `r_hand_link_px, ..., l_hand_link_qw`). A tip
    /// whose four quaternion columns are all absent gets a position-only target. With --seed csv,
    /// every chain joint needs a column named after its URDF joint (or use --seed-columns). A column
    /// `id` (numbers) is ignored, and so are the columns named by --ignore-columns; any other column is an error.
    ///
    /// OUTPUT CSV. One row per target, in input order: `status` (`converged`, or the budget that ran
    /// out: `iterations` or `timeout`), `pos_err` (m) and `rot_err` (rad) (the largest component of any
    /// tip's `p - p*` and `log3(R*^T R)`), `iters`, `time_us` (the solve's own time), then one column
    /// per chain joint, named after it, at full precision. Success means every component within
    /// 1e-5 m and 1e-5 rad (TRAC-IK's test) with every active joint inside its limits.
    ///
    /// The last line on standard output is a summary: `# ik batch: S/N solved (P%), time per solve:
    /// mean M us, median D us, p95 Q us` (a `#` line, so that the CSV on standard output stays
    /// readable as CSV).

    #[command(after_long_help = BATCH_EXAMPLES)]
    Batch(BatchArgs),
}

/// Where the seeds come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeedMode {
    /// Active joints uniform within their limits (from --rng-seed and the row index; a joint with
    /// limits wider than 2 pi rad or 1 m draws within pi rad or 0.5 m of the middle); other
    /// joints at the middle of their range.
    Random,
    /// Every joint at the middle of its range (0 for a joint without limits).
    Mid,
    /// Every joint at 0.
    Zero,
    /// From the targets CSV: one column per chain joint, named after it (or --seed-columns).
    Csv,
}

/// On or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

/// The arguments of `ikseed ik batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// The robot's URDF.
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// Add a virtual mobile base in front of the URDF's root link.
    #[arg(long, value_enum, default_value_t = VirtualBaseArg::None)]
    pub virtual_base: VirtualBaseArg,
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning.
    #[arg(long)]
    pub strict: bool,
    /// The link the target poses are expressed in (the chains' base).
    #[arg(long, value_name = "LINK")]
    pub base: String,
    /// A tip link that must reach its target; repeat for several tips solved at once.
    #[arg(long = "tip", value_name = "LINK", required = true)]
    pub tips: Vec<String>,
    /// The joints IK may move, comma-separated [default: every joint that moves a tip].
    #[arg(long, value_name = "J1,J2,...", value_delimiter = ',')]
    pub active: Option<Vec<String>>,
    /// The targets CSV (see above).
    #[arg(long, value_name = "CSV")]
    pub targets: PathBuf,
    /// Where the seeds come from [default: random; csv with --seed-columns].
    #[arg(long, value_enum)]
    pub seed: Option<SeedMode>,
    /// Seed columns of the targets CSV, one per active joint in output order (implies --seed
    /// csv): for files whose seed columns are not named after the joints.
    #[arg(long, value_name = "C1,C2,...", value_delimiter = ',')]
    pub seed_columns: Option<Vec<String>>,
    /// Columns of the targets CSV to ignore; a name ending in `*` matches every column with that
    /// prefix.
    #[arg(long, value_name = "C1,C2,...", value_delimiter = ',')]
    pub ignore_columns: Vec<String>,
    /// The random seed of --seed random and of the solver's random restarts.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub rng_seed: u64,
    /// A wall-time budget per solve, in milliseconds (results then depend on the machine's speed).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub timeout_ms: Option<f64>,
    /// The iteration budget per solve, over all restarts.
    #[arg(long, value_name = "K", default_value_t = IkConfig::default().max_iterations)]
    pub max_iters: u32,
    /// Random restarts when an attempt stalls.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub restarts: Switch,
    /// The position tolerance per component (m).
    #[arg(long, value_name = "M", default_value_t = 1e-5, allow_negative_numbers = true)]
    pub position_tolerance: f64,
    /// The rotation tolerance per component (rad).
    #[arg(long, value_name = "RAD", default_value_t = 1e-5, allow_negative_numbers = true)]
    pub rotation_tolerance: f64,
    /// Worker threads [default: all cores]. Results do not depend on it (without --timeout-ms).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Write the results CSV to this file (atomically) instead of standard output.
    #[arg(long, value_name = "CSV")]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `ikseed ik`.
pub fn run(args: IkArgs) -> Result<()> {
    match args.command {
        IkCommand::Batch(a) => run_batch(a),
    }
}

/// The pose columns of one tip, as indices into the table (quaternion columns all or none).
#[derive(Debug)]
struct PoseColumns {
    position: [usize; 3],
    rotation: Option<[usize; 4]>,
}

const POSE: [&str; 7] = ["px", "py", "pz", "qx", "qy", "qz", "qw"];

/// A parsed batch: the solver, the chain variables (output columns) and the jobs.
struct Batch {
    solver: IkSolver,
    outputs: Vec<VarId>,
    seeds: Vec<Vec<f64>>,
    targets: Vec<Vec<Target>>,
}

fn run_batch(args: BatchArgs) -> Result<()> {
    let model = load_robot(&args.robot, args.virtual_base, args.strict)?;
    let table = Table::read(&args.targets)?;
    let lines = table.lines.clone();
    let batch = prepare(&model, &args, &table, &lines)?;

    let pool = crate::cmd::rayon_pool(args.threads)?;
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(batch.seeds.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} ik batch [{bar:40}] {pos}/{len} targets, {elapsed} (eta {eta})")
            .expect("a valid progress template")
            .progress_chars("=> "),
    );
    let n = batch.model_len();
    let results: Vec<Result<(Vec<f64>, IkReport)>> = pool.install(|| {
        (0..batch.seeds.len())
            .into_par_iter()
            .map_init(
                || batch.solver.workspace(),
                |ws, i| {
                    let mut q = vec![0.0; n];
                    let r = batch
                        .solver
                        .solve_stream(&batch.seeds[i], &batch.targets[i], i as u64, ws, &mut q)
                        .with_context(|| format!("{}: line {}", args.targets.display(), lines[i]));
                    bar.inc(1);
                    r.map(|r| (q, r))
                },
            )
            .collect()
    });
    bar.finish_and_clear();
    let results = results.into_iter().collect::<Result<Vec<_>>>()?;

    let csv = results_csv(&model, &batch.outputs, &results);
    let summary = summary_line(&results);
    match &args.out {
        Some(p) => {
            write_atomic(p, csv.as_bytes())?;
            crate::out::print(&format!("{summary}\n"))?;
        }
        None => crate::out::print(&format!("{csv}{summary}\n"))?,
    }
    Ok(())
}

impl Batch {
    fn model_len(&self) -> usize {
        self.solver.num_variables()
    }
}

/// Builds the solver and the jobs from the arguments and the table; every error names the file,
/// and the line, column, joint or link at fault.
fn prepare(model: &Model, args: &BatchArgs, table: &Table, lines: &[usize]) -> Result<Batch> {
    let file = table.path.display().to_string();
    let mut chains = Vec::new();
    if let Some(tip) = crate::cmd::first_repeat(&args.tips) {
        bail!("--tip {tip} is given twice");
    }
    for tip in &args.tips {
        let chain = Chain::from_names(model, &args.base, tip)
            .with_context(|| format!("--base {} --tip {tip}: no chain in robot '{}'", args.base, model.name()))?;
        chains.push(chain);
    }
    // The chain variables: every variable that moves a tip, in configuration order.
    let mut outputs: Vec<VarId> = chains.iter().flat_map(|c| c.variables().iter().copied()).collect();
    outputs.sort();
    outputs.dedup();
    let active = match &args.active {
        Some(names) => VarSubset::from_names(model, names).context("--active")?,
        None => VarSubset::new(model, &outputs)?,
    };
    for (flag, v) in
        [("--position-tolerance", args.position_tolerance), ("--rotation-tolerance", args.rotation_tolerance)]
    {
        if !(v.is_finite() && v > 0.0) {
            bail!("{flag} must be a positive number, got {v}");
        }
    }
    anyhow::ensure!(args.max_iters >= 1, "--max-iters must be at least 1");
    let config = IkConfig {
        position_tolerance: args.position_tolerance,
        rotation_tolerance: args.rotation_tolerance,
        max_iterations: args.max_iters,
        timeout: match args.timeout_ms {
            None => None,
            Some(t) if t.is_finite() && t > 0.0 => match Duration::try_from_secs_f64(t * 1e-3) {
                Ok(d) => Some(d),
                Err(_) => bail!("--timeout-ms {t} is too large (leave it out for no time limit)"),
            },
            Some(t) => bail!("--timeout-ms must be a positive number of milliseconds, got {t}"),
        },
        restarts: args.restarts == Switch::On,
        rng_seed: args.rng_seed,
        ..IkConfig::default()
    };
    let solver = IkSolver::new(model, chains.into_iter().map(IkTip::new).collect(), active.clone(), config)?;

    // Columns: poses, seeds, ignored; anything else is an error.
    // An ignored column is not there for the poses and seeds either.
    let column: HashMap<&str, usize> = table
        .header
        .iter()
        .enumerate()
        .filter(|(_, h)| !ignored(h, &args.ignore_columns))
        .map(|(i, h)| (h.as_str(), i))
        .collect();
    let mut used = vec![false; table.header.len()];
    let mut poses = Vec::new();
    for tip in &args.tips {
        let prefixed: Vec<String> = POSE.iter().map(|c| format!("{tip}_{c}")).collect();
        let names: Vec<&str> = if args.tips.len() == 1 && !prefixed.iter().any(|p| column.contains_key(p.as_str())) {
            POSE.to_vec()
        } else {
            prefixed.iter().map(String::as_str).collect()
        };
        let find = |n: &str| column.get(n).copied();
        let mut position = [0; 3];
        for (k, name) in names[..3].iter().enumerate() {
            position[k] = find(name).with_context(|| {
                format!("{file}: no column '{name}' (the target position of tip '{tip}'; see --help)")
            })?;
        }
        let quat: Vec<Option<usize>> = names[3..].iter().map(|n| find(n)).collect();
        let rotation = if quat.iter().all(Option::is_none) {
            None
        } else {
            let mut r = [0; 4];
            for (k, (c, name)) in quat.iter().zip(&names[3..]).enumerate() {
                r[k] = c.with_context(|| {
                    format!(
                        "{file}: no column '{name}' (tip '{tip}' has some quaternion columns, so it needs all four)"
                    )
                })?;
            }
            Some(r)
        };
        for &c in position.iter().chain(rotation.iter().flatten()) {
            used[c] = true;
        }
        poses.push(PoseColumns { position, rotation });
    }
    let seed_mode = match (args.seed, &args.seed_columns) {
        (Some(SeedMode::Csv) | None, Some(_)) => SeedMode::Csv,
        (Some(other), Some(_)) => {
            bail!(
                "--seed-columns reads the seeds from the targets CSV; it cannot go with --seed {}",
                format!("{other:?}").to_lowercase()
            )
        }
        (mode, None) => mode.unwrap_or(SeedMode::Random),
    };
    // Seed columns: explicit ones map to the active joints in order; otherwise joint names.
    let mut seed_cols: Vec<(VarId, usize)> = Vec::new();
    if let Some(cols) = &args.seed_columns {
        anyhow::ensure!(
            cols.len() == active.len(),
            "--seed-columns names {} columns but there are {} active joints ({})",
            cols.len(),
            active.len(),
            active.vars().iter().map(|v| model.variable(*v).name.as_str()).collect::<Vec<_>>().join(", ")
        );
        for (name, v) in cols.iter().zip(active.vars()) {
            if ignored(name, &args.ignore_columns) {
                bail!("--seed-columns: column '{name}' is also ignored by --ignore-columns");
            }
            let c = table
                .column(name)
                .with_context(|| format!("--seed-columns: the seed of joint '{}'", model.variable(*v).name))?;
            used[c] = true;
            seed_cols.push((*v, c));
        }
    }
    for (c, h) in table.header.iter().enumerate() {
        if used[c] || h == "id" || ignored(h, &args.ignore_columns) {
            used[c] = true;
            continue;
        }
        match model.variable_id(h) {
            Ok(v) if seed_mode == SeedMode::Csv && args.seed_columns.is_none() => {
                used[c] = true;
                seed_cols.push((v, c));
            }
            Ok(_) => bail!(
                "{file}: column '{h}' is a joint of the robot, but the seeds do not come from the file \
                 (use --seed csv to read it, or --ignore-columns {h})"
            ),
            Err(_) => bail!(
                "{file}: column '{h}' is neither a pose column nor a joint of the robot '{}' \
                 (pose columns: {}; ignore it with --ignore-columns {h})",
                model.name(),
                pose_column_names(&args.tips)
            ),
        }
    }
    if seed_mode == SeedMode::Csv && args.seed_columns.is_none() {
        for v in &outputs {
            let name = &model.variable(*v).name;
            anyhow::ensure!(
                seed_cols.iter().any(|(s, _)| s == v),
                "{file}: no column '{name}': with --seed csv every chain joint needs a seed column"
            );
        }
    }

    // Jobs.
    let base = match seed_mode {
        SeedMode::Zero => model.zero_configuration(),
        _ => model.mid_configuration(),
    };
    let mut seeds = Vec::with_capacity(table.rows.len());
    let mut targets = Vec::with_capacity(table.rows.len());
    for (i, row) in table.rows.iter().enumerate() {
        let line = lines[i];
        let mut seed = base.clone();
        match seed_mode {
            SeedMode::Random => {
                solver.random_seed(&base, args.rng_seed, i as u64, &mut seed)?;
            }
            SeedMode::Csv => {
                for &(v, c) in &seed_cols {
                    seed[v.index()] = row[c];
                }
            }
            SeedMode::Mid | SeedMode::Zero => {}
        }
        if let Some((v, x)) = seed.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            bail!("{file}: line {line}: the seed of joint '{}' is not finite ({x})", model.variables()[v].name);
        }
        let mut ts = Vec::with_capacity(poses.len());
        for (tip, cols) in args.tips.iter().zip(&poses) {
            let p = cols.position.map(|c| row[c]);
            let t = match cols.rotation {
                Some(r) => {
                    let v = [p[0], p[1], p[2], row[r[0]], row[r[1]], row[r[2]], row[r[3]]];
                    Target::Pose(pose_from_xyz_quat(&v).with_context(|| {
                        format!("{file}: line {line}: the target pose of tip '{tip}' is not finite or its quaternion is zero")
                    })?)
                }
                None => {
                    let p = DVec3::from_array(p);
                    anyhow::ensure!(
                        p.is_finite(),
                        "{file}: line {line}: the target position of tip '{tip}' is not finite"
                    );
                    Target::Position(p)
                }
            };
            ts.push(t);
        }
        seeds.push(seed);
        targets.push(ts);
    }
    Ok(Batch { solver, outputs, seeds, targets })
}

fn ignored(column: &str, patterns: &[String]) -> bool {
    patterns.iter().any(|p| match p.strip_suffix('*') {
        Some(prefix) => column.starts_with(prefix),
        None => column == p,
    })
}

fn pose_column_names(tips: &[String]) -> String {
    if tips.len() == 1 {
        format!("{} or {}_px, ...", POSE.join(","), tips[0])
    } else {
        tips.iter().map(|t| format!("{t}_px..{t}_qw")).collect::<Vec<_>>().join(", ")
    }
}

/// The results CSV.
fn results_csv(model: &Model, outputs: &[VarId], results: &[(Vec<f64>, IkReport)]) -> String {
    let mut out = String::from("status,pos_err,rot_err,iters,time_us");
    for v in outputs {
        out.push(',');
        out.push_str(&model.variable(*v).name);
    }
    out.push('\n');
    for (q, r) in results {
        let _ = write!(
            out,
            "{},{},{},{},{}",
            r.status.as_str(),
            num(r.position_error),
            num(r.rotation_error),
            r.iterations,
            num(r.elapsed.as_secs_f64() * 1e6)
        );
        for v in outputs {
            out.push(',');
            out.push_str(&num(q[v.index()]));
        }
        out.push('\n');
    }
    out
}

/// `# ik batch: S/N solved (P%), time per solve: mean M us, median D us, p95 Q us`.
fn summary_line(results: &[(Vec<f64>, IkReport)]) -> String {
    let n = results.len();
    let solved = results.iter().filter(|(_, r)| r.converged()).count();
    let mut t: Vec<f64> = results.iter().map(|(_, r)| r.elapsed.as_secs_f64() * 1e6).collect();
    t.sort_by(f64::total_cmp);
    let (mean, median, p95) = if n == 0 {
        (0.0, 0.0, 0.0)
    } else {
        let at = |p: f64| t[((n - 1) as f64 * p).round() as usize];
        (t.iter().sum::<f64>() / n as f64, at(0.5), at(0.95))
    };
    let pct = if n == 0 { 0.0 } else { 100.0 * solved as f64 / n as f64 };
    format!(
        "# ik batch: {solved}/{n} solved ({pct:.1}%), time per solve: mean {mean:.1} us, median {median:.1} us, p95 {p95:.1} us"
    )
}
