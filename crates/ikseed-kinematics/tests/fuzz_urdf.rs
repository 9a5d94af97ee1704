//! Proptest fuzzing of the URDF reader (issue 31), on stable Rust with a bounded number of cases:
//! valid URDFs (a small one with every single-DOF joint kind and a chain of mimics, the bundled
//! Seednoid and Panda) under random structure-aware mutations. The reader never panics; it
//! returns a model or a clean error (one that names the file when it read one); a model it
//! returns has ordered, non-NaN limits, finite zero-configuration FK (whole tree and compiled
//! chains) and samples configurations inside its limits.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ikseed_kinematics::{Chain, LoadOptions, Model, ModelError, VirtualBase};
use proptest::prelude::*;
use proptest::sample::Index;

/// A small valid URDF: revolute, prismatic, continuous and fixed joints, a mimic of a mimic,
/// collision shapes of every kind, visual and inertial elements.
const SMALL: &str = r#"<?xml version="1.0"?>
<robot name="fuzzbot">
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="2.5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <link name="l1"><collision><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
  <link name="l2"><collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.04"/></geometry></collision></link>
  <link name="l3"><collision><geometry><mesh filename="package://fuzz/meshes/l3.stl" scale="1 1 1"/></geometry></collision></link>
  <link name="l4"/>
  <link name="l5"/>
  <link name="tool"/>
  <joint name="rev" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="1.5"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>
  <joint name="pri" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.4" effort="100" velocity="0.5"/>
  </joint>
  <joint name="cont" type="continuous">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.2 0" rpy="0 0.3 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="mim" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.25 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="rev" multiplier="-0.5" offset="0.1"/>
  </joint>
  <joint name="mim2" type="prismatic">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.1"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/>
    <mimic joint="mim" multiplier="2" offset="0"/>
  </joint>
  <joint name="fix" type="fixed">
    <parent link="l5"/><child link="tool"/>
    <origin xyz="0 0 0.05" rpy="3.141592653589793 0 -1.5707963267948966"/>
  </joint>
</robot>
"#;

/// The documents the mutations start from.
fn documents() -> &'static [(String, String)] {
    static DOCS: OnceLock<Vec<(String, String)>> = OnceLock::new();
    DOCS.get_or_init(|| {
        let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/robots");
        let mut docs = vec![("small".to_string(), SMALL.to_string())];
        for file in ["seednoid/seednoid.urdf", "panda/panda.urdf"] {
            let text = std::fs::read_to_string(robots.join(file)).expect("a bundled URDF");
            docs.push((file.to_string(), text));
        }
        for (name, text) in &docs {
            Model::from_urdf_str(text, &LoadOptions::default()).unwrap_or_else(|e| panic!("{name} loads: {e}"));
        }
        docs
    })
}

/// The URDF dictionary: XML structure, URDF fragments, odd numbers and characters.
fn dict() -> &'static Dict {
    static D: OnceLock<Dict> = OnceLock::new();
    D.get_or_init(|| {
        let mut t: Vec<String> = [
            "<",
            ">",
            "\"",
            "'",
            "/>",
            "</",
            "</joint>",
            "</link>",
            "</robot>",
            "<link name=\"x\"/>",
            "<link name=\"base\"/>",
            "<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"x\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>",
            "<joint name=\"rev\" type=\"continuous\"><parent link=\"tool\"/><child link=\"l1\"/></joint>",
            "<mimic joint=\"rev\"/>",
            "<mimic joint=\"mim2\" multiplier=\"1e308\" offset=\"-1e308\"/>",
            "<mimic joint=\"fix\"/>",
            "<limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/>",
            "<limit/>",
            "<axis xyz=\"0 0 0\"/>",
            "<axis xyz=\"nan 0 1\"/>",
            "<origin xyz=\"1e308 1e308 1e308\" rpy=\"1e308 0 0\"/>",
            "<origin xyz=\"0 0\"/>",
            " type=\"planar\"",
            " type=\"floating\"",
            " type=\"spherical\"",
            " type=\"fixed\"",
            " type=\"bogus\"",
            "planar",
            "floating",
            "spherical",
            "fixed",
            "continuous",
            "prismatic",
            "revolute",
            "world",
            "base_x_joint",
            "base_theta_link",
            "0 0 0",
            "1 0",
            "1 0 0 0",
            "package://nowhere/x.stl",
            " name=\"\"",
            " name=\"rev\"",
            " name=\"l1\"",
            "<!--",
            "-->",
            "<![CDATA[",
            "]]>",
            "<?xml version=\"1.0\"?>",
            "<!DOCTYPE robot>",
            "&amp;",
            "&#0;",
            "&#x10FFFF;",
            "&bogus;",
            "nan",
            "NaN",
            "inf",
            "-inf",
            "-1e309",
            "1e308",
            "1e-320",
            "0x10",
            "-0",
            "[",
            "]]",
            "=",
            "\u{0}",
            "\r",
            "\r\n",
            "\t",
            " ",
            "\u{feff}",
            "é",
            "\u{202e}",
            "𝄞",
            "\u{fffd}",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        t.push("x".repeat(300));
        t.push("ü".repeat(2000));
        t.push("1".repeat(400));
        Dict { units: xml_units, boundary: b'<', tokens: t, numbers: NUMBERS }
    })
}

/// Extreme values a number is replaced with.
const NUMBERS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "-1.7976931348623157e308",
    "1e309",
    "-1e309",
    "1e-320",
    "4.9e-324",
    "0",
    "-0",
    "0.0",
    "1e30",
    "-1e30",
    "0x10",
    "1_000",
    "+1",
    "1.",
    ".5",
    "1e",
    "--1",
    "18446744073709551616",
    "",
    "1 2",
    "1,2",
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

/// The elements (kind 0) and attributes (kind 1) of an XML document (none when it does not
/// parse).
fn xml_units(doc: &[u8]) -> Vec<(usize, usize, u8)> {
    let Ok(text) = std::str::from_utf8(doc) else { return Vec::new() };
    let Ok(xml) = roxmltree::Document::parse(text) else { return Vec::new() };
    let mut units = Vec::new();
    for node in xml.descendants().filter(|n| n.is_element()) {
        let r = node.range();
        units.push((r.start, r.end, 0));
        for attr in node.attributes() {
            let r = attr.range();
            units.push((r.start, r.end, 1));
        }
    }
    units
}

/// A rough XML nesting depth: deep nesting is fuzzed separately, these cases stay below 50.
fn nesting_depth(doc: &[u8]) -> usize {
    let (mut depth, mut max) = (0usize, 0usize);
    for w in doc.windows(2) {
        match w {
            [b'<', b'/'] => depth = depth.saturating_sub(1),
            [b'/', b'>'] => depth = depth.saturating_sub(1),
            [b'<', c] if c.is_ascii_alphabetic() || *c == b'_' || *c >= 0x80 => {
                depth += 1;
                max = max.max(depth);
            }
            _ => {}
        }
    }
    max
}

/// A directory for the files of the file-reading cases (one file per test).
fn scratch() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("ikseed-fuzz-urdf-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("a scratch directory");
        d
    })
}

/// The properties every accepted model keeps.
fn check_model(model: &Model, what: &str) -> Result<(), TestCaseError> {
    let n = model.num_variables();
    prop_assert_eq!(model.lower_limits().len(), n);
    prop_assert_eq!(model.upper_limits().len(), n);
    prop_assert_eq!(model.variables().len(), n);
    for (i, v) in model.variables().iter().enumerate() {
        prop_assert!(
            !v.lower.is_nan() && !v.upper.is_nan() && v.lower <= v.upper,
            "{}: variable '{}' has limits [{:?}, {:?}]",
            what,
            v.name,
            v.lower,
            v.upper
        );
        prop_assert_eq!(v.lower.to_bits(), model.lower_limits()[i].to_bits());
        prop_assert_eq!(v.upper.to_bits(), model.upper_limits()[i].to_bits());
    }
    // FK of the zero configuration, of the whole tree and along a chain to every leaf link.
    let zero = model.zero_configuration();
    let mut buf = model.fk_buffer();
    model.fk_all(&zero, &mut buf);
    for (link, pose) in model.links().iter().zip(buf.links()) {
        prop_assert!(pose.is_finite(), "{}: zero-configuration FK of link '{}' is {:?}", what, link.name, pose);
    }
    for (i, link) in model.links().iter().enumerate() {
        if !link.children.is_empty() {
            continue;
        }
        let id = model.link_id(&link.name).map_err(|e| TestCaseError::fail(format!("{what}: {e}")))?;
        prop_assert_eq!(id.index(), i);
        let chain = Chain::from_root(model, id)
            .map_err(|e| TestCaseError::fail(format!("{what}: no chain to leaf '{}': {e}", link.name)))?;
        let pose = chain.fk(&zero);
        prop_assert!(pose.is_finite(), "{}: chain FK of leaf '{}' at zero is {:?}", what, link.name, pose);
    }
    // Sampling maps [0, 1] into the limits (its documented contract), up to rounding.
    let mut q = vec![0.0; n];
    for u in [0.0, 0.5, 1.0] {
        model.configuration_from_unit(&vec![u; n], &mut q);
        for (v, &x) in model.variables().iter().zip(&q) {
            let (lo, hi) = model.sampling_range(v);
            let tol = 4.0 * f64::EPSILON * (lo.abs() + hi.abs());
            prop_assert!(
                x.is_finite() && x >= v.lower - tol && x <= v.upper + tol,
                "{}: configuration_from_unit({}) gives {} = {:?} outside [{:?}, {:?}]",
                what,
                u,
                v.name,
                x,
                v.lower,
                v.upper
            );
        }
    }
    Ok(())
}

/// Loads `text` with both load options; each result is a model that keeps the properties or a
/// clean error.
fn check_str(text: &str) -> Result<(), TestCaseError> {
    let options = [
        ("default", LoadOptions::default()),
        ("planar virtual base", LoadOptions { virtual_base: Some(VirtualBase::planar()), ..LoadOptions::default() }),
    ];
    for (what, opts) in &options {
        let r = Model::from_urdf_str(text, opts);
        match r {
            Ok(model) => check_model(&model, what)?,
            Err(e) => prop_assert!(!e.to_string().trim().is_empty(), "{}: an empty message for {:?}", what, e),
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` and loads the file: the result agrees with the string reader, and an
/// error names the file.
fn check_file(bytes: &[u8], path: &Path) -> Result<(), TestCaseError> {
    std::fs::write(path, bytes).expect("the scratch file is written");
    let from_file = Model::from_urdf_file(path, &LoadOptions::default());
    let from_str = std::str::from_utf8(bytes).ok().map(|t| Model::from_urdf_str(t, &LoadOptions::default()));
    match (&from_file, &from_str) {
        (Ok(model), Some(Ok(same))) => {
            prop_assert_eq!(model.fingerprint(), same.fingerprint());
            prop_assert_eq!(model.source(), Some(path));
        }
        // The same kind of error (not always the same message: urdf-rs lists the attributes of
        // an element in a hash map's order).
        (Err(e), Some(Err(same))) => {
            prop_assert_eq!(std::mem::discriminant(e.root()), std::mem::discriminant(same), "{} vs {}", e, same)
        }
        (Err(ModelError::InFile { error, .. }), None) => {
            prop_assert!(matches!(**error, ModelError::Io(_)), "invalid UTF-8 gives {}", error)
        }
        _ => prop_assert!(false, "the file and string readers disagree: {:?} vs {:?}", from_file.is_ok(), from_str),
    }
    if let Err(e) = &from_file {
        let msg = e.to_string();
        prop_assert!(msg.contains(&path.display().to_string()), "the error does not name the file: {}", msg);
        prop_assert!(msg.len() > path.display().to_string().len() + 2, "an empty message: {}", msg);
    }
    Ok(())
}

fn case() -> impl Strategy<Value = (Index, Vec<Mutation>)> {
    (any::<Index>(), mutations())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Mutated URDF text: the reader never panics, and what it accepts is a sound model.
    #[test]
    fn mutated_urdfs_load_or_fail_cleanly((doc, edits) in case()) {
        let (_, text) = doc.get(documents());
        let bytes = mutate(text, &edits, dict());
        if nesting_depth(&bytes) > 50 {
            return Ok(());
        }
        check_str(&String::from_utf8_lossy(&bytes))?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Mutated URDF files (raw bytes, invalid UTF-8 included): errors name the file and agree
    /// with the string reader's.
    #[test]
    fn mutated_urdf_files_name_the_file_in_errors((doc, edits) in case()) {
        let (_, text) = doc.get(documents());
        let bytes = mutate(text, &edits, dict());
        if nesting_depth(&bytes) > 50 {
            return Ok(());
        }
        check_file(&bytes, &scratch().join("mutated.urdf"))?;
    }
}

fn load(text: &str) -> Result<Model, ModelError> {
    Model::from_urdf_str(text, &LoadOptions::default())
}

#[test]
fn empty_and_bom_only_inputs_are_clean_errors() {
    for text in [
        "",
        "\u{feff}",
        " ",
        "\n",
        "\u{0}",
        "<",
        "<robot",
        "<robot/>",
        "<robot name=\"r\"/>",
        "\u{feff}<robot name=\"r\"/>",
    ] {
        let e = load(text).expect_err(text);
        assert!(!e.to_string().is_empty(), "{text:?}");
        check_str(text).unwrap();
    }
    let path = scratch().join("empty.urdf");
    for bytes in [&b""[..], b"\xef\xbb\xbf", b"\xff\xfe"] {
        check_file(bytes, &path).unwrap();
    }
}

#[test]
fn a_bom_before_a_valid_urdf_is_read_or_refused_cleanly() {
    check_str(&format!("\u{feff}{SMALL}")).unwrap();
}

#[test]
fn huge_numbers_are_refused_or_give_a_sound_model() {
    let cases = [
        // Non-finite and overflowing limits, origins, axes and mimic coefficients.
        SMALL.replace(r#"lower="-2.5" upper="2.5""#, r#"lower="-1e309" upper="1e309""#),
        SMALL.replace(
            r#"lower="-2.5" upper="2.5""#,
            r#"lower="-1.7976931348623157e308" upper="1.7976931348623157e308""#,
        ),
        SMALL.replace(r#"lower="-0.2" upper="0.4""#, r#"lower="-1e309" upper="1e309""#),
        SMALL.replace(
            r#"lower="-0.2" upper="0.4""#,
            r#"lower="-1.7976931348623157e308" upper="1.7976931348623157e308""#,
        ),
        SMALL.replace(r#"lower="-0.2" upper="0.4""#, r#"lower="-inf" upper="-5""#),
        SMALL.replace(r#"lower="-2.5" upper="2.5""#, r#"lower="nan" upper="2.5""#),
        SMALL.replace(r#"xyz="0 0 0.3""#, r#"xyz="1e309 0 0""#),
        SMALL.replace(r#"xyz="0 0 0.3""#, r#"xyz="1.7976931348623157e308 0 0""#).replace(
            r#"<origin xyz="0.1 0 0" rpy="1.5707963267948966 0 0"/>"#,
            r#"<origin xyz="1.7976931348623157e308 0 0"/>"#,
        ),
        SMALL.replace(r#"rpy="0 0.3 0""#, r#"rpy="1e308 -1e308 1e300""#),
        SMALL.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="1e300 1e300 1e300"/>"#),
        SMALL.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="1e-300 0 0"/>"#),
        SMALL
            .replace(r#"multiplier="-0.5" offset="0.1""#, r#"multiplier="1e308" offset="0.1""#)
            .replace(r#"multiplier="2" offset="0""#, r#"multiplier="1e308" offset="0""#),
        SMALL.replace(r#"multiplier="-0.5" offset="0.1""#, r#"multiplier="1e-320" offset="1e308""#),
        SMALL
            .replace(r#"multiplier="-0.5" offset="0.1""#, r#"multiplier="-0.5" offset="1e308""#)
            .replace(r#"multiplier="2" offset="0""#, r#"multiplier="1e308" offset="1e308""#),
        SMALL.replace(r#"velocity="1.5""#, r#"velocity="1e999""#),
        SMALL.replace(
            r#"<box size="0.2 0.2 0.2"/></geometry></collision>"#,
            r#"<box size="1e309 -1 nan"/></geometry></collision>"#,
        ),
        SMALL.replace("0.3", &"9".repeat(400)),
    ];
    let mut failures = Vec::new();
    for (i, text) in cases.iter().enumerate() {
        if let Err(e) = check_str(text) {
            failures.push(format!("case {i}: {e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn duplicated_names_are_clean_errors() {
    let dup_link = SMALL.replace(r#"<link name="l4"/>"#, r#"<link name="l4"/><link name="l4"/>"#);
    assert!(matches!(load(&dup_link), Err(ModelError::DuplicateLink(n)) if n == "l4"));
    let dup_joint = SMALL.replace(r#"<joint name="mim2""#, r#"<joint name="mim""#);
    assert!(matches!(load(&dup_joint), Err(ModelError::DuplicateJoint(n)) if n == "mim"));
    // A joint named like a planar joint's variable.
    let planar = r#"<robot name="p"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="p" type="planar"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="p/x" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/></joint></robot>"#;
    check_str(planar).unwrap();
    assert!(load(planar).is_err(), "two variables named 'p/x'");
    // The virtual base's names taken by the URDF.
    for name in ["world", "base_x_link", "base_y_link"] {
        let text = SMALL.replace(r#"<link name="l4"/>"#, &format!(r#"<link name="l4"/><link name="{name}"/>"#));
        let e = Model::from_urdf_str(
            &text,
            &LoadOptions { virtual_base: Some(VirtualBase::planar()), ..LoadOptions::default() },
        );
        assert!(e.is_err(), "{name}");
    }
    let text = SMALL.replace(r#"<joint name="cont""#, r#"<joint name="base_x_joint""#);
    check_str(&text).unwrap();
    assert!(
        Model::from_urdf_str(
            &text,
            &LoadOptions { virtual_base: Some(VirtualBase::planar()), ..LoadOptions::default() }
        )
        .is_err()
    );
}
