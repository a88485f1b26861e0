//! The physics of a pouring episode. [`World`] is what an episode's truth ([`super::env::PourEnv`])
//! needs: tilt to a reached angle over a receiver, count what is where. [`GeometricWorld`]
//! implements it with the scenario's pouring model; the particle scene of `barkeep-pour-sim`
//! implements it with rapier3d, so one episode loop runs against either. The actuator, encoder and
//! sensor noise are the environment's, not the world's.

use super::LatentPour;
use crate::error::Result;

/// The physical truth of one episode.
pub trait World {
    /// The volume the held glass started with (mL), hidden from planners.
    fn initial_volume(&self) -> f64;
    /// Tilts the held glass from upright to the reached angle `angle_deg`, holds, returns
    /// upright, pouring into `receiver`; returns the volume that reached it (mL).
    fn pour(&mut self, receiver: usize, angle_deg: f64) -> Result<f64>;
    /// What each receiver holds now (mL).
    fn contents(&self) -> &[f64];
    /// What the held glass holds now (mL).
    fn remaining(&self) -> f64;
}

impl<W: World + ?Sized> World for Box<W> {
    fn initial_volume(&self) -> f64 {
        (**self).initial_volume()
    }
    fn pour(&mut self, receiver: usize, angle_deg: f64) -> Result<f64> {
        (**self).pour(receiver, angle_deg)
    }
    fn contents(&self) -> &[f64] {
        (**self).contents()
    }
    fn remaining(&self) -> f64 {
        (**self).remaining()
    }
}

/// The geometric world: the scenario's pouring model, exact at the reached angle.
pub struct GeometricWorld<'m> {
    model: &'m LatentPour,
    v0: f64,
    volume: f64,
    contents: Vec<f64>,
}

impl<'m> GeometricWorld<'m> {
    /// A world whose held glass holds `v0` mL.
    pub fn new(model: &'m LatentPour, v0: f64) -> Self {
        GeometricWorld {
            model,
            v0,
            volume: v0,
            contents: vec![0.0; model.scenario().glasses],
        }
    }
}

impl World for GeometricWorld<'_> {
    fn initial_volume(&self) -> f64 {
        self.v0
    }

    fn pour(&mut self, receiver: usize, angle_deg: f64) -> Result<f64> {
        let poured = self
            .model
            .scenario()
            .model
            .poured(self.volume, angle_deg)
            .min(self.volume)
            .max(0.0);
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
