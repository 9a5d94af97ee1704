//! `ikseed ik batch` end to end: the binary on CSV files, its results checked independently with
//! FK, its determinism, and its errors for bad files and arguments.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ikseed::kinematics::math::{pose_error_inf, pose_from_xyz_quat, pose_to_xyz_quat};
use ikseed::kinematics::{Chain, LoadOptions, Model};

fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/robots").join(path)
}

fn model(path: &str) -> Model {
    Model::from_urdf_file(data(path), &LoadOptions::default()).unwrap()
}

fn ikseed(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ikseed")).args(args).output().expect("the ikseed binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Deterministic configurations inside the limits (a fixed low-discrepancy sequence).
fn configurations(model: &Model, n: usize, salt: f64) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let unit: Vec<f64> = (0..model.num_variables())
                .map(|j| ((i as f64 + salt) * 0.618034 + j as f64 * 0.414214).fract())
                .collect();
            let mut q = model.zero_configuration();
            model.configuration_from_unit(&unit, &mut q);
            q
        })
        .collect()
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// Parses the results CSV: header and rows of cells.
fn parse(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.is_empty());
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

const PANDA: [&str; 7] =
    ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7"];

/// A Panda targets file: `id`, the pose, and seed columns named after the joints.
fn panda_targets(dir: &Path, n: usize) -> (String, Vec<[f64; 7]>) {
    let m = model("panda/panda.urdf");
    let chain = Chain::from_names(&m, "panda_link0", "panda_link8").unwrap();
    let mut text = format!("id,px,py,pz,qx,qy,qz,qw,{}\n", PANDA.join(","));
    let mut poses = Vec::new();
    for (i, (t, s)) in configurations(&m, n, 0.1).iter().zip(configurations(&m, n, 0.7)).enumerate() {
        let p = pose_to_xyz_quat(&chain.fk(t));
        poses.push(p);
        let cells: Vec<String> = p.iter().chain(&s).map(|x| format!("{x:?}")).collect();
        text.push_str(&format!("{i},{}\n", cells.join(",")));
    }
    (write(dir, "panda.csv", &text), poses)
}

/// Checks a results table against the targets by FK.
fn check_results(
    m: &Model,
    base: &str,
    tips: &[&str],
    header: &[String],
    rows: &[Vec<String>],
    poses: &[Vec<[f64; 7]>],
) {
    assert_eq!(&header[..5], ["status", "pos_err", "rot_err", "iters", "time_us"]);
    let chains: Vec<Chain> = tips.iter().map(|t| Chain::from_names(m, base, t).unwrap()).collect();
    assert_eq!(rows.len(), poses.len());
    for (row, want) in rows.iter().zip(poses) {
        assert_eq!(row[0], "converged", "{row:?}");
        let mut q = m.mid_configuration();
        for (name, cell) in header[5..].iter().zip(&row[5..]) {
            q[m.variable_id(name).unwrap().index()] = cell.parse().unwrap();
        }
        assert!(m.within_limits(&q, 0.0));
        for (chain, p) in chains.iter().zip(want) {
            let (ep, er) = pose_error_inf(&chain.fk(&q), &pose_from_xyz_quat(p).unwrap());
            assert!(ep <= 1e-5 && er <= 1e-5, "{ep} {er}");
            assert!(row[1].parse::<f64>().unwrap() <= 1e-5 && row[2].parse::<f64>().unwrap() <= 1e-5);
        }
    }
}

#[test]
fn panda_batch_from_csv_seeds_solves_every_target_and_prints_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let (targets, poses) = panda_targets(dir.path(), 30);
    let out = dir.path().join("out.csv");
    let urdf = data("panda/panda.urdf");
    let args = [
        "ik",
        "batch",
        "--robot",
        urdf.to_str().unwrap(),
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
        "--targets",
        &targets,
        "--seed",
        "csv",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = ikseed(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert_eq!(s.lines().count(), 1, "only the summary on stdout: {s}");
    assert!(s.starts_with("# ik batch: 30/30 solved (100.0%), time per solve: mean "), "{s}");
    assert!(s.contains(" us, median ") && s.contains(" us, p95 "), "{s}");
    let text = std::fs::read_to_string(&out).unwrap();
    let (header, rows) = parse(&text);
    assert_eq!(header[5..], PANDA);
    check_results(
        &model("panda/panda.urdf"),
        "panda_link0",
        &["panda_link8"],
        &header,
        &rows,
        &poses.iter().map(|p| vec![*p]).collect::<Vec<_>>(),
    );

    // The same run on 1 and 2 threads, and to standard output: the same results but time_us.
    let strip = |t: &str| {
        parse(t)
            .1
            .into_iter()
            .map(|mut r| {
                r.remove(4);
                r
            })
            .collect::<Vec<_>>()
    };
    let mut stdout_args = args[..args.len() - 2].to_vec();
    stdout_args.extend(["--threads", "1"]);
    let one = stdout(&ikseed(&stdout_args));
    assert!(one.lines().last().unwrap().starts_with("# ik batch: 30/30"));
    let last = stdout_args.len() - 1;
    stdout_args[last] = "2";
    let two = stdout(&ikseed(&stdout_args));
    assert_eq!(strip(&one), strip(&text));
    assert_eq!(strip(&two), strip(&text));
}

#[test]
fn random_mid_and_zero_seeds_are_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (targets, _) = panda_targets(dir.path(), 12);
    let urdf = data("panda/panda.urdf");
    let run = |seed: &str, rng: &str| {
        let o = ikseed(&[
            "ik",
            "batch",
            "--robot",
            urdf.to_str().unwrap(),
            "--base",
            "panda_link0",
            "--tip",
            "panda_link8",
            "--targets",
            &targets,
            "--seed",
            seed,
            "--rng-seed",
            rng,
            "--ignore-columns",
            "panda_joint*",
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let (_, rows) = parse(&stdout(&o));
        rows.into_iter()
            .map(|mut r| {
                r.remove(4);
                r
            })
            .collect::<Vec<_>>()
    };
    for mode in ["random", "mid", "zero"] {
        let a = run(mode, "3");
        assert!(a.iter().all(|r| r[0] == "converged"), "{mode}: {a:?}");
        assert_eq!(a, run(mode, "3"), "{mode}");
    }
    assert_ne!(run("random", "3"), run("random", "4"));
}

const R_ARM: &str = "r_shoulder_p_joint,r_shoulder_r_joint,r_shoulder_y_joint,r_elbow_joint,r_wrist_y_joint,r_wrist_p_joint,r_wrist_r_joint,r_hand_y_joint";
const L_ARM: &str = "l_shoulder_p_joint,l_shoulder_r_joint,l_shoulder_y_joint,l_elbow_joint,l_wrist_y_joint,l_wrist_p_joint,l_wrist_r_joint,l_hand_y_joint";

#[test]
fn both_seednoid_hands_with_prefixed_columns_and_a_position_only_tip() {
    let dir = tempfile::tempdir().unwrap();
    let m = model("seednoid/seednoid.urdf");
    let tips = ["r_hand_link", "l_hand_link"];
    let chains: Vec<Chain> = tips.iter().map(|t| Chain::from_names(&m, "world", t).unwrap()).collect();
    let active = format!("{R_ARM},{L_ARM},waist_y_joint,waist_p_joint,waist_r_joint,ankle_joint,knee_joint");
    let mut text = String::new();
    let cols: Vec<String> =
        tips.iter().flat_map(|t| ["px", "py", "pz", "qx", "qy", "qz", "qw"].map(|c| format!("{t}_{c}"))).collect();
    text.push_str(&cols.join(","));
    text.push('\n');
    let mut poses = Vec::new();
    let mut base = m.mid_configuration();
    for v in ["base_x_joint", "base_y_joint", "base_z_joint", "base_theta_joint"] {
        base[m.variable_id(v).unwrap().index()] = 0.0;
    }
    for q in configurations(&m, 10, 0.3) {
        let mut t = base.clone();
        for name in active.split(',') {
            let i = m.variable_id(name).unwrap().index();
            t[i] = q[i];
        }
        let p: Vec<[f64; 7]> = chains.iter().map(|c| pose_to_xyz_quat(&c.fk(&t))).collect();
        let cells: Vec<String> = p.iter().flatten().map(|x| format!("{x:?}")).collect();
        text.push_str(&cells.join(","));
        text.push('\n');
        poses.push(p);
    }
    let targets = write(dir.path(), "two.csv", &text);
    let urdf = data("seednoid/seednoid.urdf");
    let o = ikseed(&[
        "ik",
        "batch",
        "--robot",
        urdf.to_str().unwrap(),
        "--base",
        "world",
        "--tip",
        "r_hand_link",
        "--tip",
        "l_hand_link",
        "--active",
        &active,
        "--targets",
        &targets,
        "--seed",
        "mid",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.lines().last().unwrap().starts_with("# ik batch: 10/10 solved"), "{s}");
    let (header, rows) = parse(&s);
    // The outputs are every joint that moves a hand, including the virtual base (inactive here).
    assert!(header.contains(&"base_x_joint".to_string()) && header.contains(&"l_hand_y_joint".to_string()));
    check_results(&m, "world", &tips, &header, &rows, &poses);
    let bx = header.iter().position(|h| h == "base_x_joint").unwrap();
    assert!(rows.iter().all(|r| r[bx] == "0.0"), "the inactive base stays at its seed");

    // Position only: drop the left hand's quaternion columns.
    let keep: Vec<usize> = (0..14).filter(|&c| c < 10).collect();
    let short: String = text
        .lines()
        .map(|l| keep.iter().map(|&c| l.split(',').nth(c).unwrap()).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    let targets = write(dir.path(), "position.csv", &short);
    let o = ikseed(&[
        "ik",
        "batch",
        "--robot",
        urdf.to_str().unwrap(),
        "--base",
        "world",
        "--tip",
        "r_hand_link",
        "--tip",
        "l_hand_link",
        "--active",
        &active,
        "--targets",
        &targets,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).lines().last().unwrap().starts_with("# ik batch: 10/10 solved"));
}

#[test]
fn the_peers_targets_file_reads_with_seed_columns() {
    // The layout of shared/bench/peers/make_targets.py: id, q0..q6, px..qw, s0..s6.
    let dir = tempfile::tempdir().unwrap();
    let m = model("panda/panda.urdf");
    let chain = Chain::from_names(&m, "panda_link0", "panda_link8").unwrap();
    let mut text = String::from("id,q0,q1,q2,q3,q4,q5,q6,px,py,pz,qx,qy,qz,qw,s0,s1,s2,s3,s4,s5,s6\n");
    for (i, (t, s)) in configurations(&m, 8, 0.2).iter().zip(configurations(&m, 8, 0.9)).enumerate() {
        let cells: Vec<String> =
            t.iter().chain(&pose_to_xyz_quat(&chain.fk(t))).chain(&s).map(|x| format!("{x:.17e}")).collect();
        text.push_str(&format!("{i},{}\n", cells.join(",")));
    }
    let targets = write(dir.path(), "targets.csv", &text);
    let urdf = data("panda/panda.urdf");
    let base = [
        "ik",
        "batch",
        "--robot",
        urdf.to_str().unwrap(),
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
        "--targets",
        &targets,
    ];
    let mut args = base.to_vec();
    args.extend(["--seed-columns", "s0,s1,s2,s3,s4,s5,s6", "--ignore-columns", "q*"]);
    let o = ikseed(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).lines().last().unwrap().starts_with("# ik batch: 8/8 solved"));
    // Without --ignore-columns the ground-truth columns are errors that name them.
    let mut args = base.to_vec();
    args.extend(["--seed-columns", "s0,s1,s2,s3,s4,s5,s6"]);
    let e = stderr(&ikseed(&args));
    assert!(e.contains("column 'q0' is neither a pose column nor a joint"), "{e}");
    // A wrong number of seed columns, and a seed column that does not exist.
    let mut args = base.to_vec();
    args.extend(["--seed-columns", "s0,s1", "--ignore-columns", "q*,s*"]);
    let e = stderr(&ikseed(&args));
    assert!(e.contains("--seed-columns names 2 columns but there are 7 active joints"), "{e}");
    let mut args = base.to_vec();
    args.extend(["--seed-columns", "s0,s1,s2,s3,s4,s5,s9", "--ignore-columns", "q*"]);
    let e = stderr(&ikseed(&args));
    assert!(e.contains("no column 's9'") && e.contains("'panda_joint7'"), "{e}");
}

#[test]
fn bad_files_and_arguments_are_errors_naming_the_file_line_column_or_link() {
    let dir = tempfile::tempdir().unwrap();
    let (good, _) = panda_targets(dir.path(), 3);
    let text = std::fs::read_to_string(&good).unwrap();
    let urdf = data("panda/panda.urdf");
    let run = |targets: &str, extra: &[&str]| {
        let mut args = vec![
            "ik",
            "batch",
            "--robot",
            urdf.to_str().unwrap(),
            "--base",
            "panda_link0",
            "--tip",
            "panda_link8",
            "--targets",
            targets,
        ];
        args.extend(extra);
        let o = ikseed(&args);
        assert!(!o.status.success(), "expected a failure for {extra:?}");
        stderr(&o)
    };
    let check = |e: String, wants: &[&str]| {
        for w in wants {
            assert!(e.contains(w), "'{e}' should contain '{w}'");
        }
    };
    // A missing pose column.
    let no_py = write(dir.path(), "no_py.csv", &text.replacen(",py,", ",pyy,", 1));
    check(run(&no_py, &["--seed", "csv"]), &["no_py.csv", "no column 'py'"]);
    // Some quaternion columns but not all.
    let no_qw = write(dir.path(), "no_qw.csv", &text.replacen(",qw,", ",w,", 1));
    check(run(&no_qw, &["--seed", "csv"]), &["no column 'qw'", "all four"]);
    // A wrong joint name among the seed columns, and a missing joint with --seed csv.
    let wrong = write(dir.path(), "wrong.csv", &text.replacen("panda_joint3", "panda_joint33", 1));
    check(run(&wrong, &["--seed", "csv"]), &["wrong.csv", "column 'panda_joint33'"]);
    let missing_header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let drop = missing_header.iter().position(|h| *h == "panda_joint5").unwrap();
    let missing: String = text
        .lines()
        .map(|l| {
            l.split(',').enumerate().filter(|(i, _)| *i != drop).map(|(_, c)| c).collect::<Vec<_>>().join(",") + "\n"
        })
        .collect();
    let missing = write(dir.path(), "missing.csv", &missing);
    check(run(&missing, &["--seed", "csv"]), &["missing.csv", "no column 'panda_joint5'"]);
    // Joint columns without --seed csv.
    check(run(&good, &["--seed", "mid"]), &["column 'panda_joint1' is a joint", "--seed csv"]);
    // A NaN and a zero quaternion, with the line; a cell that is not a number.
    let lines: Vec<&str> = text.lines().collect();
    let nan_row: Vec<String> =
        lines[2].split(',').enumerate().map(|(i, c)| if i == 2 { "NaN".into() } else { c.into() }).collect();
    let nan =
        write(dir.path(), "nan.csv", &format!("{}\n# a comment\n{}\n{}\n", lines[0], lines[1], nan_row.join(",")));
    check(run(&nan, &["--seed", "csv"]), &["nan.csv: line 4", "tip 'panda_link8'", "not finite"]);
    let zq: Vec<String> =
        lines[1].split(',').enumerate().map(|(i, c)| if (4..8).contains(&i) { "0".into() } else { c.into() }).collect();
    let zq = write(dir.path(), "zq.csv", &format!("{}\n{}\n", lines[0], zq.join(",")));
    check(run(&zq, &["--seed", "csv"]), &["zq.csv: line 2", "quaternion is zero"]);
    let word = write(dir.path(), "word.csv", &text.replacen("\n0,", "\nzero,", 1));
    check(run(&word, &["--seed", "csv"]), &["word.csv: line 2", "'zero' is not a number"]);
    // A NaN seed names the joint and the line.
    let nan_seed: Vec<String> =
        lines[1].split(',').enumerate().map(|(i, c)| if i == 9 { "nan".into() } else { c.into() }).collect();
    let nan_seed = write(dir.path(), "nan_seed.csv", &format!("{}\n{}\n", lines[0], nan_seed.join(",")));
    check(run(&nan_seed, &["--seed", "csv"]), &["nan_seed.csv: line 2", "'panda_joint2'"]);
    // Links: unknown, and a tip that is not below the base.
    let e = stderr(&ikseed(&[
        "ik",
        "batch",
        "--robot",
        urdf.to_str().unwrap(),
        "--base",
        "panda_link0",
        "--tip",
        "panda_link99",
        "--targets",
        &good,
    ]));
    check(e, &["panda_link99"]);
    let e = stderr(&ikseed(&[
        "ik",
        "batch",
        "--robot",
        urdf.to_str().unwrap(),
        "--base",
        "panda_link5",
        "--tip",
        "panda_link2",
        "--targets",
        &good,
    ]));
    check(e, &["'panda_link2' is not below link 'panda_link5'"]);
    // An unknown active joint, a bad timeout, and a missing file.
    check(run(&good, &["--seed", "csv", "--active", "panda_joint1,elbow"]), &["--active", "'elbow'"]);
    check(run(&good, &["--seed", "csv", "--timeout-ms", "0"]), &["--timeout-ms"]);
    // Beyond what a duration holds: an error, not a panic.
    check(run(&good, &["--seed", "csv", "--timeout-ms", "1e30"]), &["--timeout-ms", "too large"]);
    check(run(&good, &["--seed", "csv", "--threads", "100000"]), &["--threads", "1024"]);
    check(run(&good, &["--seed", "csv", "--tip", "panda_link8"]), &["--tip panda_link8 is given twice"]);
    check(run(&good, &["--seed", "random", "--seed-columns", "a,b,c,d,e,f,g"]), &["--seed-columns", "--seed"]);
    // An ignored column is not read as a pose either.
    check(run(&good, &["--seed", "csv", "--ignore-columns", "px"]), &["no column 'px'"]);
    check(run(&good, &["--seed", "csv", "--position-tolerance", "0"]), &["--position-tolerance"]);
    check(run(&dir.path().join("none.csv").display().to_string(), &[]), &["none.csv"]);
}
