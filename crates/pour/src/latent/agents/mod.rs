//! The planners that choose tilt angles in the latent-fill task, each a kernel
//! [`Agent`] (one file each), and the references beside them:
//!
//! | kind | what it knows and does |
//! |---|---|
//! | [`PlannerKind::Optimum`] | **reference**: knows V0 and sees the true state; the exact optimum of that fully observed problem by dynamic programming ([`optimum`]) — a floor no planner can beat |
//! | [`PlannerKind::PerfectSensor`] | **reference**: V0 hidden, exact readings and angles; probes by the greedy rule until a pour reveals V0, then the optimum |
//! | [`PlannerKind::Prior`] | assumes the prior mean V0, one pour per receiver, ignores the sensor — no estimation |
//! | [`PlannerKind::Paper`] | the seed paper's method: a·b^x pouring functions (Definition 1's families, fitted to this scenario's own pouring model) inverted at the level it believes |
//! | [`PlannerKind::Greedy`] | the exact grid filter ([`super::filter`]) and a one-step rule: pour conservatively while unsure, the posterior median when sure |
//! | [`PlannerKind::Pomcp`] | POMCP on an angle grid (2° by default) and binned readings |
//! | [`PlannerKind::Pomcpow`] | POMCPOW with continuous angles, the grid filter's belief at the root |
//! | [`PlannerKind::Rollout`] | Bertsekas's rollout on the greedy rule: candidate actions around the greedy one, each scored by simulating the greedy rule to the end from the posterior ([`rollout`]) |
//! | [`PlannerKind::Pft`] | PFT-DPW, a tree search on the grid filter's beliefs: candidates on both sides of the greedy rule's action, leaves valued by the greedy rule run on the leaf's belief ([`pft`]) |
//! | [`PlannerKind::GreedyDp`] | the greedy rule on receiver 0, then the exact dynamic programme of the later receivers, where the belief over V0 no longer changes ([`belief_dp`]) |
//! | [`PlannerKind::PftDp`] | PFT on receiver 0, then the same programme ([`belief_dp`]) |
//! | [`PlannerKind::Sarsop`] | the SARSOP-class solver on the discretised [`TabularPomdp`](barkeep_pomdp::TabularPomdp) of [`super::tabular`], its exact belief |

pub mod belief_dp;
pub mod greedy;
pub mod optimum;
pub mod paper;
pub mod perfect_sensor;
pub mod pft;
pub mod pomcp;
pub mod pomcpow;
pub mod prior;
pub mod rollout;
pub mod sarsop;

use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::sim::Agent;
use serde::{Deserialize, Serialize};

use super::env::{EpisodeSetup, Sensing};
use super::tabular::DiscretePour;
use super::{LatentPour, PourAction, PourObs, Scenario};
use crate::error::{PourError, Result};

pub use greedy::{greedy_action, weighted_quantile, GreedyAgent};
pub use optimum::{KnownV0Optimum, OptimumAgent};
pub use sarsop::solve_offline;

/// A pouring agent, boxed.
pub type BoxedAgent<'m> = Box<dyn Agent<PourAction, PourObs, Error = PourError> + 'm>;

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    /// The known-V0 optimum (a reference).
    Optimum,
    /// The perfect-sensor reference.
    PerfectSensor,
    /// The prior-mean guess.
    Prior,
    /// The seed paper's method.
    Paper,
    /// The grid filter and a one-step rule.
    Greedy,
    /// POMCP on a discretised problem.
    Pomcp,
    /// POMCPOW, continuous angles.
    Pomcpow,
    /// Offline SARSOP-class on the discretised model.
    Sarsop,
    /// Rollout on the greedy rule.
    Rollout,
    /// PFT-DPW on the grid filter's beliefs, the greedy rule as base policy.
    Pft,
    /// The greedy rule on receiver 0, then the exact programme of the rest.
    GreedyDp,
    /// PFT on receiver 0, then the exact programme of the rest.
    PftDp,
}

impl PlannerKind {
    /// Every planner, in table order.
    pub const ALL: [PlannerKind; 12] = [
        PlannerKind::Optimum,
        PlannerKind::PerfectSensor,
        PlannerKind::Prior,
        PlannerKind::Paper,
        PlannerKind::Greedy,
        PlannerKind::Pomcp,
        PlannerKind::Pomcpow,
        PlannerKind::Sarsop,
        PlannerKind::Rollout,
        PlannerKind::Pft,
        PlannerKind::GreedyDp,
        PlannerKind::PftDp,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Optimum => "optimum",
            PlannerKind::PerfectSensor => "perfect-sensor",
            PlannerKind::Prior => "prior",
            PlannerKind::Paper => "paper",
            PlannerKind::Greedy => "greedy",
            PlannerKind::Pomcp => "pomcp",
            PlannerKind::Pomcpow => "pomcpow",
            PlannerKind::Sarsop => "sarsop",
            PlannerKind::Rollout => "rollout",
            PlannerKind::Pft => "pft",
            PlannerKind::GreedyDp => "greedy-dp",
            PlannerKind::PftDp => "pft-dp",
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
                        "`{name}`: expected optimum, perfect-sensor, prior, paper, greedy, pomcp, pomcpow, sarsop, rollout, pft, greedy-dp or pft-dp"
                    ),
                )
            })
    }

    /// How the episode shows itself to this planner: the references see exactly.
    pub fn sensing(self) -> Sensing {
        match self {
            PlannerKind::Optimum | PlannerKind::PerfectSensor => Sensing::Exact,
            _ => Sensing::Noisy,
        }
    }

    /// Whether a row of this planner is a reference rather than a planner.
    pub fn is_reference(self) -> bool {
        self.sensing() == Sensing::Exact
    }
}

/// The planners' parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Grid points of the belief over V0, also POMCP's particles (default 2000).
    pub particles: usize,
    /// Simulations per step for POMCP and POMCPOW (default 2000).
    pub simulations: u64,
    /// The greedy rule moves on when the median shortfall is below this (% of the target;
    /// default 2, chosen with the cautious quantile on tuning seeds 1–200, see docs/pouring.md).
    pub stop_tolerance_pct: f64,
    /// While unsure, the greedy rule leaves this quantile of the wanted remaining volume in the
    /// glass, so that most of the belief under-pours (default 0.98).
    pub cautious_quantile: f64,
    /// The rollout planner's simulations per candidate action (default 16).
    pub rollouts: usize,
    /// The rollout planner's simulations per decision in all, instead of `rollouts` per
    /// candidate: rounds of one simulation per candidate until that many are spent, at least two
    /// rounds (default none).
    #[serde(default)]
    pub rollout_simulations: Option<u64>,
    /// The step of POMCP's angle grid in degrees (default 2; 0.1 to 10).
    #[serde(default = "default_pomcp_step")]
    pub pomcp_angle_step_deg: f64,
    /// The online planners' budget per decision in CPU seconds of the searching thread, instead
    /// of `simulations` (POMCP, POMCPOW, PFT) or `rollouts` (the rollout planner); none: the
    /// counts, deterministic for a seed; a time budget is not.
    pub time_per_step_s: Option<f64>,
    /// The cost of a pour (in % of the target) that the searching planners PFT and rollout plan
    /// with, instead of the task's [`Scenario::pour_cost`](crate::latent::Scenario::pour_cost);
    /// 0 to 1000 (default none: the task's). The episodes are still scored with the task's cost:
    /// this only moves where the search sets the trade between error and pours.
    #[serde(default)]
    pub plan_pour_cost: Option<f64>,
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
        if !(1..=100_000).contains(&self.rollouts) {
            return Err(PourError::invalid(
                "rollouts",
                format!("{}: expected 1 to 10^5 per candidate", self.rollouts),
            ));
        }
        if !(self.pomcp_angle_step_deg >= 0.1 && self.pomcp_angle_step_deg <= 10.0) {
            return Err(PourError::invalid(
                "POMCP angle step",
                format!("{:?}°: expected 0.1 to 10", self.pomcp_angle_step_deg),
            ));
        }
        if let Some(t) = self.time_per_step_s {
            if !(t > 0.0 && t <= 600.0) {
                return Err(PourError::invalid(
                    "time per step",
                    format!("{t:?} s: expected a number of CPU seconds in (0, 600]"),
                ));
            }
        }
        if let Some(c) = self.plan_pour_cost {
            if !(0.0..=1000.0).contains(&c) {
                return Err(PourError::invalid(
                    "planning pour cost",
                    format!("{c:?}: expected a cost in [0, 1000] % of the target"),
                ));
            }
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

fn default_pomcp_step() -> f64 {
    2.0
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            particles: 2000,
            simulations: 2000,
            stop_tolerance_pct: 2.0,
            cautious_quantile: 0.98,
            rollouts: 16,
            rollout_simulations: None,
            pomcp_angle_step_deg: default_pomcp_step(),
            time_per_step_s: None,
            plan_pour_cost: None,
        }
    }
}

impl PlannerConfig {
    /// The search budget per decision: [`PlannerConfig::time_per_step_s`] of CPU time when set,
    /// else [`PlannerConfig::simulations`].
    pub fn budget(&self) -> barkeep_pomdp_solvers::online::Budget {
        use barkeep_pomdp_solvers::online::Budget;
        match self.time_per_step_s {
            Some(s) => Budget::CpuTime(std::time::Duration::from_secs_f64(s)),
            None => Budget::Simulations(self.simulations),
        }
    }
}

/// The horizon of a search: every receiver's pours and its "next".
fn horizon(model: &LatentPour) -> usize {
    let sc = model.scenario();
    sc.glasses * (sc.max_pours + 1)
}

/// What a planner of each kind is built from, shared by the episodes of one evaluation.
pub struct PlannerFactory<'m> {
    model: &'m LatentPour,
    config: PlannerConfig,
    binned: pomcp::BinnedPour<'m>,
    paper: paper::PaperCurves,
    offline: Option<(&'m DiscretePour, &'m AlphaVectorPolicy)>,
    /// The model the searching planners plan on when [`PlannerConfig::plan_pour_cost`] differs
    /// from the task's cost.
    planning: Option<LatentPour>,
}

impl<'m> PlannerFactory<'m> {
    /// A factory; `offline` carries the discretised model and its policy for
    /// [`PlannerKind::Sarsop`]. The paper's curves are fitted here, once, to the scenario's
    /// pouring model.
    pub fn new(
        model: &'m LatentPour,
        config: PlannerConfig,
        offline: Option<(&'m DiscretePour, &'m AlphaVectorPolicy)>,
    ) -> Result<Self> {
        config.validate()?;
        let step = config.pomcp_angle_step_deg;
        let planning = match config.plan_pour_cost {
            Some(c) if c != model.scenario().pour_cost => Some(LatentPour::new(Scenario {
                pour_cost: c,
                ..model.scenario().clone()
            })?),
            _ => None,
        };
        Ok(PlannerFactory {
            model,
            config,
            binned: pomcp::BinnedPour::new(model, step),
            paper: paper::PaperCurves::fit(model)?,
            offline,
            planning,
        })
    }

    /// The model PFT and the rollout planner search on: the task's, or the task's with
    /// [`PlannerConfig::plan_pour_cost`] as its pour cost. An agent's model serves only its own
    /// belief and search; the episode is scored by the environment, with the task's cost.
    pub fn planning_model(&self) -> &LatentPour {
        self.planning.as_ref().unwrap_or(self.model)
    }

    /// The paper's curves as fitted to the scenario.
    pub fn paper_curves(&self) -> &paper::PaperCurves {
        &self.paper
    }

    /// A fresh agent for one episode. `setup` is the episode's truth: only the known-V0 optimum
    /// reads it (its V0).
    pub fn make(
        &'m self,
        kind: PlannerKind,
        setup: &EpisodeSetup,
        seed: u64,
    ) -> Result<BoxedAgent<'m>> {
        let model = self.model;
        let c = &self.config;
        Ok(match kind {
            PlannerKind::Optimum => Box::new(OptimumAgent::new(model, setup.v0)?),
            PlannerKind::PerfectSensor => {
                Box::new(perfect_sensor::PerfectSensorAgent::new(model, c.clone())?)
            }
            PlannerKind::Greedy => Box::new(GreedyAgent::new(model, c.clone())?),
            PlannerKind::Prior => Box::new(prior::PriorAgent::new(model)),
            PlannerKind::Paper => Box::new(paper::PaperAgent::new(model, &self.paper)),
            PlannerKind::Pomcpow => {
                Box::new(pomcpow::PomcpowPourAgent::new(model, c.clone(), seed)?)
            }
            PlannerKind::Pomcp => Box::new(pomcp::PomcpAgent::new(&self.binned, c, seed)?),
            PlannerKind::Rollout => Box::new(rollout::RolloutAgent::new(
                self.planning_model(),
                c.clone(),
                seed,
            )?),
            PlannerKind::Pft => Box::new(pft::PftPourAgent::new(
                self.planning_model(),
                c.clone(),
                seed,
            )?),
            PlannerKind::GreedyDp => Box::new(belief_dp::BeliefDpAgent::new(
                self.planning_model(),
                c,
                Box::new(GreedyAgent::new(model, c.clone())?),
            )?),
            PlannerKind::PftDp => Box::new(belief_dp::BeliefDpAgent::new(
                self.planning_model(),
                c,
                Box::new(pft::PftPourAgent::new(
                    self.planning_model(),
                    c.clone(),
                    seed,
                )?),
            )?),
            PlannerKind::Sarsop => {
                let (discrete, policy) = self.offline.ok_or_else(|| {
                    PourError::invalid(
                        "planner sarsop",
                        "no discretised model and policy were given",
                    )
                })?;
                Box::new(sarsop::SarsopAgent::new(discrete, policy))
            }
        })
    }
}
