//! The scenes of the paper's Figure 3, recorded for rendering: a first pour into receiver 0, a
//! second into receiver 1 at a chosen angle, and, from the same start, the failed second pour
//! at another angle. The experiment that chooses the angles and measures the errors is
//! [`barkeep_pour::paper::dynamic`], run in [`crate::world::SimWorld`]s.

use serde::Serialize;

use crate::error::Result;
use crate::robot::{MotionRecord, RobotConfig};
use crate::scene::{Counts, Scene, SceneConfig};

/// What Figure 3's experiment measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figure3 {
    /// The initial fill (% of the held glass).
    pub fill_pct: f64,
    /// Balls in the scene.
    pub particles: usize,
    /// The first pour's angle (degrees).
    pub first_angle: f64,
    /// The counts after the first pour.
    pub first: Counts,
    /// What receiver 0 got (mL).
    pub first_ml: f64,
    /// The second angle chosen (degrees).
    pub estimated_angle: f64,
    /// The counts after the estimated second pour.
    pub second: Counts,
    /// What receiver 1 got from it (mL).
    pub second_ml: f64,
    /// The failed second pour's angle (degrees).
    pub failed_angle: f64,
    /// The counts after it.
    pub failed: Counts,
    /// What receiver 1 got from it (mL).
    pub failed_ml: f64,
    /// With an arm: its motions in the scene of the estimated second pour.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimated_motions: Option<Vec<MotionRecord>>,
    /// With an arm: its motions in the scene of the failed second pour.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed_motions: Option<Vec<MotionRecord>>,
}

/// The experiment's result and its two scenes (frames recorded every 1/30 s).
pub struct Figure3Run {
    /// The figures.
    pub figure: Figure3,
    /// The scene of the estimated second pour.
    pub estimated: Scene,
    /// The scene of the failed second pour.
    pub failed: Scene,
}

/// Records Figure 3's two scenes of `config` (its receivers set to 2, its fill to `fill_pct`):
/// the first pour at `first_angle`, then the second at `chosen_angle` in one scene and at
/// `failed_angle` in the other; with `robot`, the arm holds the glass in both.
pub fn figure3_scenes(
    config: &SceneConfig,
    robot: Option<&RobotConfig>,
    fill_pct: f64,
    first_angle: f64,
    chosen_angle: f64,
    failed_angle: f64,
) -> Result<Figure3Run> {
    let config = SceneConfig {
        fill: fill_pct / 100.0,
        receivers: 2,
        ..config.clone()
    };
    let run = |second: f64| -> Result<(Counts, Counts, Scene)> {
        let mut scene = match robot {
            Some(r) => Scene::with_robot(config.clone(), r.clone())?,
            None => Scene::new(config.clone())?,
        };
        scene.record_frames(Some(1.0 / 30.0));
        let first = scene.pour(first_angle)?;
        scene.move_over(1)?;
        let after = scene.pour(second)?;
        Ok((first, after, scene))
    };
    let (first, second, estimated) = run(chosen_angle)?;
    let (_, failed_counts, failed) = run(failed_angle)?;
    let ml = config.water_ml() / config.particles as f64;
    let motions = |s: &Scene| s.robot().map(|r| r.records().to_vec());
    Ok(Figure3Run {
        figure: Figure3 {
            fill_pct,
            particles: config.particles,
            first_angle,
            first_ml: first.in_receivers[0] as f64 * ml,
            first,
            estimated_angle: chosen_angle,
            second_ml: second.in_receivers[1] as f64 * ml,
            second,
            failed_angle,
            failed_ml: failed_counts.in_receivers[1] as f64 * ml,
            failed: failed_counts,
            estimated_motions: motions(&estimated),
            failed_motions: motions(&failed),
        },
        estimated,
        failed,
    })
}
