//! The tidy checks over this repository (`xtask::tidy`, in the spirit of rust-analyzer's
//! `tidy.rs`), run by `cargo xtask test` and `cargo xtask ci`: the layer check, no work-log
//! narration in the documents, every relative link resolves, and every crate has a README with
//! a doctest. Each checker's own unit tests show it reports a bad input.

use std::path::PathBuf;

use xtask::tidy;
use xtask::workspace::{Workspace, layer_violations};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn assert_none(what: &str, found: Vec<String>) {
    assert!(found.is_empty(), "{what}:\n  {}", found.join("\n  "));
}

#[test]
fn no_crate_depends_on_its_own_or_a_higher_layer() {
    let ws = Workspace::load().expect("cargo metadata");
    assert!(ws.layers.len() >= 8, "{} layers", ws.layers.len());
    assert_none("layer check", layer_violations(&ws.layers));
}

#[test]
fn no_document_narrates_work_periods() {
    let root = root();
    let files: Vec<String> = tidy::tracked_files(&root).into_iter().filter(|f| tidy::is_narration_checked(f)).collect();
    assert!(files.iter().any(|f| f == "docs/benchmarks.md"), "{files:?}");
    let found = files
        .iter()
        .flat_map(|f| tidy::narration(f, &std::fs::read_to_string(root.join(f)).expect("a tracked file")))
        .collect();
    assert_none("work-log narration (history belongs in git)", found);
}

#[test]
fn every_relative_link_resolves() {
    let root = root();
    let files: Vec<String> = tidy::tracked_files(&root).into_iter().filter(|f| f.ends_with(".md")).collect();
    assert!(files.len() >= 10, "{files:?}");
    let found = files
        .iter()
        .flat_map(|f| tidy::broken_links(&root, f, &std::fs::read_to_string(root.join(f)).expect("a tracked file")))
        .collect();
    assert_none("broken links", found);
}

#[test]
fn every_crate_has_a_readme_with_a_doctest() {
    let ws = Workspace::load().expect("cargo metadata");
    assert!(ws.packages.iter().any(|p| p.name == "xtask") && ws.packages.iter().any(|p| p.name == "ikseed-benches"));
    assert_none("READMEs", ws.packages.iter().flat_map(tidy::readme_problems).collect());
}
