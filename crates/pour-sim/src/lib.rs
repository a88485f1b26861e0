//! # barkeep-pour-sim
//!
//! The particle pouring scene on rapier3d ([`scene`]): a held glass tilting about its lip, K
//! receivers, water as frictionless balls. It counts what was poured, renders frames and GIFs in
//! software ([`render`]), calibrates the pouring model ([`calibrate`]), runs the paper's Figure 3 ([`experiments`]) and is a
//! [`World`](barkeep_pour::latent::world::World) for the pouring evaluation ([`world`]).
#![warn(missing_docs)]

pub mod calibrate;
pub mod error;
pub mod experiments;
pub mod render;
pub mod robot;
pub mod scene;
pub mod world;

pub use error::{Result, SimError};
