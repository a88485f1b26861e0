//! The commands of the `barkeep` command line, shared by its two binaries: `barkeep` and
//! `barkeep-pomdpsol` (APPL's `pomdpsol` flags on barkeep's SARSOP-class solver).
//!
//! Exit codes: 0 on success, 2 on bad input (with one clear message on stderr), 1 otherwise.
#![warn(missing_docs)]

pub mod cmd;
pub mod fail;
pub mod out;
mod progress;
mod stop;
