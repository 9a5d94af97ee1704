//! The compiled kinematic tree: its nodes (one elementary motion each, about or along a
//! coordinate axis where it can), compiled from the joints in breadth-first order, and a node's
//! local transform for a configuration ([`node_local`], the forward kinematics' step).

use glam::{DAffine3, DMat3, DVec3};

use crate::math::is_identity;

use super::{Joint, JointKind, Link, LinkId};

/// The elementary motion of a kinematic node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Motion {
    Fixed,
    Rot(Axis),
    Trans(Axis),
}

/// An axis, specialised for the coordinate axes (the sign is folded into [`Coord::scale`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Axis {
    X,
    Y,
    Z,
    General(DVec3),
}

impl Axis {
    /// The axis and a sign: `(axis, -1)` for `-x`, etc.
    pub(crate) fn classify(v: DVec3) -> (Axis, f64) {
        let unit = [(DVec3::X, Axis::X), (DVec3::Y, Axis::Y), (DVec3::Z, Axis::Z)];
        for (u, a) in unit {
            if v == u {
                return (a, 1.0);
            }
            if v == -u {
                return (a, -1.0);
            }
        }
        (Axis::General(v), 1.0)
    }

    #[inline(always)]
    pub(crate) fn vector(self) -> DVec3 {
        match self {
            Axis::X => DVec3::X,
            Axis::Y => DVec3::Y,
            Axis::Z => DVec3::Z,
            Axis::General(v) => v,
        }
    }
}

/// How a node's joint value follows the configuration: `value = scale * q[var] + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Coord {
    pub(crate) var: u32,
    pub(crate) scale: f64,
    pub(crate) offset: f64,
}

/// One elementary step of the kinematic tree: `pose = parent_pose * origin * motion(value)`.
#[derive(Clone, Debug)]
pub(crate) struct Node {
    /// Parent node, `None` for the root.
    pub(crate) parent: Option<u32>,
    pub(crate) origin: DAffine3,
    pub(crate) origin_rot_identity: bool,
    pub(crate) motion: Motion,
    pub(crate) coord: Coord,
    /// The link whose frame this node is (the last node of each joint), if any.
    pub(crate) link: Option<LinkId>,
}

/// Kinematic nodes, in breadth-first order (`order`, the root first) so that parents precede
/// children, and the node of each link.
pub(super) fn compile(links: &[Link], joints: &[Joint], root: LinkId, order: &[LinkId]) -> (Vec<Node>, Vec<u32>) {
    let mut nodes: Vec<Node> = Vec::with_capacity(links.len() + 8);
    let mut link_node = vec![0u32; links.len()];
    nodes.push(Node {
        parent: None,
        origin: DAffine3::IDENTITY,
        origin_rot_identity: true,
        motion: Motion::Fixed,
        coord: Coord { var: 0, scale: 0.0, offset: 0.0 },
        link: Some(root),
    });
    link_node[root.index()] = 0;
    for &l in &order[1..] {
        let link = &links[l.index()];
        let jid = link.parent_joint.expect("non-root links have a parent joint");
        let j = &joints[jid.index()];
        let parent_node = link_node[j.parent.index()];
        let fixed = Coord { var: 0, scale: 0.0, offset: 0.0 };
        // The elementary steps of this joint: (motion, coord).
        let mut steps: Vec<(Motion, Coord)> = Vec::new();
        let single = |axis: DVec3, rot: bool, var: u32, scale: f64, offset: f64| {
            let (a, sign) = Axis::classify(axis);
            let coord = Coord { var, scale: scale * sign, offset: offset * sign };
            (if rot { Motion::Rot(a) } else { Motion::Trans(a) }, coord)
        };
        match j.kind {
            JointKind::Fixed => steps.push((Motion::Fixed, fixed)),
            JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                let rot = j.kind != JointKind::Prismatic;
                let (var, scale, offset) = match j.mimic {
                    Some(m) => (joints[m.source.index()].variables[0].0, m.multiplier, m.offset),
                    None => (j.variables[0].0, 1.0, 0.0),
                };
                steps.push(single(j.axis, rot, var, scale, offset));
            }
            JointKind::Planar => {
                let n = j.axis;
                let u = n.any_orthonormal_vector();
                let w = n.cross(u);
                let v = &j.variables;
                steps.push(single(u, false, v[0].0, 1.0, 0.0));
                steps.push(single(w, false, v[1].0, 1.0, 0.0));
                steps.push(single(n, true, v[2].0, 1.0, 0.0));
            }
            JointKind::Floating => {
                let v = &j.variables;
                steps.push(single(DVec3::X, false, v[0].0, 1.0, 0.0));
                steps.push(single(DVec3::Y, false, v[1].0, 1.0, 0.0));
                steps.push(single(DVec3::Z, false, v[2].0, 1.0, 0.0));
                // R = Rz(yaw) Ry(pitch) Rx(roll), as URDF's rpy.
                steps.push(single(DVec3::Z, true, v[5].0, 1.0, 0.0));
                steps.push(single(DVec3::Y, true, v[4].0, 1.0, 0.0));
                steps.push(single(DVec3::X, true, v[3].0, 1.0, 0.0));
            }
            JointKind::Spherical => {
                let v = &j.variables;
                steps.push(single(DVec3::Z, true, v[2].0, 1.0, 0.0));
                steps.push(single(DVec3::Y, true, v[1].0, 1.0, 0.0));
                steps.push(single(DVec3::X, true, v[0].0, 1.0, 0.0));
            }
        }
        let mut parent = parent_node;
        let last = steps.len() - 1;
        for (k, (motion, coord)) in steps.into_iter().enumerate() {
            let origin = if k == 0 { j.origin } else { DAffine3::IDENTITY };
            nodes.push(Node {
                parent: Some(parent),
                origin,
                origin_rot_identity: is_identity(&origin.matrix3),
                motion,
                coord,
                link: (k == last).then_some(l),
            });
            parent = (nodes.len() - 1) as u32;
        }
        link_node[l.index()] = parent;
    }
    (nodes, link_node)
}

/// The local transform of a node for joint value `value` (the node's `origin * motion(value)`).
#[inline]
pub(crate) fn node_local(node: &Node, q: &[f64]) -> DAffine3 {
    match node.motion {
        Motion::Fixed => node.origin,
        Motion::Rot(axis) => {
            let theta = node.coord.scale * q[node.coord.var as usize] + node.coord.offset;
            let (s, c) = crate::math::sin_cos(theta);
            let r = match axis {
                Axis::X => DMat3::from_cols(DVec3::X, DVec3::new(0.0, c, s), DVec3::new(0.0, -s, c)),
                Axis::Y => DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(s, 0.0, c)),
                Axis::Z => DMat3::from_cols(DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z),
                Axis::General(a) => crate::math::rotation_about(a, s, c),
            };
            let r = if node.origin_rot_identity { r } else { node.origin.matrix3 * r };
            DAffine3::from_mat3_translation(r, node.origin.translation)
        }
        Motion::Trans(axis) => {
            let d = node.coord.scale * q[node.coord.var as usize] + node.coord.offset;
            DAffine3::from_mat3_translation(
                node.origin.matrix3,
                node.origin.translation + node.origin.matrix3 * (axis.vector() * d),
            )
        }
    }
}
