//! Mesh files: resolving `package://`, `file://` and relative paths, reading STL, OBJ and Collada
//! through `mesh-loader`, and turning each mesh into a convex hull, cached per file and scale.

use std::collections::{HashMap, HashSet, VecDeque};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use glam::DVec3;
use parry3d_f64::shape::ConvexPolyhedron;

use crate::error::CollisionError;
use crate::hull::Hull;

/// Finds and loads mesh files and keeps their convex hulls, so that a mesh used by several links
/// (or by the robot and the environment) is read and hulled once.
///
/// Where a mesh name is looked for, in order:
/// - `package://PKG/REST`, as ROS finds a package: for every search path `ROOT` in order (the
///   ones added with [`MeshLoader::search_path`] first, then the entries of `ROS_PACKAGE_PATH`),
///   `ROOT/PKG/REST`; `ROOT/REST` when `ROOT` itself is named `PKG`; and `DIR/REST` for every
///   package folder `DIR` in `ROOT` or below it, at most [`PACKAGE_SEARCH_DEPTH`] levels down,
///   whose `package.xml` says `<name>PKG</name>` (ROS 2 packages often live in folders named
///   otherwise, `src/my_robot` holding `my_robot_description`). Then `ANCESTOR/REST` for the
///   nearest ancestor folder of the URDF (or environment file) that is named `PKG` or whose
///   `package.xml` names `PKG` — the usual layout of a package that holds both its URDF and its
///   meshes.
///
///   The search below a root goes breadth first, folders in name order, skipping hidden folders
///   and those holding a `CATKIN_IGNORE`, `COLCON_IGNORE` or `AMENT_IGNORE` file, and does not
///   look inside a package (ROS packages do not nest). A folder reached twice (through a
///   symbolic link) is searched once, and at most [`PACKAGE_SEARCH_FOLDERS`] folders are looked
///   at per root. Each root is searched once per loader (and its clones), when a mesh is not
///   found before it.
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
    /// The support-map hulls of the polyhedra in `cache`, shared by every shape that uses one.
    hulls: HashMap<(PathBuf, [u64; 3]), Arc<Hull>>,
    points: HashMap<PathBuf, Arc<Vec<DVec3>>>,
    files_read: usize,
    packages: Arc<Mutex<PackageIndex>>,
}

/// How many folder levels below a search path are searched for a `package.xml` that names a
/// `package://` package (the search path itself is level 0): a workspace's `src/repo/package`.
pub const PACKAGE_SEARCH_DEPTH: usize = 3;

/// At most this many folders are looked at below one search path in the `package.xml` search.
pub const PACKAGE_SEARCH_FOLDERS: usize = 10_000;

/// What the `package.xml` search found, kept for the loader's life.
#[derive(Debug, Default)]
struct PackageIndex {
    /// Per search path: every package folder below it and its name, in search order.
    roots: HashMap<PathBuf, Arc<Vec<(String, PathBuf)>>>,
    /// Per folder: the name its `package.xml` gives, if it has one.
    names: HashMap<PathBuf, Option<String>>,
}

impl PackageIndex {
    fn package_name(&mut self, dir: &Path) -> Option<String> {
        if let Some(name) = self.names.get(dir) {
            return name.clone();
        }
        let name = read_package_name(&dir.join("package.xml"));
        self.names.insert(dir.to_path_buf(), name.clone());
        name
    }

    fn packages_below(&mut self, root: &Path) -> Arc<Vec<(String, PathBuf)>> {
        if let Some(found) = self.roots.get(root) {
            return found.clone();
        }
        let mut found = Vec::new();
        let mut seen: HashSet<PathBuf> = HashSet::new();
        let mut queue: VecDeque<(PathBuf, usize)> = VecDeque::from([(root.to_path_buf(), 0)]);
        let mut looked_at = 0;
        while let Some((dir, depth)) = queue.pop_front() {
            let Ok(real) = dir.canonicalize() else { continue };
            if !real.is_dir() || !seen.insert(real) {
                continue;
            }
            looked_at += 1;
            if looked_at > PACKAGE_SEARCH_FOLDERS {
                break;
            }
            if ["CATKIN_IGNORE", "COLCON_IGNORE", "AMENT_IGNORE"].iter().any(|f| dir.join(f).exists()) {
                continue;
            }
            if let Some(name) = self.package_name(&dir) {
                found.push((name, dir));
                continue;
            }
            if depth == PACKAGE_SEARCH_DEPTH {
                continue;
            }
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            let mut children: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .map(|e| e.path())
                .filter(|p| p.is_dir())
                .collect();
            children.sort();
            queue.extend(children.into_iter().map(|c| (c, depth + 1)));
        }
        let found = Arc::new(found);
        self.roots.insert(root.to_path_buf(), found.clone());
        found
    }
}

/// The `<name>` of a ROS `package.xml`, or `None` when the file is missing or not one.
fn read_package_name(path: &Path) -> Option<String> {
    if !path.is_file() {
        return None;
    }
    let text = ikseed_fs::read_text(path).ok()?;
    ikseed_fs::xml::check_depth(&text, ikseed_fs::xml::MAX_XML_DEPTH).ok()?;
    let doc = roxmltree::Document::parse(&text).ok()?;
    let root = doc.root_element();
    if root.tag_name().name() != "package" {
        return None;
    }
    let name = root.children().find(|n| n.is_element() && n.tag_name().name() == "name")?;
    let name = name.text()?.trim();
    (!name.is_empty()).then(|| name.to_string())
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
    /// documentation), each once. `base_dir` is the folder of the file that names the mesh.
    /// Listing them all searches every root for `package.xml` files (once per loader).
    pub fn candidates(&self, uri: &str, base_dir: Option<&Path>) -> Vec<PathBuf> {
        let mut out = Vec::new();
        self.each_candidate(uri, base_dir, &mut |p| {
            if !out.contains(&p) {
                out.push(p);
            }
            false
        });
        out
    }

    /// Calls `stop` with each candidate in order until it returns true; the `package.xml`
    /// search of a root runs only when the candidates before it are all refused.
    fn each_candidate(&self, uri: &str, base_dir: Option<&Path>, stop: &mut dyn FnMut(PathBuf) -> bool) {
        if let Some(rest) = uri.strip_prefix("package://") {
            let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
            let index = || self.packages.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            for root in self.roots() {
                if stop(root.join(pkg).join(rel)) {
                    return;
                }
                if root.file_name() == Some(OsStr::new(pkg)) && stop(root.join(rel)) {
                    return;
                }
                let below = index().packages_below(root);
                for (_, dir) in below.iter().filter(|(name, _)| name == pkg) {
                    if stop(dir.join(rel)) {
                        return;
                    }
                }
            }
            if let Some(dir) = base_dir {
                let named = |a: &Path| {
                    a.file_name() == Some(OsStr::new(pkg)) || index().package_name(a).as_deref() == Some(pkg)
                };
                if let Some(anc) = dir.ancestors().find(|a| !a.as_os_str().is_empty() && named(a))
                    && stop(anc.join(rel))
                {
                    return;
                }
                // The same through the real path, when the URDF was reached through a symbolic
                // link (a package linked into a workspace).
                if let Ok(real) = std::fs::canonicalize(dir)
                    && real != dir
                    && let Some(anc) = real.ancestors().find(|a| !a.as_os_str().is_empty() && named(a))
                {
                    stop(anc.join(rel));
                }
            }
            return;
        }
        let path = uri.strip_prefix("file://").unwrap_or(uri);
        let path = Path::new(path);
        if path.is_absolute() {
            stop(path.to_path_buf());
            return;
        }
        if let Some(dir) = base_dir
            && stop(dir.join(path))
        {
            return;
        }
        for root in self.roots() {
            if stop(root.join(path)) {
                return;
            }
        }
    }

    /// Resolves a mesh name to an existing file (the first candidate that is a file), or the
    /// error listing every path tried.
    pub fn resolve(&self, owner: &str, uri: &str, base_dir: Option<&Path>) -> Result<PathBuf, CollisionError> {
        let mut tried: Vec<PathBuf> = Vec::new();
        let mut found = None;
        self.each_candidate(uri, base_dir, &mut |p| {
            if p.is_file() {
                found = Some(p);
                return true;
            }
            if !tried.contains(&p) {
                tried.push(p);
            }
            false
        });
        match found {
            Some(p) => Ok(p),
            None => Err(CollisionError::MeshNotFound { owner: owner.to_string(), uri: uri.to_string(), tried }),
        }
    }

    /// The cache key of a resolved mesh file and a scale.
    fn key(path: &Path, scale: DVec3) -> (PathBuf, [u64; 3]) {
        let key_path = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        (key_path, [scale.x.to_bits(), scale.y.to_bits(), scale.z.to_bits()])
    }

    /// Reads and hulls, in parallel on the current rayon pool, the meshes of `requests` (`(uri,
    /// scale, base_dir)` each) that are not cached yet, so that the [`hull`](Self::hull) calls
    /// that follow find them cached: the same hulls as computing them one by one (each is a
    /// function of its file and scale alone). A mesh that cannot be found, read or hulled is
    /// skipped here; its own `hull` call reports it with its owner.
    pub fn prefetch_hulls<'a>(&mut self, requests: impl IntoIterator<Item = (&'a str, DVec3, Option<&'a Path>)>) {
        use rayon::prelude::*;
        let mut todo: Vec<(PathBuf, (PathBuf, [u64; 3]), DVec3)> = Vec::new();
        for (uri, scale, base_dir) in requests {
            // Scales that `CollisionShape::compile` refuses are left to it.
            let max = crate::shape::MAX_SIZE;
            if !scale.is_finite() || scale.cmpeq(DVec3::ZERO).any() || scale.abs().max_element() > max {
                continue;
            }
            let Ok(path) = self.resolve("", uri, base_dir) else { continue };
            let key = Self::key(&path, scale);
            if !self.cache.contains_key(&key) && !todo.iter().any(|t| t.1 == key) {
                todo.push((path, key, scale));
            }
        }
        if todo.len() < 2 {
            return;
        }
        // Each file read once (whatever its scales), then each hull made, both in parallel.
        let mut paths: Vec<(&PathBuf, &PathBuf)> = Vec::new();
        for (path, key, _) in &todo {
            if !self.points.contains_key(&key.0) && !paths.iter().any(|(k, _)| **k == key.0) {
                paths.push((&key.0, path));
            }
        }
        let read: Vec<Option<Arc<Vec<DVec3>>>> =
            paths.par_iter().map(|(_, path)| read_mesh_points(path).ok().map(Arc::new)).collect();
        for ((key, _), points) in paths.iter().zip(read) {
            if let Some(points) = points {
                self.files_read += 1;
                self.points.insert((*key).clone(), points);
            }
        }
        let known = &self.points;
        let done: Vec<Option<(Arc<ConvexPolyhedron>, Arc<Hull>)>> = todo
            .par_iter()
            .map(|(_, key, scale)| {
                let scaled: Vec<DVec3> = known.get(&key.0)?.iter().map(|p| *p * *scale).collect();
                let poly = Arc::new(convex_hull(&scaled).ok()?);
                let hull = Arc::new(Hull::new(poly.clone()));
                Some((poly, hull))
            })
            .collect();
        for ((_, key, _), d) in todo.into_iter().zip(done) {
            if let Some((poly, hull)) = d {
                self.hulls.insert(key.clone(), hull);
                self.cache.insert(key, poly);
            }
        }
    }

    /// The support-map hull ([`Hull`]) of [`hull`](Self::hull)'s polyhedron, shared by every
    /// shape that uses the same file and scale.
    pub(crate) fn climbing_hull(
        &mut self,
        owner: &str,
        uri: &str,
        scale: DVec3,
        base_dir: Option<&Path>,
    ) -> Result<Arc<Hull>, CollisionError> {
        let poly = self.hull(owner, uri, scale, base_dir)?;
        let path = self.resolve(owner, uri, base_dir)?;
        let key = Self::key(&path, scale);
        Ok(self.hulls.entry(key).or_insert_with(|| Arc::new(Hull::new(poly))).clone())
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
        let key = Self::key(&path, scale);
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

    /// The triangles of a mesh, scaled per axis (a negative scale mirrors the mesh, and the
    /// triangles are turned to keep facing out), for drawing: read from the file each time.
    /// `owner` names the link or object in errors.
    pub fn triangles(
        &self,
        owner: &str,
        uri: &str,
        scale: DVec3,
        base_dir: Option<&Path>,
    ) -> Result<(Vec<DVec3>, Vec<[u32; 3]>), CollisionError> {
        let path = self.resolve(owner, uri, base_dir)?;
        let (points, mut triangles) = read_mesh(&path).map_err(|message| CollisionError::MeshRead {
            owner: owner.to_string(),
            path: path.clone(),
            message,
        })?;
        if scale.x * scale.y * scale.z < 0.0 {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        Ok((points.iter().map(|p| *p * scale).collect(), triangles))
    }
}

/// The distinct vertices of all meshes of a mesh file (STL, OBJ or Collada, detected from the
/// extension and contents), in the file's units after Collada unit and node transforms, first
/// occurrences in file order.
pub fn read_mesh_points(path: &Path) -> Result<Vec<DVec3>, String> {
    read_mesh(path).map(|(points, _)| points)
}

/// All meshes of a mesh file as one: their distinct vertices (as [`read_mesh_points`] gives
/// them; equal ones welded) and their triangles, as indices into those vertices. A triangle that names a missing vertex is an
/// error.
pub fn read_mesh(path: &Path) -> Result<(Vec<DVec3>, Vec<[u32; 3]>), String> {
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
    // Equal vertices are welded into one, first occurrences in file order: an STL file repeats
    // each vertex for every triangle that uses it, and a hull or a drawing needs it once.
    let mut points = Vec::new();
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut triangles = Vec::new();
    for m in &scene.meshes {
        let mut remap = Vec::with_capacity(m.vertices.len());
        for v in &m.vertices {
            let p = DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            let next = u32::try_from(points.len()).map_err(|_| "more than 2^32 vertices".to_string())?;
            let i = *index.entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).or_insert(next);
            if i == next {
                points.push(p);
            }
            remap.push(i);
        }
        for f in &m.faces {
            if let Some(&bad) = f.iter().find(|&&i| i as usize >= m.vertices.len()) {
                return Err(format!("a face names vertex {bad} of a mesh of {} vertices", m.vertices.len()));
            }
            triangles.push(f.map(|i| remap[i as usize]));
        }
    }
    if let Some(bad) = points.iter().find(|p| !p.is_finite()) {
        return Err(format!("the mesh has a non-finite vertex {bad}"));
    }
    Ok((points, triangles))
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
