//! The latent-fill task discretised into a [`TabularPomdp`], for offline solvers and for export
//! as a Cassandra `.pomdp` file (`barkeep gen pour ...`).
//!
//! A state is `(τ, v, c, k)`: the target cell `τ` (equal split: the V0 cell; match-first: the
//! cell of what receiver 0 got; fixed serving: a single cell), the cell of the volume left in the
//! held glass `v`, the cell of the current receiver's content `c`, and the receiver `k`; plus one
//! terminal state. Actions are tilts on a grid of angles and "next"; an observation is the cell
//! of the sensor's reading of the content, or "nothing" after "next".
//!
//! Volumes move between cell centres by linear interpolation (a pour that lands between two
//! centres splits its probability between them), and the actuator's angle noise is integrated with
//! 3-point Gauss–Hermite quadrature. Readings are Gaussian around the content's centre, with the
//! receiver's sensor bias counted as noise (σ² + σ_b²), integrated over
//! the observation cells (cells below 1e-9 dropped, the row renormalised).
//!
//! Rewards are the generative model's, paid as they are earned: a pour earns the decrease of the
//! receiver's error (in % of the scale, [`Scenario::error_pct`](super::Scenario::error_pct)) minus
//! the pour cost, moving on earns nothing, and the starting errors (every receiver empty) are a
//! constant left out. Undiscounted, the return is the generative one plus that constant; paid this
//! way, a discount (0.95, so that offline bounds are finite and converge in a few hundred sweeps)
//! cannot make endless tilting cheaper than finishing, as a penalty paid on moving on would. The count of pours into a receiver is not in the state: the limit is applied when the
//! policy runs.

use barkeep_pomdp::belief::update_belief;
use barkeep_pomdp::{SparseMatrix, TabularParts, TabularPomdp, ValueKind};
use serde::{Deserialize, Serialize};

use super::{LatentPour, PourAction, PourObs, TaskKind};
use crate::error::{PourError, Result};

/// The resolution of the discretisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Discretisation {
    /// Cells of V0 (equal split) or of the first pour (match-first) (default 8).
    pub target_cells: usize,
    /// Cells of the volume in the held glass (default 14).
    pub volume_cells: usize,
    /// Cells of a receiver's content, also the reading cells (default 10).
    pub content_cells: usize,
    /// The step of the angle grid in degrees (default 4).
    pub angle_step_deg: f64,
}

impl Default for Discretisation {
    fn default() -> Self {
        Discretisation {
            target_cells: 8,
            volume_cells: 14,
            content_cells: 10,
            angle_step_deg: 4.0,
        }
    }
}

/// A discretised pouring problem: the tabular model and how to map to and from it.
#[derive(Debug, Clone)]
pub struct DiscretePour {
    grid: Grid,
    /// The tabular POMDP.
    pub pomdp: TabularPomdp,
}

/// The cells of a discretisation.
#[derive(Debug, Clone)]
struct Grid {
    model: LatentPour,
    targets: Vec<f64>,
    volumes: Vec<f64>,
    contents: Vec<f64>,
    angles: Vec<f64>,
    dims: (usize, usize, usize, usize),
}

/// Cell centres: `n` points spread evenly from `lo` to `hi`.
fn centres(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![0.5 * (lo + hi)];
    }
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// The two neighbouring centres of `x` and their linear-interpolation weights.
fn split(grid: &[f64], x: f64) -> [(usize, f64); 2] {
    if x <= grid[0] || grid.len() == 1 {
        return [(0, 1.0), (0, 0.0)];
    }
    let last = grid.len() - 1;
    if x >= grid[last] {
        return [(last, 1.0), (last, 0.0)];
    }
    let i = grid.partition_point(|&g| g <= x) - 1;
    let t = (x - grid[i]) / (grid[i + 1] - grid[i]);
    [(i, 1.0 - t), (i + 1, t)]
}

fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

impl DiscretePour {
    /// Discretises `model` at resolution `d`.
    pub fn new(model: &LatentPour, d: Discretisation) -> Result<Self> {
        let grid = Grid::new(model, d)?;
        let pomdp = grid.build()?;
        Ok(DiscretePour { grid, pomdp })
    }

    /// The pouring action of an action index.
    pub fn action(&self, a: usize) -> PourAction {
        self.grid
            .angles
            .get(a)
            .map_or(PourAction::Next, |&t| PourAction::Tilt(t))
    }

    /// The index of the grid action nearest to `a`.
    pub fn action_index(&self, a: &PourAction) -> usize {
        let angles = &self.grid.angles;
        match a {
            PourAction::Next => angles.len(),
            PourAction::Tilt(t) => {
                let step = 90.0 / (angles.len() - 1) as f64;
                ((t / step).round().max(0.0) as usize).min(angles.len() - 1)
            }
        }
    }

    /// The observation cell of a reading.
    pub fn observation_index(&self, o: &PourObs) -> usize {
        let sc = self.grid.model.scenario();
        let contents = &self.grid.contents;
        match o {
            PourObs::Nothing => contents.len(),
            PourObs::Reading { value: r, .. } | PourObs::First { value: r, .. } => {
                let ml = sc.sensor.to_ml(&sc.receiver, *r);
                let [(a, wa), (b, _)] = split(contents, ml);
                if wa >= 0.5 {
                    a
                } else {
                    b
                }
            }
        }
    }

    /// The initial belief.
    pub fn initial_belief(&self) -> Vec<f64> {
        self.pomdp.initial_belief().to_vec()
    }

    /// The belief after an action, before its observation: `b'(s') = Σ_s T(s' | s, a) b(s)`.
    pub fn predict(&self, b: &[f64], a: &PourAction) -> Vec<f64> {
        let t = self.pomdp.transition(self.action_index(a));
        let mut out = vec![0.0; b.len()];
        for (s, &p) in b.iter().enumerate() {
            if p > 0.0 {
                for (s2, q) in t.row_iter(s) {
                    out[s2] += p * q;
                }
            }
        }
        out
    }

    /// The exact belief after an action (as it happened) and its observation.
    pub fn update(&self, b: &[f64], a: &PourAction, o: &PourObs) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        update_belief(
            &self.pomdp,
            b,
            self.action_index(a),
            self.observation_index(o),
            &mut out,
        )?;
        Ok(out)
    }
}

impl Grid {
    fn new(model: &LatentPour, d: Discretisation) -> Result<Self> {
        let sc = model.scenario();
        if d.volume_cells < 2 || d.content_cells < 2 || d.target_cells < 1 {
            return Err(PourError::invalid(
                "discretisation",
                "at least 2 volume and content cells and 1 target cell are needed",
            ));
        }
        if !(d.angle_step_deg >= 0.5 && d.angle_step_deg <= 45.0) {
            return Err(PourError::invalid(
                "discretisation",
                format!("angle step {}°: expected 0.5° to 45°", d.angle_step_deg),
            ));
        }
        let k = sc.glasses as f64;
        let (lo, hi) = sc.prior_range();
        let max_target = match sc.task {
            TaskKind::FixedServing => sc.serving_ml,
            _ => hi / k,
        };
        let contents = centres(
            0.0,
            (1.5 * max_target).min(sc.receiver.volume()),
            d.content_cells,
        );
        let volumes = centres(0.0, hi, d.volume_cells);
        let targets = match sc.task {
            TaskKind::EqualSplit => centres(lo, hi, d.target_cells),
            TaskKind::MatchFirst => contents.clone(),
            TaskKind::FixedServing => vec![sc.serving_ml],
        };
        let n_steps = (90.0 / d.angle_step_deg).round().max(1.0) as usize;
        let angles = centres(0.0, 90.0, n_steps + 1);
        let dims = (targets.len(), volumes.len(), contents.len(), sc.glasses);
        Ok(Grid {
            model: model.clone(),
            targets,
            volumes,
            contents,
            angles,
            dims,
        })
    }

    fn n_states(&self) -> usize {
        let (t, v, c, k) = self.dims;
        t * v * c * k + 1
    }

    fn terminal(&self) -> usize {
        self.n_states() - 1
    }

    fn index(&self, t: usize, v: usize, c: usize, k: usize) -> usize {
        let (_, nv, nc, nk) = self.dims;
        ((t * nv + v) * nc + c) * nk + k
    }

    fn decode(&self, s: usize) -> (usize, usize, usize, usize) {
        let (_, nv, nc, nk) = self.dims;
        let k = s % nk;
        let c = (s / nk) % nc;
        let v = (s / (nk * nc)) % nv;
        let t = s / (nk * nc * nv);
        (t, v, c, k)
    }

    /// The target (mL) of a decoded state.
    fn target(&self, t: usize, v: usize, c: usize, k: usize) -> f64 {
        let sc = self.model.scenario();
        match sc.task {
            TaskKind::EqualSplit => self.targets[t] / sc.glasses as f64,
            TaskKind::MatchFirst if k == 0 => 0.0,
            TaskKind::MatchFirst => self.targets[t],
            TaskKind::FixedServing => sc.serving_ml.min(self.volumes[v] + self.contents[c]),
        }
    }

    /// The error (% of scale) the state's receiver would be left with; 0 for match-first's
    /// receiver 0 and for the terminal state.
    fn error(&self, s: usize) -> f64 {
        if s == self.terminal() {
            return 0.0;
        }
        let sc = self.model.scenario();
        let (t, v, c, k) = self.decode(s);
        if sc.task == TaskKind::MatchFirst && k == 0 {
            return 0.0;
        }
        sc.error_pct(self.contents[c], self.target(t, v, c, k))
    }

    fn n_obs(&self) -> usize {
        self.contents.len() + 1
    }

    fn build(&self) -> Result<TabularPomdp> {
        let sc = self.model.scenario();
        let n = self.n_states();
        let n_actions = self.angles.len() + 1;
        let (_, _, nc, nk) = self.dims;
        let gh = [
            (-(3.0f64.sqrt()), 1.0 / 6.0),
            (0.0, 2.0 / 3.0),
            (3.0f64.sqrt(), 1.0 / 6.0),
        ];
        let mut transitions = Vec::with_capacity(n_actions);
        let mut reward_sa = vec![0.0; n_actions * n];
        for (a, &angle) in self.angles.iter().enumerate() {
            let mut rows = Vec::with_capacity(n);
            for s in 0..n {
                if s == self.terminal() {
                    rows.push(vec![(s, 1.0)]);
                    continue;
                }
                let (t, v, c, k) = self.decode(s);
                let before = self.error(s);
                let volume = self.volumes[v];
                let mut row: Vec<(usize, f64)> = Vec::new();
                for &(xi, w) in &gh {
                    let reached = self.model.reached(angle, xi);
                    let p = sc.model.poured(volume, reached).min(volume).max(0.0);
                    for (v2, wv) in split(&self.volumes, volume - p) {
                        for (c2, wc) in split(&self.contents, self.contents[c] + p) {
                            let q = w * wv * wc;
                            if q > 0.0 {
                                row.push((self.index(t, v2, c2, k), q));
                            }
                        }
                    }
                }
                let row = merge(row);
                let gain: f64 = row
                    .iter()
                    .map(|&(s2, q)| q * (before - self.error(s2)))
                    .sum();
                reward_sa[a * n + s] = gain - sc.pour_cost;
                rows.push(row);
            }
            transitions.push(SparseMatrix::from_rows(n, rows));
        }
        // "next"
        let mut rows = Vec::with_capacity(n);
        for s in 0..n {
            if s == self.terminal() {
                rows.push(vec![(s, 1.0)]);
                continue;
            }
            let (t, v, c, k) = self.decode(s);
            let t2 = if sc.task == TaskKind::MatchFirst && k == 0 {
                c
            } else {
                t
            };
            rows.push(if k + 1 == nk {
                vec![(self.terminal(), 1.0)]
            } else {
                vec![(self.index(t2, v, 0, k + 1), 1.0)]
            });
        }
        transitions.push(SparseMatrix::from_rows(n, rows));
        // observations
        let n_obs = self.n_obs();
        // the receiver's bias counted as noise: the tabular model's own approximation
        let sigma = sc.sensor.sigma_ml(&sc.receiver)
            * (1.0 + (sc.sensor_bias / sc.sensor.sigma()).powi(2)).sqrt();
        let edges: Vec<f64> = (1..nc)
            .map(|i| 0.5 * (self.contents[i - 1] + self.contents[i]))
            .collect();
        let tilt_rows: Vec<Vec<(usize, f64)>> = (0..n)
            .map(|s| {
                if s == self.terminal() {
                    return vec![(nc, 1.0)];
                }
                let (_, _, c, _) = self.decode(s);
                let x = self.contents[c];
                let mut cdf_prev = 0.0;
                let mut row: Vec<(usize, f64)> = (0..nc)
                    .map(|o| {
                        let cdf = if o + 1 < nc {
                            normal_cdf((edges[o] - x) / sigma)
                        } else {
                            1.0
                        };
                        let p = cdf - cdf_prev;
                        cdf_prev = cdf;
                        (o, p)
                    })
                    .filter(|&(_, p)| p > 1e-9)
                    .collect();
                let total: f64 = row.iter().map(|e| e.1).sum();
                row.iter_mut().for_each(|e| e.1 /= total);
                row
            })
            .collect();
        let tilt_obs = SparseMatrix::from_rows(n_obs, tilt_rows);
        let nothing = SparseMatrix::from_rows(n_obs, (0..n).map(|_| vec![(nc, 1.0)]));
        let mut observations = vec![tilt_obs; self.angles.len()];
        observations.push(nothing);
        // initial belief: V0 uniform over the prior
        let mut initial = vec![0.0; n];
        let (lo, hi) = sc.prior_range();
        let samples = 64;
        for i in 0..samples {
            let v0 = lo + (hi - lo) * (i as f64 + 0.5) / samples as f64;
            let ts = match sc.task {
                TaskKind::EqualSplit => split(&self.targets, v0).to_vec(),
                _ => vec![(0, 1.0)],
            };
            for (t, wt) in ts {
                for (v, wv) in split(&self.volumes, v0) {
                    initial[self.index(t, v, 0, 0)] += wt * wv / samples as f64;
                }
            }
        }
        let angle_names = self
            .angles
            .iter()
            .map(|a| format!("tilt{:.1}", a).replace('.', "_"));
        let parts = TabularParts {
            discount: 0.95,
            value_kind: ValueKind::Reward,
            transitions,
            observations,
            reward_sa,
            outcome_rewards: None,
            initial,
            state_names: None,
            action_names: Some(
                angle_names
                    .chain(std::iter::once("next".to_string()))
                    .collect(),
            ),
            observation_names: Some(
                (0..nc)
                    .map(|o| format!("c{o}"))
                    .chain(std::iter::once("nothing".to_string()))
                    .collect(),
            ),
        };
        Ok(TabularPomdp::new(parts)?)
    }
}

/// Sums the entries of a row that share a column.
fn merge(mut row: Vec<(usize, f64)>) -> Vec<(usize, f64)> {
    row.sort_by_key(|e| e.0);
    let mut out: Vec<(usize, f64)> = Vec::with_capacity(row.len());
    for (j, p) in row {
        match out.last_mut() {
            Some(last) if last.0 == j => last.1 += p,
            _ => out.push((j, p)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::Scenario;

    #[test]
    fn the_discretised_model_is_a_valid_pomdp_and_round_trips() {
        for task in [
            TaskKind::EqualSplit,
            TaskKind::MatchFirst,
            TaskKind::FixedServing,
        ] {
            let model = LatentPour::new(Scenario {
                task,
                glasses: 3,
                ..Default::default()
            })
            .unwrap();
            let d = DiscretePour::new(
                &model,
                Discretisation {
                    target_cells: 4,
                    volume_cells: 6,
                    content_cells: 5,
                    angle_step_deg: 15.0,
                },
            )
            .unwrap();
            let m = &d.pomdp;
            assert_eq!(m.n_actions(), 8);
            assert_eq!(m.n_observations(), 6);
            let total: f64 = m.initial_belief().iter().sum();
            assert!((total - 1.0).abs() < 1e-9);
            let text = barkeep_pomdp::format::write_pomdp(m);
            let back = barkeep_pomdp::format::read_pomdp(text.as_bytes(), "pour").unwrap();
            assert_eq!(back.n_states(), m.n_states());
            // a belief update on a reading works and stays normalised
            let b = d
                .update(
                    &d.initial_belief(),
                    &PourAction::Tilt(60.0),
                    &PourObs::Reading {
                        angle: 0.0,
                        value: 20.0,
                    },
                )
                .unwrap();
            assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn interpolation_splits_between_neighbours() {
        let g = [0.0, 10.0, 20.0];
        assert_eq!(split(&g, 15.0), [(1, 0.5), (2, 0.5)]);
        assert_eq!(split(&g, -3.0)[0], (0, 1.0));
        assert_eq!(split(&g, 25.0)[0], (2, 1.0));
    }
}
