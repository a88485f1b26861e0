//! The greedy rule on the exact grid belief: move on when the posterior median shortfall is
//! within tolerance; otherwise tilt so that the glass keeps the wanted remaining volume at its
//! posterior median, or, while the belief is wide and pours are left, at a cautious quantile (an
//! under-pour that teaches the filter).

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;
use barkeep_pomdp::Generative;

use super::PlannerConfig;
use crate::error::{PourError, Result};
use crate::latent::filter::{PourBelief, PourFilter};
use crate::latent::{LatentPour, PourAction, PourObs, PourState};

/// The weighted `q`-quantile of `values` (weights need not be normalised); NaN for no values.
pub fn weighted_quantile(values: &[f64], weights: &[f64], q: f64) -> f64 {
    if values.is_empty() || values.len() != weights.len() {
        return f64::NAN;
    }
    values[quantile_index(values, weights, q)]
}

/// The index of the weighted `q`-quantile of `values` (both slices non-empty, of one length).
pub(crate) fn quantile_index(values: &[f64], weights: &[f64], q: f64) -> usize {
    let mut idx: Vec<usize> = (0..values.len()).collect();
    idx.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let total: f64 = weights.iter().sum();
    let mut acc = 0.0;
    for &i in &idx {
        acc += weights[i];
        if acc >= q * total {
            return i;
        }
    }
    idx[idx.len() - 1]
}

/// The tilt that leaves `keep[i]` in the glass of the state `i` at the `q`-quantile of `keep`.
pub(crate) fn angle_to_keep(
    model: &LatentPour,
    states: &[PourState],
    keep: &[f64],
    weights: &[f64],
    q: f64,
) -> f64 {
    let i = quantile_index(keep, weights, q);
    let v = states[i].volume;
    model
        .scenario()
        .model
        .angle_for(v, v - keep[i])
        .clamp(0.0, model.scenario().model.max_tilt())
}

/// The greedy rule on a belief (states sharing receiver and pour count). An empty belief moves
/// on.
pub fn greedy_action(
    model: &LatentPour,
    states: &[PourState],
    weights: &[f64],
    config: &PlannerConfig,
) -> PourAction {
    let sc = model.scenario();
    let Some(s0) = states.first() else {
        return PourAction::Next;
    };
    if model.is_terminal(s0) || s0.pours >= sc.max_pours || states.len() != weights.len() {
        return PourAction::Next;
    }
    let short: Vec<f64> = states
        .iter()
        .map(|s| 100.0 * (s.target - s.content) / sc.error_scale(s.target))
        .collect();
    if weighted_quantile(&short, weights, 0.5) < config.stop_tolerance_pct {
        return PourAction::Next;
    }
    let keep: Vec<f64> = states
        .iter()
        .map(|s| s.volume - (s.target - s.content).max(0.0))
        .collect();
    let lo = weighted_quantile(&keep, weights, 0.1);
    let hi = weighted_quantile(&keep, weights, 0.9);
    let scale = weighted_quantile(
        &states
            .iter()
            .map(|s| sc.error_scale(s.target))
            .collect::<Vec<_>>(),
        weights,
        0.5,
    );
    let pours_left = sc.max_pours - s0.pours;
    // wide belief: cautious while pours are left, bolder as they run out, the median at the last
    let q = if hi - lo <= 0.02 * scale || pours_left <= 1 {
        0.5
    } else if pours_left == 2 {
        0.5 + 0.5 * (config.cautious_quantile - 0.5)
    } else {
        config.cautious_quantile
    };
    PourAction::Tilt(angle_to_keep(model, states, &keep, weights, q))
}

/// The greedy rule on the grid filter's belief.
pub struct GreedyAgent<'m> {
    model: &'m LatentPour,
    filter: PourFilter<'m>,
    belief: PourBelief,
    config: PlannerConfig,
}

impl<'m> GreedyAgent<'m> {
    /// An agent with `config.particles` grid points.
    pub fn new(model: &'m LatentPour, config: PlannerConfig) -> Result<Self> {
        let filter = PourFilter::new(model, config.particles)?;
        Ok(GreedyAgent {
            model,
            belief: filter.prior(),
            filter,
            config,
        })
    }

    /// The current belief.
    pub fn belief(&self) -> &PourBelief {
        &self.belief
    }

    /// The grid filter it updates its belief with.
    pub fn filter(&self) -> &PourFilter<'m> {
        &self.filter
    }

    /// The rule's action at `belief` (its own, or one it is simulated on).
    pub fn action_at(&self, belief: &PourBelief) -> PourAction {
        greedy_action(self.model, &belief.particles, &belief.weights, &self.config)
    }
}

impl Agent<PourAction, PourObs> for GreedyAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        Ok(self.action_at(&self.belief))
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        self.belief = self.filter.step(&self.belief, a, o)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::Scenario;

    #[test]
    fn quantiles() {
        let v = [3.0, 1.0, 2.0, 4.0];
        let w = [1.0, 1.0, 1.0, 1.0];
        assert_eq!(weighted_quantile(&v, &w, 0.5), 2.0);
        assert_eq!(weighted_quantile(&v, &w, 1.0), 4.0);
        assert_eq!(weighted_quantile(&v, &[0.0, 0.0, 0.0, 1.0], 0.1), 4.0);
        assert!(weighted_quantile(&[], &[], 0.5).is_nan());
    }

    #[test]
    fn the_greedy_rule_pours_the_known_share_and_then_moves_on() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let s = model.start(300.0, 0.0, 0.0);
        let a = greedy_action(&model, &[s], &[1.0], &PlannerConfig::default());
        let PourAction::Tilt(angle) = a else {
            panic!("{a:?}")
        };
        assert!((model.scenario().model.poured(300.0, angle) - 150.0).abs() < 1e-6);
        let poured = model.after_pour(&s, 150.0, angle);
        assert_eq!(
            greedy_action(&model, &[poured], &[1.0], &PlannerConfig::default()),
            PourAction::Next
        );
    }
}
