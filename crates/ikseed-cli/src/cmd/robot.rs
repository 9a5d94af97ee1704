//! `ikseed robot inspect`: a URDF's chains, arms and spherical wrists, and a draft arms file.

use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use ikseed::kinematics::JointKind;
use ikseed::reach::inspect::{ArmReport, JointInfo, RobotReport, TrunkReport, WristSearch};
use ikseed::reach::{Arm, ArmsFile, CompletionKind, inspect};

use crate::io::{VirtualBaseArg, load_robot, write_atomic};
use crate::out::note;

/// Robot descriptions: inspect a URDF.
#[derive(Debug, Args)]
pub struct RobotArgs {
    #[command(subcommand)]
    pub command: RobotCommand,
}

/// The `robot` subcommands.
#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// List a URDF's chains, find its arms and their spherical wrists, and draft its arms file.
    Inspect(InspectArgs),
}

/// Inspects a URDF, in the spirit of MoveIt's Setup Assistant.
///
/// Prints the chains from the base link to every leaf link (with their movable joints), the
/// arms (chains of at least 5 movable joints and 0.2 m with no such chain below them; legs are
/// told apart by their names), each arm's spherical-wrist search (the last three joints whose
/// axes meet in one point, or how far they miss), the arm description it proposes (lower-arm,
/// wrist-centre, hand and grasp links, sampled, wrist and held joints, continuous joints) and
/// the trunk (a mobile base, a lifter, the waist). With `--write-arms FILE` it writes the draft
/// arms file, which `ikseed map build --robot URDF --arms FILE --arm NAME` accepts as it is;
/// arms it would refuse (no spherical wrist, no link at the wrist centre) are left in the file
/// as comments that say why. Exits with status 1 when the URDF has no arm.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The robot's URDF.
    #[arg(value_name = "URDF")]
    pub robot: PathBuf,
    /// List the chains from this link, and make it every arm's base link (the frame of the maps:
    /// the movable joints between it and an arm's wrist are the ones a map samples). Default:
    /// the root link for the chains, and for each arm the link where it branches off the trunk.
    #[arg(long, value_name = "LINK")]
    pub base: Option<String>,
    /// Add a virtual mobile base in front of the URDF's root link (as for `ikseed map build`).
    #[arg(long, value_enum, default_value_t = VirtualBaseArg::None)]
    pub virtual_base: VirtualBaseArg,
    /// Write the draft arms file here (atomically), its `robot` the URDF's path relative to the
    /// file's folder. Nothing is written when no arm is usable as it is.
    #[arg(long, value_name = "FILE")]
    pub write_arms: Option<PathBuf>,
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning.
    #[arg(long)]
    pub strict: bool,
}

/// Runs `ikseed robot`.
pub fn run(args: RobotArgs) -> Result<()> {
    match args.command {
        RobotCommand::Inspect(a) => inspect_robot(&a),
    }
}

fn inspect_robot(a: &InspectArgs) -> Result<()> {
    let model = load_robot(&a.robot, a.virtual_base, a.strict)?;
    let report = inspect(&model, a.base.as_deref()).with_context(|| {
        format!("--base '{}' is not a link of {}", a.base.as_deref().unwrap_or_default(), a.robot.display())
    })?;
    crate::out::print(&render(&report, &a.robot))?;
    if report.arms.is_empty() {
        let why = report.notes.iter().find(|n| n.starts_with("no arm")).cloned().unwrap_or_else(|| "no arm".into());
        bail!("{}: {why}", a.robot.display());
    }
    let Some(file) = &a.write_arms else { return Ok(()) };
    let usable: Vec<&ArmReport> = report.usable_arms().collect();
    if usable.is_empty() {
        let reasons: Vec<String> = report.arms.iter().map(|arm| format!("'{}': {}", arm.name, why_not(arm))).collect();
        bail!(
            "--write-arms {}: nothing written: no arm of {} is usable as it is ({})",
            file.display(),
            a.robot.display(),
            reasons.join("; ")
        );
    }
    let robot = robot_field(file, &a.robot)?;
    write_atomic(file, report.draft_arms_toml(Some(&robot)).as_bytes())
        .with_context(|| format!("--write-arms {}", file.display()))?;
    // Read it back as `ikseed map build` does: every arm in it must fit.
    let back = ArmsFile::read(file)?;
    back.check_robot(&a.robot)?;
    for d in &back.arms {
        Arm::new(&model, d)
            .with_context(|| format!("{}: the drafted arm '{}' does not fit", file.display(), d.name))?;
    }
    let vb = match a.virtual_base {
        VirtualBaseArg::None => String::new(),
        v => format!(" --virtual-base {}", v.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()),
    };
    let names: Vec<&str> = usable.iter().map(|arm| arm.name.as_str()).collect();
    note!(
        "wrote {} (arms: {}); build a map with: ikseed map build --robot {} --arms {} --arm {}{vb} --out {}.ikmap",
        file.display(),
        names.join(", "),
        a.robot.display(),
        file.display(),
        names[0],
        names[0]
    );
    Ok(())
}

/// Why an arm is not usable as it is.
fn why_not(arm: &ArmReport) -> String {
    match (&arm.wrist, &arm.proposal) {
        (_, Some(p)) => p.problem.clone().unwrap_or_else(|| "usable".into()),
        (WristSearch::NotSpherical(n), None) => format!("no spherical wrist: {}", n.reason),
        (WristSearch::Spherical(_), None) => "no description could be proposed".into(),
    }
}

/// The `robot` value of an arms file at `arms_file` for the URDF at `urdf`: its path relative to
/// the file's folder (created if need be), or absolute when they share nothing below the root.
fn robot_field(arms_file: &Path, urdf: &Path) -> Result<String> {
    let urdf_abs = std::fs::canonicalize(urdf).with_context(|| format!("cannot resolve {}", urdf.display()))?;
    let dir = arms_file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("--write-arms: cannot create {}", dir.display()))?;
    let dir_abs = std::fs::canonicalize(dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let rel = relative_path(&dir_abs, &urdf_abs);
    rel.to_str().map(str::to_string).ok_or_else(|| anyhow!("the path {} is not valid UTF-8", rel.display()))
}

/// `to` relative to the folder `from` (both absolute), or `to` itself when they share only the
/// root.
fn relative_path(from: &Path, to: &Path) -> PathBuf {
    let a: Vec<Component<'_>> = from.components().collect();
    let b: Vec<Component<'_>> = to.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common <= 1 {
        return to.to_path_buf();
    }
    let mut p = PathBuf::new();
    for _ in common..a.len() {
        p.push("..");
    }
    for c in &b[common..] {
        p.push(c);
    }
    p
}

/// "1 thing", "2 things".
fn count(n: usize, what: &str) -> String {
    if n == 1 { format!("1 {what}") } else { format!("{n} {what}s") }
}

fn kind_name(j: &JointInfo) -> &'static str {
    match j.kind {
        JointKind::Revolute if j.continuous => "revolute, no limits",
        kind => kind.urdf_name(),
    }
}

fn limits(j: &JointInfo) -> String {
    if j.lower.is_finite() && j.upper.is_finite() {
        let unit = if j.kind == JointKind::Prismatic { "m" } else { "rad" };
        format!("[{:.4}, {:.4}] {unit}", j.lower, j.upper)
    } else {
        "no limits".to_string()
    }
}

/// A list of names, the first `max` of them and how many more.
fn some_of(names: &[String], max: usize) -> String {
    if names.len() <= max {
        names.join(", ")
    } else {
        format!("{} and {} more", names[..max].join(", "), names.len() - max)
    }
}

fn joint_table(out: &mut String, joints: &[JointInfo], indent: &str) {
    let width = joints.iter().map(|j| j.name.len()).max().unwrap_or(0);
    for j in joints {
        let mut extra = String::new();
        if let Some(m) = &j.mimic {
            let _ = write!(extra, ", mimics {m}");
        }
        if j.is_virtual {
            extra.push_str(", virtual (added at loading)");
        }
        let _ = writeln!(out, "{indent}{:width$}  {:<20} {}{extra}", j.name, kind_name(j), limits(j));
    }
}

/// The human-readable report.
fn render(r: &RobotReport, urdf: &Path) -> String {
    let mut s = String::new();
    let o = &mut s;
    let _ =
        writeln!(o, "robot '{}' ({}): {} links, {} movable joints", r.robot, urdf.display(), r.links, r.movable_joints);
    let leaves: usize = r.chains.iter().map(|c| c.leaves.len()).sum::<usize>() + r.chains_left_out;
    let _ = writeln!(
        o,
        "\nchains from '{}' to its {leaves} leaf links, with their movable joints (leaves whose chains have the same \
         movable joints together):",
        r.start
    );
    for (i, c) in r.chains.iter().enumerate() {
        // The longest start shared with one of the chains just above is named, not repeated.
        let shared = r.chains[i.saturating_sub(8)..i]
            .iter()
            .map(|e| (e.joints.iter().zip(&c.joints).take_while(|(a, b)| a == b).count(), e))
            .max_by_key(|(n, _)| *n)
            .filter(|(n, _)| *n >= 3);
        let joints = match shared {
            _ if c.joints.is_empty() => "none".to_string(),
            Some((n, e)) if n == c.joints.len() => {
                format!("the first {n} of the chain to {}", e.leaves[0])
            }
            Some((n, e)) => format!("the first {n} of the chain to {}, then {}", e.leaves[0], c.joints[n..].join(", ")),
            None => c.joints.join(", "),
        };
        let _ =
            writeln!(o, "  to {}:\n      {}: {joints}", some_of(&c.leaves, 3), count(c.joints.len(), "movable joint"));
    }
    if r.chains_left_out > 0 {
        let _ = writeln!(o, "  ({} more leaves not listed)", r.chains_left_out);
    }

    let summary: Vec<String> = r
        .arms
        .iter()
        .map(|a| format!("{} ({})", a.name, if a.is_usable() { "usable as it is" } else { "not usable as it is" }))
        .collect();
    let _ = writeln!(
        o,
        "\narms found: {}{}",
        r.arms.len(),
        if summary.is_empty() { String::new() } else { format!(": {}", summary.join(", ")) }
    );
    for arm in &r.arms {
        render_arm(o, arm, r.base_given);
    }
    for l in &r.other_limbs {
        let _ = writeln!(
            o,
            "\nnot an arm: the chain from '{}' to '{}' ({} movable: {}): {}",
            l.start_link,
            l.end_link,
            l.joints.len(),
            l.joints.join(", "),
            l.why
        );
    }
    if let Some(t) = r.trunk.as_ref().filter(|t| !t.joints.is_empty()) {
        render_trunk(o, t);
    }
    for n in &r.notes {
        let _ = writeln!(o, "\nnote: {n}");
    }
    s
}

fn render_arm(o: &mut String, arm: &ArmReport, base_given: bool) {
    let _ = writeln!(o, "\narm '{}' (named from {})", arm.name, arm.named_from);
    if base_given {
        let _ = writeln!(o, "  base link '{}' (given with --base), ends at '{}'", arm.base_link, arm.end_link);
    } else {
        let _ = writeln!(o, "  branches off at '{}', ends at '{}'", arm.base_link, arm.end_link);
    }
    let _ = writeln!(o, "  movable joints from '{}':", arm.base_link);
    joint_table(o, &arm.joints, "    ");
    match &arm.wrist {
        WristSearch::Spherical(w) => {
            let c = w.centre;
            let _ = writeln!(
                o,
                "  spherical wrist: the axes of {} meet (largest miss {:.3e} m) at ({:.6}, {:.6}, {:.6}) m in '{}'",
                w.free.join(", "),
                w.miss,
                c.x,
                c.y,
                c.z,
                w.lower_arm_link
            );
            if !w.held.is_empty() {
                let held: Vec<String> = w.held.iter().map(|(j, v)| format!("{j} at {v}")).collect();
                let _ =
                    writeln!(o, "    more wrist axes pass through it; held (the smallest ranges): {}", held.join(", "));
            }
            if !w.after.is_empty() {
                let _ = writeln!(o, "    after the wrist (a gripper's, not part of the arm): {}", w.after.join(", "));
            }
            match &w.centre_link {
                Some(l) => {
                    let _ = writeln!(o, "    the origin of '{l}' is there");
                }
                None => {
                    let _ = writeln!(o, "    no link has its origin there");
                }
            }
        }
        WristSearch::NotSpherical(n) => {
            let _ = writeln!(o, "  no spherical wrist: {}", n.reason);
            if !n.closest.is_empty() {
                let pairs: Vec<String> = n.closest.iter().map(|(a, b, d)| format!("{a} / {b} {d:.3e} m")).collect();
                let _ = writeln!(o, "    closest approach of the axis lines: {}", pairs.join(", "));
            }
            let _ = writeln!(
                o,
                "  proposed as a pose map (completion = \"pose-map\"): every joint sampled, each sample near a target completed by a local IK"
            );
        }
    }
    let Some(p) = &arm.proposal else { return };
    match &p.problem {
        None => {
            let _ = writeln!(o, "  proposal (usable as it is by `ikseed map build`):");
        }
        Some(problem) => {
            let _ = writeln!(o, "  proposal (NOT usable as it is, left out of the draft as a comment): {problem}");
        }
    }
    let d = &p.description;
    let field = |o: &mut String, k: &str, v: &str| {
        let _ = writeln!(o, "    {k:<18} {v}");
    };
    let pose_map = d.completion == CompletionKind::PoseMap;
    if pose_map {
        field(o, "completion", "pose-map");
    }
    field(o, "base_link", &d.base_link);
    if !pose_map {
        field(o, "lower_arm_link", &d.lower_arm_link);
        field(o, "wrist_center_link", &d.wrist_center_link);
    }
    field(o, "hand_link", &d.hand_link);
    let grasp = match (&d.grasp_link, p.grasp_candidates.get(1..)) {
        (None, _) => "none (no link fixed to the hand is named like grasp, tcp, tool, eef or gripper)".to_string(),
        (Some(g), Some(rest)) if !rest.is_empty() => format!("{g} (also fixed to the hand: {})", some_of(rest, 4)),
        (Some(g), _) => g.clone(),
    };
    field(o, "grasp_link", &grasp);
    let step = if pose_map { "a pose map's default 30 deg step" } else { "the default 2 deg / 10 mm step" };
    let samples = p.map_samples.map(|n| format!(" ({n} map samples at {step})")).unwrap_or_default();
    field(o, "arm_joints", &format!("{}{samples}", d.arm_joints.join(", ")));
    if !pose_map {
        field(o, "wrist_joints", &d.wrist_joints.join(", "));
        let held: Vec<String> = d.held_wrist_joints.iter().map(|(j, v)| format!("{j} = {v:?}")).collect();
        field(o, "held_wrist_joints", &if held.is_empty() { "none".to_string() } else { held.join(", ") });
    }
    let continuous = arm.continuous_joints();
    field(o, "continuous joints", &if continuous.is_empty() { "none".to_string() } else { continuous.join(", ") });
    if let Some(fix) = &p.urdf_fix {
        let _ = writeln!(o, "  add this to the URDF (a link at the wrist centre), then inspect again:");
        for line in fix.lines() {
            let _ = writeln!(o, "    {line}");
        }
    }
}

fn render_trunk(o: &mut String, t: &TrunkReport) {
    let _ = writeln!(o, "\ntrunk (the root to '{}'): {}", t.base_link, count(t.joints.len(), "movable joint"));
    joint_table(o, &t.joints, "    ");
    if let Some(vb) = &t.virtual_base {
        let roles: Vec<String> = [("x", &vb.x), ("y", &vb.y), ("z", &vb.z), ("theta", &vb.theta)]
            .iter()
            .filter_map(|(r, j)| j.as_ref().map(|j| format!("{r} {j}")))
            .collect();
        let added = if vb.added { " (added at loading, not in the URDF)" } else { "" };
        let _ = writeln!(o, "  virtual base   {}{added}", roles.join(", "));
    }
    if let Some(l) = &t.lifter {
        let _ = writeln!(
            o,
            "  lifter         ankle {}, knee {}, from '{}' to '{}' (a parallelogram, verified)",
            l.ankle, l.knee, l.base_link, l.top_link
        );
    }
    let waist = if t.waist.is_empty() { "none".to_string() } else { t.waist.join(", ") };
    let _ = writeln!(o, "  waist          {waist}");
    if !t.mimics.is_empty() {
        let _ = writeln!(o, "  mimic joints   {}", t.mimics.join(", "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        let rel = |a: &str, b: &str| relative_path(Path::new(a), Path::new(b)).display().to_string();
        assert_eq!(rel("/w/data/robots/x", "/w/data/robots/x/x.urdf"), "x.urdf");
        assert_eq!(rel("/w/out", "/w/data/robots/x/x.urdf"), "../data/robots/x/x.urdf");
        assert_eq!(rel("/tmp/a/b", "/w/x.urdf"), "/w/x.urdf");
    }
}
