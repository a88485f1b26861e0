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
    /// The measured pours.
    pub samples: Vec<PourSample>,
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
        let text = std::fs::read_to_string(path).map_err(|source| PourError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| PourError::Scenario {
            file: path.display().to_string(),
            line: e.line(),
            column: e.column(),
            message: format!("not a calibration file: {e}"),
        })
    }
}
