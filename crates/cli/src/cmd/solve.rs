//! `barkeep solve MODEL --algo qmdp|fib|blind [--output FILE.policy] [--report FILE.json] [--quiet]`.

use std::path::PathBuf;
use std::time::Instant;

use barkeep_pomdp::bounds::{blind_lower_bound, fib_upper_bound, qmdp_upper_bound, BoundOptions};
use barkeep_pomdp::policy::write_policy;
use serde::Serialize;

use super::{json, load_model, write_output};
use crate::fail::{Fail, InputContext};
use crate::progress::Progress;

/// The algorithms.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algo {
    /// QMDP upper bound (one alpha vector per action).
    Qmdp,
    /// Fast informed bound (an upper bound at least as tight as QMDP).
    Fib,
    /// Blind-policy lower bound (the value of repeating each action forever).
    Blind,
}

/// Arguments of `solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .pomdp file, or a built-in model's name (tiger, tag, rocksample_N_K).
    pub model: String,
    /// The algorithm.
    #[arg(long, value_enum)]
    pub algo: Algo,
    /// Write the policy as APPL .policy XML.
    #[arg(short, long, value_name = "FILE.policy")]
    pub output: Option<PathBuf>,
    /// Write a JSON report: lower_bound, upper_bound, cpu_s, wall_s, termination, …
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// Stop the bound iterations when no value changes by more than this.
    #[arg(long, default_value_t = 1e-9)]
    pub precision: f64,
    /// No progress bar and no summary on stdout.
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
    termination: &'static str,
    iterations: usize,
    alphas: usize,
    /// Bounds are in the maximisation convention: for `values: cost` models they are negated costs.
    value_convention: &'static str,
}

/// Runs `solve`.
pub fn run(a: Args) -> Result<(), Fail> {
    if !(a.precision > 0.0 && a.precision.is_finite()) {
        return Err(Fail::input(format!(
            "--precision must be a positive number, found {}",
            a.precision
        )));
    }
    let m = load_model(&a.model)?;
    let opts = BoundOptions {
        tolerance: a.precision,
        ..BoundOptions::default()
    };
    let progress = Progress::new(1, "solving", a.quiet);
    let (wall, cpu) = (Instant::now(), cpu_time::ProcessTime::now());
    let (result, name) = match a.algo {
        Algo::Qmdp => (qmdp_upper_bound(&m, &opts), "qmdp"),
        Algo::Fib => (fib_upper_bound(&m, &opts), "fib"),
        Algo::Blind => (blind_lower_bound(&m, &opts), "blind"),
    };
    let result = result.input()?;
    let (wall_s, cpu_s) = (wall.elapsed().as_secs_f64(), cpu.elapsed().as_secs_f64());
    progress.tick();
    progress.finish();
    let v = result.policy.value(m.initial_belief());
    let (lower, upper) = match a.algo {
        Algo::Blind => (Some(v), None),
        _ => (None, Some(v)),
    };
    let report = Report {
        model: a.model.clone(),
        algo: name,
        lower_bound: lower,
        upper_bound: upper,
        gap: None,
        cpu_s,
        wall_s,
        termination: if result.converged {
            "precision"
        } else {
            "iterations"
        },
        iterations: result.iterations,
        alphas: result.policy.vectors().len(),
        value_convention: match m.value_kind() {
            barkeep_pomdp::ValueKind::Reward => "reward",
            barkeep_pomdp::ValueKind::Cost => "reward (the model's costs negated)",
        },
    };
    if let Some(p) = &a.output {
        let model_name = std::path::Path::new(&a.model)
            .file_name()
            .map_or(a.model.clone(), |n| n.to_string_lossy().into_owned());
        write_output(
            Some(p),
            write_policy(&result.policy, &model_name).as_bytes(),
        )?;
    }
    if let Some(p) = &a.report {
        write_output(Some(p), json(&report).as_bytes())?;
    }
    if !a.quiet {
        let bound = |b: Option<f64>| b.map_or("-".to_string(), |x| format!("{x:.6}"));
        println!(
            "{name}: lower {} upper {} at the initial belief ({} sweeps, {}, {:.3} s CPU)",
            bound(report.lower_bound),
            bound(report.upper_bound),
            report.iterations,
            report.termination,
            report.cpu_s
        );
    }
    Ok(())
}
