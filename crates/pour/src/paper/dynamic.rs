//! The paper's dynamic simulation (its Section 4 "dynamics simulation" and Figure 3), in a
//! pouring [`World`](crate::latent::world::World) such as the particle scene: the paper's method is trained and tested on
//! what the world actually pours.
//!
//! 1. **Fitting** ("obtained by trial-and-error"): for each fill, single pours from fresh glasses
//!    at angles spread over the fill's useful range; the poured amounts (counted, in % of the
//!    held glass) are fitted with a·b^x, one function per fill, named after the category the
//!    fill is in (f, g, h).
//! 2. **Testing**, at other first angles (held out: between the fitting angles): a fresh glass
//!    pours at θ₁ into receiver 0, whose level is then read through the level sensor (Gaussian,
//!    σ in mm); the paper's POMDP, built on the fitted functions, turns the reading into a belief
//!    (Algorithm 2) and chooses the second angle (Algorithms 1, 3, 4 and the refinement), which
//!    is poured into receiver 1 in the same world. The error is `|second − first| / first` from
//!    the counted amounts. Both readings of which function the second pour follows run, on the
//!    same first pours: the initial level's (the paper's premise) and the category of the level
//!    the robot believes is left.
//! 3. **The failure case** (the paper's Figure 3e, a second pour 7° below the optimal 70°): for
//!    each fill, the middle first angle poured again, the second pour 7° below the angle chosen
//!    (current-level reading), measured the same way.
//!
//! The POMDP's windows follow the world: the transition half-width is 3× the fit's RMS residual
//! (at least 0.5 %), the observation half-width 3× the sensor's σ (in % of the held glass), and
//! the cells are about 0.2 % wide.

use barkeep_pomdp::rng::{mix64, rng_for};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

use super::experiment::{choose_second, ExperimentConfig, FunctionModel, SecondPourCategory};
use super::pomdp::PaperPomdpConfig;
use super::pouring::{category_for_level, PouringFunction};
use crate::error::{PourError, Result};
use crate::geometry::Glass;
use crate::latent::agents::paper::fit_family;
use crate::latent::eval::WorldMaker;
use crate::latent::Sensor;

/// First pours below this (% of the held glass) are not scored, as in the numerical sweep.
pub const MIN_FIRST_PCT: f64 = 1.0;

/// `|second − first| / first` in %, or none for a first pour below [`MIN_FIRST_PCT`].
fn relative_error(first: f64, second: f64) -> Option<f64> {
    (first >= MIN_FIRST_PCT).then(|| 100.0 * (second - first).abs() / first)
}

/// The experiment's parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicConfig {
    /// The held glass.
    pub source: Glass,
    /// Each receiver.
    pub receiver: Glass,
    /// Initial fills (% of the held glass; the paper's 70, 45 and 30).
    pub fills: Vec<f64>,
    /// Fitting pours per fill.
    pub fit_pours: usize,
    /// Tested first angles per fill.
    pub first_pours: usize,
    /// The level sensor's σ (mm).
    pub sensor_sigma_mm: f64,
    /// How far below the chosen angle the failure case pours (degrees; the paper's 70° − 63°).
    pub failure_offset_deg: f64,
    /// The POMDP and algorithms (its windows and cells are set from the fit and the sensor).
    pub experiment: ExperimentConfig,
    /// The seed of the worlds and of the readings.
    pub seed: u64,
}

impl Default for DynamicConfig {
    fn default() -> Self {
        DynamicConfig {
            source: Glass {
                radius: 3.5,
                height: 10.0,
            },
            receiver: Glass {
                radius: 4.0,
                height: 10.0,
            },
            fills: vec![70.0, 45.0, 30.0],
            fit_pours: 6,
            first_pours: 4,
            sensor_sigma_mm: 2.0,
            failure_offset_deg: 7.0,
            experiment: ExperimentConfig::default(),
            seed: 1,
        }
    }
}

impl DynamicConfig {
    /// Refuses parameters the experiment cannot run with.
    pub fn validate(&self) -> Result<()> {
        if self.fills.is_empty() || self.fills.len() > 10 {
            return Err(PourError::invalid("fills", "give 1 to 10 fills"));
        }
        for &f in &self.fills {
            if !(5.0..=100.0).contains(&f) {
                return Err(PourError::invalid(
                    "fill",
                    format!("{f} %: must be in [5, 100]"),
                ));
            }
            category_for_level(f)?;
        }
        if !(3..=50).contains(&self.fit_pours) {
            return Err(PourError::invalid(
                "fitting pours",
                format!("{}: must be in 3..=50", self.fit_pours),
            ));
        }
        if !(1..=50).contains(&self.first_pours) {
            return Err(PourError::invalid(
                "first pours",
                format!("{}: must be in 1..=50", self.first_pours),
            ));
        }
        if !(self.sensor_sigma_mm > 0.0 && self.sensor_sigma_mm <= 50.0) {
            return Err(PourError::invalid(
                "sensor σ",
                format!("{} mm: must be in (0, 50]", self.sensor_sigma_mm),
            ));
        }
        if !(0.0..=45.0).contains(&self.failure_offset_deg) {
            return Err(PourError::invalid(
                "failure offset",
                format!("{}°: must be in [0, 45]", self.failure_offset_deg),
            ));
        }
        Ok(())
    }

    /// How many pours the experiment makes (for progress bars).
    pub fn pour_count(&self) -> usize {
        let per_fill = self.fit_pours + self.first_pours * 2 * 2 + 2;
        per_fill * self.fills.len()
    }

    /// The fitting angles of a fill: evenly from 5° past the geometric onset to 90° (a scene
    /// starts to pour later than the geometry says, so the first ones may pour nothing; they are
    /// left out of the fit).
    pub fn fit_angles(&self, fill_pct: f64) -> Vec<f64> {
        let v = fill_pct / 100.0 * self.source.volume();
        let lo = (self.source.pour_start_angle(v) + 5.0).min(85.0);
        let n = self.fit_pours;
        (0..n)
            .map(|i| lo + (90.0 - lo) * i as f64 / (n - 1) as f64)
            .collect()
    }

    /// The tested first angles of a fill: the angles at which the fill's fitted function pours
    /// 15–45 % of its content (so that an equal second pour is left), rounded to 0.01°.
    pub fn first_angles(&self, fill_pct: f64, fitted: &PouringFunction) -> Vec<f64> {
        let n = self.first_pours;
        (0..n)
            .map(|i| {
                let share = if n == 1 {
                    0.3
                } else {
                    0.15 + 0.3 * i as f64 / (n - 1) as f64
                };
                let angle = fitted.angle_for(share * fill_pct).unwrap_or(90.0);
                (angle.clamp(0.0, 90.0) * 100.0).round() / 100.0
            })
            .collect()
    }
}

/// One fill's fitted function.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicFit {
    /// The fill (%).
    pub fill_pct: f64,
    /// The function (named for the fill's category, valid over that category's levels).
    pub function: PouringFunction,
    /// The RMS residual (% of the held glass).
    pub rms_pct: f64,
    /// The fitting pours: (angle, poured % of the held glass).
    pub pours: Vec<(f64, f64)>,
}

/// One tested first pour and the second pour chosen for it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicTrial {
    /// The fill (%).
    pub fill_pct: f64,
    /// Which function the second pour follows.
    pub reading: SecondPourCategory,
    /// The first angle (degrees).
    pub first_angle: f64,
    /// What the first pour poured, counted (% of the held glass).
    pub first_pct: f64,
    /// The sensor's reading of it (%).
    pub reading_pct: f64,
    /// The function the second pour was planned with.
    pub function: String,
    /// The second angle chosen (none: the reading was impossible under the model, or Algorithm
    /// 4 found no action).
    pub second_angle: Option<f64>,
    /// What the chosen function said it would pour (%).
    pub predicted_pct: Option<f64>,
    /// What it poured, counted (%; 0 without a second pour).
    pub second_pct: f64,
    /// `|second − first| / first` (%); none when the first pour poured less than
    /// [`MIN_FIRST_PCT`] (the numerical experiment's floor: the relative error of nothing is
    /// no measure).
    pub error_pct: Option<f64>,
}

/// The failure case of one fill.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicFailure {
    /// The fill (%).
    pub fill_pct: f64,
    /// The first angle (degrees).
    pub first_angle: f64,
    /// What the first pour poured, counted (%).
    pub first_pct: f64,
    /// The angle the method chose for the second pour (degrees).
    pub chosen_angle: f64,
    /// The angle poured instead (degrees).
    pub failed_angle: f64,
    /// What that poured, counted (%).
    pub second_pct: f64,
    /// `|second − first| / first` (%); none below [`MIN_FIRST_PCT`].
    pub error_pct: Option<f64>,
}

/// Mean and worst error of one fill under one reading.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicRow {
    /// The fill (%).
    pub fill_pct: f64,
    /// Which function the second pour follows.
    pub reading: SecondPourCategory,
    /// Trials whose first pour reached [`MIN_FIRST_PCT`] (the others are left out).
    pub trials: usize,
    /// Trials left out: their first pour poured less than [`MIN_FIRST_PCT`].
    pub too_small: usize,
    /// Mean `|second − first| / first` (%).
    pub mean_error_pct: f64,
    /// Worst (%).
    pub worst_error_pct: f64,
}

/// What the experiment measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicResult {
    /// The parameters.
    pub config: DynamicConfig,
    /// One fit per fill.
    pub fits: Vec<DynamicFit>,
    /// Every tested first pour, under both readings.
    pub trials: Vec<DynamicTrial>,
    /// One failure case per fill.
    pub failures: Vec<DynamicFailure>,
    /// Per fill and reading.
    pub rows: Vec<DynamicRow>,
}

fn seed_of(cfg: &DynamicConfig, phase: u64, fill: usize, i: usize) -> u64 {
    mix64(cfg.seed ^ mix64((phase << 48) | ((fill as u64) << 24) | i as u64))
}

/// The POMDP configuration for a fill's fitted function and the sensor.
fn pomdp_for(cfg: &DynamicConfig, rms_pct: f64) -> PaperPomdpConfig {
    let glass = cfg.source.volume();
    let sensor_pct = 100.0 * cfg.sensor_sigma_mm * cfg.receiver.area() / 10.0 / glass;
    let w = (3.0 * rms_pct).max(0.5);
    PaperPomdpConfig {
        transition_half_width: w,
        observation_half_width: (3.0 * sensor_pct).max(0.5),
        cells_per_half_width: ((w / 0.2 - 0.5).round() as usize).max(1),
        ..cfg.experiment.pomdp
    }
}

/// Runs the experiment in worlds made by `make_world(v0_ml, seed)`, the pours of each phase in
/// parallel (the results do not depend on the thread count). `progress` is called after each
/// pour.
pub fn run(
    cfg: &DynamicConfig,
    make_world: &WorldMaker<'_>,
    progress: &(dyn Fn() + Sync),
) -> Result<DynamicResult> {
    cfg.validate()?;
    let glass = cfg.source.volume();
    let pct = |ml: f64| 100.0 * ml / glass;
    // 1. fitting
    let fit_jobs: Vec<(usize, usize, f64)> = cfg
        .fills
        .iter()
        .enumerate()
        .flat_map(|(k, &f)| {
            cfg.fit_angles(f)
                .into_iter()
                .enumerate()
                .map(move |(i, a)| (k, i, a))
        })
        .collect();
    let fit_pours: Vec<f64> = fit_jobs
        .par_iter()
        .map(|&(k, i, a)| {
            let mut w = make_world(cfg.fills[k] / 100.0 * glass, seed_of(cfg, 1, k, i))?;
            let poured = w.pour(0, a)?;
            progress();
            Ok(pct(poured))
        })
        .collect::<Result<_>>()?;
    let mut fits = Vec::new();
    for (k, &fill) in cfg.fills.iter().enumerate() {
        let pours: Vec<(f64, f64)> = fit_jobs
            .iter()
            .zip(&fit_pours)
            .filter(|(j, _)| j.0 == k)
            .map(|(j, &p)| (j.2, p))
            .collect();
        let usable: Vec<&(f64, f64)> = pours.iter().filter(|p| p.1 > 0.1).collect();
        if usable.len() < 3 {
            return Err(PourError::invalid(
                "dynamic fit",
                format!(
                    "at {fill} % only {} of {} fitting pours poured anything",
                    usable.len(),
                    pours.len()
                ),
            ));
        }
        let xs: Vec<f64> = usable.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = usable.iter().map(|p| p.1).collect();
        let (a, b, rms_pct) = fit_family(&xs, &ys);
        let category = category_for_level(fill)?;
        fits.push(DynamicFit {
            fill_pct: fill,
            function: PouringFunction { a, b, ..category },
            rms_pct,
            pours,
        });
    }
    // the function for a level: the fit of the fill whose category holds it, else the nearest
    let function_for = |level: f64| -> &DynamicFit {
        fits.iter()
            .find(|f| f.function.valid_for_level(level.clamp(0.0, 100.0)))
            .unwrap_or_else(|| {
                fits.iter()
                    .min_by(|x, y| {
                        (x.fill_pct - level)
                            .abs()
                            .total_cmp(&(y.fill_pct - level).abs())
                    })
                    .unwrap_or(&fits[0])
            })
    };
    let readings = [
        SecondPourCategory::InitialLevel,
        SecondPourCategory::CurrentLevel,
    ];
    let sensor = Sensor::Level {
        sigma_mm: cfg.sensor_sigma_mm,
    };
    // 2. testing: one world per (fill, first angle, reading); the two readings of a first pour
    // share its world's seed, so they start from the same first pour
    let first_angles: Vec<Vec<f64>> = cfg
        .fills
        .iter()
        .zip(&fits)
        .map(|(&f, fit)| cfg.first_angles(f, &fit.function))
        .collect();
    let test_jobs: Vec<(usize, usize, f64, usize)> = first_angles
        .iter()
        .enumerate()
        .flat_map(|(k, angles)| {
            angles
                .iter()
                .enumerate()
                .flat_map(move |(i, &a)| (0..2).map(move |r| (k, i, a, r)))
        })
        .collect();
    let trials: Vec<DynamicTrial> = test_jobs
        .par_iter()
        .map(|&(k, i, a, r)| -> Result<DynamicTrial> {
            let fill = cfg.fills[k];
            let mut w = make_world(fill / 100.0 * glass, seed_of(cfg, 2, k, i))?;
            let p1 = pct(w.pour(0, a)?);
            progress();
            let mut rng = rng_for(seed_of(cfg, 3, k, i), 0);
            let xi: f64 = StandardNormal.sample(&mut rng);
            let content = p1 / 100.0 * glass;
            let value = sensor.expected(&cfg.receiver, content) + cfg.sensor_sigma_mm * xi;
            let y = pct(sensor.to_ml(&cfg.receiver, value)).clamp(0.0, 100.0);
            let first = function_for(fill);
            let second = match readings[r] {
                SecondPourCategory::InitialLevel => first,
                SecondPourCategory::CurrentLevel => function_for(fill - y),
            };
            let ecfg = &cfg.experiment;
            let fm = FunctionModel::new(
                &ExperimentConfig {
                    pomdp: pomdp_for(cfg, first.rms_pct),
                    ..ecfg.clone()
                },
                first.function,
                None,
            )?;
            let scfg = ExperimentConfig {
                pomdp: pomdp_for(cfg, second.rms_pct),
                ..ecfg.clone()
            };
            let sm = FunctionModel::new(&scfg, second.function, None)?;
            let chosen =
                match fm
                    .paper
                    .try_estimate(&fm.paper.empty_receiver(), a, fm.paper.cell_of(y))?
                {
                    // the cells of both models are the same when their windows are; otherwise the
                    // belief is carried over by level
                    Some(b) => {
                        let b = carry_over(&fm, &sm, &b);
                        choose_second(&scfg, &fm, &sm, &b, a, &mut rng)?.1
                    }
                    None => None,
                };
            let p2 = match chosen {
                Some(s) => {
                    let p = pct(w.pour(1, s.angle)?);
                    progress();
                    p
                }
                None => {
                    progress();
                    0.0
                }
            };
            Ok(DynamicTrial {
                fill_pct: fill,
                reading: readings[r],
                first_angle: a,
                first_pct: p1,
                reading_pct: y,
                function: second.function.name.to_string(),
                second_angle: chosen.map(|s| s.angle),
                predicted_pct: chosen.map(|s| s.poured),
                second_pct: p2,
                error_pct: relative_error(p1, p2),
            })
        })
        .collect::<Result<_>>()?;
    // 3. the failure case: each fill's middle first angle, the second pour below the chosen one
    let failures: Vec<DynamicFailure> = (0..cfg.fills.len())
        .into_par_iter()
        .map(|k| -> Result<DynamicFailure> {
            let i = cfg.first_pours / 2;
            let t = trials
                .iter()
                .find(|t| {
                    t.fill_pct == cfg.fills[k]
                        && t.reading == SecondPourCategory::CurrentLevel
                        && t.first_angle == first_angles[k][i]
                })
                .ok_or_else(|| PourError::invalid("failure case", "its trial is missing"))?;
            let mut w = make_world(cfg.fills[k] / 100.0 * glass, seed_of(cfg, 2, k, i))?;
            let p1 = pct(w.pour(0, t.first_angle)?);
            progress();
            let chosen = t.second_angle.unwrap_or(t.first_angle);
            let failed = (chosen - cfg.failure_offset_deg).max(0.0);
            let p2 = pct(w.pour(1, failed)?);
            progress();
            Ok(DynamicFailure {
                fill_pct: cfg.fills[k],
                first_angle: t.first_angle,
                first_pct: p1,
                chosen_angle: chosen,
                failed_angle: failed,
                second_pct: p2,
                error_pct: relative_error(p1, p2),
            })
        })
        .collect::<Result<_>>()?;
    let rows = cfg
        .fills
        .iter()
        .flat_map(|&fill| readings.iter().map(move |&r| (fill, r)))
        .map(|(fill, reading)| {
            let all: Vec<&DynamicTrial> = trials
                .iter()
                .filter(|t| t.fill_pct == fill && t.reading == reading)
                .collect();
            let e: Vec<f64> = all.iter().filter_map(|t| t.error_pct).collect();
            DynamicRow {
                fill_pct: fill,
                reading,
                trials: e.len(),
                too_small: all.len() - e.len(),
                mean_error_pct: e.iter().sum::<f64>() / e.len().max(1) as f64,
                worst_error_pct: e.iter().copied().fold(0.0, f64::max),
            }
        })
        .collect();
    Ok(DynamicResult {
        config: cfg.clone(),
        fits,
        trials,
        failures,
        rows,
    })
}

/// A belief over `from`'s cells moved to `to`'s, each cell's mass to the cell holding its
/// centre.
fn carry_over(from: &FunctionModel, to: &FunctionModel, b: &[f64]) -> Vec<f64> {
    if from.paper.levels() == to.paper.levels() {
        return b.to_vec();
    }
    let mut out = vec![0.0; to.paper.levels().len()];
    for (s, &p) in b.iter().enumerate() {
        if p > 0.0 {
            out[to.paper.cell_of(from.paper.levels()[s])] += p;
        }
    }
    out
}

/// The experiment as Markdown: the fits, the errors per fill and reading, every trial, and the
/// failure cases.
pub fn markdown(r: &DynamicResult, what: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let name = |c: SecondPourCategory| match c {
        SecondPourCategory::InitialLevel => "initial level",
        SecondPourCategory::CurrentLevel => "current level",
    };
    let _ = writeln!(s, "# The paper's dynamic simulation, in {what}\n");
    let _ = writeln!(s, "Fills {:?} %, {} fitting pours and {} tested first angles per fill, the first receiver read by a level sensor of σ = {} mm, seed {}. Amounts are counted and given in % of the held glass. See docs/reproduction.md.\n", r.config.fills, r.config.fit_pours, r.config.first_pours, r.config.sensor_sigma_mm, r.config.seed);
    let _ = writeln!(s, "## The functions fitted to the scene\n");
    let _ = writeln!(
        s,
        "| fill % | function | a | b | RMS residual % | pours (angle → %) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for f in &r.fits {
        let pours: Vec<String> = f
            .pours
            .iter()
            .map(|p| format!("{:.1}° → {:.2}", p.0, p.1))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {:.5e} | {:.5} | {:.2} | {} |",
            f.fill_pct,
            f.function.name,
            f.function.a,
            f.function.b,
            f.rms_pct,
            pours.join(", ")
        );
    }
    let _ = writeln!(s, "\n## |second − first| / first\n");
    let _ = writeln!(
        s,
        "| fill % | second pour follows | trials scored | first pour under {MIN_FIRST_PCT} % (not scored) | mean error % | worst error % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for row in &r.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} | {:.1} |",
            row.fill_pct,
            name(row.reading),
            row.trials,
            row.too_small,
            row.mean_error_pct,
            row.worst_error_pct
        );
    }
    let _ = writeln!(s, "\n## Every trial\n");
    let _ = writeln!(s, "| fill % | follows | first angle | first % | read % | function | second angle | predicted % | second % | error % |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for t in &r.trials {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {:.2} | {} |",
            t.fill_pct,
            name(t.reading),
            t.first_angle,
            t.first_pct,
            t.reading_pct,
            t.function,
            t.second_angle.map_or("none".into(), |a| format!("{a:.2}")),
            t.predicted_pct.map_or("–".into(), |p| format!("{p:.2}")),
            t.second_pct,
            t.error_pct
                .map_or("not scored".into(), |e| format!("{e:.1}"))
        );
    }
    let _ = writeln!(
        s,
        "\n## The failure case (the second pour {}° below the chosen angle)\n",
        r.config.failure_offset_deg
    );
    let _ = writeln!(
        s,
        "| fill % | first angle | first % | chosen angle | poured at | second % | error % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for f in &r.failures {
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} |",
            f.fill_pct,
            f.first_angle,
            f.first_pct,
            f.chosen_angle,
            f.failed_angle,
            f.second_pct,
            f.error_pct
                .map_or("not scored".into(), |e| format!("{e:.1}"))
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::world::World;

    /// A world that pours by the glass geometry, so the experiment runs without a scene.
    struct Geometric {
        glass: Glass,
        v: f64,
        contents: Vec<f64>,
    }

    impl World for Geometric {
        fn initial_volume(&self) -> f64 {
            self.v
        }
        fn pour(&mut self, receiver: usize, angle_deg: f64) -> Result<f64> {
            let p = self.glass.poured(self.v, angle_deg);
            self.v -= p;
            self.contents[receiver] += p;
            Ok(p)
        }
        fn contents(&self) -> &[f64] {
            &self.contents
        }
        fn remaining(&self) -> f64 {
            self.v
        }
    }

    #[test]
    fn the_experiment_runs_and_the_initial_level_reading_fails_in_a_real_glass() {
        let cfg = DynamicConfig {
            fit_pours: 5,
            first_pours: 2,
            ..DynamicConfig::default()
        };
        let glass = cfg.source;
        let make = move |v0: f64, _seed: u64| -> Result<Box<dyn World>> {
            Ok(Box::new(Geometric {
                glass,
                v: v0,
                contents: vec![0.0; 2],
            }))
        };
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let r = run(&cfg, &make, &|| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(calls.into_inner(), cfg.pour_count());
        assert_eq!(r.fits.len(), 3);
        assert_eq!(r.trials.len(), 3 * 2 * 2);
        assert_eq!(r.failures.len(), 3);
        for row in &r.rows {
            assert!(row.mean_error_pct.is_finite(), "{row:?}");
        }
        // from a glass that has already poured, the first angle pours next to nothing again:
        // the paper's premise (the initial level's function) fails, the current level does
        // better
        let mean = |c: SecondPourCategory| {
            let e: Vec<f64> = r
                .trials
                .iter()
                .filter(|t| t.reading == c)
                .filter_map(|t| t.error_pct)
                .collect();
            e.iter().sum::<f64>() / e.len() as f64
        };
        let (initial, current) = (
            mean(SecondPourCategory::InitialLevel),
            mean(SecondPourCategory::CurrentLevel),
        );
        assert!(initial > 50.0, "{initial}");
        assert!(current < initial, "{current} vs {initial}");
        let md = markdown(&r, "the glass geometry");
        assert!(md.contains("failure case") && md.contains("| 70 |"), "{md}");
    }
}
