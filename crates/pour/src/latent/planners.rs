//! The planners that choose tilt angles in the latent-fill task, behind one [`Planner`] trait:
//!
//! | kind | what it knows and does |
//! |---|---|
//! | [`PlannerKind::Oracle`] | knows V0 (not the pour noise); the greedy rule on a belief with V0 exact — the floor |
//! | [`PlannerKind::Prior`] | assumes the prior mean V0, one pour per receiver, ignores the sensor — no estimation |
//! | [`PlannerKind::Paper`] | the seed paper's method: its exponential pouring functions (Definition 1) inverted at the level it believes, the level tracked from the prior mean by the sensed pours |
//! | [`PlannerKind::Greedy`] | a particle filter over the hidden state and a one-step rule: pour conservatively while unsure, the posterior median when sure |
//! | [`PlannerKind::Pomcp`] | POMCP on a discretised action set (2° grid) and binned readings |
//! | [`PlannerKind::Pomcpow`] | POMCPOW with continuous angles, the particle filter's belief at the root |
//! | [`PlannerKind::Sarsop`] | the SARSOP-class solver on the discretised [`TabularPomdp`](barkeep_pomdp::TabularPomdp) of [`super::tabular`], its exact belief |

use barkeep_pomdp::belief::{ParticleBelief, ParticleFilter, Updater};
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::{DiscreteActions, Generative};
use barkeep_pomdp_solvers::online::pomcp::{Pomcp, PomcpConfig};
use barkeep_pomdp_solvers::online::pomcpow::{ActionProposal, NodeBelief, Pomcpow, PomcpowConfig};
use barkeep_pomdp_solvers::online::{Budget, PlannerRng, RolloutPolicy};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::tabular::DiscretePour;
use super::{LatentPour, PourAction, PourObs, PourState, TaskKind};
use crate::error::{PourError, Result};
use crate::paper::pouring::category_for_level;

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlannerKind {
    /// Knows V0.
    Oracle,
    /// The prior-mean guess.
    Prior,
    /// The seed paper's method.
    Paper,
    /// Particle filter and a one-step rule.
    Greedy,
    /// POMCP on a discretised problem.
    Pomcp,
    /// POMCPOW, continuous angles.
    Pomcpow,
    /// Offline SARSOP-class on the discretised model.
    Sarsop,
}

impl PlannerKind {
    /// Every planner, in table order.
    pub const ALL: [PlannerKind; 7] = [
        PlannerKind::Oracle,
        PlannerKind::Prior,
        PlannerKind::Paper,
        PlannerKind::Greedy,
        PlannerKind::Pomcp,
        PlannerKind::Pomcpow,
        PlannerKind::Sarsop,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Oracle => "oracle",
            PlannerKind::Prior => "prior",
            PlannerKind::Paper => "paper",
            PlannerKind::Greedy => "greedy",
            PlannerKind::Pomcp => "pomcp",
            PlannerKind::Pomcpow => "pomcpow",
            PlannerKind::Sarsop => "sarsop",
        }
    }

    /// Parses a command-line name.
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                PourError::invalid(
                    "planner",
                    format!(
                        "`{name}`: expected oracle, prior, paper, greedy, pomcp, pomcpow or sarsop"
                    ),
                )
            })
    }
}

/// The planners' parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Particles of the belief (default 2000).
    pub particles: usize,
    /// Simulations per step for POMCP and POMCPOW (default 2000).
    pub simulations: u64,
    /// The greedy rule moves on when the median shortfall is below this (% of the target;
    /// default 0.5).
    pub stop_tolerance_pct: f64,
    /// While unsure, the greedy rule leaves this quantile of the wanted remaining volume in the
    /// glass, so that most particles under-pour (default 0.98).
    pub cautious_quantile: f64,
}

impl PlannerConfig {
    /// Checks the settings: particles 1 to 10^6, simulations 1 to 10^8, the stop tolerance in
    /// (0, 20] % and the cautious quantile in [0.5, 1) (0.5 is the median: no caution).
    pub fn validate(&self) -> Result<()> {
        if !(1..=1_000_000).contains(&self.particles) {
            return Err(PourError::invalid(
                "particles",
                format!("{}: expected 1 to 10^6", self.particles),
            ));
        }
        if !(1..=100_000_000).contains(&self.simulations) {
            return Err(PourError::invalid(
                "simulations",
                format!("{}: expected 1 to 10^8", self.simulations),
            ));
        }
        if !(self.stop_tolerance_pct > 0.0 && self.stop_tolerance_pct <= 20.0) {
            return Err(PourError::invalid(
                "stop tolerance",
                format!(
                    "{:?} %: expected a number in (0, 20]",
                    self.stop_tolerance_pct
                ),
            ));
        }
        if !(self.cautious_quantile >= 0.5 && self.cautious_quantile < 1.0) {
            return Err(PourError::invalid(
                "cautious quantile",
                format!(
                    "{:?}: expected a number in [0.5, 1)",
                    self.cautious_quantile
                ),
            ));
        }
        Ok(())
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            particles: 2000,
            simulations: 2000,
            stop_tolerance_pct: 0.5,
            cautious_quantile: 0.98,
        }
    }
}

/// A planner for one episode: asked for an action, told what happened.
pub trait Planner {
    /// The next action. The robot is at receiver `glass` and has poured `pours` times into it.
    fn act(&mut self, glass: usize, pours: usize) -> Result<PourAction>;
    /// What the action did (the action as it actually happened, and the reading).
    fn observe(&mut self, action: &PourAction, observation: &PourObs) -> Result<()>;
}

/// The weighted `q`-quantile of `values` (weights need not be normalised); NaN for no values.
pub fn weighted_quantile(values: &[f64], weights: &[f64], q: f64) -> f64 {
    if values.is_empty() || values.len() != weights.len() {
        return f64::NAN;
    }
    values[quantile_index(values, weights, q)]
}

/// The index of the weighted `q`-quantile of `values` (both slices non-empty, of one length).
fn quantile_index(values: &[f64], weights: &[f64], q: f64) -> usize {
    let mut idx: Vec<usize> = (0..values.len()).collect();
    idx.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let total: f64 = weights.iter().sum();
    let mut acc = 0.0;
    for &i in &idx {
        acc += weights[i];
        if acc >= q * total {
            return i;
        }
    }
    *idx.last().expect("a non-empty belief")
}

/// The tilt that leaves `keep[i]` in the glass of the particle `i` at the `q`-quantile of `keep`
/// (for the quasi-static model the same angle leaves that volume in every glass that pours).
fn angle_to_keep(
    model: &LatentPour,
    states: &[PourState],
    keep: &[f64],
    weights: &[f64],
    q: f64,
) -> f64 {
    let i = quantile_index(keep, weights, q);
    let v = states[i].volume;
    model
        .scenario()
        .model
        .angle_for(v, v - keep[i])
        .clamp(0.0, model.scenario().model.max_tilt())
}

/// The greedy rule on a belief (states sharing receiver and pour count): move on when the median
/// shortfall is within tolerance; otherwise tilt so that the glass keeps the wanted remaining
/// volume `volume − (target − content)` at its posterior median, or, while the belief is wide and
/// pours are left, at its `cautious_quantile` (an under-pour that teaches the filter). An empty
/// belief moves on.
pub fn greedy_action(
    model: &LatentPour,
    states: &[PourState],
    weights: &[f64],
    config: &PlannerConfig,
) -> PourAction {
    let sc = model.scenario();
    let Some(s0) = states.first() else {
        return PourAction::Next;
    };
    if model.is_terminal(s0) || s0.pours >= sc.max_pours || states.len() != weights.len() {
        return PourAction::Next;
    }
    let short: Vec<f64> = states
        .iter()
        .map(|s| 100.0 * (s.target - s.content) / sc.error_scale(s.target))
        .collect();
    if weighted_quantile(&short, weights, 0.5) < config.stop_tolerance_pct {
        return PourAction::Next;
    }
    let keep: Vec<f64> = states
        .iter()
        .map(|s| s.volume - (s.target - s.content).max(0.0))
        .collect();
    let lo = weighted_quantile(&keep, weights, 0.1);
    let hi = weighted_quantile(&keep, weights, 0.9);
    let scale = weighted_quantile(
        &states
            .iter()
            .map(|s| sc.error_scale(s.target))
            .collect::<Vec<_>>(),
        weights,
        0.5,
    );
    let pours_left = sc.max_pours - s0.pours;
    // wide belief: cautious while pours are left, bolder as they run out, the median at the last
    let q = if hi - lo <= 0.02 * scale || pours_left <= 1 {
        0.5
    } else if pours_left == 2 {
        0.5 + 0.5 * (config.cautious_quantile - 0.5)
    } else {
        config.cautious_quantile
    };
    PourAction::Tilt(angle_to_keep(model, states, &keep, weights, q))
}

/// A belief over the hidden state: the kernel's bootstrap particle filter on [`LatentPour`].
pub struct Tracker<'m> {
    model: &'m LatentPour,
    filter: ParticleFilter<'m, LatentPour>,
    /// The current belief.
    pub belief: ParticleBelief<PourState>,
    rng: SimRng,
}

impl<'m> Tracker<'m> {
    /// `n` particles from the prior, or all at `v0` when it is known.
    pub fn new(model: &'m LatentPour, n: usize, known_v0: Option<f64>, seed: u64) -> Result<Self> {
        let filter = ParticleFilter::new(model, n)?;
        let mut rng = rng_for(seed, 11);
        let belief = match known_v0 {
            Some(v0) => ParticleBelief {
                particles: vec![model.start(v0); n],
                weights: vec![1.0 / n as f64; n],
            },
            None => filter.initial_belief(&mut rng)?,
        };
        Ok(Tracker {
            model,
            filter,
            belief,
            rng,
        })
    }

    /// Bayes' rule through the filter.
    pub fn update(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        self.belief = self.filter.update(&self.belief, a, o, &mut self.rng)?;
        Ok(())
    }

    /// The greedy action at the current belief.
    pub fn greedy(&self, config: &PlannerConfig) -> PourAction {
        greedy_action(
            self.model,
            &self.belief.particles,
            &self.belief.weights,
            config,
        )
    }
}

struct GreedyPlanner<'m> {
    tracker: Tracker<'m>,
    config: PlannerConfig,
}

impl Planner for GreedyPlanner<'_> {
    fn act(&mut self, _glass: usize, _pours: usize) -> Result<PourAction> {
        Ok(self.tracker.greedy(&self.config))
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        self.tracker.update(a, o)
    }
}

/// The prior-mean guess: one pour per receiver computed from the prior mean V0 by the scenario's
/// pouring model, open loop (it assumes every pour went as planned and ignores the sensor).
struct PriorPlanner<'m> {
    model: &'m LatentPour,
    state: PourState,
}

impl Planner for PriorPlanner<'_> {
    fn act(&mut self, _glass: usize, pours: usize) -> Result<PourAction> {
        let s = &self.state;
        if pours > 0 || self.model.is_terminal(s) {
            return Ok(PourAction::Next);
        }
        let want = (s.target - s.content).max(0.0);
        Ok(PourAction::Tilt(
            self.model.scenario().model.angle_for(s.volume, want),
        ))
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        self.state = match (a, o) {
            (PourAction::Tilt(angle), _) => {
                let p = self
                    .model
                    .scenario()
                    .model
                    .poured(self.state.volume, *angle);
                self.model.after_pour(&self.state, p)
            }
            (PourAction::Next, _) => self.model.moved_on(&self.state),
        };
        Ok(())
    }
}

/// The seed paper's method. Its pouring functions (Definition 1) give the poured percentage of
/// the glass for a tilt, by the category of the giver's level; the initial level is taken as the
/// prior mean (the paper assumes it known), and the level is tracked by subtracting the pours the
/// sensor reports (the paper's state estimator observes the poured level). Targets come from the
/// same beliefs: V0/K from the assumed V0, or the sensed first pour.
struct PaperPlanner<'m> {
    model: &'m LatentPour,
    /// Believed level of the held glass (% of its volume).
    level: f64,
    v0: f64,
    /// Sensed content of the current receiver (mL) and the sensed first pour.
    sensed: f64,
    first: f64,
    left: f64,
}

impl PaperPlanner<'_> {
    fn target(&self) -> f64 {
        let sc = self.model.scenario();
        match sc.task {
            TaskKind::EqualSplit => self.v0 / sc.glasses as f64,
            TaskKind::FixedServing => sc.serving_ml.min(self.left),
            TaskKind::MatchFirst => self.first,
        }
    }
}

impl Planner for PaperPlanner<'_> {
    fn act(&mut self, glass: usize, pours: usize) -> Result<PourAction> {
        if pours > 0 || glass >= self.model.scenario().glasses {
            return Ok(PourAction::Next);
        }
        let volume = self.model.scenario().source.volume();
        let want_pct = 100.0 * (self.target() - self.sensed).max(0.0) / volume;
        let f = category_for_level(self.level.clamp(0.0, 100.0))?;
        let angle = f.angle_for(want_pct).unwrap_or(0.0).clamp(0.0, 90.0);
        Ok(PourAction::Tilt(angle))
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        let sc = self.model.scenario();
        match (a, o) {
            (PourAction::Tilt(_), PourObs::Reading(r)) => {
                let content = match sc.sensor {
                    super::Sensor::Level { .. } => r * sc.receiver.area() / 10.0,
                    super::Sensor::Scale { .. } => *r,
                }
                .max(0.0);
                let poured = (content - self.sensed).max(0.0);
                self.sensed = content;
                self.level -= 100.0 * poured / sc.source.volume();
                self.left = (self.left - poured).max(0.0);
            }
            (PourAction::Next, _) => {
                if self.first == 0.0 {
                    self.first = self.sensed;
                }
                self.sensed = 0.0;
            }
            _ => {}
        }
        Ok(())
    }
}

/// POMCPOW's proposal for the pouring task: a node's first action is the greedy rule's; later
/// ones are tilts that keep a random quantile of the wanted remaining volume (so that the tree
/// compares cautious and bold pours), or moving on.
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
/// and moves on once within 1 % of the target.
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
        // close enough, or out of pours: move on (a probe that poured nothing is topped up)
        if s.pours >= sc.max_pours || short <= 0.01 * sc.error_scale(s.target) {
            PourAction::Next
        } else {
            PourAction::Tilt(self.model.scenario().model.angle_for(s.volume, short))
        }
    }
}

fn horizon(model: &LatentPour) -> usize {
    let sc = model.scenario();
    sc.glasses * (sc.max_pours + 1)
}

struct PomcpowPlanner<'m> {
    tracker: Tracker<'m>,
    planner: Pomcpow<'m, LatentPour, PourProposal<'m>, PourRollout<'m>>,
}

impl Planner for PomcpowPlanner<'_> {
    fn act(&mut self, _glass: usize, _pours: usize) -> Result<PourAction> {
        let (a, _) = self
            .planner
            .search(&self.tracker.belief)
            .map_err(PourError::from)?;
        Ok(a)
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        self.planner.update(a, o);
        self.tracker.update(a, o)
    }
}

/// The pouring task with a finite action set (a grid of angles and "next") and readings binned at
/// the sensor's σ, for POMCP.
pub struct BinnedPour<'m> {
    model: &'m LatentPour,
    angles: Vec<f64>,
    bin: f64,
}

impl<'m> BinnedPour<'m> {
    /// Angles every `step_deg` from 0° to 90° (the last action is "next").
    pub fn new(model: &'m LatentPour, step_deg: f64) -> Self {
        let n = (90.0 / step_deg).round() as usize;
        BinnedPour {
            model,
            angles: (0..=n).map(|i| i as f64 * 90.0 / n as f64).collect(),
            bin: model.scenario().sensor.sigma(),
        }
    }

    /// The pouring action of an action index.
    pub fn action(&self, a: usize) -> PourAction {
        self.angles
            .get(a)
            .map_or(PourAction::Next, |&t| PourAction::Tilt(t))
    }

    /// The index of the grid action nearest to `a`.
    pub fn index(&self, a: &PourAction) -> usize {
        match a {
            PourAction::Next => self.angles.len(),
            PourAction::Tilt(t) => {
                let step = 90.0 / (self.angles.len() - 1) as f64;
                ((t / step).round().max(0.0) as usize).min(self.angles.len() - 1)
            }
        }
    }

    /// The bin of an observation (`i64::MIN` for "nothing").
    pub fn bin_of(&self, o: &PourObs) -> i64 {
        match o {
            PourObs::Reading(r) => (r / self.bin).floor() as i64,
            PourObs::Nothing => i64::MIN,
        }
    }
}

impl Generative for BinnedPour<'_> {
    type State = PourState;
    type Action = usize;
    type Observation = i64;
    fn discount(&self) -> f64 {
        1.0
    }
    fn initial_state<R: Rng + ?Sized>(&self, rng: &mut R) -> PourState {
        self.model.initial_state(rng)
    }
    fn step<R: Rng + ?Sized>(
        &self,
        s: &PourState,
        a: &usize,
        rng: &mut R,
    ) -> barkeep_pomdp::Step<PourState, i64> {
        let st = self.model.step(s, &self.action(*a), rng);
        barkeep_pomdp::Step {
            next_state: st.next_state,
            observation: self.bin_of(&st.observation),
            reward: st.reward,
            terminal: st.terminal,
        }
    }
    fn is_terminal(&self, s: &PourState) -> bool {
        self.model.is_terminal(s)
    }
}

impl DiscreteActions for BinnedPour<'_> {
    fn actions(&self) -> Vec<usize> {
        (0..=self.angles.len()).collect()
    }
}

/// The exact-shortfall rollout on the angle grid.
struct BinnedRollout<'m> {
    binned: &'m BinnedPour<'m>,
    inner: PourRollout<'m>,
}

impl RolloutPolicy<PourState, usize> for BinnedRollout<'_> {
    fn action(&mut self, s: &PourState, rng: &mut PlannerRng) -> usize {
        let a = self.inner.action(s, rng);
        self.binned.index(&a)
    }
}

struct PomcpPlanner<'m> {
    binned: &'m BinnedPour<'m>,
    planner: Pomcp<'m, BinnedPour<'m>, BinnedRollout<'m>>,
}

impl Planner for PomcpPlanner<'_> {
    fn act(&mut self, _glass: usize, _pours: usize) -> Result<PourAction> {
        let (a, _) = self.planner.search().map_err(PourError::from)?;
        Ok(self.binned.action(a))
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        self.planner
            .update(&self.binned.index(a), &self.binned.bin_of(o))
            .map_err(PourError::from)
    }
}

/// The offline policy on the discretised model, following its exact belief.
struct SarsopPlanner<'m> {
    discrete: &'m DiscretePour,
    policy: &'m AlphaVectorPolicy,
    belief: Vec<f64>,
}

impl Planner for SarsopPlanner<'_> {
    fn act(&mut self, _glass: usize, _pours: usize) -> Result<PourAction> {
        let a = self.policy.action(&self.belief);
        Ok(self.discrete.action(a))
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
        // a reading the coarse model calls impossible: keep the prediction, drop the reading
        self.belief = match self.discrete.update(&self.belief, a, o) {
            Ok(b) => b,
            Err(PourError::Pomdp(barkeep_pomdp::PomdpError::ImpossibleObservation { .. })) => {
                self.discrete.predict(&self.belief, a)
            }
            Err(e) => return Err(e),
        };
        Ok(())
    }
}

/// Solves the discretised model offline with the SARSOP-class solver, for at most `iterations`
/// trials (an iteration cap rather than a timeout keeps the result the same on every machine).
/// Returns the lower-bound policy and the bounds at the initial belief.
pub fn solve_offline(
    discrete: &DiscretePour,
    iterations: u64,
) -> Result<(AlphaVectorPolicy, f64, f64)> {
    use barkeep_pomdp_solvers::executor::{run, StopConditions};
    use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
    use barkeep_pomdp_solvers::Solver;
    let solver_err = PourError::from;
    let mut solver = Sarsop::new(&discrete.pomdp, SarsopConfig::default()).map_err(solver_err)?;
    let stop = StopConditions {
        precision: 1e-3,
        max_iterations: Some(iterations),
        ..Default::default()
    };
    let out = run(&mut solver, &stop, &mut []).map_err(solver_err)?;
    Ok((
        solver.policy(),
        out.progress.stats.lower,
        out.progress.stats.upper,
    ))
}

/// What a planner of each kind is built from, shared by the episodes of one evaluation.
pub struct PlannerFactory<'m> {
    model: &'m LatentPour,
    config: PlannerConfig,
    binned: BinnedPour<'m>,
    offline: Option<(&'m DiscretePour, &'m AlphaVectorPolicy)>,
}

impl<'m> PlannerFactory<'m> {
    /// A factory; `offline` carries the discretised model and its policy for
    /// [`PlannerKind::Sarsop`].
    pub fn new(
        model: &'m LatentPour,
        config: PlannerConfig,
        offline: Option<(&'m DiscretePour, &'m AlphaVectorPolicy)>,
    ) -> Result<Self> {
        if config.particles == 0 || config.simulations == 0 {
            return Err(PourError::invalid(
                "planner config",
                "particles and simulations must be positive",
            ));
        }
        Ok(PlannerFactory {
            model,
            config,
            binned: BinnedPour::new(model, 2.0),
            offline,
        })
    }

    /// A fresh planner for one episode. `v0` is the episode's truth: only the oracle reads it.
    pub fn make(&'m self, kind: PlannerKind, v0: f64, seed: u64) -> Result<Box<dyn Planner + 'm>> {
        let model = self.model;
        let c = &self.config;
        Ok(match kind {
            PlannerKind::Oracle => Box::new(GreedyPlanner {
                tracker: Tracker::new(model, c.particles, Some(v0), seed)?,
                config: c.clone(),
            }),
            PlannerKind::Greedy => Box::new(GreedyPlanner {
                tracker: Tracker::new(model, c.particles, None, seed)?,
                config: c.clone(),
            }),
            PlannerKind::Prior => {
                let (lo, hi) = model.scenario().prior_range();
                Box::new(PriorPlanner {
                    model,
                    state: model.start(0.5 * (lo + hi)),
                })
            }
            PlannerKind::Paper => {
                let sc = model.scenario();
                let (lo, hi) = sc.prior_range();
                let v0 = 0.5 * (lo + hi);
                Box::new(PaperPlanner {
                    model,
                    level: 100.0 * v0 / sc.source.volume(),
                    v0,
                    sensed: 0.0,
                    first: 0.0,
                    left: v0,
                })
            }
            PlannerKind::Pomcpow => {
                let config = PomcpowConfig {
                    max_depth: horizon(model),
                    // tuned on equal split, K = 2/4/6 (BENCHMARKS.md): few actions per node, as
                    // the first is already the greedy rule's
                    exploration: 5.0,
                    k_action: 2.0,
                    alpha_action: 0.25,
                    k_observation: 4.0,
                    alpha_observation: 0.25,
                    budget: Budget::Simulations(c.simulations),
                    seed,
                };
                let planner = Pomcpow::new(
                    model,
                    config,
                    PourProposal {
                        model,
                        config: c.clone(),
                    },
                    PourRollout { model },
                )
                .map_err(PourError::from)?;
                Box::new(PomcpowPlanner {
                    tracker: Tracker::new(model, c.particles, None, seed)?,
                    planner,
                })
            }
            PlannerKind::Pomcp => {
                let config = PomcpConfig {
                    max_depth: horizon(model),
                    exploration: 20.0,
                    budget: Budget::Simulations(c.simulations),
                    initial_particles: c.particles,
                    min_particles: c.particles / 4,
                    seed,
                    ..Default::default()
                };
                let rollout = BinnedRollout {
                    binned: &self.binned,
                    inner: PourRollout { model },
                };
                let planner = Pomcp::new(&self.binned, config, rollout).map_err(PourError::from)?;
                Box::new(PomcpPlanner {
                    binned: &self.binned,
                    planner,
                })
            }
            PlannerKind::Sarsop => {
                let (discrete, policy) = self.offline.ok_or_else(|| {
                    PourError::invalid(
                        "planner sarsop",
                        "no discretised model and policy were given",
                    )
                })?;
                Box::new(SarsopPlanner {
                    discrete,
                    policy,
                    belief: discrete.initial_belief(),
                })
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_names() {
        let v = [3.0, 1.0, 2.0, 4.0];
        let w = [1.0, 1.0, 1.0, 1.0];
        assert_eq!(weighted_quantile(&v, &w, 0.5), 2.0);
        assert_eq!(weighted_quantile(&v, &w, 1.0), 4.0);
        assert_eq!(weighted_quantile(&v, &[0.0, 0.0, 0.0, 1.0], 0.1), 4.0);
        assert!(weighted_quantile(&[], &[], 0.5).is_nan());
        for k in PlannerKind::ALL {
            assert_eq!(PlannerKind::from_name(k.name()).unwrap(), k);
        }
        assert!(PlannerKind::from_name("magic").is_err());
    }

    #[test]
    fn the_greedy_rule_pours_the_known_share_and_then_moves_on() {
        let model = LatentPour::new(super::super::Scenario::default()).unwrap();
        let s = model.start(300.0);
        let a = greedy_action(&model, &[s], &[1.0], &PlannerConfig::default());
        let PourAction::Tilt(angle) = a else {
            panic!("{a:?}")
        };
        assert!((model.scenario().model.poured(300.0, angle) - 150.0).abs() < 1e-6);
        let poured = model.after_pour(&s, 150.0);
        assert_eq!(
            greedy_action(&model, &[poured], &[1.0], &PlannerConfig::default()),
            PourAction::Next
        );
    }
}
