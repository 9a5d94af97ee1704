//! The peer libraries' benchmarks that `cargo xtask bench --peers` runs in the same run as ours:
//! the scripts of `../shared/bench/peers` (reference material beside the repository) and the
//! collision layer's own coal script.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::summary::PeerRun;

/// Where a peer's script lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptDir {
    /// `../shared/bench/peers`.
    Shared,
    /// The repository (the path is relative to its root).
    Repo,
}

/// One peer benchmark.
#[derive(Debug, Clone, Copy)]
pub struct PeerSpec {
    /// Its key in the summary and the table spec.
    pub key: &'static str,
    /// How the tables name it.
    pub name: &'static str,
    /// `true`: run with the peers' venv Python; `false`: with bash.
    pub python: bool,
    /// The script and its arguments.
    pub argv: &'static [&'static str],
    /// Where the script is; it runs in `../shared/bench/peers` either way.
    pub dir: ScriptDir,
    /// Runs before our benchmarks, whose input it writes: the IK targets and random seeds
    /// (`targets.csv`, read by the `ik` bench) and the collision states (read by `collision`).
    pub before_benches: bool,
}

/// Every peer, in the order they run.
pub const PEERS: &[PeerSpec] = &[
    PeerSpec {
        key: "targets",
        name: "the peers' IK targets",
        python: true,
        argv: &["make_targets.py", "1000", "42"],
        dir: ScriptDir::Shared,
        before_benches: true,
    },
    PeerSpec {
        key: "coal",
        name: "coal 3.0 (Pinocchio 4.1, Python)",
        python: true,
        argv: &["crates/ikseed-collision/peers/pinocchio_collision.py"],
        dir: ScriptDir::Repo,
        before_benches: true,
    },
    PeerSpec {
        key: "pinocchio_cpp",
        name: "Pinocchio 4.1 C++",
        python: false,
        argv: &["build_pin_cpp.sh", "1000000"],
        dir: ScriptDir::Shared,
        before_benches: false,
    },
    PeerSpec {
        key: "rtb",
        name: "Robotics Toolbox 1.5",
        python: true,
        argv: &["bench_rtb.py"],
        dir: ScriptDir::Shared,
        before_benches: false,
    },
    PeerSpec {
        key: "tracik_speed",
        name: "TRAC-IK (pytracik 0.0.3)",
        python: true,
        argv: &["bench_tracik.py", "Speed"],
        dir: ScriptDir::Shared,
        before_benches: false,
    },
    PeerSpec {
        key: "pygad",
        name: "PyGAD 3.9.2",
        python: true,
        argv: &["bench_pygad.py", "3"],
        dir: ScriptDir::Shared,
        before_benches: false,
    },
    // ikseed's own Python package beside the peers' Python bindings (Pinocchio, pytracik, the
    // Robotics Toolbox): the script builds the wheel and installs it into the peers' venv.
    PeerSpec {
        key: "python",
        name: "ikseed's Python package beside Pinocchio 4.1, pytracik 0.0.3 and Robotics Toolbox 1.5 (Python)",
        python: false,
        argv: &["crates/ikseed-py/bench/run.sh"],
        dir: ScriptDir::Repo,
        before_benches: false,
    },
];

/// The peer of this key.
pub fn spec(key: &str) -> Option<&'static PeerSpec> {
    PEERS.iter().find(|p| p.key == key)
}

impl PeerSpec {
    /// The command as the tables show it (relative to its folder).
    pub fn display_command(&self) -> String {
        let program = if self.python { "python" } else { "bash" };
        format!("{program} {}", self.argv.join(" "))
    }
}

/// What the peers need: their folder, the venv's Python and the output folder.
#[derive(Debug, Clone)]
pub struct PeerEnv {
    /// `../shared/bench/peers`.
    pub dir: PathBuf,
    /// The repository root.
    pub root: PathBuf,
    /// The venv's Python.
    pub python: String,
    /// `$PEERS_ROOT/out`, their scratch output (the targets and collision states among it).
    pub out: String,
}

/// The peers' environment, or `None` (said on standard error) when `../shared/bench/peers` is
/// absent; an error when it is there but its venv is not installed.
pub fn env(root: &Path) -> Result<Option<PeerEnv>> {
    let dir = root.join("../shared/bench/peers");
    if !dir.exists() {
        eprintln!("xtask: --peers: {} is absent; no peer figures in this run", dir.display());
        return Ok(None);
    }
    let peers_root = std::env::var("PEERS_ROOT").unwrap_or_else(|_| "/tmp/peers".into());
    let python = format!("{peers_root}/venv/bin/python");
    if !Path::new(&python).exists() {
        bail!(
            "--peers: {python} not found; run `bash {}/setup.sh` once (it installs the peers from PyPI)",
            dir.display()
        );
    }
    Ok(Some(PeerEnv { dir, root: root.to_path_buf(), python, out: format!("{peers_root}/out") }))
}

/// Runs the peers that go before (or after) our benchmarks, one at a time; a failing peer is
/// recorded with its status and standard error, not an error of the run.
pub fn run(env: &PeerEnv, before_benches: bool) -> Result<Vec<PeerRun>> {
    let mut results = Vec::new();
    for p in PEERS.iter().filter(|p| p.before_benches == before_benches) {
        let script = match p.dir {
            ScriptDir::Shared => PathBuf::from(p.argv[0]),
            ScriptDir::Repo => env.root.join(p.argv[0]),
        };
        let program = if p.python { env.python.clone() } else { "bash".into() };
        let mut cmd = Command::new(&program);
        cmd.arg(&script).args(&p.argv[1..]).current_dir(&env.dir);
        let command = format!("{program} {} {}", script.display(), p.argv[1..].join(" ")).trim_end().to_string();
        eprintln!("xtask: peer {}: {command}", p.key);
        let out = cmd
            .env("PEERS_OUT", &env.out)
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .output()
            .with_context(|| format!("running peer {}", p.key))?;
        let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
        if !out.status.success() {
            text.push_str(&format!("\n(failed: {})\n{}", out.status, String::from_utf8_lossy(&out.stderr)));
        }
        print!("{text}");
        results.push(PeerRun { name: p.key.into(), command, output: text, ok: out.status.success(), run: None });
    }
    Ok(results)
}
