//! The solvers' error type.

use barkeep_pomdp::PomdpError;

/// Errors of the solvers.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SolverError {
    /// A parameter is out of range.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The parameter.
        what: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The kernel refused something (a model the bounds cannot handle, …).
    #[error(transparent)]
    Pomdp(#[from] PomdpError),
    /// The bounds crossed: a lower bound above the upper one beyond rounding is a defect of the
    /// solver (or of the model's numbers), never a result.
    #[error("the bounds crossed at the initial belief: lower {lower} > upper {upper} (tolerance {tolerance}); this is a defect, please report it with the model")]
    BoundsCrossed {
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
        /// The tolerance allowed.
        tolerance: f64,
    },
}

impl SolverError {
    /// Shorthand for [`SolverError::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        SolverError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// True when the error comes from the caller's input (a parameter, a model) rather than a
    /// failure at run time (particle depletion, crossed bounds, I/O).
    pub fn is_bad_input(&self) -> bool {
        match self {
            SolverError::Invalid { .. } => true,
            SolverError::Pomdp(p) => p.is_bad_input(),
            SolverError::BoundsCrossed { .. } => false,
        }
    }
}

/// The solvers' result type.
pub type Result<T, E = SolverError> = std::result::Result<T, E>;
