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
fn scene_of_file(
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

/// The pictures of the best seeds of a seeds.json in one format: `"json"` the `ikseed-scene-1`
/// document (a str) that `ikseed.viz` shows, `"svg"` the `poses.svg` of `ikseed view` (a str),
/// `"glb"` its `scene.glb` (bytes).
#[pyfunction]
#[pyo3(signature = (seeds_path, scenario_path=None, mesh_path=vec![], seeds_text=None, format="json"))]
pub fn scene<'py>(
    py: Python<'py>,
    seeds_path: PathBuf,
    scenario_path: Option<ScenarioArg>,
    mesh_path: Vec<PathBuf>,
    seeds_text: Option<String>,
    format: &str,
) -> PyResult<Bound<'py, PyAny>> {
    enum Out {
        Text(String),
        Bytes(Vec<u8>),
    }
    if !["json", "svg", "glb"].contains(&format) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "format: {format:?} is not \"json\", \"svg\" or \"glb\""
        )));
    }
    let out = py.detach(|| -> PyResult<Out> {
        let scene = scene_of_file(&seeds_path, scenario_path, mesh_path, seeds_text)?;
        Ok(match format {
            "json" => Out::Text(scene.to_json().map_err(errors::viz)?),
            "svg" => Out::Text(ikseed::viz::svg::render(&scene, &Default::default()).map_err(errors::viz)?),
            _ => Out::Bytes(ikseed::viz::glb::render(&scene).map_err(errors::viz)?),
        })
    })?;
    Ok(match out {
        Out::Text(t) => t.into_pyobject(py)?.into_any(),
        Out::Bytes(b) => PyBytes::new(py, &b).into_any(),
    })
}
