//! The evaluation: seeded episodes of a planner in a world, and the figure of merit — the mean and
//! worst absolute error of each receiver against its target, in % of the target.
//!
//! Episode `i` of seed `s` draws V0 (and match-first's first share) from stream `(s, i)`, so
//! every planner meets the same glasses, and the results do not depend on the thread count.

use barkeep_pomdp::rng::{mix64, rng_for, SimRng};
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::planners::{Planner, PlannerFactory, PlannerKind};
use super::world::{GeometricWorld, World};
use super::{LatentPour, PourAction, PourObs, TaskKind};
use crate::error::{PourError, Result};

/// One episode's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    /// The hidden initial volume (mL).
    pub v0: f64,
    /// Each receiver's target (mL).
    pub targets: Vec<f64>,
    /// What each receiver got (mL).
    pub contents: Vec<f64>,
    /// Each scored receiver's error (% of its target); match-first does not score receiver 0.
    pub errors_pct: Vec<f64>,
    /// Pours made.
    pub pours: usize,
}

/// Runs one episode of `planner` in `world`; `rng` draws the sensor noise and match-first's
/// first share.
pub fn run_episode(
    model: &LatentPour,
    world: &mut dyn World,
    planner: &mut dyn Planner,
    rng: &mut SimRng,
) -> Result<Episode> {
    let sc = model.scenario();
    let k = sc.glasses;
    let v0 = world.initial_volume();
    let mut arrival = vec![0.0; k];
    let mut pours_total = 0;
    let mut glass = 0;
    let mut pours = 0;
    arrival[0] = world.remaining();
    let read = |world: &dyn World, glass: usize, rng: &mut SimRng| {
        PourObs::Reading(model.read(world.contents()[glass], rng))
    };
    if sc.task == TaskKind::MatchFirst {
        let (lo, hi) = sc.first_share;
        let share = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        let angle = sc.model.angle_for(v0, share * v0 / k as f64);
        world.pour(0, angle)?;
        pours_total += 1;
        let o = read(world, 0, rng);
        planner.observe(&PourAction::Tilt(angle), &o)?;
        planner.observe(&PourAction::Next, &PourObs::Nothing)?;
        glass = 1;
        arrival[1] = world.remaining();
    }
    let max_steps = k * (sc.max_pours + 1) + 1;
    for _ in 0..max_steps {
        if glass >= k {
            break;
        }
        let a = match planner.act(glass, pours)? {
            PourAction::Tilt(t) if pours < sc.max_pours => {
                if !t.is_finite() {
                    return Err(PourError::invalid(
                        "planner",
                        format!("it chose the angle {t}"),
                    ));
                }
                PourAction::Tilt(t.clamp(0.0, sc.model.max_tilt()))
            }
            _ => PourAction::Next,
        };
        match a {
            PourAction::Tilt(t) => {
                world.pour(glass, t)?;
                pours += 1;
                pours_total += 1;
                let o = read(world, glass, rng);
                planner.observe(&a, &o)?;
            }
            PourAction::Next => {
                planner.observe(&a, &PourObs::Nothing)?;
                glass += 1;
                pours = 0;
                if glass < k {
                    arrival[glass] = world.remaining();
                }
            }
        }
    }
    let contents = world.contents().to_vec();
    let targets: Vec<f64> = (0..k)
        .map(|g| match sc.task {
            TaskKind::EqualSplit => v0 / k as f64,
            TaskKind::FixedServing => sc.serving_ml.min(arrival[g]),
            TaskKind::MatchFirst => contents[0],
        })
        .collect();
    let errors_pct = (sc.first_planned_glass()..k)
        .map(|g| sc.error_pct(contents[g], targets[g]))
        .collect();
    Ok(Episode {
        v0,
        targets,
        contents,
        errors_pct,
        pours: pours_total,
    })
}

/// The figure of merit of one planner over many episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The task.
    pub task: TaskKind,
    /// K.
    pub glasses: usize,
    /// The sensor's σ (mm or g).
    pub noise: f64,
    /// The planner.
    pub planner: PlannerKind,
    /// Episodes run.
    pub episodes: usize,
    /// Mean error over every scored receiver of every episode (% of target).
    pub mean_error_pct: f64,
    /// The Student-t 95 % confidence interval of that mean, over episodes (an episode's
    /// receivers share its V0 and its planner, so the episode is the independent unit).
    pub ci95: [f64; 2],
    /// The 95th percentile of the single receivers' errors (% of target).
    pub p95_error_pct: f64,
    /// The worst single receiver's error (% of target).
    pub worst_error_pct: f64,
    /// The mean error of each scored receiver, in order.
    pub per_glass: Vec<f64>,
    /// Mean pours per episode.
    pub mean_pours: f64,
}

/// Makes the world of an episode: the held glass holds `v0`; `rng` is the episode's own stream.
pub type WorldMaker<'a> = dyn Fn(f64, SimRng) -> Result<Box<dyn World + 'a>> + Sync + 'a;

/// The geometric world maker.
pub fn geometric_world<'m>(
    model: &'m LatentPour,
) -> impl Fn(f64, SimRng) -> Result<Box<dyn World + 'm>> + Sync + 'm {
    move |v0, rng| Ok(Box::new(GeometricWorld::new(model, v0, rng)) as Box<dyn World>)
}

/// Runs `episodes` seeded episodes of `kind` in parallel and summarises them.
pub fn evaluate(
    model: &LatentPour,
    factory: &PlannerFactory<'_>,
    kind: PlannerKind,
    episodes: usize,
    seed: u64,
    make_world: &WorldMaker<'_>,
) -> Result<(Summary, Vec<Episode>)> {
    if episodes == 0 {
        return Err(PourError::invalid("episodes", "at least one is needed"));
    }
    let sc = model.scenario();
    let results: Vec<Result<Episode>> = (0..episodes)
        .into_par_iter()
        .map(|i| {
            let mut rng = rng_for(seed, i as u64);
            let (lo, hi) = sc.prior_range();
            let v0 = if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            };
            let world_rng = rng_for(mix64(seed ^ 0x5EED), i as u64);
            let mut world = make_world(v0, world_rng)?;
            let mut planner: Box<dyn Planner> =
                factory.make(kind, v0, mix64(seed.wrapping_add(i as u64)))?;
            run_episode(model, world.as_mut(), planner.as_mut(), &mut rng)
        })
        .collect();
    let episodes_out: Vec<Episode> = results.into_iter().collect::<Result<_>>()?;
    let scored = sc.glasses - sc.first_planned_glass();
    let all: Vec<f64> = episodes_out
        .iter()
        .flat_map(|e| e.errors_pct.iter().copied())
        .collect();
    let per_glass = (0..scored)
        .map(|g| episodes_out.iter().map(|e| e.errors_pct[g]).sum::<f64>() / episodes as f64)
        .collect();
    Ok((
        Summary {
            task: sc.task,
            glasses: sc.glasses,
            noise: sc.sensor.sigma(),
            planner: kind,
            episodes,
            mean_error_pct: all.iter().sum::<f64>() / all.len() as f64,
            ci95: mean_ci95(
                &episodes_out
                    .iter()
                    .map(|e| e.errors_pct.iter().sum::<f64>() / e.errors_pct.len().max(1) as f64)
                    .collect::<Vec<_>>(),
            ),
            p95_error_pct: percentile(&all, 0.95),
            worst_error_pct: all.iter().copied().fold(0.0, f64::max),
            per_glass,
            mean_pours: episodes_out.iter().map(|e| e.pours as f64).sum::<f64>() / episodes as f64,
        },
        episodes_out,
    ))
}

/// The Student-t 95 % confidence interval of the mean of `x` (the mean twice for one value).
pub fn mean_ci95(x: &[f64]) -> [f64; 2] {
    let n = x.len();
    if n == 0 {
        return [f64::NAN, f64::NAN];
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return [mean, mean];
    }
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let h = barkeep_pomdp::sim::t_quantile_975(n - 1) * (var / n as f64).sqrt();
    [mean - h, mean + h]
}

/// The `q`-quantile of `x` (nearest rank; NaN for no values).
pub fn percentile(x: &[f64], q: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// A Markdown table of summaries, one row each.
pub fn summary_table(rows: &[Summary]) -> String {
    let mut s = String::from(
        "| task | K | σ | planner | episodes | mean error % | 95 % CI | p95 error % | worst error % | mean pours |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} | [{:.2}, {:.2}] | {:.2} | {:.2} | {:.2} |\n",
            r.task.name(),
            r.glasses,
            r.noise,
            r.planner.name(),
            r.episodes,
            r.mean_error_pct,
            r.ci95[0],
            r.ci95[1],
            r.p95_error_pct,
            r.worst_error_pct,
            r.mean_pours
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::planners::PlannerConfig;
    use crate::latent::Scenario;

    fn run(kind: PlannerKind, scenario: Scenario, episodes: usize) -> Summary {
        let model = LatentPour::new(scenario).unwrap();
        let config = PlannerConfig {
            particles: 500,
            simulations: 300,
            ..Default::default()
        };
        let factory = PlannerFactory::new(&model, config, None).unwrap();
        let world = geometric_world(&model);
        evaluate(&model, &factory, kind, episodes, 7, &world)
            .unwrap()
            .0
    }

    #[test]
    fn estimation_beats_the_prior_guess_and_the_oracle_is_the_floor() {
        let sc = Scenario {
            glasses: 3,
            ..Default::default()
        };
        let oracle = run(PlannerKind::Oracle, sc.clone(), 24);
        let greedy = run(PlannerKind::Greedy, sc.clone(), 24);
        let prior = run(PlannerKind::Prior, sc, 24);
        assert!(oracle.mean_error_pct < 4.0, "{oracle:?}");
        assert!(
            greedy.mean_error_pct < prior.mean_error_pct / 3.0,
            "{greedy:?} vs {prior:?}"
        );
        assert!(oracle.mean_error_pct <= greedy.mean_error_pct + 0.5);
        assert_eq!(greedy.per_glass.len(), 3);
    }

    #[test]
    fn episodes_are_reproducible_and_every_task_runs() {
        for task in [
            TaskKind::MatchFirst,
            TaskKind::EqualSplit,
            TaskKind::FixedServing,
        ] {
            let sc = Scenario {
                task,
                glasses: 3,
                ..Default::default()
            };
            let a = run(PlannerKind::Greedy, sc.clone(), 6);
            let b = run(PlannerKind::Greedy, sc.clone(), 6);
            assert_eq!(a, b);
            let scored = if task == TaskKind::MatchFirst { 2 } else { 3 };
            assert_eq!(a.per_glass.len(), scored);
            for kind in [PlannerKind::Paper, PlannerKind::Pomcpow, PlannerKind::Pomcp] {
                let s = run(kind, sc.clone(), 2);
                assert!(s.mean_error_pct.is_finite(), "{kind:?} {task:?}");
            }
        }
    }

    #[test]
    fn intervals_and_percentiles() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let [lo, hi] = mean_ci95(&x);
        // mean 2.5, s.e. sqrt(5/3/4), t(3) = 3.182
        let h = 3.182 * (5.0f64 / 3.0 / 4.0).sqrt();
        assert!((lo - (2.5 - h)).abs() < 1e-9 && (hi - (2.5 + h)).abs() < 1e-9);
        assert_eq!(mean_ci95(&[7.0]), [7.0, 7.0]);
        let y: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&y, 0.95), 95.0);
        assert_eq!(percentile(&y, 1.0), 100.0);
        assert_eq!(percentile(&[3.0], 0.5), 3.0);
        assert!(percentile(&[], 0.5).is_nan());
    }
}
