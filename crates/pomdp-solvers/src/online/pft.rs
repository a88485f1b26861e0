//! PFT-DPW: the particle-filter tree with double progressive widening (Sunberg & Kochenderfer,
//! "Online Algorithms for POMDPs with Continuous State, Action, and Observation Spaces", ICAPS
//! 2018, §4.1), over any [`Generative`] model and any belief [`Updater`].
//!
//! Unlike POMCP and POMCPOW, whose simulations carry one sampled state down the tree, PFT plans
//! on the **belief MDP**: every node holds a whole belief, and a simulation moves from belief to
//! belief.
//! - **Action progressive widening**: a node with `N` visits has at most `k_a·N^α_a` actions; a
//!   new one comes from a [`BeliefProposal`] that sees the node's belief (a proposal can centre
//!   its candidates on a base policy's action, on both sides of it).
//! - **Belief progressive widening**: an action node with `N` visits has at most `k_o·N^α_o`
//!   children. A new child is made by drawing a state from the parent's belief
//!   ([`BeliefSampler::sample_state`]), stepping the model to an observation, and updating the
//!   parent's belief with it (the updater's own Bayes rule, exact or particle). Its reward is the
//!   belief's expected reward when the sampler gives one ([`BeliefSampler::expected_reward`]),
//!   else the sampled transition's. Beyond the limit a simulation follows an existing child, in
//!   proportion to how often it was generated. A generated observation equal to an existing
//!   child's joins that child (discrete observations give the exact belief tree).
//! - **Leaf values from the belief**: a new child is valued by a [`LeafValue`] of its belief,
//!   for instance [`BeliefPolicyRollout`]: a base policy run *on the belief*, updated by the
//!   simulated observations, so that information-gathering is worth what it is worth (a rollout
//!   on a sampled true state is clairvoyant and values information at nothing).
//!
//! After a real step, [`Pft::update`] keeps the subtree below the action and the observation
//! when the tree holds exactly that observation; otherwise (continuous observations) the next
//! search starts a new tree. The root's belief is always the caller's.
//!
//! What differs from the paper: the paper's generative step is a fixed-size particle filter
//! (`G_PF(m)`); here it is whatever [`Updater`] the caller plans with (the exact Bayes filter of a
//! tabular model, a particle filter, or a domain's own grid filter), and equal observations are
//! merged into one child.

use std::fmt::Debug;

use barkeep_pomdp::belief::{ExactUpdater, ParticleBelief, ParticleFilter, Updater};
use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::{Generative, ObsWeight, TabularPomdp};
use rand::Rng;

use super::tree::{self, pick, ActionNode, NONE};
pub use super::ActionsInOrder;
use super::{Budget, PlannerRng, SearchInfo, UcbTables};
use crate::{Result, SolverError};

/// PFT-DPW's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct PftConfig {
    /// The search horizon in steps (default 20).
    pub max_depth: usize,
    /// UCB1's exploration constant (default 1; scale it with the reward range).
    pub exploration: f64,
    /// Action widening `k_a` (default 4).
    pub k_action: f64,
    /// Action widening exponent `α_a` (default 0.5).
    pub alpha_action: f64,
    /// Belief widening `k_o` (default 4).
    pub k_observation: f64,
    /// Belief widening exponent `α_o` (default 0.25).
    pub alpha_observation: f64,
    /// Simulations or time per search (default 1000 simulations).
    pub budget: Budget,
    /// How the root's action is chosen after the search (default the best value).
    pub choice: RootChoice,
    /// Common random numbers (default off): the `n`-th visit of every action of a node draws
    /// its state, its step and its leaf value from the same random stream, so that the actions
    /// of a node are compared on the same scenarios (as in a paired test) rather than on
    /// independent draws. Deterministic for a seed either way.
    pub common_numbers: bool,
    /// The seed of the planner's generator (default 0).
    pub seed: u64,
}

/// How a search picks the action it returns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RootChoice {
    /// The highest estimated value among the tried actions (ties to the most visited).
    #[default]
    BestValue,
    /// The most visited action (ties to the higher value): UCB1 spends its simulations on the
    /// actions it believes best, and a count is less exposed than a mean to a few lucky
    /// returns (the winner's curse of a rarely tried action).
    MostVisited,
    /// The first action the proposal gave at the root (a base policy's, for a proposal that
    /// starts with it) unless the most visited action's mean beats it by more than `z`
    /// standard errors of the difference (Welch, from the returns' variances): the search
    /// leaves its base policy only on evidence.
    KeepFirst {
        /// The one-sided z of the test (1.645 for 95 %).
        z: f64,
    },
}

impl Default for PftConfig {
    fn default() -> Self {
        PftConfig {
            max_depth: 20,
            exploration: 1.0,
            k_action: 4.0,
            alpha_action: 0.5,
            k_observation: 4.0,
            alpha_observation: 0.25,
            budget: Budget::Simulations(1000),
            choice: RootChoice::BestValue,
            common_numbers: false,
            seed: 0,
        }
    }
}

impl PftConfig {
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

/// A belief updater that can also draw states from its beliefs: what PFT needs of a filter.
pub trait BeliefSampler: Updater {
    /// The model's state.
    type State;

    /// A state drawn from `belief`.
    fn sample_state(&self, belief: &Self::Belief, rng: &mut PlannerRng) -> Self::State;

    /// The expected reward of `action` in `belief`, where `sampled` is the reward of one
    /// transition from a state drawn from it. The default is `sampled` (unbiased, noisier); a
    /// sampler that can average over its belief should.
    fn expected_reward(&self, belief: &Self::Belief, action: &Self::Action, sampled: f64) -> f64 {
        let _ = (belief, action);
        sampled
    }
}

/// Where new actions come from when a node widens.
pub trait BeliefProposal<B, A> {
    /// A new action to try at a node with `belief` that has tried `tried` actions, `depth` steps
    /// below the root.
    fn propose(&mut self, belief: &B, tried: usize, depth: usize, rng: &mut PlannerRng) -> A;
}

/// The value estimate of a new belief node.
pub trait LeafValue<B> {
    /// An estimate of the discounted return from `belief` over at most `steps` more steps.
    fn value(&mut self, belief: &B, steps: usize, rng: &mut PlannerRng) -> Result<f64>;
}

/// A leaf value of zero: the tree alone estimates values (a sparse-sampling search).
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroLeaf;

impl<B> LeafValue<B> for ZeroLeaf {
    fn value(&mut self, _belief: &B, _steps: usize, _rng: &mut PlannerRng) -> Result<f64> {
        Ok(0.0)
    }
}

/// A policy that acts on beliefs (a base policy for [`BeliefPolicyRollout`]).
pub trait BeliefPolicy<B, A> {
    /// The action in `belief`.
    fn action(&mut self, belief: &B, rng: &mut PlannerRng) -> A;
}

/// An α-vector policy (QMDP's vectors, or a solved policy) acts on the exact belief: the action
/// of its best vector there.
impl BeliefPolicy<Vec<f64>, usize> for barkeep_pomdp::policy::AlphaVectorPolicy {
    fn action(&mut self, belief: &Vec<f64>, _rng: &mut PlannerRng) -> usize {
        barkeep_pomdp::policy::AlphaVectorPolicy::action(self, belief)
    }
}

/// Uniformly random actions, whatever the belief.
impl<B, A: Clone> BeliefPolicy<B, A> for super::UniformRollout<A> {
    fn action(&mut self, belief: &B, rng: &mut PlannerRng) -> A {
        let _ = belief;
        <Self as super::RolloutPolicy<(), A>>::action(self, &(), rng)
    }
}

/// The leaf value of a base policy run on the belief: a state drawn from the leaf's belief is
/// the truth of one simulated episode; the policy acts on the belief, which the updater moves on
/// by each simulated observation, until a terminal step or `steps` steps. The return is what the
/// base policy would earn from that belief, information-gathering included.
pub struct BeliefPolicyRollout<'m, M, U, P> {
    model: &'m M,
    updater: U,
    policy: P,
    rollouts: usize,
}

impl<'m, M, U, P> BeliefPolicyRollout<'m, M, U, P> {
    /// `policy` run on the beliefs of `updater`, in `model`, once per leaf.
    pub fn new(model: &'m M, updater: U, policy: P) -> Self {
        BeliefPolicyRollout {
            model,
            updater,
            policy,
            rollouts: 1,
        }
    }

    /// The mean of `n` runs per leaf (at least 1): a less noisy leaf at `n` times the cost.
    pub fn with_rollouts(mut self, n: usize) -> Self {
        self.rollouts = n.max(1);
        self
    }
}

impl<M, U, P> LeafValue<U::Belief> for BeliefPolicyRollout<'_, M, U, P>
where
    M: Generative,
    U: BeliefSampler<State = M::State, Action = M::Action, Observation = M::Observation>,
    P: BeliefPolicy<U::Belief, M::Action>,
{
    fn value(&mut self, belief: &U::Belief, steps: usize, rng: &mut PlannerRng) -> Result<f64> {
        let mut sum = 0.0;
        for _ in 0..self.rollouts {
            sum += self.run(belief, steps, rng)?;
        }
        Ok(sum / self.rollouts as f64)
    }
}

impl<M, U, P> BeliefPolicyRollout<'_, M, U, P>
where
    M: Generative,
    U: BeliefSampler<State = M::State, Action = M::Action, Observation = M::Observation>,
    P: BeliefPolicy<U::Belief, M::Action>,
{
    /// One run of the policy from `belief`.
    fn run(&mut self, belief: &U::Belief, steps: usize, rng: &mut PlannerRng) -> Result<f64> {
        let gamma = self.model.discount();
        let mut s = self.updater.sample_state(belief, rng);
        let mut b = belief.clone();
        let (mut total, mut discount) = (0.0, 1.0);
        for t in 0..steps {
            if self.model.is_terminal(&s) {
                break;
            }
            let a = self.policy.action(&b, rng);
            let step = self.model.step(&s, &a, rng);
            total += discount * step.reward;
            discount *= gamma;
            if step.terminal || t + 1 == steps {
                break;
            }
            b = self.updater.update(&b, &a, &step.observation, rng)?;
            s = step.next_state;
        }
        Ok(total)
    }
}

impl<B, A: Clone> BeliefProposal<B, A> for ActionsInOrder<A> {
    fn propose(&mut self, _belief: &B, tried: usize, _depth: usize, _rng: &mut PlannerRng) -> A {
        self.nth(tried)
    }
}

/// The exact Bayes filter draws states from its dense belief and averages `R(s, a)` over it.
impl BeliefSampler for ExactUpdater<'_> {
    type State = usize;

    fn sample_state(&self, belief: &Vec<f64>, rng: &mut PlannerRng) -> usize {
        pick(belief, belief.iter().sum(), rng.random::<f64>())
    }

    fn expected_reward(&self, belief: &Vec<f64>, &action: &usize, sampled: f64) -> f64 {
        let model: &TabularPomdp = self.model();
        if model.has_outcome_rewards() {
            return sampled;
        }
        let r = model.reward_vector(action);
        belief.iter().zip(r).map(|(b, r)| b * r).sum()
    }
}

/// A particle filter draws a particle by weight.
impl<M> BeliefSampler for ParticleFilter<'_, M>
where
    M: Generative + ObsWeight,
    M::Action: Debug,
    M::Observation: Debug,
{
    type State = M::State;

    fn sample_state(&self, belief: &ParticleBelief<M::State>, rng: &mut PlannerRng) -> M::State {
        let total: f64 = belief.weights.iter().sum();
        belief.particles[pick(&belief.weights, total, rng.random::<f64>())].clone()
    }
}

/// The belief a node holds (every node does, outside compaction).
fn held<B, O>(node: &BeliefNode<B, O>) -> &B {
    node.belief
        .as_ref()
        .expect("every node of the tree holds its belief outside compaction")
}

#[derive(Debug, Clone)]
struct BeliefNode<B, O> {
    /// The node's belief (taken out only while the tree is compacted).
    belief: Option<B>,
    /// The observation on the edge from the parent action (None at the root).
    observation: Option<O>,
    /// The reward of the edge from the parent action.
    reward: f64,
    /// The step into this node ended the episode.
    terminal: bool,
    /// How often the parent action generated this child.
    count: u32,
    /// Next sibling under the same action node.
    next: u32,
    visits: u32,
    first_action: u32,
    n_actions: u32,
}

impl<B, O> BeliefNode<B, O> {
    fn new(belief: Option<B>, observation: Option<O>, reward: f64, terminal: bool) -> Self {
        BeliefNode {
            belief,
            observation,
            reward,
            terminal,
            count: 0,
            next: NONE,
            visits: 0,
            first_action: NONE,
            n_actions: 0,
        }
    }
}

/// The PFT-DPW planner on model `M` with belief updater `U`, proposal `P` and leaf value `V`.
pub struct Pft<'m, M: Generative, U: Updater, P, V> {
    model: &'m M,
    updater: U,
    config: PftConfig,
    proposal: P,
    leaf: V,
    rng: PlannerRng,
    beliefs: Vec<BeliefNode<U::Belief, M::Observation>>,
    actions: Vec<ActionNode<M::Action>>,
    ucb: UcbTables,
    max_depth_seen: usize,
    steps: u64,
}

impl<'m, M, U, P, V> Pft<'m, M, U, P, V>
where
    M: Generative,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    U: BeliefSampler<State = M::State, Action = M::Action, Observation = M::Observation>,
    P: BeliefProposal<U::Belief, M::Action>,
    V: LeafValue<U::Belief>,
{
    /// A planner with an empty tree.
    pub fn new(model: &'m M, updater: U, config: PftConfig, proposal: P, leaf: V) -> Result<Self> {
        config.validate()?;
        Ok(Pft {
            model,
            updater,
            rng: rng_for(config.seed, 1),
            config,
            proposal,
            leaf,
            beliefs: vec![BeliefNode::new(None, None, 0.0, false)],
            actions: Vec::new(),
            ucb: UcbTables::new(),
            max_depth_seen: 0,
            steps: 0,
        })
    }

    /// The proposal, for a caller that steers it between searches.
    pub fn proposal_mut(&mut self) -> &mut P {
        &mut self.proposal
    }

    /// The updater the tree's beliefs come from.
    pub fn updater(&self) -> &U {
        &self.updater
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
        self.beliefs = vec![BeliefNode::new(None, None, 0.0, false)];
        self.actions.clear();
    }

    /// Runs one search from `belief` and returns the action of highest estimated value. The
    /// tree kept since the last [`Pft::update`] is searched on: `belief` must be the belief that
    /// update led to (the caller's current belief); [`SearchFrom`](super::SearchFrom) searches
    /// from any belief in a new tree.
    pub fn search(&mut self, belief: &U::Belief) -> Result<(M::Action, SearchInfo)> {
        let clock = self.config.budget.start();
        self.beliefs[0].belief = Some(belief.clone());
        let reused = self.beliefs[0].visits as u64;
        self.max_depth_seen = 0;
        let mut done = 0u64;
        while !clock.exhausted(done) {
            self.simulate(0, 0)?;
            done += 1;
        }
        let by_visits = !matches!(self.config.choice, RootChoice::BestValue);
        let mut best = tree::best(&self.actions, self.beliefs[0].first_action, by_visits);
        if let (RootChoice::KeepFirst { z }, Some(b)) = (self.config.choice, best) {
            let first = tree::list(&self.actions, self.beliefs[0].first_action)
                .find(|&a| self.actions[a as usize].order == 0)
                .unwrap_or(NONE);
            if first != NONE && first != b && self.actions[first as usize].visits > 1 {
                let (f, m) = (&self.actions[first as usize], &self.actions[b as usize]);
                let se = (f.mean_variance() + m.mean_variance()).sqrt();
                // (an infinite or undefined bar keeps the first action too)
                let beaten = (m.value - f.value).partial_cmp(&(z * se));
                if beaten != Some(std::cmp::Ordering::Greater) {
                    best = Some(first);
                }
            }
        }
        let Some(b) = best else {
            return Err(SolverError::invalid(
                "search",
                "no action was tried at the root",
            ));
        };
        let node = &self.actions[b as usize];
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
            let tried = node.n_actions as usize;
            let action =
                self.proposal
                    .propose(held(&self.beliefs[h as usize]), tried, depth, &mut self.rng);
            if tree::find(&self.actions, node.first_action, &action) == NONE {
                let idx = self.actions.len() as u32;
                let node = &mut self.beliefs[h as usize];
                self.actions
                    .push(ActionNode::new(action, node.first_action, tried as u32));
                node.first_action = idx;
                node.n_actions += 1;
            }
        }
        let node = &self.beliefs[h as usize];
        let c_sqrt_ln = self.config.exploration * self.ucb.ln(node.visits).sqrt();
        tree::ucb_pick(&self.actions, node.first_action, &self.ucb, c_sqrt_ln)
    }

    /// One simulation from belief node `h` at `depth`: its discounted return.
    fn simulate(&mut self, h: u32, depth: usize) -> Result<f64> {
        if depth >= self.config.max_depth || self.beliefs[h as usize].terminal {
            return Ok(0.0);
        }
        self.max_depth_seen = self.max_depth_seen.max(depth);
        let a = self.widen_actions(h, depth);
        let action = self.actions[a as usize].action.clone();
        let an = &self.actions[a as usize];
        let limit =
            self.config.k_observation * (an.visits as f64).powf(self.config.alpha_observation);
        let gamma = self.model.discount();
        let mut paired = self.config.common_numbers.then(|| {
            rng_for(
                self.config.seed ^ (self.steps << 40),
                ((h as u64) << 32) | an.visits as u64,
            )
        });
        let (child, fresh) = if an.n_children == 0 || (an.n_children as f64) <= limit {
            let b = held(&self.beliefs[h as usize]);
            let r = paired.as_mut().unwrap_or(&mut self.rng);
            let s = self.updater.sample_state(b, r);
            let step = self.model.step(&s, &action, r);
            let mut c = an.first_child;
            while c != NONE
                && self.beliefs[c as usize].observation.as_ref() != Some(&step.observation)
            {
                c = self.beliefs[c as usize].next;
            }
            if c != NONE {
                (c, false)
            } else {
                let next = if step.terminal {
                    b.clone()
                } else {
                    self.updater.update(b, &action, &step.observation, r)?
                };
                let reward = self.updater.expected_reward(b, &action, step.reward);
                let c = self.beliefs.len() as u32;
                let mut node =
                    BeliefNode::new(Some(next), Some(step.observation), reward, step.terminal);
                let an = &mut self.actions[a as usize];
                node.next = an.first_child;
                an.first_child = c;
                an.n_children += 1;
                self.beliefs.push(node);
                (c, true)
            }
        } else {
            // follow an existing child with probability count / Σ count
            let mut target = self.rng.random_range(0..an.child_count.max(1));
            let mut c = an.first_child;
            loop {
                let node = &self.beliefs[c as usize];
                if target < node.count || node.next == NONE {
                    break (c, false);
                }
                target -= node.count;
                c = node.next;
            }
        };
        self.beliefs[child as usize].count += 1;
        self.actions[a as usize].child_count += 1;
        let node = &self.beliefs[child as usize];
        let (reward, terminal) = (node.reward, node.terminal);
        let total = if terminal {
            reward
        } else if fresh {
            let steps = self.config.max_depth.saturating_sub(depth + 1);
            let b = held(&self.beliefs[child as usize]);
            let r = paired.as_mut().unwrap_or(&mut self.rng);
            reward + gamma * self.leaf.value(b, steps, r)?
        } else {
            reward + gamma * self.simulate(child, depth + 1)?
        };
        self.beliefs[h as usize].visits += 1;
        self.actions[a as usize].record(total);
        Ok(total)
    }

    /// Keeps the subtree below `action` and `observation` when the tree holds exactly that
    /// observation under that root action; otherwise the next search starts a new tree. The next
    /// [`Pft::search`] takes the updated belief from the caller either way.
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
            self.beliefs = vec![BeliefNode::new(None, None, 0.0, false)];
            self.actions.clear();
        } else {
            self.compact(child);
        }
    }

    /// Rebuilds the arenas with only the subtree below `root`, which becomes node 0.
    fn compact(&mut self, root: u32) {
        let mut beliefs: Vec<BeliefNode<U::Belief, M::Observation>> = Vec::new();
        let mut actions: Vec<ActionNode<M::Action>> = Vec::new();
        let mut queue = std::collections::VecDeque::new();
        let take = |b: &mut BeliefNode<U::Belief, M::Observation>| BeliefNode {
            count: b.count,
            visits: b.visits,
            ..BeliefNode::new(b.belief.take(), b.observation.take(), b.reward, b.terminal)
        };
        let mut new_root = take(&mut self.beliefs[root as usize]);
        new_root.observation = None;
        beliefs.push(new_root);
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
                    let next_old = self.beliefs[c as usize].next;
                    let mut node = take(&mut self.beliefs[c as usize]);
                    let new_child = beliefs.len() as u32;
                    node.next = actions[idx as usize].first_child;
                    actions[idx as usize].first_child = new_child;
                    actions[idx as usize].n_children += 1;
                    beliefs.push(node);
                    queue.push_back((c, new_child));
                    c = next_old;
                }
                a = self.actions[a as usize].next;
            }
        }
        self.beliefs = beliefs;
        self.actions = actions;
    }
}

/// PFT with the belief it plans from, as an agent for [`barkeep_pomdp::sim::evaluate_agents`]:
/// the planner's own updater keeps the belief.
pub struct PftAgent<'m, M: Generative, U: Updater, P, V> {
    planner: Pft<'m, M, U, P, V>,
    belief: Option<U::Belief>,
}

impl<'m, M, U, P, V> PftAgent<'m, M, U, P, V>
where
    M: Generative,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    U: BeliefSampler<State = M::State, Action = M::Action, Observation = M::Observation>,
    P: BeliefProposal<U::Belief, M::Action>,
    V: LeafValue<U::Belief>,
{
    /// `planner` searching from the beliefs its updater keeps, from the updater's initial one.
    pub fn new(planner: Pft<'m, M, U, P, V>) -> Self {
        PftAgent {
            planner,
            belief: None,
        }
    }

    /// The current belief (the updater's initial one until the first observation).
    pub fn belief(&mut self, rng: &mut SimRng) -> Result<&U::Belief> {
        if self.belief.is_none() {
            self.belief = Some(self.planner.updater.initial_belief(rng)?);
        }
        Ok(self.belief.as_ref().expect("just set"))
    }

    /// One search from the current belief.
    pub fn search(&mut self, rng: &mut SimRng) -> Result<(M::Action, SearchInfo)> {
        self.belief(rng)?;
        let b = self.belief.as_ref().expect("set above");
        self.planner.search(b)
    }
}

impl<M, U, P, V> barkeep_pomdp::sim::Agent<M::Action, M::Observation> for PftAgent<'_, M, U, P, V>
where
    M: Generative,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    U: BeliefSampler<State = M::State, Action = M::Action, Observation = M::Observation>,
    P: BeliefProposal<U::Belief, M::Action>,
    V: LeafValue<U::Belief>,
{
    type Error = SolverError;

    fn act(&mut self, rng: &mut SimRng) -> Result<M::Action> {
        Ok(self.search(rng)?.0)
    }

    /// The belief's update and the tree's.
    fn observe(
        &mut self,
        action: &M::Action,
        observation: &M::Observation,
        rng: &mut SimRng,
    ) -> Result<()> {
        let b = self.belief(rng)?.clone();
        self.belief = Some(self.planner.updater.update(&b, action, observation, rng)?);
        self.planner.update(action, observation);
        Ok(())
    }
}

impl<M, U, P, V> super::SearchFrom<U::Belief> for Pft<'_, M, U, P, V>
where
    M: Generative,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    U: BeliefSampler<State = M::State, Action = M::Action, Observation = M::Observation>,
    P: BeliefProposal<U::Belief, M::Action>,
    V: LeafValue<U::Belief>,
{
    type Action = M::Action;

    fn search_from(&mut self, belief: &U::Belief) -> Result<(M::Action, SearchInfo)> {
        self.reset();
        self.search(belief)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::gen::Builtin;
    use barkeep_pomdp::sim::{evaluate_agents, Agent, EvalConfig};
    use barkeep_pomdp::{DiscreteActions, ExplicitPomdp};

    type TigerPft<'m> = Pft<'m, TabularPomdp, ExactUpdater<'m>, ActionsInOrder<usize>, ZeroLeaf>;

    fn planner(m: &TabularPomdp, sims: u64, seed: u64, depth: usize) -> TigerPft<'_> {
        let config = PftConfig {
            budget: Budget::Simulations(sims),
            exploration: 20.0,
            max_depth: depth,
            k_action: 3.0,
            seed,
            ..Default::default()
        };
        Pft::new(
            m,
            ExactUpdater::new(m),
            config,
            ActionsInOrder::new(m.actions()).unwrap(),
            ZeroLeaf,
        )
        .unwrap()
    }

    #[test]
    fn tiger_listens_at_the_uniform_belief_and_opens_when_sure() {
        let tiger = Builtin::Tiger.build().unwrap();
        let name = |a: usize| tiger.action_name(a).unwrap();
        let (a, info) = planner(&tiger, 5_000, 1, 4)
            .search(&vec![0.5, 0.5])
            .unwrap();
        assert_eq!(name(a), "listen", "{info:?}");
        // two observations: the exact belief tree, far smaller than one node per simulation
        assert!(info.tree_nodes > 20 && info.tree_nodes < 5_000, "{info:?}");
        let left = (0..2)
            .find(|&s| tiger.state_label(s).contains("left"))
            .unwrap();
        let mut sure = vec![0.005; 2];
        sure[left] = 0.995;
        let (a, _) = planner(&tiger, 5_000, 1, 4).search(&sure).unwrap();
        assert_eq!(name(a), "open-right");
    }

    #[test]
    fn pft_on_tiger_earns_near_the_optimal_value() {
        // the optimal discounted value of Tiger from the uniform belief is 19.37 (SARSOP)
        let tiger = Builtin::Tiger.build().unwrap();
        let cfg = EvalConfig {
            episodes: 200,
            max_steps: 60,
            seed: 3,
        };
        let r = evaluate_agents(
            &tiger,
            |i| Ok::<_, SolverError>(PftAgent::new(planner(&tiger, 3_000, i as u64, 4))),
            &cfg,
            &|| {},
        )
        .unwrap();
        // (a random policy earns about −40, always listening −20)
        assert!(r.ci95[0] <= 19.37 && r.ci95[1] >= 17.0, "{r:?}");
        assert!(r.mean > 13.0, "{r:?}");
    }

    #[test]
    fn same_seed_same_tree_and_the_subtree_is_kept() {
        let tiger = Builtin::Tiger.build().unwrap();
        let mut p1 = planner(&tiger, 2000, 4, 6);
        let mut p2 = planner(&tiger, 2000, 4, 6);
        let u = vec![0.5, 0.5];
        let (a1, i1) = p1.search(&u).unwrap();
        let (a2, i2) = p2.search(&u).unwrap();
        assert_eq!((a1, i1.value, i1.tree_nodes), (a2, i2.value, i2.tree_nodes));
        p1.update(&a1, &0);
        let b = ExactUpdater::new(&tiger)
            .update(&u, &a1, &0, &mut rng_for(0, 0))
            .unwrap();
        let (_, info) = p1.search(&b).unwrap();
        assert!(info.reused_visits > 0, "{info:?}");
        // an action never tried at the root: a new tree
        p2.update(&99, &0);
        let (_, info) = p2.search(&u).unwrap();
        assert_eq!(info.reused_visits, 0);
    }

    #[test]
    fn a_base_policy_on_the_belief_values_the_leaves() {
        // listen until the belief is sure, then open the other door: the belief rollout of this
        // policy earns the information it gathers
        struct ListenThenOpen<'m>(&'m TabularPomdp);
        impl BeliefPolicy<Vec<f64>, usize> for ListenThenOpen<'_> {
            fn action(&mut self, b: &Vec<f64>, _rng: &mut PlannerRng) -> usize {
                let name = |a: usize| self.0.action_name(a).unwrap();
                let find = |n: &str| (0..3).find(|&a| name(a) == n).unwrap();
                let left = (0..2)
                    .find(|&s| self.0.state_label(s).contains("left"))
                    .unwrap();
                if b[left] > 0.95 {
                    find("open-right")
                } else if b[left] < 0.05 {
                    find("open-left")
                } else {
                    find("listen")
                }
            }
        }
        let tiger = Builtin::Tiger.build().unwrap();
        let u = ExactUpdater::new(&tiger);
        let mut leaf = BeliefPolicyRollout::new(&tiger, u, ListenThenOpen(&tiger));
        let mut rng = rng_for(7, 0);
        let n = 4000;
        let values: Vec<f64> = (0..n)
            .map(|_| leaf.value(&vec![0.5, 0.5], 60, &mut rng).unwrap())
            .collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        let se = sd / (n as f64).sqrt();
        // listening to 95 % is close to optimal (19.37 from the uniform belief) but never above
        // it; a clairvoyant rollout (which opens the safe door at once, every time) earns ~190
        assert!(mean > 12.0 && mean < 19.37 + 3.0 * se, "{mean} ± {se}");
        let mut a = PftAgent::new(
            Pft::new(
                &tiger,
                u,
                PftConfig {
                    budget: Budget::Simulations(500),
                    exploration: 100.0,
                    ..Default::default()
                },
                ActionsInOrder::new(tiger.actions()).unwrap(),
                BeliefPolicyRollout::new(&tiger, u, ListenThenOpen(&tiger)),
            )
            .unwrap(),
        );
        let act = a.act(&mut rng).unwrap();
        assert_eq!(tiger.action_name(act).unwrap(), "listen");
    }

    #[test]
    fn keep_first_leaves_the_first_action_only_on_evidence() {
        let tiger = Builtin::Tiger.build().unwrap();
        let name = |a: usize| tiger.action_name(a).unwrap();
        let find = |n: &str| (0..3).find(|&a| name(a) == n).unwrap();
        // the first proposal opens a door at the uniform belief: clearly worse than listening
        let order = vec![find("open-left"), find("listen"), find("open-right")];
        let search = |z: f64| {
            let config = PftConfig {
                budget: Budget::Simulations(3000),
                exploration: 20.0,
                max_depth: 4,
                k_action: 3.0,
                choice: RootChoice::KeepFirst { z },
                seed: 2,
                ..Default::default()
            };
            let mut p = Pft::new(
                &tiger,
                ExactUpdater::new(&tiger),
                config,
                ActionsInOrder::new(order.clone()).unwrap(),
                ZeroLeaf,
            )
            .unwrap();
            p.search(&vec![0.5, 0.5]).unwrap().0
        };
        assert_eq!(name(search(1.645)), "listen");
        // an impossible bar keeps the first action whatever the search found
        assert_eq!(name(search(1e9)), "open-left");
    }

    #[test]
    fn bad_configurations_are_refused() {
        let tiger = Builtin::Tiger.build().unwrap();
        for config in [
            PftConfig {
                budget: Budget::Simulations(0),
                ..Default::default()
            },
            PftConfig {
                alpha_action: 1.5,
                ..Default::default()
            },
            PftConfig {
                exploration: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(Pft::new(
                &tiger,
                ExactUpdater::new(&tiger),
                config,
                ActionsInOrder::new(tiger.actions()).unwrap(),
                ZeroLeaf,
            )
            .is_err());
        }
    }
}
