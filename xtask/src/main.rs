//! `cargo xtask`: the ikseed workspace's tests, benchmarks and checks, per layer.
//!
//! Layers are the workspace crates, named without the `ikseed-` prefix (`ikseed` itself is the
//! `seed` layer); each crate declares its layer number in `[package.metadata.ikseed] layer = N`.
//! Each layer's benchmarks are the `ikseed-benches` bench target of the same name.

use anyhow::{Context, Result, bail};
use xtask::bench::{bench, bench_docs};
use xtask::workspace::{Workspace, cargo, layer_check, status};

const HELP: &str = "\
cargo xtask: tests, benchmarks and checks of the ikseed workspace

USAGE:
    cargo xtask test  [--layer NAME]            all tests (unit, property, doc, CLI, the tidy checks),
                                                or one layer's
    cargo xtask bench [--layer NAME] [--peers]  criterion benchmarks per layer; merges the figures into
                                                target/xtask/bench-summary.json (this run alone:
                                                bench-summary.md) and renders the tables of
                                                docs/benchmarks.md from it (--peers: also run the peer
                                                libraries' benchmarks from ../shared/bench/peers in the
                                                same run)
    cargo xtask bench-docs                      render the tables of docs/benchmarks.md from the
                                                summary as it is, without running a benchmark
    cargo xtask ci                              rustfmt check, layer check, clippy -D warnings, all
                                                tests, the map reader's fuzz target's build
    cargo xtask layers                          the layer check alone: no crate may depend on a
                                                crate of its own or a higher layer
    cargo xtask list                            the layers, their crates and bench targets

Extra arguments after `--` go to cargo test / cargo bench (e.g. a benchmark filter:
`cargo xtask bench --layer kinematics -- --exact kinematics/panda/fk_tip`).
";

fn main() {
    if let Err(e) = run() {
        eprintln!("xtask: error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let passthrough = match args.iter().position(|a| a == "--") {
        Some(i) => {
            let rest = args.split_off(i + 1);
            args.pop();
            rest
        }
        None => Vec::new(),
    };
    let Some(cmd) = args.first().cloned() else {
        print!("{HELP}");
        return Ok(());
    };
    let mut layer: Option<String> = None;
    let mut peers = false;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--layer" => {
                layer = Some(args.get(i + 1).context("--layer needs a name")?.clone());
                i += 1;
            }
            "--peers" => peers = true,
            "-h" | "--help" => {
                print!("{HELP}");
                return Ok(());
            }
            other => bail!("unknown argument '{other}'\n\n{HELP}"),
        }
        i += 1;
    }
    let ws = Workspace::load()?;
    match cmd.as_str() {
        "test" => test(&ws, layer.as_deref(), &passthrough),
        "bench" => bench(&ws, layer.as_deref(), peers, &passthrough),
        "bench-docs" => bench_docs(&ws),
        "ci" => ci(&ws),
        "layers" => layer_check(&ws),
        "list" => {
            for l in &ws.layers {
                println!(
                    "{:<12} layer {}  crate {:<20} bench target: {}",
                    l.name,
                    l.level,
                    l.package,
                    if ws.bench_targets.contains(&l.name) { l.name.as_str() } else { "-" }
                );
            }
            Ok(())
        }
        "-h" | "--help" | "help" => {
            print!("{HELP}");
            Ok(())
        }
        other => bail!("unknown command '{other}'\n\n{HELP}"),
    }
}

/// The proptest seed of `cargo xtask test` when the environment sets none: the same inputs on
/// every run, so that a red run reproduces and CI does not fail on a rare draw. Set
/// `PROPTEST_RNG_SEED` to explore other inputs.
const PROPTEST_SEED: &str = "20261213";

/// `cargo test` of one layer's crate, or of every workspace package (the crates, `xtask` with
/// its tidy checks, and the doctest of `ikseed-benches`' library; bench targets are not built).
fn test(ws: &Workspace, layer: Option<&str>, extra: &[String]) -> Result<()> {
    let mut cmd = cargo();
    cmd.current_dir(&ws.root).arg("test");
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        cmd.env("PROPTEST_RNG_SEED", PROPTEST_SEED);
    }
    match layer {
        Some(l) => {
            let l = ws.layer(l)?;
            cmd.args(["-p", &l.package]);
        }
        None => {
            cmd.arg("--workspace");
        }
    }
    cmd.args(extra);
    status(&mut cmd)
}

/// The one definition of CI (`.ci/run` runs it): formatting, the layer check, clippy with
/// warnings denied, every test (the tidy checks among them), and the map reader's fuzz target's
/// build (`crates/ikseed-reach/fuzz`: its own workspace, built with plain cargo on stable,
/// `--locked`; running it needs cargo-fuzz and nightly).
fn ci(ws: &Workspace) -> Result<()> {
    status(cargo().current_dir(&ws.root).args(["fmt", "--all", "--", "--check"]))?;
    layer_check(ws)?;
    status(cargo().current_dir(&ws.root).args(["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]))?;
    test(ws, None, &[])?;
    let fuzz = ws.root.join("crates/ikseed-reach/fuzz");
    let target_dir = ws.root.join("target/fuzz");
    status(cargo().current_dir(&fuzz).args(["build", "--locked", "--target-dir"]).arg(&target_dir))?;
    println!("xtask: ci passed");
    Ok(())
}
