//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// `../shared/benchmarks` beside the project (or `$BARKEEP_BENCHMARKS`), or `None` with a clear
/// note on stderr that the calling test skipped.
pub fn shared_benchmarks(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED {test}: {} is absent (set BARKEEP_BENCHMARKS to the folder of shared benchmark models)", dir.display());
        None
    }
}

/// The QMDP and FIB upper bounds of `m` at its initial belief, computed to `tolerance`.
pub fn qmdp_and_fib_at_b0(m: &barkeep_pomdp::TabularPomdp, tolerance: f64) -> (f64, f64) {
    use barkeep_pomdp::bounds::{fib_upper_bound, qmdp_upper_bound, BoundOptions, BoundResult};
    let opts = BoundOptions {
        tolerance,
        ..BoundOptions::default()
    };
    let b0 = m.initial_belief();
    let at_b0 = |r: BoundResult| {
        r.policy
            .vectors()
            .iter()
            .map(|a| a.values.iter().zip(b0).map(|(x, p)| x * p).sum::<f64>())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    (
        at_b0(qmdp_upper_bound(m, &opts).unwrap()),
        at_b0(fib_upper_bound(m, &opts).unwrap()),
    )
}
