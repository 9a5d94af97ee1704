//! File helpers of the command line: numeric CSV tables with precise errors, robot loading, and
//! atomic writes (a temporary file in the target's directory, then a rename).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use ikseed::kinematics::{LoadOptions, Model, VirtualBase};

/// A CSV file of numbers with a header row.
#[derive(Debug, Clone)]
pub struct Table {
    /// The file it came from (for error messages).
    pub path: PathBuf,
    /// The column names.
    pub header: Vec<String>,
    /// The rows, each as long as the header.
    pub rows: Vec<Vec<f64>>,
    /// The 1-based line of the file each row is on (for error messages).
    pub lines: Vec<usize>,
}

/// The lines of a text with their 1-based numbers; a line ends at `\n`, `\r\n` or a lone `\r`
/// (old Mac files), none of which is part of it.
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut rest = text;
    let mut n = 0usize;
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        n += 1;
        let (line, tail) = match rest.find(['\n', '\r']) {
            Some(i) => {
                let skip = if rest[i..].starts_with("\r\n") { 2 } else { 1 };
                (&rest[..i], &rest[i + skip..])
            }
            None => (rest, ""),
        };
        rest = tail;
        Some((n, line))
    })
}

/// A cell or name as it may be quoted in an error: control characters escaped.
fn shown(s: &str) -> String {
    if s.chars().any(char::is_control) { s.escape_debug().to_string() } else { s.to_string() }
}

impl Table {
    /// Reads a CSV file whose first line names the columns and whose other lines are numbers.
    /// Blank lines and lines starting with `#` are skipped. Only a regular file of at most
    /// [`ikseed::fs::MAX_INPUT_BYTES`] is read.
    pub fn read(path: &Path) -> Result<Table> {
        let text = ikseed::fs::read_text(path).with_context(|| format!("cannot read {}", path.display()))?;
        Self::parse(&text, path)
    }

    /// Parses CSV text (see [`Table::read`]); `path` names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Table> {
        // A byte-order mark (spreadsheets write one) is not part of the first column's name.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = numbered_lines(text).filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((head_line, head)) = lines.next() else {
            bail!("{}: the file is empty (expected a header line)", path.display());
        };
        let header: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
        for (i, h) in header.iter().enumerate() {
            if h.is_empty() {
                bail!("{}: line {head_line}: column {} has an empty name", path.display(), i + 1);
            }
            if h.chars().any(char::is_control) {
                bail!("{}: line {head_line}: column name \"{}\" holds a control character", path.display(), shown(h));
            }
            if header[..i].contains(h) {
                bail!("{}: line {head_line}: column '{h}' appears twice", path.display());
            }
        }
        let mut rows = Vec::new();
        let mut numbers = Vec::new();
        for (n, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != header.len() {
                bail!(
                    "{}: line {n}: {} values, but the header has {} columns",
                    path.display(),
                    cells.len(),
                    header.len()
                );
            }
            let row = cells
                .iter()
                .zip(&header)
                .map(|(c, h)| {
                    c.parse::<f64>().with_context(|| {
                        format!("{}: line {n}: column '{h}': '{}' is not a number", path.display(), shown(c))
                    })
                })
                .collect::<Result<Vec<f64>>>()?;
            rows.push(row);
            numbers.push(n);
        }
        Ok(Table { path: path.to_path_buf(), header, rows, lines: numbers })
    }

    /// The model variable of every column (a joints table: one column per URDF joint name), or an
    /// error naming the file, the column and the robot.
    pub fn variables(&self, model: &Model) -> Result<Vec<ikseed::kinematics::VarId>> {
        self.header
            .iter()
            .map(|h| {
                model.variable_id(h).map_err(anyhow::Error::from).with_context(|| {
                    format!(
                        "{}: column '{h}' is not a joint variable of the robot '{}'",
                        self.path.display(),
                        model.name()
                    )
                })
            })
            .collect()
    }

    /// The index of a column, or an error naming the file and the column.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column '{name}'", self.path.display()))
    }
}

/// Writes `bytes` to `path` atomically: a reader sees the old file or the new one, never a part,
/// and a failure leaves the old one as it was ([`ikseed::fs::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(ikseed::fs::write_atomic(path, bytes)?)
}

/// Writes a command's outputs, files in one folder, so that they appear together or not at all,
/// also when the command is killed between them ([`ikseed::fs::OutputSet`]).
pub fn write_all_atomic(dir: &Path, files: &[(&str, &[u8])]) -> Result<()> {
    let mut set = ikseed::fs::OutputSet::new(dir);
    for (name, bytes) in files {
        set.add(*name, *bytes);
    }
    Ok(set.commit()?)
}

/// Checks before a long computation that its output folder can be written (creating it), so
/// that an unwritable `--out` is found before the work, not after.
pub fn check_out_dir(dir: &Path) -> Result<()> {
    ikseed::fs::check_writable(dir).with_context(|| format!("--out {}", dir.display()))
}

/// The `--virtual-base` choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VirtualBaseArg {
    /// No virtual base (use the URDF as it is).
    None,
    /// x, y and theta in front of the root link.
    Planar,
    /// x, y, z and theta in front of the root link.
    XyzTheta,
}

/// The virtual base a `--virtual-base` value stands for.
/// (The scenario's `[robot] virtual_base` names the same ones: one mapping for both.)
pub fn virtual_base(vb: VirtualBaseArg) -> Option<VirtualBase> {
    let name = match vb {
        VirtualBaseArg::None => "none",
        VirtualBaseArg::Planar => "planar",
        VirtualBaseArg::XyzTheta => "xyz-theta",
    };
    ikseed::scenario::virtual_base_named(name).expect("every --virtual-base value is a scenario's")
}

/// Loads a URDF with the given virtual-base option. What the ecosystem's loaders tolerate is an
/// error with `strict` (`--strict`), and otherwise a `warning: FILE: ...` line on standard error
/// per [`Model::warnings`] entry.
pub fn load_robot(path: &Path, vb: VirtualBaseArg, strict: bool) -> Result<Model> {
    let options = LoadOptions { virtual_base: virtual_base(vb), strict };
    let model = Model::from_urdf_file(path, &options)?;
    for w in model.warnings() {
        crate::out::note!("warning: {}: {w}", path.display());
    }
    Ok(model)
}

/// Formats an `f64` so that it reads back to the same bits (Rust's shortest round-trip form).
pub fn num(x: f64) -> String {
    format!("{x:?}")
}

#[cfg(test)]
#[path = "io_fuzz_tests.rs"]
mod fuzz_tests;

#[cfg(test)]
mod tests {
    use std::fs;

    use super::*;

    fn parse(s: &str) -> Result<Table> {
        Table::parse(s, Path::new("t.csv"))
    }

    #[test]
    fn tables_parse_and_errors_name_line_and_column() {
        let t = parse("# comment\na, b\n1, 2.5\n\n-3,4e-3\n").unwrap();
        assert_eq!(t.header, ["a", "b"]);
        assert_eq!(t.rows, vec![vec![1.0, 2.5], vec![-3.0, 4e-3]]);
        assert_eq!(t.column("b").unwrap(), 1);
        let e = t.column("c").unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("'c'"), "{e}");
        // A spreadsheet's byte-order mark and Windows line ends are not part of the names or values.
        let t = parse("\u{feff}a,b\r\n1,2\r\n").unwrap();
        assert_eq!((t.header.clone(), t.rows.clone()), (vec!["a".to_string(), "b".to_string()], vec![vec![1.0, 2.0]]));
        for (text, want) in [
            ("", "empty"),
            ("a,a\n1,2\n", "twice"),
            ("a,b\n1\n", "line 2: 1 values"),
            ("a,b\n1,x\n", "line 2: column 'b': 'x'"),
            ("a,,b\n", "empty name"),
        ] {
            let e = format!("{:#}", parse(text).unwrap_err());
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/out.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "two");
        let names: Vec<_> = fs::read_dir(p.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
        // A directory in the way is an error that names the path.
        let e = write_atomic(dir.path(), b"x").unwrap_err();
        assert!(format!("{e:#}").contains(&dir.path().display().to_string()));
    }

    #[test]
    fn numbers_round_trip() {
        for x in [0.1, 1.0 / 3.0, -2.5e-300, 123_456_789.123_456_79] {
            assert_eq!(num(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
        }
    }
}
