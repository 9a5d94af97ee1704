//! Building a map: sample the arm joints on the grid, bin the wrist centres into cells and
//! sub-cells, encode and write the file atomically.
//!
//! The build is parallel (rayon, the current pool) and its memory is bounded whatever the sample
//! count:
//!
//! 1. a box that holds every wrist centre follows from the centre tables alone (the tail points'
//!    box moved by every head transform), which fixes a dense grid of cells;
//! 2. one sweep over all samples counts them per (block of head indices, cell) and finds the
//!    exact bounds;
//! 3. the cells are split, in key order, into groups whose samples fit the memory budget (a slot
//!    of 4 bytes per sample, the sub-cell in the top bits and the linear index relative to its
//!    block's first below, or 8 when that does not fit in 32 bits); the counts carve
//!    every group's buffer into one slice per (cell, block);
//! 4. per group, a sweep re-computes the wrist centres and each block writes its samples of the
//!    group into its own slices, so straight to their final positions, then every cell is sorted
//!    by sub-cell with a stable counting sort, encoded and appended to the file.
//!
//! The head-index blocks are fixed ranges that do not depend on the thread count, and within a
//! block the samples are visited in increasing linear order, so each cell's samples arrive
//! sorted: the file is byte-identical for any number of threads (and any memory budget).
//! Centres come from [`CentreKinematics`]' head and tail tables: one affine transform of a
//! point per sample, and cells and sub-cells by multiplications and floors, four tails at a time
//! (`CellGrid::locate_head`, AVX2 where the processor has it; the same bits as the scalar
//! arithmetic).
//!
//! This module holds the public types and [`MapBuilder`], whose `build` runs the steps: `plan`
//! (the box, the cell grid, the blocks of heads and the slots' width; then the non-empty cells
//! and their groups), `sweep` (the parallel counting and fill sweeps), `fill` (the slots, sorting
//! and encoding a group's cells), `file` (writing the file) and `cells` (the cell grid and its
//! lane-wise cell pass).

mod cells;
mod file;
mod fill;
mod plan;
mod sweep;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use ikseed_kinematics::glam::{DAffine3, DVec3};

use crate::arm::{Arm, ArmJointKind};
use crate::error::BuildError;
use crate::format::MAX_SUBDIVISIONS;
use crate::grid::{CentreKinematics, JointGrid, JointSpec, MAX_SAMPLES, MAX_TABLE, head_split};

use plan::Plan;

/// The options of a build.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildOptions {
    /// The requested grid step of revolute joints (rad). Default: 2 degrees.
    pub step_rad: f64,
    /// The requested grid step of prismatic joints (m). Default: 0.01 m.
    pub step_m: f64,
    /// The edge of a cell (m). Default: 0.05 m.
    pub cell_size: f64,
    /// Sub-cells per axis in each cell (1 to 16): each cell's samples are stored grouped by
    /// sub-cell. Default: 1. Queries do not read the samples' streams (they read each cell's
    /// head table), so finer sub-cells only lengthen the file (`docs/reachability-map-format.md`).
    pub subdivisions: u32,
    /// The memory the sample buffer of one fill pass may use (bytes; 4 per sample, or 8 when a
    /// block of heads spans too many samples for the 32 bits beside its sub-cell: with 3
    /// sub-cells per axis, maps of more than about 8e9 samples; with the default one, about 16
    /// times more). Default:
    /// 4 GiB, which fills the Seednoid's 1e9-sample map in one pass. A single cell larger than
    /// the budget is filled alone. The counting sweep's table of per-cell counts (8 bytes per
    /// cell of the box around the wrist centres) must fit it too: a build whose cells are too
    /// small for that is refused ([`BuildError::Option`] naming `cell_size`).
    pub memory_budget: u64,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            step_rad: 2f64.to_radians(),
            step_m: 0.01,
            cell_size: 0.05,
            subdivisions: 1,
            memory_budget: 4 << 30,
        }
    }
}

/// The stage a build is in, for progress reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildStage {
    /// The counting sweep: samples per block of head indices and cell.
    Count,
    /// A fill sweep of group `group` (0-based) of `groups`.
    Fill {
        /// The group.
        group: usize,
        /// The number of groups.
        groups: usize,
    },
}

impl std::fmt::Display for BuildStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BuildStage::Count => f.write_str("counting"),
            BuildStage::Fill { group, groups } => write!(f, "filling {}/{}", group + 1, groups),
        }
    }
}

/// A progress report: `done` of `total` samples of the current stage's sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BuildProgress {
    /// The stage.
    pub stage: BuildStage,
    /// Samples swept so far in this stage.
    pub done: u64,
    /// Samples of the sweep.
    pub total: u64,
}

/// What a finished build wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildReport {
    /// The file.
    pub path: PathBuf,
    /// The number of samples.
    pub samples: u64,
    /// The number of non-empty cells.
    pub cells: u64,
    /// The file's length in bytes.
    pub file_len: u64,
    /// The number of fill sweeps (groups of cells).
    pub groups: usize,
    /// The largest sample buffer of a fill sweep (bytes).
    pub largest_buffer: u64,
}

/// A planned build: the grid and the centre tables of one arm. [`MapBuilder::build`] writes the
/// file.
#[derive(Debug)]
pub struct MapBuilder {
    kin: CentreKinematics,
    options: BuildOptions,
    fingerprint: u64,
    robot: String,
    arm_toml: String,
    head_joints: u32,
    tail: DAffine3,
    centre: DVec3,
}

fn option_err(option: &'static str, message: String) -> BuildError {
    BuildError::Option { option, message }
}

impl MapBuilder {
    /// Plans the map of `arm`: checks the options and computes the grid and the centre tables.
    pub fn new(arm: &Arm, options: &BuildOptions) -> Result<MapBuilder, BuildError> {
        let o = options;
        if !(o.step_rad.is_finite() && o.step_rad > 0.0) {
            return Err(option_err("step_rad", format!("{} is not a positive angle", o.step_rad)));
        }
        if !(o.step_m.is_finite() && o.step_m > 0.0) {
            return Err(option_err("step_m", format!("{} is not a positive length", o.step_m)));
        }
        if !(crate::format::MIN_CELL..=crate::format::MAX_CELL).contains(&o.cell_size) {
            return Err(option_err("cell_size", format!("{} m is not a cell size from 0.1 mm to 1 km", o.cell_size)));
        }
        if !(1..=MAX_SUBDIVISIONS).contains(&o.subdivisions) {
            return Err(option_err("subdivisions", format!("{} is not in 1..={MAX_SUBDIVISIONS}", o.subdivisions)));
        }
        if o.memory_budget < 1 << 20 {
            return Err(option_err("memory_budget", format!("{} bytes is below 1 MiB", o.memory_budget)));
        }
        let mut joints = Vec::with_capacity(arm.joints().len());
        let mut samples: u128 = 1;
        for j in arm.joints() {
            let step = match j.kind {
                ArmJointKind::Revolute => o.step_rad,
                ArmJointKind::Prismatic => o.step_m,
            };
            let grid = JointGrid::from_step(j.lower, j.upper, step).ok_or_else(|| {
                option_err(
                    "step",
                    format!("joint '{}': no grid over [{}, {}] with step {step}", j.name, j.lower, j.upper),
                )
            })?;
            samples *= grid.count as u128;
            joints.push(JointSpec { name: j.name.clone(), kind: j.kind, grid, pre: j.pre, axis: j.axis });
        }
        if samples > MAX_SAMPLES as u128 {
            return Err(BuildError::TooManySamples { samples });
        }
        let grids: Vec<JointGrid> = joints.iter().map(|j| j.grid).collect();
        let head_joints = head_split(&grids);
        let kin = CentreKinematics::new(&joints, head_joints, arm.tail(), arm.completion().center_in_lower_arm())
            .ok_or_else(|| {
                option_err("step", format!("the grid is too fine: a centre table would exceed {MAX_TABLE} entries"))
            })?;
        Ok(MapBuilder {
            kin,
            options: o.clone(),
            fingerprint: arm.model_fingerprint(),
            robot: arm.robot_name().to_string(),
            arm_toml: arm.description().to_toml(),
            head_joints,
            tail: arm.tail(),
            centre: arm.completion().center_in_lower_arm(),
        })
    }

    /// The number of samples the map will hold.
    pub fn num_samples(&self) -> u64 {
        self.kin.num_samples()
    }

    /// The sampled joints and their grids.
    pub fn joints(&self) -> &[JointSpec] {
        self.kin.joints()
    }

    /// The centre tables.
    pub fn kinematics(&self) -> &CentreKinematics {
        &self.kin
    }

    /// The fingerprint of the robot model the map is built for (its header's `fingerprint`).
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// The arm description the map is built for, as its header stores it (`arm_toml`).
    pub fn arm_toml(&self) -> &str {
        &self.arm_toml
    }

    /// Builds the map and writes it to `path` atomically (a temporary file in the same
    /// directory, fsync, rename). `progress` is called from worker threads as sweeps advance.
    pub fn build(&self, path: &Path, progress: &(dyn Fn(BuildProgress) + Sync)) -> Result<BuildReport, BuildError> {
        let kin = &self.kin;
        let tail_n = kin.tail_count();
        let total = kin.num_samples();
        let report = |stage: BuildStage, done: &AtomicU64, heads: u64| {
            let d = done.fetch_add(heads * tail_n, Ordering::Relaxed) + heads * tail_n;
            progress(BuildProgress { stage, done: d, total });
        };
        let plan = Plan::new(kin, &self.options)?;

        // 1. Samples per (block, cell) and the exact bounds. The counts size every block's
        //    slice of each cell below.
        let done = AtomicU64::new(0);
        let (counts, bounds) = sweep::count(kin, &plan, &|heads| report(BuildStage::Count, &done, heads));
        // The non-empty cells, and 2. their groups within the budget, in key order.
        let layout = plan.layout(counts, bounds, self.options.memory_budget)?;

        // 3 and 4, per group: re-sweep the group's samples into place, encode its cells and
        // append them to the file.
        self.write(path, &plan, &layout, &report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmsFile;
    use fill::FORCE_WIDE;

    /// Four- and eight-byte fill slots give the same file, byte for byte, in one or several
    /// fill passes (the bundled maps use four bytes, a map whose blocks of heads span more
    /// than 2^27 samples eight).
    #[test]
    fn narrow_and_wide_fill_slots_write_the_same_file() {
        let model = ikseed_kinematics::testing::seednoid();
        let arms = ArmsFile::read(ikseed_kinematics::testing::robots_dir().join("seednoid/arms.toml")).unwrap();
        let arm = Arm::new(&model, arms.arm("left").unwrap()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        for budget in [2 << 30, 1 << 20] {
            let opts = BuildOptions { step_rad: 5f64.to_radians(), memory_budget: budget, ..BuildOptions::default() };
            let b = MapBuilder::new(&arm, &opts).unwrap();
            let (narrow, wide) = (dir.path().join("narrow.ikmap"), dir.path().join("wide.ikmap"));
            let r = b.build(&narrow, &|_| {}).unwrap();
            FORCE_WIDE.with(|w| w.set(true));
            let rw = b.build(&wide, &|_| {}).unwrap();
            FORCE_WIDE.with(|w| w.set(false));
            if budget > 1 << 20 {
                // The whole map in one buffer, four or eight bytes per sample.
                assert_eq!((r.groups, rw.groups), (1, 1));
                assert_eq!(r.largest_buffer, 4 * b.num_samples());
                assert_eq!(rw.largest_buffer, 8 * b.num_samples());
            } else {
                assert!(r.groups > 1 && rw.groups > r.groups, "{} and {} fill passes", r.groups, rw.groups);
            }
            assert!(r.largest_buffer <= budget && rw.largest_buffer <= budget);
            assert_eq!(std::fs::read(&narrow).unwrap(), std::fs::read(&wide).unwrap());
        }
    }
}
