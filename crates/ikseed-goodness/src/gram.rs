//! The volume of a Jacobian from its Gram matrix `J J^T`, built one column at a time: for
//! bounds and structured evaluations that know some columns only through their outer products.

use ikseed_kinematics::glam::DVec3;

/// The 6 x 6 Gram matrix `M = sum c c^T` of a Jacobian's columns `c = [v; w]` (linear part
/// `v`, angular part `w`), and its volume `sqrt(det M)`: the
/// product of the Jacobian's singular values when it has at least six columns
/// ([`crate::Measure`]).
///
/// Besides whole columns it takes angular terms `s w w^T` (a column with no linear part, such as
/// a wrist joint's at the wrist centre, known only up to its sign) and `s I` on the angular
/// block (at least `s w w^T` for any unit `w`): adding a positive semi-definite term never
/// lowers the determinant, which is what makes the seed generator's goodness bounds valid.
///
/// ```
/// use ikseed_goodness::Gram6;
/// use ikseed_kinematics::glam::DVec3;
/// // Six unit columns along the axes, the third scaled by 2: volume 2.
/// let mut g = Gram6::new();
/// g.add_column(DVec3::X, DVec3::ZERO);
/// g.add_column(DVec3::Y, DVec3::ZERO);
/// g.add_column(DVec3::Z * 2.0, DVec3::ZERO);
/// g.add_angular(DVec3::X, 1.0);
/// g.add_angular(DVec3::Y, 1.0);
/// g.add_angular(DVec3::Z, 1.0);
/// assert!((g.volume().unwrap() - 2.0).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gram6 {
    /// The upper triangle, row after row (rows and columns `0..3` linear, `3..6` angular).
    m: [f64; 21],
}

/// The position of `(i, j)`, `i <= j`, in the packed upper triangle.
const fn at(i: usize, j: usize) -> usize {
    i * 6 - i * (i + 1) / 2 + j
}

/// The smallest pivot of the elimination [`Gram6::volume`] accepts, relative to the diagonal
/// entry it started from: a smaller one has lost more than eight digits to cancellation.
const PIVOT_RATIO: f64 = 1e-8;

impl Default for Gram6 {
    fn default() -> Self {
        Gram6::new()
    }
}

impl Gram6 {
    /// The zero matrix.
    pub const fn new() -> Gram6 {
        Gram6 { m: [0.0; 21] }
    }

    /// Adds `c c^T` for the column `c = [v; w]`.
    #[inline]
    pub fn add_column(&mut self, v: DVec3, w: DVec3) {
        let c = [v.x, v.y, v.z, w.x, w.y, w.z];
        for i in 0..6 {
            for j in i..6 {
                self.m[at(i, j)] += c[i] * c[j];
            }
        }
    }

    /// Adds `s w w^T` to the angular block (the column `[0; w]` scaled by `sqrt(s)`).
    #[inline]
    pub fn add_angular(&mut self, w: DVec3, s: f64) {
        let c = [w.x, w.y, w.z];
        for i in 0..3 {
            for j in i..3 {
                self.m[at(i + 3, j + 3)] += s * c[i] * c[j];
            }
        }
    }

    /// Adds `s I` to the angular block.
    #[inline]
    pub fn add_angular_identity(&mut self, s: f64) {
        for i in 3..6 {
            self.m[at(i, i)] += s;
        }
    }

    /// Entry `(i, j)` of `M`, rows and columns `0..3` linear, `3..6` angular.
    ///
    /// # Panics
    /// If `i` or `j` is 6 or more.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        assert!(i < 6 && j < 6, "entry ({i}, {j}) of a 6 x 6 matrix");
        self.m[if i <= j { at(i, j) } else { at(j, i) }]
    }

    /// `sqrt(det M)` by an `L D L^T` elimination (backward stable for a positive semi-definite
    /// matrix), or `None` when a pivot is not positive and finite or has lost more than eight
    /// digits to cancellation (below `1e-8` of the diagonal entry it started from): the matrix
    /// is then too close to singular for its determinant to be trusted to the relative `1e-6`
    /// the seed generator's bounds allow for.
    #[inline]
    pub fn volume(&self) -> Option<f64> {
        let mut a = self.m;
        let mut det = 1.0;
        for k in 0..6 {
            let p = a[at(k, k)];
            if !(p > PIVOT_RATIO * self.m[at(k, k)] && p.is_finite()) {
                return None;
            }
            det *= p;
            let inv = 1.0 / p;
            for i in k + 1..6 {
                let l = a[at(k, i)] * inv;
                for j in i..6 {
                    a[at(i, j)] -= l * a[at(k, j)];
                }
            }
        }
        (det > 0.0 && det.is_finite()).then(|| det.sqrt())
    }
}

/// The most columns [`GramColumns`] keeps as columns; more are added to its Gram matrix one by one.
const MAX_COLUMNS: usize = 12;

/// The columns `c = [v; w]` of a 6 x m Jacobian, kept row after row, whose [`Gram6`] is made at
/// once as the 21 dot products of its rows (`M_ij = row_i . row_j`). For a dozen columns this is
/// several times cheaper than `m` rank-one updates of [`Gram6::add_column`], and on a CPU with
/// AVX2 and FMA the dot products run four columns per instruction. The sums are in another
/// order than [`Gram6::add_column`]'s, so the entries may differ from it in the last bits. Made
/// once and [`clear`](Self::clear)ed between matrices, it writes no more than the columns.
///
/// ```
/// use ikseed_goodness::{Gram6, GramColumns};
/// use ikseed_kinematics::glam::DVec3;
/// // As in the [`Gram6`] example: volume 2.
/// let mut c = GramColumns::new();
/// c.push(DVec3::X, DVec3::ZERO);
/// c.push(DVec3::Y, DVec3::ZERO);
/// c.push(DVec3::Z * 2.0, DVec3::ZERO);
/// c.push_angular(DVec3::X, 1.0);
/// c.push_angular(DVec3::Y, 1.0);
/// c.push_angular(DVec3::Z, 1.0);
/// assert!((c.gram().volume().unwrap() - 2.0).abs() < 1e-15);
/// // Cleared, the same columns with `s I` for the angular ones.
/// c.clear();
/// for v in [DVec3::X, DVec3::Y, DVec3::Z * 2.0] {
///     c.push(v, DVec3::ZERO);
/// }
/// c.add_angular_identity(1.0);
/// assert!((c.gram().volume().unwrap() - 2.0).abs() < 1e-15);
/// ```
#[derive(Clone, Debug)]
pub struct GramColumns {
    /// Row `i` holds entry `i` of every column, in groups of four: the entries of a started group
    /// past the last column are zero.
    rows: [[f64; MAX_COLUMNS]; 6],
    len: usize,
    /// The sum of the `s I` terms.
    identity: f64,
    /// The columns beyond [`MAX_COLUMNS`], when there are any.
    overflow: Option<Gram6>,
}

impl Default for GramColumns {
    fn default() -> Self {
        GramColumns::new()
    }
}

impl GramColumns {
    /// No columns.
    pub const fn new() -> GramColumns {
        GramColumns { rows: [[0.0; MAX_COLUMNS]; 6], len: 0, identity: 0.0, overflow: None }
    }

    /// Removes every column and term.
    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
        self.identity = 0.0;
        self.overflow = None;
    }

    /// Adds the column `[v; w]`.
    #[inline(always)]
    pub fn push(&mut self, v: DVec3, w: DVec3) {
        let k = self.len;
        if k == MAX_COLUMNS {
            self.overflow.get_or_insert_with(Gram6::new).add_column(v, w);
            return;
        }
        if k.is_multiple_of(4) {
            // A new group of four: its other entries are zero until their columns come.
            for row in &mut self.rows {
                row[k..k + 4].fill(0.0);
            }
        }
        for (row, x) in self.rows.iter_mut().zip([v.x, v.y, v.z, w.x, w.y, w.z]) {
            row[k] = x;
        }
        self.len += 1;
    }

    /// Adds the column `[0; scale w]`: the term `scale^2 w w^T` on the angular block (as
    /// [`Gram6::add_angular`] with `s = scale^2`).
    #[inline(always)]
    pub fn push_angular(&mut self, w: DVec3, scale: f64) {
        self.push(DVec3::ZERO, w * scale);
    }

    /// Adds `s I` to the angular block.
    #[inline]
    pub fn add_angular_identity(&mut self, s: f64) {
        self.identity += s;
    }

    /// The Gram matrix of the columns (plus the identity terms).
    #[inline]
    pub fn gram(&self) -> Gram6 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                let mut g = self.start();
                // SAFETY: the CPU has AVX2 and FMA, checked just above.
                unsafe { fma::add_row_products(&self.rows, self.len.div_ceil(4), &mut g.m) };
                g.add_angular_identity(self.identity);
                return g;
            }
        }
        self.gram_portable()
    }

    /// The Gram matrix of the overflowing columns, or zero (made in place, not copied).
    #[inline(always)]
    fn start(&self) -> Gram6 {
        match &self.overflow {
            Some(g) => *g,
            None => Gram6::new(),
        }
    }

    /// [`gram`](Self::gram) without SIMD.
    fn gram_portable(&self) -> Gram6 {
        let mut g = self.start();
        let n = self.len;
        let mut k = 0;
        for i in 0..6 {
            for j in i..6 {
                g.m[k] += self.rows[i][..n].iter().zip(&self.rows[j][..n]).map(|(a, b)| a * b).sum::<f64>();
                k += 1;
            }
        }
        g.add_angular_identity(self.identity);
        g
    }
}

#[cfg(target_arch = "x86_64")]
mod fma {
    use std::arch::x86_64::{
        __m256d, _mm_add_pd, _mm_add_sd, _mm_cvtsd_f64, _mm_unpackhi_pd, _mm256_castpd256_pd128, _mm256_extractf128_pd,
        _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_mul_pd,
    };

    use super::MAX_COLUMNS;

    /// Adds `row_i . row_j` (over the first `4 vectors` entries) to the packed upper triangle.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn add_row_products(rows: &[[f64; MAX_COLUMNS]; 6], vectors: usize, m: &mut [f64; 21]) {
        match vectors {
            0 => {}
            1 => products::<1>(rows, m),
            2 => products::<2>(rows, m),
            _ => products::<3>(rows, m),
        }
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn products<const V: usize>(rows: &[[f64; MAX_COLUMNS]; 6], m: &mut [f64; 21]) {
        const { assert!(V >= 1 && 4 * V <= MAX_COLUMNS) };
        // SAFETY: `4 V <= MAX_COLUMNS`, so every load is inside its row.
        let r: [[__m256d; V]; 6] =
            std::array::from_fn(|i| std::array::from_fn(|v| unsafe { _mm256_loadu_pd(rows[i].as_ptr().add(4 * v)) }));
        let mut k = 0;
        for i in 0..6 {
            for j in i..6 {
                let mut acc = _mm256_mul_pd(r[i][0], r[j][0]);
                for v in 1..V {
                    acc = _mm256_fmadd_pd(r[i][v], r[j][v], acc);
                }
                let pair = _mm_add_pd(_mm256_castpd256_pd128(acc), _mm256_extractf128_pd::<1>(acc));
                m[k] += _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
                k += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;

    /// Both ways of making the Gram matrix of the columns (with AVX2 and FMA where the CPU has
    /// them, and without) give the sums of the columns' outer products, for every column count
    /// up to past [`MAX_COLUMNS`] (the rest added one by one), angular columns and `s I` included,
    /// each after a [`GramColumns::clear`] of the last (longer or shorter) one.
    #[test]
    fn the_row_products_are_the_sums_of_outer_products() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // One value, cleared between matrices: nothing of a longer one may stay.
        let mut cols = GramColumns::new();
        for n in (0..=MAX_COLUMNS + 5).rev().chain(0..=MAX_COLUMNS + 5) {
            cols.clear();
            let mut direct = [[0.0f64; 6]; 6];
            for c in 0..n {
                let x: [f64; 6] = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
                let angular = c % 3 == 2;
                let col = if angular { [0.0, 0.0, 0.0, x[3], x[4], x[5]] } else { x };
                if angular {
                    let scale = rng.random_range(0.1..2.0);
                    let w = DVec3::new(x[3], x[4], x[5]) / scale;
                    cols.push_angular(w, scale);
                } else {
                    cols.push(DVec3::new(x[0], x[1], x[2]), DVec3::new(x[3], x[4], x[5]));
                }
                for i in 0..6 {
                    for j in 0..6 {
                        direct[i][j] += col[i] * col[j];
                    }
                }
            }
            cols.add_angular_identity(0.5);
            for i in 3..6 {
                direct[i][i] += 0.5;
            }
            for g in [cols.gram(), cols.gram_portable()] {
                for (i, row) in direct.iter().enumerate() {
                    for (j, &d) in row.iter().enumerate() {
                        let e = g.get(i, j);
                        assert!(
                            (e - d).abs() <= 1e-13 * (1.0 + d.abs()),
                            "{n} columns, entry ({i}, {j}): {e} against {d}"
                        );
                    }
                }
            }
        }
    }
}
