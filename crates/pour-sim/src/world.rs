//! The particle scene as a [`World`] for the pouring evaluation: each pour is a real tilt of the
//! scene's held glass over the current receiver, and what each receiver holds is counted.

use barkeep_pour::latent::world::World;
use barkeep_pour::PourError;

use crate::error::Result;
use crate::scene::{Scene, SceneConfig};

/// A pouring episode in the particle scene.
pub struct SimWorld {
    scene: Scene,
    current: usize,
    contents: Vec<f64>,
    v0: f64,
}

impl SimWorld {
    /// A scene whose held glass holds `v0` mL (`config.fill` is set from it).
    pub fn new(config: SceneConfig, v0: f64) -> Result<Self> {
        let fill = v0 / config.source.volume();
        let scene = Scene::new(SceneConfig { fill, ..config })?;
        let k = scene.config().receivers;
        Ok(SimWorld {
            v0: scene.config().water_ml(),
            scene,
            current: 0,
            contents: vec![0.0; k],
        })
    }

    /// [`SimWorld::new`] as the boxed [`World`] a pouring evaluation or experiment takes, its
    /// error as a pouring error.
    pub fn boxed(config: SceneConfig, v0: f64) -> barkeep_pour::Result<Box<dyn World>> {
        SimWorld::new(config, v0)
            .map(|w| Box::new(w) as Box<dyn World>)
            .map_err(to_pour)
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
}

fn to_pour(e: crate::SimError) -> PourError {
    PourError::invalid("particle scene", e.to_string())
}

impl World for SimWorld {
    fn initial_volume(&self) -> f64 {
        self.v0
    }

    fn pour(&mut self, receiver: usize, angle_deg: f64) -> barkeep_pour::Result<f64> {
        if receiver != self.current {
            self.scene.move_over(receiver).map_err(to_pour)?;
            self.current = receiver;
        }
        let before = self.contents[receiver];
        let counts = self
            .scene
            // beyond 100° the stream leaves the lip as a jet that overshoots the receiver
            .pour(angle_deg.clamp(0.0, 100.0))
            .map_err(to_pour)?;
        let ml = self.scene.ml_per_ball();
        for (c, &n) in self.contents.iter_mut().zip(&counts.in_receivers) {
            *c = n as f64 * ml;
        }
        Ok(self.contents[receiver] - before)
    }

    fn contents(&self) -> &[f64] {
        &self.contents
    }

    fn remaining(&self) -> f64 {
        self.scene.counts().in_source as f64 * self.scene.ml_per_ball()
    }
}
