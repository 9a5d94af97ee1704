//! Reading a URDF: parsing its text with urdf-rs (around the `<texture>` elements urdf-rs
//! cannot read), telling written all-zero `<limit>`s from missing ones, and converting the
//! robot's links (with their collision shapes) and joints (checked) into the model's terms.

use std::collections::{HashMap, HashSet};

use glam::DVec3;

use crate::error::ModelError;
use crate::geometry::{Geometry, Shape};
use crate::math::pose_from_xyz_rpy;

use super::diagnostics::{Warnings, bad_number};
use super::tree::{RawJoint, add_link};
use super::{JointKind, Link, LinkId, MAX_COORDINATE};

/// Parses the URDF text. A `<texture>` without a filename, which urdf-rs cannot read, is
/// removed and tolerated with one warning (an error in strict mode); a number that is not one
/// is named by [`bad_number`].
pub(super) fn parse(urdf: &str, warnings: &mut Warnings) -> Result<urdf_rs::Robot, ModelError> {
    let robot = match urdf_rs::read_from_string(urdf) {
        Ok(robot) => robot,
        Err(e) => {
            // urdf-rs requires a `<texture>`'s filename, urdfdom does not: a visual-only
            // element kinematics never reads. Without such textures the error stands.
            let Some((stripped, owners)) = without_empty_textures(urdf) else {
                return Err(ModelError::Parse(bad_number(urdf).unwrap_or_else(|| e.to_string())));
            };
            // One warning for them all (iCub has 28): they change nothing ikseed reads.
            let warning = match owners.len() {
                1 => format!("{}: its <texture> has no filename and is ignored", owners[0]),
                2 => format!(
                    "{} and 1 other link or material: their <texture> has no filename and is ignored",
                    owners[0]
                ),
                n => format!(
                    "{} and {} other links or materials: their <texture> has no filename and is ignored",
                    owners[0],
                    n - 1
                ),
            };
            let first = owners.into_iter().next().unwrap_or_default();
            warnings.tolerate(0, ModelError::TextureWithoutFilename(first), warning)?;
            urdf_rs::read_from_string(&stripped)
                .map_err(|e| ModelError::Parse(bad_number(urdf).unwrap_or_else(|| e.to_string())))?
        }
    };
    Ok(robot)
}

/// The URDF text without its `<texture>` elements that have no filename (which urdf-rs cannot
/// read), and who owns each (`link 'X'` or `material 'M'`), in file order; `None` when it has
/// none (or is not XML roxmltree reads).
fn without_empty_textures(urdf: &str) -> Option<(String, Vec<String>)> {
    let doc = roxmltree::Document::parse(urdf).ok()?;
    let empty: Vec<roxmltree::Node<'_, '_>> = doc
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "texture" && n.attribute("filename").is_none())
        .collect();
    if empty.is_empty() {
        return None;
    }
    let owners = empty
        .iter()
        .map(|t| {
            let owner = t.ancestors().find(|a| a.tag_name().name() == "link").or_else(|| t.parent_element());
            match owner {
                Some(o) => format!("{} '{}'", o.tag_name().name(), o.attribute("name").unwrap_or("?")),
                None => "the robot".to_string(),
            }
        })
        .collect();
    let mut text = String::with_capacity(urdf.len());
    let mut at = 0;
    for t in &empty {
        let r = t.range();
        text.push_str(&urdf[at..r.start]);
        at = r.end;
    }
    text.push_str(&urdf[at..]);
    Some((text, owners))
}

/// The revolute and prismatic joints whose `<limit>` is written and all zeros. urdf-rs reads a
/// missing `<limit>` as zeros too; the text tells them apart (parsed again only when a joint has
/// such limits).
pub(super) fn explicit_zero_limits(urdf: &str, robot: &urdf_rs::Robot) -> HashSet<String> {
    let zero: HashSet<&str> = robot
        .joints
        .iter()
        .filter(|j| matches!(j.joint_type, urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic))
        .filter(|j| all_zero(&j.limit))
        .map(|j| j.name.as_str())
        .collect();
    if zero.is_empty() {
        return HashSet::new();
    }
    let Ok(doc) = roxmltree::Document::parse(urdf) else {
        return HashSet::new();
    };
    doc.root_element()
        .children()
        .filter(|n| n.is_element() && n.tag_name().name() == "joint")
        .filter(|j| j.children().any(|c| c.is_element() && c.tag_name().name() == "limit"))
        .filter_map(|j| j.attribute("name"))
        .filter(|name| zero.contains(name))
        .map(str::to_string)
        .collect()
}

/// A `<limit>` of zeros: what urdf-rs makes of a missing one.
fn all_zero(l: &urdf_rs::JointLimit) -> bool {
    l.lower == 0.0 && l.upper == 0.0 && l.effort == 0.0 && l.velocity == 0.0
}

fn vec3(v: &urdf_rs::Vec3) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn convert_geometry(g: &urdf_rs::Geometry) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size: DVec3::from_array(vec3(size)) },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder { radius: *radius, length: *length },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule { radius: *radius, length: *length },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            filename: filename.clone(),
            scale: scale.as_ref().map(|s| DVec3::from_array(vec3(s))).unwrap_or(DVec3::ONE),
        },
    }
}

/// The links, in URDF order, with their collision shapes, and their index by name.
pub(super) fn links(robot: &urdf_rs::Robot) -> Result<(Vec<Link>, HashMap<String, LinkId>), ModelError> {
    let mut links: Vec<Link> = Vec::new();
    let mut link_index: HashMap<String, LinkId> = HashMap::new();
    for l in &robot.links {
        let shapes = l
            .collision
            .iter()
            .map(|c| Shape {
                name: c.name.clone(),
                origin: pose_from_xyz_rpy(vec3(&c.origin.xyz), vec3(&c.origin.rpy)),
                geometry: convert_geometry(&c.geometry),
            })
            .collect();
        add_link(&l.name, shapes, &mut links, &mut link_index)?;
    }
    Ok((links, link_index))
}

/// The URDF's joints, checked: finite origins within [`MAX_COORDINATE`], unit axes, limits
/// (a written all-zero `<limit>` tolerated with a warning), mimic coefficients.
pub(super) fn joints(
    robot: &urdf_rs::Robot,
    explicit_zero_limits: &HashSet<String>,
    warnings: &mut Warnings,
) -> Result<Vec<RawJoint>, ModelError> {
    let mut raw: Vec<RawJoint> = Vec::with_capacity(robot.joints.len() + 4);
    for j in &robot.joints {
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Planar => JointKind::Planar,
            urdf_rs::JointType::Floating => JointKind::Floating,
            urdf_rs::JointType::Spherical => JointKind::Spherical,
        };
        let xyz = vec3(&j.origin.xyz);
        let rpy = vec3(&j.origin.rpy);
        if xyz.iter().chain(&rpy).any(|x| !x.is_finite()) {
            return Err(ModelError::NonFinite { joint: j.name.clone(), field: "origin" });
        }
        // Beyond this no robot reaches, and sums of such offsets overflow (an FK of `inf`).
        if let Some(&x) = xyz.iter().find(|x| x.abs() > MAX_COORDINATE) {
            return Err(ModelError::OutOfRange { joint: j.name.clone(), field: "origin xyz", value: x });
        }
        let axis = DVec3::from_array(vec3(&j.axis.xyz));
        let moving_axis =
            matches!(kind, JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic | JointKind::Planar);
        let axis = if moving_axis {
            let n = axis.length();
            if !(n.is_finite() && n > 1e-12) {
                return Err(ModelError::ZeroAxis(j.name.clone()));
            }
            axis / n
        } else {
            DVec3::X
        };
        if matches!(kind, JointKind::Revolute | JointKind::Prismatic) && all_zero(&j.limit) {
            // urdf-rs fills a missing <limit> with zeros (urdfdom refuses a missing one); a
            // written one of zeros is what CAD exporters leave, and urdfdom reads it as it is.
            if !explicit_zero_limits.contains(&j.name) {
                return Err(ModelError::MissingLimit(j.name.clone()));
            }
            let warning = format!(
                "joint '{}' has <limit lower=\"0\" upper=\"0\" effort=\"0\" velocity=\"0\">: it is locked at 0 (give it its real limits, or type=\"continuous\")",
                j.name
            );
            warnings.tolerate(1 + raw.len(), ModelError::ZeroLimit(j.name.clone()), warning)?;
        }
        let (lower, upper) = match kind {
            JointKind::Revolute | JointKind::Prismatic => (j.limit.lower, j.limit.upper),
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        };
        // Both limits finite (or both infinite, for a continuous joint), with a finite width.
        if lower.is_nan() || upper.is_nan() || lower > upper || lower.is_finite() != upper.is_finite() {
            return Err(ModelError::InvalidLimits { joint: j.name.clone(), lower, upper });
        }
        // (Huge limits, such as the `-1e16 1e16` some files write for "unlimited", are kept as
        // written; only a range too wide to measure is refused.)
        if !(upper - lower).is_finite() && lower.is_finite() {
            return Err(ModelError::InvalidLimits { joint: j.name.clone(), lower, upper });
        }
        let velocity = if j.limit.velocity > 0.0 { j.limit.velocity } else { f64::INFINITY };
        let mimic = match &j.mimic {
            None => None,
            Some(m) => {
                let mult = m.multiplier.unwrap_or(1.0);
                let off = m.offset.unwrap_or(0.0);
                if !mult.is_finite() || !off.is_finite() {
                    return Err(ModelError::NonFinite { joint: j.name.clone(), field: "mimic multiplier or offset" });
                }
                if let Some(&x) = [mult, off].iter().find(|x| x.abs() > MAX_COORDINATE) {
                    return Err(ModelError::OutOfRange {
                        joint: j.name.clone(),
                        field: "mimic multiplier or offset",
                        value: x,
                    });
                }
                Some((m.joint.clone(), mult, off))
            }
        };
        raw.push(RawJoint {
            name: j.name.clone(),
            kind,
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            origin: pose_from_xyz_rpy(xyz, rpy),
            axis,
            lower,
            upper,
            velocity,
            mimic,
            is_virtual: false,
        });
    }
    Ok(raw)
}
