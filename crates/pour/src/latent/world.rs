//! The world a pouring episode runs in. [`World`] is what the evaluation loop needs (tilt to θ
//! into a receiver, see what is where); [`GeometricWorld`] implements it with the glass geometry
//! and pour noise, and the particle scene of `barkeep-pour-sim` implements it with rapier3d, so one
//! loop ([`super::eval`]) runs against either.

use barkeep_pomdp::rng::SimRng;

use super::LatentPour;
use crate::error::Result;

/// A world holding the truth of one episode.
pub trait World {
    /// The volume the held glass started with (mL), hidden from planners.
    fn initial_volume(&self) -> f64;
    /// Tilts the held glass from upright to `angle_deg`, holds, returns upright, pouring into
    /// `receiver`; returns the volume that reached it (mL).
    fn pour(&mut self, receiver: usize, angle_deg: f64) -> Result<f64>;
    /// What each receiver holds now (mL).
    fn contents(&self) -> &[f64];
    /// What the held glass holds now (mL).
    fn remaining(&self) -> f64;
}

/// The geometric world: the scenario's pouring model with its pour noise.
pub struct GeometricWorld<'m> {
    model: &'m LatentPour,
    v0: f64,
    volume: f64,
    contents: Vec<f64>,
    rng: SimRng,
}

impl<'m> GeometricWorld<'m> {
    /// A world whose held glass holds `v0` mL, with noise drawn from `rng`.
    pub fn new(model: &'m LatentPour, v0: f64, rng: SimRng) -> Self {
        GeometricWorld {
            model,
            v0,
            volume: v0,
            contents: vec![0.0; model.scenario().glasses],
            rng,
        }
    }
}

impl World for GeometricWorld<'_> {
    fn initial_volume(&self) -> f64 {
        self.v0
    }

    fn pour(&mut self, receiver: usize, angle_deg: f64) -> Result<f64> {
        let poured = self.model.noisy_pour(self.volume, angle_deg, &mut self.rng);
        self.volume -= poured;
        let cap = self.model.scenario().receiver.volume();
        let c = &mut self.contents[receiver];
        *c = (*c + poured).min(cap);
        Ok(poured)
    }

    fn contents(&self) -> &[f64] {
        &self.contents
    }

    fn remaining(&self) -> f64 {
        self.volume
    }
}
