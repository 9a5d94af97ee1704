//! Pictures of seeds for Python: the scene of a `seeds.json` (`ikseed::view`) as the
//! `ikseed-scene-1` JSON that `ikseed.viz` shows, and as the SVG and glTF that `ikseed view`
//! writes.

use std::path::{Path, PathBuf};

use ikseed::Scenario;
use ikseed::view::SeedView;
use ikseed::viz::Scene;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::errors::{self, Invalid};
use crate::scenario::PyScenario;

/// The scenario argument: a `Scenario` object or the path of a scenario file.
pub enum ScenarioArg {
    /// A loaded scenario.
    Loaded(Box<Scenario>),
    /// A file to load.
    File(PathBuf),
}

impl<'a, 'py> FromPyObject<'a, 'py> for ScenarioArg {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if let Ok(sc) = ob.cast::<PyScenario>() {
            return Ok(ScenarioArg::Loaded(Box::new(sc.borrow().scenario.clone())));
        }
        ob.extract::<PathBuf>().map(ScenarioArg::File).map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(
                "scenario: expected an ikseed.Scenario or the path of a scenario file",
            )
        })
    }
}

/// The scene of the best seeds of a seeds.json (its text `seeds_text`, else the file
/// `seeds_path`) on `scenario` (else the scenario file the seeds record), with extra mesh
/// folders.
fn scene(
    seeds_path: &Path,
    scenario: Option<ScenarioArg>,
    mesh_path: Vec<PathBuf>,
    seeds_text: Option<String>,
) -> PyResult<Scene> {
    let text = match seeds_text {
        Some(t) => t,
        None => ikseed::fs::read_text(seeds_path).map_err(|e| errors::SeedError::new_err(e.to_string()))?,
    };
    let scenario_path = match scenario {
        Some(ScenarioArg::Loaded(sc)) => return scene_of(*sc, seeds_path, mesh_path, &text),
        Some(ScenarioArg::File(p)) => p,
        None => {
            let doc: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| errors::SeedError::new_err(format!("{}: not JSON: {e}", seeds_path.display())))?;
            match doc["scenario_file"].as_str() {
                Some(f) if !f.is_empty() => PathBuf::from(f),
                _ => {
                    return Err(errors::SeedError::new_err(format!(
                        "{}: scenario_file: none recorded: pass the scenario",
                        seeds_path.display()
                    )));
                }
            }
        }
    };
    let sc = Scenario::load(&scenario_path).map_err(errors::scenario)?;
    scene_of(sc, seeds_path, mesh_path, &text)
}

fn scene_of(mut sc: Scenario, seeds_path: &Path, mesh_path: Vec<PathBuf>, text: &str) -> PyResult<Scene> {
    let mut paths = mesh_path;
    paths.append(&mut sc.mesh_path);
    sc.mesh_path = paths;
    let view = SeedView::load(&sc).map_err(|e| errors::seed(e, Invalid::Scenario))?;
    view.seeds_json_scene(text, seeds_path).map_err(|e| errors::seed(e, Invalid::Seeds))
}

fn viz_error(e: ikseed::viz::VizError) -> PyErr {
    errors::SeedError::new_err(e.to_string())
}

/// The `ikseed-scene-1` JSON of the best seeds of a seeds.json.
#[pyfunction]
#[pyo3(signature = (seeds_path, scenario_path=None, mesh_path=vec![], seeds_text=None))]
pub fn scene_json(
    py: Python<'_>,
    seeds_path: PathBuf,
    scenario_path: Option<ScenarioArg>,
    mesh_path: Vec<PathBuf>,
    seeds_text: Option<String>,
) -> PyResult<String> {
    py.detach(|| scene(&seeds_path, scenario_path, mesh_path, seeds_text)?.to_json().map_err(viz_error))
}

/// The `poses.svg` of the best seeds of a seeds.json, as `ikseed view` draws it.
#[pyfunction]
#[pyo3(signature = (seeds_path, scenario_path=None, mesh_path=vec![], seeds_text=None))]
pub fn scene_svg(
    py: Python<'_>,
    seeds_path: PathBuf,
    scenario_path: Option<ScenarioArg>,
    mesh_path: Vec<PathBuf>,
    seeds_text: Option<String>,
) -> PyResult<String> {
    py.detach(|| {
        ikseed::viz::svg::render(&scene(&seeds_path, scenario_path, mesh_path, seeds_text)?, &Default::default())
            .map_err(viz_error)
    })
}

/// The `scene.glb` (binary glTF) of the best seeds of a seeds.json.
#[pyfunction]
#[pyo3(signature = (seeds_path, scenario_path=None, mesh_path=vec![], seeds_text=None))]
pub fn scene_glb<'py>(
    py: Python<'py>,
    seeds_path: PathBuf,
    scenario_path: Option<ScenarioArg>,
    mesh_path: Vec<PathBuf>,
    seeds_text: Option<String>,
) -> PyResult<Bound<'py, PyBytes>> {
    let bytes = py.detach(|| {
        ikseed::viz::glb::render(&scene(&seeds_path, scenario_path, mesh_path, seeds_text)?).map_err(viz_error)
    })?;
    Ok(PyBytes::new(py, &bytes))
}
