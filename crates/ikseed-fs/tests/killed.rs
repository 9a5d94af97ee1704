//! A real crash in the middle of an output set's renames: a child process aborts after its first
//! rename; the folder then holds one new file beside an old one, until the next writer completes
//! the set.

use std::path::Path;
use std::process::Command;

const CHILD_ENV: &str = "IKSEED_FS_TEST_CHILD_DIR";

fn set(dir: &Path, content: &str) -> ikseed_fs::OutputSet {
    let mut s = ikseed_fs::OutputSet::new(dir);
    s.add("seeds.json", content).add("history.csv", content).add("fitness.svg", content);
    s
}

/// The child's body: run only when the parent test starts this binary with the variable set.
#[test]
fn child_commits_and_dies() {
    let Some(dir) = std::env::var_os(CHILD_ENV) else { return };
    let _ = set(Path::new(&dir), "new").commit_then_abort_after(1);
}

#[test]
fn a_set_killed_between_renames_is_completed_by_the_next_writer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    set(d, "old").commit().unwrap();
    let status = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_commits_and_dies", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, d)
        .status()
        .unwrap();
    assert!(!status.success(), "the child should have aborted");
    let read = |n: &str| std::fs::read_to_string(d.join(n)).unwrap();
    // Mixed, as the kill left it, with the journal that tells how to finish.
    assert_eq!((read("seeds.json").as_str(), read("history.csv").as_str()), ("new", "old"));
    assert!(
        std::fs::read_dir(d).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().starts_with(".ikseed-commit-"))
    );
    // The next writer to the folder (of any file) completes the killed set first.
    ikseed_fs::write_atomic(&d.join("other.txt"), b"x").unwrap();
    for n in ["seeds.json", "history.csv", "fitness.svg"] {
        assert_eq!(read(n), "new", "{n}");
    }
    let mut names: Vec<String> =
        std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["fitness.svg", "history.csv", "other.txt", "seeds.json"]);
}
