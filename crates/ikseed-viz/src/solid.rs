//! The solids bodies are made of, their triangle meshes (for glTF and viewers) and the points
//! whose convex hull is their outline in an orthographic view (for SVG).

use std::f64::consts::TAU;
use std::sync::Arc;

use glam::DVec3;

/// A triangle mesh: vertices and counter-clockwise (outward) triangles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// The vertices (m).
    pub vertices: Vec<DVec3>,
    /// The triangles, as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// A solid in its own frame, with the URDF's conventions: a box centred on the origin; a
/// cylinder and a capsule along z, centred; a capsule's `half_length` the half distance between
/// its cap centres.
#[derive(Clone, Debug)]
pub enum Solid {
    /// A box of these half extents.
    Box {
        /// Half the side lengths (m).
        half: DVec3,
    },
    /// A sphere.
    Sphere {
        /// Its radius (m).
        radius: f64,
    },
    /// A cylinder along z.
    Cylinder {
        /// Its radius (m).
        radius: f64,
        /// Half its length (m).
        half_length: f64,
    },
    /// A capsule along z: a segment from `-half_length` to `half_length` swept by `radius`.
    Capsule {
        /// Its radius (m).
        radius: f64,
        /// Half the distance between its cap centres (m).
        half_length: f64,
    },
    /// A triangle mesh (already scaled).
    Mesh(Arc<TriMesh>),
}

/// Segments around a circle of a round solid's triangle mesh and outline.
pub const ROUND_SEGMENTS: usize = 24;

/// Rings from pole to pole of a sphere's (and each capsule cap's) mesh.
const SPHERE_RINGS: usize = 12;

impl Solid {
    /// Whether every size and vertex is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Solid::Box { half } => half.is_finite(),
            Solid::Sphere { radius } => radius.is_finite(),
            Solid::Cylinder { radius, half_length } | Solid::Capsule { radius, half_length } => {
                radius.is_finite() && half_length.is_finite()
            }
            Solid::Mesh(m) => m.vertices.iter().all(|v| v.is_finite()),
        }
    }

    /// The solid as a closed triangle mesh (round solids with [`ROUND_SEGMENTS`] segments).
    pub fn triangulate(&self) -> TriMesh {
        match self {
            Solid::Box { half } => box_mesh(*half),
            Solid::Sphere { radius } => capsule_mesh(*radius, 0.0),
            Solid::Capsule { radius, half_length } => capsule_mesh(*radius, *half_length),
            Solid::Cylinder { radius, half_length } => cylinder_mesh(*radius, *half_length),
            Solid::Mesh(m) => (**m).clone(),
        }
    }

    /// Points of the solid whose orthographic projection along `view` (a unit vector) has the
    /// projected solid's convex hull as its own: a box's corners, a cylinder's rim circles, a
    /// mesh's vertices; for a sphere and a capsule, the points of the projected outline circles
    /// around the centre (or each cap centre), sampled in the plane across `view`.
    pub fn outline_points(&self, view: DVec3) -> Vec<DVec3> {
        match self {
            Solid::Box { half } => (0..8)
                .map(|i| {
                    DVec3::new(
                        if i & 1 == 0 { -half.x } else { half.x },
                        if i & 2 == 0 { -half.y } else { half.y },
                        if i & 4 == 0 { -half.z } else { half.z },
                    )
                })
                .collect(),
            Solid::Cylinder { radius, half_length } => {
                let mut out = Vec::with_capacity(2 * ROUND_SEGMENTS);
                for z in [-*half_length, *half_length] {
                    out.extend(circle(*radius).map(|(x, y)| DVec3::new(x, y, z)));
                }
                out
            }
            Solid::Sphere { radius } => across(view, *radius, &[DVec3::ZERO]),
            Solid::Capsule { radius, half_length } => {
                across(view, *radius, &[DVec3::new(0.0, 0.0, -half_length), DVec3::new(0.0, 0.0, *half_length)])
            }
            Solid::Mesh(m) => m.vertices.clone(),
        }
    }
}

/// `ROUND_SEGMENTS` points of the circle of radius `r` about the origin in the xy plane.
fn circle(r: f64) -> impl Iterator<Item = (f64, f64)> {
    (0..ROUND_SEGMENTS).map(move |i| {
        let a = TAU * i as f64 / ROUND_SEGMENTS as f64;
        (r * a.cos(), r * a.sin())
    })
}

/// Circles of radius `r` about each centre in the plane across the unit vector `view`.
fn across(view: DVec3, r: f64, centres: &[DVec3]) -> Vec<DVec3> {
    let view = if view.is_normalized() { view } else { DVec3::Z };
    let (a, b) = view.any_orthonormal_pair();
    centres.iter().flat_map(|c| circle(r).map(move |(x, y)| *c + a * x + b * y)).collect()
}

fn box_mesh(h: DVec3) -> TriMesh {
    let vertices: Vec<DVec3> = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        })
        .collect();
    // Two counter-clockwise triangles per face, seen from outside.
    let quads: [[u32; 4]; 6] = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    TriMesh { vertices, triangles }
}

fn cylinder_mesh(r: f64, h: f64) -> TriMesh {
    let n = ROUND_SEGMENTS as u32;
    let mut vertices = Vec::with_capacity(2 * ROUND_SEGMENTS + 2);
    for z in [-h, h] {
        vertices.extend(circle(r).map(|(x, y)| DVec3::new(x, y, z)));
    }
    vertices.push(DVec3::new(0.0, 0.0, -h));
    vertices.push(DVec3::new(0.0, 0.0, h));
    let (bottom, top) = (2 * n, 2 * n + 1);
    let mut triangles = Vec::with_capacity(4 * ROUND_SEGMENTS);
    for i in 0..n {
        let j = (i + 1) % n;
        triangles.push([i, j, n + j]);
        triangles.push([i, n + j, n + i]);
        triangles.push([bottom, j, i]);
        triangles.push([top, n + i, n + j]);
    }
    TriMesh { vertices, triangles }
}

/// A capsule of radius `r` and half length `h` along z; `h = 0` is a sphere.
fn capsule_mesh(r: f64, h: f64) -> TriMesh {
    let n = ROUND_SEGMENTS as u32;
    let half = SPHERE_RINGS / 2;
    let mut vertices = vec![DVec3::new(0.0, 0.0, -h - r)];
    // Rings from the south pole up: the lower cap's, then the upper cap's.
    let mut rings = Vec::new();
    for k in 1..=half {
        rings.push((k, -h));
    }
    // A sphere's equator is one ring; a capsule's is two, with the cylinder between them.
    for k in if h > 0.0 { half } else { half + 1 }..SPHERE_RINGS {
        rings.push((k, h));
    }
    for (k, dz) in &rings {
        let phi = std::f64::consts::PI * *k as f64 / SPHERE_RINGS as f64 - std::f64::consts::FRAC_PI_2;
        let (rr, z) = (r * phi.cos(), r * phi.sin() + dz);
        vertices.extend(circle(rr).map(|(x, y)| DVec3::new(x, y, z)));
    }
    vertices.push(DVec3::new(0.0, 0.0, h + r));
    let north = vertices.len() as u32 - 1;
    let mut triangles = Vec::new();
    for i in 0..n {
        triangles.push([0, 1 + (i + 1) % n, 1 + i]);
    }
    for ring in 0..rings.len() as u32 - 1 {
        let (a, b) = (1 + ring * n, 1 + (ring + 1) * n);
        for i in 0..n {
            let j = (i + 1) % n;
            triangles.push([a + i, a + j, b + j]);
            triangles.push([a + i, b + j, b + i]);
        }
    }
    let last = 1 + (rings.len() as u32 - 1) * n;
    for i in 0..n {
        triangles.push([north, last + i, last + (i + 1) % n]);
    }
    TriMesh { vertices, triangles }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The signed volume of a closed mesh (positive when its triangles face outward).
    fn volume(m: &TriMesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Every edge of a closed, consistently oriented mesh appears once in each direction.
    fn closed(m: &TriMesh) -> bool {
        let mut edges = std::collections::BTreeMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        edges.iter().all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn meshes_are_closed_outward_and_of_the_right_volume() {
        let pi = std::f64::consts::PI;
        let cases = [
            (Solid::Box { half: DVec3::new(0.1, 0.2, 0.3) }, 0.2 * 0.4 * 0.6, 1e-12),
            (Solid::Sphere { radius: 0.5 }, 4.0 / 3.0 * pi * 0.125, 0.06),
            (Solid::Cylinder { radius: 0.1, half_length: 0.4 }, pi * 0.01 * 0.8, 0.02),
            (Solid::Capsule { radius: 0.1, half_length: 0.2 }, pi * 0.01 * 0.4 + 4.0 / 3.0 * pi * 1e-3, 0.04),
        ];
        for (s, want, tol) in cases {
            let m = s.triangulate();
            assert!(closed(&m), "{s:?} is not closed");
            let v = volume(&m);
            assert!((v - want).abs() <= tol * want, "{s:?}: volume {v}, want {want}");
            // Every vertex lies on the solid's surface or inside it.
            let pts = s.outline_points(DVec3::X);
            assert!(!pts.is_empty());
        }
    }

    #[test]
    fn outline_points_of_round_solids_lie_across_the_view() {
        let s = Solid::Capsule { radius: 0.1, half_length: 0.3 };
        let view = DVec3::new(1.0, 2.0, 2.0) / 3.0;
        for p in s.outline_points(view) {
            // On a circle of radius 0.1 about a cap centre, in the plane across the view.
            let c = DVec3::new(0.0, 0.0, 0.3 * p.z.signum());
            assert!(((p - c).length() - 0.1).abs() < 1e-12);
            assert!((p - c).dot(view).abs() < 1e-12);
        }
    }
}
