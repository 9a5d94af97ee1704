//! Mimic joints: the `<mimic>`s the loader ignores (with a warning, or an error in strict
//! mode), chains of mimics resolved to a non-mimic source (cycles refused), and the source
//! variables' limits narrowed to what their mimics allow.

use std::collections::HashMap;

use crate::error::ModelError;

use super::diagnostics::Warnings;
use super::tree::RawJoint;
use super::{Joint, JointId, JointKind, MAX_COORDINATE, Mimic, Variable};

fn single_dof(kind: JointKind) -> bool {
    matches!(kind, JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic)
}

/// Sets each joint's resolved [`Mimic`]: `<mimic>`s that urdfdom's readers ignore are ignored
/// with a warning (an error in strict mode), then each chain of mimics is followed to a joint
/// that is not one.
pub(super) fn resolve(
    raw: &[RawJoint],
    joints: &mut [Joint],
    joint_index: &HashMap<String, JointId>,
    warnings: &mut Warnings,
) -> Result<(), ModelError> {
    // Mimics. What urdfdom's readers load is loaded (MoveIt ignores such a <mimic> too):
    // a <mimic> on a fixed joint, or of a joint that does not exist or has not one degree of
    // freedom, is ignored with a warning (an error in strict mode).
    let mut mimic_of: Vec<Option<(String, f64, f64)>> = raw.iter().map(|j| j.mimic.clone()).collect();
    for (i, mimic) in mimic_of.iter_mut().enumerate() {
        let Some((src, _, _)) = mimic.as_ref() else { continue };
        match joints[i].kind {
            kind if single_dof(kind) => {}
            JointKind::Fixed => {
                let warning = format!("joint '{}' is fixed: its <mimic> of '{src}' is ignored", joints[i].name);
                warnings.tolerate(1 + i, ModelError::MimicNotSingleDof(joints[i].name.clone()), warning)?;
                *mimic = None;
            }
            _ => return Err(ModelError::MimicNotSingleDof(joints[i].name.clone())),
        }
    }
    for i in 0..mimic_of.len() {
        let Some((src, _, _)) = mimic_of[i].as_ref() else { continue };
        let name = &joints[i].name;
        let (error, what) = match joint_index.get(src) {
            None => (
                ModelError::MimicUnknownJoint { joint: name.clone(), source_joint: src.clone() },
                "does not exist".to_string(),
            ),
            Some(&sid) if !single_dof(joints[sid.index()].kind) => (
                ModelError::MimicSourceNotSingleDof { joint: name.clone(), source_joint: src.clone() },
                format!("is a {} joint", joints[sid.index()].kind.urdf_name()),
            ),
            Some(_) => continue,
        };
        let warning = format!(
            "joint '{name}' mimics '{src}', which {what}: its <mimic> is ignored and '{name}' is a variable of its own"
        );
        warnings.tolerate(1 + i, error, warning)?;
        mimic_of[i] = None;
    }
    // Resolve each to a non-mimic source, detect cycles.
    for i in 0..joints.len() {
        let Some((src_name, mult, off)) = mimic_of[i].clone() else {
            continue;
        };
        let (mut m, mut a, mut b) = (src_name, mult, off);
        let mut steps = 0;
        let source = loop {
            let Some(&sid) = joint_index.get(&m) else {
                return Err(ModelError::MimicUnknownJoint { joint: raw[i].name.clone(), source_joint: m });
            };
            if sid.index() == i {
                return Err(ModelError::MimicCycle(raw[i].name.clone()));
            }
            match &mimic_of[sid.index()] {
                None => break sid,
                Some((next, m2, o2)) => {
                    // value = a * (m2 * next + o2) + b
                    b += a * o2;
                    a *= m2;
                    m = next.clone();
                    steps += 1;
                    if steps > raw.len() {
                        return Err(ModelError::MimicCycle(raw[i].name.clone()));
                    }
                }
            }
        };
        if !single_dof(joints[source.index()].kind) {
            return Err(ModelError::MimicSourceNotSingleDof {
                joint: raw[i].name.clone(),
                source_joint: raw[source.index()].name.clone(),
            });
        }
        // A chain of mimics multiplies: its product must stay a usable number.
        if let Some(&x) = [a, b].iter().find(|x| !(x.is_finite() && x.abs() <= MAX_COORDINATE)) {
            return Err(ModelError::OutOfRange {
                joint: raw[i].name.clone(),
                field: "mimic multiplier or offset (its chain of mimics resolved)",
                value: x,
            });
        }
        joints[i].mimic = Some(Mimic { source, multiplier: a, offset: b });
    }
    Ok(())
}

/// Effective limits: intersects each source variable's limits with what its mimics allow.
pub(super) fn intersect_limits(joints: &[Joint], variables: &mut [Variable]) -> Result<(), ModelError> {
    for j in joints {
        let Some(m) = j.mimic else { continue };
        if !(j.lower.is_finite() || j.upper.is_finite()) || m.multiplier == 0.0 {
            continue;
        }
        let Some(&v) = joints[m.source.index()].variables.first() else {
            continue;
        };
        let (a, b) = ((j.lower - m.offset) / m.multiplier, (j.upper - m.offset) / m.multiplier);
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        let var = &mut variables[v.index()];
        var.lower = var.lower.max(lo);
        var.upper = var.upper.min(hi);
        if var.lower.is_nan() || var.upper.is_nan() || var.lower > var.upper {
            return Err(ModelError::InvalidLimits { joint: j.name.clone(), lower: var.lower, upper: var.upper });
        }
    }
    Ok(())
}
