//! The pouring task done properly: the initial volume V0 in the held glass is **hidden** under a
//! prior, every pour is seen through a **noisy sensor**, and the robot serves **K receivers**.
//!
//! The episode: the robot stands at receiver 0. Each step it either tilts the held glass from
//! upright to an angle θ ([`PourAction::Tilt`]), pouring into the current receiver and reading the
//! sensor, or moves on ([`PourAction::Next`]). A receiver takes at most
//! [`Scenario::max_pours`] pours (a first pour and top-ups); after that any action moves on. The
//! episode ends when the robot moves on from the last receiver.
//!
//! Pours follow the [`PourModel`] (the glass geometry, with a calibrated correction when one is
//! loaded) with a relative pour noise ([`Scenario::pour_noise`]): nobody, not even the oracle,
//! pours exactly.
//!
//! Rewards are in percent of the target: moving on from a receiver earns
//! `−100·|content − target| / scale` ([`Scenario::score`]), each pour costs
//! [`Scenario::pour_cost`]. The three tasks ([`TaskKind`]) differ in their targets.
//!
//! The model comes in two forms: this generative one ([`LatentPour`], continuous states, actions
//! and observations, for the online planners and the particle filter) and a discretised
//! [`TabularPomdp`](barkeep_pomdp::TabularPomdp) ([`tabular`]) for offline solvers and `.pomdp`
//! export.

pub mod eval;
pub mod planners;
pub mod tabular;
pub mod world;

use barkeep_pomdp::{Generative, ObsWeight, Step, TransitionReward};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{PourError, Result};
use crate::geometry::{Glass, PourModel};

/// The three tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// The paper's goal: receiver 0 is poured at a known angle first; every later receiver should
    /// get what receiver 0 got. Errors in % of the first pour.
    MatchFirst,
    /// Every receiver gets V0/K, though V0 is unknown. Errors in % of V0/K.
    EqualSplit,
    /// Every receiver gets a set serving; when the glass runs out, a receiver's target is what was
    /// left, and nothing more is poured. Errors in % of the serving.
    FixedServing,
}

impl TaskKind {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::MatchFirst => "match-first",
            TaskKind::EqualSplit => "equal-split",
            TaskKind::FixedServing => "fixed-serving",
        }
    }

    /// Parses a name given by [`TaskKind::name`].
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "match-first" => Ok(TaskKind::MatchFirst),
            "equal-split" => Ok(TaskKind::EqualSplit),
            "fixed-serving" => Ok(TaskKind::FixedServing),
            other => Err(PourError::invalid(
                "task",
                format!("`{other}`: expected match-first, equal-split or fixed-serving"),
            )),
        }
    }
}

/// What the sensor reads after each pour: the current receiver's level (camera) or weight (scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Sensor {
    /// The receiver's level in mm, with Gaussian noise of `sigma_mm`.
    Level {
        /// Standard deviation (mm).
        sigma_mm: f64,
    },
    /// The receiver's weight in g (water: 1 g/mL), with Gaussian noise of `sigma_g`.
    Scale {
        /// Standard deviation (g).
        sigma_g: f64,
    },
}

impl Sensor {
    /// The noiseless reading for `content` mL in `receiver`.
    pub fn expected(&self, receiver: &Glass, content: f64) -> f64 {
        match self {
            Sensor::Level { .. } => 10.0 * content / receiver.area(),
            Sensor::Scale { .. } => content,
        }
    }

    /// The noise's standard deviation, in the reading's unit.
    pub fn sigma(&self) -> f64 {
        match *self {
            Sensor::Level { sigma_mm } => sigma_mm,
            Sensor::Scale { sigma_g } => sigma_g,
        }
    }

    /// The noise's standard deviation in mL for `receiver`.
    pub fn sigma_ml(&self, receiver: &Glass) -> f64 {
        match *self {
            Sensor::Level { sigma_mm } => sigma_mm * receiver.area() / 10.0,
            Sensor::Scale { sigma_g } => sigma_g,
        }
    }
}

/// The prior over V0: uniform between two fractions of the held glass's volume.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prior {
    /// The lowest initial fill, as a fraction of the glass's volume.
    pub min_fraction: f64,
    /// The highest initial fill.
    pub max_fraction: f64,
}

/// Everything that defines a pouring problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// The held glass (default R = 3.5 cm, H = 10 cm, a tumbler).
    pub source: Glass,
    /// Each receiver (default R = 3 cm, H = 10 cm); what overflows a receiver is lost.
    pub receiver: Glass,
    /// K, the number of receivers (1–12; default 2, the paper's).
    pub glasses: usize,
    /// The prior over V0 (default uniform over 30–100 % of the held glass).
    pub prior: Prior,
    /// The sensor (default a level sensor with σ = 2 mm).
    pub sensor: Sensor,
    /// The task (default equal split).
    pub task: TaskKind,
    /// The serving of the fixed-serving task (mL; default 60).
    pub serving_ml: f64,
    /// Match-first: receiver 0 is poured at the angle that pours a share drawn uniformly from this
    /// range, as fractions of V0/K (default 0.5–1.0), so that the later receivers can be matched.
    pub first_share: (f64, f64),
    /// Relative standard deviation of every pour (default 0.02: a pour is within 2 % one time in
    /// three).
    pub pour_noise: f64,
    /// Pours a receiver can take (default 10: with a wide prior the first receiver needs several
    /// cautious probes before the glass starts to pour).
    pub max_pours: usize,
    /// The cost of a pour, in % of the target (default 0.2).
    pub pour_cost: f64,
    /// The pouring model of the held glass (default: quasi-static geometry of `source`).
    pub model: PourModel,
}

impl Default for Scenario {
    fn default() -> Self {
        let source = Glass {
            radius: 3.5,
            height: 10.0,
        };
        Scenario {
            source,
            receiver: Glass {
                radius: 3.0,
                height: 10.0,
            },
            glasses: 2,
            prior: Prior {
                min_fraction: 0.3,
                max_fraction: 1.0,
            },
            sensor: Sensor::Level { sigma_mm: 2.0 },
            task: TaskKind::EqualSplit,
            serving_ml: 60.0,
            first_share: (0.5, 1.0),
            pour_noise: 0.02,
            max_pours: 10,
            pour_cost: 0.2,
            model: PourModel::quasi_static(source),
        }
    }
}

impl Scenario {
    /// Checks every field, naming the first one that is out of range.
    pub fn validate(&self) -> Result<()> {
        Glass::new(self.source.radius, self.source.height)
            .map_err(|e| PourError::invalid("source", e.to_string()))?;
        Glass::new(self.receiver.radius, self.receiver.height)
            .map_err(|e| PourError::invalid("receiver", e.to_string()))?;
        if !(1..=12).contains(&self.glasses) {
            return Err(PourError::invalid(
                "glasses",
                format!("{} receivers: expected 1 to 12", self.glasses),
            ));
        }
        if self.task == TaskKind::MatchFirst && self.glasses < 2 {
            return Err(PourError::invalid(
                "glasses",
                "match-first needs at least 2 receivers (the first and one to match)",
            ));
        }
        let p = self.prior;
        if !(p.min_fraction > 0.0 && p.min_fraction <= p.max_fraction && p.max_fraction <= 1.0) {
            return Err(PourError::invalid(
                "prior",
                format!(
                    "fractions {}–{}: expected 0 < min ≤ max ≤ 1",
                    p.min_fraction, p.max_fraction
                ),
            ));
        }
        let (sigma, most, unit) = match self.sensor {
            Sensor::Level { sigma_mm } => (sigma_mm, 50.0, "mm"),
            Sensor::Scale { sigma_g } => (sigma_g, 500.0, "g"),
        };
        if !(sigma > 0.0 && sigma <= most) {
            return Err(PourError::invalid(
                "sensor",
                format!("σ = {sigma:?} {unit}: expected a noise in (0, {most}] {unit}"),
            ));
        }
        if !(self.serving_ml > 0.0 && self.serving_ml <= 10_000.0) {
            return Err(PourError::invalid(
                "serving_ml",
                format!("{:?}: expected a volume in (0, 10000] mL", self.serving_ml),
            ));
        }
        let (lo, hi) = self.first_share;
        if !(lo > 0.0 && lo <= hi && hi <= 1.0) {
            return Err(PourError::invalid(
                "first_share",
                format!("{lo}–{hi}: expected 0 < low ≤ high ≤ 1"),
            ));
        }
        if !(0.0..0.5).contains(&self.pour_noise) {
            return Err(PourError::invalid(
                "pour_noise",
                format!("{}: expected a relative σ in [0, 0.5)", self.pour_noise),
            ));
        }
        if !(1..=16).contains(&self.max_pours) {
            return Err(PourError::invalid(
                "max_pours",
                format!("{}: expected 1 to 16 pours per receiver", self.max_pours),
            ));
        }
        if !(self.pour_cost >= 0.0 && self.pour_cost <= 1000.0) {
            return Err(PourError::invalid(
                "pour_cost",
                format!("{}: expected a cost in [0, 1000]", self.pour_cost),
            ));
        }
        self.model
            .overshoot
            .check(self.source.volume())
            .map_err(|m| PourError::invalid("model", m))
    }

    /// The bounds of V0 (mL).
    pub fn prior_range(&self) -> (f64, f64) {
        let v = self.source.volume();
        (self.prior.min_fraction * v, self.prior.max_fraction * v)
    }

    /// The target of receiver `glass` when the robot reaches it with `volume` mL left in the held
    /// glass. (Match-first's later targets are set when receiver 0 is left; see [`LatentPour`].)
    pub fn target_on_arrival(&self, v0: f64, volume: f64, first_content: f64) -> f64 {
        match self.task {
            TaskKind::EqualSplit => v0 / self.glasses as f64,
            TaskKind::FixedServing => self.serving_ml.min(volume),
            TaskKind::MatchFirst => first_content,
        }
    }

    /// What an error is measured against: the target, or the serving for fixed serving (so that a
    /// receiver left empty because the glass ran out is measured against a whole serving).
    pub fn error_scale(&self, target: f64) -> f64 {
        match self.task {
            TaskKind::FixedServing => self.serving_ml,
            _ => target.max(1.0),
        }
    }

    /// The error (% of the scale) of a receiver holding `content` against `target`.
    pub fn error_pct(&self, content: f64, target: f64) -> f64 {
        100.0 * (content - target).abs() / self.error_scale(target)
    }

    /// The reward for leaving a receiver: minus its error, or 0 for match-first's receiver 0.
    pub fn score(&self, s: &PourState) -> f64 {
        if self.task == TaskKind::MatchFirst && s.glass == 0 {
            0.0
        } else {
            -self.error_pct(s.content, s.target)
        }
    }

    /// The first receiver the robot chooses angles for: 1 in match-first (receiver 0 is the given
    /// first pour), else 0.
    pub fn first_planned_glass(&self) -> usize {
        usize::from(self.task == TaskKind::MatchFirst)
    }
}

/// The hidden state of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PourState {
    /// The initial volume (mL), the latent variable.
    pub v0: f64,
    /// What the held glass holds now (mL).
    pub volume: f64,
    /// The current receiver (K once the episode is over).
    pub glass: usize,
    /// Pours made into the current receiver.
    pub pours: usize,
    /// What the current receiver holds (mL).
    pub content: f64,
    /// The current receiver's target (mL).
    pub target: f64,
    /// What receiver 0 got (match-first's target).
    pub first_content: f64,
}

/// What the robot does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PourAction {
    /// Tilt from upright to this angle (degrees) and back, pouring into the current receiver.
    Tilt(f64),
    /// Move on to the next receiver.
    Next,
}

/// What the robot sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum PourObs {
    /// The sensor's reading of the current receiver after a pour (mm or g).
    Reading(f64),
    /// Nothing (after moving on).
    Nothing,
}

/// The generative latent-fill POMDP of a [`Scenario`].
#[derive(Debug, Clone)]
pub struct LatentPour {
    scenario: Scenario,
}

impl LatentPour {
    /// The model of a valid scenario.
    pub fn new(scenario: Scenario) -> Result<Self> {
        scenario.validate()?;
        Ok(LatentPour { scenario })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The state at the start of an episode whose held glass holds `v0`.
    pub fn start(&self, v0: f64) -> PourState {
        PourState {
            v0,
            volume: v0,
            glass: 0,
            pours: 0,
            content: 0.0,
            target: self.scenario.target_on_arrival(v0, v0, 0.0),
            first_content: 0.0,
        }
    }

    /// The action that actually happens: a tilt once the receiver has had its pours moves on.
    pub fn effective(&self, s: &PourState, a: &PourAction) -> PourAction {
        match a {
            PourAction::Tilt(_) if s.pours >= self.scenario.max_pours => PourAction::Next,
            PourAction::Tilt(t) if !t.is_finite() => PourAction::Next,
            other => *other,
        }
    }

    /// The state after moving on from `s`.
    pub fn moved_on(&self, s: &PourState) -> PourState {
        let mut n = *s;
        if s.glass == 0 {
            n.first_content = s.content;
        }
        n.glass += 1;
        n.pours = 0;
        n.content = 0.0;
        n.target = self
            .scenario
            .target_on_arrival(s.v0, s.volume, n.first_content);
        n
    }

    /// The state after a pour of `poured` mL (overflow of the receiver is lost).
    pub fn after_pour(&self, s: &PourState, poured: f64) -> PourState {
        let mut n = *s;
        let poured = poured.clamp(0.0, s.volume);
        n.volume = s.volume - poured;
        n.content = (s.content + poured).min(self.scenario.receiver.volume());
        n.pours += 1;
        n
    }

    /// A noisy pour: the model's amount times `1 + pour_noise·ξ`, within what the glass holds.
    pub fn noisy_pour<R: Rng + ?Sized>(&self, volume: f64, angle: f64, rng: &mut R) -> f64 {
        let base = self.scenario.model.poured(volume, angle);
        if base <= 0.0 {
            return 0.0;
        }
        let xi: f64 = StandardNormal.sample(rng);
        (base * (1.0 + self.scenario.pour_noise * xi)).clamp(0.0, volume)
    }

    /// A sensor reading of `content` mL.
    pub fn read<R: Rng + ?Sized>(&self, content: f64, rng: &mut R) -> f64 {
        let sensor = self.scenario.sensor;
        let xi: f64 = StandardNormal.sample(rng);
        sensor.expected(&self.scenario.receiver, content) + sensor.sigma() * xi
    }
}

impl Generative for LatentPour {
    type State = PourState;
    type Action = PourAction;
    type Observation = PourObs;

    fn discount(&self) -> f64 {
        1.0
    }

    fn initial_state<R: Rng + ?Sized>(&self, rng: &mut R) -> PourState {
        let (lo, hi) = self.scenario.prior_range();
        self.start(rng.random_range(lo..=hi))
    }

    fn step<R: Rng + ?Sized>(
        &self,
        s: &PourState,
        a: &PourAction,
        rng: &mut R,
    ) -> Step<PourState, PourObs> {
        if self.is_terminal(s) {
            return Step {
                next_state: *s,
                observation: PourObs::Nothing,
                reward: 0.0,
                terminal: true,
            };
        }
        match self.effective(s, a) {
            PourAction::Next => {
                let n = self.moved_on(s);
                Step {
                    next_state: n,
                    observation: PourObs::Nothing,
                    reward: self.scenario.score(s),
                    terminal: self.is_terminal(&n),
                }
            }
            PourAction::Tilt(angle) => {
                let poured = self.noisy_pour(s.volume, angle, rng);
                let n = self.after_pour(s, poured);
                Step {
                    next_state: n,
                    observation: PourObs::Reading(self.read(n.content, rng)),
                    reward: -self.scenario.pour_cost,
                    terminal: false,
                }
            }
        }
    }

    fn is_terminal(&self, s: &PourState) -> bool {
        s.glass >= self.scenario.glasses
    }
}

impl ObsWeight for LatentPour {
    /// The Gaussian density of a reading given the receiver's content after the pour; 1 for
    /// "nothing" after moving on.
    fn obs_weight(&self, s: &PourState, a: &PourAction, s2: &PourState, o: &PourObs) -> f64 {
        match (self.effective(s, a), o) {
            (PourAction::Next, PourObs::Nothing) => 1.0,
            (PourAction::Tilt(_), PourObs::Reading(r)) => {
                let sensor = self.scenario.sensor;
                let z = (r - sensor.expected(&self.scenario.receiver, s2.content)) / sensor.sigma();
                (-0.5 * z * z).exp()
            }
            _ => 0.0,
        }
    }
}

impl TransitionReward for LatentPour {
    fn transition_reward(&self, s: &PourState, a: &PourAction, _s2: &PourState) -> f64 {
        if self.is_terminal(s) {
            return 0.0;
        }
        match self.effective(s, a) {
            PourAction::Next => self.scenario.score(s),
            PourAction::Tilt(_) => -self.scenario.pour_cost,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::rng::rng_for;

    #[test]
    fn an_episode_conserves_water_and_scores_each_receiver() {
        let scenario = Scenario {
            glasses: 3,
            pour_noise: 0.0,
            ..Default::default()
        };
        let m = LatentPour::new(scenario.clone()).unwrap();
        let mut rng = rng_for(1, 0);
        let s = m.start(300.0);
        assert_eq!(s.target, 100.0);
        // pour exactly a third: tilt to the angle where the glass holds 200 mL
        let angle = scenario.source.angle_for_capacity(200.0);
        let st = m.step(&s, &PourAction::Tilt(angle), &mut rng);
        assert!((st.next_state.content - 100.0).abs() < 1e-6);
        assert!((st.next_state.volume + st.next_state.content - 300.0).abs() < 1e-9);
        assert_eq!(st.reward, -scenario.pour_cost);
        let PourObs::Reading(r) = st.observation else {
            panic!("a reading")
        };
        let expected = 10.0 * 100.0 / scenario.receiver.area();
        assert!((r - expected).abs() < 10.0, "{r} vs {expected}");
        let nx = m.step(&st.next_state, &PourAction::Next, &mut rng);
        assert!(
            nx.reward.abs() < 1e-6,
            "a perfect pour scores 0, got {}",
            nx.reward
        );
        assert_eq!(nx.next_state.glass, 1);
        assert_eq!(nx.next_state.content, 0.0);
        // moving on from an empty receiver costs 100 %
        let nx2 = m.step(&nx.next_state, &PourAction::Next, &mut rng);
        assert!((nx2.reward + 100.0).abs() < 1e-9);
        let end = m.step(&nx2.next_state, &PourAction::Next, &mut rng);
        assert!(end.terminal && m.is_terminal(&end.next_state));
    }

    #[test]
    fn pours_beyond_the_limit_move_on_and_weights_follow_the_sensor() {
        let scenario = Scenario {
            max_pours: 1,
            ..Default::default()
        };
        let m = LatentPour::new(scenario).unwrap();
        let mut rng = rng_for(2, 0);
        let s = m.start(200.0);
        let st = m.step(&s, &PourAction::Tilt(70.0), &mut rng);
        let again = m.step(&st.next_state, &PourAction::Tilt(80.0), &mut rng);
        assert_eq!(again.observation, PourObs::Nothing);
        assert_eq!(again.next_state.glass, 1);
        let n = st.next_state;
        let exact = m
            .scenario()
            .sensor
            .expected(&m.scenario().receiver, n.content);
        let w0 = m.obs_weight(&s, &PourAction::Tilt(70.0), &n, &PourObs::Reading(exact));
        let w2 = m.obs_weight(
            &s,
            &PourAction::Tilt(70.0),
            &n,
            &PourObs::Reading(exact + 2.0),
        );
        assert!((w0 - 1.0).abs() < 1e-12 && (w2 - (-0.5f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn fixed_serving_targets_what_is_left() {
        let scenario = Scenario {
            task: TaskKind::FixedServing,
            serving_ml: 100.0,
            glasses: 3,
            ..Default::default()
        };
        let m = LatentPour::new(scenario).unwrap();
        let mut s = m.start(150.0);
        assert_eq!(s.target, 100.0);
        s = m.after_pour(&s, 100.0);
        let n = m.moved_on(&s);
        assert_eq!(n.target, 50.0);
        let n2 = m.moved_on(&m.after_pour(&n, 50.0));
        assert_eq!(n2.target, 0.0);
        // an empty receiver when nothing is left is no error; measured against the serving
        assert_eq!(m.scenario().score(&n2), 0.0);
    }

    #[test]
    fn invalid_scenarios_name_the_field() {
        for (bad, field) in [
            (
                Scenario {
                    glasses: 0,
                    ..Default::default()
                },
                "glasses",
            ),
            (
                Scenario {
                    prior: Prior {
                        min_fraction: 0.8,
                        max_fraction: 0.5,
                    },
                    ..Default::default()
                },
                "prior",
            ),
            (
                Scenario {
                    sensor: Sensor::Scale { sigma_g: 0.0 },
                    ..Default::default()
                },
                "sensor",
            ),
            (
                Scenario {
                    task: TaskKind::MatchFirst,
                    glasses: 1,
                    ..Default::default()
                },
                "glasses",
            ),
            (
                Scenario {
                    pour_noise: -0.1,
                    ..Default::default()
                },
                "pour_noise",
            ),
        ] {
            let err = LatentPour::new(bad).unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
    }
}
