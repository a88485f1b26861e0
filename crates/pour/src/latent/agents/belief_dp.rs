//! The later receivers solved exactly: once the robot has left receiver 0, nothing it does or
//! reads teaches it more about V0, and the rest of the state is seen. So from there on the
//! belief MDP is a fully observed problem whose rewards are averaged over a posterior that no
//! step changes, and dynamic programming solves it exactly, up to the approximations the
//! known-V0 optimum makes too (its volume grid, its quadrature of the actuator's noise) and two
//! of its own: the posterior merged into [`TARGET_BINS`] bins, and the volume held taken from the
//! encoders' angle (σ = 0.02°) as if it were the reached one.
//!
//! Why the posterior stops changing: after the first pour that comes out, the held glass holds
//! what it can at the reached angle whatever V0 was, so every later pour is the same under every
//! V0 the filter still weighs, and a later receiver's readings teach only its own bias. Only
//! receiver 0's readings (and the tilts into it that poured nothing) speak of V0
//! (`latent::floor` makes the same argument for match-first, whose receiver 0 is the given
//! pour). The volume held follows from the encoders' angles, and each receiver's content from
//! the volume held on reaching it.
//!
//! [`BeliefDpAgent`] runs another agent (the greedy rule or PFT) while the posterior can still
//! change. On reaching receiver 1 (match-first: at once) it hands over to the programme of
//! [`KnownV0Optimum::posterior`]: the known-V0 optimum's dynamic programme over (receiver,
//! volume held, content, pours used), with each receiver's error its expectation under the
//! posterior of its target (equal split's V0/K, match-first's first content; fixed serving's is
//! the serving and needs none). If the filter's volume held is spread on reaching receiver 1
//! (a weighed V0 under which receiver 0 got nothing), the state is not seen: the first agent
//! goes on, and the hand-over waits for a receiver reached with the volume held seen (from then
//! on no step can tell the weighed V0 apart, so the premise holds again).

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;

use super::optimum::{KnownV0Optimum, ReceiverDp};
use super::{BoxedAgent, PlannerConfig};
use crate::error::{PourError, Result};
use crate::latent::filter::{PourBelief, PourFilter};
use crate::latent::{LatentPour, PourAction, PourObs};

/// The most distinct targets the programme averages over: the posterior's values are merged
/// into this many bins of equal weight.
pub const TARGET_BINS: usize = 128;

/// The largest weighted standard deviation of the filter's volume held (mL) at which the state
/// counts as seen.
pub const SEEN_SPREAD_ML: f64 = 0.5;

/// The weighted mean and standard deviation of `x`.
fn mean_sd(x: impl Iterator<Item = f64> + Clone, w: &[f64]) -> (f64, f64) {
    let total: f64 = w.iter().sum();
    let mean = x.clone().zip(w).map(|(x, w)| x * w).sum::<f64>() / total;
    let var = x.zip(w).map(|(x, w)| w * (x - mean).powi(2)).sum::<f64>() / total;
    (mean, var.max(0.0).sqrt())
}

/// `values` weighted by `weights`, merged into at most `bins` bins of equal weight (sorted by
/// value; each bin its weighted mean and its weight). Zero weights are dropped.
pub fn equal_mass_bins(values: &[f64], weights: &[f64], bins: usize) -> Vec<(f64, f64)> {
    let mut idx: Vec<usize> = (0..values.len().min(weights.len()))
        .filter(|&i| weights[i] > 0.0)
        .collect();
    idx.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let total: f64 = idx.iter().map(|&i| weights[i]).sum();
    let bins = bins.max(1);
    let mut out = Vec::with_capacity(bins);
    let (mut acc, mut mass, mut sum) = (0.0, 0.0, 0.0);
    for &i in &idx {
        mass += weights[i];
        sum += weights[i] * values[i];
        acc += weights[i];
        if acc >= total * (out.len() + 1) as f64 / bins as f64 {
            out.push((sum / mass, mass));
            (mass, sum) = (0.0, 0.0);
        }
    }
    if mass > 0.0 {
        out.push((sum / mass, mass));
    }
    out
}

/// Another agent while the posterior over V0 can change, then the exact programme.
pub struct BeliefDpAgent<'m> {
    model: &'m LatentPour,
    filter: PourFilter<'m>,
    belief: PourBelief,
    first: Option<BoxedAgent<'m>>,
    dp: Option<KnownV0Optimum<'m>>,
    /// The receiver the programme last solved, and its values.
    current: Option<(usize, ReceiverDp)>,
}

impl<'m> BeliefDpAgent<'m> {
    /// The agent: `first` acts on receiver 0 (it observes every step until the hand-over).
    pub fn new(
        model: &'m LatentPour,
        config: &PlannerConfig,
        first: BoxedAgent<'m>,
    ) -> Result<Self> {
        let filter = PourFilter::new(model, config.particles)?;
        Ok(BeliefDpAgent {
            model,
            belief: filter.prior(),
            filter,
            first: Some(first),
            dp: None,
            current: None,
        })
    }

    /// The agent's belief (its own grid filter's).
    pub fn belief(&self) -> &PourBelief {
        &self.belief
    }

    /// Whether the programme has taken over.
    pub fn handed_over(&self) -> bool {
        self.dp.is_some()
    }

    /// The volume held as the belief has it, and its spread (mL).
    fn volume_held(&self) -> (f64, f64) {
        mean_sd(
            self.belief.particles.iter().map(|s| s.volume),
            &self.belief.weights,
        )
    }

    /// The volume held on reaching the current receiver: `volume` (the volume held now) and
    /// what the receiver already holds (nothing, on arriving).
    fn arrival(&self, volume: f64) -> f64 {
        let (content, _) = mean_sd(
            self.belief.particles.iter().map(|s| s.content),
            &self.belief.weights,
        );
        volume + content
    }

    /// Hands over to the programme if the robot has left receiver 0 and the volume held is seen.
    fn maybe_hand_over(&mut self) -> Result<()> {
        let Some(s0) = self.belief.particles.first().copied() else {
            return Ok(());
        };
        if self.dp.is_some() || s0.glass == 0 || s0.glass >= self.model.scenario().glasses {
            return Ok(());
        }
        let (volume, spread) = self.volume_held();
        if spread.is_nan() || spread > SEEN_SPREAD_ML || self.first.is_none() {
            return Ok(());
        }
        let targets: Vec<f64> = self.belief.particles.iter().map(|s| s.target).collect();
        let bins = equal_mass_bins(&targets, &self.belief.weights, TARGET_BINS);
        self.dp = Some(KnownV0Optimum::posterior(
            self.model,
            s0.glass,
            self.arrival(volume),
            &bins,
        )?);
        self.first = None;
        Ok(())
    }
}

impl Agent<PourAction, PourObs> for BeliefDpAgent<'_> {
    type Error = PourError;

    fn act(&mut self, rng: &mut SimRng) -> Result<PourAction> {
        self.maybe_hand_over()?;
        let Some(dp) = &self.dp else {
            return match &mut self.first {
                Some(first) => first.act(rng),
                None => Ok(PourAction::Next),
            };
        };
        let Some(s0) = self.belief.particles.first().copied() else {
            return Ok(PourAction::Next);
        };
        let (volume, _) = self.volume_held();
        if self.current.as_ref().map(|(g, _)| *g) != Some(s0.glass) {
            let values = dp.solve_receiver(s0.glass, self.arrival(volume));
            self.current = Some((s0.glass, values));
        }
        let Some((_, values)) = &self.current else {
            return Ok(PourAction::Next);
        };
        Ok(dp.best_action(values, s0.glass, s0.pours, volume).0)
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, rng: &mut SimRng) -> Result<()> {
        self.belief = self.filter.step(&self.belief, a, o)?;
        if let Some(first) = &mut self.first {
            first.observe(a, o, rng)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::agents::GreedyAgent;
    use crate::latent::env::{EpisodeSetup, PourEnv, Sensing};
    use crate::latent::world::GeometricWorld;
    use crate::latent::TaskKind;
    use barkeep_pomdp::rng::rng_for;
    use barkeep_pomdp::sim::Environment;

    /// Runs the greedy rule then the programme through episodes: the filter's posterior over V0
    /// does not move after the hand-over, the hand-over happens on reaching receiver 1, and the
    /// receivers the programme pours end near their targets.
    #[test]
    fn after_receiver_0_nothing_teaches_the_filter_about_v0_and_the_programme_pours() {
        for task in [TaskKind::EqualSplit, TaskKind::FixedServing] {
            let model = crate::latent::test_model(task, 3);
            let config = PlannerConfig {
                particles: 400,
                ..Default::default()
            };
            for seed in 0..4u64 {
                let setup = EpisodeSetup::draw(&model, seed);
                let world = GeometricWorld::new(&model, setup.v0);
                let mut env = PourEnv::new(&model, world, setup, Sensing::Noisy);
                let greedy = Box::new(GreedyAgent::new(&model, config.clone()).unwrap());
                let mut agent = BeliefDpAgent::new(&model, &config, greedy).unwrap();
                let mut rng = rng_for(seed, 3);
                let mut at_hand_over: Option<Vec<f64>> = None;
                let mut steps_after = 0;
                while !env.is_terminal() {
                    let a = agent.act(&mut rng).unwrap();
                    let glass = agent.belief().particles[0].glass;
                    assert_eq!(agent.handed_over(), glass >= 1, "{task:?} seed {seed}");
                    let st = env.step(&a, &mut rng).unwrap();
                    agent.observe(&a, &st.observation, &mut rng).unwrap();
                    let w = agent.belief().weights.clone();
                    match &at_hand_over {
                        None if agent.handed_over() => at_hand_over = Some(w),
                        None => {}
                        Some(w0) => {
                            steps_after += 1;
                            for (x, y) in w0.iter().zip(&w) {
                                assert!(
                                    (x - y).abs() <= 1e-12 + 1e-9 * x,
                                    "{task:?} seed {seed}: {x} -> {y}"
                                );
                            }
                        }
                    }
                }
                assert!(
                    at_hand_over.is_some() && steps_after >= 2,
                    "{task:?} seed {seed}"
                );
                // the programme's receivers: fixed serving's are poured from a seen state, so
                // only the actuator errs; equal split's target is known to a few mL
                let out = env.outcome();
                let bound = if task == TaskKind::FixedServing {
                    5.0
                } else {
                    10.0
                };
                for g in 1..3 {
                    assert!(
                        out.errors_pct[g] < bound,
                        "{task:?} seed {seed}: receiver {g} {out:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn equal_mass_bins_keep_the_mass_and_the_mean() {
        let v: Vec<f64> = (0..1000).map(|i| i as f64).collect();
        let w: Vec<f64> = (0..1000)
            .map(|i| {
                if i % 3 == 0 {
                    0.0
                } else {
                    1.0 + (i % 7) as f64
                }
            })
            .collect();
        let bins = equal_mass_bins(&v, &w, 16);
        assert!(bins.len() <= 17 && bins.len() >= 15, "{}", bins.len());
        let total: f64 = w.iter().sum();
        let mass: f64 = bins.iter().map(|b| b.1).sum();
        assert!((mass - total).abs() < 1e-9 * total);
        let mean: f64 = v.iter().zip(&w).map(|(v, w)| v * w).sum::<f64>() / total;
        let binned: f64 = bins.iter().map(|b| b.0 * b.1).sum::<f64>() / mass;
        assert!((mean - binned).abs() < 1e-9 * mean);
        assert!(bins.windows(2).all(|p| p[0].0 < p[1].0));
        assert!(equal_mass_bins(&[], &[], 8).is_empty());
        assert_eq!(equal_mass_bins(&[5.0], &[2.0], 8), vec![(5.0, 2.0)]);
    }
}
