//! The anytime executor: runs a [`Solver`] until a stopping condition holds and tells observers
//! about every iteration. Every stop is clean: the solver's best policy so far stays available.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::error::{Result, SolverError};
use crate::solver::{Solver, Stats};

/// Why the run stopped (the report's `termination`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Termination {
    /// The gap at the initial belief reached the target precision.
    Precision,
    /// The CPU-time budget ran out.
    Timeout,
    /// The memory budget would have been exceeded.
    Memory,
    /// The user interrupted (Ctrl-C).
    Interrupt,
    /// The iteration cap was reached.
    Iterations,
    /// The solver converged by its own criterion while the gap stays open (PBVI and Perseus,
    /// whose upper bound is fixed: the lower bound stopped rising by more than the precision).
    Converged,
}

/// How far the lower bound may pass the upper one (rounding) before the run is an error:
/// `1e-7 · (1 + |upper|)`.
pub fn crossing_tolerance(upper: f64) -> f64 {
    1e-7 * (1.0 + upper.abs())
}

/// When to stop. Unset limits do not apply; the precision target always does.
#[derive(Debug, Clone, Default)]
pub struct StopConditions {
    /// Stop when `upper − lower ≤ precision` at the initial belief.
    pub precision: f64,
    /// CPU seconds of the whole process, as pomdpsol counts them.
    pub timeout_cpu_s: Option<f64>,
    /// Resident memory budget in MB; the run stops before the next iteration could exceed it.
    pub memory_mb: Option<f64>,
    /// The most iterations.
    pub max_iterations: Option<u64>,
    /// Set from another thread (a Ctrl-C handler) to stop after the current iteration.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Count CPU time from the start of the process (reading the model and initialising the
    /// bounds included), not from the start of the run. The CLI sets this, so that `--timeout`
    /// is a budget for the whole solve.
    pub cpu_from_process_start: bool,
}

impl StopConditions {
    /// Checks the limits.
    pub fn validate(&self) -> Result<()> {
        if !(self.precision > 0.0 && self.precision.is_finite()) {
            return Err(SolverError::invalid(
                "precision",
                format!("{} must be a positive number", self.precision),
            ));
        }
        if let Some(t) = self.timeout_cpu_s {
            if !(t > 0.0 && t.is_finite()) {
                return Err(SolverError::invalid(
                    "timeout",
                    format!("{t} must be a positive number of seconds"),
                ));
            }
        }
        if let Some(m) = self.memory_mb {
            if !(m > 0.0 && m.is_finite()) {
                return Err(SolverError::invalid(
                    "memory budget",
                    format!("{m} must be a positive number of MB"),
                ));
            }
        }
        Ok(())
    }
}

/// One row of progress: the columns SARSOP prints, and times.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Progress {
    /// Iterations so far.
    pub iteration: u64,
    /// CPU seconds of the process since the run started (or since the process started, see
    /// [`StopConditions::cpu_from_process_start`]).
    pub cpu_s: f64,
    /// Wall seconds since the run started.
    pub wall_s: f64,
    /// The solver's counters and bounds.
    #[serde(flatten)]
    pub stats: Stats,
    /// `upper − lower`.
    pub gap: f64,
    /// Resident memory of the process in MB (when the platform tells).
    pub rss_mb: Option<f64>,
}

/// Receives every iteration's progress; may look at the solver (to write a snapshot).
pub trait Observer {
    /// Called after each iteration and once more at the end (`last = true`).
    fn observe(&mut self, progress: &Progress, solver: &dyn Solver, last: bool) -> Result<()>;
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outcome {
    /// Why it stopped.
    pub termination: Termination,
    /// The last progress row.
    pub progress: Progress,
}

/// The share of a memory budget at which a run stops: between iterations here, and inside a long
/// step for callers whose [`Cancel`](barkeep_pomdp::bounds::Cancel) watches the budget, so that
/// the next step cannot pass it.
pub const MEMORY_MARGIN: f64 = 0.95;

/// Resident set size of this process in MB, from `/proc/self/statm` (Linux).
pub fn rss_mb() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: f64 = text.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096.0 / 1e6)
}

/// Runs `solver` until a condition in `stop` holds.
pub fn run(
    solver: &mut dyn Solver,
    stop: &StopConditions,
    observers: &mut [&mut dyn Observer],
) -> Result<Outcome> {
    stop.validate()?;
    let wall = Instant::now();
    let cpu = cpu_time::ProcessTime::now();
    let cpu_origin = if stop.cpu_from_process_start {
        0.0
    } else {
        cpu.as_duration().as_secs_f64()
    };
    let mut iteration = 0;
    let mut last_growth = 0.0f64;
    let mut prev_rss = rss_mb();
    let progress = |iteration, solver: &dyn Solver| {
        let stats = solver.stats();
        Progress {
            iteration,
            cpu_s: cpu_time::ProcessTime::now().as_duration().as_secs_f64() - cpu_origin,
            wall_s: wall.elapsed().as_secs_f64(),
            stats,
            gap: stats.upper - stats.lower,
            rss_mb: rss_mb(),
        }
    };
    let termination = loop {
        let p = progress(iteration, &*solver);
        let tolerance = crossing_tolerance(p.stats.upper);
        if p.stats.lower > p.stats.upper + tolerance {
            return Err(SolverError::BoundsCrossed {
                lower: p.stats.lower,
                upper: p.stats.upper,
                tolerance,
            });
        }
        if p.gap <= stop.precision {
            break Termination::Precision;
        }
        if iteration > 0 && solver.converged(stop.precision) {
            break Termination::Converged;
        }
        if stop
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            break Termination::Interrupt;
        }
        if stop.timeout_cpu_s.is_some_and(|t| p.cpu_s >= t) {
            break Termination::Timeout;
        }
        if stop.max_iterations.is_some_and(|n| iteration >= n) {
            break Termination::Iterations;
        }
        if let (Some(budget), Some(rss)) = (stop.memory_mb, p.rss_mb) {
            // stop before the next iteration, at the pace memory has been growing, could pass it
            // (or once within the margin of it: a long step may have stopped early to stay inside)
            let jump = solver.next_iteration_bytes() as f64 / 1e6;
            if rss + (last_growth.max(0.0) * 2.0).max(jump) >= budget
                || rss >= MEMORY_MARGIN * budget
            {
                break Termination::Memory;
            }
        }
        solver.next_iter()?;
        iteration += 1;
        let after = progress(iteration, &*solver);
        if let (Some(a), Some(b)) = (after.rss_mb, prev_rss) {
            last_growth = last_growth.max(a - b);
        }
        prev_rss = after.rss_mb;
        for o in observers.iter_mut() {
            o.observe(&after, &*solver, false)?;
        }
    };
    let p = progress(iteration, &*solver);
    for o in observers.iter_mut() {
        o.observe(&p, &*solver, true)?;
    }
    Ok(Outcome {
        termination,
        progress: p,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::policy::{AlphaVector, AlphaVectorPolicy};

    /// A solver whose bounds cross after `cross_at` iterations.
    struct Crossing {
        iterations: u64,
        cross_at: u64,
    }

    impl Solver for Crossing {
        fn name(&self) -> &'static str {
            "crossing"
        }
        fn next_iter(&mut self) -> Result<()> {
            self.iterations += 1;
            Ok(())
        }
        fn stats(&self) -> Stats {
            let crossed = self.iterations >= self.cross_at;
            Stats {
                trials: self.iterations,
                backups: 0,
                lower: if crossed { 2.0 } else { 0.0 },
                upper: 1.0,
                alphas: 1,
                beliefs: 0,
                memory_bytes: 0,
            }
        }
        fn policy(&self) -> AlphaVectorPolicy {
            AlphaVectorPolicy::new(
                1,
                1,
                vec![AlphaVector {
                    action: 0,
                    values: vec![0.0],
                }],
            )
            .unwrap()
        }
    }

    #[test]
    fn crossed_bounds_are_an_error_not_a_zero_gap() {
        let stop = StopConditions {
            precision: 1e-3,
            max_iterations: Some(10),
            ..Default::default()
        };
        let mut s = Crossing {
            iterations: 0,
            cross_at: 3,
        };
        match run(&mut s, &stop, &mut []) {
            Err(SolverError::BoundsCrossed { lower, upper, .. }) => {
                assert_eq!((lower, upper), (2.0, 1.0));
            }
            other => panic!("{other:?}"),
        }
        assert!(!SolverError::BoundsCrossed {
            lower: 2.0,
            upper: 1.0,
            tolerance: 0.0
        }
        .is_bad_input());
        // bounds that meet within rounding are not crossed
        assert!(crossing_tolerance(19.37) > 1e-7);
    }
}
