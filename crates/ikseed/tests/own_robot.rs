//! A robot ikseed did not ship, from its unmodified URDF (issue 24): a dual-arm torso rooted at
//! its pelvis, with no base joints, a mesh named by `package://`, a continuous wrist joint and an
//! idle arm. The scenario adds the mobile base and places the pelvis above the floor, finds the
//! meshes, sets the rest pose and a clearance; the arms file is checked as strictly as scenarios.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ikseed::generator::SetupEvent;
use ikseed::kinematics::{Chain, LoadOptions, Model};
use ikseed::{GeneratorOptions, Scenario, SeedGenerator};

/// One arm of the toy robot: shoulder pitch and roll, elbow, an X-Y-X spherical wrist whose last
/// joint is continuous, a hand and a grasp frame.
fn arm(side: &str, y: f64) -> String {
    let s = side;
    let limit = r#"<limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>"#;
    let boxed = |len: f64, w: f64| {
        format!(
            r#"<collision><origin xyz="{} 0 0"/><geometry><box size="{len} {w} {w}"/></geometry></collision>"#,
            len / 2.0
        )
    };
    format!(
        r#"
  <link name="{s}_shoulder"/>
  <link name="{s}_upper">{upper}</link>
  <link name="{s}_forearm">{fore}</link>
  <link name="{s}_wrist1"/>
  <link name="{s}_wrist2"/>
  <link name="{s}_hand">{hand}</link>
  <link name="{s}_grasp"/>
  <joint name="{s}_shoulder_p" type="revolute"><parent link="torso"/><child link="{s}_shoulder"/>
    <origin xyz="0 {y} 0.3"/><axis xyz="0 1 0"/>{limit}</joint>
  <joint name="{s}_shoulder_r" type="revolute"><parent link="{s}_shoulder"/><child link="{s}_upper"/>
    <axis xyz="1 0 0"/>{limit}</joint>
  <joint name="{s}_elbow" type="revolute"><parent link="{s}_upper"/><child link="{s}_forearm"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>{limit}</joint>
  <joint name="{s}_wrist_r1" type="revolute"><parent link="{s}_forearm"/><child link="{s}_wrist1"/>
    <origin xyz="0.25 0 0"/><axis xyz="1 0 0"/>{limit}</joint>
  <joint name="{s}_wrist_p" type="revolute"><parent link="{s}_wrist1"/><child link="{s}_wrist2"/>
    <axis xyz="0 1 0"/>{limit}</joint>
  <joint name="{s}_wrist_r2" type="continuous"><parent link="{s}_wrist2"/><child link="{s}_hand"/>
    <axis xyz="1 0 0"/></joint>
  <joint name="{s}_grasp_joint" type="fixed"><parent link="{s}_hand"/><child link="{s}_grasp"/>
    <origin xyz="0.1 0 0"/></joint>"#,
        upper = boxed(0.26, 0.05),
        fore = boxed(0.21, 0.04),
        hand = boxed(0.08, 0.06),
    )
}

fn toy_urdf() -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="toy">
  <link name="pelvis"><collision><geometry><mesh filename="package://toy_description/meshes/pelvis.stl"/></geometry></collision></link>
  <link name="torso"><collision><origin xyz="-0.1 0 0.15"/><geometry><box size="0.1 0.25 0.3"/></geometry></collision></link>
  <link name="head"/>
  <joint name="torso_joint" type="revolute"><parent link="pelvis"/><child link="torso"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="head_joint" type="revolute"><parent link="torso"/><child link="head"/>
    <origin xyz="0 0 0.45"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
{}{}
</robot>"#,
        arm("r", -0.2),
        arm("l", 0.2)
    )
}

/// An ASCII STL of an axis-aligned box centred at the origin.
fn box_stl(h: [f64; 3]) -> String {
    let v = |i: usize| {
        [
            if i & 1 == 0 { -h[0] } else { h[0] },
            if i & 2 == 0 { -h[1] } else { h[1] },
            if i & 4 == 0 { -h[2] } else { h[2] },
        ]
    };
    let faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
    let mut s = String::from("solid box\n");
    for f in faces {
        for t in [[f[0], f[1], f[2]], [f[0], f[2], f[3]]] {
            s.push_str("facet normal 0 0 0\nouter loop\n");
            for i in t {
                let p = v(i);
                s.push_str(&format!("vertex {} {} {}\n", p[0], p[1], p[2]));
            }
            s.push_str("endloop\nendfacet\n");
        }
    }
    s + "endsolid box\n"
}

const ARMS: &str = r#"robot = "toy.urdf"

[[arm]]
name = "right"
base_link = "torso"
lower_arm_link = "r_forearm"
wrist_center_link = "r_wrist1"
hand_link = "r_hand"
grasp_link = "r_grasp"
arm_joints = ["r_shoulder_p", "r_shoulder_r", "r_elbow"]
wrist_joints = ["r_wrist_r1", "r_wrist_p", "r_wrist_r2"]

[[arm]]
name = "left"
base_link = "torso"
lower_arm_link = "l_forearm"
wrist_center_link = "l_wrist1"
hand_link = "l_hand"
grasp_link = "l_grasp"
arm_joints = ["l_shoulder_p", "l_shoulder_r", "l_elbow"]
wrist_joints = ["l_wrist_r1", "l_wrist_p", "l_wrist_r2"]
rest = { l_shoulder_p = 1.2, l_shoulder_r = 0.4, l_elbow = 1.5 }

[rest]
head_joint = 0.3
"#;

const SCENARIO: &str = r#"name = "toy-front"

[robot]
urdf = "toy.urdf"
arms = "arms.toml"
virtual_base = "planar"
virtual_base_origin = [0.0, 0.0, 1.0]
mesh_path = ["meshes-root"]

[map]
step_deg = 10.0

[ga]
population = 20
parents = 5
generations = 12
seed = 3
snapshots = [4]

[trunk]
fixed = { base_y_joint = 0.0, base_theta_joint = 0.0 }

[[gene]]
joint = "base_x_joint"
range = [-0.3, 0.3]

[[gene]]
joint = "torso_joint"
range = [-0.5, 0.5]

[collision]
margin = 0.005

[[step]]
name = "grasp"
online = ["torso_joint", "arm:right"]
[[step.target]]
arm = "right"
frame = "grasp"
xyz = [0.55, -0.2, 1.25]
rpy_deg = [0.0, 0.0, 0.0]

[perturbation]
position = 0.02
rotation_deg = 2.0
mode = "object"
"#;

/// The toy robot's files in a fresh folder, the scenario's text edited by `edit`.
fn setup(edit: impl FnOnce(String) -> String) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("toy.urdf"), toy_urdf()).unwrap();
    std::fs::write(d.join("arms.toml"), ARMS).unwrap();
    let meshes = d.join("meshes-root/toy_description/meshes");
    std::fs::create_dir_all(&meshes).unwrap();
    std::fs::write(meshes.join("pelvis.stl"), box_stl([0.1, 0.15, 0.08])).unwrap();
    let sc = d.join("toy.toml");
    std::fs::write(&sc, edit(SCENARIO.to_string())).unwrap();
    (dir, sc)
}

fn generator(sc: &Path, cache: &Path) -> Result<SeedGenerator, String> {
    let scenario = Scenario::load(sc).map_err(|e| e.to_string())?;
    let options = GeneratorOptions { cache_dir: Some(cache.to_path_buf()), ..GeneratorOptions::default() };
    SeedGenerator::new(scenario, &options, &|_| {}).map_err(|e| e.to_string())
}

#[test]
fn an_unmodified_urdf_gets_a_base_a_height_meshes_rest_poses_and_seeds() {
    let (dir, sc) = setup(|s| s);
    let g = generator(&sc, &dir.path().join("cache")).unwrap();
    let model = g.model();
    for j in ["base_x_joint", "base_y_joint", "base_theta_joint"] {
        assert!(model.variable_id(j).is_ok(), "{j}");
    }
    let run = g.run(&mut |_, _| {}).unwrap();
    assert!(run.best.fitness > 0.0, "fitness {}", run.best.fitness);
    let q = run.best.steps[0].state.clone().expect("a collision-free seed");
    let at = |n: &str| q[model.variable_id(n).unwrap().index()];
    // The idle arm and the head rest where the arms file says.
    assert_eq!((at("l_shoulder_p"), at("l_shoulder_r"), at("l_elbow"), at("head_joint")), (1.2, 0.4, 1.5, 0.3));
    // The pelvis is 1 m above the floor, where the base put it.
    let pelvis = Chain::from_root(model, model.link_id("pelvis").unwrap()).unwrap().fk(&q);
    let want = [at("base_x_joint"), 0.0, 1.0];
    assert!((pelvis.translation - ikseed::kinematics::glam::DVec3::from_array(want)).length() < 1e-12, "{pelvis:?}");
    // The seed's grasp frame is within the provider's radius of the target.
    let grasp = Chain::from_root(model, model.link_id("r_grasp").unwrap()).unwrap().fk(&q);
    let target = ikseed::kinematics::glam::DVec3::new(0.55, -0.2, 1.25);
    assert!((grasp.translation - target).length() < 0.02, "{:?}", grasp.translation);
    // Every baseline of `ikseed eval` is made (the wrist's last joint is continuous: `random`
    // draws it from [-pi, pi], `mid` puts it at 0) and evaluated, finite.
    let mut seeds = vec![ikseed::eval::seed_set(&g, "best", &run.best)];
    for kind in ["random", "mid", "zero"] {
        seeds.push(ikseed::eval::baseline(&g, kind, 1).unwrap_or_else(|e| panic!("{kind}: {e}")));
    }
    let wrist = model.variable_id("r_wrist_r2").unwrap().index();
    assert_eq!(seeds[2].states[0].as_ref().unwrap()[wrist], 0.0);
    assert!(seeds[1].states[0].as_ref().unwrap()[wrist].abs() <= std::f64::consts::PI);
    let mode = ikseed::eval::IkMode::Local { max_iterations: 100 };
    let report = ikseed::eval::Evaluator::new(&g, mode, 1).unwrap().run(&seeds, 10, 1, mode).unwrap();
    assert_eq!(report.seeds.len(), 4);
    assert_eq!(report.seeds[0].trajectories.successes, 10, "{:?}", report.seeds[0]);
    // The URDF itself was not changed: loaded plainly, it has no base joints.
    let plain = Model::from_urdf_file(dir.path().join("toy.urdf"), &LoadOptions::default()).unwrap();
    assert!(plain.variable_id("base_x_joint").is_err());
}

#[test]
fn without_a_virtual_base_the_error_says_how_to_add_one() {
    let (dir, sc) = setup(|s| s.replace("virtual_base = \"planar\"\nvirtual_base_origin = [0.0, 0.0, 1.0]\n", ""));
    let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
    assert!(e.contains("has no joint 'base_") && e.contains("virtual_base = \"planar\""), "{e}");
    let (dir, sc) = setup(|s| s.replace("virtual_base = \"planar\"", "virtual_base = \"hover\""));
    let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
    assert!(e.contains("robot.virtual_base") && e.contains("hover"), "{e}");
    let (dir, sc) = setup(|s| s.replace("virtual_base = \"planar\"\n", ""));
    let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
    assert!(e.contains("robot.virtual_base_origin") && e.contains("needs a virtual base"), "{e}");
}

#[test]
fn meshes_resolve_through_the_scenarios_mesh_path() {
    let (dir, sc) = setup(|s| s.replace("mesh_path = [\"meshes-root\"]\n", ""));
    let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
    assert!(e.contains("package://toy_description/meshes/pelvis.stl") && e.contains("mesh_path"), "{e}");
}

#[test]
fn the_arms_file_is_checked_strictly() {
    for (edit, want) in [
        (("rest = {", "rests = {"), "rests"),
        (("[rest]", "[resting]"), "resting"),
        (("head_joint = 0.3", "head_joint = 3.0"), "outside the joint's limits"),
        (("head_joint = 0.3", "neck_joint = 0.3"), "no joint 'neck_joint'"),
        (("[rest]\nhead_joint = 0.3", "[rest]\nhead_joint = 0.3\nl_elbow = 0.2"), "two rest values"),
        (("robot = \"toy.urdf\"", "robot = \"toy.urdf\"\n[trunk]\nwaist = [\"torso_joint\"]\nlifts = 1"), "lifts"),
    ] {
        let (dir, sc) = setup(|s| s);
        let arms = dir.path().join("arms.toml");
        let text = std::fs::read_to_string(&arms).unwrap();
        assert!(text.contains(edit.0), "{edit:?}");
        std::fs::write(&arms, text.replacen(edit.0, edit.1, 1)).unwrap();
        let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
        assert!(e.contains(want), "{edit:?}: {e}");
    }
}

#[test]
fn a_margin_and_an_srdf_shape_the_collision_checks() {
    let (dir, sc) = setup(|s| s.replace("margin = 0.005", "margin = 2.0"));
    let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
    assert!(e.contains("collision.margin"), "{e}");
    // An SRDF instead of the generated matrix: its pairs and the adjacent ones only.
    let (dir, sc) =
        setup(|s| s.replace("margin = 0.005", "margin = 0.005\nsrdf = \"toy.srdf\"\ngenerate_matrix = false"));
    std::fs::write(
        dir.path().join("toy.srdf"),
        r#"<robot name="toy"><disable_collisions link1="torso" link2="r_upper" reason="Never"/></robot>"#,
    )
    .unwrap();
    let events = Mutex::new(Vec::new());
    let scenario = Scenario::load(&sc).unwrap();
    let options = GeneratorOptions { cache_dir: Some(dir.path().join("cache")), ..GeneratorOptions::default() };
    SeedGenerator::new(scenario, &options, &|e| events.lock().unwrap().push(format!("{e:?}"))).unwrap();
    let events = events.into_inner().unwrap();
    assert!(!events.iter().any(|e| e.contains("GeneratingAcm")), "{events:?}");
    let (dir, sc) = setup(|s| s.replace("margin = 0.005", "margin = 0.005\ngenerate_matrix = false"));
    let e = generator(&sc, &dir.path().join("cache")).unwrap_err();
    assert!(e.contains("collision.generate_matrix"), "{e}");
}

#[test]
fn a_map_built_apart_is_used_when_it_fits_and_refused_when_not() {
    let (dir, sc) = setup(|s| s);
    let d = dir.path();
    // The map the scenario would build, made by the library as `ikseed map build` makes it.
    let model = Model::from_urdf_file(d.join("toy.urdf"), &LoadOptions::default()).unwrap();
    let arms = ikseed::reach::ArmsFile::read(d.join("arms.toml")).unwrap();
    let arm = ikseed::reach::Arm::new(&model, arms.arm("right").unwrap()).unwrap();
    for (step, name) in [(10.0f64, "right-10.ikmap"), (20.0, "right-20.ikmap")] {
        let options = ikseed::reach::BuildOptions { step_rad: step.to_radians(), ..Default::default() };
        ikseed::reach::MapBuilder::new(&arm, &options).unwrap().build(&d.join(name), &|_| {}).unwrap();
    }
    let text = std::fs::read_to_string(&sc).unwrap();
    std::fs::write(&sc, text.replace("step_deg = 10.0", "step_deg = 10.0\nfiles = { right = \"right-10.ikmap\" }"))
        .unwrap();
    let events = Mutex::new(Vec::new());
    let scenario = Scenario::load(&sc).unwrap();
    let options = GeneratorOptions { cache_dir: Some(d.join("cache")), ..GeneratorOptions::default() };
    SeedGenerator::new(scenario, &options, &|e| {
        if let SetupEvent::BuildingMap { arm, .. } = e {
            events.lock().unwrap().push(arm)
        }
    })
    .unwrap();
    assert!(events.into_inner().unwrap().is_empty(), "the named map was not used");
    std::fs::write(&sc, text.replace("step_deg = 10.0", "step_deg = 10.0\nfiles = { right = \"right-20.ikmap\" }"))
        .unwrap();
    let e = generator(&sc, &d.join("cache")).unwrap_err();
    assert!(e.contains("map.files.right") && e.contains("right-20.ikmap") && e.contains("sampled at"), "{e}");
    std::fs::write(&sc, text.replace("step_deg = 10.0", "step_deg = 10.0\nfiles = { middle = \"right-10.ikmap\" }"))
        .unwrap();
    let e = generator(&sc, &d.join("cache")).unwrap_err();
    assert!(e.contains("map.files.middle") && e.contains("no arm 'middle'"), "{e}");
}
