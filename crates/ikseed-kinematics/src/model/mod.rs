//! The robot model: links, joints and joint variables loaded from a URDF, immutable and `Sync`.
//!
//! A model is a tree of links joined by joints. Its *variables* are the degrees of freedom a
//! configuration vector `q` holds: one per revolute, continuous or prismatic joint that is not a
//! mimic, two translations and a rotation per planar joint, six per floating joint, and the
//! degrees of freedom of an optional virtual mobile base. Fixed joints are folded into constant
//! transforms; a mimic joint follows `multiplier * source + offset`.
//!
//! This module holds the public types and [`Model`]'s API; loading runs in named steps, each in
//! its own submodule: `urdf` (parsing the text, converting links and joints), `tree` (the
//! virtual base, the joints linked into a tree, its root and breadth-first order), `mimic`
//! (mimic joints resolved, and the limits they imply), `variables` (the configuration vector),
//! `nodes` (the compiled kinematic nodes), `fingerprint`, and `diagnostics` (warnings and
//! error-message helpers).

mod diagnostics;
mod fingerprint;
mod mimic;
mod nodes;
mod tree;
mod urdf;
mod variables;

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use glam::{DAffine3, DVec3};

use crate::error::ModelError;
use crate::geometry::Shape;

use diagnostics::Warnings;
pub(crate) use nodes::{Axis, Motion, Node, node_local};

/// Index of a link in a [`Model`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub(crate) u32);

/// Index of a joint in a [`Model`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointId(pub(crate) u32);

/// Index of a variable (an entry of the configuration vector) in a [`Model`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarId(pub(crate) u32);

macro_rules! impl_index {
    ($t:ty) => {
        impl $t {
            /// The index as a `usize`.
            #[inline]
            pub fn index(self) -> usize {
                self.0 as usize
            }
        }
    };
}
impl_index!(LinkId);
impl_index!(JointId);
impl_index!(VarId);

/// The kind of a joint, as in URDF.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// No motion.
    Fixed,
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis, within limits.
    Prismatic,
    /// Translation in the plane normal to the axis and rotation about it (three variables
    /// `<joint>/x`, `<joint>/y`, `<joint>/theta`).
    Planar,
    /// Free motion (six variables `<joint>/x`, `/y`, `/z`, `/roll`, `/pitch`, `/yaw`).
    Floating,
    /// Free rotation (three variables `<joint>/roll`, `/pitch`, `/yaw`; not standard URDF but
    /// accepted by `urdf-rs`).
    Spherical,
}

impl JointKind {
    /// The URDF `type` of the joint (`"revolute"`, `"fixed"`, ...).
    pub fn urdf_name(self) -> &'static str {
        match self {
            JointKind::Fixed => "fixed",
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Planar => "planar",
            JointKind::Floating => "floating",
            JointKind::Spherical => "spherical",
        }
    }
}

/// Whether a variable rotates or translates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarKind {
    /// Radians.
    Revolute,
    /// Metres.
    Prismatic,
}

/// A link of the model.
#[derive(Clone, Debug)]
pub struct Link {
    /// The URDF name.
    pub name: String,
    /// The joint whose child this link is; `None` for the root link.
    pub parent_joint: Option<JointId>,
    /// The parent link; `None` for the root link.
    pub parent: Option<LinkId>,
    /// The child links, in URDF order.
    pub children: Vec<LinkId>,
    /// The link's `<collision>` shapes, in the link frame.
    pub collisions: Vec<Shape>,
}

/// The largest magnitude of a joint's origin coordinates and of a mimic's multiplier and offset
/// (1e9 m, or a ratio): larger values are no robot, and their sums overflow.
pub const MAX_COORDINATE: f64 = 1e9;

/// A mimic relation: `value = multiplier * source + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mimic {
    /// The joint this one follows (after resolving chains of mimics, a joint that is not a mimic).
    pub source: JointId,
    /// The multiplier.
    pub multiplier: f64,
    /// The offset.
    pub offset: f64,
}

/// A joint of the model.
#[derive(Clone, Debug)]
pub struct Joint {
    /// The URDF name.
    pub name: String,
    /// The joint type.
    pub kind: JointKind,
    /// The parent link.
    pub parent: LinkId,
    /// The child link.
    pub child: LinkId,
    /// The URDF `<origin>`: the joint frame in the parent link frame.
    pub origin: DAffine3,
    /// The unit axis in the joint frame (for planar joints, the plane normal).
    pub axis: DVec3,
    /// Lower position limit as written (rad or m; `-inf` when unlimited).
    pub lower: f64,
    /// Upper position limit as written.
    pub upper: f64,
    /// Velocity limit (`inf` when not given).
    pub velocity: f64,
    /// The mimic relation, resolved to a non-mimic source joint.
    pub mimic: Option<Mimic>,
    /// The variables this joint owns (none for fixed and mimic joints).
    pub variables: Vec<VarId>,
    /// True for the joints of a virtual base added by [`LoadOptions::virtual_base`].
    pub is_virtual: bool,
}

/// A degree of freedom of the configuration vector.
#[derive(Clone, Debug)]
pub struct Variable {
    /// The name: the URDF joint name for single-DOF joints, `<joint>/<dof>` for planar, floating
    /// and spherical joints.
    pub name: String,
    /// The joint that owns the variable.
    pub joint: JointId,
    /// Radians or metres.
    pub kind: VarKind,
    /// The effective lower limit: the joint's, intersected with what its mimic joints allow.
    pub lower: f64,
    /// The effective upper limit.
    pub upper: f64,
    /// The velocity limit.
    pub velocity: f64,
}

impl Variable {
    /// True when the variable has no finite limits (a continuous joint or an unbounded DOF).
    pub fn is_unbounded(&self) -> bool {
        !self.lower.is_finite() || !self.upper.is_finite()
    }
}

/// A virtual mobile base: planar (and optionally vertical) motion added in front of the URDF's
/// root link, so that FK, Jacobians, IK and the GA treat the base like any other joint.
///
/// Each enabled degree of freedom becomes a joint `<prefix>_<dof>_joint` (prismatic along world
/// x, y, z; `theta` a continuous rotation about z) with an intermediate link
/// `<prefix>_<dof>_link`; the new root link is `world_link`.
#[derive(Clone, Debug, PartialEq)]
pub struct VirtualBase {
    /// Translation along x.
    pub x: bool,
    /// Translation along y.
    pub y: bool,
    /// Translation along z.
    pub z: bool,
    /// Rotation about z.
    pub theta: bool,
    /// The name of the new root link.
    pub world_link: String,
    /// The prefix of the joint and link names.
    pub prefix: String,
    /// The limit of the x and y translations, symmetric (m).
    pub planar_limit: f64,
    /// The limit of the z translation, symmetric (m).
    pub z_limit: f64,
    /// Where the URDF's root link sits in the world frame when every base joint is 0 (m): e.g.
    /// a humanoid rooted at its pelvis, 1.08 m above the floor, has `[0, 0, 1.08]`. It is the
    /// origin of the last base joint, so `theta` turns the robot about the vertical through it.
    pub origin: [f64; 3],
}

impl VirtualBase {
    /// x, y and theta: an omnidirectional base on the floor.
    pub fn planar() -> Self {
        VirtualBase {
            x: true,
            y: true,
            z: false,
            theta: true,
            world_link: "world".into(),
            prefix: "base".into(),
            planar_limit: 10.0,
            z_limit: 1.0,
            origin: [0.0; 3],
        }
    }

    /// x, y, z and theta.
    pub fn xyz_theta() -> Self {
        VirtualBase { z: true, ..Self::planar() }
    }
}

/// Options for loading a URDF.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// Add a virtual mobile base in front of the root link.
    pub virtual_base: Option<VirtualBase>,
    /// Refuse what the ecosystem's loaders tolerate instead of loading it with a warning
    /// ([`Model::warnings`]): with `strict`, every case listed there is an error naming the
    /// joint or link. Off by default, as urdfdom (and Pinocchio, KDL and MoveIt through it)
    /// loads such files.
    pub strict: bool,
}

/// An immutable robot model, shareable between threads.
///
/// ```
/// use ikseed_kinematics::{LoadOptions, Model};
/// let urdf = r#"<robot name="two">
///   <link name="base"/><link name="arm"/><link name="tool"/>
///   <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
///     <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
///   <joint name="fixed" type="fixed"><parent link="arm"/><child link="tool"/>
///     <origin xyz="0.5 0 0"/></joint>
/// </robot>"#;
/// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
/// assert_eq!(model.num_variables(), 1);
/// assert_eq!(model.variable_names().collect::<Vec<_>>(), ["j1"]);
/// # Ok::<(), ikseed_kinematics::ModelError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Model {
    name: String,
    source: Option<PathBuf>,
    links: Vec<Link>,
    joints: Vec<Joint>,
    variables: Vec<Variable>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    pub(crate) nodes: Vec<Node>,
    /// The node of each link.
    pub(crate) link_node: Vec<u32>,
    root: LinkId,
    link_index: HashMap<String, LinkId>,
    joint_index: HashMap<String, JointId>,
    var_index: HashMap<String, VarId>,
    fingerprint: u64,
    warnings: Vec<String>,
}

impl Model {
    /// Loads a URDF file. Errors name the file and the joint or link at fault.
    ///
    /// Relative mesh paths in `<collision>` elements are kept as written; [`Model::source`]
    /// tells the directory to resolve them from.
    pub fn from_urdf_file(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let text = ikseed_fs::read_text(path).map_err(|e| ModelError::Io(e).in_file(path))?;
        let mut model = Self::from_urdf_str(&text, options).map_err(|e| e.in_file(path))?;
        model.source = Some(path.to_path_buf());
        Ok(model)
    }

    /// Loads a URDF from a string.
    ///
    /// Elements nested deeper than [`ikseed_fs::xml::MAX_XML_DEPTH`] levels are refused before
    /// the XML parser (which recurses) sees them. What urdfdom tolerates is loaded with a warning
    /// (see [`Model::warnings`]), or refused with [`LoadOptions::strict`].
    pub fn from_urdf_str(urdf: &str, options: &LoadOptions) -> Result<Model, ModelError> {
        ikseed_fs::xml::check_depth(urdf, ikseed_fs::xml::MAX_XML_DEPTH)
            .map_err(|e| ModelError::Parse(e.to_string()))?;
        let mut warnings = Warnings::new(options.strict);
        let robot = urdf::parse(urdf, &mut warnings)?;
        let explicit_zero = urdf::explicit_zero_limits(urdf, &robot);
        build(&robot, options, &explicit_zero, warnings)
    }

    /// Builds a model from an already parsed `urdf-rs` robot.
    ///
    /// Without the text it cannot tell a revolute or prismatic joint whose `<limit>` is all zeros
    /// from one without `<limit>` (urdf-rs reads both as zeros), so it refuses both
    /// ([`ModelError::MissingLimit`]); [`Model::from_urdf_str`] loads the first with a warning.
    pub fn from_urdf_robot(robot: &urdf_rs::Robot, options: &LoadOptions) -> Result<Model, ModelError> {
        build(robot, options, &HashSet::new(), Warnings::new(options.strict))
    }

    /// What the loader tolerated, one sentence per element at fault naming it (links' first, then
    /// joints', each group in file order); empty for a clean URDF. Each is what urdfdom (the URDF
    /// reader of Pinocchio, KDL and MoveIt) loads too, and each is an error instead with
    /// [`LoadOptions::strict`]:
    /// - a `<mimic>` on a fixed joint: ignored (a fixed joint has nothing to drive);
    /// - a `<mimic>` of a joint that does not exist, or of one that is not revolute, continuous or
    ///   prismatic (a fixed one, typically): ignored, so the joint is a variable of its own, as
    ///   MoveIt makes it;
    /// - a revolute or prismatic joint whose `<limit>` is all zeros (lower, upper, effort and
    ///   velocity; CAD exporters write that placeholder): kept as written, locked at 0;
    /// - a `<texture>` without a filename (visual only): ignored (one warning for all of them).
    ///
    /// The model's file is not part of the text; [`Model::source`] names it.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The robot's name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The file the model was loaded from, if any.
    pub fn source(&self) -> Option<&Path> {
        self.source.as_deref()
    }

    /// All links, indexed by [`LinkId::index`].
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// All joints, indexed by [`JointId::index`].
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// All variables, indexed by [`VarId::index`]: the order of a configuration vector.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// The number of variables (the length of a configuration vector).
    pub fn num_variables(&self) -> usize {
        self.variables.len()
    }

    /// The variable names in configuration order.
    pub fn variable_names(&self) -> impl ExactSizeIterator<Item = &str> + '_ {
        self.variables.iter().map(|v| v.name.as_str())
    }

    /// The effective lower limits of all variables.
    pub fn lower_limits(&self) -> &[f64] {
        &self.lower
    }

    /// The effective upper limits of all variables.
    pub fn upper_limits(&self) -> &[f64] {
        &self.upper
    }

    /// The root link (the URDF's root, or the virtual base's world link).
    pub fn root(&self) -> LinkId {
        self.root
    }

    /// A link by name.
    pub fn link_id(&self, name: &str) -> Result<LinkId, ModelError> {
        self.link_index.get(name).copied().ok_or_else(|| ModelError::UnknownLink(name.to_string()))
    }

    /// A joint by name.
    pub fn joint_id(&self, name: &str) -> Result<JointId, ModelError> {
        self.joint_index.get(name).copied().ok_or_else(|| ModelError::UnknownJoint(name.to_string()))
    }

    /// A variable by name (a URDF joint name, or `<joint>/<dof>` for multi-DOF joints).
    pub fn variable_id(&self, name: &str) -> Result<VarId, ModelError> {
        self.var_index.get(name).copied().ok_or_else(|| ModelError::UnknownVariable(name.to_string()))
    }

    /// The link with this id.
    pub fn link(&self, id: LinkId) -> &Link {
        &self.links[id.index()]
    }

    /// The joint with this id.
    pub fn joint(&self, id: JointId) -> &Joint {
        &self.joints[id.index()]
    }

    /// The variable with this id.
    pub fn variable(&self, id: VarId) -> &Variable {
        &self.variables[id.index()]
    }

    /// The value of a joint (its angle or displacement, mimics applied) in configuration `q`,
    /// for single-DOF and mimic joints; `None` for fixed and multi-DOF joints.
    pub fn joint_value(&self, joint: JointId, q: &[f64]) -> Option<f64> {
        let j = self.joint(joint);
        if let Some(m) = j.mimic {
            let src = self.joint(m.source);
            return src.variables.first().map(|v| m.multiplier * q[v.index()] + m.offset);
        }
        match (j.kind, j.variables.as_slice()) {
            (JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic, [v]) => Some(q[v.index()]),
            _ => None,
        }
    }

    /// A 64-bit fingerprint of everything kinematic: variable names and limits, and every
    /// node's origin, axis and coupling. Two models with the same fingerprint have the same FK.
    /// It is stable across runs, platforms and thread counts (FNV-1a over little-endian bytes).
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// The configuration with every variable at zero.
    pub fn zero_configuration(&self) -> Vec<f64> {
        vec![0.0; self.num_variables()]
    }

    /// The configuration with every bounded variable at the middle of its range and every
    /// unbounded one at zero.
    pub fn mid_configuration(&self) -> Vec<f64> {
        self.variables.iter().map(|v| if v.is_unbounded() { 0.0 } else { 0.5 * (v.lower + v.upper) }).collect()
    }

    /// Maps numbers in [0, 1] to a configuration inside the limits (unbounded variables map to
    /// [-pi, pi] or [-1, 1] m): the way to draw uniform random configurations with any RNG.
    pub fn configuration_from_unit(&self, unit: &[f64], q: &mut [f64]) {
        for ((v, &u), out) in self.variables.iter().zip(unit).zip(q.iter_mut()) {
            let (lo, hi) = self.sampling_range(v);
            *out = lo + (hi - lo) * u;
        }
    }

    /// The range [`configuration_from_unit`](Self::configuration_from_unit) samples a variable
    /// from: its limits, or [-pi, pi] (revolute) or [-1, 1] m (prismatic) where it has none.
    pub fn sampling_range(&self, v: &Variable) -> (f64, f64) {
        let (dlo, dhi) = match v.kind {
            VarKind::Revolute => (-std::f64::consts::PI, std::f64::consts::PI),
            VarKind::Prismatic => (-1.0, 1.0),
        };
        (if v.lower.is_finite() { v.lower } else { dlo }, if v.upper.is_finite() { v.upper } else { dhi })
    }

    /// True when every variable of `q` is within its limits, allowing `slack`.
    pub fn within_limits(&self, q: &[f64], slack: f64) -> bool {
        q.len() == self.num_variables()
            && q.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(&x, (&lo, &hi))| x >= lo - slack && x <= hi + slack)
    }

    /// Clamps every variable of `q` into its limits.
    pub fn clamp_to_limits(&self, q: &mut [f64]) {
        for (x, (&lo, &hi)) in q.iter_mut().zip(self.lower.iter().zip(&self.upper)) {
            *x = x.clamp(lo, hi);
        }
    }

    /// Reads a configuration from `(name, value)` pairs, starting from `base`; every name must be
    /// a variable.
    pub fn configuration_from_named<'a>(
        &self,
        base: &[f64],
        named: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<Vec<f64>, ModelError> {
        self.check_len(base)?;
        let mut q = base.to_vec();
        for (name, value) in named {
            q[self.variable_id(name)?.index()] = value;
        }
        Ok(q)
    }

    /// An error unless `q` has one entry per variable.
    pub fn check_len(&self, q: &[f64]) -> Result<(), ModelError> {
        if q.len() == self.num_variables() {
            Ok(())
        } else {
            Err(ModelError::WrongLength { expected: self.num_variables(), got: q.len() })
        }
    }

    /// True when `ancestor` is `link` or lies on the path from the root to `link`.
    pub fn is_ancestor(&self, ancestor: LinkId, link: LinkId) -> bool {
        let mut l = Some(link);
        while let Some(id) = l {
            if id == ancestor {
                return true;
            }
            l = self.links[id.index()].parent;
        }
        false
    }

    /// The joints on the path from link `base` down to link `tip` (in order from base to tip), or
    /// an error if `tip` is not below `base`.
    pub fn joints_between(&self, base: LinkId, tip: LinkId) -> Result<Vec<JointId>, ModelError> {
        let mut out = Vec::new();
        let mut l = tip;
        while l != base {
            let link = &self.links[l.index()];
            match (link.parent_joint, link.parent) {
                (Some(j), Some(p)) => {
                    out.push(j);
                    l = p;
                }
                _ => {
                    return Err(ModelError::NotBelow {
                        base: self.links[base.index()].name.clone(),
                        tip: self.links[tip.index()].name.clone(),
                    });
                }
            }
        }
        out.reverse();
        Ok(out)
    }

    /// The variables that move link `tip` relative to link `base` (through its own joints or
    /// through mimics), in configuration order.
    pub fn variables_between(&self, base: LinkId, tip: LinkId) -> Result<Vec<VarId>, ModelError> {
        let mut vars: Vec<VarId> = Vec::new();
        for j in self.joints_between(base, tip)? {
            let joint = &self.joints[j.index()];
            if let Some(m) = joint.mimic {
                vars.extend(&self.joints[m.source.index()].variables);
            } else {
                vars.extend(&joint.variables);
            }
        }
        vars.sort();
        vars.dedup();
        Ok(vars)
    }
}

/// Builds the model of a parsed robot, step by step; each step's checks come in this order.
fn build(
    robot: &urdf_rs::Robot,
    options: &LoadOptions,
    explicit_zero_limits: &HashSet<String>,
    mut warnings: Warnings,
) -> Result<Model, ModelError> {
    if robot.links.is_empty() {
        return Err(ModelError::NoLinks);
    }
    let (mut links, mut link_index) = urdf::links(robot)?;
    let mut raw = urdf::joints(robot, explicit_zero_limits, &mut warnings)?;
    if let Some(vb) = &options.virtual_base {
        tree::add_virtual_base(vb, &mut links, &mut link_index, &mut raw)?;
    }
    let (mut joints, joint_index) = tree::connect(&raw, &mut links, &link_index)?;
    let (root, order) = tree::root_and_order(&links)?;
    mimic::resolve(&raw, &mut joints, &joint_index, &mut warnings)?;
    let (mut variables, var_index) = variables::assign(&order, &links, &mut joints)?;
    mimic::intersect_limits(&joints, &mut variables)?;
    let (nodes, link_node) = nodes::compile(&links, &joints, root, &order);

    let lower = variables.iter().map(|v| v.lower).collect();
    let upper = variables.iter().map(|v| v.upper).collect();
    let mut model = Model {
        name: robot.name.clone(),
        source: None,
        links,
        joints,
        variables,
        lower,
        upper,
        nodes,
        link_node,
        root,
        link_index,
        joint_index,
        var_index,
        fingerprint: 0,
        warnings: warnings.into_sorted(),
    };
    model.fingerprint = fingerprint::compute_fingerprint(&model);
    Ok(model)
}
