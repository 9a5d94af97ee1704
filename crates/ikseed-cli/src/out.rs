//! Standard output and error of the command line, without panics.
//!
//! Results go to standard output through [`print`]: a reader that went away (`ikseed ... | head`)
//! ends the command quietly with status 141, as a process killed by `SIGPIPE` would; any other
//! failure (`> /dev/full`) is an error that names standard output, status 1. Notes and progress go
//! to standard error through [`note!`], best effort: a failing standard error (`2>/dev/full`)
//! loses the notes, never the work.

use std::io::Write;

/// The exit status of a command whose standard output was closed by its reader (128 + SIGPIPE).
pub const BROKEN_PIPE_STATUS: i32 = 141;

/// Standard output was closed by its reader: the command ends quietly.
#[derive(Debug)]
pub struct BrokenPipe;

impl std::fmt::Display for BrokenPipe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output was closed (broken pipe)")
    }
}

impl std::error::Error for BrokenPipe {}

/// The error of a failed write to standard output.
pub fn stdout_error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        anyhow::Error::new(BrokenPipe)
    } else {
        anyhow::Error::new(e).context("cannot write to standard output")
    }
}

/// Writes text to standard output and flushes it.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes()).and_then(|()| out.flush()).map_err(stdout_error)
}

/// Writes a line to standard error, ignoring failures (see the module documentation).
pub fn note_line(args: std::fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr().lock(), "{args}");
}

/// A line on standard error, best effort: `note!("{x} done")`.
macro_rules! note {
    ($($t:tt)*) => {
        $crate::out::note_line(format_args!($($t)*))
    };
}
pub(crate) use note;

/// The exit status of `ikseed seed` when no seed is feasible: its outputs are written, but the
/// run did not reach its goal.
pub const NO_FEASIBLE_SEED_STATUS: i32 = 2;

/// `ikseed seed` found no gene that reaches every target without collision (fitness <= 0).
#[derive(Debug)]
pub struct NoFeasibleSeed {
    /// The best fitness found (negative: the share of targets missed).
    pub fitness: f64,
}

impl std::fmt::Display for NoFeasibleSeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "no feasible seed: the best fitness is {:.4} (the outputs hold the best infeasible state and the diagnosis above)",
            self.fitness
        )
    }
}

impl std::error::Error for NoFeasibleSeed {}
