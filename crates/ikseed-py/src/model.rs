//! `ikseed.Model`: a URDF model (`ikseed_kinematics::Model`) with a compiled chain from the root
//! to every link, so that `fk` and `jacobian` of a link cost one chain walk.

use std::path::PathBuf;
use std::sync::Arc;

use ikseed::kinematics::{Chain, JacobianFrame, LinkId, LoadOptions, Model, VarSubset};
use numpy::{PyArray2, PyArrayDyn};
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::arrays::{Array, new_array, read, shape_error, write_pose};
use crate::errors;

/// A configuration read from Python: an array of one value per variable, or a dict of joint
/// names (the others at 0).
pub enum Config<'py> {
    /// A float64 array of shape `(num_variables,)`.
    Array(Array<'py>),
    /// Values made from a dict.
    Owned(Vec<f64>),
}

impl Config<'_> {
    /// The values, one per variable.
    pub fn as_slice(&self) -> &[f64] {
        match self {
            Config::Array(a) => a.values(),
            Config::Owned(v) => v,
        }
    }
}

/// The expected shape of a configuration, as errors name it.
pub fn config_shape(nv: usize) -> String {
    format!("({nv},) (one value per variable, in Model.variables order)")
}

/// A configuration argument: an array of shape `(num_variables,)` or a dict `{joint: value}`.
pub fn read_config<'py>(model: &Model, obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Config<'py>> {
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut named = Vec::with_capacity(d.len());
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let v: f64 = v.extract().map_err(|_| PyValueError::new_err(format!("{name}['{k}']: not a number")))?;
            named.push((k, v));
        }
        let q = model
            .configuration_from_named(&model.zero_configuration(), named.iter().map(|(k, v)| (k.as_str(), *v)))
            .map_err(|e| errors::urdf_in(name, e))?;
        return Ok(Config::Owned(q));
    }
    let a = read(obj, name)?;
    let nv = model.num_variables();
    if a.shape() != [nv] {
        return Err(shape_error(name, &config_shape(nv), a.shape()));
    }
    Ok(Config::Array(a))
}

/// `Q`: one configuration per row, shape `(n, num_variables)`; returns the array and `n`.
pub fn read_configs<'py>(model: &Model, obj: &Bound<'py, PyAny>, name: &str) -> PyResult<(Array<'py>, usize)> {
    let a = read(obj, name)?;
    let nv = model.num_variables();
    match a.shape() {
        &[n, m] if m == nv => Ok((a, n)),
        s => Err(shape_error(name, &format!("(n, {nv}) (one configuration per row)"), s)),
    }
}

/// Which frame a Jacobian's rows are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Frame {
    World,
    Base,
    Local,
}

/// The frame a name stands for (`None`: `world`). The names are compared first as the interned
/// strings Python passes for literals, which saves reading the text (a copy, in the stable ABI
/// of Python 3.9) on every call.
fn frame(name: Option<&Bound<'_, PyString>>) -> PyResult<Frame> {
    let Some(name) = name else { return Ok(Frame::World) };
    let py = name.py();
    for (text, f) in
        [(intern!(py, "world"), Frame::World), (intern!(py, "local"), Frame::Local), (intern!(py, "base"), Frame::Base)]
    {
        if name.is(text) {
            return Ok(f);
        }
    }
    match &*name.to_cow()? {
        "world" => Ok(Frame::World),
        "base" => Ok(Frame::Base),
        "local" => Ok(Frame::Local),
        other => Err(PyValueError::new_err(format!("frame: '{other}' is not 'world', 'base' or 'local'"))),
    }
}

/// A robot model loaded from a URDF: its variables (the joint values a configuration holds, by
/// URDF joint name), limits, forward kinematics and Jacobians.
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "Model", frozen)]
pub struct PyModel {
    /// The model.
    pub model: Arc<Model>,
    /// The mesh search folders given when loading (for `CollisionChecker`).
    pub mesh_path: Vec<PathBuf>,
    /// Every link's id, in link order.
    ids: Vec<LinkId>,
    /// The chain from the root to every link, in link order.
    chains: Vec<Chain>,
    all: VarSubset,
    /// Link name -> index, a dict so that a lookup hashes the Python string once.
    index: Py<PyDict>,
}

impl PyModel {
    /// Wraps a loaded model.
    pub fn new(py: Python<'_>, model: Model, mesh_path: Vec<PathBuf>) -> PyResult<PyModel> {
        let index = PyDict::new(py);
        let mut ids = Vec::with_capacity(model.links().len());
        let mut chains = Vec::with_capacity(model.links().len());
        for (i, l) in model.links().iter().enumerate() {
            let id = model.link_id(&l.name).map_err(errors::urdf)?;
            chains.push(Chain::from_root(&model, id).map_err(errors::urdf)?);
            ids.push(id);
            index.set_item(&l.name, i)?;
        }
        let all = VarSubset::all(&model);
        Ok(PyModel { model: Arc::new(model), mesh_path, ids, chains, all, index: index.unbind() })
    }

    /// The index of a link given by name.
    fn link_index(&self, py: Python<'_>, link: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
        match self.index.bind(py).get_item(link)? {
            Some(i) => i.extract(),
            None => {
                let text = link.cast::<PyString>().map(|s| s.to_string()).unwrap_or_else(|_| link.to_string());
                Err(errors::urdf_in(name, self.model.link_id(&text).expect_err("not a link")))
            }
        }
    }

    /// The id of a link given by name, for other classes.
    pub fn link_id(&self, name: &str, what: &str) -> PyResult<LinkId> {
        self.model.link_id(name).map_err(|e| errors::urdf_in(what, e))
    }
}

fn load_options(virtual_base: Option<&str>, origin: Option<[f64; 3]>, strict: bool) -> PyResult<LoadOptions> {
    let mut vb = match virtual_base {
        None => None,
        Some(name) => ikseed::scenario::virtual_base_named(name).ok_or_else(|| {
            PyValueError::new_err(format!("virtual_base: '{name}' is not 'none', 'planar' or 'xyz-theta'"))
        })?,
    };
    if let (Some(v), Some(o)) = (vb.as_mut(), origin) {
        v.origin = o;
    }
    Ok(LoadOptions { virtual_base: vb, strict })
}

fn warn_all(py: Python<'_>, source: &str, warnings: &[String]) -> PyResult<()> {
    let category = py.get_type::<PyUserWarning>();
    for w in warnings {
        PyErr::warn(py, &category, &std::ffi::CString::new(format!("{source}: {w}"))?, 1)?;
    }
    Ok(())
}

#[pymethods]
impl PyModel {
    /// Loads a URDF file.
    #[staticmethod]
    #[pyo3(signature = (path, virtual_base=None, mesh_path=Vec::new(), strict=false, virtual_base_origin=None))]
    fn from_urdf(
        py: Python<'_>,
        path: PathBuf,
        virtual_base: Option<&str>,
        mesh_path: Vec<PathBuf>,
        strict: bool,
        virtual_base_origin: Option<[f64; 3]>,
    ) -> PyResult<PyModel> {
        let options = load_options(virtual_base, virtual_base_origin, strict)?;
        let model = Model::from_urdf_file(&path, &options).map_err(errors::urdf)?;
        warn_all(py, &path.display().to_string(), model.warnings())?;
        PyModel::new(py, model, mesh_path)
    }

    /// Loads a URDF from its text.
    #[staticmethod]
    #[pyo3(signature = (text, virtual_base=None, mesh_path=Vec::new(), strict=false, virtual_base_origin=None))]
    fn from_urdf_string(
        py: Python<'_>,
        text: &str,
        virtual_base: Option<&str>,
        mesh_path: Vec<PathBuf>,
        strict: bool,
        virtual_base_origin: Option<[f64; 3]>,
    ) -> PyResult<PyModel> {
        let options = load_options(virtual_base, virtual_base_origin, strict)?;
        let model = Model::from_urdf_str(text, &options).map_err(errors::urdf)?;
        warn_all(py, "<string>", model.warnings())?;
        PyModel::new(py, model, mesh_path)
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> &str {
        self.model.name()
    }

    /// The URDF file, if the model was loaded from one.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.model.source().map(PathBuf::from)
    }

    /// The variables (URDF joint names, `joint/x` for multi-DOF joints) in configuration order.
    #[getter]
    fn variables(&self) -> Vec<&str> {
        self.model.variable_names().collect()
    }

    /// The number of variables.
    #[getter]
    fn num_variables(&self) -> usize {
        self.model.num_variables()
    }

    /// The limits, shape `(num_variables, 2)`: lower and upper (`-inf`, `inf` when unlimited).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let (lo, hi) = (self.model.lower_limits(), self.model.upper_limits());
        new_array(py, &[lo.len(), 2][..], |out| {
            for (i, (l, h)) in lo.iter().zip(hi).enumerate() {
                out[2 * i] = *l;
                out[2 * i + 1] = *h;
            }
        })
    }

    /// The links, in URDF order (the root first when it is listed first).
    #[getter]
    fn links(&self) -> Vec<&str> {
        self.model.links().iter().map(|l| l.name.as_str()).collect()
    }

    /// The joints (fixed, mimic and virtual-base joints included).
    #[getter]
    fn joints(&self) -> Vec<&str> {
        self.model.joints().iter().map(|j| j.name.as_str()).collect()
    }

    /// The root link.
    #[getter]
    fn root(&self) -> &str {
        &self.model.link(self.model.root()).name
    }

    /// What the loader tolerated, one sentence each (empty for a clean URDF).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.model.warnings().to_vec()
    }

    /// The mesh search folders given when loading.
    #[getter]
    fn mesh_path(&self) -> Vec<PathBuf> {
        self.mesh_path.clone()
    }

    /// The 64-bit fingerprint of everything kinematic, in hexadecimal (as seeds.json records it).
    #[getter]
    fn fingerprint(&self) -> String {
        format!("{:016x}", self.model.fingerprint())
    }

    /// Every variable at 0.
    fn zero_configuration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let q = self.model.zero_configuration();
        new_array(py, &[q.len()][..], |out| out.copy_from_slice(&q))
    }

    /// Every bounded variable at the middle of its range, the others at 0.
    fn mid_configuration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let q = self.model.mid_configuration();
        new_array(py, &[q.len()][..], |out| out.copy_from_slice(&q))
    }

    /// A configuration from joint values by name, the others from `base` (default 0).
    #[pyo3(signature = (named, base=None))]
    fn configuration<'py>(
        &self,
        py: Python<'py>,
        named: &Bound<'py, PyDict>,
        base: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let base = match base {
            Some(b) => read_config(&self.model, b, "base")?.as_slice().to_vec(),
            None => self.model.zero_configuration(),
        };
        let mut pairs = Vec::with_capacity(named.len());
        for (k, v) in named.iter() {
            pairs.push((k.extract::<String>()?, v.extract::<f64>()?));
        }
        let q = self
            .model
            .configuration_from_named(&base, pairs.iter().map(|(k, v)| (k.as_str(), *v)))
            .map_err(|e| errors::urdf_in("named", e))?;
        Ok(new_array(py, &[q.len()][..], |out| out.copy_from_slice(&q)))
    }

    /// The variables that move link `tip` relative to link `base`, in configuration order.
    fn variables_between(&self, base: &str, tip: &str) -> PyResult<Vec<String>> {
        let (b, t) = (self.link_id(base, "base")?, self.link_id(tip, "tip")?);
        let vars = self.model.variables_between(b, t).map_err(errors::urdf)?;
        Ok(vars.iter().map(|v| self.model.variable(*v).name.clone()).collect())
    }

    /// The pose of `link` in the root (world) frame at configuration `q`: a 4x4 matrix.
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        link: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let i = self.link_index(py, link, "link")?;
        let q = read_config(&self.model, q, "q")?;
        let pose = self.chains[i].fk(q.as_slice());
        Ok(new_array(py, [4, 4], |out| write_pose(&pose, out)))
    }

    /// The poses of `link` at every row of `Q` (shape `(n, num_variables)`): shape `(n, 4, 4)`.
    #[allow(non_snake_case)]
    fn fk_many<'py>(
        &self,
        py: Python<'py>,
        Q: &Bound<'py, PyAny>,
        link: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let i = self.link_index(py, link, "link")?;
        let (qs, n) = read_configs(&self.model, Q, "Q")?;
        let nv = self.model.num_variables();
        let chain = &self.chains[i];
        let qs = qs.values();
        Ok(new_array(py, &[n, 4, 4][..], |out| {
            for (q, o) in qs.chunks_exact(nv.max(1)).zip(out.chunks_exact_mut(16)) {
                write_pose(&chain.fk(q), o);
            }
        }))
    }

    /// The poses of every link at `q`, by link name (4x4 matrices).
    fn fk_all<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let q = read_config(&self.model, q, "q")?;
        let mut buf = self.model.fk_buffer();
        self.model.fk_all(q.as_slice(), &mut buf);
        let out = PyDict::new(py);
        for (l, pose) in self.model.links().iter().zip(buf.links()) {
            out.set_item(&l.name, new_array(py, &[4, 4][..], |o| write_pose(pose, o)))?;
        }
        Ok(out)
    }

    /// The geometric Jacobian of `tip` at `q`, shape `(6, num_variables)`: rows vx, vy, vz, wx,
    /// wy, wz of the tip's origin, one column per variable (zero for those that do not move it).
    #[pyo3(signature = (q, tip, base=None, frame=None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tip: &Bound<'py, PyAny>,
        base: Option<&Bound<'py, PyAny>>,
        frame: Option<&Bound<'py, PyString>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self::frame(frame)?;
        let t = self.link_index(py, tip, "tip")?;
        let q = read_config(&self.model, q, "q")?;
        let q = q.as_slice();
        let compiled;
        let (chain, jf) = match base {
            None => (&self.chains[t], if f == Frame::Local { JacobianFrame::Tip } else { JacobianFrame::Base }),
            Some(b) => {
                let b = self.link_index(py, b, "base")?;
                compiled = Chain::new(&self.model, self.ids[b], self.ids[t]).map_err(errors::urdf)?;
                let jf = match f {
                    Frame::Local => JacobianFrame::Tip,
                    Frame::Base => JacobianFrame::Base,
                    Frame::World => JacobianFrame::Rotation(self.chains[b].fk(q).matrix3.transpose()),
                };
                (&compiled, jf)
            }
        };
        let nv = self.model.num_variables();
        // The columns on the stack for arm-sized models (no allocation per call).
        let mut stack = [[0.0; 6]; 32];
        let mut heap = Vec::new();
        let cols = if nv <= stack.len() {
            &mut stack[..nv]
        } else {
            heap.resize(nv, [0.0; 6]);
            &mut heap[..]
        };
        chain.jacobian(q, &self.all, jf, cols);
        Ok(new_array(py, [6, nv], |out| {
            for (c, col) in cols.iter().enumerate() {
                for (r, x) in col.iter().enumerate() {
                    out[r * nv + c] = *x;
                }
            }
        }))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model('{}', {} variables, {} links{})",
            self.model.name(),
            self.model.num_variables(),
            self.model.links().len(),
            self.model.source().map(|p| format!(", {}", p.display())).unwrap_or_default()
        )
    }
}
