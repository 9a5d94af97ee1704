//! Python values as TOML: a dict of a scenario's (or an environment's) fields becomes the TOML
//! text its Rust reader parses, so that every check of the file applies unchanged.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// `obj` as a TOML value; `at` names it in errors (`step[0].target[1].xyz`).
fn value(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| PyTypeError::new_err(format!("{at}: the integer {obj} does not fit 64 bits")));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return table(d, at).map(toml::Value::Table);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj
            .try_iter()?
            .enumerate()
            .map(|(i, x)| value(&x?, &format!("{at}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    // numpy scalars and arrays, paths.
    if let Ok(i) = obj.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    if obj.hasattr("tolist")? {
        return value(&obj.call_method0("tolist")?, at);
    }
    if obj.hasattr("__fspath__")? {
        return value(&obj.call_method0("__fspath__")?, at);
    }
    Err(PyTypeError::new_err(format!(
        "{at}: a {} cannot be a TOML value (use str, bool, int, float, list or dict)",
        obj.get_type().name()?
    )))
}

/// A dict as a TOML table (keys are strings; a value of None leaves the key out).
fn table(d: &Bound<'_, PyDict>, at: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String =
            k.extract().map_err(|_| PyTypeError::new_err(format!("{at}: the key {k} is not a string")))?;
        if v.is_none() {
            continue;
        }
        let at = if at.is_empty() { key.clone() } else { format!("{at}.{key}") };
        t.insert(key, value(&v, &at)?);
    }
    Ok(t)
}

/// The TOML text of a dict (`what` names it in errors when a key is not at a place).
pub fn to_toml_document(d: &Bound<'_, PyDict>, what: &str) -> PyResult<String> {
    let t = table(d, "").map_err(|e| PyTypeError::new_err(format!("{what}: {}", e.value(d.py()))))?;
    toml::to_string(&t).map_err(|e| PyTypeError::new_err(format!("{what}: cannot be written as TOML: {e}")))
}
