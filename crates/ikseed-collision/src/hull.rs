//! A mesh's convex hull with a support map that climbs the hull's edge graph instead of scanning
//! every vertex: GJK asks a hull for its farthest vertex in a direction a few times per query,
//! and robot meshes' hulls have hundreds of vertices (TALOS's: 233 on average, up to 953), where
//! parry's linear scan of `ConvexPolyhedron` is most of a query's cost.
//!
//! The climb gives the vertex the linear scan gives: a linear function on a convex
//! polytope has no local maximum on its edge graph that is not global (if a vertex is not the
//! farthest, one of its edges leads farther); when several vertices are farthest (a face or an
//! edge across the direction), the scan itself names the lowest index, as its first maximum.
//! (Rounding could only tell the two apart between vertices whose projections differ in the
//! last bits.) The climb starts at the best of six vertices
//! (the extremes along the coordinate axes), which usually leaves a handful of steps.

use std::sync::Arc;

use glam::DVec3;
use parry3d_f64::shape::{ConvexPolyhedron, SupportMap};

/// Hulls with at most this many vertices are scanned: the climb's bookkeeping costs more.
pub const SCAN_BELOW: usize = 48;

/// A convex hull and its vertex adjacency.
#[derive(Clone, Debug)]
pub struct Hull {
    poly: Arc<ConvexPolyhedron>,
    /// `neighbours[offsets[v]..offsets[v + 1]]`: the vertices joined to `v` by an edge.
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// The climb's starting candidates: the first farthest vertex along +-x, +-y, +-z.
    starts: [u32; 6],
    /// Points on no face's polygon (inside a face that merged coplanar triangles): the climb
    /// cannot reach them, so they are compared at its end.
    isolated: Vec<u32>,
}

impl Hull {
    /// The hull of a parry polyhedron, with the adjacency of its faces' polygon edges.
    pub fn new(poly: Arc<ConvexPolyhedron>) -> Hull {
        let n = poly.points().len();
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        let adj = poly.vertices_adj_to_face();
        for f in poly.faces() {
            let ring =
                &adj[f.first_vertex_or_edge as usize..(f.first_vertex_or_edge + f.num_vertices_or_edges) as usize];
            for k in 0..ring.len() {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                if a != b {
                    pairs.push((a, b));
                    pairs.push((b, a));
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0u32; n + 1];
        for &(a, _) in &pairs {
            offsets[a as usize + 1] += 1;
        }
        for v in 0..n {
            offsets[v + 1] += offsets[v];
        }
        let neighbours = pairs.iter().map(|&(_, b)| b).collect();
        let axes = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
        let starts = axes.map(|d| scan(poly.points(), d) as u32);
        let isolated = (0..n as u32).filter(|&v| offsets[v as usize] == offsets[v as usize + 1]).collect();
        Hull { poly, offsets, neighbours, starts, isolated }
    }

    /// The polyhedron.
    pub fn polyhedron(&self) -> &ConvexPolyhedron {
        &self.poly
    }

    /// The index of the first vertex farthest along `dir` (parry's linear scan's answer).
    pub fn support_id(&self, dir: DVec3) -> usize {
        let pts = self.poly.points();
        if pts.len() <= SCAN_BELOW || !dir.is_finite() {
            return scan(pts, dir);
        }
        let dot = |v: u32| pts[v as usize].dot(dir);
        let mut best = self.starts[0];
        let mut best_dot = dot(best);
        for &s in &self.starts[1..] {
            let d = dot(s);
            if d > best_dot || (d == best_dot && s < best) {
                (best, best_dot) = (s, d);
            }
        }
        let mut tie = false;
        loop {
            let mut moved = false;
            for &n in self.neighbours_of(best) {
                let d = dot(n);
                if d > best_dot {
                    (best, best_dot, moved) = (n, d, true);
                } else if d == best_dot {
                    tie = true;
                }
            }
            if !moved {
                break;
            }
            tie = false;
        }
        if tie {
            // Several vertices are farthest (a face or an edge across the direction): the scan
            // names the lowest index among them. Rare, and without allocating.
            return scan(pts, dir);
        }
        for &v in &self.isolated {
            let d = dot(v);
            if d > best_dot || (d == best_dot && v < best) {
                (best, best_dot) = (v, d);
            }
        }
        best as usize
    }

    fn neighbours_of(&self, v: u32) -> &[u32] {
        &self.neighbours[self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize]
    }
}

/// The first point farthest along `dir` (parry's `point_cloud_support_point_id`).
fn scan(pts: &[DVec3], dir: DVec3) -> usize {
    let mut best = 0;
    let mut best_dot = pts[0].dot(dir);
    for (i, p) in pts.iter().enumerate().skip(1) {
        let d = p.dot(dir);
        if d > best_dot {
            (best, best_dot) = (i, d);
        }
    }
    best
}

impl SupportMap for Hull {
    #[inline]
    fn local_support_point(&self, dir: DVec3) -> DVec3 {
        self.poly.points()[self.support_id(dir)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::convex_hull;
    use proptest::prelude::*;

    /// A hull of `n` points on a noisy sphere, plus the corners of a cube (ties along the axes).
    fn hull(n: usize, seed: u64) -> Hull {
        let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut next = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut pts: Vec<DVec3> = (0..n).map(|_| DVec3::new(next(), next(), next()).normalize_or(DVec3::X)).collect();
        for i in 0..8 {
            let c = |b: usize| if i & b == 0 { -0.7 } else { 0.7 };
            pts.push(DVec3::new(c(1), c(2), c(4)));
        }
        Hull::new(Arc::new(convex_hull(&pts).unwrap()))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        /// The climb's vertex is the linear scan's, for any direction: general ones, axis-aligned
        /// ones (faces of equal projection) and zero.
        #[test]
        fn the_climb_finds_the_scans_vertex(
            seed in 0u64..1000,
            n in 40usize..400,
            d in prop::array::uniform3(-1.0f64..1.0),
            axis in 0usize..7,
        ) {
            let h = hull(n, seed);
            let mut dirs = vec![DVec3::from_array(d), DVec3::ZERO];
            if axis < 6 {
                let mut a = [0.0; 3];
                a[axis / 2] = if axis % 2 == 0 { 1.0 } else { -1.0 };
                dirs.push(DVec3::from_array(a));
            }
            for dir in dirs {
                prop_assert_eq!(h.support_id(dir), scan(h.polyhedron().points(), dir), "direction {}", dir);
            }
        }
    }

    #[test]
    fn every_vertex_has_neighbours() {
        let h = hull(300, 7);
        for v in 0..h.polyhedron().points().len() as u32 {
            assert!(h.neighbours_of(v).len() >= 3, "vertex {v}");
        }
    }
}
