//! Section 4 of the paper: first pours swept over the tilt angle, the first receiver read
//! through the sensor model, the second angle estimated for each by Algorithms 1–4 (and refined
//! as a real number), over many seeds.

use barkeep_pomdp::rng::rng_for;
use rayon::prelude::*;
use serde::Serialize;

use barkeep_pomdp::TabularPomdp;
use rand::Rng;

use super::algorithms::{
    backups_at, belief_sampling, find_action, golden_max, point_based_decision, q_value, support,
    value_iteration, FindActionReading, SamplingConfig, ValueFunction,
};
use super::pomdp::{PaperPomdp, PaperPomdpConfig};
use super::pouring::{category_for_level, PouringFunction, F, G, H};
use crate::error::{PourError, Result};

/// Which pouring function the second pour follows (the paper does not say).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum SecondPourCategory {
    /// The category of the initial level, as Figure 2 fits each level's data to its own curve.
    /// The default.
    InitialLevel,
    /// The category of the level left after the first pour.
    CurrentLevel,
}

/// How the robot learns the first pour's level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum FirstReading {
    /// A reading of the first receiver's level through Definition 6 (uniform within ±w_o of the
    /// true level), and Algorithm 2's update on it from an empty receiver. The default.
    Observed,
    /// The exact amount, as the paper's premise has it ("the initial tilt angle and the initial
    /// level of the water poured into the glass are known"): the belief is the transition window
    /// around it, with no observation. With an anchored grid this is the consistency check.
    Exact,
}

/// Where Algorithm 3's backups are made for the decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Decision {
    /// At Algorithm 1's sampled beliefs: the value function PBVI keeps, used at the actual
    /// belief by Algorithm 4 (the best vector there names the action). The default.
    PointBased,
    /// At the actual belief itself, for every action: with nothing following the decision, the
    /// sampled beliefs play no part (the consistency check).
    AtBelief,
}

/// The experiment's parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExperimentConfig {
    /// Initial levels, one per category (the paper: 70, 45, 30 %).
    pub levels: Vec<f64>,
    /// Step of the first-pour sweep, in degrees.
    pub sweep_step_deg: f64,
    /// Offset of the sweep, so that first pours fall between the solver's grid angles.
    pub sweep_offset_deg: f64,
    /// First pours smaller than this (%) are left out: they are below the model's resolution.
    pub min_pour_pct: f64,
    /// The POMDP.
    pub pomdp: PaperPomdpConfig,
    /// Algorithm 1.
    pub sampling: SamplingConfig,
    /// Pours that follow the second one (Algorithm 3's stages). The paper's experiment has two
    /// receivers, so nothing follows: 0.
    pub stages_after: usize,
    /// Which function the second pour follows.
    pub second_pour: SecondPourCategory,
    /// How the first pour's level is known.
    pub first_reading: FirstReading,
    /// State cells centred on the first pour's true level (the answer) instead of tiling from 0.
    pub anchored: bool,
    /// Where the decision's backups are made.
    pub decision: Decision,
    /// The reading of Algorithm 4.
    pub find_action: FindActionReading,
    /// Refine Algorithm 4's grid angle as a real number (golden-section search over ± one grid
    /// step on the same value at the actual belief).
    pub refine: bool,
    /// The first seed; seed `seed + j` runs the whole sweep with its own first readings and
    /// Algorithm 1 draws (trial `i` of level `l` uses stream `(l, i)`).
    pub seed: u64,
    /// How many seeds.
    pub seeds: usize,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            levels: vec![70.0, 45.0, 30.0],
            sweep_step_deg: 0.5,
            sweep_offset_deg: 0.25,
            min_pour_pct: 1.0,
            pomdp: PaperPomdpConfig::default(),
            sampling: SamplingConfig::default(),
            stages_after: 0,
            second_pour: SecondPourCategory::InitialLevel,
            first_reading: FirstReading::Observed,
            anchored: false,
            decision: Decision::PointBased,
            find_action: FindActionReading::Argmax,
            refine: true,
            seed: 1,
            seeds: 100,
        }
    }
}

impl ExperimentConfig {
    /// The circular run: the exact first pour on a grid anchored at it, backed up at that
    /// belief. Its second pours equal its first by construction; it checks the machinery, it
    /// is not a result.
    pub fn consistency_check() -> Self {
        ExperimentConfig {
            first_reading: FirstReading::Exact,
            anchored: true,
            decision: Decision::AtBelief,
            ..ExperimentConfig::default()
        }
    }

    /// Refuses parameters the experiment cannot run with.
    pub fn validate(&self) -> Result<()> {
        if self.seeds == 0 || self.seeds > 100_000 {
            return Err(PourError::invalid(
                "seeds",
                format!("{}: must be in 1..=100000", self.seeds),
            ));
        }
        if self.stages_after > 20 {
            return Err(PourError::invalid(
                "stages after",
                format!("{}: must be at most 20", self.stages_after),
            ));
        }
        if self.levels.is_empty() {
            return Err(PourError::invalid("levels", "none given"));
        }
        for &l in &self.levels {
            category_for_level(l)?;
        }
        Ok(())
    }
}

/// The second pour Algorithm 4 chose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SecondPour {
    /// Algorithm 4's angle on the action grid.
    pub grid_angle: f64,
    /// What the grid angle pours (%).
    pub grid_poured: f64,
    /// The angle poured at: refined, or the grid angle without refinement.
    pub angle: f64,
    /// What it pours (%).
    pub poured: f64,
}

/// One first pour and the second pour chosen for it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trial {
    /// The initial level (%).
    pub level: f64,
    /// The first pour's angle (degrees).
    pub first_angle: f64,
    /// What the first pour poured (%).
    pub first_poured: f64,
    /// The level the sensor read in the first receiver (%; none for an exact first reading).
    pub reading: Option<f64>,
    /// The model gives the reading no probability, so no belief follows and no second pour is
    /// chosen (the literal Definition 5 cannot explain a reading above what the pour poured).
    pub impossible_reading: bool,
    /// Beliefs Algorithm 1 kept.
    pub beliefs: usize,
    /// The second pour; none when Algorithm 4 (its literal reading) found no action or the
    /// reading was impossible.
    pub second: Option<SecondPour>,
}

impl Trial {
    /// `|second − first| / first` in percent (100 % when no second pour was chosen).
    pub fn error_pct(&self) -> f64 {
        let poured = self.second.map_or(0.0, |s| s.poured);
        100.0 * (poured - self.first_poured).abs() / self.first_poured
    }
    /// `|θ₂ − θ₁| / θ₁` in percent, the angles compared ("the difference of the next glass tilt
    /// angles with the initial tilt angle"; 100 % when no second pour was chosen).
    pub fn angle_error_pct(&self) -> f64 {
        self.second.map_or(100.0, |s| {
            100.0 * (s.angle - self.first_angle).abs() / self.first_angle
        })
    }
    /// The same for the grid angle.
    pub fn grid_error_pct(&self) -> f64 {
        let poured = self.second.map_or(0.0, |s| s.grid_poured);
        100.0 * (poured - self.first_poured).abs() / self.first_poured
    }
}

/// The first-pour angles for a level: `offset + k · step` in (0, 90) whose pour is at least
/// `min_pour_pct` and at most half the level (so that a second, equal pour is possible).
pub fn sweep_angles(level: f64, cfg: &ExperimentConfig) -> Result<Vec<f64>> {
    if cfg.sweep_step_deg.is_nan() || cfg.sweep_step_deg <= 0.0 {
        return Err(PourError::invalid("sweep step", "must be positive"));
    }
    let f = category_for_level(level)?;
    let mut out = Vec::new();
    let mut x = cfg.sweep_offset_deg.rem_euclid(cfg.sweep_step_deg);
    while x < 90.0 {
        let p = f.poured(x);
        if x > 0.0 && p >= cfg.min_pour_pct && p <= level / 2.0 {
            out.push(x);
        }
        x += cfg.sweep_step_deg;
    }
    Ok(out)
}

fn second_function(level: f64, poured: f64, cfg: &ExperimentConfig) -> Result<PouringFunction> {
    match cfg.second_pour {
        SecondPourCategory::InitialLevel => category_for_level(level),
        SecondPourCategory::CurrentLevel => category_for_level(level - poured),
    }
}

/// One pouring function's POMDP, with its tabular form when stages follow the decision.
#[derive(Debug, Clone)]
pub(crate) struct FunctionModel {
    pub(crate) paper: PaperPomdp,
    tabular: Option<TabularPomdp>,
}

impl FunctionModel {
    pub(crate) fn new(
        cfg: &ExperimentConfig,
        f: PouringFunction,
        anchor: Option<f64>,
    ) -> Result<Self> {
        let paper = PaperPomdp::new(cfg.pomdp, f, anchor)?;
        let tabular = if cfg.stages_after > 0 {
            Some(paper.to_tabular()?)
        } else {
            None
        };
        Ok(FunctionModel { paper, tabular })
    }
}

/// The models the experiment decides with: built once per function when the grid is not
/// anchored (the cells do not depend on the trial), per trial otherwise.
#[derive(Debug, Clone)]
pub struct Models {
    shared: Vec<(&'static str, FunctionModel)>,
}

impl Models {
    /// The unanchored models of f, g and h (none for an anchored grid).
    pub fn new(cfg: &ExperimentConfig) -> Result<Self> {
        let mut shared = Vec::new();
        if !cfg.anchored {
            for f in [F, G, H] {
                shared.push((f.name, FunctionModel::new(cfg, f, None)?));
            }
        }
        Ok(Models { shared })
    }

    fn get(
        &self,
        cfg: &ExperimentConfig,
        f: PouringFunction,
        anchor: f64,
    ) -> Result<std::borrow::Cow<'_, FunctionModel>> {
        if cfg.anchored {
            return Ok(std::borrow::Cow::Owned(FunctionModel::new(
                cfg,
                f,
                Some(anchor),
            )?));
        }
        self.shared
            .iter()
            .find(|(n, _)| *n == f.name)
            .map(|(_, m)| std::borrow::Cow::Borrowed(m))
            .ok_or_else(|| PourError::invalid("pouring function", f.name))
    }
}

/// Decides the second pour after a first pour at `first_angle` from `level`, for one seed:
/// the first receiver is read through Definition 6 and Algorithm 2 updates an empty receiver's
/// belief on it (or the amount is taken as known: [`FirstReading::Exact`]); Algorithm 1 samples
/// the beliefs a first pour near `first_angle` can leave; Algorithm 3 backs up a vector at each;
/// Algorithm 4 picks the grid action of the best vector at the actual belief; and, with
/// `refine`, a golden-section search over the real angle around it maximises the same value.
pub fn decide_second_pour(
    level: f64,
    first_angle: f64,
    cfg: &ExperimentConfig,
    models: &Models,
    seed: u64,
    stream: u64,
) -> Result<Trial> {
    let first = category_for_level(level)?;
    let p1 = first.poured(first_angle);
    let second = second_function(level, p1, cfg)?;
    let first_model = models.get(cfg, first, p1)?;
    let second_model = models.get(cfg, second, p1)?;
    let fm = &first_model.paper;
    let mut rng = rng_for(seed, stream);
    let (b, reading) = match cfg.first_reading {
        FirstReading::Exact => (fm.belief_after(p1), None),
        FirstReading::Observed => {
            let w = cfg.pomdp.observation_half_width;
            let u: f64 = rng.random();
            let y = (p1 + w * (2.0 * u - 1.0)).clamp(0.0, 100.0);
            match fm.try_estimate(&fm.empty_receiver(), first_angle, fm.cell_of(y))? {
                Some(b) => (b, Some(y)),
                None => {
                    return Ok(Trial {
                        level,
                        first_angle,
                        first_poured: p1,
                        reading: Some(y),
                        impossible_reading: true,
                        beliefs: 0,
                        second: None,
                    })
                }
            }
        }
    };
    let (beliefs, second_pour) =
        choose_second(cfg, &first_model, &second_model, &b, first_angle, &mut rng)?;
    Ok(Trial {
        level,
        first_angle,
        first_poured: p1,
        reading,
        impossible_reading: false,
        beliefs,
        second: second_pour,
    })
}

/// Algorithms 1, 3 and 4, and the refinement, once the first pour (at `first_angle`, poured by
/// `fm`'s function) has left the belief `b`: the sampled beliefs' count and the second pour
/// (poured by `sm`'s function; none when Algorithm 4 finds no action).
pub(crate) fn choose_second(
    cfg: &ExperimentConfig,
    first_model: &FunctionModel,
    second_model: &FunctionModel,
    b: &[f64],
    first_angle: f64,
    rng: &mut barkeep_pomdp::rng::SimRng,
) -> Result<(usize, Option<SecondPour>)> {
    let (fm, sm) = (&first_model.paper, &second_model.paper);
    let second = *sm.pouring();
    let beliefs = belief_sampling(fm, &fm.empty_receiver(), first_angle, &cfg.sampling, rng)?;
    let vf = match &second_model.tabular {
        Some(t) => value_iteration(t, &beliefs, cfg.stages_after)?,
        None => value_iteration_none(),
    };
    let vectors = match cfg.decision {
        Decision::PointBased => {
            point_based_decision(sm, second_model.tabular.as_ref(), &beliefs, &vf)?
        }
        Decision::AtBelief => backups_at(sm, second_model.tabular.as_ref(), b, &vf)?,
    };
    let sup = support(b);
    let second_pour = find_action(sm, b, &vectors, cfg.find_action).map(|a| {
        let grid_angle = sm.angles()[a];
        let angle = if cfg.refine {
            let step = cfg.pomdp.action_step_deg;
            let q = |x: f64| q_value(sm, &vf, &sup, x);
            let refined = golden_max(
                (grid_angle - step).max(0.0),
                (grid_angle + step).min(90.0),
                1e-10,
                q,
            );
            if q(refined) >= q(grid_angle) {
                refined
            } else {
                grid_angle
            }
        } else {
            grid_angle
        };
        SecondPour {
            grid_angle,
            grid_poured: second.poured(grid_angle),
            angle,
            poured: second.poured(angle),
        }
    });
    Ok((beliefs.len(), second_pour))
}

/// The value of nothing following the decision.
fn value_iteration_none() -> ValueFunction {
    ValueFunction {
        alphas: Vec::new(),
        iterations: 0,
    }
}

/// Runs the sweep of every level for every seed, in parallel: `out[j][l]` holds seed
/// `cfg.seed + j`'s trials of level `l`. The results do not depend on the thread count.
pub fn run_sweeps(
    cfg: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Vec<Vec<Trial>>>> {
    cfg.validate()?;
    let models = Models::new(cfg)?;
    let angles: Vec<Vec<f64>> = cfg
        .levels
        .iter()
        .map(|&l| sweep_angles(l, cfg))
        .collect::<Result<_>>()?;
    let jobs: Vec<(usize, usize, usize)> = (0..cfg.seeds)
        .flat_map(|j| {
            angles
                .iter()
                .enumerate()
                .flat_map(move |(l, a)| (0..a.len()).map(move |i| (j, l, i)))
        })
        .collect();
    let trials: Vec<Trial> = jobs
        .par_iter()
        .map(|&(j, l, i)| {
            let t = decide_second_pour(
                cfg.levels[l],
                angles[l][i],
                cfg,
                &models,
                cfg.seed.wrapping_add(j as u64),
                ((l as u64) << 32) | i as u64,
            );
            progress();
            t
        })
        .collect::<Result<_>>()?;
    let mut it = trials.into_iter();
    Ok((0..cfg.seeds)
        .map(|_| {
            angles
                .iter()
                .map(|a| it.by_ref().take(a.len()).collect())
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_respects_the_half_level() {
        let cfg = ExperimentConfig::default();
        let a = sweep_angles(70.0, &cfg).unwrap();
        let f = category_for_level(70.0).unwrap();
        assert!(a.iter().all(|&x| f.poured(x) <= 35.0 && f.poured(x) >= 1.0));
        assert!(a.len() > 40, "{}", a.len());
        assert_eq!(a[0], 0.25);
    }

    fn decide(level: f64, angle: f64, cfg: &ExperimentConfig, seed: u64) -> Trial {
        let models = Models::new(cfg).unwrap();
        decide_second_pour(level, angle, cfg, &models, seed, 0).unwrap()
    }

    #[test]
    fn the_consistency_check_pours_the_first_amount_again() {
        let cfg = ExperimentConfig::consistency_check();
        let t = decide(45.0, 66.25, &cfg, 1);
        assert!(t.error_pct() < 0.1, "{t:?}");
        assert!(t.grid_error_pct() > t.error_pct(), "{t:?}");
        let s = t.second.unwrap();
        assert!((s.angle - 66.25).abs() < 0.01, "{t:?}");
    }

    #[test]
    fn a_read_first_pour_leaves_an_error_that_depends_on_the_seed() {
        let cfg = ExperimentConfig::default();
        let errors: Vec<f64> = (1..=20)
            .map(|seed| decide(70.0, 20.25, &cfg, seed).error_pct())
            .collect();
        let readings: Vec<f64> = (1..=20)
            .map(|seed| decide(70.0, 20.25, &cfg, seed).reading.unwrap())
            .collect();
        let p1 = F.poured(20.25);
        assert!(readings.iter().all(|y| (y - p1).abs() <= 0.5));
        let (lo, hi) = errors
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
        // the belief is at most 0.5 % wide around the true level: the second pour misses by
        // less than that (relative to 5.6 %), but not by nothing on every seed
        assert!(hi < 100.0 * 0.5 / p1, "{errors:?}");
        assert!(hi > lo && hi > 0.1, "{errors:?}");
    }

    #[test]
    fn the_sampled_beliefs_decide_on_the_grid() {
        // with one sampled belief (the empty receiver) Algorithm 4 can only pick its action
        let cfg = ExperimentConfig {
            sampling: SamplingConfig {
                samples: 1,
                ..SamplingConfig::default()
            },
            refine: false,
            ..ExperimentConfig::default()
        };
        let t = decide(70.0, 30.25, &cfg, 3);
        assert_eq!(t.beliefs, 1);
        assert_eq!(t.second.unwrap().grid_angle, 0.0);
        let full = decide(
            70.0,
            30.25,
            &ExperimentConfig {
                refine: false,
                ..ExperimentConfig::default()
            },
            3,
        );
        assert!(full.beliefs > 10);
        assert!(
            (full.second.unwrap().grid_angle - 30.0).abs() <= 1.0,
            "{full:?}"
        );
    }

    #[test]
    fn the_current_level_reading_changes_the_function() {
        let cfg = ExperimentConfig {
            second_pour: SecondPourCategory::CurrentLevel,
            ..ExperimentConfig::default()
        };
        // 70 % pours with f; what is left (< 70 %) pours with g: a much steeper tilt is needed
        let t = decide(70.0, 30.5, &cfg, 1);
        assert!(t.second.unwrap().angle > 40.0, "{t:?}");
    }

    #[test]
    fn every_reading_runs() {
        use super::super::pomdp::TransitionReading;
        for cfg in [
            ExperimentConfig {
                pomdp: PaperPomdpConfig {
                    transition: TransitionReading::BelowPoured,
                    ..PaperPomdpConfig::default()
                },
                ..ExperimentConfig::default()
            },
            ExperimentConfig {
                find_action: FindActionReading::Literal,
                ..ExperimentConfig::default()
            },
            ExperimentConfig {
                pomdp: PaperPomdpConfig {
                    grid: super::super::pomdp::StateGrid::Levels(23),
                    ..PaperPomdpConfig::default()
                },
                ..ExperimentConfig::default()
            },
            ExperimentConfig {
                stages_after: 1,
                levels: vec![45.0],
                ..ExperimentConfig::default()
            },
        ] {
            for (level, angle) in [(70.0, 10.25), (45.0, 60.25), (30.0, 85.25)] {
                if cfg.levels.contains(&level) {
                    decide(level, angle, &cfg, 1);
                }
            }
        }
    }
}
