//! Definitions 2–6 of the paper: the pouring POMDP, discretised for the kernel.
//!
//! States (Definition 2) are receiver levels in `[0, 100]` %, actions (Definition 3) tilt angles
//! in `[0, 90]`°. The state space is continuous in the paper; we represent it by cells of width
//! `δ` whose centres are anchored at the known first-pour level (see `docs/reproduction.md`), and
//! keep the action continuous: [`PaperPomdp::transition_row`] takes any real angle, and the grid of
//! actions exists only for the tabular solver.

use barkeep_pomdp::{ExplicitPomdp, TabularPomdp};
use serde::Serialize;

use super::pouring::PouringFunction;
use crate::error::{PourError, Result};

/// How to read the garbled Definition 5, `T(a) = 1/(a − μ_R) if s' < a, else 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum TransitionReading {
    /// The after-pour level is uniform on `[μ(a) − w, μ(a) + w]`: a uniform pmf (as the text says)
    /// around what the action pours. The default.
    SymmetricWindow,
    /// The after-pour level is uniform on `[0, μ(a))`: the literal `s' < a` with `a` read as the
    /// poured amount `μ(a)`. It makes the expected second pour half the first.
    BelowPoured,
}

/// Parameters of the paper's POMDP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperPomdpConfig {
    /// μ_R of Definition 4 (the paper: 5).
    pub mu_r: f64,
    /// Half-width `w` (%) of the uniform transition window.
    pub transition_half_width: f64,
    /// Half-width (%) of the uniform observation window (Definition 6).
    pub observation_half_width: f64,
    /// Cells per half-width: the cell width is `δ = w / (m + ½)`, so that a window centred on a
    /// cell centre covers `2m + 1` whole cells.
    pub cells_per_half_width: usize,
    /// The step of the action grid the tabular solver sees, in degrees.
    pub action_step_deg: f64,
    /// γ of the value iteration.
    pub discount: f64,
    /// The reading of Definition 5.
    pub transition: TransitionReading,
}

impl Default for PaperPomdpConfig {
    fn default() -> Self {
        PaperPomdpConfig {
            mu_r: 5.0,
            transition_half_width: 0.5,
            observation_half_width: 0.5,
            cells_per_half_width: 2,
            action_step_deg: 1.0,
            discount: 0.95,
            transition: TransitionReading::SymmetricWindow,
        }
    }
}

/// The paper's POMDP for one decision: pouring with `pour` from a giver whose first pour left
/// `anchor` percent in the first receiver.
#[derive(Debug, Clone)]
pub struct PaperPomdp {
    cfg: PaperPomdpConfig,
    pour: PouringFunction,
    levels: Vec<f64>,
    delta: f64,
    angles: Vec<f64>,
}

fn overlap(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.1.min(b.1) - a.0.max(b.0)).max(0.0)
}

impl PaperPomdp {
    /// Builds the model; cell centres are `anchor + kδ` within `[0, 100]`.
    pub fn new(cfg: PaperPomdpConfig, pour: PouringFunction, anchor: f64) -> Result<Self> {
        if !(0.0..=100.0).contains(&anchor) {
            return Err(PourError::invalid(
                "anchor level",
                format!("{anchor} % is not in [0, 100]"),
            ));
        }
        for (what, v) in [
            ("transition half-width", cfg.transition_half_width),
            ("observation half-width", cfg.observation_half_width),
            ("action step", cfg.action_step_deg),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(PourError::invalid(what, format!("{v} must be positive")));
            }
        }
        if cfg.cells_per_half_width == 0 || cfg.cells_per_half_width > 1000 {
            return Err(PourError::invalid(
                "cells per half-width",
                "must be in 1..=1000",
            ));
        }
        if !(0.0..1.0).contains(&cfg.discount) {
            return Err(PourError::invalid(
                "discount",
                format!("{} is not in [0, 1)", cfg.discount),
            ));
        }
        let delta = cfg.transition_half_width / (cfg.cells_per_half_width as f64 + 0.5);
        let k_lo = -((anchor / delta).floor() as i64);
        let k_hi = ((100.0 - anchor) / delta).floor() as i64;
        if (k_hi - k_lo) > 200_000 {
            return Err(PourError::invalid("state grid", "more than 200 000 cells"));
        }
        let levels = (k_lo..=k_hi).map(|k| anchor + k as f64 * delta).collect();
        let n_angles = (90.0 / cfg.action_step_deg).floor() as usize + 1;
        let angles = (0..n_angles)
            .map(|i| i as f64 * cfg.action_step_deg)
            .collect();
        Ok(PaperPomdp {
            cfg,
            pour,
            levels,
            delta,
            angles,
        })
    }

    /// The cell centres (%).
    pub fn levels(&self) -> &[f64] {
        &self.levels
    }
    /// The action grid (degrees).
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }
    /// The configuration.
    pub fn config(&self) -> &PaperPomdpConfig {
        &self.cfg
    }
    /// The pouring function the actions use.
    pub fn pouring(&self) -> &PouringFunction {
        &self.pour
    }

    /// Cell `k`: its centre ± δ/2, the first reaching down to 0 % and the last up to 100 %.
    fn cell(&self, k: usize) -> (f64, f64) {
        let c = self.levels[k];
        let lo = if k == 0 { 0.0 } else { c - self.delta / 2.0 };
        let hi = if k + 1 == self.levels.len() {
            100.0
        } else {
            c + self.delta / 2.0
        };
        (lo, hi)
    }

    /// The cells' probabilities under a uniform density on `window` (clipped to `[0, 100]`).
    fn uniform_over(&self, window: (f64, f64)) -> Vec<(usize, f64)> {
        let w = (window.0.max(0.0), window.1.min(100.0));
        let len = w.1 - w.0;
        if len <= 0.0 {
            // a degenerate window: all mass in the cell that holds the point
            let k = ((w.0 - self.levels[0]) / self.delta)
                .round()
                .clamp(0.0, (self.levels.len() - 1) as f64) as usize;
            return vec![(k, 1.0)];
        }
        let first = (((w.0 - self.levels[0]) / self.delta).floor().max(0.0)) as usize;
        let mut out = Vec::new();
        let mut k = first.saturating_sub(1);
        while k < self.levels.len() && self.cell(k).0 < w.1 {
            let o = overlap(self.cell(k), w);
            // edges that coincide up to rounding leave no real overlap
            if o > 1e-9 * self.delta {
                out.push((k, o / len));
            }
            k += 1;
        }
        out
    }

    /// μ(a) of Definition 4: what tilting to `angle` pours, clipped to `[0, 100]` %.
    pub fn mu(&self, angle: f64) -> f64 {
        self.pour.poured(angle).clamp(0.0, 100.0)
    }

    /// Definition 5: the after-pour level's distribution for a tilt of `angle` degrees (any real
    /// angle), the same from every state.
    pub fn transition_row(&self, angle: f64) -> Vec<(usize, f64)> {
        self.window_row(self.mu(angle))
    }

    fn window_row(&self, m: f64) -> Vec<(usize, f64)> {
        match self.cfg.transition {
            TransitionReading::SymmetricWindow => {
                let w = self.cfg.transition_half_width;
                self.uniform_over((m - w, m + w))
            }
            TransitionReading::BelowPoured => self.uniform_over((0.0, m)),
        }
    }

    /// The after-pour belief of Definition 5 for a pour known to have poured `amount` percent:
    /// the transition window centred on `amount`.
    pub fn belief_after(&self, amount: f64) -> Vec<f64> {
        let row = self.window_row(amount.clamp(0.0, 100.0));
        let mut b = vec![0.0; self.levels.len()];
        for (k, p) in row {
            b[k] = p;
        }
        b
    }

    /// Definition 6: the observed level's distribution given the after-pour level `s2` (identical
    /// for every action), uniform on `s2 ± w_o`, over the same cells.
    pub fn observation_row(&self, s2: usize) -> Vec<(usize, f64)> {
        let w = self.cfg.observation_half_width;
        let c = self.levels[s2];
        self.uniform_over((c - w, c + w))
    }

    /// Definition 4: `R = μ_R − 2 |X(s) − μ(a)|`, with `X(s)` the level of state `s`.
    pub fn reward(&self, s: usize, angle: f64) -> f64 {
        self.cfg.mu_r - 2.0 * (self.levels[s] - self.mu(angle)).abs()
    }

    /// The index of the cell whose centre is nearest `level`.
    pub fn nearest_level(&self, level: f64) -> usize {
        ((level - self.levels[0]) / self.delta)
            .round()
            .clamp(0.0, (self.levels.len() - 1) as f64) as usize
    }

    /// The tabular model the kernel and Algorithms 1–4 work on.
    pub fn to_tabular(&self) -> Result<TabularPomdp> {
        Ok(TabularPomdp::from_explicit(self)?)
    }
}

impl ExplicitPomdp for PaperPomdp {
    fn n_states(&self) -> usize {
        self.levels.len()
    }
    fn n_actions(&self) -> usize {
        self.angles.len()
    }
    fn n_observations(&self) -> usize {
        self.levels.len()
    }
    fn discount(&self) -> f64 {
        self.cfg.discount
    }
    fn transition(&self, _s: usize, a: usize) -> Vec<(usize, f64)> {
        self.transition_row(self.angles[a])
    }
    fn observation(&self, _a: usize, s2: usize) -> Vec<(usize, f64)> {
        self.observation_row(s2)
    }
    fn reward(&self, s: usize, a: usize, _s2: usize, _o: usize) -> f64 {
        PaperPomdp::reward(self, s, self.angles[a])
    }
    fn reward_depends_on_outcome(&self) -> bool {
        false
    }
    /// Not used by the paper's algorithms, which start from [`PaperPomdp::belief_after`]:
    /// an empty receiver.
    fn initial_belief(&self) -> Vec<(usize, f64)> {
        vec![(0, 1.0)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::pouring::F;

    #[test]
    fn windows_are_symmetric_about_a_cell_centre() {
        let m = PaperPomdp::new(PaperPomdpConfig::default(), F, 10.0).unwrap();
        let theta = F.angle_for(10.0).unwrap();
        let row = m.transition_row(theta);
        assert_eq!(row.len(), 5);
        let total: f64 = row.iter().map(|e| e.1).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let mean: f64 = row.iter().map(|&(k, p)| p * m.levels()[k]).sum();
        assert!((mean - 10.0).abs() < 1e-9, "{mean}");
        // a tilt that pours more than the glass holds is clipped to 100 %
        assert_eq!(m.mu(90.0), 100.0);
        let t = m.to_tabular().unwrap();
        assert_eq!(t.n_actions(), 91);
        assert!(
            (t.reward(m.nearest_level(10.0), 0) - (5.0 - 2.0 * (10.0 - F.poured(0.0)).abs())).abs()
                < 1e-9
        );
    }

    #[test]
    fn the_literal_reading_pours_below() {
        let cfg = PaperPomdpConfig {
            transition: TransitionReading::BelowPoured,
            ..PaperPomdpConfig::default()
        };
        let m = PaperPomdp::new(cfg, F, 10.0).unwrap();
        let row = m.transition_row(F.angle_for(10.0).unwrap());
        let mean: f64 = row.iter().map(|&(k, p)| p * m.levels()[k]).sum();
        assert!((mean - 5.0).abs() < 0.1, "{mean}");
        assert!(PaperPomdp::new(PaperPomdpConfig::default(), F, 120.0).is_err());
    }
}
