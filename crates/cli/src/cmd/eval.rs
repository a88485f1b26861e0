//! `barkeep eval MODEL --policy FILE.policy [--sim-num N] [--sim-len L] [--seed S] [--json]`.

use std::path::PathBuf;

use barkeep_pomdp::belief::ExactUpdater;
use barkeep_pomdp::policy::read_policy_file;
use barkeep_pomdp::sim::{evaluate, EvalConfig};

use super::{json, load_model};
use crate::fail::{Fail, InputContext};
use crate::progress::Progress;

/// Arguments of `eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .pomdp file, or a built-in model's name (tiger, tag, rocksample_N_K).
    pub model: String,
    /// The policy: APPL .policy XML (dense or sparse vectors).
    #[arg(long, value_name = "FILE.policy")]
    pub policy: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = 1000)]
    pub sim_num: usize,
    /// Steps per episode; by default enough for γ^L < 1e-3 (100 when γ = 1), at most 10 000.
    #[arg(long)]
    pub sim_len: Option<usize>,
    /// Seed of the simulation (episode i uses stream i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON: mean, std_error, ci95, episodes, steps.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The default episode length for discount `g`.
fn default_len(g: f64) -> usize {
    if g >= 1.0 || g <= 0.0 {
        return if g <= 0.0 { 1 } else { 100 };
    }
    ((1e-3f64).ln() / g.ln()).ceil().clamp(1.0, 10_000.0) as usize
}

/// Runs `eval`.
pub fn run(a: Args) -> Result<(), Fail> {
    let m = load_model(&a.model)?;
    let policy = read_policy_file(&a.policy, m.n_actions()).input()?;
    if policy.n_states() != m.n_states() {
        return Err(Fail::input(format!(
            "{}: the policy's vectors have {} entries, the model has {} states",
            a.policy.display(),
            policy.n_states(),
            m.n_states()
        )));
    }
    if a.sim_num == 0 {
        return Err(Fail::input("--sim-num must be at least 1"));
    }
    let cfg = EvalConfig {
        episodes: a.sim_num,
        max_steps: a.sim_len.unwrap_or_else(|| default_len(m.discount())),
        seed: a.seed,
    };
    let updater = ExactUpdater::new(&m);
    let progress = Progress::new(cfg.episodes as u64, "episodes", a.quiet || a.json);
    let r = evaluate(&m, |_| &policy, &updater, &cfg, &|| progress.tick()).input()?;
    progress.finish();
    if a.json {
        print!("{}", json(&r));
    } else {
        println!(
            "mean discounted return {:.4} ± {:.4} (s.e.), 95% CI [{:.4}, {:.4}] over {} episodes of at most {} steps ({} steps in all)",
            r.mean, r.std_error, r.ci95[0], r.ci95[1], r.episodes, cfg.max_steps, r.steps
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn default_lengths() {
        assert_eq!(super::default_len(0.95), 135);
        assert_eq!(super::default_len(1.0), 100);
        assert_eq!(super::default_len(0.0), 1);
    }
}
