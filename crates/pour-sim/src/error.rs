//! The particle scene's error type.

use std::path::PathBuf;

/// Errors of the particle scene.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter is out of range.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The parameter.
        what: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A file did not hold what was expected.
    #[error("{file}: {message}")]
    Format {
        /// The file.
        file: String,
        /// What was wrong.
        message: String,
    },
    /// A picture could not be drawn.
    #[error("drawing {file}: {message}")]
    Plot {
        /// The file.
        file: String,
        /// What went wrong.
        message: String,
    },
    /// The pouring model refused something.
    #[error(transparent)]
    Pour(#[from] barkeep_pour::PourError),
}

impl SimError {
    /// A kernel error (reading or writing a file), keeping its kind.
    pub fn from_pomdp(e: barkeep_pomdp::PomdpError) -> Self {
        SimError::Pour(barkeep_pour::PourError::Pomdp(e))
    }

    /// Shorthand for [`SimError::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        SimError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// True when the error comes from the caller's input (a parameter, a file that is not what
    /// it should be) rather than a failure at run time (I/O, drawing).
    pub fn is_bad_input(&self) -> bool {
        match self {
            SimError::Invalid { .. } | SimError::Format { .. } => true,
            SimError::Pour(p) => p.is_bad_input(),
            SimError::Io { .. } | SimError::Plot { .. } => false,
        }
    }
}

/// The particle scene's result type.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
