//! `ikseed.IkSolver`: numerical IK from a seed (`ikseed_ik::IkSolver`), one target or a batch in
//! parallel, targets as 4x4 poses, `x, y, z, qx, qy, qz, qw` or positions.

use std::sync::Arc;
use std::time::Duration;

use ikseed::ik::{IkConfig, IkReport, IkSolver, IkTip, IkWorkspace, Target};
use ikseed::kinematics::glam::DVec3;
use ikseed::kinematics::{Chain, Model, VarId, VarSubset};
use numpy::{PyArray1, PyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::arrays::{PoseKind, new_array, pose, read, shape_error};
use crate::errors;
use crate::long::{self, Scratch};
use crate::model::{PyModel, config_shape, read_config};

/// Link names: one string or a sequence of them.
pub fn names(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<String>> {
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(vec![s.to_string()]);
    }
    obj.extract::<Vec<String>>()
        .map_err(|_| PyValueError::new_err(format!("{what}: expected a link name or a list of link names")))
}

/// One tip's target from its values.
fn target(kind: PoseKind, v: &[f64], name: &str) -> PyResult<Target> {
    match kind {
        PoseKind::Position => Ok(Target::Position(DVec3::from_slice(v))),
        _ => Ok(Target::Pose(pose(kind, v, name)?)),
    }
}

/// The targets of `rows` solves of `tips` tips: an array whose trailing dimensions are one
/// target (`(4, 4)`, `(7,)` or `(3,)`) and whose leading ones are `lead` (`[]` or `[t]` for one
/// solve, `[n]` or `[n, t]` for a batch, `None` standing for any `n`). Returns them row after row.
fn read_targets(
    obj: &Bound<'_, PyAny>,
    name: &str,
    lead: &[Option<usize>],
    expected: &str,
) -> PyResult<(Vec<Target>, usize)> {
    let a = read(obj, name)?;
    let shape = a.shape();
    let fits = |k: usize| {
        shape.len() == lead.len() + k && lead.iter().zip(shape).all(|(want, got)| want.is_none_or(|w| w == *got))
    };
    let Some((kind, _)) = PoseKind::of(shape, true).filter(|(_, k)| fits(*k)) else {
        return Err(shape_error(name, expected, shape));
    };
    let rows = if lead.first() == Some(&None) { shape[0] } else { 1 };
    let per_row = if lead.len() == 2 { shape[1] } else { 1 };
    // The name of target `i` in errors: `target`, `target[i]` or `targets[row, tip]`.
    let at = |i: usize| match lead.len() {
        0 => name.to_string(),
        1 => format!("{name}[{i}]"),
        _ => format!("{name}[{}, {}]", i / per_row, i % per_row),
    };
    let targets = a
        .values()
        .chunks_exact(kind.size())
        .enumerate()
        .map(|(i, c)| target(kind, c, &at(i)))
        .collect::<PyResult<Vec<_>>>()?;
    Ok((targets, rows))
}

/// The result of one solve.
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "IkResult", frozen)]
pub struct PyIkResult {
    /// `converged`, or the budget that ran out: `iterations`, `timeout`, `stalled`.
    #[pyo3(get)]
    status: &'static str,
    /// Whether every tip reached its target within the tolerances.
    #[pyo3(get)]
    converged: bool,
    /// The configuration: the seed with the active variables replaced.
    #[pyo3(get)]
    q: Py<PyArrayDyn<f64>>,
    /// The largest position error component over the tips (m).
    #[pyo3(get)]
    position_error: f64,
    /// The largest rotation error component over the tips (rad).
    #[pyo3(get)]
    rotation_error: f64,
    /// Iterations used, over all restarts.
    #[pyo3(get)]
    iterations: u32,
    /// Random restarts used.
    #[pyo3(get)]
    restarts: u32,
    /// The solve's own wall time (s).
    #[pyo3(get)]
    elapsed: f64,
    active: Arc<[(String, usize)]>,
    values: Vec<f64>,
}

#[pymethods]
impl PyIkResult {
    /// The active joints' values, by name.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, i) in self.active.iter() {
            d.set_item(name, self.values[*i])?;
        }
        Ok(d)
    }

    fn __bool__(&self) -> bool {
        self.converged
    }

    fn __repr__(&self) -> String {
        format!(
            "IkResult(status='{}', position_error={:.3e}, rotation_error={:.3e}, iterations={})",
            self.status, self.position_error, self.rotation_error, self.iterations
        )
    }
}

/// A numerical IK solver for tips below one base link, moving a chosen set of joints.
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "IkSolver", frozen)]
pub struct PyIkSolver {
    solver: IkSolver,
    ws: Scratch<IkWorkspace>,
    model: Arc<Model>,
    base: String,
    tips: Vec<String>,
    active: Arc<[(String, usize)]>,
    mid: Vec<f64>,
}

impl PyIkSolver {
    fn lead(&self, batch: bool) -> (Vec<Option<usize>>, String) {
        let t = self.tips.len();
        match (batch, t) {
            (false, 1) => (vec![], "(4, 4), (7,) or (3,)".into()),
            (false, _) => (vec![Some(t)], format!("({t}, 4, 4), ({t}, 7) or ({t}, 3): one target per tip")),
            (true, 1) => (vec![None], "(n, 4, 4), (n, 7) or (n, 3)".into()),
            (true, _) => {
                (vec![None, Some(t)], format!("(n, {t}, 4, 4), (n, {t}, 7) or (n, {t}, 3): one target per tip"))
            }
        }
    }

    fn result(&self, py: Python<'_>, q: Vec<f64>, r: &IkReport) -> PyIkResult {
        PyIkResult {
            status: r.status.as_str(),
            converged: r.converged(),
            q: new_array(py, &[q.len()][..], |o| o.copy_from_slice(&q)).unbind(),
            position_error: r.position_error,
            rotation_error: r.rotation_error,
            iterations: r.iterations,
            restarts: r.restarts,
            elapsed: r.elapsed.as_secs_f64(),
            active: self.active.clone(),
            values: q,
        }
    }

    /// The targets of one solve: an array, or a list with one target per tip.
    fn one_target(&self, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Target>> {
        let t = self.tips.len();
        if t > 1
            && (obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>())
            && obj.len()? == t
            && obj.get_item(0)?.len().is_ok()
        {
            let (single, expected) = (vec![], "(4, 4), (7,) or (3,)");
            return (0..t)
                .map(|i| {
                    let (mut v, _) = read_targets(&obj.get_item(i)?, &format!("target[{i}]"), &single, expected)?;
                    Ok(v.remove(0))
                })
                .collect();
        }
        let (lead, expected) = self.lead(false);
        Ok(read_targets(obj, "target", &lead, &expected)?.0)
    }
}

#[pymethods]
impl PyIkSolver {
    #[new]
    #[pyo3(signature = (model, base, tips, active=None, tol=1e-5, rotation_tol=None, max_iterations=2000, restarts=true,
                        rng_seed=0, timeout=None, attempt_iterations=60, stall_iterations=4, stop_on_stall=false))]
    fn new(
        model: &PyModel,
        base: &str,
        tips: &Bound<'_, PyAny>,
        active: Option<Vec<String>>,
        tol: f64,
        rotation_tol: Option<f64>,
        max_iterations: u32,
        restarts: bool,
        rng_seed: u64,
        timeout: Option<f64>,
        attempt_iterations: u32,
        stall_iterations: u32,
        stop_on_stall: bool,
    ) -> PyResult<PyIkSolver> {
        let m = &model.model;
        let tips = names(tips, "tips")?;
        let chains = tips
            .iter()
            .map(|t| Chain::from_names(m, base, t).map_err(|e| errors::urdf_in("base/tips", e)))
            .collect::<PyResult<Vec<_>>>()?;
        let active = match &active {
            Some(names) => VarSubset::from_names(m, names).map_err(|e| errors::urdf_in("active", e))?,
            None => {
                let mut vars: Vec<VarId> = chains.iter().flat_map(|c| c.variables().iter().copied()).collect();
                vars.sort();
                vars.dedup();
                VarSubset::new(m, &vars).map_err(errors::urdf)?
            }
        };
        let timeout =
            match timeout {
                None => None,
                Some(t) => Some(Duration::try_from_secs_f64(t).ok().filter(|d| !d.is_zero()).ok_or_else(|| {
                    PyValueError::new_err(format!("timeout: {t} is not a positive number of seconds"))
                })?),
            };
        let config = IkConfig {
            position_tolerance: tol,
            rotation_tolerance: rotation_tol.unwrap_or(tol),
            max_iterations,
            timeout,
            restarts,
            attempt_iterations,
            stall_iterations,
            stop_on_stall,
            rng_seed,
            ..IkConfig::default()
        };
        let names: Arc<[(String, usize)]> =
            active.vars().iter().map(|v| (m.variable(*v).name.clone(), v.index())).collect();
        let solver =
            IkSolver::new(m, chains.into_iter().map(IkTip::new).collect(), active, config).map_err(errors::ik)?;
        Ok(PyIkSolver {
            ws: Scratch::new(solver.workspace()),
            solver,
            model: model.model.clone(),
            base: base.to_string(),
            tips,
            active: names,
            mid: m.mid_configuration(),
        })
    }

    /// The base link (targets are in its frame).
    #[getter]
    fn base(&self) -> &str {
        &self.base
    }

    /// The tip links, in target order.
    #[getter]
    fn tips(&self) -> Vec<String> {
        self.tips.clone()
    }

    /// The joints the solver moves.
    #[getter]
    fn active(&self) -> Vec<String> {
        self.active.iter().map(|(n, _)| n.clone()).collect()
    }

    /// The model's variables: the order of seeds and results.
    #[getter]
    fn variables(&self) -> Vec<&str> {
        self.model.variable_names().collect()
    }

    /// Solves from `seed` (a configuration; default: mid-range) for one target per tip.
    #[pyo3(signature = (target, seed=None))]
    fn solve(
        &self,
        py: Python<'_>,
        target: &Bound<'_, PyAny>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyIkResult> {
        let targets = self.one_target(target)?;
        let seed = match seed {
            Some(s) => Some(read_config(&self.model, s, "seed")?),
            None => None,
        };
        let seed = seed.as_ref().map_or(self.mid.as_slice(), |s| s.as_slice());
        let mut q = vec![0.0; self.model.num_variables()];
        let report = self
            .ws
            .with(|| self.solver.workspace(), |ws| self.solver.solve(seed, &targets, ws, &mut q))
            .map_err(errors::ik)?;
        Ok(self.result(py, q, &report))
    }

    /// Solves a batch in parallel with the GIL released: `targets` of shape `(n, 4, 4)`, `(n, 7)`
    /// or `(n, 3)` (one tip) or `(n, t, ...)` (t tips); `seeds` one configuration for all, or
    /// `(n, num_variables)`. Solve `i` draws its restarts from random stream `i`, so results
    /// do not depend on `threads`.
    #[pyo3(signature = (targets, seeds=None, threads=None))]
    fn solve_many<'py>(
        &self,
        py: Python<'py>,
        targets: &Bound<'py, PyAny>,
        seeds: Option<&Bound<'py, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (lead, expected) = self.lead(true);
        let (targets, n) = read_targets(targets, "targets", &lead, &expected)?;
        let nv = self.model.num_variables();
        let seeds = match seeds {
            Some(s) => Some(read(s, "seeds")?),
            None => None,
        };
        // A copy: the solves run with the GIL released.
        let (seeds, per_row): (Vec<f64>, bool) = match &seeds {
            None => (self.mid.clone(), false),
            Some(a) if a.shape() == [nv] => (a.values().to_vec(), false),
            Some(a) if a.shape() == [n, nv] => (a.values().to_vec(), true),
            Some(a) => {
                return Err(shape_error(
                    "seeds",
                    &format!("{} or (n, {nv}) with n = {n}", config_shape(nv)),
                    a.shape(),
                ));
            }
        };
        let t = self.tips.len();
        let solver = &self.solver;
        let targets = &targets;
        let rows = long::batch(
            py,
            threads,
            n,
            || solver.workspace(),
            |ws, i| {
                let seed = if per_row { &seeds[i * nv..(i + 1) * nv] } else { &seeds[..] };
                let mut q = vec![0.0; nv];
                solver.solve_stream(seed, &targets[i * t..(i + 1) * t], i as u64, ws, &mut q).map(|r| (q, r))
            },
            "targets",
            errors::IkError::new_err,
        )?;
        let out = PyDict::new(py);
        out.set_item(
            "q",
            new_array(py, &[n, nv][..], |o| {
                for (row, (q, _)) in o.chunks_exact_mut(nv.max(1)).zip(&rows) {
                    row.copy_from_slice(q);
                }
            }),
        )?;
        let reports: Vec<&IkReport> = rows.iter().map(|(_, r)| r).collect();
        out.set_item("status", reports.iter().map(|r| r.status.as_str()).collect::<Vec<_>>())?;
        out.set_item("converged", PyArray1::from_iter(py, reports.iter().map(|r| r.converged())))?;
        out.set_item("position_error", PyArray1::from_iter(py, reports.iter().map(|r| r.position_error)))?;
        out.set_item("rotation_error", PyArray1::from_iter(py, reports.iter().map(|r| r.rotation_error)))?;
        out.set_item("iterations", PyArray1::from_iter(py, reports.iter().map(|r| i64::from(r.iterations))))?;
        out.set_item("restarts", PyArray1::from_iter(py, reports.iter().map(|r| i64::from(r.restarts))))?;
        out.set_item("elapsed", PyArray1::from_iter(py, reports.iter().map(|r| r.elapsed.as_secs_f64())))?;
        Ok(out)
    }

    /// `n` random seeds, shape `(n, num_variables)`: `base` (default mid-range) with every
    /// active joint drawn as a restart draws it, seed `i` from random stream `i` of `rng_seed`.
    #[pyo3(signature = (n, rng_seed=0, base=None))]
    fn random_seeds<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        rng_seed: u64,
        base: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let base = match base {
            Some(b) => read_config(&self.model, b, "base")?.as_slice().to_vec(),
            None => self.mid.clone(),
        };
        let nv = base.len();
        let mut out = vec![0.0; n * nv];
        for (i, row) in out.chunks_exact_mut(nv.max(1)).enumerate() {
            self.solver.random_seed(&base, rng_seed, i as u64, row).map_err(errors::ik)?;
        }
        Ok(new_array(py, &[n, nv][..], |o| o.copy_from_slice(&out)))
    }

    fn __repr__(&self) -> String {
        format!("IkSolver(base='{}', tips={:?}, {} active joints)", self.base, self.tips, self.active.len())
    }
}
