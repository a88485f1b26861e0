//! What the solver tests share.

use barkeep_pomdp_solvers::executor::{Observer, Progress};
use barkeep_pomdp_solvers::{Result, Solver};

/// Checks lower ≤ upper after every iteration, and counts the iterations.
pub struct Ordered(pub u64);

impl Observer for Ordered {
    fn observe(&mut self, p: &Progress, _: &dyn Solver, _: bool) -> Result<()> {
        assert!(
            p.stats.lower <= p.stats.upper + 1e-9,
            "iteration {}: lower {} > upper {}",
            p.iteration,
            p.stats.lower,
            p.stats.upper
        );
        self.0 += 1;
        Ok(())
    }
}
