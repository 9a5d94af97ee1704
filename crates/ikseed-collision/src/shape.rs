//! Collision shapes compiled for fast queries: every shape is a convex *core* (a point, a segment,
//! a box, a cylinder or a convex hull) swept by a radius, with a bounding sphere for culling.
//!
//! A sphere is a point with a radius and a capsule a segment with a radius, so that the most
//! common robot pairs (sphere and capsule against anything) reduce to exact point or segment
//! queries, and GJK only runs between the polyhedral cores.

use std::path::Path;
use std::sync::Arc;

use glam::{DAffine3, DMat3, DQuat, DVec3};
use ikseed_kinematics::{Geometry, Shape};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{Cuboid, Cylinder, SharedShape};

use crate::error::CollisionError;
use crate::hull::Hull;
use crate::mesh::MeshLoader;

/// The convex part of a shape, in its own frame.
#[derive(Clone, Debug)]
pub(crate) enum Core {
    /// The origin (a sphere's centre).
    Point,
    /// The segment from `(0, 0, -h)` to `(0, 0, h)` (a capsule's axis).
    Segment(f64),
    /// A box centred on the origin.
    Cuboid(Cuboid),
    /// A cylinder along the frame's y axis, centred on the origin (parry's convention; the
    /// frame is rotated so that this is the URDF cylinder's z axis).
    Cylinder(Cylinder),
    /// A convex polyhedron (a mesh's hull), with its edge graph for GJK's support queries.
    Convex(Arc<Hull>),
}

/// A collision shape of a link or an environment object, ready for queries.
#[derive(Clone, Debug)]
pub struct CollisionShape {
    pub(crate) core: Core,
    /// The radius swept around the core (sphere and capsule radius, 0 otherwise).
    pub(crate) radius: f64,
    /// The core frame in the owner's frame (the link frame, or the world for objects).
    pub(crate) local: DAffine3,
    /// The bounding sphere's centre in the owner's frame.
    pub(crate) center: DVec3,
    /// The bounding sphere's radius.
    pub(crate) bound: f64,
    /// The centre of the shape's bounding box in the core frame (an oriented box in the owner's
    /// frame).
    pub(crate) box_center: DVec3,
    /// The half extents of that box, radius included.
    pub(crate) box_half: DVec3,
    geometry: Geometry,
    origin: DAffine3,
}

/// The rotation that takes parry's cylinder axis (y) to the URDF cylinder axis (z): a quarter
/// turn about x, written exactly.
const Y_TO_Z: DMat3 = DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y);

/// The largest size, scale and origin offset of a collision shape (m): 1000 km.
pub const MAX_SIZE: f64 = 1e6;

impl CollisionShape {
    /// Compiles a URDF-style geometry at `origin` (in the owner's frame). Meshes are read and
    /// hulled through `loader`, relative names resolved from `base_dir`. `owner` and `index` name
    /// the shape in errors (e.g. `link 'r_hand_link'`, shape 1).
    ///
    /// Conventions: a box is centred with full side lengths; a cylinder and a capsule lie along
    /// z, centred; a capsule's `length` is the distance between its cap centres (urdf-rs and
    /// SDFormat), so its total length is `length + 2 radius`.
    pub fn compile(
        owner: &str,
        index: usize,
        geometry: &Geometry,
        origin: DAffine3,
        loader: &mut MeshLoader,
        base_dir: Option<&Path>,
    ) -> Result<CollisionShape, CollisionError> {
        let bad = |message: String| CollisionError::InvalidShape { owner: owner.to_string(), index, message };
        if !origin.is_finite() {
            return Err(bad("the origin is not finite".into()));
        }
        // Sizes up to 1000 km (beyond, the distance arithmetic loses every digit); -0 is 0 (parry
        // asserts a positive sign).
        let size_ok = |x: f64| x.is_finite() && (0.0..=MAX_SIZE).contains(&x);
        if origin.translation.abs().max_element() > MAX_SIZE {
            return Err(bad(format!("the origin {} is more than {MAX_SIZE} m away", origin.translation)));
        }
        let (core, radius, local) = match geometry {
            Geometry::Box { size } => {
                if !(size_ok(size.x) && size_ok(size.y) && size_ok(size.z)) {
                    return Err(bad(format!("box size {size:?} must be finite, from 0 to 1e6 m")));
                }
                (Core::Cuboid(Cuboid::new(size.abs() * 0.5)), 0.0, origin)
            }
            Geometry::Sphere { radius } => {
                if !size_ok(*radius) {
                    return Err(bad(format!("sphere radius {radius:?} must be finite, from 0 to 1e6 m")));
                }
                (Core::Point, radius.abs(), origin)
            }
            Geometry::Capsule { radius, length } => {
                if !(size_ok(*radius) && size_ok(*length)) {
                    return Err(bad(format!(
                        "capsule radius {radius:?} and length {length:?} must be finite, from 0 to 1e6 m"
                    )));
                }
                (Core::Segment(0.5 * length.abs()), radius.abs(), origin)
            }
            Geometry::Cylinder { radius, length } => {
                if !(size_ok(*radius) && size_ok(*length)) {
                    return Err(bad(format!(
                        "cylinder radius {radius:?} and length {length:?} must be finite, from 0 to 1e6 m"
                    )));
                }
                let local = DAffine3::from_mat3_translation(origin.matrix3 * Y_TO_Z, origin.translation);
                (Core::Cylinder(Cylinder::new(0.5 * length.abs(), radius.abs())), 0.0, local)
            }
            Geometry::Mesh { filename, scale } => {
                if !scale.is_finite()
                    || scale.x == 0.0
                    || scale.y == 0.0
                    || scale.z == 0.0
                    || scale.abs().max_element() > MAX_SIZE
                {
                    return Err(bad(format!("mesh '{filename}' has a zero or non-finite scale {scale}")));
                }
                (Core::Convex(loader.climbing_hull(owner, filename, *scale, base_dir)?), 0.0, origin)
            }
        };
        let (box_center, box_half) = match &core {
            Core::Point => (DVec3::ZERO, DVec3::splat(radius)),
            Core::Segment(h) => (DVec3::ZERO, DVec3::new(radius, radius, h + radius)),
            Core::Cuboid(c) => (DVec3::ZERO, c.half_extents),
            Core::Cylinder(c) => (DVec3::ZERO, DVec3::new(c.radius, c.half_height, c.radius)),
            Core::Convex(h) => {
                let (lo, hi) = h
                    .polyhedron()
                    .points()
                    .iter()
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
                (0.5 * (lo + hi), 0.5 * (hi - lo))
            }
        };
        let (c, r) = match &core {
            Core::Point => (DVec3::ZERO, 0.0),
            Core::Segment(h) => (DVec3::ZERO, *h),
            Core::Cuboid(c) => (DVec3::ZERO, c.half_extents.length()),
            Core::Cylinder(c) => (DVec3::ZERO, c.half_height.hypot(c.radius)),
            Core::Convex(h) => {
                let pts = h.polyhedron().points();
                let (lo, hi) =
                    pts.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
                let c = 0.5 * (lo + hi);
                (c, pts.iter().map(|p| p.distance(c)).fold(0.0, f64::max))
            }
        };
        Ok(CollisionShape {
            core,
            radius,
            local,
            center: local.transform_point3(c),
            bound: r + radius,
            box_center,
            box_half,
            geometry: geometry.clone(),
            origin,
        })
    }

    /// The geometry this shape was compiled from.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The shape's origin in its owner's frame, as given (URDF `<origin>` or object pose).
    pub fn origin(&self) -> DAffine3 {
        self.origin
    }

    /// The bounding sphere in the owner's frame: its centre and radius. Every point of the shape
    /// lies inside it.
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        (self.center, self.bound)
    }

    /// For a mesh, the number of vertices of its convex hull; `None` for primitives.
    pub fn hull_vertices(&self) -> Option<usize> {
        match &self.core {
            Core::Convex(h) => Some(h.polyhedron().points().len()),
            _ => None,
        }
    }

    /// The same shape as a parry shape and its pose in the owner's frame, for use with parry's
    /// own queries (`parry3d_f64::query::distance` and the like).
    pub fn to_parry(&self) -> (Pose, SharedShape) {
        let shape = match &self.core {
            Core::Point => SharedShape::ball(self.radius),
            Core::Segment(h) => SharedShape::capsule(DVec3::new(0.0, 0.0, -h), DVec3::new(0.0, 0.0, *h), self.radius),
            Core::Cuboid(c) => SharedShape::new(*c),
            Core::Cylinder(c) => SharedShape::new(*c),
            Core::Convex(h) => SharedShape::new(h.polyhedron().clone()),
        };
        (pose_from_affine(&self.local), shape)
    }
}

/// A rigid transform as a parry pose (quaternion and translation). The rotation must be
/// orthonormal; the quaternion is normalised.
#[inline]
pub fn pose_from_affine(a: &DAffine3) -> Pose {
    Pose::from_parts(a.translation, DQuat::from_mat3(&a.matrix3).normalize())
}

/// Compiles every `<collision>` element of a link.
pub(crate) fn compile_link_shapes(
    owner: &str,
    shapes: &[Shape],
    loader: &mut MeshLoader,
    base_dir: Option<&Path>,
) -> Result<Vec<CollisionShape>, CollisionError> {
    shapes
        .iter()
        .enumerate()
        .map(|(i, s)| CollisionShape::compile(owner, i, &s.geometry, s.origin, loader, base_dir))
        .collect()
}
