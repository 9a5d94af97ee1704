//! Proptest fuzzing of the scenario reader (issue 31), on stable Rust with a bounded number of
//! cases: the bundled scenarios under random structure-aware mutations (tables and lines
//! deleted, duplicated, swapped; numbers made extreme; values exchanged; tokens and bytes
//! inserted). `Scenario::parse` never panics; it returns a scenario that keeps every documented
//! invariant, or an error that names the file; `Scenario::load` agrees with it.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ikseed::collision::Environment;
use ikseed::scenario::MAX_RADIUS;
use ikseed::{Scenario, ScenarioError};
use proptest::prelude::*;

/// The bundled scenarios' folder.
fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios")
}

/// The bundled scenarios: (path, text), each of which parses.
fn documents() -> &'static [(PathBuf, String)] {
    static DOCS: OnceLock<Vec<(PathBuf, String)>> = OnceLock::new();
    DOCS.get_or_init(|| {
        let mut docs: Vec<(PathBuf, String)> = std::fs::read_dir(scenarios_dir())
            .expect("the scenarios folder")
            .map(|e| e.expect("a folder entry").path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| {
                let text = std::fs::read_to_string(&p).expect("a bundled scenario");
                (p, text)
            })
            .collect();
        docs.sort();
        assert!(docs.len() >= 5, "the bundled scenarios");
        for (p, text) in &docs {
            Scenario::parse(text, p).unwrap_or_else(|e| panic!("{} parses: {e}", p.display()));
        }
        docs
    })
}

/// The TOML dictionary: structure, scenario keys and tables, odd values and characters.
fn dict() -> &'static Dict {
    static D: OnceLock<Dict> = OnceLock::new();
    D.get_or_init(|| {
        let mut d = toml_dict(&[
            "\n[[step]]\nonline = [\"arm:right\"]\n[[step.target]]\narm = \"right\"\nxyz = [0.5, 0.0, 0.9]\n",
            "\n[[step.target]]\narm = \"left\"\nframe = \"hand\"\nxyz = [0.5, 0.2, 0.9]\nquat = [0.0, 0.0, 0.0, 0.0]\n",
            "\n[[gene]]\njoint = \"waist_y_joint\"\nrange = [1.0, 0.0]\n",
            "\n[[gene]]\njoint = \"base_x_joint\"\nrange_deg = [-1e308, 1e308]\nscope = \"per-step\"\n",
            "\n[[collision.object]]\nname = \"box\"\nshape = \"box\"\nsize = [0.1, 0.1, 0.1]\nxyz = [1.0, 0.0, 0.5]\n",
            "\n[[collision.object]]\nname = \"m\"\nshape = \"mesh\"\nfile = \"nowhere.stl\"\n",
            "\n[perturbation]\nposition = 0.01\nrotation_deg = 1.0\nmode = \"ramp\"\narms = [\"left\"]\n",
            "\n[map]\nradius = 0.6\n",
            "\n[ga]\npopulation = 1\n",
            "\n[trunk]\nfixed_deg = { waist_y_joint = 1.0 }\n",
            "seed = false\n",
            "seed = true\n",
            "online = []\n",
            "name = \"..\"\n",
            "name = \"a/b\"\n",
            "rpy_deg = [0.0, 90.0, 0.0]\n",
            "quat = [1e200, 1e200, 0.0, 0.0]\n",
            "stall_generations = 0\n",
            "snapshots = [100000]\n",
            "lifter = \"height-only\"\n",
            "scope = \"shared\"\n",
            "frame = \"grasp\"\n",
            "mode = \"object\"\n",
            "right",
            "left",
            "arm:right",
            "..",
            "waist_p_joint",
            "base_theta_joint",
        ]);
        d.tokens.push(format!("\"{}\"", "a".repeat(5000)));
        d
    })
}

// The mutation engine: `ikseed_fs::mutate`, shared by the fuzz tests of every layer.
use ikseed_fs::mutate::*;

/// Every invariant the reader promises of a scenario it accepts.
fn check_scenario(s: &Scenario, path: &Path) -> Result<(), TestCaseError> {
    prop_assert_eq!(&s.path, path);
    let name = s.name.as_str();
    prop_assert!(
        !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\', '\0']),
        "the name {:?} cannot name an output folder",
        name
    );
    let dir = path.parent().expect("a file in a folder");
    prop_assert!(s.urdf.starts_with(dir) && s.arms.starts_with(dir), "{:?} {:?}", s.urdf, s.arms);
    if let Some(cache) = &s.map_cache {
        prop_assert!(cache.starts_with(dir));
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    prop_assert!(positive(s.map_step) && positive(s.map_cell), "map step {:?}, cell {:?}", s.map_step, s.map_cell);
    prop_assert!(positive(s.radius) && s.radius <= MAX_RADIUS, "radius {:?}", s.radius);
    if let ikseed::goodness::Measure::Goodness(p) = s.measure {
        prop_assert!(positive(p.d_max) && positive(p.w), "d_max {:?}, w {:?}", p.d_max, p.w);
    }
    for (k, v) in &s.fixed {
        prop_assert!(v.is_finite(), "trunk.fixed.{} = {:?}", k, v);
    }
    for (i, g) in s.genes.iter().enumerate() {
        let (lo, hi) = g.range;
        prop_assert!(lo.is_finite() && hi.is_finite() && lo < hi, "gene {} range [{:?}, {:?}]", g.joint, lo, hi);
        prop_assert!(!s.fixed.contains_key(&g.joint), "gene {} is also fixed", g.joint);
        prop_assert!(!s.genes[..i].iter().any(|h| h.joint == g.joint), "two genes for {}", g.joint);
    }
    prop_assert!(!s.steps.is_empty() && s.steps[0].seed, "the first step is seeded");
    prop_assert!(s.seeded_steps().count() >= 1);
    prop_assert!(s.seeded_steps().all(|i| i < s.steps.len() && s.steps[i].seed));
    for (i, step) in s.steps.iter().enumerate() {
        prop_assert!(!s.steps[..i].iter().any(|t| t.name == step.name), "two steps named {:?}", step.name);
        prop_assert!(!step.targets.is_empty() && !step.online.is_empty(), "step {:?}", step.name);
        for (k, t) in step.targets.iter().enumerate() {
            prop_assert!(t.xyz.iter().all(|x| x.is_finite()), "target xyz {:?}", t.xyz);
            let n = t.quat.iter().map(|x| x * x).sum::<f64>().sqrt();
            prop_assert!(t.quat.iter().all(|x| x.is_finite()) && (n - 1.0).abs() < 1e-9, "quat {:?}", t.quat);
            prop_assert!(!step.targets[..k].iter().any(|u| u.arm == t.arm), "two targets for arm {:?}", t.arm);
        }
    }
    prop_assert!(s.population >= 2 && s.population <= ikseed::scenario::MAX_POPULATION, "population {}", s.population);
    prop_assert!(s.parents >= 1 && s.parents <= s.population, "parents {}", s.parents);
    prop_assert!(s.snapshots.iter().all(|&g| g <= s.generations), "snapshots {:?}", s.snapshots);
    prop_assert!(s.stall_generations != Some(0));
    if let Some(p) = &s.perturbation {
        prop_assert!(p.position.is_finite() && p.position >= 0.0, "perturbation position {:?}", p.position);
        prop_assert!(p.rotation.is_finite() && p.rotation >= 0.0, "perturbation rotation {:?}", p.rotation);
        for arm in &p.arms {
            prop_assert!(s.steps.iter().any(|st| st.targets.iter().any(|t| &t.arm == arm)), "perturbed arm {}", arm);
        }
    }
    // The environment the scenario carries reads back with the collision layer's reader.
    if s.environment_toml.is_empty() {
        return Ok(());
    }
    match Environment::from_toml_str(&s.environment_toml, path) {
        Ok(env) => {
            prop_assert!(!env.is_empty(), "objects vanished from {:?}", s.environment_toml);
            for (i, o) in env.objects().iter().enumerate() {
                prop_assert!(!env.objects()[..i].iter().any(|p| p.name == o.name), "two objects named {}", o.name);
            }
        }
        Err(e) => prop_assert!(false, "the scenario's environment does not read back: {}\n{}", e, s.environment_toml),
    }
    Ok(())
}

/// A clean error: it names the file, and says something beyond it.
fn check_error(e: &ScenarioError, path: &Path) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    let shown = path.display().to_string();
    prop_assert!(msg.contains(&shown), "the error does not name the file: {}", msg);
    prop_assert!(!msg.replacen(&shown, "", 1).trim_matches([':', ' ']).is_empty(), "an empty message: {}", msg);
    Ok(())
}

fn check_text(text: &str, path: &Path) -> Result<(), TestCaseError> {
    match Scenario::parse(text, path) {
        Ok(s) => check_scenario(&s, path),
        Err(e) => check_error(&e, path),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(25000))]

    /// Mutated scenario text: never a panic; an accepted scenario keeps its invariants, an
    /// error names the file.
    #[test]
    fn mutated_scenarios_parse_or_fail_cleanly((doc, edits) in case()) {
        let (path, text) = doc.get(documents());
        let bytes = mutate(text, &edits, dict());
        check_text(&String::from_utf8_lossy(&bytes), path)?;
    }
}

/// A scratch folder for the file cases (one per test binary).
fn scratch() -> &'static Path {
    static D: OnceLock<tempfile::TempDir> = OnceLock::new();
    D.get_or_init(|| tempfile::tempdir().expect("a temporary directory")).path()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    /// Mutated scenario files (raw bytes, invalid UTF-8 included): `Scenario::load` agrees with
    /// `Scenario::parse`, and its errors name the file.
    #[test]
    fn mutated_scenario_files_load_or_fail_cleanly((doc, edits) in case()) {
        let (_, text) = doc.get(documents());
        let bytes = mutate(text, &edits, dict());
        let path = scratch().join("mutated.toml");
        std::fs::write(&path, &bytes).expect("the scratch file is written");
        let loaded = Scenario::load(&path);
        match (std::str::from_utf8(&bytes), &loaded) {
            (Ok(t), _) => {
                let parsed = Scenario::parse(t, &path);
                match (&loaded, &parsed) {
                    (Ok(a), Ok(b)) => prop_assert_eq!(a, b),
                    (Err(a), Err(b)) => prop_assert_eq!(a.to_string(), b.to_string()),
                    _ => prop_assert!(false, "load and parse disagree: {:?} vs {:?}", loaded, parsed),
                }
            }
            (Err(_), Err(ScenarioError::Io { .. })) => {}
            (Err(_), _) => prop_assert!(false, "invalid UTF-8 gives {:?}", loaded),
        }
        match &loaded {
            Ok(s) => check_scenario(s, &path)?,
            Err(e) => check_error(e, &path)?,
        }
    }
}

fn front_grasp() -> (PathBuf, String) {
    let path = scenarios_dir().join("front-grasp.toml");
    let text = std::fs::read_to_string(&path).expect("the bundled front-grasp scenario");
    (path, text)
}

#[test]
fn empty_bom_and_garbage_inputs_are_clean_errors() {
    let path = scenarios_dir().join("edge.toml");
    for text in ["", "\u{feff}", "\n\n", "#", "\u{0}", "[", "[[", "=", "name", "name = ", "\u{feff}name = \"x\""] {
        let e = Scenario::parse(text, &path).expect_err(text);
        check_error(&e, &path).unwrap();
    }
    // A byte-order mark before a valid scenario.
    let (path, text) = front_grasp();
    check_text(&format!("\u{feff}{text}"), &path).unwrap();
    // A file that is not there, and one that is not UTF-8.
    let missing = scratch().join("missing.toml");
    check_error(&Scenario::load(&missing).unwrap_err(), &missing).unwrap();
    let latin1 = scratch().join("latin1.toml");
    std::fs::write(&latin1, b"name = \"caf\xe9\"\n").unwrap();
    check_error(&Scenario::load(&latin1).unwrap_err(), &latin1).unwrap();
}

#[test]
fn huge_numbers_are_refused_or_kept_sound() {
    let (path, text) = front_grasp();
    let mut failures = Vec::new();
    let mut spans = number_spans(text.as_bytes());
    spans.reverse();
    // Every number of the file in turn replaced with every extreme value.
    for &(a, b) in &spans {
        for v in TOML_NUMBERS {
            let t = format!("{}{v}{}", &text[..a], &text[b..]);
            match std::panic::catch_unwind(|| check_text(&t, &path)) {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failures.push(format!("'{}' -> '{v}' at byte {a}: {e}", &text[a..b])),
                Err(_) => failures.push(format!("'{}' -> '{v}' at byte {a}: a panic (above)", &text[a..b])),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn duplicated_names_are_clean_errors() {
    let (path, text) = front_grasp();
    // Two steps of one name, two targets of one arm in a step, two genes of one joint, two
    // objects of one name, a key given twice, a table given twice.
    let step = text.find("[[step]]").expect("a step");
    let doubled_step = format!("{text}\n{}", &text[step..]);
    let e = Scenario::parse(&doubled_step, &path).expect_err("two steps of one name");
    check_error(&e, &path).unwrap();
    let gene = text.find("[[gene]]").expect("a gene");
    let end = text[gene + 1..].find("\n[").map_or(text.len(), |k| gene + 1 + k);
    let doubled_gene = format!("{}\n{}", &text[..end], &text[gene..]);
    check_error(&Scenario::parse(&doubled_gene, &path).expect_err("two genes of one joint"), &path).unwrap();
    let target = text.find("[[step.target]]").expect("a target");
    let end = text[target + 1..].find("\n[").map_or(text.len(), |k| target + 1 + k);
    let doubled_target = format!("{}\n{}", &text[..end], &text[target..]);
    check_error(&Scenario::parse(&doubled_target, &path).expect_err("two targets of one arm"), &path).unwrap();
    let objects = "\n[[collision.object]]\nname = \"t\"\nshape = \"sphere\"\nradius = 0.1\n".repeat(2);
    let doubled_object = format!("{}{objects}{}", &text[..step], &text[step..]);
    check_error(&Scenario::parse(&doubled_object, &path).expect_err("two objects of one name"), &path).unwrap();
    let doubled_key = text.replacen("name = ", "name = \"x\"\nname = ", 1);
    check_error(&Scenario::parse(&doubled_key, &path).expect_err("a key twice"), &path).unwrap();
    let robot = text.find("[robot]").expect("a robot table");
    let doubled_table = format!("{text}\n{}", &text[robot..robot + 7]);
    check_error(&Scenario::parse(&doubled_table, &path).expect_err("a table twice"), &path).unwrap();
}
