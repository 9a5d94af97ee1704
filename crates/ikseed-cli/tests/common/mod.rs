//! What the CLI tests share: running the `ikseed` binary.

use std::process::Command;

/// Runs `ikseed` with `args`: whether it succeeded, its standard output and its standard error.
pub fn ikseed(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ikseed")).args(args).output().expect("run ikseed");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
