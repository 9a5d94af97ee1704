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
use proptest::sample::Index;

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
        let mut t: Vec<String> = [
            "[",
            "]",
            "[[",
            "]]",
            "=",
            "\"",
            "'",
            "\"\"\"",
            "'''",
            "{",
            "}",
            ",",
            ".",
            "#",
            "\n",
            "\r",
            "\r\n",
            "\\",
            "\\u0000",
            "\u{0}",
            "\u{feff}",
            "é",
            "\u{202e}",
            "𝄞",
            "nan",
            "inf",
            "-1e309",
            "1e308",
            "0x10",
            "true",
            "[]",
            "{}",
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
            "unknown = 1\n",
            "right",
            "left",
            "",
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
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        t.push("x".repeat(300));
        t.push("ü".repeat(2000));
        Dict { units: toml_units, boundary: b'\n', tokens: t, numbers: NUMBERS }
    })
}

/// Extreme and malformed values a number is replaced with.
const NUMBERS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e309",
    "5e-324",
    "0",
    "-0.0",
    "1",
    "0.087",
    "3.2",
    "-3.2",
    "0x10",
    "1_000",
    "1.",
    ".5",
    "1e",
    "9223372036854775808",
    "1979-05-27",
    "true",
    "\"0\"",
    "[]",
    "{}",
    "",
];

// ---- The mutation engine (the same in every fuzz test file of the workspace) ----

/// The structural units of a document: byte ranges and their kinds.
type Units = Vec<(usize, usize, u8)>;

/// What the mutations know of a format: its structural units (XML elements and attributes,
/// TOML tables and lines; each with its kind, as a structural edit pairs units of one kind),
/// where units start (`<` of an XML element, the start of a line), the
/// tokens they insert and the values numbers become.
struct Dict {
    units: fn(&[u8]) -> Units,
    boundary: u8,
    tokens: Vec<String>,
    numbers: &'static [&'static str],
}

/// What a structural edit does with unit `which` and unit `other`.
#[derive(Clone, Copy, Debug)]
enum UnitOp {
    Delete,
    /// A copy of `which` goes before `other`.
    Duplicate,
    /// `which` becomes a copy of `other`.
    Replace,
    /// `which` and `other` trade places (when they do not overlap).
    Swap,
}

/// One edit of a document. Positions are `Index`es into the document as it is when the edit
/// applies, so that they stay in range and shrink well; `aligned` edits snap their ends to unit
/// boundaries (whole elements or lines), which keeps far more mutants parseable.
#[derive(Clone, Debug)]
enum Mutation {
    Unit {
        op: UnitOp,
        which: Index,
        other: Index,
    },
    Delete {
        at: Index,
        len: usize,
        aligned: bool,
    },
    Duplicate {
        from: Index,
        len: usize,
        to: Index,
        aligned: bool,
    },
    Swap {
        a: Index,
        b: Index,
        len: usize,
        aligned: bool,
    },
    InsertToken {
        at: Index,
        token: Index,
        aligned: bool,
    },
    InsertBytes {
        at: Index,
        bytes: Vec<u8>,
    },
    /// A number becomes an extreme or malformed one.
    ReplaceNumber {
        which: Index,
        value: Index,
    },
    /// A quoted value becomes another quoted value of the document (a name, a type, a list).
    CopyValue {
        which: Index,
        from: Index,
    },
    /// A quoted value becomes a token.
    ReplaceValue {
        which: Index,
        token: Index,
    },
    Truncate {
        at: Index,
    },
}

fn range_len() -> impl Strategy<Value = usize> {
    prop_oneof![4 => 1usize..8, 3 => 1usize..200, 1 => 1usize..5000]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let ix = any::<Index>;
    // Most byte-range edits keep to unit boundaries.
    let aligned = || prop::bool::weighted(0.75);
    let op = prop_oneof![Just(UnitOp::Delete), Just(UnitOp::Duplicate), Just(UnitOp::Replace), Just(UnitOp::Swap)];
    prop_oneof![
        8 => (op, ix(), ix()).prop_map(|(op, which, other)| Mutation::Unit { op, which, other }),
        3 => (ix(), range_len(), aligned()).prop_map(|(at, len, aligned)| Mutation::Delete { at, len, aligned }),
        3 => (ix(), range_len(), ix(), aligned())
            .prop_map(|(from, len, to, aligned)| Mutation::Duplicate { from, len, to, aligned }),
        1 => (ix(), ix(), range_len(), aligned()).prop_map(|(a, b, len, aligned)| Mutation::Swap { a, b, len, aligned }),
        4 => (ix(), ix(), aligned()).prop_map(|(at, token, aligned)| Mutation::InsertToken { at, token, aligned }),
        1 => (ix(), prop::collection::vec(any::<u8>(), 1..8)).prop_map(|(at, bytes)| Mutation::InsertBytes { at, bytes }),
        5 => (ix(), ix()).prop_map(|(which, value)| Mutation::ReplaceNumber { which, value }),
        4 => (ix(), ix()).prop_map(|(which, from)| Mutation::CopyValue { which, from }),
        2 => (ix(), ix()).prop_map(|(which, token)| Mutation::ReplaceValue { which, token }),
        1 => ix().prop_map(|at| Mutation::Truncate { at }),
    ]
}

/// A list of mutations: mostly a few (each one breaks a document often enough), sometimes many.
fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop_oneof![3 => prop::collection::vec(mutation(), 1..4), 1 => prop::collection::vec(mutation(), 1..12)]
}

/// The byte ranges of the numbers of a document: runs of digits, signs, points and exponents
/// that start with a digit (or a sign or point before one) and not inside a word.
fn number_spans(doc: &[u8]) -> Vec<(usize, usize)> {
    let numeric = |b: u8| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E' | b'_');
    let mut spans = Vec::new();
    let mut i = 0;
    while i < doc.len() {
        let starts = doc[i].is_ascii_digit()
            || (matches!(doc[i], b'-' | b'+' | b'.') && doc.get(i + 1).is_some_and(u8::is_ascii_digit));
        let in_word = i > 0 && (doc[i - 1].is_ascii_alphanumeric() || doc[i - 1] == b'_');
        if starts && !in_word {
            let mut j = i + 1;
            while j < doc.len() && numeric(doc[j]) {
                j += 1;
            }
            spans.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

/// The byte ranges inside double quotes (on one line).
fn value_spans(doc: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < doc.len() {
        if doc[i] == b'"' {
            match doc[i + 1..].iter().position(|&b| b == b'"' || b == b'\n') {
                Some(k) if doc[i + 1 + k] == b'"' => {
                    spans.push((i + 1, i + 1 + k));
                    i += k + 2;
                }
                _ => i += 1,
            }
        } else {
            i += 1;
        }
    }
    spans
}

/// `pos`, moved forward to the next unit boundary (or the end).
fn snap(doc: &[u8], pos: usize, boundary: u8) -> usize {
    let pos = pos.min(doc.len());
    match doc[pos..].iter().position(|&b| b == boundary) {
        // A line starts after its newline; an element at its `<`.
        Some(k) if boundary == b'\n' => pos + k + 1,
        Some(k) => pos + k,
        None => doc.len(),
    }
}

fn apply(doc: &mut Vec<u8>, m: &Mutation, dict: &Dict) {
    let n = doc.len();
    let pos = |i: &Index| i.index(n + 1);
    let range = |at: &Index, len: usize, aligned: bool, doc: &[u8]| {
        let a = pos(at);
        if aligned {
            let a = snap(doc, a, dict.boundary);
            (a, snap(doc, (a + len).min(n), dict.boundary).max(a))
        } else {
            (a, (a + len).min(n))
        }
    };
    let point = |at: &Index, aligned: bool, doc: &[u8]| {
        if aligned { snap(doc, pos(at), dict.boundary) } else { pos(at) }
    };
    match m {
        Mutation::Unit { op, which, other } => {
            let units = (dict.units)(doc);
            if units.is_empty() {
                return;
            }
            let (a, b, kind) = *which.get(&units);
            let same: Vec<(usize, usize)> = units.iter().filter(|u| u.2 == kind).map(|u| (u.0, u.1)).collect();
            let (c, d) = *other.get(&same);
            match op {
                UnitOp::Delete => {
                    doc.drain(a..b);
                }
                UnitOp::Duplicate => {
                    let piece = doc[a..b].to_vec();
                    doc.splice(c..c, piece);
                }
                UnitOp::Replace => {
                    let piece = doc[c..d].to_vec();
                    doc.splice(a..b, piece);
                }
                UnitOp::Swap => {
                    let ((p, q), (r, t)) = if a <= c { ((a, b), (c, d)) } else { ((c, d), (a, b)) };
                    if q <= r {
                        let first = doc[p..q].to_vec();
                        let second = doc[r..t].to_vec();
                        doc.splice(r..t, first);
                        doc.splice(p..q, second);
                    }
                }
            }
        }
        Mutation::Delete { at, len, aligned } => {
            let (a, b) = range(at, *len, *aligned, doc);
            doc.drain(a..b);
        }
        Mutation::Duplicate { from, len, to, aligned } => {
            let (a, b) = range(from, *len, *aligned, doc);
            let piece = doc[a..b].to_vec();
            let t = point(to, *aligned, doc);
            doc.splice(t..t, piece);
        }
        Mutation::Swap { a, b, len, aligned } => {
            let (mut p, mut q) = (point(a, *aligned, doc), point(b, *aligned, doc));
            if p > q {
                std::mem::swap(&mut p, &mut q);
            }
            let l = (*len).min(q - p).min(n - q);
            if l > 0 {
                let (left, right) = doc.split_at_mut(q);
                left[p..p + l].swap_with_slice(&mut right[..l]);
            }
        }
        Mutation::InsertToken { at, token, aligned } => {
            let a = point(at, *aligned, doc);
            doc.splice(a..a, token.get(&dict.tokens).bytes());
        }
        Mutation::InsertBytes { at, bytes } => {
            let a = pos(at);
            doc.splice(a..a, bytes.iter().copied());
        }
        Mutation::ReplaceNumber { which, value } => {
            let spans = number_spans(doc);
            if !spans.is_empty() {
                let (a, b) = *which.get(&spans);
                doc.splice(a..b, value.get(dict.numbers).bytes());
            }
        }
        Mutation::CopyValue { which, from } => {
            let spans = value_spans(doc);
            if !spans.is_empty() {
                let (a, b) = *which.get(&spans);
                let (c, d) = *from.get(&spans);
                let v = doc[c..d].to_vec();
                doc.splice(a..b, v);
            }
        }
        Mutation::ReplaceValue { which, token } => {
            let spans = value_spans(doc);
            if !spans.is_empty() {
                let (a, b) = *which.get(&spans);
                doc.splice(a..b, token.get(&dict.tokens).bytes());
            }
        }
        Mutation::Truncate { at } => {
            let a = pos(at);
            doc.truncate(a);
        }
    }
}

fn mutate(doc: &str, edits: &[Mutation], dict: &Dict) -> Vec<u8> {
    let mut bytes = doc.as_bytes().to_vec();
    for m in edits {
        apply(&mut bytes, m, dict);
    }
    bytes
}

// ---- End of the mutation engine ----

/// The tables (kind 0: a header line and the lines up to the next header) and lines (kind 1)
/// of a TOML document.
fn toml_units(doc: &[u8]) -> Vec<(usize, usize, u8)> {
    let mut lines = Vec::new();
    let mut start = 0;
    for (i, &b) in doc.iter().enumerate() {
        if b == b'\n' {
            lines.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < doc.len() {
        lines.push((start, doc.len()));
    }
    let header = |&(a, b): &(usize, usize)| doc[a..b].iter().find(|c| !c.is_ascii_whitespace()) == Some(&b'[');
    let mut units: Vec<(usize, usize, u8)> = lines.iter().map(|&(a, b)| (a, b, 1)).collect();
    let heads: Vec<usize> = lines.iter().filter(|l| header(l)).map(|l| l.0).collect();
    for (k, &a) in heads.iter().enumerate() {
        units.push((a, heads.get(k + 1).copied().unwrap_or(doc.len()), 0));
    }
    units
}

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

fn case() -> impl Strategy<Value = (Index, Vec<Mutation>)> {
    (any::<Index>(), mutations())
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
    for v in NUMBERS {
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
