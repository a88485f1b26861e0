//! Online planners: Monte-Carlo tree search from the current belief, on any generative model.
//!
//! - [`pomcp`]: POMCP (Silver & Veness 2010), for discrete actions and observations; the root
//!   belief is the particle set the tree itself collects.
//! - [`pomcpow`]: POMCPOW (Sunberg & Kochenderfer 2018), with progressive widening over
//!   continuous actions and observations and weighted particle beliefs in every node.
//! - [`despot`]: DESPOT (Somani, Ye, Hsu & Lee 2013; Ye et al., JAIR 2017), anytime and
//!   regularised, on sampled scenarios with bounds from the model.
//! - [`evaluate`]: any of them on a tabular model over episodes, behind one search signature.
//! - [`belief_graph`]: a planner that decides from the exact belief alone (DESPOT, a policy
//!   file), evaluated on the graph of the beliefs it reaches instead of over episodes.
//! - [`pft`]: PFT-DPW (Sunberg & Kochenderfer 2018), a search on the belief MDP: every node holds
//!   a belief from the caller's updater, and leaves are valued by a base policy run on the belief.
//!
//! All keep their trees in arena arrays (nodes are indices into `Vec`s, never boxes), take a
//! [`Budget`] of simulations or time, keep the subtree below the actual action and observation
//! between steps, and return [`SearchInfo`] diagnostics with each action.

pub mod belief_graph;
pub mod despot;
pub mod evaluate;
pub mod pft;
pub mod pomcp;
pub mod pomcpow;
mod tree;

use std::time::{Duration, Instant};

use rand::Rng;

/// One belief-first signature for every online planner: the action to take at `belief`, with the
/// search's diagnostics, from a new tree whose root is that belief (a weighted particle set for
/// POMCP and POMCPOW, the updater's belief for PFT; POMCP draws its root particles from it). The
/// planners' inherent `search` methods keep the subtree between steps instead, for callers that
/// follow the search with `update(action, observation)`.
pub trait SearchFrom<B> {
    /// The action type.
    type Action;
    /// Searches from `belief` within the planner's budget.
    fn search_from(&mut self, belief: &B) -> crate::Result<(Self::Action, SearchInfo)>;
}

/// An index drawn by `weights` (summing to `total`): the first whose cumulative weight passes a
/// uniform draw, the last one if rounding leaves none.
pub(crate) fn draw_weighted(weights: &[f64], total: f64, rng: &mut impl Rng) -> usize {
    let mut u = rng.random::<f64>() * total;
    for (i, w) in weights.iter().enumerate() {
        if u < *w {
            return i;
        }
        u -= w;
    }
    weights.len().saturating_sub(1)
}

/// How long one search may run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Budget {
    /// A fixed number of simulations (deterministic for a seed).
    Simulations(u64),
    /// A wall-clock limit (not deterministic: the number of simulations depends on the machine
    /// and its load).
    Time(Duration),
    /// A limit on the CPU time of the searching thread (a search runs on one thread): what a
    /// decision costs whatever else the machine runs. Not deterministic either.
    CpuTime(Duration),
}

impl Budget {
    pub(crate) fn validate(&self) -> crate::Result<()> {
        match *self {
            Budget::Simulations(0) => Err(crate::SolverError::invalid(
                "budget",
                "at least one simulation is needed",
            )),
            Budget::Time(d) | Budget::CpuTime(d) if d.is_zero() => Err(
                crate::SolverError::invalid("budget", "the time budget must be positive"),
            ),
            _ => Ok(()),
        }
    }

    /// Starts the clock of one search.
    pub(crate) fn start(&self) -> BudgetClock {
        BudgetClock {
            budget: *self,
            wall: Instant::now(),
            cpu: matches!(self, Budget::CpuTime(_)).then(cpu_time::ThreadTime::now),
        }
    }
}

/// The clock of one search under its [`Budget`].
pub(crate) struct BudgetClock {
    budget: Budget,
    wall: Instant,
    cpu: Option<cpu_time::ThreadTime>,
}

impl BudgetClock {
    /// Wall seconds since the search started.
    pub(crate) fn wall_s(&self) -> f64 {
        self.wall.elapsed().as_secs_f64()
    }

    /// True once `done` simulations have used the budget up. The clock is read every 32
    /// simulations only.
    #[inline]
    /// Whether the budget is spent after `done` expensive units of work (DESPOT's trials): the
    /// clock is read after every one, not every 32nd.
    pub(crate) fn exhausted_each(&self, done: u64) -> bool {
        match self.budget {
            Budget::Simulations(n) => done >= n,
            Budget::Time(d) => done > 0 && self.wall.elapsed() >= d,
            Budget::CpuTime(d) => done > 0 && self.cpu.as_ref().is_some_and(|t| t.elapsed() >= d),
        }
    }

    pub(crate) fn exhausted(&self, done: u64) -> bool {
        match self.budget {
            Budget::Simulations(n) => done >= n,
            Budget::Time(d) => done % 32 == 0 && done > 0 && self.wall.elapsed() >= d,
            Budget::CpuTime(d) => {
                done % 32 == 0 && done > 0 && self.cpu.as_ref().is_some_and(|t| t.elapsed() >= d)
            }
        }
    }
}

/// Checks the parameters every tree search shares: a budget, a horizon of at least one step and
/// finite non-negative constants (`(name, value)` pairs, the exploration constant among them).
pub(crate) fn validate_search(
    budget: &Budget,
    max_depth: usize,
    constants: &[(&str, f64)],
) -> crate::Result<()> {
    budget.validate()?;
    if max_depth == 0 {
        return Err(crate::SolverError::invalid(
            "max depth",
            "must be at least 1",
        ));
    }
    for &(what, v) in constants {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(crate::SolverError::invalid(
                what,
                format!("{v} is not a finite non-negative number"),
            ));
        }
    }
    Ok(())
}

/// Checks the parameters of a search with double progressive widening: [`validate_search`]'s,
/// and the two widening exponents in `[0, 1]`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn validate_widening(
    budget: &Budget,
    max_depth: usize,
    exploration: f64,
    k_action: f64,
    alpha_action: f64,
    k_observation: f64,
    alpha_observation: f64,
) -> crate::Result<()> {
    validate_search(
        budget,
        max_depth,
        &[
            ("exploration constant", exploration),
            ("k_action", k_action),
            ("k_observation", k_observation),
        ],
    )?;
    for (what, v) in [
        ("alpha_action", alpha_action),
        ("alpha_observation", alpha_observation),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(crate::SolverError::invalid(
                what,
                format!("{v} is not in [0, 1]"),
            ));
        }
    }
    Ok(())
}

/// What a search did, returned beside each action.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SearchInfo {
    /// Simulations run in this search.
    pub simulations: u64,
    /// Nodes in the tree after the search (belief and action nodes).
    pub tree_nodes: usize,
    /// Simulations that the tree kept from the previous step (visits of the new root).
    pub reused_visits: u64,
    /// The deepest tree level a simulation reached.
    pub max_depth: usize,
    /// The estimated value of the chosen action at the root.
    pub value: f64,
    /// How many times the chosen action was tried at the root.
    pub action_visits: u64,
    /// Wall time of the search, in seconds.
    pub wall_s: f64,
}

/// Proposes a finite list of actions in order, one new action each time a node widens; once all
/// are tried, widening adds nothing. For models with a few discrete actions: an
/// [`pomcpow::ActionProposal`] for POMCPOW and a [`pft::BeliefProposal`] for PFT.
#[derive(Debug, Clone)]
pub struct ActionsInOrder<A> {
    actions: Vec<A>,
}

impl<A: Clone> ActionsInOrder<A> {
    /// The list (which must not be empty).
    pub fn new(actions: Vec<A>) -> crate::Result<Self> {
        if actions.is_empty() {
            return Err(crate::SolverError::invalid(
                "proposal actions",
                "the list is empty",
            ));
        }
        Ok(ActionsInOrder { actions })
    }

    /// The action proposed after `tried` others (the last one once all are tried).
    pub(crate) fn nth(&self, tried: usize) -> A {
        self.actions[tried.min(self.actions.len() - 1)].clone()
    }
}

/// A policy for the rollouts that estimate the value of a new node.
pub trait RolloutPolicy<S, A> {
    /// The action to take in `state` (the rollout sees the sampled state, not a belief).
    fn action(&mut self, state: &S, rng: &mut crate::online::PlannerRng) -> A;

    /// A value for a new node whose sampled state is `state`, in place of a rollout (an offline
    /// bound's value, say); `None` (the default) rolls out.
    fn leaf_value(&self, _state: &S) -> Option<f64> {
        None
    }
}

/// Leaves valued from an offline bound instead of a rollout: a new node whose sampled state is
/// `s` is worth `values[s]`. POMCP's and POMCPOW's node values are averages over their visits,
/// so a node is worth the mean of `values` over the states its simulations drew there.
#[derive(Debug, Clone)]
pub struct StateValueLeaf {
    values: Vec<f64>,
}

impl StateValueLeaf {
    /// From one value per state (all finite).
    pub fn new(values: Vec<f64>) -> crate::Result<Self> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return Err(crate::SolverError::invalid(
                "leaf values",
                "need one finite value per state",
            ));
        }
        Ok(StateValueLeaf { values })
    }

    /// The MDP value `max_a Q(s, a)` of each state (QMDP's vectors): what the state is worth if
    /// it were seen from now on, an upper bound, so leaves are valued optimistically.
    pub fn mdp(m: &barkeep_pomdp::TabularPomdp) -> crate::Result<Self> {
        let q = barkeep_pomdp::bounds::qmdp_upper_bound(m, &Default::default())?;
        Self::new(Self::best_per_state(q.policy.vectors(), m.n_states()))
    }

    /// The blind policies' value `max_a α_a(s)` of each state (one action repeated forever):
    /// what the state is worth to an agent that stops observing, a pessimistic estimate.
    pub fn blind(m: &barkeep_pomdp::TabularPomdp) -> crate::Result<Self> {
        let b = barkeep_pomdp::bounds::blind_lower_bound(m, &Default::default())?;
        Self::new(Self::best_per_state(b.policy.vectors(), m.n_states()))
    }

    fn best_per_state(vectors: &[barkeep_pomdp::policy::AlphaVector], n: usize) -> Vec<f64> {
        (0..n)
            .map(|s| {
                vectors
                    .iter()
                    .map(|v| v.values[s])
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect()
    }
}

impl RolloutPolicy<usize, usize> for StateValueLeaf {
    fn action(&mut self, _state: &usize, _rng: &mut PlannerRng) -> usize {
        0
    }
    fn leaf_value(&self, state: &usize) -> Option<f64> {
        self.values.get(*state).copied()
    }
}

/// A rollout from a non-terminal `s` for at most `steps` steps: the discounted return of
/// `policy`, stopping at the first terminal state. POMCP and POMCPOW estimate new nodes by it.
pub(crate) fn rollout<M, R>(
    model: &M,
    policy: &mut R,
    mut s: M::State,
    steps: usize,
    rng: &mut PlannerRng,
) -> f64
where
    M: barkeep_pomdp::Generative,
    R: RolloutPolicy<M::State, M::Action>,
{
    if let Some(v) = policy.leaf_value(&s) {
        return v;
    }
    let gamma = model.discount();
    let (mut total, mut discount) = (0.0, 1.0);
    for _ in 0..steps {
        let a = policy.action(&s, rng);
        let (next, reward, terminal) = model.step_state(&s, &a, rng);
        total += discount * reward;
        discount *= gamma;
        if terminal {
            break;
        }
        s = next;
    }
    total
}

/// The generator planners draw from.
pub type PlannerRng = barkeep_pomdp::rng::SimRng;

/// A rollout that picks uniformly among a fixed list of actions.
#[derive(Debug, Clone)]
pub struct UniformRollout<A> {
    actions: Vec<A>,
}

impl<A: Clone> UniformRollout<A> {
    /// Uniform over `actions` (which must not be empty).
    pub fn new(actions: Vec<A>) -> crate::Result<Self> {
        if actions.is_empty() {
            return Err(crate::SolverError::invalid(
                "rollout actions",
                "the list is empty",
            ));
        }
        Ok(UniformRollout { actions })
    }
}

impl<S, A: Clone> RolloutPolicy<S, A> for UniformRollout<A> {
    #[inline]
    fn action(&mut self, _state: &S, rng: &mut PlannerRng) -> A {
        self.actions[rng.random_range(0..self.actions.len())].clone()
    }
}

/// A rollout that acts as if it saw the state: in state `s` the action with the highest MDP
/// value `Q(s, a)` (QMDP's vectors), the domain-independent stand-in for Silver & Veness's
/// hand-written "preferred actions". Ties go to the lowest action index.
///
/// POMCP with these rollouts, evaluated over seeded episodes:
/// ```
/// use barkeep_pomdp::gen::Builtin;
/// use barkeep_pomdp::sim::{evaluate_agents, EvalConfig};
/// use barkeep_pomdp_solvers::online::{pomcp::{Pomcp, PomcpConfig}, Budget, MdpRollout};
///
/// let tiger = Builtin::Tiger.build().unwrap();
/// let rollout = MdpRollout::for_model(&tiger).unwrap();
/// let config = PomcpConfig { budget: Budget::Simulations(2_000), exploration: 110.0, ..Default::default() };
/// let cfg = EvalConfig { episodes: 8, max_steps: 20, seed: 1 };
/// let r = evaluate_agents(
///     &tiger,
///     |i| Pomcp::new(&tiger, PomcpConfig { seed: i as u64, ..config.clone() }, rollout.clone()),
///     &cfg,
///     &|| {},
/// )
/// .unwrap();
/// assert_eq!(r.episodes, 8);
/// assert!(r.ci95[0] <= r.mean && r.mean <= r.ci95[1]);
/// ```
#[derive(Debug, Clone)]
pub struct MdpRollout {
    best: Vec<usize>,
}

impl MdpRollout {
    /// From one vector of `Q(·, a)` per action (any order; each names its action).
    pub fn from_vectors(vectors: &[barkeep_pomdp::policy::AlphaVector]) -> crate::Result<Self> {
        let n = vectors.first().map_or(0, |v| v.values.len());
        if n == 0 || vectors.iter().any(|v| v.values.len() != n) {
            return Err(crate::SolverError::invalid(
                "MDP rollout",
                "needs Q-vectors of one non-zero length",
            ));
        }
        let best = (0..n)
            .map(|s| {
                let mut top = &vectors[0];
                for v in &vectors[1..] {
                    if v.values[s] > top.values[s]
                        || (v.values[s] == top.values[s] && v.action < top.action)
                    {
                        top = v;
                    }
                }
                top.action
            })
            .collect();
        Ok(MdpRollout { best })
    }

    /// The MDP policy of a tabular model (value iteration on its states, as QMDP).
    pub fn for_model(m: &barkeep_pomdp::TabularPomdp) -> crate::Result<Self> {
        let q = barkeep_pomdp::bounds::qmdp_upper_bound(m, &Default::default())?;
        Self::from_vectors(q.policy.vectors())
    }

    /// The action taken in state `s`.
    pub fn best(&self, s: usize) -> usize {
        self.best[s]
    }
}

impl RolloutPolicy<usize, usize> for MdpRollout {
    #[inline]
    fn action(&mut self, &state: &usize, _rng: &mut PlannerRng) -> usize {
        self.best[state]
    }
}

/// `ln n` and `1/√n` for small visit counts, so that UCB1 costs no transcendental call in the
/// deep, rarely visited part of a tree.
pub(crate) struct UcbTables {
    ln: Vec<f64>,
    inv_sqrt: Vec<f64>,
}

impl UcbTables {
    const SIZE: usize = 4096;

    pub(crate) fn new() -> Self {
        UcbTables {
            ln: (0..Self::SIZE).map(|n| (n.max(1) as f64).ln()).collect(),
            inv_sqrt: (0..Self::SIZE)
                .map(|n| 1.0 / (n.max(1) as f64).sqrt())
                .collect(),
        }
    }

    #[inline]
    pub(crate) fn ln(&self, n: u32) -> f64 {
        match self.ln.get(n as usize) {
            Some(&v) => v,
            None => (n as f64).ln(),
        }
    }

    #[inline]
    pub(crate) fn inv_sqrt(&self, n: u32) -> f64 {
        match self.inv_sqrt.get(n as usize) {
            Some(&v) => v,
            None => 1.0 / (n as f64).sqrt(),
        }
    }

    /// UCB1: `q + c·√(ln N / n)` written as `q + (c·√ln N)·(1/√n)`, with `c_sqrt_ln = c·√ln N`
    /// computed once per node; untried children score infinity.
    #[inline]
    pub(crate) fn score(&self, q: f64, n: u32, c_sqrt_ln: f64) -> f64 {
        if n == 0 {
            f64::INFINITY
        } else {
            q + c_sqrt_ln * self.inv_sqrt(n)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::gen::Builtin;
    use barkeep_pomdp::rng::rng_for;

    /// A value leaf ends the rollout at once with its state's value: the MDP value bounds the
    /// blind value from above in every state, and both come from the model's bounds.
    #[test]
    fn value_leaves_replace_the_rollout_with_the_state_value() {
        let m = Builtin::Tiger.build().unwrap();
        let up = StateValueLeaf::mdp(&m).unwrap();
        let down = StateValueLeaf::blind(&m).unwrap();
        let mut rng = rng_for(1, 2);
        for s in 0..2 {
            let (u, d) = (up.leaf_value(&s).unwrap(), down.leaf_value(&s).unwrap());
            assert!(u >= d, "state {s}: MDP {u} below blind {d}");
            let mut leaf = up.clone();
            assert_eq!(rollout(&m, &mut leaf, s, 50, &mut rng), u);
        }
        // Tiger's MDP opens the right door at once: 10 / (1 − 0.95)
        assert!((up.leaf_value(&0).unwrap() - 200.0).abs() < 1e-6);
        assert!(StateValueLeaf::new(vec![f64::NAN]).is_err());
        assert!(StateValueLeaf::new(vec![]).is_err());
    }
}
