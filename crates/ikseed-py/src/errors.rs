//! The Python exceptions: `ikseed.Error` and one subclass per layer, each raised with the Rust
//! error's message (which names the file, field, joint or link at fault).

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

use ikseed::SeedError as RustSeedError;

create_exception!(ikseed, Error, PyException, "The base class of every error ikseed raises.");
create_exception!(
    ikseed,
    UrdfError,
    Error,
    "A robot model that cannot be loaded, or a link or joint name it does not have."
);
create_exception!(ikseed, ScenarioError, Error, "A scenario that cannot be read, or that does not fit its robot.");
create_exception!(ikseed, ArmError, Error, "An arms file that cannot be read, or an arm that does not fit the robot.");
create_exception!(ikseed, MapError, Error, "A reachability map that cannot be built, opened or read.");
create_exception!(
    ikseed,
    CollisionError,
    Error,
    "Collision geometry, an SRDF or an environment that cannot be loaded."
);
create_exception!(
    ikseed,
    IkError,
    Error,
    "An IK solver built or called with bad input (an unreachable target is a result, not an error)."
);
create_exception!(ikseed, GoodnessError, Error, "A goodness measure built or evaluated with bad input.");
create_exception!(
    ikseed,
    SeedError,
    Error,
    "The seed generator or the evaluation refused its input (a seeds document, a GA setting)."
);

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("UrdfError", py.get_type::<UrdfError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("ArmError", py.get_type::<ArmError>())?;
    m.add("MapError", py.get_type::<MapError>())?;
    m.add("CollisionError", py.get_type::<CollisionError>())?;
    m.add("IkError", py.get_type::<IkError>())?;
    m.add("GoodnessError", py.get_type::<GoodnessError>())?;
    m.add("SeedError", py.get_type::<SeedError>())?;
    Ok(())
}

/// A model error.
pub fn urdf(e: ikseed::kinematics::ModelError) -> PyErr {
    UrdfError::new_err(e.to_string())
}

/// An IK error.
pub fn ik(e: ikseed::ik::IkError) -> PyErr {
    IkError::new_err(e.to_string())
}

/// A goodness error.
pub fn goodness(e: ikseed::goodness::GoodnessError) -> PyErr {
    GoodnessError::new_err(e.to_string())
}

/// A collision error.
pub fn collision(e: ikseed::collision::CollisionError) -> PyErr {
    CollisionError::new_err(e.to_string())
}

/// An arms-file error.
pub fn arm(e: ikseed::reach::ArmError) -> PyErr {
    ArmError::new_err(e.to_string())
}

/// A map error (reading).
pub fn map(e: ikseed::reach::MapError) -> PyErr {
    MapError::new_err(e.to_string())
}

/// A scene that cannot be drawn (raised as `SeedError`: it comes from the seeds drawn).
pub fn viz(e: ikseed::viz::VizError) -> PyErr {
    SeedError::new_err(e.to_string())
}

/// A map error (building).
pub fn build(e: ikseed::reach::BuildError) -> PyErr {
    MapError::new_err(e.to_string())
}

/// A scenario error.
pub fn scenario(e: ikseed::ScenarioError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// Where a [`RustSeedError::Invalid`] came from: a scenario that does not fit its robot (setting up
/// the generator or the evaluation), or a seeds document.
#[derive(Clone, Copy, Debug)]
pub enum Invalid {
    /// Raise `ScenarioError`.
    Scenario,
    /// Raise `SeedError`.
    Seeds,
}

/// A seed-generator error, raised as the exception of the layer it came from.
pub fn seed(e: RustSeedError, invalid: Invalid) -> PyErr {
    let message = e.to_string();
    match e {
        RustSeedError::Scenario(_) => ScenarioError::new_err(message),
        RustSeedError::Model(_) => UrdfError::new_err(message),
        RustSeedError::Arm(_) => ArmError::new_err(message),
        RustSeedError::Map(_) | RustSeedError::Build(_) => MapError::new_err(message),
        RustSeedError::Collision(_) => CollisionError::new_err(message),
        RustSeedError::Goodness(_) => GoodnessError::new_err(message),
        RustSeedError::Invalid { .. } if matches!(invalid, Invalid::Scenario) => ScenarioError::new_err(message),
        _ => SeedError::new_err(message),
    }
}

/// A model error about an argument, named first (`link: unknown link 'x'`).
pub fn urdf_in(arg: &str, e: ikseed::kinematics::ModelError) -> PyErr {
    UrdfError::new_err(format!("{arg}: {e}"))
}
