//! The robot model: links, joints and joint variables loaded from a URDF, immutable and `Sync`.
//!
//! A model is a tree of links joined by joints. Its *variables* are the degrees of freedom a
//! configuration vector `q` holds: one per revolute, continuous or prismatic joint that is not a
//! mimic, two translations and a rotation per planar joint, six per floating joint, and the
//! degrees of freedom of an optional virtual mobile base. Fixed joints are folded into constant
//! transforms; a mimic joint follows `multiplier * source + offset`.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use glam::{DAffine3, DMat3, DVec3};

use crate::error::ModelError;
use crate::geometry::{Geometry, Shape};
use crate::math::{is_identity, pose_from_xyz_rpy};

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
        let mut warnings = Warnings { strict: options.strict, list: Vec::new() };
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
        let explicit_zero = explicit_zero_limits(urdf, &robot);
        build(&robot, options, &explicit_zero, warnings)
    }

    /// Builds a model from an already parsed `urdf-rs` robot.
    ///
    /// Without the text it cannot tell a revolute or prismatic joint whose `<limit>` is all zeros
    /// from one without `<limit>` (urdf-rs reads both as zeros), so it refuses both
    /// ([`ModelError::MissingLimit`]); [`Model::from_urdf_str`] loads the first with a warning.
    pub fn from_urdf_robot(robot: &urdf_rs::Robot, options: &LoadOptions) -> Result<Model, ModelError> {
        build(robot, options, &HashSet::new(), Warnings { strict: options.strict, list: Vec::new() })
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

/// FNV-1a, 64 bit.
struct Fnv(u64);
impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.bytes(&(s.len() as u64).to_le_bytes());
        self.bytes(s.as_bytes());
    }
}

/// Where a URDF that does not parse has a number that is not one: `joint 'j': <limit>: lower =
/// "abc" is not a number (line 12)`. The URDF reader's own message names neither the element nor
/// the joint or link; this finds the first numeric attribute (by the URDF schema) that does not
/// read as the numbers it needs. `None` when there is none (the error is elsewhere).
fn bad_number(urdf: &str) -> Option<String> {
    let doc = roxmltree::Document::parse(urdf).ok()?;
    // (element, attribute, how many numbers).
    const NUMERIC: &[(&str, &str, usize)] = &[
        ("origin", "xyz", 3),
        ("origin", "rpy", 3),
        ("axis", "xyz", 3),
        ("limit", "lower", 1),
        ("limit", "upper", 1),
        ("limit", "effort", 1),
        ("limit", "velocity", 1),
        ("mimic", "multiplier", 1),
        ("mimic", "offset", 1),
        ("dynamics", "damping", 1),
        ("dynamics", "friction", 1),
        ("box", "size", 3),
        ("cylinder", "radius", 1),
        ("cylinder", "length", 1),
        ("capsule", "radius", 1),
        ("capsule", "length", 1),
        ("sphere", "radius", 1),
        ("mesh", "scale", 3),
        ("mass", "value", 1),
    ];
    for node in doc.descendants().filter(|n| n.is_element()) {
        let tag = node.tag_name().name();
        for &(element, attribute, count) in NUMERIC {
            if tag != element {
                continue;
            }
            let Some(value) = node.attribute(attribute) else { continue };
            let numbers: Vec<&str> = value.split_whitespace().collect();
            if numbers.len() == count && numbers.iter().all(|x| x.parse::<f64>().is_ok()) {
                continue;
            }
            let owner = node
                .ancestors()
                .find(|a| matches!(a.tag_name().name(), "joint" | "link"))
                .map(|a| format!("{} '{}': ", a.tag_name().name(), a.attribute("name").unwrap_or("?")))
                .unwrap_or_default();
            let line = doc.text_pos_at(node.range().start).row;
            let want = if count == 1 { "a number".to_string() } else { format!("{count} numbers") };
            return Some(format!("{owner}<{element}> {attribute}=\"{value}\" is not {want} (line {line})"));
        }
    }
    None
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

/// A joint before the tree is built: URDF data or a virtual-base DOF.
struct RawJoint {
    name: String,
    kind: JointKind,
    parent: String,
    child: String,
    origin: DAffine3,
    axis: DVec3,
    lower: f64,
    upper: f64,
    velocity: f64,
    mimic: Option<(String, f64, f64)>,
    is_virtual: bool,
}

fn add_link(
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

/// The warnings of one load, each with the place it concerns (0 for links, `1 + index` for the
/// joint of that index), or the first of them as an error in strict mode.
struct Warnings {
    strict: bool,
    list: Vec<(usize, String)>,
}

impl Warnings {
    /// In strict mode `error`; otherwise `warning` is kept and loading goes on.
    fn tolerate(&mut self, place: usize, error: ModelError, warning: String) -> Result<(), ModelError> {
        if self.strict {
            return Err(error);
        }
        self.list.push((place, warning));
        Ok(())
    }

    /// The warnings in file order (links' first, then joints').
    fn into_sorted(mut self) -> Vec<String> {
        self.list.sort_by_key(|(place, _)| *place);
        self.list.into_iter().map(|(_, w)| w).collect()
    }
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
fn explicit_zero_limits(urdf: &str, robot: &urdf_rs::Robot) -> HashSet<String> {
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

fn single_dof(kind: JointKind) -> bool {
    matches!(kind, JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic)
}

fn build(
    robot: &urdf_rs::Robot,
    options: &LoadOptions,
    explicit_zero_limits: &HashSet<String>,
    mut warnings: Warnings,
) -> Result<Model, ModelError> {
    if robot.links.is_empty() {
        return Err(ModelError::NoLinks);
    }
    // Links.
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

    // Joints from the URDF.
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

    // Virtual base.
    if let Some(vb) = &options.virtual_base {
        let urdf_root = find_root(&links, &link_index, &raw)?;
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
        add_link(&vb.world_link, Vec::new(), &mut links, &mut link_index)
            .map_err(|_| ModelError::VirtualBase(format!("the URDF already has a link named '{}'", vb.world_link)))?;
        let mut parent = vb.world_link.clone();
        for (i, (dof, kind, axis, limit)) in dofs.iter().enumerate() {
            let child = if i + 1 == dofs.len() {
                root_name.clone()
            } else {
                let name = format!("{}_{}_link", vb.prefix, dof);
                add_link(&name, Vec::new(), &mut links, &mut link_index)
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
    }

    // Joints: names, parents, children.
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

    // Root and reachability (cycles).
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

    // Variables, in breadth-first joint order (a deterministic, tree-shaped order).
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

    // Effective limits: intersect each source with what its mimics allow.
    for j in &joints {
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

    // Kinematic nodes, in breadth-first order so that parents precede children.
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
    model.fingerprint = compute_fingerprint(&model);
    Ok(model)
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

fn compute_fingerprint(model: &Model) -> u64 {
    let mut h = Fnv::new();
    h.str("ikseed-kinematics-model-v1");
    for v in &model.variables {
        h.str(&v.name);
        h.f64(v.lower);
        h.f64(v.upper);
    }
    for n in &model.nodes {
        h.bytes(&n.parent.map_or(u32::MAX, |p| p).to_le_bytes());
        for x in n.origin.to_cols_array() {
            h.f64(x);
        }
        let (tag, axis) = match n.motion {
            Motion::Fixed => (0u8, DVec3::ZERO),
            Motion::Rot(a) => (1, a.vector()),
            Motion::Trans(a) => (2, a.vector()),
        };
        h.bytes(&[tag]);
        h.f64(axis.x);
        h.f64(axis.y);
        h.f64(axis.z);
        h.bytes(&n.coord.var.to_le_bytes());
        h.f64(n.coord.scale);
        h.f64(n.coord.offset);
        match n.link {
            Some(l) => h.str(&model.links[l.index()].name),
            None => h.str(""),
        }
    }
    h.0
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
