//! The workspace as `cargo metadata` describes it: its packages, their layers, and the layer check.

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// One layer: a workspace crate other than `xtask` and `ikseed-benches`.
#[derive(Debug, Clone)]
pub struct Layer {
    /// The crate's name without the `ikseed-` prefix (`seed` for `ikseed` itself).
    pub name: String,
    /// The package name.
    pub package: String,
    /// `[package.metadata.ikseed] layer`.
    pub level: i64,
    /// Workspace packages this one depends on (normal and build dependencies).
    pub deps: Vec<String>,
}

/// One workspace package, as the tidy checks need it.
#[derive(Debug, Clone)]
pub struct Package {
    /// The package name.
    pub name: String,
    /// The folder of its `Cargo.toml`.
    pub dir: PathBuf,
    /// The source file of its library target, if it has one.
    pub lib: Option<PathBuf>,
    /// Whether it has a binary target.
    pub has_bin: bool,
}

/// The workspace: its root, layers, packages and the layers' bench targets.
#[derive(Debug)]
pub struct Workspace {
    /// The workspace root.
    pub root: PathBuf,
    /// The layers, by level then name.
    pub layers: Vec<Layer>,
    /// Every workspace package.
    pub packages: Vec<Package>,
    /// The bench targets of `ikseed-benches`.
    pub bench_targets: Vec<String>,
}

/// `cargo`, through `$CARGO` when cargo runs us.
pub fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

/// Runs a command, failing unless it succeeds.
pub fn status(cmd: &mut Command) -> Result<()> {
    eprintln!("xtask: running {cmd:?}");
    let st = cmd.status().with_context(|| format!("running {cmd:?}"))?;
    if !st.success() {
        bail!("{cmd:?} failed ({st})");
    }
    Ok(())
}

fn targets_of_kind<'a>(p: &'a Value, kind: &'a str) -> impl Iterator<Item = &'a Value> + 'a {
    p["targets"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(move |t| t["kind"].as_array().is_some_and(|k| k.iter().any(|k| k == kind)))
}

impl Workspace {
    /// Reads the workspace through `cargo metadata --no-deps`.
    pub fn load() -> Result<Workspace> {
        let out = cargo()
            .args(["metadata", "--format-version", "1", "--no-deps"])
            .output()
            .context("running cargo metadata")?;
        if !out.status.success() {
            bail!("cargo metadata failed:\n{}", String::from_utf8_lossy(&out.stderr));
        }
        Self::from_metadata(&serde_json::from_slice(&out.stdout)?)
    }

    /// The workspace of a `cargo metadata` document.
    pub fn from_metadata(meta: &Value) -> Result<Workspace> {
        let root = PathBuf::from(meta["workspace_root"].as_str().context("workspace_root")?);
        let packages = meta["packages"].as_array().context("packages")?;
        let names: Vec<String> = packages.iter().filter_map(|p| p["name"].as_str().map(String::from)).collect();
        let mut layers = Vec::new();
        let mut bench_targets = Vec::new();
        let mut infos = Vec::new();
        for p in packages {
            let name = p["name"].as_str().unwrap_or_default().to_string();
            let manifest = PathBuf::from(p["manifest_path"].as_str().unwrap_or_default());
            infos.push(Package {
                name: name.clone(),
                dir: manifest.parent().map(PathBuf::from).unwrap_or_default(),
                lib: targets_of_kind(p, "lib").next().and_then(|t| t["src_path"].as_str()).map(PathBuf::from),
                has_bin: targets_of_kind(p, "bin").next().is_some(),
            });
            if name == "ikseed-benches" {
                bench_targets
                    .extend(targets_of_kind(p, "bench").map(|t| t["name"].as_str().unwrap_or_default().into()));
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
        Ok(Workspace { root, layers, packages: infos, bench_targets })
    }

    /// The layer of this short or package name.
    pub fn layer(&self, name: &str) -> Result<&Layer> {
        self.layers.iter().find(|l| l.name == name || l.package == name).with_context(|| {
            let known: Vec<&str> = self.layers.iter().map(|l| l.name.as_str()).collect();
            format!("unknown layer '{name}' (layers: {})", known.join(", "))
        })
    }
}

/// The layer check's findings: every workspace dependency on a crate of the same or a higher
/// layer, one sentence each.
pub fn layer_violations(layers: &[Layer]) -> Vec<String> {
    let mut bad = Vec::new();
    for l in layers {
        for d in &l.deps {
            let Some(dep) = layers.iter().find(|x| &x.package == d) else { continue };
            if dep.level >= l.level {
                bad.push(format!(
                    "{} (layer {}) depends on {} (layer {}): a crate may only depend on lower layers",
                    l.package, l.level, dep.package, dep.level
                ));
            }
        }
    }
    bad
}

/// The layer check: fails naming every dependency on a crate of the same or a higher layer.
pub fn layer_check(ws: &Workspace) -> Result<()> {
    let bad = layer_violations(&ws.layers);
    if bad.is_empty() {
        println!("layer check: ok ({} crates)", ws.layers.len());
        Ok(())
    } else {
        bail!("layer check failed:\n  {}", bad.join("\n  "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(package: &str, level: i64, deps: &[&str]) -> Layer {
        Layer {
            name: package.into(),
            package: package.into(),
            level,
            deps: deps.iter().map(|d| d.to_string()).collect(),
        }
    }

    #[test]
    fn a_dependency_on_the_same_or_a_higher_layer_is_reported() {
        let layers = [
            layer("low", 0, &[]),
            layer("mid", 1, &["low", "peer"]),
            layer("peer", 1, &["high"]),
            layer("high", 2, &[]),
        ];
        let bad = layer_violations(&layers);
        assert_eq!(bad.len(), 2, "{bad:?}");
        assert!(bad[0].starts_with("mid (layer 1) depends on peer (layer 1)"), "{bad:?}");
        assert!(bad[1].starts_with("peer (layer 1) depends on high (layer 2)"), "{bad:?}");
        assert!(layer_violations(&layers[..1]).is_empty());
    }

    #[test]
    fn metadata_gives_layers_packages_and_bench_targets() {
        let meta = serde_json::json!({
            "workspace_root": "/ws",
            "packages": [
                {"name": "ikseed-fs", "manifest_path": "/ws/crates/ikseed-fs/Cargo.toml",
                 "metadata": {"ikseed": {"layer": 0}}, "dependencies": [{"name": "libc", "kind": null}],
                 "targets": [{"kind": ["lib"], "src_path": "/ws/crates/ikseed-fs/src/lib.rs"}]},
                {"name": "ikseed", "manifest_path": "/ws/crates/ikseed/Cargo.toml",
                 "metadata": {"ikseed": {"layer": 3}},
                 "dependencies": [{"name": "ikseed-fs", "kind": null}, {"name": "ikseed-fs", "kind": "dev"}],
                 "targets": [{"kind": ["lib"], "src_path": "/ws/crates/ikseed/src/lib.rs"}]},
                {"name": "ikseed-benches", "manifest_path": "/ws/benches/Cargo.toml",
                 "metadata": {"ikseed": {"layer": 99}}, "dependencies": [],
                 "targets": [{"kind": ["lib"], "src_path": "/ws/benches/lib.rs"}, {"kind": ["bench"], "name": "ga"}]},
                {"name": "ikseed-cli", "manifest_path": "/ws/crates/ikseed-cli/Cargo.toml",
                 "metadata": {"ikseed": {"layer": 4}}, "dependencies": [],
                 "targets": [{"kind": ["bin"], "src_path": "/ws/crates/ikseed-cli/src/main.rs"}]}
            ]
        });
        let ws = Workspace::from_metadata(&meta).expect("a workspace");
        let names: Vec<&str> = ws.layers.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["fs", "seed", "cli"]);
        assert_eq!(ws.layer("seed").expect("seed").deps, ["ikseed-fs"]);
        assert_eq!(ws.bench_targets, ["ga"]);
        let cli = ws.packages.iter().find(|p| p.name == "ikseed-cli").expect("cli");
        assert!(cli.lib.is_none() && cli.has_bin);
        assert_eq!(cli.dir, PathBuf::from("/ws/crates/ikseed-cli"));
        let missing = serde_json::json!({"workspace_root": "/ws", "packages": [{"name": "x", "manifest_path": "/ws/x/Cargo.toml"}]});
        assert!(Workspace::from_metadata(&missing).is_err(), "a package without a layer is an error");
    }
}
