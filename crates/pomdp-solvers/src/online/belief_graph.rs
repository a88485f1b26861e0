//! A planner's expected return computed on the graph of the beliefs it reaches, instead of
//! sampled from episodes.
//!
//! A planner that searches afresh from the exact belief at every step (DESPOT, which rebuilds
//! its tree for each decision; a policy file followed directly) acts as a randomised stationary
//! policy on beliefs: its action at a belief is a draw from a distribution that depends on that
//! belief alone. When the beliefs it reaches are few (Tiger's are the listens' running count),
//! that policy can be evaluated without episodes:
//!
//! 1. at each belief reached, draw the planner's action `searches` times, independently;
//! 2. follow every action drawn, with its share of the draws as its probability, and every
//!    observation it can give, to the next beliefs (equal beliefs, to 1e-9, are one node);
//! 3. solve the `horizon`-step Bellman equations of that chain on the graph:
//!    `V_h(b) = Σ_a p̂(a | b) [R(b, a) + γ Σ_o P(o | b, a) V_{h−1}(b')]`, `V_0 = 0`.
//!
//! What is exact and what is estimated:
//! - Given the action frequencies, the value is exact (up to the posteriors' entries below
//!   [`crate::belief::NEGLIGIBLE_BELIEF`], which the successors drop). Beliefs the expansion did
//!   not reach (the `max_beliefs` or `min_reach` cut, or a cancel) are valued at the ends of the
//!   reward range, so [`GraphValue::lower`] and [`GraphValue::upper`] bracket the value; they are
//!   equal when every belief within the horizon was expanded. Beliefs first reached at the
//!   horizon are never needed.
//! - The frequencies are estimates of the planner's action probabilities. [`GraphValue::ci95`]
//!   is a percentile bootstrap over the draws (each belief's draws resampled with replacement,
//!   the chain re-solved). It cannot see an action the planner takes at a belief with a
//!   probability too small to be drawn: with `N` draws, an action of probability `p` is missed
//!   with probability `(1 − p)^N` (below 5 % once `p > 3/N`). The per-belief counts are in
//!   [`GraphValue::nodes`] so that a reader can judge it.
//!
//! Planners whose decision depends on more than the exact belief (POMCP's and POMCPOW's
//! particles, trees kept between steps) are not evaluated here.
//!
//! ```
//! use barkeep_pomdp::gen::Builtin;
//! use barkeep_pomdp_solvers::online::belief_graph::{evaluate_on_beliefs, BeliefDecision, GraphConfig};
//!
//! /// Always listen (Tiger's action 0).
//! struct Listen;
//! impl BeliefDecision for Listen {
//!     fn decide(&self, _belief: &[f64], _draw: u64) -> barkeep_pomdp_solvers::Result<usize> {
//!         Ok(0)
//!     }
//!     fn deterministic(&self) -> bool {
//!         true
//!     }
//! }
//!
//! let tiger = Builtin::Tiger.build().unwrap();
//! let cfg = GraphConfig { horizon: 50, ..GraphConfig::default() };
//! let v = evaluate_on_beliefs(&tiger, &Listen, &cfg).unwrap();
//! // −1 per listen for 50 steps, discounted
//! let exact = -(1.0 - 0.95f64.powi(50)) / (1.0 - 0.95);
//! assert!((v.lower - exact).abs() < 1e-9 && (v.upper - exact).abs() < 1e-9);
//! ```

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::policy::LoadedPolicy;
use barkeep_pomdp::rng::{mix64, rng_for, SimRng};
use barkeep_pomdp::TabularPomdp;
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::despot::{Despot, DespotConfig, TabularBounds};
use crate::belief::{SparseBelief, Workspace};
use crate::error::{Result, SolverError};

/// A planner as a decision at an exact belief.
pub trait BeliefDecision: Sync {
    /// The action at `belief` (a distribution over the model's states) in the planner's
    /// `draw`-th independent search there: draws with different numbers must be independent,
    /// and the same number must give the same search (for a budget of simulations).
    fn decide(&self, belief: &[f64], draw: u64) -> Result<usize>;

    /// True when the decision does not depend on `draw` (a policy file): one draw a belief.
    fn deterministic(&self) -> bool {
        false
    }
}

/// A policy file followed directly: the action of the best vector at the belief.
pub struct PolicyDecision<'p>(pub &'p LoadedPolicy);

impl BeliefDecision for PolicyDecision<'_> {
    fn decide(&self, belief: &[f64], _draw: u64) -> Result<usize> {
        Ok(self.0.action(belief))
    }

    fn deterministic(&self) -> bool {
        true
    }
}

/// DESPOT searching from the exact belief, a new planner for every draw (as in an episode,
/// where each decision builds its tree afresh), its scenarios seeded from the config's seed and
/// the draw.
pub struct DespotDecision<'m> {
    model: &'m TabularPomdp,
    bounds: TabularBounds<'m>,
    config: DespotConfig,
}

impl<'m> DespotDecision<'m> {
    /// DESPOT on `model` with `bounds` and `config` (its `seed` is mixed with each draw's number).
    pub fn new(model: &'m TabularPomdp, bounds: TabularBounds<'m>, config: DespotConfig) -> Self {
        DespotDecision {
            model,
            bounds,
            config,
        }
    }
}

impl BeliefDecision for DespotDecision<'_> {
    fn decide(&self, belief: &[f64], draw: u64) -> Result<usize> {
        let config = DespotConfig {
            seed: mix64(self.config.seed ^ mix64(draw.wrapping_add(0xB3_11EF))),
            ..self.config.clone()
        };
        let mut planner = Despot::new(self.model, self.bounds.clone(), config)?;
        Ok(planner
            .search_distribution(belief, self.model.n_states())?
            .0)
    }
}

/// How far the graph is expanded and how its value is estimated.
#[derive(Debug, Clone, Copy)]
pub struct GraphConfig {
    /// Draws of the planner's action at each belief (1 to 10^6; one for a deterministic one).
    pub searches: usize,
    /// Beliefs expanded at most (1 to 10^7).
    pub max_beliefs: usize,
    /// A belief whose discounted probability of being reached (summed over the paths found so
    /// far) is below this is not expanded, in `[0, 1]`.
    pub min_reach: f64,
    /// Steps, as an episode's (1 to 10^6).
    pub horizon: usize,
    /// Bootstrap resamples of the draws for [`GraphValue::ci95`] (0 to 10^5; none for a
    /// deterministic planner).
    pub bootstrap: usize,
    /// The seed of the bootstrap's resampling.
    pub seed: u64,
    /// Checked before each belief is expanded: the graph so far is then evaluated, its
    /// unexpanded beliefs bounded.
    pub cancel: Cancel,
}

impl Default for GraphConfig {
    /// 100 draws a belief, up to 100 000 beliefs, reach down to 1e-9, 100 steps, 1000
    /// resamples, seed 0, no cancel.
    fn default() -> Self {
        GraphConfig {
            searches: 100,
            max_beliefs: 100_000,
            min_reach: 1e-9,
            horizon: 100,
            bootstrap: 1000,
            seed: 0,
            cancel: Cancel::NEVER,
        }
    }
}

impl GraphConfig {
    fn validate(&self) -> Result<()> {
        let ranges = [
            ("searches", self.searches, 1, 1_000_000),
            ("max_beliefs", self.max_beliefs, 1, 10_000_000),
            ("horizon", self.horizon, 1, 1_000_000),
            ("bootstrap", self.bootstrap, 0, 100_000),
        ];
        for (what, v, lo, hi) in ranges {
            if !(lo..=hi).contains(&v) {
                return Err(SolverError::invalid(
                    what,
                    format!("{v}: expected {lo} to {hi}"),
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.min_reach) {
            return Err(SolverError::invalid(
                "min_reach",
                format!("{}: expected a probability in [0, 1]", self.min_reach),
            ));
        }
        Ok(())
    }
}

/// One belief of the graph.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraphNode {
    /// The belief's support and probabilities.
    pub belief: Vec<(u32, f64)>,
    /// The fewest steps from the initial belief to it.
    pub depth: usize,
    /// `Σ_t γ^t P(the belief at step t)` within the horizon: its discounted occupancy.
    pub occupancy: f64,
    /// How often each action was drawn there (empty when it was not expanded or holds only
    /// terminal states).
    pub counts: Vec<u64>,
    /// Whether its successors are in the graph.
    pub expanded: bool,
}

/// What [`evaluate_on_beliefs`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraphValue {
    /// The expected discounted return from the initial belief with unexpanded beliefs at the
    /// reward range's lower end.
    pub lower: f64,
    /// The same at the upper end (equal to `lower` when the graph is complete).
    pub upper: f64,
    /// The bootstrap's 95 % interval of `lower` over the planner's draws (`[lower, lower]` for a
    /// deterministic planner or no resamples).
    pub ci95: [f64; 2],
    /// Beliefs in the graph.
    pub beliefs: usize,
    /// Beliefs expanded.
    pub expanded: usize,
    /// Decisions drawn in all.
    pub searches: u64,
    /// Steps.
    pub horizon: usize,
    /// The discounted occupancy of the beliefs left unexpanded within the horizon.
    pub unexpanded_occupancy: f64,
    /// False when the cancel stopped the expansion.
    pub complete: bool,
    /// The beliefs, the initial one first, in the order they were found.
    pub nodes: Vec<GraphNode>,
}

/// An action's edge out of a node: the action, `R(b, a)`, and `(P(o | b, a), child)` per
/// observation.
type ActionEdge = (usize, f64, Vec<(f64, u32)>);

/// The chain on the graph: per node, its actions' probabilities, expected rewards and
/// observation edges.
struct Chain {
    /// Per node: `(action, R(b, a), [(P(o | b, a), child)])`; empty for an unexpanded node.
    edges: Vec<Vec<ActionEdge>>,
    /// Per node: the draws' counts per action (empty when not expanded).
    counts: Vec<Vec<u64>>,
    expanded: Vec<bool>,
    /// Nodes holding terminal states only (worth 0, never decided at).
    terminal: Vec<bool>,
}

/// A max-heap entry: a node by its reach so far.
struct Reach(f64, u32);

impl PartialEq for Reach {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Reach {}
impl PartialOrd for Reach {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Reach {
    fn cmp(&self, other: &Self) -> Ordering {
        // the larger reach first; among equals, the node found first
        self.0
            .total_cmp(&other.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}

/// Evaluates `planner` on `m` from its initial belief over the graph of the beliefs it reaches
/// (see the module docs). Beliefs are expanded by their discounted reach, the likeliest first.
pub fn evaluate_on_beliefs(
    m: &TabularPomdp,
    planner: &dyn BeliefDecision,
    cfg: &GraphConfig,
) -> Result<GraphValue> {
    cfg.validate()?;
    let gamma = m.discount();
    let draws = if planner.deterministic() {
        1
    } else {
        cfg.searches
    };
    let mut ws = Workspace::new(m);
    let mut beliefs = vec![SparseBelief::from_dense(m.initial_belief())];
    let mut depth = vec![0usize];
    let mut reach = vec![1.0f64];
    let mut index: HashMap<Vec<(u32, i64)>, u32> = HashMap::new();
    index.insert(beliefs[0].key(), 0);
    let mut chain = Chain {
        edges: vec![Vec::new()],
        counts: vec![Vec::new()],
        expanded: vec![false],
        terminal: vec![false],
    };
    let mut heap = BinaryHeap::from([Reach(1.0, 0)]);
    let (mut expanded, mut searches, mut complete) = (0usize, 0u64, true);
    let mut dense = vec![0.0; m.n_states()];
    while let Some(Reach(r, id)) = heap.pop() {
        let i = id as usize;
        if chain.expanded[i] || r < reach[i] {
            continue; // expanded already, or a stale entry
        }
        if r < cfg.min_reach || expanded >= cfg.max_beliefs {
            break;
        }
        if depth[i] >= cfg.horizon {
            continue; // first reached at the horizon: never acted at
        }
        if cfg.cancel.requested() {
            complete = false;
            break;
        }
        chain.expanded[i] = true;
        expanded += 1;
        let b = beliefs[i].clone();
        if b.entries
            .iter()
            .all(|&(s, _)| m.is_terminal_state(s as usize))
        {
            chain.terminal[i] = true;
            continue;
        }
        dense.iter_mut().for_each(|x| *x = 0.0);
        for &(s, p) in &b.entries {
            dense[s as usize] = p;
        }
        let first = id as u64 * draws as u64;
        let picks: Vec<usize> = (0..draws as u64)
            .into_par_iter()
            .map(|k| planner.decide(&dense, first + k))
            .collect::<Result<_>>()?;
        searches += draws as u64;
        let mut counts = vec![0u64; m.n_actions()];
        for &a in &picks {
            if a >= m.n_actions() {
                return Err(SolverError::invalid(
                    "planner",
                    format!("it chose action {a} of {}", m.n_actions()),
                ));
            }
            counts[a] += 1;
        }
        let mut edges = Vec::new();
        for (a, &c) in counts.iter().enumerate() {
            if c == 0 {
                continue;
            }
            let share = c as f64 / draws as f64;
            let succ = ws.successors(m, &b, a);
            let mut out = Vec::with_capacity(succ.items.len());
            for (_, p, b2) in succ.items {
                let key = b2.key();
                let child = match index.get(&key) {
                    Some(&c) => c,
                    None => {
                        let c = beliefs.len() as u32;
                        index.insert(key, c);
                        beliefs.push(b2);
                        depth.push(depth[i] + 1);
                        reach.push(0.0);
                        chain.edges.push(Vec::new());
                        chain.counts.push(Vec::new());
                        chain.expanded.push(false);
                        chain.terminal.push(false);
                        c
                    }
                };
                let c = child as usize;
                depth[c] = depth[c].min(depth[i] + 1);
                if !chain.expanded[c] {
                    reach[c] += r * share * p * gamma;
                    heap.push(Reach(reach[c], child));
                }
                out.push((p, child));
            }
            edges.push((a, Workspace::reward(m, &b, a), out));
        }
        chain.edges[i] = edges;
        chain.counts[i] = counts;
    }
    let (rmin, rmax) = m.reward_range();
    let probs = chain.frequencies(None);
    let lower = chain.value(&probs, gamma, cfg.horizon, rmin);
    let upper = chain.value(&probs, gamma, cfg.horizon, rmax);
    let ci95 = if draws > 1 && cfg.bootstrap > 0 {
        let mut rng = rng_for(cfg.seed ^ 0xB007, 0);
        let mut values: Vec<f64> = (0..cfg.bootstrap)
            .map(|_| {
                let p = chain.frequencies(Some(&mut rng));
                chain.value(&p, gamma, cfg.horizon, rmin)
            })
            .collect();
        values.sort_by(f64::total_cmp);
        let at = |q: f64| {
            values[((q * (values.len() - 1) as f64).round() as usize).min(values.len() - 1)]
        };
        [at(0.025), at(0.975)]
    } else {
        [lower, lower]
    };
    let occupancy = chain.occupancy(&probs, gamma, cfg.horizon);
    let unexpanded_occupancy = (0..beliefs.len())
        .filter(|&i| !chain.expanded[i])
        .map(|i| occupancy[i])
        .fold(0.0, |x, y| x + y); // not `sum`, whose empty value is −0
    let nodes = beliefs
        .into_iter()
        .enumerate()
        .map(|(i, b)| GraphNode {
            belief: b.entries,
            depth: depth[i],
            occupancy: occupancy[i],
            counts: chain.counts[i].clone(),
            expanded: chain.expanded[i],
        })
        .collect::<Vec<_>>();
    Ok(GraphValue {
        lower,
        upper,
        ci95,
        beliefs: nodes.len(),
        expanded,
        searches,
        horizon: cfg.horizon,
        unexpanded_occupancy,
        complete,
        nodes,
    })
}

impl Chain {
    /// Per node, the actions' probabilities in the order of its edges: the draws' shares, or
    /// (with `rng`) the shares of as many draws resampled from them.
    fn frequencies(&self, mut rng: Option<&mut SimRng>) -> Vec<Vec<f64>> {
        self.edges
            .iter()
            .zip(&self.counts)
            .map(|(edges, counts)| {
                let n: u64 = counts.iter().sum();
                if n == 0 {
                    return Vec::new();
                }
                match rng.as_deref_mut() {
                    None => edges
                        .iter()
                        .map(|e| counts[e.0] as f64 / n as f64)
                        .collect(),
                    Some(rng) => {
                        let mut again = vec![0u64; edges.len()];
                        for _ in 0..n {
                            let mut u = rng.random_range(0..n);
                            for (k, e) in edges.iter().enumerate() {
                                if u < counts[e.0] {
                                    again[k] += 1;
                                    break;
                                }
                                u -= counts[e.0];
                            }
                        }
                        again.iter().map(|&c| c as f64 / n as f64).collect()
                    }
                }
            })
            .collect()
    }

    /// `V_horizon` at node 0 under `probs`, an unexpanded node worth `r_end` a step.
    fn value(&self, probs: &[Vec<f64>], gamma: f64, horizon: usize, r_end: f64) -> f64 {
        let n = self.edges.len();
        let (mut v, mut next) = (vec![0.0; n], vec![0.0; n]);
        for _ in 0..horizon {
            for i in 0..n {
                next[i] = if self.terminal[i] {
                    0.0
                } else if !self.expanded[i] {
                    r_end + gamma * v[i]
                } else {
                    self.edges[i]
                        .iter()
                        .zip(&probs[i])
                        .map(|((_, r, out), &p)| {
                            p * (r + gamma
                                * out.iter().map(|&(q, c)| q * v[c as usize]).sum::<f64>())
                        })
                        .sum()
                };
            }
            std::mem::swap(&mut v, &mut next);
        }
        v[0]
    }

    /// Each node's discounted occupancy within the horizon under `probs` (an unexpanded node
    /// keeps its mass: its later steps are its own).
    fn occupancy(&self, probs: &[Vec<f64>], gamma: f64, horizon: usize) -> Vec<f64> {
        let n = self.edges.len();
        let (mut d, mut next, mut occ) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        d[0] = 1.0;
        let mut w = 1.0;
        for _ in 0..horizon {
            next.iter_mut().for_each(|x| *x = 0.0);
            for i in 0..n {
                if d[i] == 0.0 {
                    continue;
                }
                occ[i] += w * d[i];
                if self.terminal[i] {
                    continue;
                }
                if !self.expanded[i] {
                    next[i] += d[i];
                    continue;
                }
                for ((_, _, out), &p) in self.edges[i].iter().zip(&probs[i]) {
                    for &(q, c) in out {
                        next[c as usize] += d[i] * p * q;
                    }
                }
            }
            std::mem::swap(&mut d, &mut next);
            w *= gamma;
        }
        occ
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::gen::Builtin;

    /// Tiger's listen (action 0), or a mix of listening and opening the left door by draw.
    struct Fixed(Option<u64>);
    impl BeliefDecision for Fixed {
        fn decide(&self, _belief: &[f64], draw: u64) -> Result<usize> {
            Ok(match self.0 {
                None => 0,
                Some(k) => usize::from(draw % k == 0),
            })
        }
        fn deterministic(&self) -> bool {
            self.0.is_none()
        }
    }

    #[test]
    fn a_policy_that_always_listens_is_worth_its_closed_form_and_its_graph_is_tigers_counts() {
        let tiger = Builtin::Tiger.build().unwrap();
        let cfg = GraphConfig {
            horizon: 12,
            ..GraphConfig::default()
        };
        let v = evaluate_on_beliefs(&tiger, &Fixed(None), &cfg).unwrap();
        let exact = -(1.0 - 0.95f64.powi(12)) / 0.05;
        assert!((v.lower - exact).abs() < 1e-9, "{} vs {exact}", v.lower);
        assert_eq!(v.lower, v.upper);
        assert!(v.complete);
        // nothing left out (and printed as 0, not −0)
        assert!(v.unexpanded_occupancy == 0.0 && v.unexpanded_occupancy.is_sign_positive());
        // the listens' running count −11..=11 at depths up to 11, and the count 12 reached at
        // the horizon and never expanded: 25 beliefs, 23 expanded
        assert_eq!(
            v.beliefs,
            25,
            "{:?}",
            v.nodes.iter().map(|n| &n.belief).collect::<Vec<_>>()
        );
        assert_eq!(v.expanded, 23);
        assert_eq!(v.searches, 23);
        // occupancy sums to the discounted steps
        let total: f64 = v.nodes.iter().map(|n| n.occupancy).sum();
        assert!((total - (1.0 - 0.95f64.powi(12)) / 0.05).abs() < 1e-9);
        assert_eq!(v.ci95, [v.lower, v.lower]);
    }

    #[test]
    fn a_mixed_decision_is_valued_by_its_shares_and_the_bootstrap_brackets_it() {
        let tiger = Builtin::Tiger.build().unwrap();
        // every third draw opens the left door: p(open) = 1/3 after 30 draws (0, 3, …, 27 of
        // each node's block of 30 when blocks start at multiples of 30)
        let cfg = GraphConfig {
            searches: 30,
            horizon: 6,
            bootstrap: 200,
            ..GraphConfig::default()
        };
        let v = evaluate_on_beliefs(&tiger, &Fixed(Some(3)), &cfg).unwrap();
        assert!(
            v.nodes[0].counts == vec![20, 10, 0],
            "{:?}",
            v.nodes[0].counts
        );
        // by hand: opening resets to the uniform belief, where it is worth −45 a time on average;
        // listening earns −1; under a mix that does not look at the belief, every belief is worth
        // the same, V_h = (2/3)(−1) + (1/3)(−45) + γ V_{h−1}
        let step = -(2.0 / 3.0) - 45.0 / 3.0;
        let exact = step * (1.0 - 0.95f64.powi(6)) / 0.05;
        assert!((v.lower - exact).abs() < 1e-9, "{} vs {exact}", v.lower);
        assert!(v.ci95[0] < v.lower && v.lower < v.ci95[1], "{:?}", v.ci95);
        // the same seed, the same interval
        let again = evaluate_on_beliefs(&tiger, &Fixed(Some(3)), &cfg).unwrap();
        assert_eq!(again.ci95, v.ci95);
    }

    #[test]
    fn a_cut_graph_brackets_the_value_of_the_whole() {
        let tiger = Builtin::Tiger.build().unwrap();
        let whole = GraphConfig {
            horizon: 20,
            ..GraphConfig::default()
        };
        let v = evaluate_on_beliefs(&tiger, &Fixed(None), &whole).unwrap();
        for max_beliefs in [1, 3, 10] {
            let cut = evaluate_on_beliefs(
                &tiger,
                &Fixed(None),
                &GraphConfig {
                    max_beliefs,
                    ..whole
                },
            )
            .unwrap();
            assert_eq!(cut.expanded, max_beliefs);
            assert!(cut.lower <= v.lower + 1e-9 && v.lower <= cut.upper + 1e-9);
            assert!(cut.upper > cut.lower && cut.unexpanded_occupancy > 0.0);
        }
        let cancelled = evaluate_on_beliefs(
            &tiger,
            &Fixed(None),
            &GraphConfig {
                cancel: Cancel(Some(|| true)),
                ..whole
            },
        )
        .unwrap();
        assert!(!cancelled.complete && cancelled.expanded == 0);
        let (lo, hi) = tiger.reward_range();
        let steps = (1.0 - 0.95f64.powi(20)) / 0.05;
        assert!((cancelled.lower - lo * steps).abs() < 1e-9);
        assert!((cancelled.upper - hi * steps).abs() < 1e-9);
    }

    #[test]
    fn tigers_optimal_policy_on_its_graph_is_worth_what_its_bounds_say() {
        use crate::solve::{solve, Algorithm, SolveConfig};
        let tiger = Builtin::Tiger.build().unwrap();
        let config = SolveConfig {
            algorithm: Algorithm::Sarsop,
            precision: 1e-4,
            ..SolveConfig::default()
        };
        let (policy, report) = solve(&config, &tiger).unwrap();
        let (lo, hi) = (report.lower_bound.unwrap(), report.upper_bound.unwrap());
        let loaded = LoadedPolicy::from(policy);
        // 400 steps: the tail past them is below 0.95^400 · 200 < 1e-6
        let cfg = GraphConfig {
            horizon: 400,
            ..GraphConfig::default()
        };
        let v = evaluate_on_beliefs(&tiger, &PolicyDecision(&loaded), &cfg).unwrap();
        assert!(v.complete && v.lower == v.upper);
        assert!(
            lo - 1e-6 <= v.lower && v.lower <= hi + 1e-6,
            "{} outside [{lo}, {hi}]",
            v.lower
        );
        // the optimal policy listens until two net readings agree, then opens: the running
        // count −2..=2 and nothing more
        assert_eq!(v.expanded, 5, "{:?}", v.nodes);
        assert_eq!(v.searches, 5);
    }

    #[test]
    fn despots_value_on_the_graph_agrees_with_its_episodes() {
        use super::super::evaluate::{despot_decision, evaluate_online, OnlineConfig, PlannerName};
        use super::super::Budget;
        use barkeep_pomdp::sim::EvalConfig;
        let tiger = Builtin::Tiger.build().unwrap();
        // a weak DESPOT (a few trials), so that its decisions vary from search to search
        let online = OnlineConfig {
            planner: PlannerName::Despot,
            budget: Budget::Simulations(8),
            depth: 20,
            scenarios: 30,
            seed: 3,
            ..OnlineConfig::for_model(&tiger)
        };
        let despot = despot_decision(&tiger, &online).unwrap();
        let cfg = GraphConfig {
            searches: 200,
            horizon: 20,
            min_reach: 1e-5,
            bootstrap: 200,
            ..GraphConfig::default()
        };
        let v = evaluate_on_beliefs(&tiger, &despot, &cfg).unwrap();
        let episodes = EvalConfig {
            episodes: 600,
            max_steps: 20,
            seed: 11,
        };
        let run = evaluate_online(&tiger, &online, &episodes, &|| {}).unwrap();
        let r = run.result;
        // the graph's value (its cut bracketed) inside the episodes' interval, widened by the
        // bootstrap's half-width for the draws' own noise
        let slack = (v.ci95[1] - v.ci95[0]) / 2.0;
        assert!(
            v.lower - slack <= r.ci95[1] && r.ci95[0] <= v.upper + slack,
            "graph [{}, {}] ± {slack}, episodes {:?}",
            v.lower,
            v.upper,
            r.ci95
        );
        assert!(v.nodes[0].counts.iter().filter(|&&c| c > 0).count() >= 1);
        // POMCP decides from its particles and its tree, not from the belief alone
        let pomcp = OnlineConfig {
            planner: PlannerName::Pomcp,
            ..online
        };
        assert!(despot_decision(&tiger, &pomcp).is_err_and(|e| e.is_bad_input()));
    }

    #[test]
    fn settings_out_of_range_are_refused() {
        let tiger = Builtin::Tiger.build().unwrap();
        for cfg in [
            GraphConfig {
                searches: 0,
                ..GraphConfig::default()
            },
            GraphConfig {
                horizon: 0,
                ..GraphConfig::default()
            },
            GraphConfig {
                min_reach: f64::NAN,
                ..GraphConfig::default()
            },
            GraphConfig {
                max_beliefs: 0,
                ..GraphConfig::default()
            },
        ] {
            let e = evaluate_on_beliefs(&tiger, &Fixed(None), &cfg).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
        }
    }
}
