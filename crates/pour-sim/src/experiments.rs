//! The paper's dynamic check (its Figure 3) as a library function: a glass at 60 % fill, a first
//! pour into receiver 0, a second pour into receiver 1 at the angle a pouring model estimates
//! for the same amount from what is left, and, from the same start, the failed second pour at a
//! fixed angle (63° in the paper). The caller renders the two scenes' recorded frames.

use barkeep_pour::geometry::PourModel;
use serde::Serialize;

use crate::error::Result;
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
    /// The second angle the model estimated (degrees).
    pub estimated_angle: f64,
    /// The model's name.
    pub model: String,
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

/// Runs Figure 3 in scenes of `config` (its receivers set to 2, its fill to 60 %): the first
/// pour at `first_angle`, the second estimated by `model` (named `model_name`), the failed one
/// at `failed_angle`.
pub fn figure3(
    config: &SceneConfig,
    model: &PourModel,
    model_name: &str,
    first_angle: f64,
    failed_angle: f64,
) -> Result<Figure3Run> {
    let config = SceneConfig {
        fill: 0.6,
        receivers: 2,
        ..config.clone()
    };
    let run = |second: Option<f64>| -> Result<(Counts, Counts, f64, Scene)> {
        let mut scene = Scene::new(config.clone())?;
        scene.record_frames(Some(1.0 / 30.0));
        let first = scene.pour(first_angle)?;
        let ml = scene.ml_per_ball();
        let p1 = first.in_receivers[0] as f64 * ml;
        let left = first.in_source as f64 * ml;
        let angle = second.unwrap_or_else(|| model.angle_for(left, p1));
        scene.move_over(1)?;
        let after = scene.pour(angle)?;
        Ok((first, after, angle, scene))
    };
    let (first, second, estimated_angle, estimated) = run(None)?;
    let (_, failed_counts, _, failed) = run(Some(failed_angle))?;
    let ml = config.water_ml() / config.particles as f64;
    Ok(Figure3Run {
        figure: Figure3 {
            fill_pct: 60.0,
            particles: config.particles,
            first_angle,
            first_ml: first.in_receivers[0] as f64 * ml,
            first,
            estimated_angle,
            model: model_name.to_string(),
            second_ml: second.in_receivers[1] as f64 * ml,
            second,
            failed_angle,
            failed_ml: failed_counts.in_receivers[1] as f64 * ml,
            failed: failed_counts,
        },
        estimated,
        failed,
    })
}
