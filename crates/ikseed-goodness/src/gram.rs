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
