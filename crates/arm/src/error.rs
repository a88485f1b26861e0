//! The arm's error type.

/// Errors of the arm: a robot description that is not a usable chain, a pose the arm cannot
/// reach, a motion it cannot make.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ArmError {
    /// The URDF could not be read or parsed.
    #[error("URDF {source_name}: {message}")]
    Urdf {
        /// The file, or `built-in` for the embedded PA-10.
        source_name: String,
        /// What the parser said.
        message: String,
    },
    /// The URDF parsed but does not describe a chain the arm can use.
    #[error("URDF {source_name}: {message}")]
    Chain {
        /// The file, or `built-in`.
        source_name: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter is out of range.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The parameter.
        what: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The arm cannot reach a pose.
    #[error("unreachable: {what}: {message}")]
    Unreachable {
        /// The pose (which pour, which step).
        what: String,
        /// Why: the residual, or the joint held at its limit.
        message: String,
    },
    /// A planned motion would hit something.
    #[error("collision: {what}: {message}")]
    Collision {
        /// The motion.
        what: String,
        /// What would touch what, and where.
        message: String,
    },
}

impl ArmError {
    /// Shorthand for [`ArmError::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        ArmError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`ArmError::Unreachable`].
    pub fn unreachable(what: impl Into<String>, message: impl Into<String>) -> Self {
        ArmError::Unreachable {
            what: what.into(),
            message: message.into(),
        }
    }
}

/// The arm's result type.
pub type Result<T, E = ArmError> = std::result::Result<T, E>;
