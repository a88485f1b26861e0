//! `barkeep solve MODEL --algo sarsop|perseus|pbvi|qmdp|fib|blind [--timeout S] [--precision P]
//! [--memory MB] [--output FILE.policy] [--report FILE.json] [--seed N] [--quiet] [--progress table|jsonl]`.

use std::path::{Path, PathBuf};

use barkeep_pomdp::factors::StateFactors;
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::executor::{Observer, Progress};
use barkeep_pomdp_solvers::solve::{
    bound_policy, point_based, run_point_based, Algorithm, Report as LibReport, SolveConfig,
};
use barkeep_pomdp_solvers::solver::write_every_x;
use barkeep_pomdp_solvers::Solver;
use serde::Serialize;

use super::{json, write_output};
use crate::fail::Fail;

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

/// How the policy file lays its vectors out.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyForm {
    /// Factored when the model declares fully observed variables (a POMDPX file's `fullyObs`),
    /// as APPL's pomdpsol writes it; flat otherwise.
    Auto,
    /// Every vector over every state (`numObsValue="1"`).
    Flat,
    /// APPL's MOMDP form: vectors over the hidden variables, one set per value of the observed
    /// ones (the model must declare some).
    Factored,
}

/// Arguments of `solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .pomdp or POMDPX file, or a built-in model's name (tiger, tag, rocksample_N_K, and
    /// their mixed observability twins tag_momdp, rocksample_N_K_momdp).
    pub model: String,
    /// The algorithm.
    #[arg(long, value_enum)]
    pub algo: Algo,
    /// CPU-seconds budget (as pomdpsol counts them), in (0, 1e9]; the best policy so far is written
    /// at the end. PBVI and Perseus default to 60 s when neither this nor --iterations is given.
    #[arg(long, value_name = "S")]
    pub timeout: Option<f64>,
    /// Target gap between the bounds at the initial belief (also the bound iterations' tolerance),
    /// in (0, 1e9].
    #[arg(long, default_value_t = 1e-3)]
    pub precision: f64,
    /// Memory budget in MB (resident set size), in [1, 1e9]; default 90 % of the memory available.
    /// It covers loading, initialising, solving and writing: a model that cannot fit is refused,
    /// and the solve stops before exceeding it.
    #[arg(long, value_name = "MB")]
    pub memory: Option<f64>,
    /// The most iterations (trials or sweeps), at least 1.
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
    /// SARSOP: forget the beliefs between trials (no belief tree; implies --no-action-pruning).
    /// The bounds are the same, the work larger: for measuring what the tree buys.
    #[arg(long)]
    pub no_belief_tree: bool,
    /// SARSOP: keep every action branch of the belief tree (no pruning by the bounds).
    #[arg(long)]
    pub no_action_pruning: bool,
    /// SARSOP: keep every α-vector over all states, even where the model has a fully observed
    /// part (by default a vector made inside one of its classes keeps that class's values only).
    #[arg(long)]
    pub no_observed_classes: bool,
    /// SARSOP: selective deep sampling by the binning predictor of the optimal value (a trial
    /// goes on where the predicted value, not the upper bound, can lift the root's lower target).
    #[arg(long, conflicts_with = "no_belief_tree")]
    pub predictor: bool,
    /// SARSOP: δ-dominance pruning of the α-vectors, δ an L1 distance between beliefs in [0, 2]
    /// (0: off). A vector best at no sampled belief stays if it is not δ-dominated at the belief
    /// whose backup made it.
    #[arg(
        long,
        value_name = "DELTA",
        default_value_t = 0.0,
        conflicts_with = "no_belief_tree"
    )]
    pub delta_dominance: f64,
    /// SARSOP: the share of the upper bound's work, in [0, 1), spent on backing up the root with
    /// its posteriors read by LP interpolation instead of the sawtooth (0: off). Tighter at the
    /// root, over the same points.
    #[arg(long, value_name = "SHARE", default_value_t = 0.0)]
    pub lp_root: f64,
    /// SARSOP: leave out the two-step delayed-state upper bound (the value when the state is
    /// revealed two steps late, where FIB reveals it one step late), which is otherwise read
    /// beside the sawtooth and starts the corners, on models where it differs from FIB and
    /// takes at most 256 MB.
    #[arg(long)]
    pub no_delayed_upper: bool,
    /// SARSOP: read the sawtooth's best point with the corners only, not completed by the
    /// delayed-state bound (`φ v_i + (1 − φ) min(corners, delayed)` at the rest of the belief).
    #[arg(long)]
    pub no_refined_sawtooth: bool,
    /// SARSOP: no rollouts of the lower bound's own policy between the trials (by default one
    /// runs every few trials and backs the lower bound up at the beliefs it reaches).
    #[arg(long)]
    pub no_rollouts: bool,
    /// SARSOP: a trial goes on with the observation of largest weighted excess gap (HSVI's and
    /// the SARSOP paper's choice) instead of one drawn with probability proportional to its share
    /// of the gap, `p(o) (U − L)`.
    #[arg(long)]
    pub no_observation_sampling: bool,
    /// Seed of the randomized solvers (PBVI's expansion, Perseus's exploration).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Progress on stdout as a table or as JSON lines.
    #[arg(long, value_enum, default_value = "table")]
    pub progress: ProgressFormat,
    /// Write a snapshot of the policy to --output every this many CPU seconds (at least 0.5).
    #[arg(long, value_name = "S")]
    pub policy_interval: Option<f64>,
    /// The policy file's layout: factored by the model's fully observed variables (APPL's form
    /// for POMDPX models, |X| times smaller per vector) or flat.
    #[arg(long, value_enum, default_value = "auto")]
    pub policy_form: PolicyForm,
    /// No progress and no summary on stdout.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Serialize)]
struct Report {
    model: String,
    /// The bounds and the work, as the library reports them.
    #[serde(flatten)]
    solve: LibReport,
    /// Vectors in the written policy: the bound's, and those their plans continue with.
    policy_alphas: usize,
    /// Bounds are in the maximisation convention: for `values: cost` models they are negated costs.
    value_convention: &'static str,
    /// Policy snapshots (and the final policy) that could not be written, with why.
    snapshot_errors: Vec<String>,
    /// The written policy's layout: "flat" or "factored" (by the model's observed variables).
    policy_form: &'static str,
    /// The process's peak resident memory (VmHWM), MB.
    peak_rss_mb: Option<f64>,
    /// The memory budget in force, MB (`--memory`, or derived from the available memory).
    memory_budget_mb: Option<f64>,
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
    /// The factors the policy is written with (`None`: flat).
    factors: Option<StateFactors>,
    next_snapshot: f64,
    header: bool,
    /// Snapshots that could not be written (told on stderr at once, and in the report).
    snapshot_errors: Vec<String>,
    /// The first failure to print progress (stdout full); progress stops, the solve goes on.
    stdout_error: Option<Fail>,
}

impl Show {
    fn print(&mut self, text: std::fmt::Arguments<'_>) {
        if self.stdout_error.is_none() {
            if let Err(f) = crate::out::println(text) {
                self.stdout_error = Some(f);
            }
        }
    }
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
                let line = serde_json::to_string(p).unwrap_or_default();
                self.print(format_args!("{line}"));
            }
            Some(ProgressFormat::Table) if last || p.cpu_s >= self.next_row => {
                if !self.header {
                    self.print(format_args!(
                        "{:>9} {:>8} {:>10} {:>13} {:>13} {:>11} {:>7} {:>8}",
                        "time", "trials", "backups", "lower", "upper", "gap", "alphas", "beliefs"
                    ));
                    self.header = true;
                }
                self.print(format_args!(
                    "{:>9.2} {:>8} {:>10} {:>13.6} {:>13.6} {:>11.6} {:>7} {:>8}",
                    p.cpu_s,
                    p.stats.trials,
                    p.stats.backups,
                    p.stats.lower,
                    p.stats.upper,
                    p.gap,
                    p.stats.alphas,
                    p.stats.beliefs
                ));
                self.next_row = p.cpu_s + 1.0;
            }
            _ => {}
        }
        if let Some((path, model, every)) = &self.snapshot {
            if !last && p.cpu_s >= self.next_snapshot {
                let written = barkeep_pomdp::io::write_with(path, |w| match &self.factors {
                    Some(f) => solver.write_policy_factored(w, model, f),
                    None => solver.write_policy(w, model),
                });
                if let Err(e) = written {
                    let text = format!("snapshot at {:.2} s CPU not written: {e}", p.cpu_s);
                    crate::out::note(format_args!("barkeep: {text}"));
                    self.snapshot_errors.push(text);
                }
                self.next_snapshot = p.cpu_s + every;
            }
        }
        Ok(())
    }
}

/// The library's algorithm for a flag.
fn algorithm(a: Algo) -> Algorithm {
    match a {
        Algo::Sarsop => Algorithm::Sarsop,
        Algo::Perseus => Algorithm::Perseus,
        Algo::Pbvi => Algorithm::Pbvi,
        Algo::Qmdp => Algorithm::Qmdp,
        Algo::Fib => Algorithm::Fib,
        Algo::Blind => Algorithm::Blind,
    }
}

/// The CLI's report: the library's, and what the command adds.
fn report(model: &str, r: LibReport) -> Report {
    Report {
        model: model.to_string(),
        solve: r,
        policy_alphas: 0,
        value_convention: "",
        snapshot_errors: Vec::new(),
        policy_form: "flat",
        peak_rss_mb: None,
        memory_budget_mb: None,
    }
}

/// The most a flag's seconds or megabytes may be (about 31 years, 1 PB): past that a number is
/// a typo, not a budget.
const HUGE: f64 = 1e9;

/// Checks the flags before anything is read or allocated.
fn validate(a: &Args) -> Result<(), Fail> {
    if !(a.precision > 0.0 && a.precision <= HUGE) {
        return Err(Fail::input(format!(
            "--precision must be a number in (0, {HUGE}], found {:?}",
            a.precision
        )));
    }
    for (flag, v, min) in [
        ("--timeout", a.timeout, 0.0),
        ("--memory", a.memory, 1.0),
        ("--policy-interval", a.policy_interval, 0.5),
    ] {
        if let Some(v) = v {
            let ok = if min > 0.0 { v >= min } else { v > 0.0 };
            if !(ok && v <= HUGE) {
                let range = if min > 0.0 {
                    format!("[{min}, {HUGE}]")
                } else {
                    format!("(0, {HUGE}]")
                };
                return Err(Fail::input(format!(
                    "{flag} must be a number in {range}, found {v:?}"
                )));
            }
        }
    }
    if a.iterations == Some(0) {
        return Err(Fail::input("--iterations must be at least 1"));
    }
    if !(0.0..=2.0).contains(&a.delta_dominance) {
        return Err(Fail::input(format!(
            "--delta-dominance must be in [0, 2] (an L1 distance between beliefs), found {}",
            a.delta_dominance
        )));
    }
    if !(0.0..1.0).contains(&a.lp_root) {
        return Err(Fail::input(format!(
            "--lp-root must be a share of the work in [0, 1), found {}",
            a.lp_root
        )));
    }
    if !(a.trial_improvement_factor > 0.0 && a.trial_improvement_factor < 1.0) {
        return Err(Fail::input(format!(
            "--trial-improvement-factor must be in (0, 1), found {}",
            a.trial_improvement_factor
        )));
    }
    if a.policy_interval.is_some() && a.output.is_none() {
        return Err(Fail::input(
            "--policy-interval needs --output for the snapshots",
        ));
    }
    // an output that cannot be written is refused now, not after an hour of solving
    for p in [&a.output, &a.report].into_iter().flatten() {
        barkeep_pomdp::io::resolve_output(p).map_err(Fail::pomdp)?;
    }
    Ok(())
}

/// Without `--timeout` or `--iterations`, PBVI and Perseus (whose upper bound is fixed, so the
/// gap may never close) stop on their own convergence or after this many CPU seconds.
pub const DEFAULT_FIXED_UPPER_TIMEOUT_S: f64 = 60.0;

/// Runs `solve`.
pub fn run_cmd(a: Args) -> Result<(), Fail> {
    validate(&a)?;
    // installed before the model is read, so an early Ctrl-C also ends in a clean stop
    let interrupt = crate::stop::install();
    let budget = super::memory_budget_mb(a.memory);
    let timeout = match (a.timeout, a.iterations, a.algo) {
        (None, None, Algo::Perseus | Algo::Pbvi) => Some(DEFAULT_FIXED_UPPER_TIMEOUT_S),
        (t, _, _) => t,
    };
    crate::stop::set_deadline(timeout);
    crate::stop::set_memory_budget(budget);
    let m = super::load_model_within(&a.model, budget)?;
    if matches!(a.algo, Algo::Sarsop | Algo::Perseus | Algo::Pbvi) {
        super::check_footprint(&m, budget, a.memory.is_some())?;
    }
    let factors = policy_factors(a.policy_form, &m)?;
    // the solve's result, and a failure to print its progress (reported once it is saved)
    let config = SolveConfig {
        algorithm: algorithm(a.algo),
        precision: a.precision,
        timeout_cpu_s: timeout,
        max_iterations: a.iterations,
        memory_mb: Some(budget),
        trial_improvement: a.trial_improvement_factor,
        belief_tree: !a.no_belief_tree,
        prune_actions: !(a.no_belief_tree || a.no_action_pruning),
        observed_classes: !a.no_observed_classes,
        predictor: a.predictor,
        delta_dominance: a.delta_dominance,
        lp_root_share: a.lp_root,
        delayed_upper: !a.no_delayed_upper,
        refined_sawtooth: !a.no_refined_sawtooth,
        rollouts: !a.no_rollouts,
        sample_observations: !a.no_observation_sampling,
        seed: a.seed,
        interrupt: Some(interrupt),
        cancel: crate::stop::cancel(),
        cpu_from_process_start: true,
    };
    let (written, report, stdout_error) = match a.algo {
        Algo::Qmdp | Algo::Fib | Algo::Blind => {
            let (p, r) = bound_policy(&config, &m).map_err(Fail::solver)?;
            (Written::Policy(p), report(&a.model, r), None)
        }
        _ => {
            let mut solver = point_based(&config, &m)
                .map_err(Fail::solver)?
                .ok_or_else(|| Fail::input("not a point-based algorithm"))?;
            let mut show = Show {
                format: (!a.quiet).then_some(a.progress),
                next_row: 0.0,
                snapshot: a
                    .policy_interval
                    .and_then(|every| a.output.clone().map(|p| (p, model_name(&a.model), every))),
                factors: factors.clone(),
                next_snapshot: a.policy_interval.unwrap_or(0.0),
                header: false,
                snapshot_errors: Vec::new(),
                stdout_error: None,
            };
            let r = run_point_based(solver.as_mut(), &config, &mut [&mut show])
                .map_err(Fail::solver)?;
            let mut report = report(&a.model, r);
            report.snapshot_errors = std::mem::take(&mut show.snapshot_errors);
            report.memory_budget_mb = Some(budget);
            (Written::Solver(solver), report, show.stdout_error.take())
        }
    };
    finish(&a, &m, factors.as_ref(), written, report, stdout_error)
}

/// The factors the policy is written with (`None`: flat), or why `form` cannot be had.
fn policy_factors(form: PolicyForm, m: &TabularPomdp) -> Result<Option<StateFactors>, Fail> {
    let declared = m.state_factors().filter(|f| f.is_mixed()).cloned();
    match form {
        PolicyForm::Auto => Ok(declared),
        PolicyForm::Flat => Ok(None),
        PolicyForm::Factored => declared.map(Some).ok_or_else(|| {
            Fail::input("--policy-form factored: the model declares no fully observed state variables (a POMDPX file's fullyObs=\"true\")")
        }),
    }
}

/// What `solve` writes its policy from.
enum Written<'m> {
    Policy(AlphaVectorPolicy),
    Solver(Box<dyn Solver + 'm>),
}

impl Written<'_> {
    fn vectors(&self) -> usize {
        match self {
            Written::Policy(p) => p.vectors().len(),
            Written::Solver(s) => s.policy_len(),
        }
    }
    fn write(
        &self,
        w: &mut dyn std::io::Write,
        model: &str,
        factors: Option<&StateFactors>,
    ) -> std::io::Result<()> {
        match (self, factors) {
            (Written::Policy(p), None) => barkeep_pomdp::policy::write_policy_to(w, p, model),
            (Written::Policy(p), Some(f)) => write_every_x(w, p, model, f),
            (Written::Solver(s), None) => s.write_policy(w, model),
            (Written::Solver(s), Some(f)) => s.write_policy_factored(w, model, f),
        }
    }
}

/// Writes the policy, then the report (also when the policy could not be written), then the
/// summary; returns the first failure.
fn finish(
    a: &Args,
    m: &TabularPomdp,
    factors: Option<&StateFactors>,
    written: Written<'_>,
    mut report: Report,
    earlier: Option<Fail>,
) -> Result<(), Fail> {
    report.value_convention = match m.value_kind() {
        barkeep_pomdp::ValueKind::Reward => "reward",
        barkeep_pomdp::ValueKind::Cost => "reward (the model's costs negated)",
    };
    report.policy_alphas = written.vectors();
    report.policy_form = if factors.is_some() {
        "factored"
    } else {
        "flat"
    };
    let mut failure = earlier;
    if let Some(p) = &a.output {
        let name = model_name(&a.model);
        let writing = |w: &mut dyn std::io::Write| written.write(w, &name, factors);
        if let Err(e) = barkeep_pomdp::io::write_with(p, writing) {
            let f = Fail::pomdp(e);
            report
                .snapshot_errors
                .push(format!("final policy not written: {}", f.message));
            failure.get_or_insert(f);
        }
    }
    report.peak_rss_mb = super::peak_rss_mb();
    if let Some(p) = &a.report {
        if let Err(f) = write_output(Some(p), json(&report).as_bytes()) {
            failure.get_or_insert(f);
        }
    }
    if !a.quiet && failure.is_none() {
        let bound = |b: Option<f64>| b.map_or("-".to_string(), |x| format!("{x:.6}"));
        crate::out::println(format_args!(
            "{}: lower {} upper {} at the initial belief; {} alphas, {:?} after {:.3} s CPU",
            report.solve.algo,
            bound(report.solve.lower_bound),
            bound(report.solve.upper_bound),
            report.solve.alphas,
            report.solve.termination,
            report.solve.cpu_s
        ))?;
    }
    match failure {
        Some(f) => Err(f),
        None => Ok(()),
    }
}
