//! Stopping a long command: SIGINT, SIGTERM and SIGHUP ask for a clean stop (the work so far is
//! written); a second signal ends the process at once (exit 130). A CPU-time deadline is checked
//! through the same function, so the bound iterations and the solvers' initialisation, which take
//! a [`Cancel`], stop on either.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use barkeep_pomdp::bounds::Cancel;

static REQUESTED: AtomicBool = AtomicBool::new(false);
/// The CPU-time deadline in microseconds of process CPU time (`u64::MAX`: none).
static DEADLINE_US: AtomicU64 = AtomicU64::new(u64::MAX);
/// The resident-memory budget in kB (`u64::MAX`: none).
static BUDGET_KB: AtomicU64 = AtomicU64::new(u64::MAX);

use barkeep_pomdp_solvers::executor::MEMORY_MARGIN;

/// Installs the handler (once per process) and returns the flag it sets, for the executor.
pub fn install() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let _ = ctrlc::set_handler(move || {
        if REQUESTED.swap(true, Ordering::SeqCst) {
            // the second signal: the user does not want to wait for the clean stop
            std::process::exit(130);
        }
        f.store(true, Ordering::SeqCst);
        crate::out::note(
            "barkeep: stopping after the current step and writing what there is (a second signal ends at once)",
        );
    });
    flag
}

/// Sets the CPU-time deadline (seconds of process CPU time).
pub fn set_deadline(cpu_s: Option<f64>) {
    let us = cpu_s.map_or(u64::MAX, |s| (s * 1e6).min(u64::MAX as f64 / 2.0) as u64);
    DEADLINE_US.store(us, Ordering::SeqCst);
}

/// Sets the memory budget (MB) that [`cancel`] watches.
pub fn set_memory_budget(mb: f64) {
    BUDGET_KB.store((mb * 1000.0 * MEMORY_MARGIN) as u64, Ordering::SeqCst);
}

/// Process CPU seconds so far.
pub fn cpu_s() -> f64 {
    cpu_time::ProcessTime::now().as_duration().as_secs_f64()
}

/// Whether a signal asked to stop.
pub fn interrupted() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

fn check() -> bool {
    interrupted()
        || {
            let d = DEADLINE_US.load(Ordering::Relaxed);
            d != u64::MAX && cpu_s() * 1e6 >= d as f64
        }
        || {
            let b = BUDGET_KB.load(Ordering::Relaxed);
            b != u64::MAX
                && barkeep_pomdp_solvers::executor::rss_mb()
                    .is_some_and(|mb| mb * 1000.0 >= b as f64)
        }
}

/// A [`Cancel`] that fires on a signal, past the deadline, or near the memory budget.
pub fn cancel() -> Cancel {
    Cancel(Some(check))
}
