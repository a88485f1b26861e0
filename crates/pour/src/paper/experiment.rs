//! Section 4 of the paper: first pours swept over the tilt angle, the second angle estimated for
//! each by Algorithms 1–4 and refined as a real number.

use barkeep_pomdp::rng::rng_for;
use rayon::prelude::*;
use serde::Serialize;

use super::algorithms::{
    backup, belief_sampling, find_action, golden_max, q_value, value_iteration, SamplingConfig,
};
use super::pomdp::{PaperPomdp, PaperPomdpConfig};
use super::pouring::{category_for_level, PouringFunction};
use crate::error::{PourError, Result};

/// Which pouring function the second pour follows (the paper does not say).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum SecondPourCategory {
    /// The category of the initial level, as Figure 2 fits each level's data to its own curve.
    /// The default.
    InitialLevel,
    /// The category of the level left after the first pour.
    CurrentLevel,
}

/// The experiment's parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExperimentConfig {
    /// Initial levels, one per category (the paper: 70, 45, 30 %).
    pub levels: Vec<f64>,
    /// Step of the first-pour sweep, in degrees.
    pub sweep_step_deg: f64,
    /// Offset of the sweep, so that first pours fall between the solver's grid angles.
    pub sweep_offset_deg: f64,
    /// First pours smaller than this (%) are left out: they are below the model's resolution.
    pub min_pour_pct: f64,
    /// The POMDP.
    pub pomdp: PaperPomdpConfig,
    /// Algorithm 1.
    pub sampling: SamplingConfig,
    /// Pours that follow the second one (Algorithm 3's stages). The paper's experiment has two
    /// receivers, so nothing follows: 0.
    pub stages_after: usize,
    /// Which function the second pour follows.
    pub second_pour: SecondPourCategory,
    /// The seed (trial `i` of level `j` uses stream `(j, i)`).
    pub seed: u64,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            levels: vec![70.0, 45.0, 30.0],
            sweep_step_deg: 0.5,
            sweep_offset_deg: 0.25,
            min_pour_pct: 1.0,
            pomdp: PaperPomdpConfig::default(),
            sampling: SamplingConfig::default(),
            stages_after: 0,
            second_pour: SecondPourCategory::InitialLevel,
            seed: 1,
        }
    }
}

/// One first pour and the second pour chosen for it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trial {
    /// The initial level (%).
    pub level: f64,
    /// The first pour's angle (degrees).
    pub first_angle: f64,
    /// What the first pour poured (%).
    pub first_poured: f64,
    /// Algorithm 4's angle on the action grid.
    pub grid_angle: f64,
    /// What the grid angle pours (%).
    pub grid_poured: f64,
    /// The refined, continuous angle.
    pub angle: f64,
    /// What the refined angle pours (%).
    pub poured: f64,
    /// Beliefs Algorithm 1 kept.
    pub beliefs: usize,
}

impl Trial {
    /// `|second − first| / first` in percent, refined.
    pub fn error_pct(&self) -> f64 {
        100.0 * (self.poured - self.first_poured).abs() / self.first_poured
    }
    /// The same for the grid angle.
    pub fn grid_error_pct(&self) -> f64 {
        100.0 * (self.grid_poured - self.first_poured).abs() / self.first_poured
    }
}

/// The first-pour angles for a level: `offset + k · step` in (0, 90) whose pour is at least
/// `min_pour_pct` and at most half the level (so that a second, equal pour is possible).
pub fn sweep_angles(level: f64, cfg: &ExperimentConfig) -> Result<Vec<f64>> {
    if cfg.sweep_step_deg.is_nan() || cfg.sweep_step_deg <= 0.0 {
        return Err(PourError::invalid("sweep step", "must be positive"));
    }
    let f = category_for_level(level)?;
    let mut out = Vec::new();
    let mut x = cfg.sweep_offset_deg.rem_euclid(cfg.sweep_step_deg);
    while x < 90.0 {
        let p = f.poured(x);
        if x > 0.0 && p >= cfg.min_pour_pct && p <= level / 2.0 {
            out.push(x);
        }
        x += cfg.sweep_step_deg;
    }
    Ok(out)
}

fn second_function(level: f64, poured: f64, cfg: &ExperimentConfig) -> Result<PouringFunction> {
    match cfg.second_pour {
        SecondPourCategory::InitialLevel => category_for_level(level),
        SecondPourCategory::CurrentLevel => category_for_level(level - poured),
    }
}

/// Decides the second pour after a first pour at `first_angle` from `level`: Algorithm 1 samples
/// beliefs, Algorithm 3 iterates values over them, Algorithm 4 picks a grid angle, and a
/// golden-section search over the real angle around it maximises the same value.
pub fn decide_second_pour(
    level: f64,
    first_angle: f64,
    cfg: &ExperimentConfig,
    stream: u64,
) -> Result<Trial> {
    let first = category_for_level(level)?;
    let p1 = first.poured(first_angle);
    let second = second_function(level, p1, cfg)?;
    let paper = PaperPomdp::new(cfg.pomdp, second, p1)?;
    let model = paper.to_tabular()?;
    let b = paper.belief_after(p1);
    let centre = second.angle_for(p1).unwrap_or(first_angle).clamp(0.0, 90.0);
    let mut rng = rng_for(cfg.seed, stream);
    let beliefs = belief_sampling(&model, &paper, &b, centre, &cfg.sampling, &mut rng)?;
    let vf = value_iteration(&model, &beliefs, cfg.stages_after)?;
    let values: Vec<Vec<f64>> = (0..model.n_actions())
        .map(|a| backup(&model, &b, a, &vf.alphas))
        .collect();
    let a = find_action(&b, &values);
    let grid_angle = paper.angles()[a];
    let step = cfg.pomdp.action_step_deg;
    let q = |x: f64| q_value(&paper, &vf, &b, x);
    let refined = golden_max(
        (grid_angle - step).max(0.0),
        (grid_angle + step).min(90.0),
        1e-10,
        q,
    );
    let angle = if q(refined) >= q(grid_angle) {
        refined
    } else {
        grid_angle
    };
    Ok(Trial {
        level,
        first_angle,
        first_poured: p1,
        grid_angle,
        grid_poured: second.poured(grid_angle),
        angle,
        poured: second.poured(angle),
        beliefs: beliefs.len(),
    })
}

/// Runs the sweep for one level (`index` numbers the level for the seeds), in parallel; the
/// results do not depend on the thread count.
pub fn run_level(
    level: f64,
    index: usize,
    cfg: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Trial>> {
    let angles = sweep_angles(level, cfg)?;
    angles
        .par_iter()
        .enumerate()
        .map(|(i, &x)| {
            let t = decide_second_pour(level, x, cfg, ((index as u64) << 32) | i as u64);
            progress();
            t
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_respects_the_half_level() {
        let cfg = ExperimentConfig::default();
        let a = sweep_angles(70.0, &cfg).unwrap();
        let f = category_for_level(70.0).unwrap();
        assert!(a.iter().all(|&x| f.poured(x) <= 35.0 && f.poured(x) >= 1.0));
        assert!(a.len() > 40, "{}", a.len());
        assert_eq!(a[0], 0.25);
    }

    #[test]
    fn second_pour_matches_the_first() {
        let cfg = ExperimentConfig::default();
        let t = decide_second_pour(45.0, 66.25, &cfg, 0).unwrap();
        assert!(t.error_pct() < 0.1, "{t:?}");
        assert!(t.grid_error_pct() > t.error_pct(), "{t:?}");
        assert!((t.angle - 66.25).abs() < 0.01, "{t:?}");
    }

    #[test]
    fn the_current_level_reading_changes_the_function() {
        let cfg = ExperimentConfig {
            second_pour: SecondPourCategory::CurrentLevel,
            ..ExperimentConfig::default()
        };
        // 70 % pours with f; what is left (< 70 %) pours with g: a much steeper tilt is needed
        let t = decide_second_pour(70.0, 30.5, &cfg, 0).unwrap();
        assert!(t.angle > 40.0, "{t:?}");
    }
}
