//! The pouring task done properly: the initial volume V0 in the held glass is **hidden** under a
//! prior, every pour is seen through a **noisy, biased sensor**, and the robot serves **K
//! receivers**.
//!
//! The episode: the robot stands at receiver 0. Each step it either tilts the held glass from
//! upright to an angle θ ([`PourAction::Tilt`]), pouring into the current receiver and reading the
//! sensor, or moves on ([`PourAction::Next`]). A receiver takes at most
//! [`Scenario::max_pours`] pours (a first pour and top-ups); after that any action moves on. The
//! episode ends when the robot moves on from the last receiver.
//!
//! Where the randomness lives (as on a robot, [`Scenario`] documents each default):
//! - **the actuator**: the arm reaches `θ + σ_θ·ξ`, not the commanded θ; the pour is then the
//!   [`PourModel`]'s for the angle reached, so a glass never holds more than it can at that angle
//!   and a second tilt to an angle already reached pours nothing;
//! - **the encoder**: the reached angle is read back with a small noise σ_enc
//!   ([`PourObs::Reading::angle`]);
//! - **the sensor**: each receiver's reading carries a bias drawn once for that receiver (its
//!   calibration error) plus fresh noise per reading, so re-reading a receiver (a tilt that pours
//!   nothing, at the cost of a pour) averages the fresh noise away but never the bias.
//!
//! Rewards are in percent of the target: moving on from a receiver earns
//! `−100·|content − target| / scale` ([`Scenario::score`]), each pour costs
//! [`Scenario::pour_cost`]. The three tasks ([`TaskKind`]) differ in their targets. In
//! match-first, receiver 0 is poured by a rule that is part of the model: at the angle that pours
//! a share, drawn uniformly from [`Scenario::first_share`], of V0/K; the planners see that angle
//! (it depends on V0, so it tells them something, and their filter, [`filter::PourFilter`],
//! accounts for it).
//!
//! The model comes in two forms: this generative one ([`LatentPour`], continuous states, actions
//! and observations, for the online planners) and a discretised
//! [`TabularPomdp`](barkeep_pomdp::TabularPomdp) ([`tabular`]) for offline solvers and `.pomdp`
//! export. [`env::PourEnv`] runs the truth of an episode, in the geometric world or the particle
//! scene.

pub mod agents;
pub mod env;
pub mod eval;
pub mod experiments;
pub mod filter;
pub mod floor;
pub mod onset_floor;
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

    /// The content (mL, at least 0) a reading `value` of `receiver` stands for, noise and bias
    /// taken as zero.
    pub fn to_ml(&self, receiver: &Glass, value: f64) -> f64 {
        match self {
            Sensor::Level { .. } => value * receiver.area() / 10.0,
            Sensor::Scale { .. } => value,
        }
        .max(0.0)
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
    /// The rule is part of the model: the planners know it and see the angle it chose.
    pub first_share: (f64, f64),
    /// σ_θ, the standard deviation of the angle the arm reaches about the commanded one (degrees;
    /// default 0.2°: an assumption, see docs/pouring.md — a few tenths of a degree of tracking
    /// error and seating of the glass in the hand during a tilt).
    pub angle_noise_deg: f64,
    /// σ_enc, the noise of the reached angle as the joint encoders read it back (degrees;
    /// default 0.02°, about one count of a 14-bit absolute encoder, 360°/2¹⁴).
    pub encoder_noise_deg: f64,
    /// σ_b, the standard deviation of each receiver's sensor bias, drawn once per receiver, in
    /// the sensor's unit (mm or g; default 1: a camera's level misjudged by a millimetre, a
    /// scale's tare off by a gram). Fresh noise of the sensor's σ comes on top of every reading.
    pub sensor_bias: f64,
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
            angle_noise_deg: 0.2,
            encoder_noise_deg: 0.02,
            sensor_bias: 1.0,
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
        for (name, v, most, unit) in [
            ("angle_noise_deg", self.angle_noise_deg, 5.0, "°"),
            ("encoder_noise_deg", self.encoder_noise_deg, 1.0, "°"),
            ("sensor_bias", self.sensor_bias, 50.0, " (mm or g)"),
        ] {
            if !(0.0..=most).contains(&v) {
                return Err(PourError::invalid(
                    name,
                    format!("{v:?}: expected a σ in [0, {most}]{unit}"),
                ));
            }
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
    /// The current receiver's sensor bias (in the sensor's unit).
    pub bias: f64,
    /// Match-first: the share of V0/K the rule pours into receiver 0.
    pub share: f64,
    /// The angle the arm last reached (degrees; 0 before the first tilt).
    pub angle: f64,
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
    /// After a tilt: the reached angle as the encoders read it, and the sensor's reading of the
    /// current receiver (mm or g).
    Reading {
        /// The encoders' reading of the reached angle (degrees).
        angle: f64,
        /// The sensor's reading.
        value: f64,
    },
    /// Match-first's given pour into receiver 0 (whatever the robot asked for at receiver 0): the
    /// angle the rule commanded, the reached angle as read, and the reading; the robot then
    /// stands at receiver 1.
    First {
        /// The commanded angle (degrees).
        commanded: f64,
        /// The encoders' reading of the reached angle (degrees).
        angle: f64,
        /// The sensor's reading of receiver 0.
        value: f64,
    },
    /// Nothing (after moving on).
    Nothing,
}

/// Where a step's randomness comes from, as standard normal draws: the generative model takes
/// them all from one generator; an episode's truth ([`env::PourEnv`]) takes them from separate
/// streams, so that every planner meets the same glasses, biases and actuator errors.
pub trait Noise {
    /// The actuator's error, in units of σ_θ.
    fn actuator(&mut self) -> f64;
    /// The encoder's error, in units of σ_enc.
    fn encoder(&mut self) -> f64;
    /// A reading's fresh noise, in units of the sensor's σ.
    fn reading(&mut self) -> f64;
    /// Receiver `glass`'s bias, in units of σ_b.
    fn bias(&mut self, glass: usize) -> f64;
}

/// Every draw from one generator.
pub struct OneStream<'r, R: ?Sized>(pub &'r mut R);

impl<R: Rng + ?Sized> Noise for OneStream<'_, R> {
    fn actuator(&mut self) -> f64 {
        StandardNormal.sample(self.0)
    }
    fn encoder(&mut self) -> f64 {
        StandardNormal.sample(self.0)
    }
    fn reading(&mut self) -> f64 {
        StandardNormal.sample(self.0)
    }
    fn bias(&mut self, _glass: usize) -> f64 {
        StandardNormal.sample(self.0)
    }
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

    /// The state at the start of an episode whose held glass holds `v0`, receiver 0's sensor
    /// bias being `bias` and match-first's share `share`.
    pub fn start(&self, v0: f64, bias: f64, share: f64) -> PourState {
        PourState {
            v0,
            volume: v0,
            glass: 0,
            pours: 0,
            content: 0.0,
            target: self.scenario.target_on_arrival(v0, v0, 0.0),
            first_content: 0.0,
            bias,
            share,
            angle: 0.0,
        }
    }

    /// Draws V0 from the prior and match-first's share from its range.
    pub fn draw_v0_share<R: Rng + ?Sized>(&self, rng: &mut R) -> (f64, f64) {
        let (lo, hi) = self.scenario.prior_range();
        let v0 = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        let (a, b) = self.scenario.first_share;
        let share = if b > a { rng.random_range(a..=b) } else { a };
        (v0, share)
    }

    /// The action that actually happens: a tilt once the receiver has had its pours moves on.
    pub fn effective(&self, s: &PourState, a: &PourAction) -> PourAction {
        match a {
            PourAction::Tilt(_) if s.pours >= self.scenario.max_pours => PourAction::Next,
            PourAction::Tilt(t) if !t.is_finite() => PourAction::Next,
            other => *other,
        }
    }

    /// Whether `s` is match-first's receiver 0, which the rule pours.
    pub fn is_given_pour(&self, s: &PourState) -> bool {
        self.scenario.task == TaskKind::MatchFirst && s.glass == 0
    }

    /// Match-first's commanded first angle for a glass holding `v0` with share `share`.
    pub fn first_angle(&self, v0: f64, share: f64) -> f64 {
        let k = self.scenario.glasses as f64;
        self.scenario.model.angle_for(v0, share * v0 / k)
    }

    /// The state after moving on from `s`; the next receiver's sensor bias is `bias`.
    pub fn moved_on(&self, s: &PourState, bias: f64) -> PourState {
        let mut n = *s;
        if s.glass == 0 {
            n.first_content = s.content;
        }
        n.glass += 1;
        n.pours = 0;
        n.content = 0.0;
        n.bias = bias;
        n.target = self
            .scenario
            .target_on_arrival(s.v0, s.volume, n.first_content);
        n
    }

    /// The state after a pour of `poured` mL at the reached angle `angle` (overflow of the
    /// receiver is lost).
    pub fn after_pour(&self, s: &PourState, poured: f64, angle: f64) -> PourState {
        let mut n = *s;
        let poured = poured.min(s.volume).max(0.0);
        n.volume = s.volume - poured;
        n.content = (s.content + poured).min(self.scenario.receiver.volume());
        n.pours += 1;
        n.angle = angle;
        n
    }

    /// The angle reached for a command of `angle` and an actuator draw `xi` (in σ_θ), within
    /// `[0, max_tilt]`.
    pub fn reached(&self, angle: f64, xi: f64) -> f64 {
        let m = &self.scenario.model;
        (angle + self.scenario.angle_noise_deg * xi).clamp(0.0, m.max_tilt())
    }

    /// The reading of `content` mL with sensor bias `bias` and a fresh draw `xi` (in σ).
    pub fn read(&self, content: f64, bias: f64, xi: f64) -> f64 {
        let sensor = self.scenario.sensor;
        sensor.expected(&self.scenario.receiver, content) + bias + sensor.sigma() * xi
    }

    /// One step of the task with the pour itself left to `physics`: given the state and the
    /// reached angle, it returns the held glass's and the receiver's volumes after the pour (the
    /// geometric model in [`Generative::step`], the particle scene in an episode's truth).
    pub fn step_with<N, F, E>(
        &self,
        s: &PourState,
        a: &PourAction,
        noise: &mut N,
        mut physics: F,
    ) -> std::result::Result<Step<PourState, PourObs>, E>
    where
        N: Noise + ?Sized,
        F: FnMut(&PourState, f64) -> std::result::Result<(f64, f64), E>,
    {
        let sc = &self.scenario;
        if self.is_terminal(s) {
            return Ok(Step {
                next_state: *s,
                observation: PourObs::Nothing,
                reward: 0.0,
                terminal: true,
            });
        }
        let tilt = |n: &mut N, s: &PourState, commanded: f64, physics: &mut F| {
            let angle = self.reached(commanded, n.actuator());
            let (volume, content) = physics(s, angle)?;
            let mut after = self.after_pour(s, s.volume - volume, angle);
            after.volume = volume;
            after.content = content;
            let value = self.read(after.content, after.bias, n.reading());
            let read_angle = angle + sc.encoder_noise_deg * n.encoder();
            Ok((after, read_angle, value))
        };
        if self.is_given_pour(s) {
            let commanded = self.first_angle(s.v0, s.share);
            let (after, angle, value) = tilt(noise, s, commanded, &mut physics)?;
            let bias = sc.sensor_bias * noise.bias(1);
            let n = self.moved_on(&after, bias);
            return Ok(Step {
                next_state: n,
                observation: PourObs::First {
                    commanded,
                    angle,
                    value,
                },
                reward: 0.0,
                terminal: self.is_terminal(&n),
            });
        }
        Ok(match self.effective(s, a) {
            PourAction::Next => {
                let bias = sc.sensor_bias * noise.bias(s.glass + 1);
                let n = self.moved_on(s, bias);
                Step {
                    next_state: n,
                    observation: PourObs::Nothing,
                    reward: sc.score(s),
                    terminal: self.is_terminal(&n),
                }
            }
            PourAction::Tilt(commanded) => {
                let (n, angle, value) = tilt(noise, s, commanded, &mut physics)?;
                Step {
                    next_state: n,
                    observation: PourObs::Reading { angle, value },
                    reward: -sc.pour_cost,
                    terminal: false,
                }
            }
        })
    }

    /// The geometric pour: the held glass keeps what the model leaves at the reached angle.
    pub fn geometric_pour(&self, s: &PourState, angle: f64) -> (f64, f64) {
        let poured = self
            .scenario
            .model
            .poured(s.volume, angle)
            .min(s.volume)
            .max(0.0);
        (
            s.volume - poured,
            (s.content + poured).min(self.scenario.receiver.volume()),
        )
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
        let (v0, share) = self.draw_v0_share(rng);
        let xi: f64 = StandardNormal.sample(rng);
        self.start(v0, self.scenario.sensor_bias * xi, share)
    }

    fn step<R: Rng + ?Sized>(
        &self,
        s: &PourState,
        a: &PourAction,
        rng: &mut R,
    ) -> Step<PourState, PourObs> {
        let step = self.step_with(s, a, &mut OneStream(rng), |s, angle| {
            Ok::<_, std::convert::Infallible>(self.geometric_pour(s, angle))
        });
        match step {
            Ok(step) => step,
        }
    }

    fn is_terminal(&self, s: &PourState) -> bool {
        s.glass >= self.scenario.glasses
    }
}

/// `exp(−z²/2)` for `z = (x − mean)/sigma`; for `sigma = 0`, 1 at the mean and 0 elsewhere.
fn gauss(x: f64, mean: f64, sigma: f64) -> f64 {
    if sigma > 0.0 {
        let z = (x - mean) / sigma;
        (-0.5 * z * z).exp()
    } else if x == mean {
        1.0
    } else {
        0.0
    }
}

impl ObsWeight for LatentPour {
    /// The Gaussian density (unnormalised) of a reading given the receiver's content and bias
    /// after the pour, times that of the encoders' angle given the reached one; 1 for "nothing"
    /// after moving on. For match-first's given pour the bias of receiver 0 is no longer in the
    /// state, so it is counted as noise (σ² + σ_b²); the exact filter is
    /// [`filter::PourFilter`].
    fn obs_weight(&self, s: &PourState, a: &PourAction, s2: &PourState, o: &PourObs) -> f64 {
        let sc = &self.scenario;
        let sensor = sc.sensor;
        if self.is_given_pour(s) {
            return match o {
                PourObs::First { angle, value, .. } => {
                    let e = sensor.expected(&sc.receiver, s2.first_content);
                    let sigma = sensor.sigma().hypot(sc.sensor_bias);
                    gauss(*value, e, sigma) * gauss(*angle, s2.angle, sc.encoder_noise_deg)
                }
                _ => 0.0,
            };
        }
        match (self.effective(s, a), o) {
            (PourAction::Next, PourObs::Nothing) => 1.0,
            (PourAction::Tilt(_), PourObs::Reading { angle, value }) => {
                let e = sensor.expected(&sc.receiver, s2.content) + s2.bias;
                gauss(*value, e, sensor.sigma()) * gauss(*angle, s2.angle, sc.encoder_noise_deg)
            }
            _ => 0.0,
        }
    }
}

impl TransitionReward for LatentPour {
    fn transition_reward(&self, s: &PourState, a: &PourAction, _s2: &PourState) -> f64 {
        if self.is_terminal(s) || self.is_given_pour(s) {
            return 0.0;
        }
        match self.effective(s, a) {
            PourAction::Next => self.scenario.score(s),
            PourAction::Tilt(_) => -self.scenario.pour_cost,
        }
    }
}

/// The default scenario's model for `task` with `glasses` receivers (for tests).
#[cfg(test)]
pub(crate) fn test_model(task: TaskKind, glasses: usize) -> LatentPour {
    LatentPour::new(Scenario {
        task,
        glasses,
        ..Default::default()
    })
    .expect("the default scenario is valid")
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::rng::rng_for;

    #[test]
    fn an_episode_conserves_water_and_scores_each_receiver() {
        let scenario = Scenario {
            glasses: 3,
            angle_noise_deg: 0.0,
            ..Default::default()
        };
        let m = LatentPour::new(scenario.clone()).unwrap();
        let mut rng = rng_for(1, 0);
        let s = m.start(300.0, 0.0, 0.0);
        assert_eq!(s.target, 100.0);
        // pour exactly a third: tilt to the angle where the glass holds 200 mL
        let angle = scenario.source.angle_for_capacity(200.0);
        let st = m.step(&s, &PourAction::Tilt(angle), &mut rng);
        assert!((st.next_state.content - 100.0).abs() < 1e-6);
        assert!((st.next_state.volume + st.next_state.content - 300.0).abs() < 1e-9);
        assert_eq!(st.reward, -scenario.pour_cost);
        let PourObs::Reading {
            value: r,
            angle: read,
        } = st.observation
        else {
            panic!("a reading")
        };
        assert!(
            (read - angle).abs() < 0.2,
            "the encoders read {read}° for {angle}°"
        );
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
        let s = m.start(200.0, 0.5, 0.0);
        let st = m.step(&s, &PourAction::Tilt(70.0), &mut rng);
        let again = m.step(&st.next_state, &PourAction::Tilt(80.0), &mut rng);
        assert_eq!(again.observation, PourObs::Nothing);
        assert_eq!(again.next_state.glass, 1);
        let n = st.next_state;
        let exact = m
            .scenario()
            .sensor
            .expected(&m.scenario().receiver, n.content)
            + n.bias;
        let read = |value| PourObs::Reading {
            angle: n.angle,
            value,
        };
        let w0 = m.obs_weight(&s, &PourAction::Tilt(70.0), &n, &read(exact));
        let w2 = m.obs_weight(&s, &PourAction::Tilt(70.0), &n, &read(exact + 2.0));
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
        let mut s = m.start(150.0, 0.0, 0.0);
        assert_eq!(s.target, 100.0);
        s = m.after_pour(&s, 100.0, 60.0);
        let n = m.moved_on(&s, 0.0);
        assert_eq!(n.target, 50.0);
        let n2 = m.moved_on(&m.after_pour(&n, 50.0, 80.0), 0.0);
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
                    angle_noise_deg: -0.1,
                    ..Default::default()
                },
                "angle_noise_deg",
            ),
            (
                Scenario {
                    sensor_bias: f64::NAN,
                    ..Default::default()
                },
                "sensor_bias",
            ),
        ] {
            let err = LatentPour::new(bad).unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
    }

    proptest::proptest! {
        /// After every tilt the held glass holds no more than the glass keeps at the angle it
        /// reached, so a second tilt to that angle pours nothing.
        #[test]
        fn a_glass_never_holds_more_than_it_can_at_the_angle_reached(
            v0 in 0.0f64..=1.0,
            angles in proptest::collection::vec(0.0f64..95.0, 1..12),
            seed in 0u64..1000,
        ) {
            let m = LatentPour::new(Scenario { max_pours: 16, ..Default::default() }).unwrap();
            let glass = m.scenario().source;
            let mut rng = rng_for(seed, 0);
            let mut s = m.start(v0 * glass.volume(), 0.0, 0.0);
            for a in angles {
                let st = m.step(&s, &PourAction::Tilt(a), &mut rng);
                let n = st.next_state;
                proptest::prop_assert!(n.volume <= glass.capacity(n.angle) + 1e-9,
                    "holds {} at {}°, capacity {}", n.volume, n.angle, glass.capacity(n.angle));
                let again = m.geometric_pour(&n, n.angle);
                proptest::prop_assert!((again.0 - n.volume).abs() < 1e-9);
                s = n;
            }
        }
    }
}
