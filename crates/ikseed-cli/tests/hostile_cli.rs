//! Hostile input and broken pipes (issue 31): no panic, no hang, no silent wrong answer, no mixed
//! outputs. Every test here failed before its fix.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
mod common;

use common::ikseed;

fn data(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(p)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const PANDA_ROW: &str = "panda_joint1,panda_joint2\n0.1,0.2\n";

/// Runs `ikseed` with a deadline: (exit code, stdout, stderr); a run past it is killed and fails
/// the test (a hang).
fn run_within(args: &[&str], secs: u64, stdout: Stdio, stderr: Stdio) -> (Option<i32>, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ikseed"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .unwrap();
    let t = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            panic!("ikseed {args:?} hung for {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn piped(args: &[&str], secs: u64) -> (Option<i32>, String, String) {
    run_within(args, secs, Stdio::piped(), Stdio::piped())
}

/// A scenario copy in `dir`, its robot paths made absolute, with `edit` applied to its text.
fn scenario_copy(dir: &Path, name: &str, edit: impl FnOnce(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(data("scenarios/front-grasp.toml")).unwrap();
    let robots = data("robots");
    let text = edit(text.replace("../robots", s(&robots)));
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn deeply_nested_xml_is_an_error_not_a_stack_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = dir.path().join("deep.urdf");
    let n = 30_000;
    std::fs::write(&urdf, format!("<robot name='r'>\n{}{}</robot>", "<a>".repeat(n), "</a>".repeat(n))).unwrap();
    let csv = dir.path().join("j.csv");
    std::fs::write(&csv, "x\n0\n").unwrap();
    let (code, _, stderr) = piped(&["fk", "--robot", s(&urdf), "--links", "a", "--joints", s(&csv)], 60);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("deep.urdf") && stderr.contains("nested more than 256 levels"), "{stderr}");
    let (code, _, stderr) =
        piped(&["map", "build", "--robot", s(&urdf), "--arm", "right", "--out", s(&dir.path().join("m"))], 60);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("nested more than"), "{stderr}");
}

#[test]
fn a_closed_or_full_standard_output_ends_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("j.csv");
    // Far more than a pipe holds, so that the writes meet the closed pipe.
    let mut text = String::from("panda_joint1\n");
    for i in 0..20_000 {
        text.push_str(&format!("{}\n", i as f64 * 1e-4));
    }
    std::fs::write(&csv, text).unwrap();
    let urdf = data("robots/panda/panda.urdf");
    let args = ["fk", "--robot", s(&urdf), "--links", "panda_link8", "--joints", s(&csv)];
    // `ikseed fk ... | head -0`: the reader goes away; ikseed ends quietly with 141.
    let mut child = Command::new(env!("CARGO_BIN_EXE_ikseed"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{stderr}");
    assert!(stderr.is_empty(), "a broken pipe is not reported: {stderr}");
    // `> /dev/full`: an error that names standard output, status 1, no panic.
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let (code, _, stderr) = run_within(&args, 60, Stdio::from(full), Stdio::piped());
        assert_eq!(code, Some(1), "{stderr}");
        assert!(stderr.contains("cannot write to standard output") && !stderr.contains("panicked"), "{stderr}");
    }
}

/// `2>/dev/full`: the notes are lost, the work is not.
#[test]
fn a_full_standard_error_loses_notes_not_work() {
    if !Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full on this system");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let full = || Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
    let map = dir.path().join("right.ikmap");
    let urdf = data("robots/seednoid/seednoid.urdf");
    let (code, _, _) = run_within(
        &["map", "build", "--robot", s(&urdf), "--arm", "right", "--step-deg", "10", "--out", s(&map)],
        120,
        Stdio::null(),
        full(),
    );
    assert_eq!(code, Some(0));
    assert!(map.is_file(), "the map was built");
    let out = dir.path().join("out");
    let cache = dir.path().join("cache");
    let sc = scenario_copy(dir.path(), "fg.toml", |t| t.replace("step_deg = 2.0", "step_deg = 10.0"));
    let (code, stdout, _) = run_within(
        &["seed", "--scenario", s(&sc), "--out", s(&out), "--map-cache", s(&cache), "--generations", "2"],
        300,
        Stdio::piped(),
        full(),
    );
    assert_eq!(code, Some(0), "{stdout}");
    assert!(out.join("seeds.json").is_file() && stdout.contains("best fitness"), "{stdout}");
}

#[cfg(unix)]
#[test]
fn a_fifo_as_any_input_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let f = s(&fifo);
    let urdf = data("robots/panda/panda.urdf");
    let seednoid = data("robots/seednoid/seednoid.urdf");
    let csv = dir.path().join("j.csv");
    std::fs::write(&csv, PANDA_ROW).unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["fk", "--robot", f, "--links", "a", "--joints", s(&csv)],
        vec!["fk", "--robot", s(&urdf), "--links", "panda_link8", "--joints", f],
        vec!["seed", "--scenario", f],
        vec!["map", "info", f],
        vec!["map", "build", "--robot", s(&seednoid), "--arms", f, "--arm", "right", "--out", "x.ikmap"],
        vec!["collide", "check", "--robot", s(&urdf), "--joints", f],
        vec!["collide", "check", "--robot", s(&urdf), "--joints", s(&csv), "--srdf", f],
        vec!["collide", "check", "--robot", s(&urdf), "--joints", s(&csv), "--env", f],
        vec!["ik", "batch", "--robot", s(&urdf), "--base", "panda_link0", "--tip", "panda_link8", "--targets", f],
    ];
    for args in cases {
        let (code, _, stderr) = piped(&args, 30);
        assert_eq!(code, Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains("named pipe (FIFO)"), "{args:?}: {stderr}");
    }
    // A scenario whose arms file is a FIFO.
    let sc = scenario_copy(dir.path(), "arms.toml", |t| {
        let start = t.find("arms = ").unwrap();
        let end = start + t[start..].find('\n').unwrap();
        format!("{}arms = \"{f}\"{}", &t[..start], &t[end..])
    });
    let (code, _, stderr) = piped(&["seed", "--scenario", s(&sc), "--map-cache", s(&dir.path().join("c"))], 60);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("named pipe (FIFO)"), "{stderr}");
}

/// The map cache's key holds the grid's exact parameters, and a cached map's grid is checked.
#[test]
fn cached_maps_are_keyed_exactly_and_their_grid_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let run = |sc: &Path| {
        piped(
            &[
                "seed",
                "--scenario",
                s(sc),
                "--map-cache",
                s(&cache),
                "--out",
                s(&dir.path().join("o")),
                "--generations",
                "1",
            ],
            300,
        )
    };
    let maps = || {
        let mut v: Vec<String> = std::fs::read_dir(&cache)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".ikmap"))
            .collect();
        v.sort();
        v
    };
    // Two steps that agree to four decimals make two maps.
    let a = scenario_copy(dir.path(), "a.toml", |t| t.replace("step_deg = 2.0", "step_deg = 5.999626"));
    let b = scenario_copy(dir.path(), "b.toml", |t| t.replace("step_deg = 2.0", "step_deg = 5.999638"));
    // (One generation may find no feasible seed, status 2: the maps are what counts here.)
    let (code, _, stderr) = run(&a);
    assert!(matches!(code, Some(0 | 2)), "{stderr}");
    let (code, _, stderr) = run(&b);
    assert!(matches!(code, Some(0 | 2)), "{stderr}");
    let two = maps();
    assert_eq!(two.len(), 2, "{two:?}");
    // A map of another grid copied under this one's name is found out and made again.
    let ten = scenario_copy(dir.path(), "ten.toml", |t| t.replace("step_deg = 2.0", "step_deg = 10.0"));
    let (code, _, stderr) = run(&ten);
    assert!(matches!(code, Some(0 | 2)), "{stderr}");
    let ten_name = maps().into_iter().find(|n| !two.contains(n)).unwrap();
    std::fs::copy(cache.join(&two[0]), cache.join(&ten_name)).unwrap();
    let (code, _, stderr) = run(&ten);
    assert!(matches!(code, Some(0 | 2)), "{stderr}");
    assert!(stderr.contains("making it again") && stderr.contains("sampled at"), "{stderr}");
    // A huge step is refused by name before any file is named.
    let huge = scenario_copy(dir.path(), "huge.toml", |t| t.replace("step_deg = 2.0", "step_deg = 1e300"));
    let (code, _, stderr) = run(&huge);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("map.step_deg") && !stderr.contains("too long"), "{stderr}");
}

#[test]
fn a_damaged_collision_matrix_cache_is_made_again() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let sc = scenario_copy(dir.path(), "fg.toml", |t| t.replace("step_deg = 2.0", "step_deg = 10.0"));
    let run = || {
        piped(
            &[
                "seed",
                "--scenario",
                s(&sc),
                "--map-cache",
                s(&cache),
                "--out",
                s(&dir.path().join("o")),
                "--generations",
                "1",
            ],
            300,
        )
    };
    let (code, _, stderr) = run();
    assert_eq!(code, Some(0), "{stderr}");
    let acm =
        std::fs::read_dir(&cache).unwrap().map(|e| e.unwrap().path()).find(|p| s(p).ends_with(".acm.srdf")).unwrap();
    // Half its entries removed: still a valid SRDF, but not the matrix that was generated.
    let text = std::fs::read_to_string(&acm).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept: Vec<&str> = lines
        .iter()
        .enumerate()
        .filter(|(i, l)| !l.contains("<disable_collisions") || i % 2 == 0)
        .map(|(_, l)| *l)
        .collect();
    assert!(kept.len() < lines.len());
    std::fs::write(&acm, kept.join("\n") + "\n").unwrap();
    let (code, _, stderr) = run();
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("collision matrix is damaged") && stderr.contains("checksum"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&acm).unwrap(), text, "made again, the same");
    let (code, _, stderr) = run();
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("using the cached collision matrix"), "{stderr}");
}

#[test]
fn late_failures_come_early_and_infeasible_runs_do_not_succeed() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let sc = scenario_copy(dir.path(), "fg.toml", |t| t.replace("step_deg = 2.0", "step_deg = 10.0"));
    // An --out that cannot be made (under a file) is found before any map is built.
    std::fs::write(dir.path().join("file"), "").unwrap();
    let out = dir.path().join("file/out");
    let (code, _, stderr) = piped(&["seed", "--scenario", s(&sc), "--map-cache", s(&cache), "--out", s(&out)], 60);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("--out") && stderr.contains("file/out"), "{stderr}");
    assert!(!cache.exists(), "the work started before the output folder was checked");
    let (code, _, stderr) = piped(&["eval", "--scenario", s(&sc), "--map-cache", s(&cache), "--out", s(&out)], 60);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("--out") && !cache.exists(), "{stderr}");
    // No feasible seed (the grasp inside the robot's trunk: every candidate collides): the
    // outputs are written, the status is 2.
    let far = scenario_copy(dir.path(), "far.toml", |t| {
        t.replace("step_deg = 2.0", "step_deg = 10.0").replace("xyz = [0.7, 0.0, 0.85]", "xyz = [0.0, 0.0, 0.85]")
    });
    let out = dir.path().join("far");
    let (code, stdout, stderr) =
        piped(&["seed", "--scenario", s(&far), "--map-cache", s(&cache), "--out", s(&out), "--generations", "1"], 300);
    assert_eq!(code, Some(2), "{stdout}{stderr}");
    assert!(stderr.contains("no feasible seed") && out.join("seeds.json").is_file(), "{stderr}");
    // The diagnosis says why, by rejected candidate, with the colliding pairs by name.
    assert!(stdout.contains("candidates examined") && stdout.contains("colliding"), "{stdout}");
    assert!(
        stdout.lines().any(|l| l.contains(" - ") && l.contains("in ") && l.contains("colliding candidates")),
        "{stdout}"
    );
    // Generations are bounded, in the file and on the command line.
    let many = scenario_copy(dir.path(), "many.toml", |t| t.replace("generations = 300", "generations = 2000000"));
    let (code, _, stderr) = piped(&["seed", "--scenario", s(&many)], 60);
    assert!(code == Some(1) && stderr.contains("ga.generations"), "{stderr}");
    let (code, _, stderr) = piped(&["seed", "--scenario", s(&sc), "--generations", "2000000"], 60);
    assert!(code == Some(1) && stderr.contains("ga.generations"), "{stderr}");
}

#[test]
fn an_arms_file_naming_a_missing_robot_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let arms = std::fs::read_to_string(data("robots/seednoid/arms.toml")).unwrap();
    let copy = dir.path().join("arms.toml");
    std::fs::write(&copy, arms.replace("robot = \"seednoid.urdf\"", "robot = \"seednoid-typo.urdf\"")).unwrap();
    let urdf = data("robots/seednoid/seednoid.urdf");
    let (code, _, stderr) = piped(
        &["map", "build", "--robot", s(&urdf), "--arms", s(&copy), "--arm", "right", "--out", s(&dir.path().join("m"))],
        60,
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("arms.toml") && stderr.contains("robot = \"seednoid-typo.urdf\""), "{stderr}");
}

#[test]
fn errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = data("robots/panda/panda.urdf");
    let seednoid = data("robots/seednoid/seednoid.urdf");
    // A negative number is a value, not a flag.
    let map = dir.path().join("m.ikmap");
    let (ok, _, stderr) =
        ikseed(&["map", "build", "--robot", s(&seednoid), "--arm", "right", "--step-deg", "20", "--out", s(&map)]);
    assert!(ok, "{stderr}");
    let (ok, _, stderr) = ikseed(&[
        "map",
        "query",
        s(&map),
        "--robot",
        s(&seednoid),
        "--pose",
        "0.3,-0.25,-0.1,0,0,0,1",
        "--radius",
        "-0.01",
    ]);
    assert!(!ok && stderr.contains("--radius must be from 0"), "{stderr}");
    // An OS error is said once.
    let (ok, _, stderr) = ikseed(&[
        "map",
        "build",
        "--robot",
        s(&seednoid),
        "--arm",
        "right",
        "--step-deg",
        "20",
        "--out",
        s(dir.path()),
    ]);
    assert!(!ok && stderr.matches("folder").count() == 1, "{stderr}");
    let (ok, _, stderr) = ikseed(&["fk", "--robot", s(dir.path()), "--links", "a", "--joints", s(&map)]);
    assert!(!ok && stderr.matches("folder").count() == 1, "{stderr}");
    let under_file = map.join("sub.ikmap");
    let (ok, _, stderr) = ikseed(&[
        "map",
        "build",
        "--robot",
        s(&seednoid),
        "--arm",
        "right",
        "--step-deg",
        "20",
        "--out",
        s(&under_file),
    ]);
    assert!(!ok && stderr.matches("os error").count() == 1, "{stderr}");
    // CR-only line ends are line ends; errors give the file's line.
    let csv = dir.path().join("cr.csv");
    std::fs::write(&csv, "panda_joint1,panda_joint2\r0,1\r0,x\r").unwrap();
    let (ok, _, stderr) = ikseed(&["fk", "--robot", s(&urdf), "--links", "panda_link8", "--joints", s(&csv)]);
    assert!(!ok && stderr.contains("line 3: column 'panda_joint2': 'x'") && !stderr.contains('\r'), "{stderr:?}");
    // fk names the line, as the parser does.
    std::fs::write(&csv, "# a comment\npanda_joint1\n\n0\nnan\n").unwrap();
    let (ok, _, stderr) = ikseed(&["fk", "--robot", s(&urdf), "--links", "panda_link8", "--joints", s(&csv)]);
    assert!(!ok && stderr.contains("line 5: variable 'panda_joint1' is NaN"), "{stderr}");
    // A pose that overflows is an error, not `inf`.
    let big = dir.path().join("big.urdf");
    std::fs::write(
        &big,
        r#"<robot name="big"><link name="a"/><link name="b"/><link name="c"/>
<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1e308 0 0"/>
<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<joint name="j2" type="fixed"><parent link="b"/><child link="c"/><origin xyz="1e308 0 0"/></joint></robot>"#,
    )
    .unwrap();
    std::fs::write(&csv, "j1\n0\n").unwrap();
    let (ok, stdout, stderr) = ikseed(&["fk", "--robot", s(&big), "--links", "c", "--joints", s(&csv)]);
    assert!(
        !ok && stderr.contains("joint 'j1': origin xyz") && stderr.contains("beyond 1e9") && !stdout.contains("inf"),
        "{stderr}"
    );
    // A link whose name holds a comma can be asked for with --link.
    let comma = dir.path().join("comma.urdf");
    std::fs::write(
        &comma,
        r#"<robot name="c"><link name="a"/><link name="b,c"/>
<joint name="j1" type="revolute"><parent link="a"/><child link="b,c"/><origin xyz="1 0 0"/>
<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#,
    )
    .unwrap();
    let (ok, stdout, stderr) = ikseed(&["fk", "--robot", s(&comma), "--link", "b,c", "--joints", s(&csv)]);
    assert!(ok, "{stderr}");
    assert!(stdout.starts_with("b,c_x,") && stdout.lines().nth(1) == Some("1.0,0.0,0.0,0.0,0.0,0.0,1.0"), "{stdout}");
}

#[test]
fn stale_temporaries_of_killed_runs_are_removed() {
    let dir = tempfile::tempdir().unwrap();
    // A process id that ran and ended.
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = dir.path().join(format!(".right.ikmap.tmp-{dead}-0"));
    std::fs::write(&stale, vec![0u8; 4096]).unwrap();
    let seednoid = data("robots/seednoid/seednoid.urdf");
    let map = dir.path().join("right.ikmap");
    let (ok, _, stderr) =
        ikseed(&["map", "build", "--robot", s(&seednoid), "--arm", "right", "--step-deg", "20", "--out", s(&map)]);
    assert!(ok, "{stderr}");
    assert!(map.is_file() && !stale.exists(), "the killed build's temporary is still there");
}
