//! Online planners on tabular models, as one would call them from a toolkit: [`OnlineConfig`]
//! names the planner, its leaf estimate and budget, [`evaluate_online`] runs it over episodes
//! (returns with their CI, and the search rate), and [`OnlineSearch`] is the one signature every
//! planner here answers to — `search(rng)` for the next action, `observe(a, o, rng)` after it.
//!
//! ```
//! use barkeep_pomdp::gen::Builtin;
//! use barkeep_pomdp::sim::EvalConfig;
//! use barkeep_pomdp_solvers::online::evaluate::{evaluate_online, OnlineConfig, PlannerName};
//! use barkeep_pomdp_solvers::online::Budget;
//!
//! let tiger = Builtin::Tiger.build().unwrap();
//! let online = OnlineConfig {
//!     planner: PlannerName::Pomcp,
//!     budget: Budget::Simulations(500),
//!     ..OnlineConfig::for_model(&tiger)
//! };
//! let cfg = EvalConfig { episodes: 20, max_steps: 30, seed: 1 };
//! let run = evaluate_online(&tiger, &online, &cfg, &|| {}).unwrap();
//! assert_eq!(run.result.episodes, 20);
//! assert!(run.simulations_per_s > 0.0);
//! ```

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use barkeep_pomdp::belief::{ExactUpdater, ParticleFilter};
use barkeep_pomdp::gen::{LaserTag, LaserTagUpdater};
use barkeep_pomdp::rng::{mix64, SimRng};
use barkeep_pomdp::sim::{evaluate_agents, Agent, EvalConfig, EvalResult, TrackedBelief};
use barkeep_pomdp::{DiscreteActions, PomdpError, TabularPomdp};
use serde::Serialize;

use super::despot::{Despot, DespotConfig, PolicyLower, TabularBounds};
use super::pft::{BeliefPolicy, BeliefPolicyRollout, Pft, PftAgent, PftConfig};
use super::pomcp::{Pomcp, PomcpConfig};
use super::pomcpow::{ActionsInOrder, Pomcpow, PomcpowAgent, PomcpowConfig};
use super::SearchFrom;
use super::{Budget, MdpRollout, RolloutPolicy, SearchInfo, StateValueLeaf, UniformRollout};
use crate::error::{Result, SolverError};

/// The online planners for tabular models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlannerName {
    /// POMCP (Silver & Veness 2010): a UCB1 tree search from the particles it collects.
    Pomcp,
    /// POMCPOW (Sunberg & Kochenderfer 2018): progressive widening over actions and
    /// observations, weighted particle beliefs in its nodes, a particle filter at the root.
    Pomcpow,
    /// PFT-DPW (Sunberg & Kochenderfer 2018): the exact belief in every node, leaves valued by
    /// running the leaf policy on the belief.
    Pft,
    /// DESPOT (Ye, Somani, Hsu & Lee, JAIR 2017): anytime search on sampled scenarios from the
    /// exact belief, blind-policy lower and MDP upper bounds from the model.
    Despot,
}

impl PlannerName {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PlannerName::Pomcp => "pomcp",
            PlannerName::Pomcpow => "pomcpow",
            PlannerName::Pft => "pft",
            PlannerName::Despot => "despot",
        }
    }

    /// Parses a name.
    pub fn from_name(name: &str) -> Result<Self> {
        [
            PlannerName::Pomcp,
            PlannerName::Pomcpow,
            PlannerName::Pft,
            PlannerName::Despot,
        ]
        .into_iter()
        .find(|p| p.name() == name)
        .ok_or_else(|| {
            SolverError::invalid(
                "planner",
                format!("`{name}`: expected pomcp, pomcpow, pft or despot"),
            )
        })
    }
}

/// How a new node is valued.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LeafName {
    /// The underlying MDP's best action (QMDP's vectors): for the sampled state (POMCP,
    /// POMCPOW), or for the belief (PFT).
    Mdp,
    /// Uniformly random actions.
    Uniform,
    /// No rollout: a new node is worth its sampled state's MDP value (POMCP, POMCPOW).
    MdpValue,
    /// No rollout: a new node is worth its sampled state's best blind-policy value (POMCP,
    /// POMCPOW).
    BlindValue,
}

impl LeafName {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LeafName::Mdp => "mdp",
            LeafName::Uniform => "uniform",
            LeafName::MdpValue => "mdp-value",
            LeafName::BlindValue => "blind-value",
        }
    }

    /// Parses a name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "mdp" => Ok(LeafName::Mdp),
            "uniform" => Ok(LeafName::Uniform),
            "mdp-value" => Ok(LeafName::MdpValue),
            "blind-value" => Ok(LeafName::BlindValue),
            _ => Err(SolverError::invalid(
                "rollout",
                format!("`{name}`: expected mdp, uniform, mdp-value or blind-value"),
            )),
        }
    }
}

/// An online planner's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineConfig {
    /// Which planner.
    pub planner: PlannerName,
    /// How new nodes are valued.
    pub rollout: LeafName,
    /// Search depth, rollouts included.
    pub depth: usize,
    /// UCB1's exploration constant.
    pub exploration: f64,
    /// Simulations or CPU time per decision.
    pub budget: Budget,
    /// Particles of the initial belief (POMCP's first root, POMCPOW's filter; PFT's and DESPOT's
    /// beliefs are exact).
    pub particles: usize,
    /// DESPOT's scenarios `K`.
    pub scenarios: usize,
    /// DESPOT's regularisation `λ`.
    pub lambda: f64,
    /// DESPOT: the full lower bound only at nodes a trial reaches ([`DespotConfig::lazy_lower`]).
    pub lazy_lower: bool,
    /// DESPOT: a supplied policy as another default policy ([`TabularBounds::with_policy`]);
    /// `None` (the default): the model's bounds alone.
    pub default_policy: Option<Arc<PolicyLower>>,
    /// The planners' seed (episode `i`'s planner is seeded from it and `i`).
    pub seed: u64,
}

impl OnlineConfig {
    /// POMCP with MDP rollouts, depth 20, 10 000 simulations, 1000 particles, seed 0, and the
    /// model's reward range as the exploration constant.
    pub fn for_model(m: &TabularPomdp) -> Self {
        let (lo, hi) = m.reward_range();
        OnlineConfig {
            planner: PlannerName::Pomcp,
            rollout: LeafName::Mdp,
            depth: 20,
            exploration: hi - lo,
            budget: Budget::Simulations(10_000),
            particles: 1000,
            scenarios: 500,
            lambda: 0.0,
            lazy_lower: false,
            default_policy: None,
            seed: 0,
        }
    }
}

impl OnlineConfig {
    /// DESPOT's settings from these, seeded with `seed`.
    fn despot(&self, seed: u64) -> DespotConfig {
        DespotConfig {
            scenarios: self.scenarios,
            max_depth: self.depth,
            lambda: self.lambda,
            budget: self.budget,
            seed,
            lazy_lower: self.lazy_lower,
            ..Default::default()
        }
    }
}

/// One signature for every online planner on a tabular model: the next action from the belief
/// the planner holds, and the update after acting.
pub trait OnlineSearch {
    /// Searches from the current belief: the action and the search's diagnostics.
    fn search(&mut self, rng: &mut SimRng) -> Result<(usize, SearchInfo)>;
    /// Moves the belief (and the tree) on by the action taken and the observation received.
    fn observe(&mut self, a: usize, o: usize, rng: &mut SimRng) -> Result<()>;
}

impl<R: RolloutPolicy<usize, usize>> OnlineSearch for Pomcp<'_, TabularPomdp, R> {
    fn search(&mut self, _rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        Pomcp::search(self)
    }
    fn observe(&mut self, a: usize, o: usize, _: &mut SimRng) -> Result<()> {
        self.update(&a, &o)
    }
}

/// POMCP on a tabular model whose particles cannot run out: beside the tree it keeps the exact
/// belief, and when rejection sampling finds no particle consistent with an observation (on
/// RockSample, a rock's check read against every particle's value of it), the root is rebuilt
/// from `particles` states drawn from the exact belief instead of the episode failing. While
/// the particles last, it plans exactly as POMCP does.
pub struct ReinvigoratedPomcp<'m, R> {
    pomcp: Pomcp<'m, TabularPomdp, R>,
    belief: TrackedBelief<ExactUpdater<'m>>,
    particles: usize,
    /// Roots rebuilt from the exact belief so far.
    pub rebuilds: usize,
}

impl<'m, R: RolloutPolicy<usize, usize>> ReinvigoratedPomcp<'m, R> {
    /// Wraps `pomcp`, planning on `m`, rebuilding with `particles` states when needed.
    pub fn new(m: &'m TabularPomdp, pomcp: Pomcp<'m, TabularPomdp, R>, particles: usize) -> Self {
        ReinvigoratedPomcp {
            pomcp,
            belief: TrackedBelief::new(ExactUpdater::new(m)),
            particles: particles.max(1),
            rebuilds: 0,
        }
    }
}

impl<R: RolloutPolicy<usize, usize>> OnlineSearch for ReinvigoratedPomcp<'_, R> {
    fn search(&mut self, _rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        self.pomcp.search()
    }
    fn observe(&mut self, a: usize, o: usize, rng: &mut SimRng) -> Result<()> {
        self.belief.update(&a, &o, rng)?;
        match self.pomcp.update(&a, &o) {
            Err(SolverError::Pomdp(PomdpError::ParticleDepletion { .. })) => {
                let b = self.belief.current(rng)?;
                let total: f64 = b.iter().sum();
                let states = (0..self.particles)
                    .map(|_| super::draw_weighted(b, total, rng))
                    .collect();
                self.rebuilds += 1;
                self.pomcp.reset(states)
            }
            other => other,
        }
    }
}

impl<R: RolloutPolicy<usize, usize>> OnlineSearch
    for PomcpowAgent<'_, TabularPomdp, ActionsInOrder<usize>, R, ParticleFilter<'_, TabularPomdp>>
{
    fn search(&mut self, rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        PomcpowAgent::search(self, rng)
    }
    fn observe(&mut self, a: usize, o: usize, rng: &mut SimRng) -> Result<()> {
        Agent::observe(self, &a, &o, rng)
    }
}

/// PFT-DPW on a tabular model with exact beliefs, leaves valued by `P` on the belief.
pub type TabularPft<'m, P> = PftAgent<
    'm,
    TabularPomdp,
    ExactUpdater<'m>,
    ActionsInOrder<usize>,
    BeliefPolicyRollout<'m, TabularPomdp, ExactUpdater<'m>, P>,
>;

impl<P: BeliefPolicy<Vec<f64>, usize>> OnlineSearch for TabularPft<'_, P> {
    fn search(&mut self, rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        PftAgent::search(self, rng)
    }
    fn observe(&mut self, a: usize, o: usize, rng: &mut SimRng) -> Result<()> {
        Agent::observe(self, &a, &o, rng)
    }
}

/// DESPOT on a tabular model, following the exact belief.
pub struct DespotAgent<'m> {
    planner: Despot<'m, TabularPomdp, TabularBounds<'m>>,
    belief: TrackedBelief<ExactUpdater<'m>>,
}

impl OnlineSearch for DespotAgent<'_> {
    fn search(&mut self, rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        let b = self.belief.current(rng)?;
        self.planner.search_from(b)
    }
    fn observe(&mut self, a: usize, o: usize, rng: &mut SimRng) -> Result<()> {
        Ok(self.belief.update(&a, &o, rng)?)
    }
}

/// The steps DESPOT simulates its QMDP default policy for at a new node (`rollout: mdp`), before
/// the blind bound takes over.
pub const DESPOT_ROLLOUT_STEPS: usize = 30;

/// DESPOT's bounds for `rollout`: `mdp` adds the simulated QMDP default policy to the blind one.
pub fn despot_bounds(m: &TabularPomdp, rollout: LeafName) -> Result<TabularBounds<'_>> {
    let b = TabularBounds::for_model(m)?;
    Ok(match rollout {
        LeafName::Mdp => b.with_rollout(DESPOT_ROLLOUT_STEPS),
        LeafName::Uniform => b,
        LeafName::MdpValue | LeafName::BlindValue => {
            return Err(SolverError::invalid(
                "rollout",
                format!(
                    "{}: DESPOT's leaves are its own bounds; its --rollout is mdp (the simulated QMDP default policy with the blind one) or uniform (the blind one alone)",
                    rollout.name()
                ),
            ))
        }
    })
}

/// DESPOT's bounds for `o`: the model's ([`despot_bounds`]) and `o`'s default policy, if any
/// (refused when it is for another number of states).
fn despot_bounds_of<'m>(m: &'m TabularPomdp, o: &OnlineConfig) -> Result<TabularBounds<'m>> {
    let b = despot_bounds(m, o.rollout)?;
    match &o.default_policy {
        Some(p) => b.with_policy(p.clone()),
        None => Ok(b),
    }
}

/// DESPOT as `o` configures it (its bounds, its default policy, `o.seed`), as a decision at an
/// exact belief for [`super::belief_graph::evaluate_on_beliefs`]; refused for another planner.
pub fn despot_decision<'m>(
    m: &'m TabularPomdp,
    o: &OnlineConfig,
) -> Result<super::belief_graph::DespotDecision<'m>> {
    if o.planner != PlannerName::Despot {
        return Err(SolverError::invalid(
            "planner",
            format!(
                "{}: only DESPOT decides from the exact belief alone, afresh at every step",
                o.planner.name()
            ),
        ));
    }
    let config = o.despot(o.seed);
    let bounds = despot_bounds_of(m, o)?;
    // the settings checked once here, not at the first draw
    Despot::new(m, bounds.clone(), config.clone())?;
    Ok(super::belief_graph::DespotDecision::new(m, bounds, config))
}

/// A boxed planner of any kind.
pub type BoxedSearch<'m> = Box<dyn OnlineSearch + Send + 'm>;

/// The planner of `o` for one episode, seeded with `seed`.
pub fn make_planner<'m>(
    m: &'m TabularPomdp,
    o: &OnlineConfig,
    seed: u64,
) -> Result<BoxedSearch<'m>> {
    make_with(m, o, seed, None)
}

/// [`make_planner`], with DESPOT's bounds computed already (shared by many episodes).
fn make_with<'m>(
    m: &'m TabularPomdp,
    o: &OnlineConfig,
    seed: u64,
    despot: Option<&TabularBounds<'m>>,
) -> Result<BoxedSearch<'m>> {
    let uniform = || UniformRollout::new(m.actions());
    // the MDP's vectors need a discount below 1; the caller may offer the uniform rollout
    let mdp_failed = |e: String| SolverError::invalid("rollout mdp", e);
    if o.planner == PlannerName::Despot {
        let config = o.despot(seed);
        return Ok(Box::new(DespotAgent {
            planner: Despot::new(
                m,
                match despot {
                    Some(b) => b.clone(),
                    None => despot_bounds_of(m, o)?,
                },
                config,
            )?,
            belief: TrackedBelief::new(ExactUpdater::new(m)),
        }));
    }
    Ok(match (o.planner, o.rollout) {
        (PlannerName::Pft, LeafName::Uniform) => Box::new(pft(m, o, uniform()?, seed)?),
        (PlannerName::Pft, LeafName::Mdp) => {
            let q = barkeep_pomdp::bounds::qmdp_upper_bound(m, &Default::default())
                .map_err(|e| mdp_failed(e.to_string()))?;
            Box::new(pft(m, o, q.policy, seed)?)
        }
        (PlannerName::Pft, leaf) => {
            return Err(SolverError::invalid(
                "rollout",
                format!(
                "{}: PFT values its leaves by running a policy on the belief; use mdp or uniform",
                leaf.name()
            ),
            ))
        }
        (p, LeafName::Uniform) => state_rollout(m, p, o, uniform()?, seed)?,
        (p, LeafName::MdpValue) => {
            let r = StateValueLeaf::mdp(m).map_err(|e| mdp_failed(e.to_string()))?;
            state_rollout(m, p, o, r, seed)?
        }
        (p, LeafName::BlindValue) => {
            let r = StateValueLeaf::blind(m).map_err(|e| mdp_failed(e.to_string()))?;
            state_rollout(m, p, o, r, seed)?
        }
        (p, LeafName::Mdp) => {
            let r = MdpRollout::for_model(m).map_err(|e| mdp_failed(e.to_string()))?;
            state_rollout(m, p, o, r, seed)?
        }
    })
}

fn pft<'m, P: BeliefPolicy<Vec<f64>, usize> + Clone>(
    m: &'m TabularPomdp,
    o: &OnlineConfig,
    policy: P,
    seed: u64,
) -> Result<TabularPft<'m, P>> {
    let config = PftConfig {
        max_depth: o.depth,
        exploration: o.exploration,
        budget: o.budget,
        seed,
        ..Default::default()
    };
    let leaf = BeliefPolicyRollout::new(m, ExactUpdater::new(m), policy);
    let proposal = ActionsInOrder::new(m.actions())?;
    let planner = Pft::new(m, ExactUpdater::new(m), config, proposal, leaf)?;
    Ok(PftAgent::new(planner))
}

fn state_rollout<'m, R: RolloutPolicy<usize, usize> + Send + 'm>(
    m: &'m TabularPomdp,
    planner: PlannerName,
    o: &OnlineConfig,
    rollout: R,
    seed: u64,
) -> Result<BoxedSearch<'m>> {
    Ok(if planner == PlannerName::Pomcp {
        let config = PomcpConfig {
            max_depth: o.depth,
            exploration: o.exploration,
            budget: o.budget,
            initial_particles: o.particles,
            seed,
            ..Default::default()
        };
        Box::new(ReinvigoratedPomcp::new(
            m,
            Pomcp::new(m, config, rollout)?,
            o.particles,
        ))
    } else {
        let config = PomcpowConfig {
            max_depth: o.depth,
            exploration: o.exploration,
            budget: o.budget,
            seed,
            ..Default::default()
        };
        let proposal = ActionsInOrder::new(m.actions())?;
        let planner = Pomcpow::new(m, config, proposal, rollout)?;
        Box::new(PomcpowAgent::new(
            planner,
            ParticleFilter::new(m, o.particles)?,
        ))
    })
}

/// What [`Counted`] wraps: a search for the next action, with its diagnostics, and the update
/// after acting.
trait CountedSearch<A, O> {
    fn search(&mut self, rng: &mut SimRng) -> Result<(A, SearchInfo)>;
    fn observe(&mut self, a: &A, o: &O, rng: &mut SimRng) -> Result<()>;
}

impl CountedSearch<usize, usize> for BoxedSearch<'_> {
    fn search(&mut self, rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        OnlineSearch::search(&mut **self, rng)
    }
    fn observe(&mut self, a: &usize, o: &usize, rng: &mut SimRng) -> Result<()> {
        OnlineSearch::observe(&mut **self, *a, *o, rng)
    }
}

/// A planner counting the simulations and the time its searches took.
struct Counted<'c, P> {
    planner: P,
    simulations: &'c AtomicU64,
    search_us: &'c AtomicU64,
}

impl<A, O, P: CountedSearch<A, O>> Agent<A, O> for Counted<'_, P> {
    type Error = SolverError;

    fn act(&mut self, rng: &mut SimRng) -> Result<A> {
        let (action, info) = self.planner.search(rng)?;
        self.simulations
            .fetch_add(info.simulations, Ordering::Relaxed);
        self.search_us
            .fetch_add((info.wall_s * 1e6) as u64, Ordering::Relaxed);
        Ok(action)
    }

    fn observe(&mut self, a: &A, o: &O, rng: &mut SimRng) -> Result<()> {
        self.planner.observe(a, o, rng)
    }
}

/// Runs the planners `make(i)` gives episode `i` over `cfg`'s episodes, counting their searches.
fn run_counted<M, P, F>(
    m: &M,
    make: F,
    cfg: &EvalConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<OnlineRun>
where
    M: barkeep_pomdp::Generative + Sync,
    P: CountedSearch<M::Action, M::Observation>,
    F: Fn(usize) -> Result<P> + Sync,
{
    let (simulations, search_us) = (AtomicU64::new(0), AtomicU64::new(0));
    let start = Instant::now();
    let result = evaluate_agents(
        m,
        |i| {
            Ok(Counted {
                planner: make(i)?,
                simulations: &simulations,
                search_us: &search_us,
            })
        },
        cfg,
        progress,
    )?;
    let search_s = search_us.load(Ordering::Relaxed) as f64 / 1e6;
    let sims = simulations.load(Ordering::Relaxed) as f64;
    Ok(OnlineRun {
        result,
        simulations_per_s: if search_s > 0.0 { sims / search_s } else { 0.0 },
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// What [`evaluate_online`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnlineRun {
    /// The returns.
    #[serde(flatten)]
    pub result: EvalResult,
    /// Simulations per second of search, per search thread.
    pub simulations_per_s: f64,
    /// Wall seconds of the whole evaluation.
    pub wall_s: f64,
}

/// Runs the planner of `o` over `cfg.episodes` episodes in parallel (episode `i`'s planner is
/// seeded from `o.seed` and `i`, so the returns are the same at any thread count when the
/// budget is a count of simulations); `progress` is called after each episode.
pub fn evaluate_online(
    m: &TabularPomdp,
    o: &OnlineConfig,
    cfg: &EvalConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<OnlineRun> {
    // the settings are checked once, before any episode
    // DESPOT's bounds are the model's: computed once for every episode
    let despot = match o.planner {
        PlannerName::Despot => Some(despot_bounds_of(m, o)?),
        _ => None,
    };
    make_with(m, o, o.seed, despot.as_ref())?;
    run_counted(
        m,
        |i| make_with(m, o, mix64(o.seed ^ mix64(i as u64)), despot.as_ref()),
        cfg,
        progress,
    )
}

/// DESPOT on [`LaserTag`], following its exact belief (the 4 830 states).
struct LaserTagDespot<'m> {
    planner: Despot<'m, LaserTag, TabularBounds<'m>>,
    belief: TrackedBelief<LaserTagUpdater<'m>>,
    n_states: usize,
}

impl CountedSearch<usize, u32> for LaserTagDespot<'_> {
    fn search(&mut self, rng: &mut SimRng) -> Result<(usize, SearchInfo)> {
        let b = self.belief.current(rng)?;
        self.planner.search_distribution(b, self.n_states)
    }

    fn observe(&mut self, a: &usize, o: &u32, rng: &mut SimRng) -> Result<()> {
        Ok(self.belief.update(a, o, rng)?)
    }
}

/// Runs DESPOT (the only planner of `o` offered here) on [`LaserTag`] over `cfg.episodes`
/// episodes, as [`evaluate_online`] does on a tabular model. The bounds are those of the
/// model's dynamics ([`LaserTag::dynamics`]): the MDP upper bound, and the blind policy — with
/// `rollout: mdp`, also QMDP's action at the scenarios' empirical belief simulated open-loop (the
/// dynamics have no observations), which is a policy one can execute, so its value is a lower
/// bound too. POMCP, POMCPOW and PFT are refused: a state's readings spread over the equivalent
/// of 10⁴–10⁷ equally likely ones (see [`LaserTag`]), so their trees would hold one particle per
/// observation node.
pub fn evaluate_lasertag(
    m: &LaserTag,
    o: &OnlineConfig,
    cfg: &EvalConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<OnlineRun> {
    if o.default_policy.is_some() {
        return Err(SolverError::invalid(
            "default policy",
            "LaserTag has no tabular form for a policy's vectors to be read on".to_string(),
        ));
    }
    if o.planner != PlannerName::Despot {
        return Err(SolverError::invalid(
            "planner",
            format!(
                "{}: LaserTag runs with despot only (its readings are too many for trees that branch on each observation)",
                o.planner.name()
            ),
        ));
    }
    let dynamics = m.dynamics();
    let bounds = despot_bounds(dynamics, o.rollout)?;
    // the settings are checked once, before any episode
    Despot::new(m, bounds.clone(), o.despot(o.seed))?;
    run_counted(
        m,
        |i| {
            Ok(LaserTagDespot {
                planner: Despot::new(m, bounds.clone(), o.despot(mix64(o.seed ^ mix64(i as u64))))?,
                belief: TrackedBelief::new(LaserTagUpdater::new(m)),
                n_states: dynamics.n_states(),
            })
        },
        cfg,
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::belief::ParticleBelief;
    use barkeep_pomdp::gen::Builtin;

    /// What a caller generic over the planners writes.
    fn decide<B, S: SearchFrom<B, Action = usize>>(planner: &mut S, belief: &B) -> usize {
        planner.search_from(belief).unwrap().0
    }

    #[test]
    fn every_planner_answers_the_belief_first_signature() {
        // POMCP, POMCPOW, PFT and DESPOT through one generic caller
        let m = Builtin::Tiger.build().unwrap();
        // sure the tiger is on the left (state 0): open the right door (action 2); unsure: listen
        let (sure, unsure) = (
            ParticleBelief {
                particles: vec![0usize],
                weights: vec![1.0],
            },
            ParticleBelief {
                particles: vec![0usize, 1],
                weights: vec![0.5, 0.5],
            },
        );
        let budget = Budget::Simulations(3000);
        let mut pomcp = Pomcp::new(
            &m,
            PomcpConfig {
                budget,
                exploration: 110.0,
                ..Default::default()
            },
            MdpRollout::for_model(&m).unwrap(),
        )
        .unwrap();
        assert_eq!(decide(&mut pomcp, &sure), 2);
        assert_eq!(decide(&mut pomcp, &unsure), 0);
        assert_eq!(pomcp.root_particles().len(), 1000);
        let mut pomcpow = Pomcpow::new(
            &m,
            PomcpowConfig {
                budget,
                exploration: 110.0,
                ..Default::default()
            },
            ActionsInOrder::new(m.actions()).unwrap(),
            MdpRollout::for_model(&m).unwrap(),
        )
        .unwrap();
        assert_eq!(decide(&mut pomcpow, &sure), 2);
        assert_eq!(decide(&mut pomcpow, &unsure), 0);
        let q = barkeep_pomdp::bounds::qmdp_upper_bound(&m, &Default::default()).unwrap();
        let mut pft = Pft::new(
            &m,
            ExactUpdater::new(&m),
            PftConfig {
                budget,
                exploration: 110.0,
                ..Default::default()
            },
            ActionsInOrder::new(m.actions()).unwrap(),
            BeliefPolicyRollout::new(&m, ExactUpdater::new(&m), q.policy),
        )
        .unwrap();
        assert_eq!(decide(&mut pft, &vec![1.0, 0.0]), 2);
        assert_eq!(decide(&mut pft, &vec![0.5, 0.5]), 0);
        let mut despot = Despot::new(
            &m,
            TabularBounds::for_model(&m).unwrap(),
            DespotConfig {
                budget,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(decide(&mut despot, &vec![1.0, 0.0]), 2);
        assert_eq!(decide(&mut despot, &vec![0.5, 0.5]), 0);
        assert_eq!(decide(&mut despot, &sure), 2);
        for p in [
            PlannerName::Pomcp,
            PlannerName::Pomcpow,
            PlannerName::Pft,
            PlannerName::Despot,
        ] {
            assert_eq!(PlannerName::from_name(p.name()).unwrap(), p);
        }
        // an empty belief is an error, not a panic
        let empty = ParticleBelief::<usize> {
            particles: vec![],
            weights: vec![],
        };
        assert!(pomcp.search_from(&empty).is_err());
    }

    #[test]
    fn despot_plays_lasertag_and_other_planners_are_refused() {
        let m = LaserTag::new();
        let o = OnlineConfig {
            planner: PlannerName::Despot,
            budget: Budget::Simulations(20),
            scenarios: 50,
            depth: 30,
            seed: 3,
            ..OnlineConfig::for_model(m.dynamics())
        };
        let cfg = EvalConfig {
            episodes: 3,
            max_steps: 15,
            seed: 1,
        };
        let run = evaluate_lasertag(&m, &o, &cfg, &|| {}).unwrap();
        assert_eq!(run.result.episodes, 3);
        // every step costs at least 1 and a catch pays 10: returns lie between the extremes
        assert!(run.result.mean > -10.0 * 15.0 && run.result.mean <= 10.0);
        // the same seeds, the same returns
        let again = evaluate_lasertag(&m, &o, &cfg, &|| {}).unwrap();
        assert_eq!(run.result.mean, again.result.mean);
        let pomcp = OnlineConfig {
            planner: PlannerName::Pomcp,
            ..o
        };
        assert!(evaluate_lasertag(&m, &pomcp, &cfg, &|| {}).is_err());
    }
}
