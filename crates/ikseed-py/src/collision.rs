//! `ikseed.CollisionChecker`: self and environment collision (`ikseed_collision`), one
//! configuration or many in parallel.

use std::path::PathBuf;
use std::sync::Arc;

use ikseed::collision::{
    AllowedCollisionMatrix, BodyPair, CollisionChecker, CollisionWorkspace, Environment, MeshLoader,
};
use ikseed::kinematics::Model;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::arrays::new_array;
use crate::errors;
use crate::long::{self, Scratch};
use crate::model::{PyModel, read_config, read_configs};
use crate::toml_value::to_toml_document;

/// A collision checker of a model (its `<collision>` shapes, meshes as convex hulls) against
/// itself and environment objects.
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "CollisionChecker", frozen)]
pub struct PyCollisionChecker {
    checker: CollisionChecker,
    ws: Scratch<CollisionWorkspace>,
    model: Arc<Model>,
}

impl PyCollisionChecker {
    fn with_ws<T>(&self, f: impl FnOnce(&mut CollisionWorkspace) -> T) -> T {
        self.ws.with(|| self.checker.workspace(), f)
    }

    fn pair(&self, p: &BodyPair) -> (String, String) {
        (self.checker.body_name(p.first).to_string(), self.checker.body_name(p.second).to_string())
    }
}

/// The environment argument: a TOML file of `[[object]]` tables, or a list of dicts with the
/// same keys.
fn environment(env: Option<&Bound<'_, PyAny>>) -> PyResult<Environment> {
    let Some(env) = env else { return Ok(Environment::new()) };
    if env.is_instance_of::<PyList>() || env.is_instance_of::<PyTuple>() {
        let doc = PyDict::new(env.py());
        doc.set_item("object", env)?;
        let text = to_toml_document(&doc, "env")?;
        let dir = std::env::current_dir().unwrap_or_default();
        return Environment::from_toml_str(&text, dir.join("<env>")).map_err(errors::collision);
    }
    let path: PathBuf = env.extract().map_err(|_| {
        PyValueError::new_err("env: expected the path of an environment TOML or a list of objects (dicts)")
    })?;
    Environment::from_toml_file(&path).map_err(errors::collision)
}

#[pymethods]
impl PyCollisionChecker {
    /// `srdf` and `acm`: SRDF files whose `<disable_collisions>` pairs are not checked (a MoveIt
    /// SRDF, a matrix written by `ikseed collide acm`); `env`: environment objects; `margin`:
    /// pairs closer than this count as colliding; `mesh_path`: mesh folders searched after the
    /// model's own.
    #[new]
    #[pyo3(signature = (model, srdf=None, acm=None, env=None, margin=0.0, mesh_path=Vec::new(), strict=false))]
    fn new(
        model: &PyModel,
        srdf: Option<PathBuf>,
        acm: Option<PathBuf>,
        env: Option<&Bound<'_, PyAny>>,
        margin: f64,
        mesh_path: Vec<PathBuf>,
        strict: bool,
    ) -> PyResult<PyCollisionChecker> {
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(PyValueError::new_err(format!("margin must be a distance of 0 m or more, got {margin}")));
        }
        let m = &model.model;
        let mut allowed = AllowedCollisionMatrix::new();
        for path in [&srdf, &acm].into_iter().flatten() {
            let (read, _warnings) =
                AllowedCollisionMatrix::from_srdf_file_with(path, m, strict).map_err(errors::collision)?;
            allowed.merge(&read);
        }
        let mut loader = MeshLoader::new();
        for p in model.mesh_path.iter().chain(&mesh_path) {
            loader.add_search_path(p);
        }
        let checker = CollisionChecker::builder(m.clone())
            .mesh_loader(loader)
            .allowed(allowed)
            .environment(environment(env)?)
            .margin(margin)
            .build()
            .map_err(errors::collision)?;
        Ok(PyCollisionChecker { ws: Scratch::new(checker.workspace()), checker, model: m.clone() })
    }

    /// Whether the robot at `q` collides with itself or an environment object.
    fn check(&self, q: &Bound<'_, PyAny>) -> PyResult<bool> {
        let q = read_config(&self.model, q, "q")?;
        self.with_ws(|ws| self.checker.in_collision(q.as_slice(), ws)).map_err(errors::collision)
    }

    /// The colliding pairs at `q`, by link (or object) name.
    fn colliding_pairs(&self, q: &Bound<'_, PyAny>) -> PyResult<Vec<(String, String)>> {
        let q = read_config(&self.model, q, "q")?;
        self.with_ws(|ws| {
            let pairs = self.checker.colliding_pairs(q.as_slice(), ws)?;
            Ok(pairs.iter().map(|p| self.pair(p)).collect())
        })
        .map_err(errors::collision)
    }

    /// The closest pair at `q`: a dict with `distance` (m, 0 when touching or overlapping),
    /// `pair` (two names) and `points` (a `(2, 3)` array, or None when they touch); None when no
    /// pair is checked.
    fn distance<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let q = read_config(&self.model, q, "q")?;
        let Some(p) = self.with_ws(|ws| self.checker.min_distance(q.as_slice(), ws)).map_err(errors::collision)? else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("distance", p.distance)?;
        d.set_item("pair", self.pair(&p.pair))?;
        match p.points {
            Some([a, b]) => d.set_item(
                "points",
                new_array(py, &[2, 3][..], |o| {
                    o[..3].copy_from_slice(&a.to_array());
                    o[3..].copy_from_slice(&b.to_array());
                }),
            )?,
            None => d.set_item("points", py.None())?,
        }
        Ok(Some(d))
    }

    /// [`check`] of every row of `Q` (shape `(n, num_variables)`), in parallel with the GIL
    /// released: a bool array of shape `(n,)`.
    #[allow(non_snake_case)]
    #[pyo3(signature = (Q, threads=None))]
    fn check_many<'py>(
        &self,
        py: Python<'py>,
        Q: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let (qs, n) = read_configs(&self.model, Q, "Q")?;
        let nv = self.model.num_variables();
        // A copy: the work runs with the GIL released.
        let qs = qs.values().to_vec();
        let qs = &qs[..];
        let checker = &self.checker;
        let out = long::batch(
            py,
            threads,
            n,
            || checker.workspace(),
            |ws, i| checker.in_collision(&qs[i * nv..(i + 1) * nv], ws),
            "Q",
            errors::CollisionError::new_err,
        )?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// The environment objects' names.
    #[getter]
    fn objects(&self) -> Vec<String> {
        self.checker.objects().map(|(_, n)| n.to_string()).collect()
    }

    /// The link pairs checked (adjacent and allowed pairs are not).
    #[getter]
    fn checked_pairs(&self) -> Vec<(String, String)> {
        let m = &self.model;
        self.checker
            .checked_link_pairs()
            .iter()
            .map(|(a, b)| (m.link(*a).name.clone(), m.link(*b).name.clone()))
            .collect()
    }

    /// The margin (m).
    #[getter]
    fn margin(&self) -> f64 {
        self.checker.options().margin
    }

    fn __repr__(&self) -> String {
        format!(
            "CollisionChecker('{}', {} link pairs, {} objects)",
            self.model.name(),
            self.checker.checked_link_pairs().len(),
            self.checker.num_objects()
        )
    }
}
