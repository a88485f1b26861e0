//! Algorithms 1–4 of the paper, on the kernel's tabular model and Bayes filter.

use barkeep_pomdp::belief::update_belief;
use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::TabularPomdp;
use rand::Rng;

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

fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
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
/// on `centre_deg` (the angle that pours what was poured), then `s'` from `trn(a)` and `o'` from
/// `obs(a)`, estimate the new belief with [`state_estimator`] from `b0`, and keep it when its
/// distance to the first kept belief and to the last one both exceed ε. `b0` is the first belief
/// kept.
pub fn belief_sampling(
    model: &TabularPomdp,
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
    let mut kept = vec![b0.to_vec()];
    let mut draws = 0;
    while kept.len() < cfg.samples && draws < cfg.max_draws {
        draws += 1;
        let a = draw(&a_pmf, rng.random());
        let s0 = draw(
            &b0.iter().copied().enumerate().collect::<Vec<_>>(),
            rng.random(),
        );
        let trn: Vec<(usize, f64)> = model.transition(a).row_iter(s0).collect();
        let s2 = draw(&trn, rng.random());
        let obs: Vec<(usize, f64)> = model.observation(a).row_iter(s2).collect();
        let o = draw(&obs, rng.random());
        let b_new = state_estimator(model, b0, a, o)?;
        let arg1 = l1(&kept[0], &b_new);
        let arg2 = if kept.len() > 1 {
            l1(&kept[kept.len() - 1], &b_new)
        } else {
            f64::INFINITY
        };
        if arg1.min(arg2) > cfg.epsilon {
            kept.push(b_new);
        }
    }
    Ok(kept)
}

/// Algorithm 2, the state estimator of eq. (4):
/// `b'(s') = P(o' | s', a) Σ_s P(s' | a, s) b(s) / P(o' | a, b)` — the kernel's exact Bayes
/// update.
pub fn state_estimator(model: &TabularPomdp, b: &[f64], a: usize, o: usize) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    update_belief(model, b, a, o, &mut out)?;
    Ok(out)
}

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

/// Algorithm 4, find the optimal action: the action whose value vector scores highest at `b`.
pub fn find_action(b: &[f64], value: &[Vec<f64>]) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (a, v) in value.iter().enumerate() {
        let x: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
        if x > best.1 {
            best = (a, x);
        }
    }
    best.0
}

/// The value of tilting to any real `angle` at belief `b`: the expected reward of Definition 4
/// plus the discounted value of what follows under `vf` — the objective the continuous
/// refinement maximises.
pub fn q_value(paper: &PaperPomdp, vf: &ValueFunction, b: &[f64], angle: f64) -> f64 {
    let immediate: f64 = b
        .iter()
        .enumerate()
        .filter(|(_, &p)| p > 0.0)
        .map(|(s, &p)| p * paper.reward(s, angle))
        .sum();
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
    fn golden_section_finds_a_maximum() {
        let x = golden_max(0.0, 4.0, 1e-10, |x| -(x - 1.234_567).powi(2));
        assert!((x - 1.234_567).abs() < 1e-8);
    }

    #[test]
    fn find_action_takes_the_best() {
        let v = vec![vec![0.0, 1.0], vec![2.0, 0.0], vec![1.0, 1.0]];
        assert_eq!(find_action(&[0.9, 0.1], &v), 1);
        assert_eq!(find_action(&[0.1, 0.9], &v), 2);
    }
}
