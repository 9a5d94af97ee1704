//! The reachability map: build throughput and peak memory, bytes per sample, open time, and the
//! latency (median and p99) of radius queries and of the arm-initial-guess provider for random
//! reachable hand poses of the Seednoid's right arm.
//!
//! `cargo bench -p ikseed-benches --bench reach` measures the 2-degree map (13.7 M samples), and
//! beside it the bundled Panda's pose map (every joint at 30 degrees, 7.0 M samples; issue 25):
//! its build, file size and the provider (the map's 5 cm query, the 30-degree orientation test
//! and the local-IK completions) at random reachable hand poses.
//! With `IKSEED_BENCH_LONG=1` it also builds, once, a map of at least 1e9 samples (about 0.66
//! degrees) in a child process (its wall time, samples per second and peak resident memory
//! VmHWM), then measures opening it and querying it. Maps are written to `$TMPDIR` (default
//! `/tmp`), never into the repository.
//!
//! No peer is measured here: none of the installed peers (`shared/bench/PEERS.md`) builds or
//! queries a reachability map.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use ikseed_benches::{criterion, data_dir, panda, random_configurations, seednoid};
use ikseed_kinematics::glam::DAffine3;
use ikseed_kinematics::{Chain, Model};
use ikseed_reach::{
    Arm, ArmInitialGuessProvider, ArmStates, ArmsFile, BuildOptions, MapBuilder, ProviderWorkspace, QueryWorkspace,
    ReachabilityMap,
};

const CHILD: &str = "IKSEED_REACH_BENCH_CHILD";

fn right_arm(model: &Model) -> Arm {
    let arms = ArmsFile::read(data_dir().join("robots/seednoid/arms.toml")).expect("arms.toml");
    Arm::new(model, arms.arm("right").expect("right arm")).expect("the right arm resolves")
}

/// The bundled Panda's arm (`data/robots/panda/arms.toml`: a pose map).
fn panda_arm(model: &Model) -> Arm {
    let arms = ArmsFile::read(data_dir().join("robots/panda/arms.toml")).expect("the Panda's arms.toml");
    Arm::new(model, arms.arm("panda").expect("the Panda's arm")).expect("the Panda's arm resolves")
}

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join("ikseed-bench-reach");
    std::fs::create_dir_all(&d).expect("a scratch directory");
    d
}

fn options(step_deg: f64) -> BuildOptions {
    BuildOptions { step_rad: step_deg.to_radians(), ..BuildOptions::default() }
}

/// The coarsest step (in 0.001-degree decrements from 1 degree) whose grid has at least `n`
/// samples.
fn step_for(arm: &Arm, n: u64) -> f64 {
    let mut step = 1.0;
    loop {
        let b = MapBuilder::new(arm, &options(step)).expect("a valid step");
        if b.num_samples() >= n {
            return step;
        }
        step -= 0.001;
    }
}

fn vm_hwm_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// Child mode: build one map (`ARM STEP PATH`, ARM `seednoid` or `panda`), print one line of
/// figures, exit.
fn child(spec: &str) {
    let (which, rest) = spec.split_once(' ').expect("'ARM STEP PATH'");
    let (step, path) = rest.split_once(' ').expect("'ARM STEP PATH'");
    let step: f64 = step.parse().expect("a step in degrees");
    let (model, arm) = match which {
        "panda" => {
            let m = panda();
            let a = panda_arm(&m);
            (m, a)
        }
        _ => {
            let m = seednoid();
            let a = right_arm(&m);
            (m, a)
        }
    };
    let _ = &model;
    let b = MapBuilder::new(&arm, &options(step)).expect("a valid step");
    let start = Instant::now();
    let r = b.build(Path::new(path), &|_| {}).expect("the build");
    let secs = start.elapsed().as_secs_f64();
    println!(
        "step {step} deg: {} samples, {} cells, {} fill passes, {:.1} s, {:.1} M samples/s, {} bytes = {:.3} bytes/sample, \
         sample buffer {:.2} GiB, peak RSS (VmHWM) {:.2} GiB",
        r.samples,
        r.cells,
        r.groups,
        secs,
        r.samples as f64 / secs / 1e6,
        r.file_len,
        r.file_len as f64 / r.samples as f64,
        r.largest_buffer as f64 / (1u64 << 30) as f64,
        vm_hwm_kib() as f64 / (1u64 << 20) as f64,
    );
}

/// Builds a map in a child process (so that its peak memory is its own) and prints its figures
/// on a line that starts `reach/build/LABEL (child process):`.
fn build_in_child(label: &str, which: &str, step: f64, path: &Path) {
    let exe = std::env::current_exe().expect("the bench binary");
    let out = std::process::Command::new(exe)
        .env(CHILD, format!("{which} {step} {}", path.display()))
        .output()
        .expect("the child build runs");
    assert!(out.status.success(), "child build failed: {}", String::from_utf8_lossy(&out.stderr));
    print!("reach/build/{label} (child process): {}", String::from_utf8_lossy(&out.stdout));
}

/// Random reachable hand poses of the right arm in `body_link`: FK of random in-limit
/// configurations, wrist pitch held at 0.
fn hand_poses(model: &Model, n: usize) -> Vec<DAffine3> {
    let chain = Chain::from_names(model, "body_link", "r_hand_link").expect("hand chain");
    let wp = model.variable_id("r_wrist_p_joint").expect("wrist pitch").index();
    random_configurations(model, n, 7)
        .into_iter()
        .map(|mut q| {
            q[wp] = 0.0;
            chain.fk(&q)
        })
        .collect()
}

fn percentiles(mut ns: Vec<f64>) -> (f64, f64) {
    ns.sort_by(f64::total_cmp);
    (ns[ns.len() / 2], ns[ns.len() * 99 / 100])
}

/// Median and p99 latency (us) of single calls, each timed on its own, after one warm-up round.
fn latency(label: &str, poses: &[DAffine3], mut f: impl FnMut(&DAffine3) -> usize) {
    for p in poses {
        black_box(f(p));
    }
    let mut times = Vec::with_capacity(poses.len() * 3);
    let mut found = 0usize;
    for _ in 0..3 {
        for p in poses {
            let t = Instant::now();
            found += black_box(f(p));
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    let (med, p99) = percentiles(times);
    println!(
        "{label}: median {med:.2} us, p99 {p99:.2} us over {} calls, {:.1} results per call",
        poses.len() * 3,
        found as f64 / (poses.len() * 3) as f64
    );
}

/// Random reachable hand poses of the Panda in `panda_link0`.
fn panda_hand_poses(model: &Model, n: usize) -> Vec<DAffine3> {
    let chain = Chain::from_names(model, "panda_link0", "panda_hand").expect("hand chain");
    random_configurations(model, n, 7).into_iter().map(|q| chain.fk(&q)).collect()
}

fn bench_map(c: &mut Criterion, label: &str, path: &Path, arm: &Arm, poses: &[DAffine3], radius: f64) {
    let map = ReachabilityMap::open(path).expect("the map opens");
    println!(
        "{label}: {} samples, {} cells, {} bytes = {:.3} bytes/sample",
        map.num_samples(),
        map.num_cells(),
        map.file_len(),
        map.file_len() as f64 / map.num_samples() as f64
    );
    map.verify().expect("the map verifies");
    let mut g = c.benchmark_group(format!("reach/{label}"));
    g.bench_function("open", |b| b.iter(|| black_box(ReachabilityMap::open(path).expect("opens").num_cells())));

    let provider = ArmInitialGuessProvider::new(arm.clone(), map).expect("the provider");
    let centre_in_hand = arm.completion().center_in_hand();
    let centres: Vec<_> = poses.iter().map(|p| p.transform_point3(centre_in_hand)).collect();
    let (mut qws, mut hits) = (QueryWorkspace::new(), Vec::new());
    let r = format!("r={}cm", (radius * 100.0).round());
    let mut i = 0;
    g.bench_function(format!("query {r}"), |b| {
        b.iter(|| {
            i = (i + 1) % centres.len();
            provider.map().query(centres[i], radius, &mut qws, &mut hits).expect("query");
            black_box(hits.len())
        })
    });
    let (mut pws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
    let mut k = 0;
    g.bench_function(format!("provider {r}"), |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(provider.candidates(&poses[k], radius, &mut pws, &mut states).expect("provider"))
        })
    });
    g.finish();
    let map = provider.map();
    latency(&format!("reach/{label}/query {r}"), poses, |p| {
        map.query(p.transform_point3(centre_in_hand), radius, &mut qws, &mut hits).expect("query");
        hits.len()
    });
    latency(&format!("reach/{label}/provider {r}"), poses, |p| {
        provider.candidates(p, radius, &mut pws, &mut states).expect("provider")
    });
    if provider.pose_angle().is_some() {
        // The share of poses with a candidate (every pose is reachable: FK of an in-limit state).
        let found = poses
            .iter()
            .filter(|p| provider.candidates(p, radius, &mut pws, &mut states).expect("provider") > 0)
            .count();
        println!(
            "reach/{label}/found {r}: {:.1} % of {} reachable poses",
            100.0 * found as f64 / poses.len() as f64,
            poses.len()
        );
    }
}

/// The pose map's query settings against each other (docs/results.md, "Pose maps"): for each
/// radius and angle on the 30-degree map (and the default radius and angle on a 25-degree map),
/// the provider's median and p99 over single calls, its states per call, and the share of the
/// reachable poses with at least one.
fn pose_map_sweep(arm: &Arm, thirty: &Path, poses: &[DAffine3]) {
    let twenty_five = out_dir().join("panda-pose-25deg.map");
    MapBuilder::new(arm, &options(25.0)).expect("25 degrees").build(&twenty_five, &|_| {}).expect("build");
    let (mut ws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
    let mut cases: Vec<(&str, &Path, f64, f64)> = Vec::new();
    for r in [0.03, 0.05, 0.08] {
        for a in [20.0, 30.0, 45.0] {
            cases.push(("30deg", thirty, r, a));
        }
    }
    cases.push(("25deg", &twenty_five, 0.05, 30.0));
    for (step, path, r, a) in cases {
        let mut p = ArmInitialGuessProvider::new(arm.clone(), ReachabilityMap::open(path).expect("opens"))
            .expect("the provider");
        p.set_pose_angle(f64::to_radians(a)).expect("an angle");
        let label = format!("reach/panda-pose-sweep/{step} r={}cm a={a}deg", (r * 100.0).round());
        latency(&label, poses, |x| p.candidates(x, r, &mut ws, &mut states).expect("provider"));
        let found = poses.iter().filter(|x| p.candidates(x, r, &mut ws, &mut states).expect("provider") > 0).count();
        println!(
            "{label} found: {:.1} % of {} reachable poses",
            100.0 * found as f64 / poses.len() as f64,
            poses.len()
        );
    }
    let _ = std::fs::remove_file(&twenty_five);
}

fn main() {
    if let Ok(spec) = std::env::var(CHILD) {
        child(&spec);
        return;
    }
    let mut c = criterion();
    let model = seednoid();
    let arm = right_arm(&model);
    let dir = out_dir();

    // Build throughput at 2 degrees (criterion), then the same build's peak memory in a child.
    let two = dir.join("right-2deg.map");
    let builder = MapBuilder::new(&arm, &options(2.0)).expect("2 degrees");
    {
        let mut g = c.benchmark_group("reach/build");
        g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(8));
        g.throughput(Throughput::Elements(builder.num_samples()));
        g.bench_function("right arm 2 deg", |b| b.iter(|| builder.build(&two, &|_| {}).expect("build")));
        g.finish();
    }
    build_in_child("2deg", "seednoid", 2.0, &two);
    bench_map(&mut c, "2deg", &two, &arm, &hand_poses(&model, 2000), 0.01);

    // The Panda's pose map beside it (defaults: 30 degrees, 5 cm, 30 degrees).
    let pm = panda();
    let parm = panda_arm(&pm);
    let pose = dir.join("panda-pose-30deg.map");
    let builder = MapBuilder::new(&parm, &options(30.0)).expect("30 degrees");
    {
        let mut g = c.benchmark_group("reach/build");
        g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(5));
        g.throughput(Throughput::Elements(builder.num_samples()));
        g.bench_function("panda pose map 30 deg", |b| b.iter(|| builder.build(&pose, &|_| {}).expect("build")));
        g.finish();
    }
    build_in_child("panda-pose-30deg", "panda", 30.0, &pose);
    let panda_poses = panda_hand_poses(&pm, 2000);
    bench_map(&mut c, "panda-pose-30deg", &pose, &parm, &panda_poses, 0.05);
    pose_map_sweep(&parm, &pose, &panda_poses[..500]);

    if std::env::var("IKSEED_BENCH_LONG").is_ok_and(|v| v == "1") {
        let step = step_for(&arm, 1_000_000_000);
        let big = dir.join("right-1e9.map");
        build_in_child("1e9", "seednoid", step, &big);
        bench_map(&mut c, "1e9", &big, &arm, &hand_poses(&model, 2000), 0.01);
        if std::env::var("IKSEED_BENCH_KEEP").is_err() {
            let _ = std::fs::remove_file(&big);
        }
    }
    c.final_summary();
}
