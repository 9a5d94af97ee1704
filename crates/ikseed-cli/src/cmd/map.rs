//! `ikseed map build | info | query`: reachability maps of one arm.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use ikseed::kinematics::Model;
use ikseed::kinematics::math::pose_from_xyz_quat;
use ikseed::reach::{
    Arm, ArmDescription, ArmInitialGuessProvider, ArmJointKind, ArmStates, ArmsFile, BuildOptions, MapBuilder,
    ProviderWorkspace, ReachabilityMap,
};
use indicatif::{ProgressBar, ProgressStyle};

use crate::io::{VirtualBaseArg, load_robot, num, write_atomic};

/// Reachability maps: build one for an arm, describe a map file, list the candidates for a hand
/// pose.
#[derive(Debug, Args)]
pub struct MapArgs {
    #[command(subcommand)]
    pub command: MapCommand,
}

/// The `map` subcommands.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Sample an arm's joints on a grid (the non-wrist joints; a pose-map arm's every joint) and
    /// write its reachability map.
    Build(BuildArgs),
    /// Describe a map file: sizes, counts, bytes per sample, bounds, grid, robot fingerprint.
    Info(InfoArgs),
    /// List the arm states the map offers for a hand pose, as CSV (one column per arm joint).
    Query(QueryArgs),
}

/// Builds the reachability map of one arm.
///
/// The arm is named in an arms TOML file (for the bundled Seednoid: `right` or `left`, from the
/// `arms.toml` next to its URDF), or `--arm` is the path of an arms TOML itself. The map holds
/// every grid sample of the arm's `arm_joints`, binned by its wrist centre in the arm-base frame;
/// it is written atomically.
#[derive(Debug, Args)]
pub struct BuildArgs {
    /// The robot's URDF.
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// The arm: a name from the arms file, or the path of an arms TOML file (with one arm, or
    /// with `--arm-name`).
    #[arg(long, value_name = "NAME|CONFIG")]
    pub arm: String,
    /// The arms TOML file when `--arm` is a name (default: `arms.toml` next to the URDF).
    #[arg(long, value_name = "FILE")]
    pub arms: Option<PathBuf>,
    /// Which arm of the TOML file `--arm` points to, when it describes several.
    #[arg(long, value_name = "NAME")]
    pub arm_name: Option<String>,
    /// The grid step of revolute joints, in degrees (default 2; a pose-map arm's 30). Each joint
    /// gets floor(range / step + 1e-9) + 1 points, both limits included, evenly spaced.
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub step_deg: Option<f64>,
    /// The grid step of prismatic arm joints, in millimetres.
    #[arg(long, value_name = "MM", default_value_t = 10.0, allow_negative_numbers = true)]
    pub step_mm: f64,
    /// The edge of a voxel cell, in metres.
    #[arg(long, value_name = "M", default_value_t = 0.05, allow_negative_numbers = true)]
    pub cell: f64,
    /// Sub-cells per axis in each cell (1 to 16): the stored samples are grouped by sub-cell.
    /// Queries read only the cells' head tables, so finer sub-cells just make the file larger.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub subdivisions: u32,
    /// The memory of one fill pass's sample buffer, in GiB (4 bytes per sample; 8 for maps of
    /// more than about 8e9 samples); larger maps take several passes. It also bounds the table
    /// of per-cell counts (8 bytes per cell of the box around the wrist centres): cells too small
    /// for it are refused.
    #[arg(long, value_name = "GIB", default_value_t = 4.0, allow_negative_numbers = true)]
    pub memory_gib: f64,
    /// Worker threads (default: all cores). The file is byte-identical for any number.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Add a virtual mobile base in front of the URDF's root link (as for `ikseed fk`).
    #[arg(long, value_enum, default_value_t = VirtualBaseArg::None)]
    pub virtual_base: VirtualBaseArg,
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning.
    #[arg(long)]
    pub strict: bool,
    /// The map file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// Describes a map file.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The map file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Also read every cell block and check its checksum and encoding.
    #[arg(long)]
    pub verify: bool,
}

/// Lists the arm states for a pose of the arm's hand link in its arm-base frame (Seednoid:
/// `r_hand_link` / `l_hand_link` in `body_link`).
///
/// The map embeds its arm description and the robot model's fingerprint; `--robot` must be the
/// URDF (and `--virtual-base` option) it was built from. Output: CSV with one column per arm
/// joint, named by its URDF joint name (the sampled joints, then every wrist joint, the held one
/// included), one candidate per row, printed so that every number reads back to the same bits.
#[derive(Clone, Debug, Args)]
pub struct QueryArgs {
    /// The map file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// The robot's URDF the map was built from.
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// The pose `x,y,z,qx,qy,qz,qw` (metres, quaternion) of the hand link in the arm-base frame.
    #[arg(long, value_name = "X,Y,Z,QX,QY,QZ,QW", allow_hyphen_values = true)]
    pub pose: String,
    /// The pose is of the arm's grasp link instead of its hand link.
    #[arg(long)]
    pub grasp: bool,
    /// The radius around the wrist centre the pose demands, in metres (default 0.01; a pose map's:
    /// around the grasp point, default 0.05).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// A pose map's angle, in degrees: samples whose hand orientation is farther from the pose's
    /// are not completed (default 30; an error for a spherical-wrist map).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub angle_deg: Option<f64>,
    /// Add a virtual mobile base in front of the URDF's root link (as when building).
    #[arg(long, value_enum, default_value_t = VirtualBaseArg::None)]
    pub virtual_base: VirtualBaseArg,
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning.
    #[arg(long)]
    pub strict: bool,
    /// Write the CSV to this file (atomically) instead of standard output.
    #[arg(long, value_name = "CSV")]
    pub out: Option<PathBuf>,
}

/// Runs `ikseed map`.
pub fn run(args: MapArgs) -> Result<()> {
    match args.command {
        MapCommand::Build(a) => build(a),
        MapCommand::Info(a) => crate::out::print(&info(&a.file, a.verify)?),
        MapCommand::Query(a) => {
            let text = query(&a)?;
            match &a.out {
                Some(p) => write_atomic(p, text.as_bytes()),
                None => crate::out::print(&text),
            }
        }
    }
}

/// The arm description `--arm` (with `--arms`, `--arm-name`) names for the robot at `robot`.
pub fn resolve_arm(robot: &Path, arm: &str, arms: Option<&Path>, arm_name: Option<&str>) -> Result<ArmDescription> {
    let as_file = Path::new(arm);
    if as_file.is_file() || arm.ends_with(".toml") {
        if arms.is_some() {
            bail!("--arms is for an arm given by name; --arm '{arm}' is already a file");
        }
        let file = ArmsFile::read(as_file)?;
        file.check_robot(robot)?;
        return match (arm_name, file.arms.as_slice()) {
            (Some(n), _) => Ok(file.arm(n)?.clone()),
            (None, [one]) => Ok(one.clone()),
            (None, many) => {
                let names: Vec<&str> = many.iter().map(|a| a.name.as_str()).collect();
                bail!("{arm} describes {} arms ({}): choose one with --arm-name", many.len(), names.join(", "))
            }
        };
    }
    if arm_name.is_some() {
        bail!("--arm-name is for --arm given as a TOML file; '{arm}' is an arm name");
    }
    let path = match arms {
        Some(p) => p.to_path_buf(),
        None => robot.parent().unwrap_or(Path::new("")).join("arms.toml"),
    };
    let file = ArmsFile::read(&path).with_context(|| {
        format!("--arm '{arm}' is a name, so the arms are read from {} (give --arms FILE)", path.display())
    })?;
    file.check_robot(robot)?;
    Ok(file.arm(arm)?.clone())
}

fn build(a: BuildArgs) -> Result<()> {
    if !(a.memory_gib.is_finite() && a.memory_gib > 0.0) {
        bail!("--memory-gib {} is not a positive size", a.memory_gib);
    }
    for (flag, v) in [("--step-deg", a.step_deg.unwrap_or(2.0)), ("--step-mm", a.step_mm), ("--cell", a.cell)] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{flag} must be a positive number, got {v}");
        }
    }
    let model = load_robot(&a.robot, a.virtual_base, a.strict)?;
    let desc = resolve_arm(&a.robot, &a.arm, a.arms.as_deref(), a.arm_name.as_deref())?;
    let arm = Arm::new(&model, &desc).with_context(|| {
        let file = match (&a.arms, Path::new(&a.arm).is_file()) {
            (_, true) => PathBuf::from(&a.arm),
            (Some(f), _) => f.clone(),
            (None, _) => a.robot.parent().unwrap_or(Path::new("")).join("arms.toml"),
        };
        format!("the arm '{}' of {} does not fit {}", desc.name, file.display(), a.robot.display())
    })?;
    let step_deg = a.step_deg.unwrap_or(arm.completion().kind().default_step_deg());
    let options = BuildOptions {
        step_rad: step_deg.to_radians(),
        step_m: a.step_mm / 1000.0,
        cell_size: a.cell,
        subdivisions: a.subdivisions,
        memory_budget: (a.memory_gib * (1u64 << 30) as f64) as u64,
    };
    let builder = MapBuilder::new(&arm, &options)?;
    crate::out::note!(
        "arm '{}' of '{}': {} samples ({}), {} m cells",
        arm.name(),
        model.name(),
        builder.num_samples(),
        builder.joints().iter().map(|j| format!("{} x{}", j.name, j.grid.count)).collect::<Vec<_>>().join(", "),
        a.cell
    );
    let bar = ProgressBar::new(builder.num_samples());
    bar.set_style(
        ProgressStyle::with_template("{msg:>14} [{bar:40}] {percent:>3}% {human_pos}/{human_len} samples, eta {eta}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let start = Instant::now();
    let run = || {
        builder.build(&a.out, &|p| {
            bar.set_message(p.stage.to_string());
            bar.set_position(p.done);
        })
    };
    let report = match a.threads {
        Some(_) => crate::cmd::rayon_pool(a.threads)?.install(run),
        None => run(),
    }?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    crate::out::note!(
        "wrote {}: {} samples in {} cells, {} bytes ({:.3} bytes/sample), {:.1} s ({:.1} M samples/s)",
        report.path.display(),
        report.samples,
        report.cells,
        report.file_len,
        report.file_len as f64 / report.samples as f64,
        secs,
        report.samples as f64 / secs / 1e6
    );
    Ok(())
}

/// The text of `ikseed map info`.
pub fn info(file: &Path, verify: bool) -> Result<String> {
    let map = ReachabilityMap::open(file)?;
    if verify {
        map.verify()?;
    }
    let h = map.header();
    let arm =
        ArmDescription::from_toml(&h.arm_toml).with_context(|| format!("{}: the arm description", file.display()))?;
    let mut o = String::new();
    let w = &mut o;
    let largest = map.cells().map(|c| c.samples).max().unwrap_or(0);
    let dir_len = h.data_offset - h.directory_offset;
    writeln!(w, "file           {}", file.display())?;
    writeln!(w, "format         version {}, varint-run cell blocks", h.version)?;
    writeln!(
        w,
        "size           {} bytes: header {}, directory {}, cell blocks {}",
        h.file_len,
        h.header_len,
        dir_len,
        h.file_len - h.data_offset
    )?;
    writeln!(w, "bytes/sample   {:.4}", h.file_len as f64 / h.samples as f64)?;
    writeln!(w, "robot          {} (model fingerprint {:016x})", h.robot, h.fingerprint)?;
    writeln!(
        w,
        "arm            {} (base {}, lower arm {}, hand {}{})",
        arm.name,
        arm.base_link,
        arm.lower_arm_link,
        arm.hand_link,
        arm.grasp_link.as_deref().map(|g| format!(", grasp {g}")).unwrap_or_default()
    )?;
    writeln!(w, "samples        {}", h.samples)?;
    writeln!(
        w,
        "cells used     {} (largest {} samples, mean {:.0})",
        h.cells,
        largest,
        h.samples as f64 / h.cells as f64
    )?;
    writeln!(w, "cell size      {} m, {} sub-cells per axis", num(h.cell_size), h.subdivisions)?;
    let (a, b) = (h.bounds_min, h.bounds_max);
    writeln!(
        w,
        "bounds         x [{:.4}, {:.4}] y [{:.4}, {:.4}] z [{:.4}, {:.4}] m (wrist centres in {})",
        a.x, b.x, a.y, b.y, a.z, b.z, arm.base_link
    )?;
    writeln!(w, "grid")?;
    for j in &h.joints {
        let (unit, scale) = match j.kind {
            ArmJointKind::Revolute => ("deg", 180.0 / std::f64::consts::PI),
            ArmJointKind::Prismatic => ("mm", 1000.0),
        };
        writeln!(
            w,
            "  {:<24} {:>5} points over [{}, {}], step {:.4} {unit}",
            j.name,
            j.grid.count,
            num(j.grid.lower),
            num(j.grid.upper),
            j.grid.step() * scale
        )?;
    }
    if verify {
        writeln!(w, "verified       every cell block's checksum and encoding")?;
    }
    Ok(o)
}

/// The CSV of `ikseed map query`.
pub fn query(a: &QueryArgs) -> Result<String> {
    let max = ikseed::scenario::MAX_RADIUS;
    if let Some(r) = a.radius
        && !(r.is_finite() && (0.0..=max).contains(&r))
    {
        bail!("--radius must be from 0 to {max} m, got {r}");
    }
    let model: Model = load_robot(&a.robot, a.virtual_base, a.strict)?;
    let map = ReachabilityMap::open(&a.file)?;
    let desc = ArmDescription::from_toml(&map.header().arm_toml)
        .with_context(|| format!("{}: the arm description", a.file.display()))?;
    let arm = Arm::new(&model, &desc)
        .with_context(|| format!("the arm of {} does not fit {}", a.file.display(), a.robot.display()))?;
    let mut provider = ArmInitialGuessProvider::new(arm, map)?;
    let radius = a.radius.unwrap_or(provider.arm().completion().kind().default_radius());
    if let Some(deg) = a.angle_deg {
        provider.set_pose_angle(deg.to_radians()).context("--angle-deg")?;
    }
    let values: Vec<f64> = a
        .pose
        .split(',')
        .enumerate()
        .map(|(i, s)| {
            s.trim().parse::<f64>().with_context(|| format!("--pose: value {} ('{}') is not a number", i + 1, s.trim()))
        })
        .collect::<Result<_>>()?;
    let Ok(v) = <[f64; 7]>::try_from(values.as_slice()) else {
        bail!("--pose needs 7 values x,y,z,qx,qy,qz,qw, got {}", values.len());
    };
    let pose = pose_from_xyz_quat(&v).context("--pose: the quaternion is zero or a value is not finite")?;
    let (mut ws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
    if a.grasp {
        provider.candidates_for_grasp(&pose, radius, &mut ws, &mut states)?;
    } else {
        provider.candidates(&pose, radius, &mut ws, &mut states)?;
    }
    let mut out = provider.arm().state_joint_names().collect::<Vec<_>>().join(",");
    out.push('\n');
    for s in states.iter() {
        out.push_str(&s.iter().map(|&x| num(x)).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    crate::out::note!("{} candidates from {} map samples within {radius} m", states.len(), ws.samples().len());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seednoid_dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots/seednoid")
    }

    #[test]
    fn build_info_and_query_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("right.map");
        let robot = seednoid_dir().join("seednoid.urdf");
        build(BuildArgs {
            robot: robot.clone(),
            arm: "right".into(),
            arms: None,
            arm_name: None,
            step_deg: Some(10.0),
            step_mm: 10.0,
            cell: 0.05,
            subdivisions: 3,
            memory_gib: 1.0,
            threads: Some(2),
            virtual_base: VirtualBaseArg::None,
            strict: false,
            out: out.clone(),
        })
        .unwrap();
        let text = info(&out, true).unwrap();
        for want in ["bytes/sample", "seednoid", "r_shoulder_p_joint", "r_elbow_joint", "cells used", "verified"] {
            assert!(text.contains(want), "{want} in\n{text}");
        }
        // The mid configuration's hand pose (wrist pitch 0), from `ikseed fk`'s machinery.
        let model = load_robot(&robot, VirtualBaseArg::None, false).unwrap();
        let q = model.mid_configuration();
        let hand = ikseed::kinematics::Chain::from_names(&model, "body_link", "r_hand_link").unwrap().fk(&q);
        let p = ikseed::kinematics::math::pose_to_xyz_quat(&hand);
        let args = QueryArgs {
            file: out.clone(),
            robot: robot.clone(),
            pose: p.iter().map(|x| num(*x)).collect::<Vec<_>>().join(","),
            grasp: false,
            radius: Some(0.05),
            angle_deg: None,
            virtual_base: VirtualBaseArg::None,
            strict: false,
            out: None,
        };
        let csv = query(&args).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), 8);
        assert_eq!(header[0], "r_shoulder_p_joint");
        assert_eq!(header[5], "r_wrist_p_joint");
        let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
        assert!(!rows.is_empty(), "the mid configuration is reachable");
        for r in &rows {
            assert_eq!(r.len(), 8);
            assert_eq!(r[5], 0.0);
        }
        // Bad poses and the wrong robot name what is wrong.
        for (pose, want) in [("1,2,3", "7 values"), ("1,2,3,0,0,0,x", "value 7"), ("0,0,0,0,0,0,0", "quaternion")] {
            let e = query(&QueryArgs { pose: pose.into(), ..args.clone() }).unwrap_err();
            assert!(format!("{e:#}").contains(want), "{pose}: {e:#}");
        }
        let panda = seednoid_dir().join("../panda/panda.urdf");
        let e = query(&QueryArgs { robot: panda, ..args.clone() }).unwrap_err();
        assert!(format!("{e:#}").contains("no link 'body_link'"), "{e:#}");
        // A radius that is negative, not a number or absurd is an error, not an empty answer.
        for radius in [-1.0, f64::NAN, f64::INFINITY, 1e20] {
            let e = query(&QueryArgs { radius: Some(radius), ..args.clone() }).unwrap_err();
            assert!(format!("{e:#}").contains("--radius"), "{radius}: {e:#}");
        }
    }

    #[test]
    fn arms_resolve_by_name_or_file() {
        let robot = seednoid_dir().join("seednoid.urdf");
        assert_eq!(resolve_arm(&robot, "left", None, None).unwrap().name, "left");
        let arms = seednoid_dir().join("arms.toml");
        let a = arms.to_str().unwrap();
        assert_eq!(resolve_arm(&robot, a, None, Some("right")).unwrap().name, "right");
        let e = resolve_arm(&robot, a, None, None).unwrap_err().to_string();
        assert!(e.contains("--arm-name") && e.contains("right, left"), "{e}");
        let e = format!("{:#}", resolve_arm(&robot, "middle", None, None).unwrap_err());
        assert!(e.contains("'middle'") && e.contains("arms.toml"), "{e}");
        let e =
            format!("{:#}", resolve_arm(&robot, "right", Some(Path::new("/nonexistent/arms.toml")), None).unwrap_err());
        assert!(e.contains("/nonexistent/arms.toml"), "{e}");
        // The arms file names its robot: another URDF is refused, a copy of it is not.
        let panda = seednoid_dir().join("../panda/panda.urdf");
        for arm in ["right", a] {
            let name = (arm == a).then_some("right");
            let e = format!(
                "{:#}",
                resolve_arm(&panda, arm, Some(arms.as_path()).filter(|_| arm == "right"), name).unwrap_err()
            );
            assert!(e.contains("arms.toml") && e.contains("seednoid.urdf") && e.contains("panda.urdf"), "{e}");
        }
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join("my-seednoid.urdf");
        std::fs::copy(&robot, &copy).unwrap();
        assert_eq!(resolve_arm(&copy, "right", Some(arms.as_path()), None).unwrap().name, "right");
    }
}
