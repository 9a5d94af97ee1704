//! Small dense kernels of one IK iteration: the Cholesky factorisation of the damped normal
//! equations (at most a few dozen unknowns, in a caller-owned flat buffer, or on the stack for a
//! size known at compile time) and its solve. They allocate nothing; the IK benchmarks time them
//! beside faer's `llt` (the reason the solver keeps them: docs/ARCHITECTURE.md).
//!
//! ```
//! use ikseed_ik::linalg::{cholesky, cholesky_solve};
//! // [[4, 2], [2, 3]] x = [2, 1]: x = [0.5, 0].
//! let mut a = [4.0, 0.0, 2.0, 3.0];
//! let mut x = [2.0, 1.0];
//! assert!(cholesky(&mut a, 2));
//! cholesky_solve(&a, 2, &mut x);
//! assert!((x[0] - 0.5).abs() < 1e-15 && x[1].abs() < 1e-15);
//! ```

/// Factors the symmetric positive-definite `n x n` matrix in `a` (row-major; only the lower
/// triangle is read) in place into `L` with `A = L L^T`. Returns `false` when a pivot is not
/// positive (the matrix is not numerically positive definite).
#[inline]
pub fn cholesky(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let rj = j * n;
        let mut d = a[rj + j];
        for k in 0..j {
            d -= a[rj + k] * a[rj + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let ljj = d.sqrt();
        a[rj + j] = ljj;
        let inv = 1.0 / ljj;
        for i in j + 1..n {
            let ri = i * n;
            let mut s = a[ri + j];
            for k in 0..j {
                s -= a[ri + k] * a[rj + k];
            }
            a[ri + j] = s * inv;
        }
    }
    true
}

/// Solves `L L^T x = b` in place (`b` becomes `x`), with `L` from [`cholesky`].
#[inline]
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let ri = i * n;
        let mut s = b[i];
        for k in 0..i {
            s -= l[ri + k] * b[k];
        }
        b[i] = s / l[ri + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// [`cholesky`] for a fixed size `M`, on a stack array (`a[i][j]`, lower triangle read).
#[inline(always)]
pub fn cholesky_fixed<const M: usize>(a: &mut [[f64; M]; M]) -> bool {
    for j in 0..M {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let ljj = d.sqrt();
        a[j][j] = ljj;
        let inv = 1.0 / ljj;
        for i in j + 1..M {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s * inv;
        }
    }
    true
}

/// [`cholesky_solve`] for a fixed size `M`.
#[inline(always)]
pub fn cholesky_solve_fixed<const M: usize>(l: &[[f64; M]; M], b: &mut [f64; M]) {
    for i in 0..M {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..M).rev() {
        let mut s = b[i];
        for k in i + 1..M {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_system_and_rejects_an_indefinite_one() {
        // A = [[4, 2, 0], [2, 5, 1], [0, 1, 3]], x = (1, -1, 2): b = A x = (2, -1, 5).
        let mut a = [4.0, 0.0, 0.0, 2.0, 5.0, 0.0, 0.0, 1.0, 3.0];
        assert!(cholesky(&mut a, 3));
        let mut b = [2.0, -1.0, 5.0];
        cholesky_solve(&a, 3, &mut b);
        for (x, want) in b.iter().zip([1.0, -1.0, 2.0]) {
            assert!((x - want).abs() < 1e-15, "{b:?}");
        }
        let mut indefinite = [1.0, 0.0, 2.0, 1.0];
        assert!(!cholesky(&mut indefinite, 2));
        let mut nan = [f64::NAN];
        assert!(!cholesky(&mut nan, 1));
        // The fixed-size version agrees bit for bit.
        let mut f = [[4.0, 0.0, 0.0], [2.0, 5.0, 0.0], [0.0, 1.0, 3.0]];
        assert!(cholesky_fixed(&mut f));
        let mut bf = [2.0, -1.0, 5.0];
        cholesky_solve_fixed(&f, &mut bf);
        assert_eq!(bf, b);
        assert!(!cholesky_fixed(&mut [[1.0, 0.0], [2.0, 1.0]]));
    }
}
