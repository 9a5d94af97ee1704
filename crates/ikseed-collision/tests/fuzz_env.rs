//! Proptest fuzzing of the environment reader (issue 31), on stable Rust with a bounded number
//! of cases: environment files (every shape and pose form, and the objects of the bundled
//! scenarios) under random structure-aware mutations. `Environment::from_toml_str` and
//! `Environment::from_toml_file` never panic; what they accept has uniquely named objects with
//! finite sizes and rigid poses, which compile to collision shapes and serve a checker; errors
//! name the file.

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use ikseed_collision::shape::CollisionShape;
use ikseed_collision::{CollisionChecker, CollisionError, Environment, MeshLoader};
use ikseed_kinematics::glam::DMat3;
use ikseed_kinematics::{Geometry, LoadOptions, Model};
use proptest::prelude::*;

/// Every shape and pose form (the module documentation's example and more).
const EVERY_FORM: &str = r#"# Poses in the robot's root frame.
[[object]]
name = "table"
shape = "box"
size = [1.2, 0.8, 0.04]
xyz = [0.9, 0.0, 0.68]
rpy = [0.0, 0.0, 1.5707963267948966]

[[object]]
name = "bottle"
shape = "cylinder"
radius = 0.04
length = 0.25
xyz = [0.7, 0.1, 0.825]
quat = [0.0, 0.0, 0.3826834323650898, 0.9238795325112867]

[[object]]
name = "ball"
shape = "sphere"
radius = 0.05
xyz = [0.6, -0.2, 0.75]

[[object]]
name = "pill"
shape = "capsule"
radius = 0.01
length = 0.1
xyz = [0.5, 0.3, 0.7]
quat = [0.0, 0.0, 2.0, 0.0]

[[object]]
name = "shelf"
shape = "mesh"
file = "meshes/shelf.stl"
scale = [1.0, 1.0, 1.0]
xyz = [1.5, 0.0, 0.0]
"#;

/// [`EVERY_FORM`] without its mesh (whose file is not there), so that a checker can be built.
fn primitives() -> &'static str {
    &EVERY_FORM[..EVERY_FORM.find("[[object]]\nname = \"shelf\"").expect("the mesh object")]
}

/// The path the string reader is given.
fn env_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/fuzz-environment.toml")
}

/// The documents the mutations start from: every form, and the objects of each bundled
/// scenario that has some, as an environment file.
fn documents() -> &'static [String] {
    static DOCS: OnceLock<Vec<String>> = OnceLock::new();
    DOCS.get_or_init(|| {
        let mut docs = vec![EVERY_FORM.to_string(), primitives().to_string()];
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios");
        let mut files: Vec<PathBuf> =
            std::fs::read_dir(&dir).expect("the scenarios").map(|e| e.unwrap().path()).collect();
        files.sort();
        for f in files {
            let scenario: toml::Table = toml::from_str(&std::fs::read_to_string(&f).unwrap()).expect("a scenario");
            let Some(objects) = scenario.get("collision").and_then(|c| c.get("object")) else { continue };
            let mut t = toml::Table::new();
            t.insert("object".into(), objects.clone());
            docs.push(toml::to_string(&t).expect("an environment"));
        }
        assert!(docs.len() >= 3, "the bundled scenarios have objects");
        for d in &docs {
            Environment::from_toml_str(d, env_path()).unwrap_or_else(|e| panic!("{e}\n{d}"));
        }
        docs
    })
}

/// The TOML dictionary: structure, environment keys and shapes, odd values and characters.
fn dict() -> &'static Dict {
    static D: OnceLock<Dict> = OnceLock::new();
    D.get_or_init(|| {
        toml_dict(&[
            "\n[[object]]\n",
            "\n[[object]]\nname = \"table\"\nshape = \"sphere\"\nradius = 0.1\n",
            "\n[object]\n",
            "shape = \"box\"\n",
            "shape = \"sphere\"\n",
            "shape = \"cylinder\"\n",
            "shape = \"capsule\"\n",
            "shape = \"mesh\"\n",
            "shape = \"cone\"\n",
            "size = [1e308, 1e308, 1e308]\n",
            "size = [0.0, 0.0, 0.0]\n",
            "radius = 0.0\n",
            "radius = 1e308\n",
            "length = -1.0\n",
            "scale = [0.0, 1.0, 1.0]\n",
            "file = \"package://nowhere/x.stl\"\n",
            "file = \"\"\n",
            "rpy = [1e308, -1e308, 1e300]\n",
            "quat = [0.0, 0.0, 0.0, 0.0]\n",
            "quat = [1e-10, 0.0, 0.0, 0.0]\n",
            "quat = [1e300, 1e300, 0.0, 0.0]\n",
            "xyz = [1e308, -1e308, 1e308]\n",
            "xyz = [1.0, 2.0]\n",
            "name = \"\"\n",
            "box",
            "sphere",
            "cylinder",
            "capsule",
            "mesh",
            "table",
            "ball",
        ])
    })
}

// The mutation engine: `ikseed_fs::mutate`, shared by the fuzz tests of every layer.
use ikseed_fs::mutate::*;

/// A one-link robot with a box, to check objects against.
fn robot() -> Arc<Model> {
    static M: OnceLock<Arc<Model>> = OnceLock::new();
    M.get_or_init(|| {
        let urdf = r#"<robot name="probe"><link name="base"/><link name="arm">
          <collision><origin xyz="0.3 0 0.5"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
          <joint name="j" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint></robot>"#;
        Arc::new(Model::from_urdf_str(urdf, &LoadOptions::default()).expect("the probe robot"))
    })
    .clone()
}

/// The properties of an accepted environment.
fn check_environment(env: &Environment) -> Result<(), TestCaseError> {
    let mut loader = MeshLoader::without_ros_package_path();
    let mut has_mesh = false;
    for (i, o) in env.objects().iter().enumerate() {
        prop_assert!(!o.name.is_empty(), "an object without a name");
        prop_assert!(!env.objects()[..i].iter().any(|p| p.name == o.name), "two objects named {:?}", o.name);
        let pose = o.pose;
        prop_assert!(pose.is_finite(), "object {:?}: pose {:?}", o.name, pose);
        let r = pose.matrix3;
        let rtr = r.transpose() * r;
        let err = (rtr - DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |m, x| m.max(x.abs()));
        prop_assert!(
            err < 1e-9 && r.determinant() > 0.0,
            "object {:?}: the rotation {:?} is not a rotation",
            o.name,
            r
        );
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        match &o.geometry {
            Geometry::Box { size } => prop_assert!(ok(size.x) && ok(size.y) && ok(size.z), "box size {:?}", size),
            Geometry::Sphere { radius } => prop_assert!(ok(*radius), "sphere radius {:?}", radius),
            Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                prop_assert!(ok(*radius) && ok(*length), "radius {:?} length {:?}", radius, length)
            }
            Geometry::Mesh { scale, .. } => {
                has_mesh = true;
                prop_assert!(scale.is_finite(), "mesh scale {:?}", scale);
                continue;
            }
        }
        // A primitive the reader accepts compiles to a collision shape.
        match CollisionShape::compile(&o.name, i, &o.geometry, pose, &mut loader, None) {
            Ok(shape) => {
                let (c, radius) = shape.bounding_sphere();
                prop_assert!(
                    !c.is_nan() && !radius.is_nan(),
                    "object {:?}: bounding sphere {:?} {}",
                    o.name,
                    c,
                    radius
                );
            }
            Err(e) => prop_assert!(false, "object {:?} was accepted but does not compile: {}", o.name, e),
        }
    }
    // A checker with these objects answers (meshes are not there: a clean error then).
    let checker = CollisionChecker::builder(robot())
        .mesh_loader(MeshLoader::without_ros_package_path())
        .environment(env.clone())
        .build();
    match checker {
        Ok(checker) => {
            let mut ws = checker.workspace();
            for q in [0.0, 1.0] {
                let hit = checker.in_collision(&[q], &mut ws);
                prop_assert!(hit.is_ok(), "{:?}", hit);
                if let Ok(Some(p)) = checker.min_distance(&[q], &mut ws) {
                    prop_assert!(!p.distance.is_nan() && p.distance >= 0.0, "distance {:?}", p.distance);
                }
            }
        }
        Err(e) => prop_assert!(has_mesh, "an environment of primitives gives no checker: {}", e),
    }
    Ok(())
}

fn check_error(e: &CollisionError, path: &Path) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    let shown = path.display().to_string();
    prop_assert!(msg.contains(&shown), "the error does not name the file: {}", msg);
    prop_assert!(!msg.replacen(&shown, "", 1).trim_matches([':', ' ']).is_empty(), "an empty message: {}", msg);
    Ok(())
}

fn check_text(text: &str) -> Result<(), TestCaseError> {
    let path = env_path();
    match Environment::from_toml_str(text, &path) {
        Ok(env) => check_environment(&env),
        Err(e) => check_error(&e, &path),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20000))]

    /// Mutated environment TOML: never a panic; accepted objects are sound; errors name the file.
    #[test]
    fn mutated_environments_read_or_fail_cleanly((doc, edits) in case()) {
        let bytes = mutate(doc.get(documents()).as_str(), &edits, dict());
        check_text(&String::from_utf8_lossy(&bytes))?;
    }
}

fn scratch() -> &'static Path {
    static D: OnceLock<tempfile::TempDir> = OnceLock::new();
    D.get_or_init(|| tempfile::tempdir().expect("a temporary directory")).path()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Mutated environment files (raw bytes): the file reader agrees with the string reader,
    /// keeps the file's folder for meshes, and its errors name the file.
    #[test]
    fn mutated_environment_files_read_or_fail_cleanly((doc, edits) in case()) {
        let bytes = mutate(doc.get(documents()).as_str(), &edits, dict());
        let path = scratch().join("environment.toml");
        std::fs::write(&path, &bytes).expect("the scratch file is written");
        let read = Environment::from_toml_file(&path);
        let parsed = std::str::from_utf8(&bytes).ok().map(|t| Environment::from_toml_str(t, &path));
        match (&read, &parsed) {
            (Ok(env), Some(Ok(same))) => {
                prop_assert_eq!(env.base_dir(), Some(scratch()));
                prop_assert_eq!(env.len(), same.len());
                check_environment(env)?;
            }
            (Err(e), Some(Err(same))) => {
                prop_assert_eq!(e.to_string(), same.to_string());
                check_error(e, &path)?;
            }
            (Err(e), None) => check_error(e, &path)?,
            _ => prop_assert!(false, "the file and string readers disagree: {:?} vs {:?}", read, parsed),
        }
    }
}

#[test]
fn empty_bom_and_garbage_inputs_are_read_or_refused_cleanly() {
    // An empty file (or one of only a byte-order mark, which TOML allows) is an empty
    // environment.
    for text in ["", "\n", "# nothing\n", "\u{feff}", "\u{feff}\n"] {
        assert!(Environment::from_toml_str(text, env_path()).unwrap().is_empty());
    }
    for text in [
        "\u{0}",
        "[",
        "[[object]]",
        "[[object]]\nname = \"x\"",
        "object = 1",
        "[object]\nname = \"x\"\nshape = \"sphere\"\nradius = 1.0\n",
    ] {
        let e = Environment::from_toml_str(text, env_path()).expect_err(text);
        check_error(&e, &env_path()).unwrap();
    }
    check_text(&format!("\u{feff}{EVERY_FORM}")).unwrap();
    let missing = scratch().join("missing.toml");
    check_error(&Environment::from_toml_file(&missing).unwrap_err(), &missing).unwrap();
    let latin1 = scratch().join("latin1.toml");
    std::fs::write(&latin1, b"[[object]]\nname = \"caf\xe9\"\n").unwrap();
    check_error(&Environment::from_toml_file(&latin1).unwrap_err(), &latin1).unwrap();
}

#[test]
fn huge_numbers_are_refused_or_kept_sound() {
    // Every number of every document (but the one with a mesh) in turn replaced with every
    // extreme value.
    let mut failures = Vec::new();
    for (k, text) in documents().iter().enumerate().skip(1) {
        let mut spans = number_spans(text.as_bytes());
        spans.reverse();
        for &(a, b) in &spans {
            for v in TOML_NUMBERS {
                let t = format!("{}{v}{}", &text[..a], &text[b..]);
                match std::panic::catch_unwind(|| check_text(&t)) {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) => failures.push(format!("document {k}: '{}' -> '{v}' at byte {a}: {e}", &text[a..b])),
                    Err(_) => {
                        failures.push(format!("document {k}: '{}' -> '{v}' at byte {a}: a panic (above)", &text[a..b]))
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn duplicated_names_are_clean_errors() {
    let twice = EVERY_FORM.replace("name = \"ball\"", "name = \"table\"");
    let e = Environment::from_toml_str(&twice, env_path()).unwrap_err();
    check_error(&e, &env_path()).unwrap();
    assert!(e.to_string().contains("'table'") && e.to_string().contains("twice"), "{e}");
    let key_twice = EVERY_FORM.replacen("radius = 0.05", "radius = 0.05\nradius = 0.06", 1);
    check_error(&Environment::from_toml_str(&key_twice, env_path()).unwrap_err(), &env_path()).unwrap();
    // An object named like a link of the robot is refused by the checker, cleanly.
    let link = EVERY_FORM.replace("name = \"ball\"", "name = \"arm\"");
    let env = Environment::from_toml_str(&link, env_path()).unwrap();
    let e = CollisionChecker::builder(robot()).environment(env).build().unwrap_err();
    assert!(e.to_string().contains("arm"), "{e}");
}
