//! Bertsekas's rollout on the greedy rule: at each decision, a few candidate actions — the
//! greedy rule's own, tilts a little shallower and steeper than it, and moving on — are each
//! scored by simulating the rest of the episode from the current belief: a state drawn from
//! the grid filter's posterior (its biases from theirs), the candidate, then the greedy rule on
//! the filter's belief updated by the simulated readings, to the end. The candidate of highest
//! mean return (the task's objective, negated) is taken. All candidates meet the same drawn
//! states and noise (common random numbers), so their differences are not noise of the draws.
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
use crate::latent::{LatentPour, PourAction, PourObs};

/// The offsets (degrees) of the tilt candidates around the greedy rule's angle.
pub const OFFSETS_DEG: [f64; 4] = [-1.5, -0.5, 0.5, 1.5];

/// The rollout planner on the greedy base policy.
pub struct RolloutAgent<'m> {
    model: &'m LatentPour,
    /// The base policy, whose belief is the planner's.
    base: GreedyAgent<'m>,
    rollouts: usize,
    rng: SimRng,
}

impl<'m> RolloutAgent<'m> {
    /// The agent, its belief on `config.particles` grid points, `config.rollouts` simulations
    /// per candidate.
    pub fn new(model: &'m LatentPour, config: PlannerConfig, seed: u64) -> Result<Self> {
        let rollouts = config.rollouts;
        Ok(RolloutAgent {
            model,
            base: GreedyAgent::new(model, config)?,
            rollouts,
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
        let u: f64 = rng.random();
        let mut acc = 0.0;
        let mut i = root.particles.len() - 1;
        for (k, w) in root.weights.iter().enumerate() {
            acc += w;
            if u < acc {
                i = k;
                break;
            }
        }
        let mut s = root.particles[i];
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
        let seeds: Vec<u64> = (0..self.rollouts).map(|_| self.rng.random()).collect();
        let mut best = (f64::NEG_INFINITY, candidates[0]);
        for &c in &candidates {
            let mut sum = 0.0;
            for &seed in &seeds {
                sum += self.simulate(c, seed)?;
            }
            // ties go to the earlier candidate: the greedy rule's own action
            if sum > best.0 {
                best = (sum, c);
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
