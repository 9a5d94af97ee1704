//! The errors of model loading and of the kinematic queries, each naming the file, joint or link.

use std::path::PathBuf;

/// Everything that can go wrong when loading a robot model or asking it a question.
///
/// Loading errors name the joint or link at fault; when the model came from a file,
/// [`ModelError::InFile`] wraps the error with the file's path.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The error happened while loading the named file. (Its message includes the inner
    /// error's, so it reports no separate `source`.)
    #[error("{}: {error}", path.display())]
    InFile {
        /// The URDF file.
        path: PathBuf,
        /// What went wrong in it.
        error: Box<ModelError>,
    },
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(std::io::Error),
    /// The XML is not a URDF `urdf-rs` can read (malformed XML, a missing required attribute,
    /// a number that does not parse).
    #[error("malformed URDF: {0}")]
    Parse(String),
    /// The URDF has no `<link>`.
    #[error("the robot has no links")]
    NoLinks,
    /// Two links share a name.
    #[error("duplicate link name '{0}'")]
    DuplicateLink(String),
    /// Two joints share a name.
    #[error("duplicate joint name '{0}'")]
    DuplicateJoint(String),
    /// A joint names a parent or child link that does not exist.
    #[error("joint '{joint}' names {role} link '{link}', which does not exist")]
    MissingLink {
        /// The joint.
        joint: String,
        /// "parent" or "child".
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints.
    #[error("link '{link}' is the child of two joints, '{first}' and '{second}'")]
    MultipleParents {
        /// The link.
        link: String,
        /// The first joint.
        first: String,
        /// The second joint.
        second: String,
    },
    /// More than one link has no parent joint.
    #[error("the robot has several root links ({0}); a URDF must be a single tree")]
    MultipleRoots(String),
    /// Every link has a parent: the joints form a cycle.
    #[error("the joints form a cycle through link '{0}'")]
    Cycle(String),
    /// A joint's `<mimic>` names a joint that does not exist. Only in strict mode
    /// ([`LoadOptions::strict`](crate::LoadOptions::strict)); otherwise the `<mimic>` is ignored
    /// with a warning.
    #[error("joint '{joint}' mimics joint '{source_joint}', which does not exist")]
    MimicUnknownJoint {
        /// The mimic joint.
        joint: String,
        /// The joint it names.
        source_joint: String,
    },
    /// Mimic joints mimic each other in a cycle.
    #[error("mimic joints form a cycle through joint '{0}'")]
    MimicCycle(String),
    /// A mimic names a joint that is fixed, planar or floating. Only in strict mode; otherwise
    /// the `<mimic>` is ignored with a warning.
    #[error("joint '{joint}' mimics '{source_joint}', which is not a revolute, continuous or prismatic joint")]
    MimicSourceNotSingleDof {
        /// The mimic joint.
        joint: String,
        /// The joint it names.
        source_joint: String,
    },
    /// A mimic joint is itself planar, floating or fixed (fixed: only in strict mode; otherwise
    /// its `<mimic>` is ignored with a warning).
    #[error("joint '{0}' has a <mimic> but is not a revolute, continuous or prismatic joint")]
    MimicNotSingleDof(String),
    /// A revolute or prismatic joint without a `<limit>` element (URDF requires one for them; a
    /// reader that filled in zeros would lock the joint at 0).
    #[error(
        "joint '{0}' is revolute or prismatic but has no <limit> (URDF requires one with lower, upper, effort and velocity; use type=\"continuous\" for a joint without limits)"
    )]
    MissingLimit(String),
    /// A revolute or prismatic joint whose written `<limit>` is all zeros (a CAD exporter's
    /// placeholder). Only in strict mode; otherwise the joint is loaded locked at 0, as written,
    /// with a warning.
    #[error(
        "joint '{0}' has <limit lower=\"0\" upper=\"0\" effort=\"0\" velocity=\"0\">, which locks it at 0 (give it its real limits, or type=\"continuous\")"
    )]
    ZeroLimit(String),
    /// A `<texture>` without a filename (urdfdom ignores it). Only in strict mode; otherwise it
    /// is ignored with a warning. The string names the owner: `link 'X'` or `material 'M'`.
    #[error("{0}: its <texture> has no filename")]
    TextureWithoutFilename(String),
    /// A joint limit is NaN or its lower bound exceeds its upper bound (after intersecting with
    /// the limits a mimic joint implies).
    #[error(
        "joint '{joint}' has invalid limits [{lower:?}, {upper:?}] (both finite with lower <= upper and a finite width, or both infinite for a continuous joint)"
    )]
    InvalidLimits {
        /// The joint.
        joint: String,
        /// The lower limit.
        lower: f64,
        /// The upper limit.
        upper: f64,
    },
    /// A moving joint's axis is zero or not finite.
    #[error("joint '{0}' has a zero or non-finite axis")]
    ZeroAxis(String),
    /// A number in a joint is beyond [`crate::model::MAX_COORDINATE`] in magnitude.
    #[error("joint '{joint}': {field} {value:e} is beyond 1e9 in magnitude (no robot is that large)")]
    OutOfRange {
        /// The joint.
        joint: String,
        /// Which field.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A number in a joint is not finite.
    #[error("joint '{joint}' has a non-finite {field}")]
    NonFinite {
        /// The joint.
        joint: String,
        /// Which field: "origin", "mimic multiplier", ...
        field: &'static str,
    },
    /// A load option asks for a virtual base that clashes with the URDF.
    #[error("cannot add the virtual base: {0}")]
    VirtualBase(String),
    /// A link name that the model does not have.
    #[error("unknown link '{0}'")]
    UnknownLink(String),
    /// A joint name that the model does not have.
    #[error("unknown joint '{0}'")]
    UnknownJoint(String),
    /// A name that is not one of the model's variables (actuated, non-mimic joints and virtual
    /// base degrees of freedom).
    #[error("'{0}' is not a variable of the model (fixed and mimic joints are not variables)")]
    UnknownVariable(String),
    /// A chain's tip is not below its base link.
    #[error("link '{tip}' is not below link '{base}'")]
    NotBelow {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A vector has the wrong number of entries.
    #[error("expected {expected} values, got {got}")]
    WrongLength {
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A sub-solver does not fit the mechanism it was asked to solve.
    #[error("{0}")]
    Mechanism(String),
}

impl ModelError {
    /// Wraps this error with the path of the file it came from.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        ModelError::InFile { path: path.into(), error: Box::new(self) }
    }

    /// The error without its file context.
    pub fn root(&self) -> &ModelError {
        match self {
            ModelError::InFile { error, .. } => error.root(),
            e => e,
        }
    }
}
