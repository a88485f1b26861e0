//! What the solver tests share.
#![allow(dead_code)]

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

/// `../shared/benchmarks` beside the project (or `$BARKEEP_BENCHMARKS`), or `None` with a clear
/// note on stderr that the calling test skipped.
#[allow(dead_code)]
pub fn shared_benchmarks(test: &str) -> Option<std::path::PathBuf> {
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED {test}: {} is absent (set BARKEEP_BENCHMARKS to the folder of shared benchmark models)", dir.display());
        None
    }
}
