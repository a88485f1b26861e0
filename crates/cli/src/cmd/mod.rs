//! The subcommands.

pub mod eval;
pub mod gen;
pub mod info;
pub mod pour;
pub mod reproduce;
#[cfg(feature = "sim")]
pub mod sim;
pub mod solve;

use std::path::Path;

use barkeep_pomdp::TabularPomdp;

use crate::fail::{Fail, InputContext};

/// Loads MODEL: a `.pomdp` file, or, when no such file exists, a built-in model's name
/// (`tiger`, `tag`, `rocksample_N_K`), within the default memory budget.
pub fn load_model(model: &str) -> Result<TabularPomdp, Fail> {
    load_model_within(model, memory_budget_mb(None))
}

/// [`load_model`] with a memory budget: a file whose declared sizes need more is refused before
/// anything is allocated.
pub fn load_model_within(model: &str, budget_mb: f64) -> Result<TabularPomdp, Fail> {
    // the text itself is held while it is parsed, and the program needs a few MB of its own
    let cap = ((budget_mb - BASELINE_MB).max(0.0) * 1e6) as u64;
    barkeep_pomdp::format::load_model(model, cap).input()
}

/// Resident memory of the program before it reads anything, MB (measured: 4–6).
const BASELINE_MB: f64 = 6.0;

/// The memory budget in MB: `--memory`, or 90 % of the memory available now (MemAvailable), or
/// 4096 where the system does not say.
pub fn memory_budget_mb(flag: Option<f64>) -> f64 {
    flag.unwrap_or_else(|| available_mb().map_or(4096.0, |m| 0.9 * m))
}

/// The `KEY:  N kB` line of a `/proc` file, in MB.
fn proc_kb_field_mb(file: &str, key: &str) -> Option<f64> {
    let text = std::fs::read_to_string(file).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0 / 1e6)
}

/// MemAvailable from `/proc/meminfo`, MB.
fn available_mb() -> Option<f64> {
    proc_kb_field_mb("/proc/meminfo", "MemAvailable:")
}

/// The process's peak resident memory (VmHWM in `/proc/self/status`), MB.
pub fn peak_rss_mb() -> Option<f64> {
    proc_kb_field_mb("/proc/self/status", "VmHWM:")
}

/// Refuses a memory budget below what the solvers need before their first iteration: the model
/// as loaded (resident now) plus the initial bounds (the blind and FIB vectors, their iteration
/// buffers and the sawtooth's corners: about eight |A|·|S| vectors of f64).
pub fn check_footprint(m: &TabularPomdp, budget_mb: f64, from_flag: bool) -> Result<(), Fail> {
    let loaded = barkeep_pomdp_solvers::executor::rss_mb().unwrap_or(0.0);
    let init =
        8.0 * (m.n_actions() * m.n_states() * 8) as f64 / 1e6 + (m.n_states() * 64) as f64 / 1e6;
    if loaded + init > budget_mb {
        let source = if from_flag {
            "--memory"
        } else {
            "the memory available"
        };
        return Err(Fail::input(format!(
            "the memory budget of {budget_mb:.0} MB ({source}) is below the model's own footprint: {loaded:.0} MB once loaded and about {init:.0} MB more to initialise the bounds"
        )));
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically, or to stdout when `path` is `None`.
pub fn write_output(path: Option<&Path>, bytes: &[u8]) -> Result<(), Fail> {
    match path {
        Some(p) => barkeep_pomdp::io::write_atomic(p, bytes).map_err(Fail::pomdp),
        None => crate::out::write_bytes(bytes),
    }
}

/// Serialises to pretty JSON (these values always serialise).
pub fn json(v: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}
