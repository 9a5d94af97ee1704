//! `ikseed.ReachMap`: a reachability map and its arm-initial-guess provider
//! (`ikseed_reach::ArmInitialGuessProvider`): build, open, and list the arm states for a hand
//! pose.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use ikseed::reach::{
    Arm, ArmDescription, ArmInitialGuessProvider, ArmStates, ArmsFile, BuildOptions, MapBuilder, ProviderWorkspace,
    ReachabilityMap,
};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{new_array, read_pose};
use crate::errors;
use crate::long;
use crate::model::PyModel;

/// How often a build's progress reaches the Python callback at most.
const PROGRESS_EVERY: Duration = Duration::from_millis(100);

/// A reachability map opened for one arm of a model.
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "ReachMap", frozen)]
pub struct PyReachMap {
    provider: ArmInitialGuessProvider,
    ws: Mutex<(ProviderWorkspace, ArmStates)>,
    names: Vec<String>,
}

fn open(model: &PyModel, path: &Path, pose_angle_deg: Option<f64>) -> PyResult<PyReachMap> {
    let map = ReachabilityMap::open(path).map_err(errors::map)?;
    let desc = ArmDescription::from_toml(&map.header().arm_toml)
        .map_err(|e| errors::MapError::new_err(format!("{}: the arm description: {e}", path.display())))?;
    let arm = Arm::new(&model.model, &desc).map_err(|e| {
        errors::ArmError::new_err(format!(
            "the arm of {} does not fit robot '{}': {e}",
            path.display(),
            model.model.name()
        ))
    })?;
    let mut provider = ArmInitialGuessProvider::new(arm, map).map_err(errors::map)?;
    if let Some(a) = pose_angle_deg {
        provider.set_pose_angle(a.to_radians()).map_err(|e| PyValueError::new_err(format!("pose_angle_deg: {e}")))?;
    }
    let names = provider.arm().state_joint_names().map(str::to_string).collect();
    Ok(PyReachMap { provider, ws: Mutex::new((ProviderWorkspace::new(), ArmStates::new())), names })
}

#[pymethods]
impl PyReachMap {
    /// Opens a map file built for an arm of `model` (the map embeds its arm description and the
    /// model's fingerprint: another robot or version is refused). `pose_angle_deg`: a pose
    /// map's query angle (default 30 degrees; an error for a spherical-wrist arm's map).
    #[staticmethod]
    #[pyo3(signature = (model, path, pose_angle_deg=None))]
    fn open(model: &PyModel, path: PathBuf, pose_angle_deg: Option<f64>) -> PyResult<PyReachMap> {
        open(model, &path, pose_angle_deg)
    }

    /// Samples the arm's joints on a grid (the non-wrist joints; a pose-map arm's every joint) and
    /// writes the map to `path` (atomically), then opens it. `arms`: the arms TOML (default:
    /// `arms.toml` beside the URDF). `step_deg` defaults to 2 degrees, 30 for a pose-map arm.
    #[staticmethod]
    #[pyo3(signature = (model, arm, path, arms=None, step_deg=None, step_mm=10.0, cell=0.05, subdivisions=1,
                        memory_gib=4.0, threads=None, progress=None, pose_angle_deg=None))]
    fn build(
        py: Python<'_>,
        model: &PyModel,
        arm: &str,
        path: PathBuf,
        arms: Option<PathBuf>,
        step_deg: Option<f64>,
        step_mm: f64,
        cell: f64,
        subdivisions: u32,
        memory_gib: f64,
        threads: Option<usize>,
        progress: Option<Py<PyAny>>,
        pose_angle_deg: Option<f64>,
    ) -> PyResult<PyReachMap> {
        let given_step = step_deg.unwrap_or(2.0);
        for (name, v) in [("step_deg", given_step), ("step_mm", step_mm), ("cell", cell), ("memory_gib", memory_gib)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PyValueError::new_err(format!("{name} must be a positive number, got {v}")));
            }
        }
        let urdf = model.model.source().map(Path::to_path_buf);
        let arms = match (arms, &urdf) {
            (Some(a), _) => a,
            (None, Some(u)) => u.parent().unwrap_or(Path::new("")).join("arms.toml"),
            (None, None) => {
                return Err(PyValueError::new_err(
                    "arms: the model has no URDF file to find arms.toml beside; give arms=",
                ));
            }
        };
        let file = ArmsFile::read(&arms).map_err(errors::arm)?;
        if let Some(u) = &urdf {
            file.check_robot(u).map_err(errors::arm)?;
        }
        let desc = file.arm(arm).map_err(errors::arm)?;
        let arm = Arm::new(&model.model, desc).map_err(|e| {
            errors::ArmError::new_err(format!("the arm '{}' of {} does not fit: {e}", desc.name, arms.display()))
        })?;
        let step_deg = step_deg.unwrap_or(arm.completion().kind().default_step_deg());
        let options = BuildOptions {
            step_rad: step_deg.to_radians(),
            step_m: step_mm / 1000.0,
            cell_size: cell,
            subdivisions,
            memory_budget: (memory_gib * (1u64 << 30) as f64) as u64,
        };
        let builder = MapBuilder::new(&arm, &options).map_err(errors::build)?;
        let last = Mutex::new(None::<Instant>);
        let report = long::run(py, threads, |stop| {
            builder.build(&path, &|p| {
                let due = {
                    let mut last = last.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    let due = last.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY || p.done >= p.total);
                    if due {
                        *last = Some(Instant::now());
                    }
                    due
                };
                if due {
                    stop.call(progress.as_ref(), (p.stage.to_string(), p.done, p.total));
                }
                stop.check();
            })
        })?;
        report.map_err(errors::build)?;
        open(model, &path, pose_angle_deg)
    }

    /// The arm states for a pose of the arm's hand link (`frame="hand"`) or grasp link
    /// (`frame="grasp"`) in its arm-base frame: shape `(n, len(joint_names))`. `radius` defaults
    /// to 1 cm (a pose map's: 5 cm, with `pose_angle_deg`).
    #[pyo3(signature = (pose, radius=None, frame="hand"))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        radius: Option<f64>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let radius = radius.unwrap_or(self.provider.arm().completion().kind().default_radius());
        let max = ikseed::scenario::MAX_RADIUS;
        if !(radius.is_finite() && (0.0..=max).contains(&radius)) {
            return Err(PyValueError::new_err(format!("radius must be from 0 to {max} m, got {radius}")));
        }
        let pose = read_pose(pose, "pose")?;
        let mut guard = self.ws.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let (ws, states) = &mut *guard;
        match frame {
            "hand" => self.provider.candidates(&pose, radius, ws, states),
            "grasp" => self.provider.candidates_for_grasp(&pose, radius, ws, states),
            other => return Err(PyValueError::new_err(format!("frame: '{other}' is not 'hand' or 'grasp'"))),
        }
        .map_err(errors::map)?;
        let flat = states.as_flat();
        Ok(new_array(py, &[states.len(), self.names.len()][..], |o| o.copy_from_slice(flat)))
    }

    /// The joints of a state (query columns): the sampled joints, then every wrist joint.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// How a sample becomes an arm state: `"spherical-wrist"` or `"pose-map"`.
    #[getter]
    fn completion(&self) -> &'static str {
        self.provider.arm().completion().kind().name()
    }

    /// A pose map's angle (degrees; `open`'s or `build`'s `pose_angle_deg`, default 30): samples
    /// whose hand orientation is farther from the query's are not completed. None for a
    /// spherical-wrist arm.
    #[getter]
    fn pose_angle_deg(&self) -> Option<f64> {
        self.provider.pose_angle().map(f64::to_degrees)
    }

    /// The arm's name.
    #[getter]
    fn arm(&self) -> &str {
        self.provider.arm().name()
    }

    /// The arm-base link: query poses are in its frame.
    #[getter]
    fn base_link(&self) -> &str {
        &self.provider.arm().description().base_link
    }

    /// The hand link.
    #[getter]
    fn hand_link(&self) -> &str {
        &self.provider.arm().description().hand_link
    }

    /// The grasp link, if the arm has one.
    #[getter]
    fn grasp_link(&self) -> Option<&str> {
        self.provider.arm().description().grasp_link.as_deref()
    }

    /// The number of samples in the map.
    #[getter]
    fn num_samples(&self) -> u64 {
        self.provider.map().num_samples()
    }

    /// The number of non-empty cells.
    #[getter]
    fn num_cells(&self) -> usize {
        self.provider.map().num_cells()
    }

    /// The file's length in bytes.
    #[getter]
    fn file_len(&self) -> u64 {
        self.provider.map().file_len()
    }

    /// The map file.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.provider.map().path().map(Path::to_path_buf)
    }

    fn __repr__(&self) -> String {
        format!("ReachMap(arm='{}', {} samples, {} cells)", self.arm(), self.num_samples(), self.num_cells())
    }
}
