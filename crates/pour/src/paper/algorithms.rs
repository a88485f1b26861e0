//! Algorithms 1–4 of the paper, on the kernel's tabular model and Bayes filter.

use std::collections::HashMap;

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::TabularPomdp;
use rand::Rng;
use serde::Serialize;

use super::pomdp::PaperPomdp;
use crate::error::{PourError, Result};

/// Parameters of Algorithm 1.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SamplingConfig {
    /// N: how many beliefs to keep.
    pub samples: usize,
    /// σ of the Gaussian action pmf, in degrees.
    pub sigma_deg: f64,
    /// ε: a new belief is kept when it is farther than this (L1) from those it is compared with.
    pub epsilon: f64,
    /// How many candidates to draw at most before giving up on reaching N.
    pub max_draws: usize,
}

impl Default for SamplingConfig {
    /// N = 30, σ = 5°, ε = 0.001 (the paper's), at most 3000 draws.
    fn default() -> Self {
        SamplingConfig {
            samples: 30,
            sigma_deg: 5.0,
            epsilon: 0.001,
            max_draws: 3000,
        }
    }
}

/// A belief by its support: (state, mass), sorted by state.
pub type SparseBelief = Vec<(usize, f64)>;

/// The L1 distance of two beliefs given by their sorted supports.
fn l1_sparse(a: &[(usize, f64)], b: &[(usize, f64)]) -> f64 {
    let (mut i, mut j, mut d) = (0, 0, 0.0);
    while i < a.len() || j < b.len() {
        match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) if x.0 == y.0 => {
                d += (x.1 - y.1).abs();
                i += 1;
                j += 1;
            }
            (Some(x), Some(y)) if x.0 < y.0 => {
                d += x.1.abs();
                i += 1;
            }
            (Some(_), Some(y)) | (None, Some(y)) => {
                d += y.1.abs();
                j += 1;
            }
            (Some(x), None) => {
                d += x.1.abs();
                i += 1;
            }
            (None, None) => break,
        }
    }
    d
}

fn draw(pmf: &[(usize, f64)], u: f64) -> usize {
    let total: f64 = pmf.iter().map(|e| e.1).sum();
    let mut t = u * total;
    for &(i, p) in pmf {
        if t < p {
            return i;
        }
        t -= p;
    }
    pmf.last().map_or(0, |e| e.0)
}

/// Algorithm 1, belief sampling: draw an action from a Gaussian pmf over the action grid centred
/// on `centre_deg`, then `s'` from `trn(a)` and `o'` from `obs(s')`, estimate the new belief from
/// `b0` with Algorithm 2 ([`PaperPomdp::estimate`]), and keep it when its distance to the first
/// kept belief and to the last one both exceed ε. `b0` is the first belief kept.
pub fn belief_sampling(
    paper: &PaperPomdp,
    b0: &[f64],
    centre_deg: f64,
    cfg: &SamplingConfig,
    rng: &mut SimRng,
) -> Result<Vec<Vec<f64>>> {
    if cfg.samples == 0 || cfg.sigma_deg.is_nan() || cfg.sigma_deg <= 0.0 {
        return Err(PourError::invalid(
            "belief sampling",
            "needs N ≥ 1 and σ > 0",
        ));
    }
    let a_pmf: Vec<(usize, f64)> = paper
        .angles()
        .iter()
        .enumerate()
        .map(|(i, &x)| (i, (-0.5 * ((x - centre_deg) / cfg.sigma_deg).powi(2)).exp()))
        .collect();
    // the rows and the beliefs repeat from draw to draw: each is computed once
    let n_actions = paper.angles().len();
    let mut rows: Vec<Option<Vec<(usize, f64)>>> = vec![None; n_actions];
    let mut obs_rows: HashMap<usize, Vec<(usize, f64)>> = HashMap::new();
    let mut estimates: HashMap<(usize, usize), Option<SparseBelief>> = HashMap::new();
    let mut kept: Vec<SparseBelief> = vec![support(b0)];
    let mut draws = 0;
    while kept.len() < cfg.samples && draws < cfg.max_draws {
        draws += 1;
        let a = draw(&a_pmf, rng.random());
        let angle = paper.angles()[a];
        let row = rows[a].get_or_insert_with(|| paper.transition_row(angle));
        let s2 = draw(row, rng.random());
        let obs = obs_rows
            .entry(s2)
            .or_insert_with(|| paper.observation_row(s2));
        let o = draw(obs, rng.random());
        let b_new = match estimates.entry((a, o)) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => e.insert(paper.posterior(angle, o)),
        };
        let Some(b_new) = b_new.as_ref() else {
            return Err(PourError::invalid(
                "belief sampling",
                format!("the model drew observation {o} it gives no probability after {angle}°"),
            ));
        };
        let arg1 = l1_sparse(&kept[0], b_new);
        let arg2 = if kept.len() > 1 {
            l1_sparse(&kept[kept.len() - 1], b_new)
        } else {
            f64::INFINITY
        };
        if arg1.min(arg2) > cfg.epsilon {
            kept.push(b_new.clone());
        }
    }
    let n = paper.levels().len();
    Ok(kept
        .into_iter()
        .map(|sparse| {
            let mut b = vec![0.0; n];
            for (s, p) in sparse {
                b[s] = p;
            }
            b
        })
        .collect())
}

// Algorithm 2, the state estimator of eq. (4), is [`PaperPomdp::estimate`]: it takes any real
// angle (the first pour's is off the grid), and agrees with the kernel's Bayes update on grid
// angles (a test in `paper::pomdp`).

/// The value function Algorithm 3 leaves: alpha vectors over the states, one per sampled belief
/// (a single zero vector when no stage follows the decision).
#[derive(Debug, Clone, PartialEq)]
pub struct ValueFunction {
    /// The vectors.
    pub alphas: Vec<Vec<f64>>,
    /// Sweeps made.
    pub iterations: usize,
}

impl ValueFunction {
    /// `max_α α · b`.
    pub fn value(&self, b: &[f64]) -> f64 {
        self.alphas
            .iter()
            .map(|a| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>())
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// For observation `o`, the alpha vector maximising `Σ_s' pred(s') O(o | s', a) α(s')`.
fn best_alpha(
    model: &TabularPomdp,
    a: usize,
    o: usize,
    pred: Option<&[f64]>,
    alphas: &[Vec<f64>],
) -> (usize, f64) {
    let (cols, vals) = model.observation_t(a).row(o);
    let mut best = (0, f64::NEG_INFINITY);
    for (i, alpha) in alphas.iter().enumerate() {
        let v: f64 = cols
            .iter()
            .zip(vals)
            .map(|(&s2, &q)| q * alpha[s2 as usize] * pred.map_or(1.0, |p| p[s2 as usize]))
            .sum();
        if v > best.1 {
            best = (i, v);
        }
    }
    best
}

/// The backed-up vector of action `a` at belief `b`:
/// `value(a) = R_a + γ Σ_o T_a O_a α*_o`, with `α*_o` the best of `alphas` for each observation
/// `b` can produce (any fixed choice for the others, which carry no weight at `b`).
pub fn backup(model: &TabularPomdp, b: &[f64], a: usize, alphas: &[Vec<f64>]) -> Vec<f64> {
    let ns = model.n_states();
    let t = model.transition(a);
    let mut out = vec![0.0; ns];
    let future_is_zero = alphas.iter().all(|v| v.iter().all(|&x| x == 0.0));
    if !future_is_zero {
        let mut pred = vec![0.0; ns];
        for (s, &p) in b.iter().enumerate() {
            if p > 0.0 {
                for (s2, q) in t.row_iter(s) {
                    pred[s2] += p * q;
                }
            }
        }
        // u(s') = Σ_o O(o | s', a) α*_o(s'), needed only where some state can go
        let (tt, om) = (model.transition_t(a), model.observation(a));
        let mut u = vec![0.0; ns];
        let mut choice: Vec<Option<usize>> = vec![None; model.n_observations()];
        for (s2, u2) in u.iter_mut().enumerate() {
            if tt.row(s2).0.is_empty() {
                continue;
            }
            for (o, q) in om.row_iter(s2) {
                let i = *choice[o].get_or_insert_with(|| {
                    let likely = model
                        .observation_t(a)
                        .row_iter(o)
                        .any(|(x, _)| pred[x] > 0.0);
                    best_alpha(model, a, o, likely.then_some(&pred[..]), alphas).0
                });
                *u2 += q * alphas[i][s2];
            }
        }
        t.mul_vec(&u, &mut out);
    }
    let g = model.discount();
    for (s, x) in out.iter_mut().enumerate() {
        *x = model.reward(s, a) + g * *x;
    }
    out
}

/// Algorithm 3, value iteration over the sampled beliefs, for `stages` stages after the current
/// decision: starting from a zero value (nothing happens after the last pour), each sweep backs up
/// every sampled belief over every action and observation and keeps, per belief, the best
/// backed-up vector. The decision itself is then backed up against the result
/// (see [`backup`] and [`find_action`]).
pub fn value_iteration(
    model: &TabularPomdp,
    beliefs: &[Vec<f64>],
    stages: usize,
) -> Result<ValueFunction> {
    let mut alphas: Vec<Vec<f64>> = vec![vec![0.0; model.n_states()]];
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    for _ in 0..stages {
        let mut next: Vec<Vec<f64>> = Vec::with_capacity(beliefs.len());
        for b in beliefs {
            let mut best: Option<(f64, Vec<f64>)> = None;
            for a in 0..model.n_actions() {
                let v = backup(model, b, a, &alphas);
                let x = dot(&v, b);
                if best.as_ref().is_none_or(|(bx, _)| x > *bx) {
                    best = Some((x, v));
                }
            }
            if let Some((_, v)) = best {
                if !next.contains(&v) {
                    next.push(v);
                }
            }
        }
        alphas = next;
    }
    Ok(ValueFunction {
        alphas,
        iterations: stages,
    })
}

/// One vector of the point-based value function and the grid action it backs up.
#[derive(Debug, Clone, PartialEq)]
pub struct PointVector {
    /// The action (index into the grid).
    pub action: usize,
    /// The vector over states; `None` when nothing follows the decision, where it is the
    /// action's reward vector `R(·, a)` (kept implicit: the value at a belief is then a sum over
    /// the belief's support only).
    pub alpha: Option<Vec<f64>>,
}

/// The states a belief gives mass to, with their mass.
pub fn support(b: &[f64]) -> Vec<(usize, f64)> {
    b.iter()
        .copied()
        .enumerate()
        .filter(|e| e.1 > 0.0)
        .collect()
}

impl PointVector {
    /// `α · b`, for a belief given by its [`support`].
    pub fn value(&self, paper: &PaperPomdp, support: &[(usize, f64)]) -> f64 {
        match &self.alpha {
            Some(alpha) => support.iter().map(|&(s, p)| p * alpha[s]).sum(),
            None => support
                .iter()
                .map(|&(s, p)| p * paper.grid_reward(s, self.action))
                .sum(),
        }
    }
}

/// Algorithm 3's decision stage: at each sampled belief, the action whose backed-up vector
/// (against `future`, the value of the stages that follow) scores highest there, and that
/// vector. This is the value function PBVI keeps: defined by the sampled beliefs, used at any
/// other belief through [`find_action`]. `model` is needed only when stages follow.
pub fn point_based_decision(
    paper: &PaperPomdp,
    model: Option<&TabularPomdp>,
    beliefs: &[Vec<f64>],
    future: &ValueFunction,
) -> Result<Vec<PointVector>> {
    let mut out: Vec<PointVector> = Vec::with_capacity(beliefs.len());
    for b in beliefs {
        let sup = support(b);
        if future.iterations == 0 {
            // the reward vectors, compared on the belief's support without building them
            // (building every action's vector through `backups_at` makes the default
            // `reproduce` 1.5× slower: 5.7 s against 3.7 s)
            let mut best = (f64::NEG_INFINITY, 0);
            for a in 0..paper.angles().len() {
                let x: f64 = sup.iter().map(|&(s, p)| p * paper.grid_reward(s, a)).sum();
                if x > best.0 {
                    best = (x, a);
                }
            }
            let v = PointVector {
                action: best.1,
                alpha: None,
            };
            if !out.contains(&v) {
                out.push(v);
            }
            continue;
        }
        let mut best: Option<(f64, PointVector)> = None;
        for v in backups_at(paper, model, b, future)? {
            let x = v.value(paper, &sup);
            if best.as_ref().is_none_or(|(bx, _)| x > *bx) {
                best = Some((x, v));
            }
        }
        if let Some((_, v)) = best {
            if !out.contains(&v) {
                out.push(v);
            }
        }
    }
    Ok(out)
}

/// Every action's backed-up vector at one belief `b` (against `future`): what Algorithm 3's
/// backup gives when it is made at the actual belief rather than at the sampled ones. When
/// nothing follows, the sampled beliefs then play no part in the decision.
pub fn backups_at(
    paper: &PaperPomdp,
    model: Option<&TabularPomdp>,
    b: &[f64],
    future: &ValueFunction,
) -> Result<Vec<PointVector>> {
    (0..paper.angles().len())
        .map(|a| {
            if future.iterations == 0 {
                return Ok(PointVector {
                    action: a,
                    alpha: None,
                });
            }
            let model = model.ok_or_else(|| {
                PourError::invalid("value iteration", "stages follow but no tabular model")
            })?;
            Ok(PointVector {
                action: a,
                alpha: Some(backup(model, b, a, &future.alphas)),
            })
        })
        .collect()
}

/// How to read Algorithm 4's pseudocode, whose `prev_action_value` is set to 0 and never
/// updated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum FindActionReading {
    /// What its prose says ("find the maximum value of actions"): the action of highest value,
    /// `prev_action_value` updated with each better action. The default.
    Argmax,
    /// The pseudocode as printed: the last action (in grid order) whose value exceeds 0; none
    /// when no action's value is positive.
    Literal,
}

/// Algorithm 4, find the optimal action at belief `b`: over the actions in grid order, the value
/// of action `a` is the best `α · b` of the vectors `vectors` backs up for `a` (actions no
/// sampled belief chose have no value); the reading picks among them. `None` when the literal
/// reading finds no positive value, or no vector is given.
pub fn find_action(
    paper: &PaperPomdp,
    b: &[f64],
    vectors: &[PointVector],
    reading: FindActionReading,
) -> Option<usize> {
    let mut value: Vec<Option<f64>> = vec![None; paper.angles().len()];
    let sup = support(b);
    for v in vectors {
        let x = v.value(paper, &sup);
        let e = &mut value[v.action];
        if e.is_none_or(|y| x > y) {
            *e = Some(x);
        }
    }
    let mut prev_action_value = match reading {
        FindActionReading::Argmax => f64::NEG_INFINITY,
        FindActionReading::Literal => 0.0,
    };
    let mut taken = None;
    for (a, v) in value.iter().enumerate() {
        let Some(action_value) = *v else { continue };
        if action_value > prev_action_value {
            taken = Some(a);
            if reading == FindActionReading::Argmax {
                prev_action_value = action_value;
            }
        }
    }
    taken
}

/// The value of tilting to any real `angle` at belief `b`: the expected reward of Definition 4
/// plus the discounted value of what follows under `vf` — the objective the continuous
/// refinement maximises.
/// The belief is given by its [`support`].
pub fn q_value(paper: &PaperPomdp, vf: &ValueFunction, b: &[(usize, f64)], angle: f64) -> f64 {
    let immediate: f64 = b.iter().map(|&(s, p)| p * paper.reward(s, angle)).sum();
    if vf.iterations == 0 {
        return immediate;
    }
    let pred = paper.transition_row(angle);
    // Σ_o max_α Σ_s' pred(s') O(o | s') α(s')
    let mut per_obs: std::collections::BTreeMap<usize, Vec<f64>> =
        std::collections::BTreeMap::new();
    for &(s2, p) in &pred {
        for (o, q) in paper.observation_row(s2) {
            let e = per_obs
                .entry(o)
                .or_insert_with(|| vec![0.0; vf.alphas.len()]);
            for (x, alpha) in e.iter_mut().zip(&vf.alphas) {
                *x += p * q * alpha[s2];
            }
        }
    }
    let future: f64 = per_obs
        .values()
        .map(|v| v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        .sum();
    immediate + paper.config().discount * future
}

/// Golden-section search for the maximum of `f` on `[lo, hi]`, to `tol`.
pub fn golden_max(mut lo: f64, mut hi: f64, tol: f64, f: impl Fn(f64) -> f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = hi - r * (hi - lo);
    let mut d = lo + r * (hi - lo);
    let (mut fc, mut fd) = (f(c), f(d));
    while hi - lo > tol {
        if fc >= fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - r * (hi - lo);
            fc = f(c);
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + r * (hi - lo);
            fd = f(d);
        }
    }
    (lo + hi) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_l1_is_the_l1_distance() {
        let a = [(0, 0.5), (3, 0.5)];
        let b = [(1, 0.25), (3, 0.75)];
        assert!((l1_sparse(&a, &b) - 1.0).abs() < 1e-15);
        assert_eq!(l1_sparse(&a, &a), 0.0);
        assert!((l1_sparse(&a, &[]) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn golden_section_finds_a_maximum() {
        let x = golden_max(0.0, 4.0, 1e-10, |x| -(x - 1.234_567).powi(2));
        assert!((x - 1.234_567).abs() < 1e-8);
    }

    #[test]
    fn find_action_readings_differ() {
        use super::super::pomdp::PaperPomdpConfig;
        use super::super::pouring::F;
        let paper = PaperPomdp::new(PaperPomdpConfig::default(), F, None).unwrap();
        let mut b = vec![0.0; paper.levels().len()];
        b[paper.cell_of(20.0)] = 1.0;
        let vectors: Vec<PointVector> = (0..paper.angles().len())
            .map(|action| PointVector {
                action,
                alpha: None,
            })
            .collect();
        let best = find_action(&paper, &b, &vectors, FindActionReading::Argmax).unwrap();
        let x = paper.angles()[best];
        assert!((F.poured(x) - 20.0).abs() < 1.0, "{x}");
        // the printed loop keeps the last action of positive value: a steeper one
        let last = find_action(&paper, &b, &vectors, FindActionReading::Literal).unwrap();
        assert!(last > best, "{last} vs {best}");
        let sup = support(&b);
        assert!(vectors[last].value(&paper, &sup) > 0.0);
        assert!(vectors[last + 1].value(&paper, &sup) <= 0.0);
        assert_eq!(
            find_action(&paper, &b, &[], FindActionReading::Argmax),
            None
        );
    }
}
