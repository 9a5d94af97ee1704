//! A static bounding-volume hierarchy over the environment shapes (axis-aligned boxes in the
//! world frame), built once; queries by sphere visit only the leaves whose boxes the sphere
//! reaches, without allocating.

use glam::DVec3;

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Aabb {
    pub(crate) lo: DVec3,
    pub(crate) hi: DVec3,
}

impl Aabb {
    fn union(self, o: Aabb) -> Aabb {
        Aabb { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    /// The squared distance from `p` to the box (0 inside).
    #[inline]
    pub(crate) fn distance_squared(&self, p: DVec3) -> f64 {
        p.distance_squared(p.clamp(self.lo, self.hi))
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    aabb: Aabb,
    /// For a leaf, `!item`; for an inner node, the index of its second child (the first child
    /// follows it immediately).
    link: u32,
}

/// The hierarchy: nodes in depth-first order.
#[derive(Clone, Debug, Default)]
pub(crate) struct Bvh {
    nodes: Vec<Node>,
    depth: usize,
}

impl Bvh {
    /// Builds the hierarchy over `boxes` (one per item), splitting at the median of the longest
    /// axis of the box centres.
    pub(crate) fn build(boxes: &[Aabb]) -> Bvh {
        let mut bvh = Bvh::default();
        if boxes.is_empty() {
            return bvh;
        }
        let mut items: Vec<u32> = (0..boxes.len() as u32).collect();
        bvh.depth = bvh.build_rec(boxes, &mut items, 1);
        bvh
    }

    fn build_rec(&mut self, boxes: &[Aabb], items: &mut [u32], depth: usize) -> usize {
        let aabb = items.iter().map(|&i| boxes[i as usize]).reduce(Aabb::union).expect("at least one item");
        let me = self.nodes.len();
        if let [single] = items {
            self.nodes.push(Node { aabb, link: !*single });
            return depth;
        }
        self.nodes.push(Node { aabb, link: 0 });
        let centre = |i: u32| 0.5 * (boxes[i as usize].lo + boxes[i as usize].hi);
        let ext = aabb.hi - aabb.lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        items.sort_by(|&a, &b| centre(a)[axis].total_cmp(&centre(b)[axis]).then(a.cmp(&b)));
        let mid = items.len() / 2;
        let (left, right) = items.split_at_mut(mid);
        let d1 = self.build_rec(boxes, left, depth + 1);
        self.nodes[me].link = self.nodes.len() as u32;
        let d2 = self.build_rec(boxes, right, depth + 1);
        d1.max(d2)
    }

    /// The size of the traversal stack a query needs.
    pub(crate) fn stack_size(&self) -> usize {
        self.depth + 1
    }

    /// Calls `visit(item)` for every item whose box is within `radius` of `centre`, until `visit`
    /// returns `true` (then returns `true`). `stack` must hold [`Self::stack_size`] entries.
    #[inline]
    pub(crate) fn query_sphere(
        &self,
        centre: DVec3,
        radius: f64,
        stack: &mut [u32],
        mut visit: impl FnMut(usize) -> bool,
    ) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let r2 = radius * radius;
        let mut top = 0;
        stack[0] = 0;
        top += 1;
        while top > 0 {
            top -= 1;
            let mut n = stack[top] as usize;
            loop {
                let node = &self.nodes[n];
                if node.aabb.distance_squared(centre) > r2 {
                    break;
                }
                if node.link & 0x8000_0000 != 0 {
                    if visit(!node.link as usize) {
                        return true;
                    }
                    break;
                }
                stack[top] = node.link;
                top += 1;
                n += 1;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_queries_match_brute_force() {
        // A deterministic scatter of boxes.
        let mut boxes = Vec::new();
        let mut x = 0.123_f64;
        let mut next = || {
            x = (x * 997.0 + 0.37).fract();
            x
        };
        for _ in 0..57 {
            let c = DVec3::new(next(), next(), next()) * 4.0;
            let h = DVec3::new(next(), next(), next()) * 0.3;
            boxes.push(Aabb { lo: c - h, hi: c + h });
        }
        let bvh = Bvh::build(&boxes);
        let mut stack = vec![0; bvh.stack_size()];
        for _ in 0..200 {
            let c = DVec3::new(next(), next(), next()) * 4.0;
            let r = next() * 0.8;
            let mut got = Vec::new();
            bvh.query_sphere(c, r, &mut stack, |i| {
                got.push(i);
                false
            });
            got.sort();
            let want: Vec<usize> = (0..boxes.len()).filter(|&i| boxes[i].distance_squared(c) <= r * r).collect();
            assert_eq!(got, want);
        }
        assert!(!Bvh::build(&[]).query_sphere(DVec3::ZERO, 1.0, &mut [0], |_| true));
    }
}
