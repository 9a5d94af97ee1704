//! The errors of this crate: arm descriptions, map building and map reading, each naming the
//! file, the arm, the field, the joint or link, or the section of the map file at fault.

use std::path::PathBuf;

/// An arm description that cannot be read or does not fit the robot.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ArmError {
    /// The error happened in this arms file.
    #[error("{}: {error}", path.display())]
    InFile {
        /// The arms TOML file.
        path: PathBuf,
        /// What went wrong in it.
        error: Box<ArmError>,
    },
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(std::io::Error),
    /// The TOML is malformed or a field has the wrong type (the message names the line, column
    /// and key).
    #[error("malformed arms TOML: {0}")]
    Toml(String),
    /// The file has no `[[arm]]` table.
    #[error("the file describes no arm (expected at least one [[arm]] table)")]
    NoArms,
    /// Two arms share a name.
    #[error("two arms are named '{0}'")]
    DuplicateArm(String),
    /// The file's `robot` is not the URDF the arms are used with.
    #[error("the arms are described for the robot {}, but the robot given is {}", described.display(), given.display())]
    OtherRobot {
        /// The URDF the arms file names.
        described: PathBuf,
        /// The URDF it was used with.
        given: PathBuf,
    },
    /// The file's `robot` names a URDF that cannot be read (a path typed wrong, or an arms file
    /// copied without its robot).
    #[error(
        "robot = \"{}\": cannot read {}: {error} (fix the path, relative to the arms file, or remove the key)",
        written.display(), described.display()
    )]
    MissingRobot {
        /// The path as written.
        written: PathBuf,
        /// The path resolved against the arms file's folder.
        described: PathBuf,
        /// Why it cannot be read.
        error: std::io::Error,
    },
    /// No arm has the requested name.
    #[error("no arm is named '{name}' (the arms are: {known})")]
    UnknownArm {
        /// The requested name.
        name: String,
        /// The names there are, comma-separated.
        known: String,
    },
    /// A field names a link the robot does not have.
    #[error("arm '{arm}': field '{field}': the robot has no link '{link}'")]
    UnknownLink {
        /// The arm.
        arm: String,
        /// The field.
        field: &'static str,
        /// The link name.
        link: String,
    },
    /// A field names a joint the robot does not have.
    #[error("arm '{arm}': field '{field}': the robot has no joint '{joint}'")]
    UnknownJoint {
        /// The arm.
        arm: String,
        /// The field.
        field: &'static str,
        /// The joint name.
        joint: String,
    },
    /// A field's value does not fit the robot (the message says why).
    #[error("arm '{arm}': field '{field}': {message}")]
    Field {
        /// The arm.
        arm: String,
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

impl ArmError {
    /// Wraps this error with the path of the arms file it came from.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        ArmError::InFile { path: path.into(), error: Box::new(self) }
    }

    /// The error without its file context.
    pub fn root(&self) -> &ArmError {
        match self {
            ArmError::InFile { error, .. } => error.root(),
            e => e,
        }
    }
}

/// A map that cannot be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// A build option is out of range (the message names it).
    #[error("invalid build option '{option}': {message}")]
    Option {
        /// The option.
        option: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The grid has more samples than a map can index.
    #[error("the grid has {samples} samples; a map holds at most 2^40 (use a coarser step)")]
    TooManySamples {
        /// The product of the grid counts (saturated).
        samples: u128,
    },
    /// A wrist centre lies too far from the arm base for the cell keys (more than 2^20 cells away).
    #[error("a wrist centre lies at {distance:.3e} m from the arm base: too far for the cell size")]
    OutOfRange {
        /// The largest coordinate (m).
        distance: f64,
    },
    /// A cell holds more samples or bytes than the format's 32-bit fields allow.
    #[error("cell ({x}, {y}, {z}) holds too much for one block ({what}); use a smaller cell size")]
    CellTooLarge {
        /// Cell x index.
        x: i32,
        /// Cell y index.
        y: i32,
        /// Cell z index.
        z: i32,
        /// What overflows.
        what: &'static str,
    },
    /// Writing the file failed.
    #[error("cannot write {}: {error}", path.display())]
    Io {
        /// The map file being written.
        path: PathBuf,
        /// The IO error (in the message, so not a separate `source`).
        error: std::io::Error,
    },
}

/// The section of a map file an error is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    /// The fixed and variable-length header.
    Header,
    /// The cell directory.
    Directory,
    /// A cell block.
    Block,
}

impl std::fmt::Display for Section {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Section::Header => "header",
            Section::Directory => "cell directory",
            Section::Block => "cell block",
        })
    }
}

/// A map file that cannot be opened or read, or a map that does not fit the robot.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// The error happened in this map file.
    #[error("{}: {error}", path.display())]
    InFile {
        /// The map file.
        path: PathBuf,
        /// What went wrong in it.
        error: Box<MapError>,
    },
    /// The file could not be opened or mapped.
    #[error("cannot read the map: {0}")]
    Io(std::io::Error),
    /// The file does not start with the map magic: it is not an ikseed reachability map.
    #[error("not an ikseed reachability map (bad magic)")]
    BadMagic,
    /// The file was written in a format version this reader does not know.
    #[error("map format version {found} is not supported (this reader reads version {supported})")]
    UnsupportedVersion {
        /// The file's version.
        found: u32,
        /// The version this reader reads.
        supported: u32,
    },
    /// The file ends before a section does (a truncated or partly written file).
    #[error("the file is truncated: the {section} needs {needed} bytes, the file has {len}")]
    Truncated {
        /// The section cut short.
        section: Section,
        /// The bytes the section needs (its end offset).
        needed: u64,
        /// The file's length.
        len: u64,
    },
    /// A checksum does not match: the file is damaged.
    #[error("the {section} checksum does not match{}: the file is damaged", cell_suffix(*cell))]
    Checksum {
        /// The section.
        section: Section,
        /// The cell's (x, y, z) index, for a block.
        cell: Option<[i32; 3]>,
    },
    /// A field holds an impossible value (the message names it).
    #[error("the {section} is invalid{}: {message}", cell_suffix(*cell))]
    Invalid {
        /// The section.
        section: Section,
        /// The cell's (x, y, z) index, for a block.
        cell: Option<[i32; 3]>,
        /// What is wrong.
        message: String,
    },
    /// The map was built for another robot (or another version of its URDF).
    #[error(
        "the map was built for an arm of robot '{map_robot}' whose joints from the arm base to the hand have fingerprint {map:016x}; the given arm of '{model_robot}' has {model:016x} (the URDF changed along the arm: build the map again)"
    )]
    WrongRobot {
        /// The fingerprint in the map.
        map: u64,
        /// The model's fingerprint.
        model: u64,
        /// The robot name in the map.
        map_robot: String,
        /// The model's robot name.
        model_robot: String,
    },
    /// The map was built for another arm or with other kinematics than the given arm.
    #[error("the map does not fit arm '{arm}': {message}")]
    WrongArm {
        /// The arm.
        arm: String,
        /// What differs.
        message: String,
    },
}

fn cell_suffix(cell: Option<[i32; 3]>) -> String {
    match cell {
        Some([x, y, z]) => format!(" for cell ({x}, {y}, {z})"),
        None => String::new(),
    }
}

impl MapError {
    /// Wraps this error with the path of the map file.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        MapError::InFile { path: path.into(), error: Box::new(self) }
    }

    /// The error without its file context.
    pub fn root(&self) -> &MapError {
        match self {
            MapError::InFile { error, .. } => error.root(),
            e => e,
        }
    }
}
