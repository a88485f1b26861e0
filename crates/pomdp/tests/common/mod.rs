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
