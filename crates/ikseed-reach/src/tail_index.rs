//! The tail index of a query radius: for any point of the tail frame, the tail points that may
//! lie within the radius of it, found with one voxel lookup.
//!
//! A sample's wrist centre is `Head[a] * Tail[b]` (see [`crate::grid`]); a rigid transform keeps
//! distances, so the samples of head `a` within `r` of a point `p` are the tails within `r` of
//! `Head[a]^-1 p`. The index divides the tail points' bounding box, grown by the radius, into
//! voxels, and lists for every voxel each tail point within the radius of the voxel's box
//! (a tail point is listed in several voxels: this is memory, never the file). A query then
//! moves its point into the frame of each head a cell's head table names and tests the tails of
//! one list. The index depends only on the tail table and the radius, so a map builds it the
//! first time a radius is queried and keeps it.

use ikseed_kinematics::glam::{DVec3, Vec3A};

/// The most voxels and (estimated) list entries an index may have; beyond, its voxels grow.
const MAX_VOXELS: f64 = (1u64 << 22) as f64;
const MAX_ENTRIES: f64 = (1u64 << 24) as f64;

/// A tail point, stored in single precision, and its tail index.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(crate) struct Entry {
    p: [f32; 3],
    tail: u32,
}

/// See the module documentation.
#[derive(Debug)]
pub(crate) struct TailIndex {
    /// The radius it was built for (`f64::to_bits`).
    radius_bits: u64,
    /// The squared radius of the single-precision prefilter: it passes every tail within the
    /// query's prefilter radius of the point, whatever the rounding.
    pre2: f32,
    origin: DVec3,
    inv_g: f64,
    dims: [usize; 3],
    dimf: DVec3,
    /// One bit per voxel, set when its list is not empty; `rank[w]`: the set bits before word
    /// `w`. A query's voxel is tested here (a few hundred kilobytes, which stay in cache) before
    /// any list is read.
    occupied: Vec<u64>,
    rank: Vec<u32>,
    /// `start[k]..start[k + 1]`: the entries of the `k`-th non-empty voxel (and a last, empty
    /// list).
    start: Vec<u32>,
    entries: Vec<Entry>,
    /// The longest list.
    longest: usize,
}

impl TailIndex {
    /// The index of `tails` for queries within `pre` (the query radius plus the slack of the
    /// head-frame prefilter); `radius` is the query radius it is kept for.
    pub(crate) fn new(tails: &[DVec3], radius: f64, pre: f64) -> TailIndex {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for t in tails {
            lo = lo.min(*t);
            hi = hi.max(*t);
        }
        if tails.is_empty() {
            (lo, hi) = (DVec3::ZERO, DVec3::ZERO);
        }
        // The prefilter runs in single precision: a tail's point and the query point in the
        // head's frame are each within `(m + pre) 2^-23` of the exact ones where it matters
        // (each coordinate within `(m + pre) 2^-24`, `m` the tails' largest magnitude), and the
        // difference and its square add a few units of `2^-24` relative. The prefilter radius
        // grows by four times that, and the voxels' lists by a further 1e-9 m for the rounding
        // of the voxel a point falls in.
        let m = lo.abs().max(hi.abs()).max_element();
        let pre_f = pre + (m + pre) * 2f64.powi(-21) + 1e-12;
        let reach = pre_f + 1e-9 + m * 1e-15;
        let ext = hi - lo + DVec3::splat(2.0 * reach);
        let mut g = (reach / 1.5).max(1e-4);
        let dims = loop {
            let dims: [usize; 3] = core::array::from_fn(|a| (ext[a] / g).floor() as usize + 1);
            let voxels = dims.iter().map(|&d| d as f64).product::<f64>();
            let per_tail = ((2.0 * reach) / g + 2.0).powi(3);
            if voxels <= MAX_VOXELS && per_tail * tails.len() as f64 <= MAX_ENTRIES {
                break dims;
            }
            g *= 1.5;
        };
        let origin = lo - DVec3::splat(reach);
        let inv_g = 1.0 / g;
        let n = dims[0] * dims[1] * dims[2];
        let lin = |v: [usize; 3]| (v[2] * dims[1] + v[1]) * dims[0] + v[0];
        // Every voxel whose box lies within `reach` of tail `t`, in voxel order.
        let each_voxel = |t: DVec3, f: &mut dyn FnMut(usize)| {
            let a0: [usize; 3] = core::array::from_fn(|a| ((t[a] - reach - origin[a]) * inv_g).max(0.0) as usize);
            let a1: [usize; 3] =
                core::array::from_fn(|a| (((t[a] + reach - origin[a]) * inv_g).max(0.0) as usize).min(dims[a] - 1));
            let gap = |x: f64, k: usize, a: usize| {
                let b0 = origin[a] + k as f64 * g;
                let d = if x < b0 {
                    b0 - x
                } else if x > b0 + g {
                    x - b0 - g
                } else {
                    0.0
                };
                d * d
            };
            for z in a0[2]..=a1[2] {
                let dz = gap(t.z, z, 2);
                for y in a0[1]..=a1[1] {
                    let dy = dz + gap(t.y, y, 1);
                    for x in a0[0]..=a1[0] {
                        if dy + gap(t.x, x, 0) <= reach * reach {
                            f(lin([x, y, z]));
                        }
                    }
                }
            }
        };
        let mut start = vec![0u32; n + 1];
        for t in tails {
            each_voxel(*t, &mut |v| start[v + 1] += 1);
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut entries = vec![Entry::default(); start[n] as usize];
        let mut next = start.clone();
        for (b, t) in tails.iter().enumerate() {
            let e = Entry { p: t.as_vec3().to_array(), tail: b as u32 };
            each_voxel(*t, &mut |v| {
                entries[next[v] as usize] = e;
                next[v] += 1;
            });
        }
        let mut occupied = vec![0u64; n.div_ceil(64)];
        let mut rank = Vec::with_capacity(occupied.len());
        let mut compact = Vec::new();
        for v in 0..n {
            if v % 64 == 0 {
                rank.push(compact.len() as u32);
            }
            if start[v + 1] > start[v] {
                occupied[v / 64] |= 1 << (v % 64);
                compact.push(start[v]);
            }
        }
        compact.push(start[n]);
        let longest = compact.windows(2).map(|w| (w[1] - w[0]) as usize).max().unwrap_or(0);
        // An empty list after the last, so that `start[0..2]` exists even without tails.
        compact.push(start[n]);
        TailIndex {
            longest,
            radius_bits: radius.to_bits(),
            pre2: (pre_f * pre_f * (1.0 + 2f64.powi(-19))) as f32,
            origin,
            inv_g,
            dims,
            dimf: DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64),
            occupied,
            rank,
            start: compact,
            entries,
        }
    }

    /// The radius the index was built for.
    pub(crate) fn radius_bits(&self) -> u64 {
        self.radius_bits
    }

    /// The range of the entries of the voxel holding `local` (none outside the index: no tail
    /// lies within the radius of it), and a prefetch of the first.
    #[cfg(test)]
    pub(crate) fn lookup(&self, local: DVec3) -> Option<(u32, u32)> {
        let r = self.lookup_range(local);
        (r.0 < r.1).then_some(r)
    }

    /// The range of the entries of the voxel holding `local`, empty outside the index (no tail
    /// lies within the radius of it), and a prefetch of the first entry. Without a branch on
    /// the outcome, which is unpredictable in a query (about half the heads' voxels are empty).
    #[inline]
    pub(crate) fn lookup_range(&self, local: DVec3) -> (u32, u32) {
        let u = (local - self.origin) * self.inv_g;
        // Also false for NaN.
        let inside = (u.cmpge(DVec3::ZERO) & u.cmplt(self.dimf)).all();
        // Clamped to the grid (NaN to 0), so that the voxel read below exists either way.
        let c = u.max(DVec3::ZERO).min(self.dimf - 1.0);
        // SAFETY: each coordinate is in [0, dims - 1] and the dimensions are below 2^22
        // (`MAX_VOXELS`): a plain truncation, one instruction, where `as usize` is a longer
        // saturating sequence.
        let [x, y, z] = c.to_array().map(|c| unsafe { c.to_int_unchecked::<u32>() } as usize);
        let v = (z * self.dims[1] + y) * self.dims[0] + x;
        let word = self.occupied[v / 64];
        let hit = inside & ((word >> (v % 64)) & 1 != 0);
        let below = word & ((1u64 << (v % 64)) - 1);
        // A miss reads the first list's bounds (`start` has at least two entries), in cache.
        let k = if hit { (self.rank[v / 64] + below.count_ones()) as usize } else { 0 };
        let (s, e) = (self.start[k], self.start[k + 1]);
        self.prefetch_entry(s as usize);
        if hit { (s, e) } else { (s, s) }
    }

    /// Prefetches the cache lines of the entries of `range` (four entries per line).
    #[inline]
    pub(crate) fn prefetch(&self, range: (u32, u32)) {
        for i in (range.0 as usize..range.1 as usize).step_by(4) {
            self.prefetch_entry(i);
        }
    }

    /// Prefetches the cache line of entry `i` (`i <= entries.len()`).
    #[inline(always)]
    fn prefetch_entry(&self, i: usize) {
        debug_assert!(i <= self.entries.len());
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a prefetch is only a hint: it never faults, whatever the address; the pointer
        // is an entry of the slice or its end (`i <= len`), so forming it is sound.
        unsafe {
            use core::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            _mm_prefetch(self.entries.as_ptr().add(i).cast::<i8>(), _MM_HINT_T0);
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = i;
    }

    /// Writes the tail of each entry of `range` whose point lies within the prefilter radius of
    /// `local` into `kept` (in ascending tail order) and returns how many. Without a branch per
    /// entry (about half pass, unpredictably): `kept` must hold the range's length.
    #[inline]
    pub(crate) fn near(&self, range: (u32, u32), local: DVec3, kept: &mut [u32]) -> usize {
        let mut n = 0;
        let l = local.as_vec3a();
        for e in &self.entries[range.0 as usize..range.1 as usize] {
            let d = Vec3A::from_array(e.p) - l;
            kept[n] = e.tail;
            n += (d.length_squared() <= self.pre2) as usize;
        }
        n
    }

    /// The longest list of a voxel.
    pub(crate) fn longest(&self) -> usize {
        self.longest
    }

    /// Bytes of memory held.
    pub(crate) fn memory(&self) -> usize {
        (self.occupied.len() * 2 + self.rank.len() + self.start.len()) * 4 + self.entries.len() * size_of::<Entry>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every tail within the radius of a point is in the list of the point's voxel, for points
    /// all over the index, including voxel boundaries.
    #[test]
    fn the_voxel_of_a_point_lists_every_near_tail() {
        let mut tails = Vec::new();
        for i in 0..40 {
            for j in 0..30 {
                let (a, b) = (i as f64 * 0.08, j as f64 * 0.1);
                tails.push(DVec3::new(0.3 * a.cos() * b.sin(), 0.3 * a.sin() * b.sin(), 0.25 + 0.3 * b.cos()));
            }
        }
        for r in [0.0, 0.004, 0.01, 0.05, 2.0] {
            let pre = r + 1e-9;
            let idx = TailIndex::new(&tails, r, pre);
            assert!(idx.memory() > 0);
            let g = 1.0 / idx.inv_g;
            let mut checked = 0;
            for k in 0..4000u64 {
                // Points near tails, some exactly on voxel faces.
                let t = tails[(k * 7919 % tails.len() as u64) as usize];
                let off = DVec3::new(
                    ((k % 13) as f64 - 6.0) / 6.0,
                    ((k % 7) as f64 - 3.0) / 3.0,
                    ((k % 5) as f64 - 2.0) / 2.0,
                ) * r;
                let mut p = t + off;
                if k % 3 == 0 {
                    p = idx.origin + ((p - idx.origin) / g).round() * g;
                }
                let mut near = vec![0; idx.longest()];
                let n = idx.lookup(p).map_or(0, |range| idx.near(range, p, &mut near));
                near.truncate(n);
                let want: Vec<u32> =
                    (0..tails.len() as u32).filter(|&b| (tails[b as usize] - p).length() <= pre).collect();
                for b in &want {
                    assert!(
                        near.contains(b),
                        "r {r}: tail {b} at {} from {p} is missing",
                        (tails[*b as usize] - p).length()
                    );
                }
                assert!(near.windows(2).all(|w| w[0] < w[1]), "ascending tails");
                checked += want.len();
            }
            assert!(checked > 0);
        }
    }

    #[test]
    fn points_outside_or_not_finite_find_nothing() {
        let tails = [DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.12, 0.2, 0.3)];
        let idx = TailIndex::new(&tails, 0.01, 0.01);
        for p in [DVec3::splat(5.0), DVec3::splat(-5.0), DVec3::splat(f64::NAN), DVec3::new(0.1, f64::INFINITY, 0.3)] {
            assert_eq!(idx.lookup(p), None, "{p}");
        }
        let mut near = vec![0; idx.longest()];
        let n = idx.near(idx.lookup(tails[0]).unwrap(), tails[0], &mut near);
        assert_eq!(near[..n], [0]);
        assert!(TailIndex::new(&[], 0.01, 0.01).lookup(DVec3::ZERO).is_none());
    }
}
