//! POMCPOW with continuous tilt angles. The root belief is the exact grid filter's (biases drawn
//! from their posteriors); the proposal's first action at a node is the greedy rule's, later
//! ones tilts that keep a random quantile of the wanted remaining volume (so that the tree
//! compares cautious and bold pours), or moving on.

use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::sim::Agent;
use barkeep_pomdp_solvers::online::pomcpow::{ActionProposal, NodeBelief, Pomcpow, PomcpowConfig};
use barkeep_pomdp_solvers::online::{PlannerRng, RolloutPolicy};
use rand::Rng;

use super::greedy::{angle_to_keep, greedy_action};
use super::{horizon, PlannerConfig};
use crate::error::{PourError, Result};
use crate::latent::filter::{PourBelief, PourFilter};
use crate::latent::{LatentPour, PourAction, PourObs, PourState};

/// POMCPOW's proposal for the pouring task.
#[derive(Debug, Clone)]
pub struct PourProposal<'m> {
    model: &'m LatentPour,
    config: PlannerConfig,
}

impl<'m> PourProposal<'m> {
    /// The proposal for `model`, its first action by the greedy rule with `config`.
    pub fn new(model: &'m LatentPour, config: PlannerConfig) -> Self {
        PourProposal { model, config }
    }
}

impl ActionProposal<PourState, PourAction> for PourProposal<'_> {
    fn propose(
        &mut self,
        b: NodeBelief<'_, PourState>,
        _depth: usize,
        rng: &mut PlannerRng,
    ) -> PourAction {
        let sc = self.model.scenario();
        let s0 = &b.states[0];
        if s0.pours >= sc.max_pours {
            return PourAction::Next;
        }
        if b.tried == 0 {
            return greedy_action(self.model, b.states, b.weights, &self.config);
        }
        let p_next = if s0.pours == 0 { 0.05 } else { 0.3 };
        if rng.random::<f64>() < p_next {
            return PourAction::Next;
        }
        let keep: Vec<f64> = b
            .states
            .iter()
            .map(|s| s.volume - (s.target - s.content).max(0.0))
            .collect();
        let q = rng.random_range(0.3..0.98);
        PourAction::Tilt(angle_to_keep(self.model, b.states, &keep, b.weights, q))
    }
}

/// The rollout of the pouring task: it sees the sampled state, so it pours the exact shortfall
/// and moves on once within 1 % of the target (clairvoyant: see the planners issue).
#[derive(Debug, Clone)]
pub struct PourRollout<'m> {
    model: &'m LatentPour,
}

impl<'m> PourRollout<'m> {
    /// The rollout for `model`.
    pub fn new(model: &'m LatentPour) -> Self {
        PourRollout { model }
    }
}

impl RolloutPolicy<PourState, PourAction> for PourRollout<'_> {
    fn action(&mut self, s: &PourState, _rng: &mut PlannerRng) -> PourAction {
        let sc = self.model.scenario();
        let short = s.target - s.content;
        if s.pours >= sc.max_pours || short <= 0.01 * sc.error_scale(s.target) {
            PourAction::Next
        } else {
            PourAction::Tilt(sc.model.angle_for(s.volume, short))
        }
    }
}

/// POMCPOW on the grid filter's belief.
pub struct PomcpowPourAgent<'m> {
    filter: PourFilter<'m>,
    belief: PourBelief,
    planner: Pomcpow<'m, LatentPour, PourProposal<'m>, PourRollout<'m>>,
    rng: SimRng,
}

impl<'m> PomcpowPourAgent<'m> {
    /// The agent (constants chosen on the tuning seeds, see docs/pouring.md).
    pub fn new(model: &'m LatentPour, c: PlannerConfig, seed: u64) -> Result<Self> {
        let config = PomcpowConfig {
            max_depth: horizon(model),
            exploration: 5.0,
            k_action: 2.0,
            alpha_action: 0.25,
            k_observation: 4.0,
            alpha_observation: 0.25,
            budget: c.budget(),
            seed,
        };
        let filter = PourFilter::new(model, c.particles)?;
        let planner = Pomcpow::new(
            model,
            config,
            PourProposal::new(model, c),
            PourRollout::new(model),
        )
        .map_err(PourError::from)?;
        Ok(PomcpowPourAgent {
            belief: filter.prior(),
            filter,
            planner,
            rng: rng_for(seed, 13),
        })
    }
}

impl Agent<PourAction, PourObs> for PomcpowPourAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let root = self.belief.sampled(&self.filter, &mut self.rng);
        let (a, _) = self.planner.search(&root).map_err(PourError::from)?;
        Ok(a)
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        self.planner.update(a, o);
        self.belief = self.filter.step(&self.belief, a, o)?;
        Ok(())
    }
}
