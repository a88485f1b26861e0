//! The seed paper's system, as written: Definition 1 ([`pouring`]), Definitions 2–6 ([`pomdp`]),
//! Algorithms 1–4 ([`algorithms`]) and the experiment of Section 4 ([`experiment`]).

pub mod algorithms;
pub mod experiment;
pub mod pomdp;
pub mod pouring;
