//! Cross-check on robots ikseed did not write (issues 24 and 25): PR2, TALOS and TIAGo++, and the
//! UR5 and xArm7 as pose maps, from example-robot-data 6.0.0, unmodified, through the files of `data/your-robot` that
//! `docs/your-robot.md` walks through: `robot inspect` drafts the arms the guide ships, `seed`
//! finds feasible seeds for the front grasp and the two-handed scenario, and `eval` with its
//! default baselines runs from them. The package is found as the benchmarks find it
//! (`$IKSEED_EXAMPLE_ROBOT_DATA`, `data/your-robot/erd`, the venv `/tmp/erd`); without it the test
//! says that it skips. The grid is coarsened to 6 degrees here (the maps build in the test
//! profile); the guide's figures come from the files as they are.

use std::path::{Path, PathBuf};
mod common;

use common::ikseed;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

use ikseed_kinematics::testing::example_robot_data;

/// A copy of `data/your-robot` in `dir`, its `erd` link made, the grids coarsened.
fn your_robot(dir: &Path, erd: &Path) -> PathBuf {
    let ours = data().join("your-robot");
    for robot in ["pr2", "talos", "tiago", "ur5", "xarm7"] {
        std::fs::create_dir_all(dir.join(robot)).unwrap();
        for f in std::fs::read_dir(ours.join(robot)).unwrap().flatten() {
            let text = std::fs::read_to_string(f.path()).unwrap();
            let text =
                if text.contains("[robot]") { text.replace("[ga]", "[map]\nstep_deg = 6.0\n\n[ga]") } else { text };
            std::fs::write(dir.join(robot).join(f.file_name()), text).unwrap();
        }
    }
    std::os::unix::fs::symlink(erd, dir.join("erd")).unwrap();
    dir.to_path_buf()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The lines of an arms file that `robot inspect`'s draft and the shipped file must share: no
/// comments, no `robot`, no rest poses, none of the keys in `also` (the shipped files name some
/// arms their own way).
fn arm_fields(p: &Path, also: &[&str]) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .filter(|l| {
            !l.starts_with('#')
                && !l.starts_with("robot =")
                && !l.starts_with("rest")
                && !also.iter().any(|k| l.starts_with(k))
                && !l.trim().is_empty()
        })
        .map(str::to_string)
        .collect()
}

/// `ikseed seed` of a scenario for 10 generations into `out`: its best seed is feasible, with a
/// state in every step.
fn seed_runs(what: &str, sc: &Path, cache: &Path, out: &Path) {
    let (ok, stdout, stderr) = ikseed(&[
        "seed",
        "--scenario",
        s(sc),
        "--map-cache",
        s(cache),
        "--out",
        s(out),
        "--generations",
        "10",
        "--quiet",
    ]);
    assert!(ok, "{what}: {stdout}{stderr}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("seeds.json")).unwrap()).unwrap();
    assert!(doc["best"]["fitness"].as_f64().unwrap() > 0.0, "{what}: {stdout}");
    assert!(doc["best"]["steps"].as_array().unwrap().iter().all(|st| st["state"].is_object()));
}

/// `ikseed eval` of the seeds in `out` (10 trials, the default baselines); returns its report.
fn eval_runs(what: &str, sc: &Path, cache: &Path, out: &Path) -> String {
    let (ok, stdout, stderr) = ikseed(&[
        "eval",
        "--scenario",
        s(sc),
        "--seeds",
        s(&out.join("seeds.json")),
        "--map-cache",
        s(cache),
        "--out",
        s(&out.join("eval")),
        "--trials",
        "10",
        "--quiet",
    ]);
    assert!(ok, "{what} eval: {stdout}{stderr}");
    assert!(!stderr.contains("panicked") && !stdout.contains("NaN"), "{what}: {stderr}");
    stdout
}

/// The installed package, a copy of `data/your-robot` linked to it in a temporary folder, and a
/// map cache there; `None`, saying that the test skips, without the package.
struct Installed {
    erd: PathBuf,
    tmp: tempfile::TempDir,
    dir: PathBuf,
    cache: PathBuf,
}

fn installed() -> Option<Installed> {
    let Some(erd) = example_robot_data() else {
        eprintln!("skipped: example-robot-data not installed (pip install example-robot-data==6.0.0)");
        return None;
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = your_robot(&tmp.path().join("your-robot"), &erd);
    let cache = tmp.path().join("cache");
    Some(Installed { erd, tmp, dir, cache })
}

#[test]
fn pr2_talos_and_tiago_from_unmodified_urdfs() {
    let Some(Installed { erd, tmp, dir, cache }) = installed() else { return };
    for (robot, urdf) in [
        ("pr2", "pr2_description/urdf/pr2.urdf"),
        ("talos", "talos_data/robots/talos_reduced.urdf"),
        ("tiago", "tiago_description/robots/tiago_dual.urdf"),
    ] {
        // The shipped arms are what `robot inspect` drafts (the guide's files add rest poses).
        let draft = tmp.path().join(format!("{robot}-draft.toml"));
        let (ok, _, stderr) = ikseed(&["robot", "inspect", s(&erd.join(urdf)), "--write-arms", s(&draft)]);
        assert!(ok, "{robot}: {stderr}");
        assert_eq!(
            arm_fields(&draft, &[]),
            arm_fields(&dir.join(robot).join("arms.toml"), &[]),
            "{robot}: the shipped arms are not the draft"
        );
        for scenario in ["front-grasp", "two-hands"] {
            let sc = dir.join(robot).join(format!("{scenario}.toml"));
            seed_runs(&format!("{robot} {scenario}"), &sc, &cache, &tmp.path().join(format!("{robot}-{scenario}")));
        }
        // eval with its default baselines (random, mid, zero; the ones that cannot be made say
        // why), from the seeds just made, a few trials.
        let sc = dir.join(robot).join("front-grasp.toml");
        let stdout = eval_runs(robot, &sc, &cache, &tmp.path().join(format!("{robot}-front-grasp")));
        assert!(stdout.contains("| random") && stdout.contains("| mid"), "{robot}: {stdout}");
    }
}

/// The UR5 and the xArm7 (example-robot-data 6.0.0, unmodified: fixed to a bare `world` link,
/// joints of +-2 pi), arms without a spherical wrist: `robot inspect --base` drafts the pose-map
/// arm the guide ships (its name aside), the virtual base goes in front of their `world`, and
/// `seed` and `eval` run on their front grasps.
#[test]
fn ur5_and_xarm7_as_pose_maps_from_unmodified_urdfs() {
    let Some(Installed { erd, tmp, dir, cache }) = installed() else { return };
    for (robot, urdf, base) in [
        ("ur5", "ur_description/urdf/ur5_robot.urdf", "base_link"),
        ("xarm7", "xarm_description/urdf/xarm7.urdf", "link_base"),
    ] {
        let draft = tmp.path().join(format!("{robot}-draft.toml"));
        let (ok, stdout, stderr) =
            ikseed(&["robot", "inspect", s(&erd.join(urdf)), "--base", base, "--write-arms", s(&draft)]);
        assert!(ok, "{robot}: {stderr}");
        assert!(stdout.contains("proposed as a pose map"), "{robot}: {stdout}");
        assert_eq!(
            arm_fields(&draft, &["name ="]),
            arm_fields(&dir.join(robot).join("arms.toml"), &["name ="]),
            "{robot}: the shipped arms are not the draft"
        );
        let sc = dir.join(robot).join("front-grasp.toml");
        let out = tmp.path().join(format!("{robot}-front-grasp"));
        seed_runs(robot, &sc, &cache, &out);
        eval_runs(robot, &sc, &cache, &out);
    }
}
