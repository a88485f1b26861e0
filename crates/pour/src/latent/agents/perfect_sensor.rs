//! The perfect-sensor reference: V0 is hidden, but readings and reached angles are exact (the
//! environment shows it the episode with
//! [`Sensing::Exact`](crate::latent::env::Sensing::Exact)). Until a pour comes out it knows only
//! the prior, cut by every tilt that poured nothing (the glass held no more than it keeps at that
//! angle), and probes by the greedy rule on that belief; the first pour that comes out reveals V0
//! exactly (the pour the model gives at the reached angle is increasing in the volume held, so it
//! is inverted), and from then on it is the known-V0 optimum. It shows what the sensor's noise
//! and bias cost; the greedy rule's probe is not optimal, so it is a reference, not a floor.

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;

use super::greedy::greedy_action;
use super::optimum::{OptimumAgent, SeenState};
use super::PlannerConfig;
use crate::error::{PourError, Result};
use crate::latent::filter::{PourBelief, PourFilter};
use crate::latent::{LatentPour, PourAction, PourObs};

/// The perfect-sensor agent.
pub struct PerfectSensorAgent<'m> {
    model: &'m LatentPour,
    config: PlannerConfig,
    belief: PourBelief,
    known: Option<OptimumAgent<'m>>,
}

impl<'m> PerfectSensorAgent<'m> {
    /// The agent, its prior on `config.particles` grid points.
    pub fn new(model: &'m LatentPour, config: PlannerConfig) -> Result<Self> {
        let belief = PourFilter::new(model, config.particles)?.prior();
        Ok(PerfectSensorAgent {
            model,
            config,
            belief,
            known: None,
        })
    }

    fn to_ml(&self, value: f64) -> f64 {
        let sc = self.model.scenario();
        sc.sensor.to_ml(&sc.receiver, value)
    }

    /// The volume a glass held before a tilt to `angle` poured `poured` mL (bisection on the
    /// model's pour, increasing in the volume).
    fn held_before(&self, angle: f64, poured: f64) -> f64 {
        let m = &self.model.scenario().model;
        let (mut lo, mut hi) = (poured, self.model.scenario().source.volume());
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if m.poured(mid, angle) < poured {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo < 1e-10 {
                break;
            }
        }
        0.5 * (lo + hi)
    }
}

impl Agent<PourAction, PourObs> for PerfectSensorAgent<'_> {
    type Error = PourError;

    fn act(&mut self, rng: &mut SimRng) -> Result<PourAction> {
        if let Some(known) = &mut self.known {
            return known.act(rng);
        }
        Ok(greedy_action(
            self.model,
            &self.belief.particles,
            &self.belief.weights,
            &self.config,
        ))
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, rng: &mut SimRng) -> Result<()> {
        if let Some(known) = &mut self.known {
            return known.observe(a, o, rng);
        }
        let s0 = self.belief.particles[0];
        match *o {
            PourObs::First { angle, value, .. } => {
                let c0 = self.to_ml(value);
                let v0 = self.held_before(angle, c0);
                let seen = SeenState {
                    glass: 1,
                    pours: 0,
                    arrival: v0 - c0,
                    content: 0.0,
                };
                self.known = Some(OptimumAgent::resume(self.model, v0, c0, seen)?);
            }
            PourObs::Reading { angle, value } => {
                let c = self.to_ml(value);
                if c > 1e-9 {
                    // the first pour that came out (nothing did before, or V0 would be known):
                    // the glass held V0 until this tilt
                    let v0 = self.held_before(angle, c);
                    let seen = SeenState {
                        glass: s0.glass,
                        pours: s0.pours + 1,
                        arrival: v0,
                        content: c,
                    };
                    self.known = Some(OptimumAgent::resume(self.model, v0, 0.0, seen)?);
                } else {
                    // nothing came out: every fill that would have poured is ruled out
                    let m = &self.model.scenario().model;
                    let mut total = 0.0;
                    for (s, w) in self
                        .belief
                        .particles
                        .iter_mut()
                        .zip(&mut self.belief.weights)
                    {
                        if m.poured(s.volume, angle) > 1e-9 {
                            *w = 0.0;
                        }
                        s.pours += 1;
                        s.angle = angle;
                        total += *w;
                    }
                    if total <= 0.0 {
                        return Err(PourError::invalid(
                            "perfect-sensor reference",
                            format!("no fill in the prior pours nothing at {angle}°"),
                        ));
                    }
                    self.belief.weights.iter_mut().for_each(|w| *w /= total);
                }
            }
            PourObs::Nothing => {
                for s in &mut self.belief.particles {
                    *s = self.model.moved_on(s, 0.0);
                }
            }
        }
        Ok(())
    }
}
