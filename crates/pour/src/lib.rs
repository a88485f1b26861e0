//! # barkeep-pour
//!
//! The pouring domain: the seed paper's pouring model, POMDP and Algorithms 1–4 ([`paper`]),
//! its experiment and Table 1 ([`reproduce`]), curve fitting ([`fit`]) and figures (`figures`, with the
//! feature `plots`).
#![warn(missing_docs)]

pub mod calibration;
pub mod error;
#[cfg(feature = "plots")]
pub mod figures;
pub mod fit;
pub mod geometry;
pub mod latent;
pub mod paper;
pub mod reproduce;
pub mod scenario;

pub use error::{PourError, Result};
