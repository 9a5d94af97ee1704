//! The narrow phase: exact distance between two posed shapes, with early exit once the distance
//! is known to exceed a limit. Point and segment cores are handled in closed form; GJK (parry)
//! runs only when both cores are polyhedra or cylinders. Nothing here allocates.

use glam::{DAffine3, DVec3};
use parry3d_f64::math::Pose;
use parry3d_f64::query::PointQuery;
use parry3d_f64::query::details::{
    closest_points_support_map_support_map_with_params, intersection_test_cuboid_cuboid,
};
use parry3d_f64::query::gjk::{GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Segment, SupportMap};

use crate::shape::{CollisionShape, Core, pose_from_affine};

/// `a⁻¹ b` for rigid transforms (the transpose is the inverse rotation).
#[inline]
pub(crate) fn inv_mul(a: &DAffine3, b: &DAffine3) -> DAffine3 {
    let rt = a.matrix3.transpose();
    DAffine3::from_mat3_translation(rt * b.matrix3, rt * (b.translation - a.translation))
}

/// `a⁻¹ p` for a rigid transform.
#[inline]
fn inv_point(a: &DAffine3, p: DVec3) -> DVec3 {
    a.matrix3.transpose() * (p - a.translation)
}

/// The closest points of the two *cores* (world frame), or `None` when their distance is larger
/// than `limit`. Intersecting cores give `Some` with both points equal (distance 0).
pub(crate) fn core_closest(
    a: &CollisionShape,
    pa: &DAffine3,
    b: &CollisionShape,
    pb: &DAffine3,
    limit: f64,
) -> Option<(DVec3, DVec3)> {
    use Core::*;
    match (&a.core, &b.core) {
        (Point, Point) => {
            let (p, q) = (pa.translation, pb.translation);
            within(p, q, limit)
        }
        (Point, Segment(h)) => {
            let (s0, s1) = segment_ends(pb, *h);
            let p = pa.translation;
            within(p, closest_on_segment(p, s0, s1), limit)
        }
        (Segment(h), Point) => {
            let (s0, s1) = segment_ends(pa, *h);
            let p = pb.translation;
            within(closest_on_segment(p, s0, s1), p, limit)
        }
        (Segment(h1), Segment(h2)) => {
            let (p0, p1) = segment_ends(pa, *h1);
            let (q0, q1) = segment_ends(pb, *h2);
            let (x, y) = closest_segment_segment(p0, p1, q0, q1);
            within(x, y, limit)
        }
        (Point, _) => point_shape(pa.translation, b, pb, limit),
        (_, Point) => point_shape(pb.translation, a, pa, limit).map(|(q, p)| (p, q)),
        (Segment(h), _) => segment_shape(pa, *h, b, pb, limit),
        (_, Segment(h)) => segment_shape(pb, *h, a, pa, limit).map(|(q, p)| (p, q)),
        _ => poly_poly(a, pa, b, pb, limit),
    }
}

/// True when the two shapes are closer than `margin` (or touch or overlap; `margin` 0 is plain
/// intersection).
#[inline]
pub(crate) fn intersects(a: &CollisionShape, pa: &DAffine3, b: &CollisionShape, pb: &DAffine3, margin: f64) -> bool {
    if let (0.0, Core::Cuboid(ca), Core::Cuboid(cb)) = (margin, &a.core, &b.core) {
        // Separating-axis test, exact and cheaper than GJK for two boxes.
        let pos12 = pose_from_affine(&inv_mul(pa, pb));
        return intersection_test_cuboid_cuboid(&pos12, ca, cb);
    }
    core_closest(a, pa, b, pb, a.radius + b.radius + margin).is_some()
}

/// Whether two placed shapes (core poses `pa`, `pb`; bounding-sphere centres `ca`, `cb`) may come
/// within `margin` of each other, by their bounding spheres and oriented boxes: `false` proves
/// they do not.
#[inline]
pub(crate) fn may_touch(
    a: &CollisionShape,
    pa: &DAffine3,
    ca: DVec3,
    b: &CollisionShape,
    pb: &DAffine3,
    cb: DVec3,
    margin: f64,
) -> bool {
    let reach = a.bound + b.bound + margin;
    ca.distance_squared(cb) <= reach * reach
        && box_sphere_bound(a, pa, cb, b.bound) <= margin
        && box_sphere_bound(b, pb, ca, a.bound) <= margin
}

/// A lower bound on the distance between two placed shapes (see [`may_touch`]), never negative.
#[inline]
pub(crate) fn lower_bound(
    a: &CollisionShape,
    pa: &DAffine3,
    ca: DVec3,
    b: &CollisionShape,
    pb: &DAffine3,
    cb: DVec3,
) -> f64 {
    let s = ca.distance(cb) - a.bound - b.bound;
    s.max(box_sphere_bound(a, pa, cb, b.bound)).max(box_sphere_bound(b, pb, ca, a.bound)).max(0.0)
}

/// The distance between two shapes (0 when they touch or overlap) and, when they are apart, the
/// closest points on their surfaces (world frame). `None` when the distance exceeds `limit`.
pub(crate) fn distance(
    a: &CollisionShape,
    pa: &DAffine3,
    b: &CollisionShape,
    pb: &DAffine3,
    limit: f64,
) -> Option<(f64, Option<[DVec3; 2]>)> {
    let r = a.radius + b.radius;
    let (p, q) = core_closest(a, pa, b, pb, limit + r)?;
    let d = p.distance(q);
    if d <= r {
        return Some((0.0, None));
    }
    let n = (q - p) / d;
    Some((d - r, Some([p + n * a.radius, q - n * b.radius])))
}

/// A lower bound on the distance from shape `a` (core pose `pa`) to a sphere (`centre`,
/// `radius`): the distance from the centre to `a`'s oriented bounding box, minus the radius.
#[inline]
pub(crate) fn box_sphere_bound(a: &CollisionShape, pa: &DAffine3, centre: DVec3, radius: f64) -> f64 {
    let p = inv_point(pa, centre) - a.box_center;
    let out = (p.abs() - a.box_half).max(DVec3::ZERO);
    out.length() - radius
}

#[inline]
fn within(p: DVec3, q: DVec3, limit: f64) -> Option<(DVec3, DVec3)> {
    if p.distance_squared(q) <= limit * limit { Some((p, q)) } else { None }
}

#[inline]
fn segment_ends(pose: &DAffine3, h: f64) -> (DVec3, DVec3) {
    let z = pose.matrix3.z_axis * h;
    (pose.translation - z, pose.translation + z)
}

/// The point of segment `[a, b]` closest to `p`.
#[inline]
pub(crate) fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 <= f64::MIN_POSITIVE {
        return a;
    }
    a + ab * ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
}

/// The closest points of segments `[p0, p1]` and `[q0, q1]` (Ericson, Real-Time Collision
/// Detection, 5.1.9), robust to degenerate and parallel segments.
pub(crate) fn closest_segment_segment(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> (DVec3, DVec3) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.length_squared();
    let e = d2.length_squared();
    let f = d2.dot(r);
    let eps = 1e-300;
    let (s, t);
    if a <= eps && e <= eps {
        return (p0, q0);
    }
    if a <= eps {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if e <= eps {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > 1e-14 * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    (p0 + d1 * s, q0 + d2 * t)
}

/// A point against a box, cylinder or hull: the point's projection onto the solid.
fn point_shape(p: DVec3, b: &CollisionShape, pb: &DAffine3, limit: f64) -> Option<(DVec3, DVec3)> {
    let local = inv_point(pb, p);
    let proj = match &b.core {
        Core::Cuboid(c) => local.clamp(-c.half_extents, c.half_extents),
        Core::Cylinder(c) => c.project_local_point(local, true).point,
        Core::Convex(h) => h.polyhedron().project_local_point(local, true).point,
        Core::Point | Core::Segment(_) => unreachable!("handled in closed form"),
    };
    if local.distance_squared(proj) <= limit * limit { Some((p, pb.transform_point3(proj))) } else { None }
}

/// A segment against a box, cylinder or hull, by GJK in the other shape's frame.
fn segment_shape(ps: &DAffine3, h: f64, b: &CollisionShape, pb: &DAffine3, limit: f64) -> Option<(DVec3, DVec3)> {
    let (s0, s1) = segment_ends(ps, h);
    let seg = Segment::new(inv_point(pb, s0), inv_point(pb, s1));
    let r = match &b.core {
        Core::Cuboid(c) => gjk(&Pose::IDENTITY, &seg, c, limit),
        Core::Cylinder(c) => gjk(&Pose::IDENTITY, &seg, c, limit),
        Core::Convex(hull) => gjk(&Pose::IDENTITY, &seg, &**hull, limit),
        Core::Point | Core::Segment(_) => unreachable!("handled in closed form"),
    };
    r.map(|(x, y)| (pb.transform_point3(x), pb.transform_point3(y)))
}

/// Two polyhedral (or cylindrical) cores, by GJK in the first shape's frame.
fn poly_poly(
    a: &CollisionShape,
    pa: &DAffine3,
    b: &CollisionShape,
    pb: &DAffine3,
    limit: f64,
) -> Option<(DVec3, DVec3)> {
    let pos12 = pose_from_affine(&inv_mul(pa, pb));
    let g1 = support(&a.core);
    let g2 = support(&b.core);
    gjk(&pos12, g1, g2, limit).map(|(x, y)| (pa.transform_point3(x), pa.transform_point3(y)))
}

fn support(core: &Core) -> &dyn SupportMap {
    match core {
        Core::Cuboid(c) => c,
        Core::Cylinder(c) => c,
        Core::Convex(h) => &**h,
        Core::Point | Core::Segment(_) => unreachable!("handled in closed form"),
    }
}

/// GJK closest points (both in frame 1), `None` when farther apart than `limit`; intersecting
/// shapes give two equal points.
#[inline]
fn gjk<G1: ?Sized + SupportMap, G2: ?Sized + SupportMap>(
    pos12: &Pose,
    g1: &G1,
    g2: &G2,
    limit: f64,
) -> Option<(DVec3, DVec3)> {
    let mut simplex = VoronoiSimplex::new();
    match closest_points_support_map_support_map_with_params(pos12, g1, g2, limit, &mut simplex, None) {
        GJKResult::ClosestPoints(p, q, _) => Some((p, q)),
        GJKResult::Intersection => {
            let p = g1.local_support_point(pos12.translation);
            Some((p, p))
        }
        GJKResult::NoIntersection(_) | GJKResult::Proximity(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the minimum over a fine grid of both parameters.
    fn brute(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> f64 {
        let n = 400;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            let x = p0.lerp(p1, i as f64 / n as f64);
            best = best.min(x.distance(closest_on_segment(x, q0, q1)));
        }
        best
    }

    #[test]
    fn segment_segment_matches_brute_force_including_degenerate_cases() {
        let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let cases = [
            (v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.), v(1., 1., 0.)), // parallel
            (v(0., 0., 0.), v(1., 0., 0.), v(0.5, -1., 1.), v(0.5, 1., 1.)), // crossing above
            (v(0., 0., 0.), v(0., 0., 0.), v(1., 1., 1.), v(2., 2., 2.)), // point vs segment
            (v(0., 0., 0.), v(0., 0., 0.), v(1., 0., 0.), v(1., 0., 0.)), // two points
            (v(0., 0., 0.), v(1., 0., 0.), v(2., 0., 0.), v(3., 0., 0.)), // collinear apart
            (v(0., 0., 0.), v(1., 0., 0.), v(0.5, 0., 0.), v(3., 0., 0.)), // collinear overlapping
            (v(-1., 2., 0.3), v(4., -1., 0.2), v(0.3, 0.3, -2.), v(0.1, -0.4, 2.)),
        ];
        for (p0, p1, q0, q1) in cases {
            let (x, y) = closest_segment_segment(p0, p1, q0, q1);
            let d = x.distance(y);
            let b = brute(p0, p1, q0, q1);
            assert!(d <= b + 1e-12 && d >= b - 1e-2, "{p0} {p1} {q0} {q1}: {d} vs {b}");
            // The points lie on their segments.
            assert!(closest_on_segment(x, p0, p1).distance(x) < 1e-12);
            assert!(closest_on_segment(y, q0, q1).distance(y) < 1e-12);
        }
    }
}
