//! The errors of building and evaluating goodness measures, each naming the parameter, tip or
//! variable at fault.

/// Everything that can go wrong when a goodness measure is built or evaluated.
///
/// An unreachable, singular or out-of-limit configuration is not an error: its measure is `0`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GoodnessError {
    /// A parameter of a measure is not a positive finite number.
    #[error("the goodness parameter '{name}' must be a positive finite number, got {value}")]
    InvalidParameter {
        /// The parameter: `d_max`, `w` or `k`.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// An evaluator was built without any tip.
    #[error("a goodness evaluator needs at least one tip (a chain and its variables)")]
    NoTips,
    /// A tip's variable subset is empty.
    #[error("tip {tip} ('{link}'): the variable subset is empty; name at least one joint")]
    EmptySubset {
        /// The index of the tip in the evaluator.
        tip: usize,
        /// The tip link's name.
        link: String,
    },
    /// A chain or a variable subset was made for another model.
    #[error("tip {tip} ('{link}'): the {what} was made for a model with {got} variables, not this one with {expected}")]
    ModelMismatch {
        /// The index of the tip in the evaluator.
        tip: usize,
        /// The tip link's name.
        link: String,
        /// "chain" or "variable subset".
        what: &'static str,
        /// The model's number of variables.
        expected: usize,
        /// The number the chain or subset was made for.
        got: usize,
    },
    /// A slice has the wrong number of entries.
    #[error("{what}: expected {expected} values, got {got}")]
    WrongLength {
        /// Which slice: "configuration", "lower limits", ...
        what: &'static str,
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A configuration holds a NaN or an infinity.
    #[error("the configuration's value for '{variable}' is not finite ({value})")]
    NonFinite {
        /// The variable's name (the URDF joint name).
        variable: String,
        /// The value.
        value: f64,
    },
}
