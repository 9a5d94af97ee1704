//! The errors of building collision geometry, reading allowed-collision matrices and environment
//! files: each names the file, line, link, object or path at fault, and says how to fix it.

use std::path::PathBuf;

/// Everything that can go wrong while building a collision checker or reading its files.
///
/// Queries on a built checker never fail; only loading does.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CollisionError {
    /// A mesh file named by a link's (or an environment object's) geometry was not found in any
    /// of the places it may be. Fix: pass the folder that holds the package as a search path
    /// (`MeshLoader::search_path`), or set `ROS_PACKAGE_PATH`.
    #[error("{owner}: mesh '{uri}' not found; tried {}", display_paths(.tried))]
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
    /// An SRDF names a link the robot does not have. Fix: check that the SRDF belongs to this
    /// URDF (the names must match exactly).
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

fn display_paths(paths: &[PathBuf]) -> String {
    if paths.is_empty() {
        return "nothing (no search path applies; add one with MeshLoader::search_path or ROS_PACKAGE_PATH)".into();
    }
    paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
}
