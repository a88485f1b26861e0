//! The prior-mean guess: one pour per receiver computed from the prior mean V0 by the scenario's
//! pouring model, open loop (it assumes every pour went as commanded and ignores the sensor) —
//! what no estimation at all gives.

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;
use barkeep_pomdp::Generative;

use crate::error::{PourError, Result};
use crate::latent::{LatentPour, PourAction, PourObs, PourState};

/// The prior-mean agent.
pub struct PriorAgent<'m> {
    model: &'m LatentPour,
    state: PourState,
}

impl<'m> PriorAgent<'m> {
    /// The agent, believing V0 is the prior's mean.
    pub fn new(model: &'m LatentPour) -> Self {
        let (lo, hi) = model.scenario().prior_range();
        let (a, b) = model.scenario().first_share;
        PriorAgent {
            model,
            state: model.start(0.5 * (lo + hi), 0.0, 0.5 * (a + b)),
        }
    }

    fn pour(&self, s: &PourState, angle: f64) -> PourState {
        let (volume, content) = self.model.geometric_pour(s, angle);
        let mut n = self.model.after_pour(s, s.volume - volume, angle);
        n.content = content;
        n
    }
}

impl Agent<PourAction, PourObs> for PriorAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let s = &self.state;
        if s.pours > 0 || self.model.is_terminal(s) {
            return Ok(PourAction::Next);
        }
        let want = (s.target - s.content).max(0.0);
        Ok(PourAction::Tilt(
            self.model.scenario().model.angle_for(s.volume, want),
        ))
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        self.state = match (a, o) {
            (_, PourObs::First { commanded, .. }) => {
                let after = self.pour(&self.state, *commanded);
                self.model.moved_on(&after, 0.0)
            }
            (PourAction::Tilt(angle), _) => self.pour(&self.state, *angle),
            (PourAction::Next, _) => self.model.moved_on(&self.state, 0.0),
        };
        Ok(())
    }
}
