//! The belief-aware tree search on the pouring task: PFT-DPW
//! ([`barkeep_pomdp_solvers::online::pft`]) on the grid filter's beliefs, with the greedy rule
//! as its base policy.
//!
//! - **Beliefs in the tree** are the grid filter's, on a grid [`TREE_POINTS`] values wide: the
//!   agent keeps its own belief on the full grid (`PlannerConfig::particles`) and hands the
//!   tree a coarsened copy ([`PourBelief::coarsened`]), so that a simulation, which updates a
//!   belief at every new node, stays cheap.
//! - **Leaves** are valued by the greedy rule run on the leaf's belief to the end of the
//!   episode ([`BeliefPolicyRollout`]): the rule re-estimates V0 from each simulated reading, so
//!   a cautious pour that teaches the filter is worth what it teaches.
//! - **Proposals** are two-sided around the greedy rule's action at the node: its own action
//!   first, then tilts 0.5°, 1.5° and 3° shallower and steeper, and moving on once the receiver
//!   has been poured into; then tilts drawn uniformly within ±3°. When the rule would move on,
//!   the candidates are top-ups at the posterior-median angle and around it. At the root the
//!   rule's action is the one on the full grid.
//! - The readings are continuous, so the tree is rebuilt at every decision (a reading never
//!   repeats exactly); the root is always the agent's current belief.

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;
use barkeep_pomdp_solvers::online::pft::{
    BeliefPolicy, BeliefPolicyRollout, BeliefProposal, Pft, PftConfig, RootChoice,
};
use barkeep_pomdp_solvers::online::PlannerRng;
use rand::Rng;

use super::greedy::{angle_to_keep, greedy_action, GreedyAgent};
use super::{horizon, PlannerConfig};
use crate::error::{PourError, Result};
use crate::latent::filter::{PourBelief, PourFilter};
use crate::latent::{LatentPour, PourAction, PourObs};

/// Grid values of V0 in the tree's beliefs.
pub const TREE_POINTS: usize = 200;

/// The offsets (degrees) tried around the base angle, in order, after the base action itself;
/// `None` is moving on.
const OFFSETS: [Option<f64>; 7] = [
    Some(-0.5),
    Some(0.5),
    None,
    Some(-1.5),
    Some(1.5),
    Some(-3.0),
    Some(3.0),
];

/// The greedy rule as a policy on beliefs: the tree's base policy.
#[derive(Debug, Clone)]
pub struct GreedyPolicy<'m> {
    model: &'m LatentPour,
    config: PlannerConfig,
}

impl BeliefPolicy<PourBelief, PourAction> for GreedyPolicy<'_> {
    fn action(&mut self, b: &PourBelief, _rng: &mut PlannerRng) -> PourAction {
        greedy_action(self.model, &b.particles, &b.weights, &self.config)
    }
}

/// Candidates on both sides of the greedy rule's action.
#[derive(Debug, Clone)]
pub struct AroundGreedy<'m> {
    model: &'m LatentPour,
    config: PlannerConfig,
    /// The rule's action at the root, on the agent's full grid.
    root: Option<PourAction>,
}

impl BeliefProposal<PourBelief, PourAction> for AroundGreedy<'_> {
    fn propose(
        &mut self,
        b: &PourBelief,
        tried: usize,
        depth: usize,
        rng: &mut PlannerRng,
    ) -> PourAction {
        let sc = self.model.scenario();
        let Some(s0) = b.particles.first() else {
            return PourAction::Next;
        };
        if s0.pours >= sc.max_pours {
            return PourAction::Next;
        }
        let base = match (depth, self.root) {
            (0, Some(a)) => a,
            _ => greedy_action(self.model, &b.particles, &b.weights, &self.config),
        };
        if tried == 0 {
            return base;
        }
        let (anchor, offsets): (f64, &[Option<f64>]) = match base {
            PourAction::Tilt(t) => (t, &OFFSETS),
            PourAction::Next => {
                // a top-up to the posterior median, and around it
                let keep: Vec<f64> = b
                    .particles
                    .iter()
                    .map(|s| s.volume - (s.target - s.content).max(0.0))
                    .collect();
                let t = angle_to_keep(self.model, &b.particles, &keep, &b.weights, 0.5);
                (
                    t,
                    &[Some(0.0), Some(-0.5), Some(0.5), Some(-1.5), Some(1.5)],
                )
            }
        };
        let offset = match offsets.get(tried - 1) {
            Some(&o) => o,
            None => Some(rng.random_range(-3.0..=3.0)),
        };
        match offset {
            Some(d) => PourAction::Tilt((anchor + d).clamp(0.0, sc.model.max_tilt())),
            None if s0.pours > 0 => PourAction::Next,
            None => PourAction::Tilt((anchor - 1.0).clamp(0.0, sc.model.max_tilt())),
        }
    }
}

type PourPft<'m> = Pft<
    'm,
    LatentPour,
    PourFilter<'m>,
    AroundGreedy<'m>,
    BeliefPolicyRollout<'m, LatentPour, PourFilter<'m>, GreedyPolicy<'m>>,
>;

/// PFT-DPW on the grid filter's belief, with the greedy rule as base policy.
pub struct PftPourAgent<'m> {
    model: &'m LatentPour,
    /// The greedy rule on the full grid: the agent's belief, and the root's base action.
    base: GreedyAgent<'m>,
    coarsen: usize,
    planner: PourPft<'m>,
}

impl<'m> PftPourAgent<'m> {
    /// The agent: its belief on `config.particles` grid values, the tree's on about
    /// [`TREE_POINTS`], the budget of `config` per decision (constants chosen on tuning seeds,
    /// see docs/pouring.md).
    pub fn new(model: &'m LatentPour, config: PlannerConfig, seed: u64) -> Result<Self> {
        let base = GreedyAgent::new(model, config.clone())?;
        let coarsen = config.particles.div_ceil(TREE_POINTS).max(1);
        let tree_filter = PourFilter::new(model, TREE_POINTS)?;
        let pft = PftConfig {
            max_depth: horizon(model),
            exploration: 2.0,
            k_action: 3.0,
            alpha_action: 0.5,
            k_observation: 4.0,
            alpha_observation: 0.25,
            budget: config.budget(),
            // the greedy rule's action unless the search beats it on evidence (chosen against the
            // most visited action on tuning seeds 1000–1099, docs/pouring.md)
            choice: RootChoice::KeepFirst { z: 1.645 },
            // measured worse on the tuning seeds (docs/pouring.md)
            common_numbers: false,
            seed,
        };
        let leaf = BeliefPolicyRollout::new(
            model,
            tree_filter.clone(),
            GreedyPolicy {
                model,
                config: config.clone(),
            },
        );
        let proposal = AroundGreedy {
            model,
            config,
            root: None,
        };
        let planner = Pft::new(model, tree_filter, pft, proposal, leaf).map_err(PourError::from)?;
        Ok(PftPourAgent {
            model,
            base,
            coarsen,
            planner,
        })
    }
}

impl Agent<PourAction, PourObs> for PftPourAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let belief = self.base.belief();
        let base = self.base.action_at(belief);
        let sc = self.model.scenario();
        match belief.particles.first() {
            // nothing to decide: the rule pours match-first's receiver 0, and a receiver that
            // has had its pours is left
            Some(s) if self.model.is_given_pour(s) || s.pours >= sc.max_pours => return Ok(base),
            None => return Ok(PourAction::Next),
            Some(_) => {}
        }
        let root = belief.coarsened(self.coarsen);
        self.planner.proposal_mut().root = Some(base);
        let (a, _) = self.planner.search(&root).map_err(PourError::from)?;
        Ok(a)
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, rng: &mut SimRng) -> Result<()> {
        self.planner.update(a, o);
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
    fn the_tree_search_decides_and_is_not_worse_than_its_base_policy() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let config = PlannerConfig {
            particles: 400,
            simulations: 150,
            ..Default::default()
        };
        let factory = PlannerFactory::new(&model, config, None).unwrap();
        let world = geometric_world(&model);
        let n = 40;
        // tuning seeds: nothing reported is measured here
        let run = |kind| {
            evaluate(&model, &factory, kind, n, 610_000, &world, &|| {})
                .unwrap()
                .0
        };
        let (greedy, pft) = (run(PlannerKind::Greedy), run(PlannerKind::Pft));
        assert!(
            pft.objective_ci95[0] <= greedy.objective,
            "pft {:?} against greedy {}",
            pft.objective_ci95,
            greedy.objective
        );
        // the search leaves the base action: it pours differently from the greedy rule
        assert!(pft.mean_pours != greedy.mean_pours, "{pft:?}");
    }

    #[test]
    fn proposals_are_two_sided_around_the_greedy_action() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let filter = PourFilter::new(&model, 100).unwrap();
        let b = filter.prior();
        let config = PlannerConfig::default();
        let base = greedy_action(&model, &b.particles, &b.weights, &config);
        let PourAction::Tilt(t) = base else {
            panic!("{base:?}")
        };
        let mut p = AroundGreedy {
            model: &model,
            config,
            root: None,
        };
        let mut rng = barkeep_pomdp::rng::rng_for(1, 0);
        let angles: Vec<f64> = (0..8)
            .filter_map(|k| match p.propose(&b, k, 1, &mut rng) {
                PourAction::Tilt(a) => Some(a - t),
                PourAction::Next => None,
            })
            .collect();
        assert_eq!(angles[0], 0.0);
        assert!(angles.iter().any(|&d| d < -0.4) && angles.iter().any(|&d| d > 0.4));
        // no moving on from a receiver that has not been poured into
        assert_eq!(angles.len(), 8, "{angles:?}");
        // at the root the full grid's action comes first
        p.root = Some(PourAction::Tilt(t + 0.25));
        assert_eq!(p.propose(&b, 0, 0, &mut rng), PourAction::Tilt(t + 0.25));
    }
}
