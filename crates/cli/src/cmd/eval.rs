//! `barkeep eval MODEL (--policy FILE.policy | --planner pomcp|pomcpow|pft) [--sim-num N]
//! [--sim-len L] [--seed S] [--json]`, with the planners' `--simulations`, `--rollout`,
//! `--exploration`, `--depth` and `--particles`.

use std::path::PathBuf;
use std::sync::Arc;

use barkeep_pomdp::belief::ExactUpdater;
use barkeep_pomdp::policy::{read_policy_file_within, LoadedPolicy};
use barkeep_pomdp::sim::{evaluate, EvalConfig, EvalResult};
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::online::belief_graph::{
    evaluate_on_beliefs, BeliefDecision, GraphConfig, GraphNode, GraphValue, PolicyDecision,
};
use barkeep_pomdp_solvers::online::despot::PolicyLower;
use barkeep_pomdp_solvers::online::evaluate::{
    despot_decision, evaluate_lasertag, evaluate_online, LeafName, OnlineConfig, PlannerName,
};
use barkeep_pomdp_solvers::online::Budget;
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
    /// POMCPOW (Sunberg & Kochenderfer 2018): progressive widening over actions (tried in order)
    /// and observations, weighted particle beliefs in its nodes, a particle filter of --particles
    /// at the root; widening as POMCPOW.jl's defaults (k = 10, α = 0.5).
    Pomcpow,
    /// PFT-DPW (Sunberg & Kochenderfer 2018): progressive widening over actions (in order) and
    /// observations, the exact belief in every node (equal observations merge, so small models
    /// get the exact belief tree), and leaves valued by running the --rollout policy on the
    /// belief (`mdp`: QMDP's action at the belief, not at a sampled state). --particles is not
    /// used: the belief is exact.
    Pft,
    /// DESPOT (Ye, Somani, Hsu & Lee, JAIR 2017): anytime search on --scenarios sampled scenarios
    /// of the exact belief, regularised by --lambda, with the model's MDP upper bound and, as the
    /// lower bound, the better of the blind policy and (--rollout mdp, the default) QMDP's
    /// action at the scenarios' belief simulated 30 steps, and of a --default-policy file's
    /// vectors when one is given; --simulations counts trials. --exploration is not used.
    Despot,
}

impl Planner {
    fn name(self) -> &'static str {
        match self {
            Planner::Pomcp => "pomcp",
            Planner::Pomcpow => "pomcpow",
            Planner::Pft => "pft",
            Planner::Despot => "despot",
        }
    }
}

/// How the planners estimate a new node.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rollout {
    /// The underlying MDP's best action for the sampled state (QMDP's vectors).
    Mdp,
    /// Uniformly random actions (as Silver & Veness give POMCP, without domain knowledge).
    Uniform,
    /// POMCP, POMCPOW: no rollout; a new node is worth its sampled state's MDP value (an
    /// optimistic offline bound).
    MdpValue,
    /// POMCP, POMCPOW: no rollout; a new node is worth its sampled state's best blind-policy
    /// value (a pessimistic offline bound).
    BlindValue,
}

impl Rollout {
    fn name(self) -> &'static str {
        match self {
            Rollout::Mdp => "mdp",
            Rollout::Uniform => "uniform",
            Rollout::MdpValue => "mdp-value",
            Rollout::BlindValue => "blind-value",
        }
    }
}

/// Arguments of `eval`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("agent").required(true).args(["policy", "planner"])))]
pub struct Args {
    /// A .pomdp or POMDPX file, or a built-in model's name (tiger, tag, rocksample_N_K, their
    /// mixed observability twins tag_momdp and rocksample_N_K_momdp, or lasertag: with --planner
    /// despot only, see `barkeep_pomdp::gen::LaserTag`).
    pub model: String,
    /// The policy: APPL .policy XML (dense or sparse vectors).
    #[arg(long, value_name = "FILE.policy")]
    pub policy: Option<PathBuf>,
    /// Plan online at every step instead of following a policy file.
    #[arg(long, value_enum)]
    pub planner: Option<Planner>,
    /// Number of episodes (default 1000 with --policy, 100 with --planner), 1 to 10^7.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub sim_num: Option<u64>,
    /// Steps per episode, 1 to 10^6; by default enough for γ^L < 1e-3 (100 when γ = 1), at most
    /// 10 000.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub sim_len: Option<u64>,
    /// Seed of the simulation (episode i uses stream i) and of the planner.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Planner: simulations per step (POMDPs.jl's tree_queries), 1 to 10^9.
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub simulations: u64,
    /// Planner: CPU seconds of search per step, in (0, 600], instead of --simulations (the
    /// returns then depend on the machine and are not reproducible).
    #[arg(long, value_name = "S")]
    pub time_per_step: Option<f64>,
    /// Planner: UCB1's exploration constant (default: the model's reward range, max R − min R).
    /// Silver & Veness set it to the range of the returns seen, which random rollouts can make
    /// far wider than one step's rewards: tune it.
    #[arg(long)]
    pub exploration: Option<f64>,
    /// Planner: search depth, rollouts included (as POMDPs.jl's BasicPOMCP), 1 to 10 000.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub depth: u64,
    /// Planner: the rollout policy (`mdp` needs a discount below 1).
    #[arg(long, value_enum, default_value = "mdp")]
    pub rollout: Rollout,
    /// Planner: particles drawn from the initial belief (POMCP's first root, POMCPOW's filter),
    /// 1 to 10^7 (at most 80 MB of states per episode thread).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub particles: u64,
    /// DESPOT: scenarios K sampled at the root, 1 to 10^6.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub scenarios: u64,
    /// DESPOT: the regularisation λ (what each action edge of the policy costs), in [0, 1e6].
    #[arg(long, default_value_t = 0.0)]
    pub lambda: f64,
    /// DESPOT: start a new node with the blind policy's lower bound and simulate the default
    /// policy only when a trial first reaches it (most children of an expansion are never
    /// visited); with --rollout mdp only.
    #[arg(long)]
    pub lazy_lower: bool,
    /// DESPOT: a policy file (APPL .policy XML, flat or factored, SARSOP's for instance) as
    /// another default policy: a node's lower bound is also the best vector's value at its
    /// scenarios, so the search starts from the policy and departs from it where its scenarios
    /// show a better action.
    #[arg(long, value_name = "FILE.policy")]
    pub default_policy: Option<PathBuf>,
    /// Instead of episodes, evaluate on the graph of the beliefs reached: draw the planner's
    /// action N times at each belief (1 to 10^6; once with --policy), follow every action drawn
    /// and every observation, and solve the chain's --sim-len-step equations. Exact given the
    /// draws' frequencies, with a bootstrap CI over them; for --policy and --planner despot,
    /// which decide from the exact belief alone. See
    /// `barkeep_pomdp_solvers::online::belief_graph`.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub belief_graph: Option<u64>,
    /// --belief-graph: beliefs expanded at most (1 to 10^7); the rest are bounded by the reward
    /// range.
    #[arg(long, value_name = "M", requires = "belief_graph", default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub graph_beliefs: u64,
    /// --belief-graph: a belief reached with a discounted probability below this is not
    /// expanded, in [0, 1].
    #[arg(
        long,
        value_name = "P",
        requires = "belief_graph",
        default_value_t = 1e-9
    )]
    pub graph_reach: f64,
    /// Print JSON: mean, std_error, ci95, episodes, steps, returns (each episode's, in order),
    /// and, with --planner, the planner's settings and its simulations per second.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Warns when the policy's `model="…"` names another model file than the one it is run on (the
/// sizes already agree: a renamed file is common, so this is no error).
fn warn_if_other_model(policy: &std::path::Path, named: Option<&str>, model: &str) {
    let base = |m: &str| {
        std::path::Path::new(m)
            .file_name()
            .map_or(m.to_string(), |n| n.to_string_lossy().into_owned())
    };
    let ours = base(model);
    // pomdpsol records the path it was given, barkeep the file name: the names are compared
    if let Some(named) = named.filter(|n| !n.is_empty() && base(n) != ours) {
        crate::out::note(format_args!(
            "barkeep: warning: {} was solved for the model `{named}`, and is run on `{ours}` (their sizes agree)",
            policy.display()
        ));
    }
}

/// Reads the policy file `path` for the model `m` (named `model` on the command line), flat or
/// factored (APPL's MOMDP form, read with the model's observed variables), refused when its
/// vectors are for another number of states.
fn read_policy_for_model(
    path: &std::path::Path,
    m: &TabularPomdp,
    model: &str,
) -> Result<LoadedPolicy, Fail> {
    // a file is streamed, so only its vectors are held: they may take half the memory budget
    // (at least 1 GiB, as any file read here), the model and the simulation the rest
    let cap = ((super::memory_budget_mb(None) * 1e6 / 2.0) as u64)
        .max(barkeep_pomdp::io::DEFAULT_READ_CAP);
    let (policy, named) =
        read_policy_file_within(path, m.n_actions(), m.state_factors(), cap).input()?;
    if policy.n_states() != m.n_states() {
        return Err(Fail::input(format!(
            "{}: the policy's vectors have {} entries, the model has {} states",
            path.display(),
            policy.n_states(),
            m.n_states()
        )));
    }
    // after the sizes' check, which the warning says passed
    warn_if_other_model(path, named.as_deref(), model);
    Ok(policy)
}

/// What `eval --belief-graph --json` prints.
#[derive(Serialize)]
struct GraphReport<'a> {
    kind: &'static str,
    #[serde(flatten)]
    value: &'a GraphValue,
    /// The planner, or `policy` for a policy file.
    planner: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    policy: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    simulations_per_step: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    time_per_step: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    scenarios: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    depth: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    default_policy: Option<String>,
    wall_s: f64,
}

/// `eval --belief-graph`: `decision` (a policy file's, or DESPOT's as `online` sets it up)
/// evaluated on the graph of the beliefs it reaches, and printed.
fn graph_eval(
    a: &Args,
    m: &TabularPomdp,
    decision: &dyn BeliefDecision,
    online: Option<&OnlineConfig>,
    horizon: usize,
) -> Result<(), Fail> {
    if !(0.0..=1.0).contains(&a.graph_reach) {
        return Err(Fail::input(format!(
            "--graph-reach must be a probability in [0, 1], found {}",
            a.graph_reach
        )));
    }
    if a.sim_num.is_some() {
        return Err(Fail::input(
            "--sim-num counts episodes, and --belief-graph runs none: leave one out",
        ));
    }
    // a signal or the memory budget stops the expansion; the graph so far is then valued, its
    // unexpanded beliefs bounded
    crate::stop::install();
    crate::stop::set_memory_budget(super::memory_budget_mb(None));
    let cfg = GraphConfig {
        searches: a.belief_graph.unwrap_or(1) as usize,
        max_beliefs: a.graph_beliefs as usize,
        min_reach: a.graph_reach,
        horizon,
        seed: a.seed,
        cancel: crate::stop::cancel(),
        ..GraphConfig::default()
    };
    let start = std::time::Instant::now();
    let v = evaluate_on_beliefs(m, decision, &cfg).map_err(Fail::solver)?;
    let wall_s = start.elapsed().as_secs_f64();
    if a.json {
        return crate::out::print(json(&GraphReport {
            kind: "belief-graph",
            value: &v,
            planner: if online.is_some() { "despot" } else { "policy" },
            policy: a.policy.as_ref().map(|p| p.display().to_string()),
            simulations_per_step: online
                .filter(|_| a.time_per_step.is_none())
                .map(|_| a.simulations),
            time_per_step: a.time_per_step.filter(|_| online.is_some()),
            scenarios: online.map(|o| o.scenarios),
            depth: online.map(|o| o.depth),
            default_policy: a.default_policy.as_ref().map(|p| p.display().to_string()),
            wall_s,
        }));
    }
    let value = if v.lower == v.upper {
        format!("{:.4}", v.lower)
    } else {
        format!(
            "in [{:.4}, {:.4}] (beliefs left unexpanded bounded by the reward range)",
            v.lower, v.upper
        )
    };
    crate::out::println(format_args!(
        "expected discounted return over {horizon} steps {value}, 95% CI [{:.4}, {:.4}] over the planner's draws (bootstrap); {} beliefs, {} expanded, {} searches, {:.1} s{}",
        v.ci95[0],
        v.ci95[1],
        v.beliefs,
        v.expanded,
        v.searches,
        wall_s,
        if v.complete {
            ""
        } else {
            "; stopped early by a signal or the memory budget"
        }
    ))?;
    let mut order: Vec<&GraphNode> = v
        .nodes
        .iter()
        .filter(|n| n.expanded && !n.counts.is_empty())
        .collect();
    order.sort_by(|x, y| y.occupancy.total_cmp(&x.occupancy));
    for n in order.iter().take(12) {
        let shown = n.belief.len().min(6);
        let mut belief: Vec<String> = n.belief[..shown]
            .iter()
            .map(|&(s, p)| format!("{}={p:.4}", m.state_label(s as usize)))
            .collect();
        if n.belief.len() > shown {
            belief.push(format!("… {} more", n.belief.len() - shown));
        }
        let actions: Vec<String> = n
            .counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(i, c)| format!("{} {c}", m.action_label(i)))
            .collect();
        crate::out::println(format_args!(
            "  {{{}}} occupancy {:.4}, depth {}: {}",
            belief.join(", "),
            n.occupancy,
            n.depth,
            actions.join(", ")
        ))?;
    }
    Ok(())
}

/// What `eval --planner --json` prints.
#[derive(Serialize)]
struct PlannerReport<'a> {
    #[serde(flatten)]
    result: &'a EvalResult,
    planner: &'static str,
    rollout: &'static str,
    simulations_per_step: u64,
    /// The CPU seconds per step when the budget is a time (then `simulations_per_step` is not
    /// what was run; `simulations_per_s` says what was).
    time_per_step_s: Option<f64>,
    /// The same, under the name issue 19's scripts read.
    time_per_step: Option<f64>,
    exploration: f64,
    depth: usize,
    particles: usize,
    /// DESPOT's scenarios and regularisation.
    #[serde(skip_serializing_if = "Option::is_none")]
    scenarios: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lambda: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lazy_lower: Option<bool>,
    /// DESPOT's supplied default policy: the file, and its vectors.
    #[serde(skip_serializing_if = "Option::is_none")]
    default_policy: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    default_policy_vectors: Option<usize>,
    simulations_per_s: f64,
    wall_s: f64,
}

impl Planner {
    fn library(self) -> PlannerName {
        match self {
            Planner::Pomcp => PlannerName::Pomcp,
            Planner::Pomcpow => PlannerName::Pomcpow,
            Planner::Pft => PlannerName::Pft,
            Planner::Despot => PlannerName::Despot,
        }
    }
}

impl Rollout {
    fn library(self) -> LeafName {
        match self {
            Rollout::Mdp => LeafName::Mdp,
            Rollout::Uniform => LeafName::Uniform,
            Rollout::MdpValue => LeafName::MdpValue,
            Rollout::BlindValue => LeafName::BlindValue,
        }
    }
}

/// Runs `eval`.
pub fn run(a: Args) -> Result<(), Fail> {
    // LaserTag has no tabular form (its readings are too many): its dynamics stand in for the
    // model where only sizes, the discount and rewards are needed
    let lasertag = a
        .model
        .eq_ignore_ascii_case(barkeep_pomdp::gen::LaserTag::NAME)
        .then(barkeep_pomdp::gen::LaserTag::new);
    let tabular;
    let m = match &lasertag {
        Some(l) => l.dynamics(),
        None => {
            tabular = load_model(&a.model)?;
            &tabular
        }
    };
    let episodes = a
        .sim_num
        .map_or(if a.planner.is_some() { 100 } else { 1000 }, |n| n as usize);
    if !(a.lambda.is_finite() && (0.0..=1e6).contains(&a.lambda)) {
        return Err(Fail::input(format!(
            "--lambda must be a number in [0, 1e6], found {}",
            a.lambda
        )));
    }
    if let Some(x) = a.exploration {
        if !(x.is_finite() && (0.0..=1e12).contains(&x)) {
            return Err(Fail::input(format!(
                "--exploration must be a number in [0, 1e12], found {x}"
            )));
        }
    }
    let cfg = EvalConfig {
        episodes,
        max_steps: a.sim_len.map_or_else(
            || barkeep_pomdp::sim::default_episode_length(m.discount()),
            |n| n as usize,
        ),
        seed: a.seed,
    };
    let progress = Progress::new(cfg.episodes as u64, "episodes", a.quiet || a.json);
    let (r, report) = match (&a.policy, a.planner) {
        (Some(_), _) if lasertag.is_some() => {
            return Err(Fail::input(
                "lasertag has no tabular form to run a policy file on: give --planner despot",
            ))
        }
        (Some(path), _) => {
            let policy = read_policy_for_model(path, m, &a.model)?;
            if a.belief_graph.is_some() {
                return graph_eval(&a, m, &PolicyDecision(&policy), None, cfg.max_steps);
            }
            let updater = ExactUpdater::new(m);
            let r = evaluate(m, |_| &policy, &updater, &cfg, &|| progress.tick()).input()?;
            (r, None)
        }
        (None, Some(planner)) => {
            // the search tree grows by about one node and its action edges per simulation, and
            // every episode thread keeps one: refuse a budget that cannot fit before it is spent
            let per_simulation = 128 + 48 * m.n_actions() as u64;
            let threads = std::thread::available_parallelism()
                .map_or(1, |n| n.get())
                .min(episodes) as u64;
            if let Some(t) = a.time_per_step {
                if !(t > 0.0 && t <= 600.0) {
                    return Err(Fail::input(format!(
                        "--time-per-step must be a number of CPU seconds in (0, 600], found {t:?}"
                    )));
                }
            }
            // a time budget's tree is bounded by the fastest search rate seen (about 2·10^6
            // simulations per CPU second on small models)
            let simulations = a
                .time_per_step
                .map_or(a.simulations, |t| (t * 2e6).ceil() as u64);
            let bytes = simulations as u128 * per_simulation as u128 * threads as u128
                + a.particles as u128 * 8 * threads as u128;
            let budget = super::memory_budget_mb(None);
            if bytes as f64 / 1e6 > budget {
                return Err(Fail::input(format!(
                    "--simulations {} with --particles {} needs about {:.0} MB of search trees on {threads} threads ({per_simulation} B per simulation), more than the {budget:.0} MB available",
                    simulations,
                    a.particles,
                    bytes as f64 / 1e6
                )));
            }
            let default_policy = match &a.default_policy {
                None => None,
                Some(_) if planner != Planner::Despot => {
                    return Err(Fail::input(format!(
                        "--default-policy is DESPOT's: give --planner despot, not {}",
                        planner.name()
                    )))
                }
                Some(_) if lasertag.is_some() => {
                    return Err(Fail::input(
                        "lasertag has no tabular form to read a policy's vectors on: leave out --default-policy",
                    ))
                }
                Some(path) => {
                    let policy = read_policy_for_model(path, m, &a.model)?;
                    // the search holds the vectors again, state-major: refuse a copy that cannot fit
                    let need_mb = PolicyLower::bytes_for(&policy) as f64 / 1e6;
                    let resident = barkeep_pomdp_solvers::executor::rss_mb().unwrap_or(0.0);
                    if resident + need_mb > budget {
                        return Err(Fail::input(format!(
                            "{}: DESPOT holds the policy's vectors again for its scenarios, {need_mb:.0} MB more than the {resident:.0} MB in use, beyond the {budget:.0} MB available",
                            path.display()
                        )));
                    }
                    Some(Arc::new(PolicyLower::new(&policy)))
                }
            };
            let (lo, hi) = m.reward_range();
            let online = OnlineConfig {
                planner: planner.library(),
                rollout: a.rollout.library(),
                depth: a.depth as usize,
                exploration: a.exploration.unwrap_or(hi - lo),
                budget: match a.time_per_step {
                    Some(t) => Budget::CpuTime(std::time::Duration::from_secs_f64(t)),
                    None => Budget::Simulations(a.simulations),
                },
                particles: a.particles as usize,
                scenarios: a.scenarios as usize,
                lambda: a.lambda,
                lazy_lower: a.lazy_lower,
                default_policy,
                seed: a.seed,
            };
            if a.belief_graph.is_some() {
                if lasertag.is_some() {
                    return Err(Fail::input(
                        "lasertag has no tabular form to follow beliefs on: leave out --belief-graph",
                    ));
                }
                let despot = despot_decision(m, &online).map_err(|e| {
                    Fail::input(format!(
                        "--belief-graph: {e} (it takes --policy or --planner despot)"
                    ))
                })?;
                return graph_eval(&a, m, &despot, Some(&online), cfg.max_steps);
            }
            let run = match &lasertag {
                Some(l) => evaluate_lasertag(l, &online, &cfg, &|| progress.tick()),
                None => evaluate_online(m, &online, &cfg, &|| progress.tick()),
            }
            .map_err(|e| match e {
                SolverError::Invalid { what, message } if what == "rollout mdp" => {
                    Fail::input(format!("--rollout mdp: {message} (try --rollout uniform)"))
                }
                e => Fail::solver(e),
            })?;
            let (r, rate, wall) = (run.result, run.simulations_per_s, run.wall_s);
            (r, Some((planner, online, rate, wall)))
        }
        (None, None) => return Err(Fail::input("give --policy FILE or --planner NAME")),
    };
    progress.finish();
    match (&report, a.json) {
        (None, true) => crate::out::print(json(&r))?,
        (Some((planner, online, rate, wall)), true) => crate::out::print(json(&PlannerReport {
            result: &r,
            planner: planner.name(),
            rollout: a.rollout.name(),
            simulations_per_step: a.simulations,
            time_per_step_s: a.time_per_step,
            time_per_step: a.time_per_step,
            exploration: online.exploration,
            depth: online.depth,
            particles: online.particles,
            scenarios: (*planner == Planner::Despot).then_some(online.scenarios),
            lambda: (*planner == Planner::Despot).then_some(online.lambda),
            lazy_lower: (*planner == Planner::Despot).then_some(online.lazy_lower),
            default_policy: a.default_policy.as_ref().map(|p| p.display().to_string()),
            default_policy_vectors: online.default_policy.as_ref().map(|p| p.len()),
            simulations_per_s: *rate,
            wall_s: *wall,
        }))?,
        (_, false) => {
            if r.episodes > 1 {
                crate::out::println(format_args!(
                    "mean discounted return {:.4} ± {:.4} (s.e.), 95% CI [{:.4}, {:.4}] over {} episodes of at most {} steps ({} steps in all)",
                    r.mean, r.std_error, r.ci95[0], r.ci95[1], r.episodes, cfg.max_steps, r.steps
                ))?;
            } else {
                crate::out::println(format_args!(
                    "discounted return {:.4} of one episode of at most {} steps ({} steps; one episode gives no standard error or CI: --sim-num 2 or more does)",
                    r.mean, cfg.max_steps, r.steps
                ))?;
            }
            if let Some((planner, o, rate, wall)) = &report {
                let budget = match a.time_per_step {
                    Some(t) => format!("{t} CPU s per step"),
                    None => format!("{} simulations per step", a.simulations),
                };
                let belief = match planner {
                    Planner::Pft => "exact beliefs".to_string(),
                    Planner::Despot => format!(
                        "exact beliefs, {} scenarios, λ = {}{}",
                        o.scenarios,
                        o.lambda,
                        o.default_policy.as_ref().map_or(String::new(), |p| format!(
                            ", a default policy of {} vectors",
                            p.len()
                        ))
                    ),
                    _ => format!("{} particles", o.particles),
                };
                crate::out::println(format_args!(
                    "{}: {budget}, {} rollouts, exploration {}, depth {}, {belief}; {:.0} simulations/s per search thread, {:.1} s",
                    planner.name(), a.rollout.name(), o.exploration, o.depth, rate, wall
                ))?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn default_lengths() {
        assert_eq!(barkeep_pomdp::sim::default_episode_length(0.95), 135);
        assert_eq!(barkeep_pomdp::sim::default_episode_length(1.0), 100);
        assert_eq!(barkeep_pomdp::sim::default_episode_length(0.0), 1);
    }
}
