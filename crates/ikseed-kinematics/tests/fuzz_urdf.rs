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

// The mutation engine: `ikseed_fs::mutate`, shared by the fuzz tests of every layer.
use ikseed_fs::mutate::*;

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
