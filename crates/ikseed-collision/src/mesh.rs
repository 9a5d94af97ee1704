//! Mesh files: resolving `package://`, `file://` and relative paths, reading STL, OBJ and Collada
//! through `mesh-loader`, and turning each mesh into a convex hull, cached per file and scale.

use std::collections::HashMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::DVec3;
use parry3d_f64::shape::ConvexPolyhedron;

use crate::error::CollisionError;

/// Finds and loads mesh files and keeps their convex hulls, so that a mesh used by several links
/// (or by the robot and the environment) is read and hulled once.
///
/// Where a mesh name is looked for, in order:
/// - `package://PKG/REST`: `ROOT/PKG/REST` and, when `ROOT` itself is named `PKG`, `ROOT/REST`,
///   for every search path `ROOT` (the ones added with [`MeshLoader::search_path`] first, then
///   the entries of `ROS_PACKAGE_PATH`); then `ANCESTOR/REST` for the nearest ancestor folder of
///   the URDF (or environment file) that is named `PKG` — the usual layout of a package that
///   holds both its URDF and its meshes. Like ROS, a package is found by its folder name.
/// - `file:///ABS/PATH`: that path (a relative `file://` path is resolved like a plain one).
/// - an absolute path: itself.
/// - a relative path: from the folder of the URDF or environment file, then from every search
///   path.
///
/// Collada files keep their `<unit>` and node transforms (their `up_axis` is ignored, as RViz and
/// MoveIt ignore it). All meshes of a file form one hull.
#[derive(Debug, Clone, Default)]
pub struct MeshLoader {
    search_paths: Vec<PathBuf>,
    ros_roots: Vec<PathBuf>,
    cache: HashMap<(PathBuf, [u64; 3]), Arc<ConvexPolyhedron>>,
    points: HashMap<PathBuf, Arc<Vec<DVec3>>>,
    files_read: usize,
}

impl MeshLoader {
    /// A loader with no search path of its own that also looks in the folders of the
    /// `ROS_PACKAGE_PATH` environment variable (read now, once).
    pub fn new() -> Self {
        let mut loader = Self::without_ros_package_path();
        if let Some(v) = std::env::var_os("ROS_PACKAGE_PATH") {
            loader.set_ros_package_path(&v);
        }
        loader
    }

    /// A loader that ignores `ROS_PACKAGE_PATH`: only its own search paths apply.
    pub fn without_ros_package_path() -> Self {
        MeshLoader::default()
    }

    /// Adds a folder to look in for `package://` and relative mesh names (builder form).
    pub fn search_path(mut self, path: impl Into<PathBuf>) -> Self {
        self.add_search_path(path);
        self
    }

    /// Adds a folder to look in for `package://` and relative mesh names.
    pub fn add_search_path(&mut self, path: impl Into<PathBuf>) {
        self.search_paths.push(path.into());
    }

    /// Replaces the `ROS_PACKAGE_PATH` folders with the entries of `value` (separated as the
    /// platform separates `PATH`, `:` on Unix).
    pub fn set_ros_package_path(&mut self, value: &OsStr) {
        self.ros_roots = std::env::split_paths(value).filter(|p| !p.as_os_str().is_empty()).collect();
    }

    /// The folders searched, in order: the added search paths, then the `ROS_PACKAGE_PATH` ones.
    pub fn roots(&self) -> impl Iterator<Item = &Path> + '_ {
        self.search_paths.iter().chain(&self.ros_roots).map(PathBuf::as_path)
    }

    /// How many mesh files were read so far (a file is read once, whatever its scales).
    pub fn files_read(&self) -> usize {
        self.files_read
    }

    /// How many convex hulls were computed so far (one per file and scale).
    pub fn hulls_computed(&self) -> usize {
        self.cache.len()
    }

    /// The candidate paths for a mesh name, in the order they are tried (see the type's
    /// documentation). `base_dir` is the folder of the file that names the mesh.
    pub fn candidates(&self, uri: &str, base_dir: Option<&Path>) -> Vec<PathBuf> {
        let mut out = Vec::new();
        if let Some(rest) = uri.strip_prefix("package://") {
            let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
            for root in self.roots() {
                out.push(root.join(pkg).join(rel));
                if root.file_name() == Some(OsStr::new(pkg)) {
                    out.push(root.join(rel));
                }
            }
            if let Some(anc) = base_dir.and_then(|d| d.ancestors().find(|a| a.file_name() == Some(OsStr::new(pkg)))) {
                out.push(anc.join(rel));
            }
            return out;
        }
        let path = uri.strip_prefix("file://").unwrap_or(uri);
        let path = Path::new(path);
        if path.is_absolute() {
            out.push(path.to_path_buf());
            return out;
        }
        if let Some(dir) = base_dir {
            out.push(dir.join(path));
        }
        for root in self.roots() {
            out.push(root.join(path));
        }
        out
    }

    /// Resolves a mesh name to an existing file (the first candidate that is a file), or the
    /// error listing every path tried.
    pub fn resolve(&self, owner: &str, uri: &str, base_dir: Option<&Path>) -> Result<PathBuf, CollisionError> {
        let tried = self.candidates(uri, base_dir);
        match tried.iter().find(|p| p.is_file()) {
            Some(p) => Ok(p.clone()),
            None => Err(CollisionError::MeshNotFound { owner: owner.to_string(), uri: uri.to_string(), tried }),
        }
    }

    /// The convex hull of a mesh, scaled per axis, from the cache or by reading the file.
    /// `owner` names the link or object in errors (e.g. `link 'panda_link3'`).
    pub fn hull(
        &mut self,
        owner: &str,
        uri: &str,
        scale: DVec3,
        base_dir: Option<&Path>,
    ) -> Result<Arc<ConvexPolyhedron>, CollisionError> {
        let path = self.resolve(owner, uri, base_dir)?;
        let key_path = path.canonicalize().unwrap_or_else(|_| path.clone());
        let key = (key_path, [scale.x.to_bits(), scale.y.to_bits(), scale.z.to_bits()]);
        if let Some(h) = self.cache.get(&key) {
            return Ok(h.clone());
        }
        let points = match self.points.get(&key.0) {
            Some(p) => p.clone(),
            None => {
                let p = read_mesh_points(&path).map_err(|message| CollisionError::MeshRead {
                    owner: owner.to_string(),
                    path: path.clone(),
                    message,
                })?;
                self.files_read += 1;
                let p = Arc::new(p);
                self.points.insert(key.0.clone(), p.clone());
                p
            }
        };
        let scaled: Vec<DVec3> = points.iter().map(|p| *p * scale).collect();
        let hull = convex_hull(&scaled).map_err(|message| CollisionError::MeshHull {
            owner: owner.to_string(),
            path: path.clone(),
            message,
        })?;
        let hull = Arc::new(hull);
        self.cache.insert(key, hull.clone());
        Ok(hull)
    }
}

/// All vertices of all meshes of a mesh file (STL, OBJ or Collada, detected from the extension
/// and contents), in the file's units after Collada unit and node transforms.
pub fn read_mesh_points(path: &Path) -> Result<Vec<DVec3>, String> {
    let bytes = ikseed_fs::read_bytes(path).map_err(|e| e.to_string())?;
    // Collada is XML, and its parser recurses: refuse deep nesting before it sees the file.
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'<') {
        ikseed_fs::xml::check_depth(&String::from_utf8_lossy(&bytes), ikseed_fs::xml::MAX_XML_DEPTH)
            .map_err(|e| e.to_string())?;
    }
    let loader = mesh_loader::Loader::default();
    let scene = loader.load_from_slice(&bytes, path).map_err(|e| {
        // mesh-loader 0.1 leaves a format placeholder in this message; it names no more than
        // the path, which the error around it already gives.
        let m = e.to_string().replace(" {path:?}", "");
        if m.contains("unsupported or unrecognized file type") {
            format!("{m} (STL, OBJ and Collada .dae are read)")
        } else {
            m
        }
    })?;
    let points: Vec<DVec3> = scene
        .meshes
        .iter()
        .flat_map(|m| m.vertices.iter())
        .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
        .collect();
    if let Some(bad) = points.iter().find(|p| !p.is_finite()) {
        return Err(format!("the mesh has a non-finite vertex {bad}"));
    }
    Ok(points)
}

/// The convex hull of a point cloud as a parry polyhedron, or why there is none. A flat cloud
/// gives a flat polyhedron (a convex polygon, which collides as such); a cloud on a line or with
/// fewer than three points has no hull.
pub fn convex_hull(points: &[DVec3]) -> Result<ConvexPolyhedron, String> {
    if points.len() < 3 {
        return Err(format!("{} vertices; a hull needs at least 3 that are not on one line", points.len()));
    }
    // parry's hull reports degenerate input as an error; the guard keeps a panic deep inside
    // it (seen on pathological inputs in older versions) from escaping as one.
    let hull = std::panic::catch_unwind(|| parry3d_f64::transformation::try_convex_hull(points))
        .map_err(|_| "the convex hull computation failed on degenerate input".to_string())?
        .map_err(|e| format!("{e:?}: the vertices are on one line or degenerate"))?;
    let (vertices, faces) = hull;
    if vertices.len() < 3 {
        return Err("the vertices are on one line or degenerate".into());
    }
    ConvexPolyhedron::from_convex_mesh(vertices, &faces)
        .ok_or_else(|| "the vertices are degenerate (their hull is not a closed polyhedron)".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_candidates_follow_the_documented_order() {
        let mut l = MeshLoader::without_ros_package_path().search_path("/a");
        l.set_ros_package_path(OsStr::new("/ros1:/ros2/pkg"));
        let c = l.candidates("package://pkg/meshes/x.stl", Some(Path::new("/w/pkg/urdf")));
        let want: Vec<PathBuf> = [
            "/a/pkg/meshes/x.stl",
            "/ros1/pkg/meshes/x.stl",
            "/ros2/pkg/pkg/meshes/x.stl",
            "/ros2/pkg/meshes/x.stl",
            "/w/pkg/meshes/x.stl",
        ]
        .iter()
        .map(PathBuf::from)
        .collect();
        assert_eq!(c, want);
        let c = l.candidates("m/x.obj", Some(Path::new("/u")));
        assert_eq!(c, ["/u/m/x.obj", "/a/m/x.obj", "/ros1/m/x.obj", "/ros2/pkg/m/x.obj"].map(PathBuf::from));
        assert_eq!(l.candidates("file:///abs/x.dae", None), [PathBuf::from("/abs/x.dae")]);
        assert_eq!(l.candidates("/abs/y.dae", Some(Path::new("/u"))), [PathBuf::from("/abs/y.dae")]);
    }

    #[test]
    fn hull_of_a_cube_and_of_degenerate_clouds() {
        let cube: Vec<DVec3> =
            (0..8).map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64)).collect();
        let mut with_inner = cube.clone();
        with_inner.push(DVec3::splat(0.5));
        let h = convex_hull(&with_inner).unwrap();
        assert_eq!(h.points().len(), 8);
        let line: Vec<DVec3> = (0..6).map(|i| DVec3::new(i as f64, 2.0 * i as f64, 0.0)).collect();
        assert!(convex_hull(&line).is_err());
        assert!(convex_hull(&cube[..2]).is_err());
        assert_eq!(convex_hull(&cube[..3]).unwrap().points().len(), 3, "a triangle");
        // A flat cloud is a polygon: its hull keeps the outline.
        let square = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.5, 0.5, 0.0)];
        assert_eq!(convex_hull(&square).unwrap().points().len(), 4);
    }
}
