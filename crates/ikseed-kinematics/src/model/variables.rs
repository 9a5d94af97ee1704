//! The variables of the configuration vector: each joint's degrees of freedom, named and
//! limited, in breadth-first joint order.

use std::collections::HashMap;

use crate::error::ModelError;

use super::{Joint, JointKind, Link, LinkId, VarId, VarKind, Variable};

/// The variables, in breadth-first joint order (`order`, the root first: a deterministic,
/// tree-shaped order), and their index by name; each joint gets its own (none for fixed and
/// mimic joints).
pub(super) fn assign(
    order: &[LinkId],
    links: &[Link],
    joints: &mut [Joint],
) -> Result<(Vec<Variable>, HashMap<String, VarId>), ModelError> {
    let mut variables: Vec<Variable> = Vec::new();
    let mut var_index: HashMap<String, VarId> = HashMap::new();
    for &l in &order[1..] {
        let jid = links[l.index()].parent_joint.expect("non-root links have a parent joint");
        let j = &joints[jid.index()];
        if j.mimic.is_some() {
            continue;
        }
        let names: Vec<(String, VarKind, f64, f64)> = match j.kind {
            JointKind::Fixed => vec![],
            JointKind::Revolute | JointKind::Continuous => vec![(j.name.clone(), VarKind::Revolute, j.lower, j.upper)],
            JointKind::Prismatic => vec![(j.name.clone(), VarKind::Prismatic, j.lower, j.upper)],
            JointKind::Planar => vec![
                (format!("{}/x", j.name), VarKind::Prismatic, f64::NEG_INFINITY, f64::INFINITY),
                (format!("{}/y", j.name), VarKind::Prismatic, f64::NEG_INFINITY, f64::INFINITY),
                (format!("{}/theta", j.name), VarKind::Revolute, f64::NEG_INFINITY, f64::INFINITY),
            ],
            JointKind::Floating => ["x", "y", "z"]
                .iter()
                .map(|d| (format!("{}/{d}", j.name), VarKind::Prismatic, f64::NEG_INFINITY, f64::INFINITY))
                .chain(
                    ["roll", "pitch", "yaw"]
                        .iter()
                        .map(|d| (format!("{}/{d}", j.name), VarKind::Revolute, f64::NEG_INFINITY, f64::INFINITY)),
                )
                .collect(),
            JointKind::Spherical => ["roll", "pitch", "yaw"]
                .iter()
                .map(|d| (format!("{}/{d}", j.name), VarKind::Revolute, f64::NEG_INFINITY, f64::INFINITY))
                .collect(),
        };
        let velocity = j.velocity;
        let mut ids = Vec::new();
        for (name, kind, lower, upper) in names {
            let id = VarId(variables.len() as u32);
            if var_index.insert(name.clone(), id).is_some() {
                return Err(ModelError::DuplicateJoint(name));
            }
            variables.push(Variable { name, joint: jid, kind, lower, upper, velocity });
            ids.push(id);
        }
        joints[jid.index()].variables = ids;
    }
    Ok((variables, var_index))
}
