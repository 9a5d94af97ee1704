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

use ikseed_kinematics::glam::{DAffine3, DVec3, Mat3A, Vec3A, Vec4};

/// The most voxels and (estimated) list entries an index may have; beyond, its voxels grow.
const MAX_VOXELS: f64 = (1u64 << 22) as f64;
const MAX_ENTRIES: f64 = (1u64 << 24) as f64;

/// The entries of the voxels' lists: tail numbers, in 16 bits when every tail number fits (the
/// lists of a 2-degree Seednoid map then take about half a megabyte, which stays in a core's
/// cache with the points they name), else in 32.
#[derive(Debug)]
enum Entries {
    Narrow(Vec<u16>),
    Wide(Vec<u32>),
}

/// A tail number of a list entry.
trait Tail: Copy {
    fn get(self) -> u32;
}

impl Tail for u16 {
    #[inline(always)]
    fn get(self) -> u32 {
        self as u32
    }
}

impl Tail for u32 {
    #[inline(always)]
    fn get(self) -> u32 {
        self
    }
}

/// A head's frame as the lookup uses it, in single precision: the transpose of its rotation
/// and its translation. [`HeadFrame::local`] moves a point into the head's frame within the
/// rounding [`TailIndex::new`]'s slack covers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HeadFrame {
    rt: Mat3A,
    t: Vec3A,
}

impl HeadFrame {
    pub(crate) fn new(head: &DAffine3) -> HeadFrame {
        HeadFrame { rt: head.matrix3.transpose().as_mat3().into(), t: head.translation.as_vec3a() }
    }

    /// `head^-1 p`, in single precision (`p` rounded to it).
    #[inline(always)]
    pub(crate) fn local(&self, p: Vec3A) -> Vec3A {
        self.rt * (p - self.t)
    }

    /// The largest magnitude of a coordinate of the translation.
    pub(crate) fn reach(&self) -> f64 {
        f64::from(self.t.abs().max_element())
    }
}

/// Four heads' frames, lane by lane: [`HeadBlock::voxels`] moves a point into the four frames
/// and finds its four voxels at once, with the arithmetic of [`HeadFrame::local`] and
/// [`Grid::voxel`] in each lane, so with the same results.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HeadBlock {
    /// `m[3 i + j]`: row `i`, column `j` of each head's `rt`.
    m: [Vec4; 9],
    t: [Vec4; 3],
}

impl HeadBlock {
    /// The blocks of `frames`, four by four; the lanes past the last frame hold the identity.
    pub(crate) fn blocks(frames: &[HeadFrame]) -> Vec<HeadBlock> {
        let identity = HeadFrame { rt: Mat3A::IDENTITY, t: Vec3A::ZERO };
        frames
            .chunks(4)
            .map(|c| {
                let f = |k: usize| c.get(k).copied().unwrap_or(identity);
                let lanes = |g: &dyn Fn(&HeadFrame) -> f32| Vec4::new(g(&f(0)), g(&f(1)), g(&f(2)), g(&f(3)));
                HeadBlock {
                    m: core::array::from_fn(|k| lanes(&|h: &HeadFrame| h.rt.col(k % 3)[k / 3])),
                    t: core::array::from_fn(|a| lanes(&|h: &HeadFrame| h.t[a])),
                }
            })
            .collect()
    }

    /// [`Grid::voxel`] of [`HeadFrame::local`] of `p` for the block's four heads.
    #[inline(always)]
    pub(crate) fn voxels(&self, p: Vec3A, grid: &Grid) -> [u32; 4] {
        let d = [Vec4::splat(p.x) - self.t[0], Vec4::splat(p.y) - self.t[1], Vec4::splat(p.z) - self.t[2]];
        let m = &self.m;
        // Row by row as `Mat3A * Vec3A` sums its columns: `(x + y) + z`.
        let local = |i: usize| m[3 * i] * d[0] + m[3 * i + 1] * d[1] + m[3 * i + 2] * d[2];
        let u = [
            (local(0) - Vec4::splat(grid.origin.x)) * grid.inv_g.x,
            (local(1) - Vec4::splat(grid.origin.y)) * grid.inv_g.y,
            (local(2) - Vec4::splat(grid.origin.z)) * grid.inv_g.z,
        ];
        let dim = [grid.dimf.x, grid.dimf.y, grid.dimf.z];
        let within = |a: usize| u[a].cmpge(Vec4::ZERO) & u[a].cmplt(Vec4::splat(dim[a]));
        let all = within(0) & within(1) & within(2);
        // Coordinates outside the grid (NaN included) become 0; the others are below 2^22
        // (`MAX_VOXELS`), so their truncations and the voxel number are exact in single
        // precision.
        let c = |a: usize| trunc_small(Vec4::select(within(a), u[a], Vec4::ZERO));
        let v = c(2) * grid.dxyf + c(1) * grid.dxf + c(0);
        to_u32_small(Vec4::select(all, v, Vec4::splat(grid.outside as f32)))
    }
}

/// The truncation of lanes in `[0, 2^23)`: two instructions on x86-64 (a conversion to integers
/// and back), where `Vec4::trunc` takes eight.
#[inline(always)]
fn trunc_small(v: Vec4) -> Vec4 {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{_mm_cvtepi32_ps, _mm_cvttps_epi32, _mm_loadu_ps, _mm_storeu_ps};
        // Through arrays, whatever glam's backend (with SSE2, the loads and stores vanish).
        let (a, mut out) = (v.to_array(), [0f32; 4]);
        // SAFETY: SSE2 is part of x86-64; both pointers are to four `f32`.
        unsafe { _mm_storeu_ps(out.as_mut_ptr(), _mm_cvtepi32_ps(_mm_cvttps_epi32(_mm_loadu_ps(a.as_ptr())))) };
        Vec4::from_array(out)
    }
    #[cfg(not(target_arch = "x86_64"))]
    v.trunc()
}

/// The lanes, whole numbers in `[0, 2^23)`, as integers.
#[inline(always)]
fn to_u32_small(v: Vec4) -> [u32; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{__m128i, _mm_cvttps_epi32, _mm_loadu_ps, _mm_storeu_si128};
        let (a, mut out) = (v.to_array(), [0u32; 4]);
        // SAFETY: SSE2 is part of x86-64; `a` holds four `f32`, `out` sixteen bytes.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().cast::<__m128i>(), _mm_cvttps_epi32(_mm_loadu_ps(a.as_ptr()))) };
        out
    }
    #[cfg(not(target_arch = "x86_64"))]
    v.to_array().map(|x| x as u32)
}

/// 64 voxels' occupancy bits and the number of occupied voxels before them.
#[derive(Clone, Copy, Debug)]
struct Word {
    bits: u64,
    rank: u32,
}

/// A tail index's voxel grid (see [`TailIndex::grid`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Grid {
    origin: Vec3A,
    inv_g: Vec3A,
    dimf: Vec3A,
    /// The voxels in a row and in a layer, in single precision (exact: below 2^22).
    dxf: f32,
    dxyf: f32,
    outside: u32,
}

impl Grid {
    /// The number of the voxel holding `local`, or of the empty voxel past the grid when
    /// `local` lies outside it (no tail lies within the radius of it) or is not finite: one
    /// lane of [`HeadBlock::voxels`], which a query uses (it finds every head's voxel first,
    /// then [`TailIndex::range_of`] every voxel's list, so that many heads' reads are in flight
    /// at once), one point at a time.
    #[cfg(test)]
    pub(crate) fn voxel(&self, local: Vec3A) -> u32 {
        let u = (local - self.origin) * self.inv_g;
        // Per coordinate, in the grid; false for NaN.
        let within = u.cmpge(Vec3A::ZERO) & u.cmplt(self.dimf);
        // Coordinates outside the grid (NaN included) become 0, so that the conversion below
        // is defined either way.
        let c = Vec3A::select(within, u, Vec3A::ZERO);
        let [x, y, z] = c.to_array().map(|c| c as u32);
        let v = z * self.dxyf as u32 + y * self.dxf as u32 + x;
        if within.all() { v } else { self.outside }
    }
}

/// See the module documentation.
#[derive(Debug)]
pub(crate) struct TailIndex {
    /// The radius it was built for (`f64::to_bits`).
    radius_bits: u64,
    /// The squared radius of the single-precision prefilter: it passes every tail within the
    /// query's prefilter radius of the point, whatever the rounding.
    pre2: f32,
    /// The grid in the lookup's single precision: voxel `(x, y, z)` is the one `origin +
    /// (x, y, z) / inv_g` falls in (the lists were built on the same grid in double precision;
    /// the slack covers the difference).
    grid: Grid,
    /// One bit per voxel, set when its list is not empty, 64 voxels to a word, each word with
    /// the number of set bits before it (its rank). A query's voxel is tested here (some tens of
    /// kilobytes, which stay in cache) before any list is read.
    occupied: Vec<Word>,
    /// `start[k]..start[k + 1]`: the entries of the `k`-th non-empty voxel (and a last, empty
    /// list).
    start: Vec<u32>,
    entries: Entries,
    /// The tail points in single precision, by tail number (the prefilter's).
    points: Vec<Vec3A>,
    /// The longest list.
    longest: usize,
    /// The bound of the prefilter's rounding (see [`TailIndex::new`]): its distances are within
    /// it of the exact ones.
    slack: f64,
}

impl TailIndex {
    /// The index of `tails` for queries within `pre` (the query radius plus the slack of the
    /// head-frame prefilter) whose points are moved by [`HeadFrame`]s with translations of at
    /// most `head_reach` per coordinate; `radius` is the query radius it is kept for.
    pub(crate) fn new(tails: &[DVec3], radius: f64, pre: f64, head_reach: f64) -> TailIndex {
        Self::with_entries(tails, radius, pre, head_reach, tails.len() <= 1 << 16)
    }

    /// [`TailIndex::new`], with 16-bit entries when `narrow` (every tail number must fit).
    fn with_entries(tails: &[DVec3], radius: f64, pre: f64, head_reach: f64, narrow: bool) -> TailIndex {
        // `near` marks its tails in the lowest bit (a map's tails are at most `MAX_TABLE`).
        debug_assert!(tails.len() <= 1 << 31);
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for t in tails {
            lo = lo.min(*t);
            hi = hi.max(*t);
        }
        if tails.is_empty() {
            (lo, hi) = (DVec3::ZERO, DVec3::ZERO);
        }
        // The lookup and the prefilter run in single precision. Where it matters (a tail within
        // `pre` of the exact point, so the point within `m + pre` of the head's origin per
        // coordinate and within `T + m + pre`, `T = head_reach`, of the arm base's, `m` the
        // tails' largest coordinate), the point in the head's frame ([`HeadFrame::local`]: the
        // point and the translation rounded, within `2^-24 (2 T + m + pre)`, their difference
        // rounded, then a product with a rounded rotation, a few units of `2^-24` relative to
        // `3 (m + pre)`) is within `(T + m + pre) 2^-19` of the exact one, a tail's point
        // within `m 2^-24`, and the difference and its square add a few units of `2^-24`
        // relative: the prefilter radius grows by `(T + m + pre) 2^-16`. The voxel a point
        // falls in (its offset from the origin, at most `2 (m + reach)`, scaled in single
        // precision, by the grid's origin and scale rounded to single precision) is off by
        // less than `(m + reach) 2^-20`: the voxels' lists reach a further
        // `(T + m + pre) 2^-16 + 1e-9` m.
        let m = lo.abs().max(hi.abs()).max_element();
        let slack = (head_reach + m + pre) * 2f64.powi(-16) + 1e-12;
        let pre_f = pre + slack;
        let reach = pre_f + slack + 1e-9;
        let ext = hi - lo + DVec3::splat(2.0 * reach);
        let mut g = (reach / 1.5).max(1e-4);
        // Coarser until the grid fits; bounded, so that no input (a header validated but
        // extreme) can keep it going: past the bound, one voxel holds every tail.
        let mut tries = 0;
        let dims = loop {
            let dims: [usize; 3] = core::array::from_fn(|a| (ext[a] / g).floor() as usize + 1);
            let voxels = dims.iter().map(|&d| d as f64).product::<f64>();
            let per_tail = ((2.0 * reach) / g + 2.0).powi(3);
            if voxels <= MAX_VOXELS && per_tail * tails.len() as f64 <= MAX_ENTRIES {
                break dims;
            }
            tries += 1;
            if tries > 200 || !g.is_finite() {
                g = ext.max_element().max(1e-4);
                break [1, 1, 1];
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
        let mut entries = vec![0u32; start[n] as usize];
        let mut next = start.clone();
        for (b, t) in tails.iter().enumerate() {
            each_voxel(*t, &mut |v| {
                entries[next[v] as usize] = b as u32;
                next[v] += 1;
            });
        }
        let entries = if narrow {
            debug_assert!(tails.len() <= 1 << 16);
            Entries::Narrow(entries.into_iter().map(|b| b as u16).collect())
        } else {
            Entries::Wide(entries)
        };
        let points = tails.iter().map(|t| t.as_vec3a()).collect();
        // One more voxel, `n`, always empty: the voxel of the points outside the grid.
        let mut occupied = vec![Word { bits: 0, rank: 0 }; (n + 1).div_ceil(64)];
        let mut compact = Vec::new();
        for v in 0..=n {
            if v % 64 == 0 {
                occupied[v / 64].rank = compact.len() as u32;
            }
            if v < n && start[v + 1] > start[v] {
                occupied[v / 64].bits |= 1 << (v % 64);
                compact.push(start[v]);
            }
        }
        compact.push(start[n]);
        let longest = compact.windows(2).map(|w| (w[1] - w[0]) as usize).max().unwrap_or(0);
        // An empty list after the last, so that `start[0..2]` exists even without tails.
        compact.push(start[n]);
        TailIndex {
            longest,
            slack,
            radius_bits: radius.to_bits(),
            pre2: (pre_f * pre_f * (1.0 + 2f64.powi(-19))) as f32,
            grid: Grid {
                origin: origin.as_vec3a(),
                inv_g: Vec3A::splat(inv_g as f32),
                dimf: Vec3A::new(dims[0] as f32, dims[1] as f32, dims[2] as f32),
                dxf: dims[0] as f32,
                dxyf: (dims[0] * dims[1]) as f32,
                outside: n as u32,
            },
            occupied,
            start: compact,
            entries,
            points,
        }
    }

    /// The radius the index was built for.
    pub(crate) fn radius_bits(&self) -> u64 {
        self.radius_bits
    }

    /// The range of the entries of the voxel holding `local` (none outside the index: no tail
    /// lies within the radius of it), and a prefetch of the first.
    #[cfg(test)]
    pub(crate) fn lookup(&self, local: Vec3A) -> Option<(u32, u32)> {
        let r = self.lookup_range(local);
        (r.0 < r.1).then_some(r)
    }

    /// The range of the entries of the voxel holding `local`, empty outside the index.
    #[cfg(test)]
    pub(crate) fn lookup_range(&self, local: Vec3A) -> (u32, u32) {
        self.range_of(self.voxel(local))
    }

    /// The number of the voxel holding `local`, or of the empty voxel past the grid when
    /// `local` lies outside it (no tail lies within the radius of it) or is not finite.
    #[cfg(test)]
    pub(crate) fn voxel(&self, local: Vec3A) -> u32 {
        self.grid().voxel(local)
    }

    /// The voxel grid, by value: a query copies it once, so that its loop over the heads keeps
    /// it in registers.
    #[inline]
    pub(crate) fn grid(&self) -> Grid {
        self.grid
    }

    /// The range of the entries of voxel `v` (from [`TailIndex::voxel`]), empty when its list
    /// is, and a prefetch of the first entry. Without a branch on the outcome, which is
    /// unpredictable in a query (about half the heads' voxels are empty).
    #[inline(always)]
    pub(crate) fn range_of(&self, v: u32) -> (u32, u32) {
        let v = v as usize;
        let Word { bits: word, rank } = self.occupied[v / 64];
        let hit = ((word >> (v % 64)) & 1) as usize;
        let below = word & ((1u64 << (v % 64)) - 1);
        // A miss reads the first list's bounds, in cache; by a mask, not a branch.
        let k = (rank + below.count_ones()) as usize & hit.wrapping_neg();
        debug_assert!(k + 1 < self.start.len());
        // SAFETY: a hit's `k` is the number of non-empty voxels before `v`, below their count
        // `c`, a miss's is 0; `start` has `c + 2` entries (one per non-empty voxel, the end,
        // and an empty list), so `k + 1 < start.len()`.
        let (s, e) = unsafe { (*self.start.get_unchecked(k), *self.start.get_unchecked(k + 1)) };
        self.prefetch_entry(s as usize);
        (s, if hit != 0 { e } else { s })
    }

    /// Prefetches the cache lines of the entries of `range`: its first and its last (a list
    /// spans one or two lines but for the longest few).
    #[inline]
    pub(crate) fn prefetch(&self, range: (u32, u32)) {
        self.prefetch_entry(range.0 as usize);
        self.prefetch_entry(range.1.saturating_sub(1).max(range.0) as usize);
    }

    /// Prefetches the cache line of entry `i` (`i <= entries.len()`).
    #[inline(always)]
    fn prefetch_entry(&self, i: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            let at = match &self.entries {
                Entries::Narrow(e) => {
                    debug_assert!(i <= e.len());
                    e.as_ptr().wrapping_add(i).cast::<i8>()
                }
                Entries::Wide(e) => {
                    debug_assert!(i <= e.len());
                    e.as_ptr().wrapping_add(i).cast::<i8>()
                }
            };
            // SAFETY: a prefetch is only a hint: it never faults, whatever the address.
            unsafe {
                use core::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
                _mm_prefetch(at, _MM_HINT_T0);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = i;
    }

    /// Writes the tail of each entry of `range` whose point lies within the prefilter radius of
    /// `local` into `kept` (in ascending tail order), as `tail << 1 | sure`, `sure` when its
    /// squared single-precision distance is at most `sure2` (from [`TailIndex::sure2`]: the
    /// sample is then within the query's radius), and returns how many. Without a branch per
    /// entry (about half pass, unpredictably): `kept` must hold the range's length. Tail
    /// numbers are below 2^21 (`MAX_TABLE`), so the shift loses nothing.
    #[inline]
    pub(crate) fn near(&self, range: (u32, u32), local: Vec3A, sure2: f32, kept: &mut [u32]) -> usize {
        let range = range.0 as usize..range.1 as usize;
        match &self.entries {
            Entries::Narrow(e) => self.near_in(&e[range], local, sure2, kept),
            Entries::Wide(e) => self.near_in(&e[range], local, sure2, kept),
        }
    }

    #[inline(always)]
    fn near_in<T: Tail>(&self, list: &[T], l: Vec3A, sure2: f32, kept: &mut [u32]) -> usize {
        // One check here instead of one per entry below.
        let kept = &mut kept[..list.len()];
        let mut n = 0;
        for &t in list {
            let t = t.get();
            debug_assert!((t as usize) < self.points.len() && n < kept.len());
            // SAFETY: every entry is the number of a tail, below `points.len()` (`new` lists
            // only tails `0..tails.len()` and `points` has one point per tail); `n` counts
            // the entries passed so far, so `n < list.len() = kept.len()`.
            let (p, slot) = unsafe { (self.points.get_unchecked(t as usize), kept.get_unchecked_mut(n)) };
            let d2 = (*p - l).length_squared();
            *slot = t << 1 | (d2 <= sure2) as u32;
            n += (d2 <= self.pre2) as usize;
        }
        n
    }

    /// The threshold of [`TailIndex::near`]'s mark for a query of `radius` (no larger than the
    /// index's): a tail whose single-precision squared distance is at most it lies within
    /// `radius` of the point, whatever the rounding. -1 (nothing marked) when the radius is
    /// within the rounding's bound; at most `f32::MAX`, so that an overflowed distance is never
    /// marked.
    pub(crate) fn sure2(&self, radius: f64) -> f32 {
        if radius > self.slack {
            ((radius - self.slack).powi(2) * (1.0 - 2f64.powi(-19))).min(f64::from(f32::MAX)) as f32
        } else {
            -1.0
        }
    }

    /// The longest list of a voxel.
    pub(crate) fn longest(&self) -> usize {
        self.longest
    }

    /// Bytes of memory held.
    pub(crate) fn memory(&self) -> usize {
        let entries = match &self.entries {
            Entries::Narrow(e) => e.len() * 2,
            Entries::Wide(e) => e.len() * 4,
        };
        self.occupied.len() * size_of::<Word>() + self.start.len() * 4 + entries + self.points.len() * 16
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Every tail within the radius of a point is in the list of the point's voxel, for points
    /// all over the index, including voxel boundaries; the prefilter marks as surely within
    /// the radius only tails that are, and every tail well inside it.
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
            let idx = TailIndex::new(&tails, r, pre, 0.0);
            assert!(idx.memory() > 0);
            let g = 1.0 / f64::from(idx.grid.inv_g.x);
            let origin = idx.grid.origin.as_dvec3();
            let (sure2, slack) = (idx.sure2(r), idx.slack);
            assert!(slack > 0.0 && slack < 1e-4, "{slack}");
            let (mut checked, mut sure) = (0, 0);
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
                    p = origin + ((p - origin) / g).round() * g;
                }
                let mut near = vec![0; idx.longest()];
                let pf = p.as_vec3a();
                let n = idx.lookup(pf).map_or(0, |range| idx.near(range, pf, sure2, &mut near));
                near.truncate(n);
                let dist = |b: u32| (tails[b as usize] - p).length();
                for &e in &near {
                    let b = e >> 1;
                    if e & 1 == 1 {
                        assert!(dist(b) <= r, "r {r}: tail {b} at {} from {p} is marked within", dist(b));
                        sure += 1;
                    } else {
                        assert!(dist(b) > r - 3.0 * slack, "r {r}: tail {b} at {} from {p} is not marked", dist(b));
                    }
                }
                let near: Vec<u32> = near.iter().map(|e| e >> 1).collect();
                let want: Vec<u32> = (0..tails.len() as u32).filter(|&b| dist(b) <= pre).collect();
                for b in &want {
                    assert!(near.contains(b), "r {r}: tail {b} at {} from {p} is missing", dist(*b));
                }
                assert!(near.windows(2).all(|w| w[0] < w[1]), "ascending tails");
                checked += want.len();
            }
            assert!(checked > 0);
            assert!(r == 0.0 || sure * 2 > checked, "r {r}: {sure} of {checked} marked within");
            assert_eq!(sure2 < 0.0, r <= slack, "{sure2}");
        }
    }

    /// `n` points of a spiral on a sphere of 0.3 m, `a` and `b` its steps in azimuth and polar
    /// angle (rad): tails spread like an arm's.
    pub(crate) fn spiral(n: usize, a: f64, b: f64) -> Vec<DVec3> {
        (0..n)
            .map(|i| {
                let (a, b) = (i as f64 * a, i as f64 * b);
                DVec3::new(0.3 * a.cos() * b.sin(), 0.3 * a.sin() * b.sin(), 0.3 * b.cos())
            })
            .collect()
    }

    /// 16-bit and 32-bit entries give the same lists and the same prefilter results.
    #[test]
    fn narrow_and_wide_entries_agree() {
        let tails = spiral(3000, 0.037, 0.011);
        let narrow = TailIndex::with_entries(&tails, 0.01, 0.01, 0.0, true);
        let wide = TailIndex::with_entries(&tails, 0.01, 0.01, 0.0, false);
        assert!(matches!(narrow.entries, Entries::Narrow(_)) && matches!(wide.entries, Entries::Wide(_)));
        assert!(narrow.memory() < wide.memory());
        let (mut a, mut b) = (vec![0; narrow.longest()], vec![0; wide.longest()]);
        let mut found = 0;
        for k in 0..2000 {
            let p = (tails[k * 7 % tails.len()] + DVec3::new(0.004, -0.003, 0.002) * ((k % 5) as f64 - 2.0)).as_vec3a();
            let (ra, rb) = (narrow.lookup_range(p), wide.lookup_range(p));
            assert_eq!(ra, rb);
            let (na, nb) = (narrow.near(ra, p, narrow.sure2(0.01), &mut a), wide.near(rb, p, wide.sure2(0.01), &mut b));
            assert_eq!(a[..na], b[..nb]);
            found += na;
        }
        assert!(found > 2000, "{found}");
    }

    /// The truncation and conversion of whole lanes agree with glam's and Rust's, over the
    /// range a voxel coordinate or number takes.
    #[test]
    fn small_truncations_and_conversions_are_exact() {
        let mut x = 0.0f32;
        while x < (1 << 23) as f32 {
            for v in [x, x + 0.25, x + 0.5, (x + 0.999).min(((1 << 23) - 1) as f32)] {
                let l = Vec4::new(v, 0.0, v * 0.5, 3.75);
                assert_eq!(trunc_small(l), l.trunc(), "{v}");
                let w = l.trunc();
                assert_eq!(to_u32_small(w), w.to_array().map(|c| c as u32), "{v}");
            }
            x = x * 1.7 + 1.0;
        }
    }

    /// A block's four voxels are the voxels of the point in each of its four frames, one lane
    /// at a time, for points in the grid, on its faces, outside and not finite; the lanes past
    /// the last frame are the identity's.
    #[test]
    fn a_blocks_voxels_are_its_frames_voxels() {
        let tails = spiral(1500, 0.05, 0.013);
        let index = TailIndex::new(&tails, 0.01, 0.01, 0.5);
        let grid = index.grid();
        let frames: Vec<HeadFrame> = (0..23)
            .map(|k| {
                let k = k as f64;
                let rot =
                    ikseed_kinematics::glam::DMat3::from_euler(ikseed_kinematics::glam::EulerRot::ZYX, k, 0.3 * k, -k);
                HeadFrame::new(&DAffine3::from_mat3_translation(rot, DVec3::new(0.02 * k, -0.1, 0.01 * k)))
            })
            .collect();
        let blocks = HeadBlock::blocks(&frames);
        assert_eq!(blocks.len(), 6);
        let identity = HeadFrame::new(&DAffine3::IDENTITY);
        let (mut inside, mut outside) = (0, 0);
        for k in 0..600 {
            let p = match k % 10 {
                7 => Vec3A::splat(f32::NAN),
                8 => Vec3A::new(1e30, 0.0, -1e30),
                9 => grid.origin,
                _ => (tails[k * 13 % tails.len()] + DVec3::new(0.3, -0.2, 0.1) * ((k % 5) as f64 - 2.0) * 0.01)
                    .as_vec3a(),
            };
            for (b, block) in blocks.iter().enumerate() {
                let got = block.voxels(p, &grid);
                for lane in 0..4 {
                    let frame = frames.get(4 * b + lane).unwrap_or(&identity);
                    let want = grid.voxel(frame.local(p));
                    assert_eq!(got[lane], want, "point {p}, head {}", 4 * b + lane);
                    if want == grid.outside { outside += 1 } else { inside += 1 }
                }
            }
        }
        assert!(inside > 1000 && outside > 1000, "{inside} inside, {outside} outside");
    }

    #[test]
    fn points_outside_or_not_finite_find_nothing() {
        let tails = [DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.12, 0.2, 0.3)];
        let idx = TailIndex::new(&tails, 0.01, 0.01, 0.0);
        for p in [DVec3::splat(5.0), DVec3::splat(-5.0), DVec3::splat(f64::NAN), DVec3::new(0.1, f64::INFINITY, 0.3)] {
            assert_eq!(idx.lookup(p.as_vec3a()), None, "{p}");
        }
        let mut near = vec![0; idx.longest()];
        let t0 = tails[0].as_vec3a();
        let n = idx.near(idx.lookup(t0).unwrap(), t0, idx.sure2(0.01), &mut near);
        // Tail 0, surely within the radius.
        assert_eq!(near[..n], [1]);
        assert!(TailIndex::new(&[], 0.01, 0.01, 0.0).lookup(Vec3A::ZERO).is_none());
    }
}
