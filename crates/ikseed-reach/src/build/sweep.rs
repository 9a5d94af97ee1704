//! The parallel sweeps over the samples, by fixed blocks of head indices: the counting sweep
//! (samples per block and cell, and the exact box of the wrist centres) and a group's fill
//! sweep, which writes each of its samples straight to its final position.

use ikseed_kinematics::glam::DVec3;
use rayon::prelude::*;

use crate::grid::CentreKinematics;

use super::cells::Located;
use super::fill::{Fill, Slot};
use super::plan::Plan;

/// The counting sweep (step 1 of [`MapBuilder::build`]): the samples per (block, dense cell),
/// block-major, and the exact box of the wrist centres. `report` is called with the number of
/// heads swept.
///
/// [`MapBuilder::build`]: super::MapBuilder::build
pub(super) fn count(kin: &CentreKinematics, plan: &Plan, report: &(dyn Fn(u64) + Sync)) -> (Vec<u64>, (DVec3, DVec3)) {
    let (grid, tails) = (&plan.grid, &plan.tails);
    let dense_n = grid.len();
    let mut counts: Vec<u64> = vec![0; plan.blocks.len() * dense_n];
    let bounds = counts
        .par_chunks_mut(dense_n)
        .zip(plan.blocks.par_iter())
        .map(|(count, &(a, b))| {
            let mut located = Located::new(tails);
            for h in a..b {
                grid.locate_head(&kin.tables().0[h as usize], tails, &mut located);
                for &i in &located.cells[..tails.n] {
                    count[i as usize] += 1;
                }
            }
            report(b - a);
            located.bounds()
        })
        .reduce(|| (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |x, y| (x.0.min(y.0), x.1.max(y.1)));
    (counts, bounds)
}

impl Fill<'_> {
    /// Re-sweeps the heads, writing each sample of the group (sub-cell and linear index, in a
    /// slot of type `T`) at its final position: per cell, blocks in order, each block in linear
    /// order. Returns the group's buffer of slots.
    pub(super) fn sweep<T: Slot>(&self, shift: u32) -> Vec<T> {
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
        buf
    }
}
