//! POMCP: Silver & Veness, "Monte-Carlo Planning in Large POMDPs", NIPS 2010.
//!
//! A UCB1 tree search over histories. Each simulation draws a state from the root's particles,
//! descends the tree choosing actions by UCB1 and following the sampled observations, adds one new
//! node where it leaves the tree and estimates that node's value by a rollout. The root belief is
//! the particle set the tree itself collects (the paper's unweighted particle filter): after a real
//! step the child for the actual action and observation becomes the root, with the particles the
//! search put there, topped up by rejection sampling ("particle reinvigoration") when few.
//!
//! The tree lives in two arena arrays (belief nodes, each stored with the observation edge that
//! reaches it, and action nodes); only the
//! root's children keep particles, as only they can become the next root.
//!
//! ```
//! use barkeep_pomdp::gen::Builtin;
//! use barkeep_pomdp::DiscreteActions;
//! use barkeep_pomdp_solvers::online::{pomcp::{Pomcp, PomcpConfig}, Budget, UniformRollout};
//!
//! let tiger = Builtin::Tiger.build().unwrap();
//! let rollout = UniformRollout::new(tiger.actions()).unwrap();
//! let config = PomcpConfig { budget: Budget::Simulations(20_000), exploration: 110.0, ..Default::default() };
//! let mut planner = Pomcp::new(&tiger, config, rollout).unwrap();
//! let (action, info) = planner.search().unwrap();
//! assert_eq!(tiger.action_name(action).as_deref(), Some("listen"));
//! assert_eq!(info.simulations, 20_000);
//! # use barkeep_pomdp::ExplicitPomdp;
//! ```

use std::fmt::Debug;

use barkeep_pomdp::belief::ParticleBelief;
use barkeep_pomdp::rng::rng_for;
use barkeep_pomdp::{DiscreteActions, Generative, PomdpError};
use rand::Rng;

use super::{Budget, PlannerRng, RolloutPolicy, SearchInfo, UcbTables};
use crate::{Result, SolverError};

const NONE: u32 = u32::MAX;

/// POMCP's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct PomcpConfig {
    /// The search horizon: simulations stop this many steps below the root (default 20).
    pub max_depth: usize,
    /// UCB1's exploration constant c; about the range of returns (default 1).
    pub exploration: f64,
    /// Simulations or time per search (default 10 000 simulations).
    pub budget: Budget,
    /// Particles drawn from the initial distribution for the first root (default 1000).
    pub initial_particles: usize,
    /// After a step, the root is topped up by rejection sampling to at least this many particles
    /// (default 100).
    pub min_particles: usize,
    /// Rejection-sampling draws allowed per top-up (default 100 000).
    pub reinvigoration_tries: usize,
    /// The seed of the planner's generator (default 0).
    pub seed: u64,
}

impl Default for PomcpConfig {
    fn default() -> Self {
        PomcpConfig {
            max_depth: 20,
            exploration: 1.0,
            budget: Budget::Simulations(10_000),
            initial_particles: 1000,
            min_particles: 100,
            reinvigoration_tries: 100_000,
            seed: 0,
        }
    }
}

impl PomcpConfig {
    fn validate(&self) -> Result<()> {
        super::validate_search(
            &self.budget,
            self.max_depth,
            &[("exploration constant", self.exploration)],
        )?;
        if self.initial_particles == 0 {
            return Err(SolverError::invalid(
                "initial particles",
                "must be at least 1",
            ));
        }
        Ok(())
    }
}

/// A belief (history) node, stored together with the observation edge that leads to it, so that
/// following an edge and reading the node it reaches is one memory access.
#[derive(Debug, Clone)]
struct Node<O> {
    /// The observation on the edge from the parent (None at the root).
    observation: Option<O>,
    /// The next sibling under the same action node, or NONE.
    next: u32,
    visits: u32,
    /// Index of the first of this node's action nodes (one per action), or NONE.
    first_action: u32,
}

impl<O> Node<O> {
    fn new(observation: Option<O>, next: u32) -> Self {
        Node {
            observation,
            next,
            visits: 0,
            first_action: NONE,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct ActionNode {
    visits: u32,
    value: f64,
    /// Head of the list of child belief nodes.
    first_child: u32,
}

/// The POMCP planner on model `M` with rollout policy `R`.
pub struct Pomcp<'m, M: Generative, R> {
    model: &'m M,
    actions: Vec<M::Action>,
    config: PomcpConfig,
    rollout: R,
    rng: PlannerRng,
    beliefs: Vec<Node<M::Observation>>,
    /// The root's particles.
    root_particles: Vec<M::State>,
    /// The particles of the root's children (the only nodes that can become the next root).
    child_particles: std::collections::HashMap<u32, Vec<M::State>>,
    action_nodes: Vec<ActionNode>,
    max_depth_seen: usize,
    steps: u64,
    ucb: UcbTables,
}

impl<'m, M, R> Pomcp<'m, M, R>
where
    M: Generative + DiscreteActions,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    R: RolloutPolicy<M::State, M::Action>,
{
    /// A planner whose root holds `config.initial_particles` draws from the initial distribution.
    pub fn new(model: &'m M, config: PomcpConfig, rollout: R) -> Result<Self> {
        config.validate()?;
        let mut rng = rng_for(config.seed, 0);
        let particles = (0..config.initial_particles)
            .map(|_| model.initial_state(&mut rng))
            .collect();
        Self::with_particles(model, config, rollout, particles)
    }

    /// A planner whose root belief is the given particles (an unweighted sample of the belief).
    pub fn with_particles(
        model: &'m M,
        config: PomcpConfig,
        rollout: R,
        particles: Vec<M::State>,
    ) -> Result<Self> {
        config.validate()?;
        if particles.is_empty() {
            return Err(SolverError::invalid("root belief", "no particles"));
        }
        let actions = model.actions();
        if actions.is_empty() {
            return Err(SolverError::invalid("model", "it has no actions"));
        }
        let rng = rng_for(config.seed, 1);
        Ok(Pomcp {
            model,
            actions,
            config,
            rollout,
            rng,
            beliefs: vec![Node::new(None, NONE)],
            root_particles: particles,
            child_particles: Default::default(),
            action_nodes: Vec::new(),
            max_depth_seen: 0,
            steps: 0,
            ucb: UcbTables::new(),
        })
    }

    /// The particles of the current root belief.
    pub fn root_particles(&self) -> &[M::State] {
        &self.root_particles
    }

    /// The number of nodes (belief and action nodes) in the tree.
    pub fn tree_nodes(&self) -> usize {
        self.beliefs.len() + self.action_nodes.len()
    }

    /// Runs one search from the root and returns the action of highest estimated value.
    pub fn search(&mut self) -> Result<(M::Action, SearchInfo)> {
        let clock = self.config.budget.start();
        let reused = self.beliefs[0].visits as u64;
        self.max_depth_seen = 0;
        let n_root = self.root_particles.len();
        let mut done = 0u64;
        while !clock.exhausted(done) {
            // after a step the stream changes, so searches of consecutive steps are independent
            let i = self.rng.random_range(0..n_root);
            let s = self.root_particles[i].clone();
            self.simulate(s, 0, 0);
            done += 1;
        }
        let first = self.beliefs[0].first_action;
        let best = (first != NONE)
            .then(|| {
                (0..self.actions.len())
                    .map(|i| (i, self.action_nodes[first as usize + i]))
                    .filter(|(_, n)| n.visits > 0)
                    .max_by(|a, b| {
                        a.1.value
                            .total_cmp(&b.1.value)
                            .then(a.1.visits.cmp(&b.1.visits))
                            .then(b.0.cmp(&a.0))
                    })
            })
            .flatten();
        let Some((best, node)) = best else {
            return Err(SolverError::invalid(
                "root belief",
                "every particle is terminal: there is nothing to plan",
            ));
        };
        Ok((
            self.actions[best].clone(),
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

    /// The estimated value and visit count of each root action, in the model's action order
    /// (`None` for actions not tried or before any search).
    pub fn root_values(&self) -> Vec<Option<(f64, u64)>> {
        let first = self.beliefs[0].first_action;
        (0..self.actions.len())
            .map(|i| {
                if first == NONE {
                    return None;
                }
                let n = self.action_nodes[first as usize + i];
                (n.visits > 0).then_some((n.value, n.visits as u64))
            })
            .collect()
    }

    fn expand(&mut self, h: u32) {
        let first = self.action_nodes.len() as u32;
        self.action_nodes
            .extend((0..self.actions.len()).map(|_| ActionNode {
                visits: 0,
                value: 0.0,
                first_child: NONE,
            }));
        self.beliefs[h as usize].first_action = first;
    }

    /// The rollout estimate of a new node at `depth` (the caller has checked that `s` is not
    /// terminal).
    fn rollout(&mut self, s: M::State, depth: usize) -> f64 {
        let steps = self.config.max_depth.saturating_sub(depth);
        super::rollout(self.model, &mut self.rollout, s, steps, &mut self.rng)
    }

    fn child_for(&mut self, a: u32, o: M::Observation) -> u32 {
        let head = self.action_nodes[a as usize].first_child;
        let mut c = head;
        while c != NONE {
            let node = &self.beliefs[c as usize];
            if node.observation.as_ref() == Some(&o) {
                return c;
            }
            c = node.next;
        }
        let child = self.beliefs.len() as u32;
        self.beliefs.push(Node::new(Some(o), head));
        self.action_nodes[a as usize].first_child = child;
        child
    }

    /// The child of root action `ai` reached by `o`, if the tree has it.
    fn root_child(&self, ai: usize, o: &M::Observation) -> u32 {
        let first = self.beliefs[0].first_action;
        if first == NONE {
            return NONE;
        }
        let mut c = self.action_nodes[first as usize + ai].first_child;
        while c != NONE {
            let node = &self.beliefs[c as usize];
            if node.observation.as_ref() == Some(o) {
                return c;
            }
            c = node.next;
        }
        NONE
    }

    fn simulate(&mut self, s: M::State, h: u32, depth: usize) -> f64 {
        if depth >= self.config.max_depth || self.model.is_terminal(&s) {
            return 0.0;
        }
        self.max_depth_seen = self.max_depth_seen.max(depth);
        if self.beliefs[h as usize].first_action == NONE {
            // a node's first visit is a rollout; its action nodes are made on the second visit,
            // so the many leaves visited once cost one small node each
            let visits = self.beliefs[h as usize].visits;
            if visits == 0 && h != 0 {
                self.beliefs[h as usize].visits = 1;
                return self.rollout(s, depth);
            }
            self.expand(h);
        }
        let node = &self.beliefs[h as usize];
        let first = node.first_action as usize;
        let c_sqrt_ln = self.config.exploration * self.ucb.ln(node.visits).sqrt();
        let mut best = 0;
        let mut best_score = f64::NEG_INFINITY;
        for (i, a) in self.action_nodes[first..first + self.actions.len()]
            .iter()
            .enumerate()
        {
            let score = self.ucb.score(a.value, a.visits, c_sqrt_ln);
            if score > best_score {
                best_score = score;
                best = i;
            }
        }
        let a_node = (first + best) as u32;
        let step = self.model.step(&s, &self.actions[best], &mut self.rng);
        let total = if step.terminal {
            step.reward
        } else {
            let child = self.child_for(a_node, step.observation);
            if depth == 0 {
                self.child_particles
                    .entry(child)
                    .or_default()
                    .push(step.next_state.clone());
            }
            step.reward + self.model.discount() * self.simulate(step.next_state, child, depth + 1)
        };
        self.beliefs[h as usize].visits += 1;
        let an = &mut self.action_nodes[a_node as usize];
        an.visits += 1;
        an.value += (total - an.value) / an.visits as f64;
        total
    }

    /// Moves the root to the child reached by the actual `action` and `observation`, keeping its
    /// subtree, and tops its particles up to `min_particles` by rejection sampling from the old
    /// root. Fails with [`PomdpError::ParticleDepletion`] when no particle explains the
    /// observation.
    pub fn update(&mut self, action: &M::Action, observation: &M::Observation) -> Result<()> {
        self.steps += 1;
        let ai = self
            .actions
            .iter()
            .position(|a| a == action)
            .ok_or_else(|| {
                SolverError::invalid(
                    "action",
                    format!("{action:?} is not one of the model's actions"),
                )
            })?;
        let child = self.root_child(ai, observation);
        let old_particles = std::mem::take(&mut self.root_particles);
        let mut particles = if child == NONE {
            Vec::new()
        } else {
            self.child_particles.remove(&child).unwrap_or_default()
        };
        self.child_particles.clear();
        let want = self.config.min_particles.max(1);
        let mut rng = rng_for(self.config.seed, 2 + self.steps);
        let mut tries = 0;
        while particles.len() < want && tries < self.config.reinvigoration_tries {
            tries += 1;
            let s = &old_particles[rng.random_range(0..old_particles.len())];
            let step = self.model.step(s, action, &mut rng);
            if step.observation == *observation {
                particles.push(step.next_state);
            }
        }
        if particles.is_empty() {
            return Err(PomdpError::ParticleDepletion {
                action: format!("{action:?}"),
                observation: format!("{observation:?}"),
                tries,
            }
            .into());
        }
        self.root_particles = particles;
        if child == NONE {
            self.beliefs = vec![Node::new(None, NONE)];
            self.action_nodes.clear();
        } else {
            self.compact(child);
        }
        self.rng = rng_for(self.config.seed, 1 + (self.steps << 20));
        Ok(())
    }

    /// Starts a new tree whose root holds `particles` (an unweighted sample of the belief).
    pub fn reset(&mut self, particles: Vec<M::State>) -> Result<()> {
        if particles.is_empty() {
            return Err(SolverError::invalid("root belief", "no particles"));
        }
        self.steps += 1;
        self.root_particles = particles;
        self.child_particles.clear();
        self.beliefs = vec![Node::new(None, NONE)];
        self.action_nodes.clear();
        self.rng = rng_for(self.config.seed, 1 + (self.steps << 20));
        Ok(())
    }

    /// Rebuilds the arenas with only the subtree below `root`, which becomes node 0.
    fn compact(&mut self, root: u32) {
        let n_actions = self.actions.len();
        let mut beliefs = Vec::new();
        let mut actions: Vec<ActionNode> = Vec::new();
        let mut queue = std::collections::VecDeque::new();
        let old_root = &self.beliefs[root as usize];
        beliefs.push(Node {
            visits: old_root.visits,
            ..Node::new(None, NONE)
        });
        queue.push_back((root, 0u32));
        while let Some((old, new)) = queue.pop_front() {
            let first = self.beliefs[old as usize].first_action;
            if first == NONE {
                continue;
            }
            let new_first = actions.len() as u32;
            beliefs[new as usize].first_action = new_first;
            for i in 0..n_actions {
                let a = self.action_nodes[first as usize + i];
                actions.push(ActionNode {
                    first_child: NONE,
                    ..a
                });
                let mut c = a.first_child;
                while c != NONE {
                    let node = &mut self.beliefs[c as usize];
                    let slot = new_first as usize + i;
                    let new_child = beliefs.len() as u32;
                    beliefs.push(Node {
                        visits: node.visits,
                        ..Node::new(node.observation.take(), actions[slot].first_child)
                    });
                    actions[slot].first_child = new_child;
                    queue.push_back((c, new_child));
                    c = node.next;
                }
            }
        }
        self.beliefs = beliefs;
        self.action_nodes = actions;
    }
}

/// POMCP as an agent for [`barkeep_pomdp::sim::evaluate_agents`]: each action is a search, each
/// observation moves the root. (Its draws come from its own seeded generator, not the
/// simulation's.)
impl<M, R> barkeep_pomdp::sim::Agent<M::Action, M::Observation> for Pomcp<'_, M, R>
where
    M: Generative + DiscreteActions,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    R: RolloutPolicy<M::State, M::Action>,
{
    type Error = SolverError;

    fn act(&mut self, _rng: &mut barkeep_pomdp::rng::SimRng) -> Result<M::Action> {
        Ok(self.search()?.0)
    }

    fn observe(
        &mut self,
        action: &M::Action,
        observation: &M::Observation,
        _rng: &mut barkeep_pomdp::rng::SimRng,
    ) -> Result<()> {
        self.update(action, observation)
    }
}

/// POMCP from a weighted particle belief: `config.initial_particles` draws from it, by weight, in
/// a new tree.
impl<M, R> super::SearchFrom<ParticleBelief<M::State>> for Pomcp<'_, M, R>
where
    M: Generative + DiscreteActions,
    M::Action: PartialEq + Debug,
    M::Observation: PartialEq + Debug,
    R: RolloutPolicy<M::State, M::Action>,
{
    type Action = M::Action;

    fn search_from(
        &mut self,
        belief: &ParticleBelief<M::State>,
    ) -> Result<(M::Action, SearchInfo)> {
        let n = belief.particles.len();
        if n == 0 || belief.weights.len() != n {
            return Err(SolverError::invalid(
                "root belief",
                format!("{n} particles with {} weights", belief.weights.len()),
            ));
        }
        let total: f64 = belief.weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(SolverError::invalid(
                "root belief",
                "its weights do not sum to a positive number",
            ));
        }
        let mut rng = rng_for(self.config.seed, 3 + (self.steps << 20));
        let draws = (0..self.config.initial_particles.max(1))
            .map(|_| {
                belief.particles[super::draw_weighted(&belief.weights, total, &mut rng)].clone()
            })
            .collect();
        self.reset(draws)?;
        self.search()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::online::UniformRollout;
    use barkeep_pomdp::gen::Builtin;
    use barkeep_pomdp::ExplicitPomdp;

    fn planner(
        tiger: &barkeep_pomdp::TabularPomdp,
        sims: u64,
        seed: u64,
    ) -> Pomcp<'_, barkeep_pomdp::TabularPomdp, UniformRollout<usize>> {
        let config = PomcpConfig {
            budget: Budget::Simulations(sims),
            // random rollouts of 20 steps return hundreds below zero: the exploration constant
            // must match that range, not Tiger's one-step rewards
            exploration: 300.0,
            seed,
            ..Default::default()
        };
        Pomcp::new(tiger, config, UniformRollout::new(tiger.actions()).unwrap()).unwrap()
    }

    #[test]
    fn time_budgets_stop_the_search() {
        let tiger = Builtin::Tiger.build().unwrap();
        for budget in [
            Budget::CpuTime(std::time::Duration::from_millis(20)),
            Budget::Time(std::time::Duration::from_millis(20)),
        ] {
            let config = PomcpConfig {
                budget,
                exploration: 300.0,
                ..Default::default()
            };
            let mut p = Pomcp::new(
                &tiger,
                config,
                UniformRollout::new(tiger.actions()).unwrap(),
            )
            .unwrap();
            let (_, info) = p.search().unwrap();
            // it ran, and it stopped: within the budget plus the 32 simulations between reads
            assert!(info.simulations >= 32, "{budget:?}: {info:?}");
            assert!(info.wall_s >= 0.02, "{budget:?}: {info:?}");
            assert!(info.wall_s < 5.0, "{budget:?}: {info:?}");
        }
        let zero = PomcpConfig {
            budget: Budget::CpuTime(std::time::Duration::ZERO),
            ..Default::default()
        };
        assert!(Pomcp::new(&tiger, zero, UniformRollout::new(tiger.actions()).unwrap()).is_err());
    }

    #[test]
    fn tiger_listens_first_and_opens_the_safe_door_after_agreeing_growls() {
        let tiger = Builtin::Tiger.build().unwrap();
        let name = |a: usize| tiger.action_name(a).unwrap();
        let obs = |n: &str| {
            (0..2)
                .find(|&o| tiger.observation_name(o).unwrap() == n)
                .unwrap()
        };
        let listen = (0..3).find(|&a| name(a) == "listen").unwrap();
        let mut p = planner(&tiger, 50_000, 3);
        let (a, _) = p.search().unwrap();
        assert_eq!(name(a), "listen");
        p.update(&listen, &obs("obs-left")).unwrap();
        let (a, info) = p.search().unwrap();
        assert_eq!(
            name(a),
            "listen",
            "one growl is not enough at 85 % accuracy"
        );
        assert!(info.reused_visits > 0, "the subtree was kept");
        // more agreeing growls: it opens the other door, never the tiger's
        let mut opened = None;
        for heard in 2..=6 {
            p.update(&listen, &obs("obs-left")).unwrap();
            let (a, _) = p.search().unwrap();
            if name(a) != "listen" {
                opened = Some((name(a), heard));
                break;
            }
        }
        let (door, heard) = opened.expect("it opens a door within six agreeing growls");
        assert_eq!(door, "open-right", "after {heard} growls on the left");
    }

    #[test]
    fn same_seed_same_search_and_values_track_the_optimum() {
        let tiger = Builtin::Tiger.build().unwrap();
        let (a1, i1) = planner(&tiger, 20_000, 9).search().unwrap();
        let (a2, i2) = planner(&tiger, 20_000, 9).search().unwrap();
        assert_eq!((a1, i1.value, i1.tree_nodes), (a2, i2.value, i2.tree_nodes));
        // random rollouts make POMCP's estimate pessimistic, never above the optimum 19.37
        assert!(i1.value < 19.4, "value {}", i1.value);
        assert!(i1.tree_nodes > 1000 && i1.max_depth >= 5, "{i1:?}");
    }

    #[test]
    fn evaluated_as_agents_it_beats_listening_forever_at_any_thread_count() {
        use barkeep_pomdp::sim::{evaluate_agents, EvalConfig};
        let tiger = Builtin::Tiger.build().unwrap();
        let cfg = EvalConfig {
            episodes: 24,
            max_steps: 30,
            seed: 5,
        };
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    evaluate_agents(
                        &tiger,
                        |i| Ok(planner(&tiger, 3_000, barkeep_pomdp::rng::mix64(i as u64))),
                        &cfg,
                        &|| {},
                    )
                    .unwrap()
                })
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one, two);
        // listening forever earns -1 a step, -18.6 over 30 discounted steps (a random door: -45)
        assert!(one.ci95[0] > -18.6, "{one:?}");
    }

    #[test]
    fn mdp_rollouts_open_the_door_the_sampled_state_says_is_safe() {
        use crate::online::MdpRollout;
        let tiger = Builtin::Tiger.build().unwrap();
        let r = MdpRollout::for_model(&tiger).unwrap();
        let state = |n: &str| (0..2).find(|&s| tiger.state_name(s).unwrap() == n).unwrap();
        let name = |a: usize| tiger.action_name(a).unwrap();
        assert_eq!(name(r.best(state("tiger-left"))), "open-right");
        assert_eq!(name(r.best(state("tiger-right"))), "open-left");
        // and POMCP with them still listens first: the tree, not the rollout, decides
        let config = PomcpConfig {
            budget: Budget::Simulations(20_000),
            exploration: 110.0,
            ..Default::default()
        };
        let (a, _) = Pomcp::new(&tiger, config, r).unwrap().search().unwrap();
        assert_eq!(name(a), "listen");
    }

    #[test]
    fn a_terminal_root_is_an_error_not_a_panic() {
        let text = "discount: 0.95\nvalues: reward\nstates: 1\nactions: 1\nobservations: 1\n\
                    start: uniform\nT: * identity\nO: * uniform\nR: * : * : * : * 0\n";
        let m = barkeep_pomdp::format::read_pomdp(text.as_bytes(), "t").unwrap();
        let mut p = planner(&m, 10, 0);
        assert!(p.search().unwrap_err().to_string().contains("terminal"));
    }

    #[test]
    fn impossible_observation_is_a_typed_error() {
        // a model where listening always hears "left": observing "right" cannot be explained
        let text = "discount: 0.95\nvalues: reward\nstates: l r\nactions: listen open\n\
                    observations: left right\nstart: uniform\nT: listen identity\nT: open uniform\n\
                    O: listen : * : left 1.0\nO: open uniform\nR: open : l : * : * -100\n\
                    R: open : r : * : * 10\nR: listen : * : * : * -1\n";
        let tiger = barkeep_pomdp::format::read_pomdp(text.as_bytes(), "t").unwrap();
        let mut p = planner(&tiger, 100, 1);
        p.search().unwrap();
        let listen = (0..3)
            .find(|&a| tiger.action_name(a).unwrap() == "listen")
            .unwrap();
        let right = 1;
        let err = p.update(&listen, &right).unwrap_err();
        assert!(err.to_string().contains("particle"), "{err}");
    }
}
