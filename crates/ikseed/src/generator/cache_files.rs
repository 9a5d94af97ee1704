//! The cache files of the generator: the reachability map of every arm (opened, checked against
//! the scenario's grid, model and arm, or built on first use) and the generated
//! allowed-collision matrix (with a checksum line), and the collision checker built from them.
//! Every file name is a hash of exactly what the file depends on.

use std::path::Path;
use std::sync::Arc;

use ikseed_collision::{AcmOptions, AllowedCollisionMatrix, CollisionChecker, Environment, MeshLoader};
use ikseed_fs::fnv1a64;
use ikseed_kinematics::Model;
use ikseed_reach::{Arm, BuildOptions, CompletionKind, MapBuilder, ReachabilityMap};

use super::{SeedError, SetupEvent};
use crate::scenario::Scenario;

/// A name from a URDF or an arms file as a part of a cache file's name: letters, digits, `-`, `_`
/// and `.` kept, anything else (a path separator, a control character) made `_`, at most 48
/// characters. The name is only a hint for people; the hashes beside it make the key.
fn file_name_part(name: &str) -> String {
    let part: String = name
        .chars()
        .take(48)
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect();
    if part.is_empty() || part.chars().all(|c| c == '.') { "_".into() } else { part }
}

/// The cache file name of an arm's map: the robot and arm (sanitised), the model's fingerprint,
/// the arm description's hash, the grid in readable form, and a hash of the grid's exact
/// parameters (the bits of every value that defines it), so that grids that differ in any bit
/// never share a file.
fn map_cache_name(arm: &Arm, options: &BuildOptions) -> String {
    let arm_hash = fnv1a64(arm.description().to_toml().into_bytes());
    let exact = [
        options.step_rad.to_bits(),
        options.step_m.to_bits(),
        options.cell_size.to_bits(),
        options.subdivisions as u64,
    ];
    let grid_hash = fnv1a64(exact.iter().flat_map(|x| x.to_le_bytes()));
    format!(
        "{}-{}-{:016x}-{arm_hash:016x}-{:.4}deg-{:.1}mm-{grid_hash:016x}.ikmap",
        file_name_part(arm.robot_name()),
        file_name_part(arm.name()),
        arm.model_fingerprint(),
        options.step_rad.to_degrees(),
        options.cell_size * 1000.0
    )
}

/// Why a cached map does not fit the map the scenario asks for (`None` when it does): another
/// model, arm or grid (a file copied under another's name, or a key collision).
fn cached_map_mismatch(map: &ReachabilityMap, builder: &MapBuilder, options: &BuildOptions) -> Option<String> {
    let h = map.header();
    if h.fingerprint != builder.fingerprint() || h.arm_toml != builder.arm_toml() {
        return Some("it was built for another robot model or arm description".into());
    }
    if h.cell_size.to_bits() != options.cell_size.to_bits() || h.subdivisions != options.subdivisions {
        return Some(format!(
            "its cells are {} m in {} subdivisions, the scenario's {} m in {}",
            h.cell_size, h.subdivisions, options.cell_size, options.subdivisions
        ));
    }
    if h.joints.len() != builder.joints().len() {
        return Some("it samples other joints".into());
    }
    for (ours, want) in h.joints.iter().zip(builder.joints()) {
        if ours != want {
            return Some(format!(
                "joint '{}' is sampled at {} values over [{}, {}], the scenario's grid has {} over [{}, {}]",
                want.name,
                ours.grid.count,
                ours.grid.lower,
                ours.grid.upper,
                want.grid.count,
                want.grid.lower,
                want.grid.upper
            ));
        }
    }
    None
}

/// The line that ends a cached collision matrix: the FNV-1a hash of everything before it.
fn acm_checksum_line(body: &str) -> String {
    format!("<!-- ikseed cache checksum fnv1a64 {:016x} -->\n", fnv1a64(body.bytes()))
}

/// The body of a cached collision matrix whose checksum line matches, or why not.
fn checked_acm_body(text: &str) -> Result<&str, String> {
    let trimmed = text.strip_suffix('\n').unwrap_or(text);
    let at = trimmed.rfind('\n').map_or(0, |i| i + 1);
    let (body, last) = text.split_at(at);
    if last.starts_with("<!-- ikseed cache checksum") && last == acm_checksum_line(body) {
        Ok(body)
    } else {
        Err("its checksum does not match its contents (the file was changed or damaged)".into())
    }
}

fn ensure_dir(dir: &Path) -> Result<(), SeedError> {
    std::fs::create_dir_all(dir).map_err(|error| {
        let error = if dir.exists() && !dir.is_dir() {
            std::io::Error::other("it is a file, not a folder (the map cache is a folder)")
        } else {
            error
        };
        SeedError::Io { path: dir.to_path_buf(), error }
    })
}

/// The grid step of an arm's map (rad): the scenario's `map.step_deg`, or `map.pose_step_deg`
/// for a pose-map arm.
pub(super) fn map_step(arm: &Arm, scenario: &Scenario) -> f64 {
    match arm.completion().kind() {
        CompletionKind::PoseMap => scenario.pose_step,
        _ => scenario.map_step,
    }
}

/// The map builder of an arm at the scenario's grid (its options checked, the grid made).
fn scenario_builder(arm: &Arm, scenario: &Scenario) -> Result<(MapBuilder, BuildOptions), SeedError> {
    let options =
        BuildOptions { step_rad: map_step(arm, scenario), cell_size: scenario.map_cell, ..BuildOptions::default() };
    let builder = MapBuilder::new(arm, &options).map_err(|e| SeedError::Invalid {
        path: scenario.path.clone(),
        field: "map".into(),
        message: e.to_string(),
    })?;
    Ok((builder, options))
}

/// Opens a map the scenario names (`[map] files`, built by `ikseed map build`), checked as a
/// cached one is: every block's checksum, and a grid, cell size, model and arm that are the
/// scenario's. A map that does not fit is an error naming the file (it is the user's, never
/// rebuilt).
pub(super) fn open_map_file(arm: &Arm, scenario: &Scenario, file: &Path) -> Result<ReachabilityMap, SeedError> {
    let (builder, options) = scenario_builder(arm, scenario)?;
    let field = format!("map.files.{}", arm.name());
    let invalid = |message: String| SeedError::Invalid { path: scenario.path.clone(), field: field.clone(), message };
    let map = ReachabilityMap::open(file)
        .and_then(|map| map.verify_checksums().map(|()| map))
        .map_err(|e| invalid(e.to_string()))?;
    if let Some(why) = cached_map_mismatch(&map, &builder, &options) {
        return Err(invalid(format!(
            "{}: {why} (build it with `ikseed map build --step-deg {} --cell {}` for this arm, or remove the key)",
            file.display(),
            map_step(arm, scenario).to_degrees(),
            scenario.map_cell
        )));
    }
    Ok(map)
}

/// Opens the cached map of an arm, or builds it (atomically) on first use.
pub(super) fn open_or_build_map(
    arm: &Arm,
    scenario: &Scenario,
    cache: &Path,
    events: &(dyn Fn(SetupEvent) + Sync),
) -> Result<ReachabilityMap, SeedError> {
    ensure_dir(cache)?;
    // The options are checked (and the grid made) before any file is named or opened.
    let (builder, options) = scenario_builder(arm, scenario)?;
    let path = cache.join(map_cache_name(arm, &options));
    let what = format!("reachability map of arm '{}'", arm.name());
    if path.exists() {
        // Every block's checksum up front (a few milliseconds): damage found here is rebuilt,
        // where a query would only meet it in the middle of the GA. So is a map whose grid is not
        // the scenario's.
        let checked = ReachabilityMap::open(&path)
            .and_then(|map| map.verify_checksums().map(|()| map))
            .map_err(|e| e.to_string())
            .and_then(|map| match cached_map_mismatch(&map, &builder, &options) {
                None => Ok(map),
                Some(why) => Err(why),
            });
        match checked {
            Ok(map) => {
                events(SetupEvent::Cached { what, path });
                return Ok(map);
            }
            Err(reason) => {
                // The build replaces it atomically.
                events(SetupEvent::Rebuilding { what, path: path.clone(), reason });
            }
        }
    }
    events(SetupEvent::BuildingMap { arm: arm.name().to_string(), samples: builder.num_samples(), path: path.clone() });
    builder.build(&path, &|p| {
        events(SetupEvent::MapProgress { stage: p.stage.to_string(), done: p.done, total: p.total })
    })?;
    Ok(ReachabilityMap::open(&path)?)
}

/// The mesh loader of a scenario: its `[robot] mesh_path` folders, then `ROS_PACKAGE_PATH`.
pub fn scenario_mesh_loader(scenario: &Scenario) -> MeshLoader {
    let mut loader = MeshLoader::new();
    for dir in &scenario.mesh_path {
        loader.add_search_path(dir);
    }
    loader
}

/// The collision checker: adjacent pairs and, cached per model, the pairs an automatic matrix
/// (MoveIt Setup Assistant's method) finds never or always colliding; with `[collision] srdf`,
/// the SRDF's pairs beside them (or instead, with `generate_matrix = false`); every check with
/// the scenario's `[collision] margin`.
pub(super) fn build_checker(
    model: &Arc<Model>,
    env: Environment,
    scenario: &Scenario,
    cache: &Path,
    events: &(dyn Fn(SetupEvent) + Sync),
) -> Result<CollisionChecker, SeedError> {
    let mut acm =
        match &scenario.srdf {
            Some(srdf) => {
                let (acm, warnings) = AllowedCollisionMatrix::from_srdf_file_with(srdf, model, scenario.strict)
                    .map_err(|e| SeedError::Invalid {
                        path: scenario.path.clone(),
                        field: "collision.srdf".into(),
                        message: e.to_string(),
                    })?;
                for message in warnings {
                    events(SetupEvent::Warning { path: srdf.clone(), message });
                }
                acm
            }
            None => AllowedCollisionMatrix::new(),
        };
    let mut loader = scenario_mesh_loader(scenario);
    if scenario.generate_matrix {
        let (generated, l) = generated_matrix(model, loader, cache, events)?;
        acm.merge(&generated);
        loader = l;
    } else {
        acm.merge(&AllowedCollisionMatrix::adjacent(model));
    }
    Ok(CollisionChecker::builder(model.clone())
        .mesh_loader(loader)
        .allowed(acm)
        .environment(env)
        .margin(scenario.collision_margin)
        .build()?)
}

/// The generated allowed-collision matrix of a model, cached.
fn generated_matrix(
    model: &Arc<Model>,
    loader: MeshLoader,
    cache: &Path,
    events: &(dyn Fn(SetupEvent) + Sync),
) -> Result<(AllowedCollisionMatrix, MeshLoader), SeedError> {
    ensure_dir(cache)?;
    // The matrix depends on the collision shapes as well as on the kinematics.
    let h = fnv1a64(model.links().iter().flat_map(|link| format!("{}{:?}", link.name, link.collisions).into_bytes()));
    let path = cache.join(format!("{}-{:016x}-{h:016x}.acm.srdf", file_name_part(model.name()), model.fingerprint()));
    // The file ends with a checksum line: a file that was cut or edited is made again.
    let read = ikseed_fs::read_text(&path)
        .map_err(|e| e.to_string())
        .and_then(|text| checked_acm_body(&text).map(str::to_owned))
        .and_then(|body| AllowedCollisionMatrix::from_srdf_str(&body, &path, model).map_err(|e| e.to_string()));
    let mut loader = loader;
    let acm = match read {
        Ok(acm) if path.exists() => {
            events(SetupEvent::Cached { what: "collision matrix".into(), path });
            acm
        }
        read => {
            if let (Err(reason), true) = (read, path.exists()) {
                events(SetupEvent::Rebuilding { what: "collision matrix".into(), path: path.clone(), reason });
            }
            let (plain, l) = CollisionChecker::builder(model.clone())
                .mesh_loader(loader)
                .allowed(AllowedCollisionMatrix::adjacent(model))
                .build_keeping_loader()?;
            loader = l;
            // The default of `ikseed collide acm` too.
            let options = AcmOptions::default();
            events(SetupEvent::GeneratingAcm { samples: options.samples });
            let generated = ikseed_collision::generate_acm(&plain, &options, &|_| {})?;
            // The cache is an optimisation: a failed write (a read-only folder) is not an error.
            let mut text = generated.matrix.to_srdf(model.name());
            text += &acm_checksum_line(&text);
            let _ = ikseed_fs::write_atomic(&path, text.as_bytes());
            generated.matrix
        }
    };
    Ok((acm, loader))
}
