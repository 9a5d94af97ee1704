//! `ikseed.GoodnessEvaluator`, `goodness()` and `manipulability()`: the paper's goodness and the
//! other measures of `ikseed_goodness`, over tips given by link name and the joints that count.

use std::sync::Arc;

use ikseed::goodness::{GoodnessEvaluator, GoodnessParams, GoodnessWorkspace, Measure};
use ikseed::kinematics::{Chain, Model, VarSubset};
use numpy::PyArrayDyn;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::new_array;
use crate::errors;
use crate::ik::names;
use crate::long::Scratch;
use crate::model::{PyModel, read_config, read_configs};

/// The measure a name stands for (the names of a scenario's `[goodness] measure`).
fn measure(name: &str, d_max: f64, w: f64, k: f64) -> PyResult<Measure> {
    Ok(match name {
        "paper" => Measure::Goodness(GoodnessParams { d_max, w }),
        "yoshikawa" => Measure::Yoshikawa,
        "inverse-condition" => Measure::InverseCondition,
        "manip1" => Measure::TracIkManip1 { k },
        "manip2" => Measure::TracIkManip2 { k },
        other => {
            return Err(PyValueError::new_err(format!(
                "measure: '{other}' is not one of {}",
                ikseed::scenario::MEASURE_NAMES.join(", ")
            )));
        }
    })
}

fn evaluator(
    model: &Model,
    tips: &Bound<'_, PyAny>,
    online: &[String],
    m: Measure,
) -> PyResult<(GoodnessEvaluator, Vec<String>)> {
    let tips = names(tips, "tips")?;
    let cols = VarSubset::from_names(model, online).map_err(|e| errors::urdf_in("online", e))?;
    let chains = tips
        .iter()
        .map(|t| {
            let id = model.link_id(t).map_err(|e| errors::urdf_in("tips", e))?;
            Ok((Chain::from_root(model, id).map_err(errors::urdf)?, cols.clone()))
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok((GoodnessEvaluator::new(model, m, chains).map_err(errors::goodness)?, tips))
}

/// A measure over one or several tips (the minimum over them), the columns of the joints given.
#[derive(Debug)]
#[pyclass(module = "ikseed", name = "GoodnessEvaluator", frozen)]
pub struct PyGoodness {
    eval: GoodnessEvaluator,
    ws: Scratch<GoodnessWorkspace>,
    model: Arc<Model>,
    tips: Vec<String>,
    online: Vec<String>,
}

impl PyGoodness {
    fn with_ws<T>(&self, f: impl FnOnce(&mut GoodnessWorkspace) -> T) -> T {
        self.ws.with(|| self.eval.workspace(), f)
    }
}

#[pymethods]
impl PyGoodness {
    #[new]
    #[pyo3(signature = (model, tips, online, measure="paper", d_max=0.25, w=1.0, k=1.0))]
    fn new(
        model: &PyModel,
        tips: &Bound<'_, PyAny>,
        online: Vec<String>,
        measure: &str,
        d_max: f64,
        w: f64,
        k: f64,
    ) -> PyResult<PyGoodness> {
        let m = self::measure(measure, d_max, w, k)?;
        let (eval, tips) = evaluator(&model.model, tips, &online, m)?;
        Ok(PyGoodness { ws: Scratch::new(eval.workspace()), eval, model: model.model.clone(), tips, online })
    }

    /// The measure's name (`paper`, `yoshikawa`, `inverse-condition`, `manip1`, `manip2`).
    #[getter]
    fn measure(&self) -> &'static str {
        self.eval.measure().name()
    }

    /// The tip links.
    #[getter]
    fn tips(&self) -> Vec<String> {
        self.tips.clone()
    }

    /// The joints whose columns count.
    #[getter]
    fn online(&self) -> Vec<String> {
        self.online.clone()
    }

    /// The minimum of the measure over the tips at `q`.
    fn evaluate(&self, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        let q = read_config(&self.model, q, "q")?;
        self.with_ws(|ws| self.eval.evaluate(q.as_slice(), ws)).map_err(errors::goodness)
    }

    /// The measure of each tip at `q`, shape `(num_tips,)`.
    fn evaluate_each<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = read_config(&self.model, q, "q")?;
        let mut out = vec![0.0; self.eval.num_tips()];
        self.with_ws(|ws| self.eval.evaluate_each(q.as_slice(), ws, &mut out)).map_err(errors::goodness)?;
        Ok(new_array(py, &[out.len()][..], |o| o.copy_from_slice(&out)))
    }

    /// [`evaluate`] of every row of `Q` (shape `(n, num_variables)`), four at a time: shape `(n,)`.
    #[allow(non_snake_case)]
    fn evaluate_many<'py>(&self, py: Python<'py>, Q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (qs, n) = read_configs(&self.model, Q, "Q")?;
        let nv = self.model.num_variables();
        let rows: Vec<&[f64]> = qs.values().chunks_exact(nv.max(1)).take(n).collect();
        let mut out = vec![0.0; n];
        self.with_ws(|ws| self.eval.evaluate_many(&rows, ws, &mut out)).map_err(errors::goodness)?;
        Ok(new_array(py, &[n][..], |o| o.copy_from_slice(&out)))
    }

    fn __repr__(&self) -> String {
        format!(
            "GoodnessEvaluator(measure='{}', tips={:?}, {} online joints)",
            self.measure(),
            self.tips,
            self.online.len()
        )
    }
}

/// The paper's goodness of `q`: the minimum over `tips` of `sqrt(det(J~ J~^T))` over the
/// `online` joints' columns.
#[pyfunction]
#[pyo3(signature = (model, q, tips, online, d_max=0.25, w=1.0))]
pub fn goodness(
    model: &PyModel,
    q: &Bound<'_, PyAny>,
    tips: &Bound<'_, PyAny>,
    online: Vec<String>,
    d_max: f64,
    w: f64,
) -> PyResult<f64> {
    let (eval, _) = evaluator(&model.model, tips, &online, Measure::Goodness(GoodnessParams { d_max, w }))?;
    let q = read_config(&model.model, q, "q")?;
    eval.evaluate(q.as_slice(), &mut eval.workspace()).map_err(errors::goodness)
}

/// Another measure of `q` (`yoshikawa`, `inverse-condition`, `manip1`, `manip2`, or `paper`
/// with its defaults): the minimum over `tips`.
#[pyfunction]
#[pyo3(signature = (model, q, tips, online, measure="yoshikawa", k=1.0))]
pub fn manipulability(
    model: &PyModel,
    q: &Bound<'_, PyAny>,
    tips: &Bound<'_, PyAny>,
    online: Vec<String>,
    measure: &str,
    k: f64,
) -> PyResult<f64> {
    let m = self::measure(measure, GoodnessParams::PAPER.d_max, GoodnessParams::PAPER.w, k)?;
    let (eval, _) = evaluator(&model.model, tips, &online, m)?;
    let q = read_config(&model.model, q, "q")?;
    eval.evaluate(q.as_slice(), &mut eval.workspace()).map_err(errors::goodness)
}
