//! Arm descriptions: which links and joints of a robot form one arm, read from an arms TOML file
//! (such as `data/robots/seednoid/arms.toml`) and resolved against a [`Model`].
//!
//! An arm is described by configuration, not by code: its arm-base link (the frame of the map),
//! its lower-arm link (the last link before the spherical wrist), the wrist-centre, hand and
//! grasp links, the non-wrist joints the map samples, and the wrist joints, some of them held at
//! fixed values so that three free joints form a spherical wrist.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::{Chain, JointId, JointKind, LinkId, Model, SphericalWrist, VarId, VarKind};
use serde::{Deserialize, Serialize};

use crate::completion::{Completion, CompletionKind};
use crate::error::ArmError;

/// The largest number of joints of a full arm state (sampled plus wrist joints).
pub const MAX_STATE: usize = 16;

/// Tolerance for the wrist-centre link's origin to coincide with the spherical wrist's centre (m).
const CENTRE_TOL: f64 = 1e-9;

/// One arm as written in an arms TOML file: names only, not yet checked against a robot.
///
/// The TOML form (one `[[arm]]` table of an arms file):
///
/// ```toml
/// [[arm]]
/// name = "right"
/// base_link = "body_link"
/// lower_arm_link = "r_elbow_link"
/// wrist_center_link = "r_wrist_center"
/// hand_link = "r_hand_link"
/// grasp_link = "r_eef_grasp_link"
/// arm_joints = ["r_shoulder_p_joint", "r_shoulder_r_joint", "r_shoulder_y_joint", "r_elbow_joint"]
/// wrist_joints = ["r_wrist_y_joint", "r_wrist_p_joint", "r_wrist_r_joint", "r_hand_y_joint"]
/// held_wrist_joints = { r_wrist_p_joint = 0.0 }
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmDescription {
    /// The arm's identifier ("right", "left").
    pub name: String,
    /// The arm-base link: the map stores wrist centres and hand poses in this link's frame.
    pub base_link: String,
    /// The last link before the spherical wrist (the paper's lower-arm link). Empty (left out)
    /// for a pose-map arm, whose map samples every joint up to the hand link.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub lower_arm_link: String,
    /// The link whose origin is the spherical-wrist centre; checked against the wrist's axes.
    /// Empty (left out) for a pose-map arm.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub wrist_center_link: String,
    /// The frame hand poses refer to: the child of the last wrist joint.
    pub hand_link: String,
    /// An optional grasp (TCP) frame fixed to the hand link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp_link: Option<String>,
    /// The joints the map samples, in chain order: for a spherical-wrist arm the non-wrist
    /// joints, from the arm-base link to the lower-arm link; for a pose-map arm every joint from
    /// the arm-base link to the hand link.
    pub arm_joints: Vec<String>,
    /// All wrist joints in chain order, from the lower-arm link to the hand link (none for a
    /// pose-map arm).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrist_joints: Vec<String>,
    /// Wrist joints held at a fixed value (rad); the remaining three form the spherical wrist.
    #[serde(default)]
    pub held_wrist_joints: BTreeMap<String, f64>,
    /// How a map sample is completed to a full arm state ([`CompletionKind`]:
    /// `"spherical-wrist"`, the default, left out of [`ArmDescription::to_toml`], or
    /// `"pose-map"`).
    #[serde(default, skip_serializing_if = "CompletionKind::is_default")]
    pub completion: CompletionKind,
    /// The arm's rest pose: the value of each named joint (rad or m) when the arm has no target
    /// (an idle arm), for the joints nothing else sets. Not part of the map: maps do not depend
    /// on it ([`ArmDescription::to_toml`] leaves it out).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub rest: BTreeMap<String, f64>,
}

/// The `[trunk] lifter` of an arms file: a parallelogram lifter's two actuated joints (their
/// mimics follow by the URDF) and its base and top links.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LifterSpec {
    /// The ankle joint.
    pub ankle: String,
    /// The knee joint.
    pub knee: String,
    /// The lifter's base link.
    pub base_link: String,
    /// The lifter's top link.
    pub top_link: String,
}

/// The `[trunk] virtual_base` of an arms file: the robot's mobile-base joints by role.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualBaseJoints {
    /// Translation along world x.
    pub x: Option<String>,
    /// Translation along world y.
    pub y: Option<String>,
    /// Translation along world z.
    pub z: Option<String>,
    /// Rotation about world z.
    pub theta: Option<String>,
}

/// The `[trunk]` table of an arms file: what sits between the base and the arms.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrunkSpec {
    /// A parallelogram lifter (the Seednoid's), for scenarios' `lifter = "height-only"`.
    pub lifter: Option<LifterSpec>,
    /// The waist joints, in chain order (documentation for tools such as `ikseed robot inspect`).
    #[serde(default)]
    pub waist: Vec<String>,
    /// The mobile-base joints by role (documentation; a scenario's `[robot] virtual_base` adds
    /// them to a URDF that has none).
    pub virtual_base: Option<VirtualBaseJoints>,
}

/// An arms TOML file, its one owner: the robot's URDF (relative to the file), its arms, its
/// trunk and the rest pose of joints nothing else sets. Unknown keys anywhere are errors that
/// name them, as in scenario files.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmsFile {
    /// The file the description was read from, if any.
    pub path: Option<PathBuf>,
    /// The robot's URDF, resolved against the file's directory when read from a file.
    pub robot: Option<PathBuf>,
    /// The arms, in file order.
    pub arms: Vec<ArmDescription>,
    /// The `[trunk]` table.
    pub trunk: TrunkSpec,
    /// The `[rest]` table: rest values of joints outside the arms (a head, a torso, a gripper).
    pub rest: BTreeMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArmsFile {
    robot: Option<String>,
    #[serde(default)]
    arm: Vec<ArmDescription>,
    #[serde(default)]
    trunk: TrunkSpec,
    #[serde(default)]
    rest: BTreeMap<String, f64>,
}

impl ArmsFile {
    /// Every rest value of the file: the `[rest]` table and each arm's `rest`, by joint name.
    pub fn rest_values(&self) -> impl Iterator<Item = (&str, f64)> + '_ {
        self.rest.iter().chain(self.arms.iter().flat_map(|a| &a.rest)).map(|(j, x)| (j.as_str(), *x))
    }

    /// Reads an arms TOML file. Errors name the file, and the arm and field at fault.
    pub fn read(path: impl AsRef<Path>) -> Result<ArmsFile, ArmError> {
        let path = path.as_ref();
        let text = ikseed_fs::read_text(path).map_err(|e| ArmError::Io(e).in_file(path))?;
        let mut file = Self::parse(&text).map_err(|e| e.in_file(path))?;
        let dir = path.parent().unwrap_or(Path::new(""));
        file.robot = file.robot.map(|r| dir.join(r));
        file.path = Some(path.to_path_buf());
        Ok(file)
    }

    /// Parses arms TOML text; `robot` is kept as written (relative paths are not resolved).
    pub fn parse(text: &str) -> Result<ArmsFile, ArmError> {
        let raw: RawArmsFile = toml::from_str(text).map_err(|e| ArmError::Toml(e.to_string()))?;
        if raw.arm.is_empty() {
            return Err(ArmError::NoArms);
        }
        for (i, a) in raw.arm.iter().enumerate() {
            if raw.arm[..i].iter().any(|b| b.name == a.name) {
                return Err(ArmError::DuplicateArm(a.name.clone()));
            }
        }
        for (joint, x) in raw.rest.iter().chain(raw.arm.iter().flat_map(|a| &a.rest)) {
            if !x.is_finite() {
                return Err(ArmError::Toml(format!("rest: joint '{joint}' = {x} is not a finite value")));
            }
        }
        for (i, a) in raw.arm.iter().enumerate() {
            if let Some(j) = a
                .rest
                .keys()
                .find(|j| raw.rest.contains_key(*j) || raw.arm[..i].iter().any(|b| b.rest.contains_key(*j)))
            {
                return Err(ArmError::Toml(format!("rest: joint '{j}' is given two rest values (arm '{}')", a.name)));
            }
        }
        Ok(ArmsFile {
            path: None,
            robot: raw.robot.map(PathBuf::from),
            arms: raw.arm,
            trunk: raw.trunk,
            rest: raw.rest,
        })
    }

    /// Checks that these arms may be used with the robot at `urdf`: when the file names its
    /// robot, it must be `urdf` itself or have the same contents (a copy). An error names the
    /// arms file and both URDFs; a `robot` that names no readable file is an error too (never a
    /// check silently skipped). A file that names no robot fits any.
    pub fn check_robot(&self, urdf: &Path) -> Result<(), ArmError> {
        let Some(described) = &self.robot else { return Ok(()) };
        let in_file = |e: ArmError| match &self.path {
            Some(p) => e.in_file(p),
            None => e,
        };
        let ours = match std::fs::canonicalize(described).and_then(|p| ikseed_fs::open_regular(&p).map(|_| p)) {
            Ok(p) => p,
            Err(error) => {
                let dir = self.path.as_deref().and_then(Path::parent).unwrap_or(Path::new(""));
                let written = described.strip_prefix(dir).unwrap_or(described).to_path_buf();
                return Err(in_file(ArmError::MissingRobot { written, described: described.clone(), error }));
            }
        };
        let same = std::fs::canonicalize(urdf).is_ok_and(|given| given == ours)
            || matches!((ikseed_fs::read_bytes(&ours), ikseed_fs::read_bytes(urdf)), (Ok(a), Ok(b)) if a == b);
        if same {
            return Ok(());
        }
        Err(in_file(ArmError::OtherRobot { described: described.clone(), given: urdf.to_path_buf() }))
    }

    /// The arm with this name, or an error listing the names there are.
    pub fn arm(&self, name: &str) -> Result<&ArmDescription, ArmError> {
        self.arms.iter().find(|a| a.name == name).ok_or_else(|| {
            let known = self.arms.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ");
            let e = ArmError::UnknownArm { name: name.to_string(), known };
            match &self.path {
                Some(p) => e.in_file(p),
                None => e,
            }
        })
    }
}

impl ArmDescription {
    /// The description as a TOML `[[arm]]` table (the form the map header embeds).
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct One<'a> {
            arm: [&'a ArmDescription; 1],
        }
        // The rest pose is not part of what a map is built from.
        let mut plain = self.clone();
        plain.rest.clear();
        toml::to_string(&One { arm: [&plain] }).expect("an arm description serialises to TOML")
    }

    /// Parses the TOML of a single `[[arm]]` table, as written by [`ArmDescription::to_toml`].
    pub fn from_toml(text: &str) -> Result<ArmDescription, ArmError> {
        let file = ArmsFile::parse(text)?;
        match <[ArmDescription; 1]>::try_from(file.arms) {
            Ok([a]) => Ok(a),
            Err(v) => Err(ArmError::Field {
                arm: String::new(),
                field: "arm",
                message: format!("expected exactly one [[arm]] table, found {}", v.len()),
            }),
        }
    }
}

/// The fingerprint of what an arm's map depends on: every joint from the arm-base link to the
/// arm's last link (its name, type, origin, axis, limits and mimic), FNV-1a over their exact
/// values. What lies above the arm base (a virtual base, its origin, the trunk, the other arm)
/// does not change it, so a map built from the plain URDF serves a scenario that adds a base.
fn arm_fingerprint(model: &Model, base: LinkId, tip: LinkId) -> u64 {
    let mut bytes = Vec::new();
    for j in model.joints_between(base, tip).unwrap_or_default() {
        let joint = model.joint(j);
        let mimic =
            joint.mimic.map(|m| (model.joint(m.source).name.clone(), m.multiplier.to_bits(), m.offset.to_bits()));
        bytes.extend(
            format!(
                "{}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?};",
                joint.name,
                joint.kind,
                joint.origin,
                joint.axis,
                joint.lower.to_bits(),
                joint.upper.to_bits(),
                mimic
            )
            .bytes(),
        );
    }
    ikseed_fs::fnv1a64(bytes)
}

/// How one sampled joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArmJointKind {
    /// A rotation (radians).
    Revolute,
    /// A translation (metres).
    Prismatic,
}

/// One sampled (non-wrist) joint of a resolved arm.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmJoint {
    /// The URDF joint name.
    pub name: String,
    /// The model variable.
    pub var: VarId,
    /// Rotation or translation.
    pub kind: ArmJointKind,
    /// The lower end of the sampled range: the joint's lower limit, or of one turn for a
    /// continuous joint and for a pose map's joint whose range is wider than a turn.
    pub lower: f64,
    /// The upper end of the sampled range.
    pub upper: f64,
    /// The joint frame in the previous sampled joint's child frame (in the arm-base frame for
    /// the first joint), with fixed joints folded in.
    pub pre: DAffine3,
    /// The unit axis in the joint frame.
    pub axis: DVec3,
}

/// An arm resolved against a model: every name checked, the spherical wrist built.
#[derive(Clone, Debug)]
pub struct Arm {
    description: ArmDescription,
    base_link: LinkId,
    lower_arm_link: LinkId,
    hand_link: LinkId,
    grasp_link: Option<LinkId>,
    joints: Vec<ArmJoint>,
    /// The lower-arm link in the last sampled joint's child frame.
    tail: DAffine3,
    completion: Completion,
    /// The eight (or however many) arm joints of a full arm state: sampled joints, then wrist
    /// joints, as model variables.
    state_vars: Vec<VarId>,
    /// Per wrist joint (in `wrist_joints` order): `Some(value)` if held, else the index of the
    /// free wrist joint (0..3).
    wrist_slots: Vec<WristSlot>,
    /// Limits of the three free wrist joints.
    wrist_limits: [(f64, f64); 3],
    hand_to_grasp: Option<DAffine3>,
    fingerprint: u64,
    robot: String,
}

/// What fills one wrist joint of a full arm state ([`Arm::wrist_slots`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WristSlot {
    /// A held joint, at this value.
    Held(f64),
    /// A free joint: this index of the spherical wrist's solution.
    Free(usize),
}

fn field_err(arm: &str, field: &'static str, message: String) -> ArmError {
    ArmError::Field { arm: arm.to_string(), field, message }
}

impl Arm {
    /// Resolves a description against a model. Errors name the arm, the field and the joint or
    /// link at fault: an unknown name, a sampled joint that is not an independent single-DOF
    /// joint on the path from the arm base to the lower arm (or out of chain order), a moving
    /// joint on that path that is not listed, wrist joints that do not form a spherical wrist,
    /// a held value outside its joint's limits, a wrist-centre link away from the wrist's
    /// centre, a grasp link that is not fixed to the hand.
    pub fn new(model: &Model, description: &ArmDescription) -> Result<Arm, ArmError> {
        let d = description;
        let arm = d.name.as_str();
        let link = |field: &'static str, name: &str| {
            model.link_id(name).map_err(|_| ArmError::UnknownLink {
                arm: arm.to_string(),
                field,
                link: name.to_string(),
            })
        };
        let joint = |field: &'static str, name: &str| {
            model.joint_id(name).map_err(|_| ArmError::UnknownJoint {
                arm: arm.to_string(),
                field,
                joint: name.to_string(),
            })
        };
        let pose_map = d.completion == CompletionKind::PoseMap;
        if pose_map {
            let given = [
                ("lower_arm_link", !d.lower_arm_link.is_empty()),
                ("wrist_center_link", !d.wrist_center_link.is_empty()),
                ("wrist_joints", !d.wrist_joints.is_empty()),
                ("held_wrist_joints", !d.held_wrist_joints.is_empty()),
            ];
            if let Some((field, _)) = given.iter().find(|(_, g)| *g) {
                return Err(field_err(
                    arm,
                    field,
                    "a pose-map arm has no wrist: its map samples every joint up to hand_link (leave it out)".into(),
                ));
            }
        } else {
            for (field, name) in [("lower_arm_link", &d.lower_arm_link), ("wrist_center_link", &d.wrist_center_link)] {
                if name.is_empty() {
                    return Err(field_err(
                        arm,
                        field,
                        "is missing: a spherical-wrist arm names it (an arm without a spherical wrist takes \
                         completion = \"pose-map\")"
                            .into(),
                    ));
                }
            }
        }
        let base_link = link("base_link", &d.base_link)?;
        let hand_link = link("hand_link", &d.hand_link)?;
        // A pose map samples every joint up to the hand: the hand is its lower-arm link.
        let lower_name = if pose_map { &d.hand_link } else { &d.lower_arm_link };
        let lower_arm_link = if pose_map { hand_link } else { link("lower_arm_link", &d.lower_arm_link)? };
        let wrist_center_link = if pose_map { hand_link } else { link("wrist_center_link", &d.wrist_center_link)? };
        let grasp_link = d.grasp_link.as_deref().map(|g| link("grasp_link", g)).transpose()?;
        let arm_ids = d.arm_joints.iter().map(|n| joint("arm_joints", n)).collect::<Result<Vec<_>, _>>()?;
        let wrist_ids = d.wrist_joints.iter().map(|n| joint("wrist_joints", n)).collect::<Result<Vec<_>, _>>()?;
        for name in d.held_wrist_joints.keys() {
            joint("held_wrist_joints", name)?;
            if !d.wrist_joints.contains(name) {
                return Err(field_err(arm, "held_wrist_joints", format!("'{name}' is not one of the wrist_joints")));
            }
        }
        if arm_ids.is_empty() || arm_ids.len() > crate::MAX_ARM_JOINTS {
            return Err(field_err(
                arm,
                "arm_joints",
                format!("lists {} joints; the map samples 1 to {}", arm_ids.len(), crate::MAX_ARM_JOINTS),
            ));
        }
        for (i, n) in d.arm_joints.iter().enumerate() {
            if d.arm_joints[..i].contains(n) {
                return Err(field_err(arm, "arm_joints", format!("'{n}' is listed twice")));
            }
        }
        if arm_ids.len() + wrist_ids.len() > MAX_STATE {
            return Err(field_err(
                arm,
                "wrist_joints",
                format!(
                    "an arm state of more than {MAX_STATE} joints ({} arm + {} wrist)",
                    arm_ids.len(),
                    wrist_ids.len()
                ),
            ));
        }
        for (i, n) in d.wrist_joints.iter().enumerate() {
            if d.wrist_joints[..i].contains(n) || d.arm_joints.contains(n) {
                return Err(field_err(arm, "wrist_joints", format!("'{n}' is listed twice")));
            }
        }

        // The sampled joints: the moving joints of the path base_link -> lower_arm_link.
        let path = model.joints_between(base_link, lower_arm_link).map_err(|_| {
            field_err(arm, "lower_arm_link", format!("'{}' is not below '{}'", lower_name, d.base_link))
        })?;
        let mut joints = Vec::with_capacity(arm_ids.len());
        let mut acc = DAffine3::IDENTITY;
        for jid in path {
            let j = model.joint(jid);
            if j.kind == JointKind::Fixed {
                acc *= j.origin;
                continue;
            }
            let Some(k) = arm_ids.iter().position(|&a| a == jid) else {
                return Err(field_err(
                    arm,
                    "arm_joints",
                    format!(
                        "the moving joint '{}' between '{}' and '{}' is not listed",
                        j.name, d.base_link, lower_name
                    ),
                ));
            };
            if k != joints.len() {
                return Err(field_err(arm, "arm_joints", format!("'{}' is out of chain order", j.name)));
            }
            let kind = match j.kind {
                JointKind::Revolute | JointKind::Continuous => ArmJointKind::Revolute,
                JointKind::Prismatic => ArmJointKind::Prismatic,
                _ => {
                    return Err(field_err(arm, "arm_joints", format!("'{}' is not a single-DOF joint", j.name)));
                }
            };
            if j.mimic.is_some() {
                return Err(field_err(
                    arm,
                    "arm_joints",
                    format!("'{}' is a mimic joint; the map samples independent joints only", j.name),
                ));
            }
            let var = j.variables[0];
            let v = model.variable(var);
            // A continuous joint is a circle: one turn, [-pi, pi], holds every pose it can take.
            // So does one turn of a pose map's joint whose range is wider (the UR's and xArm's
            // +-2 pi): its other turns repeat the same hand poses, and the completion's IK, with
            // the joint's own limits, may leave the turn.
            let (lower, upper) = match kind {
                ArmJointKind::Revolute if v.is_unbounded() => model.sampling_range(v),
                ArmJointKind::Revolute if pose_map && v.upper - v.lower > std::f64::consts::TAU => {
                    let mid = 0.5 * (v.lower + v.upper);
                    (mid - std::f64::consts::PI, mid + std::f64::consts::PI)
                }
                _ => (v.lower, v.upper),
            };
            if !(lower.is_finite() && upper.is_finite()) {
                return Err(field_err(
                    arm,
                    "arm_joints",
                    format!("'{}' has no finite limits; the map samples a bounded range (give it <limit>)", j.name),
                ));
            }
            debug_assert_eq!(v.kind == VarKind::Prismatic, kind == ArmJointKind::Prismatic);
            joints.push(ArmJoint { name: j.name.clone(), var, kind, lower, upper, pre: acc * j.origin, axis: j.axis });
            acc = DAffine3::IDENTITY;
        }
        if joints.len() != arm_ids.len() {
            let missing = &d.arm_joints[joints.len()];
            return Err(field_err(
                arm,
                "arm_joints",
                format!("'{missing}' is not between '{}' and '{}'", d.base_link, lower_name),
            ));
        }
        let tail = acc;

        let hand_to_grasp = match grasp_link {
            None => None,
            Some(g) => {
                let path = model.joints_between(hand_link, g).map_err(|_| {
                    field_err(arm, "grasp_link", format!("'{}' is not below '{}'", model.link(g).name, d.hand_link))
                })?;
                if let Some(&m) = path.iter().find(|&&j| model.joint(j).kind != JointKind::Fixed) {
                    return Err(field_err(
                        arm,
                        "grasp_link",
                        format!("joint '{}' between the hand and the grasp link is not fixed", model.joint(m).name),
                    ));
                }
                Some(path.iter().fold(DAffine3::IDENTITY, |acc, &j| acc * model.joint(j).origin))
            }
        };
        let (completion, wrist_slots, wrist_limits, state_vars) = if pose_map {
            let vars: Vec<VarId> = joints.iter().map(|j| j.var).collect();
            // The hand point the map indexes: the grasp frame's origin, where targets are given.
            let point = hand_to_grasp.map_or(DVec3::ZERO, |g| g.translation);
            let p = crate::completion::PoseMap::new(model, base_link, hand_link, &vars, point)
                .map_err(|e| field_err(arm, "arm_joints", e))?;
            (Completion::PoseMap(p), Vec::new(), [(0.0, 0.0); 3], vars)
        } else {
            // The wrist: three free joints, the others held.
            let free: Vec<JointId> = wrist_ids
                .iter()
                .zip(&d.wrist_joints)
                .filter(|(_, n)| !d.held_wrist_joints.contains_key(*n))
                .map(|(&j, _)| j)
                .collect();
            let free: [JointId; 3] = free.try_into().map_err(|v: Vec<JointId>| {
                field_err(
                    arm,
                    "wrist_joints",
                    format!("{} wrist joints are not held; a spherical wrist has exactly 3", v.len()),
                )
            })?;
            let mut held = Vec::new();
            let mut wrist_slots = Vec::new();
            for (&jid, name) in wrist_ids.iter().zip(&d.wrist_joints) {
                let j = model.joint(jid);
                if let Some(&value) = d.held_wrist_joints.get(name) {
                    if !value.is_finite() || value < j.lower - 1e-12 || value > j.upper + 1e-12 {
                        return Err(field_err(
                            arm,
                            "held_wrist_joints",
                            format!("{name} = {value} is outside the joint's limits [{}, {}]", j.lower, j.upper),
                        ));
                    }
                    if j.variables.len() != 1 {
                        return Err(field_err(arm, "held_wrist_joints", format!("'{name}' is not a single-DOF joint")));
                    }
                    held.push((jid, value));
                    wrist_slots.push(WristSlot::Held(value));
                } else {
                    let k = free.iter().position(|&f| f == jid).expect("free wrist joint");
                    wrist_slots.push(WristSlot::Free(k));
                }
            }
            let wrist = SphericalWrist::new(model, lower_arm_link, hand_link, free, &held)
                .map_err(|e| field_err(arm, "wrist_joints", e.to_string()))?;
            let wrist_limits = free.map(|j| {
                let v = model.variable(model.joint(j).variables[0]);
                (v.lower, v.upper)
            });
            let mut state_vars: Vec<VarId> = joints.iter().map(|j| j.var).collect();
            for &jid in &wrist_ids {
                state_vars.push(model.joint(jid).variables[0]);
            }

            // The wrist-centre link must sit on the wrist's centre.
            let mut q = model.zero_configuration();
            for (&v, slot) in state_vars[joints.len()..].iter().zip(&wrist_slots) {
                if let WristSlot::Held(x) = slot {
                    q[v.index()] = *x;
                }
            }
            if model.is_ancestor(lower_arm_link, wrist_center_link) {
                let c = Chain::new(model, lower_arm_link, wrist_center_link)
                    .map_err(|e| field_err(arm, "wrist_center_link", e.to_string()))?
                    .fk(&q)
                    .translation;
                let off = (c - wrist.center_in_lower_arm()).length();
                if off > CENTRE_TOL {
                    return Err(field_err(
                        arm,
                        "wrist_center_link",
                        format!("the origin of '{}' is {off:.3e} m from the wrist's centre", d.wrist_center_link),
                    ));
                }
            } else {
                return Err(field_err(
                    arm,
                    "wrist_center_link",
                    format!("'{}' is not below '{}'", d.wrist_center_link, d.lower_arm_link),
                ));
            }
            (Completion::SphericalWrist(wrist), wrist_slots, wrist_limits, state_vars)
        };
        Ok(Arm {
            description: d.clone(),
            base_link,
            lower_arm_link,
            hand_link,
            grasp_link,
            joints,
            tail,
            completion,
            state_vars,
            wrist_slots,
            wrist_limits,
            hand_to_grasp,
            fingerprint: arm_fingerprint(model, base_link, grasp_link.unwrap_or(hand_link)),
            robot: model.name().to_string(),
        })
    }

    /// The description this arm was resolved from.
    pub fn description(&self) -> &ArmDescription {
        &self.description
    }

    /// The arm's name.
    pub fn name(&self) -> &str {
        &self.description.name
    }

    /// The arm-base link (the frame of the map).
    pub fn base_link(&self) -> LinkId {
        self.base_link
    }

    /// The lower-arm link.
    pub fn lower_arm_link(&self) -> LinkId {
        self.lower_arm_link
    }

    /// The hand link.
    pub fn hand_link(&self) -> LinkId {
        self.hand_link
    }

    /// The grasp link, if the description names one.
    pub fn grasp_link(&self) -> Option<LinkId> {
        self.grasp_link
    }

    /// The sampled joints, in chain order.
    pub fn joints(&self) -> &[ArmJoint] {
        &self.joints
    }

    /// The lower-arm link's pose in the last sampled joint's child frame.
    pub fn tail(&self) -> DAffine3 {
        self.tail
    }

    /// The arm completion: what solves the joints the map does not sample.
    pub fn completion(&self) -> &Completion {
        &self.completion
    }

    /// The model variables of a full arm state: the sampled joints, then every wrist joint
    /// (held ones included), in the description's order.
    pub fn state_variables(&self) -> &[VarId] {
        &self.state_vars
    }

    /// The names of a full arm state's joints, in [`Arm::state_variables`] order.
    pub fn state_joint_names(&self) -> impl Iterator<Item = &str> + '_ {
        self.description.arm_joints.iter().chain(&self.description.wrist_joints).map(String::as_str)
    }

    /// The fixed transform from the hand link to the grasp link, if there is a grasp link.
    pub fn hand_to_grasp(&self) -> Option<DAffine3> {
        self.hand_to_grasp
    }

    /// The name of the robot (from its URDF) the arm was resolved against.
    pub fn robot_name(&self) -> &str {
        &self.robot
    }

    /// The fingerprint of the arm's kinematics: every joint from its base link to its last link
    /// (what its map depends on; the rest of the robot does not change it).
    pub fn model_fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// What fills each wrist joint of a state ([`Arm::state_variables`] after the sampled
    /// joints), in chain order.
    pub fn wrist_slots(&self) -> &[WristSlot] {
        &self.wrist_slots
    }

    pub(crate) fn wrist_limits(&self) -> &[(f64, f64); 3] {
        &self.wrist_limits
    }
}
