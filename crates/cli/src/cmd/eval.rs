//! `barkeep eval MODEL (--policy FILE.policy | --planner pomcp) [--sim-num N] [--sim-len L]
//! [--seed S] [--json]`, with POMCP's `--simulations`, `--exploration`, `--depth`, `--particles`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use barkeep_pomdp::belief::ExactUpdater;
use barkeep_pomdp::policy::read_policy_file;
use barkeep_pomdp::rng::{mix64, SimRng};
use barkeep_pomdp::sim::{evaluate, evaluate_agents, Agent, EvalConfig, EvalResult};
use barkeep_pomdp::{DiscreteActions, TabularPomdp};
use barkeep_pomdp_solvers::online::pomcp::{Pomcp, PomcpConfig};
use barkeep_pomdp_solvers::online::{Budget, MdpRollout, RolloutPolicy, UniformRollout};
use barkeep_pomdp_solvers::SolverError;
use serde::Serialize;

use super::{json, load_model};
use crate::fail::{Fail, InputContext};
use crate::progress::Progress;

/// The online planners `eval` can run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Planner {
    /// POMCP (Silver & Veness 2010): a UCB1 tree search from the particles it collects, its new
    /// nodes valued by rollouts (see --rollout).
    Pomcp,
}

/// How POMCP estimates a new node.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rollout {
    /// The underlying MDP's best action for the sampled state (QMDP's vectors).
    Mdp,
    /// Uniformly random actions (POMCP as Silver & Veness give it, without domain knowledge).
    Uniform,
}

/// Arguments of `eval`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("agent").required(true).args(["policy", "planner"])))]
pub struct Args {
    /// A .pomdp file, or a built-in model's name (tiger, tag, rocksample_N_K).
    pub model: String,
    /// The policy: APPL .policy XML (dense or sparse vectors).
    #[arg(long, value_name = "FILE.policy")]
    pub policy: Option<PathBuf>,
    /// Plan online at every step instead of following a policy file.
    #[arg(long, value_enum)]
    pub planner: Option<Planner>,
    /// Number of episodes (default 1000 with --policy, 100 with --planner).
    #[arg(long)]
    pub sim_num: Option<usize>,
    /// Steps per episode; by default enough for γ^L < 1e-3 (100 when γ = 1), at most 10 000.
    #[arg(long)]
    pub sim_len: Option<usize>,
    /// Seed of the simulation (episode i uses stream i) and of the planner.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// POMCP: simulations per step (POMDPs.jl's tree_queries).
    #[arg(long, default_value_t = 10_000)]
    pub simulations: u64,
    /// POMCP: UCB1's exploration constant (default: the model's reward range, max R − min R).
    /// Silver & Veness set it to the range of the returns seen, which random rollouts can make
    /// far wider than one step's rewards: tune it.
    #[arg(long)]
    pub exploration: Option<f64>,
    /// POMCP: search depth, rollouts included (as POMDPs.jl's BasicPOMCP).
    #[arg(long, default_value_t = 20)]
    pub depth: usize,
    /// POMCP: the rollout policy (`mdp` needs a discount below 1).
    #[arg(long, value_enum, default_value = "mdp")]
    pub rollout: Rollout,
    /// POMCP: particles drawn from the initial belief.
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Print JSON: mean, std_error, ci95, episodes, steps (and, with --planner, the planner's
    /// settings and its simulations per second).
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

/// What `eval --planner --json` prints.
#[derive(Serialize)]
struct PlannerReport<'a> {
    #[serde(flatten)]
    result: &'a EvalResult,
    planner: &'static str,
    rollout: &'static str,
    simulations_per_step: u64,
    exploration: f64,
    depth: usize,
    particles: usize,
    simulations_per_s: f64,
    wall_s: f64,
}

/// POMCP counting the simulations and the time its searches took.
struct Counted<'m, 'c, R> {
    planner: Pomcp<'m, TabularPomdp, R>,
    simulations: &'c AtomicU64,
    search_us: &'c AtomicU64,
}

impl<R: RolloutPolicy<usize, usize>> Agent<usize, usize> for Counted<'_, '_, R> {
    type Error = SolverError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<usize, SolverError> {
        let (action, info) = self.planner.search()?;
        self.simulations
            .fetch_add(info.simulations, Ordering::Relaxed);
        self.search_us
            .fetch_add((info.wall_s * 1e6) as u64, Ordering::Relaxed);
        Ok(action)
    }

    fn observe(&mut self, a: &usize, o: &usize, _rng: &mut SimRng) -> Result<(), SolverError> {
        self.planner.update(a, o)
    }
}

/// Runs POMCP over the episodes: the returns, its simulations per second of search and the wall
/// time.
fn run_pomcp<R: RolloutPolicy<usize, usize> + Clone + Sync>(
    m: &TabularPomdp,
    config: &PomcpConfig,
    rollout: R,
    cfg: &EvalConfig,
    progress: &Progress,
) -> Result<(EvalResult, f64, f64), Fail> {
    // the settings are checked once, before any episode
    Pomcp::new(m, config.clone(), rollout.clone()).map_err(Fail::solver)?;
    let (simulations, search_us) = (AtomicU64::new(0), AtomicU64::new(0));
    let start = Instant::now();
    let r = evaluate_agents(
        m,
        |i| {
            let config = PomcpConfig {
                seed: mix64(config.seed ^ mix64(i as u64)),
                ..config.clone()
            };
            Ok(Counted {
                planner: Pomcp::new(m, config, rollout.clone())?,
                simulations: &simulations,
                search_us: &search_us,
            })
        },
        cfg,
        &|| progress.tick(),
    )
    .map_err(Fail::solver)?;
    let search_s = search_us.load(Ordering::Relaxed) as f64 / 1e6;
    let sims = simulations.load(Ordering::Relaxed) as f64;
    let rate = if search_s > 0.0 { sims / search_s } else { 0.0 };
    Ok((r, rate, start.elapsed().as_secs_f64()))
}

/// Runs `eval`.
pub fn run(a: Args) -> Result<(), Fail> {
    let m = load_model(&a.model)?;
    let episodes = a
        .sim_num
        .unwrap_or(if a.planner.is_some() { 100 } else { 1000 });
    if episodes == 0 {
        return Err(Fail::input("--sim-num must be at least 1"));
    }
    let cfg = EvalConfig {
        episodes,
        max_steps: a.sim_len.unwrap_or_else(|| default_len(m.discount())),
        seed: a.seed,
    };
    let progress = Progress::new(cfg.episodes as u64, "episodes", a.quiet || a.json);
    let (r, report) = match (&a.policy, a.planner) {
        (Some(path), _) => {
            let policy = read_policy_file(path, m.n_actions()).input()?;
            if policy.n_states() != m.n_states() {
                return Err(Fail::input(format!(
                    "{}: the policy's vectors have {} entries, the model has {} states",
                    path.display(),
                    policy.n_states(),
                    m.n_states()
                )));
            }
            let updater = ExactUpdater::new(&m);
            let r = evaluate(&m, |_| &policy, &updater, &cfg, &|| progress.tick()).input()?;
            (r, None)
        }
        (None, Some(Planner::Pomcp)) => {
            let (lo, hi) = m.reward_range();
            let config = PomcpConfig {
                max_depth: a.depth,
                exploration: a.exploration.unwrap_or(hi - lo),
                budget: Budget::Simulations(a.simulations),
                initial_particles: a.particles,
                seed: a.seed,
                ..Default::default()
            };
            let (r, rate, wall) = match a.rollout {
                Rollout::Uniform => {
                    let rollout = UniformRollout::new(m.actions()).map_err(Fail::solver)?;
                    run_pomcp(&m, &config, rollout, &cfg, &progress)?
                }
                Rollout::Mdp => {
                    let rollout = MdpRollout::for_model(&m).map_err(|e| {
                        Fail::input(format!("--rollout mdp: {e} (try --rollout uniform)"))
                    })?;
                    run_pomcp(&m, &config, rollout, &cfg, &progress)?
                }
            };
            (r, Some((config, rate, wall)))
        }
        (None, None) => return Err(Fail::input("give --policy FILE or --planner NAME")),
    };
    progress.finish();
    match (&report, a.json) {
        (None, true) => print!("{}", json(&r)),
        (Some((config, rate, wall)), true) => print!(
            "{}",
            json(&PlannerReport {
                result: &r,
                planner: "pomcp",
                rollout: match a.rollout {
                    Rollout::Uniform => "uniform",
                    Rollout::Mdp => "mdp",
                },
                simulations_per_step: a.simulations,
                exploration: config.exploration,
                depth: config.max_depth,
                particles: config.initial_particles,
                simulations_per_s: *rate,
                wall_s: *wall,
            })
        ),
        (_, false) => {
            println!(
                "mean discounted return {:.4} ± {:.4} (s.e.), 95% CI [{:.4}, {:.4}] over {} episodes of at most {} steps ({} steps in all)",
                r.mean, r.std_error, r.ci95[0], r.ci95[1], r.episodes, cfg.max_steps, r.steps
            );
            if let Some((config, rate, wall)) = &report {
                println!(
                    "POMCP: {} simulations per step, {:?} rollouts, exploration {}, depth {}, {} particles; {:.0} simulations/s per search thread, {:.1} s",
                    a.simulations, a.rollout, config.exploration, config.max_depth, config.initial_particles, rate, wall
                );
            }
        }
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
