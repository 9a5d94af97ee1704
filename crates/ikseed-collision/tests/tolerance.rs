//! What MoveIt and Pinocchio read, ikseed reads: an SRDF of another robot name, or naming links
//! the URDF lacks, with warnings (errors in strict mode); and `package://` names resolved as ROS
//! resolves them, by folder name and by the `<name>` of a `package.xml`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ikseed_collision::{AllowedCollisionMatrix, CollisionChecker, CollisionError, Entry, MeshLoader, Reason};
use ikseed_kinematics::{LoadOptions, Model};

fn three_links() -> Model {
    let urdf = r#"<robot name="arm">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
    </robot>"#;
    Model::from_urdf_str(urdf, &LoadOptions::default()).unwrap()
}

#[test]
fn an_srdf_of_another_robot_name_is_read_with_a_warning() {
    let m = three_links();
    // example-robot-data's ur3_gripper.srdf says `ur5`.
    let text = "<robot name=\"ur5\">\n  <disable_collisions link1=\"a\" link2=\"c\" reason=\"Never\"/>\n</robot>";
    let (acm, warnings) = AllowedCollisionMatrix::from_srdf_str_with(text, "other.srdf", &m, false).unwrap();
    assert_eq!(
        warnings,
        ["other.srdf:1:1: the SRDF describes robot 'ur5', but the URDF is robot 'arm': its entries are read anyway"]
    );
    assert_eq!(acm.entry("a", "c"), Some(&Entry::Allowed(Reason::Never)));
    // The old functions are as lenient, without the warnings.
    assert_eq!(AllowedCollisionMatrix::from_srdf_str(text, "other.srdf", &m).unwrap(), acm);
    let e = AllowedCollisionMatrix::from_srdf_str_with(text, "other.srdf", &m, true).unwrap_err();
    assert!(matches!(e, CollisionError::Srdf { line: 1, column: 1, .. }), "{e:?}");
    assert!(e.to_string().contains("robot 'ur5'") && e.to_string().contains("robot 'arm'"), "{e}");
    // The same name, or none: no warning.
    for root in ["<robot name=\"arm\">", "<robot>"] {
        let t = text.replace("<robot name=\"ur5\">", root);
        let (same, warnings) = AllowedCollisionMatrix::from_srdf_str_with(&t, "x.srdf", &m, true).unwrap();
        assert!(warnings.is_empty() && same == acm, "{root}: {warnings:?}");
    }
}

#[test]
fn srdf_entries_naming_unknown_links_are_skipped_with_one_warning_per_link() {
    let m = three_links();
    // An SRDF of the whole robot on the URDF of a part (TALOS's arm in example-robot-data).
    let text = r#"<robot name="arm">
  <disable_collisions link1="a" link2="ghost" reason="Never"/>
  <disable_collisions link1="a" link2="c" reason="Adjacent"/>
  <enable_collisions link1="phantom" link2="b"/>
  <disable_collisions link1="ghost" link2="b"/>
  <disable_default_collisions link="ghost"/>
  <disable_collisions link1="phantom" link2="phantom"/>
</robot>"#;
    let (acm, warnings) = AllowedCollisionMatrix::from_srdf_str_with(text, "whole.srdf", &m, false).unwrap();
    assert_eq!(
        warnings,
        [
            "whole.srdf:2:3: the robot 'arm' has no link 'ghost': the 3 entries naming it are ignored",
            "whole.srdf:4:3: the robot 'arm' has no link 'phantom': the 2 entries naming it are ignored",
        ]
    );
    assert_eq!(acm.len(), 1);
    assert_eq!(acm.entry("a", "c"), Some(&Entry::Allowed(Reason::Adjacent)));
    assert_eq!(acm.allowed_all().count(), 0);
    let e = AllowedCollisionMatrix::from_srdf_str_with(text, "whole.srdf", &m, true).unwrap_err();
    match e {
        CollisionError::SrdfUnknownLink { line, column, link, robot, .. } => {
            assert_eq!((line, column, link.as_str(), robot.as_str()), (2, 3, "ghost", "arm"));
        }
        e => panic!("{e}"),
    }
    // A file: warnings name it.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("whole.srdf");
    std::fs::write(&path, text).unwrap();
    let (from_file, warnings) = AllowedCollisionMatrix::from_srdf_file_with(&path, &m, false).unwrap();
    assert_eq!(from_file, acm);
    assert!(warnings.iter().all(|w| w.starts_with(&format!("{}:", path.display()))), "{warnings:?}");
    assert_eq!(AllowedCollisionMatrix::from_srdf_file(&path, &m).unwrap(), acm);
    // What MoveIt refuses too stays an error in both modes: a missing attribute.
    let bad = "<robot name=\"arm\"><disable_collisions link1=\"ghost\"/></robot>";
    assert!(AllowedCollisionMatrix::from_srdf_str_with(bad, "b.srdf", &m, false).is_err());
}

/// A cube as an OBJ (half-size 0.1 m).
fn write_cube(path: &Path) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let mut s = String::new();
    for i in 0..8 {
        let c = |b: usize| if i >> b & 1 == 1 { 0.1 } else { -0.1 };
        s.push_str(&format!("v {} {} {}\n", c(0), c(1), c(2)));
    }
    for f in ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"] {
        s.push_str(&format!("f {f}\n"));
    }
    std::fs::write(path, s).unwrap();
}

fn write_package(dir: &Path, name: &str) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("package.xml"),
        format!("<?xml version=\"1.0\"?>\n<package format=\"3\">\n  <name> {name} </name>\n  <version>1.0.0</version>\n</package>\n"),
    )
    .unwrap();
}

const URI: &str = "package://my_robot_description/meshes/cube.obj";

#[test]
fn a_package_is_found_by_the_name_in_its_package_xml() {
    let ws = tempfile::tempdir().unwrap();
    let ws = ws.path();
    // A ROS 2 workspace: `src/my_robot` holds the package `my_robot_description`.
    let pkg = ws.join("src/my_robot");
    write_package(&pkg, "my_robot_description");
    write_cube(&pkg.join("meshes/cube.obj"));
    let want = pkg.join("meshes/cube.obj");
    // From the workspace, from `src`, from the package folder itself, and by ROS_PACKAGE_PATH.
    for root in [ws.to_path_buf(), ws.join("src"), pkg.clone()] {
        let l = MeshLoader::without_ros_package_path().search_path(&root);
        assert_eq!(l.resolve("link 'x'", URI, None).unwrap(), want, "{}", root.display());
    }
    let mut ros = MeshLoader::without_ros_package_path();
    ros.set_ros_package_path(&std::env::join_paths([Path::new("/nonexistent"), ws]).unwrap());
    assert_eq!(ros.resolve("link 'x'", URI, None).unwrap(), want);
    // Next to the URDF, with no search path: the nearest ancestor whose package.xml names it.
    let urdf_dir = pkg.join("urdf");
    std::fs::create_dir_all(&urdf_dir).unwrap();
    let l = MeshLoader::without_ros_package_path();
    assert_eq!(l.resolve("link 'x'", URI, Some(&urdf_dir)).unwrap(), want);
    // A checker built from such a URDF finds the mesh.
    std::fs::write(
        urdf_dir.join("robot.urdf"),
        format!(r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="{URI}"/></geometry></collision></link></robot>"#),
    )
    .unwrap();
    let model = Arc::new(Model::from_urdf_file(urdf_dir.join("robot.urdf"), &LoadOptions::default()).unwrap());
    let c = CollisionChecker::builder(model).mesh_loader(MeshLoader::without_ros_package_path()).build().unwrap();
    assert_eq!(c.link_shapes(c.model().link_id("a").unwrap())[0].hull_vertices(), Some(8));
    // Another package name is not found, and the message says how to fix it.
    let e = l.resolve("link 'x'", "package://other_description/meshes/cube.obj", Some(&urdf_dir)).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.ends_with(
            "(give the folder that holds package 'other_description' with --mesh-path DIR, or `mesh_path = [\"DIR\"]` in the scenario's [robot] table)"
        ),
        "{msg}"
    );
    assert!(msg.starts_with("link 'x': mesh 'package://other_description/meshes/cube.obj' not found"), "{msg}");
}

#[test]
fn the_package_search_order_depth_and_exclusions_are_as_documented() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path();
    let name = "my_robot_description";
    // Two folders of the package at the same depth, a nearer one deeper in name order, the
    // folder named after the package, and ones that must not be found.
    for dir in ["b/pkg", "a/x/pkg", "a/pkg", "c/d/e/too_deep", ".hidden/pkg", "ignored/pkg"] {
        write_package(&root.join(dir), name);
    }
    std::fs::write(root.join("ignored/COLCON_IGNORE"), "").unwrap();
    // A package does not hold packages.
    write_package(&root.join("outer"), "outer");
    write_package(&root.join("outer/inner"), name);
    std::fs::create_dir_all(root.join(name)).unwrap();
    let l = MeshLoader::without_ros_package_path().search_path(root);
    let c = l.candidates(URI, None);
    let rel = "meshes/cube.obj";
    let want: Vec<PathBuf> =
        [format!("{name}/{rel}"), format!("a/pkg/{rel}"), format!("b/pkg/{rel}"), format!("a/x/pkg/{rel}")]
            .iter()
            .map(|p| root.join(p))
            .collect();
    assert_eq!(c, want);
    // Three levels down is found, four is not: the depth bound.
    write_package(&root.join("c/d/e"), name);
    let c = MeshLoader::without_ros_package_path().search_path(root).candidates(URI, None);
    assert_eq!(c.last(), Some(&root.join(format!("c/d/e/{rel}"))), "{c:?}");
    std::fs::remove_file(root.join("c/d/e/package.xml")).unwrap();
    let c = MeshLoader::without_ros_package_path().search_path(root).candidates(URI, None);
    assert!(!c.iter().any(|p| p.starts_with(root.join("c"))), "{c:?}");
    // The first existing candidate wins: the folder named after the package, then `a/pkg`.
    write_cube(&root.join(format!("b/pkg/{rel}")));
    write_cube(&root.join(format!("a/x/pkg/{rel}")));
    assert_eq!(l.resolve("link 'x'", URI, None).unwrap(), root.join(format!("b/pkg/{rel}")));
    write_cube(&root.join(format!("{name}/{rel}")));
    assert_eq!(l.resolve("link 'x'", URI, None).unwrap(), root.join(format!("{name}/{rel}")));
}

#[cfg(unix)]
#[test]
fn a_symbolic_link_loop_is_searched_once() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path();
    write_package(&root.join("pkg"), "my_robot_description");
    std::fs::create_dir_all(root.join("a")).unwrap();
    std::os::unix::fs::symlink(root, root.join("a/loop")).unwrap();
    std::os::unix::fs::symlink(root.join("pkg"), root.join("a/again")).unwrap();
    let c = MeshLoader::without_ros_package_path().search_path(root).candidates(URI, None);
    assert_eq!(c, [root.join("my_robot_description/meshes/cube.obj"), root.join("pkg/meshes/cube.obj")]);
}

#[test]
fn a_root_is_searched_once_per_loader_and_only_when_needed() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path();
    let rel = "meshes/cube.obj";
    write_cube(&root.join(format!("direct/{rel}")));
    let l = MeshLoader::without_ros_package_path().search_path(root);
    // Found by folder name: the root is not searched for package.xml files...
    assert!(l.resolve("link 'x'", &format!("package://direct/{rel}"), None).is_ok());
    // ... so a package made now is still found by the first search ...
    write_package(&root.join("src/one"), "one_description");
    write_cube(&root.join(format!("src/one/{rel}")));
    assert!(l.resolve("link 'x'", &format!("package://one_description/{rel}"), None).is_ok());
    // ... which is kept: one made after it is not seen by this loader (or its clones), only by
    // a new one.
    write_package(&root.join("src/two"), "two_description");
    write_cube(&root.join(format!("src/two/{rel}")));
    let two = format!("package://two_description/{rel}");
    assert!(l.resolve("link 'x'", &two, None).is_err());
    assert!(l.clone().resolve("link 'x'", &two, None).is_err());
    assert!(MeshLoader::without_ros_package_path().search_path(root).resolve("link 'x'", &two, None).is_ok());
}

#[test]
fn mesh_not_found_messages_end_with_the_fix() {
    let l = MeshLoader::without_ros_package_path();
    let scenario = "or `mesh_path = [\"DIR\"]` in the scenario's [robot] table)";
    let e = l.resolve("link 'a'", "package://nopkg/x.stl", None).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "link 'a': mesh 'package://nopkg/x.stl' not found: no search path applies (give the folder that holds package 'nopkg' with --mesh-path DIR, {scenario}"
        )
    );
    let e = l.resolve("object 'o'", "meshes/x.stl", Some(Path::new("/nonexistent/dir"))).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "object 'o': mesh 'meshes/x.stl' not found; tried /nonexistent/dir/meshes/x.stl (give the folder it is relative to with --mesh-path DIR, {scenario}"
        )
    );
    let e = l.resolve("link 'a'", "file:///nonexistent/x.stl", None).unwrap_err().to_string();
    assert!(e.ends_with("(the path is absolute: correct it in the file that names it)"), "{e}");
}
