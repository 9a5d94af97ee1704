//! The link and joint tree: the joints before the tree is built ([`RawJoint`]), the links'
//! index, the virtual base put in front of the URDF's root, the joints linked to their parent and
//! child links, and the root with the breadth-first order (which finds cycles).

use std::collections::HashMap;

use glam::{DAffine3, DVec3};

use crate::error::ModelError;
use crate::geometry::Shape;

use super::{Joint, JointId, JointKind, Link, LinkId, VirtualBase};

/// A joint before the tree is built: URDF data or a virtual-base DOF.
pub(super) struct RawJoint {
    pub(super) name: String,
    pub(super) kind: JointKind,
    pub(super) parent: String,
    pub(super) child: String,
    pub(super) origin: DAffine3,
    pub(super) axis: DVec3,
    pub(super) lower: f64,
    pub(super) upper: f64,
    pub(super) velocity: f64,
    pub(super) mimic: Option<(String, f64, f64)>,
    pub(super) is_virtual: bool,
}

pub(super) fn add_link(
    name: &str,
    collisions: Vec<Shape>,
    links: &mut Vec<Link>,
    link_index: &mut HashMap<String, LinkId>,
) -> Result<LinkId, ModelError> {
    let id = LinkId(links.len() as u32);
    if link_index.insert(name.to_string(), id).is_some() {
        return Err(ModelError::DuplicateLink(name.to_string()));
    }
    links.push(Link { name: name.to_string(), parent_joint: None, parent: None, children: Vec::new(), collisions });
    Ok(id)
}

/// Puts the virtual base `vb` in front of the URDF's root link: its world link, one joint (and
/// link) per enabled degree of freedom, the last joint's child the URDF's root.
pub(super) fn add_virtual_base(
    vb: &VirtualBase,
    links: &mut Vec<Link>,
    link_index: &mut HashMap<String, LinkId>,
    raw: &mut Vec<RawJoint>,
) -> Result<(), ModelError> {
    let urdf_root = find_root(links, link_index, raw)?;
    let root_name = links[urdf_root.index()].name.clone();
    let dofs: Vec<(&str, JointKind, DVec3, f64)> = [
        (vb.x, "x", JointKind::Prismatic, DVec3::X, vb.planar_limit),
        (vb.y, "y", JointKind::Prismatic, DVec3::Y, vb.planar_limit),
        (vb.z, "z", JointKind::Prismatic, DVec3::Z, vb.z_limit),
        (vb.theta, "theta", JointKind::Continuous, DVec3::Z, f64::INFINITY),
    ]
    .into_iter()
    .filter(|d| d.0)
    .map(|d| (d.1, d.2, d.3, d.4))
    .collect();
    if dofs.is_empty() {
        return Err(ModelError::VirtualBase("no degree of freedom is enabled".into()));
    }
    // A URDF fixed to the world already (its root a bare link named like the virtual base's
    // world link, as ROS descriptions of arms are: `world` -> `world_joint` -> `base_link`) keeps
    // that root: the base's joints go between it and its joints, which hang from the base's last
    // link instead. The same kinematics as the base in front of the root.
    let reuse = root_name == vb.world_link && links[urdf_root.index()].collisions.is_empty();
    let last_child = if reuse {
        let name = format!("{}_{}_link", vb.prefix, dofs[dofs.len() - 1].0);
        add_link(&name, Vec::new(), links, link_index)
            .map_err(|_| ModelError::VirtualBase(format!("the URDF already has a link named '{name}'")))?;
        for j in raw.iter_mut().filter(|j| j.parent == root_name) {
            j.parent = name.clone();
        }
        name
    } else {
        add_link(&vb.world_link, Vec::new(), links, link_index).map_err(|_| {
            ModelError::VirtualBase(format!(
                "the URDF already has a link named '{}' (with geometry: not a bare world frame)",
                vb.world_link
            ))
        })?;
        root_name.clone()
    };
    let mut parent = vb.world_link.clone();
    for (i, (dof, kind, axis, limit)) in dofs.iter().enumerate() {
        let child = if i + 1 == dofs.len() {
            last_child.clone()
        } else {
            let name = format!("{}_{}_link", vb.prefix, dof);
            add_link(&name, Vec::new(), links, link_index)
                .map_err(|_| ModelError::VirtualBase(format!("the URDF already has a link named '{name}'")))?;
            name
        };
        let lim = if limit.is_finite() { *limit } else { f64::INFINITY };
        let origin = if i + 1 == dofs.len() {
            if !vb.origin.iter().all(|x| x.is_finite()) {
                return Err(ModelError::VirtualBase(format!("the origin {:?} is not finite", vb.origin)));
            }
            DAffine3::from_translation(DVec3::from_array(vb.origin))
        } else {
            DAffine3::IDENTITY
        };
        raw.push(RawJoint {
            name: format!("{}_{}_joint", vb.prefix, dof),
            kind: *kind,
            parent: parent.clone(),
            child: child.clone(),
            origin,
            axis: *axis,
            lower: -lim,
            upper: lim,
            velocity: f64::INFINITY,
            mimic: None,
            is_virtual: true,
        });
        parent = child;
    }
    Ok(())
}

fn find_root(links: &[Link], link_index: &HashMap<String, LinkId>, raw: &[RawJoint]) -> Result<LinkId, ModelError> {
    let mut has_parent = vec![false; links.len()];
    for j in raw {
        if let Some(c) = link_index.get(&j.child) {
            has_parent[c.index()] = true;
        }
    }
    let roots: Vec<usize> = (0..links.len()).filter(|&i| !has_parent[i]).collect();
    match roots.as_slice() {
        [r] => Ok(LinkId(*r as u32)),
        [] => Err(ModelError::Cycle(links[0].name.clone())),
        many => Err(ModelError::MultipleRoots(
            many.iter().map(|&i| format!("'{}'", links[i].name)).collect::<Vec<_>>().join(", "),
        )),
    }
}

/// The joints, indexed by name (names unique), each linked to its parent and child links (every
/// link has one parent at most). Their mimics and variables come later.
pub(super) fn connect(
    raw: &[RawJoint],
    links: &mut [Link],
    link_index: &HashMap<String, LinkId>,
) -> Result<(Vec<Joint>, HashMap<String, JointId>), ModelError> {
    let mut joint_index: HashMap<String, JointId> = HashMap::new();
    for (i, j) in raw.iter().enumerate() {
        if joint_index.insert(j.name.clone(), JointId(i as u32)).is_some() {
            return Err(ModelError::DuplicateJoint(j.name.clone()));
        }
    }
    let mut joints: Vec<Joint> = Vec::with_capacity(raw.len());
    for (i, j) in raw.iter().enumerate() {
        let lookup = |name: &str, role: &'static str| {
            link_index.get(name).copied().ok_or_else(|| ModelError::MissingLink {
                joint: j.name.clone(),
                role,
                link: name.to_string(),
            })
        };
        let parent = lookup(&j.parent, "parent")?;
        let child = lookup(&j.child, "child")?;
        if let Some(prev) = links[child.index()].parent_joint {
            return Err(ModelError::MultipleParents {
                link: j.child.clone(),
                first: raw[prev.index()].name.clone(),
                second: j.name.clone(),
            });
        }
        links[child.index()].parent_joint = Some(JointId(i as u32));
        links[child.index()].parent = Some(parent);
        links[parent.index()].children.push(child);
        joints.push(Joint {
            name: j.name.clone(),
            kind: j.kind,
            parent,
            child,
            origin: j.origin,
            axis: j.axis,
            lower: j.lower,
            upper: j.upper,
            velocity: j.velocity,
            mimic: None,
            variables: Vec::new(),
            is_virtual: j.is_virtual,
        });
    }
    Ok((joints, joint_index))
}

/// The root link (the one without a parent) and every link in breadth-first order from it: an
/// error when there is no root, several, or links that the root does not reach (a cycle).
pub(super) fn root_and_order(links: &[Link]) -> Result<(LinkId, Vec<LinkId>), ModelError> {
    let roots: Vec<LinkId> =
        (0..links.len() as u32).map(LinkId).filter(|l| links[l.index()].parent.is_none()).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(ModelError::Cycle(links[0].name.clone())),
        many => {
            return Err(ModelError::MultipleRoots(
                many.iter().map(|l| format!("'{}'", links[l.index()].name)).collect::<Vec<_>>().join(", "),
            ));
        }
    };
    // Breadth-first order from the root; links not reached are on a cycle.
    let mut order: Vec<LinkId> = Vec::with_capacity(links.len());
    order.push(root);
    let mut head = 0;
    while head < order.len() {
        let l = order[head];
        head += 1;
        order.extend(links[l.index()].children.iter().copied());
    }
    if order.len() != links.len() {
        let mut seen = vec![false; links.len()];
        for l in &order {
            seen[l.index()] = true;
        }
        let first = (0..links.len()).find(|&i| !seen[i]).unwrap_or(0);
        return Err(ModelError::Cycle(links[first].name.clone()));
    }
    Ok((root, order))
}
