//! The allowed-collision matrix (rules, SRDF reading and writing) and the errors of bad input:
//! SRDF files, names, environment files, shapes, configurations and options.

mod common;

use common::*;
use ikseed_collision::{
    AllowedCollisionMatrix, CheckerOptions, CollisionChecker, CollisionError, Entry, Environment, MeshLoader, Reason,
    adjacent_links,
};
use ikseed_kinematics::glam::{DAffine3, DVec3};
use ikseed_kinematics::{Geometry, LoadOptions, Model};

#[test]
fn matrix_rules_follow_moveit() {
    let mut acm = AllowedCollisionMatrix::new();
    assert!(acm.is_empty() && !acm.is_allowed("a", "b"));
    acm.allow("b", "a", Reason::Never);
    assert!(acm.is_allowed("a", "b") && acm.is_allowed("b", "a"));
    assert_eq!(acm.entry("a", "b"), Some(&Entry::Allowed(Reason::Never)));
    // Allowed with everything, except an enforced pair.
    acm.allow_all("c");
    acm.enforce("c", "d");
    assert!(acm.is_allowed("c", "x") && acm.is_allowed("y", "c"));
    assert!(!acm.is_allowed("c", "d"));
    assert_eq!(acm.remove("d", "c"), Some(Entry::Enforced));
    assert!(acm.is_allowed("c", "d"));
    let mut other = AllowedCollisionMatrix::new();
    other.allow("a", "b", Reason::User);
    acm.merge(&other);
    assert_eq!(acm.entry("a", "b"), Some(&Entry::Allowed(Reason::User)));
    for r in [Reason::Adjacent, Reason::Never, Reason::Always, Reason::Default, Reason::User, Reason::Other("x".into())]
    {
        assert_eq!(Reason::parse(r.as_str()), r);
    }
}

#[test]
fn adjacency_skips_links_without_geometry() {
    let m = model();
    let names: Vec<(String, String)> =
        adjacent_links(&m).into_iter().map(|(a, b)| (m.link(a).name.clone(), m.link(b).name.clone())).collect();
    let has = |a: &str, b: &str| names.iter().any(|(x, y)| (x == a && y == b) || (x == b && y == a));
    assert!(has("wheel_base_link", "lifter_base_link"), "through wheels_top_link");
    assert!(has("wheel_base_link", "wheels_front_left_mecanum"), "a direct joint");
    assert!(has("hip_sphere_link", "body_link"), "through hip_center");
    assert!(has("r_forearm_link", "r_hand_yaw_link"), "through r_wrist_center");
    assert!(
        has("r_hand_link", "r_thumb_link") && !has("r_thumb_link", "r_indexbase_link"),
        "siblings via a link with geometry are not adjacent"
    );
    assert!(!has("r_shoulder_link", "r_upperarm_link"), "r_shoulder_center has geometry");
    // Every returned link has geometry, and every pair is sorted.
    for (a, b) in adjacent_links(&m) {
        assert!(a < b && !m.link(a).collisions.is_empty() && !m.link(b).collisions.is_empty());
    }
}

#[test]
fn srdf_round_trips_and_reads_moveit_files() {
    let m = model();
    let g = generated();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/seednoid.srdf");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let mut acm = g.matrix.clone();
    acm.allow_all("camera_frame");
    acm.enforce("r_hand_link", "body_link");
    acm.write_srdf(&path, m.name()).unwrap();
    let back = AllowedCollisionMatrix::from_srdf_file(&path, &m).unwrap();
    assert_eq!(back, acm);
    // No temporary file is left beside it.
    assert_eq!(std::fs::read_dir(path.parent().unwrap()).unwrap().count(), 1);
    // A MoveIt-style file with groups and other elements, a missing reason, odd spacing.
    let text = r#"<?xml version="1.0"?>
<robot name="seednoid">
  <group name="rarm"><chain base_link="body_link" tip_link="r_hand_link"/></group>
  <disable_collisions link1="body_link" link2="head_link" reason="Never" />
  <disable_collisions link2="r_thumb_link" link1="r_indexend_link"/>
  <end_effector name="hand" parent_link="r_hand_link" group="rarm"/>
</robot>"#;
    let acm = AllowedCollisionMatrix::from_srdf_str(text, "moveit.srdf", &m).unwrap();
    assert_eq!(acm.len(), 2);
    assert_eq!(acm.entry("head_link", "body_link"), Some(&Entry::Allowed(Reason::Never)));
    assert_eq!(acm.entry("r_thumb_link", "r_indexend_link"), Some(&Entry::Allowed(Reason::User)));
    // The checker honours it: the fingers no longer count as the closest pair.
    let c = CollisionChecker::builder(m.clone()).allowed(acm).build().unwrap();
    let mut ws = c.workspace();
    let d = c.min_distance(&m.zero_configuration(), &mut ws).unwrap().unwrap();
    assert_ne!((c.body_name(d.pair.first), c.body_name(d.pair.second)), ("r_thumb_link", "r_indexend_link"));
}

#[test]
fn bad_srdf_files_name_the_file_line_and_link() {
    let m = model();
    // Strict: what is a warning otherwise (another robot's name, an unknown link; see
    // tests/tolerance.rs) is an error too.
    let parse = |t: &str| AllowedCollisionMatrix::from_srdf_str_with(t, "bad.srdf", &m, true).unwrap_err();
    match parse("<robot name=\"seednoid\">\n  <disable_collisions link1=\"body_link\" link2=\"head_link\">\n</robot>") {
        CollisionError::Srdf { path, line, .. } => {
            assert_eq!(path.to_str(), Some("bad.srdf"));
            assert_eq!(line, 3);
        }
        e => panic!("{e}"),
    }
    match parse(
        "<robot name=\"seednoid\">\n\n  <disable_collisions link1=\"body_link\" link2=\"r_tentacle\" reason=\"Never\"/>\n</robot>",
    ) {
        CollisionError::SrdfUnknownLink { line, column, link, robot, .. } => {
            assert_eq!((line, column, link.as_str(), robot.as_str()), (3, 3, "r_tentacle", "seednoid"));
        }
        e => panic!("{e}"),
    }
    let e = parse("<robot name=\"seednoid\">\n<disable_collisions link1=\"body_link\"/>\n</robot>").to_string();
    assert!(e.starts_with("bad.srdf:2:1: ") && e.contains("'link2'"), "{e}");
    let e = parse("<robot name=\"seednoid\"><disable_default_collisions link=\"nope\"/></robot>").to_string();
    assert!(e.contains("no link 'nope'"), "{e}");
    // Another robot's SRDF, and a link paired with itself.
    let e = parse("<robot name=\"panda\">\n</robot>").to_string();
    assert!(e.starts_with("bad.srdf:1:1: ") && e.contains("robot 'panda'") && e.contains("robot 'seednoid'"), "{e}");
    let e = parse("<robot>\n  <enable_collisions link1=\"head_link\" link2=\"head_link\"/></robot>").to_string();
    assert!(e.starts_with("bad.srdf:2:3: ") && e.contains("'head_link' twice"), "{e}");
    let e = parse("<robot name=\"seednoid\"><disable_collisions link1=\"body_link\" link2=\"body_link\"/></robot>");
    assert!(e.to_string().contains("'body_link' twice"), "{e}");
    let e = parse("<srdf/>").to_string();
    assert!(e.contains("expected <robot>"), "{e}");
    let e = AllowedCollisionMatrix::from_srdf_file("/nonexistent/x.srdf", &m).unwrap_err().to_string();
    assert!(e.starts_with("/nonexistent/x.srdf: "), "{e}");
}

#[test]
fn bad_names_objects_shapes_configurations_and_options_are_errors() {
    let m = model();
    // A matrix naming something that is neither a link nor an object.
    let mut acm = AllowedCollisionMatrix::new();
    acm.allow("body_link", "sofa", Reason::User);
    let e = CollisionChecker::builder(m.clone()).allowed(acm.clone()).build().unwrap_err();
    assert!(matches!(&e, CollisionError::UnknownName(n) if n == "sofa"), "{e}");
    // ... which is fine once the object exists, and then skips that pair.
    let mut env = Environment::new();
    env.add("sofa", Geometry::Sphere { radius: 0.2 }, DAffine3::from_translation(DVec3::new(0.0, 0.0, 1.28)));
    let c = CollisionChecker::builder(m.clone()).allowed(acm.clone()).environment(env.clone()).build().unwrap();
    let body = m.link_id("body_link").unwrap();
    let sofa = c.object_id("sofa").unwrap();
    assert!(!c.checks_object(body, sofa) && c.checks_object(m.link_id("r_hand_link").unwrap(), sofa));
    let pairs = pair_names(&c, &m.zero_configuration());
    assert!(!pairs.iter().any(|p| p.0 == "body_link"), "{pairs:?}");
    // Objects: names must be unique and differ from links.
    let dup = env.clone().with("sofa", Geometry::Sphere { radius: 1.0 }, DAffine3::IDENTITY);
    assert!(matches!(
        CollisionChecker::builder(m.clone()).environment(dup).build(),
        Err(CollisionError::DuplicateObject(_))
    ));
    let clash = Environment::new().with("body_link", Geometry::Sphere { radius: 1.0 }, DAffine3::IDENTITY);
    assert!(matches!(
        CollisionChecker::builder(m.clone()).environment(clash).build(),
        Err(CollisionError::DuplicateObject(_))
    ));
    let bad = Environment::new().with("ball", Geometry::Sphere { radius: -1.0 }, DAffine3::IDENTITY);
    let e = CollisionChecker::builder(m.clone()).environment(bad).build().unwrap_err().to_string();
    assert!(e.contains("object 'ball': collision shape 0") && e.contains("radius -1"), "{e}");
    // A bad URDF shape names its link and index.
    let urdf = r#"<robot name="b"><link name="a"><collision><geometry><box size="1 1 1"/></geometry></collision>
      <collision><geometry><cylinder radius="0.1" length="-2"/></geometry></collision></link></robot>"#;
    let bad = Model::from_urdf_str(urdf, &LoadOptions::default()).unwrap();
    let e = CollisionChecker::builder(bad).build().unwrap_err().to_string();
    assert_eq!(e, "link 'a': collision shape 1: cylinder radius 0.1 and length -2.0 must be finite, from 0 to 1e6 m");
    // Configurations: wrong length, not finite.
    let c = checker(false);
    let mut ws = c.workspace();
    let e = c.in_collision(&[0.0; 3], &mut ws).unwrap_err().to_string();
    assert!(e.contains(&format!("expected {} values, got 3", m.num_variables())), "{e}");
    let mut q = m.zero_configuration();
    q[m.variable_id("r_elbow_joint").unwrap().index()] = f64::NAN;
    for e in [
        c.in_collision(&q, &mut ws).unwrap_err(),
        c.colliding_pairs(&q, &mut ws).unwrap_err(),
        c.min_distance(&q, &mut ws).unwrap_err(),
    ] {
        assert_eq!(e.to_string(), "variable 'r_elbow_joint' is NaN (every value must be finite)");
    }
    // Options.
    let e = CollisionChecker::builder(m.clone()).options(CheckerOptions { margin: -0.1 }).build().unwrap_err();
    assert!(e.to_string().contains("margin"), "{e}");
}

#[test]
#[should_panic(expected = "CollisionWorkspace made by another checker")]
fn a_workspace_of_another_checker_is_refused() {
    // A programming error, not bad input: the shapes would not match.
    let a = checker(false);
    let b = checker(true);
    let mut ws = a.workspace();
    let _ = b.in_collision(&model().zero_configuration(), &mut ws);
}

#[test]
fn environment_files_load_from_disk_with_their_folder() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.toml");
    std::fs::write(
        &path,
        "[[object]]\nname = \"table\"\nshape = \"box\"\nsize = [0.8, 1.2, 0.04]\nxyz = [0.7, 0.0, 0.68]\n\n\
         [[object]]\nname = \"crate\"\nshape = \"mesh\"\nfile = \"crate.obj\"\nxyz = [0.0, 2.0, 0.0]\n",
    )
    .unwrap();
    let env = Environment::from_toml_file(&path).unwrap();
    assert_eq!(env.base_dir(), Some(dir.path()));
    // The mesh resolves from the file's folder, and its absence is an error naming the object.
    let e = CollisionChecker::builder(model())
        .mesh_loader(MeshLoader::without_ros_package_path())
        .environment(env.clone())
        .build()
        .unwrap_err()
        .to_string();
    assert!(e.contains("object 'crate'") && e.contains(&dir.path().join("crate.obj").display().to_string()), "{e}");
    std::fs::write(dir.path().join("crate.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n").unwrap();
    let c = CollisionChecker::builder(model()).environment(env).allowed(acm()).build().unwrap();
    assert_eq!(c.objects().map(|(_, n)| n.to_string()).collect::<Vec<_>>(), ["table", "crate"]);
    // A bad file names itself and the line.
    std::fs::write(&path, "[[object]]\nname = \"t\"\nshape = \"box\"\nsize = \"big\"\n").unwrap();
    let e = Environment::from_toml_file(&path).unwrap_err().to_string();
    assert!(e.starts_with(&path.display().to_string()) && e.contains("line 4"), "{e}");
    let e = Environment::from_toml_file(dir.path().join("missing.toml")).unwrap_err();
    assert!(matches!(e, CollisionError::Io { .. }));
}
