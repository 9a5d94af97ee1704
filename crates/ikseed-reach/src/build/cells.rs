//! The dense grid of cells over the box of the wrist centres, and the lane-wise cell pass that
//! locates every sample of one head in it ([`CellGrid::locate_head`]).

use ikseed_kinematics::glam::{DAffine3, DVec3};

/// The dense grid of cells over a box that holds every wrist centre. A point's cell and
/// sub-cell come from one multiply-add and one truncating conversion per axis (in sub-cell
/// units, shifted to be positive, so truncation is the floor) and two small table lookups: no
/// divisions and no library calls in the builder's inner loop.
pub(super) struct CellGrid {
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
    pub(super) fn new(lo: DVec3, hi: DVec3, cell: f64, s: u32, max_cells: u64) -> Result<CellGrid, f64> {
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

    pub(super) fn len(&self) -> usize {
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
    pub(super) fn locate_head(&self, head: &DAffine3, tails: &TailLanes, out: &mut Located) {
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

    pub(super) fn coords(&self, i: usize) -> [i64; 3] {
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
pub(super) struct TailLanes {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// The number of tails (without the padding).
    pub(super) n: usize,
}

impl TailLanes {
    pub(super) fn new(tails: &[DVec3]) -> TailLanes {
        let n = tails.len();
        let padded = n.div_ceil(LANES) * LANES;
        let last = tails.last().copied().unwrap_or(DVec3::ZERO);
        let axis = |k: usize| (0..padded).map(|i| tails.get(i).unwrap_or(&last)[k]).collect();
        TailLanes { x: axis(0), y: axis(1), z: axis(2), n }
    }
}

/// A worker's output of [`CellGrid::locate_head`]: per tail its dense cell and sub-cell, and
/// the box of the centres located so far, per lane.
pub(super) struct Located {
    pub(super) cells: Vec<u32>,
    pub(super) subs: Vec<u32>,
    /// Sub-cell coordinates per tail (only with sub-cells).
    coords: Vec<[u32; 3]>,
    lo: [[f64; LANES]; 3],
    hi: [[f64; LANES]; 3],
}

impl Located {
    pub(super) fn new(tails: &TailLanes) -> Located {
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
    pub(super) fn bounds(&self) -> (DVec3, DVec3) {
        let fold = |v: &[[f64; LANES]; 3], f: fn(f64, f64) -> f64| {
            DVec3::from_array([0, 1, 2].map(|k| v[k].iter().copied().reduce(f).unwrap_or(f64::NAN)))
        };
        (fold(&self.lo, f64::min), fold(&self.hi, f64::max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
}
