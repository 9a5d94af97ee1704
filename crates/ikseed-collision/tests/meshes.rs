//! Mesh collision shapes: a small cube written by the test in each format (ASCII and binary STL,
//! OBJ, Collada with a unit), found through relative, `package://` and `file://` names, hulled
//! once per file and scale; and the errors of missing, unreadable and flat meshes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ikseed_collision::{CollisionChecker, CollisionError, Environment, MeshLoader};
use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::{Geometry, LoadOptions, Model};

/// The 12 triangles of a cube of half-size `h` centred on the origin.
fn cube_triangles(h: f64) -> Vec<[[f64; 3]; 3]> {
    let v =
        |i: usize| [if i & 1 == 0 { -h } else { h }, if i & 2 == 0 { -h } else { h }, if i & 4 == 0 { -h } else { h }];
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    quads.iter().flat_map(|q| [[v(q[0]), v(q[1]), v(q[2])], [v(q[0]), v(q[2]), v(q[3])]]).collect()
}

fn write_ascii_stl(path: &Path, h: f64) {
    let mut s = String::from("solid cube\n");
    for t in cube_triangles(h) {
        s.push_str("facet normal 0 0 0\n outer loop\n");
        for p in t {
            s.push_str(&format!("  vertex {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str(" endloop\nendfacet\n");
    }
    s.push_str("endsolid cube\n");
    std::fs::write(path, s).unwrap();
}

fn write_binary_stl(path: &Path, h: f64) {
    let tris = cube_triangles(h);
    let mut b = vec![0u8; 80];
    b.extend((tris.len() as u32).to_le_bytes());
    for t in tris {
        for _ in 0..3 {
            b.extend(0f32.to_le_bytes());
        }
        for p in t {
            for x in p {
                b.extend((x as f32).to_le_bytes());
            }
        }
        b.extend(0u16.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

fn write_obj(path: &Path, h: f64) {
    let mut s = String::from("# cube\no cube\n");
    for i in 0..8 {
        let c = |bit: usize| if i & bit == 0 { -h } else { h };
        s.push_str(&format!("v {} {} {}\n", c(1), c(2), c(4)));
    }
    for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
        s.push_str(&format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1));
    }
    std::fs::write(path, s).unwrap();
}

/// A Collada cube with half-size `h` in file units, `meter` metres per unit.
fn write_dae(path: &Path, h: f64, meter: f64) {
    let mut pos = Vec::new();
    for i in 0..8 {
        for bit in [1, 2, 4] {
            pos.push(if i & bit == 0 { -h } else { h });
        }
    }
    let mut idx = Vec::new();
    for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
        idx.extend([q[0], q[1], q[2], q[0], q[2], q[3]]);
    }
    let floats: Vec<String> = pos.iter().map(|x| x.to_string()).collect();
    let ints: Vec<String> = idx.iter().map(|x: &i32| x.to_string()).collect();
    let s = format!(
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="custom" meter="{meter}"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="cube-mesh" name="cube">
      <mesh>
        <source id="cube-positions">
          <float_array id="cube-positions-array" count="24">{}</float_array>
          <technique_common>
            <accessor source="#cube-positions-array" count="8" stride="3">
              <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="cube-vertices"><input semantic="POSITION" source="#cube-positions"/></vertices>
        <triangles count="12"><input semantic="VERTEX" source="#cube-vertices" offset="0"/><p>{}</p></triangles>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene"><node id="cube-node" name="cube"><instance_geometry url="#cube-mesh"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##,
        floats.join(" "),
        ints.join(" ")
    );
    std::fs::write(path, s).unwrap();
}

/// A URDF of one link per mesh name, each on its own fixed joint 1 m apart along x.
fn urdf(meshes: &[(&str, f64)]) -> String {
    let mut s = String::from("<robot name=\"meshes\"><link name=\"root\"/>\n");
    for (i, (name, scale)) in meshes.iter().enumerate() {
        s.push_str(&format!(
            "<link name=\"m{i}\"><collision><geometry><mesh filename=\"{name}\" scale=\"{scale} {scale} {scale}\"/></geometry></collision></link>\n\
             <joint name=\"j{i}\" type=\"fixed\"><parent link=\"root\"/><child link=\"m{i}\"/><origin xyz=\"{} 0 0\"/></joint>\n",
            i as f64
        ));
    }
    s.push_str("</robot>\n");
    s
}

struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
}

/// `root/pkg/meshes/*` with one cube (half-size 0.1 m) per format, and `root/pkg/urdf/`.
fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let meshes = root.join("pkg/meshes");
    std::fs::create_dir_all(&meshes).unwrap();
    std::fs::create_dir_all(root.join("pkg/urdf")).unwrap();
    write_ascii_stl(&meshes.join("ascii.stl"), 0.1);
    write_binary_stl(&meshes.join("binary.stl"), 0.1);
    write_obj(&meshes.join("cube.obj"), 0.1);
    write_dae(&meshes.join("cube.dae"), 10.0, 0.01); // 10 cm in units of 1 cm
    Fixture { _dir: dir, root }
}

fn load(
    f: &Fixture,
    meshes: &[(&str, f64)],
    loader: MeshLoader,
) -> Result<(CollisionChecker, MeshLoader), CollisionError> {
    let path = f.root.join("pkg/urdf/robot.urdf");
    std::fs::write(&path, urdf(meshes)).unwrap();
    let model = Model::from_urdf_file(&path, &LoadOptions::default()).unwrap();
    // A probe sphere of radius 0.05 at (i, 0.5, 0) beside each cube.
    let mut env = Environment::new();
    for i in 0..meshes.len() {
        env.add(
            format!("ball{i}"),
            Geometry::Sphere { radius: 0.05 },
            DAffine3::from_translation(DVec3::new(i as f64, 0.5, 0.0)),
        );
    }
    CollisionChecker::builder(Arc::new(model)).mesh_loader(loader).environment(env).build_keeping_loader()
}

#[test]
fn a_cube_in_every_format_is_a_cube() {
    let f = fixture();
    let abs = f.root.join("pkg/meshes/cube.obj");
    let file_uri = format!("file://{}", abs.display());
    let meshes = [
        ("../meshes/ascii.stl", 1.0),
        ("package://pkg/meshes/binary.stl", 1.0),
        ("package://pkg/meshes/cube.obj", 1.0),
        ("../meshes/cube.dae", 1.0),
        (file_uri.as_str(), 2.0),
    ];
    let (c, loader) = load(&f, &meshes, MeshLoader::without_ros_package_path()).unwrap();
    assert_eq!(loader.files_read(), 4, "cube.obj is read once for both scales");
    assert_eq!(loader.hulls_computed(), 5, "one hull per file and scale");
    let m = c.model().clone();
    let mut ws = c.workspace();
    let q: Vec<f64> = vec![];
    assert!(!c.in_collision(&q, &mut ws).unwrap());
    for (i, (name, scale)) in meshes.iter().enumerate() {
        let link = m.link_id(&format!("m{i}")).unwrap();
        let shape = &c.link_shapes(link)[0];
        assert_eq!(shape.hull_vertices(), Some(8), "{name}");
        let (centre, r) = shape.bounding_sphere();
        assert!(centre.length() < 1e-7 && (r - 0.1 * scale * 3f64.sqrt()).abs() < 1e-6, "{name}: {centre} {r}");
    }
    // The ball beside the first cube: 0.5 - 0.1 - 0.05 away, and the only closest pair.
    let d = c.min_distance(&q, &mut ws).unwrap().unwrap();
    assert!((d.distance - 0.25).abs() < 1e-6, "{d:?}");
    // The doubled cube reaches 0.2 towards its ball.
    let id = c.object_id("ball4").unwrap();
    let (centre, _) = c.object_shape(id).bounding_sphere();
    assert_eq!(centre, DVec3::new(4.0, 0.5, 0.0));
}

#[test]
fn a_mesh_used_twice_is_read_and_hulled_once() {
    let f = fixture();
    let (_, loader) = load(
        &f,
        &[("package://pkg/meshes/cube.obj", 1.0), ("../meshes/cube.obj", 1.0), ("package://pkg/meshes/cube.obj", 1.0)],
        MeshLoader::without_ros_package_path(),
    )
    .unwrap();
    assert_eq!((loader.files_read(), loader.hulls_computed()), (1, 1));
    // Another scale is another hull of the same points.
    let (_, loader) =
        load(&f, &[("../meshes/cube.obj", 1.0), ("../meshes/cube.obj", 0.5)], MeshLoader::without_ros_package_path())
            .unwrap();
    assert_eq!((loader.files_read(), loader.hulls_computed()), (1, 2));
}

#[test]
fn package_names_resolve_from_search_paths_and_ros_package_path() {
    let f = fixture();
    // The URDF lives elsewhere, so only the search paths can find the package.
    let elsewhere = tempfile::tempdir().unwrap();
    let path = elsewhere.path().join("robot.urdf");
    std::fs::write(&path, urdf(&[("package://pkg/meshes/binary.stl", 1.0)])).unwrap();
    let model = Arc::new(Model::from_urdf_file(&path, &LoadOptions::default()).unwrap());
    let build = |loader: MeshLoader| CollisionChecker::builder(model.clone()).mesh_loader(loader).build();
    let e = build(MeshLoader::without_ros_package_path()).unwrap_err().to_string();
    assert!(e.contains("link 'm0'") && e.contains("package://pkg/meshes/binary.stl"), "{e}");
    assert!(build(MeshLoader::without_ros_package_path().search_path(&f.root)).is_ok());
    let mut ros = MeshLoader::without_ros_package_path();
    let value = std::env::join_paths([Path::new("/nonexistent"), &f.root]).unwrap();
    ros.set_ros_package_path(&value);
    assert!(build(ros).is_ok());
}

#[test]
fn missing_unreadable_and_flat_meshes_are_clear_errors() {
    let f = fixture();
    let meshes = f.root.join("pkg/meshes");
    std::fs::write(meshes.join("garbage.stl"), b"solid x\nthis is not an STL file\n").unwrap();
    std::fs::write(meshes.join("unknown.xyz"), b"1 2 3\n").unwrap();
    std::fs::write(meshes.join("flat.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n").unwrap();
    let err = |name: &str| load(&f, &[(name, 1.0)], MeshLoader::without_ros_package_path()).unwrap_err();
    match err("../meshes/missing.stl") {
        CollisionError::MeshNotFound { owner, uri, tried } => {
            assert_eq!(owner, "link 'm0'");
            assert_eq!(uri, "../meshes/missing.stl");
            assert_eq!(tried, [f.root.join("pkg/urdf/../meshes/missing.stl")]);
        }
        e => panic!("{e}"),
    }
    let e = err("package://nopkg/x.stl").to_string();
    assert!(e.contains("link 'm0': mesh 'package://nopkg/x.stl' not found"), "{e}");
    for (name, kind) in [("../meshes/garbage.stl", "cannot read mesh"), ("../meshes/unknown.xyz", "cannot read mesh")] {
        let e = err(name);
        assert!(matches!(e, CollisionError::MeshRead { .. }), "{name}: {e}");
        let s = e.to_string();
        assert!(s.starts_with("link 'm0'") && s.contains(kind) && s.contains(&name[3..]), "{s}");
        assert!(!s.contains("{path"), "a format placeholder in: {s}");
    }
    std::fs::write(meshes.join("line.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n").unwrap();
    let e = err("../meshes/line.obj");
    assert!(matches!(e, CollisionError::MeshHull { .. }), "{e}");
    assert!(e.to_string().contains("no convex hull"), "{e}");
    std::fs::write(meshes.join("empty.obj"), "# nothing\n").unwrap();
    assert!(matches!(err("../meshes/empty.obj"), CollisionError::MeshHull { .. } | CollisionError::MeshRead { .. }));
    // A flat mesh collides as its convex polygon: the unit square, with the ball 0.5 above it.
    let (c, _) = load(&f, &[("../meshes/flat.obj", 1.0)], MeshLoader::without_ros_package_path()).unwrap();
    let mut ws = c.workspace();
    let d = c.min_distance(&[], &mut ws).unwrap().unwrap();
    assert!((d.distance - 0.0).abs() < 1e-12, "the ball at (0, 0.5, 0) touches the square's edge plane: {d:?}");
    // A zero scale is refused before the file is read.
    let path = f.root.join("pkg/urdf/robot.urdf");
    std::fs::write(
        &path,
        "<robot name=\"z\"><link name=\"a\"><collision><geometry><mesh filename=\"../meshes/cube.obj\" scale=\"1 0 1\"/></geometry></collision></link></robot>",
    )
    .unwrap();
    let model = Model::from_urdf_file(&path, &LoadOptions::default()).unwrap();
    let e = CollisionChecker::builder(model).build().unwrap_err().to_string();
    assert!(e.contains("link 'a': collision shape 0") && e.contains("scale"), "{e}");
}

/// Optional cross-check against coal (Pinocchio's collision library) on example-robot-data's
/// Panda meshes: `peers/pinocchio_collision.py` writes 1000 states and coal's answers; we must
/// agree on every collision flag and, for free states, on the distance between convex hulls.
#[test]
fn agrees_with_coal_on_the_example_robot_data_panda_when_available() {
    let desc = PathBuf::from(
        "/tmp/peers/venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/panda_description",
    );
    let out = PathBuf::from(std::env::var_os("PEERS_OUT").unwrap_or_else(|| "/tmp/peers/out".into()));
    let (states, coal) = (out.join("panda_collision_states.csv"), out.join("panda_collision_coal.csv"));
    if !desc.join("urdf/panda.urdf").is_file() || !states.is_file() || !coal.is_file() {
        eprintln!(
            "SKIPPED: coal cross-check (needs {} and the output of crates/ikseed-collision/peers/pinocchio_collision.py in {})",
            desc.display(),
            out.display()
        );
        return;
    }
    let model = Arc::new(Model::from_urdf_file(desc.join("urdf/panda.urdf"), &LoadOptions::default()).unwrap());
    let acm = ikseed_collision::AllowedCollisionMatrix::from_srdf_file(desc.join("srdf/panda.srdf"), &model).unwrap();
    let c = CollisionChecker::builder(model.clone()).allowed(acm).build().unwrap();
    let read = |p: &Path| -> Vec<Vec<String>> {
        std::fs::read_to_string(p).unwrap().lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
    };
    let states = read(&states);
    let coal = read(&coal);
    let vars: Vec<usize> = states[0].iter().map(|n| model.variable_id(n).unwrap().index()).collect();
    let mut ws = c.workspace();
    let mut q = model.zero_configuration();
    let (mut hits, mut worst) = (0, 0.0f64);
    for (row, answer) in states[1..].iter().zip(&coal[1..]) {
        for (v, x) in vars.iter().zip(row) {
            q[*v] = x.parse().unwrap();
        }
        let hit = c.in_collision(&q, &mut ws).unwrap();
        assert_eq!(hit, answer[3] == "1", "state {}: ours {hit}, coal {}", answer[0], answer[3]);
        hits += usize::from(hit);
        if !hit {
            let ours = c.min_distance(&q, &mut ws).unwrap().unwrap().distance;
            let theirs: f64 = answer[4].parse().unwrap();
            worst = worst.max((ours - theirs).abs());
        }
    }
    eprintln!("coal cross-check: {} states, {hits} colliding, distance agreement {worst:e} m", states.len() - 1);
    assert!(worst < 1e-6, "{worst}");
}

/// Hulls read and made in parallel before a checker's shapes are the hulls made one by one,
/// to the bit; a mesh that is missing is skipped there and reported by its own call.
#[test]
fn prefetched_hulls_are_the_hulls_made_one_by_one() {
    let f = fixture();
    let base = f.root.join("pkg/urdf");
    let requests = [
        ("package://pkg/meshes/binary.stl", 1.0),
        ("../meshes/cube.dae", 1.0),
        ("../meshes/cube.obj", 0.5),
        ("../meshes/cube.obj", 1.0),
        ("../meshes/ascii.stl", 0.0),
        ("../meshes/missing.stl", 1.0),
    ];
    let mut one = MeshLoader::without_ros_package_path().search_path(&f.root);
    let mut all = one.clone();
    all.prefetch_hulls(requests.iter().map(|&(u, s)| (u, DVec3::splat(s), Some(base.as_path()))));
    // cube.obj read once for two scales; the zero scale and the missing file left alone.
    assert_eq!((all.files_read(), all.hulls_computed()), (3, 4));
    for (uri, scale) in requests {
        let a = one.hull("link 'x'", uri, DVec3::splat(scale), Some(&base));
        let b = all.hull("link 'x'", uri, DVec3::splat(scale), Some(&base));
        match (a, b) {
            (Ok(a), Ok(b)) => assert_eq!(format!("{:?}", a.points()), format!("{:?}", b.points()), "{uri}"),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            (a, b) => panic!("{uri}: {a:?} vs {b:?}"),
        }
    }
    assert!(
        one.hull("link 'x'", "../meshes/missing.stl", DVec3::ONE, Some(&base))
            .unwrap_err()
            .to_string()
            .contains("link 'x'")
    );
    // The zero-scale file was read by the calls (which refuse its flat hull), in both.
    assert_eq!((all.files_read(), one.files_read()), (4, 4));
}
