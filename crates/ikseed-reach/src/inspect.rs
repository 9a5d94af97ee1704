//! Robot inspection, in the spirit of MoveIt's Setup Assistant: find a robot's arms in its URDF
//! and propose the arms file (`arms.toml`) that describes them.
//!
//! [`inspect`] reads a [`Model`] and reports:
//!
//! - the **chains** from a base link (the root unless one is given) to every leaf link, with
//!   their movable joints (leaves with the same movable joints are listed together);
//! - the **arms**: the tree is cut into *segments* at its branching links (a link with two or
//!   more children below which something moves); a segment with at least [`MIN_ARM_JOINTS`]
//!   independent movable joints spanning at least [`MIN_ARM_SPAN`] is a *limb*, and a limb with
//!   no limb below it is an arm (a trunk has the arms below it; a finger is too short to be a
//!   limb; a limb whose names say leg, foot, knee or ankle is a leg, reported apart). An arm
//!   runs from the link where it branches off the trunk (its `base_link`) to the end of its
//!   segment (the link its gripper or hand branches from, or its last link);
//! - per arm, the **spherical-wrist search**: the last three consecutive revolute joints (before
//!   a gripper's joints: prismatic ones, mimics, and revolute ones named like a gripper, finger,
//!   thumb, jaw or claw joint when the wrist is not found without them) whose axis lines meet
//!   in one point (within [`AXIS_TOLERANCE`], the spherical-wrist solver's
//!   tolerance; axes at the zero configuration, in the frame of the link before the wrist; the
//!   same least-squares centre as [`SphericalWrist`]), extended backwards by every joint whose
//!   axis also passes through the centre (the extra ones held at 0, those with the smallest
//!   ranges, as the Seednoid's `wrist_p`), or, when the last three do not meet, how far they
//!   miss;
//! - per arm with a wrist, a **proposal** ([`ArmProposal`]): the [`ArmDescription`] fields
//!   (lower-arm, wrist-centre, hand and grasp links, sampled and wrist joints, held joints),
//!   checked with [`Arm::new`] exactly as `ikseed map build` checks it, and, when no link has its
//!   origin at the wrist centre, the fixed link to add to the URDF;
//! - the **trunk** between the root and the arms' base link: a virtual mobile base (prismatic x,
//!   y (z) and a rotation about z at the root), a parallelogram lifter (verified with
//!   [`Lifter::new`]) and the waist (the other movable joints).
//!
//! [`RobotReport::draft_arms_toml`] writes the proposal as an arms file, with a header saying
//! what was guessed; arms that [`Arm::new`] refuses are left in it as comments, with the reason.
//! Nothing here prints or reads files.

use std::collections::{HashMap, VecDeque};
use std::fmt::Write as _;

use ikseed_kinematics::glam::{DAffine3, DMat3, DVec3};
use ikseed_kinematics::{Chain, JointId, JointKind, Lifter, LinkId, Model, SphericalWrist};

use crate::arm::{Arm, ArmDescription, ArmJointKind};
use crate::build::BuildOptions;
use crate::grid::JointGrid;

/// The fewest independent movable joints of a limb (an arm candidate).
pub const MIN_ARM_JOINTS: usize = 5;

/// The shortest limb (m): the summed lengths of the joint offsets after its first movable joint.
/// Fingers (the TIAGo's hey5 hand has seven joints per finger, within 7 cm) are shorter.
pub const MIN_ARM_SPAN: f64 = 0.2;

/// How close axis lines must come to their common point to form a spherical wrist (m): the
/// tolerance of [`SphericalWrist::new`], so that a wrist found here is one the solver accepts.
pub const AXIS_TOLERANCE: f64 = 1e-9;

/// How close a link's origin must be to the wrist centre to serve as `wrist_center_link` (m),
/// as [`Arm::new`] checks it.
const CENTRE_TOLERANCE: f64 = 1e-9;

/// Axes whose directions' cross product is shorter than this are parallel (as the solver says).
const PARALLEL_TOLERANCE: f64 = 1e-6;

/// Joints whose axes also pass through a wrist centre are added to the wrist up to this many.
const MAX_EXTRA_WRIST_JOINTS: usize = 2;

/// The chain listing stops after this many joint entries (a comb-shaped URDF with thousands of
/// leaves would otherwise list millions).
const MAX_LISTED_ENTRIES: usize = 100_000;

/// An inspection that cannot start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InspectError {
    /// The base link to start from is not a link of the robot.
    #[error("the robot '{robot}' has no link '{link}' (its root link is '{root}')")]
    UnknownBase {
        /// The robot's name.
        robot: String,
        /// The link asked for.
        link: String,
        /// The robot's root link.
        root: String,
    },
}

/// One movable joint as the report shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct JointInfo {
    /// The URDF name.
    pub name: String,
    /// The URDF type.
    pub kind: JointKind,
    /// The lower limit as written (`-inf` when there is none).
    pub lower: f64,
    /// The upper limit as written (`inf` when there is none).
    pub upper: f64,
    /// A rotation without finite limits (a `continuous` joint).
    pub continuous: bool,
    /// The joint this one mimics, if any.
    pub mimic: Option<String>,
    /// A joint of a virtual base added at loading (not in the URDF).
    pub is_virtual: bool,
}

impl JointInfo {
    fn new(model: &Model, j: JointId) -> JointInfo {
        let joint = model.joint(j);
        let rotates = matches!(joint.kind, JointKind::Revolute | JointKind::Continuous);
        JointInfo {
            name: joint.name.clone(),
            kind: joint.kind,
            lower: joint.lower,
            upper: joint.upper,
            continuous: rotates && !(joint.lower.is_finite() && joint.upper.is_finite()),
            mimic: joint.mimic.map(|m| model.joint(m.source).name.clone()),
            is_virtual: joint.is_virtual,
        }
    }
}

/// The chains to one or more leaf links that have the same movable joints.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainReport {
    /// The leaf links, in tree order.
    pub leaves: Vec<String>,
    /// The movable joints from the base link to the leaves, in chain order.
    pub joints: Vec<String>,
}

/// A spherical wrist found at the end of an arm.
#[derive(Clone, Debug, PartialEq)]
pub struct WristReport {
    /// The link before the wrist (the parent of its first joint).
    pub lower_arm_link: String,
    /// The link after the wrist (the child of its last joint).
    pub hand_link: String,
    /// Every wrist joint, in chain order.
    pub joints: Vec<String>,
    /// The three free joints, whose axes meet.
    pub free: [String; 3],
    /// The held joints and their values (rad).
    pub held: Vec<(String, f64)>,
    /// The wrist centre in the lower-arm frame (m).
    pub centre: DVec3,
    /// The largest distance of a free axis from the centre (m).
    pub miss: f64,
    /// A link whose origin is the centre, if the robot has one.
    pub centre_link: Option<String>,
    /// The movable joints after the wrist (a gripper's: prismatic, mimic, or named like a
    /// gripper or finger joint), which are not part of the arm.
    pub after: Vec<String>,
}

/// Why an arm has no spherical wrist.
#[derive(Clone, Debug, PartialEq)]
pub struct NoWristReport {
    /// The joints looked at: the last three revolute joints (fewer when the arm has fewer).
    pub joints: Vec<String>,
    /// The distance of each of their axes from the point nearest all three (least squares, as
    /// the spherical-wrist solver computes it; m), in chain order; empty when they are all
    /// parallel or fewer than three.
    pub misses: Vec<f64>,
    /// The largest of `misses` (m).
    pub miss: Option<f64>,
    /// The closest approach of each pair of those axes (m).
    pub closest: Vec<(String, String, f64)>,
    /// The reason, as a sentence.
    pub reason: String,
}

/// The outcome of the spherical-wrist search of one arm.
#[derive(Clone, Debug, PartialEq)]
pub enum WristSearch {
    /// A spherical wrist.
    Spherical(WristReport),
    /// None: why not.
    NotSpherical(NoWristReport),
}

/// The arm description proposed for an arm: with its spherical wrist, or (an arm without one) a
/// pose map.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmProposal {
    /// The description (`wrist_center_link` names the link to add when the robot has none).
    pub description: ArmDescription,
    /// The description as an `[[arm]]` TOML table.
    pub toml: String,
    /// Every link fixed to the hand whose name suggests a grasp frame, best first.
    pub grasp_candidates: Vec<String>,
    /// Why `ikseed map build` would refuse the description as it is (the error of
    /// [`Arm::new`]); `None` when it accepts it.
    pub problem: Option<String>,
    /// The URDF fragment that adds a wrist-centre link, when the robot has none.
    pub urdf_fix: Option<String>,
    /// The number of map samples at the default grid step (2 degrees, 10 mm; a pose map's 30
    /// degrees), when usable.
    pub map_samples: Option<u128>,
}

/// One arm found.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmReport {
    /// The guessed name ("left", "right", else the arm's last link).
    pub name: String,
    /// Where the name comes from, as a phrase.
    pub named_from: String,
    /// The arm-base link: where the arm branches off the trunk, or the base link given.
    pub base_link: String,
    /// The arm's last link (where its hand branches, or the end of the chain).
    pub end_link: String,
    /// The movable joints from the base link to the end link, in chain order.
    pub joints: Vec<JointInfo>,
    /// The spherical-wrist search.
    pub wrist: WristSearch,
    /// The proposed description: a spherical-wrist arm, or a pose-map arm when there is no
    /// spherical wrist ([`ArmReport::wrist`] says why).
    pub proposal: Option<ArmProposal>,
}

impl ArmReport {
    /// True when `ikseed map build` accepts the proposed description as it is.
    pub fn is_usable(&self) -> bool {
        self.proposal.as_ref().is_some_and(|p| p.problem.is_none())
    }

    /// The names of the arm's continuous joints (rotations without limits).
    pub fn continuous_joints(&self) -> Vec<&str> {
        self.joints.iter().filter(|j| j.continuous).map(|j| j.name.as_str()).collect()
    }
}

/// A limb that is not taken for an arm (a leg).
#[derive(Clone, Debug, PartialEq)]
pub struct LimbReport {
    /// The link it branches from.
    pub start_link: String,
    /// Its last link.
    pub end_link: String,
    /// Its movable joints.
    pub joints: Vec<String>,
    /// Why it is not an arm.
    pub why: String,
}

/// The mobile-base joints of the trunk, by role.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VirtualBaseRoles {
    /// Translation along x.
    pub x: Option<String>,
    /// Translation along y.
    pub y: Option<String>,
    /// Translation along z.
    pub z: Option<String>,
    /// Rotation about z.
    pub theta: Option<String>,
    /// Added at loading (`--virtual-base`), not in the URDF.
    pub added: bool,
}

/// A parallelogram lifter of the trunk, verified with [`Lifter::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct LifterProposal {
    /// The first actuated joint.
    pub ankle: String,
    /// The second actuated joint.
    pub knee: String,
    /// The lifter's base link.
    pub base_link: String,
    /// The lifter's top link.
    pub top_link: String,
}

/// The trunk: the movable joints between the root link and the arms' base link.
#[derive(Clone, Debug, PartialEq)]
pub struct TrunkReport {
    /// The arms' (common) base link.
    pub base_link: String,
    /// The movable joints from the root to it, in chain order.
    pub joints: Vec<JointInfo>,
    /// A mobile base at the root.
    pub virtual_base: Option<VirtualBaseRoles>,
    /// A parallelogram lifter.
    pub lifter: Option<LifterProposal>,
    /// The other independent joints (a waist, a torso lift), in chain order.
    pub waist: Vec<String>,
    /// Mimic joints outside the lifter.
    pub mimics: Vec<String>,
}

/// What [`inspect`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotReport {
    /// The robot's name (from its URDF).
    pub robot: String,
    /// The link the chains start from.
    pub start: String,
    /// True when the caller chose the base link (it is then every arm's base link).
    pub base_given: bool,
    /// The number of links.
    pub links: usize,
    /// The number of movable joints.
    pub movable_joints: usize,
    /// The chains from the start link to the leaves, grouped by movable joints.
    pub chains: Vec<ChainReport>,
    /// Leaves whose chains were not listed (past the listing limit).
    pub chains_left_out: usize,
    /// The arms, in tree order.
    pub arms: Vec<ArmReport>,
    /// Limbs that are not arms (legs).
    pub other_limbs: Vec<LimbReport>,
    /// The trunk, when the arms share a base link.
    pub trunk: Option<TrunkReport>,
    /// The model has a virtual base added at loading.
    pub virtual_base_added: bool,
    /// Other remarks, as sentences.
    pub notes: Vec<String>,
}

impl RobotReport {
    /// The arms `ikseed map build` accepts as they are.
    pub fn usable_arms(&self) -> impl Iterator<Item = &ArmReport> + '_ {
        self.arms.iter().filter(|a| a.is_usable())
    }

    /// The arm with this name.
    pub fn arm(&self, name: &str) -> Option<&ArmReport> {
        self.arms.iter().find(|a| a.name == name)
    }

    /// The draft arms file: a header that says what was guessed, `robot = "<robot>"` when given
    /// (the URDF's path relative to the arms file's folder, or absolute), one `[[arm]]` table per
    /// usable arm, the other arms as comments with the reason, and the `[trunk]` table.
    pub fn draft_arms_toml(&self, robot: Option<&str>) -> String {
        let mut s = String::new();
        let w = &mut s;
        let _ = writeln!(
            w,
            "# Draft arms file for the robot '{}', written by `ikseed robot inspect`.",
            one_line(&self.robot)
        );
        let _ = writeln!(w, "# Link and joint names are the URDF's; the fields are documented in");
        let _ = writeln!(w, "# data/robots/seednoid/arms.toml. Every [[arm]] below was checked against the URDF as");
        let _ = writeln!(w, "# `ikseed map build` checks it.");
        let _ = writeln!(w, "#");
        let _ = writeln!(w, "# Guessed, so check before relying on it:");
        let _ = writeln!(
            w,
            "# - which chains are arms: those of at least {MIN_ARM_JOINTS} movable joints and {MIN_ARM_SPAN} m that end in a hand;"
        );
        let _ = writeln!(
            w,
            "# - the arm names, from the left/right (l_, _l, r_, _r) parts of their names, else their last link;"
        );
        if self.base_given {
            let _ = writeln!(
                w,
                "# - base_link: the link given with --base ('{}'): the map's frame;",
                one_line(&self.start)
            );
        } else {
            let _ = writeln!(
                w,
                "# - base_link: where each arm branches off the trunk (the map's frame; --base chooses another);"
            );
        }
        let _ =
            writeln!(w, "# - the wrist: the last joints whose axes meet in one point; with more than three, the ones");
        let _ = writeln!(w, "#   with the smallest ranges are held (at 0, or mid-range when 0 is outside the limits);");
        let _ = writeln!(
            w,
            "# - arm_joints: every movable joint from base_link to lower_arm_link; the map samples them all;"
        );
        let _ = writeln!(
            w,
            "# - grasp_link: a link fixed to the hand named like grasp, tcp, tool, eef or gripper: check it is"
        );
        let _ = writeln!(w, "#   the tool centre point your targets refer to (or remove the line);");
        let _ =
            writeln!(w, "# - [trunk]: a mobile base, a lifter and the waist between the root and the arms' base link.");
        if self.virtual_base_added {
            let _ = writeln!(w, "#");
            let _ = writeln!(
                w,
                "# The robot was inspected with a virtual base added at loading (--virtual-base); its joints"
            );
            let _ = writeln!(w, "# are not in the URDF. Give `ikseed map build` the same --virtual-base.");
        }
        if let Some(r) = robot {
            let _ = writeln!(w);
            let _ = writeln!(w, "robot = {}", toml_string(r));
        }
        for arm in &self.arms {
            let _ = writeln!(w);
            match &arm.proposal {
                Some(p) if p.problem.is_none() => {
                    if let WristSearch::NotSpherical(n) = &arm.wrist {
                        let _ = writeln!(w, "# No spherical wrist ({}):", one_line(&n.reason));
                        let _ = writeln!(
                            w,
                            "# a pose map: every joint sampled, each sample near a target completed by a local IK."
                        );
                    }
                    w.push_str(&p.toml);
                    if let WristSearch::Spherical(wr) = &arm.wrist
                        && !wr.after.is_empty()
                    {
                        let _ =
                            writeln!(w, "# after the wrist, not part of the arm: {}", one_line(&wr.after.join(", ")));
                    }
                    let continuous = arm.continuous_joints();
                    if !continuous.is_empty() {
                        let _ = writeln!(w, "# continuous (no limits): {}", continuous.join(", "));
                    }
                }
                Some(p) => {
                    let problem = p.problem.as_deref().unwrap_or_default();
                    let _ = writeln!(w, "# The arm '{}' is left out: {}", one_line(&arm.name), one_line(problem));
                    if let Some(fix) = &p.urdf_fix {
                        let _ = writeln!(w, "# Add to the URDF, then uncomment the arm:");
                        for line in fix.lines() {
                            let _ = writeln!(w, "#   {line}");
                        }
                    }
                    for line in p.toml.lines() {
                        let _ = writeln!(w, "# {line}");
                    }
                }
                None => {
                    let why = match &arm.wrist {
                        WristSearch::NotSpherical(n) => n.reason.clone(),
                        WristSearch::Spherical(_) => "no description could be proposed".to_string(),
                    };
                    let names: Vec<&str> = arm.joints.iter().map(|j| j.name.as_str()).collect();
                    let _ = writeln!(
                        w,
                        "# The arm '{}' ({}) is left out: it has no spherical wrist: {}",
                        one_line(&arm.name),
                        one_line(&names.join(", ")),
                        one_line(&why)
                    );
                    let _ =
                        writeln!(w, "# (ikseed solves the wrist analytically: it needs three wrist axes that meet.)");
                }
            }
        }
        if let Some(t) = &self.trunk {
            let mut lines = Vec::new();
            if let Some(l) = &t.lifter {
                lines.push(format!(
                    "lifter = {{ ankle = {}, knee = {}, base_link = {}, top_link = {} }}",
                    toml_string(&l.ankle),
                    toml_string(&l.knee),
                    toml_string(&l.base_link),
                    toml_string(&l.top_link)
                ));
            }
            if !t.waist.is_empty() {
                lines.push(format!("waist = {}", toml_list(&t.waist)));
            }
            if let Some(vb) = &t.virtual_base {
                let mut roles = Vec::new();
                for (role, j) in [("x", &vb.x), ("y", &vb.y), ("z", &vb.z), ("theta", &vb.theta)] {
                    if let Some(j) = j {
                        roles.push(format!("{role} = {}", toml_string(j)));
                    }
                }
                let line = format!("virtual_base = {{ {} }}", roles.join(", "));
                if vb.added {
                    lines.push(
                        "# The virtual base below was added at loading (--virtual-base): not in the URDF.".into(),
                    );
                    lines.push(format!("# {line}"));
                } else {
                    lines.push(line);
                }
            }
            if !lines.is_empty() {
                let _ = writeln!(w);
                let _ = writeln!(w, "[trunk]");
                for l in lines {
                    let _ = writeln!(w, "{l}");
                }
            }
        }
        s
    }
}

/// Inspects a robot: the chains from `base` (the root when `None`) to every leaf, the arms, their
/// spherical wrists and proposed descriptions, and the trunk (see the module documentation).
/// When `base` is given it is also every arm's base link. Errors only when `base` is not a link
/// of the model; a robot without arms gives a report without arms.
pub fn inspect(model: &Model, base: Option<&str>) -> Result<RobotReport, InspectError> {
    let start = match base {
        Some(name) => model.link_id(name).map_err(|_| InspectError::UnknownBase {
            robot: model.name().to_string(),
            link: name.to_string(),
            root: model.link(model.root()).name.clone(),
        })?,
        None => model.root(),
    };
    let movable_below = movable_below(model);
    let mut notes = Vec::new();

    // The chains to the leaves, grouped by their movable joints.
    let (chains, chains_left_out) = leaf_chains(model, start);
    if chains_left_out > 0 {
        notes.push(format!(
            "{chains_left_out} leaves are not listed (the listing stops at {MAX_LISTED_ENTRIES} joints)"
        ));
    }

    // Segments, limbs, arms.
    let segs = segments(model, start, &movable_below);
    let limb: Vec<bool> = segs.iter().map(|s| is_limb(model, s)).collect();
    let mut limb_below = vec![false; segs.len()];
    for i in (0..segs.len()).rev() {
        limb_below[i] = segs[i].children.iter().any(|&c| limb[c] || limb_below[c]);
    }
    let mut arms = Vec::new();
    let mut other_limbs = Vec::new();
    for (i, seg) in segs.iter().enumerate() {
        if !limb[i] || limb_below[i] {
            continue;
        }
        let mut base_link = if base.is_some() { start } else { seg.start };
        let mut path = model.joints_between(base_link, seg.end).expect("a segment lies below its start");
        // A virtual base added at loading is never part of an arm: a single arm on one (no trunk
        // to branch off) starts after it.
        if let Some(k) = path.iter().rposition(|&j| model.joint(j).is_virtual) {
            base_link = model.joint(path[k]).child;
            path.drain(..=k);
        }
        if let Some(word) = leg_word(model, &path, seg.end) {
            other_limbs.push(LimbReport {
                start_link: model.link(seg.start).name.clone(),
                end_link: model.link(seg.end).name.clone(),
                joints: seg.joints.iter().map(|&j| model.joint(j).name.clone()).collect(),
                why: format!("a leg (its names say '{word}')"),
            });
            continue;
        }
        arms.push((base_link, seg.end, path));
    }

    // Names: left/right from the names, else the last link; unique.
    let sides: Vec<Option<&'static str>> = arms.iter().map(|(_, _, path)| side_of(model, path)).collect();
    let mut names: Vec<(String, String)> = Vec::new();
    for (k, (_, end, _)) in arms.iter().enumerate() {
        let unique_side = sides[k].filter(|s| sides.iter().filter(|t| **t == Some(*s)).count() == 1);
        names.push(match unique_side {
            Some(s) => (s.to_string(), format!("the '{}' parts of its joint and link names", short_side(s))),
            None => (model.link(*end).name.clone(), "its last link (no unique left/right in its names)".to_string()),
        });
    }
    for k in 0..names.len() {
        if names[..k].iter().any(|(n, _)| *n == names[k].0) {
            let mut i = 2;
            while names.iter().any(|(n, _)| *n == format!("{}_{i}", names[k].0)) {
                i += 1;
            }
            names[k].0 = format!("{}_{i}", names[k].0);
        }
    }

    let arm_reports: Vec<ArmReport> = arms
        .iter()
        .zip(names)
        .map(|((base_link, end, path), (name, named_from))| arm_report(model, name, named_from, *base_link, *end, path))
        .collect();

    // The trunk, when the arms share their base link.
    let mut trunk = None;
    if let Some(((b, _, _), rest)) = arms.split_first() {
        if rest.iter().all(|(c, _, _)| c == b) {
            trunk = Some(trunk_report(model, *b));
        } else {
            notes.push("the arms branch off at different links, so no [trunk] is proposed".to_string());
        }
    }
    if arm_reports.is_empty() {
        notes.push(format!(
            "no arm: no chain below '{}' has {MIN_ARM_JOINTS} or more independent movable joints spanning {MIN_ARM_SPAN} m \
             without another such chain below it{}",
            model.link(start).name,
            if other_limbs.is_empty() { "" } else { " (except legs)" }
        ));
    }

    Ok(RobotReport {
        robot: model.name().to_string(),
        start: model.link(start).name.clone(),
        base_given: base.is_some(),
        links: model.links().len(),
        movable_joints: model.joints().iter().filter(|j| j.kind != JointKind::Fixed).count(),
        chains,
        chains_left_out,
        arms: arm_reports,
        other_limbs,
        trunk,
        virtual_base_added: model.joints().iter().any(|j| j.is_virtual),
        notes,
    })
}

fn is_movable(model: &Model, j: JointId) -> bool {
    model.joint(j).kind != JointKind::Fixed
}

fn parent_joint(model: &Model, link: LinkId) -> JointId {
    model.link(link).parent_joint.expect("a link below another has a parent joint")
}

/// Per link: whether a movable joint lies below it.
fn movable_below(model: &Model) -> Vec<bool> {
    let mut order = Vec::with_capacity(model.links().len());
    let mut stack = vec![model.root()];
    while let Some(l) = stack.pop() {
        order.push(l);
        stack.extend(model.link(l).children.iter().copied());
    }
    let mut below = vec![false; model.links().len()];
    for &l in order.iter().rev() {
        below[l.index()] =
            model.link(l).children.iter().any(|&c| is_movable(model, parent_joint(model, c)) || below[c.index()]);
    }
    below
}

/// The chains from `start` to every leaf below it, grouped by their movable joints, and the
/// number of leaves left out past the listing limit. Two leaves have the same movable joints
/// exactly when the last movable joint above them is the same (the path in a tree is unique), so
/// that joint is the group's key: linear in the links, whatever the tree's shape.
fn leaf_chains(model: &Model, start: LinkId) -> (Vec<ChainReport>, usize) {
    let mut groups: Vec<ChainReport> = Vec::new();
    let mut index: HashMap<Option<JointId>, usize> = HashMap::new();
    let mut entries = 0usize;
    let mut left_out = 0usize;
    // Depth-first, children in URDF order, with the last movable joint above and the number of
    // movable joints from `start`.
    let mut stack: Vec<(LinkId, Option<JointId>, usize)> = vec![(start, None, 0)];
    while let Some((l, last, count)) = stack.pop() {
        let children = &model.link(l).children;
        if children.is_empty() {
            match index.get(&last) {
                Some(&g) => groups[g].leaves.push(model.link(l).name.clone()),
                None if entries + count <= MAX_LISTED_ENTRIES => {
                    entries += count.max(1);
                    let joints = match last {
                        None => Vec::new(),
                        Some(j) => model
                            .joints_between(start, model.joint(j).child)
                            .expect("the leaf lies below the start")
                            .into_iter()
                            .filter(|&j| is_movable(model, j))
                            .map(|j| model.joint(j).name.clone())
                            .collect(),
                    };
                    index.insert(last, groups.len());
                    groups.push(ChainReport { leaves: vec![model.link(l).name.clone()], joints });
                }
                None => left_out += 1,
            }
            continue;
        }
        for &c in children.iter().rev() {
            let j = parent_joint(model, c);
            let (last, count) = if is_movable(model, j) { (Some(j), count + 1) } else { (last, count) };
            stack.push((c, last, count));
        }
    }
    (groups, left_out)
}

/// A run of the tree between branching links.
#[derive(Debug)]
struct Segment {
    start: LinkId,
    end: LinkId,
    /// The movable joints from `start` to `end`.
    joints: Vec<JointId>,
    children: Vec<usize>,
}

/// Cuts the tree below `from` into segments at its branching links (links with two or more
/// children below which something moves), in depth-first order (children after parents).
fn segments(model: &Model, from: LinkId, movable_below: &[bool]) -> Vec<Segment> {
    let active = |l: LinkId| -> Vec<LinkId> {
        model
            .link(l)
            .children
            .iter()
            .copied()
            .filter(|&c| is_movable(model, parent_joint(model, c)) || movable_below[c.index()])
            .collect()
    };
    let mut segs: Vec<Segment> = Vec::new();
    let mut stack: Vec<(Option<usize>, LinkId, Option<LinkId>)> = vec![(None, from, None)];
    while let Some((parent, start, first)) = stack.pop() {
        let mut joints = Vec::new();
        let mut l = start;
        let mut next = first;
        loop {
            let c = match next.take() {
                Some(c) => c,
                None => match active(l).as_slice() {
                    [only] => *only,
                    _ => break,
                },
            };
            let j = parent_joint(model, c);
            if is_movable(model, j) {
                joints.push(j);
            }
            l = c;
        }
        let idx = segs.len();
        segs.push(Segment { start, end: l, joints, children: Vec::new() });
        if let Some(p) = parent {
            segs[p].children.push(idx);
        }
        let branches = active(l);
        if branches.len() >= 2 {
            for &c in branches.iter().rev() {
                stack.push((Some(idx), l, Some(c)));
            }
        }
    }
    segs
}

/// A segment long enough to be an arm (or a leg, or a trunk).
fn is_limb(model: &Model, seg: &Segment) -> bool {
    let independent = seg.joints.iter().filter(|&&j| model.joint(j).mimic.is_none()).count();
    if independent < MIN_ARM_JOINTS {
        return false;
    }
    let path = model.joints_between(seg.start, seg.end).expect("a segment lies below its start");
    let first = path.iter().position(|&j| is_movable(model, j)).unwrap_or(path.len());
    let span: f64 = path.iter().skip(first + 1).map(|&j| model.joint(j).origin.translation.length()).sum();
    span >= MIN_ARM_SPAN
}

/// The lower-case words of a name: split at every character that is not a letter or digit, and
/// where a lower-case letter is followed by an upper-case one (`LeftWristYaw`).
fn words(name: &str) -> impl Iterator<Item = String> + '_ {
    name.split(|c: char| !c.is_ascii_alphanumeric()).filter(|w| !w.is_empty()).flat_map(|w| {
        let mut out = Vec::new();
        let mut cur = String::new();
        let mut prev_lower = false;
        for c in w.chars() {
            if prev_lower && c.is_ascii_uppercase() {
                out.push(std::mem::take(&mut cur));
            }
            prev_lower = c.is_ascii_lowercase();
            cur.push(c.to_ascii_lowercase());
        }
        out.push(cur);
        out
    })
}

/// The word that makes a limb a leg, if its joint or link names have one.
fn leg_word(model: &Model, path: &[JointId], end: LinkId) -> Option<String> {
    let names = path
        .iter()
        .flat_map(|&j| [model.joint(j).name.as_str(), model.link(model.joint(j).child).name.as_str()])
        .chain([model.link(end).name.as_str()]);
    for n in names {
        for w in words(n) {
            let w = w.trim_end_matches(|c: char| c.is_ascii_digit());
            if ["leg", "lleg", "rleg", "legs", "foot", "feet", "ankle", "knee", "sole", "toe"].contains(&w) {
                return Some(w.to_string());
            }
        }
    }
    None
}

/// "left" or "right" when the path's names say so, by majority.
fn side_of(model: &Model, path: &[JointId]) -> Option<&'static str> {
    let (mut left, mut right) = (0usize, 0usize);
    for &j in path {
        for n in [&model.joint(j).name, &model.link(model.joint(j).child).name] {
            let (l, r) = words(n)
                .fold((false, false), |(l, r), w| (l || w == "l" || w == "left", r || w == "r" || w == "right"));
            match (l, r) {
                (true, false) => left += 1,
                (false, true) => right += 1,
                _ => {}
            }
        }
    }
    match left.cmp(&right) {
        std::cmp::Ordering::Greater => Some("left"),
        std::cmp::Ordering::Less => Some("right"),
        std::cmp::Ordering::Equal => None,
    }
}

fn short_side(side: &str) -> &'static str {
    if side == "left" { "l/left" } else { "r/right" }
}

/// The rigid motion of a single-DOF joint at `value`.
fn motion(model: &Model, j: JointId, value: f64) -> DAffine3 {
    let joint = model.joint(j);
    match joint.kind {
        JointKind::Revolute | JointKind::Continuous => {
            DAffine3::from_mat3(DMat3::from_axis_angle(joint.axis.normalize(), value))
        }
        JointKind::Prismatic => DAffine3::from_translation(joint.axis * value),
        _ => DAffine3::IDENTITY,
    }
}

/// The axis line (a point and a unit direction) of every movable joint on the path from `lower`
/// to the child of the last joint of `path`, in `lower`'s frame, with the held joints at their
/// values and the others at 0.
fn axis_lines(model: &Model, path: &[JointId], held: &[(JointId, f64)]) -> Vec<(JointId, DVec3, DVec3)> {
    let mut t = DAffine3::IDENTITY;
    let mut out = Vec::new();
    for &j in path {
        let joint = model.joint(j);
        let frame = t * joint.origin;
        if joint.kind == JointKind::Fixed {
            t = frame;
            continue;
        }
        out.push((j, frame.translation, (frame.matrix3 * joint.axis).normalize()));
        let value = held.iter().find(|(h, _)| *h == j).map_or(0.0, |&(_, v)| v);
        t = frame * motion(model, j, value);
    }
    out
}

/// The point closest to all lines (least squares, as the spherical-wrist solver computes it) and
/// the largest distance of a line from it; `None` when the lines are all parallel.
fn meeting_point(lines: &[(DVec3, DVec3)]) -> Option<(DVec3, f64)> {
    let mut m = DMat3::ZERO;
    let mut rhs = DVec3::ZERO;
    for (p, d) in lines {
        let proj = DMat3::IDENTITY - DMat3::from_cols(*d * d.x, *d * d.y, *d * d.z);
        m += proj;
        rhs += proj * *p;
    }
    if m.determinant().abs() < 1e-12 {
        return None;
    }
    let c = m.inverse() * rhs;
    Some((c, lines.iter().map(|(p, d)| line_distance(c, *p, *d)).fold(0.0, f64::max)))
}

fn line_distance(c: DVec3, p: DVec3, d: DVec3) -> f64 {
    ((c - p) - d * d.dot(c - p)).length()
}

/// The closest approach of two lines.
fn closest_approach((p1, d1): (DVec3, DVec3), (p2, d2): (DVec3, DVec3)) -> f64 {
    let n = d1.cross(d2);
    if n.length() < PARALLEL_TOLERANCE { (p2 - p1).cross(d1).length() } else { (p2 - p1).dot(n).abs() / n.length() }
}

/// A wrist joint's held value: 0 when within its limits, else the middle of its range.
fn held_value(model: &Model, j: JointId) -> f64 {
    let joint = model.joint(j);
    if joint.lower <= 0.0 && 0.0 <= joint.upper || !(joint.lower.is_finite() && joint.upper.is_finite()) {
        0.0
    } else {
        0.5 * (joint.lower + joint.upper)
    }
}

fn range_of(model: &Model, j: JointId) -> f64 {
    let joint = model.joint(j);
    let r = joint.upper - joint.lower;
    if r.is_finite() { r } else { f64::INFINITY }
}

/// A wrist that works: `joints` (consecutive movable joints), the held ones among them.
struct WristChoice {
    /// Index in the arm's movable joints of the first wrist joint.
    first: usize,
    /// Index past the last wrist joint (the joints after it are a gripper's).
    end: usize,
    held: Vec<JointId>,
    free: [JointId; 3],
    miss: f64,
}

/// Whether these consecutive joints, with `held` held, form a spherical wrist: the free axes
/// meet and consecutive free axes are not parallel. Returns the largest miss.
fn wrist_fits(model: &Model, window: &[JointId], held: &[JointId]) -> Option<f64> {
    let lower = model.joint(window[0]).parent;
    let hand = model.joint(*window.last().expect("a window")).child;
    let path = model.joints_between(lower, hand).ok()?;
    let values: Vec<(JointId, f64)> = held.iter().map(|&h| (h, held_value(model, h))).collect();
    let lines: Vec<(DVec3, DVec3)> = axis_lines(model, &path, &values)
        .into_iter()
        .filter(|(j, _, _)| !held.contains(j))
        .map(|(_, p, d)| (p, d))
        .collect();
    if lines.len() != 3 || lines.windows(2).any(|w| w[0].1.cross(w[1].1).length() < PARALLEL_TOLERANCE) {
        return None;
    }
    let (_, miss) = meeting_point(&lines)?;
    (miss <= AXIS_TOLERANCE).then_some(miss)
}

/// True for a joint whose name says it moves a gripper or fingers.
fn is_gripper_joint(model: &Model, j: JointId) -> bool {
    words(&model.joint(j).name).any(|w| ["gripper", "finger", "thumb", "jaw", "claw"].iter().any(|g| w.starts_with(g)))
}

fn is_wrist_joint(model: &Model, j: JointId) -> bool {
    let joint = model.joint(j);
    matches!(joint.kind, JointKind::Revolute | JointKind::Continuous) && joint.mimic.is_none()
}

/// Every way to hold `count` of the inner joints of `window` (not its first nor its last),
/// those with the smallest summed ranges first.
fn held_choices(model: &Model, window: &[JointId], count: usize) -> Vec<Vec<JointId>> {
    let inner: Vec<JointId> = window[1..window.len() - 1].to_vec();
    let mut out: Vec<Vec<JointId>> = Vec::new();
    let n = inner.len();
    if count > n {
        return out;
    }
    for mask in 0u32..(1u32 << n) {
        if mask.count_ones() as usize == count {
            out.push((0..n).filter(|i| mask & (1 << i) != 0).map(|i| inner[i]).collect());
        }
    }
    out.sort_by(|a, b| {
        let ra: f64 = a.iter().map(|&j| range_of(model, j)).sum();
        let rb: f64 = b.iter().map(|&j| range_of(model, j)).sum();
        ra.total_cmp(&rb)
    });
    out
}

/// The spherical-wrist search over an arm's movable joints (see the module documentation).
fn find_wrist(model: &Model, joints: &[JointId]) -> Result<WristChoice, NoWristReport> {
    // Trailing prismatic or mimic joints (a gripper's) are not wrist joints.
    let strip = |mut end: usize| {
        while end > 0 && {
            let last = model.joint(joints[end - 1]);
            last.kind == JointKind::Prismatic || last.mimic.is_some()
        } {
            end -= 1;
        }
        end
    };
    let run_before = |end: usize| joints[..end].iter().rev().take_while(|&&j| is_wrist_joint(model, j)).count();
    let first_end = strip(joints.len());
    let mut end = first_end;
    let (mut first, mut held, mut miss) = loop {
        let run = run_before(end);
        // Three free joints at the end, or four with one of the inner two held.
        let mut found = None;
        'search: for w in 3..=4usize {
            if run < w || end < w + 1 {
                break;
            }
            let window = &joints[end - w..end];
            for held in held_choices(model, window, w - 3) {
                if let Some(miss) = wrist_fits(model, window, &held) {
                    found = Some((end - w, held, miss));
                    break 'search;
                }
            }
        }
        if let Some(f) = found {
            break f;
        }
        // A gripper's revolute joint at the end (named so) is not a wrist joint either.
        if end > 0 && is_gripper_joint(model, joints[end - 1]) {
            end = strip(end - 1);
            continue;
        }
        return Err(no_wrist(model, &joints[..first_end], run_before(first_end)));
    };
    // Earlier joints whose axes pass through the centre join the wrist.
    let mut extra = 0;
    while extra < MAX_EXTRA_WRIST_JOINTS && first >= 2 && is_wrist_joint(model, joints[first - 1]) {
        let window = &joints[first - 1..end];
        let Some((h, m)) = held_choices(model, window, window.len() - 3)
            .into_iter()
            .filter(|h| held.iter().all(|x| h.contains(x)))
            .find_map(|h| wrist_fits(model, window, &h).map(|m| (h, m)))
        else {
            break;
        };
        // The new joint's own axis must pass through the centre too.
        let lower = model.joint(window[0]).parent;
        let hand = model.joint(*window.last().expect("a window")).child;
        let path = model.joints_between(lower, hand).expect("consecutive joints");
        let values: Vec<(JointId, f64)> = h.iter().map(|&x| (x, held_value(model, x))).collect();
        let lines = axis_lines(model, &path, &values);
        let free_lines: Vec<(DVec3, DVec3)> =
            lines.iter().filter(|(j, _, _)| !h.contains(j)).map(|&(_, p, d)| (p, d)).collect();
        let Some((c, _)) = meeting_point(&free_lines) else { break };
        let all_meet = lines.iter().all(|&(_, p, d)| line_distance(c, p, d) <= AXIS_TOLERANCE);
        if !all_meet {
            break;
        }
        first -= 1;
        held = h;
        miss = m;
        extra += 1;
    }
    let free: Vec<JointId> = joints[first..end].iter().copied().filter(|j| !held.contains(j)).collect();
    let free: [JointId; 3] = free.try_into().expect("three free wrist joints");
    Ok(WristChoice { first, end, held, free, miss })
}

/// Why the joints `joints` (with `run` revolute joints at their end) have no spherical wrist.
fn no_wrist(model: &Model, joints: &[JointId], run: usize) -> NoWristReport {
    let name = |j: JointId| model.joint(j).name.clone();
    if run < 3 {
        let last: Vec<String> = joints[joints.len().saturating_sub(3)..].iter().map(|&j| name(j)).collect();
        let reason = format!("the arm ends in {run} revolute joint(s), not the three of a spherical wrist");
        return NoWristReport { joints: last, misses: Vec::new(), miss: None, closest: Vec::new(), reason };
    }
    let window = &joints[joints.len() - 3..];
    let lower = model.joint(window[0]).parent;
    let hand = model.joint(window[2]).child;
    let path = model.joints_between(lower, hand).expect("consecutive joints");
    let lines: Vec<(DVec3, DVec3)> = axis_lines(model, &path, &[]).into_iter().map(|(_, p, d)| (p, d)).collect();
    let names: Vec<String> = window.iter().map(|&j| name(j)).collect();
    let mut closest = Vec::new();
    for (a, b) in [(0, 1), (1, 2), (0, 2)] {
        closest.push((names[a].clone(), names[b].clone(), closest_approach(lines[a], lines[b])));
    }
    let parallel = (0..2).find(|&k| lines[k].1.cross(lines[k + 1].1).length() < PARALLEL_TOLERANCE);
    let meeting = meeting_point(&lines);
    let misses: Vec<f64> = match meeting {
        Some((c, _)) => lines.iter().map(|&(p, d)| line_distance(c, p, d)).collect(),
        None => Vec::new(),
    };
    let also = if run >= 4 && joints.len() >= 5 {
        format!(", nor with {} or {} held", name(window[0]), name(window[1]))
    } else {
        String::new()
    };
    let reason = match (parallel, meeting) {
        (Some(k), _) => format!(
            "the axes of {} and {} are parallel: no spherical wrist at the end (joints {}){also}",
            names[k],
            names[k + 1],
            names.join(", ")
        ),
        (None, Some((_, miss))) if miss <= AXIS_TOLERANCE => {
            format!("the axes of {} meet, but no wrist could be formed with a joint left to sample", names.join(", "))
        }
        (None, Some((_, miss))) => {
            let near = if miss < 1e-6 {
                " (nearly: within 1e-6 m; the solver needs 1e-9 m, so correct the URDF's origins)"
            } else {
                ""
            };
            let each: Vec<String> = misses.iter().map(|m| format!("{m:.3e}")).collect();
            format!(
                "no three consecutive wrist axes meet: joints {} miss by {} m (each axis's distance from the point \
                 nearest all three; largest {miss:.3e} m){near}{also}",
                names.join(", "),
                each.join(", ")
            )
        }
        (None, None) => format!("the axes of {} are all parallel", names.join(", ")),
    };
    NoWristReport { joints: names, misses, miss: meeting.map(|(_, m)| m), closest, reason }
}

/// The report of one arm: the wrist search and, when there is a wrist, the checked proposal.
fn arm_report(
    model: &Model,
    name: String,
    named_from: String,
    base: LinkId,
    end: LinkId,
    path: &[JointId],
) -> ArmReport {
    let movable: Vec<JointId> = path.iter().copied().filter(|&j| is_movable(model, j)).collect();
    let joints: Vec<JointInfo> = movable.iter().map(|&j| JointInfo::new(model, j)).collect();
    let jname = |j: JointId| model.joint(j).name.clone();
    let lname = |l: LinkId| model.link(l).name.clone();
    let choice = match find_wrist(model, &movable) {
        Ok(c) => c,
        Err(no) => {
            let proposal = pose_map_proposal(model, &name, base, &movable);
            return ArmReport {
                name,
                named_from,
                base_link: lname(base),
                end_link: lname(end),
                joints,
                wrist: WristSearch::NotSpherical(no),
                proposal,
            };
        }
    };
    let wrist_ids = &movable[choice.first..choice.end];
    let after: Vec<String> = movable[choice.end..].iter().map(|&j| jname(j)).collect();
    let lower = model.joint(wrist_ids[0]).parent;
    let hand = model.joint(*wrist_ids.last().expect("wrist joints")).child;
    let held: Vec<(JointId, f64)> = choice.held.iter().map(|&h| (h, held_value(model, h))).collect();
    // The centre as the solver computes it (the same bits as Arm::new's check).
    let centre = SphericalWrist::new(model, lower, hand, choice.free, &held)
        .map(|w| w.center_in_lower_arm())
        .unwrap_or_else(|_| {
            let p = model.joints_between(lower, hand).expect("consecutive joints");
            let lines: Vec<(DVec3, DVec3)> = axis_lines(model, &p, &held)
                .into_iter()
                .filter(|(j, _, _)| !choice.held.contains(j))
                .map(|(_, p, d)| (p, d))
                .collect();
            meeting_point(&lines).map_or(DVec3::ZERO, |(c, _)| c)
        });
    let centre_link = centre_link(model, lower, wrist_ids, &held, centre);
    let wrist = WristReport {
        lower_arm_link: lname(lower),
        hand_link: lname(hand),
        joints: wrist_ids.iter().map(|&j| jname(j)).collect(),
        free: choice.free.map(jname),
        held: held.iter().map(|&(j, v)| (jname(j), v)).collect(),
        centre,
        miss: choice.miss,
        centre_link: centre_link.map(lname),
        after,
    };
    let grasp_candidates = grasp_candidates(model, hand);
    // A name for a wrist-centre link to add, when there is none.
    let (centre_name, urdf_fix) = match centre_link {
        Some(l) => (lname(l), None),
        None => {
            let stem = lname(lower);
            let stem = stem.strip_suffix("_link").unwrap_or(&stem);
            let mut n = format!("{stem}_wrist_center");
            while model.link_id(&n).is_ok() {
                n.push('_');
            }
            let fix = format!(
                "<link name=\"{n}\"/>\n<joint name=\"{n}_joint\" type=\"fixed\">\n  <parent link=\"{}\"/>\n  <child link=\"{n}\"/>\n  <origin xyz=\"{:?} {:?} {:?}\" rpy=\"0 0 0\"/>\n</joint>",
                xml_escape(&lname(lower)),
                centre.x,
                centre.y,
                centre.z
            );
            (n, Some(fix))
        }
    };
    let arm_joints: Vec<String> = movable[..choice.first].iter().map(|&j| jname(j)).collect();
    let mut toml = String::new();
    let _ = writeln!(toml, "[[arm]]");
    let _ = writeln!(toml, "name = {}", toml_string(&name));
    let _ = writeln!(toml, "base_link = {}", toml_string(&lname(base)));
    let _ = writeln!(toml, "lower_arm_link = {}", toml_string(&lname(lower)));
    let _ = writeln!(toml, "wrist_center_link = {}", toml_string(&centre_name));
    let _ = writeln!(toml, "hand_link = {}", toml_string(&lname(hand)));
    if let Some(g) = grasp_candidates.first() {
        let _ = writeln!(toml, "grasp_link = {}", toml_string(g));
    }
    let _ = writeln!(toml, "arm_joints = {}", toml_list(&arm_joints));
    let _ = writeln!(toml, "wrist_joints = {}", toml_list(&wrist.joints));
    if !held.is_empty() {
        let pairs: Vec<String> =
            held.iter().map(|&(j, v)| format!("{} = {}", toml_key(&model.joint(j).name), toml_float(v))).collect();
        let _ = writeln!(toml, "held_wrist_joints = {{ {} }}", pairs.join(", "));
    }
    // The description is the text, read back: what a reader of the draft gets.
    let (description, problem, map_samples) = match ArmDescription::from_toml(&toml) {
        Err(e) => (None, Some(format!("the proposed table does not read back: {e}")), None),
        Ok(d) => {
            let (problem, samples) = if urdf_fix.is_some() {
                (
                    Some(format!(
                        "no link has its origin at the wrist centre ({:.6}, {:.6}, {:.6}) m in '{}': add the fixed link '{}' (below)",
                        centre.x,
                        centre.y,
                        centre.z,
                        lname(lower),
                        centre_name
                    )),
                    None,
                )
            } else {
                match Arm::new(model, &d) {
                    Ok(arm) => (None, Some(default_samples(&arm))),
                    Err(e) => (Some(e.to_string()), None),
                }
            };
            (Some(d), problem, samples)
        }
    };
    let proposal = description.map(|description| ArmProposal {
        description,
        toml,
        grasp_candidates,
        problem,
        urdf_fix,
        map_samples,
    });
    ArmReport {
        name,
        named_from,
        base_link: lname(base),
        end_link: lname(end),
        joints,
        wrist: WristSearch::Spherical(wrist),
        proposal,
    }
}

/// The pose-map description of an arm without a spherical wrist: every movable joint from the
/// base link to the hand (a gripper's trailing prismatic, mimic or gripper-named joints left
/// out), the hand the child of the last, a grasp link fixed to it; checked with [`Arm::new`].
fn pose_map_proposal(model: &Model, name: &str, base: LinkId, movable: &[JointId]) -> Option<ArmProposal> {
    let mut end = movable.len();
    while end > 0 && {
        let j = model.joint(movable[end - 1]);
        j.kind == JointKind::Prismatic || j.mimic.is_some() || is_gripper_joint(model, movable[end - 1])
    } {
        end -= 1;
    }
    if end == 0 {
        return None;
    }
    let hand = model.joint(movable[end - 1]).child;
    let grasp_candidates = grasp_candidates(model, hand);
    let arm_joints: Vec<String> = movable[..end].iter().map(|&j| model.joint(j).name.clone()).collect();
    let mut toml = String::new();
    let _ = writeln!(toml, "[[arm]]");
    let _ = writeln!(toml, "name = {}", toml_string(name));
    let _ = writeln!(toml, "completion = \"pose-map\"");
    let _ = writeln!(toml, "base_link = {}", toml_string(&model.link(base).name));
    let _ = writeln!(toml, "hand_link = {}", toml_string(&model.link(hand).name));
    if let Some(g) = grasp_candidates.first() {
        let _ = writeln!(toml, "grasp_link = {}", toml_string(g));
    }
    let _ = writeln!(toml, "arm_joints = {}", toml_list(&arm_joints));
    let (description, problem, map_samples) = match ArmDescription::from_toml(&toml) {
        Err(e) => (None, Some(format!("the proposed table does not read back: {e}")), None),
        Ok(d) => match Arm::new(model, &d) {
            Ok(arm) => (Some(d), None, Some(default_samples(&arm))),
            Err(e) => (Some(d), Some(e.to_string()), None),
        },
    };
    description.map(|description| ArmProposal {
        description,
        toml,
        grasp_candidates,
        problem,
        urdf_fix: None,
        map_samples,
    })
}

/// A link below `lower`, reached through the wrist's joints and fixed joints only, whose origin
/// is the wrist centre at the zero configuration (held joints at their values), checked as
/// [`Arm::new`] checks it. Links named like a centre first, then the fewest joints from `lower`.
fn centre_link(
    model: &Model,
    lower: LinkId,
    wrist: &[JointId],
    held: &[(JointId, f64)],
    centre: DVec3,
) -> Option<LinkId> {
    let mut q = model.zero_configuration();
    for &(j, v) in held {
        if let Some(var) = model.joint(j).variables.first() {
            q[var.index()] = v;
        }
    }
    // Each link's pose, composed along the way, picks the candidates (within 1e-6 m); the chain
    // FK that Arm::new uses confirms them, the preferred first, at most MAX_CONFIRMED.
    const MAX_CONFIRMED: usize = 64;
    let mut found: Vec<(bool, usize, usize, LinkId)> = Vec::new();
    let mut queue = VecDeque::from([(lower, 0usize, DAffine3::IDENTITY)]);
    let mut order = 0usize;
    while let Some((l, moving, pose)) = queue.pop_front() {
        if (pose.translation - centre).length() <= 1e-6 {
            let named = words(&model.link(l).name).any(|w| w.contains("center") || w.contains("centre"));
            found.push((!named, moving, order, l));
        }
        order += 1;
        for &c in &model.link(l).children {
            let j = parent_joint(model, c);
            let joint = model.joint(j);
            let value = held.iter().find(|(h, _)| *h == j).map_or(0.0, |&(_, v)| v);
            if joint.kind == JointKind::Fixed {
                queue.push_back((c, moving, pose * joint.origin));
            } else if wrist.contains(&j) {
                queue.push_back((c, moving + 1, pose * joint.origin * motion(model, j, value)));
            }
        }
    }
    found.sort();
    found.into_iter().take(MAX_CONFIRMED).map(|(_, _, _, l)| l).find(|&l| {
        Chain::new(model, lower, l).is_ok_and(|c| (c.fk(&q).translation - centre).length() <= CENTRE_TOLERANCE)
    })
}

/// The links fixed to the hand whose names suggest a grasp frame, best first (grasp, tcp, tool
/// or eef, gripper; sensors' frames skipped), nearer the hand first among equals.
fn grasp_candidates(model: &Model, hand: LinkId) -> Vec<String> {
    let mut scored: Vec<(u8, usize, String)> = Vec::new();
    let mut queue = VecDeque::from([hand]);
    let mut order = 0usize;
    while let Some(l) = queue.pop_front() {
        if l != hand {
            let name = &model.link(l).name;
            let ws: Vec<String> = words(name).collect();
            let has = |p: &str| ws.iter().any(|w| w.contains(p));
            let sensor = ws.iter().any(|w| {
                ["ft", "sensor", "camera", "cam", "led", "accelerometer", "imu", "optical", "laser"]
                    .contains(&w.as_str())
            });
            let score = if sensor {
                0
            } else if has("grasp") {
                5
            } else if has("tcp") {
                4
            } else if has("tool") || has("eef") || ws.iter().any(|w| w == "ee") || has("effector") {
                3
            } else if has("gripper") {
                2
            } else {
                0
            };
            if score > 0 {
                scored.push((score, order, name.clone()));
            }
            order += 1;
        }
        for &c in &model.link(l).children {
            if model.joint(parent_joint(model, c)).kind == JointKind::Fixed {
                queue.push_back(c);
            }
        }
    }
    scored.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    scored.into_iter().map(|(_, _, n)| n).collect()
}

/// The number of map samples at the default grid step.
fn default_samples(arm: &Arm) -> u128 {
    let o =
        BuildOptions { step_rad: arm.completion().kind().default_step_deg().to_radians(), ..BuildOptions::default() };
    arm.joints()
        .iter()
        .map(|j| {
            let step = match j.kind {
                ArmJointKind::Revolute => o.step_rad,
                ArmJointKind::Prismatic => o.step_m,
            };
            JointGrid::from_step(j.lower, j.upper, step).map_or(0, |g| g.count as u128)
        })
        .product()
}

/// The trunk between the root and `base`: a virtual base, a lifter, the waist.
fn trunk_report(model: &Model, base: LinkId) -> TrunkReport {
    let path = model.joints_between(model.root(), base).expect("every link lies below the root");
    let movable: Vec<JointId> = path.iter().copied().filter(|&j| is_movable(model, j)).collect();
    let mut used: Vec<JointId> = Vec::new();

    // A mobile base: prismatic x, y (z) and a rotation about z, world-aligned, from the root.
    let mut vb = VirtualBaseRoles::default();
    let mut vb_joints = Vec::new();
    for &j in &path {
        let joint = model.joint(j);
        let aligned = joint.origin.matrix3.abs_diff_eq(DMat3::IDENTITY, 1e-12);
        if joint.kind == JointKind::Fixed && aligned {
            continue;
        }
        if !aligned || joint.mimic.is_some() {
            break;
        }
        let a = joint.axis;
        let along = |v: DVec3| a.abs_diff_eq(v, 1e-12);
        let slot = match joint.kind {
            JointKind::Prismatic if along(DVec3::X) => &mut vb.x,
            JointKind::Prismatic if along(DVec3::Y) => &mut vb.y,
            JointKind::Prismatic if along(DVec3::Z) => &mut vb.z,
            JointKind::Revolute | JointKind::Continuous if along(DVec3::Z) => &mut vb.theta,
            _ => break,
        };
        if slot.is_some() {
            break;
        }
        *slot = Some(joint.name.clone());
        vb_joints.push(j);
        if joint.kind != JointKind::Prismatic {
            break;
        }
    }
    let virtual_base = if vb.x.is_some() && vb.y.is_some() && vb.theta.is_some() {
        vb.added = vb_joints.iter().any(|&j| model.joint(j).is_virtual);
        used.extend(&vb_joints);
        Some(vb)
    } else {
        None
    };

    // A parallelogram lifter: two consecutive independent revolute joints, each followed by its
    // mimic, verified by Lifter::new.
    let mut lifter = None;
    let independent: Vec<JointId> =
        movable.iter().copied().filter(|&j| model.joint(j).mimic.is_none() && !used.contains(&j)).collect();
    // The mimics on the path of each source joint, by their index in the path.
    let mut followers_of: HashMap<JointId, Vec<usize>> = HashMap::new();
    for (i, &j) in path.iter().enumerate() {
        if let Some(m) = model.joint(j).mimic {
            followers_of.entry(m.source).or_default().push(i);
        }
    }
    let mut tries = 0;
    for pair in independent.windows(2) {
        let (a, k) = (pair[0], pair[1]);
        let rotates = |j: JointId| matches!(model.joint(j).kind, JointKind::Revolute | JointKind::Continuous);
        if !(rotates(a) && rotates(k)) {
            continue;
        }
        let followers = |s: JointId| followers_of.get(&s).cloned().unwrap_or_default();
        let (fa, fk) = (followers(a), followers(k));
        if fa.is_empty() || fk.is_empty() {
            continue;
        }
        // Each try walks the lifter's chain: a few are plenty for any real trunk.
        tries += 1;
        if tries > 16 {
            break;
        }
        let last = *fa.iter().chain(&fk).max().expect("followers");
        let lifter_base = model.joint(a).parent;
        // The top: the child of the last joint, or a link fixed below it named like a top.
        let mut tops = vec![model.joint(path[last]).child];
        for &j in &path[last + 1..] {
            if model.joint(j).kind != JointKind::Fixed {
                break;
            }
            tops.push(model.joint(j).child);
        }
        let top = tops.iter().copied().find(|&l| words(&model.link(l).name).any(|w| w == "top")).unwrap_or(tops[0]);
        let vars = (model.joint(a).variables.first(), model.joint(k).variables.first());
        if let (Some(&va), Some(&vk)) = vars
            && Lifter::new(model, va, vk, lifter_base, top).is_ok()
        {
            lifter = Some(LifterProposal {
                ankle: model.joint(a).name.clone(),
                knee: model.joint(k).name.clone(),
                base_link: model.link(lifter_base).name.clone(),
                top_link: model.link(top).name.clone(),
            });
            used.extend([a, k]);
            used.extend(fa.iter().chain(&fk).map(|&i| path[i]));
            break;
        }
    }
    let waist: Vec<String> = movable
        .iter()
        .filter(|&&j| !used.contains(&j) && model.joint(j).mimic.is_none())
        .map(|&j| model.joint(j).name.clone())
        .collect();
    let mimics: Vec<String> = movable
        .iter()
        .filter(|&&j| !used.contains(&j) && model.joint(j).mimic.is_some())
        .map(|&j| model.joint(j).name.clone())
        .collect();
    TrunkReport {
        base_link: model.link(base).name.clone(),
        joints: movable.iter().map(|&j| JointInfo::new(model, j)).collect(),
        virtual_base,
        lifter,
        waist,
        mimics,
    }
}

/// A name on one line (control characters escaped), for comments.
fn one_line(s: &str) -> String {
    if s.chars().any(char::is_control) { s.escape_debug().to_string() } else { s.to_string() }
}

/// A TOML basic string.
fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A TOML key: bare when it can be.
fn toml_key(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        s.to_string()
    } else {
        toml_string(s)
    }
}

fn toml_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| toml_string(s)).collect();
    format!("[{}]", quoted.join(", "))
}

/// A TOML float that reads back to the same bits.
fn toml_float(x: f64) -> String {
    format!("{x:?}")
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmsFile;
    use ikseed_kinematics::LoadOptions;

    fn data(path: &str) -> String {
        format!("{}/../../data/robots/{path}", env!("CARGO_MANIFEST_DIR"))
    }

    fn load(path: &str) -> Model {
        Model::from_urdf_file(data(path), &LoadOptions::default()).unwrap()
    }

    /// Every arm of the bundled Seednoid is found as its hand-written arms.toml describes it.
    #[test]
    fn seednoid_arms_match_the_bundled_arms_file() {
        let model = load("seednoid/seednoid.urdf");
        let report = inspect(&model, None).unwrap();
        let file = ArmsFile::read(data("seednoid/arms.toml")).unwrap();
        assert_eq!(report.arms.len(), 2, "{:#?}", report.arms);
        for want in &file.arms {
            let got = report.arm(&want.name).unwrap_or_else(|| panic!("no arm '{}'", want.name));
            let p = got.proposal.as_ref().expect("a proposal");
            assert_eq!(p.problem, None);
            let d = &p.description;
            assert_eq!(d.base_link, want.base_link);
            assert_eq!(d.lower_arm_link, want.lower_arm_link);
            assert_eq!(d.wrist_center_link, want.wrist_center_link);
            assert_eq!(d.hand_link, want.hand_link);
            assert_eq!(d.grasp_link, want.grasp_link);
            assert_eq!(d.arm_joints, want.arm_joints);
            assert_eq!(d.wrist_joints, want.wrist_joints);
            assert_eq!(d.held_wrist_joints, want.held_wrist_joints);
        }
        let trunk = report.trunk.as_ref().unwrap();
        assert_eq!(trunk.base_link, "body_link");
        assert_eq!(trunk.waist, ["waist_y_joint", "waist_p_joint", "waist_r_joint"]);
        let lifter = trunk.lifter.as_ref().unwrap();
        assert_eq!(
            [&lifter.ankle, &lifter.knee, &lifter.base_link, &lifter.top_link],
            ["ankle_joint", "knee_joint", "lifter_base_link", "lifter_top_link"]
        );
        let vb = trunk.virtual_base.as_ref().unwrap();
        assert_eq!(
            [&vb.x, &vb.y, &vb.z, &vb.theta].map(|r| r.as_deref().unwrap()),
            ["base_x_joint", "base_y_joint", "base_z_joint", "base_theta_joint"]
        );
        assert!(!vb.added);
        // The draft reads back with both arms, each accepted by Arm::new.
        let draft = report.draft_arms_toml(Some("seednoid.urdf"));
        let back = ArmsFile::parse(&draft).unwrap();
        assert_eq!(back.arms.len(), 2);
        for a in &back.arms {
            Arm::new(&model, a).unwrap();
        }
        let value: toml::Value = toml::from_str(&draft).unwrap();
        assert_eq!(value["trunk"]["lifter"]["top_link"].as_str(), Some("lifter_top_link"));
        assert_eq!(value["trunk"]["virtual_base"]["theta"].as_str(), Some("base_theta_joint"));
    }

    /// The Panda's last three axes miss each other: no wrist, the miss distance reported, and a
    /// pose-map arm proposed.
    #[test]
    fn panda_has_no_spherical_wrist() {
        let model = load("panda/panda.urdf");
        let report = inspect(&model, None).unwrap();
        assert_eq!(report.arms.len(), 1);
        let arm = &report.arms[0];
        assert_eq!(arm.base_link, "panda_link0");
        assert_eq!(arm.joints.len(), 7);
        let WristSearch::NotSpherical(no) = &arm.wrist else { panic!("{:?}", arm.wrist) };
        assert_eq!(no.joints, ["panda_joint5", "panda_joint6", "panda_joint7"]);
        // Joints 5 and 6 meet; joint 7's axis is 0.088 m off: the point nearest all three is
        // 0.088/3 m from the first two axes and twice that from the third.
        assert_eq!(no.misses.len(), 3);
        for (got, want) in no.misses.iter().zip([0.088 / 3.0, 0.088 / 3.0, 0.176 / 3.0]) {
            assert!((got - want).abs() < 1e-12, "{:?}", no.misses);
        }
        assert_eq!(no.miss, Some(no.misses[2]));
        assert!(no.reason.contains("miss by 2.933e-2, 2.933e-2, 5.867e-2 m"), "{}", no.reason);
        let closest: Vec<f64> = no.closest.iter().map(|c| c.2).collect();
        assert!(closest[0] < 1e-12 && (closest[1] - 0.088).abs() < 1e-12, "{closest:?}");
        // The solver says the same of its first axis.
        let e = SphericalWrist::from_names(
            &model,
            "panda_link4",
            "panda_link7",
            ["panda_joint5", "panda_joint6", "panda_joint7"],
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("misses the wrist centre by 2.933e-2 m"), "{e}");
        // Proposed as a pose map instead: every joint up to the hand, the TCP as grasp link.
        let p = arm.proposal.as_ref().unwrap();
        assert_eq!(p.problem, None);
        let d = &p.description;
        assert_eq!(d.completion, crate::CompletionKind::PoseMap);
        assert_eq!((d.hand_link.as_str(), d.grasp_link.as_deref()), ("panda_link7", Some("panda_hand_tcp")));
        assert_eq!(d.arm_joints.len(), 7);
        assert!(d.lower_arm_link.is_empty() && d.wrist_joints.is_empty());
        assert_eq!(p.map_samples, Some(12 * 7 * 12 * 6 * 12 * 8 * 12), "30 degrees");
        assert_eq!(report.usable_arms().count(), 1);
        let draft = report.draft_arms_toml(None);
        assert!(draft.contains("# No spherical wrist (no three consecutive wrist axes meet"), "{draft}");
        let back = ArmsFile::parse(&draft).unwrap();
        assert_eq!(&back.arms[0], d);
        Arm::new(&model, &back.arms[0]).unwrap();
    }

    /// A single arm on a virtual base added at loading: the arm starts after the base's joints
    /// (there is no trunk to branch off), and its pose map is usable.
    #[test]
    fn a_single_arm_on_a_virtual_base_starts_after_it() {
        let options =
            LoadOptions { virtual_base: Some(ikseed_kinematics::VirtualBase::planar()), ..LoadOptions::default() };
        let model = Model::from_urdf_file(data("panda/panda.urdf"), &options).unwrap();
        let report = inspect(&model, None).unwrap();
        assert_eq!(report.arms.len(), 1);
        let arm = &report.arms[0];
        assert_eq!(arm.base_link, "panda_link0");
        let p = arm.proposal.as_ref().unwrap();
        assert_eq!((p.problem.as_deref(), p.description.arm_joints.len()), (None, 7), "{:?}", p.problem);
        assert!(report.virtual_base_added);
    }

    const TWO_ARMS: &str = r#"<robot name="twins">
      <link name="base"/><link name="torso"/>
      <joint name="lift" type="prismatic"><parent link="base"/><child link="torso"/>
        <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
      <link name="head"/>
      <joint name="neck" type="revolute"><parent link="torso"/><child link="head"/>
        <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      SIDE_L
      SIDE_R
    </robot>"#;

    /// One 6-DOF arm: three shoulder/elbow joints, then a wrist whose axes meet at `centre_at`
    /// (`first`: the first wrist joint's child origin; `none`: no link origin).
    fn arm_xml(p: &str, y: f64, centre_at: &str) -> String {
        let (o5, o6) = match centre_at {
            "first" => ("0 0 0", "0 0 0"),
            _ => ("0.03 0 -0.05", "-0.03 0 -0.04"),
        };
        let mut s = String::new();
        let joints = [
            ("torso", "s1", "revolute", format!("0 {y} 0.2"), "0 0 1"),
            ("s1", "s2", "revolute", "0 0 0".into(), "0 1 0"),
            ("s2", "elbow", "revolute", "0 0 -0.3".into(), "0 1 0"),
            ("elbow", "w1", "revolute", "0 0 -0.3".into(), "0 0 1"),
            ("w1", "w2", "revolute", o5.into(), "1 0 0"),
            ("w2", "hand", "continuous", o6.into(), "0 0 1"),
        ];
        for (parent, child, kind, xyz, axis) in joints {
            let limit = if kind == "continuous" {
                String::new()
            } else {
                r#"<limit lower="-2" upper="2" effort="1" velocity="1"/>"#.to_string()
            };
            let _ = write!(
                s,
                r#"<link name="{p}{child}"/><joint name="{p}{child}_joint" type="{kind}"><parent link="{pp}"/><child link="{p}{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>{limit}</joint>"#,
                pp = if parent == "torso" { parent.to_string() } else { format!("{p}{parent}") }
            );
        }
        let _ = write!(
            s,
            r#"<link name="{p}tool_tcp"/><joint name="{p}tcp_joint" type="fixed"><parent link="{p}hand"/><child link="{p}tool_tcp"/><origin xyz="0 0 -0.1"/></joint>"#
        );
        s
    }

    fn twins(centre_at: &str) -> String {
        TWO_ARMS.replace("SIDE_L", &arm_xml("l_", 0.2, centre_at)).replace("SIDE_R", &arm_xml("r_", -0.2, centre_at))
    }

    /// A trunk with two mirrored 6-DOF arms: both found, named left and right, usable as they
    /// are, the continuous wrist joint listed, the torso lift proposed as the waist.
    #[test]
    fn two_arms_are_found_and_named() {
        let model = Model::from_urdf_str(&twins("first"), &LoadOptions::default()).unwrap();
        let report = inspect(&model, None).unwrap();
        let names: Vec<&str> = report.arms.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(names, ["left", "right"]);
        for arm in &report.arms {
            let p = arm.proposal.as_ref().unwrap();
            assert_eq!(p.problem, None, "{}", p.toml);
            let s = &arm.name[..1];
            let d = &p.description;
            assert_eq!(d.base_link, "torso");
            assert_eq!(d.lower_arm_link, format!("{s}_elbow"));
            assert_eq!(d.wrist_center_link, format!("{s}_w1"));
            assert_eq!(d.hand_link, format!("{s}_hand"));
            assert_eq!(d.grasp_link.as_deref(), Some(format!("{s}_tool_tcp").as_str()));
            assert_eq!(d.arm_joints, [format!("{s}_s1_joint"), format!("{s}_s2_joint"), format!("{s}_elbow_joint")]);
            assert_eq!(d.wrist_joints, [format!("{s}_w1_joint"), format!("{s}_w2_joint"), format!("{s}_hand_joint")]);
            assert!(d.held_wrist_joints.is_empty());
            assert_eq!(arm.continuous_joints(), [format!("{s}_hand_joint")]);
        }
        let trunk = report.trunk.as_ref().unwrap();
        assert_eq!(trunk.waist, ["lift"]);
        assert!(trunk.virtual_base.is_none() && trunk.lifter.is_none());
        let draft = report.draft_arms_toml(None);
        assert_eq!(ArmsFile::parse(&draft).unwrap().arms.len(), 2);
        assert!(draft.contains("# continuous (no limits): l_hand_joint"), "{draft}");
        // With a base link given, it is every arm's base, and the torso lift becomes sampled.
        let report = inspect(&model, Some("base")).unwrap();
        let d = &report.arms[0].proposal.as_ref().unwrap().description;
        assert_eq!((d.base_link.as_str(), d.arm_joints[0].as_str()), ("base", "lift"));
        assert_eq!(report.arms[0].proposal.as_ref().unwrap().problem, None);
    }

    /// A wrist whose centre is no link's origin: the arm is left out of the draft with the fixed
    /// link to add, which makes it usable.
    #[test]
    fn a_missing_wrist_centre_link_is_explained_and_the_fix_works() {
        let urdf = twins("none");
        let model = Model::from_urdf_str(&urdf, &LoadOptions::default()).unwrap();
        let report = inspect(&model, None).unwrap();
        assert_eq!(report.arms.len(), 2);
        assert_eq!(report.usable_arms().count(), 0);
        let arm = report.arm("right").unwrap();
        let WristSearch::Spherical(w) = &arm.wrist else { panic!() };
        assert_eq!(w.centre_link, None);
        assert!((w.centre - DVec3::new(0.0, 0.0, -0.35)).length() < 1e-12, "{:?}", w.centre);
        let p = arm.proposal.as_ref().unwrap();
        assert!(p.problem.as_ref().unwrap().contains("add the fixed link 'r_elbow_wrist_center'"), "{:?}", p.problem);
        let draft = report.draft_arms_toml(None);
        assert!(matches!(ArmsFile::parse(&draft), Err(crate::ArmError::NoArms)), "{draft}");
        // Add both fixes: both arms become usable, with the new links.
        let fixes: String =
            report.arms.iter().map(|a| a.proposal.as_ref().unwrap().urdf_fix.clone().unwrap()).collect();
        let fixed = urdf.replace("</robot>", &format!("{fixes}</robot>"));
        let model = Model::from_urdf_str(&fixed, &LoadOptions::default()).unwrap();
        let report = inspect(&model, None).unwrap();
        assert_eq!(report.usable_arms().count(), 2);
        assert_eq!(
            report.arm("right").unwrap().proposal.as_ref().unwrap().description.wrist_center_link,
            "r_elbow_wrist_center"
        );
    }

    /// A gripper's revolute joint after the wrist (as in TALOS's reduced URDF) is not a wrist
    /// joint: the wrist before it is found, and the joint reported after it.
    #[test]
    fn a_gripper_joint_after_the_wrist_is_left_out_of_it() {
        let mut urdf = twins("first");
        for p in ["l_", "r_"] {
            let gripper = format!(
                r#"<link name="{p}finger"/><joint name="{p}gripper_joint" type="revolute"><parent link="{p}hand"/><child link="{p}finger"/><origin xyz="0 0.02 -0.05"/><axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>"#
            );
            urdf = urdf.replace("</robot>", &format!("{gripper}</robot>"));
        }
        let model = Model::from_urdf_str(&urdf, &LoadOptions::default()).unwrap();
        let report = inspect(&model, None).unwrap();
        assert_eq!(report.usable_arms().count(), 2);
        let arm = report.arm("left").unwrap();
        assert_eq!(arm.end_link, "l_finger");
        let WristSearch::Spherical(w) = &arm.wrist else { panic!("{:?}", arm.wrist) };
        assert_eq!(w.joints, ["l_w1_joint", "l_w2_joint", "l_hand_joint"]);
        assert_eq!(w.after, ["l_gripper_joint"]);
        let d = &arm.proposal.as_ref().unwrap().description;
        assert_eq!((d.hand_link.as_str(), d.grasp_link.as_deref()), ("l_hand", Some("l_tool_tcp")));
        let draft = report.draft_arms_toml(None);
        assert!(draft.contains("# after the wrist, not part of the arm: l_gripper_joint"), "{draft}");
        // Named otherwise, the same joint is the arm's last: no wrist ends there.
        let renamed = urdf.replace("gripper_joint", "roll_joint");
        let model = Model::from_urdf_str(&renamed, &LoadOptions::default()).unwrap();
        let report = inspect(&model, None).unwrap();
        assert!(matches!(report.arm("left").unwrap().wrist, WristSearch::NotSpherical(_)));
    }

    #[test]
    fn leaves_are_listed_and_bad_bases_named() {
        let model = Model::from_urdf_str(&twins("first"), &LoadOptions::default()).unwrap();
        let report = inspect(&model, None).unwrap();
        let head = report.chains.iter().find(|c| c.leaves == ["head"]).unwrap();
        assert_eq!(head.joints, ["lift", "neck"]);
        let tcp = report.chains.iter().find(|c| c.leaves == ["l_tool_tcp"]).unwrap();
        assert_eq!(tcp.joints.len(), 7);
        let e = inspect(&model, Some("nope")).unwrap_err().to_string();
        assert!(e.contains("'nope'") && e.contains("'base'"), "{e}");
        // No limb: no arm, and a note that says why.
        let small = Model::from_urdf_str(
            TWO_ARMS.replace("SIDE_L", "").replace("SIDE_R", "").as_str(),
            &LoadOptions::default(),
        )
        .unwrap();
        let report = inspect(&small, None).unwrap();
        assert!(report.arms.is_empty() && report.trunk.is_none());
        assert!(report.notes.iter().any(|n| n.starts_with("no arm")), "{:?}", report.notes);
    }

    #[test]
    fn names_split_into_words() {
        let w = |s: &str| words(s).collect::<Vec<_>>();
        assert_eq!(w("LeftWristYaw"), ["left", "wrist", "yaw"]);
        assert_eq!(w("r_shoulder_p_joint"), ["r", "shoulder", "p", "joint"]);
        assert_eq!(w("LARM_JOINT0"), ["larm", "joint0"]);
        assert_eq!(w("arm_left_1_joint"), ["arm", "left", "1", "joint"]);
    }

    #[test]
    fn toml_strings_escape() {
        assert_eq!(toml_string("a\"b\\c\u{1}"), "\"a\\\"b\\\\c\\u0001\"");
        assert_eq!(toml_key("r_wrist-p"), "r_wrist-p");
        assert_eq!(toml_key("a.b"), "\"a.b\"");
    }
}
