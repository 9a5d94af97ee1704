//! Small, exact maths for the kinematic hot paths: a fast `sin_cos`, rotations from URDF `rpy`,
//! axis-angle maps and pose conversions.
//!
//! Everything here is `f64`. The functions are written so that FK and Jacobians never call into
//! `libm` for the common case of joint angles of moderate size.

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
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let ax = x.abs();
    if ax < 0.3 {
        1.0 - (0.5 * z - z * r)
    } else {
        // Split 1 - z/2 so that the subtraction stays exact (fdlibm's `qx` trick).
        let qx = if ax > 0.781_25 { 0.281_25 } else { 0.25 * z };
        let hz = 0.5 * z - qx;
        let a = 1.0 - qx;
        a - (hz - z * r)
    }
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
    if !(x.abs() <= 1e5) {
        return x.sin_cos();
    }
    let kf = (x * FRAC_2_PI + ROUND_MAGIC) - ROUND_MAGIC;
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let s = kernel_sin(r);
    let c = kernel_cos(r);
    match (kf as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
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
        fn log_exp_round_trip(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0, a in 0.0f64..3.14159) {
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
