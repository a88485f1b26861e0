//! The seed paper's system, as written: Definition 1 ([`pouring`]), Definitions 2–6 ([`pomdp`]),
//! Algorithms 1–4 ([`algorithms`]), the numerical experiment of Section 4 ([`experiment`]) and
//! its dynamic simulation ([`dynamic`]).

pub mod algorithms;
pub mod dynamic;
pub mod experiment;
pub mod pomdp;
pub mod pouring;
