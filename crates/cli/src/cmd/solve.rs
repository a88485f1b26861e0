//! `barkeep solve MODEL --algo sarsop|perseus|pbvi|qmdp|fib|blind [--timeout S] [--precision P]
//! [--memory MB] [--output FILE.policy] [--report FILE.json] [--seed N] [--quiet] [--progress table|jsonl]`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use barkeep_pomdp::bounds::{blind_lower_bound, fib_upper_bound, qmdp_upper_bound, BoundOptions};
use barkeep_pomdp::policy::{write_policy, AlphaVectorPolicy};
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::executor::{run, Observer, Progress, StopConditions, Termination};
use barkeep_pomdp_solvers::pbvi::{Pbvi, PbviConfig};
use barkeep_pomdp_solvers::perseus::{Perseus, PerseusConfig};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;
use serde::Serialize;

use super::{json, load_model, write_output};
use crate::fail::{Fail, InputContext};

/// The algorithms.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algo {
    /// SARSOP-class point-based solver (both bounds, bound-guided trials).
    Sarsop,
    /// Perseus: randomized point-based value iteration.
    Perseus,
    /// PBVI: point-based value iteration with belief-set expansion.
    Pbvi,
    /// QMDP upper bound (one alpha vector per action).
    Qmdp,
    /// Fast informed bound (an upper bound at least as tight as QMDP).
    Fib,
    /// Blind-policy lower bound (the value of repeating each action forever).
    Blind,
}

/// How progress is shown.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressFormat {
    /// SARSOP's columns, a row about every second.
    Table,
    /// One JSON object per iteration.
    Jsonl,
}

/// Arguments of `solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .pomdp file, or a built-in model's name (tiger, tag, rocksample_N_K).
    pub model: String,
    /// The algorithm.
    #[arg(long, value_enum)]
    pub algo: Algo,
    /// CPU-seconds budget (as pomdpsol counts them); the best policy so far is written at the end.
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
    /// Target gap between the bounds at the initial belief (also the bound iterations' tolerance).
    #[arg(long, default_value_t = 1e-3)]
    pub precision: f64,
    /// Memory budget in MB (resident set size); the solve stops before exceeding it.
    #[arg(long, value_name = "MB")]
    pub memory: Option<f64>,
    /// The most iterations (trials or sweeps).
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Write the policy as APPL .policy XML.
    #[arg(short, long, value_name = "FILE.policy")]
    pub output: Option<PathBuf>,
    /// Write a JSON report: lower_bound, upper_bound, gap, cpu_s, wall_s, alphas, beliefs, backups, termination.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// SARSOP: each trial aims to shrink the gap at the initial belief to this fraction of itself.
    #[arg(long, default_value_t = 0.5)]
    pub trial_improvement_factor: f64,
    /// Seed of the randomized solvers (PBVI's expansion, Perseus's exploration).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Progress on stdout as a table or as JSON lines.
    #[arg(long, value_enum, default_value = "table")]
    pub progress: ProgressFormat,
    /// Write a snapshot of the policy to --output every this many CPU seconds.
    #[arg(long, value_name = "S")]
    pub policy_interval: Option<f64>,
    /// No progress and no summary on stdout.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Serialize)]
struct Report {
    model: String,
    algo: &'static str,
    lower_bound: Option<f64>,
    upper_bound: Option<f64>,
    gap: Option<f64>,
    cpu_s: f64,
    wall_s: f64,
    alphas: usize,
    /// Vectors in the written policy: the bound's, and those their plans continue with.
    policy_alphas: usize,
    beliefs: usize,
    backups: u64,
    iterations: u64,
    termination: Termination,
    /// Bounds are in the maximisation convention: for `values: cost` models they are negated costs.
    value_convention: &'static str,
}

fn model_name(model: &str) -> String {
    Path::new(model)
        .file_name()
        .map_or(model.to_string(), |n| n.to_string_lossy().into_owned())
}

/// Prints progress and writes periodic snapshots.
struct Show {
    format: Option<ProgressFormat>,
    next_row: f64,
    snapshot: Option<(PathBuf, String, f64)>,
    next_snapshot: f64,
    header: bool,
}

impl Observer for Show {
    fn observe(
        &mut self,
        p: &Progress,
        solver: &dyn Solver,
        last: bool,
    ) -> barkeep_pomdp_solvers::Result<()> {
        match self.format {
            Some(ProgressFormat::Jsonl) => {
                println!("{}", serde_json::to_string(p).unwrap_or_default())
            }
            Some(ProgressFormat::Table) if last || p.cpu_s >= self.next_row => {
                if !self.header {
                    println!(
                        "{:>9} {:>8} {:>10} {:>13} {:>13} {:>11} {:>7} {:>8}",
                        "time", "trials", "backups", "lower", "upper", "gap", "alphas", "beliefs"
                    );
                    self.header = true;
                }
                println!(
                    "{:>9.2} {:>8} {:>10} {:>13.6} {:>13.6} {:>11.6} {:>7} {:>8}",
                    p.cpu_s,
                    p.stats.trials,
                    p.stats.backups,
                    p.stats.lower,
                    p.stats.upper,
                    p.gap,
                    p.stats.alphas,
                    p.stats.beliefs
                );
                self.next_row = p.cpu_s + 1.0;
            }
            _ => {}
        }
        if let Some((path, model, every)) = &self.snapshot {
            if !last && p.cpu_s >= self.next_snapshot {
                // a snapshot that cannot be written is reported at the end, when the final write fails too
                let _ = barkeep_pomdp::io::write_atomic(
                    path,
                    write_policy(&solver.policy(), model).as_bytes(),
                );
                self.next_snapshot = p.cpu_s + every;
            }
        }
        Ok(())
    }
}

fn bound_solve(m: &TabularPomdp, a: &Args) -> Result<(AlphaVectorPolicy, Report), Fail> {
    let opts = BoundOptions {
        tolerance: a.precision,
        max_iterations: a.iterations.map_or(100_000, |n| n as usize),
    };
    let (wall, cpu) = (Instant::now(), cpu_time::ProcessTime::now());
    let (result, name) = match a.algo {
        Algo::Qmdp => (qmdp_upper_bound(m, &opts), "qmdp"),
        Algo::Fib => (fib_upper_bound(m, &opts), "fib"),
        _ => (blind_lower_bound(m, &opts), "blind"),
    };
    let result = result.input()?;
    let v = result.policy.value(m.initial_belief());
    let (lower, upper) = if a.algo == Algo::Blind {
        (Some(v), None)
    } else {
        (None, Some(v))
    };
    let report = Report {
        model: a.model.clone(),
        algo: name,
        lower_bound: lower,
        upper_bound: upper,
        gap: None,
        cpu_s: cpu.elapsed().as_secs_f64(),
        wall_s: wall.elapsed().as_secs_f64(),
        alphas: result.policy.vectors().len(),
        policy_alphas: result.policy.vectors().len(),
        beliefs: 0,
        backups: 0,
        iterations: result.iterations as u64,
        termination: if result.converged {
            Termination::Precision
        } else {
            Termination::Iterations
        },
        value_convention: "",
    };
    Ok((result.policy, report))
}

/// Runs `solve`.
pub fn run_cmd(a: Args) -> Result<(), Fail> {
    if !(a.precision > 0.0 && a.precision.is_finite()) {
        return Err(Fail::input(format!(
            "--precision must be a positive number, found {}",
            a.precision
        )));
    }
    for (flag, v) in [
        ("--timeout", a.timeout),
        ("--memory", a.memory),
        ("--policy-interval", a.policy_interval),
    ] {
        if let Some(v) = v {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Fail::input(format!(
                    "{flag} must be a positive number, found {v}"
                )));
            }
        }
    }
    if a.policy_interval.is_some() && a.output.is_none() {
        return Err(Fail::input(
            "--policy-interval needs --output for the snapshots",
        ));
    }
    // installed before the model is read, so an early Ctrl-C also ends in a clean stop
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        // a second Ctrl-C while we finish writing would be lost; that is acceptable
        let _ = ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst));
    }
    let m = load_model(&a.model)?;
    let (policy, mut report) = match a.algo {
        Algo::Qmdp | Algo::Fib | Algo::Blind => bound_solve(&m, &a)?,
        _ => {
            let mut solver: Box<dyn Solver> = match a.algo {
                Algo::Sarsop => Box::new(
                    Sarsop::new(
                        &m,
                        SarsopConfig {
                            precision: a.precision,
                            trial_improvement: a.trial_improvement_factor,
                            seed: a.seed,
                            ..SarsopConfig::default()
                        },
                    )
                    .map_err(Fail::solver)?,
                ),
                Algo::Perseus => Box::new(
                    Perseus::new(
                        &m,
                        PerseusConfig {
                            seed: a.seed,
                            ..PerseusConfig::default()
                        },
                    )
                    .map_err(Fail::solver)?,
                ),
                _ => Box::new(
                    Pbvi::new(
                        &m,
                        PbviConfig {
                            seed: a.seed,
                            ..PbviConfig::default()
                        },
                    )
                    .map_err(Fail::solver)?,
                ),
            };
            let stop = StopConditions {
                precision: a.precision,
                timeout_cpu_s: a.timeout,
                memory_mb: a.memory,
                max_iterations: a.iterations,
                interrupt: Some(interrupt),
                cpu_from_process_start: true,
            };
            let mut show = Show {
                format: (!a.quiet).then_some(a.progress),
                next_row: 0.0,
                snapshot: a
                    .policy_interval
                    .and_then(|every| a.output.clone().map(|p| (p, model_name(&a.model), every))),
                next_snapshot: a.policy_interval.unwrap_or(0.0),
                header: false,
            };
            let out = run(solver.as_mut(), &stop, &mut [&mut show]).map_err(Fail::solver)?;
            let p = out.progress;
            let report = Report {
                model: a.model.clone(),
                algo: solver.name(),
                lower_bound: Some(p.stats.lower),
                upper_bound: Some(p.stats.upper),
                gap: Some(p.gap),
                cpu_s: p.cpu_s,
                wall_s: p.wall_s,
                alphas: p.stats.alphas,
                policy_alphas: 0,
                beliefs: p.stats.beliefs,
                backups: p.stats.backups,
                iterations: p.iteration,
                termination: out.termination,
                value_convention: "",
            };
            let policy = solver.policy();
            let report = Report {
                policy_alphas: policy.vectors().len(),
                ..report
            };
            (policy, report)
        }
    };
    report.value_convention = match m.value_kind() {
        barkeep_pomdp::ValueKind::Reward => "reward",
        barkeep_pomdp::ValueKind::Cost => "reward (the model's costs negated)",
    };
    if let Some(p) = &a.output {
        write_output(
            Some(p),
            write_policy(&policy, &model_name(&a.model)).as_bytes(),
        )?;
    }
    if let Some(p) = &a.report {
        write_output(Some(p), json(&report).as_bytes())?;
    }
    if !a.quiet {
        let bound = |b: Option<f64>| b.map_or("-".to_string(), |x| format!("{x:.6}"));
        println!(
            "{}: lower {} upper {} at the initial belief; {} alphas, {:?} after {:.3} s CPU",
            report.algo,
            bound(report.lower_bound),
            bound(report.upper_bound),
            report.alphas,
            report.termination,
            report.cpu_s
        );
    }
    Ok(())
}
