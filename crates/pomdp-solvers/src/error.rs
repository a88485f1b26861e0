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
}

impl SolverError {
    /// Shorthand for [`SolverError::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        SolverError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}

/// The solvers' result type.
pub type Result<T, E = SolverError> = std::result::Result<T, E>;
