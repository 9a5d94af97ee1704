//! The tables of `docs/benchmarks.md`, one per layer, rendered from the bench summary
//! (`target/xtask/bench-summary.json`).
//!
//! [`TABLES`] is the spec: per layer, rows of what is measured, where ikseed's figure comes from
//! (a criterion median, or a number the bench target prints), optionally a peer's figure (a
//! number in a peer script's raw output) or another ikseed figure to compare with, and the
//! target. `cargo xtask bench` and `cargo xtask bench-docs` rewrite the text between
//! `<!-- bench-table:KEY -->` and `<!-- /bench-table -->` in the document with the rendered
//! table of that key, and leave everything outside the markers alone.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::peers;
use crate::summary::Summary;

/// Whose printed output a figure is read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum From {
    /// A peer's raw output ([`crate::peers::PEERS`] key).
    Peer(&'static str),
    /// A bench target's standard output (its printed reports).
    Bench(&'static str),
}

/// The unit a printed number is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Nanoseconds.
    Ns,
    /// Microseconds.
    Us,
    /// Milliseconds.
    Ms,
    /// A percentage.
    Percent,
    /// Millions of samples per second.
    MSamplesPerS,
    /// Bytes per sample.
    BytesPerSample,
    /// Gibibytes.
    GiB,
}

/// Where on a line the number is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// The first number after this text (after the line's prefix; `""`: right after it).
    After(&'static str),
    /// The last number before this text.
    Before(&'static str),
}

/// Where a figure comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// A criterion median (benchmark id `group/function`), divided by `per` (a run of 300
    /// generations per generation, four evaluations per evaluation).
    Median { id: &'static str, per: f64 },
    /// A markdown table row of an output: the first row whose first cells read `row` (cells
    /// separated by `|`), the first number in cell `col` (0-based).
    Cell { from: From, row: &'static str, col: usize, unit: Unit },
    /// A line of an output: the first line, after the first line that starts with `section`
    /// (`""`: from the start), that starts with `line` (leading spaces ignored).
    Line { from: From, section: &'static str, line: &'static str, key: Key, unit: Unit },
}

const fn median(id: &'static str) -> Source {
    Source::Median { id, per: 1.0 }
}
const fn median_per(id: &'static str, per: f64) -> Source {
    Source::Median { id, per }
}
const fn cell(from: From, row: &'static str, col: usize, unit: Unit) -> Source {
    Source::Cell { from, row, col, unit }
}
const fn line(from: From, line: &'static str, key: Key, unit: Unit) -> Source {
    Source::Line { from, section: "", line, key, unit }
}
const fn line_in(from: From, section: &'static str, line: &'static str, key: Key, unit: Unit) -> Source {
    Source::Line { from, section, line, key, unit }
}

/// What a row's ikseed figure is held against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Test {
    /// No target.
    None,
    /// ikseed's figure over the peer's at most this.
    RatioAtMost(f64),
    /// ikseed's figure at most this (ns for times).
    AtMost(f64),
    /// ikseed's figure at least this.
    AtLeast(f64),
}

/// A row's target: its text and its test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// As the table shows it.
    pub text: &'static str,
    /// How the figure is checked against it.
    pub test: Test,
}

const NO_GOAL: Goal = Goal { text: "", test: Test::None };
const fn ratio_at_most(text: &'static str, x: f64) -> Goal {
    Goal { text, test: Test::RatioAtMost(x) }
}
const fn at_most(text: &'static str, x: f64) -> Goal {
    Goal { text, test: Test::AtMost(x) }
}
const fn at_least(text: &'static str, x: f64) -> Goal {
    Goal { text, test: Test::AtLeast(x) }
}

/// The figure a row compares with: a peer's, or another of ikseed's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peer {
    /// What it is (after the peer's name, for a peer).
    pub what: &'static str,
    /// Where it comes from.
    pub source: Source,
}

/// One row of a table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// What is measured.
    pub what: &'static str,
    /// ikseed's figure.
    pub ours: Source,
    /// The figure it is compared with.
    pub peer: Option<Peer>,
    /// The target.
    pub goal: Goal,
    /// The command that reproduces ikseed's figure, when it is not the default
    /// (`cargo xtask bench --layer LAYER`, with `-- --exact ID` for a median).
    pub command: Option<&'static str>,
}

const fn row(what: &'static str, ours: Source) -> Row {
    Row { what, ours, peer: None, goal: NO_GOAL, command: None }
}

impl Row {
    const fn vs(self, what: &'static str, source: Source) -> Row {
        Row { peer: Some(Peer { what, source }), ..self }
    }
    const fn goal(self, goal: Goal) -> Row {
        Row { goal, ..self }
    }
    const fn command(self, command: &'static str) -> Row {
        Row { command: Some(command), ..self }
    }
}

/// One table of the document.
#[derive(Debug, Clone, Copy)]
pub struct Table {
    /// Its marker key (`<!-- bench-table:KEY -->`).
    pub key: &'static str,
    /// The bench target that measures it (`cargo xtask bench --layer TARGET`).
    pub target: &'static str,
    /// Its rows.
    pub rows: &'static [Row],
}

const PIN: From = From::Peer("pinocchio_cpp");
const RTB: From = From::Peer("rtb");
const TRACIK: From = From::Peer("tracik_speed");
const PYGAD: From = From::Peer("pygad");
const COAL: From = From::Peer("coal");
const IK: From = From::Bench("ik");
const REACH: From = From::Bench("reach");

const PIN_TIP: &str = "forwardKinematics + updateFramePlacement(tip)";
const PIN_WORLD: &str = "computeFrameJacobian(LOCAL_WORLD_ALIGNED) 6x7";
const PIN_LOCAL: &str = "computeFrameJacobian(LOCAL) 6x7 (includes FK)";
const PIN_ALL: &str = "framesForwardKinematics (all frames)";
const RTB_LM: &str = "rtb ik_LM tol=5e-11 seed=random";
const TRACIK_5MS: &str = "TRAC-IK Speed 5ms seed=random";
const PYGAD_BATCH: &str = "batch (50/call)";
const COAL_HULLS: &str = "coal convex hulls:";
const FRONT_GRASP: Source = median("seed/front_grasp_50x300");
const LONG: &str = "IKSEED_BENCH_LONG=1 cargo xtask bench --layer reach";

/// The spec: every table of `docs/benchmarks.md`.
pub const TABLES: &[Table] = &[
    Table {
        key: "robots",
        target: "seed",
        rows: &[
            row("Seednoid front grasp, warm (bundled; the reference)", FRONT_GRASP),
            row("PR2 front grasp, warm", median("seed/pr2_front_grasp_50x300_warm"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 1.5", 1.5)),
            row("PR2 front grasp, cold (first run)", median("seed/pr2_front_grasp_50x300_cold"))
                .goal(at_most("< 5 s", 5e9)),
            row("TIAGo++ front grasp, warm", median("seed/tiago_front_grasp_50x300_warm"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 1.5", 1.5)),
            row("TIAGo++ front grasp, cold (first run)", median("seed/tiago_front_grasp_50x300_cold"))
                .goal(at_most("< 5 s", 5e9)),
            row("TALOS front grasp, warm", median("seed/talos_front_grasp_50x300_warm"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 1.5", 1.5)),
            row("TALOS front grasp, cold (first run)", median("seed/talos_front_grasp_50x300_cold"))
                .goal(at_most("< 5 s", 5e9)),
        ],
    },
    Table {
        key: "kinematics",
        target: "kinematics",
        rows: &[
            row("Panda tip FK", median("kinematics/panda/fk_tip"))
                .vs("`forwardKinematics` + `updateFramePlacement`", cell(PIN, PIN_TIP, 1, Unit::Ns))
                .goal(ratio_at_most("<= 0.5", 0.5)),
            row("Panda world-frame Jacobian 6x7, incl. FK", median("kinematics/panda/jacobian_world"))
                .vs("`computeFrameJacobian` (LOCAL_WORLD_ALIGNED)", cell(PIN, PIN_WORLD, 1, Unit::Ns))
                .goal(ratio_at_most("<= 0.5", 0.5)),
            row("Panda local-frame Jacobian 6x7, incl. FK", median("kinematics/panda/jacobian_local"))
                .vs("`computeFrameJacobian` (LOCAL)", cell(PIN, PIN_LOCAL, 1, Unit::Ns)),
            row("Panda all links", median("kinematics/panda/fk_all_links"))
                .vs("`framesForwardKinematics`", cell(PIN, PIN_ALL, 1, Unit::Ns)),
            row("Seednoid arm (8 joints) tip FK", median("kinematics/seednoid_arm/fk_tip")),
            row("Seednoid arm world-frame Jacobian", median("kinematics/seednoid_arm/jacobian_world")),
            row("Seednoid arm local-frame Jacobian", median("kinematics/seednoid_arm/jacobian_local")),
            row(
                "Seednoid arm + waist + lifter + base (19 joints) tip FK",
                median("kinematics/seednoid_arm_waist_lifter_base/fk_tip"),
            ),
            row(
                "Seednoid arm + waist + lifter + base world-frame Jacobian",
                median("kinematics/seednoid_arm_waist_lifter_base/jacobian_world"),
            ),
            row(
                "Seednoid arm + waist + lifter + base local-frame Jacobian",
                median("kinematics/seednoid_arm_waist_lifter_base/jacobian_local"),
            ),
            row("Seednoid all 58 links", median("kinematics/seednoid/fk_all_links")),
            row("Seednoid wrist solve, both branches", median("kinematics/seednoid_wrist/solve")),
            row("Seednoid wrist solve within the limits", median("kinematics/seednoid_wrist/solve_within"))
                .vs("ikseed, both branches unfiltered", median("kinematics/seednoid_wrist/solve")),
        ],
    },
    Table {
        key: "goodness",
        target: "goodness",
        rows: &[
            row("Panda (7): paper goodness, incl. Jacobian", median("goodness/panda7/paper")),
            row("Panda: four at once, per evaluation", median_per("goodness/panda7/paper_batch4", 4.0))
                .vs("ikseed, one at a time", median("goodness/panda7/paper")),
            row("Panda: Yoshikawa", median("goodness/panda7/yoshikawa")),
            row("Panda: TRAC-IK Manip1", median("goodness/panda7/trac_ik_manip1")),
            row("Panda: inverse condition number", median("goodness/panda7/inverse_condition")),
            row("Panda: Jacobian alone", median("goodness/panda7/jacobian_only")),
            row("Panda: Gram + Cholesky kernel (not used)", median("goodness/panda7/paper_gram_cholesky"))
                .vs("ikseed, the modified Gram-Schmidt kernel", median("goodness/panda7/paper_of_jacobian")),
            row("Seednoid arm (8): paper goodness", median("goodness/seednoid_arm8/paper")),
            row("Seednoid arm: four at once, per evaluation", median_per("goodness/seednoid_arm8/paper_batch4", 4.0))
                .vs("ikseed, one at a time", median("goodness/seednoid_arm8/paper")),
            row("Seednoid arm: Yoshikawa", median("goodness/seednoid_arm8/yoshikawa")),
            row("Seednoid arm: TRAC-IK Manip1", median("goodness/seednoid_arm8/trac_ik_manip1")),
            row("Seednoid arm: inverse condition number", median("goodness/seednoid_arm8/inverse_condition")),
            row("Seednoid arm: Jacobian alone", median("goodness/seednoid_arm8/jacobian_only")),
            row(
                "Seednoid arm: Gram + Cholesky kernel (not used)",
                median("goodness/seednoid_arm8/paper_gram_cholesky"),
            )
            .vs("ikseed, the modified Gram-Schmidt kernel", median("goodness/seednoid_arm8/paper_of_jacobian")),
            row("Seednoid arm + waist (11): paper goodness", median("goodness/seednoid_arm8_waist3/paper")),
            row(
                "Seednoid arm + waist: four at once, per evaluation",
                median_per("goodness/seednoid_arm8_waist3/paper_batch4", 4.0),
            )
            .vs("ikseed, one at a time", median("goodness/seednoid_arm8_waist3/paper")),
            row("Both hands, minimum of two tips: paper goodness", median("goodness/seednoid_two_hands_min/paper")),
            row(
                "Both hands: four at once, per evaluation",
                median_per("goodness/seednoid_two_hands_min/paper_batch4", 4.0),
            )
            .vs("ikseed, one at a time", median("goodness/seednoid_two_hands_min/paper")),
        ],
    },
    Table {
        key: "ik",
        target: "ik",
        rows: &[
            row("Panda IK, mean per solve (random seeds)", median("ik/panda/default/per_solve"))
                .vs("`ik_LM`, tol 5e-11, mean", cell(RTB, RTB_LM, 4, Unit::Us))
                .goal(ratio_at_most("<= 0.2", 0.2)),
            row("Panda IK, mean per solve (random seeds)", median("ik/panda/default/per_solve"))
                .vs("Speed, 5 ms, mean", cell(TRACIK, TRACIK_5MS, 4, Unit::Us))
                .goal(ratio_at_most("<= 0.1", 0.1)),
            row("Panda IK success (1e-5, random seeds)", cell(IK, "panda | default", 2, Unit::Percent))
                .vs("`ik_LM`, tol 5e-11", cell(RTB, RTB_LM, 1, Unit::Percent))
                .goal(at_least(">= 99.9%", 99.9)),
            row("Panda IK success (1e-5, random seeds)", cell(IK, "panda | default", 2, Unit::Percent))
                .vs("Speed, 5 ms", cell(TRACIK, TRACIK_5MS, 1, Unit::Percent))
                .goal(at_least(">= 99.9%", 99.9)),
            row("Seednoid arm (8 joints), per solve", median("ik/seednoid_arm/default/per_solve")),
            row(
                "Seednoid arm + waist + lifter + planar base, per solve",
                median("ik/seednoid_arm_trunk_base/default/per_solve"),
            ),
            row(
                "Seednoid both hands with the trunk (21 joints), per solve",
                median("ik/seednoid_two_hands/default/per_solve"),
            )
            .goal(at_most("< 1 ms", 1e6)),
            row(
                "Seednoid both hands with the trunk, success",
                cell(IK, "seednoid_two_hands | default", 2, Unit::Percent),
            )
            .goal(at_least(">= 99.9%", 99.9)),
            row("Panda, clamping instead of the active set", median("ik/panda/clamp_only/per_solve"))
                .vs("ikseed, the default solver", median("ik/panda/default/per_solve")),
            row("Panda, rtb's damping `lambda = E`", median("ik/panda/rtb_chan_E/per_solve"))
                .vs("ikseed, the default solver", median("ik/panda/default/per_solve")),
            row("Panda, Sugihara's damping `E + 1e-3`", median("ik/panda/sugihara_E+1e-3/per_solve"))
                .vs("ikseed, the default solver", median("ik/panda/default/per_solve")),
            row(
                "Panda IK success without restarts (100 iterations)",
                cell(IK, "panda | no_restarts_100", 2, Unit::Percent),
            )
            .vs("ikseed, with restarts", cell(IK, "panda | default", 2, Unit::Percent)),
            row(
                "Panda, the 1000 targets as one batch on both cores",
                median("ik/panda/default/batch_of_1000_all_threads"),
            ),
            row(
                "one tip's damped normal equations (6 x 6), the solver's fixed-size Cholesky",
                median("ik/linalg/6x6/ikseed_cholesky_fixed"),
            )
            .vs("faer 0.24 `llt`, in place, preallocated", median("ik/linalg/6x6/faer_llt_in_place")),
            row("the same, the solver's run-time-size Cholesky", median("ik/linalg/6x6/ikseed_cholesky"))
                .vs("faer 0.24 `Mat::llt` + `solve`", median("ik/linalg/6x6/faer_llt_solve")),
            row("two tips' (12 x 12), the solver's run-time-size Cholesky", median("ik/linalg/12x12/ikseed_cholesky"))
                .vs("faer 0.24 `llt`, in place, preallocated", median("ik/linalg/12x12/faer_llt_in_place")),
            row("the same", median("ik/linalg/12x12/ikseed_cholesky"))
                .vs("faer 0.24 `Mat::llt` + `solve`", median("ik/linalg/12x12/faer_llt_solve")),
        ],
    },
    Table {
        key: "reach",
        target: "reach",
        rows: &[
            row("build, 2 degrees (13.7 M samples), criterion", median("reach/build/right arm 2 deg")),
            row(
                "build throughput, 2 degrees (child process)",
                line(REACH, "reach/build/2deg (child process):", Key::Before("M samples/s"), Unit::MSamplesPerS),
            )
            .goal(at_least(">= 50 M samples/s", 50.0)),
            row(
                "peak memory of the 2-degree build (VmHWM)",
                line(REACH, "reach/build/2deg (child process):", Key::After("(VmHWM)"), Unit::GiB),
            ),
            row("file size, 2 degrees", line(REACH, "2deg:", Key::Before("bytes/sample"), Unit::BytesPerSample))
                .goal(at_most("<= 2 bytes/sample", 2.0)),
            row("open, 2 degrees", median("reach/2deg/open")).goal(at_most("< 10 ms", 1e7)),
            row(
                "radius query, r = 1 cm, median of 6000 calls",
                line(REACH, "reach/2deg/query r=1cm:", Key::After("median"), Unit::Us),
            )
            .goal(at_most("< 20 us", 20e3)),
            row("radius query, r = 1 cm, p99", line(REACH, "reach/2deg/query r=1cm:", Key::After("p99"), Unit::Us)),
            row("radius query, r = 1 cm, criterion", median("reach/2deg/query r=1cm")),
            row(
                "provider (query + wrist solves), r = 1 cm, median",
                line(REACH, "reach/2deg/provider r=1cm:", Key::After("median"), Unit::Us),
            ),
            row("provider, r = 1 cm, p99", line(REACH, "reach/2deg/provider r=1cm:", Key::After("p99"), Unit::Us)),
            row("provider, r = 1 cm, criterion", median("reach/2deg/provider r=1cm")),
            row(
                "Panda pose map, build, 30 degrees (7.0 M samples), criterion",
                median("reach/build/panda pose map 30 deg"),
            ),
            row(
                "Panda pose map, build throughput (child process)",
                line(
                    REACH,
                    "reach/build/panda-pose-30deg (child process):",
                    Key::Before("M samples/s"),
                    Unit::MSamplesPerS,
                ),
            )
            .goal(at_least(">= 50 M samples/s", 50.0)),
            row(
                "Panda pose map, file size",
                line(REACH, "panda-pose-30deg:", Key::Before("bytes/sample"), Unit::BytesPerSample),
            )
            .goal(at_most("<= 2 bytes/sample", 2.0)),
            row(
                "Panda pose map, radius query, r = 5 cm, median",
                line(REACH, "reach/panda-pose-30deg/query r=5cm:", Key::After("median"), Unit::Us),
            ),
            row(
                "Panda pose map, provider (query, 30-degree test, local IKs), r = 5 cm, median",
                line(REACH, "reach/panda-pose-30deg/provider r=5cm:", Key::After("median"), Unit::Us),
            ),
            row(
                "Panda pose map, provider, r = 5 cm, p99",
                line(REACH, "reach/panda-pose-30deg/provider r=5cm:", Key::After("p99"), Unit::Us),
            ),
            row("Panda pose map, provider, r = 5 cm, criterion", median("reach/panda-pose-30deg/provider r=5cm")),
            row(
                "Panda pose map, random reachable poses with a candidate",
                line(REACH, "reach/panda-pose-30deg/found r=5cm:", Key::After(""), Unit::Percent),
            ),
            row(
                "build throughput, 1e9 samples (child process)",
                line(REACH, "reach/build/1e9 (child process):", Key::Before("M samples/s"), Unit::MSamplesPerS),
            )
            .goal(at_least(">= 50 M samples/s", 50.0))
            .command(LONG),
            row(
                "peak memory of the 1e9-sample build (VmHWM)",
                line(REACH, "reach/build/1e9 (child process):", Key::After("(VmHWM)"), Unit::GiB),
            )
            .goal(at_most("<= 8 GiB", 8.0))
            .command(LONG),
            row("file size, 1e9 samples", line(REACH, "1e9:", Key::Before("bytes/sample"), Unit::BytesPerSample))
                .goal(at_most("<= 2 bytes/sample", 2.0))
                .command(LONG),
            row("open, 1e9 samples", median("reach/1e9/open")).goal(at_most("< 10 ms", 1e7)).command(LONG),
            row(
                "radius query, 1e9 samples, r = 1 cm, median",
                line(REACH, "reach/1e9/query r=1cm:", Key::After("median"), Unit::Us),
            )
            .command(LONG),
            row(
                "provider, 1e9 samples, r = 1 cm, median",
                line(REACH, "reach/1e9/provider r=1cm:", Key::After("median"), Unit::Us),
            )
            .command(LONG),
        ],
    },
    Table {
        key: "collision",
        target: "collision",
        rows: &[
            row(
                "Seednoid self + table, in collision, mixed states",
                median("collision/seednoid_self_table/in_collision/mixed"),
            )
            .goal(at_most("< 5 us", 5e3)),
            row(
                "Seednoid self + table, in collision, collision-free states",
                median("collision/seednoid_self_table/in_collision/free"),
            )
            .goal(at_most("< 5 us", 5e3)),
            row(
                "Seednoid self + table, minimum distance, mixed",
                median("collision/seednoid_self_table/min_distance/mixed"),
            ),
            row(
                "Seednoid self + table, minimum distance, free",
                median("collision/seednoid_self_table/min_distance/free"),
            ),
            row("Seednoid self, in collision, mixed", median("collision/seednoid_self/in_collision/mixed")),
            row("Seednoid self, in collision, free", median("collision/seednoid_self/in_collision/free")),
            row("Seednoid self, minimum distance, mixed", median("collision/seednoid_self/min_distance/mixed")),
            row("Seednoid self, minimum distance, free", median("collision/seednoid_self/min_distance/free")),
            row(
                "Panda, example-robot-data's meshes as convex hulls, in collision, mixed",
                median("collision/panda_erd_meshes/in_collision/mixed"),
            )
            .vs(
                "convex hulls, `computeCollisions`",
                line_in(COAL, COAL_HULLS, "computeCollisions (stop at first) mixed:", Key::After(""), Unit::Ns),
            ),
            row("Panda meshes, in collision, free", median("collision/panda_erd_meshes/in_collision/free")).vs(
                "convex hulls, `computeCollisions`",
                line_in(COAL, COAL_HULLS, "computeCollisions (stop at first) free:", Key::After(""), Unit::Ns),
            ),
            row("Panda meshes, minimum distance, mixed", median("collision/panda_erd_meshes/min_distance/mixed")).vs(
                "convex hulls, `computeDistances`",
                line_in(COAL, COAL_HULLS, "computeDistances mixed:", Key::After(""), Unit::Ns),
            ),
            row("Panda meshes, minimum distance, free", median("collision/panda_erd_meshes/min_distance/free")).vs(
                "convex hulls, `computeDistances`",
                line_in(COAL, COAL_HULLS, "computeDistances free:", Key::After(""), Unit::Ns),
            ),
        ],
    },
    Table {
        key: "ga",
        target: "ga",
        rows: &[
            row(
                "GA overhead per generation (paper preset, 50 x 300)",
                median_per("ga/pygad_preset_50x300_sphere6", 300.0),
            )
            .vs("batch fitness, per generation", cell(PYGAD, PYGAD_BATCH, 2, Unit::Us)),
            row("the same on one thread", median_per("ga/pygad_preset_50x300_sphere6_1thread", 300.0))
                .vs("batch fitness, per generation", cell(PYGAD, PYGAD_BATCH, 2, Unit::Us)),
            row(
                "the same inside a 2-thread pool",
                median_per("ga/pygad_preset_50x300_sphere6_2threads_install", 300.0),
            )
            .vs("batch fitness, per generation", cell(PYGAD, PYGAD_BATCH, 2, Unit::Us)),
            row(
                "the same with a per-generation callback",
                median_per("ga/pygad_preset_50x300_sphere6_callback", 300.0),
            )
            .vs("batch fitness, per generation", cell(PYGAD, PYGAD_BATCH, 2, Unit::Us)),
            row("PyGAD's additive mutation, one thread", median_per("ga/pygad_additive_50x300_sphere6_1thread", 300.0))
                .vs("batch fitness, per generation", cell(PYGAD, PYGAD_BATCH, 2, Unit::Us)),
        ],
    },
    Table {
        key: "optimizer",
        target: "seed",
        rows: &[
            row(
                "front grasp: CMA-ES to 99.5% of the GA's final fitness (median, GA seeds 1-5)",
                median("seed/ttq_front_grasp_cmaes_to_99.5"),
            )
            .vs("the GA's whole run (paper setting)", median("seed/ttq_front_grasp_ga_whole_run"))
            .goal(ratio_at_most("<= 0.1", 0.1)),
            row("pouring: CMA-ES to 99.5%", median("seed/ttq_pouring_cmaes_to_99.5"))
                .vs("the GA's whole run", median("seed/ttq_pouring_ga_whole_run"))
                .goal(ratio_at_most("<= 0.1", 0.1)),
            row("PR2 front grasp: CMA-ES to 99.5%", median("seed/ttq_pr2_front_grasp_cmaes_to_99.5"))
                .vs("the GA's whole run", median("seed/ttq_pr2_front_grasp_ga_whole_run"))
                .goal(ratio_at_most("<= 0.2", 0.2)),
            row("TALOS front grasp: CMA-ES to 99.5%", median("seed/ttq_talos_front_grasp_cmaes_to_99.5"))
                .vs("the GA's whole run", median("seed/ttq_talos_front_grasp_ga_whole_run"))
                .goal(ratio_at_most("<= 0.2", 0.2)),
            row("TIAGo++ front grasp: CMA-ES to 99.5%", median("seed/ttq_tiago_front_grasp_cmaes_to_99.5"))
                .vs("the GA's whole run", median("seed/ttq_tiago_front_grasp_ga_whole_run"))
                .goal(ratio_at_most("<= 0.2", 0.2)),
            row(
                "front grasp, targets moved 2 cm: warm-started CMA-ES to 99.5% of the GA's final on the moved scenario",
                median("seed/ttq_front_grasp_moved_2cm_warm_cmaes_to_99.5"),
            )
            .vs("the GA's whole run on the moved scenario", median("seed/ttq_front_grasp_moved_2cm_ga_whole_run"))
            .goal(ratio_at_most("<= 0.02", 0.02)),
            row(
                "front grasp: CMA-ES without the coarse search to 99.5%",
                median("seed/ttq_front_grasp_cmaes_fine_only_to_99.5"),
            )
            .vs("the GA's whole run", median("seed/ttq_front_grasp_ga_whole_run")),
            row(
                "pouring: CMA-ES without the coarse search to 99.5%",
                median("seed/ttq_pouring_cmaes_fine_only_to_99.5"),
            )
            .vs("the GA's whole run", median("seed/ttq_pouring_ga_whole_run")),
            row("front grasp: CMA-ES's whole run, until converged", median("seed/ttq_front_grasp_cmaes_whole_run"))
                .vs("the GA's whole run", median("seed/ttq_front_grasp_ga_whole_run")),
            row("pouring: CMA-ES's whole run", median("seed/ttq_pouring_cmaes_whole_run"))
                .vs("the GA's whole run", median("seed/ttq_pouring_ga_whole_run")),
            row("PR2 front grasp: CMA-ES's whole run", median("seed/ttq_pr2_front_grasp_cmaes_whole_run"))
                .vs("the GA's whole run", median("seed/ttq_pr2_front_grasp_ga_whole_run")),
            row("TALOS front grasp: CMA-ES's whole run", median("seed/ttq_talos_front_grasp_cmaes_whole_run"))
                .vs("the GA's whole run", median("seed/ttq_talos_front_grasp_ga_whole_run")),
            row("TIAGo++ front grasp: CMA-ES's whole run", median("seed/ttq_tiago_front_grasp_cmaes_whole_run"))
                .vs("the GA's whole run", median("seed/ttq_tiago_front_grasp_ga_whole_run")),
            row(
                "front grasp: CMA-ES's whole run with the robust fitness",
                median("seed/ttq_front_grasp_cmaes_robust_whole_run"),
            )
            .vs("the GA's whole run (the paper's fitness)", median("seed/ttq_front_grasp_ga_whole_run")),
            row(
                "pouring: CMA-ES's whole run with the robust fitness",
                median("seed/ttq_pouring_cmaes_robust_whole_run"),
            )
            .vs("the GA's whole run (the paper's fitness)", median("seed/ttq_pouring_ga_whole_run")),
        ],
    },
    Table {
        key: "robust",
        target: "seed",
        rows: &[
            row("front grasp, 50 x 300, robust fitness (12 copies)", median("seed/front_grasp_50x300_robust"))
                .vs("the paper's fitness", FRONT_GRASP)
                .goal(ratio_at_most("<= 3", 3.0)),
            row("pouring, 50 x 300, robust fitness (18 copies)", median("seed/pouring_50x300_robust"))
                .vs("the paper's fitness", median("seed/pouring_50x300"))
                .goal(ratio_at_most("<= 3", 3.0)),
            row("front grasp, CMA-ES, robust fitness", median("seed/front_grasp_cmaes_robust"))
                .vs("the paper's GA and fitness", FRONT_GRASP),
            row("pouring, CMA-ES, robust fitness", median("seed/pouring_cmaes_robust"))
                .vs("the paper's GA and fitness", median("seed/pouring_50x300")),
        ],
    },
    Table {
        key: "viz",
        target: "viz",
        rows: &[
            row("front grasp: the robot's geometry (SeedView::new)", median("viz/front_grasp_geometry")),
            row("front grasp: poses.svg (2 steps x 3 views)", median("viz/front_grasp_poses_svg")),
            row("front grasp: scene.glb", median("viz/front_grasp_scene_glb")),
            row("front grasp: all pictures, after the GA", median("viz/front_grasp_all_pictures"))
                .vs("ikseed seed, front grasp 50 x 300", FRONT_GRASP)
                .goal(ratio_at_most("< 0.05", 0.05)),
            row("pouring: all pictures (4 steps)", median("viz/pouring_all_pictures"))
                .vs("ikseed seed, pouring 50 x 300", median("seed/pouring_50x300"))
                .goal(ratio_at_most("< 0.05", 0.05)),
            row("TALOS front grasp: all pictures (meshes)", median("viz/talos_front_grasp_all_pictures"))
                .vs("ikseed seed, TALOS front grasp warm", median("seed/talos_front_grasp_50x300_warm"))
                .goal(ratio_at_most("< 0.05", 0.05)),
        ],
    },
    Table {
        key: "seed",
        target: "seed",
        rows: &[
            row("front grasp, 50 x 300 (2 targets)", FRONT_GRASP).goal(at_most("< 0.5 s", 5e8)),
            row("pouring, 50 x 300 (8 targets, both arms)", median("seed/pouring_50x300")).goal(at_most("< 2 s", 2e9)),
            row("front grasp, candidates within 7 mm", median("seed/front_grasp_50x300_radius_7mm"))
                .vs("ikseed, within 1 cm (the paper's)", FRONT_GRASP),
            row("front grasp, candidates within 5 mm", median("seed/front_grasp_50x300_radius_5mm"))
                .vs("ikseed, within 1 cm (the paper's)", FRONT_GRASP),
        ],
    },
    Table {
        key: "pose-maps",
        target: "seed",
        rows: &[
            row("Seednoid front grasp, warm (spherical wrist; the reference)", FRONT_GRASP),
            row("dual-Panda front grasp, warm (pose maps)", median("seed/dual_panda_front_grasp_50x300"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 3", 3.0)),
            row("dual-Panda box lift, warm (both arms)", median("seed/dual_panda_box_lift_50x300"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 3", 3.0)),
            row("UR5 front grasp, warm (example-robot-data)", median("seed/ur5_front_grasp_50x300_warm"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 3", 3.0)),
            row("UR5 front grasp, cold (first run)", median("seed/ur5_front_grasp_50x300_cold"))
                .goal(at_most("< 5 s", 5e9)),
            row("xArm7 front grasp, warm (example-robot-data)", median("seed/xarm7_front_grasp_50x300_warm"))
                .vs("Seednoid front grasp, warm", FRONT_GRASP)
                .goal(ratio_at_most("< 3", 3.0)),
            row("xArm7 front grasp, cold (first run)", median("seed/xarm7_front_grasp_50x300_cold"))
                .goal(at_most("< 5 s", 5e9)),
        ],
    },
];

/// A measured value in its base unit (ns for times).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Value {
    x: f64,
    unit: Unit,
}

impl Value {
    fn time(ns: f64) -> Value {
        Value { x: ns, unit: Unit::Ns }
    }

    fn of(x: f64, unit: Unit) -> Value {
        match unit {
            Unit::Us => Value::time(x * 1e3),
            Unit::Ms => Value::time(x * 1e6),
            _ => Value { x, unit },
        }
    }

    fn is_time(&self) -> bool {
        self.unit == Unit::Ns
    }

    fn text(&self) -> String {
        let x = self.x;
        match self.unit {
            Unit::Ns | Unit::Us | Unit::Ms => fmt_ns(x),
            Unit::Percent => format!("{x:.1}%"),
            Unit::MSamplesPerS => format!("{x:.1} M samples/s"),
            Unit::BytesPerSample => format!("{x:.3} bytes/sample"),
            Unit::GiB => format!("{x:.2} GiB"),
        }
    }
}

/// A time in nanoseconds as the tables print it.
pub fn fmt_ns(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.1} ns")
    } else if ns < 1e6 {
        format!("{:.2} us", ns / 1e3)
    } else if ns < 1e9 {
        format!("{:.2} ms", ns / 1e6)
    } else {
        format!("{:.2} s", ns / 1e9)
    }
}

/// A ratio to two significant digits (`0.25`, `0.067`, `1.83`).
fn fmt_ratio(r: f64) -> String {
    if !(r.is_finite() && r > 0.0) {
        return format!("{r}");
    }
    let decimals = (1 - r.log10().floor() as i32).max(2) as usize;
    format!("{r:.decimals$}")
}

/// Why a figure is missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Missing {
    /// The summary has no such median, or no output of that bench target.
    NotMeasured,
    /// The peer did not run.
    NotRun,
    /// The peer ran and failed.
    Failed,
    /// The output has no such row or line, or no number where the spec says.
    NotInOutput,
}

impl Missing {
    fn text(self) -> &'static str {
        match self {
            Missing::NotMeasured => "—",
            Missing::NotRun => "— (not run)",
            Missing::Failed => "— (failed)",
            Missing::NotInOutput => "— (not in its output)",
        }
    }
}

/// A figure and the run that measured it.
type Figure = Result<(Value, Option<usize>), Missing>;

/// The numbers of a text with their byte ranges: `12`, `-3.5`, `1e9`, `.5`, not the `2` of
/// `AVX2`.
fn numbers(s: &str) -> Vec<(usize, usize, f64)> {
    let b = s.as_bytes();
    let digit = |i: usize| b.get(i).is_some_and(u8::is_ascii_digit);
    let word = |i: usize| b.get(i).is_some_and(|c| c.is_ascii_alphanumeric() || *c == b'_' || *c == b'.');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = digit(i) || (b[i] == b'.' && digit(i + 1));
        if !starts || (i > 0 && word(i - 1)) {
            i += 1;
            continue;
        }
        let start = if i > 0 && b[i - 1] == b'-' && !(i > 1 && word(i - 2)) { i - 1 } else { i };
        let mut j = i;
        while digit(j) {
            j += 1;
        }
        if b.get(j) == Some(&b'.') && digit(j + 1) {
            j += 1;
            while digit(j) {
                j += 1;
            }
        }
        if matches!(b.get(j), Some(b'e' | b'E')) {
            let k = if matches!(b.get(j + 1), Some(b'+' | b'-')) { j + 2 } else { j + 1 };
            if digit(k) {
                j = k;
                while digit(j) {
                    j += 1;
                }
            }
        }
        if let Ok(x) = s[start..j].parse() {
            out.push((start, j, x));
        }
        i = j;
    }
    out
}

/// The cells of a markdown table row (`None` for a line that is not one).
fn table_cells(line: &str) -> Option<Vec<&str>> {
    let t = line.trim();
    let inner = t.strip_prefix('|')?;
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    Some(inner.split('|').map(str::trim).collect())
}

/// The number in cell `col` of the first table row whose first cells read `row`.
fn cell_number(text: &str, row: &str, col: usize) -> Option<f64> {
    let key: Vec<&str> = row.split('|').map(str::trim).collect();
    let cells = text.lines().filter_map(table_cells).find(|c| c.len() >= key.len() && c[..key.len()] == key[..])?;
    numbers(cells.get(col)?).first().map(|n| n.2)
}

/// The number a [`Key`] picks on the first line starting with `prefix`, after the first line
/// starting with `section`.
fn line_number(text: &str, section: &str, prefix: &str, key: Key) -> Option<f64> {
    let mut lines = text.lines().map(str::trim_start);
    if !section.is_empty() {
        lines.find(|l| l.starts_with(section))?;
    }
    let rest = lines.find_map(|l| l.strip_prefix(prefix))?;
    match key {
        Key::After(k) => {
            let at = rest.find(k)? + k.len();
            numbers(&rest[at..]).first().map(|n| n.2)
        }
        Key::Before(k) => numbers(&rest[..rest.find(k)?]).last().map(|n| n.2),
    }
}

fn figure(source: &Source, s: &Summary) -> Figure {
    let (from, number, unit) = match *source {
        Source::Median { id, per } => {
            let ns = s.medians_ns.get(id).ok_or(Missing::NotMeasured)?;
            return Ok((Value::time(ns / per), s.median_runs.get(id).copied()));
        }
        Source::Cell { from, row, col, unit } => {
            (from, Box::new(move |t: &str| cell_number(t, row, col)) as Box<dyn Fn(&str) -> Option<f64>>, unit)
        }
        Source::Line { from, section, line, key, unit } => (
            from,
            Box::new(move |t: &str| line_number(t, section, line, key)) as Box<dyn Fn(&str) -> Option<f64>>,
            unit,
        ),
    };
    match from {
        From::Peer(key) => {
            let p = s.peer(key).ok_or(Missing::NotRun)?;
            match number(&p.output) {
                Some(x) => Ok((Value::of(x, unit), p.run)),
                None if !p.ok => Err(Missing::Failed),
                None => Err(Missing::NotInOutput),
            }
        }
        From::Bench(target) => {
            let outputs = s.outputs.get(target).filter(|o| !o.is_empty()).ok_or(Missing::NotMeasured)?;
            // The newest output that prints it.
            outputs
                .iter()
                .find_map(|o| number(&o.text).map(|x| (Value::of(x, unit), o.run)))
                .ok_or(Missing::NotInOutput)
        }
    }
}

fn verdict(goal: &Goal, ours: Option<Value>, ratio: Option<f64>) -> &'static str {
    let met = match goal.test {
        Test::None => return "",
        Test::RatioAtMost(x) => ratio.map(|r| r <= x),
        Test::AtMost(x) => ours.map(|v| v.x <= x),
        Test::AtLeast(x) => ours.map(|v| v.x >= x),
    };
    match met {
        Some(true) => ": met",
        Some(false) => ": **missed**",
        None => "",
    }
}

fn peer_name(source: &Source) -> Option<&'static str> {
    match source {
        Source::Cell { from: From::Peer(k), .. } | Source::Line { from: From::Peer(k), .. } => Some(k),
        _ => None,
    }
}

fn command(table: &Table, row: &Row) -> String {
    match (row.command, row.ours) {
        (Some(c), _) => c.to_string(),
        (None, Source::Median { id, .. }) => format!("cargo xtask bench --layer {} -- --exact '{id}'", table.target),
        (None, _) => format!("cargo xtask bench --layer {}", table.target),
    }
}

fn escape(cell: &str) -> String {
    cell.replace('|', "\\|")
}

/// One table, as markdown: the rows, then which runs its figures come from and which peers ran.
pub fn render(table: &Table, s: &Summary) -> String {
    let mut out = String::new();
    let mut runs: Vec<Option<usize>> = Vec::new();
    let mut note_run = |r: Option<usize>| {
        if !runs.contains(&r) {
            runs.push(r);
        }
    };
    let mut mixed = false;
    let mut peer_keys: Vec<&str> = Vec::new();
    out.push_str("| what is measured | ikseed | compared with | its figure | ratio | target | reproduce |\n");
    out.push_str("|---|---|---|---|---|---|---|\n");
    for row in table.rows {
        let ours = figure(&row.ours, s);
        if let Ok((_, r)) = ours {
            note_run(r);
        }
        let (peer_text, peer_figure, ratio) = match &row.peer {
            None => (String::new(), String::new(), None),
            Some(p) => {
                let theirs = figure(&p.source, s);
                if let Ok((_, r)) = theirs {
                    note_run(r);
                }
                let name = match peer_name(&p.source) {
                    Some(k) => {
                        if !peer_keys.contains(&k) {
                            peer_keys.push(k);
                        }
                        format!("{}: {}", peers::spec(k).map_or(k, |p| p.name), p.what)
                    }
                    None => p.what.to_string(),
                };
                let ratio = match (ours, theirs) {
                    (Ok((a, ra)), Ok((b, rb))) if a.is_time() && b.is_time() && b.x > 0.0 => {
                        let other = ra.is_none() || ra != rb;
                        mixed |= other;
                        Some((a.x / b.x, other))
                    }
                    _ => None,
                };
                let fig = match theirs {
                    Ok((v, _)) => v.text(),
                    Err(m) => m.text().to_string(),
                };
                (name, fig, ratio)
            }
        };
        let ours_value = ours.ok().map(|(v, _)| v);
        let ratio_text = match ratio {
            Some((r, other)) => {
                let t = fmt_ratio(r);
                let t = if matches!(row.goal.test, Test::RatioAtMost(_)) { format!("**{t}**") } else { t };
                if other { format!("{t} †") } else { t }
            }
            None => String::new(),
        };
        let target = format!("{}{}", row.goal.text, verdict(&row.goal, ours_value, ratio.map(|r| r.0)));
        let cells = [
            row.what.to_string(),
            ours.map_or_else(|m| m.text().to_string(), |(v, _)| v.text()),
            peer_text,
            peer_figure,
            ratio_text,
            target,
            format!("`{}`", command(table, row)),
        ];
        let cells: Vec<String> = cells.iter().map(|c| escape(c)).collect();
        writeln!(out, "| {} |", cells.join(" | ")).expect("a string");
    }
    out.push('\n');
    let described: Vec<String> = runs
        .iter()
        .map(|r| match r.and_then(|r| s.runs.get(r)) {
            Some(run) => {
                let note = run.note.as_deref().map(|n| format!(" ({n})")).unwrap_or_default();
                format!("`{}` at commit `{}`{note}", run.command, run.commit)
            }
            None => "a run the summary does not name".to_string(),
        })
        .collect();
    if described.is_empty() {
        out.push_str("No figure of this table is in the summary yet.\n");
    } else {
        writeln!(out, "Measured by {}.", described.join("; ")).expect("a string");
    }
    if !peer_keys.is_empty() {
        let (ran, not_ran): (Vec<&str>, Vec<&str>) = peer_keys.iter().partition(|k| s.peer(k).is_some());
        let name = |k: &str| peers::spec(k).map_or(k.to_string(), |p| p.name.to_string());
        let mut text = String::from("Peers run by `cargo xtask bench --peers`");
        if !ran.is_empty() {
            let list: Vec<String> = ran
                .iter()
                .map(|k| {
                    let cmd = peers::spec(k).map(|p| p.display_command()).unwrap_or_default();
                    let failed = if s.peer(k).is_some_and(|p| !p.ok) { ", which failed" } else { "" };
                    format!("{} (`{cmd}`{failed})", name(k))
                })
                .collect();
            write!(text, ": {}", list.join(", ")).expect("a string");
        }
        if !not_ran.is_empty() {
            let list: Vec<String> = not_ran.iter().map(|k| name(k)).collect();
            write!(text, "{}not run: {}", if ran.is_empty() { ", " } else { "; " }, list.join(", ")).expect("a string");
        }
        writeln!(out, "{text}.").expect("a string");
    }
    if mixed {
        out.push_str("† The two figures of this ratio come from different runs; compare ratios within one run.\n");
    }
    out
}

const OPEN: &str = "<!-- bench-table:";
const CLOSE: &str = "<!-- /bench-table -->";

/// The document with the text between each table's markers replaced by the rendered table.
/// Every table of `tables` must have exactly one marker pair, and every marker a table.
pub fn rewrite(doc: &str, tables: &[Table], s: &Summary) -> Result<String> {
    let mut out = String::with_capacity(doc.len());
    let mut rest = doc;
    let mut seen = BTreeSet::new();
    while let Some(at) = rest.find(OPEN) {
        let after = &rest[at + OPEN.len()..];
        let end = after.find("-->").context("a bench-table marker is not closed with `-->`")?;
        let key = after[..end].trim();
        let Some(table) = tables.iter().find(|t| t.key == key) else {
            bail!("the marker `{OPEN}{key} -->` names no table of the spec (xtask/src/tables.rs)");
        };
        if !seen.insert(key.to_string()) {
            bail!("the table '{key}' has two markers");
        }
        let body = &after[end + 3..];
        let close = body.find(CLOSE).with_context(|| format!("the table '{key}' has no `{CLOSE}`"))?;
        if body[..close].contains(OPEN) {
            bail!("the table '{key}' is not closed before the next table's marker");
        }
        out.push_str(&rest[..at + OPEN.len() + end + 3]);
        out.push('\n');
        out.push_str(&keep_unmeasured(body[..close].trim_start_matches('\n'), &render(table, s)));
        out.push_str(CLOSE);
        rest = &body[close + CLOSE.len()..];
    }
    out.push_str(rest);
    let missing: Vec<&str> = tables.iter().map(|t| t.key).filter(|k| !seen.contains(*k)).collect();
    if !missing.is_empty() {
        bail!("no `{OPEN}KEY -->` marker for the tables {}", missing.join(", "));
    }
    Ok(out)
}

/// Rewrites the tables of the document at `path` from the summary.
/// What the summary says nothing of keeps the document's figures: a table without one figure in
/// the summary stays as it was, and a row whose own figure is missing keeps the document's row
/// (with a note under the table). So a partial run (`cargo xtask bench --layer seed -- FILTER`)
/// in a checkout whose summary holds only that run updates its rows and leaves the others.
fn keep_unmeasured(old: &str, fresh: &str) -> String {
    const NO_FIGURE: &str = "No figure of this table is in the summary yet.";
    let has_rows = |t: &str| t.lines().any(|l| row_figure(l).is_some_and(|f| f != "—"));
    if fresh.contains(NO_FIGURE) && has_rows(old) {
        return old.to_string();
    }
    let old_rows: Vec<&str> = old.lines().filter(|l| row_figure(l).is_some_and(|f| f != "—")).collect();
    let mut kept = 0;
    let mut out = String::with_capacity(fresh.len());
    for line in fresh.lines() {
        let keep = match row_figure(line) {
            Some("—") => old_rows.iter().find(|o| o.split(" | ").next() == line.split(" | ").next()),
            _ => None,
        };
        match keep {
            Some(o) => {
                kept += 1;
                out.push_str(o);
            }
            None => out.push_str(line),
        }
        out.push('\n');
    }
    if kept > 0 {
        out.push_str(
            "Rows whose figures this summary does not hold keep the document's, from an earlier run (their ratios compare within that run); the document said of them:\n",
        );
        // The kept rows' own runs: what an earlier merge quoted, else the old table's notes.
        let quoted: Vec<&str> = old.lines().filter(|l| l.starts_with("> ")).collect();
        let notes: Vec<&str> = if quoted.is_empty() {
            old.lines().filter(|l| !l.starts_with('|') && !l.trim().is_empty()).collect()
        } else {
            quoted.iter().map(|l| &l[2..]).collect()
        };
        for line in notes {
            out.push_str("> ");
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The `ikseed` cell of a table row (`| what | ikseed | ...`), `None` for other lines and the
/// header.
fn row_figure(line: &str) -> Option<&str> {
    let cells: Vec<&str> = line.strip_prefix("| ")?.split(" | ").collect();
    (cells.len() >= 7 && cells[0] != "what is measured" && !line.starts_with("|---")).then(|| cells[1].trim())
}

pub fn rewrite_file(path: &Path, s: &Summary) -> Result<()> {
    let doc = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let new = rewrite(&doc, TABLES, s).with_context(|| format!("in {}", path.display()))?;
    if new != doc {
        std::fs::write(path, new).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("xtask: the tables of {} are rendered from the bench summary", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::summary::{Output, PeerRun, Run};

    const PIN_OUTPUT: &str = "pinocchio C++ 4.1.0, nq=7, calls=1000000, best of 3
| call (C++) | ns/call |
|---|---|
| forwardKinematics + updateFramePlacement(tip) | 420.0 |
| framesForwardKinematics (all frames) | 668.0 |
| computeFrameJacobian(LOCAL) 6x7 (includes FK) | 496.0 |
| computeFrameJacobian(LOCAL_WORLD_ALIGNED) 6x7 | 597.1 |
(sink 1.5)
";
    const RTB_OUTPUT: &str = "roboticstoolbox-python 1.5.0, N=1000, tip=panda_link8
| config | succ@1e-5 | succ@1e-4 | solver-reported | mean us | median us | mean us (succ@1e-5) | p95 us | notes |
|---|---|---|---|---|---|---|---|---|
| rtb ik_LM tol=5e-11 seed=random | 100.0% | 100.0% | 100.0% | 300.0 | 190.2 | 300.0 | 800.1 | mean searches 3.3 |
| rtb ik_LM tol=5e-11 seed=mid-range | 100.0% | 100.0% | 100.0% | 128.0 | 51.0 | 128.0 | 454.0 | |
";
    const COAL_OUTPUT: &str = "coal triangle meshes (BVH): 40 pairs, 60% of 1000 states free
  computeCollisions (stop at first) mixed:    50000 ns
  computeDistances mixed:                    120000 ns
coal convex hulls: 40 pairs, 60% of 1000 states free
  computeCollisions (stop at first) mixed:    28400 ns
  computeDistances mixed:                     70400 ns
";

    fn run(commit: &str) -> Run {
        Run { commit: commit.into(), command: "cargo xtask bench --peers".into(), unix_time: 0, note: None }
    }

    fn peer(name: &str, output: &str, ok: bool, run: usize) -> PeerRun {
        PeerRun { name: name.into(), command: "c".into(), output: output.into(), ok, run: Some(run) }
    }

    fn summary() -> Summary {
        let medians: BTreeMap<String, f64> = [
            ("kinematics/panda/fk_tip", 105.0),
            ("kinematics/panda/jacobian_world", 298.0),
            ("ik/panda/default/per_solve", 20_000.0),
            ("collision/panda_erd_meshes/in_collision/mixed", 990.0),
        ]
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .collect();
        let mut median_runs: BTreeMap<String, usize> = medians.keys().map(|k| (k.clone(), 0)).collect();
        median_runs.insert("collision/panda_erd_meshes/in_collision/mixed".into(), 1);
        Summary {
            targets: vec![],
            medians_ns: medians,
            median_runs,
            outputs: BTreeMap::from([(
                "ik".to_string(),
                vec![
                    Output {
                        run: Some(0),
                        text: "| panda | default | 99.8% | 17.9 | 11.9 | 47.0 | 3.1 | 0.2 |\n".into(),
                    },
                    Output {
                        run: Some(1),
                        text: "| panda | no_restarts_100 | 55.2% | 9.0 | 7.0 | 30.0 | 40.1 | 0.0 |\n".into(),
                    },
                ],
            )]),
            peers: vec![
                peer("pinocchio_cpp", PIN_OUTPUT, true, 0),
                peer("rtb", RTB_OUTPUT, true, 0),
                peer("tracik_speed", "pytracik 0.0.3\n(failed: exit status: 1)\nTraceback ...", false, 0),
                peer("coal", COAL_OUTPUT, true, 0),
            ],
            runs: vec![run("abc1234"), run("def5678")],
        }
    }

    fn table_row<'a>(rendered: &'a str, what: &str) -> Vec<&'a str> {
        let line = rendered.lines().find(|l| l.starts_with(&format!("| {what} |"))).expect("the row");
        table_cells(line).expect("a table row")
    }

    #[test]
    fn numbers_are_found_where_the_key_says() {
        let n: Vec<f64> =
            numbers("x86 AVX2: -3.5 us, 1e9 samples, .5, 2.7e-3 (p99 64.68)").iter().map(|n| n.2).collect();
        assert_eq!(n, [-3.5, 1e9, 0.5, 2.7e-3, 64.68]);
        let report = "reach/2deg/query r=1cm: median 17.60 us, p99 64.68 us over 6000 calls, 936.0 results per call";
        assert_eq!(line_number(report, "", "reach/2deg/query r=1cm:", Key::After("median")), Some(17.60));
        assert_eq!(line_number(report, "", "reach/2deg/query r=1cm:", Key::After("p99")), Some(64.68));
        assert_eq!(line_number(report, "", "reach/2deg/query r=1cm:", Key::Before("results")), Some(936.0));
        assert_eq!(line_number(report, "", "reach/1e9/query r=1cm:", Key::After("median")), None);
        assert_eq!(line_number(COAL_OUTPUT, COAL_HULLS, "computeDistances mixed:", Key::After("")), Some(70400.0));
        assert_eq!(line_number(COAL_OUTPUT, "", "computeDistances mixed:", Key::After("")), Some(120000.0));
        assert_eq!(cell_number(RTB_OUTPUT, RTB_LM, 4), Some(300.0));
        assert_eq!(cell_number(RTB_OUTPUT, RTB_LM, 1), Some(100.0));
        assert_eq!(cell_number(RTB_OUTPUT, "rtb ik_LM", 4), None, "a row matches on whole cells");
        assert_eq!(cell_number("| panda | default | 100.0% |", "panda | default", 2), Some(100.0));
        assert_eq!(cell_number("| panda | default | n/a |", "panda | default", 2), None);
    }

    #[test]
    fn rows_show_both_figures_their_ratio_and_the_verdict() {
        let s = summary();
        let kin = TABLES.iter().find(|t| t.key == "kinematics").expect("kinematics");
        let out = render(kin, &s);
        let tip = table_row(&out, "Panda tip FK");
        assert_eq!(tip[1], "105.0 ns");
        assert_eq!(tip[2], "Pinocchio 4.1 C++: `forwardKinematics` + `updateFramePlacement`");
        assert_eq!(tip[3], "420.0 ns");
        assert_eq!(tip[4], "**0.25**");
        assert_eq!(tip[5], "<= 0.5: met");
        assert_eq!(tip[6], "`cargo xtask bench --layer kinematics -- --exact 'kinematics/panda/fk_tip'`");
        let jac = table_row(&out, "Panda world-frame Jacobian 6x7, incl. FK");
        assert_eq!((jac[4], jac[5]), ("**0.50**", "<= 0.5: met"));
        let local = table_row(&out, "Panda local-frame Jacobian 6x7, incl. FK");
        assert_eq!((local[1], local[3], local[4]), ("—", "496.0 ns", ""));
        assert!(out.contains("Measured by `cargo xtask bench --peers` at commit `abc1234`."), "{out}");
        assert!(out.contains("Pinocchio 4.1 C++ (`bash build_pin_cpp.sh 1000000`)"), "{out}");
        assert!(!out.contains('†'));
    }

    #[test]
    fn a_missing_or_failed_peer_says_so() {
        let s = summary();
        let ik = TABLES.iter().find(|t| t.key == "ik").expect("ik");
        let out = render(ik, &s);
        let lines: Vec<Vec<&str>> =
            out.lines().filter(|l| l.starts_with("| Panda IK")).filter_map(table_cells).collect();
        assert_eq!(lines[0][2], "Robotics Toolbox 1.5: `ik_LM`, tol 5e-11, mean");
        assert_eq!((lines[0][3], lines[0][4], lines[0][5]), ("300.00 us", "**0.067**", "<= 0.2: met"));
        assert_eq!((lines[1][3], lines[1][4], lines[1][5]), ("— (failed)", "", "<= 0.1"));
        assert_eq!(
            (lines[2][1], lines[2][3], lines[2][4], lines[2][5]),
            ("99.8%", "100.0%", "", ">= 99.9%: **missed**")
        );
        assert!(out.contains("TRAC-IK (pytracik 0.0.3) (`python bench_tracik.py Speed`, which failed)"), "{out}");
        let older = table_row(&out, "Panda IK success without restarts (100 iterations)");
        assert_eq!((older[1], older[3], older[4]), ("55.2%", "99.8%", ""), "read from the older output");
        assert!(out.contains("at commit `abc1234`; `cargo xtask bench --peers` at commit `def5678`"), "{out}");

        let mut none = summary();
        none.peers.clear();
        let out = render(ik, &none);
        assert_eq!(table_row(&out, "Seednoid both hands with the trunk, success")[1], "— (not in its output)");
        let first = out.lines().find(|l| l.starts_with("| Panda IK, mean")).and_then(table_cells).expect("a row");
        assert_eq!((first[1], first[3], first[4]), ("20.00 us", "— (not run)", ""));
        assert!(
            out.contains("Peers run by `cargo xtask bench --peers`, not run: Robotics Toolbox 1.5, TRAC-IK"),
            "{out}"
        );

        let mut lost = summary();
        lost.peers[1].output = "roboticstoolbox-python 1.5.0\n| other | 1 |\n".into();
        let out = render(ik, &lost);
        let first = out.lines().find(|l| l.starts_with("| Panda IK, mean")).and_then(table_cells).expect("a row");
        assert_eq!(first[3], "— (not in its output)");
    }

    #[test]
    fn a_ratio_across_runs_is_marked() {
        let s = summary();
        let col = TABLES.iter().find(|t| t.key == "collision").expect("collision");
        let out = render(col, &s);
        let row = table_row(&out, "Panda, example-robot-data's meshes as convex hulls, in collision, mixed");
        assert_eq!((row[1], row[3], row[4]), ("990.0 ns", "28.40 us", "0.035 †"));
        assert!(out.contains("at commit `def5678`; `cargo xtask bench --peers` at commit `abc1234`"), "{out}");
        assert!(out.contains("† The two figures"), "{out}");
        let free = table_row(&out, "Panda meshes, in collision, free");
        assert_eq!(free[3], "— (not in its output)", "coal printed no free-state line");
    }

    #[test]
    fn a_per_operation_median_and_an_absolute_target() {
        let mut s = summary();
        s.medians_ns.insert("goodness/panda7/paper".into(), 400.0);
        s.medians_ns.insert("goodness/panda7/paper_batch4".into(), 1130.0);
        s.medians_ns.insert("seed/front_grasp_50x300".into(), 0.999e9);
        let good = render(TABLES.iter().find(|t| t.key == "goodness").expect("goodness"), &s);
        let batch = table_row(&good, "Panda: four at once, per evaluation");
        assert_eq!(
            (batch[1], batch[2], batch[3], batch[4]),
            ("282.5 ns", "ikseed, one at a time", "400.0 ns", "0.71 †")
        );
        let seed = render(TABLES.iter().find(|t| t.key == "seed").expect("seed"), &s);
        assert_eq!(table_row(&seed, "front grasp, 50 x 300 (2 targets)")[5], "< 0.5 s: **missed**");
        assert_eq!(table_row(&seed, "pouring, 50 x 300 (8 targets, both arms)")[1], "—");
        assert!(seed.contains("a run the summary does not name"), "{seed}");
    }

    #[test]
    fn rewriting_replaces_only_the_text_between_markers() {
        let tables = &TABLES[..2];
        let doc = "# Title\n\nProse.\n\n<!-- bench-table:robots -->\nstale text\n<!-- /bench-table -->\n\nMore prose.\n\
                   <!-- bench-table:kinematics -->\n<!-- /bench-table -->\nEnd.\n";
        let s = summary();
        let new = rewrite(doc, tables, &s).expect("rewritten");
        assert!(new.starts_with("# Title\n\nProse.\n\n<!-- bench-table:robots -->\n| what is measured |"), "{new}");
        assert!(new.contains("<!-- /bench-table -->\n\nMore prose.\n<!-- bench-table:kinematics -->\n| what"), "{new}");
        assert!(new.ends_with("<!-- /bench-table -->\nEnd.\n"), "{new}");
        assert!(!new.contains("stale text"));
        assert_eq!(rewrite(&new, tables, &s).expect("again"), new, "rendering is idempotent");

        let err = |doc: &str| rewrite(doc, tables, &s).expect_err("refused").to_string();
        assert!(err("<!-- bench-table:robots -->\n<!-- /bench-table -->").contains("kinematics"));
        assert!(err("<!-- bench-table:nope -->\n<!-- /bench-table -->").contains("names no table"));
        assert!(err("<!-- bench-table:robots -->\nno end").contains("no `<!-- /bench-table -->`"));
        assert!(
            err("<!-- bench-table:robots -->\n<!-- /bench-table --><!-- bench-table:robots -->\n<!-- /bench-table -->")
                .contains("two markers")
        );
    }

    /// Every criterion id of the spec is one the bench sources make: each `/`-separated part of
    /// it is a string literal of `benches/LAYER.rs`, or a part of a format string there whose
    /// `{...}` placeholders stand for it.
    #[test]
    fn every_median_of_the_spec_names_a_benchmark_of_benches() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut checked = 0;
        for t in TABLES {
            for r in t.rows {
                for source in [Some(r.ours), r.peer.map(|p| p.source)].into_iter().flatten() {
                    let Source::Median { id, .. } = source else { continue };
                    let layer = id.split('/').next().expect("a group");
                    let file = root.join(format!("benches/{layer}.rs"));
                    let src = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
                    let parts = literal_parts(&src);
                    for part in id.split('/') {
                        assert!(
                            parts.iter().any(|p| p == part || matches_format(p, part)),
                            "table '{}': '{id}': no '{part}' in {}",
                            t.key,
                            file.display()
                        );
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 60, "{checked} ids");
        assert!(!matches_format("in_collision_{label}", "min_distance_free"));
        assert!(!matches_format("{label}", "anything"), "a bare placeholder proves nothing");
        assert!(matches_format("{robot}_front_grasp_50x300_warm", "pr2_front_grasp_50x300_warm"));
    }

    /// The `/`-separated parts of every string literal of a source file (comments and char
    /// literals skipped, escapes kept as written).
    fn literal_parts(src: &str) -> Vec<String> {
        let c: Vec<char> = src.chars().collect();
        let mut lits = Vec::new();
        let mut i = 0;
        while i < c.len() {
            match c[i] {
                '/' if c.get(i + 1) == Some(&'/') => {
                    while i < c.len() && c[i] != '\n' {
                        i += 1;
                    }
                }
                '\'' if c.get(i + 2) == Some(&'\'') => i += 3,
                '\'' if c.get(i + 1) == Some(&'\\') && c.get(i + 3) == Some(&'\'') => i += 4,
                '"' => {
                    let mut lit = String::new();
                    i += 1;
                    while i < c.len() && c[i] != '"' {
                        if c[i] == '\\' {
                            lit.push(c[i]);
                            i += 1;
                        }
                        if let Some(&x) = c.get(i) {
                            lit.push(x);
                        }
                        i += 1;
                    }
                    lits.push(lit);
                    i += 1;
                }
                _ => i += 1,
            }
        }
        lits.iter().flat_map(|lit| lit.split('/').map(String::from)).collect()
    }

    /// Whether `s` is what the format string `f` makes, each `{...}` standing for any text (and
    /// `f` has text besides its placeholders).
    fn matches_format(f: &str, s: &str) -> bool {
        let mut pieces = Vec::new();
        let mut rest = f;
        while let Some(open) = rest.find('{') {
            pieces.push(&rest[..open]);
            let close = rest[open..].find('}').map_or(rest.len(), |c| open + c + 1);
            rest = &rest[close..];
        }
        pieces.push(rest);
        let (first, last) = (pieces[0], pieces[pieces.len() - 1]);
        if pieces.len() == 1 || pieces.iter().all(|p| p.is_empty()) {
            return false;
        }
        if !s.starts_with(first) || !s[first.len()..].ends_with(last) || s.len() < first.len() + last.len() {
            return false;
        }
        let mut at = first.len();
        for p in &pieces[1..pieces.len() - 1] {
            match s[at..s.len() - last.len()].find(p) {
                Some(i) => at += i + p.len(),
                None => return false,
            }
        }
        true
    }

    /// The document has one marker pair per table and no other; an empty summary leaves it as
    /// it is.
    #[test]
    fn the_document_has_a_marker_for_every_table() {
        let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/benchmarks.md"))
            .expect("docs/benchmarks.md");
        let again = rewrite(&doc, TABLES, &Summary::default()).expect("the markers match the spec");
        assert_eq!(again, doc, "a summary with no figure changes no table");
    }

    /// A row the summary has no figure for keeps the document's row, with a note; the others are
    /// rendered afresh; a table with no figure at all stays as it was.
    #[test]
    fn unmeasured_rows_keep_the_documents_figures() {
        let old = "| what is measured | ikseed | compared with | its figure | ratio | target | reproduce |\n\
                   |---|---|---|---|---|---|---|\n\
                   | a | 1.00 ms |  |  |  |  | `x` |\n\
                   | b | 2.00 ms |  |  |  |  | `y` |\n\nMeasured by `old` at commit `abc`.\n";
        let fresh = "| what is measured | ikseed | compared with | its figure | ratio | target | reproduce |\n\
                     |---|---|---|---|---|---|---|\n\
                     | a | 0.50 ms |  |  |  |  | `x` |\n\
                     | b | — |  |  |  |  | `y` |\n\nMeasured by `new` at commit `def`.\n";
        let merged = keep_unmeasured(old, fresh);
        assert!(merged.contains("| a | 0.50 ms |") && merged.contains("| b | 2.00 ms |"), "{merged}");
        assert!(merged.contains("Measured by `new`") && merged.contains("keep the document's"), "{merged}");
        assert!(merged.contains("> Measured by `old` at commit `abc`."), "the earlier run is named: {merged}");
        // Merged again with a newer run, the kept row still names its own run, once.
        let newer = fresh.replace("`new` at commit `def`", "`newer` at commit `fed`");
        let twice = keep_unmeasured(&merged, &newer);
        assert_eq!(twice.matches("> Measured by").count(), 1, "{twice}");
        assert!(twice.contains("> Measured by `old`") && twice.contains("Measured by `newer`"), "{twice}");
        let none = fresh
            .replace("0.50 ms", "—")
            .replace("Measured by `new` at commit `def`.", "No figure of this table is in the summary yet.");
        assert_eq!(keep_unmeasured(old, &none), old);
        // A fresh table where every figure is there keeps nothing.
        assert_eq!(
            keep_unmeasured(old, &fresh.replace("| b | — |", "| b | 3.00 ms |")),
            fresh.replace("| b | — |", "| b | 3.00 ms |")
        );
    }
}
