//! The pouring experiments as library functions, with the protocol they follow: which seeds tune
//! and which report, how many episodes each row gets, and the sweep over tasks × K × sensor noise
//! × planners that `barkeep pour --sweep` prints and plots.
//!
//! **Seeds.** Episode seeds from [`TUNING_SEEDS`] (1 to 999 999) are for choosing constants;
//! reported figures use seeds from [`REPORTING_SEED`] (10⁶) on, the default of `--seed`. A run
//! says which range its seeds fall in ([`seed_role`]).

use std::time::Instant;

use serde::Serialize;

use super::agents::{solve_offline, PlannerConfig, PlannerFactory, PlannerKind};
use super::eval::{evaluate, geometric_world, summarise, Summary, WorldMaker};
use super::tabular::{DiscretePour, Discretisation};
use super::{LatentPour, Scenario, Sensor, TaskKind};
use crate::error::Result;

/// The seeds constants are tuned on.
pub const TUNING_SEEDS: std::ops::RangeInclusive<u64> = 1..=999_999;

/// The first reporting seed (the default of `--seed`).
pub const REPORTING_SEED: u64 = 1_000_000;

/// Whether the seeds `first..=last` are tuning seeds, reporting seeds, or both.
pub fn seed_role(first: u64, last: u64) -> &'static str {
    if last < REPORTING_SEED {
        if first >= *TUNING_SEEDS.start() {
            "tuning"
        } else {
            "other"
        }
    } else if first >= REPORTING_SEED {
        "reporting"
    } else {
        "mixed"
    }
}

/// Whether a planner's episodes are expensive: a search per step (POMCP, POMCPOW, rollout, PFT)
/// or a dynamic programme per episode (the references).
pub fn is_expensive(kind: PlannerKind) -> bool {
    matches!(
        kind,
        PlannerKind::Pomcp
            | PlannerKind::Pomcpow
            | PlannerKind::Rollout
            | PlannerKind::Pft
            | PlannerKind::GreedyDp
            | PlannerKind::PftDp
            | PlannerKind::Optimum
            | PlannerKind::PerfectSensor
    )
}

/// How to run one planner on one scenario.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The planners' parameters.
    pub config: PlannerConfig,
    /// Episodes.
    pub episodes: usize,
    /// The first episode's seed.
    pub first_seed: u64,
    /// SARSOP trials on the discretised model.
    pub sarsop_iterations: u64,
    /// The discretised model SARSOP plans on.
    pub discretisation: Discretisation,
    /// Episodes are added (doubling, on the next seeds) while the 95 % CI's half-width is above
    /// this fraction of the mean, up to `max_episodes` (None: exactly `episodes`).
    pub relative_precision: Option<f64>,
    /// The most episodes the precision rule may run.
    pub max_episodes: usize,
    /// How far the planners' pouring model is from the world's, per pour (mL RMS; 0 when the
    /// world is the model; the calibration's held-out error in the particle scene). The
    /// planners count it as part of each receiver's sensor bias (a pour's error stays in the
    /// receiver's content, as a bias stays in its readings); the world's sensor is unchanged.
    pub model_error_ml: f64,
}

/// The scenario the planners plan with: `world`'s, with a model error of `error_ml` per pour
/// added to the sensor bias in quadrature.
pub fn planning_scenario(world: &Scenario, error_ml: f64) -> Scenario {
    let extra = world.sensor.expected(&world.receiver, error_ml);
    Scenario {
        sensor_bias: world.sensor_bias.hypot(extra),
        ..world.clone()
    }
}

/// The half-width of a summary's 95 % CI over its mean (∞ for a zero mean).
pub fn relative_half_width(s: &Summary) -> f64 {
    let h = 0.5 * (s.ci95[1] - s.ci95[0]);
    if s.mean_error_pct > 0.0 {
        h / s.mean_error_pct
    } else if h > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// What one run reports besides its summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunInfo {
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// SARSOP's bounds at the initial belief of the discretised model, when it ran.
    pub sarsop_bounds: Option<[f64; 2]>,
}

/// One run's figures, as `barkeep pour --json` prints them and the Python package returns them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// The task's name.
    pub task: &'static str,
    /// Receivers.
    pub glasses: usize,
    /// The planner's name.
    pub planner: &'static str,
    /// Episodes run.
    pub episodes: usize,
    /// The first and last episode seeds.
    pub seeds: [u64; 2],
    /// Whether the seeds are tuning or reporting seeds ([`seed_role`]).
    pub seed_role: &'static str,
    /// Mean error per receiver, % of the target.
    pub mean_error_pct: f64,
    /// Its 95 % confidence interval (Student t over episodes).
    pub ci95: [f64; 2],
    /// The 95th percentile of the error per receiver.
    pub p95_error_pct: f64,
    /// The worst error per receiver.
    pub worst_error_pct: f64,
    /// Mean error of each receiver.
    pub per_glass: Vec<f64>,
    /// Pours per episode.
    pub mean_pours: f64,
    /// Mean error plus the pours' cost per receiver.
    pub objective: f64,
    /// Its 95 % confidence interval.
    pub objective_ci95: [f64; 2],
    /// The receivers' sensor.
    pub sensor: Sensor,
    /// The sensor's bias (standard deviation, mm or g).
    pub sensor_bias: f64,
    /// The arm's angle noise, degrees.
    pub angle_noise_deg: f64,
    /// The calibrated model's error per pour in the particle scene, mL (0 in the geometry).
    pub model_error_ml: f64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// The online planners' CPU seconds per decision, when their budget is a time.
    pub time_per_step_s: Option<f64>,
    /// The pour cost PFT and the rollout planner searched with, when not the task's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan_pour_cost: Option<f64>,
    /// SARSOP's bounds on the discretised model, when it ran.
    pub sarsop_bounds: Option<[f64; 2]>,
}

impl RunReport {
    /// The report of a run of `kind` on `scenario` with `spec`.
    pub fn new(
        scenario: &Scenario,
        kind: PlannerKind,
        spec: &RunSpec,
        summary: &Summary,
        info: &RunInfo,
    ) -> Self {
        let s = summary;
        RunReport {
            task: s.task.name(),
            glasses: s.glasses,
            planner: kind.name(),
            episodes: s.episodes,
            seeds: s.seeds,
            seed_role: seed_role(s.seeds[0], s.seeds[1]),
            mean_error_pct: s.mean_error_pct,
            ci95: s.ci95,
            p95_error_pct: s.p95_error_pct,
            worst_error_pct: s.worst_error_pct,
            per_glass: s.per_glass.clone(),
            mean_pours: s.mean_pours,
            objective: s.objective,
            objective_ci95: s.objective_ci95,
            sensor: scenario.sensor,
            sensor_bias: scenario.sensor_bias,
            angle_noise_deg: scenario.angle_noise_deg,
            model_error_ml: spec.model_error_ml,
            wall_s: info.wall_s,
            time_per_step_s: spec.config.time_per_step_s,
            plan_pour_cost: spec.config.plan_pour_cost,
            sarsop_bounds: info.sarsop_bounds,
        }
    }
}

/// Runs `kind` on `scenario` in the world `make_world` builds (the geometry when None).
pub fn run_planner(
    scenario: &Scenario,
    kind: PlannerKind,
    spec: &RunSpec,
    make_world: Option<&WorldMaker<'_>>,
    progress: &(dyn Fn() + Sync),
) -> Result<(Summary, RunInfo)> {
    let t = Instant::now();
    let model = LatentPour::new(scenario.clone())?;
    let planning = LatentPour::new(planning_scenario(scenario, spec.model_error_ml))?;
    let mut bounds = None;
    let offline = if kind == PlannerKind::Sarsop {
        let d = DiscretePour::new(&planning, spec.discretisation)?;
        let (policy, lo, hi) = solve_offline(&d, spec.sarsop_iterations)?;
        bounds = Some([lo, hi]);
        Some((d, policy))
    } else {
        None
    };
    let factory = PlannerFactory::new(
        &planning,
        spec.config.clone(),
        offline.as_ref().map(|(d, p)| (d, p)),
    )?;
    let run = |world: &WorldMaker<'_>| -> Result<Summary> {
        let (mut summary, mut episodes) = evaluate(
            &model,
            &factory,
            kind,
            spec.episodes,
            spec.first_seed,
            world,
            progress,
        )?;
        if let Some(rel) = spec.relative_precision {
            while relative_half_width(&summary) > rel && episodes.len() < spec.max_episodes {
                let more = episodes.len().min(spec.max_episodes - episodes.len());
                let next = spec.first_seed + episodes.len() as u64;
                let (_, extra) = evaluate(&model, &factory, kind, more, next, world, progress)?;
                episodes.extend(extra);
                let last = spec.first_seed + episodes.len() as u64 - 1;
                summary = summarise(&model, kind, [spec.first_seed, last], &episodes);
            }
        }
        Ok(summary)
    };
    let summary = match make_world {
        Some(w) => run(w)?,
        None => run(&geometric_world(&model))?,
    };
    Ok((
        summary,
        RunInfo {
            wall_s: t.elapsed().as_secs_f64(),
            sarsop_bounds: bounds,
        },
    ))
}

/// The sweep's scenarios: every task at K = 2..6 with a 2 mm level sensor, and equal split also
/// at 1 and 4 mm; everything else from `base`.
pub fn sweep_scenarios(base: &Scenario) -> Vec<Scenario> {
    let mut out = Vec::new();
    for task in [
        TaskKind::MatchFirst,
        TaskKind::EqualSplit,
        TaskKind::FixedServing,
    ] {
        for k in 2..=6 {
            let sigmas: &[f64] = if task == TaskKind::EqualSplit {
                &[1.0, 2.0, 4.0]
            } else {
                &[2.0]
            };
            for &sigma in sigmas {
                out.push(Scenario {
                    task,
                    glasses: k,
                    sensor: Sensor::Level { sigma_mm: sigma },
                    ..base.clone()
                });
            }
        }
    }
    out
}

/// How a sweep runs.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// The planners' parameters.
    pub config: PlannerConfig,
    /// Episodes for the cheap planners (default 500).
    pub episodes: usize,
    /// Episodes for the expensive planners ([`is_expensive`]; default 200).
    pub expensive_episodes: usize,
    /// The first episode's seed.
    pub first_seed: u64,
    /// SARSOP trials on the discretised model.
    pub sarsop_iterations: u64,
    /// The discretised model SARSOP plans on.
    pub discretisation: Discretisation,
    /// The planners, in table order.
    pub planners: Vec<PlannerKind>,
    /// A row gets more episodes (doubling, up to 4× its count) while its 95 % CI's half-width
    /// is above this fraction of its mean (default 0.1).
    pub relative_precision: f64,
}

/// Runs every planner of `spec` on every scenario of [`sweep_scenarios`], taking the rows of
/// `done` (an earlier, interrupted run from the same first seed) as they are (the references, which
/// never see the sensor, and the searching planners, POMCP and POMCPOW, only at 2 mm), each row with at least its episode count and more while
/// its CI is wider than `spec.relative_precision` of its mean (a sequential rule, so the
/// interval's coverage is a little below 95 % on the rows that needed more); `progress` is told
/// each row as it is done.
pub fn run_sweep(
    base: &Scenario,
    spec: &SweepSpec,
    done: &[Summary],
    progress: &mut dyn FnMut(&Summary, &RunInfo),
) -> Result<Vec<Summary>> {
    let mut rows = Vec::new();
    for sc in sweep_scenarios(base) {
        for &kind in &spec.planners {
            let same = |r: &&Summary| {
                r.task == sc.task
                    && r.glasses == sc.glasses
                    && r.noise == sc.sensor.sigma()
                    && r.planner == kind
                    && r.seeds[0] == spec.first_seed
            };
            if let Some(r) = done.iter().find(same) {
                rows.push(r.clone());
                continue;
            }
            // away from 2 mm: the references see exactly, so their rows would repeat the 2 mm
            // ones; the searching planners are left to the 2 mm table, for time
            // (the expensive planners are exactly the references and the searching ones)
            if sc.sensor.sigma() != 2.0 && is_expensive(kind) {
                continue;
            }
            let episodes = if is_expensive(kind) {
                spec.expensive_episodes
            } else {
                spec.episodes
            };
            let run = RunSpec {
                config: spec.config.clone(),
                episodes,
                first_seed: spec.first_seed,
                sarsop_iterations: spec.sarsop_iterations,
                discretisation: spec.discretisation,
                relative_precision: Some(spec.relative_precision),
                max_episodes: 4 * episodes,
                model_error_ml: 0.0,
            };
            let (summary, info) = run_planner(&sc, kind, &run, None, &|| {})?;
            progress(&summary, &info);
            rows.push(summary);
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_roles() {
        assert_eq!(seed_role(1, 500), "tuning");
        assert_eq!(seed_role(REPORTING_SEED, REPORTING_SEED + 499), "reporting");
        assert_eq!(seed_role(999_900, 1_000_100), "mixed");
        assert_eq!(sweep_scenarios(&Scenario::default()).len(), 25);
    }
}
