//! The kernel's error type: one enum, each variant with a message a user can act on.

use std::fmt;
use std::path::PathBuf;

/// One problem found in an input file, with the place it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// 1-based line.
    pub line: u32,
    /// 1-based column (in characters of the line).
    pub column: u32,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.line, self.column, self.message)
    }
}

/// Every problem found while reading one file. A file is either read whole or refused with all of
/// its diagnostics, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    /// The file's name as the caller gave it (`<input>` for in-memory text).
    pub file: String,
    /// The problems, in the order they occur in the file (never empty).
    pub diagnostics: Vec<Diagnostic>,
}

/// How many diagnostics a [`ParseError`] shows before it summarises the rest.
const SHOWN_DIAGNOSTICS: usize = 20;

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.diagnostics.iter().take(SHOWN_DIAGNOSTICS).enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}:{}", self.file, d)?;
        }
        if self.diagnostics.len() > SHOWN_DIAGNOSTICS {
            write!(
                f,
                "\n{}: … and {} more problems",
                self.file,
                self.diagnostics.len() - SHOWN_DIAGNOSTICS
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for ParseError {}

/// Errors of the POMDP kernel.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PomdpError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// An input file could not be opened or read (it does not exist, it is a symbolic-link loop,
    /// it may not be read): the user's input, unlike an output that cannot be written.
    #[error("{}: {source}", path.display())]
    Input {
        /// The file concerned.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A model or policy file does not follow its grammar; every problem is listed with its place.
    #[error("{0}")]
    Parse(ParseError),
    /// A probability row of a model does not sum to one.
    #[error("{matrix} row for action `{action}`, state `{state}` sums to {sum} instead of 1 (tolerance {tolerance})")]
    BadRow {
        /// `T` (transition, row over next states) or `O` (observation, row over observations).
        matrix: &'static str,
        /// The action's name or index.
        action: String,
        /// The (end) state's name or index.
        state: String,
        /// The row's sum.
        sum: f64,
        /// The tolerance that was applied.
        tolerance: f64,
    },
    /// A value is out of its allowed range, or sizes do not agree.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// What was being checked.
        what: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The observation has probability zero under the belief and action.
    #[error("observation `{observation}` is impossible after action `{action}` from a belief with support {support}")]
    ImpossibleObservation {
        /// The belief's support, as `state=probability` pairs (truncated when long).
        support: String,
        /// The action taken.
        action: String,
        /// The observation received.
        observation: String,
    },
    /// Every particle got zero weight and regeneration found no particle consistent with the
    /// observation.
    #[error("particle depletion: no particle is consistent with observation `{observation}` after action `{action}` ({tries} regeneration tries)")]
    ParticleDepletion {
        /// The action taken.
        action: String,
        /// The observation received.
        observation: String,
        /// How many regeneration samples were drawn.
        tries: usize,
    },
    /// A request would exceed a size limit.
    #[error("{what} is too large: {requested} exceeds the limit of {limit}")]
    TooLarge {
        /// What would be allocated.
        what: String,
        /// How much was asked for.
        requested: u128,
        /// The limit in force.
        limit: u128,
    },
}

impl PomdpError {
    /// Shorthand for [`PomdpError::Invalid`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        PomdpError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// True when the error comes from the user's input (a file, a parameter) rather than the
    /// environment or a failure at run time (an I/O error, a particle filter that depleted, an
    /// observation the simulated world produced and the belief cannot explain); the CLI maps
    /// these to exit code 2, the others to 1.
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            PomdpError::Io { .. }
                | PomdpError::ParticleDepletion { .. }
                | PomdpError::ImpossibleObservation { .. }
        )
    }
}

impl From<ParseError> for PomdpError {
    fn from(e: ParseError) -> Self {
        PomdpError::Parse(e)
    }
}

/// The kernel's result type.
pub type Result<T, E = PomdpError> = std::result::Result<T, E>;
