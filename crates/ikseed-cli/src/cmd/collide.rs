//! `ikseed collide`: collision checks of joint-value rows (`check`) and the automatic
//! allowed-collision matrix (`acm`).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use ikseed::collision::{
    AcmOptions, AllowedCollisionMatrix, BodyPair, CollisionChecker, Environment, MeshLoader, Reason, generate_acm,
};
use ikseed::kinematics::Model;
use indicatif::{ProgressBar, ProgressStyle};

use crate::io::{Table, VirtualBaseArg, load_robot, num, write_atomic};

/// Collision checking: self collision, environment objects, minimum distance.
///
/// Only pairs that can collide are checked: adjacent links (joined by a joint, or through links
/// without geometry) never are, and an allowed-collision matrix (`--srdf`, `--acm`) removes
/// more. Generate one once per robot with `ikseed collide acm`; without one, pairs that always
/// touch by design (fingers in their housing, for example) are reported too.
#[derive(Debug, Args)]
pub struct CollideArgs {
    #[command(subcommand)]
    pub command: CollideCommand,
}

/// The `collide` subcommands.
#[derive(Debug, Subcommand)]
pub enum CollideCommand {
    /// Check rows of joint values: in collision or not, the colliding pairs, the closest pair.
    ///
    /// The joints CSV has a header naming variables (URDF joint names) and one configuration per
    /// row, as `ikseed fk` reads it; variables it does not name are 0. For each row the output
    /// gives whether the robot collides (with itself or an environment object), every colliding
    /// pair, and the minimum distance over all checked pairs with the pair that has it (0 when a
    /// pair touches or overlaps). Rows are numbered from 1 in file order.
    ///
    /// Adjacent links (joined by a joint, or through links without geometry) are never checked;
    /// `--srdf` and `--acm` remove more pairs. Without either, pairs that touch by design are
    /// reported too: make a matrix once per robot with `ikseed collide acm`.
    Check(CheckArgs),
    /// Generate the allowed-collision matrix (MoveIt Setup Assistant's method) and write it as SRDF.
    ///
    /// Samples random configurations inside the joint limits (seeded, in parallel, the same
    /// result on any number of threads) and disables, as MoveIt's Setup Assistant does: adjacent
    /// links, pairs colliding in the default configuration (every variable 0, or mid-range where 0
    /// is outside its limits), pairs colliding in every sample ("Always") and pairs colliding in
    /// none ("Never"). Writes an SRDF of `<disable_collisions>` elements with their reasons
    /// (MoveIt reads it too) and prints a summary.
    Acm(AcmArgs),
}

/// Where the robot comes from, shared by both subcommands.
#[derive(Debug, Args)]
pub struct RobotArgs {
    /// The robot's URDF. Its `<collision>` elements are the shapes (meshes as convex hulls).
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// Add a virtual mobile base in front of the URDF's root link.
    #[arg(long, value_enum, default_value_t = VirtualBaseArg::None)]
    pub virtual_base: VirtualBaseArg,
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning.
    #[arg(long)]
    pub strict: bool,
    /// A folder to look in for `package://` and relative mesh names (repeatable; searched before
    /// `ROS_PACKAGE_PATH`). `package://NAME/...` is found in DIR/NAME, in DIR itself when it is
    /// named NAME, and in any folder up to 3 levels below DIR whose package.xml names NAME.
    #[arg(long = "mesh-path", value_name = "DIR")]
    pub mesh_paths: Vec<PathBuf>,
}

impl RobotArgs {
    fn load(&self) -> Result<(Arc<Model>, MeshLoader)> {
        let model = Arc::new(load_robot(&self.robot, self.virtual_base, self.strict)?);
        let mut loader = MeshLoader::new();
        for p in &self.mesh_paths {
            loader.add_search_path(p);
        }
        Ok((model, loader))
    }
}

/// The output formats of `collide check`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// CSV: `row,collision,min_distance,closest_first,closest_second,pairs`; `collision` is 1 or
    /// 0, `pairs` lists the colliding pairs as `first:second` separated by `;`.
    Csv,
    /// An aligned table for reading, with the same columns.
    Text,
}

/// Check rows of joint values.
///
/// The joints CSV has a header naming variables (URDF joint names) and one configuration per
/// row, as `ikseed fk` reads it; variables it does not name are 0. For each row the output gives
/// whether the robot collides (with itself or an environment object), every colliding pair, and
/// the minimum distance over all checked pairs with the pair that has it (0 when a pair touches
/// or overlaps). Rows are numbered from 1 in file order.
#[derive(Debug, Args)]
pub struct CheckArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// An SRDF whose `<disable_collisions>` pairs are not checked (MoveIt's file).
    #[arg(long, value_name = "FILE")]
    pub srdf: Option<PathBuf>,
    /// An allowed-collision matrix written by `ikseed collide acm` (SRDF format); merged with
    /// `--srdf`.
    #[arg(long, value_name = "FILE")]
    pub acm: Option<PathBuf>,
    /// Environment objects (TOML: `[[object]]` with name, shape, size or radius and length or
    /// file, xyz, rpy or quat; poses in the robot's root frame).
    #[arg(long, value_name = "FILE")]
    pub env: Option<PathBuf>,
    /// CSV of joint values: a header of variable names, one configuration per row.
    #[arg(long, value_name = "CSV")]
    pub joints: PathBuf,
    /// Count pairs closer than this (m) as colliding.
    #[arg(long, value_name = "M", default_value_t = 0.0, allow_negative_numbers = true)]
    pub margin: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Write the result to this file (atomically) instead of standard output.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// No progress bar and no notes on standard error.
    #[arg(long)]
    pub quiet: bool,
}

/// Generate the allowed-collision matrix of a robot.
///
/// Samples random configurations inside the joint limits (seeded, in parallel, the same result
/// on any number of threads) and disables, as MoveIt's Setup Assistant does: adjacent links,
/// pairs colliding in the default configuration (every variable 0, or mid-range where 0 is
/// outside its limits), pairs colliding in every sample ("Always") and pairs colliding in none
/// ("Never"). Writes an SRDF of `<disable_collisions>` elements with their reasons (MoveIt reads
/// it too) and prints a summary.
#[derive(Debug, Args)]
pub struct AcmArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// The SRDF file to write (atomically).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// The number of random configurations; more find rarer collisions.
    #[arg(long, value_name = "N", default_value_t = AcmOptions::default().samples)]
    pub samples: usize,
    /// The seed of the random configurations.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub rng_seed: u64,
    /// A pair colliding in at least this fraction of the samples is disabled as "Always" (MoveIt
    /// uses 0.95).
    #[arg(long, value_name = "F", default_value_t = 1.0, allow_negative_numbers = true)]
    pub always_fraction: f64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `ikseed collide`.
pub fn run(args: CollideArgs) -> Result<()> {
    match args.command {
        CollideCommand::Check(a) => run_check(a),
        CollideCommand::Acm(a) => run_acm(a),
    }
}

fn run_check(args: CheckArgs) -> Result<()> {
    let (model, loader) = args.robot.load()?;
    let mut acm = AllowedCollisionMatrix::new();
    for path in [&args.srdf, &args.acm].into_iter().flatten() {
        let (read, warnings) = AllowedCollisionMatrix::from_srdf_file_with(path, &model, args.robot.strict)?;
        for w in warnings {
            crate::out::note!("warning: {w}");
        }
        acm.merge(&read);
    }
    if args.srdf.is_none() && args.acm.is_none() && !args.quiet {
        crate::out::note!(
            "note: no --srdf or --acm: only adjacent links are skipped; `ikseed collide acm` makes a matrix once per robot"
        );
    }
    anyhow::ensure!(
        args.margin.is_finite() && args.margin >= 0.0,
        "--margin must be a distance of 0 m or more, got {}",
        args.margin
    );
    let env = match &args.env {
        Some(p) => Environment::from_toml_file(p)?,
        None => Environment::new(),
    };
    let checker = CollisionChecker::builder(model.clone())
        .mesh_loader(loader)
        .allowed(acm)
        .environment(env)
        .margin(args.margin)
        .build()
        .with_context(|| format!("cannot build the collision checker of {}", args.robot.robot.display()))?;
    let table = Table::read(&args.joints)?;
    let rows = check_rows(&checker, &table, !args.quiet)?;
    let text = match args.format {
        Format::Csv => rows_csv(&rows),
        Format::Text => rows_text(&rows),
    };
    match &args.out {
        Some(p) => write_atomic(p, text.as_bytes()),
        None => crate::out::print(&text),
    }
}

/// One checked row, with names resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct RowResult {
    /// The row number (from 1).
    pub row: usize,
    /// Whether anything collides.
    pub collision: bool,
    /// The minimum distance (m), or `None` when no pair is checked.
    pub min_distance: Option<f64>,
    /// The pair with the minimum distance.
    pub closest: Option<(String, String)>,
    /// The colliding pairs.
    pub pairs: Vec<(String, String)>,
}

/// Checks every row of a joints table.
pub fn check_rows(checker: &CollisionChecker, table: &Table, progress: bool) -> Result<Vec<RowResult>> {
    let model = checker.model();
    let vars = table.variables(model)?;
    let bar = if progress && table.rows.len() >= 1000 {
        ProgressBar::new(table.rows.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} collide check [{bar:40}] {pos}/{len} rows, {elapsed} (eta {eta})")
            .expect("a valid progress template")
            .progress_chars("=> "),
    );
    let name = |p: &BodyPair| (checker.body_name(p.first).to_string(), checker.body_name(p.second).to_string());
    let mut ws = checker.workspace();
    let mut q = model.zero_configuration();
    let mut out = Vec::with_capacity(table.rows.len());
    for (i, (row, &line)) in table.rows.iter().zip(&table.lines).enumerate() {
        for (v, &x) in vars.iter().zip(row) {
            q[v.index()] = x;
        }
        let at = || format!("{}: line {line}", table.path.display());
        let pairs: Vec<(String, String)> =
            checker.colliding_pairs(&q, &mut ws).with_context(at)?.iter().map(name).collect();
        let closest = checker.min_distance(&q, &mut ws).with_context(at)?;
        out.push(RowResult {
            row: i + 1,
            collision: !pairs.is_empty(),
            min_distance: closest.map(|c| c.distance),
            closest: closest.map(|c| name(&c.pair)),
            pairs,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

fn cells(r: &RowResult) -> [String; 6] {
    let (a, b) = r.closest.clone().unwrap_or_default();
    [
        r.row.to_string(),
        u8::from(r.collision).to_string(),
        r.min_distance.map(num).unwrap_or_default(),
        a,
        b,
        r.pairs.iter().map(|(a, b)| format!("{a}:{b}")).collect::<Vec<_>>().join(";"),
    ]
}

const COLUMNS: [&str; 6] = ["row", "collision", "min_distance", "closest_first", "closest_second", "pairs"];

/// The CSV form of the results.
pub fn rows_csv(rows: &[RowResult]) -> String {
    let mut s = COLUMNS.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&cells(r).join(","));
        s.push('\n');
    }
    s
}

/// The aligned-text form of the results (distances in millimetres with 3 decimals).
pub fn rows_text(rows: &[RowResult]) -> String {
    let body: Vec<[String; 6]> = rows
        .iter()
        .map(|r| {
            let mut c = cells(r);
            c[1] = if r.collision { "yes".into() } else { "no".into() };
            c[2] = r.min_distance.map(|d| format!("{:.3} mm", d * 1000.0)).unwrap_or_else(|| "-".into());
            if c[5].is_empty() {
                c[5] = "-".into();
            }
            c
        })
        .collect();
    let mut width = COLUMNS.map(str::len);
    for c in &body {
        for (w, x) in width.iter_mut().zip(c) {
            *w = (*w).max(x.chars().count());
        }
    }
    let mut s = String::new();
    let line = |s: &mut String, c: &[String]| {
        let parts: Vec<String> = c.iter().zip(width).map(|(x, w)| format!("{x:<w$}")).collect();
        let _ = writeln!(s, "{}", parts.join("  ").trim_end());
    };
    line(&mut s, &COLUMNS.map(String::from));
    for c in &body {
        line(&mut s, c);
    }
    s
}

fn run_acm(args: AcmArgs) -> Result<()> {
    if args.samples == 0 {
        bail!("--samples must be at least 1");
    }
    let (model, loader) = args.robot.load()?;
    let checker = CollisionChecker::builder(model.clone())
        .mesh_loader(loader)
        .build()
        .with_context(|| format!("cannot build the collision checker of {}", args.robot.robot.display()))?;
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(args.samples as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} collide acm [{bar:40}] {pos}/{len} samples, {elapsed} (eta {eta})")
            .expect("a valid progress template")
            .progress_chars("=> "),
    );
    anyhow::ensure!(
        args.always_fraction > 0.0 && args.always_fraction <= 1.0,
        "--always-fraction must be in (0, 1], got {}",
        args.always_fraction
    );
    anyhow::ensure!(
        (1..=100_000_000).contains(&args.samples),
        "--samples must be from 1 to 100000000, got {}",
        args.samples
    );
    let options = AcmOptions {
        samples: args.samples,
        seed: args.rng_seed,
        always_fraction: args.always_fraction,
        default_configuration: None,
    };
    let generated = generate_acm(&checker, &options, &|n| bar.inc(n as u64))?;
    bar.finish_and_clear();
    generated.matrix.write_srdf(&args.out, model.name())?;
    let checked = generated.pairs.iter().filter(|p| p.reason.is_none()).count();
    crate::out::print(&format!(
        "{}: {} pairs disabled ({} adjacent, {} default, {} always, {} never), {} pairs checked, from {} samples (seed {})\n",
        args.out.display(),
        generated.matrix.allowed_pairs().count(),
        generated.count(&Reason::Adjacent),
        generated.count(&Reason::Default),
        generated.count(&Reason::Always),
        generated.count(&Reason::Never),
        checked,
        generated.samples,
        args.rng_seed,
    ))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn seednoid() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots/seednoid/seednoid.urdf")
    }

    fn robot() -> RobotArgs {
        RobotArgs { robot: seednoid(), virtual_base: VirtualBaseArg::None, strict: false, mesh_paths: vec![] }
    }

    fn check_args(dir: &Path, acm: Option<PathBuf>, env: Option<PathBuf>, format: Format) -> CheckArgs {
        CheckArgs {
            robot: robot(),
            srdf: None,
            acm,
            env,
            joints: dir.join("joints.csv"),
            margin: 0.0,
            format,
            out: Some(dir.join("out.txt")),
            quiet: true,
        }
    }

    #[test]
    fn acm_then_check_reports_rows_pairs_and_distances() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let acm = d.join("seednoid.acm.srdf");
        run_acm(AcmArgs {
            robot: robot(),
            out: acm.clone(),
            samples: 3000,
            rng_seed: 5,
            always_fraction: 1.0,
            quiet: true,
        })
        .unwrap();
        let text = std::fs::read_to_string(&acm).unwrap();
        assert!(text.contains("reason=\"Adjacent\"") && text.contains("reason=\"Never\""), "{text}");
        // Zero pose, right arm folded into the torso (degrees -30, 90, -110), the right hand in a
        // table placed around it.
        std::fs::write(
            d.join("joints.csv"),
            "r_shoulder_p_joint,r_shoulder_y_joint,r_elbow_joint\n0,0,0\n-0.5235987755982988,1.5707,-1.9198621771937625\n",
        )
        .unwrap();
        std::fs::write(
            d.join("env.toml"),
            "[[object]]\nname = \"table\"\nshape = \"box\"\nsize = [0.3, 0.12, 0.04]\nxyz = [-0.01815, -0.184, 0.773]\n",
        )
        .unwrap();
        run_check(check_args(d, Some(acm.clone()), Some(d.join("env.toml")), Format::Csv)).unwrap();
        let out = std::fs::read_to_string(d.join("out.txt")).unwrap();
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines[0], "row,collision,min_distance,closest_first,closest_second,pairs");
        assert_eq!(lines.len(), 3, "{out}");
        let row1: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(&row1[..2], ["1", "1"], "{out}");
        assert!(row1[5].contains("r_hand_link:table"), "{out}");
        let row2: Vec<&str> = lines[2].split(',').collect();
        assert_eq!((row2[1], row2[2]), ("1", "0.0"));
        assert!(row2[5].split(';').any(|p| p == "body_link:r_forearm_link"), "{out}");
        // Without the table the zero pose is free; its closest pair is a thumb and index finger.
        run_check(check_args(d, Some(acm), None, Format::Text)).unwrap();
        let out = std::fs::read_to_string(d.join("out.txt")).unwrap();
        let row1 = out.lines().nth(1).unwrap();
        assert!(row1.starts_with("1    no ") && row1.contains("1.979 mm") && row1.ends_with('-'), "{out}");
    }

    #[test]
    fn bad_inputs_name_their_file() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("joints.csv"), "r_elbow_joint,r_tentacle\n0,0\n").unwrap();
        let e = format!("{:#}", run_check(check_args(d, None, None, Format::Csv)).unwrap_err());
        assert!(e.contains("joints.csv") && e.contains("'r_tentacle'"), "{e}");
        std::fs::write(d.join("joints.csv"), "r_elbow_joint\nnan\n").unwrap();
        let e = format!("{:#}", run_check(check_args(d, None, None, Format::Csv)).unwrap_err());
        assert!(e.contains("joints.csv: line 2") && e.contains("'r_elbow_joint' is NaN"), "{e}");
        std::fs::write(
            d.join("bad.srdf"),
            "<robot name=\"seednoid\">\n<disable_collisions link1=\"body_link\" link2=\"x\"/>\n</robot>",
        )
        .unwrap();
        let mut strict = check_args(d, Some(d.join("bad.srdf")), None, Format::Csv);
        strict.robot.strict = true;
        let e = format!("{:#}", run_check(strict).unwrap_err());
        assert!(e.contains("bad.srdf:2:1") && e.contains("no link 'x'"), "{e}");
        // Without --strict the entry is skipped with a warning (as MoveIt skips it).
        std::fs::write(d.join("joints.csv"), "r_elbow_joint\n0\n").unwrap();
        run_check(check_args(d, Some(d.join("bad.srdf")), None, Format::Csv)).unwrap();
        std::fs::write(d.join("env.toml"), "[[object]]\nname = \"t\"\nshape = \"cone\"\n").unwrap();
        let e = format!("{:#}", run_check(check_args(d, None, Some(d.join("env.toml")), Format::Csv)).unwrap_err());
        assert!(e.contains("env.toml") && e.contains("unknown shape 'cone'"), "{e}");
        let e = run_acm(AcmArgs {
            robot: robot(),
            out: d.join("a.srdf"),
            samples: 0,
            rng_seed: 0,
            always_fraction: 1.0,
            quiet: true,
        })
        .unwrap_err();
        assert!(e.to_string().contains("--samples"), "{e}");
        let e = run_acm(AcmArgs {
            robot: robot(),
            out: d.join("a.srdf"),
            samples: 10,
            rng_seed: 0,
            always_fraction: 0.0,
            quiet: true,
        })
        .unwrap_err();
        assert!(e.to_string().contains("--always-fraction"), "{e}");
        std::fs::write(d.join("joints.csv"), "r_elbow_joint\n0\n").unwrap();
        let mut args = check_args(d, None, None, Format::Csv);
        args.margin = f64::NAN;
        let e = format!("{:#}", run_check(args).unwrap_err());
        assert!(e.contains("--margin"), "{e}");
    }

    #[test]
    fn text_output_is_aligned() {
        let rows = vec![
            RowResult {
                row: 1,
                collision: false,
                min_distance: Some(0.0123456),
                closest: Some(("a".into(), "bb".into())),
                pairs: vec![],
            },
            RowResult {
                row: 10,
                collision: true,
                min_distance: Some(0.0),
                closest: Some(("long_link".into(), "c".into())),
                pairs: vec![("long_link".into(), "c".into()), ("d".into(), "e".into())],
            },
        ];
        let t = rows_text(&rows);
        let lines: Vec<&str> = t.lines().collect();
        let col = |l: &str| l.find("min_distance").or_else(|| l.find("12.346 mm")).or_else(|| l.find("0.000 mm"));
        assert_eq!(col(lines[0]), col(lines[1]));
        assert_eq!(col(lines[1]), col(lines[2]));
        assert!(lines[2].ends_with("long_link:c;d:e"));
        assert_eq!(rows_csv(&rows).lines().nth(2), Some("10,1,0.0,long_link,c,long_link:c;d:e"));
    }
}
