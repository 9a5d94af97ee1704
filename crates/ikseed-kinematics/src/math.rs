//! Small, exact maths for the kinematic hot paths: a fast `sin_cos`, rotations from URDF `rpy`,
//! axis-angle maps and pose conversions.
//!
//! Everything here is `f64`. The functions are written so that FK and Jacobians never call into
//! `libm` for the common case of joint angles of moderate size.

// The fdlibm constants below are quoted with every digit of their source.
#![allow(clippy::excessive_precision)]

use glam::{DAffine3, DMat3, DQuat, DVec3};

/// `1.5 * 2^52`: adding and subtracting it rounds an `f64` of magnitude below `2^51` to the
/// nearest integer (ties to even) with two additions, without a call to `round`.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
// pi/2 split in three parts of 33 bits each (fdlibm's `pio2_1`, `pio2_2`, `pio2_3`), so that
// `k * PIO2_n` is exact for |k| < 2^20.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
// Minimax coefficients of sin and cos on [-pi/4, pi/4] (the classic fdlibm kernels).
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

#[inline(always)]
fn kernel_sin(x: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x + v * (S1 + z * r)
}

#[inline(always)]
fn kernel_cos(x: f64) -> f64 {
    // FreeBSD msun's k_cos.c: branch-free, w + ((1 - w) - hz) recovers the rounding of 1 - z/2.
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + z * r)
}

/// Sine and cosine of `x` at once, within about one ulp of `f64::sin`/`f64::cos`.
///
/// For `|x| <= 1e5` this uses a three-part Cody-Waite reduction by pi/2 and polynomial kernels,
/// several times faster than two `libm` calls; larger or non-finite arguments fall back to the
/// standard library.
///
/// ```
/// let (s, c) = ikseed_kinematics::math::sin_cos(0.5);
/// assert!((s - 0.5f64.sin()).abs() < 1e-16 && (c - 0.5f64.cos()).abs() < 1e-16);
/// ```
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() > 1e5 {
        return x.sin_cos();
    }
    let kf = (x * FRAC_2_PI + ROUND_MAGIC) - ROUND_MAGIC;
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let s = kernel_sin(r);
    let c = kernel_cos(r);
    // Quadrant without branches (random joint angles make a `match` mispredict): swap on odd
    // quadrants, then flip the signs with the quadrant's bits.
    let k = kf as i64 as u64;
    let odd = k & 1 != 0;
    let (s1, c1) = if odd { (c, s) } else { (s, c) };
    let sin = f64::from_bits(s1.to_bits() ^ ((k & 2) << 62));
    let cos = f64::from_bits(c1.to_bits() ^ ((k.wrapping_add(1) & 2) << 62));
    (sin, cos)
}

/// Sine and cosine of every element of `x`, written into `sin` and `cos` (same accuracy as
/// [`sin_cos`]). On x86-64 processors with AVX2 and FMA (detected at run time) four angles are
/// computed at once; elsewhere this is a loop over [`sin_cos`].
///
/// # Panics
/// If the three slices differ in length.
#[inline]
pub fn sin_cos_batch(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    assert!(x.len() == sin.len() && x.len() == cos.len(), "sin_cos_batch: slice lengths differ");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            unsafe { avx2::sin_cos_batch(x, sin, cos) };
            return;
        }
    }
    sin_cos_batch_scalar(x, sin, cos);
}

/// The portable version of [`sin_cos_batch`].
pub fn sin_cos_batch_scalar(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    for ((&x, s), c) in x.iter().zip(sin.iter_mut()).zip(cos.iter_mut()) {
        (*s, *c) = sin_cos(x);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::*;

    /// Four lanes of [`sin_cos`](super::sin_cos): the same reduction and kernels, with fused
    /// multiply-adds; lanes outside [-1e5, 1e5] or not finite fall back to the scalar path.
    // Element loops instead of `copy_from_slice`: for at most four elements a `memcpy` call
    // costs more than the copy.
    #[allow(clippy::manual_memcpy)]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn sin_cos_batch(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
        let n = x.len().min(sin.len()).min(cos.len());
        let mut i = 0;
        while i < n {
            let m = (n - i).min(4);
            let mut lane = [0.0f64; 4];
            for k in 0..m {
                lane[k] = x[i + k];
            }
            let mut s = [0.0f64; 4];
            let mut c = [0.0f64; 4];
            // SAFETY: the arrays are 4 f64 long; unaligned loads and stores are used.
            let all_small = unsafe { kernel4(&lane, &mut s, &mut c) };
            for k in 0..m {
                sin[i + k] = s[k];
                cos[i + k] = c[k];
            }
            if !all_small {
                for k in 0..m {
                    if lane[k].is_nan() || lane[k].abs() > 1e5 {
                        (sin[i + k], cos[i + k]) = lane[k].sin_cos();
                    }
                }
            }
            i += 4;
        }
    }

    /// Returns false when a lane is outside [-1e5, 1e5] or not finite (its results are then
    /// meaningless and the caller recomputes it).
    #[target_feature(enable = "avx2,fma")]
    unsafe fn kernel4(x: &[f64; 4], s_out: &mut [f64; 4], c_out: &mut [f64; 4]) -> bool {
        let set = |v: f64| _mm256_set1_pd(v);
        // SAFETY: 4 f64 are read from and written to arrays of 4 f64.
        let xv = unsafe { _mm256_loadu_pd(x.as_ptr()) };
        let abs = _mm256_andnot_pd(set(-0.0), xv);
        let small = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(abs, set(1e5))) == 0b1111;
        let t = _mm256_fmadd_pd(xv, set(FRAC_2_PI), set(ROUND_MAGIC));
        // The low mantissa bits of `t` hold the rounded quadrant number.
        let kbits = _mm256_castpd_si256(t);
        let kf = _mm256_sub_pd(t, set(ROUND_MAGIC));
        let r = _mm256_fnmadd_pd(kf, set(PIO2_1), xv);
        let r = _mm256_fnmadd_pd(kf, set(PIO2_2), r);
        let r = _mm256_fnmadd_pd(kf, set(PIO2_3), r);
        let z = _mm256_mul_pd(r, r);
        // sin kernel: r + r z (S1 + z (S2 + z (S3 + z (S4 + z (S5 + z S6))))).
        let mut ps = _mm256_fmadd_pd(z, set(S6), set(S5));
        ps = _mm256_fmadd_pd(z, ps, set(S4));
        ps = _mm256_fmadd_pd(z, ps, set(S3));
        ps = _mm256_fmadd_pd(z, ps, set(S2));
        ps = _mm256_fmadd_pd(z, ps, set(S1));
        let sv = _mm256_fmadd_pd(_mm256_mul_pd(r, z), ps, r);
        // cos kernel (k_cos.c): w + (((1 - w) - hz) + z * z * P(z)).
        let mut pc = _mm256_fmadd_pd(z, set(C6), set(C5));
        pc = _mm256_fmadd_pd(z, pc, set(C4));
        pc = _mm256_fmadd_pd(z, pc, set(C3));
        pc = _mm256_fmadd_pd(z, pc, set(C2));
        pc = _mm256_fmadd_pd(z, pc, set(C1));
        let zr = _mm256_mul_pd(_mm256_mul_pd(z, z), pc);
        let hz = _mm256_mul_pd(set(0.5), z);
        let w = _mm256_sub_pd(set(1.0), hz);
        let cv = _mm256_add_pd(w, _mm256_add_pd(_mm256_sub_pd(_mm256_sub_pd(set(1.0), w), hz), zr));
        // Quadrants: swap on odd k, then sign bits from k & 2 (sin) and (k + 1) & 2 (cos).
        let one = _mm256_set1_epi64x(1);
        let two = _mm256_set1_epi64x(2);
        let odd = _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(kbits, one), one));
        let s1 = _mm256_blendv_pd(sv, cv, odd);
        let c1 = _mm256_blendv_pd(cv, sv, odd);
        let ssign = _mm256_slli_epi64(_mm256_and_si256(kbits, two), 62);
        let csign = _mm256_slli_epi64(_mm256_and_si256(_mm256_add_epi64(kbits, one), two), 62);
        let s2 = _mm256_xor_pd(s1, _mm256_castsi256_pd(ssign));
        let c2 = _mm256_xor_pd(c1, _mm256_castsi256_pd(csign));
        // SAFETY: as above.
        unsafe {
            _mm256_storeu_pd(s_out.as_mut_ptr(), s2);
            _mm256_storeu_pd(c_out.as_mut_ptr(), c2);
        }
        small
    }
}

/// The rotation of a URDF `rpy` triple: `Rz(yaw) * Ry(pitch) * Rx(roll)` (fixed axes X, Y, Z).
pub fn rotation_from_rpy(rpy: [f64; 3]) -> DMat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    // Columns of Rz * Ry * Rx, written out as urdfdom does.
    DMat3::from_cols(
        DVec3::new(cy * cp, sy * cp, -sp),
        DVec3::new(cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr),
        DVec3::new(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr),
    )
}

/// Roll, pitch and yaw of a rotation matrix, the inverse of [`rotation_from_rpy`]
/// (pitch in [-pi/2, pi/2]).
pub fn rpy_from_rotation(r: &DMat3) -> [f64; 3] {
    let sp = (-r.x_axis.z).clamp(-1.0, 1.0);
    let pitch = sp.asin();
    if sp.abs() > 1.0 - 1e-12 {
        // Gimbal lock: put everything in yaw.
        let yaw = (-r.y_axis.x).atan2(r.y_axis.y);
        [0.0, pitch, yaw]
    } else {
        let roll = r.y_axis.z.atan2(r.z_axis.z);
        let yaw = r.x_axis.y.atan2(r.x_axis.x);
        [roll, pitch, yaw]
    }
}

/// The pose of a URDF `<origin xyz rpy>`.
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> DAffine3 {
    DAffine3::from_mat3_translation(rotation_from_rpy(rpy), DVec3::from_array(xyz))
}

/// Rodrigues' formula: the rotation by `angle` about the unit vector `axis`, from a precomputed
/// sine and cosine.
#[inline]
pub fn rotation_about(axis: DVec3, s: f64, c: f64) -> DMat3 {
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    DMat3::from_cols(
        DVec3::new(t * x * x + c, t * x * y + s * z, t * x * z - s * y),
        DVec3::new(t * x * y - s * z, t * y * y + c, t * y * z + s * x),
        DVec3::new(t * x * z + s * y, t * y * z - s * x, t * z * z + c),
    )
}

/// The rotation vector (axis times angle, angle in [0, pi]) of a rotation matrix: SO(3)'s `log`.
///
/// Accurate near the identity and near half turns.
pub fn log3(r: &DMat3) -> DVec3 {
    let trace = r.x_axis.x + r.y_axis.y + r.z_axis.z;
    // Twice the axis times sin(angle).
    let v = DVec3::new(r.y_axis.z - r.z_axis.y, r.z_axis.x - r.x_axis.z, r.x_axis.y - r.y_axis.x);
    let sin2 = v.length(); // 2 sin(angle)
    let cos2 = trace - 1.0; // 2 cos(angle)
    let angle = sin2.atan2(cos2);
    if angle < 1e-6 {
        // sin(a)/a ~ 1 - a^2/6: v/2 * (1 + a^2/6).
        return v * (0.5 + angle * angle / 12.0);
    }
    if angle < std::f64::consts::PI - 1e-6 {
        return v * (angle / sin2);
    }
    // Near pi: the axis from the symmetric part, R + R^T = 2 cos(a) I + 2 (1 - cos a) n n^T.
    let cos_a = 0.5 * cos2;
    let d = DVec3::new(r.x_axis.x, r.y_axis.y, r.z_axis.z);
    let k = 1.0 / (1.0 - cos_a);
    let mut n = ((d - DVec3::splat(cos_a)) * k).max(DVec3::ZERO);
    n = DVec3::new(n.x.sqrt(), n.y.sqrt(), n.z.sqrt());
    // Fix the signs from the off-diagonal terms, relative to the largest component.
    if n.x >= n.y && n.x >= n.z {
        n.y = n.y.copysign(r.x_axis.y + r.y_axis.x);
        n.z = n.z.copysign(r.x_axis.z + r.z_axis.x);
    } else if n.y >= n.z {
        n.x = n.x.copysign(r.x_axis.y + r.y_axis.x);
        n.z = n.z.copysign(r.y_axis.z + r.z_axis.y);
    } else {
        n.x = n.x.copysign(r.x_axis.z + r.z_axis.x);
        n.y = n.y.copysign(r.y_axis.z + r.z_axis.y);
    }
    // Use the antisymmetric part to choose between n and -n when it is still informative.
    if v.dot(n) < 0.0 {
        n = -n;
    }
    n.normalize_or_zero() * angle
}

/// The rotation of a rotation vector: SO(3)'s `exp`.
pub fn exp3(w: DVec3) -> DMat3 {
    let angle = w.length();
    if angle < 1e-12 {
        // First order is exact to machine precision here; keep it orthonormal.
        return DMat3::from_quat(DQuat::from_xyzw(0.5 * w.x, 0.5 * w.y, 0.5 * w.z, 1.0).normalize());
    }
    let (s, c) = sin_cos(angle);
    rotation_about(w / angle, s, c)
}

/// A pose as `[x, y, z, qx, qy, qz, qw]` (the order the CLI and CSV files use), with `qw >= 0`.
pub fn pose_to_xyz_quat(pose: &DAffine3) -> [f64; 7] {
    let q = DQuat::from_mat3(&pose.matrix3).normalize();
    let q = if q.w < 0.0 { -q } else { q };
    let t = pose.translation;
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
}

/// A pose from `[x, y, z, qx, qy, qz, qw]`; the quaternion is normalised. Returns `None` for a
/// zero or non-finite quaternion or a non-finite position.
pub fn pose_from_xyz_quat(v: &[f64; 7]) -> Option<DAffine3> {
    if v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let q = DQuat::from_xyzw(v[3], v[4], v[5], v[6]);
    let n = q.length();
    if n < 1e-12 {
        return None;
    }
    Some(DAffine3::from_rotation_translation(q / n, DVec3::new(v[0], v[1], v[2])))
}

/// The position and rotation error between two poses, as TRAC-IK and the peer benchmarks measure
/// it: the largest absolute component of the position difference (m) and of the rotation vector
/// `log3(R_target^T R)` (rad).
pub fn pose_error_inf(pose: &DAffine3, target: &DAffine3) -> (f64, f64) {
    let dp = pose.translation - target.translation;
    let dr = log3(&(target.matrix3.transpose() * pose.matrix3));
    (dp.abs().max_element(), dr.abs().max_element())
}

/// True when `r` is the identity matrix to the last bit.
pub(crate) fn is_identity(r: &DMat3) -> bool {
    *r == DMat3::IDENTITY
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulp_close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 2.0 * f64::EPSILON * a.abs().max(b.abs()).max(1e-300) || (a - b).abs() < 1e-300
    }

    #[test]
    fn sin_cos_exact_at_special_points() {
        for &x in &[0.0, -0.0, 1e-300, 1e-8, 0.3, 0.78125, 1.0, 3.0, -7.5, 1e4] {
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() <= 2.2e-16 * x.sin().abs().max(1e-16) + 1e-300, "sin {x}");
            assert!((c - x.cos()).abs() <= 2.2e-16 * x.cos().abs().max(1.0), "cos {x}");
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert!(sin_cos(f64::INFINITY).1.is_nan());
        assert_eq!(sin_cos(1e6), 1e6f64.sin_cos());
        // The batch handles the same special inputs lane by lane.
        let xs = [0.0, f64::NAN, 1e6, -2.0, f64::INFINITY, 3.0];
        let (mut s, mut c) = ([0.0; 6], [0.0; 6]);
        sin_cos_batch(&xs, &mut s, &mut c);
        assert!(s[1].is_nan() && c[4].is_nan());
        assert_eq!((s[2], c[2]), 1e6f64.sin_cos());
        assert!((s[3] - (-2.0f64).sin()).abs() < 2.3e-16 && (c[5] - 3.0f64.cos()).abs() < 2.3e-16);
    }

    proptest! {
        #[test]
        fn sin_cos_matches_std(x in -100.0f64..100.0) {
            let (s, c) = sin_cos(x);
            // Absolute error at most about one ulp of 1.
            prop_assert!((s - x.sin()).abs() <= 2.3e-16, "sin({x}) = {s} vs {}", x.sin());
            prop_assert!((c - x.cos()).abs() <= 2.3e-16, "cos({x}) = {c} vs {}", x.cos());
        }

        #[test]
        fn sin_cos_relative_near_multiples_of_half_pi(k in -50i32..50, e in -1e-9f64..1e-9) {
            let x = k as f64 * std::f64::consts::FRAC_PI_2 + e;
            let (s, c) = sin_cos(x);
            prop_assert!(ulp_close(s, x.sin()) || (s - x.sin()).abs() < 4e-25, "sin({x})");
            prop_assert!(ulp_close(c, x.cos()) || (c - x.cos()).abs() < 4e-25, "cos({x})");
        }

        #[test]
        fn batch_matches_scalar(xs in prop::collection::vec(-1e3f64..1e3, 0..13)) {
            let mut s = vec![0.0; xs.len()];
            let mut c = vec![0.0; xs.len()];
            sin_cos_batch(&xs, &mut s, &mut c);
            for (k, &x) in xs.iter().enumerate() {
                // Fused multiply-adds may round differently from the scalar kernel: one ulp.
                prop_assert!((s[k] - x.sin()).abs() <= 2.3e-16, "sin({x}) = {} vs {}", s[k], x.sin());
                prop_assert!((c[k] - x.cos()).abs() <= 2.3e-16, "cos({x}) = {} vs {}", c[k], x.cos());
            }
        }

        #[test]
        fn rpy_round_trip(r in -3.1f64..3.1, p in -1.5f64..1.5, y in -3.1f64..3.1) {
            let m = rotation_from_rpy([r, p, y]);
            let back = rpy_from_rotation(&m);
            let m2 = rotation_from_rpy(back);
            prop_assert!((m - m2).to_cols_array().iter().all(|d| d.abs() < 1e-12));
            // And it agrees with glam's Euler convention.
            let g = DMat3::from_euler(glam::EulerRot::ZYX, y, p, r);
            prop_assert!((m - g).to_cols_array().iter().all(|d| d.abs() < 1e-14));
        }

        #[test]
        fn log_exp_round_trip(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0, a in 0.0f64..(std::f64::consts::PI - 2.7e-6)) {
            let axis = DVec3::new(x, y, z);
            prop_assume!(axis.length() > 1e-3);
            let w = axis.normalize() * a;
            let r = exp3(w);
            let back = log3(&r);
            let r2 = exp3(back);
            prop_assert!((r - r2).to_cols_array().iter().all(|d| d.abs() < 1e-9), "{w} -> {back}");
            if a < 3.1 {
                prop_assert!((back - w).length() < 1e-9);
            }
        }
    }

    #[test]
    fn log3_of_half_turns() {
        for axis in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(1.0, 2.0, -2.0).normalize()] {
            let r = exp3(axis * std::f64::consts::PI);
            let w = log3(&r);
            assert!((w.length() - std::f64::consts::PI).abs() < 1e-9);
            assert!(w.normalize().cross(axis).length() < 1e-7, "{w} vs {axis}");
        }
    }

    #[test]
    fn xyz_quat_round_trip() {
        let p = DAffine3::from_rotation_translation(
            DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -0.2, 2.0),
            DVec3::new(0.1, -0.2, 0.3),
        );
        let v = pose_to_xyz_quat(&p);
        assert!(v[6] >= 0.0);
        let back = pose_from_xyz_quat(&v).unwrap();
        let (ep, er) = pose_error_inf(&back, &p);
        assert!(ep < 1e-15 && er < 1e-15);
        assert!(pose_from_xyz_quat(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).is_none());
        assert!(pose_from_xyz_quat(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).is_none());
    }
}
