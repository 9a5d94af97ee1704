//! Tidy checks of the repository's documents and crates, in the spirit of rust-analyzer's
//! `tidy.rs`: run by `xtask/tests/tidy.rs` (so by `cargo xtask test` and `cargo xtask ci`).
//!
//! - **No work-log narration** in the tracked documents (`docs/`, every `README.md`,
//!   `data/**/*.md`): the word for a numbered work period ([`WORK_PERIOD`], singular or plural, as
//!   a whole word in any case) and dated headings or dates in parentheses, such as a heading
//!   ending in `(2026-12-17)`. History belongs in git; the documents describe the code as it is.
//! - **Relative links resolve**: every `[text](path)` and `[label]: path` of every tracked
//!   markdown file names an existing file or folder (`#anchors` ignored; `http(s):` and
//!   `mailto:` links, and links inside code, skipped).
//! - **Every crate has a README with a doctest**: a workspace package with a library target has
//!   a `README.md` with a `rust` code block (not `ignore`d), and its library's root includes it as
//!   its documentation (`#![doc = include_str!("../README.md")]`), so the block runs as a
//!   doctest. A package with only binary targets has no doctests: its README needs a code block
//!   of `rust` or of a shell (`sh`, `bash`, `console`, `shell`), its commands.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::workspace::Package;

/// The word the work logs used for a numbered work period; spelt in two halves so that this
/// file does not contain it.
pub const WORK_PERIOD: &str = concat!("ses", "sion");

/// The repository's tracked files (`git ls-files`), relative to `root`; without git, every file
/// below `root` outside `target/` and hidden folders.
pub fn tracked_files(root: &Path) -> Vec<String> {
    let out = Command::new("git").arg("-C").arg(root).args(["ls-files", "-z"]).output();
    match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .split('\0')
            .filter(|p| !p.is_empty() && root.join(p).is_file())
            .map(String::from)
            .collect(),
        _ => {
            let mut files = Vec::new();
            let mut stack = vec![root.to_path_buf()];
            while let Some(dir) = stack.pop() {
                let Ok(entries) = std::fs::read_dir(&dir) else { continue };
                for e in entries.flatten() {
                    let p = e.path();
                    let name = e.file_name().to_string_lossy().into_owned();
                    if p.is_dir() {
                        if !(name.starts_with('.') || (dir == root && name == "target")) {
                            stack.push(p);
                        }
                    } else if let Ok(rel) = p.strip_prefix(root) {
                        files.push(rel.to_string_lossy().into_owned());
                    }
                }
            }
            files.sort();
            files
        }
    }
}

/// Whether the work-log check reads this file: `docs/`, every `README.md`, `data/**/*.md`.
pub fn is_narration_checked(path: &str) -> bool {
    path.ends_with(".md")
        && (path.starts_with("docs/")
            || path == "README.md"
            || path.ends_with("/README.md")
            || path.starts_with("data/"))
}

fn is_word_char(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The byte offsets of the whole-word, case-insensitive occurrences of `word` or its plural.
fn word_hits(line: &str, word: &str) -> Vec<usize> {
    let lower = line.to_ascii_lowercase();
    let b = lower.as_bytes();
    let mut hits = Vec::new();
    let mut from = 0;
    while let Some(i) = lower[from..].find(word) {
        let at = from + i;
        let mut end = at + word.len();
        if b.get(end) == Some(&b's') {
            end += 1;
        }
        let before = at == 0 || !is_word_char(b[at - 1]);
        let after = b.get(end).is_none_or(|c| !is_word_char(*c));
        if before && after {
            hits.push(at);
        }
        from = at + word.len();
    }
    hits
}

/// The ISO dates (`YYYY-MM-DD`) of a line, as byte ranges.
fn dates(line: &str) -> Vec<(usize, usize)> {
    let b = line.as_bytes();
    let digit = |i: usize| b.get(i).is_some_and(u8::is_ascii_digit);
    (0..b.len().saturating_sub(9))
        .filter(|&i| {
            (0..4).all(|k| digit(i + k))
                && b[i + 4] == b'-'
                && digit(i + 5)
                && digit(i + 6)
                && b[i + 7] == b'-'
                && digit(i + 8)
                && digit(i + 9)
                && (i == 0 || !b[i - 1].is_ascii_alphanumeric())
                && b.get(i + 10).is_none_or(|c| !c.is_ascii_alphanumeric())
        })
        .map(|i| (i, i + 10))
        .collect()
}

/// Work-log narration in one document: `path:line: what`, one per finding. The word counts
/// everywhere; dates outside fenced code blocks.
pub fn narration(path: &str, text: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut in_fence = false;
    for (n, line) in text.lines().enumerate() {
        if !word_hits(line, WORK_PERIOD).is_empty() {
            found.push(format!("{path}:{}: names a work period ('{WORK_PERIOD}'): {}", n + 1, line.trim()));
        }
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
        }
        if in_fence {
            continue;
        }
        let heading = line.trim_start().starts_with('#');
        for (a, b) in dates(line) {
            let bracketed = line[..a].ends_with('(') || line[b..].starts_with(')');
            if heading || bracketed {
                found.push(format!(
                    "{path}:{}: a dated {}: {}",
                    n + 1,
                    if heading { "heading" } else { "aside" },
                    line.trim()
                ));
                break;
            }
        }
    }
    found
}

/// A line without its inline code spans.
fn without_code_spans(line: &str) -> String {
    let mut out = String::new();
    let mut in_code = false;
    for part in line.split('`') {
        if !in_code {
            out.push_str(part);
        }
        in_code = !in_code;
    }
    out
}

/// The link targets of a markdown document outside code: inline `[text](target)` and reference
/// definitions `[label]: target`, with their line numbers.
pub fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fence: Option<&str> = None;
    for (n, raw) in text.lines().enumerate() {
        let trimmed = raw.trim_start();
        if let Some(f) = fence {
            if trimmed.starts_with(f) {
                fence = None;
            }
            continue;
        }
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            fence = Some(&trimmed[..3]);
            continue;
        }
        let line = without_code_spans(raw);
        let t = line.trim_start();
        if t.starts_with('[')
            && let Some(close) = t.find("]:")
            && !t[..close].contains('(')
        {
            if let Some(target) = t[close + 2..].split_whitespace().next() {
                out.push((n + 1, target.trim_matches(['<', '>']).to_string()));
            }
            continue;
        }
        let mut rest = line.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let end = after.find([')', ' ', '\t']).unwrap_or(after.len());
            let target = after[..end].trim_matches(['<', '>']);
            if !target.is_empty() {
                out.push((n + 1, target.to_string()));
            }
            rest = &after[end..];
        }
    }
    out
}

/// Whether a link target is a rustdoc intra-doc link (`Type::method`, `mod@name`, `Name`): the
/// crates' READMEs are their documentation too.
fn is_intra_doc(target: &str) -> bool {
    target.contains("::") || target.contains('@') || !target.contains(['.', '/', '#'])
}

/// The relative links of one markdown file (`path`, relative to `root`) that name no existing
/// file or folder: `path:line: target`. Web and mail links and rustdoc intra-doc links are not
/// checked.
pub fn broken_links(root: &Path, path: &str, text: &str) -> Vec<String> {
    let dir = Path::new(path).parent().unwrap_or(Path::new(""));
    links(text)
        .into_iter()
        .filter(|(_, t)| !(t.starts_with("http://") || t.starts_with("https://") || t.starts_with("mailto:")))
        .filter(|(_, t)| !is_intra_doc(t))
        .filter_map(|(n, t)| {
            let file = t.split(['#', '?']).next().unwrap_or_default();
            if file.is_empty() {
                return None;
            }
            let resolved: PathBuf =
                if let Some(abs) = file.strip_prefix('/') { root.join(abs) } else { root.join(dir).join(file) };
            (!resolved.exists()).then(|| format!("{path}:{n}: the link `{t}` names no file"))
        })
        .collect()
}

/// The info strings of a markdown document's fenced code blocks (`rust,no_run`, `sh`, ...).
fn fence_infos(text: &str) -> Vec<String> {
    let mut infos = Vec::new();
    let mut open = false;
    for line in text.lines() {
        if let Some(info) = line.trim_start().strip_prefix("```") {
            if !open {
                infos.push(info.trim().to_string());
            }
            open = !open;
        }
    }
    infos
}

fn is_rust_doctest(info: &str) -> bool {
    let mut words = info.split(',').map(str::trim);
    words.next() == Some("rust") && !words.any(|w| w == "ignore")
}

/// The `include_str!` argument of a `#![doc = include_str!("...")]` line of a crate root.
fn doc_include(src: &str) -> Option<&str> {
    src.lines().find_map(|l| {
        let rest = l.trim().strip_prefix("#![doc = include_str!(\"")?;
        rest.strip_suffix("\")]")
    })
}

/// What a package lacks of a README with a doctest (see the module's rules).
pub fn readme_problems(pkg: &Package) -> Vec<String> {
    let readme = pkg.dir.join("README.md");
    let Ok(text) = std::fs::read_to_string(&readme) else {
        return vec![format!("{}: no README.md in {}", pkg.name, pkg.dir.display())];
    };
    let infos = fence_infos(&text);
    let mut problems = Vec::new();
    match &pkg.lib {
        Some(lib) => {
            if !infos.iter().any(|i| is_rust_doctest(i)) {
                problems.push(format!("{}: README.md has no `rust` code block (a doctest)", pkg.name));
            }
            let src = std::fs::read_to_string(lib).unwrap_or_default();
            let included = doc_include(&src)
                .map(|rel| lib.parent().unwrap_or(Path::new("")).join(rel))
                .is_some_and(|p| p.canonicalize().ok() == readme.canonicalize().ok());
            if !included {
                problems.push(format!(
                    "{}: {} does not include README.md as its documentation (`#![doc = include_str!(\"...README.md\")]`)",
                    pkg.name,
                    lib.display()
                ));
            }
        }
        None => {
            let shell = ["sh", "bash", "console", "shell"];
            if !infos.iter().any(|i| is_rust_doctest(i) || shell.contains(&i.as_str())) {
                problems.push(format!("{}: README.md has no `rust` or shell code block", pkg.name));
            }
        }
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narration_is_found() {
        let w = WORK_PERIOD;
        let doc = format!(
            "# Benchmarks\n\n## Fifteenth {w} (2026-12-17)\n\nThe {w}s' figures.\nA {w}-long study.\n\
             Obsession and {w}al are other words.\n## Seed generator (issue #6)\nMeasured (2026-12-13).\n\
             Released on 2026-12-13 as 1.0.\n```rust\nlet x = \"(2026-12-13)\";\n```\n"
        );
        let found = narration("docs/x.md", &doc);
        assert_eq!(found.len(), 5, "{found:#?}");
        assert!(found[0].starts_with("docs/x.md:3: names a work period"), "{found:#?}");
        assert!(found[1].starts_with("docs/x.md:3: a dated heading"), "{found:#?}");
        assert!(found[2].starts_with("docs/x.md:5:") && found[3].starts_with("docs/x.md:6:"), "{found:#?}");
        assert!(found[4].starts_with("docs/x.md:9: a dated aside"), "{found:#?}");
        assert!(narration("docs/x.md", "## Design decisions\nIn 2 026-12-13 steps.\n").is_empty());
        assert!(is_narration_checked("docs/benchmarks.md") && is_narration_checked("crates/ikseed/README.md"));
        assert!(is_narration_checked("data/robots/panda/README.md") && !is_narration_checked("crates/x/src/lib.rs"));
    }

    #[test]
    fn broken_links_are_found() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let doc = "See [the map](reachability-map-format.md#header), [gone](nope.md), [web](https://x.invalid/a),\n\
                   [up](../README.md), [crate](../crates/ikseed), [self](#top), [item](Model::fk), [m](mod@env)\n\
                   and `[code](nope.md)`.\n\
                   ```\n[fenced](nope.md)\n```\n[ref]: missing/file.md \"title\"\n";
        let bad = broken_links(&root, "docs/x.md", doc);
        assert_eq!(
            bad,
            ["docs/x.md:1: the link `nope.md` names no file", "docs/x.md:7: the link `missing/file.md` names no file"]
        );
    }

    #[test]
    fn a_crate_without_a_readme_doctest_is_found() {
        let dir = std::env::temp_dir().join(format!("xtask-tidy-{}", std::process::id()));
        let src = dir.join("src");
        std::fs::create_dir_all(&src).expect("a scratch crate");
        let pkg = Package { name: "scratch".into(), dir: dir.clone(), lib: Some(src.join("lib.rs")), has_bin: false };
        let write = |f: &str, t: &str| std::fs::write(dir.join(f), t).expect("write");
        assert_eq!(readme_problems(&pkg).len(), 1, "no README");
        write("README.md", "# scratch\n\n```rust,ignore\nlet x = 1;\n```\n");
        write("src/lib.rs", "//! Scratch.\n");
        let p = readme_problems(&pkg);
        assert!(p.len() == 2 && p[0].contains("no `rust` code block") && p[1].contains("does not include"), "{p:?}");
        write("README.md", "# scratch\n\n```rust,no_run\nlet x = 1;\n```\n");
        write("src/lib.rs", "#![doc = include_str!(\"../README.md\")]\n");
        assert!(readme_problems(&pkg).is_empty());
        write("src/lib.rs", "#![doc = include_str!(\"../OTHER.md\")]\n");
        assert_eq!(readme_problems(&pkg).len(), 1, "another file included");
        let bin = Package { lib: None, has_bin: true, ..pkg.clone() };
        write("README.md", "# scratch\n\n```text\nout\n```\n");
        assert_eq!(readme_problems(&bin).len(), 1, "a binary's README needs its commands");
        write("README.md", "# scratch\n\n```sh\nscratch --help\n```\n");
        assert!(readme_problems(&bin).is_empty());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
