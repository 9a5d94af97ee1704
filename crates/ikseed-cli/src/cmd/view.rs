//! `ikseed view`: pictures of any `seeds.json`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use ikseed::Scenario;
use ikseed::view::SeedView;

use crate::cmd::seed::ScenarioRobotArgs;
use crate::io::write_all_atomic;

/// Draw the best seeds of a `seeds.json`: the robot in each seeded state from the front, the
/// side and above (orthographic SVG), with the environment, every target as a small frame (x
/// red, y green, z blue) and the hand frames of the state; optionally the same as binary glTF.
///
/// The seeds are checked against the scenario and its robot (scenario and robot names, model
/// fingerprint, variables), as `ikseed eval --seeds` checks them. The outputs are written
/// together or not at all.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The seeds (a `seeds.json` written by `ikseed seed`).
    #[arg(value_name = "SEEDS")]
    pub seeds: PathBuf,
    /// The scenario the seeds were made for [default: the `scenario_file` the seeds record].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// The SVG to write [default: poses.svg beside SEEDS].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also write the scene as binary glTF 2.0 (one glTF scene per seeded step).
    #[arg(long, value_name = "FILE")]
    pub glb: Option<PathBuf>,
    /// The robot options that override the scenario's `[robot]` table.
    #[command(flatten)]
    pub robot: ScenarioRobotArgs,
}

/// Runs `ikseed view`.
pub fn run(args: ViewArgs) -> Result<()> {
    let text = ikseed::fs::read_text(&args.seeds)?;
    let scenario_path = match &args.scenario {
        Some(p) => p.clone(),
        None => {
            let doc: serde_json::Value =
                serde_json::from_str(&text).with_context(|| format!("{}: not JSON", args.seeds.display()))?;
            match doc["scenario_file"].as_str() {
                Some(f) if !f.is_empty() => PathBuf::from(f),
                _ => bail!("{}: no `scenario_file` recorded: pass --scenario FILE", args.seeds.display()),
            }
        }
    };
    let mut scenario = Scenario::load(&scenario_path).with_context(|| {
        if args.scenario.is_none() {
            format!("the scenario that {} records (pass --scenario FILE for another)", args.seeds.display())
        } else {
            "--scenario".to_string()
        }
    })?;
    args.robot.apply(&mut scenario);
    let svg_path = args.out.clone().unwrap_or_else(|| args.seeds.with_file_name("poses.svg"));
    let view = SeedView::load(&scenario)?;
    let scene = view.seeds_json_scene(&text, &args.seeds)?;
    let svg = ikseed::viz::svg::render(&scene, &Default::default())?;
    let glb = match &args.glb {
        Some(_) => Some(ikseed::viz::glb::render(&scene)?),
        None => None,
    };
    // Both files are committed together, so they share a folder.
    let split = |p: &PathBuf| -> Result<(PathBuf, String)> {
        let name = p.file_name().with_context(|| format!("{}: not a file name", p.display()))?;
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
        Ok((dir.to_path_buf(), name.to_string_lossy().into_owned()))
    };
    let (dir, svg_name) = split(&svg_path)?;
    let mut files: Vec<(String, &[u8])> = vec![(svg_name, svg.as_bytes())];
    if let (Some(p), Some(bytes)) = (&args.glb, &glb) {
        let (glb_dir, glb_name) = split(p)?;
        if glb_dir != dir {
            bail!(
                "--glb {} and the SVG {} are written together, so they must be in one folder",
                p.display(),
                svg_path.display()
            );
        }
        if glb_name == files[0].0 {
            bail!("--glb and the SVG are both {}", p.display());
        }
        files.push((glb_name, bytes));
    }
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (n.as_str(), *b)).collect();
    write_all_atomic(&dir, &refs)?;
    let names: Vec<&str> = refs.iter().map(|(n, _)| *n).collect();
    let drawn = scene.posed_steps().count();
    crate::out::print(&format!("drew {drawn} seeded steps: wrote {}/{}\n", dir.display(), names.join(", ")))?;
    Ok(())
}
