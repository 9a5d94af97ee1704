//! Collision geometry as the URDF's `<collision>` elements describe it: data only, no IO.
//!
//! The collision layer turns these into `parry` shapes; kinematics only carries them so that
//! every layer reads one model.

use glam::{DAffine3, DVec3};

/// A URDF geometry.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// A box with the full side lengths, centred on its origin.
    Box {
        /// Side lengths along x, y, z (m).
        size: DVec3,
    },
    /// A cylinder along z, centred on its origin.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length along z (m).
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` with hemispherical caps (`urdf-rs` extension).
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part along z (m).
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A mesh file, as written in the URDF (`package://...`, `file://...` or a relative path).
    Mesh {
        /// The file name as written.
        filename: String,
        /// The scale per axis (1 when not given).
        scale: DVec3,
    },
}

/// One `<collision>` element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// The element's `name` attribute, if any.
    pub name: Option<String>,
    /// The shape's pose in the link frame.
    pub origin: DAffine3,
    /// The geometry.
    pub geometry: Geometry,
}
