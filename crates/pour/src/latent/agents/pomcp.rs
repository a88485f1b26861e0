//! POMCP on the pouring task made finite: a grid of angles and "next", readings binned at the
//! sensor's σ (the encoders' angle is left out of the bins), with the exact-shortfall rollout.

use barkeep_pomdp::rng::{mix64, rng_for, SimRng};
use barkeep_pomdp::sim::Agent;
use barkeep_pomdp::{DiscreteActions, Generative};
use barkeep_pomdp_solvers::online::pomcp::{Pomcp, PomcpConfig};
use barkeep_pomdp_solvers::online::{PlannerRng, RolloutPolicy};
use rand::Rng;

use super::pomcpow::PourRollout;
use super::{horizon, PlannerConfig};
use crate::error::{PourError, Result};
use crate::latent::filter::{PourBelief, PourFilter};
use crate::latent::{LatentPour, PourAction, PourObs, PourState};

/// The pouring task with a finite action set (a grid of angles and "next") and binned readings.
pub struct BinnedPour<'m> {
    model: &'m LatentPour,
    angles: Vec<f64>,
    bin: f64,
}

impl<'m> BinnedPour<'m> {
    /// Angles every `step_deg` from 0° to 90° (the last action is "next").
    pub fn new(model: &'m LatentPour, step_deg: f64) -> Self {
        let n = (90.0 / step_deg).round().max(1.0) as usize;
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
            PourObs::Reading { value, .. } | PourObs::First { value, .. } => {
                (value / self.bin).floor() as i64
            }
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
pub struct BinnedRollout<'m> {
    binned: &'m BinnedPour<'m>,
    inner: PourRollout<'m>,
}

impl RolloutPolicy<PourState, usize> for BinnedRollout<'_> {
    fn action(&mut self, s: &PourState, rng: &mut PlannerRng) -> usize {
        let a = self.inner.action(s, rng);
        self.binned.index(&a)
    }
}

/// POMCP as a pouring agent. Beside POMCP's own particles it keeps the exact grid belief: when
/// POMCP's particles cannot explain a reading (particle depletion, as its rejection sampling on
/// binned readings can), it restarts from a sample of that belief instead of failing.
pub struct PomcpAgent<'m> {
    binned: &'m BinnedPour<'m>,
    planner: Pomcp<'m, BinnedPour<'m>, BinnedRollout<'m>>,
    config: PomcpConfig,
    filter: PourFilter<'m>,
    belief: PourBelief,
    rng: SimRng,
    restarts: u64,
}

impl<'m> PomcpAgent<'m> {
    /// The agent on `binned`.
    pub fn new(binned: &'m BinnedPour<'m>, c: &PlannerConfig, seed: u64) -> Result<Self> {
        let model = binned.model;
        let config = PomcpConfig {
            max_depth: horizon(model),
            exploration: 20.0,
            budget: c.budget(),
            initial_particles: c.particles,
            min_particles: c.particles / 4,
            seed,
            ..Default::default()
        };
        let rollout = BinnedRollout {
            binned,
            inner: PourRollout::new(model),
        };
        let planner = Pomcp::new(binned, config.clone(), rollout).map_err(PourError::from)?;
        let filter = PourFilter::new(model, c.particles)?;
        Ok(PomcpAgent {
            binned,
            planner,
            config,
            belief: filter.prior(),
            filter,
            rng: rng_for(seed, 17),
            restarts: 0,
        })
    }

    /// Restarts POMCP from a sample of the grid belief.
    fn restart(&mut self) -> Result<()> {
        self.restarts += 1;
        let b = self.belief.sampled(&self.filter, &mut self.rng);
        let n = self.config.initial_particles.max(1);
        let total: f64 = b.weights.iter().sum();
        let mut particles = Vec::with_capacity(n);
        // systematic resampling
        let step = total / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut acc = 0.0;
        let mut i = 0;
        for _ in 0..n {
            while i + 1 < b.weights.len() && acc + b.weights[i] < u {
                acc += b.weights[i];
                i += 1;
            }
            particles.push(b.particles[i]);
            u += step;
        }
        let config = PomcpConfig {
            seed: mix64(self.config.seed ^ self.restarts),
            ..self.config.clone()
        };
        let rollout = BinnedRollout {
            binned: self.binned,
            inner: PourRollout::new(self.binned.model),
        };
        self.planner = Pomcp::with_particles(self.binned, config, rollout, particles)
            .map_err(PourError::from)?;
        Ok(())
    }
}

impl Agent<PourAction, PourObs> for PomcpAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let (a, _) = self.planner.search().map_err(PourError::from)?;
        Ok(self.binned.action(a))
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        self.belief = self.filter.step(&self.belief, a, o)?;
        match self
            .planner
            .update(&self.binned.index(a), &self.binned.bin_of(o))
        {
            Ok(()) => Ok(()),
            Err(barkeep_pomdp_solvers::SolverError::Pomdp(
                barkeep_pomdp::PomdpError::ParticleDepletion { .. },
            )) => self.restart(),
            Err(e) => Err(e.into()),
        }
    }
}
