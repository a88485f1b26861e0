//! The truth of one pouring episode as a kernel [`Environment`]: the hidden fill, the receivers'
//! sensor biases and the actuator's errors, drawn from the episode's seed, and a [`World`] that
//! does the pouring (the geometry or the particle scene).
//!
//! Every planner meets the same episode: V0, match-first's share and the biases come from one
//! stream of the episode's seed, the actuator's and encoder's errors (the `i`-th pour's) from a
//! second and the sensor's fresh noise from a third, whatever the planner does.

use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::sim::{EnvStep, Environment};
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use super::world::World;
use super::{LatentPour, Noise, PourAction, PourObs, PourState, TaskKind};
use crate::error::{PourError, Result};

/// What an episode draws before it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSetup {
    /// The hidden initial volume (mL).
    pub v0: f64,
    /// Match-first's share of V0/K for receiver 0.
    pub share: f64,
    /// Each receiver's bias in units of σ_b.
    pub biases: Vec<f64>,
    actuator: SimRng,
    sensor: SimRng,
}

impl EpisodeSetup {
    /// The setup of the episode with seed `seed`.
    pub fn draw(model: &LatentPour, seed: u64) -> Self {
        let mut rng = rng_for(seed, 0);
        let (v0, share) = model.draw_v0_share(&mut rng);
        let biases = (0..model.scenario().glasses)
            .map(|_| StandardNormal.sample(&mut rng))
            .collect();
        EpisodeSetup {
            v0,
            share,
            biases,
            actuator: rng_for(seed, 1),
            sensor: rng_for(seed, 2),
        }
    }
}

/// How the environment shows the episode to the agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensing {
    /// The scenario's sensor: biased, noisy readings and the encoders' noise.
    Noisy,
    /// Exact readings and exact reached angles (the references).
    Exact,
}

struct Streams<'a> {
    setup: &'a mut EpisodeSetup,
    exact: bool,
}

impl Noise for Streams<'_> {
    fn actuator(&mut self) -> f64 {
        StandardNormal.sample(&mut self.setup.actuator)
    }
    fn encoder(&mut self) -> f64 {
        let x: f64 = StandardNormal.sample(&mut self.setup.actuator);
        if self.exact {
            0.0
        } else {
            x
        }
    }
    fn reading(&mut self) -> f64 {
        let x: f64 = StandardNormal.sample(&mut self.setup.sensor);
        if self.exact {
            0.0
        } else {
            x
        }
    }
    fn bias(&mut self, glass: usize) -> f64 {
        if self.exact {
            0.0
        } else {
            self.setup.biases.get(glass).copied().unwrap_or(0.0)
        }
    }
}

/// One episode's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The hidden initial volume (mL).
    pub v0: f64,
    /// Each receiver's target (mL).
    pub targets: Vec<f64>,
    /// What each receiver got (mL).
    pub contents: Vec<f64>,
    /// Each scored receiver's error (% of its target); match-first does not score receiver 0.
    pub errors_pct: Vec<f64>,
    /// Tilts the planner made (match-first's given pour not counted).
    pub pours: usize,
}

/// The truth of one episode.
pub struct PourEnv<'m, W> {
    model: &'m LatentPour,
    world: W,
    state: PourState,
    setup: EpisodeSetup,
    exact: bool,
    arrival: Vec<f64>,
    pours: usize,
}

impl<'m, W: World> PourEnv<'m, W> {
    /// The episode of `setup` in `world` (whose held glass holds the setup's V0, or as near as
    /// its physics allows: the world's initial volume is the truth).
    pub fn new(model: &'m LatentPour, world: W, setup: EpisodeSetup, sensing: Sensing) -> Self {
        let exact = sensing == Sensing::Exact;
        let v0 = world.initial_volume();
        let bias = if exact {
            0.0
        } else {
            model.scenario().sensor_bias * setup.biases.first().copied().unwrap_or(0.0)
        };
        let state = model.start(v0, bias, setup.share);
        let mut arrival = vec![0.0; model.scenario().glasses];
        arrival[0] = v0;
        PourEnv {
            model,
            world,
            state,
            setup,
            exact,
            arrival,
            pours: 0,
        }
    }

    /// The hidden state now.
    pub fn state(&self) -> &PourState {
        &self.state
    }

    /// The world.
    pub fn world(&self) -> &W {
        &self.world
    }

    /// What the episode gave (so far).
    pub fn outcome(&self) -> Outcome {
        let sc = self.model.scenario();
        let k = sc.glasses;
        let v0 = self.world.initial_volume();
        let contents = self.world.contents().to_vec();
        let targets: Vec<f64> = (0..k)
            .map(|g| match sc.task {
                TaskKind::EqualSplit => v0 / k as f64,
                TaskKind::FixedServing => sc.serving_ml.min(self.arrival[g]),
                TaskKind::MatchFirst => contents[0],
            })
            .collect();
        let errors_pct = (sc.first_planned_glass()..k)
            .map(|g| sc.error_pct(contents[g], targets[g]))
            .collect();
        Outcome {
            v0,
            targets,
            contents,
            errors_pct,
            pours: self.pours,
        }
    }
}

impl<W: World> Environment for PourEnv<'_, W> {
    type Action = PourAction;
    type Observation = PourObs;
    type Error = PourError;

    fn discount(&self) -> f64 {
        1.0
    }

    fn is_terminal(&self) -> bool {
        barkeep_pomdp::Generative::is_terminal(self.model, &self.state)
    }

    fn step(&mut self, action: &PourAction, _rng: &mut SimRng) -> Result<EnvStep<PourObs>> {
        let max_tilt = self.model.scenario().model.max_tilt();
        let action = match *action {
            PourAction::Tilt(t) if !t.is_finite() => {
                return Err(PourError::invalid(
                    "planner",
                    format!("it chose the angle {t}"),
                ))
            }
            PourAction::Tilt(t) => PourAction::Tilt(t.clamp(0.0, max_tilt)),
            PourAction::Next => PourAction::Next,
        };
        let given = self.model.is_given_pour(&self.state);
        let world = &mut self.world;
        let mut noise = Streams {
            setup: &mut self.setup,
            exact: self.exact,
        };
        let mut tilted = false;
        let step = self
            .model
            .step_with(&self.state, &action, &mut noise, |s, angle| {
                tilted = true;
                world.pour(s.glass, angle)?;
                Ok::<_, PourError>((world.remaining(), world.contents()[s.glass]))
            })?;
        if tilted && !given {
            self.pours += 1;
        }
        let n = step.next_state;
        if n.glass != self.state.glass && n.glass < self.arrival.len() {
            self.arrival[n.glass] = self.world.remaining();
        }
        self.state = n;
        Ok(EnvStep {
            observation: step.observation,
            reward: step.reward,
            terminal: step.terminal,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::world::GeometricWorld;
    use crate::latent::Scenario;

    #[test]
    fn re_reading_a_receiver_averages_the_noise_but_keeps_the_bias() {
        let model = LatentPour::new(Scenario {
            max_pours: 16,
            ..Default::default()
        })
        .unwrap();
        let mut rng = rng_for(0, 0);
        // an episode whose first receiver's bias is over 2.5 σ_b
        let seed = (0..5000)
            .find(|&s| EpisodeSetup::draw(&model, s).biases[0] > 2.5)
            .unwrap();
        let setup = EpisodeSetup::draw(&model, seed);
        let bias = model.scenario().sensor_bias * setup.biases[0];
        let world = GeometricWorld::new(&model, setup.v0);
        let mut env = PourEnv::new(&model, world, setup, Sensing::Noisy);
        let mut sum = 0.0;
        let reads = 16;
        for _ in 0..reads {
            // a tilt to 0° pours nothing, so each is one more reading of the empty receiver
            let st = env.step(&PourAction::Tilt(0.0), &mut rng).unwrap();
            assert_eq!(
                st.reward,
                -model.scenario().pour_cost,
                "reading is never free"
            );
            let PourObs::Reading { value, .. } = st.observation else {
                panic!("{:?}", st.observation)
            };
            sum += value;
        }
        let mean = sum / reads as f64;
        let sigma = model.scenario().sensor.sigma();
        // the mean of 16 readings of an empty receiver is its bias, to ±4 σ/√16, not 0
        assert!((mean - bias).abs() < sigma, "{mean} vs {bias}");
        assert!(mean > 0.0, "the bias survives averaging: {mean}");
        assert_eq!(env.outcome().pours, reads);
    }
}
