//! `cargo xtask`: the ikseed workspace's tests, benchmarks and checks, per layer.
//!
//! Layers are the workspace crates, named without the `ikseed-` prefix (`ikseed` itself is the
//! `seed` layer); each crate declares its layer number in `[package.metadata.ikseed] layer = N`.
//! Each layer's benchmarks are the `ikseed-benches` bench target of the same name.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

const HELP: &str = "\
cargo xtask: tests, benchmarks and checks of the ikseed workspace

USAGE:
    cargo xtask test  [--layer NAME]            all tests (unit, property, doc, CLI), or one layer's
    cargo xtask bench [--layer NAME] [--peers]  criterion benchmarks per layer; writes
                                                target/xtask/bench-summary.{md,json}
                                                (--peers: also run the peer libraries' benchmarks
                                                from ../shared/bench/peers in the same run)
    cargo xtask ci                              rustfmt check, clippy -D warnings, layer check, all tests
    cargo xtask layers                          the layer check alone: no crate may depend on a
                                                crate of its own or a higher layer
    cargo xtask list                            the layers, their crates and bench targets

Extra arguments after `--` go to cargo test / cargo bench (e.g. a benchmark filter).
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

#[derive(Debug)]
struct Layer {
    name: String,
    package: String,
    level: i64,
    /// Workspace packages this one depends on (normal and build dependencies).
    deps: Vec<String>,
}

#[derive(Debug)]
struct Workspace {
    root: PathBuf,
    layers: Vec<Layer>,
    bench_targets: Vec<String>,
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

impl Workspace {
    fn load() -> Result<Workspace> {
        let out = cargo()
            .args(["metadata", "--format-version", "1", "--no-deps"])
            .output()
            .context("running cargo metadata")?;
        if !out.status.success() {
            bail!("cargo metadata failed:\n{}", String::from_utf8_lossy(&out.stderr));
        }
        let meta: Value = serde_json::from_slice(&out.stdout)?;
        let root = PathBuf::from(meta["workspace_root"].as_str().context("workspace_root")?);
        let packages = meta["packages"].as_array().context("packages")?;
        let names: Vec<String> = packages.iter().filter_map(|p| p["name"].as_str().map(String::from)).collect();
        let mut layers = Vec::new();
        let mut bench_targets = Vec::new();
        for p in packages {
            let name = p["name"].as_str().unwrap_or_default().to_string();
            if name == "ikseed-benches" {
                for t in p["targets"].as_array().into_iter().flatten() {
                    if t["kind"].as_array().is_some_and(|k| k.iter().any(|k| k == "bench")) {
                        bench_targets.push(t["name"].as_str().unwrap_or_default().to_string());
                    }
                }
            }
            let Some(level) = p["metadata"]["ikseed"]["layer"].as_i64() else {
                bail!("package '{name}' has no [package.metadata.ikseed] layer = N");
            };
            if name == "xtask" || name == "ikseed-benches" {
                continue;
            }
            let deps = p["dependencies"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|d| d["kind"].is_null() || d["kind"] == "build")
                .filter_map(|d| d["name"].as_str())
                .filter(|d| names.iter().any(|n| n == d))
                .map(String::from)
                .collect();
            let short = match name.strip_prefix("ikseed-") {
                Some(s) => s.to_string(),
                None if name == "ikseed" => "seed".to_string(),
                None => name.clone(),
            };
            layers.push(Layer { name: short, package: name, level, deps });
        }
        layers.sort_by(|a, b| (a.level, &a.name).cmp(&(b.level, &b.name)));
        Ok(Workspace { root, layers, bench_targets })
    }

    fn layer(&self, name: &str) -> Result<&Layer> {
        self.layers.iter().find(|l| l.name == name || l.package == name).with_context(|| {
            let known: Vec<&str> = self.layers.iter().map(|l| l.name.as_str()).collect();
            format!("unknown layer '{name}' (layers: {})", known.join(", "))
        })
    }
}

fn status(cmd: &mut Command) -> Result<()> {
    eprintln!("xtask: running {cmd:?}");
    let st = cmd.status().with_context(|| format!("running {cmd:?}"))?;
    if !st.success() {
        bail!("{cmd:?} failed ({st})");
    }
    Ok(())
}

/// The proptest seed of `cargo xtask test` when the environment sets none: the same inputs on
/// every run, so that a red run reproduces and CI does not fail on a rare draw. Set
/// `PROPTEST_RNG_SEED` to explore other inputs.
const PROPTEST_SEED: &str = "20261213";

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
            cmd.arg("--workspace").args(["--exclude", "ikseed-benches"]);
        }
    }
    cmd.args(extra);
    status(&mut cmd)
}

/// The layer check: every workspace dependency must be of a strictly lower layer.
fn layer_check(ws: &Workspace) -> Result<()> {
    let mut bad = Vec::new();
    for l in &ws.layers {
        for d in &l.deps {
            let Some(dep) = ws.layers.iter().find(|x| &x.package == d) else { continue };
            if dep.level >= l.level {
                bad.push(format!(
                    "{} (layer {}) depends on {} (layer {}): a crate may only depend on lower layers",
                    l.package, l.level, dep.package, dep.level
                ));
            }
        }
    }
    if bad.is_empty() {
        println!("layer check: ok ({} crates)", ws.layers.len());
        Ok(())
    } else {
        bail!("layer check failed:\n  {}", bad.join("\n  "))
    }
}

fn ci(ws: &Workspace) -> Result<()> {
    status(cargo().current_dir(&ws.root).args(["fmt", "--all", "--", "--check"]))?;
    layer_check(ws)?;
    status(cargo().current_dir(&ws.root).args(["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]))?;
    test(ws, None, &[])
}

fn bench(ws: &Workspace, layer: Option<&str>, peers: bool, extra: &[String]) -> Result<()> {
    let targets: Vec<String> = match layer {
        Some(l) => {
            let name = ws.layer(l)?.name.clone();
            if !ws.bench_targets.contains(&name) {
                bail!("layer '{name}' has no bench target in benches/Cargo.toml");
            }
            vec![name]
        }
        None => ws.layers.iter().map(|l| l.name.clone()).filter(|n| ws.bench_targets.contains(n)).collect(),
    };
    let started = std::time::SystemTime::now();
    for t in &targets {
        let mut cmd = cargo();
        cmd.current_dir(&ws.root).args(["bench", "-p", "ikseed-benches", "--bench", t, "--"]).args(extra);
        status(&mut cmd)?;
    }
    let peer_runs = if peers { run_peers(ws)? } else { Vec::new() };
    write_summary(ws, &targets, started, &peer_runs)
}

/// Criterion's medians for the benchmarks of these targets measured since `since`.
fn collect_estimates(root: &Path, targets: &[String], since: std::time::SystemTime) -> Result<BTreeMap<String, f64>> {
    let mut out = BTreeMap::new();
    let dir = root.join("target/criterion");
    let mut stack = vec![dir];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == "estimates.json")
                && p.parent().is_some_and(|x| x.ends_with("new"))
            {
                let modified = e.metadata().and_then(|m| m.modified()).ok();
                if modified.is_some_and(|m| m < since) {
                    continue;
                }
                let bench_json = p.with_file_name("benchmark.json");
                let Ok(b) = std::fs::read(&bench_json) else { continue };
                let b: Value = serde_json::from_slice(&b)?;
                let id = b["full_id"].as_str().unwrap_or_default().to_string();
                if !targets.iter().any(|t| id.starts_with(&format!("{t}/"))) {
                    continue;
                }
                let est: Value = serde_json::from_slice(&std::fs::read(&p)?)?;
                if let Some(median) = est["median"]["point_estimate"].as_f64() {
                    out.insert(id, median);
                }
            }
        }
    }
    Ok(out)
}

fn fmt_ns(ns: f64) -> String {
    if ns < 1e3 {
        format!("{ns:.1} ns")
    } else if ns < 1e6 {
        format!("{:.2} us", ns / 1e3)
    } else if ns < 1e9 {
        format!("{:.2} ms", ns / 1e6)
    } else {
        format!("{:.2} s", ns / 1e9)
    }
}

struct PeerRun {
    name: String,
    command: String,
    output: String,
}

/// Runs the peer benchmarks of `../shared/bench/peers` (reference material beside the repository)
/// sequentially, in this run, on this machine. Needs their venv (`bash setup.sh` there).
fn run_peers(ws: &Workspace) -> Result<Vec<PeerRun>> {
    let dir = ws.root.join("../shared/bench/peers");
    if !dir.exists() {
        eprintln!("xtask: --peers: {} is absent; no peer figures in this run", dir.display());
        return Ok(Vec::new());
    }
    let root = std::env::var("PEERS_ROOT").unwrap_or_else(|_| "/tmp/peers".into());
    let py = format!("{root}/venv/bin/python");
    if !Path::new(&py).exists() {
        bail!("--peers: {py} not found; run `bash {}/setup.sh` once (it installs the peers from PyPI)", dir.display());
    }
    let out_dir = format!("{root}/out");
    let runs: Vec<(&str, Vec<String>)> = vec![
        ("targets", vec![py.clone(), "make_targets.py".into(), "1000".into(), "42".into()]),
        ("pinocchio_cpp", vec!["bash".into(), "build_pin_cpp.sh".into(), "1000000".into()]),
        ("rtb", vec![py.clone(), "bench_rtb.py".into()]),
        ("tracik_speed", vec![py.clone(), "bench_tracik.py".into(), "Speed".into()]),
        ("pygad", vec![py.clone(), "bench_pygad.py".into(), "3".into()]),
    ];
    let mut results = Vec::new();
    for (name, argv) in runs {
        eprintln!("xtask: peer {name}: {}", argv.join(" "));
        let out = Command::new(&argv[0])
            .args(&argv[1..])
            .current_dir(&dir)
            .env("PEERS_OUT", &out_dir)
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .output()
            .with_context(|| format!("running peer {name}"))?;
        let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
        if !out.status.success() {
            text.push_str(&format!("\n(failed: {})\n{}", out.status, String::from_utf8_lossy(&out.stderr)));
        }
        print!("{text}");
        results.push(PeerRun { name: name.into(), command: argv.join(" "), output: text });
    }
    Ok(results)
}

fn write_summary(ws: &Workspace, targets: &[String], since: std::time::SystemTime, peers: &[PeerRun]) -> Result<()> {
    let est = collect_estimates(&ws.root, targets, since)?;
    let dir = ws.root.join("target/xtask");
    std::fs::create_dir_all(&dir)?;
    let mut md = String::new();
    writeln!(md, "# ikseed benchmark summary\n")?;
    writeln!(
        md,
        "Medians from criterion, this run (`cargo xtask bench{}`).\n",
        match targets {
            [one] => format!(" --layer {one}"),
            _ => String::new(),
        }
    )?;
    writeln!(md, "| benchmark | median |\n|---|---|")?;
    for (id, ns) in &est {
        writeln!(md, "| `{id}` | {} |", fmt_ns(*ns))?;
    }
    for p in peers {
        writeln!(md, "\n## Peer: {} (`{}`)\n\n```\n{}\n```", p.name, p.command, p.output.trim_end())?;
    }
    let json = serde_json::json!({
        "targets": targets,
        "medians_ns": est,
        "peers": peers.iter().map(|p| serde_json::json!({"name": p.name, "command": p.command, "output": p.output})).collect::<Vec<_>>(),
    });
    std::fs::write(dir.join("bench-summary.md"), &md)?;
    std::fs::write(dir.join("bench-summary.json"), serde_json::to_string_pretty(&json)?)?;
    println!("{md}");
    println!("xtask: wrote {} and bench-summary.json", dir.join("bench-summary.md").display());
    Ok(())
}
