//! The errors of building collision geometry, reading allowed-collision matrices and environment
//! files: each names the file, line, link, object or path at fault, and says how to fix it.

use std::path::{Path, PathBuf};

/// Everything that can go wrong while building a collision checker or reading its files.
///
/// Queries on a built checker never fail; only loading does.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CollisionError {
    /// A mesh file named by a link's (or an environment object's) geometry was not found in any
    /// of the places it may be. Fix: pass the folder that holds the package as a search path
    /// (`MeshLoader::search_path`), or set `ROS_PACKAGE_PATH`. The message ends with the fix in
    /// the command line's and the scenario file's terms (`--mesh-path`, `mesh_path`).
    #[error("{}", mesh_not_found(.owner, .uri, .tried))]
    MeshNotFound {
        /// The link or object whose geometry names the mesh (e.g. `link 'panda_link3'`).
        owner: String,
        /// The file name as written in the URDF or environment file.
        uri: String,
        /// Every path that was tried, in order.
        tried: Vec<PathBuf>,
    },
    /// A mesh file exists but could not be read or parsed (unknown format, malformed STL, OBJ or
    /// Collada). Fix: convert the mesh to STL, OBJ or Collada `.dae`.
    #[error("{owner}: cannot read mesh {}: {message}", path.display())]
    MeshRead {
        /// The link or object whose geometry names the mesh.
        owner: String,
        /// The resolved file.
        path: PathBuf,
        /// What the mesh reader said.
        message: String,
    },
    /// A mesh has no convex hull: it has fewer than three vertices that are not on one line (an
    /// empty or degenerate mesh). Fix: use a mesh with an area or a volume, or a primitive shape.
    #[error("{owner}: mesh {} has no convex hull ({message})", path.display())]
    MeshHull {
        /// The link or object whose geometry names the mesh.
        owner: String,
        /// The resolved file.
        path: PathBuf,
        /// Why the hull failed.
        message: String,
    },
    /// A primitive shape has a negative, zero or non-finite size, or a non-finite origin.
    #[error("{owner}: collision shape {index}: {message}")]
    InvalidShape {
        /// The link or object.
        owner: String,
        /// The index of the shape among the owner's collision shapes (0-based).
        index: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        error: std::io::Error,
    },
    /// An SRDF (or allowed-collision) file is not well-formed XML or lacks a required attribute.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Srdf {
        /// The file (or `<string>` for text not read from a file).
        path: PathBuf,
        /// The 1-based line.
        line: u32,
        /// The 1-based column.
        column: u32,
        /// What is wrong.
        message: String,
    },
    /// An SRDF names a link the robot does not have (only in strict mode: otherwise the entry is
    /// skipped with a warning, as MoveIt and Pinocchio skip it). Fix: check that the SRDF belongs
    /// to this URDF (the names must match exactly).
    #[error("{}:{line}:{column}: the robot '{robot}' has no link '{link}'", path.display())]
    SrdfUnknownLink {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the element.
        line: u32,
        /// The 1-based column of the element.
        column: u32,
        /// The unknown link name.
        link: String,
        /// The robot's name.
        robot: String,
    },
    /// An environment file is not valid TOML or does not follow the documented format (the
    /// message carries the line and column).
    #[error("{}: {message}", path.display())]
    Environment {
        /// The file (or `<string>`).
        path: PathBuf,
        /// What is wrong, with its position.
        message: String,
    },
    /// Two environment objects share a name, or an object has the name of a robot link.
    #[error("environment object name '{0}' is used twice (object names must be unique and differ from link names)")]
    DuplicateObject(String),
    /// An allowed-collision matrix names something that is neither a link of the robot nor an
    /// environment object of the checker.
    #[error("the allowed-collision matrix names '{0}', which is neither a link of the robot nor an environment object")]
    UnknownName(String),
    /// A configuration or option is not usable (wrong length, not finite, a bad option value).
    #[error("{0}")]
    Invalid(String),
    /// An error of the kinematic model.
    #[error(transparent)]
    Model(#[from] ikseed_kinematics::ModelError),
}

fn mesh_not_found(owner: &str, uri: &str, tried: &[PathBuf]) -> String {
    let tried = if tried.is_empty() {
        ": no search path applies".to_string()
    } else {
        format!("; tried {}", tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))
    };
    let scenario = "or `mesh_path = [\"DIR\"]` in the scenario's [robot] table";
    let fix = if let Some(rest) = uri.strip_prefix("package://") {
        let package = rest.split_once('/').map_or(rest, |(p, _)| p);
        format!("give the folder that holds package '{package}' with --mesh-path DIR, {scenario}")
    } else if Path::new(uri.strip_prefix("file://").unwrap_or(uri)).is_absolute() {
        "the path is absolute: correct it in the file that names it".to_string()
    } else {
        format!("give the folder it is relative to with --mesh-path DIR, {scenario}")
    };
    format!("{owner}: mesh '{uri}' not found{tried} ({fix})")
}
