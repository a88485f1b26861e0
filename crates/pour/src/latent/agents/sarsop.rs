//! The offline policy of the SARSOP-class solver on the discretised model ([`DiscretePour`]),
//! following that model's exact belief. The tabular model counts each receiver's sensor bias as
//! extra reading noise (σ² + σ_b²), its own approximation.

use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;

use crate::error::{PourError, Result};
use crate::latent::tabular::DiscretePour;
use crate::latent::{PourAction, PourObs};

/// The offline policy as an agent.
pub struct SarsopAgent<'m> {
    discrete: &'m DiscretePour,
    policy: &'m AlphaVectorPolicy,
    belief: Vec<f64>,
}

impl<'m> SarsopAgent<'m> {
    /// The agent following `policy` on `discrete`'s beliefs.
    pub fn new(discrete: &'m DiscretePour, policy: &'m AlphaVectorPolicy) -> Self {
        SarsopAgent {
            discrete,
            policy,
            belief: discrete.initial_belief(),
        }
    }

    fn update(&mut self, a: &PourAction, o: &PourObs) -> Result<()> {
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

impl Agent<PourAction, PourObs> for SarsopAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let a = self.policy.action(&self.belief);
        Ok(self
            .discrete
            .effective(&self.belief, self.discrete.action(a)))
    }

    fn observe(&mut self, a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        if let PourObs::First { commanded, .. } = o {
            self.update(&PourAction::Tilt(*commanded), o)?;
            return self.update(&PourAction::Next, &PourObs::Nothing);
        }
        self.update(a, o)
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
