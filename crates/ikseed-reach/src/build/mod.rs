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

use std::io::{BufWriter, Seek, SeekFrom, Write};

use ikseed_fs::StagedFile;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use ikseed_kinematics::glam::{DAffine3, DVec3};
use rayon::prelude::*;

use crate::arm::{Arm, ArmJointKind};
use crate::block::encode_block;
use crate::error::BuildError;
use crate::format::{CODEC_VARINT_RUNS, DIR_ENTRY, DirEntry, KEY_BIAS, MAX_SUBDIVISIONS, MapHeader, VERSION, cell_key};
use crate::grid::{CentreKinematics, JointGrid, JointSpec, MAX_SAMPLES, MAX_TABLE, head_split};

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
        let kin = CentreKinematics::new(&joints, head_joints, arm.tail(), arm.wrist().center_in_lower_arm())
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
            centre: arm.wrist().center_in_lower_arm(),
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

    /// Head-index blocks: fixed ranges independent of the thread count.
    fn blocks(&self, max_blocks: u64) -> Vec<(u64, u64)> {
        let h = self.kin.head_count();
        let b = h.clamp(1, max_blocks.max(1));
        (0..b).map(|i| (i * h / b, (i + 1) * h / b)).collect()
    }

    /// Builds the map and writes it to `path` atomically (a temporary file in the same
    /// directory, fsync, rename). `progress` is called from worker threads as sweeps advance.
    pub fn build(&self, path: &Path, progress: &(dyn Fn(BuildProgress) + Sync)) -> Result<BuildReport, BuildError> {
        let kin = &self.kin;
        let cell = self.options.cell_size;
        let s = self.options.subdivisions;
        let s3 = (s * s * s) as usize;
        let tail_n = kin.tail_count();
        let total = kin.num_samples();
        let report = |stage: BuildStage, done: &AtomicU64, heads: u64| {
            let d = done.fetch_add(heads * tail_n, Ordering::Relaxed) + heads * tail_n;
            progress(BuildProgress { stage, done: d, total });
        };

        // A box that holds every wrist centre, from the tables alone: the tail points' box
        // moved by every head transform. The exact bounds come from the counting sweep.
        let (tmin, tmax) =
            kin.tables().1.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(a, b), p| {
                (a.min(*p), b.max(*p))
            });
        let (mid, half) = ((tmin + tmax) * 0.5, (tmax - tmin) * 0.5);
        let (blo, bhi) =
            kin.tables().0.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(a, b), h| {
                let m = h.matrix3;
                let c = h.transform_point3(mid);
                let e = m.x_axis.abs() * half.x + m.y_axis.abs() * half.y + m.z_axis.abs() * half.z;
                (a.min(c - e), b.max(c + e))
            });
        let far = blo.abs().max(bhi.abs()).max_element();
        if !(far.is_finite() && far / cell < (KEY_BIAS - 2) as f64) {
            return Err(BuildError::OutOfRange { distance: far });
        }
        // The counting sweep keeps a count per cell of this box (eight bytes each, per block of
        // heads): cells much smaller than the arm do not fit.
        let grid = CellGrid::new(blo, bhi, cell, s, self.options.memory_budget / 8).map_err(|cells| {
            option_err(
                "cell_size",
                format!(
                    "{cell} m cells are too small for this arm: its wrist centres span a box of {:.3} x {:.3} x \
                     {:.3} m, {cells:.3e} cells, whose counts (8 bytes each) would not fit the memory budget of {} \
                     bytes: use larger cells or a larger budget",
                    bhi.x - blo.x,
                    bhi.y - blo.y,
                    bhi.z - blo.z,
                    self.options.memory_budget
                ),
            )
        })?;

        // 1. Samples per (block, cell) and the exact bounds. The counts size every block's
        //    slice of each cell below.
        let dense_n = grid.len();
        let blocks = self.blocks((self.options.memory_budget / 4 / (dense_n as u64 * 8)).clamp(1, 64));
        // A fill slot holds a sample's sub-cell and its linear index relative to its block's
        // first: four bytes when both fit in 32 bits, else eight.
        let sub_bits = (usize::BITS - (s3 - 1).leading_zeros()).max(1);
        let span = blocks.iter().map(|&(a, b)| (b - a) * tail_n).max().unwrap_or(0);
        let narrow = narrow_slots(span, sub_bits);
        let slot_bytes = if narrow { 4 } else { 8 };
        let mut counts: Vec<u64> = vec![0; blocks.len() * dense_n];
        let done = AtomicU64::new(0);
        let tails = TailLanes::new(kin.tables().1);
        let (lo, hi) = counts
            .par_chunks_mut(dense_n)
            .zip(blocks.par_iter())
            .map(|(count, &(a, b))| {
                let mut located = Located::new(&tails);
                for h in a..b {
                    grid.locate_head(&kin.tables().0[h as usize], &tails, &mut located);
                    for &i in &located.cells[..tails.n] {
                        count[i as usize] += 1;
                    }
                }
                report(BuildStage::Count, &done, b - a);
                located.bounds()
            })
            .reduce(
                || (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |x, y| (x.0.min(y.0), x.1.max(y.1)),
            );
        // Non-empty cells in key order (keys sort by z, y, x like the dense index).
        let mut cells: Vec<(u64, [i64; 3], u64, usize)> = Vec::new();
        for i in 0..dense_n {
            let n: u64 = (0..blocks.len()).map(|b| counts[b * dense_n + i]).sum();
            if n > 0 {
                let c = grid.coords(i);
                let key = cell_key(c).ok_or(BuildError::OutOfRange { distance: far })?;
                if n > u32::MAX as u64 {
                    let [x, y, z] = c.map(|v| v as i32);
                    return Err(BuildError::CellTooLarge { x, y, z, what: "more than 2^32 samples" });
                }
                cells.push((key, c, n, i));
            }
        }
        let nc = cells.len();

        // 2. Groups of cells within the budget, in key order.
        let budget = (self.options.memory_budget / slot_bytes).max(1);
        let mut groups: Vec<(usize, usize, u64)> = Vec::new();
        let (mut start, mut acc) = (0, 0u64);
        for (i, c) in cells.iter().enumerate() {
            if acc > 0 && acc + c.2 > budget {
                groups.push((start, i, acc));
                (start, acc) = (i, 0);
            }
            acc += c.2;
        }
        if start < nc || nc == 0 {
            groups.push((start, nc, acc));
        }
        // Each dense cell's group and its index among the group's cells.
        let mut group_of = vec![u32::MAX; dense_n];
        let mut local_of = vec![u32::MAX; dense_n];
        for (g, &(c0, c1, _)) in groups.iter().enumerate() {
            for (k, &(_, _, _, i)) in cells[c0..c1].iter().enumerate() {
                group_of[i] = g as u32;
                local_of[i] = k as u32;
            }
        }

        // The file: header and directory placeholders, blocks, then the real header and directory.
        let header_len = MapHeader::encoded_len(kin.joints(), &self.robot, &self.arm_toml);
        let data_offset = (header_len + nc * DIR_ENTRY) as u64;
        let mut out = AtomicFile::create(path)?;
        let io = |e: std::io::Error| BuildError::Io { path: path.to_path_buf(), error: e };
        out.writer.write_all(&vec![0u8; data_offset as usize]).map_err(io)?;
        let mut directory: Vec<DirEntry> = Vec::with_capacity(nc);
        let mut offset = data_offset;
        let mut largest_buffer = 0u64;
        for (g, &(c0, c1, n)) in groups.iter().enumerate() {
            // 3 and 4. Re-sweep the group's samples into place, then encode its cells
            // (`Fill::encode`), with four bytes per sample when the linear index and the
            // sub-cell fit in 32 bits, else eight.
            let stage = BuildStage::Fill { group: g, groups: groups.len() };
            largest_buffer = largest_buffer.max(n * slot_bytes);
            let done = AtomicU64::new(0);
            let fill = Fill {
                kin,
                tails: &tails,
                grid: &grid,
                blocks: &blocks,
                counts: &counts,
                cells: &cells[c0..c1],
                group_of: &group_of,
                local_of: &local_of,
                group: g as u32,
                samples: n as usize,
                s3,
                report: &|heads| report(stage, &done, heads),
            };
            let encoded = if narrow { fill.encode::<u32>(32 - sub_bits) } else { fill.encode::<u64>(SUB_SHIFT) };
            for (k, block) in encoded.into_iter().enumerate() {
                let (key, c, count, _) = cells[c0 + k];
                let len = u32::try_from(block.len()).map_err(|_| {
                    let [x, y, z] = c.map(|v| v as i32);
                    BuildError::CellTooLarge { x, y, z, what: "a block of more than 4 GiB" }
                })?;
                directory.push(DirEntry { key, offset, len, count: count as u32, crc: crc32fast::hash(&block) });
                out.writer.write_all(&block).map_err(io)?;
                offset += block.len() as u64;
            }
        }
        let mut dir_bytes = Vec::with_capacity(nc * DIR_ENTRY);
        for e in &directory {
            e.encode(&mut dir_bytes);
        }
        let header = MapHeader {
            version: VERSION,
            header_len: header_len as u32,
            fingerprint: self.fingerprint,
            samples: total,
            cells: nc as u64,
            file_len: offset,
            directory_offset: header_len as u64,
            data_offset,
            directory_crc: crc32fast::hash(&dir_bytes),
            codec: CODEC_VARINT_RUNS,
            cell_size: cell,
            subdivisions: s,
            head_joints: self.head_joints,
            bounds_min: lo,
            bounds_max: hi,
            tail: self.tail,
            centre: self.centre,
            joints: kin.joints().to_vec(),
            robot: self.robot.clone(),
            arm_toml: self.arm_toml.clone(),
        };
        let head_bytes = header.encode();
        debug_assert_eq!(head_bytes.len(), header_len);
        out.finish(&head_bytes, &dir_bytes).map_err(io)?;
        Ok(BuildReport {
            path: path.to_path_buf(),
            samples: total,
            cells: nc as u64,
            file_len: offset,
            groups: groups.len(),
            largest_buffer,
        })
    }
}

/// Where the sub-cell index sits in a 64-bit fill slot (the linear index takes the 40 bits
/// below).
const SUB_SHIFT: u32 = 40;

#[cfg(test)]
thread_local! {
    /// Tests force eight-byte slots with this, to compare them with four-byte ones.
    static FORCE_WIDE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// True when every sample fits a four-byte slot: linear indices relative to their block below
/// `span` and sub-cells of `sub_bits` bits.
fn narrow_slots(span: u64, sub_bits: u32) -> bool {
    #[cfg(test)]
    if FORCE_WIDE.with(std::cell::Cell::get) {
        return false;
    }
    span <= 1u64 << (32 - sub_bits)
}

/// A fill slot: a sample's sub-cell in the bits from `shift` up, its linear index (relative to
/// its block's first) below.
trait Slot: Copy + Default + Send + Sync {
    fn pack(sub: usize, linear: u64, shift: u32) -> Self;
    fn split(self, shift: u32) -> (usize, u64);
}

impl Slot for u32 {
    #[inline(always)]
    fn pack(sub: usize, linear: u64, shift: u32) -> u32 {
        ((sub as u32) << shift) | linear as u32
    }
    #[inline(always)]
    fn split(self, shift: u32) -> (usize, u64) {
        ((self >> shift) as usize, (self & ((1 << shift) - 1)) as u64)
    }
}

impl Slot for u64 {
    #[inline(always)]
    fn pack(sub: usize, linear: u64, shift: u32) -> u64 {
        ((sub as u64) << shift) | linear
    }
    #[inline(always)]
    fn split(self, shift: u32) -> (usize, u64) {
        ((self >> shift) as usize, self & ((1 << shift) - 1))
    }
}

/// One group's fill sweep and encoding (steps 3 and 4 of [`MapBuilder::build`]).
struct Fill<'a> {
    kin: &'a CentreKinematics,
    tails: &'a TailLanes,
    grid: &'a CellGrid,
    blocks: &'a [(u64, u64)],
    /// Samples per (block, dense cell), block-major.
    counts: &'a [u64],
    /// The group's cells: (key, coordinates, samples, dense index).
    cells: &'a [(u64, [i64; 3], u64, usize)],
    group_of: &'a [u32],
    local_of: &'a [u32],
    group: u32,
    /// The group's samples.
    samples: usize,
    s3: usize,
    /// Called with the number of heads swept.
    report: &'a (dyn Fn(u64) + Sync),
}

impl Fill<'_> {
    /// Re-sweeps the heads, writing each sample of the group (sub-cell and linear index, in a
    /// slot of type `T`) at its final position: per cell, blocks in order, each block in linear
    /// order. Then encodes each cell: a stable counting sort by sub-cell keeps each sub-cell's
    /// indices sorted. Returns the cells' blocks in order.
    fn encode<T: Slot>(&self, shift: u32) -> Vec<Vec<u8>> {
        let dense_n = self.group_of.len();
        // Zeroed by the allocator (fresh pages, touched first by the sweep's threads).
        let mut buf = vec![T::default(); self.samples];
        // Every block's piece of every cell of the group, carved from `buf` in order (per cell,
        // blocks in order): the blocks write disjoint slices, each in linear order.
        let mut pieces: Vec<Vec<&mut [T]>> =
            (0..self.blocks.len()).map(|_| Vec::with_capacity(self.cells.len())).collect();
        let mut rest: &mut [T] = &mut buf;
        for &(_, _, _, i) in self.cells {
            for (b, mine) in pieces.iter_mut().enumerate() {
                let (piece, tail) = std::mem::take(&mut rest).split_at_mut(self.counts[b * dense_n + i] as usize);
                mine.push(piece);
                rest = tail;
            }
        }
        let tail_n = self.kin.tail_count();
        pieces.par_iter_mut().zip(self.blocks.par_iter()).for_each(|(mine, &(a, b))| {
            let mut located = Located::new(self.tails);
            for h in a..b {
                self.grid.locate_head(&self.kin.tables().0[h as usize], self.tails, &mut located);
                let rel = (h - a) * tail_n;
                for (t, (&i, &sub)) in located.cells[..self.tails.n].iter().zip(&located.subs).enumerate() {
                    let i = i as usize;
                    if self.group_of[i] == self.group {
                        let slot = &mut mine[self.local_of[i] as usize];
                        // The counting sweep sized every piece for exactly these samples.
                        let (first, tail) = std::mem::take(slot).split_first_mut().expect("a counted sample");
                        *first = T::pack(sub as usize, rel + t as u64, shift);
                        *slot = tail;
                    }
                }
            }
            (self.report)(b - a);
        });
        drop(pieces);
        let mut starts = Vec::with_capacity(self.cells.len() + 1);
        let mut pos = 0usize;
        for c in self.cells {
            starts.push(pos);
            pos += c.2 as usize;
        }
        starts.push(pos);
        let s3 = self.s3;
        (0..self.cells.len())
            .into_par_iter()
            .map(|k| {
                let slice = &buf[starts[k]..starts[k + 1]];
                let i = self.cells[k].3;
                // The cell's slice is its blocks' pieces in block order, so its linear indices
                // ascend: the distinct heads come in order, with a division only per new head.
                let mut heads = Vec::new();
                let mut head_end = 0u64;
                let mut new_head = |lin: u64| {
                    if lin >= head_end {
                        let h = lin / tail_n;
                        heads.push(h);
                        head_end = (h + 1) * tail_n;
                    }
                };
                let (sorted, first) = if s3 == 1 {
                    // One sub-cell: the slice is already in order.
                    let mut sorted = Vec::with_capacity(slice.len());
                    self.for_each_sample(slice, i, shift, |_, lin| {
                        new_head(lin);
                        sorted.push(lin);
                    });
                    (sorted, vec![0, slice.len()])
                } else {
                    let mut first = vec![0usize; s3 + 1];
                    for v in slice {
                        first[v.split(shift).0 + 1] += 1;
                    }
                    for i in 0..s3 {
                        first[i + 1] += first[i];
                    }
                    let mut sorted = vec![0u64; slice.len()];
                    let mut next = first.clone();
                    self.for_each_sample(slice, i, shift, |sub, lin| {
                        new_head(lin);
                        sorted[next[sub]] = lin;
                        next[sub] += 1;
                    });
                    (sorted, first)
                };
                let subs: Vec<&[u64]> = (0..s3).map(|i| &sorted[first[i]..first[i + 1]]).collect();
                encode_block(&heads, &subs)
            })
            .collect()
    }

    /// Calls `f(sub-cell, linear index)` for each sample of the slice of dense cell `i`, in
    /// order (its blocks' pieces one after the other).
    #[inline(always)]
    fn for_each_sample<T: Slot>(&self, slice: &[T], i: usize, shift: u32, mut f: impl FnMut(usize, u64)) {
        let (dense_n, tail_n) = (self.group_of.len(), self.kin.tail_count());
        let mut at = 0;
        for (b, &(a, _)) in self.blocks.iter().enumerate() {
            let len = self.counts[b * dense_n + i] as usize;
            let base = a * tail_n;
            for v in &slice[at..at + len] {
                let (sub, rel) = v.split(shift);
                f(sub, base + rel);
            }
            at += len;
        }
    }
}

/// The dense grid of cells over a box that holds every wrist centre. A point's cell and
/// sub-cell come from one multiply-add and one truncating conversion per axis (in sub-cell
/// units, shifted to be positive, so truncation is the floor) and two small table lookups: no
/// divisions and no library calls in the builder's inner loop.
struct CellGrid {
    lo: [i64; 3],
    dims: [usize; 3],
    inv_sub: f64,
    offset: DVec3,
    /// Per axis, per sub-cell coordinate: (dense cell coordinate, sub-cell coordinate).
    tables: [Vec<(u32, u32)>; 3],
    s: usize,
}

impl CellGrid {
    /// The grid over the box `lo..hi`, or the number of its cells when they are more than
    /// `max_cells`, or too many to number in 31 bits (also per axis in sub-cells).
    fn new(lo: DVec3, hi: DVec3, cell: f64, s: u32, max_cells: u64) -> Result<CellGrid, f64> {
        // One cell of margin on each side covers rounding in the box and in `locate`.
        let a = (lo / cell).floor().to_array().map(|v| v - 1.0);
        let b = (hi / cell).floor().to_array().map(|v| v + 1.0);
        let dims_f = [0, 1, 2].map(|k| b[k] - a[k] + 1.0);
        let cells = dims_f.iter().product::<f64>();
        let limit = (max_cells as f64).min(i32::MAX as f64);
        if cells >= limit || dims_f.iter().any(|&d| d * s as f64 >= i32::MAX as f64) {
            return Err(cells);
        }
        let a = a.map(|v| v as i64);
        let dims = dims_f.map(|d| d as usize);
        let su = s as usize;
        let tables = dims.map(|d| (0..d * su).map(|v| ((v / su) as u32, (v % su) as u32)).collect());
        Ok(CellGrid {
            lo: a,
            dims,
            inv_sub: s as f64 / cell,
            offset: DVec3::from_array(a.map(|v| -(v as f64) * s as f64)),
            tables,
            s: su,
        })
    }

    fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// The cells of every sample of one head: [`CellGrid::locate`] of each centre
    /// `head * tail`, and the box of those centres, into `out`.
    ///
    /// The same arithmetic as `DAffine3::transform_point3` and `locate`, operation by operation
    /// (multiplications and additions in the same order, no fused multiply-add; the clamp to the
    /// grid done before the truncation, which gives the same integer), so the same bits, but
    /// [`LANES`] tails at a time: compiled for AVX2 where the processor has it, the lanes are one
    /// vector each.
    fn locate_head(&self, head: &DAffine3, tails: &TailLanes, out: &mut Located) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { self.locate_head_avx2(head, tails, out) };
            return;
        }
        self.locate_head_lanes(head, tails, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn locate_head_avx2(&self, head: &DAffine3, tails: &TailLanes, out: &mut Located) {
        self.locate_head_lanes(head, tails, out);
    }

    #[inline(always)]
    fn locate_head_lanes(&self, head: &DAffine3, tails: &TailLanes, out: &mut Located) {
        let (m, t) = (head.matrix3, head.translation);
        let rows = [
            [m.x_axis.x, m.y_axis.x, m.z_axis.x, t.x],
            [m.x_axis.y, m.y_axis.y, m.z_axis.y, t.y],
            [m.x_axis.z, m.y_axis.z, m.z_axis.z, t.z],
        ];
        let off = self.offset.to_array();
        let top = [0, 1, 2].map(|k| (self.dims[k] * self.s - 1) as f64);
        let (inv, s) = (self.inv_sub, self.s);
        let [d0, d1] = [self.dims[0] as i32, self.dims[1] as i32];
        let chunks = tails.x.chunks_exact(LANES).zip(tails.y.chunks_exact(LANES)).zip(tails.z.chunks_exact(LANES));
        let outs = out.cells.chunks_exact_mut(LANES).zip(out.coords.chunks_exact_mut(LANES));
        for (((xs, ys), zs), (cells, coords)) in chunks.zip(outs) {
            let mut v = [[0i32; LANES]; 3];
            for (k, row) in rows.iter().enumerate() {
                for l in 0..LANES {
                    let c = row[0] * xs[l] + row[1] * ys[l] + row[2] * zs[l] + row[3];
                    out.lo[k][l] = if c < out.lo[k][l] { c } else { out.lo[k][l] };
                    out.hi[k][l] = if c > out.hi[k][l] { c } else { out.hi[k][l] };
                    let x = c * inv + off[k];
                    let x = if x > 0.0 { x } else { 0.0 };
                    let x = if x < top[k] { x } else { top[k] };
                    // SAFETY: `x` is in [0, top], top < 2^31 (`CellGrid::new`), not NaN.
                    v[k][l] = unsafe { x.to_int_unchecked::<i32>() };
                }
            }
            if s == 1 {
                for l in 0..LANES {
                    cells[l] = ((v[2][l] * d1 + v[1][l]) * d0 + v[0][l]) as u32;
                }
            } else {
                for l in 0..LANES {
                    coords[l] = [v[0][l] as u32, v[1][l] as u32, v[2][l] as u32];
                }
            }
        }
        if s > 1 {
            for ((cell, sub), c) in out.cells.iter_mut().zip(&mut out.subs).zip(&out.coords) {
                let look = |k: usize| self.tables[k][c[k] as usize];
                let ((cx, sx), (cy, sy), (cz, sz)) = (look(0), look(1), look(2));
                *cell = (cz * self.dims[1] as u32 + cy) * self.dims[0] as u32 + cx;
                *sub = (sz * s as u32 + sy) * s as u32 + sx;
            }
        }
    }

    /// The dense index of a point's cell and its sub-cell `(sz * S + sy) * S + sx`. A point
    /// lies within rounding of its cell's box; a query grows its boxes by more than that.
    #[cfg(test)]
    #[inline(always)]
    fn locate(&self, p: DVec3) -> (usize, usize) {
        let v = p * self.inv_sub + self.offset;
        // A signed 32-bit conversion is one instruction (plus Rust's saturation); `as usize`
        // from f64 is a longer sequence on x86-64. Sub-cell coordinates are below 2^24.
        let look = |k: usize, x: f64| {
            let t = &self.tables[k];
            t[(x as i32).clamp(0, t.len() as i32 - 1) as usize]
        };
        let ((cx, sx), (cy, sy), (cz, sz)) = (look(0, v.x), look(1, v.y), look(2, v.z));
        let s = self.s;
        (
            (cz as usize * self.dims[1] + cy as usize) * self.dims[0] + cx as usize,
            (sz as usize * s + sy as usize) * s + sx as usize,
        )
    }

    fn coords(&self, i: usize) -> [i64; 3] {
        let x = i % self.dims[0];
        let y = (i / self.dims[0]) % self.dims[1];
        let z = i / (self.dims[0] * self.dims[1]);
        [x as i64 + self.lo[0], y as i64 + self.lo[1], z as i64 + self.lo[2]]
    }
}

/// The lanes of the builder's cell pass (four `f64`, one AVX2 vector).
const LANES: usize = 4;

/// The tail points, one array per axis, padded to a multiple of [`LANES`] with copies of the
/// last point (which do not move a box of centres).
struct TailLanes {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// The number of tails (without the padding).
    n: usize,
}

impl TailLanes {
    fn new(tails: &[DVec3]) -> TailLanes {
        let n = tails.len();
        let padded = n.div_ceil(LANES) * LANES;
        let last = tails.last().copied().unwrap_or(DVec3::ZERO);
        let axis = |k: usize| (0..padded).map(|i| tails.get(i).unwrap_or(&last)[k]).collect();
        TailLanes { x: axis(0), y: axis(1), z: axis(2), n }
    }
}

/// A worker's output of [`CellGrid::locate_head`]: per tail its dense cell and sub-cell, and
/// the box of the centres located so far, per lane.
struct Located {
    cells: Vec<u32>,
    subs: Vec<u32>,
    /// Sub-cell coordinates per tail (only with sub-cells).
    coords: Vec<[u32; 3]>,
    lo: [[f64; LANES]; 3],
    hi: [[f64; LANES]; 3],
}

impl Located {
    fn new(tails: &TailLanes) -> Located {
        let padded = tails.x.len();
        Located {
            cells: vec![0; padded],
            subs: vec![0; padded],
            coords: vec![[0; 3]; padded],
            lo: [[f64::INFINITY; LANES]; 3],
            hi: [[f64::NEG_INFINITY; LANES]; 3],
        }
    }

    /// The box of every centre located.
    fn bounds(&self) -> (DVec3, DVec3) {
        let fold = |v: &[[f64; LANES]; 3], f: fn(f64, f64) -> f64| {
            DVec3::from_array([0, 1, 2].map(|k| v[k].iter().copied().reduce(f).unwrap_or(f64::NAN)))
        };
        (fold(&self.lo, f64::min), fold(&self.hi, f64::max))
    }
}

/// The map file being written: a [`StagedFile`] (a temporary beside the target, removed if the
/// build fails; the temporaries of killed builds are removed when the next one starts) behind a
/// large buffer, renamed over the target when finished.
struct AtomicFile {
    writer: BufWriter<StagedFile>,
}

impl AtomicFile {
    fn create(path: &Path) -> Result<AtomicFile, BuildError> {
        let staged = StagedFile::create(path).map_err(|e| BuildError::Io { path: e.path, error: e.error })?;
        Ok(AtomicFile { writer: BufWriter::with_capacity(1 << 20, staged) })
    }

    fn finish(self, header: &[u8], directory: &[u8]) -> std::io::Result<()> {
        let mut staged = self.writer.into_inner().map_err(|e| e.into_error())?;
        let f = staged.file();
        f.seek(SeekFrom::Start(0))?;
        f.write_all(header)?;
        f.write_all(directory)?;
        staged.persist().map_err(|e| e.error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::ArmsFile;
    use ikseed_kinematics::glam::{DMat3, DQuat};
    use proptest::prelude::*;

    proptest! {
        /// The lane-wise cell pass gives, for every tail, the cell and sub-cell that the
        /// scalar transform and `locate` give, and the same box of centres, also for points off
        /// the grid (clamped to its border: the grid's box here is random, not the centres').
        #[test]
        fn the_lane_pass_locates_like_the_scalar_one(
            q in prop::array::uniform4(-1.0f64..1.0),
            t in prop::array::uniform3(-0.5f64..0.5),
            tails in prop::collection::vec(prop::array::uniform3(-0.8f64..0.8), 1..40),
            lo in prop::array::uniform3(-0.6f64..0.0),
            size in prop::array::uniform3(0.01f64..1.0),
            cell in 0.02f64..0.3,
            s in 1u32..5,
        ) {
            let q = DQuat::from_array(q);
            prop_assume!(q.length() > 0.1);
            let head = DAffine3::from_mat3_translation(DMat3::from_quat(q.normalize()), DVec3::from_array(t));
            let lo = DVec3::from_array(lo);
            let grid = CellGrid::new(lo, lo + DVec3::from_array(size), cell, s, u64::MAX).unwrap();
            let points: Vec<DVec3> = tails.iter().map(|&p| DVec3::from_array(p)).collect();
            let lanes = TailLanes::new(&points);
            let mut out = Located::new(&lanes);
            grid.locate_head(&head, &lanes, &mut out);
            let (mut blo, mut bhi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            for (k, p) in points.iter().enumerate() {
                let c = head.transform_point3(*p);
                (blo, bhi) = (blo.min(c), bhi.max(c));
                let (cell, sub) = grid.locate(c);
                prop_assert_eq!((out.cells[k] as usize, out.subs[k] as usize), (cell, sub), "tail {}", k);
            }
            prop_assert_eq!(out.bounds(), (blo, bhi));
        }
    }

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
