//! The pouring crate's error type.

use std::path::PathBuf;

use barkeep_pomdp::PomdpError;

/// Errors of the pouring domain.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PourError {
    /// A parameter is out of range.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The parameter.
        what: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The POMDP kernel refused something.
    #[error(transparent)]
    Pomdp(#[from] PomdpError),
    /// A planner's solver or search failed (or refused its parameters).
    #[error(transparent)]
    Solver(#[from] barkeep_pomdp_solvers::SolverError),
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A scenario file is malformed or holds a value out of range.
    #[error("{file}:{line}:{column}: {message}")]
    Scenario {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A figure could not be drawn.
    #[error("drawing {file}: {message}")]
    Plot {
        /// The figure's file.
        file: String,
        /// What went wrong.
        message: String,
    },
}

impl PourError {
    /// Shorthand for [`PourError::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        PourError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// True when the error comes from the caller's input (a parameter, a scenario or calibration
    /// file) rather than a failure at run time (I/O, a planner's search, a figure).
    pub fn is_bad_input(&self) -> bool {
        match self {
            PourError::Invalid { .. } | PourError::Scenario { .. } => true,
            PourError::Pomdp(p) => p.is_bad_input(),
            PourError::Solver(s) => s.is_bad_input(),
            PourError::Io { .. } | PourError::Plot { .. } => false,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = PourError> = std::result::Result<T, E>;
