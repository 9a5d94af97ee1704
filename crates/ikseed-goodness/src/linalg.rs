//! Small dense kernels behind every measure: the volume (product of the singular values) of a
//! scaled Jacobian by modified Gram-Schmidt, and the singular values themselves by one-sided
//! Jacobi on the R factor.
//!
//! Why not `det(J J^T)` through the 6 x 6 Gram matrix and its Cholesky factor? Forming the Gram
//! matrix squares the condition number, so its determinant is only good to about
//! `eps * cond(J)^2` relative (on random Seednoid configurations that already exceeds 1e-9 now and
//! then). The R factor of `J^T = Q R` (or of `J = Q R` for fewer than six columns) has the same
//! product of diagonal entries, the product of the singular values, with an error like
//! `eps * cond(J)` (modified Gram-Schmidt computes R backward-stably, Björck 1967). On stack
//! arrays of a fixed size the two cost about the same; `benches/goodness.rs` measures both.

/// The largest number of vectors the kernels orthogonalise: a Jacobian has six rows.
pub(crate) const K_MAX: usize = 6;

/// The R factor of the scaled Jacobian `diag(row_scale) J diag(col_scale)` (into `r`) and the
/// product of its diagonal, the product of the singular values; returns `(k, product)` with
/// `k = min(n, 6)`. Dispatches to fully unrolled fixed-size kernels for the common sizes (up to 12
/// columns, and fewer than six) and to the slice kernel on `vecs` otherwise.
#[inline]
pub(crate) fn r_factor(
    jac: &[[f64; 6]],
    col_scale: Option<&[f64]>,
    row_scale: &[f64; 6],
    vecs: &mut [f64],
    r: &mut [[f64; K_MAX]; K_MAX],
) -> (usize, f64) {
    match jac.len() {
        0 => (0, 0.0),
        1..=5 => (jac.len(), mgs_columns(jac, col_scale, row_scale, r)),
        6 => (6, mgs_rows::<6>(jac, col_scale, row_scale, r)),
        7 => (6, mgs_rows::<7>(jac, col_scale, row_scale, r)),
        8 => (6, mgs_rows::<8>(jac, col_scale, row_scale, r)),
        9 => (6, mgs_rows::<9>(jac, col_scale, row_scale, r)),
        10 => (6, mgs_rows::<10>(jac, col_scale, row_scale, r)),
        11 => (6, mgs_rows::<11>(jac, col_scale, row_scale, r)),
        12 => (6, mgs_rows::<12>(jac, col_scale, row_scale, r)),
        _ => {
            let (k, len) = scaled_vectors(jac, col_scale, row_scale, vecs);
            (k, mgs(vecs, k, len, r))
        }
    }
}

/// Modified Gram-Schmidt on the six rows (length `N`) of a scaled 6 x N Jacobian, on the stack.
#[inline(always)]
fn mgs_rows<const N: usize>(
    jac: &[[f64; 6]],
    col_scale: Option<&[f64]>,
    row_scale: &[f64; 6],
    r: &mut [[f64; K_MAX]; K_MAX],
) -> f64 {
    let jac: &[[f64; 6]; N] = jac.try_into().expect("N columns");
    let mut v = [[0.0f64; N]; 6];
    for c in 0..N {
        let s = col_scale.map_or(1.0, |d| d[c]);
        for k in 0..6 {
            v[k][c] = jac[c][k] * (row_scale[k] * s);
        }
    }
    let mut prod = 1.0;
    for j in 0..6 {
        let norm = dot_fixed(&v[j], &v[j]).sqrt();
        r[j][j] = norm;
        prod *= norm;
        if norm == 0.0 || !norm.is_finite() {
            for i in j + 1..6 {
                r[j][i] = 0.0;
            }
            continue;
        }
        let inv = 1.0 / norm;
        let qj = v[j].map(|x| x * inv);
        for i in j + 1..6 {
            let p = dot_fixed(&qj, &v[i]);
            r[j][i] = p;
            for c in 0..N {
                v[i][c] -= p * qj[c];
            }
        }
        v[j] = qj;
    }
    prod
}

/// Modified Gram-Schmidt on the `n < 6` scaled columns (length 6) of a Jacobian.
#[inline(always)]
fn mgs_columns(
    jac: &[[f64; 6]],
    col_scale: Option<&[f64]>,
    row_scale: &[f64; 6],
    r: &mut [[f64; K_MAX]; K_MAX],
) -> f64 {
    let n = jac.len();
    let mut v = [[0.0f64; 6]; 5];
    for c in 0..n {
        let s = col_scale.map_or(1.0, |d| d[c]);
        for k in 0..6 {
            v[c][k] = jac[c][k] * (row_scale[k] * s);
        }
    }
    let mut prod = 1.0;
    for j in 0..n {
        let norm = dot_fixed(&v[j], &v[j]).sqrt();
        r[j][j] = norm;
        prod *= norm;
        if norm == 0.0 || !norm.is_finite() {
            for i in j + 1..n {
                r[j][i] = 0.0;
            }
            continue;
        }
        let inv = 1.0 / norm;
        let qj = v[j].map(|x| x * inv);
        for i in j + 1..n {
            let p = dot_fixed(&qj, &v[i]);
            r[j][i] = p;
            for k in 0..6 {
                v[i][k] -= p * qj[k];
            }
        }
        v[j] = qj;
    }
    prod
}

#[inline(always)]
fn dot_fixed<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    dot(a, b)
}

/// The product of the singular values of the scaled Jacobian `diag(row_scale) J diag(scale)`
/// (`scale` has one entry per column), by modified Gram-Schmidt on its rows (`n >= 6`) or columns
/// (`n < 6`), in fully unrolled fixed-size kernels for up to 16 columns and on `vecs` otherwise.
#[inline]
pub(crate) fn volume(jac: &[[f64; 6]], scale: &[f64], row_scale: &[f64; 6], vecs: &mut [f64]) -> f64 {
    match jac.len() {
        0 => 0.0,
        1..=5 => {
            let mut r = [[0.0; K_MAX]; K_MAX];
            mgs_columns(jac, Some(scale), row_scale, &mut r)
        }
        // Rows padded with zeros to a multiple of four entries: the dot products vectorise, and
        // zeros change no norm or inner product.
        6..=8 => volume_rows::<8>(jac, scale, row_scale),
        9..=12 => volume_rows::<12>(jac, scale, row_scale),
        13..=16 => volume_rows::<16>(jac, scale, row_scale),
        _ => {
            let mut r = [[0.0; K_MAX]; K_MAX];
            let (k, len) = scaled_vectors(jac, Some(scale), row_scale, vecs);
            mgs(vecs, k, len, &mut r)
        }
    }
}

/// [`volume`] for `6 <= n <= N` columns: modified Gram-Schmidt on the six rows, padded with zeros
/// to `N` entries, on the stack, without keeping the R factor.
#[inline(always)]
fn volume_rows<const N: usize>(jac: &[[f64; 6]], scale: &[f64], row_scale: &[f64; 6]) -> f64 {
    let mut v = [[0.0f64; N]; 6];
    for (c, (col, s)) in jac.iter().zip(scale).take(N).enumerate() {
        for k in 0..6 {
            v[k][c] = col[k] * (row_scale[k] * s);
        }
    }
    let mut prod = 1.0;
    for j in 0..6 {
        let norm = dot_fixed(&v[j], &v[j]).sqrt();
        prod *= norm;
        if norm == 0.0 || !norm.is_finite() {
            return prod;
        }
        let inv = 1.0 / norm;
        for c in 0..N {
            v[j][c] *= inv;
        }
        for i in j + 1..6 {
            let p = dot_fixed(&v[j], &v[i]);
            for c in 0..N {
                v[i][c] -= p * v[j][c];
            }
        }
    }
    prod
}

/// Four lanes of values, one per matrix of a [`volume4`] batch.
type Lanes = [f64; 4];

#[inline(always)]
fn lane_mul(a: Lanes, b: Lanes) -> Lanes {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
}

#[inline(always)]
fn lane_add(a: Lanes, b: Lanes) -> Lanes {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

#[inline(always)]
fn lane_sub(a: Lanes, b: Lanes) -> Lanes {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

/// [`dot`] of four pairs of vectors at once, lane by lane in the same order of operations, over
/// their first `n` entries: the zero entries that pad a row to `N` in [`volume_rows`] add `+0.0`
/// to an accumulator that is never `-0.0` (it starts at `+0.0`, and `+0.0 + -0.0 = +0.0`), which
/// changes no bit, so they are left out.
#[inline(always)]
fn lane_dot<const N: usize>(a: &[Lanes; N], b: &[Lanes; N]) -> Lanes {
    let mut s = [[0.0f64; 4]; 4];
    for c in 0..N {
        s[c % 4] = lane_add(s[c % 4], lane_mul(a[c], b[c]));
    }
    lane_add(lane_add(s[0], s[1]), lane_add(s[2], s[3]))
}

/// [`volume`] of four scaled Jacobians at once, each with the same number of columns: every lane
/// runs the operations of [`volume_rows`] in the same order, so each value is the one
/// [`volume`] gives, to the bit. Side by side, the four eliminations hide each other's latency
/// (one elimination is a chain of dependent square roots, divisions and dot products) and the
/// lane arithmetic vectorises. `None` when the batch is not `6..=16` columns of equal count (the
/// caller then takes [`volume`] one by one).
#[inline]
pub(crate) fn volume4(jacs: [&[[f64; 6]]; 4], scales: [&[f64]; 4], row_scale: &[f64; 6]) -> Option<[f64; 4]> {
    let n = jacs[0].len();
    if jacs.iter().zip(&scales).any(|(j, s)| j.len() != n || s.len() < n) {
        return None;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { avx2::volume4(n, jacs, scales, row_scale) };
        }
    }
    volume4_dispatch(n, jacs, scales, row_scale)
}

#[inline(always)]
fn volume4_dispatch(n: usize, jacs: [&[[f64; 6]]; 4], scales: [&[f64]; 4], row_scale: &[f64; 6]) -> Option<[f64; 4]> {
    let (j, s, r) = (jacs, scales, row_scale);
    Some(match n {
        6 => volume_rows4::<6>(j, s, r),
        7 => volume_rows4::<7>(j, s, r),
        8 => volume_rows4::<8>(j, s, r),
        9 => volume_rows4::<9>(j, s, r),
        10 => volume_rows4::<10>(j, s, r),
        11 => volume_rows4::<11>(j, s, r),
        12 => volume_rows4::<12>(j, s, r),
        13 => volume_rows4::<13>(j, s, r),
        14 => volume_rows4::<14>(j, s, r),
        15 => volume_rows4::<15>(j, s, r),
        16 => volume_rows4::<16>(j, s, r),
        _ => return None,
    })
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    /// [`volume4_dispatch`](super::volume4_dispatch) compiled for AVX2 (four lanes per
    /// instruction). No fused multiply-add is enabled, so every operation rounds as in the
    /// portable code: the values are the same to the bit.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn volume4(
        n: usize,
        jacs: [&[[f64; 6]]; 4],
        scales: [&[f64]; 4],
        row_scale: &[f64; 6],
    ) -> Option<[f64; 4]> {
        super::volume4_dispatch(n, jacs, scales, row_scale)
    }
}

/// [`volume_rows`] of four matrices of `N` columns, lane by lane (see [`volume4`]).
#[inline(always)]
fn volume_rows4<const N: usize>(jacs: [&[[f64; 6]]; 4], scales: [&[f64]; 4], row_scale: &[f64; 6]) -> [f64; 4] {
    let mut v = [[[0.0f64; 4]; N]; 6];
    for (m, (jac, scale)) in jacs.iter().zip(&scales).enumerate() {
        for (c, (col, s)) in jac.iter().zip(scale.iter()).take(N).enumerate() {
            for k in 0..6 {
                v[k][c][m] = col[k] * (row_scale[k] * s);
            }
        }
    }
    let mut prod = [1.0f64; 4];
    // A lane whose elimination ended (a zero or non-finite norm) keeps its product; the rest of
    // its arithmetic is ignored.
    let mut done = [false; 4];
    for j in 0..6 {
        let sq = lane_dot(&v[j], &v[j]);
        let mut inv = [0.0f64; 4];
        for m in 0..4 {
            let norm = sq[m].sqrt();
            if !done[m] {
                prod[m] *= norm;
                done[m] = norm == 0.0 || !norm.is_finite();
            }
            inv[m] = 1.0 / norm;
        }
        if done.iter().all(|&d| d) {
            break;
        }
        for c in 0..N {
            v[j][c] = lane_mul(v[j][c], inv);
        }
        for i in j + 1..6 {
            let p = lane_dot(&v[j], &v[i]);
            for c in 0..N {
                v[i][c] = lane_sub(v[i][c], lane_mul(p, v[j][c]));
            }
        }
    }
    prod
}

/// Fills `vecs` with the scaled Jacobian `diag(row_scale) J diag(col_scale)` laid out as
/// `min(n, 6)` contiguous vectors of length `max(n, 6)`: the six rows when `n >= 6`, the `n`
/// columns otherwise. Returns `(k, len)`.
#[inline]
pub(crate) fn scaled_vectors(
    jac: &[[f64; 6]],
    col_scale: Option<&[f64]>,
    row_scale: &[f64; 6],
    vecs: &mut [f64],
) -> (usize, usize) {
    let n = jac.len();
    if n >= K_MAX {
        for (c, col) in jac.iter().enumerate() {
            let s = col_scale.map_or(1.0, |d| d[c]);
            for r in 0..6 {
                vecs[r * n + c] = col[r] * (row_scale[r] * s);
            }
        }
        (K_MAX, n)
    } else {
        for (c, col) in jac.iter().enumerate() {
            let s = col_scale.map_or(1.0, |d| d[c]);
            for r in 0..6 {
                vecs[c * 6 + r] = col[r] * (row_scale[r] * s);
            }
        }
        (n, K_MAX)
    }
}

/// Modified Gram-Schmidt on the `k` vectors of length `len` stored contiguously in `vecs`
/// (destroyed). Writes the upper-triangular factor into `r` (`r[i][j]`, `i <= j`) and returns the
/// product of its diagonal, the product of the singular values of the matrix whose rows (or
/// columns) the vectors are. A vector that is zero after orthogonalisation makes the product 0.
#[inline]
pub(crate) fn mgs(vecs: &mut [f64], k: usize, len: usize, r: &mut [[f64; K_MAX]; K_MAX]) -> f64 {
    let mut prod = 1.0;
    for j in 0..k {
        let (head, tail) = vecs.split_at_mut((j + 1) * len);
        let vj = &mut head[j * len..];
        let norm = dot(vj, vj).sqrt();
        r[j][j] = norm;
        prod *= norm;
        if norm == 0.0 || !norm.is_finite() {
            for i in j + 1..k {
                r[j][i] = 0.0;
            }
            continue;
        }
        let inv = 1.0 / norm;
        for x in vj.iter_mut() {
            *x *= inv;
        }
        for i in j + 1..k {
            let vi = &mut tail[(i - j - 1) * len..(i - j) * len];
            let p = dot(vj, vi);
            r[j][i] = p;
            for (a, b) in vi.iter_mut().zip(vj.iter()) {
                *a -= p * b;
            }
        }
    }
    prod
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four accumulators: vectorisable, and the same summation order on every platform.
    let mut s = [0.0f64; 4];
    let chunks = a.len() / 4;
    for i in 0..chunks {
        for l in 0..4 {
            s[l] += a[4 * i + l] * b[4 * i + l];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for i in 4 * chunks..a.len() {
        t += a[i] * b[i];
    }
    t
}

/// The singular values of the `k x k` upper-triangular factor `r` (so of the matrix it came
/// from), by one-sided (Hestenes) Jacobi, written into `out[..k]` in no particular order.
/// One-sided Jacobi determines even tiny singular values to high relative accuracy.
pub(crate) fn singular_values(r: &[[f64; K_MAX]; K_MAX], k: usize, out: &mut [f64; K_MAX]) {
    // Columns of R as rows of `a` (a[j] = column j), zero below the diagonal.
    let mut a = [[0.0f64; K_MAX]; K_MAX];
    for j in 0..k {
        for i in 0..=j {
            a[j][i] = r[i][j];
        }
    }
    for _sweep in 0..30 {
        let mut rotated = false;
        for p in 0..k {
            for q in p + 1..k {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for i in 0..k {
                    alpha += a[p][i] * a[p][i];
                    beta += a[q][i] * a[q][i];
                    gamma += a[p][i] * a[q][i];
                }
                // Columns orthogonal to working precision need no rotation (a tolerance of a few ulps
                // keeps rounding noise from rotating forever).
                if gamma == 0.0 || gamma.abs() <= 8.0 * f64::EPSILON * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for i in 0..k {
                    let x = a[p][i];
                    let y = a[q][i];
                    a[p][i] = c * x - s * y;
                    a[q][i] = s * x + c * y;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    for j in 0..k {
        out[j] = a[j][..k].iter().map(|x| x * x).sum::<f64>().sqrt();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mgs_of_a_diagonal_and_a_rank_deficient_matrix() {
        // Three columns (n < 6): diag(2, 3, 0.5) padded with zero rows.
        let jac = [[2.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 3.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]];
        let mut v = [0.0; 36];
        let (k, len) = scaled_vectors(&jac, None, &[1.0; 6], &mut v);
        assert_eq!((k, len), (3, 6));
        let mut r = [[0.0; 6]; 6];
        assert_eq!(mgs(&mut v, k, len, &mut r), 3.0);
        let mut sv = [0.0; 6];
        singular_values(&r, k, &mut sv);
        let mut s = sv[..3].to_vec();
        s.sort_by(f64::total_cmp);
        assert_eq!(s, [0.5, 2.0, 3.0]);
        // Two equal columns: rank 1, a product of the order of rounding (norms are sqrt(6)).
        let jac = [[1.0, 2.0, 0.0, 0.0, 0.0, 1.0]; 2];
        let (k, len) = scaled_vectors(&jac, None, &[1.0; 6], &mut v);
        assert!(mgs(&mut v, k, len, &mut r).abs() < 6.0 * 4.0 * f64::EPSILON);
        // An exactly zero column: exactly 0.
        let jac = [[1.0, 2.0, 0.0, 0.0, 0.0, 1.0], [0.0; 6]];
        let (k, len) = scaled_vectors(&jac, None, &[1.0; 6], &mut v);
        assert_eq!(mgs(&mut v, k, len, &mut r), 0.0);
    }

    #[test]
    fn fixed_size_kernels_agree_with_the_slice_kernel() {
        // A deterministic 6 x n Jacobian for every n the dispatch distinguishes, its entries from a
        // 64-bit LCG: generic, so that every size has full rank.
        for n in 1..=20 {
            let mut state = 0x9e37_79b9_7f4a_7c15u64 ^ n as u64;
            let mut next = || {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            let jac: Vec<[f64; 6]> = (0..n).map(|_| std::array::from_fn(|_| next())).collect();
            let scale: Vec<f64> = (0..n).map(|c| 0.05 + 0.2 * ((c as f64 * 0.618).fract())).collect();
            let rows = [1.0, 1.0, 1.0, 0.5, 0.5, 0.5];
            let mut v = vec![0.0; 6 * n.max(6)];
            let mut r1 = [[0.0; 6]; 6];
            let (k, len) = scaled_vectors(&jac, Some(&scale), &rows, &mut v);
            let p1 = mgs(&mut v, k, len, &mut r1);
            let mut r2 = [[0.0; 6]; 6];
            let (k2, p2) = r_factor(&jac, Some(&scale), &rows, &mut v, &mut r2);
            assert_eq!(k2, k);
            assert!((p1 - p2).abs() <= 1e-14 * p1.abs(), "n = {n}: {p1} vs {p2}");
            let p3 = volume(&jac, &scale, &rows, &mut v);
            assert!((p1 - p3).abs() <= 1e-14 * p1.abs(), "n = {n}: {p1} vs volume {p3}");
            for i in 0..k {
                for j in i..k {
                    assert!((r1[i][j] - r2[i][j]).abs() <= 1e-14, "n = {n}: R[{i}][{j}]");
                }
            }
        }
    }

    #[test]
    fn jacobi_of_a_known_two_by_two() {
        // [[3, 1], [0, 2]] has singular values sqrt(7 +- sqrt(13)).
        let mut r = [[0.0; 6]; 6];
        r[0][0] = 3.0;
        r[0][1] = 1.0;
        r[1][1] = 2.0;
        let mut sv = [0.0; 6];
        singular_values(&r, 2, &mut sv);
        let (lo, hi) = (sv[0].min(sv[1]), sv[0].max(sv[1]));
        assert!((hi - (7.0 + 13f64.sqrt()).sqrt()).abs() < 1e-15);
        assert!((lo - (7.0 - 13f64.sqrt()).sqrt()).abs() < 1e-15);
    }
}
