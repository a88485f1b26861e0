//! The particle scene as a [`World`] for the pouring evaluation: each pour is a real tilt of the
//! scene's held glass over the current receiver, and what each receiver holds is counted. With
//! an arm ([`SimWorld::with_robot`]) the arm makes every motion, and a planner's angle is clipped
//! to the deepest tilt the arm reaches over that receiver.

use std::sync::{Arc, Mutex};

use barkeep_pour::latent::world::World;
use barkeep_pour::PourError;
use serde::Serialize;

use crate::error::Result;
use crate::robot::{summary, MotionRecord, RobotConfig};
use crate::scene::{Scene, SceneConfig};

/// Beyond this tilt (degrees) the stream leaves the lip as a jet that overshoots the receiver.
pub const MAX_POUR_DEG: f64 = 100.0;

/// What the arms of a run of episodes did, gathered as their worlds end.
#[derive(Debug, Clone, Default)]
pub struct RobotLog {
    /// Every motion of every episode's arm (in the order the episodes ended).
    pub motions: Vec<MotionRecord>,
    /// Pours asked for.
    pub pours: usize,
    /// Pours whose angle was clipped to the arm's reach.
    pub clipped: usize,
}

/// A log shared by the worlds of a run.
pub type RobotSink = Arc<Mutex<RobotLog>>;

/// A run's arm, summed up: what `pour --sim --robot` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotSummary {
    /// Motions (pours and transfers).
    pub motions: usize,
    /// Pours asked for.
    pub pours: usize,
    /// Pours whose angle the arm's reach clipped.
    pub clipped_pours: usize,
    /// The largest tracking error at the lip (mm).
    pub tracking_error_mm_max: f64,
    /// The largest tracking error in angle (degrees).
    pub tracking_error_deg_max: f64,
    /// The least margin of any joint to its limit (degrees).
    pub joint_limit_margin_deg_min: f64,
}

impl RobotLog {
    /// The summary.
    pub fn summary(&self) -> RobotSummary {
        let (mm, deg, margin) = summary(&self.motions);
        RobotSummary {
            motions: self.motions.len(),
            pours: self.pours,
            clipped_pours: self.clipped,
            tracking_error_mm_max: mm,
            tracking_error_deg_max: deg,
            joint_limit_margin_deg_min: margin,
        }
    }
}

/// A pouring episode in the particle scene.
pub struct SimWorld {
    scene: Scene,
    current: usize,
    contents: Vec<f64>,
    v0: f64,
    /// The deepest tilt the arm reaches over each receiver, found when first needed.
    reach: Vec<Option<f64>>,
    sink: Option<RobotSink>,
    pours: usize,
    clipped: usize,
}

impl SimWorld {
    /// A scene whose held glass holds `v0` mL (`config.fill` is set from it).
    pub fn new(config: SceneConfig, v0: f64) -> Result<Self> {
        Self::build(config, v0, None, None)
    }

    /// [`SimWorld::new`] with the glass in an arm's hand; its motions are added to `sink`, if
    /// given, when the world ends.
    pub fn with_robot(
        config: SceneConfig,
        v0: f64,
        robot: RobotConfig,
        sink: Option<RobotSink>,
    ) -> Result<Self> {
        Self::build(config, v0, Some(robot), sink)
    }

    fn build(
        config: SceneConfig,
        v0: f64,
        robot: Option<RobotConfig>,
        sink: Option<RobotSink>,
    ) -> Result<Self> {
        let fill = v0 / config.source.volume();
        let config = SceneConfig { fill, ..config };
        let scene = match robot {
            Some(r) => Scene::with_robot(config, r)?,
            None => Scene::new(config)?,
        };
        let k = scene.config().receivers;
        Ok(SimWorld {
            v0: scene.config().water_ml(),
            scene,
            current: 0,
            contents: vec![0.0; k],
            reach: vec![None; k],
            sink,
            pours: 0,
            clipped: 0,
        })
    }

    /// [`SimWorld::with_robot`] (or, without an arm, [`SimWorld::new`]) as a boxed [`World`].
    pub fn boxed_with(
        config: SceneConfig,
        v0: f64,
        robot: Option<RobotConfig>,
        sink: Option<RobotSink>,
    ) -> barkeep_pour::Result<Box<dyn World>> {
        Self::build(config, v0, robot, sink)
            .map(|w| Box::new(w) as Box<dyn World>)
            .map_err(to_pour)
    }

    /// [`SimWorld::new`] as the boxed [`World`] a pouring evaluation or experiment takes, its
    /// error as a pouring error.
    pub fn boxed(config: SceneConfig, v0: f64) -> barkeep_pour::Result<Box<dyn World>> {
        Self::boxed_with(config, v0, None, None)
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
        // beyond 100° the stream leaves the lip as a jet that overshoots the receiver; with an
        // arm, no deeper than it reaches here
        let mut most = MAX_POUR_DEG;
        if let Some(robot) = self.scene.robot() {
            let reach = *self.reach[receiver].get_or_insert_with(|| {
                let offset = self.scene.glass_state().0;
                robot.reach_limit(self.scene.config(), offset, MAX_POUR_DEG)
            });
            self.pours += 1;
            if angle_deg > reach {
                self.clipped += 1;
            }
            most = reach;
        }
        let counts = self
            .scene
            .pour(angle_deg.clamp(0.0, most))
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

impl Drop for SimWorld {
    fn drop(&mut self) {
        if let (Some(sink), Some(robot)) = (&self.sink, self.scene.robot()) {
            // a poisoned log (a panic elsewhere) is still the log
            let mut log = sink.lock().unwrap_or_else(|p| p.into_inner());
            log.motions.extend_from_slice(robot.records());
            log.pours += self.pours;
            log.clipped += self.clipped;
        }
    }
}
