//! The native module of the `ikseed` Python package (`ikseed._ikseed`; `python/ikseed` re-exports
//! it): a thin layer over the ikseed crates. Every algorithm is theirs; this crate converts
//! arguments (numpy arrays, URDF names, dicts), releases the GIL for long calls and raises the
//! Rust errors as Python exceptions. The documentation is `docs/python.md` and this crate's
//! README.

mod arrays;
mod collision;
mod errors;
mod goodness;
mod ik;
mod long;
mod model;
mod reach;
mod scenario;
mod toml_value;
mod view;

use pyo3::prelude::*;

/// ikseed: seeds for numerical IK, from Python.
#[pymodule]
fn _ikseed(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<ik::PyIkSolver>()?;
    m.add_class::<ik::PyIkResult>()?;
    m.add_class::<goodness::PyGoodness>()?;
    m.add_class::<reach::PyReachMap>()?;
    m.add_class::<collision::PyCollisionChecker>()?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_function(wrap_pyfunction!(goodness::goodness, m)?)?;
    m.add_function(wrap_pyfunction!(goodness::manipulability, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::generate_seeds_json, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::evaluate_json, m)?)?;
    m.add_function(wrap_pyfunction!(view::scene, m)?)?;
    Ok(())
}
