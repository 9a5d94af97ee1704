//! Structure-aware mutation of text documents for proptest fuzzing of ikseed's readers (URDF,
//! SRDF, scenario, arms, environment and CSV files): a valid document, a list of random edits
//! (structural units deleted, duplicated, replaced or swapped; byte ranges deleted, duplicated or
//! swapped; tokens and bytes inserted; numbers made extreme; quoted values exchanged; the text
//! cut short), the mutant. Each format gives a [`Dict`]: how to find its units, where they start,
//! the tokens and numbers to insert. Shared by the fuzz tests of every layer (feature `proptest`).

#![allow(missing_docs)]

use proptest::prelude::*;
use proptest::sample::Index;

/// The structural units of a document: byte ranges and their kinds.
pub type Units = Vec<(usize, usize, u8)>;

/// What the mutations know of a format: its structural units (XML elements and attributes,
/// TOML tables and lines; each with its kind, as a structural edit pairs units of one kind),
/// where units start (`<` of an XML element, the start of a line), the
/// tokens they insert and the values numbers become.
#[derive(Debug)]
pub struct Dict {
    pub units: fn(&[u8]) -> Units,
    pub boundary: u8,
    pub tokens: Vec<String>,
    pub numbers: &'static [&'static str],
}

/// The tokens every TOML fuzz test inserts: structure, quotes and escapes, odd characters and
/// values. A format's own keys and names go beside them ([`toml_dict`]).
pub const TOML_TOKENS: &[&str] = &[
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
    "",
    "unknown = 1\n",
    "\t",
    "\\uD800",
    "\\U0010FFFF",
    "-inf",
    "0o7",
    "0b1",
    "1_000",
    "1979-05-27T07:32:00Z",
    "false",
    "[1, 2]",
];

/// The values numbers of a TOML document become: extremes, non-finite and malformed numbers,
/// other types.
pub const TOML_NUMBERS: &[&str] = &[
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
    "+nan",
    "+inf",
    "1.7976931348623157e308",
    "-1e309",
    "1e-320",
    "-0",
    "0.0",
    "1e30",
    "2",
    "-1",
    "0o17",
    "0b11",
    "1__0",
    "+1",
    "--1",
    "9223372036854775807",
    "-9223372036854775809",
    "18446744073709551615",
    "18446744073709551616",
    "1000001",
    "07:32:00",
    "\"1\"",
    "[1, 2, 3, 4]",
    "1e300",
    "1e200",
    "1e155",
    "1e-10",
    "1e-300",
    "[1.0, 2.0, 3.0, 4.0]",
];

/// The dictionary of a TOML format: [`TOML_TOKENS`], the format's own tokens and two long
/// strings, TOML units ([`toml_units`]) starting at line starts, [`TOML_NUMBERS`].
pub fn toml_dict(own: &[&str]) -> Dict {
    let mut tokens: Vec<String> = TOML_TOKENS.iter().chain(own).map(|s| s.to_string()).collect();
    tokens.push("x".repeat(300));
    tokens.push("ü".repeat(2000));
    Dict { units: toml_units, boundary: b'\n', tokens, numbers: TOML_NUMBERS }
}

/// A fuzz case: which of a test's valid documents, and the edits made to it.
pub fn case() -> impl Strategy<Value = (Index, Vec<Mutation>)> {
    (any::<Index>(), mutations())
}

/// What a structural edit does with unit `which` and unit `other`.
#[derive(Clone, Copy, Debug)]
pub enum UnitOp {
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
pub enum Mutation {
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

pub fn range_len() -> impl Strategy<Value = usize> {
    prop_oneof![4 => 1usize..8, 3 => 1usize..200, 1 => 1usize..5000]
}

pub fn mutation() -> impl Strategy<Value = Mutation> {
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
pub fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop_oneof![3 => prop::collection::vec(mutation(), 1..4), 1 => prop::collection::vec(mutation(), 1..12)]
}

/// The byte ranges of the numbers of a document: runs of digits, signs, points and exponents
/// that start with a digit (or a sign or point before one) and not inside a word.
pub fn number_spans(doc: &[u8]) -> Vec<(usize, usize)> {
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
pub fn value_spans(doc: &[u8]) -> Vec<(usize, usize)> {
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
pub fn snap(doc: &[u8], pos: usize, boundary: u8) -> usize {
    let pos = pos.min(doc.len());
    match doc[pos..].iter().position(|&b| b == boundary) {
        // A line starts after its newline; an element at its `<`.
        Some(k) if boundary == b'\n' => pos + k + 1,
        Some(k) => pos + k,
        None => doc.len(),
    }
}

pub fn apply(doc: &mut Vec<u8>, m: &Mutation, dict: &Dict) {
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

pub fn mutate(doc: &str, edits: &[Mutation], dict: &Dict) -> Vec<u8> {
    let mut bytes = doc.as_bytes().to_vec();
    for m in edits {
        apply(&mut bytes, m, dict);
    }
    bytes
}

/// The tables (kind 0: a header line and the lines up to the next header) and lines (kind 1)
/// of a TOML document.
pub fn toml_units(doc: &[u8]) -> Vec<(usize, usize, u8)> {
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
