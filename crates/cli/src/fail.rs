//! How the CLI fails: one message and an exit code (2 for bad input, 1 for anything else).

use barkeep_pomdp::PomdpError;
use barkeep_pomdp_solvers::SolverError;

/// A failure to report.
#[derive(Debug)]
pub struct Fail {
    /// The exit code.
    pub code: i32,
    /// The message, printed after `barkeep: `.
    pub message: String,
}

impl Fail {
    /// The user's input is wrong (exit 2).
    pub fn input(message: impl std::fmt::Display) -> Self {
        Fail {
            code: 2,
            message: message.to_string(),
        }
    }
    /// A solver's error: bad parameters or a bad model are input (exit 2), the rest exit 1.
    pub fn solver(e: SolverError) -> Self {
        Fail::kind(e.is_bad_input(), e)
    }
    /// A pouring error, by its kind.
    pub fn pour(e: barkeep_pour::PourError) -> Self {
        Fail::kind(e.is_bad_input(), e)
    }
    /// A particle-scene error, by its kind.
    #[cfg(feature = "sim")]
    pub fn sim(e: barkeep_pour_sim::SimError) -> Self {
        Fail::kind(e.is_bad_input(), e)
    }
    /// A kernel error, by its kind.
    pub fn pomdp(e: PomdpError) -> Self {
        Fail::kind(e.is_bad_input(), e)
    }
    fn kind(bad_input: bool, e: impl std::fmt::Display) -> Self {
        if bad_input {
            Fail::input(e)
        } else {
            Fail::other(e)
        }
    }
    /// Something else went wrong (exit 1).
    pub fn other(message: impl std::fmt::Display) -> Self {
        Fail {
            code: 1,
            message: message.to_string(),
        }
    }
}

/// Errors met while reading the user's files and parameters are bad input.
pub trait InputContext<T> {
    /// Maps the error to exit code 2, unless it is a failure at run time (exit 1).
    fn input(self) -> Result<T, Fail>;
}

impl<T> InputContext<T> for Result<T, PomdpError> {
    /// Bad input, unless the error says it is a failure at run time (I/O, depletion).
    fn input(self) -> Result<T, Fail> {
        self.map_err(Fail::pomdp)
    }
}
