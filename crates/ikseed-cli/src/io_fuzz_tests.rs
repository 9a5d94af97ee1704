//! Proptest fuzzing of the CSV reader (issue 31), on stable Rust with a bounded number of cases:
//! valid tables under random structure-aware mutations (lines and cells deleted, duplicated,
//! swapped; numbers made extreme; tokens and bytes inserted), and random tables written the way
//! the command line writes them and read back. `Table::parse` never panics; a table it returns
//! has rows as long as its header and unique, non-empty names; an error names the file; a
//! written table reads back to the same bits.

use super::*;

use proptest::prelude::*;
use proptest::sample::Index;
use std::sync::OnceLock;

/// The path the reader is given (spaces and a non-ASCII letter, as users' paths have).
fn csv_path() -> &'static Path {
    Path::new("fuzz data/joints tablé.csv")
}

/// Valid tables: comments, blank lines, spaces around cells, Windows line ends, a byte-order
/// mark, exponents and signed zeros.
const DOCUMENTS: &[&str] = &[
    "# joints of the right arm\nr_shoulder_p_joint, r_shoulder_r_joint, r_elbow_joint\n0.1, -0.2, 1.5\n\n-1e-3,0,3.14159\n  # indented comment, with, commas\n-0.0 ,2.5e2, 7\n",
    "\u{feff}x,y,z,qx,qy,qz,qw\r\n0.3,-0.25,-0.1,0,0,0,1\r\n0.35,-0.2,-0.05,0.0,0.7071067811865476,0.0,0.7071067811865476\r\n",
    "a\n1\n2\n\n3\n",
    "base_x_joint,base_y_joint,base_theta_joint,waist_y_joint\n1.0,2.0,3.0,4.0\n5e-324,1.7976931348623157e308,-2.2250738585072014e-308,0.1\n",
];

/// The CSV dictionary: separators, line ends, odd numbers and characters.
fn dict() -> &'static Dict {
    static D: OnceLock<Dict> = OnceLock::new();
    D.get_or_init(|| {
        let mut t: Vec<String> = [
            ",",
            ",,",
            "\n",
            "\r",
            "\r\n",
            "\n\n",
            "\u{0}",
            "\u{b}",
            "\u{c}",
            "\u{85}",
            "\u{2028}",
            "#",
            "\n#",
            "\u{feff}",
            " ",
            "\t",
            "\"",
            "\"a,b\"",
            "nan",
            "NaN",
            "inf",
            "-inf",
            "infinity",
            "1e309",
            "-1e309",
            "1e-400",
            "0x10",
            "1_000",
            "+1",
            ".5",
            "5.",
            "e5",
            "-0",
            "a",
            "r_elbow_joint",
            "é",
            "\u{202e}",
            "𝄞",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        t.push("x".repeat(300));
        t.push("ü".repeat(2000));
        t.push("9".repeat(400));
        Dict { units: csv_units, boundary: b'\n', tokens: t, numbers: NUMBERS }
    })
}

/// Extreme and malformed values a number is replaced with.
const NUMBERS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "5e-324",
    "1e-400",
    "0",
    "-0",
    "+0.0",
    "0x10",
    "1_000",
    "1.",
    ".5",
    "1e",
    "--1",
    "1,5",
    "1 5",
    "",
];

// The mutation engine: `ikseed_fs::mutate`, shared by the fuzz tests of every layer.
use ikseed_fs::mutate::*;

/// The lines (kind 1) and cells (kind 2) of a CSV document.
fn csv_units(doc: &[u8]) -> Vec<(usize, usize, u8)> {
    let mut units = Vec::new();
    let (mut line, mut cell) = (0, 0);
    for (i, &b) in doc.iter().enumerate() {
        if b == b',' || b == b'\n' {
            units.push((cell, i, 2));
            cell = i + 1;
        }
        if b == b'\n' {
            units.push((line, i + 1, 1));
            line = i + 1;
        }
    }
    if line < doc.len() {
        units.push((line, doc.len(), 1));
        units.push((cell, doc.len(), 2));
    }
    units
}

/// The structure every table the reader returns has.
fn check_table(t: &Table, path: &Path) -> Result<(), TestCaseError> {
    prop_assert_eq!(t.path.as_path(), path);
    prop_assert!(!t.header.is_empty());
    for (i, h) in t.header.iter().enumerate() {
        prop_assert!(!h.is_empty(), "column {} has an empty name", i + 1);
        prop_assert!(!t.header[..i].contains(h), "column {:?} appears twice", h);
        prop_assert_eq!(h.trim(), h.as_str(), "a name with spaces around it");
        prop_assert_eq!(t.column(h).ok(), Some(i));
    }
    for (k, row) in t.rows.iter().enumerate() {
        prop_assert_eq!(row.len(), t.header.len(), "row {} has {} values for {} columns", k, row.len(), t.header.len());
    }
    Ok(())
}

/// A clean error: it names the file and says something beyond it.
fn check_error(e: &anyhow::Error, path: &Path) -> Result<(), TestCaseError> {
    let msg = format!("{e:#}");
    let shown = path.display().to_string();
    prop_assert!(msg.contains(&shown), "the error does not name the file: {}", msg);
    prop_assert!(!msg.replacen(&shown, "", 1).trim_matches([':', ' ']).is_empty(), "an empty message: {}", msg);
    Ok(())
}

fn check_text(text: &str) -> Result<(), TestCaseError> {
    match Table::parse(text, csv_path()) {
        Ok(t) => check_table(&t, csv_path()),
        Err(e) => check_error(&e, csv_path()),
    }
}

fn case() -> impl Strategy<Value = (Index, Vec<Mutation>)> {
    (any::<Index>(), mutations())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20000))]

    /// Mutated CSV text: never a panic; a table has rows as long as its header and unique,
    /// non-empty names; an error names the file.
    #[test]
    fn mutated_tables_parse_or_fail_cleanly((doc, edits) in case()) {
        let doc: &str = doc.get::<&str>(DOCUMENTS);
        let bytes = mutate(doc, &edits, dict());
        check_text(&String::from_utf8_lossy(&bytes))?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20000))]

    /// Mutated CSV text: no column name of a table holds a control character (a '\r' of a
    /// line end, a NUL), which no joint or column is named with.
    #[test]
    fn mutated_tables_have_no_control_characters_in_names((doc, edits) in case()) {
        let doc: &str = doc.get::<&str>(DOCUMENTS);
        let bytes = mutate(doc, &edits, dict());
        if let Ok(t) = Table::parse(&String::from_utf8_lossy(&bytes), csv_path()) {
            for h in &t.header {
                prop_assert!(!h.chars().any(char::is_control), "the column name {:?} holds a control character", h);
            }
        }
    }
}

/// A column name as a user writes one: not empty, no comma, no control character, no spaces
/// around it, and not starting with `#` (a comment).
fn column_name() -> impl Strategy<Value = String> {
    "[A-Za-z_é][A-Za-z0-9_/. :#é-]{0,15}".prop_map(|s| s.trim_end().to_string())
}

/// Lines the reader skips.
fn filler() -> impl Strategy<Value = Vec<&'static str>> {
    prop::collection::vec(
        prop::sample::select(vec!["", "   ", "\t", "# a comment", "  # a comment, with, commas", "#"]),
        0..3,
    )
}

/// Finite numbers of every kind: normal, subnormal, zeros of both signs, the extremes.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => prop::num::f64::POSITIVE | prop::num::f64::NEGATIVE | prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
        1 => prop::sample::select(vec![0.0, -0.0, f64::MAX, f64::MIN, f64::MIN_POSITIVE, 5e-324, -5e-324, 1.0 / 3.0]),
    ]
}

/// A random table: names, rows of finite numbers, and the skipped lines before each line.
#[derive(Clone, Debug)]
struct RandomTable {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
    fillers: Vec<Vec<&'static str>>,
    spaces: bool,
    bom: bool,
    final_line_end: bool,
}

fn random_table() -> impl Strategy<Value = RandomTable> {
    prop::collection::btree_set(column_name(), 1..8)
        .prop_flat_map(|names| {
            let n = names.len();
            (
                Just(names.into_iter().collect::<Vec<_>>()),
                prop::collection::vec(prop::collection::vec(finite(), n), 0..12),
            )
        })
        .prop_flat_map(|(header, rows)| {
            let lines = rows.len() + 2;
            (
                Just(header),
                Just(rows),
                prop::collection::vec(filler(), lines),
                any::<bool>(),
                any::<bool>(),
                any::<bool>(),
            )
        })
        .prop_map(|(header, rows, fillers, spaces, bom, final_line_end)| RandomTable {
            header,
            rows,
            fillers,
            spaces,
            bom,
            final_line_end,
        })
}

/// The table as CSV text, with `line_end(i)` after line `i`.
fn write_table(t: &RandomTable, line_end: impl Fn(usize) -> &'static str) -> String {
    let sep = if t.spaces { " , " } else { "," };
    let mut lines: Vec<String> = Vec::new();
    let push_fillers = |lines: &mut Vec<String>, k: usize| lines.extend(t.fillers[k].iter().map(|s| s.to_string()));
    push_fillers(&mut lines, 0);
    lines.push(t.header.join(sep));
    for (k, row) in t.rows.iter().enumerate() {
        push_fillers(&mut lines, k + 1);
        lines.push(row.iter().map(|&x| num(x)).collect::<Vec<_>>().join(sep));
    }
    push_fillers(&mut lines, t.rows.len() + 1);
    let mut text = String::from(if t.bom { "\u{feff}" } else { "" });
    for (i, l) in lines.iter().enumerate() {
        text.push_str(l);
        if i + 1 < lines.len() || t.final_line_end {
            text.push_str(line_end(i));
        }
    }
    text
}

fn check_round_trip(t: &RandomTable, text: &str) -> Result<(), TestCaseError> {
    let back = Table::parse(text, csv_path()).map_err(|e| TestCaseError::fail(format!("{e:#}\n{text:?}")))?;
    prop_assert_eq!(&back.header, &t.header, "{:?}", text);
    prop_assert_eq!(back.rows.len(), t.rows.len(), "{:?}", text);
    for (a, b) in back.rows.iter().zip(&t.rows) {
        let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(a), bits(b), "{:?}", text);
    }
    Ok(())
}

/// The line ends of a file: all `\n`, all `\r\n`, or a mix of the two.
fn unix_or_windows() -> impl Strategy<Value = Vec<&'static str>> {
    prop_oneof![
        Just(vec!["\n"]),
        Just(vec!["\r\n"]),
        prop::collection::vec(prop::sample::select(vec!["\n", "\r\n"]), 1..40),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10000))]

    /// A table written with `{:?}` numbers, `\n` or `\r\n` line ends (or both), blank and
    /// comment lines reads back to the same header and the same bits.
    #[test]
    fn written_tables_read_back_to_the_same_bits(t in random_table(), ends in unix_or_windows()) {
        let text = write_table(&t, |i| ends[i % ends.len()]);
        check_round_trip(&t, &text)?;
    }

    /// The same with `\r` line ends (old Mac files; some spreadsheet exports), alone or mixed
    /// with the others.
    #[test]
    fn written_tables_with_cr_line_ends_read_back_to_the_same_bits(
        t in random_table(),
        ends in prop_oneof![
            Just(vec!["\r"]),
            prop::collection::vec(prop::sample::select(vec!["\n", "\r\n", "\r"]), 1..40),
        ],
    ) {
        let text = write_table(&t, |i| ends[i % ends.len()]);
        check_round_trip(&t, &text)?;
    }
}

#[test]
fn empty_bom_and_blank_inputs_are_clean_errors() {
    for text in [
        "",
        "\u{feff}",
        "\n",
        "\r\n",
        "\r",
        "   \n\t\n",
        "# only a comment\n",
        "\u{feff}# comment\n",
        "\u{feff}\u{feff}",
    ] {
        match Table::parse(text, csv_path()) {
            // A second byte-order mark is a character of a name; anything else is an error.
            Ok(t) => assert_eq!(text, "\u{feff}\u{feff}", "{text:?} gives {t:?}"),
            Err(e) => check_error(&e, csv_path()).unwrap(),
        }
    }
    // A file that is not there, and one that is not UTF-8.
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.csv");
    check_error(&Table::read(&missing).unwrap_err(), &missing).unwrap();
    let latin1 = dir.path().join("latin1.csv");
    std::fs::write(&latin1, b"caf\xe9\n1\n").unwrap();
    check_error(&Table::read(&latin1).unwrap_err(), &latin1).unwrap();
}

#[test]
fn huge_and_odd_numbers_are_read_or_refused_cleanly() {
    for v in NUMBERS {
        let text = format!("a,b\n1,{v}\n");
        check_text(&text).unwrap();
    }
    let huge = format!("a\n{}\n", "9".repeat(100_000));
    let t = Table::parse(&huge, csv_path()).unwrap();
    assert_eq!(t.rows, [[f64::INFINITY]]);
    let t = Table::parse(&format!("a\n0.{}1\n", "0".repeat(100_000)), csv_path()).unwrap();
    assert_eq!(t.rows[0][0].to_bits(), 0);
    let long_name = "n".repeat(100_000);
    let t = Table::parse(&format!("{long_name}\n1\n"), csv_path()).unwrap();
    assert_eq!(t.header, [long_name]);
}

#[test]
fn duplicated_names_are_clean_errors() {
    for text in ["a,a\n1,2\n", "a, a\n1,2\n", "a,b,a\n", "# c\n\nx,y,x\n1,2,3\n", "\u{feff}a,a\n"] {
        let e = Table::parse(text, csv_path()).unwrap_err();
        check_error(&e, csv_path()).unwrap();
        assert!(format!("{e:#}").contains("twice"), "{text:?}: {e:#}");
    }
}
