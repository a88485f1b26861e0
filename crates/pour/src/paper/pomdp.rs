//! Definitions 2–6 of the paper: the pouring POMDP, discretised for the kernel.
//!
//! States (Definition 2) are receiver levels in `[0, 100]` %, actions (Definition 3) tilt angles
//! in `[0, 90]`°. The state space is continuous in the paper; we represent it by cells
//! ([`StateGrid`]) that tile `[0, 100]` from 0 (or, as an option, whose centres are anchored at a
//! given level: see `docs/reproduction.md`), and keep the action continuous:
//! [`PaperPomdp::transition_row`] and [`PaperPomdp::estimate`] take any real angle, and the grid
//! of actions exists only for the point-based solver.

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

/// How the receiver's level is cut into states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum StateGrid {
    /// Cells of width `δ = w / (m + ½)` (`m` = `cells_per_half_width`), so that a transition
    /// window centred on a cell centre covers `2m + 1` whole cells: 0.2 % by default, 500 cells.
    Fine,
    /// `n` equal cells over `[0, 100]` % (the paper's Algorithm 1 compares 23-entry beliefs).
    Levels(usize),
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
    /// Cells per half-width of [`StateGrid::Fine`]: the cell width is `δ = w / (m + ½)`.
    pub cells_per_half_width: usize,
    /// The state cells.
    pub grid: StateGrid,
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
            grid: StateGrid::Fine,
            action_step_deg: 1.0,
            discount: 0.95,
            transition: TransitionReading::SymmetricWindow,
        }
    }
}

/// The paper's POMDP for one decision: pouring with `pour` into an empty receiver.
#[derive(Debug, Clone)]
pub struct PaperPomdp {
    cfg: PaperPomdpConfig,
    pour: PouringFunction,
    levels: Vec<f64>,
    /// The lower edge of cell 0 had it the common width (cell `k` holds `[origin + kδ,
    /// origin + (k+1)δ)`, the first and last clipped to `[0, 100]`).
    origin: f64,
    delta: f64,
    angles: Vec<f64>,
    /// μ at each grid angle.
    mu_grid: Vec<f64>,
}

fn overlap(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.1.min(b.1) - a.0.max(b.0)).max(0.0)
}

impl PaperPomdp {
    /// Builds the model. Cells tile `[0, 100]` from 0; with `anchor`, their centres are
    /// `anchor + kδ` instead (the first and last cells reaching to 0 and 100 %).
    pub fn new(cfg: PaperPomdpConfig, pour: PouringFunction, anchor: Option<f64>) -> Result<Self> {
        if let Some(anchor) = anchor {
            if !(0.0..=100.0).contains(&anchor) {
                return Err(PourError::invalid(
                    "anchor level",
                    format!("{anchor} % is not in [0, 100]"),
                ));
            }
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
        let delta = match cfg.grid {
            StateGrid::Fine => cfg.transition_half_width / (cfg.cells_per_half_width as f64 + 0.5),
            StateGrid::Levels(n) if (2..=200_000).contains(&n) => 100.0 / n as f64,
            StateGrid::Levels(n) => {
                return Err(PourError::invalid(
                    "state grid",
                    format!("{n} levels: must be in 2..=200000"),
                ))
            }
        };
        if 100.0 / delta > 200_000.0 {
            return Err(PourError::invalid("state grid", "more than 200 000 cells"));
        }
        let (levels, origin): (Vec<f64>, f64) = match anchor {
            Some(anchor) => {
                let k_lo = -((anchor / delta).floor() as i64);
                let k_hi = ((100.0 - anchor) / delta).floor() as i64;
                let levels: Vec<f64> = (k_lo..=k_hi).map(|k| anchor + k as f64 * delta).collect();
                let origin = levels[0] - delta / 2.0;
                (levels, origin)
            }
            None => {
                let n = (100.0 / delta - 1e-9).ceil().max(1.0) as usize;
                let levels = (0..n)
                    .map(|k| {
                        let lo = k as f64 * delta;
                        0.5 * (lo + (lo + delta).min(100.0))
                    })
                    .collect();
                (levels, 0.0)
            }
        };
        let n_angles = (90.0 / cfg.action_step_deg).floor() as usize + 1;
        let angles: Vec<f64> = (0..n_angles)
            .map(|i| i as f64 * cfg.action_step_deg)
            .collect();
        let mu_grid = angles
            .iter()
            .map(|&x| pour.poured(x).clamp(0.0, 100.0))
            .collect();
        Ok(PaperPomdp {
            cfg,
            pour,
            levels,
            origin,
            delta,
            angles,
            mu_grid,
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

    /// Cell `k`: `[origin + kδ, origin + (k+1)δ)`, the first reaching down to 0 % and the last
    /// up to 100 %.
    fn cell(&self, k: usize) -> (f64, f64) {
        let lo = if k == 0 {
            0.0
        } else {
            self.origin + k as f64 * self.delta
        };
        let hi = if k + 1 == self.levels.len() {
            100.0
        } else {
            self.origin + (k + 1) as f64 * self.delta
        };
        (lo, hi)
    }

    /// The cell that holds `level` (clamped to the grid).
    pub fn cell_of(&self, level: f64) -> usize {
        ((level - self.origin) / self.delta)
            .floor()
            .clamp(0.0, (self.levels.len() - 1) as f64) as usize
    }

    /// The cells' probabilities under a uniform density on `window` (clipped to `[0, 100]`).
    fn uniform_over(&self, window: (f64, f64)) -> Vec<(usize, f64)> {
        let w = (window.0.max(0.0), window.1.min(100.0));
        let len = w.1 - w.0;
        // a window narrower than rounding (h pours 1e-18 % at 0°) is a point
        if len <= 1e-9 * self.delta {
            // a degenerate window: all mass in the cell that holds the point
            return vec![(self.cell_of(w.0), 1.0)];
        }
        let mut out = Vec::new();
        let mut k = self.cell_of(w.0).saturating_sub(1);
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

    /// `P(o | s2)`: the entry of [`PaperPomdp::observation_row`] for `o`, without building the
    /// row.
    pub fn observation_prob(&self, s2: usize, o: usize) -> f64 {
        let w = self.cfg.observation_half_width;
        let c = self.levels[s2];
        let win = ((c - w).max(0.0), (c + w).min(100.0));
        let len = win.1 - win.0;
        if len <= 1e-9 * self.delta {
            return if o == self.cell_of(win.0) { 1.0 } else { 0.0 };
        }
        let ov = overlap(self.cell(o), win);
        if ov > 1e-9 * self.delta {
            ov / len
        } else {
            0.0
        }
    }

    /// Definition 4: `R = μ_R − 2 |X(s) − μ(a)|`, with `X(s)` the level of state `s`.
    pub fn reward(&self, s: usize, angle: f64) -> f64 {
        self.cfg.mu_r - 2.0 * (self.levels[s] - self.mu(angle)).abs()
    }

    /// The reward of grid action `a` in state `s`.
    pub fn grid_reward(&self, s: usize, a: usize) -> f64 {
        self.cfg.mu_r - 2.0 * (self.levels[s] - self.mu_grid[a]).abs()
    }

    /// The index of the cell whose centre is nearest `level`.
    pub fn nearest_level(&self, level: f64) -> usize {
        ((level - self.levels[0]) / self.delta)
            .round()
            .clamp(0.0, (self.levels.len() - 1) as f64) as usize
    }

    /// The belief of an empty receiver, before any pour: all mass on the cell of 0 %.
    pub fn empty_receiver(&self) -> Vec<f64> {
        let mut b = vec![0.0; self.levels.len()];
        b[self.cell_of(0.0)] = 1.0;
        b
    }

    /// Algorithm 2, the state estimator of eq. (4), for a tilt to any real `angle` and the
    /// observed cell `o`: `b'(s') = P(o | s') Σ_s P(s' | a, s) b(s) / P(o | a, b)`. An
    /// observation the model gives no probability is an error.
    pub fn estimate(&self, b: &[f64], angle: f64, o: usize) -> Result<Vec<f64>> {
        self.try_estimate(b, angle, o)?.ok_or_else(|| {
            PourError::invalid(
                "state estimator",
                format!("observation {o} is impossible after a tilt of {angle}°"),
            )
        })
    }

    /// [`PaperPomdp::estimate`], with `None` for an observation the model gives no
    /// probability (the literal Definition 5 says a pour leaves less than it pours, so it
    /// cannot explain a reading above what the pour poured).
    pub fn try_estimate(&self, b: &[f64], angle: f64, o: usize) -> Result<Option<Vec<f64>>> {
        if b.len() != self.levels.len() {
            return Err(PourError::invalid(
                "belief",
                format!("{} entries for {} states", b.len(), self.levels.len()),
            ));
        }
        Ok(self.posterior(angle, o).map(|sparse| {
            let mut out = vec![0.0; self.levels.len()];
            for (s, p) in sparse {
                out[s] = p;
            }
            out
        }))
    }

    /// Eq. (4) for a belief of any states (the pour goes into an empty receiver, so the
    /// transition row is the same from every state and the prior belief cancels): the
    /// posterior's support, sorted by state, or `None` for an impossible observation.
    pub fn posterior(&self, angle: f64, o: usize) -> Option<Vec<(usize, f64)>> {
        let mut out = Vec::new();
        let mut total = 0.0;
        for (s2, p) in self.transition_row(angle) {
            let q = self.observation_prob(s2, o);
            if q * p > 0.0 {
                out.push((s2, q * p));
                total += q * p;
            }
        }
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        for x in &mut out {
            x.1 /= total;
        }
        Some(out)
    }

    /// The tabular model the kernel and Algorithm 3's backups work on.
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
    /// An empty receiver ([`PaperPomdp::empty_receiver`]).
    fn initial_belief(&self) -> Vec<(usize, f64)> {
        vec![(self.cell_of(0.0), 1.0)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::pouring::{F, G};

    #[test]
    fn windows_are_symmetric_about_a_cell_centre() {
        let m = PaperPomdp::new(PaperPomdpConfig::default(), F, Some(10.0)).unwrap();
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
        let m = PaperPomdp::new(cfg, F, Some(10.0)).unwrap();
        let row = m.transition_row(F.angle_for(10.0).unwrap());
        let mean: f64 = row.iter().map(|&(k, p)| p * m.levels()[k]).sum();
        assert!((mean - 5.0).abs() < 0.1, "{mean}");
        assert!(PaperPomdp::new(PaperPomdpConfig::default(), F, Some(120.0)).is_err());
    }

    #[test]
    fn observation_probabilities_are_the_rows_entries() {
        for anchor in [None, Some(0.3)] {
            let m = PaperPomdp::new(PaperPomdpConfig::default(), F, anchor).unwrap();
            for s2 in [0, 1, 7, 250, m.levels().len() - 1] {
                let row = m.observation_row(s2);
                for o in 0..m.levels().len() {
                    let want = row.iter().find(|e| e.0 == o).map_or(0.0, |e| e.1);
                    assert_eq!(m.observation_prob(s2, o), want, "{anchor:?} {s2} {o}");
                }
            }
        }
    }

    #[test]
    fn unanchored_cells_tile_the_glass() {
        let m = PaperPomdp::new(PaperPomdpConfig::default(), F, None).unwrap();
        assert_eq!(m.levels().len(), 500);
        assert!((m.levels()[0] - 0.1).abs() < 1e-12);
        assert_eq!(m.cell_of(0.0), 0);
        assert_eq!(m.cell_of(100.0), 499);
        assert_eq!(m.cell_of(10.05), 50);
        let cfg = PaperPomdpConfig {
            grid: StateGrid::Levels(23),
            ..PaperPomdpConfig::default()
        };
        let c = PaperPomdp::new(cfg, F, None).unwrap();
        assert_eq!(c.levels().len(), 23);
        let row = c.transition_row(F.angle_for(50.0).unwrap());
        assert!((row.iter().map(|e| e.1).sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_estimator_is_the_kernels_bayes_update_on_grid_angles() {
        let m = PaperPomdp::new(PaperPomdpConfig::default(), G, None).unwrap();
        let t = m.to_tabular().unwrap();
        let b = m.empty_receiver();
        for a in [40usize, 55, 71] {
            let y = m.mu(m.angles()[a]);
            for o in [m.cell_of(y - 0.4), m.cell_of(y), m.cell_of(y + 0.3)] {
                let ours = m.estimate(&b, m.angles()[a], o).unwrap();
                let mut kernel = Vec::new();
                barkeep_pomdp::belief::update_belief(&t, &b, a, o, &mut kernel).unwrap();
                for (x, y) in ours.iter().zip(&kernel) {
                    assert!((x - y).abs() < 1e-12);
                }
            }
        }
        // an observation far from the pour is impossible, and says so
        assert!(m.estimate(&b, 60.0, m.cell_of(99.0)).is_err());
    }
}
