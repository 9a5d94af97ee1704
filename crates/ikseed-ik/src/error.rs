//! The errors of building an IK solver and of calling it with bad input, each naming the tip,
//! link, variable or field at fault.

use ikseed_kinematics::ModelError;

/// Everything that can go wrong when an IK solver is built or called.
///
/// An unreachable target is **not** an error: the solve returns an
/// [`IkReport`](crate::IkReport) whose status says it did not converge, with the remaining
/// errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// A link or joint name is unknown, or a tip is not below its base link.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The solver was given no tips.
    #[error("an IK solver needs at least one tip")]
    NoTips,
    /// The set of active variables is empty.
    #[error("no active variables: name at least one joint the solver may move")]
    NoActiveVariables,
    /// None of the active variables moves a tip.
    #[error("tip {tip} ('{link}'): none of the active variables moves it")]
    TipNotMoved {
        /// The index of the tip.
        tip: usize,
        /// The tip link.
        link: String,
    },
    /// A chain or the active subset was made for another model.
    #[error("the {what} was made for a model with {got} variables, not this one with {expected}")]
    ModelMismatch {
        /// "chain of tip N" or "active variable subset".
        what: String,
        /// The model's number of variables.
        expected: usize,
        /// The number the chain or subset was made for.
        got: usize,
    },
    /// A configuration field is out of its range.
    #[error("IK configuration: '{field}' must be {expected}, got {value}")]
    InvalidConfig {
        /// The field of [`IkConfig`](crate::IkConfig).
        field: &'static str,
        /// What it must be.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// A tip's weight is not a positive finite number.
    #[error("tip {tip} ('{link}'): the {which} weight must be a positive finite number, got {value}")]
    InvalidWeight {
        /// The index of the tip.
        tip: usize,
        /// The tip link.
        link: String,
        /// "position" or "rotation".
        which: &'static str,
        /// The value given.
        value: f64,
    },
    /// A slice has the wrong number of entries.
    #[error("{what}: expected {expected}, got {got}")]
    WrongLength {
        /// Which input: "seed (one value per variable)", "targets (one per tip)", ...
        what: &'static str,
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// The seed holds a NaN or an infinity.
    #[error("the seed's value for '{variable}' is not finite ({value})")]
    NonFiniteSeed {
        /// The variable (URDF joint name).
        variable: String,
        /// The value.
        value: f64,
    },
    /// A target pose holds a NaN or an infinity, or a rotation that is not a rotation.
    #[error("the target of tip {tip} ('{link}') is not a finite pose with a proper rotation")]
    InvalidTarget {
        /// The index of the tip.
        tip: usize,
        /// The tip link.
        link: String,
    },
}
