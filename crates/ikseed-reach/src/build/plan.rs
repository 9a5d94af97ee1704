//! The plan of a build: before the counting sweep, the box that holds every wrist centre (from
//! the centre tables alone), the dense cell grid over it, the blocks of head indices and the fill
//! slots' width ([`Plan`]); after it, the non-empty cells in key order and their groups within
//! the memory budget ([`Layout`]).

use ikseed_kinematics::glam::DVec3;

use crate::error::BuildError;
use crate::format::{KEY_BIAS, cell_key};
use crate::grid::CentreKinematics;

use super::cells::{CellGrid, TailLanes};
use super::fill::narrow_slots;
use super::{BuildOptions, option_err};

/// A non-empty cell: (key, coordinates, samples, dense index).
pub(super) type PlannedCell = (u64, [i64; 3], u64, usize);

/// What a build fixes before its counting sweep.
pub(super) struct Plan {
    /// The largest coordinate of the box around the wrist centres.
    pub(super) far: f64,
    pub(super) grid: CellGrid,
    /// The tail points, in lanes.
    pub(super) tails: TailLanes,
    /// Head-index blocks: fixed ranges independent of the thread count.
    pub(super) blocks: Vec<(u64, u64)>,
    /// Sub-cells per cell.
    pub(super) s3: usize,
    /// The bits of a sub-cell in a fill slot.
    pub(super) sub_bits: u32,
    /// Four-byte fill slots (else eight).
    pub(super) narrow: bool,
    pub(super) slot_bytes: u64,
}

impl Plan {
    /// The box around the wrist centres, the cell grid over it, the blocks and the slots.
    pub(super) fn new(kin: &CentreKinematics, options: &BuildOptions) -> Result<Plan, BuildError> {
        let cell = options.cell_size;
        let s = options.subdivisions;
        let s3 = (s * s * s) as usize;
        let tail_n = kin.tail_count();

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
        let grid = CellGrid::new(blo, bhi, cell, s, options.memory_budget / 8).map_err(|cells| {
            option_err(
                "cell_size",
                format!(
                    "{cell} m cells are too small for this arm: its wrist centres span a box of {:.3} x {:.3} x \
                     {:.3} m, {cells:.3e} cells, whose counts (8 bytes each) would not fit the memory budget of {} \
                     bytes: use larger cells or a larger budget",
                    bhi.x - blo.x,
                    bhi.y - blo.y,
                    bhi.z - blo.z,
                    options.memory_budget
                ),
            )
        })?;

        let dense_n = grid.len();
        let blocks = blocks(kin.head_count(), (options.memory_budget / 4 / (dense_n as u64 * 8)).clamp(1, 64));
        // A fill slot holds a sample's sub-cell and its linear index relative to its block's
        // first: four bytes when both fit in 32 bits, else eight.
        let sub_bits = (usize::BITS - (s3 - 1).leading_zeros()).max(1);
        let span = blocks.iter().map(|&(a, b)| (b - a) * tail_n).max().unwrap_or(0);
        let narrow = narrow_slots(span, sub_bits);
        let slot_bytes = if narrow { 4 } else { 8 };
        let tails = TailLanes::new(kin.tables().1);
        Ok(Plan { far, grid, tails, blocks, s3, sub_bits, narrow, slot_bytes })
    }

    /// The layout that the counting sweep's `counts` (samples per (block, dense cell),
    /// block-major) and `bounds` (the exact box of the wrist centres) fix: the non-empty cells
    /// and, in key order, their groups within `memory_budget`.
    pub(super) fn layout(
        &self,
        counts: Vec<u64>,
        bounds: (DVec3, DVec3),
        memory_budget: u64,
    ) -> Result<Layout, BuildError> {
        let dense_n = self.grid.len();
        let blocks = &self.blocks;
        // Non-empty cells in key order (keys sort by z, y, x like the dense index).
        let mut cells: Vec<PlannedCell> = Vec::new();
        for i in 0..dense_n {
            let n: u64 = (0..blocks.len()).map(|b| counts[b * dense_n + i]).sum();
            if n > 0 {
                let c = self.grid.coords(i);
                let key = cell_key(c).ok_or(BuildError::OutOfRange { distance: self.far })?;
                if n > u32::MAX as u64 {
                    let [x, y, z] = c.map(|v| v as i32);
                    return Err(BuildError::CellTooLarge { x, y, z, what: "more than 2^32 samples" });
                }
                cells.push((key, c, n, i));
            }
        }
        let nc = cells.len();

        // 2. Groups of cells within the budget, in key order.
        let budget = (memory_budget / self.slot_bytes).max(1);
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
        Ok(Layout { counts, bounds, cells, groups, group_of, local_of })
    }
}

/// Head-index blocks of `head_count` heads: fixed ranges independent of the thread count.
fn blocks(head_count: u64, max_blocks: u64) -> Vec<(u64, u64)> {
    let h = head_count;
    let b = h.clamp(1, max_blocks.max(1));
    (0..b).map(|i| (i * h / b, (i + 1) * h / b)).collect()
}

/// What the counting sweep fixes: the cells and their groups.
pub(super) struct Layout {
    /// Samples per (block, dense cell), block-major.
    pub(super) counts: Vec<u64>,
    /// The exact box of the wrist centres.
    pub(super) bounds: (DVec3, DVec3),
    /// The non-empty cells in key order.
    pub(super) cells: Vec<PlannedCell>,
    /// Per group: its first and past-the-end cell and its samples.
    pub(super) groups: Vec<(usize, usize, u64)>,
    /// Each dense cell's group and its index among the group's cells.
    pub(super) group_of: Vec<u32>,
    pub(super) local_of: Vec<u32>,
}
