//! The onset floor of equal split and fixed serving: a lower bound, computed numerically, on the
//! mean error any planner can expect, from what the first receiver's readings can tell about V0.
//!
//! **Why V0 is learnt only at the first receiver.** Before the held glass starts to pour it
//! holds V0; once it has poured it holds what it can at the reached angle, whatever V0 was
//! ([`floor`](super::floor) rests on the same fact). So every content after the first pour
//! that comes out is V0 less a volume the encoders tell, and every later pour is the same
//! under every V0. V0 is then learnt only from the readings of the receiver where the first
//! pour came out: at most [`Scenario::max_pours`] of them, each `content + b + σ·ξ` with
//! that receiver's bias `b`. (A planner that leaves receiver 0 empty errs by 100 % there; one
//! that overflows it errs by more than the receiver's capacity allows; both are counted below.)
//!
//! **The relaxation.** Give a planner more than it has, and its least expected error can only
//! fall. Here a genie
//! - tells, after every tilt, whether the glass has started to pour (the real planner guesses it
//!   from noisy readings),
//! - lets it set the volume held directly, without the arm's or the encoders' noise,
//! - lets it choose receiver 0's last tilt after all of its readings, as if one more were free.
//!
//! A tilt that pours nothing is then a reading of the bias (`b + σ·ξ`, a "tare"); the first that
//! pours tells that V0 lies between the volume held at that tilt and at the one before
//! (`V0 ∈ (h_i, h_{i−1}]`); every reading from then on is `V0 + b + σ·ξ` less a known volume.
//! With `n` tares and `m` such readings the bias integrates out in closed form, and V0's
//! posterior is its prior cut to the bracket times a Gaussian of standard deviation
//! `τ(n, m) = √(1/(1/σ_b² + n/σ²) + σ²/m)`. The relaxed planner's best search is a dynamic
//! programme over the bracket's upper end and the tilts used; its value `ρ*` is the least
//! expected loss of an estimate of V0.
//!
//! **From `ρ*` to the tasks' errors.**
//! - *Equal split* (targets V0/K). Receiver 0 ends with `V0 − h`, `h` chosen knowing what the
//!   planner knows, so its error is `(K−1)·|V0 − h'|/V0` with `h' = hK/(K−1)`; every later
//!   receiver's content is a choice `x`, and its error is `|Kx − V0|/V0`. Each is at least
//!   `ρ*` of the relative loss `|V0 − y|/V0` (times `K − 1` for receiver 0), so the mean
//!   error is at least `2(K−1)/K · ρ*`.
//! - *Fixed serving* (a serving `S` no larger than the least fill). Receiver 0's error is
//!   `|V0 − h − S|/S`, at least `ρ*/S` of the absolute loss; the later receivers' targets and
//!   contents follow from the encoders, so they add nothing to the floor: the mean error is at
//!   least `ρ*/(S·K)`.
//!
//! **What is numerical.** The programme runs on a grid of `G` cells of V0 (the volumes held at
//! the tilts are the cells' edges, V0 in a cell is taken at its middle) and the readings'
//! integral on a finer grid. The two approximations pull opposite ways: tilts only at the edges
//! can only raise the value, while V0 at the cells' middles makes a narrow bracket easier to
//! call than a continuous V0 would. On the default scenario the second wins, and the floor
//! rises as the grid is refined (equal split K = 2: 0.855, 0.899, 0.910 and 0.912 % on 100,
//! 200, 400 and 800 cells), so a coarse grid errs on the low, safe side there.
//! [`OnsetFloor::coarse_pct`] gives the same floor on `G/2` cells so that a reader sees how far
//! from converged it is.

use rayon::prelude::*;
use serde::Serialize;

use super::agents::greedy::weighted_quantile;
use super::{Scenario, TaskKind};
use crate::error::{PourError, Result};
use crate::geometry::Overshoot;

/// The default number of V0 cells.
pub const DEFAULT_CELLS: usize = 400;

/// The onset floor of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnsetFloor {
    /// The task (equal split or fixed serving).
    pub task: TaskKind,
    /// K.
    pub glasses: usize,
    /// The tilts the first receiver can take ([`Scenario::max_pours`]).
    pub pours: usize,
    /// V0 cells of the programme.
    pub cells: usize,
    /// The floor under any planner's expected mean error over the K receivers (% of target).
    pub floor_pct: f64,
    /// The floor under receiver 0's expected error (%).
    pub first_receiver_pct: f64,
    /// The floor under each later receiver's expected error (%; 0 for fixed serving).
    pub later_receiver_pct: f64,
    /// `floor_pct` computed on `cells / 2` cells: the grid's convergence.
    pub coarse_pct: f64,
    /// The relaxed optimum's first tilt, as the volume it leaves held (mL).
    pub first_probe_ml: f64,
    /// τ at its least over the splits of the tilts into tares and readings (mL): how well the
    /// readings alone can ever tell V0.
    pub best_tau_ml: f64,
}

/// How an estimate `y` of V0 is charged.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Loss {
    /// `|V0 − y| / V0` (equal split).
    Relative,
    /// `|V0 − y|` in mL (fixed serving).
    Absolute,
}

/// The relaxed problem of a scenario.
#[derive(Debug, Clone, Copy)]
struct Relaxed {
    vmin: f64,
    vmax: f64,
    sigma_ml: f64,
    bias_ml: f64,
    pours: usize,
    loss: Loss,
    /// The least value (in the loss's unit) a planner that leaves receiver 0 empty or
    /// overflows it can be charged: a cap on the programme's values.
    cap: f64,
}

impl Relaxed {
    fn tau(&self, tares: usize, readings: usize) -> f64 {
        if readings == 0 {
            return f64::INFINITY;
        }
        let s2 = self.sigma_ml * self.sigma_ml;
        let b2 = self.bias_ml * self.bias_ml;
        let bias_var = if b2 > 0.0 {
            1.0 / (1.0 / b2 + tares as f64 / s2)
        } else {
            0.0
        };
        (bias_var + s2 / readings as f64).sqrt()
    }
}

/// The onset floor of `scenario` on `cells` V0 cells (8 to 2000; [`DEFAULT_CELLS`] is within
/// 0.5 % of the 800-cell value on the default scenario).
pub fn onset_floor(scenario: &Scenario, cells: usize) -> Result<OnsetFloor> {
    scenario.validate()?;
    if !(8..=2000).contains(&cells) {
        return Err(PourError::invalid(
            "cells",
            format!("{cells}: expected 8 to 2000 V0 cells"),
        ));
    }
    if scenario.model.overshoot != Overshoot::NONE {
        return Err(PourError::invalid(
            "model",
            "the onset floor needs the quasi-static pour, after which the glass holds what it can at the reached angle; this scenario's pour has a dynamic correction",
        ));
    }
    let k = scenario.glasses as f64;
    let vg = scenario.source.volume();
    let vmin = scenario.prior.min_fraction * vg;
    let vmax = scenario.prior.max_fraction * vg;
    let receiver_cap = scenario.receiver.volume();
    let sigma_ml = scenario.sensor.sigma_ml(&scenario.receiver);
    let bias_ml = scenario.sensor_bias * sigma_ml / scenario.sensor.sigma();
    let (loss, cap, scale_first, scale_later) = match scenario.task {
        TaskKind::EqualSplit => {
            // in units of the relative loss: the mean error is 2(K−1)/K · ρ
            let c = 2.0 * (k - 1.0) / k;
            let empty = 1.0 / k; // receiver 0 left empty: 100 % there
            let overflow = ((receiver_cap * k / vmax - 1.0) / k).max(0.0);
            let cap = if c > 0.0 {
                empty.min(overflow) / c
            } else {
                0.0
            };
            (Loss::Relative, cap, 100.0 * (k - 1.0), 100.0)
        }
        TaskKind::FixedServing => {
            let s = scenario.serving_ml;
            if s > vmin {
                return Err(PourError::invalid(
                    "serving_ml",
                    format!(
                        "{s} mL: the onset floor needs a serving no larger than the least fill ({vmin:.1} mL)"
                    ),
                ));
            }
            // in mL of |V0 − y|: receiver 0's error is ρ/S
            let cap = s.min((receiver_cap - s).max(0.0));
            (Loss::Absolute, cap, 100.0 / s, 0.0)
        }
        TaskKind::MatchFirst => {
            return Err(PourError::invalid(
                "task",
                "the onset floor is for equal split and fixed serving; match-first's floor is `floor::floor`",
            ))
        }
    };
    let relaxed = Relaxed {
        vmin,
        vmax,
        sigma_ml,
        bias_ml,
        pours: scenario.max_pours,
        loss,
        cap,
    };
    let (rho, first_probe) = solve(&relaxed, cells);
    let (rho_coarse, _) = solve(&relaxed, cells / 2);
    let first = scale_first * rho;
    let later = scale_later * rho;
    let mean = |first: f64, later: f64| (first + later * (k - 1.0)) / k;
    let best_tau_ml = (0..relaxed.pours)
        .map(|n| relaxed.tau(n, relaxed.pours - n))
        .fold(f64::INFINITY, f64::min);
    Ok(OnsetFloor {
        task: scenario.task,
        glasses: scenario.glasses,
        pours: scenario.max_pours,
        cells,
        floor_pct: mean(first, later),
        first_receiver_pct: first,
        later_receiver_pct: later,
        coarse_pct: mean(scale_first * rho_coarse, scale_later * rho_coarse),
        first_probe_ml: first_probe,
        best_tau_ml,
    })
}

/// The index of the bracket of cells `[a, b)` in a table of `g` cells.
fn tri(g: usize, a: usize, b: usize) -> usize {
    a * (g + 1) + b
}

/// `ρ*` and the first tilt's volume held, on `g` cells.
fn solve(r: &Relaxed, g: usize) -> (f64, f64) {
    let d = (r.vmax - r.vmin) / g as f64;
    let v: Vec<f64> = (0..g).map(|c| r.vmin + (c as f64 + 0.5) * d).collect();
    let edge = |j: usize| r.vmin + j as f64 * d;
    let n = r.pours;
    // the risk of every bracket for each split: the first pour at tilt i (0-based) leaves i
    // tares and n − i readings
    let tables: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|i| bracket_risks(&v, d, r.tau(i, n - i), r.loss))
        .collect();
    // value[j]: support cells [0, j), i tilts used, none poured; after n tilts that poured
    // nothing, V0 is known only by its prior
    let mut value: Vec<f64> = (0..=g)
        .map(|j| match j {
            0 => 0.0,
            _ => prior_risk(&v[..j], r.loss).min(r.cap),
        })
        .collect();
    let mut first_probe = edge(g);
    for i in (0..n).rev() {
        let t = &tables[i];
        let mut next = vec![0.0; g + 1];
        for j in 1..=g {
            // a tare: a tilt that cannot pour
            let mut best = value[j];
            let mut arg = j;
            for kk in 0..j {
                let p_yes = (j - kk) as f64 / j as f64;
                let x = p_yes * t[tri(g, kk, j)] + (1.0 - p_yes) * value[kk];
                if x < best {
                    best = x;
                    arg = kk;
                }
            }
            next[j] = best.min(r.cap);
            if i == 0 && j == g {
                first_probe = edge(arg);
            }
        }
        value = next;
    }
    (value[g], first_probe)
}

/// The Bayes risk of V0 uniform over the cells `v` with no reading.
fn prior_risk(v: &[f64], loss: Loss) -> f64 {
    let w: Vec<f64> = v.iter().map(|&x| weight(x, loss)).collect();
    let y = weighted_quantile(v, &w, 0.5);
    v.iter()
        .zip(&w)
        .map(|(&x, &wc)| wc * (x - y).abs())
        .sum::<f64>()
        / v.len() as f64
}

fn weight(v: f64, loss: Loss) -> f64 {
    match loss {
        Loss::Relative => 1.0 / v,
        Loss::Absolute => 1.0,
    }
}

/// The Bayes risk of every bracket of cells `[a, b)` (V0 uniform over its cells, one Gaussian
/// reading of V0 with standard deviation `tau`), in a table indexed by [`tri`]:
/// `(1/(b−a)) ∫ dz min_y Σ_c φ_τ(z − v_c) w_c |v_c − y|`.
fn bracket_risks(v: &[f64], d: f64, tau: f64, loss: Loss) -> Vec<f64> {
    let g = v.len();
    let mut acc = vec![0.0; (g + 1) * (g + 1)];
    let reach = 8.0 * tau;
    let dz = d.min(tau / 4.0);
    let z0 = v[0] - reach;
    let steps = ((v[g - 1] + reach - z0) / dz).ceil() as usize + 1;
    let norm = 1.0 / (tau * (2.0 * std::f64::consts::PI).sqrt());
    let mut p1 = vec![0.0; g + 1];
    let mut p2 = vec![0.0; g + 1];
    for s in 0..steps {
        let z = z0 + s as f64 * dz;
        // the cells within reach of z; the others weigh e^{-32} or less
        let lo = v.partition_point(|&x| x < z - reach);
        let hi = v.partition_point(|&x| x <= z + reach);
        if lo >= hi {
            continue;
        }
        p1[lo] = 0.0;
        p2[lo] = 0.0;
        for c in lo..hi {
            let e = (z - v[c]) / tau;
            let w = norm * (-0.5 * e * e).exp() * weight(v[c], loss);
            p1[c + 1] = p1[c] + w;
            p2[c + 1] = p2[c] + w * v[c];
        }
        let risk = |a: usize, b: usize| -> f64 {
            let (a, b) = (a.max(lo), b.min(hi));
            if a >= b {
                return 0.0;
            }
            let half = 0.5 * (p1[b] + p1[a]);
            // the weighted median: the first cell whose cumulative weight reaches half
            let mut k = a + p1[a + 1..=b].partition_point(|&x| x < half);
            k = k.min(b - 1);
            let y = v[k];
            let left = y * (p1[k] - p1[a]) - (p2[k] - p2[a]);
            let right = (p2[b] - p2[k + 1]) - y * (p1[b] - p1[k + 1]);
            left + right
        };
        for a in 0..hi {
            for b in (a + 1).max(lo + 1)..=g {
                acc[tri(g, a, b)] += dz * risk(a, b);
            }
        }
    }
    for a in 0..g {
        for b in a + 1..=g {
            acc[tri(g, a, b)] /= (b - a) as f64;
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(task: TaskKind, k: usize) -> Scenario {
        Scenario {
            task,
            glasses: k,
            ..Default::default()
        }
    }

    #[test]
    fn a_bracket_with_no_reading_or_a_wide_one_has_the_known_risk() {
        // V0 uniform over w mL: the median errs by w/4 on average
        let v: Vec<f64> = (0..100).map(|c| 100.0 + c as f64 + 0.5).collect();
        assert!((prior_risk(&v, Loss::Absolute) - 25.0).abs() < 0.01);
        // a reading of σ = 3 mL inside a bracket of 100 mL: the posterior is nearly Gaussian,
        // and the median errs by σ√(2/π) ≈ 2.394 mL, a little less for the edges
        let t = bracket_risks(&v, 1.0, 3.0, Loss::Absolute);
        let r = t[tri(100, 0, 100)];
        assert!(r < 3.0 * (2.0 / std::f64::consts::PI).sqrt(), "{r}");
        assert!(r > 0.95 * 3.0 * (2.0 / std::f64::consts::PI).sqrt(), "{r}");
        // a bracket of one cell: no doubt left
        assert!(t[tri(100, 40, 41)].abs() < 1e-12);
        // the relative loss of a narrow bracket near 150 mL is the absolute one over 150
        let rel = bracket_risks(&v, 1.0, 3.0, Loss::Relative);
        let (a, b) = (40, 60);
        let ratio = t[tri(100, a, b)] / rel[tri(100, a, b)];
        assert!((ratio - 150.0).abs() < 3.0, "{ratio}");
    }

    #[test]
    fn the_floor_falls_with_more_tilts_and_with_a_better_sensor() {
        let base = scenario(TaskKind::FixedServing, 2);
        let f10 = onset_floor(&base, 64).unwrap();
        let f4 = onset_floor(
            &Scenario {
                max_pours: 4,
                ..base.clone()
            },
            64,
        )
        .unwrap();
        assert!(f4.floor_pct > f10.floor_pct, "{f4:?} {f10:?}");
        let sharp = onset_floor(
            &Scenario {
                sensor: crate::latent::Sensor::Level { sigma_mm: 0.2 },
                sensor_bias: 0.1,
                ..base.clone()
            },
            64,
        )
        .unwrap();
        assert!(sharp.floor_pct < 0.2 * f10.floor_pct, "{sharp:?} {f10:?}");
        // the later receivers of fixed serving add nothing
        assert_eq!(f10.later_receiver_pct, 0.0);
        assert!((f10.floor_pct - f10.first_receiver_pct / 2.0).abs() < 1e-12);
    }

    #[test]
    fn the_floor_is_refused_where_its_premises_fail() {
        assert!(onset_floor(&scenario(TaskKind::MatchFirst, 2), 64).is_err());
        let big = Scenario {
            serving_ml: 200.0,
            ..scenario(TaskKind::FixedServing, 2)
        };
        assert!(onset_floor(&big, 64).is_err());
        assert!(onset_floor(&scenario(TaskKind::EqualSplit, 2), 4).is_err());
    }

    #[test]
    fn the_equal_split_floor_lies_under_the_greedy_rule() {
        use crate::latent::agents::{PlannerConfig, PlannerFactory, PlannerKind};
        use crate::latent::LatentPour;
        let sc = scenario(TaskKind::EqualSplit, 2);
        let f = onset_floor(&sc, 64).unwrap();
        assert!(f.floor_pct > 0.3, "{f:?}");
        let model = LatentPour::new(sc).unwrap();
        let factory = PlannerFactory::new(&model, PlannerConfig::default(), None).unwrap();
        let make = crate::latent::eval::geometric_world(&model);
        let (greedy, _) = crate::latent::eval::evaluate(
            &model,
            &factory,
            PlannerKind::Greedy,
            40,
            1_000,
            &make,
            &|| {},
        )
        .unwrap();
        assert!(greedy.ci95[1] >= f.floor_pct, "{greedy:?} {f:?}");
    }
}
