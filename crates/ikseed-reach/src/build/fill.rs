//! Filling the cells of one group: the fill slots (a sample's sub-cell and linear index in four
//! or eight bytes), the group's fill context ([`Fill`]), and sorting each cell's samples by
//! sub-cell and encoding its block.

use rayon::prelude::*;

use crate::block::encode_block;
use crate::grid::CentreKinematics;

use super::cells::{CellGrid, TailLanes};
use super::plan::PlannedCell;

/// Where the sub-cell index sits in a 64-bit fill slot (the linear index takes the 40 bits
/// below).
pub(super) const SUB_SHIFT: u32 = 40;

#[cfg(test)]
thread_local! {
    /// Tests force eight-byte slots with this, to compare them with four-byte ones.
    pub(super) static FORCE_WIDE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// True when every sample fits a four-byte slot: linear indices relative to their block below
/// `span` and sub-cells of `sub_bits` bits.
pub(super) fn narrow_slots(span: u64, sub_bits: u32) -> bool {
    #[cfg(test)]
    if FORCE_WIDE.with(std::cell::Cell::get) {
        return false;
    }
    span <= 1u64 << (32 - sub_bits)
}

/// A fill slot: a sample's sub-cell in the bits from `shift` up, its linear index (relative to
/// its block's first) below.
pub(super) trait Slot: Copy + Default + Send + Sync {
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
///
/// [`MapBuilder::build`]: super::MapBuilder::build
pub(super) struct Fill<'a> {
    pub(super) kin: &'a CentreKinematics,
    pub(super) tails: &'a TailLanes,
    pub(super) grid: &'a CellGrid,
    pub(super) blocks: &'a [(u64, u64)],
    /// Samples per (block, dense cell), block-major.
    pub(super) counts: &'a [u64],
    /// The group's cells: (key, coordinates, samples, dense index).
    pub(super) cells: &'a [PlannedCell],
    pub(super) group_of: &'a [u32],
    pub(super) local_of: &'a [u32],
    pub(super) group: u32,
    /// The group's samples.
    pub(super) samples: usize,
    pub(super) s3: usize,
    /// Called with the number of heads swept.
    pub(super) report: &'a (dyn Fn(u64) + Sync),
}

impl Fill<'_> {
    /// Re-sweeps the heads, writing each sample of the group (sub-cell and linear index, in a
    /// slot of type `T`) at its final position ([`Fill::sweep`]). Then encodes each cell: a
    /// stable counting sort by sub-cell keeps each sub-cell's indices sorted. Returns the
    /// cells' blocks in order.
    pub(super) fn encode<T: Slot>(&self, shift: u32) -> Vec<Vec<u8>> {
        let buf = self.sweep::<T>(shift);
        let tail_n = self.kin.tail_count();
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
