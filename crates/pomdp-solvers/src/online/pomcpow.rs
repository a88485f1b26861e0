//! POMCPOW: Sunberg & Kochenderfer, "Online Algorithms for POMDPs with Continuous State, Action,
//! and Observation Spaces", ICAPS 2018 (Algorithm 2).
//!
//! A tree search for continuous actions and observations:
//! - **action progressive widening**: a belief node with `N` visits has at most `k_a·N^α_a`
//!   actions; a new one comes from an [`ActionProposal`] that sees the node's belief;
//! - **observation progressive widening**: an action node with `N` visits has at most
//!   `k_o·N^α_o` observation children; beyond that, a simulation follows an existing child with
//!   probability proportional to how often it was generated;
//! - **weighted particle beliefs**: every observation node keeps the next states that reached it
//!   with weights `Z(o | s, a, s')` ([`ObsWeight`]); a simulation continues from a state drawn from
//!   them by weight, with the reward `R(s, a, s')` ([`TransitionReward`]) of that transition.
//!
//! The root belief is a weighted particle set handed in by the caller (its particle filter). After
//! a real step, [`Pomcpow::update`] keeps the subtree below the action and the observation when the
//! tree holds exactly that observation (as with discrete observations); otherwise the next search
//! starts a new tree.

use std::fmt::Debug;

use barkeep_pomdp::belief::{ParticleBelief, Updater};
use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::sim::TrackedBelief;
use barkeep_pomdp::{Generative, ObsWeight, TransitionReward};
use rand::Rng;

use super::{Budget, PlannerRng, RolloutPolicy, SearchInfo, UcbTables};
use crate::{Result, SolverError};

use super::tree::{self, pick, ActionNode, NONE};
pub use super::ActionsInOrder;

/// POMCPOW's parameters (defaults follow POMCPOW.jl where it has them).
#[derive(Debug, Clone, PartialEq)]
pub struct PomcpowConfig {
    /// The search horizon (default 20).
    pub max_depth: usize,
    /// UCB1's exploration constant (default 1).
    pub exploration: f64,
    /// Action widening `k_a` (default 10).
    pub k_action: f64,
    /// Action widening exponent `α_a` (default 0.5).
    pub alpha_action: f64,
    /// Observation widening `k_o` (default 10).
    pub k_observation: f64,
    /// Observation widening exponent `α_o` (default 0.5).
    pub alpha_observation: f64,
    /// Simulations or time per search (default 1000 simulations).
    pub budget: Budget,
    /// The seed of the planner's generator (default 0).
    pub seed: u64,
}

impl Default for PomcpowConfig {
    fn default() -> Self {
        PomcpowConfig {
            max_depth: 20,
            exploration: 1.0,
            k_action: 10.0,
            alpha_action: 0.5,
            k_observation: 10.0,
            alpha_observation: 0.5,
            budget: Budget::Simulations(1000),
            seed: 0,
        }
    }
}

impl PomcpowConfig {
    fn validate(&self) -> Result<()> {
        super::validate_widening(
            &self.budget,
            self.max_depth,
            self.exploration,
            self.k_action,
            self.alpha_action,
            self.k_observation,
            self.alpha_observation,
        )
    }
}

/// The belief at a tree node as an [`ActionProposal`] sees it: states with (unnormalised) weights.
#[derive(Debug, Clone, Copy)]
pub struct NodeBelief<'a, S> {
    /// The states.
    pub states: &'a [S],
    /// Their weights (same length, not necessarily normalised).
    pub weights: &'a [f64],
    /// How many actions the node has already tried.
    pub tried: usize,
}

/// Where new actions come from when a node widens (`NEXTACTION` in the paper).
pub trait ActionProposal<S, A> {
    /// A new action to try at a node with this belief, `depth` steps below the root.
    fn propose(&mut self, belief: NodeBelief<'_, S>, depth: usize, rng: &mut PlannerRng) -> A;
}

#[derive(Debug, Clone)]
struct BeliefNode<S, O> {
    /// The observation on the edge from the parent action (None at the root).
    observation: Option<O>,
    /// How often the parent action generated this observation (`M(hao)`).
    count: u32,
    /// Next sibling under the same action node.
    next: u32,
    visits: u32,
    first_action: u32,
    n_actions: u32,
    states: Vec<S>,
    weights: Vec<f64>,
    /// `Σ weights`, kept as they are pushed (the same sum, in the same order, as summing them).
    weight_sum: f64,
}

impl<S, O> BeliefNode<S, O> {
    fn new(observation: Option<O>, next: u32) -> Self {
        BeliefNode {
            observation,
            count: 0,
            next,
            visits: 0,
            first_action: NONE,
            n_actions: 0,
            states: Vec::new(),
            weights: Vec::new(),
            weight_sum: 0.0,
        }
    }
}

/// The POMCPOW planner on model `M`, with action proposal `P` and rollout policy `R`.
pub struct Pomcpow<'m, M: Generative, P, R> {
    model: &'m M,
    config: PomcpowConfig,
    proposal: P,
    rollout: R,
    rng: PlannerRng,
    beliefs: Vec<BeliefNode<M::State, M::Observation>>,
    actions: Vec<ActionNode<M::Action>>,
    ucb: UcbTables,
    max_depth_seen: usize,
    steps: u64,
}

impl<'m, M, P, R> Pomcpow<'m, M, P, R>
where
    M: Generative + ObsWeight + TransitionReward,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    P: ActionProposal<M::State, M::Action>,
    R: RolloutPolicy<M::State, M::Action>,
{
    /// A planner with an empty tree.
    pub fn new(model: &'m M, config: PomcpowConfig, proposal: P, rollout: R) -> Result<Self> {
        config.validate()?;
        Ok(Pomcpow {
            model,
            rng: rng_for(config.seed, 1),
            config,
            proposal,
            rollout,
            beliefs: vec![BeliefNode::new(None, NONE)],
            actions: Vec::new(),
            ucb: UcbTables::new(),
            max_depth_seen: 0,
            steps: 0,
        })
    }

    /// The number of nodes (belief and action nodes) in the tree.
    pub fn tree_nodes(&self) -> usize {
        self.beliefs.len() + self.actions.len()
    }

    /// The actions tried at the root with their estimated values and visit counts.
    pub fn root_actions(&self) -> Vec<(&M::Action, f64, u64)> {
        tree::summary(&self.actions, self.beliefs[0].first_action)
    }

    /// Drops the tree: the next search starts from a fresh root.
    pub fn reset(&mut self) {
        self.steps += 1;
        self.rng = rng_for(self.config.seed, 1 + (self.steps << 20));
        self.beliefs = vec![BeliefNode::new(None, NONE)];
        self.actions.clear();
    }

    /// Runs one search from `belief` and returns the action of highest estimated value. The
    /// tree kept since the last [`Pomcpow::update`] is searched on: `belief` must be the belief
    /// that update led to (the caller's current belief); [`SearchFrom`](super::SearchFrom)
    /// searches from any belief in a new tree.
    pub fn search(&mut self, belief: &ParticleBelief<M::State>) -> Result<(M::Action, SearchInfo)> {
        if belief.particles.is_empty() || belief.particles.len() != belief.weights.len() {
            return Err(SolverError::invalid(
                "root belief",
                "it needs at least one particle and one weight per particle",
            ));
        }
        let total: f64 = belief.weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(SolverError::invalid(
                "root belief",
                "its weights do not sum to a positive number",
            ));
        }
        let clock = self.config.budget.start();
        self.beliefs[0].states = belief.particles.clone();
        self.beliefs[0].weights = belief.weights.clone();
        self.beliefs[0].weight_sum = total;
        let reused = self.beliefs[0].visits as u64;
        self.max_depth_seen = 0;
        let mut done = 0u64;
        while !clock.exhausted(done) {
            let i = pick(&belief.weights, total, self.rng.random::<f64>());
            let s = belief.particles[i].clone();
            self.simulate(s, 0, 0);
            done += 1;
        }
        let best = tree::best(&self.actions, self.beliefs[0].first_action, false);
        let node = match best {
            Some(b) => &self.actions[b as usize],
            None => {
                return Err(SolverError::invalid(
                    "root belief",
                    "every particle is terminal: there is nothing to plan",
                ))
            }
        };
        Ok((
            node.action.clone(),
            SearchInfo {
                simulations: done,
                tree_nodes: self.tree_nodes(),
                reused_visits: reused,
                max_depth: self.max_depth_seen,
                value: node.value,
                action_visits: node.visits as u64,
                wall_s: clock.wall_s(),
            },
        ))
    }

    fn widen_actions(&mut self, h: u32, depth: usize) -> u32 {
        let node = &self.beliefs[h as usize];
        let limit = self.config.k_action * (node.visits as f64).powf(self.config.alpha_action);
        if node.n_actions == 0 || (node.n_actions as f64) <= limit {
            let view = NodeBelief {
                states: &node.states,
                weights: &node.weights,
                tried: node.n_actions as usize,
            };
            let tried = node.n_actions;
            let action = self.proposal.propose(view, depth, &mut self.rng);
            if tree::find(&self.actions, node.first_action, &action) == NONE {
                let idx = self.actions.len() as u32;
                let node = &mut self.beliefs[h as usize];
                self.actions
                    .push(ActionNode::new(action, node.first_action, tried));
                node.first_action = idx;
                node.n_actions += 1;
            }
        }
        let node = &self.beliefs[h as usize];
        let c_sqrt_ln = self.config.exploration * self.ucb.ln(node.visits).sqrt();
        tree::ucb_pick(&self.actions, node.first_action, &self.ucb, c_sqrt_ln)
    }

    /// The rollout estimate of a new node at `depth` (its state came from a step that was not
    /// terminal).
    fn rollout(&mut self, s: M::State, depth: usize) -> f64 {
        let steps = self.config.max_depth.saturating_sub(depth);
        super::rollout(self.model, &mut self.rollout, s, steps, &mut self.rng)
    }

    fn simulate(&mut self, s: M::State, h: u32, depth: usize) -> f64 {
        if depth >= self.config.max_depth || self.model.is_terminal(&s) {
            return 0.0;
        }
        self.max_depth_seen = self.max_depth_seen.max(depth);
        let a = self.widen_actions(h, depth);
        let action = self.actions[a as usize].action.clone();
        let step = self.model.step(&s, &action, &mut self.rng);
        let an = &self.actions[a as usize];
        let limit =
            self.config.k_observation * (an.visits as f64).powf(self.config.alpha_observation);
        let child = if an.n_children == 0 || (an.n_children as f64) <= limit {
            let mut c = an.first_child;
            while c != NONE
                && self.beliefs[c as usize].observation.as_ref() != Some(&step.observation)
            {
                c = self.beliefs[c as usize].next;
            }
            if c == NONE {
                c = self.beliefs.len() as u32;
                let head = an.first_child;
                self.beliefs
                    .push(BeliefNode::new(Some(step.observation.clone()), head));
                let an = &mut self.actions[a as usize];
                an.first_child = c;
                an.n_children += 1;
            }
            c
        } else {
            // follow an existing child with probability M(hao) / Σ M
            let mut target = self.rng.random_range(0..an.child_count);
            let mut c = an.first_child;
            loop {
                let node = &self.beliefs[c as usize];
                if target < node.count || node.next == NONE {
                    break c;
                }
                target -= node.count;
                c = node.next;
            }
        };
        self.beliefs[child as usize].count += 1;
        self.actions[a as usize].child_count += 1;
        let node = &self.beliefs[child as usize];
        let observation = node
            .observation
            .as_ref()
            .expect("a child node has an observation");
        let w = self
            .model
            .obs_weight(&s, &action, &step.next_state, observation);
        let fresh = node.states.is_empty();
        let node = &mut self.beliefs[child as usize];
        node.states.push(step.next_state.clone());
        node.weights.push(w);
        node.weight_sum += w;
        let gamma = self.model.discount();
        let total = if step.terminal {
            step.reward
        } else if fresh {
            step.reward + gamma * self.rollout(step.next_state, depth + 1)
        } else {
            let node = &self.beliefs[child as usize];
            let sum = node.weight_sum;
            let i = if sum > 0.0 {
                pick(&node.weights, sum, self.rng.random::<f64>())
            } else {
                node.states.len() - 1
            };
            let s2 = node.states[i].clone();
            let r = self.model.transition_reward(&s, &action, &s2);
            r + gamma * self.simulate(s2, child, depth + 1)
        };
        self.beliefs[h as usize].visits += 1;
        self.actions[a as usize].record(total);
        total
    }

    /// Keeps the subtree below `action` and `observation` when the tree holds exactly that
    /// observation under that root action; otherwise the next search starts a new tree. The next
    /// [`Pomcpow::search`] takes the updated belief from the caller either way.
    pub fn update(&mut self, action: &M::Action, observation: &M::Observation) {
        self.steps += 1;
        self.rng = rng_for(self.config.seed, 1 + (self.steps << 20));
        let a = tree::find(&self.actions, self.beliefs[0].first_action, action);
        let mut child = NONE;
        if a != NONE {
            let mut c = self.actions[a as usize].first_child;
            while c != NONE {
                if self.beliefs[c as usize].observation.as_ref() == Some(observation) {
                    child = c;
                    break;
                }
                c = self.beliefs[c as usize].next;
            }
        }
        if child == NONE {
            self.beliefs = vec![BeliefNode::new(None, NONE)];
            self.actions.clear();
        } else {
            self.compact(child);
        }
    }

    /// Rebuilds the arenas with only the subtree below `root`, which becomes node 0.
    fn compact(&mut self, root: u32) {
        let mut beliefs = Vec::new();
        let mut actions: Vec<ActionNode<M::Action>> = Vec::new();
        let mut queue = std::collections::VecDeque::new();
        let take = |b: &mut BeliefNode<M::State, M::Observation>, observation, next| BeliefNode {
            count: b.count,
            visits: b.visits,
            states: std::mem::take(&mut b.states),
            weights: std::mem::take(&mut b.weights),
            weight_sum: b.weight_sum,
            ..BeliefNode::new(observation, next)
        };
        beliefs.push(take(&mut self.beliefs[root as usize], None, NONE));
        queue.push_back((root, 0u32));
        while let Some((old, new)) = queue.pop_front() {
            let mut a = self.beliefs[old as usize].first_action;
            while a != NONE {
                let an = &self.actions[a as usize];
                let idx = actions.len() as u32;
                actions.push(an.detached(beliefs[new as usize].first_action));
                beliefs[new as usize].first_action = idx;
                beliefs[new as usize].n_actions += 1;
                let mut c = an.first_child;
                while c != NONE {
                    let node = &mut self.beliefs[c as usize];
                    let next_old = node.next;
                    let observation = node.observation.take();
                    let new_child = beliefs.len() as u32;
                    let head = actions[idx as usize].first_child;
                    beliefs.push(take(node, observation, head));
                    actions[idx as usize].first_child = new_child;
                    actions[idx as usize].n_children += 1;
                    queue.push_back((c, new_child));
                    c = next_old;
                }
                a = an.next;
            }
        }
        self.beliefs = beliefs;
        self.actions = actions;
    }
}

impl<S, A: Clone> ActionProposal<S, A> for ActionsInOrder<A> {
    fn propose(&mut self, belief: NodeBelief<'_, S>, _depth: usize, _rng: &mut PlannerRng) -> A {
        self.nth(belief.tried)
    }
}

/// POMCPOW with the particle filter that keeps its root belief: an agent for
/// [`barkeep_pomdp::sim::evaluate_agents`]. The filter draws from the simulation's generator,
/// the planner from its own.
pub struct PomcpowAgent<'m, M: Generative, P, R, U: Updater> {
    planner: Pomcpow<'m, M, P, R>,
    belief: TrackedBelief<U>,
}

impl<'m, M, P, R, U> PomcpowAgent<'m, M, P, R, U>
where
    M: Generative + ObsWeight + TransitionReward,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    P: ActionProposal<M::State, M::Action>,
    R: RolloutPolicy<M::State, M::Action>,
    U: Updater<Belief = ParticleBelief<M::State>, Action = M::Action, Observation = M::Observation>,
{
    /// `planner` searching from the beliefs `filter` keeps.
    pub fn new(planner: Pomcpow<'m, M, P, R>, filter: U) -> Self {
        PomcpowAgent {
            planner,
            belief: TrackedBelief::new(filter),
        }
    }

    /// One search from the current belief (the filter's initial one at first).
    pub fn search(&mut self, rng: &mut SimRng) -> Result<(M::Action, SearchInfo)> {
        self.planner.search(self.belief.current(rng)?)
    }
}

impl<M, P, R, U> barkeep_pomdp::sim::Agent<M::Action, M::Observation>
    for PomcpowAgent<'_, M, P, R, U>
where
    M: Generative + ObsWeight + TransitionReward,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    P: ActionProposal<M::State, M::Action>,
    R: RolloutPolicy<M::State, M::Action>,
    U: Updater<Belief = ParticleBelief<M::State>, Action = M::Action, Observation = M::Observation>,
{
    type Error = SolverError;

    fn act(&mut self, rng: &mut SimRng) -> Result<M::Action> {
        Ok(self.search(rng)?.0)
    }

    /// The filter's update and the tree's.
    fn observe(
        &mut self,
        action: &M::Action,
        observation: &M::Observation,
        rng: &mut SimRng,
    ) -> Result<()> {
        self.belief.update(action, observation, rng)?;
        self.planner.update(action, observation);
        Ok(())
    }
}

impl<M, P, R> super::SearchFrom<ParticleBelief<M::State>> for Pomcpow<'_, M, P, R>
where
    M: Generative + ObsWeight + TransitionReward,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    P: ActionProposal<M::State, M::Action>,
    R: RolloutPolicy<M::State, M::Action>,
{
    type Action = M::Action;

    fn search_from(
        &mut self,
        belief: &ParticleBelief<M::State>,
    ) -> Result<(M::Action, SearchInfo)> {
        self.reset();
        self.search(belief)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::online::UniformRollout;
    use barkeep_pomdp::gen::Builtin;
    use barkeep_pomdp::{DiscreteActions, ExplicitPomdp, TabularPomdp};

    /// Proposes the model's actions uniformly (POMCPOW on a discrete problem).
    struct Uniform(Vec<usize>);
    impl ActionProposal<usize, usize> for Uniform {
        fn propose(&mut self, _: NodeBelief<'_, usize>, _: usize, rng: &mut PlannerRng) -> usize {
            self.0[rng.random_range(0..self.0.len())]
        }
    }

    fn planner(
        m: &TabularPomdp,
        sims: u64,
        seed: u64,
    ) -> Pomcpow<'_, TabularPomdp, Uniform, UniformRollout<usize>> {
        let config = PomcpowConfig {
            budget: Budget::Simulations(sims),
            exploration: 300.0,
            seed,
            ..Default::default()
        };
        Pomcpow::new(
            m,
            config,
            Uniform(m.actions()),
            UniformRollout::new(m.actions()).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn an_agent_with_its_filter_listens_then_opens_the_safe_door() {
        use barkeep_pomdp::belief::ParticleFilter;
        use barkeep_pomdp::sim::Agent;
        let tiger = Builtin::Tiger.build().unwrap();
        let name = |a: usize| tiger.action_name(a).unwrap();
        let listen = (0..3).find(|&a| name(a) == "listen").unwrap();
        let left = (0..2)
            .find(|&o| tiger.observation_name(o).unwrap() == "obs-left")
            .unwrap();
        let config = PomcpowConfig {
            budget: Budget::Simulations(5_000),
            exploration: 110.0,
            seed: 4,
            ..Default::default()
        };
        let proposal = ActionsInOrder::new(tiger.actions()).unwrap();
        let rollout = crate::online::MdpRollout::for_model(&tiger).unwrap();
        let planner = Pomcpow::new(&tiger, config, proposal, rollout).unwrap();
        let mut agent = PomcpowAgent::new(planner, ParticleFilter::new(&tiger, 500).unwrap());
        let mut rng = rng_for(1, 0);
        let (a, info) = agent.search(&mut rng).unwrap();
        assert_eq!(name(a), "listen");
        assert_eq!(info.simulations, 5_000);
        // growls on the left, one after another: it opens the right door, never the left
        let mut opened = None;
        for heard in 1..=6 {
            agent.observe(&listen, &left, &mut rng).unwrap();
            let (a, _) = agent.search(&mut rng).unwrap();
            if name(a) != "listen" {
                opened = Some((name(a), heard));
                break;
            }
        }
        let (door, heard) = opened.expect("it opens a door within six agreeing growls");
        assert_eq!(door, "open-right", "after {heard} growls on the left");
    }

    fn uniform() -> ParticleBelief<usize> {
        ParticleBelief {
            particles: vec![0, 1],
            weights: vec![0.5, 0.5],
        }
    }

    #[test]
    fn tiger_listens_at_the_uniform_belief_and_opens_when_sure() {
        let tiger = Builtin::Tiger.build().unwrap();
        let name = |a: usize| tiger.action_name(a).unwrap();
        let (a, info) = planner(&tiger, 20_000, 1).search(&uniform()).unwrap();
        assert_eq!(name(a), "listen", "{info:?}");
        assert!(info.tree_nodes > 100);
        // the tiger is almost surely on the left
        let sure = ParticleBelief {
            particles: vec![0, 1],
            weights: vec![0.995, 0.005],
        };
        // (a short horizon: under 20 steps of random rollouts every future is so negative that
        // delaying it by listening looks better, the known pessimism of random rollouts)
        let mut p = planner(&tiger, 20_000, 1);
        p.config.max_depth = 3;
        let (a, _) = p.search(&sure).unwrap();
        assert_eq!(name(a), "open-right");
    }

    #[test]
    fn same_seed_same_tree_and_the_subtree_is_kept() {
        let tiger = Builtin::Tiger.build().unwrap();
        let mut p1 = planner(&tiger, 5000, 4);
        let mut p2 = planner(&tiger, 5000, 4);
        let (a1, i1) = p1.search(&uniform()).unwrap();
        let (a2, i2) = p2.search(&uniform()).unwrap();
        assert_eq!((a1, i1.value, i1.tree_nodes), (a2, i2.value, i2.tree_nodes));
        p1.update(&a1, &0);
        let (_, info) = p1.search(&uniform()).unwrap();
        assert!(info.reused_visits > 0);
        // an action never tried at the root: a new tree
        p2.update(&99, &0);
        let (_, info) = p2.search(&uniform()).unwrap();
        assert_eq!(info.reused_visits, 0);
    }

    #[test]
    fn bad_root_beliefs_are_refused() {
        let tiger = Builtin::Tiger.build().unwrap();
        let mut p = planner(&tiger, 10, 0);
        let empty = ParticleBelief {
            particles: vec![],
            weights: vec![],
        };
        assert!(p.search(&empty).is_err());
        let zero = ParticleBelief {
            particles: vec![0],
            weights: vec![0.0],
        };
        assert!(p.search(&zero).is_err());
    }
}
