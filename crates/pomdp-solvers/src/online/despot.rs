//! DESPOT (Somani, Ye, Hsu & Lee, NIPS 2013; Ye, Somani, Hsu & Lee, JAIR 2017): an online
//! search on a *determinized sparse partially observable tree*. `K` scenarios are drawn at the
//! root — a start state from the belief and a stream of random numbers — and every simulated
//! step of scenario `φ` at depth `d` draws from stream `(φ, d)`, so a scenario's future under a
//! policy is fixed. A node holds the scenarios that reach it; its children under action `a`
//! split them by observation. The tree is explored anytime (the JAIR paper's Algorithm 2): a
//! trial descends along the action of largest upper bound `μ(b, a)` and the child of largest
//! *excess uncertainty* `E(b′) = ε(b′) − (|Φ_b′|/K)·ξ·ε(b₀)`, stops where `E < 0` or at depth
//! `D`, and backs both bounds up the path. The values are *regularised weighted discounted
//! utilities* (RWDU): a node's utility is weighted by `|Φ_b|/K · γ^Δ(b)`, and every action edge
//! costs `λ`, so a small subtree is preferred to a large one that is only luckily better on the
//! sampled scenarios.
//!
//! The bounds at a new node come from a [`DespotBounds`]: the average over its scenarios of a
//! lower bound (the value of a default policy) and of an upper bound. [`TabularBounds`] builds
//! them from any tabular model — the blind-policy lower bound (the best action repeated forever,
//! a policy that needs no knowledge of the state) and the MDP's optimal values — so no domain
//! knowledge is needed; a model may supply its own.
//!
//! At the root the action of largest lower bound `ℓ(b₀, a)` is taken (the default policy's,
//! when no searched action beats the root's own default value). What differs from the papers:
//! the tree is rebuilt at every decision (as the papers do); the search stops when its budget
//! (trials, or seconds) is spent or the root's RWDU gap closes; the default policy's action at
//! the root is the lower bound's best blind action.
//!
//! A model may also bring a policy: [`TabularBounds::with_policy`] adds an α-vector policy (an
//! offline solver's, for instance; [`PolicyLower`]) as another default policy, so a node's lower
//! bound is at least the best vector's value at its scenarios. The search then starts from that
//! policy and takes another action at the root only where its scenarios show one is better
//! (`eval --planner despot --default-policy FILE.policy`).
//!
//! An option the papers do not have, off by default: [`DespotConfig::lazy_lower`] gives a new
//! node the bounds' cheap lower bound ([`DespotBounds::quick_lower`], the blind policy for
//! [`TabularBounds`]) and simulates the default policy only when a trial first reaches the
//! node. An expansion makes one child per action and observation and a trial follows one of
//! them, so on RockSample 7,8 this runs about six times as many trials per second (357
//! against 58 per CPU-second, at 0.1 s per step; see BENCHMARKS.md).

use std::fmt::Debug;
use std::sync::Arc;

use barkeep_pomdp::belief::ParticleBelief;
use barkeep_pomdp::factors::StateFactors;
use barkeep_pomdp::policy::{AlphaVectorPolicy, LoadedPolicy, WindowedPolicy};
use barkeep_pomdp::rng::{mix64, rng_for};
use barkeep_pomdp::{DiscreteActions, Generative, TabularPomdp};

use super::{Budget, SearchInfo};
use crate::{Result, SolverError};

/// DESPOT's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct DespotConfig {
    /// Scenarios `K` sampled at the root (default 500, the papers').
    pub scenarios: usize,
    /// The deepest node `D` (default 90, the papers').
    pub max_depth: usize,
    /// The regularisation `λ`: what each action edge of the policy costs, in RWDU (default 0,
    /// the papers' anytime DESPOT without regularisation; 0.1 is their regularised choice on some
    /// problems).
    pub lambda: f64,
    /// The target gap fraction `ξ` of the excess uncertainty (default 0.95, the papers').
    pub xi: f64,
    /// Trials (count) or time per search.
    pub budget: Budget,
    /// The seed of the scenarios.
    pub seed: u64,
    /// Start a new node with its bounds' cheap lower bound ([`DespotBounds::quick_lower`]) and
    /// compute the full one only when a trial first reaches the node (default false: every
    /// node gets the full lower bound when it is made, as in the papers). An expansion makes a
    /// child per action and observation, and most are never visited: on RockSample most of a
    /// search's time is their default-policy simulations.
    pub lazy_lower: bool,
}

impl Default for DespotConfig {
    fn default() -> Self {
        DespotConfig {
            scenarios: 500,
            max_depth: 90,
            lambda: 0.0,
            xi: 0.95,
            budget: Budget::Simulations(1000),
            seed: 0,
            lazy_lower: false,
        }
    }
}

impl DespotConfig {
    fn validate(&self) -> Result<()> {
        super::validate_search(
            &self.budget,
            self.max_depth,
            &[("lambda", self.lambda), ("xi", self.xi)],
        )?;
        if !(1..=1_000_000).contains(&self.scenarios) {
            return Err(SolverError::invalid(
                "scenarios",
                format!("{}: expected 1 to 10^6", self.scenarios),
            ));
        }
        if self.xi > 1.0 {
            return Err(SolverError::invalid(
                "xi",
                format!("{}: expected a fraction in [0, 1]", self.xi),
            ));
        }
        Ok(())
    }
}

/// A node's scenarios, as the bounds see them: their states, and each one's random numbers at
/// any depth (the streams the tree's own steps draw from, so a default policy simulated on them
/// meets the futures the tree does).
pub struct ScenarioSet<'a, S> {
    /// The scenarios' states at the node.
    pub states: &'a [S],
    /// Their ids.
    pub scenarios: &'a [u32],
    /// The node's depth.
    pub depth: usize,
    key: u64,
}

impl<S> ScenarioSet<'_, S> {
    /// The random numbers of the `k`-th scenario of the set at `depth`.
    pub fn rng(&self, k: usize, depth: usize) -> impl rand::RngCore {
        scenario_rng(self.key, self.scenarios[k], depth)
    }
}

/// The bounds DESPOT starts a node with, over the node's scenarios.
pub trait DespotBounds<S> {
    /// The default policy's value from the scenarios (their mean), and its first action: a lower
    /// bound on the optimal value.
    fn lower(&self, set: &ScenarioSet<'_, S>) -> (f64, usize);
    /// An upper bound on the optimal value from these states (their mean).
    fn upper(&self, states: &[S]) -> f64;
    /// A cheaper lower bound than [`DespotBounds::lower`] (their mean, and a first action), for
    /// the nodes no trial has reached yet when [`DespotConfig::lazy_lower`] is set; `None` (the
    /// default) when there is none, and then every node gets the full one.
    fn quick_lower(&self, _set: &ScenarioSet<'_, S>) -> Option<(f64, usize)> {
        None
    }
}

/// Bounds of a tabular model from the model alone. Upper: the MDP's optimal state values. Lower:
/// the better of two default policies, both executable from the observations alone (so their
/// values are lower bounds): the best blind policy (one action repeated forever), and — with a
/// rollout horizon `H > 0` — QMDP's action at the empirical belief of the scenarios that share an
/// observation history, simulated on the scenarios' own random numbers for `H` steps, then the
/// best blind policy at the states reached.
#[derive(Debug, Clone)]
pub struct TabularBounds<'m> {
    model: &'m TabularPomdp,
    // shared, so that the planners of many episodes hold one copy
    blind: Arc<StateMajor>,
    qmdp: Arc<StateMajor>,
    mdp: Arc<Vec<f64>>,
    /// Per state: the best blind vector's and QMDP's vector's (value, action) there (what a group
    /// of one scenario needs).
    blind_at: Arc<Vec<(f64, usize)>>,
    qmdp_at: Arc<Vec<(f64, usize)>>,
    horizon: usize,
    /// A supplied policy's vectors, another default policy ([`TabularBounds::with_policy`]).
    policy: Option<Arc<PolicyLower>>,
}

impl<'m> TabularBounds<'m> {
    /// The bounds of `m` (value iteration to 1e-6), the blind policy alone as the default.
    pub fn for_model(m: &'m TabularPomdp) -> Result<Self> {
        let opts = barkeep_pomdp::bounds::BoundOptions {
            tolerance: 1e-6,
            ..Default::default()
        };
        let blind = barkeep_pomdp::bounds::blind_lower_bound(m, &opts)?.policy;
        let qmdp = barkeep_pomdp::bounds::qmdp_upper_bound(m, &opts)?.policy;
        let mdp = (0..m.n_states())
            .map(|s| {
                qmdp.vectors()
                    .iter()
                    .map(|v| v.values[s])
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
        let (blind, qmdp) = (
            StateMajor::new(&blind, m.n_states()),
            StateMajor::new(&qmdp, m.n_states()),
        );
        let at = |p: &StateMajor| -> Vec<(f64, usize)> {
            (0..m.n_states())
                .map(|s| p.best_total(&[s], &[0]))
                .collect()
        };
        let (blind_at, qmdp_at) = (at(&blind), at(&qmdp));
        Ok(TabularBounds {
            model: m,
            blind_at: Arc::new(blind_at),
            qmdp_at: Arc::new(qmdp_at),
            blind: Arc::new(blind),
            qmdp: Arc::new(qmdp),
            mdp: Arc::new(mdp),
            horizon: 0,
            policy: None,
        })
    }

    /// The same, with a supplied policy as another default policy: following its vectors (the
    /// action of the best one at each belief) from a node is worth at least the best vector's
    /// value at the node's scenarios, so that value is a lower bound as the others are, and the
    /// node's lower bound is the best of them. An offline policy (SARSOP's, say) then seeds the
    /// search, which can only replace its action at the root by one its scenarios show is better.
    /// Refused when the policy is for another number of states than the model.
    pub fn with_policy(mut self, policy: Arc<PolicyLower>) -> Result<Self> {
        if policy.n_states() != self.model.n_states() {
            return Err(SolverError::invalid(
                "default policy",
                format!(
                    "its vectors have {} entries, the model has {} states",
                    policy.n_states(),
                    self.model.n_states()
                ),
            ));
        }
        self.policy = Some(policy);
        Ok(self)
    }

    /// The same, with QMDP's simulated default policy over `horizon` steps as well.
    pub fn with_rollout(mut self, horizon: usize) -> Self {
        self.horizon = horizon;
        self
    }

    /// The best blind vector's total over `states` (indices `group` of them), and its action.
    fn blind_total(&self, states: &[usize], group: &[usize]) -> (f64, usize) {
        match group {
            [k] => self.blind_at[states[*k]],
            _ => self.blind.best_total(states, group),
        }
    }

    /// The best blind vector's total over all the set's scenarios, and its action.
    fn blind_all(&self, set: &ScenarioSet<'_, usize>) -> (f64, usize) {
        let all: Vec<usize> = (0..set.states.len()).collect();
        self.blind_total(set.states, &all)
    }

    /// The simulated QMDP default policy's total return over the set, and its first action.
    ///
    /// The scenarios that share an observation history form a group: `order` lists the
    /// scenarios group after group, `starts` where each group begins. A step moves every
    /// scenario of a live group and splits the group by observation, in the order the
    /// observations first appear, into a second pair of buffers; no step allocates.
    fn rollout_total(&self, set: &ScenarioSet<'_, usize>) -> (f64, usize) {
        let m = self.model;
        let g = m.discount();
        let n = set.states.len();
        let mut states = set.states.to_vec();
        let (mut order, mut starts): (Vec<usize>, Vec<usize>) = ((0..n).collect(), vec![0, n]);
        let (mut next_order, mut next_starts) = (Vec::with_capacity(n), Vec::new());
        // per scenario: the index in `seen` of its observation
        let mut part = vec![0usize; n];
        // per group: its distinct observations as (observation, count, then next slot)
        let mut seen: Vec<(usize, usize)> = Vec::new();
        let (mut total, mut disc, mut first) = (0.0, 1.0, 0);
        for t in 0..self.horizon {
            next_order.clear();
            next_starts.clear();
            next_starts.push(0);
            for w in starts.windows(2) {
                let group = &order[w[0]..w[1]];
                if group.iter().all(|&k| m.is_terminal_state(states[k])) {
                    continue;
                }
                let a = match group {
                    [k] => self.qmdp_at[states[*k]].1,
                    _ => self.qmdp.best_total(&states, group).1,
                };
                if t == 0 {
                    first = a;
                }
                seen.clear();
                for &k in group {
                    let mut rng = set.rng(k, set.depth + t);
                    let step = m.step(&states[k], &a, &mut rng);
                    total += disc * step.reward;
                    states[k] = step.next_state;
                    part[k] = match seen.iter().position(|(o, _)| *o == step.observation) {
                        Some(j) => {
                            seen[j].1 += 1;
                            j
                        }
                        None => {
                            seen.push((step.observation, 1));
                            seen.len() - 1
                        }
                    };
                }
                // the group's scenarios by observation, each part in the group's order
                let base = next_order.len();
                next_order.resize(base + group.len(), 0);
                let mut at = base;
                for (_, c) in seen.iter_mut() {
                    let here = at;
                    at += *c;
                    next_starts.push(at);
                    *c = here;
                }
                for &k in group {
                    let slot = &mut seen[part[k]].1;
                    next_order[*slot] = k;
                    *slot += 1;
                }
            }
            disc *= g;
            std::mem::swap(&mut order, &mut next_order);
            std::mem::swap(&mut starts, &mut next_starts);
            if starts.len() < 2 {
                break;
            }
        }
        let tail: f64 = starts
            .windows(2)
            .map(|w| self.blind_total(&states, &order[w[0]..w[1]]).0)
            .sum();
        (total + disc * tail, first)
    }
}

/// A policy's vectors stored state-major: `values[s·V + v]` is vector `v`'s value at state `s`,
/// so that a group of scenarios reads one short run of memory per scenario rather than one
/// cache line per vector.
#[derive(Debug, Clone, PartialEq)]
struct StateMajor {
    values: Vec<f64>,
    actions: Vec<usize>,
}

impl StateMajor {
    /// Vectors given as (action, values over `n_states` states).
    fn from_rows(rows: &[(usize, &[f64])], n_states: usize) -> Self {
        Self::from_fn(rows.iter().map(|(a, _)| *a).collect(), n_states, |v, s| {
            rows[v].1.get(s).copied().unwrap_or(0.0)
        })
    }

    /// Vectors of the given actions, vector `v` worth `value(v, s)` at state `s`.
    fn from_fn(actions: Vec<usize>, n_states: usize, value: impl Fn(usize, usize) -> f64) -> Self {
        let nv = actions.len();
        let mut values = vec![0.0; n_states * nv];
        for v in 0..nv {
            for s in 0..n_states {
                values[s * nv + v] = value(v, s);
            }
        }
        StateMajor { values, actions }
    }

    fn new(p: &AlphaVectorPolicy, n_states: usize) -> Self {
        let rows: Vec<(usize, &[f64])> = p
            .vectors()
            .iter()
            .map(|v| (v.action, v.values.as_slice()))
            .collect();
        Self::from_rows(&rows, n_states)
    }

    /// The same from the compact form a policy file is read in.
    fn from_windowed(p: &WindowedPolicy, n_states: usize) -> Self {
        let w = p.vectors();
        Self::from_fn(w.iter().map(|v| v.action()).collect(), n_states, |v, s| {
            w[v].value(s)
        })
    }

    /// The vector with the largest total over the states `group` indexes in `states`, as
    /// (total, action); the first such vector on ties. Each vector's total is summed in the
    /// group's order.
    fn best_total(&self, states: &[usize], group: &[usize]) -> (f64, usize) {
        let nv = self.actions.len();
        let mut sums = [0.0f64; 16];
        let mut heap;
        let sums: &mut [f64] = if nv <= sums.len() {
            &mut sums[..nv]
        } else {
            heap = vec![0.0; nv];
            &mut heap
        };
        for &k in group {
            let row = &self.values[states[k] * nv..][..nv];
            for (t, x) in sums.iter_mut().zip(row) {
                *t += x;
            }
        }
        sums.iter()
            .zip(&self.actions)
            .fold(
                (f64::NEG_INFINITY, 0),
                |b, (&t, &a)| if t > b.0 { (t, a) } else { b },
            )
    }
}

/// A policy's α-vectors as a lower bound of DESPOT's nodes: the best vector's total over a
/// node's scenarios (the value of following the policy from their empirical belief), and its
/// action. A flat policy's vectors are read at the scenarios' states; a factored one's (APPL's
/// MOMDP form) at their hidden parts, from the vectors of their observed part when the scenarios
/// share it, and not at all when they do not (a node whose scenarios disagree on a fully
/// observed variable has no such bound).
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyLower {
    form: PolicyForm,
    n_states: usize,
    vectors: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum PolicyForm {
    Flat(StateMajor),
    Factored {
        factors: StateFactors,
        /// Per observed value: its vectors over the hidden part (`None`: it has none).
        per_x: Vec<Option<StateMajor>>,
    },
}

impl PolicyLower {
    /// The bound of `policy` ([`TabularBounds::with_policy`] checks that it is for the model).
    /// It holds the vectors state-major, a copy the size of the policy's
    /// ([`PolicyLower::bytes_for`]).
    pub fn new(policy: &LoadedPolicy) -> Self {
        let n_states = policy.n_states();
        let form = match policy {
            LoadedPolicy::Flat(p) => PolicyForm::Flat(StateMajor::from_windowed(p, n_states)),
            LoadedPolicy::Factored(p) => {
                let n_y = p.factors().n_y();
                let per_x = (0..p.factors().n_x())
                    .map(|x| {
                        let rows: Vec<(usize, &[f64])> = p.vectors_at(x).collect();
                        (!rows.is_empty()).then(|| StateMajor::from_rows(&rows, n_y))
                    })
                    .collect();
                PolicyForm::Factored {
                    factors: p.factors().clone(),
                    per_x,
                }
            }
        };
        PolicyLower {
            form,
            n_states,
            vectors: policy.len(),
        }
    }

    /// The bytes [`PolicyLower::new`] allocates for `policy`'s vectors (to check against a
    /// memory budget before it does).
    pub fn bytes_for(policy: &LoadedPolicy) -> u128 {
        let per_vector = match policy {
            LoadedPolicy::Flat(p) => p.n_states(),
            LoadedPolicy::Factored(p) => p.factors().n_y(),
        };
        per_vector as u128 * policy.len() as u128 * 8
    }

    /// The states of the model it is for.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// The vectors of the policy it was made from.
    pub fn len(&self) -> usize {
        self.vectors
    }

    /// Whether it has no vectors (never, for a policy that was read).
    pub fn is_empty(&self) -> bool {
        self.vectors == 0
    }

    /// The best vector's total over `states` and its action, if the policy bounds them.
    fn total(&self, states: &[usize]) -> Option<(f64, usize)> {
        if states.is_empty() {
            return None;
        }
        match &self.form {
            PolicyForm::Flat(p) => {
                let all: Vec<usize> = (0..states.len()).collect();
                Some(p.best_total(states, &all))
            }
            PolicyForm::Factored { factors, per_x } => {
                let x = factors.split(states[0]).0;
                let mut ys = Vec::with_capacity(states.len());
                for &s in states {
                    let (sx, y) = factors.split(s);
                    if sx != x {
                        return None;
                    }
                    ys.push(y);
                }
                let all: Vec<usize> = (0..ys.len()).collect();
                per_x[x].as_ref().map(|p| p.best_total(&ys, &all))
            }
        }
    }
}

impl DespotBounds<usize> for TabularBounds<'_> {
    fn lower(&self, set: &ScenarioSet<'_, usize>) -> (f64, usize) {
        let n = set.states.len().max(1) as f64;
        let mut best = self.blind_all(set);
        if self.horizon > 0 {
            let rolled = self.rollout_total(set);
            if rolled.0 > best.0 {
                best = rolled;
            }
        }
        if let Some(supplied) = self.policy.as_ref().and_then(|p| p.total(set.states)) {
            if supplied.0 > best.0 {
                best = supplied;
            }
        }
        (best.0 / n, best.1)
    }

    fn upper(&self, states: &[usize]) -> f64 {
        let n = states.len().max(1) as f64;
        states.iter().map(|&s| self.mdp[s]).sum::<f64>() / n
    }

    /// The blind policy's value, when [`DespotBounds::lower`] also simulates QMDP's policy or
    /// reads a supplied one's vectors.
    fn quick_lower(&self, set: &ScenarioSet<'_, usize>) -> Option<(f64, usize)> {
        if self.horizon == 0 && self.policy.is_none() {
            return None;
        }
        let n = set.states.len().max(1) as f64;
        let (blind, a) = self.blind_all(set);
        Some((blind / n, a))
    }
}

/// A node of the tree: the scenarios that reach it and the bounds.
struct Node<S> {
    /// Scenario ids and their states here.
    scenarios: Vec<u32>,
    states: Vec<S>,
    depth: usize,
    /// `ℓ₀(b)`: the default policy's RWDU; `L₀(b)`, `U₀(b)` its mean bounds.
    ell0: f64,
    /// The default policy's first action here.
    default_action: usize,
    /// RWDU bounds `ℓ(b)`, `μ(b)`; value bounds `L(b)`, `U(b)`.
    ell: f64,
    mu: f64,
    lower: f64,
    upper: f64,
    /// Its action edges, once expanded (one per action).
    edges: Vec<Edge>,
    parent: Option<(u32, usize)>,
    terminal: bool,
    /// False while the node's lower bound is the quick one (see [`DespotConfig::lazy_lower`]).
    refined: bool,
}

/// An action edge: `ρ(b, a)`, the mean reward, the children by observation, and its bounds
/// `(μ(b, a), ℓ(b, a), U(b, a), L(b, a))` as of the children's last backup.
struct Edge {
    rho: f64,
    reward: f64,
    children: Vec<u32>,
    bounds: (f64, f64, f64, f64),
}

/// The scenarios of one observation branch while a node is expanded: the observation, the
/// scenario ids and their next states.
type Branch<M> = (
    <M as Generative>::Observation,
    Vec<u32>,
    Vec<<M as Generative>::State>,
);

/// DESPOT on a generative model with discrete actions.
pub struct Despot<'m, M: Generative, B> {
    model: &'m M,
    bounds: B,
    config: DespotConfig,
    actions: Vec<M::Action>,
    nodes: Vec<Node<M::State>>,
    searches: u64,
}

impl<'m, M, B> Despot<'m, M, B>
where
    M: Generative + DiscreteActions,
    M::Observation: PartialEq + Debug,
    B: DespotBounds<M::State>,
{
    /// A planner.
    pub fn new(model: &'m M, bounds: B, config: DespotConfig) -> Result<Self> {
        config.validate()?;
        let actions = model.actions();
        if actions.is_empty() {
            return Err(SolverError::invalid("model", "it has no actions"));
        }
        Ok(Despot {
            model,
            bounds,
            config,
            actions,
            nodes: Vec::new(),
            searches: 0,
        })
    }

    /// The scenarios' weight at a node of `n` scenarios and depth `d`: `n/K · γ^d`.
    fn weight(&self, n: usize, depth: usize) -> f64 {
        n as f64 / self.config.scenarios as f64 * self.model.discount().powi(depth as i32)
    }

    fn new_node(
        &mut self,
        scenarios: Vec<u32>,
        states: Vec<M::State>,
        depth: usize,
        parent: Option<(u32, usize)>,
    ) -> u32 {
        let terminal = states.iter().all(|s| self.model.is_terminal(s));
        let (mut refined, mut l0, mut default_action, mut u0) = (true, 0.0, 0, 0.0);
        if !(terminal || depth >= self.config.max_depth) {
            let set = ScenarioSet {
                states: &states,
                scenarios: &scenarios,
                depth,
                key: self.search_key(),
            };
            // the root is always valued in full: its default action may be the one taken
            let quick = (self.config.lazy_lower && parent.is_some())
                .then(|| self.bounds.quick_lower(&set))
                .flatten();
            refined = quick.is_none();
            (l0, default_action) = quick.unwrap_or_else(|| self.bounds.lower(&set));
            u0 = self.bounds.upper(&states).max(l0);
        }
        let w = self.weight(scenarios.len(), depth);
        let ell0 = w * l0;
        let mu0 = ell0.max(w * u0 - self.config.lambda);
        self.nodes.push(Node {
            scenarios,
            states,
            depth,
            ell0,
            default_action,
            ell: ell0,
            mu: mu0,
            lower: l0,
            upper: u0,
            edges: Vec::new(),
            parent,
            terminal,
            refined,
        });
        (self.nodes.len() - 1) as u32
    }

    /// Gives node `i` its full lower bound if it has only the quick one (the path's backup
    /// carries the change up).
    fn refine(&mut self, i: u32) {
        let node = &self.nodes[i as usize];
        if node.refined {
            return;
        }
        let set = ScenarioSet {
            states: &node.states,
            scenarios: &node.scenarios,
            depth: node.depth,
            key: self.search_key(),
        };
        let (l, a) = self.bounds.lower(&set);
        let w = self.weight(node.scenarios.len(), node.depth);
        let node = &mut self.nodes[i as usize];
        node.refined = true;
        if w * l > node.ell0 {
            node.ell0 = w * l;
            node.default_action = a;
        }
        node.lower = node.lower.max(l);
        node.upper = node.upper.max(node.lower);
        node.ell = node.ell.max(node.ell0);
        node.mu = node.mu.max(node.ell0);
    }

    /// Expands node `i`: every action on every scenario, with the scenario's random numbers of
    /// this depth.
    fn expand(&mut self, i: u32) {
        let (depth, n) = {
            let node = &self.nodes[i as usize];
            (node.depth, node.scenarios.len())
        };
        let w = self.weight(n, depth);
        let key = self.search_key();
        let mut edges = Vec::with_capacity(self.actions.len());
        for a in 0..self.actions.len() {
            let mut groups: Vec<Branch<M>> = Vec::new();
            let mut reward = 0.0;
            for k in 0..n {
                let (phi, s) = {
                    let node = &self.nodes[i as usize];
                    (node.scenarios[k], node.states[k].clone())
                };
                let mut rng = scenario_rng(key, phi, depth);
                let step = self.model.step(&s, &self.actions[a], &mut rng);
                reward += step.reward;
                let next = step.next_state;
                match groups.iter_mut().find(|g| g.0 == step.observation) {
                    Some(g) => {
                        g.1.push(phi);
                        g.2.push(next);
                    }
                    None => groups.push((step.observation, vec![phi], vec![next])),
                }
            }
            reward /= n.max(1) as f64;
            let children = groups
                .into_iter()
                .map(|(_, phis, states)| self.new_node(phis, states, depth + 1, Some((i, a))))
                .collect();
            edges.push(Edge {
                rho: w * reward - self.config.lambda,
                reward,
                children,
                bounds: (0.0, 0.0, 0.0, 0.0),
            });
        }
        self.nodes[i as usize].edges = edges;
        for a in 0..self.actions.len() {
            self.refresh_edge(i, a);
        }
    }

    /// The key of this search's scenario streams.
    fn search_key(&self) -> u64 {
        mix64(self.config.seed ^ mix64(self.searches))
    }

    /// `μ(b, a)`, `ℓ(b, a)`, `U(b, a)` and `L(b, a)` of edge `a` of node `i`, as cached.
    fn edge_values(&self, i: u32, a: usize) -> (f64, f64, f64, f64) {
        self.nodes[i as usize].edges[a].bounds
    }

    /// Recomputes edge `a` of node `i` from its children.
    fn refresh_edge(&mut self, i: u32, a: usize) {
        let b = self.sum_edge(i, a);
        self.nodes[i as usize].edges[a].bounds = b;
    }

    fn sum_edge(&self, i: u32, a: usize) -> (f64, f64, f64, f64) {
        let node = &self.nodes[i as usize];
        let e = &node.edges[a];
        let n = node.scenarios.len().max(1) as f64;
        let g = self.model.discount();
        let (mut mu, mut ell, mut up, mut lo) = (e.rho, e.rho, e.reward, e.reward);
        for &c in &e.children {
            let child = &self.nodes[c as usize];
            let f = child.scenarios.len() as f64 / n;
            mu += child.mu;
            ell += child.ell;
            up += g * f * child.upper;
            lo += g * f * child.lower;
        }
        (mu, ell, up, lo)
    }

    /// Backs node `i`'s bounds up from its edges.
    fn backup(&mut self, i: u32) {
        let mut best = (
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for a in 0..self.nodes[i as usize].edges.len() {
            let (mu, ell, up, lo) = self.edge_values(i, a);
            best = (
                best.0.max(mu),
                best.1.max(ell),
                best.2.max(up),
                best.3.max(lo),
            );
        }
        let node = &mut self.nodes[i as usize];
        node.mu = node.ell0.max(best.0);
        node.ell = node.ell0.max(best.1);
        node.upper = best.2.max(node.lower);
        node.lower = node.lower.max(best.3);
    }

    /// One trial from the root: down along the bounds, then back up.
    fn trial(&mut self) {
        let root_gap = self.nodes[0].mu - self.nodes[0].ell;
        let k = self.config.scenarios as f64;
        let mut i = 0u32;
        loop {
            self.refine(i);
            let node = &self.nodes[i as usize];
            let excess =
                (node.mu - node.ell) - node.scenarios.len() as f64 / k * self.config.xi * root_gap;
            if node.terminal || node.depth >= self.config.max_depth || (i != 0 && excess <= 0.0) {
                break;
            }
            if node.edges.is_empty() {
                self.expand(i);
                self.backup(i);
            }
            // the action of largest upper bound, then the child of largest excess uncertainty
            let node = &self.nodes[i as usize];
            let a = (0..node.edges.len())
                .map(|a| (self.edge_values(i, a).0, a))
                .fold((f64::NEG_INFINITY, 0), |b, x| if x.0 > b.0 { x } else { b })
                .1;
            let child = node.edges[a]
                .children
                .iter()
                .map(|&c| {
                    let ch = &self.nodes[c as usize];
                    let e = (ch.mu - ch.ell)
                        - ch.scenarios.len() as f64 / k * self.config.xi * root_gap;
                    (e, c)
                })
                .fold((f64::NEG_INFINITY, None), |b, (e, c)| {
                    if e > b.0 {
                        (e, Some(c))
                    } else {
                        b
                    }
                })
                .1;
            match child {
                Some(c) => i = c,
                None => break,
            }
        }
        // back up from where the trial stopped to the root: at each ancestor only the edge the
        // path came up by has changed
        if !self.nodes[i as usize].edges.is_empty() {
            self.backup(i);
        }
        let mut at = self.nodes[i as usize].parent;
        while let Some((p, a)) = at {
            self.refresh_edge(p, a);
            self.backup(p);
            at = self.nodes[p as usize].parent;
        }
    }

    /// Searches from the root states `starts` (one per scenario, drawn from the belief by the
    /// caller) and returns the action of largest lower bound.
    pub fn search_states(&mut self, starts: Vec<M::State>) -> Result<(M::Action, SearchInfo)> {
        if starts.is_empty() {
            return Err(SolverError::invalid("root belief", "no scenarios"));
        }
        let clock = self.config.budget.start();
        self.searches += 1;
        self.nodes.clear();
        let ids = (0..starts.len() as u32).collect();
        self.new_node(ids, starts, 0, None);
        let mut trials = 0u64;
        while !clock.exhausted_each(trials) {
            self.trial();
            trials += 1;
            // the root's bounds met: nothing left to learn within the tree
            if self.nodes[0].mu - self.nodes[0].ell <= 1e-12
                && self.nodes[0].edges.len() == self.actions.len()
            {
                break;
            }
        }
        let deepest = self.nodes.iter().map(|n| n.depth).max().unwrap_or(0);
        let root = &self.nodes[0];
        let (value, action) = if root.edges.is_empty() {
            (root.lower, root.default_action)
        } else {
            let (ell, a) = (0..root.edges.len())
                .map(|a| (self.edge_values(0, a).1, a))
                .fold((f64::NEG_INFINITY, 0), |b, x| if x.0 > b.0 { x } else { b });
            if ell >= root.ell0 {
                (self.edge_values(0, a).3, a)
            } else {
                (root.lower, root.default_action)
            }
        };
        Ok((
            self.actions[action].clone(),
            SearchInfo {
                simulations: trials,
                tree_nodes: self.nodes.len(),
                reused_visits: 0,
                max_depth: deepest,
                value,
                action_visits: 0,
                wall_s: clock.wall_s(),
            },
        ))
    }

    /// `K` start states drawn from `belief` by weight.
    fn draw_particles(&self, belief: &ParticleBelief<M::State>) -> Result<Vec<M::State>> {
        let n = belief.particles.len();
        let total: f64 = belief.weights.iter().sum();
        if n == 0 || belief.weights.len() != n || !(total > 0.0 && total.is_finite()) {
            return Err(SolverError::invalid(
                "root belief",
                "it needs particles with weights summing to a positive number",
            ));
        }
        let mut rng = rng_for(self.config.seed ^ 0xDE5B07, self.searches);
        Ok((0..self.config.scenarios)
            .map(|_| {
                belief.particles[super::draw_weighted(&belief.weights, total, &mut rng)].clone()
            })
            .collect())
    }
}

/// The random numbers of scenario `phi` at `depth` under a search's `key` (the same for every
/// action there).
fn scenario_rng(key: u64, phi: u32, depth: usize) -> ScenarioRng {
    ScenarioRng(mix64(key ^ (u64::from(phi) << 24) ^ depth as u64))
}

/// A scenario's generator at one depth: SplitMix64 from a key, so that making one costs nothing
/// (a node's expansion makes one per scenario and action; seeding a xoshiro generator there took
/// a third of the search's time).
struct ScenarioRng(u64);

impl rand::RngCore for ScenarioRng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }
    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for chunk in dest.chunks_mut(8) {
            let v = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&v[..chunk.len()]);
        }
    }
}

/// DESPOT from a weighted particle belief.
impl<M, B> super::SearchFrom<ParticleBelief<M::State>> for Despot<'_, M, B>
where
    M: Generative + DiscreteActions,
    M::Observation: PartialEq + Debug,
    B: DespotBounds<M::State>,
{
    type Action = M::Action;

    fn search_from(
        &mut self,
        belief: &ParticleBelief<M::State>,
    ) -> Result<(M::Action, SearchInfo)> {
        let starts = self.draw_particles(belief)?;
        self.search_states(starts)
    }
}

impl<M, B> Despot<'_, M, B>
where
    M: Generative<State = usize> + DiscreteActions,
    M::Observation: PartialEq + Debug,
    B: DespotBounds<usize>,
{
    /// Searches from an exact belief over the states `0..n_states` (a distribution, not
    /// necessarily normalised): the root's scenarios are drawn from it by weight.
    pub fn search_distribution(
        &mut self,
        belief: &[f64],
        n_states: usize,
    ) -> Result<(M::Action, SearchInfo)> {
        let total: f64 = belief.iter().sum();
        if belief.len() != n_states || !(total > 0.0 && total.is_finite()) {
            return Err(SolverError::invalid(
                "root belief",
                format!("{} entries for {n_states} states, or no mass", belief.len()),
            ));
        }
        let mut rng = rng_for(self.config.seed ^ 0xDE5B07, self.searches);
        let starts = (0..self.config.scenarios)
            .map(|_| super::draw_weighted(belief, total, &mut rng))
            .collect();
        self.search_states(starts)
    }
}

/// DESPOT on a tabular model from an exact belief (a distribution over its states).
impl<B: DespotBounds<usize>> super::SearchFrom<Vec<f64>> for Despot<'_, TabularPomdp, B> {
    type Action = usize;

    fn search_from(&mut self, belief: &Vec<f64>) -> Result<(usize, SearchInfo)> {
        let n = self.model.n_states();
        self.search_distribution(belief, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::online::SearchFrom;
    use barkeep_pomdp::gen::Builtin;

    fn tiger_despot(m: &TabularPomdp, seed: u64) -> Despot<'_, TabularPomdp, TabularBounds<'_>> {
        let config = DespotConfig {
            budget: Budget::Simulations(500),
            seed,
            ..Default::default()
        };
        Despot::new(m, TabularBounds::for_model(m).unwrap(), config).unwrap()
    }

    #[test]
    fn despot_listens_when_unsure_and_opens_when_sure() {
        let m = Builtin::Tiger.build().unwrap();
        let mut p = tiger_despot(&m, 1);
        // actions: listen, open-left, open-right; state 0: the tiger is on the left
        let (a, info) = p.search_from(&vec![0.5, 0.5]).unwrap();
        assert_eq!(a, 0, "{info:?}");
        assert!(info.simulations > 0 && info.tree_nodes > 1);
        assert_eq!(p.search_from(&vec![1.0, 0.0]).unwrap().0, 2);
        assert_eq!(p.search_from(&vec![0.0, 1.0]).unwrap().0, 1);
        // the value reported is the chosen action's lower bound: at a sure belief, the 10 of the
        // right door and then at least better than listening forever (−20)
        let (_, sure) = p.search_from(&vec![1.0, 0.0]).unwrap();
        assert!(sure.value > 0.0, "{sure:?}");
    }

    #[test]
    fn the_same_seed_searches_alike_and_bad_settings_are_refused() {
        let m = Builtin::Tiger.build().unwrap();
        let b = vec![0.85, 0.15];
        let run = |seed| {
            let mut p = tiger_despot(&m, seed);
            let (a, info) = p.search_from(&b).unwrap();
            (a, info.value, info.tree_nodes)
        };
        assert_eq!(run(3), run(3));
        let bounds = TabularBounds::for_model(&m).unwrap();
        for bad in [
            DespotConfig {
                scenarios: 0,
                ..Default::default()
            },
            DespotConfig {
                xi: 1.5,
                ..Default::default()
            },
            DespotConfig {
                lambda: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(Despot::new(&m, bounds.clone(), bad).is_err());
        }
        let mut p = tiger_despot(&m, 1);
        assert!(p.search_from(&vec![0.0, 0.0]).is_err());
        assert!(p.search_from(&vec![1.0]).is_err());
    }

    #[test]
    fn lazy_lower_bounds_value_fewer_nodes_and_still_choose_well() {
        // RockSample 4,4 from its initial belief: with the QMDP default policy simulated at every
        // new node, and only at the nodes trials reach
        let m = Builtin::RockSample(4, 4).build().unwrap();
        let bounds = TabularBounds::for_model(&m).unwrap().with_rollout(30);
        let run = |lazy_lower| {
            let config = DespotConfig {
                budget: Budget::Simulations(50),
                scenarios: 100,
                seed: 2,
                lazy_lower,
                ..Default::default()
            };
            let mut p = Despot::new(&m, bounds.clone(), config).unwrap();
            let (a, info) = p.search_from(&m.initial_belief().to_vec()).unwrap();
            let refined = p.nodes.iter().filter(|n| n.refined).count();
            (a, info, refined, p.nodes.len())
        };
        let (full_a, full, full_refined, full_nodes) = run(false);
        let (lazy_a, lazy, lazy_refined, lazy_nodes) = run(true);
        assert_eq!(full_refined, full_nodes);
        // most of the lazy tree's nodes keep the blind bound
        assert!(
            lazy_refined * 2 < lazy_nodes,
            "{lazy_refined} of {lazy_nodes}"
        );
        // the root's value is a lower bound either way: never above the MDP's upper bound
        let support: Vec<usize> = (0..m.n_states())
            .filter(|&s| m.initial_belief()[s] > 0.0)
            .collect();
        let root_upper = bounds.upper(&support);
        assert!(full.value <= root_upper + 1e-9, "{full:?}");
        assert!(lazy.value <= root_upper + 1e-9, "{lazy:?}");
        // both move towards the rocks rather than leave at once (East, action 1, exits)
        assert_ne!(full_a, 1, "{full:?}");
        assert_ne!(lazy_a, 1, "{lazy:?}");
    }

    #[test]
    fn the_bounds_hold_the_values_between_them() {
        let m = Builtin::RockSample(4, 4).build().unwrap();
        let b = TabularBounds::for_model(&m).unwrap();
        let states: Vec<usize> = (0..m.n_states()).step_by(7).collect();
        let ids: Vec<u32> = (0..states.len() as u32).collect();
        let set = ScenarioSet {
            states: &states,
            scenarios: &ids,
            depth: 0,
            key: 1,
        };
        let (lo, _) = b.lower(&set);
        assert!(lo <= b.upper(&states), "{lo} > {}", b.upper(&states));
        // the simulated QMDP default policy is a policy too: never above the upper bound, and
        // its value with the blind one's as the fallback is at least the blind one's
        let rolled = b.clone().with_rollout(30);
        let (lo30, _) = rolled.lower(&set);
        assert!(
            lo30 >= lo && lo30 <= b.upper(&states) + 1e-9,
            "{lo30} against {lo}"
        );
        let b = b.with_rollout(30);
        // the root's bounds after a search bracket its value
        let mut p = Despot::new(
            &m,
            b,
            DespotConfig {
                budget: Budget::Simulations(200),
                ..Default::default()
            },
        )
        .unwrap();
        let (_, info) = p.search_from(&m.initial_belief().to_vec()).unwrap();
        let root = &p.nodes[0];
        assert!(root.lower <= root.upper + 1e-9 && root.ell <= root.mu + 1e-9);
        assert!(info.value <= root.upper + 1e-9);
    }

    #[test]
    fn a_supplied_policy_bounds_a_node_by_its_best_vector_flat_or_factored() {
        use barkeep_pomdp::policy::{AlphaVector, FactoredPolicy};
        // four states: x (observed, first) × y (hidden), state (x, y) = 2x + y
        let vectors = vec![
            AlphaVector {
                action: 0,
                values: vec![1.0, 2.0, 5.0, -1.0],
            },
            AlphaVector {
                action: 1,
                values: vec![3.0, 0.5, 1.0, 1.0],
            },
        ];
        let flat = AlphaVectorPolicy::new(4, 2, vectors).unwrap();
        let lower = PolicyLower::new(&LoadedPolicy::from(flat.clone()));
        // states 0, 0, 1: vector 0 totals 4, vector 1 totals 6.5
        assert_eq!(lower.total(&[0, 0, 1]), Some((6.5, 1)));
        // states 2, 3, 3 (x = 1): vector 0 totals 3, vector 1 totals 3: the first on ties
        assert_eq!(lower.total(&[2, 3, 3]), Some((3.0, 0)));
        assert_eq!(lower.total(&[0, 2]), Some((6.0, 0)));
        let factors = StateFactors::new(vec![2, 2], vec![true, false]).unwrap();
        let factored = FactoredPolicy::from_flat(&flat, factors, f64::NEG_INFINITY).unwrap();
        // two vectors of four values; four of two, one per vector and observed value
        assert_eq!(
            PolicyLower::bytes_for(&LoadedPolicy::from(flat.clone())),
            64
        );
        let factored = LoadedPolicy::Factored(factored);
        assert_eq!(PolicyLower::bytes_for(&factored), 64);
        let lower = PolicyLower::new(&factored);
        assert_eq!(lower.total(&[0, 0, 1]), Some((6.5, 1)));
        assert_eq!(lower.total(&[2, 3, 3]), Some((3.0, 0)));
        // scenarios that disagree on the observed part have no such bound
        assert_eq!(lower.total(&[0, 2]), None);
        // a policy for another model is refused: Tiger has 2 states
        let tiger = Builtin::Tiger.build().unwrap();
        let bounds = TabularBounds::for_model(&tiger).unwrap();
        assert!(bounds.with_policy(Arc::new(lower)).is_err());
    }

    #[test]
    fn a_supplied_policy_lifts_the_roots_lower_bound_to_its_value() {
        // RockSample 4,4 solved by SARSOP: DESPOT's root after a few trials is worth at least the
        // policy's value at the root's scenarios, which is well above the model's own bounds'
        let m = Builtin::RockSample(4, 4).build().unwrap();
        let config = crate::solve::SolveConfig {
            precision: 0.5,
            ..Default::default()
        };
        let (policy, _) = crate::solve::solve(&config, &m).unwrap();
        let lower = Arc::new(PolicyLower::new(&LoadedPolicy::from(policy.clone())));
        let run = |bounds: TabularBounds<'_>| {
            let config = DespotConfig {
                budget: Budget::Simulations(5),
                scenarios: 200,
                seed: 4,
                lazy_lower: true,
                ..Default::default()
            };
            let mut p = Despot::new(&m, bounds, config).unwrap();
            let (a, info) = p.search_from(&m.initial_belief().to_vec()).unwrap();
            let root: Vec<usize> = p.nodes[0].states.clone();
            (a, info, root)
        };
        let model_bounds = TabularBounds::for_model(&m).unwrap().with_rollout(30);
        let (_, without, _) = run(model_bounds.clone());
        let (_, with, root) = run(model_bounds.with_policy(lower.clone()).unwrap());
        let (total, _) = lower.total(&root).unwrap();
        let at_root = total / root.len() as f64;
        assert!(with.value >= at_root - 1e-9, "{with:?} against {at_root}");
        // the policy is worth about its value at the initial belief, far above the blind exit
        let v0 = policy.value(m.initial_belief());
        assert!((at_root - v0).abs() < 2.0, "{at_root} against {v0}");
        assert!(
            with.value > without.value + 1.0,
            "{with:?} against {without:?}"
        );
    }
}
