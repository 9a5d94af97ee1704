//! Proptest fuzzing of the arms-file reader (issue 31), on stable Rust with a bounded number of
//! cases: the bundled `arms.toml` and single `[[arm]]` tables (the form a map header embeds)
//! under random structure-aware mutations. `ArmsFile::parse`, `ArmsFile::read` and
//! `ArmDescription::from_toml` never panic; what they accept has uniquely named arms that
//! survive their TOML form and resolve against the Seednoid (or fail to, cleanly); errors are
//! not empty and, for a file, name it.

mod common;

use std::path::Path;
use std::sync::OnceLock;

use ikseed_reach::{Arm, ArmDescription, ArmError, ArmsFile, MAX_STATE};
use proptest::prelude::*;

/// The documents the mutations start from: the bundled arms file and each of its arms alone.
fn documents() -> &'static [String] {
    static DOCS: OnceLock<Vec<String>> = OnceLock::new();
    DOCS.get_or_init(|| {
        let text = std::fs::read_to_string(common::arms_path()).expect("the bundled arms file");
        let file = ArmsFile::parse(&text).expect("the bundled arms file parses");
        let mut docs = vec![text];
        docs.extend(file.arms.iter().map(ArmDescription::to_toml));
        docs
    })
}

/// The TOML dictionary: structure, arms-file keys, the Seednoid's names, odd values and
/// characters.
fn dict() -> &'static Dict {
    static D: OnceLock<Dict> = OnceLock::new();
    D.get_or_init(|| {
        toml_dict(&[
            "\n[[arm]]\nname = \"right\"\n",
            "\n[[arm]]\n",
            "\n[trunk]\n",
            "robot = \"../nowhere.urdf\"\n",
            "robot = 1\n",
            "grasp_link = \"r_hand_link\"\n",
            "held_wrist_joints = { r_wrist_y_joint = 0.0, r_wrist_r_joint = 0.0 }\n",
            "held_wrist_joints = { r_wrist_p_joint = 1e308 }\n",
            "arm_joints = []\n",
            "wrist_joints = [\"r_wrist_y_joint\", \"r_wrist_y_joint\", \"r_wrist_r_joint\"]\n",
            "right",
            "left",
            "world",
            "body_link",
            "r_elbow_link",
            "l_wrist_center",
            "r_hand_link",
            "r_eef_grasp_link",
            "base_x_joint",
            "r_shoulder_p_joint",
            "l_elbow_joint",
            "r_wrist_p_joint",
            "knee_joint",
            "waist_y_joint",
        ])
    })
}

// The mutation engine: `ikseed_fs::mutate`, shared by the fuzz tests of every layer.
use ikseed_fs::mutate::*;

/// An accepted description survives its TOML form, and resolving it against the Seednoid gives
/// an arm of its joints or a clean error.
fn check_description(d: &ArmDescription) -> Result<(), TestCaseError> {
    let toml = d.to_toml();
    match ArmDescription::from_toml(&toml) {
        Ok(back) => prop_assert_eq!(back.to_toml(), toml, "the TOML form does not round-trip"),
        Err(e) => prop_assert!(false, "the TOML form of an accepted arm does not read back: {}\n{}", e, toml),
    }
    match Arm::new(common::model(), d) {
        Ok(arm) => {
            prop_assert_eq!(arm.name(), d.name.as_str());
            prop_assert_eq!(arm.joints().len(), d.arm_joints.len());
            prop_assert_eq!(arm.state_variables().len(), d.arm_joints.len() + d.wrist_joints.len());
            prop_assert!(arm.state_variables().len() <= MAX_STATE);
            prop_assert!(arm.tail().is_finite());
        }
        Err(e) => prop_assert!(!e.to_string().trim().is_empty(), "an empty message: {:?}", e),
    }
    Ok(())
}

fn check_file(file: &ArmsFile) -> Result<(), TestCaseError> {
    prop_assert!(!file.arms.is_empty());
    for (i, a) in file.arms.iter().enumerate() {
        prop_assert!(!file.arms[..i].iter().any(|b| b.name == a.name), "two arms named {:?}", a.name);
        prop_assert!(file.arm(&a.name).is_ok());
        check_description(a)?;
    }
    Ok(())
}

fn check_error(e: &ArmError, path: Option<&Path>) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    match path {
        Some(p) => {
            let shown = p.display().to_string();
            prop_assert!(msg.contains(&shown), "the error does not name the file: {}", msg);
            prop_assert!(!msg.replacen(&shown, "", 1).trim_matches([':', ' ']).is_empty(), "an empty message: {}", msg);
        }
        None => prop_assert!(!msg.trim().is_empty(), "an empty message: {:?}", e),
    }
    Ok(())
}

/// Both readers of arms TOML text.
fn check_text(text: &str) -> Result<(), TestCaseError> {
    match ArmsFile::parse(text) {
        Ok(file) => {
            prop_assert_eq!(&file.path, &None);
            check_file(&file)?;
        }
        Err(e) => check_error(&e, None)?,
    }
    match ArmDescription::from_toml(text) {
        Ok(d) => check_description(&d)?,
        Err(e) => check_error(&e, None)?,
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10000))]

    /// Mutated arms TOML: never a panic; what is accepted is sound; errors are not empty.
    #[test]
    fn mutated_arms_parse_or_fail_cleanly((doc, edits) in case()) {
        let bytes = mutate(doc.get(documents()).as_str(), &edits, dict());
        check_text(&String::from_utf8_lossy(&bytes))?;
    }
}

fn scratch() -> &'static Path {
    static D: OnceLock<tempfile::TempDir> = OnceLock::new();
    D.get_or_init(|| tempfile::tempdir().expect("a temporary directory")).path()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// Mutated arms files (raw bytes): `ArmsFile::read` agrees with `ArmsFile::parse`, resolves
    /// the robot against the file's folder, and its errors name the file.
    #[test]
    fn mutated_arms_files_read_or_fail_cleanly((doc, edits) in case()) {
        let bytes = mutate(doc.get(documents()).as_str(), &edits, dict());
        let path = scratch().join("arms.toml");
        std::fs::write(&path, &bytes).expect("the scratch file is written");
        let read = ArmsFile::read(&path);
        let parsed = std::str::from_utf8(&bytes).ok().map(ArmsFile::parse);
        match (&read, &parsed) {
            (Ok(file), Some(Ok(same))) => {
                // (Compared in their TOML form: a held value may be NaN.)
                let toml = |f: &ArmsFile| f.arms.iter().map(ArmDescription::to_toml).collect::<Vec<_>>();
                prop_assert_eq!(toml(file), toml(same));
                prop_assert_eq!(file.path.as_deref(), Some(path.as_path()));
                prop_assert_eq!(file.robot.clone(), same.robot.as_ref().map(|r| scratch().join(r)));
                check_file(file)?;
            }
            (Err(e), Some(Err(same))) => {
                prop_assert_eq!(e.root().to_string(), same.to_string());
                check_error(e, Some(&path))?;
            }
            (Err(e), None) => check_error(e, Some(&path))?,
            _ => prop_assert!(false, "read and parse disagree: {:?} vs {:?}", read, parsed),
        }
    }
}

#[test]
fn empty_bom_and_garbage_inputs_are_clean_errors() {
    for text in ["", "\u{feff}", "\n", "#", "\u{0}", "[[arm]]", "[[arm]]\nname = \"r\"", "robot = \"x.urdf\"", "[arm]"]
    {
        let e = ArmsFile::parse(text).expect_err(text);
        check_error(&e, None).unwrap();
        check_text(text).unwrap();
    }
    let bom = format!("\u{feff}{}", documents()[0]);
    check_text(&bom).unwrap();
    let missing = scratch().join("missing.toml");
    check_error(&ArmsFile::read(&missing).unwrap_err(), Some(&missing)).unwrap();
    let latin1 = scratch().join("latin1.toml");
    std::fs::write(&latin1, b"robot = \"caf\xe9.urdf\"\n").unwrap();
    check_error(&ArmsFile::read(&latin1).unwrap_err(), Some(&latin1)).unwrap();
}

#[test]
fn huge_and_odd_held_values_are_refused_or_resolved_cleanly() {
    let single = &documents()[1];
    assert!(single.contains("r_wrist_p_joint = 0.0"), "{single}");
    let mut failures = Vec::new();
    for v in TOML_NUMBERS {
        let text = single.replace("r_wrist_p_joint = 0.0", &format!("r_wrist_p_joint = {v}"));
        if let Err(e) = check_text(&text) {
            failures.push(format!("{v}: {e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn duplicated_names_are_clean_errors() {
    let text = &documents()[0];
    let twice = text.replace("name = \"left\"", "name = \"right\"");
    let e = ArmsFile::parse(&twice).unwrap_err();
    assert!(matches!(e, ArmError::DuplicateArm(ref n) if n == "right"), "{e}");
    // Two arms where one is expected, a key given twice, the same joint twice.
    check_error(&ArmDescription::from_toml(text).unwrap_err(), None).unwrap();
    let single = &documents()[1];
    let key_twice = single.replacen("name = ", "name = \"x\"\nname = ", 1);
    check_error(&ArmsFile::parse(&key_twice).unwrap_err(), None).unwrap();
    let joint_twice = single.replace("\"r_shoulder_r_joint\"", "\"r_shoulder_p_joint\"");
    let d = ArmDescription::from_toml(&joint_twice).unwrap();
    check_description(&d).unwrap();
    assert!(Arm::new(common::model(), &d).is_err());
}
