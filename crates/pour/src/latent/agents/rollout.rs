//! Bertsekas's rollout on the greedy rule: at each decision, a few candidate actions — the
//! greedy rule's own, tilts a little shallower and steeper than it, and moving on — are each
//! scored by simulating the rest of the episode from the current belief: a state drawn from
//! the grid filter's posterior (its biases from theirs), the candidate, then the greedy rule on
//! the filter's belief updated by the simulated readings, to the end. The candidate of highest
//! mean return (the task's objective, negated) is taken, provided its gain over the greedy
//! rule's action passes a paired one-sided test ([`paired_gain`]); otherwise the greedy rule's
//! action is kept. All candidates meet the same drawn states and noise (common random numbers),
//! so their differences are not noise of the draws.
//!
//! Since the greedy rule's own action is always a candidate, the rollout is not worse than the
//! greedy rule in expectation, up to the Monte-Carlo error of its estimates (Bertsekas,
//! *Rollout, Policy Iteration, and Distributed Reinforcement Learning*, 2020, §2.1): the
//! property that makes it the baseline a tree search must beat.

use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::sim::Agent;
use barkeep_pomdp::Generative;
use rand::Rng;

use super::greedy::GreedyAgent;
use super::PlannerConfig;
use crate::error::{PourError, Result};
use crate::latent::filter::index_at;
use crate::latent::{LatentPour, PourAction, PourObs};

/// The offsets (degrees) of the tilt candidates around the greedy rule's angle.
pub const OFFSETS_DEG: [f64; 4] = [-1.5, -0.5, 0.5, 1.5];

/// One-sided z of the paired test that lets the rollout leave the base action (95 %).
pub const LEAVE_BASE_Z: f64 = 1.645;

/// The mean of the paired differences `diffs` (candidate minus base, on the same draws) when it
/// is positive beyond [`LEAVE_BASE_Z`] standard errors, else `None`: the rollout leaves the
/// base action only for a candidate whose gain is not the luck of its draws (the winner's curse
/// of taking the best of several noisy means, measured at fixed serving K = 2 before this test).
pub fn paired_gain(diffs: &[f64]) -> Option<f64> {
    let n = diffs.len();
    if n < 2 {
        return None;
    }
    let mean = diffs.iter().sum::<f64>() / n as f64;
    let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let se = (var / n as f64).sqrt();
    (mean > LEAVE_BASE_Z * se && mean > 0.0).then_some(mean)
}

/// The rollout planner on the greedy base policy.
pub struct RolloutAgent<'m> {
    model: &'m LatentPour,
    /// The base policy, whose belief is the planner's.
    base: GreedyAgent<'m>,
    rollouts: usize,
    /// Simulations per decision in all, instead of `rollouts` rounds.
    simulations: Option<u64>,
    /// CPU seconds of simulation per decision instead of `rollouts` rounds.
    time_per_step: Option<std::time::Duration>,
    rng: SimRng,
}

/// The most rounds of simulations one decision runs under a time budget.
const MAX_ROUNDS: usize = 1_000_000;

impl<'m> RolloutAgent<'m> {
    /// The agent, its belief on `config.particles` grid points, `config.rollouts` simulations
    /// per candidate; or rounds of one simulation per candidate until
    /// `config.rollout_simulations` are spent, or for as long as `config.time_per_step_s` CPU
    /// seconds of the thread allow (at least two rounds either way, for the paired test).
    pub fn new(model: &'m LatentPour, config: PlannerConfig, seed: u64) -> Result<Self> {
        let rollouts = config.rollouts;
        let simulations = config.rollout_simulations;
        let time_per_step = config
            .time_per_step_s
            .map(std::time::Duration::from_secs_f64);
        Ok(RolloutAgent {
            model,
            base: GreedyAgent::new(model, config)?,
            rollouts,
            simulations,
            time_per_step,
            rng: rng_for(seed, 17),
        })
    }

    /// The candidates at the current belief: the greedy rule's action first.
    fn candidates(&self) -> Vec<PourAction> {
        let belief = self.base.belief();
        let base = self.base.action_at(belief);
        let sc = self.model.scenario();
        let pours = belief.particles.first().map_or(0, |s| s.pours);
        let mut out = vec![base];
        if let PourAction::Tilt(angle) = base {
            for d in OFFSETS_DEG {
                out.push(PourAction::Tilt(
                    (angle + d).clamp(0.0, sc.model.max_tilt()),
                ));
            }
            // moving on is a candidate once the receiver has been poured into
            if pours > 0 {
                out.push(PourAction::Next);
            }
        }
        out.dedup();
        out
    }

    /// The return of `first` then the greedy rule to the end, from a state drawn from the
    /// belief, with the randomness of `seed`.
    fn simulate(&self, first: PourAction, seed: u64) -> Result<f64> {
        let mut rng = rng_for(seed, 0);
        let filter = self.base.filter();
        let root = self.base.belief().sampled(filter, &mut rng);
        let mut s = root.particles[index_at(&root.weights, rng.random())];
        let mut b = self.base.belief().clone();
        let mut a = first;
        let mut total = 0.0;
        // at most every receiver's budget of pours and its move: the episode always ends
        let sc = self.model.scenario();
        for _ in 0..sc.glasses * (sc.max_pours + 2) {
            if self.model.is_terminal(&s) {
                break;
            }
            let step = self.model.step(&s, &a, &mut rng);
            total += step.reward;
            if step.terminal {
                break;
            }
            b = filter.step(&b, &a, &step.observation)?;
            s = step.next_state;
            a = self.base.action_at(&b);
        }
        Ok(total)
    }
}

impl Agent<PourAction, PourObs> for RolloutAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let candidates = self.candidates();
        if candidates.len() == 1 {
            return Ok(candidates[0]);
        }
        // rounds of one simulation per candidate, all on the round's seed (common random
        // numbers); the seeds are drawn in the same order under either budget
        let clock = self.time_per_step.map(|d| (cpu_time::ThreadTime::now(), d));
        let mut diffs = vec![Vec::new(); candidates.len() - 1];
        for round in 0..MAX_ROUNDS {
            let done = match (&clock, self.simulations) {
                (Some((start, d)), _) => round >= 2 && start.elapsed() >= *d,
                (None, Some(n)) => round >= 2 && (round * candidates.len()) as u64 >= n,
                (None, None) => round >= self.rollouts,
            };
            if done {
                break;
            }
            let seed: u64 = self.rng.random();
            let base = self.simulate(candidates[0], seed)?;
            for (d, &c) in diffs.iter_mut().zip(&candidates[1..]) {
                d.push(self.simulate(c, seed)? - base);
            }
        }
        let mut best = (0.0, candidates[0]);
        for (diffs, &c) in diffs.iter().zip(&candidates[1..]) {
            if let Some(gain) = paired_gain(diffs) {
                if gain > best.0 {
                    best = (gain, c);
                }
            }
        }
        Ok(best.1)
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, rng: &mut SimRng) -> Result<()> {
        self.base.observe(a, o, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::agents::{PlannerFactory, PlannerKind};
    use crate::latent::eval::{evaluate, geometric_world};
    use crate::latent::Scenario;

    #[test]
    fn the_paired_test_needs_a_gain_beyond_its_noise() {
        assert_eq!(paired_gain(&[1.0, 1.0, 1.0]), Some(1.0));
        assert_eq!(paired_gain(&[3.0, -2.0, 0.5]), None);
        assert_eq!(paired_gain(&[-1.0, -1.0]), None);
        assert_eq!(paired_gain(&[5.0]), None);
        assert_eq!(paired_gain(&[0.0, 0.0, 0.0]), None);
    }

    #[test]
    fn the_rollout_is_no_worse_than_its_base_policy_on_the_objective() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let config = PlannerConfig {
            particles: 400,
            rollouts: 12,
            ..Default::default()
        };
        let factory = PlannerFactory::new(&model, config, None).unwrap();
        let world = geometric_world(&model);
        let n = 60;
        // tuning seeds: nothing reported is measured here
        let run = |kind| {
            evaluate(&model, &factory, kind, n, 600_000, &world, &|| {})
                .unwrap()
                .0
        };
        let (greedy, rollout) = (run(PlannerKind::Greedy), run(PlannerKind::Rollout));
        // on the same episodes, the rollout's objective is not above the greedy rule's beyond
        // its interval (the guarantee holds in expectation, up to Monte-Carlo error)
        assert!(
            rollout.objective_ci95[0] <= greedy.objective,
            "rollout {:?} against greedy {}",
            rollout.objective_ci95,
            greedy.objective
        );
        // and it does decide: not every action is the greedy rule's
        assert!(rollout.mean_pours != greedy.mean_pours, "{rollout:?}");
    }
}
