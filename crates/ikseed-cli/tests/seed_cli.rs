//! `ikseed seed` and `ikseed eval` on a bundled scenario, as a user runs them: the outputs are
//! written and well formed, and bad input is named.

use std::path::{Path, PathBuf};
mod common;

use common::ikseed;

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios").join(name)
}

fn cache() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ikseed-cli-maps")
}

/// `ikseed seed` on a bundled scenario into `out` with this test suite's map cache, quietly, for
/// `generations` generations and any `extra` flags: (success, stdout, stderr).
fn seed(name: &str, out: &Path, generations: &str, extra: &[&str]) -> (bool, String, String) {
    let sc = scenario(name);
    let mut args = vec!["seed", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let cache = cache();
    args.extend(["--map-cache", cache.to_str().unwrap(), "--generations", generations, "--quiet"]);
    args.extend(extra);
    ikseed(&args)
}

#[test]
fn seed_writes_seeds_history_and_plot() {
    let out = tempfile::tempdir().unwrap();
    let (ok, stdout, stderr) = seed("front-grasp.toml", out.path(), "12", &["--threads", "2"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("scenario 'front-grasp': best fitness"), "{stdout}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("seeds.json")).unwrap()).unwrap();
    assert_eq!(doc["format"], "ikseed-seeds-1");
    assert_eq!(doc["map"]["radius"], 0.01);
    assert_eq!(doc["history"].as_array().unwrap().len(), 13);
    let best = &doc["best"];
    assert!(best["fitness"].as_f64().unwrap() > 0.0);
    assert_eq!(best["genes"][0]["name"], "base_y_joint");
    let steps = best["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 2);
    let state = steps[1]["state"].as_object().unwrap();
    assert_eq!(state.len(), doc["variables"].as_array().unwrap().len());
    assert!(state.contains_key("r_elbow_joint") && state.contains_key("waist_p_joint"));
    let history = std::fs::read_to_string(out.path().join("history.csv")).unwrap();
    assert!(history.starts_with("generation,best_fitness\n0,") && history.lines().count() == 14);
    let svg = std::fs::read_to_string(out.path().join("fitness.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polyline"));
    // The pictures: three views of each of the two seeded steps, a glTF scene per step.
    let poses = std::fs::read_to_string(out.path().join("poses.svg")).unwrap();
    assert!(poses.starts_with("<svg") && poses.contains("r_forearm_link"), "{}", &poses[..200]);
    assert_eq!(poses.matches(r#"class="view""#).count(), 6);
    let glb = std::fs::read(out.path().join("scene.glb")).unwrap();
    let (gltf, _) = ikseed::viz::glb::parse(&glb).unwrap();
    assert_eq!(gltf.scenes.iter().map(|s| s.name.clone().unwrap()).collect::<Vec<_>>(), ["pre-grasp", "grasp"]);
    // Same seed, same output (on another thread count, and without the candidate-list cache).
    let out2 = tempfile::tempdir().unwrap();
    let (ok, _, stderr) =
        seed("front-grasp.toml", out2.path(), "12", &["--threads", "1", "--candidate-cache-mib", "0"]);
    assert!(ok, "{stderr}");
    assert_eq!(
        std::fs::read_to_string(out.path().join("seeds.json")).unwrap(),
        std::fs::read_to_string(out2.path().join("seeds.json")).unwrap()
    );
}

#[test]
fn a_radius_override_is_used_recorded_and_checked() {
    let out = tempfile::tempdir().unwrap();
    let (ok, _, stderr) = seed("front-grasp.toml", out.path(), "3", &["--radius", "0.005"]);
    assert!(ok, "{stderr}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("seeds.json")).unwrap()).unwrap();
    assert_eq!(doc["map"]["radius"], 0.005);
    for bad in ["0", "-0.01", "nan", "0.6"] {
        let (ok, _, stderr) = seed("front-grasp.toml", out.path(), "3", &["--radius", bad]);
        assert!(!ok && stderr.contains("--radius") && stderr.contains("map.radius"), "{bad}: {stderr}");
    }
    let sc = scenario("front-grasp.toml");
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--radius", "-1"]);
    assert!(!ok && stderr.contains("--radius") && stderr.contains("map.radius"), "{stderr}");
}

#[test]
fn eval_writes_tables_and_bad_input_is_named() {
    let out = tempfile::tempdir().unwrap();
    let sc = scenario("front-grasp.toml");
    let (ok, stdout, stderr) = ikseed(&[
        "eval",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
        "--map-cache",
        cache().to_str().unwrap(),
        "--trials",
        "20",
        "--generations",
        "3,best",
        "--mode",
        "local",
        "--quiet",
    ]);
    // The scenario runs 300 generations; that is the slow part of this test.
    assert!(ok, "{stderr}");
    assert!(stdout.contains("| **whole trajectory** |") && stdout.contains("gen 3"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("results.json")).unwrap()).unwrap();
    assert_eq!(json[0]["trials"], 20);
    assert!(out.path().join("success-vs-fitness.svg").exists());
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--mode", "sideways"]);
    assert!(!ok && stderr.contains("sideways"), "{stderr}");
    let (ok, _, stderr) = ikseed(&["seed", "--scenario", "/no/such/scenario.toml"]);
    assert!(!ok && stderr.contains("/no/such/scenario.toml"), "{stderr}");
    // Flags checked before any work, naming the flag.
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--generations", "5000"]);
    assert!(!ok && stderr.contains("generation 5000 is past"), "{stderr}");
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--local-iters", "0"]);
    assert!(!ok && stderr.contains("--local-iters"), "{stderr}");
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--trials", "1000000000"]);
    assert!(!ok && stderr.contains("--trials"), "{stderr}");
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--baselines", "random,random"]);
    assert!(!ok && stderr.contains("'random' is given twice"), "{stderr}");
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--baselines", "middle"]);
    assert!(!ok && stderr.contains("unknown baseline 'middle'"), "{stderr}");
    // Without a [perturbation] every trial would be the same: an error, not identical trials.
    let text = std::fs::read_to_string(&sc).unwrap();
    let cut = text.find("[perturbation]").unwrap();
    let end = text[cut..].find("\n\n").map_or(text.len(), |e| cut + e);
    let dir = tempfile::tempdir().unwrap();
    let unperturbed = dir.path().join("unperturbed.toml");
    let robots = sc.parent().unwrap().join("../robots/");
    let text = format!("{}{}", &text[..cut], &text[end..]).replace("../robots/", &format!("{}/", robots.display()));
    std::fs::write(&unperturbed, text).unwrap();
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", unperturbed.to_str().unwrap()]);
    assert!(!ok && stderr.contains("no [perturbation]"), "{stderr}");
    // An output "folder" that is a file is found before the run.
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let (ok, _, stderr) = ikseed(&["seed", "--scenario", sc.to_str().unwrap(), "--out", file.to_str().unwrap()]);
    assert!(!ok && stderr.contains("not a folder"), "{stderr}");
}

/// The outputs of a run are written all together or not at all: with one of them blocked (a
/// folder in its place), the others of an earlier run stay as they were.
#[test]
fn a_failed_write_leaves_the_earlier_outputs_alone() {
    let out = tempfile::tempdir().unwrap();
    let run = || seed("front-grasp.toml", out.path(), "2", &[]);
    std::fs::write(out.path().join("seeds.json"), "earlier").unwrap();
    std::fs::create_dir(out.path().join("fitness.svg")).unwrap();
    let (ok, _, stderr) = run();
    assert!(!ok && stderr.contains("fitness.svg") && stderr.contains("folder"), "{stderr}");
    assert_eq!(std::fs::read_to_string(out.path().join("seeds.json")).unwrap(), "earlier");
    assert!(!out.path().join("history.csv").exists());
    let names: Vec<String> =
        std::fs::read_dir(out.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "temporary files left: {names:?}");
    std::fs::remove_dir(out.path().join("fitness.svg")).unwrap();
    let (ok, _, stderr) = run();
    assert!(ok, "{stderr}");
    assert!(std::fs::read_to_string(out.path().join("seeds.json")).unwrap().contains("ikseed-seeds-1"));
}

/// `ikseed eval --seeds seeds.json` evaluates the seeds `ikseed seed` wrote, without the GA, and
/// refuses seeds made for another scenario or robot.
#[test]
fn eval_reads_existing_seeds_and_refuses_others() {
    let out = tempfile::tempdir().unwrap();
    let (ok, _, stderr) = seed("front-grasp.toml", out.path(), "8", &[]);
    assert!(ok, "{stderr}");
    let seeds = out.path().join("seeds.json");
    let sc = scenario("front-grasp.toml");
    let eval_out = out.path().join("eval");
    let cache = cache();
    let args = |seeds: &Path, sc: &Path| {
        vec![
            "eval".to_string(),
            "--scenario".into(),
            sc.display().to_string(),
            "--seeds".into(),
            seeds.display().to_string(),
            "--out".into(),
            eval_out.display().to_string(),
            "--map-cache".into(),
            cache.display().to_string(),
            "--trials".into(),
            "6".into(),
            "--mode".into(),
            "local".into(),
            "--baselines".into(),
            "none".into(),
            "--quiet".into(),
        ]
    };
    let run = |a: Vec<String>| ikseed(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (ok, stdout, stderr) = run(args(&seeds, &sc));
    assert!(ok, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&seeds).unwrap()).unwrap();
    let best = format!("best (gen {})", doc["best_generation"]);
    assert!(stdout.contains(&best) && stdout.contains("gen 7"), "{stdout}");
    assert!(!stderr.contains("running the seed generator"), "{stderr}");
    // Seeds of another scenario, or of another version of the robot, are refused by name.
    let (ok, _, stderr) = run(args(&seeds, &scenario("pouring.toml")));
    assert!(!ok && stderr.contains("--seeds") && stderr.contains("scenario"), "{stderr}");
    let text = std::fs::read_to_string(&seeds).unwrap();
    let fp = doc["model_fingerprint"].as_str().unwrap().to_string();
    let other = out.path().join("other.json");
    std::fs::write(&other, text.replace(&fp, "0123456789abcdef")).unwrap();
    let (ok, _, stderr) = run(args(&other, &sc));
    assert!(!ok && stderr.contains("model_fingerprint") && stderr.contains("another version"), "{stderr}");
    let broken = out.path().join("broken.json");
    std::fs::write(&broken, text.replacen("\"r_elbow_joint\": ", "\"r_elbow_joint\": \"x\", \"was\": ", 1)).unwrap();
    let (ok, _, stderr) = run(args(&broken, &sc));
    assert!(!ok && stderr.contains("r_elbow_joint"), "{stderr}");
}

#[test]
fn view_draws_a_seeds_file_and_refuses_another_scenario() {
    let out = tempfile::tempdir().unwrap();
    let (ok, _, stderr) = seed("front-grasp.toml", out.path(), "2", &[]);
    assert!(ok, "{stderr}");
    let seeds = out.path().join("seeds.json");
    let svg = out.path().join("again.svg");
    let glb = out.path().join("again.glb");
    let sc = scenario("front-grasp.toml");
    let (ok, stdout, stderr) = ikseed(&[
        "view",
        seeds.to_str().unwrap(),
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        svg.to_str().unwrap(),
        "--glb",
        glb.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("drew 2 seeded steps"), "{stdout}");
    // The same drawing as the one `seed` wrote.
    assert_eq!(std::fs::read(&svg).unwrap(), std::fs::read(out.path().join("poses.svg")).unwrap());
    assert_eq!(std::fs::read(&glb).unwrap(), std::fs::read(out.path().join("scene.glb")).unwrap());
    // Seeds of front grasp are not pouring's.
    let pouring = scenario("pouring.toml");
    let (ok, _, stderr) = ikseed(&["view", seeds.to_str().unwrap(), "--scenario", pouring.to_str().unwrap()]);
    assert!(!ok && stderr.contains("scenario") && stderr.contains("front-grasp"), "{stderr}");
    // The SVG and the glb are written together, so into one folder.
    let elsewhere = tempfile::tempdir().unwrap();
    let other = elsewhere.path().join("x.glb");
    let (ok, _, stderr) = ikseed(&[
        "view",
        seeds.to_str().unwrap(),
        "--scenario",
        sc.to_str().unwrap(),
        "--glb",
        other.to_str().unwrap(),
    ]);
    assert!(!ok && stderr.contains("one folder"), "{stderr}");
    // Not a seeds file.
    let (ok, _, stderr) = ikseed(&["view", out.path().join("history.csv").to_str().unwrap()]);
    assert!(!ok && stderr.contains("history.csv") && stderr.contains("not JSON"), "{stderr}");
}

/// `--optimizer cmaes` runs CMA-ES and says so in `seeds.json` and the summary; `--warm-start`
/// starts from a seeds file's genes (its best is never lost) and refuses a file of another
/// robot or with a gene missing, naming the file and the gene.
#[test]
fn cmaes_and_a_warm_start_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("first");
    let (ok, stdout, stderr) = seed("front-grasp.toml", &first, "10", &["--optimizer", "cmaes"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("found in CMA-ES iteration"), "{stdout}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(first.join("seeds.json")).unwrap()).unwrap();
    assert_eq!(doc["ga"]["method"], "cmaes");
    assert!(["converged", "budget"].contains(&doc["ga"]["stop"].as_str().unwrap()), "{}", doc["ga"]);
    // The coarse search first: its iterations are named in seeds.json and marked in history.csv.
    let coarse = doc["ga"]["coarse"]["generations"].as_u64().unwrap() as usize;
    assert_eq!(doc["ga"]["coarse"]["radius_share"], 0.5);
    let history = std::fs::read_to_string(first.join("history.csv")).unwrap();
    let marks: Vec<&str> = history.lines().skip(1).map(|l| l.rsplit(',').next().unwrap()).collect();
    assert!(history.starts_with("generation,best_fitness,coarse\n"), "{history}");
    assert!(
        coarse > 1
            && marks.len() > coarse
            && marks.iter().enumerate().all(|(i, &m)| m == if i < coarse { "1" } else { "0" })
    );
    let best = doc["best"]["fitness"].as_f64().unwrap();
    let seeds = first.join("seeds.json");
    let second = dir.path().join("second");
    let (ok, _, stderr) =
        seed("front-grasp.toml", &second, "10", &["--optimizer", "cmaes", "--warm-start", seeds.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(second.join("seeds.json")).unwrap()).unwrap();
    assert!(again["best"]["fitness"].as_f64().unwrap() >= best);
    assert!(again["ga"].get("coarse").is_none(), "a warm start searches no coarser: {}", again["ga"]);
    // The GA takes a warm start too.
    let (ok, _, stderr) =
        seed("front-grasp.toml", &dir.path().join("ga"), "2", &["--warm-start", seeds.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    // A gene missing, and another robot.
    let mut broken = doc.clone();
    broken["best"]["genes"].as_array_mut().unwrap().remove(0);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, broken.to_string()).unwrap();
    let (ok, _, stderr) =
        seed("front-grasp.toml", &dir.path().join("x"), "2", &["--warm-start", bad.to_str().unwrap()]);
    assert!(!ok && stderr.contains("bad.json") && stderr.contains("gene 'base_y_joint' is missing"), "{stderr}");
    let mut other = doc.clone();
    other["robot"] = "pr2".into();
    std::fs::write(&bad, other.to_string()).unwrap();
    let (ok, _, stderr) =
        seed("front-grasp.toml", &dir.path().join("x"), "2", &["--warm-start", bad.to_str().unwrap()]);
    assert!(!ok && stderr.contains("made for robot \"pr2\""), "{stderr}");
    assert!(!dir.path().join("x").join("seeds.json").exists());
}

/// `--fitness robust` on `seed` records the kind and the paper's fitness beside; `eval
/// --ga-seeds` runs the generator once per seed, names each run's seeds, gives every generated
/// seed its fitness of both kinds and the rank correlation of each kind pooled over the runs.
#[test]
fn robust_fitness_and_several_ga_runs_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("robust");
    let (ok, stdout, stderr) = seed("front-grasp.toml", &out, "6", &["--fitness", "robust"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("robust fitness: the paper's, and the reach margin and goodness of local IK"), "{stdout}");
    assert!(!stdout.contains("coarse_radius = 1"), "the GA has no coarse search: {stdout}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("seeds.json")).unwrap()).unwrap();
    assert_eq!(doc["fitness"]["kind"], "robust");
    assert_eq!(doc["fitness"]["copies"], "faces");
    assert_eq!(doc["fitness"]["scale"], 1.5);
    let (f, paper) = (doc["best"]["fitness"].as_f64().unwrap(), doc["best"]["paper_fitness"].as_f64().unwrap());
    assert!(f <= paper && paper > 0.0, "robust {f}, paper {paper}");
    // CMA-ES's coarse-to-fine run ends short of the full margin on GA seed 1 (docs/results.md):
    // the warning names the full-radius search as one way out.
    let cm = dir.path().join("cmaes");
    let (ok, stdout, stderr) = seed("front-grasp.toml", &cm, "300", &["--fitness", "robust", "--optimizer", "cmaes"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("a short margin") && stdout.contains("[optimizer] coarse_radius = 1"), "{stdout}");
    // The paper's fitness writes neither key (its seeds.json is as before).
    let (ok, _, stderr) = seed("front-grasp.toml", &dir.path().join("paper"), "2", &[]);
    assert!(ok, "{stderr}");
    let plain = std::fs::read_to_string(dir.path().join("paper/seeds.json")).unwrap();
    assert!(!plain.contains("paper_fitness") && !plain.contains("\"kind\""), "{plain}");
    // A bad kind is named.
    let (ok, _, stderr) = seed("front-grasp.toml", &dir.path().join("x"), "2", &["--fitness", "sturdy"]);
    assert!(!ok && stderr.contains("sturdy"), "{stderr}");

    let eval_out = dir.path().join("eval");
    let sc = scenario("front-grasp.toml");
    let cache = cache();
    let (ok, stdout, stderr) = ikseed(&[
        "eval",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        eval_out.to_str().unwrap(),
        "--map-cache",
        cache.to_str().unwrap(),
        "--trials",
        "10",
        "--generations",
        "2,4",
        "--ga-seeds",
        "1,2",
        "--baselines",
        "mid",
        "--mode",
        "local",
        "--fitness",
        "robust",
        "--quiet",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("--fitness robust --ga-seeds 1,2"), "the command that reproduces it: {stdout}");
    assert!(stdout.contains("| GA 1: gen 2 |") || stdout.contains("GA 1: gen 2"), "{stdout}");
    assert!(stdout.contains("robust fitness") && stdout.contains("paper fitness"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_out.join("results.json")).unwrap()).unwrap();
    let seeds = json[0]["seeds"].as_array().unwrap();
    let names: Vec<&str> = seeds.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["GA 1: gen 2", "GA 1: gen 4", "GA 2: gen 2", "GA 2: gen 4", "mid"]);
    for s in &seeds[..4] {
        let (p, r) =
            (s["fitness_by_kind"]["paper"].as_f64().unwrap(), s["fitness_by_kind"]["robust"].as_f64().unwrap());
        assert!(r <= p, "{s}");
        assert_eq!(s["fitness"].as_f64().unwrap(), r, "the run maximised the robust fitness");
    }
    assert!(seeds[4]["fitness_by_kind"].as_object().unwrap().is_empty(), "a baseline has no fitness");
    // CMA-ES's runs, evaluated in one command: its seeds have both kinds too.
    let cm_out = dir.path().join("eval-cmaes");
    let (ok, stdout, stderr) = ikseed(&[
        "eval",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        cm_out.to_str().unwrap(),
        "--map-cache",
        cache.to_str().unwrap(),
        "--trials",
        "10",
        "--generations",
        "best",
        "--ga-seeds",
        "1",
        "--baselines",
        "none",
        "--mode",
        "local",
        "--fitness",
        "robust",
        "--optimizer",
        "cmaes",
        "--quiet",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("--fitness robust --optimizer cmaes --ga-seeds 1"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cm_out.join("results.json")).unwrap()).unwrap();
    let best = &json[0]["seeds"][0];
    assert!(best["name"].as_str().unwrap().starts_with("GA 1: best"), "{best}");
    assert!(best["fitness_by_kind"]["robust"].as_f64().unwrap() <= best["fitness_by_kind"]["paper"].as_f64().unwrap());
    let (ok, _, stderr) = ikseed(&["eval", "--scenario", sc.to_str().unwrap(), "--ga-seeds", "1,2,1", "--quiet"]);
    assert!(!ok && stderr.contains("--ga-seeds: 1 is given twice"), "{stderr}");
    // With four generated seeds the correlations are computed when they reach every target.
    let by_kind = json[0]["correlation_by_kind"].as_object().unwrap();
    for (kind, c) in by_kind {
        assert!(["paper", "robust"].contains(&kind.as_str()) && c["n"].as_u64().unwrap() >= 3, "{kind}: {c}");
    }
}
