//! One call for every offline solver: [`solve`]`(&config, &model) -> (policy, report)`, the shape
//! of a solver toolkit's entry point (pomdp-solve's and APPL's command lines, POMDPs.jl's
//! `solve(solver, pomdp)`). The pieces are public too, for callers that watch the run
//! ([`point_based`] and [`run_point_based`], with [`Observer`]s) or that only want a bound
//! ([`bound_policy`]).
//!
//! ```
//! use barkeep_pomdp::gen::Builtin;
//! use barkeep_pomdp_solvers::solve::{solve, Algorithm, SolveConfig};
//!
//! let tiger = Builtin::Tiger.build().unwrap();
//! let config = SolveConfig {
//!     algorithm: Algorithm::Sarsop,
//!     precision: 1e-2,
//!     ..SolveConfig::default()
//! };
//! let (policy, report) = solve(&config, &tiger).unwrap();
//! assert!(report.gap.unwrap() <= 1e-2);
//! let v = policy.value(tiger.initial_belief());
//! assert!((v - 19.37).abs() < 0.05, "{v}");
//! ```

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use barkeep_pomdp::bounds::{
    blind_lower_bound, fib_upper_bound, qmdp_upper_bound, BoundOptions, Cancel,
};
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::TabularPomdp;
use serde::Serialize;

use crate::error::{Result, SolverError};
use crate::executor::{run, Observer, StopConditions, Termination};
use crate::pbvi::{Pbvi, PbviConfig};
use crate::perseus::{Perseus, PerseusConfig};
use crate::sarsop::{Sarsop, SarsopConfig, DELAYED_MAX_BYTES};
use crate::Solver;

/// The offline algorithms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// SARSOP-class point-based solver (both bounds, bound-guided trials).
    Sarsop,
    /// Perseus: randomized point-based value iteration.
    Perseus,
    /// PBVI: point-based value iteration with belief-set expansion.
    Pbvi,
    /// The QMDP upper bound (one alpha vector per action).
    Qmdp,
    /// The fast informed bound (an upper bound at least as tight as QMDP).
    Fib,
    /// The blind-policy lower bound (the value of repeating each action forever).
    Blind,
}

impl Algorithm {
    /// Every algorithm.
    pub const ALL: [Algorithm; 6] = [
        Algorithm::Sarsop,
        Algorithm::Perseus,
        Algorithm::Pbvi,
        Algorithm::Qmdp,
        Algorithm::Fib,
        Algorithm::Blind,
    ];

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Sarsop => "sarsop",
            Algorithm::Perseus => "perseus",
            Algorithm::Pbvi => "pbvi",
            Algorithm::Qmdp => "qmdp",
            Algorithm::Fib => "fib",
            Algorithm::Blind => "blind",
        }
    }

    /// Parses a name (as [`Algorithm::name`] gives it).
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == name)
            .ok_or_else(|| {
                SolverError::invalid(
                    "algorithm",
                    format!("`{name}`: expected sarsop, perseus, pbvi, qmdp, fib or blind"),
                )
            })
    }

    /// Whether this is a point-based solver (an anytime run with both bounds or a lower one)
    /// rather than one bound computed by value iteration.
    pub fn is_point_based(self) -> bool {
        matches!(
            self,
            Algorithm::Sarsop | Algorithm::Perseus | Algorithm::Pbvi
        )
    }
}

/// What to run and when to stop.
#[derive(Debug, Clone)]
pub struct SolveConfig {
    /// The algorithm (default SARSOP).
    pub algorithm: Algorithm,
    /// The target gap at the initial belief, and the bound iterations' tolerance (default 1e-3).
    pub precision: f64,
    /// CPU seconds (default none: until the precision or another limit is reached).
    pub timeout_cpu_s: Option<f64>,
    /// The most iterations (trials for SARSOP, sweeps for the bounds; default none).
    pub max_iterations: Option<u64>,
    /// A resident-memory budget in MB (default none).
    pub memory_mb: Option<f64>,
    /// SARSOP's trial improvement factor (default 0.5, APPL's).
    pub trial_improvement: f64,
    /// SARSOP keeps its belief tree across trials (default true; [`SarsopConfig::belief_tree`]).
    pub belief_tree: bool,
    /// SARSOP prunes action branches in its belief tree (default true;
    /// [`SarsopConfig::prune_actions`]; needs the tree).
    pub prune_actions: bool,
    /// SARSOP keeps α-vectors over the classes of the model's fully observed part, when it has
    /// one (default true; [`SarsopConfig::observed_classes`]).
    pub observed_classes: bool,
    /// SARSOP's selective deep sampling by the binning predictor (default false;
    /// [`SarsopConfig::predictor`]; needs the tree).
    pub predictor: bool,
    /// SARSOP's δ-dominance pruning of vectors, δ in `[0, 2]` (default 0: off;
    /// [`SarsopConfig::delta_dominance`]; needs the tree).
    pub delta_dominance: f64,
    /// SARSOP's share of the upper bound's work spent on LP backups of the root, in `[0, 1)`
    /// (default 0: off; [`SarsopConfig::lp_root_share`]).
    pub lp_root_share: f64,
    /// SARSOP: read the two-step delayed-state bound beside the sawtooth (default on;
    /// [`SarsopConfig::delayed_upper`]).
    pub delayed_upper: bool,
    /// SARSOP: complete the sawtooth's best point by the delayed bound (default on;
    /// [`SarsopConfig::refined_sawtooth`]).
    pub refined_sawtooth: bool,
    /// SARSOP: rollouts of the lower bound's policy between the trials (default on;
    /// [`SarsopConfig::rollouts`]).
    pub rollouts: bool,
    /// SARSOP: trials draw their observation by its share of the gap (default on;
    /// [`SarsopConfig::sample_observations`]).
    pub sample_observations: bool,
    /// The seed of the solvers' random draws (default 0).
    pub seed: u64,
    /// Set from another thread to stop after the current iteration (default none).
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Checked inside long steps (the initial bounds), so that a deadline or an interrupt stops
    /// them too (default none).
    pub cancel: Cancel,
    /// Count CPU time from the start of the process rather than of the run (pomdpsol's
    /// `--timeout`; default false).
    pub cpu_from_process_start: bool,
}

impl Default for SolveConfig {
    fn default() -> Self {
        SolveConfig {
            algorithm: Algorithm::Sarsop,
            precision: 1e-3,
            timeout_cpu_s: None,
            max_iterations: None,
            memory_mb: None,
            trial_improvement: SarsopConfig::default().trial_improvement,
            belief_tree: true,
            prune_actions: true,
            observed_classes: true,
            predictor: false,
            delta_dominance: 0.0,
            lp_root_share: 0.0,
            delayed_upper: true,
            refined_sawtooth: true,
            rollouts: true,
            sample_observations: true,
            seed: 0,
            interrupt: None,
            cancel: Cancel::NEVER,
            cpu_from_process_start: false,
        }
    }
}

/// What a solve did: the bounds at the initial belief and the work.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The algorithm's name.
    pub algo: &'static str,
    /// The lower bound at the initial belief (none for an upper bound alone).
    pub lower_bound: Option<f64>,
    /// The upper bound at the initial belief (none for a lower bound alone).
    pub upper_bound: Option<f64>,
    /// `upper − lower`, when both are known.
    pub gap: Option<f64>,
    /// CPU seconds (see [`SolveConfig::cpu_from_process_start`]).
    pub cpu_s: f64,
    /// Wall seconds.
    pub wall_s: f64,
    /// Alpha vectors of the lower bound.
    pub alphas: usize,
    /// Beliefs the solver kept.
    pub beliefs: usize,
    /// Backups made.
    pub backups: u64,
    /// Iterations made.
    pub iterations: u64,
    /// Why it stopped.
    pub termination: Termination,
}

/// The point-based solver of `config` on `model` (`None` for the bound algorithms).
pub fn point_based<'m>(
    config: &SolveConfig,
    model: &'m TabularPomdp,
) -> Result<Option<Box<dyn Solver + 'm>>> {
    let (seed, cancel) = (config.seed, config.cancel);
    Ok(Some(match config.algorithm {
        Algorithm::Sarsop => Box::new(Sarsop::new(
            model,
            SarsopConfig {
                precision: config.precision,
                trial_improvement: config.trial_improvement,
                belief_tree: config.belief_tree,
                prune_actions: config.prune_actions,
                observed_classes: config.observed_classes,
                predictor: config.predictor,
                delta_dominance: config.delta_dominance,
                lp_root_share: config.lp_root_share,
                delayed_upper: config.delayed_upper,
                refined_sawtooth: config.refined_sawtooth,
                rollouts: config.rollouts,
                sample_observations: config.sample_observations,
                // a quarter of a memory budget at most
                delayed_max_bytes: config.memory_mb.map_or(DELAYED_MAX_BYTES, |mb| {
                    DELAYED_MAX_BYTES.min((mb.max(0.0) * 262_144.0) as usize)
                }),
                seed,
                cancel,
                ..SarsopConfig::default()
            },
        )?),
        Algorithm::Perseus => Box::new(Perseus::new(
            model,
            PerseusConfig {
                seed,
                cancel,
                ..PerseusConfig::default()
            },
        )?),
        Algorithm::Pbvi => Box::new(Pbvi::new(
            model,
            PbviConfig {
                seed,
                cancel,
                ..PbviConfig::default()
            },
        )?),
        Algorithm::Qmdp | Algorithm::Fib | Algorithm::Blind => return Ok(None),
    }))
}

/// Runs a point-based `solver` under the limits of `config`, telling `observers` about every
/// iteration.
pub fn run_point_based(
    solver: &mut dyn Solver,
    config: &SolveConfig,
    observers: &mut [&mut dyn Observer],
) -> Result<Report> {
    let stop = StopConditions {
        precision: config.precision,
        timeout_cpu_s: config.timeout_cpu_s,
        memory_mb: config.memory_mb,
        max_iterations: config.max_iterations,
        interrupt: config.interrupt.clone(),
        cpu_from_process_start: config.cpu_from_process_start,
    };
    let out = run(solver, &stop, observers)?;
    let p = out.progress;
    Ok(Report {
        algo: solver.name(),
        lower_bound: Some(p.stats.lower),
        upper_bound: Some(p.stats.upper),
        gap: Some(p.gap),
        cpu_s: p.cpu_s,
        wall_s: p.wall_s,
        alphas: p.stats.alphas,
        beliefs: p.stats.beliefs,
        backups: p.stats.backups,
        iterations: p.iteration,
        termination: out.termination,
    })
}

/// The bound of a bound algorithm (QMDP, FIB, blind) as a policy; an error for the others.
pub fn bound_policy(
    config: &SolveConfig,
    model: &TabularPomdp,
) -> Result<(AlphaVectorPolicy, Report)> {
    let opts = BoundOptions {
        tolerance: config.precision,
        max_iterations: config
            .max_iterations
            .map_or(100_000, |n| n.min(usize::MAX as u64) as usize),
        cancel: config.cancel,
    };
    let (wall, cpu) = (Instant::now(), cpu_time::ProcessTime::now());
    let result = match config.algorithm {
        Algorithm::Qmdp => qmdp_upper_bound(model, &opts),
        Algorithm::Fib => fib_upper_bound(model, &opts),
        Algorithm::Blind => blind_lower_bound(model, &opts),
        a => {
            return Err(SolverError::invalid(
                "algorithm",
                format!("{} is a point-based solver, not a bound", a.name()),
            ))
        }
    }?;
    let v = result.policy.value(model.initial_belief());
    let (lower_bound, upper_bound) = if config.algorithm == Algorithm::Blind {
        (Some(v), None)
    } else {
        (None, Some(v))
    };
    let interrupted = config
        .interrupt
        .as_ref()
        .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
    let termination = match (result.converged, result.cancelled) {
        (true, _) => Termination::Precision,
        (false, true) if interrupted => Termination::Interrupt,
        (false, true) => Termination::Timeout,
        (false, false) => Termination::Iterations,
    };
    let report = Report {
        algo: config.algorithm.name(),
        lower_bound,
        upper_bound,
        gap: None,
        cpu_s: cpu.elapsed().as_secs_f64(),
        wall_s: wall.elapsed().as_secs_f64(),
        alphas: result.policy.vectors().len(),
        beliefs: 0,
        backups: 0,
        iterations: result.iterations as u64,
        termination,
    };
    Ok((result.policy, report))
}

/// Solves `model` with `config`: the policy (the lower bound's for point-based solvers, the
/// bound's for QMDP, FIB and blind) and the report.
pub fn solve(config: &SolveConfig, model: &TabularPomdp) -> Result<(AlphaVectorPolicy, Report)> {
    match point_based(config, model)? {
        Some(mut solver) => {
            let report = run_point_based(solver.as_mut(), config, &mut [])?;
            Ok((solver.policy(), report))
        }
        None => bound_policy(config, model),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::gen::Builtin;

    #[test]
    fn every_algorithm_solves_tiger_and_reports_its_bounds() {
        let tiger = Builtin::Tiger.build().unwrap();
        for algorithm in Algorithm::ALL {
            let config = SolveConfig {
                algorithm,
                precision: 1e-2,
                timeout_cpu_s: Some(20.0),
                ..SolveConfig::default()
            };
            let (policy, r) = solve(&config, &tiger).unwrap();
            let v = policy.value(tiger.initial_belief());
            assert_eq!(r.algo, algorithm.name());
            match algorithm {
                // the optimum is 19.37 (APPL's value); a bound lies on its side of it
                Algorithm::Qmdp | Algorithm::Fib => {
                    assert!(v >= 19.3 && r.upper_bound == Some(v), "{r:?}")
                }
                Algorithm::Blind => assert!(v <= 19.4 && r.lower_bound == Some(v), "{r:?}"),
                _ => {
                    assert!(v <= r.upper_bound.unwrap() + 1e-9, "{r:?}");
                    assert!(v > 15.0, "{algorithm:?}: {v}");
                }
            }
        }
        assert_eq!(Algorithm::from_name("fib").unwrap(), Algorithm::Fib);
        assert!(Algorithm::from_name("pomcp").is_err());
    }

    #[test]
    fn a_bound_is_not_run_as_a_point_based_solver() {
        let tiger = Builtin::Tiger.build().unwrap();
        let config = SolveConfig {
            algorithm: Algorithm::Sarsop,
            ..SolveConfig::default()
        };
        assert!(bound_policy(&config, &tiger).is_err());
        let qmdp = SolveConfig {
            algorithm: Algorithm::Qmdp,
            ..SolveConfig::default()
        };
        assert!(point_based(&qmdp, &tiger).unwrap().is_none());
    }
}
