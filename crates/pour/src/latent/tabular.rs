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
//! Rewards come in two forms ([`Shaping`]), with the discount 0.95 (so that offline bounds are
//! finite and converge in a few hundred sweeps):
//! - [`Shaping::ErrorDecrease`] (the default): a pour earns the decrease of the receiver's error
//!   (in % of the scale, [`Scenario::error_pct`](super::Scenario::error_pct)) minus the pour
//!   cost, moving on earns nothing. Undiscounted, the return is the generative one plus the
//!   starting errors; discounted, it is not potential-based and changes the optimal policy.
//! - [`Shaping::Potential`]: the generative rewards plus `γΦ(s′) − Φ(s)` with `Φ = −error`,
//!   which leaves the discounted problem's optimal policy as it is.
//!
//! The count of pours into a receiver is in the state when [`Discretisation::pour_cap`] is set
//! (a tilt once they are used moves on, as in the generative model); otherwise it is not, the
//! limit is applied when the policy runs, and a tilt that pours nothing is a self-loop.

use barkeep_pomdp::belief::update_belief;
use barkeep_pomdp::{SparseMatrix, TabularParts, TabularPomdp, ValueKind};
use serde::{Deserialize, Serialize};

use super::{LatentPour, PourAction, PourObs, TaskKind};
use crate::error::{PourError, Result};

/// How the tabular model pays the task's rewards (both sum, undiscounted, to the generative
/// return plus a constant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shaping {
    /// A pour earns the decrease of the receiver's error minus its cost; moving on earns nothing.
    /// Under the discount it is not potential-based, so it changes the discounted problem's
    /// optimal policy.
    #[default]
    ErrorDecrease,
    /// The generative rewards (moving on: minus the receiver's error; a pour: minus its cost)
    /// plus the potential-based term `γΦ(s′) − Φ(s)` with `Φ(s) = −error(s)` (Ng, Harada &
    /// Russell 1999): the discounted problem's optimal policy is unchanged by the shaping, and
    /// the value at a belief is the discounted generative one plus the belief's mean error.
    Potential,
}

impl Shaping {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Shaping::ErrorDecrease => "error-decrease",
            Shaping::Potential => "potential",
        }
    }

    /// Parses [`Shaping::name`].
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "error-decrease" => Ok(Shaping::ErrorDecrease),
            "potential" => Ok(Shaping::Potential),
            _ => Err(PourError::invalid(
                "shaping",
                format!("`{name}`: expected error-decrease or potential"),
            )),
        }
    }
}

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
    /// Pours per receiver counted in the state, at most this many (also at most the scenario's
    /// `max_pours`); a tilt once they are used moves on, as in the generative model. 0 (the
    /// default) leaves the count out: a tilt that pours nothing is then a self-loop.
    #[serde(default)]
    pub pour_cap: usize,
    /// How rewards are paid (default [`Shaping::ErrorDecrease`]).
    #[serde(default)]
    pub shaping: Shaping,
}

impl Default for Discretisation {
    fn default() -> Self {
        Discretisation {
            target_cells: 8,
            volume_cells: 14,
            content_cells: 10,
            angle_step_deg: 4.0,
            pour_cap: 0,
            shaping: Shaping::ErrorDecrease,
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
    /// Cells of target, volume, content, receivers.
    dims: (usize, usize, usize, usize),
    /// Pour counts in the state (1 when the count is left out).
    counts: usize,
    shaping: Shaping,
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

    /// The action the model takes for `a` at belief `b`: a tilt once the receiver's counted
    /// pours are used up moves on, as the generative model does (the count is the same in every
    /// state a belief holds).
    pub fn effective(&self, b: &[f64], a: PourAction) -> PourAction {
        let capped = b
            .iter()
            .position(|&p| p > 0.0)
            .is_some_and(|s| self.grid.capped(s));
        if capped {
            PourAction::Next
        } else {
            a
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
        if d.target_cells > 1000 || d.volume_cells > 1000 || d.content_cells > 1000 {
            return Err(PourError::invalid(
                "discretisation",
                "at most 1000 cells per dimension",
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
        let counts = if d.pour_cap == 0 {
            1
        } else {
            d.pour_cap.min(sc.max_pours) + 1
        };
        let states = (dims.0 * dims.1)
            .checked_mul(dims.2 * dims.3)
            .and_then(|n| n.checked_mul(counts));
        if states.is_none_or(|n| n > 2_000_000) {
            return Err(PourError::invalid(
                "discretisation",
                "more than 2 000 000 states: use fewer cells or a lower pour cap",
            ));
        }
        Ok(Grid {
            model: model.clone(),
            targets,
            volumes,
            contents,
            angles,
            dims,
            counts,
            shaping: d.shaping,
        })
    }

    fn n_states(&self) -> usize {
        let (t, v, c, k) = self.dims;
        t * v * c * k * self.counts + 1
    }

    fn terminal(&self) -> usize {
        self.n_states() - 1
    }

    /// The state of cells `(t, v, c, k)` with `p` pours into receiver `k` (0 when not counted).
    fn index(&self, t: usize, v: usize, c: usize, k: usize, p: usize) -> usize {
        let (_, nv, nc, nk) = self.dims;
        (((t * nv + v) * nc + c) * nk + k) * self.counts + p
    }

    /// `(t, v, c, k)` and the pour count of a non-terminal state.
    fn decode(&self, s: usize) -> ((usize, usize, usize, usize), usize) {
        let (_, nv, nc, nk) = self.dims;
        let p = s % self.counts;
        let s = s / self.counts;
        let k = s % nk;
        let c = (s / nk) % nc;
        let v = (s / (nk * nc)) % nv;
        let t = s / (nk * nc * nv);
        ((t, v, c, k), p)
    }

    /// Whether the pours of a state's receiver are used up (never when they are not counted).
    fn capped(&self, s: usize) -> bool {
        self.counts > 1 && s != self.terminal() && self.decode(s).1 + 1 == self.counts
    }

    /// The potential `Φ(s) = −error(s)` of [`Shaping::Potential`].
    fn potential(&self, s: usize) -> f64 {
        -self.error(s)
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
        let ((t, v, c, k), _) = self.decode(s);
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
        let g = 0.95;
        // "next": on to the next receiver, empty, its pours not yet counted
        let next_rows: Vec<Vec<(usize, f64)>> = (0..n)
            .map(|s| {
                if s == self.terminal() {
                    return vec![(s, 1.0)];
                }
                let ((t, v, c, k), _) = self.decode(s);
                let t2 = if sc.task == TaskKind::MatchFirst && k == 0 {
                    c
                } else {
                    t
                };
                if k + 1 == nk {
                    vec![(self.terminal(), 1.0)]
                } else {
                    vec![(self.index(t2, v, 0, k + 1, 0), 1.0)]
                }
            })
            .collect();
        let next_reward = |s: usize| -> f64 {
            if s == self.terminal() {
                return 0.0;
            }
            match self.shaping {
                Shaping::ErrorDecrease => 0.0,
                Shaping::Potential => {
                    let phi2: f64 = next_rows[s]
                        .iter()
                        .map(|&(s2, q)| q * self.potential(s2))
                        .sum();
                    -self.error(s) + g * phi2 - self.potential(s)
                }
            }
        };
        let mut transitions = Vec::with_capacity(n_actions);
        let mut reward_sa = vec![0.0; n_actions * n];
        for (a, &angle) in self.angles.iter().enumerate() {
            let mut rows = Vec::with_capacity(n);
            for s in 0..n {
                if s == self.terminal() {
                    rows.push(vec![(s, 1.0)]);
                    continue;
                }
                if self.capped(s) {
                    // the receiver's pours are used up: a tilt moves on
                    reward_sa[a * n + s] = next_reward(s);
                    rows.push(next_rows[s].clone());
                    continue;
                }
                let ((t, v, c, k), p) = self.decode(s);
                let p2 = if self.counts > 1 { p + 1 } else { 0 };
                let before = self.error(s);
                let volume = self.volumes[v];
                let mut row: Vec<(usize, f64)> = Vec::new();
                for &(xi, w) in &gh {
                    let reached = self.model.reached(angle, xi);
                    let poured = sc.model.poured(volume, reached).min(volume).max(0.0);
                    for (v2, wv) in split(&self.volumes, volume - poured) {
                        for (c2, wc) in split(&self.contents, self.contents[c] + poured) {
                            let q = w * wv * wc;
                            if q > 0.0 {
                                row.push((self.index(t, v2, c2, k, p2), q));
                            }
                        }
                    }
                }
                let row = merge(row);
                reward_sa[a * n + s] = match self.shaping {
                    Shaping::ErrorDecrease => {
                        let gain: f64 = row
                            .iter()
                            .map(|&(s2, q)| q * (before - self.error(s2)))
                            .sum();
                        gain - sc.pour_cost
                    }
                    Shaping::Potential => {
                        let phi2: f64 = row.iter().map(|&(s2, q)| q * self.potential(s2)).sum();
                        -sc.pour_cost + g * phi2 - self.potential(s)
                    }
                };
                rows.push(row);
            }
            transitions.push(SparseMatrix::from_rows(n, rows));
        }
        let na = self.angles.len();
        for s in 0..n {
            reward_sa[na * n + s] = next_reward(s);
        }
        transitions.push(SparseMatrix::from_rows(n, next_rows));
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
                let ((_, _, c, _), _) = self.decode(s);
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
                    initial[self.index(t, v, 0, 0, 0)] += wt * wv / samples as f64;
                }
            }
        }
        let angle_names = self
            .angles
            .iter()
            .map(|a| format!("tilt{:.1}", a).replace('.', "_"));
        let parts = TabularParts {
            discount: g,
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

    /// `task` with `glasses` receivers on 4 × 6 × 5 cells and a 15° grid.
    fn coarse(task: TaskKind, glasses: usize) -> DiscretePour {
        let model = LatentPour::new(Scenario {
            task,
            glasses,
            ..Default::default()
        })
        .unwrap();
        DiscretePour::new(
            &model,
            Discretisation {
                target_cells: 4,
                volume_cells: 6,
                content_cells: 5,
                angle_step_deg: 15.0,
                ..Default::default()
            },
        )
        .unwrap()
    }

    #[test]
    fn the_discretised_model_is_a_valid_pomdp_and_round_trips() {
        for task in [
            TaskKind::EqualSplit,
            TaskKind::MatchFirst,
            TaskKind::FixedServing,
        ] {
            let d = coarse(task, 3);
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

    fn small(task: TaskKind, pour_cap: usize, shaping: Shaping) -> DiscretePour {
        let model = LatentPour::new(Scenario {
            task,
            glasses: 2,
            ..Default::default()
        })
        .unwrap();
        DiscretePour::new(
            &model,
            Discretisation {
                target_cells: 3,
                volume_cells: 5,
                content_cells: 4,
                angle_step_deg: 15.0,
                pour_cap,
                shaping,
            },
        )
        .unwrap()
    }

    #[test]
    fn sarsop_closes_the_gap_on_a_model_with_re_readings() {
        // The null tilt re-reads the fill: each reading thins the belief's tail by orders of
        // magnitude and the chain of such beliefs is a self-loop. SARSOP's bounds once stood at
        // 124.0398 / 124.0699 on this model forever (15 CPU-s, `barkeep gen pour --glasses 2
        // --tabular-cells 4,6,5 --tabular-angle-step 15`); it now reaches 1e-3 in a few hundred
        // trials. The fixes are in the solver (`NEGLIGIBLE_BELIEF`, exact keys of the upper
        // bound's points), whose own tests check each.
        let d = coarse(TaskKind::EqualSplit, 2);
        assert_eq!(d.pomdp.n_states(), 241);
        let (_, lower, upper) = crate::latent::agents::solve_offline(&d, 2_000).unwrap();
        assert!(upper - lower <= 1e-3, "[{lower}, {upper}]");
    }

    #[test]
    fn the_pour_count_is_in_the_state_and_a_capped_tilt_moves_on() {
        let plain = small(TaskKind::EqualSplit, 0, Shaping::ErrorDecrease);
        let d = small(TaskKind::EqualSplit, 2, Shaping::ErrorDecrease);
        assert_eq!(d.pomdp.n_states() - 1, 3 * (plain.pomdp.n_states() - 1));
        let next = d.pomdp.n_actions() - 1;
        let tilt = d.action_index(&PourAction::Tilt(60.0));
        let mut b = d.initial_belief();
        for pours in 0..2 {
            assert_eq!(
                d.effective(&b, PourAction::Tilt(60.0)),
                PourAction::Tilt(60.0)
            );
            b = d.predict(&b, &PourAction::Tilt(60.0));
            let s = b.iter().position(|&p| p > 0.0).unwrap();
            assert_eq!(d.grid.decode(s).1, pours + 1);
        }
        // two pours made: a third tilt is "next", in the model and for the agent
        assert_eq!(d.effective(&b, PourAction::Tilt(60.0)), PourAction::Next);
        let s = b.iter().position(|&p| p > 0.0).unwrap();
        let t = d.pomdp.transition(tilt);
        let n = d.pomdp.transition(next);
        assert_eq!(
            t.row_iter(s).collect::<Vec<_>>(),
            n.row_iter(s).collect::<Vec<_>>()
        );
        assert_eq!(d.pomdp.reward(s, tilt), d.pomdp.reward(s, next));
        // without the count a tilt that pours nothing stays where it is (a self-loop)
        let s0 = plain
            .initial_belief()
            .iter()
            .position(|&p| p > 0.0)
            .unwrap();
        let zero = plain.action_index(&PourAction::Tilt(0.0));
        let row: Vec<_> = plain.pomdp.transition(zero).row_iter(s0).collect();
        assert!(
            row.len() == 1 && row[0].0 == s0 && (row[0].1 - 1.0).abs() < 1e-12,
            "{row:?}"
        );
    }

    #[test]
    fn potential_shaping_telescopes_to_the_generative_return() {
        // moving on twice from an empty receiver 0: the generative return is −100 − γ·100; the
        // potential-shaped one is that minus Φ(s₀) = −100
        let d = small(TaskKind::EqualSplit, 0, Shaping::Potential);
        let m = &d.pomdp;
        let g = m.discount();
        let next = m.n_actions() - 1;
        let s0 = d.initial_belief().iter().position(|&p| p > 0.0).unwrap();
        let s1 = m.transition(next).row_iter(s0).next().unwrap().0;
        let shaped = m.reward(s0, next) + g * m.reward(s1, next);
        assert!(
            (shaped - (-100.0 - g * 100.0 + 100.0)).abs() < 1e-9,
            "{shaped}"
        );
        // the old shaping pays nothing for moving on
        let old = small(TaskKind::EqualSplit, 0, Shaping::ErrorDecrease);
        assert_eq!(old.pomdp.reward(s0, next), 0.0);
        // a pour pays minus its cost plus the change of potential
        let tilt = d.action_index(&PourAction::Tilt(60.0));
        let expected: f64 = -d.grid.model.scenario().pour_cost
            + m.transition(tilt)
                .row_iter(s0)
                .map(|(s2, q)| q * g * d.grid.potential(s2))
                .sum::<f64>()
            - d.grid.potential(s0);
        assert!((m.reward(s0, tilt) - expected).abs() < 1e-9);
        assert!(Shaping::from_name("potential").is_ok() && Shaping::from_name("x").is_err());
    }

    #[test]
    fn interpolation_splits_between_neighbours() {
        let g = [0.0, 10.0, 20.0];
        assert_eq!(split(&g, 15.0), [(1, 0.5), (2, 0.5)]);
        assert_eq!(split(&g, -3.0)[0], (0, 1.0));
        assert_eq!(split(&g, 25.0)[0], (2, 1.0));
    }
}
