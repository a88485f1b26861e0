//! A pouring model calibrated from the particle scene (`barkeep calibrate` writes it as JSON):
//! the [`Overshoot`] correction of the glass geometry, how well it and the alternatives explain
//! the measured pours, and the pours themselves. Scenarios load it with
//! `calibration = "FILE.json"`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{PourError, Result};
use crate::fit::{Goodness, PourSample};
use crate::geometry::{Glass, Overshoot, PourModel};

/// The paper's family `poured % = a · b^x` fitted to one fill category.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CategoryFit {
    /// The paper's name of the category (`f`, `g` or `h`).
    pub name: String,
    /// The lowest and highest fill (% of the glass) of the category.
    pub levels: (f64, f64),
    /// `a`.
    pub a: f64,
    /// `b`.
    pub b: f64,
    /// How well it explains the category's pours.
    pub goodness: Goodness,
}

/// One correction family fitted to the pours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FamilyFit {
    /// The fitted correction.
    pub overshoot: Overshoot,
    /// How well it explains the pours.
    pub goodness: Goodness,
}

/// A calibrated pouring model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The held glass the pours were measured with.
    pub source: Glass,
    /// The fitted correction of the geometry: the best of `families`.
    pub overshoot: Overshoot,
    /// How well the corrected geometry explains the pours.
    pub corrected: Goodness,
    /// Every correction family fitted (absent from files written before there were two).
    #[serde(default)]
    pub families: Vec<FamilyFit>,
    /// How well the liquid's quasi-static geometry explains them (no correction).
    pub liquid: Goodness,
    /// The paper's exponential family, per fill category.
    pub paper: Vec<CategoryFit>,
    /// Balls in the scene.
    pub particles: usize,
    /// Tilting speed of the pours (°/s).
    pub speed_deg_s: f64,
    /// The measured pours the fit used (first pours and top-ups).
    pub samples: Vec<PourSample>,
    /// How well the model used explains the held-out pours (fills and angles not in the fit;
    /// absent when none were held out or in files written before).
    #[serde(default)]
    pub held_out: Option<Goodness>,
    /// How well it explains the top-up pours of the fit (absent when there were none).
    #[serde(default)]
    pub top_ups: Option<Goodness>,
}

impl Calibration {
    /// The corrected pouring model.
    pub fn model(&self) -> PourModel {
        PourModel {
            glass: self.source,
            overshoot: self.overshoot,
        }
    }

    /// The corrected model's error relative to the pours it explains: its RMSE over the mean of
    /// the pours that poured something. A planner that uses the model should expect pours this
    /// far off.
    pub fn relative_error(&self) -> f64 {
        let poured: Vec<f64> = self
            .samples
            .iter()
            .map(|s| s.poured_ml)
            .filter(|&p| p > 0.0)
            .collect();
        if poured.is_empty() {
            return 0.0;
        }
        let mean = poured.iter().sum::<f64>() / poured.len() as f64;
        self.corrected.rmse_ml / mean
    }

    /// Reads a calibration file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = barkeep_pomdp::io::read_capped(path, 64 << 20)?;
        let c: Calibration = serde_json::from_str(&text).map_err(|e| PourError::Scenario {
            file: path.display().to_string(),
            line: e.line(),
            column: e.column(),
            message: format!("not a calibration file: {e}"),
        })?;
        c.validate().map_err(|message| PourError::Scenario {
            file: path.display().to_string(),
            line: 1,
            column: 1,
            message: format!("not a usable calibration: {message}"),
        })?;
        Ok(c)
    }

    /// Checks what a planner will use: the glass, the correction (gain in (0, 10], |offset| at
    /// most the glass's volume, |onset shift| < 90°, |shift per fill| < 180°), the ball count,
    /// the speed and the samples. Names the first field out of range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        Glass::new(self.source.radius, self.source.height).map_err(|e| format!("source: {e}"))?;
        let volume = self.source.volume();
        let check = |what: &str, o: &Overshoot| o.check(volume).map_err(|m| format!("{what}: {m}"));
        check("overshoot", &self.overshoot)?;
        for (i, f) in self.families.iter().enumerate() {
            check(&format!("families[{i}].overshoot"), &f.overshoot)?;
        }
        if !(1..=20_000).contains(&self.particles) {
            return Err(format!(
                "particles: {} (expected 1 to 20000)",
                self.particles
            ));
        }
        if !(1.0..=3600.0).contains(&self.speed_deg_s) {
            return Err(format!(
                "speed_deg_s: {:?} (expected 1 to 3600 °/s)",
                self.speed_deg_s
            ));
        }
        if let Some(i) = self.samples.iter().position(|s| {
            !(s.volume_ml.is_finite() && s.angle_deg.is_finite() && s.poured_ml.is_finite())
        }) {
            return Err(format!("samples[{i}]: a value is not a finite number"));
        }
        Ok(())
    }
}
