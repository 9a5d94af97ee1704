//! `cargo xtask bench`: every layer's criterion bench target, the peers in the same run, the
//! summary and the documentation's tables.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::SystemTime;

use anyhow::{Context, Result, bail};
use serde_json::Value;

use crate::peers;
use crate::summary::{PeerRun, Run, Summary};
use crate::tables::{self, fmt_ns};
use crate::workspace::{Workspace, cargo};

/// The summary's path.
pub fn summary_path(root: &Path) -> PathBuf {
    root.join("target/xtask/bench-summary.json")
}

/// The document whose tables the summary renders.
pub fn doc_path(root: &Path) -> PathBuf {
    root.join("docs/benchmarks.md")
}

/// Runs the bench targets (one layer's, or all), with `peers` the peer benchmarks in the same
/// run; merges the figures into the summary, writes this run's `bench-summary.md`, and renders
/// the tables of `docs/benchmarks.md`.
pub fn bench(ws: &Workspace, layer: Option<&str>, peers: bool, extra: &[String]) -> Result<()> {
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
    let mut command = String::from("cargo xtask bench");
    if let Some(l) = layer {
        write!(command, " --layer {l}")?;
    }
    if peers {
        command.push_str(" --peers");
    }
    if !extra.is_empty() {
        write!(command, " -- {}", extra.join(" "))?;
    }
    let started = SystemTime::now();
    let unix_time = started.duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let run = Run { commit: commit(&ws.root), command, unix_time, note: None };
    let env = if peers { peers::env(&ws.root)? } else { None };
    let mut peer_runs = match &env {
        Some(env) => peers::run(env, true)?,
        None => Vec::new(),
    };
    let mut outputs = BTreeMap::new();
    for t in &targets {
        let mut cmd = cargo();
        cmd.current_dir(&ws.root).args(["bench", "-p", "ikseed-benches", "--bench", t, "--"]).args(extra);
        if let Some(env) = &env {
            cmd.env("PEERS_OUT", &env.out);
        }
        outputs.insert(t.clone(), run_captured(&mut cmd)?);
    }
    if let Some(env) = &env {
        peer_runs.extend(peers::run(env, false)?);
    }
    let medians = collect_estimates(&ws.root, &targets, started)?;
    let dir = ws.root.join("target/xtask");
    std::fs::create_dir_all(&dir)?;
    let md = run_markdown(&run, &medians, &peer_runs);
    std::fs::write(dir.join("bench-summary.md"), &md)?;
    println!("{md}");
    let path = summary_path(&ws.root);
    let mut summary = Summary::read(&path)?;
    summary.merge(run, &targets, &medians, &outputs, peer_runs);
    summary.write(&path)?;
    println!("xtask: wrote {} and {}", dir.join("bench-summary.md").display(), path.display());
    tables::rewrite_file(&doc_path(&ws.root), &summary)
}

/// `cargo xtask bench-docs`: renders the tables of `docs/benchmarks.md` from the summary as it
/// is, without running anything.
pub fn bench_docs(ws: &Workspace) -> Result<()> {
    let path = summary_path(&ws.root);
    if !path.exists() {
        bail!("{} does not exist: run `cargo xtask bench` first", path.display());
    }
    tables::rewrite_file(&doc_path(&ws.root), &Summary::read(&path)?)
}

/// The commit measured: `git rev-parse --short HEAD`, `+changes` when tracked files differ.
fn commit(root: &Path) -> String {
    let git = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(root)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(head) = git(&["rev-parse", "--short", "HEAD"]) else { return "unknown".into() };
    match git(&["status", "--porcelain", "--untracked-files=no"]) {
        Some(s) if !s.is_empty() => format!("{head}+changes"),
        _ => head,
    }
}

/// Runs a command, its standard output echoed as it comes and returned; fails unless it
/// succeeds.
fn run_captured(cmd: &mut Command) -> Result<String> {
    eprintln!("xtask: running {cmd:?}");
    let mut child = cmd.stdout(Stdio::piped()).spawn().with_context(|| format!("running {cmd:?}"))?;
    let mut text = String::new();
    let mut reader = BufReader::new(child.stdout.take().context("the child's standard output")?);
    let mut line = Vec::new();
    let mut stdout = std::io::stdout();
    while reader.read_until(b'\n', &mut line)? > 0 {
        stdout.write_all(&line)?;
        stdout.flush()?;
        text.push_str(&String::from_utf8_lossy(&line));
        line.clear();
    }
    let st = child.wait()?;
    if !st.success() {
        bail!("{cmd:?} failed ({st})");
    }
    Ok(text)
}

/// Criterion's medians for the benchmarks of these targets measured since `since`.
fn collect_estimates(root: &Path, targets: &[String], since: SystemTime) -> Result<BTreeMap<String, f64>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.join("target/criterion")];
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
                let Ok(b) = std::fs::read(p.with_file_name("benchmark.json")) else { continue };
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

/// This run's `bench-summary.md`: its medians and the peers' raw output.
fn run_markdown(run: &Run, medians: &BTreeMap<String, f64>, peers: &[PeerRun]) -> String {
    let mut md = String::new();
    md.push_str("# ikseed benchmark summary\n\n");
    md.push_str(&format!("Medians from criterion, this run (`{}`, commit `{}`).\n\n", run.command, run.commit));
    md.push_str("| benchmark | median |\n|---|---|\n");
    for (id, ns) in medians {
        md.push_str(&format!("| `{id}` | {} |\n", fmt_ns(*ns)));
    }
    for p in peers {
        md.push_str(&format!("\n## Peer: {} (`{}`)\n\n```\n{}\n```\n", p.name, p.command, p.output.trim_end()));
    }
    md
}
