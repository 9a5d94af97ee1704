//! `target/xtask/bench-summary.json`: every benchmark's latest criterion median, the bench
//! targets' printed reports and the peers' raw output, each with the run that measured it.
//!
//! A run of `cargo xtask bench` merges into the summary: the medians it measured replace the
//! earlier ones of the same ids, its peers replace theirs, its bench targets' outputs go before
//! the earlier ones (a figure is read from the newest output that prints it, so a report only a
//! long run prints, such as the 1e9-sample map's, outlives the shorter runs after it), and
//! everything else stays, still naming the run it came from. So the documentation's tables can
//! say which figures come from one run (a ratio is only meaningful within one run on this
//! shared host) and which do not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

/// One run of `cargo xtask bench`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// The commit measured (`git rev-parse --short HEAD`, with `+changes` for a dirty tree).
    pub commit: String,
    /// The command line (`cargo xtask bench --peers`, ...).
    pub command: String,
    /// Seconds since the Unix epoch at its start.
    #[serde(default)]
    pub unix_time: u64,
    /// Anything a reader of the figures must know about the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// What a bench target or a peer printed, and the run it printed it in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// The run (an index into [`Summary::runs`]); `None` for a summary written before runs were
    /// recorded.
    #[serde(default)]
    pub run: Option<usize>,
    /// Standard output (a failed peer's also has its status and standard error at the end).
    pub text: String,
}

/// One peer benchmark's raw output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerRun {
    /// The peer's key (`pinocchio_cpp`, `rtb`, ...: [`crate::peers::PEERS`]).
    pub name: String,
    /// The command, run in its script's folder.
    pub command: String,
    /// Its standard output.
    pub output: String,
    /// Whether it exited successfully.
    #[serde(default = "yes")]
    pub ok: bool,
    /// The run (an index into [`Summary::runs`]).
    #[serde(default)]
    pub run: Option<usize>,
}

/// How many outputs of one bench target the summary keeps.
pub const OUTPUTS_KEPT: usize = 4;

fn yes() -> bool {
    true
}

/// The summary file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The bench targets of the last run.
    #[serde(default)]
    pub targets: Vec<String>,
    /// Criterion's median per benchmark id (`group/function`), in nanoseconds.
    #[serde(default)]
    pub medians_ns: BTreeMap<String, f64>,
    /// The run of each median.
    #[serde(default)]
    pub median_runs: BTreeMap<String, usize>,
    /// Each bench target's standard output (its reports beside criterion's lines), newest
    /// first, at most [`OUTPUTS_KEPT`] per target.
    #[serde(default)]
    pub outputs: BTreeMap<String, Vec<Output>>,
    /// The peers' output.
    #[serde(default)]
    pub peers: Vec<PeerRun>,
    /// The runs the figures come from.
    #[serde(default)]
    pub runs: Vec<Run>,
}

impl Summary {
    /// Reads a summary; an absent file is an empty summary.
    pub fn read(path: &Path) -> Result<Summary> {
        match std::fs::read(path) {
            Ok(bytes) => serde_json::from_slice(&bytes).with_context(|| format!("reading {}", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Summary::default()),
            Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
        }
    }

    /// Writes the summary as pretty JSON.
    pub fn write(&self, path: &Path) -> Result<()> {
        std::fs::write(path, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Merges one run's figures: its medians, the outputs of its bench targets and its peers
    /// replace those they measure again; runs no figure names any more are dropped.
    pub fn merge(
        &mut self,
        run: Run,
        targets: &[String],
        medians: &BTreeMap<String, f64>,
        outputs: &BTreeMap<String, String>,
        peers: Vec<PeerRun>,
    ) {
        let r = self.runs.len();
        self.runs.push(run);
        self.targets = targets.to_vec();
        for (id, ns) in medians {
            self.medians_ns.insert(id.clone(), *ns);
            self.median_runs.insert(id.clone(), r);
        }
        for (t, text) in outputs {
            let list = self.outputs.entry(t.clone()).or_default();
            list.insert(0, Output { run: Some(r), text: text.clone() });
            list.truncate(OUTPUTS_KEPT);
        }
        for mut p in peers {
            p.run = Some(r);
            self.peers.retain(|q| q.name != p.name);
            self.peers.push(p);
        }
        self.prune();
    }

    /// Drops the runs nothing refers to, renumbering the references.
    pub fn prune(&mut self) {
        let used: BTreeSet<usize> = self
            .median_runs
            .values()
            .copied()
            .chain(self.outputs.values().flatten().filter_map(|o| o.run))
            .chain(self.peers.iter().filter_map(|p| p.run))
            .filter(|&r| r < self.runs.len())
            .collect();
        let new_index: BTreeMap<usize, usize> = used.iter().enumerate().map(|(new, &old)| (old, new)).collect();
        let remap = |r: &mut usize| *r = new_index.get(r).copied().unwrap_or(usize::MAX);
        self.median_runs.values_mut().for_each(remap);
        self.median_runs.retain(|_, r| *r != usize::MAX);
        for o in self.outputs.values_mut().flatten() {
            o.run = o.run.and_then(|r| new_index.get(&r).copied());
        }
        for p in &mut self.peers {
            p.run = p.run.and_then(|r| new_index.get(&r).copied());
        }
        let runs = std::mem::take(&mut self.runs);
        self.runs = runs.into_iter().enumerate().filter(|(i, _)| used.contains(i)).map(|(_, r)| r).collect();
    }

    /// The peer of this key, if it ran.
    pub fn peer(&self, name: &str) -> Option<&PeerRun> {
        self.peers.iter().find(|p| p.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(commit: &str) -> Run {
        Run { commit: commit.into(), command: "cargo xtask bench".into(), unix_time: 0, note: None }
    }

    #[test]
    fn a_run_replaces_what_it_measured_and_keeps_the_rest() {
        let mut s = Summary::default();
        let m = |pairs: &[(&str, f64)]| pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        let peer = |name: &str, output: &str| PeerRun {
            name: name.into(),
            command: "python x.py".into(),
            output: output.into(),
            ok: true,
            run: None,
        };
        s.merge(
            run("a"),
            &["kinematics".into(), "seed".into()],
            &m(&[("kinematics/panda/fk_tip", 100.0), ("seed/front_grasp_50x300", 1e9)]),
            &BTreeMap::from([("kinematics".to_string(), "report a".to_string())]),
            vec![peer("pinocchio_cpp", "| x | 400.0 |"), peer("pygad", "old")],
        );
        s.merge(
            run("b"),
            &["seed".into()],
            &m(&[("seed/front_grasp_50x300", 0.9e9)]),
            &BTreeMap::new(),
            vec![peer("pygad", "new")],
        );
        assert_eq!(s.targets, ["seed"]);
        assert_eq!(s.medians_ns["kinematics/panda/fk_tip"], 100.0);
        assert_eq!(s.medians_ns["seed/front_grasp_50x300"], 0.9e9);
        let commit = |r: usize| s.runs[r].commit.as_str();
        assert_eq!(commit(s.median_runs["kinematics/panda/fk_tip"]), "a");
        assert_eq!(commit(s.median_runs["seed/front_grasp_50x300"]), "b");
        assert_eq!(commit(s.outputs["kinematics"][0].run.unwrap()), "a");
        assert_eq!(s.peer("pygad").map(|p| (p.output.as_str(), commit(p.run.unwrap()))), Some(("new", "b")));
        assert_eq!(commit(s.peer("pinocchio_cpp").unwrap().run.unwrap()), "a");

        // Once nothing names run "a", it goes, and the references are renumbered.
        s.merge(
            run("c"),
            &["kinematics".into()],
            &m(&[("kinematics/panda/fk_tip", 90.0)]),
            &BTreeMap::from([("kinematics".to_string(), "report c".to_string())]),
            vec![peer("pinocchio_cpp", "| x | 380.0 |")],
        );
        let commits: Vec<&str> = s.runs.iter().map(|r| r.commit.as_str()).collect();
        assert_eq!(commits, ["a", "b", "c"], "run a's output is still kept");
        let outputs: Vec<(&str, &str)> =
            s.outputs["kinematics"].iter().map(|o| (o.text.as_str(), s.runs[o.run.unwrap()].commit.as_str())).collect();
        assert_eq!(outputs, [("report c", "c"), ("report a", "a")]);
        for k in 0..OUTPUTS_KEPT {
            s.merge(
                run(&format!("d{k}")),
                &[],
                &BTreeMap::new(),
                &BTreeMap::from([("kinematics".into(), "d".into())]),
                vec![],
            );
        }
        let commits: Vec<&str> = s.runs.iter().map(|r| r.commit.as_str()).collect();
        assert_eq!(
            commits,
            ["b", "c", "d0", "d1", "d2", "d3"],
            "at most {OUTPUTS_KEPT} outputs; run a goes with its last"
        );
        assert_eq!(s.runs[s.median_runs["seed/front_grasp_50x300"]].commit, "b");
    }

    #[test]
    fn a_summary_without_runs_still_reads() {
        let old = r#"{"medians_ns": {"seed/pouring_50x300": 1.5e9}, "peers": [{"name": "rtb", "command": "c", "output": "o"}], "targets": ["seed"]}"#;
        let s: Summary = serde_json::from_str(old).expect("the format before runs were recorded");
        assert_eq!(s.medians_ns["seed/pouring_50x300"], 1.5e9);
        assert!(s.median_runs.is_empty() && s.runs.is_empty());
        assert!(s.peer("rtb").is_some_and(|p| p.ok && p.run.is_none()));
    }
}
