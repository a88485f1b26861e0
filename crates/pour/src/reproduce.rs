//! The reproduction of the paper's Section 4: the experiment over many seeds, Table 1, the
//! accuracy figure of Section 5 as a distribution with the paper's value placed in it, the
//! paper's discretisations and readings side by side, Figures 1 and 2 and the distribution
//! figure, written to a folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use rayon::prelude::*;

use crate::error::Result;
#[cfg(feature = "plots")]
use crate::figures::{figure1, figure2, histograms, Histogram, Panel};
use crate::fit::{fit_exponential, ExpFit};
use crate::latent::eval::{mean_ci95, percentile};
use crate::paper::algorithms::FindActionReading;
use crate::paper::experiment::{
    run_sweeps, sweep_angles, Decision, ExperimentConfig, FirstReading, Trial,
};
use crate::paper::pomdp::{StateGrid, TransitionReading};
use crate::paper::pouring::{category_for_level, F, G, H};

/// What the paper's Table 1 and Section 5 say for one category.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    /// The function's name.
    pub function: &'static str,
    /// The initial level of the experiment (%).
    pub level: f64,
    /// The fit's initial values (a, b).
    pub initial: (f64, f64),
    /// Fitted a.
    pub a: f64,
    /// Its asymptotic standard error.
    pub a_se: f64,
    /// Fitted b.
    pub b: f64,
    /// Its asymptotic standard error.
    pub b_se: f64,
    /// The iteration count as printed.
    pub iterations: &'static str,
    /// Section 5's percentage error of a, as printed.
    pub a_err_pct: f64,
    /// Section 5's percentage error of b.
    pub b_err_pct: f64,
}

/// Table 1 and Section 5 of the paper.
pub const PAPER: [PaperRow; 3] = [
    PaperRow {
        function: "f",
        level: 70.0,
        initial: (1.0, 1.0),
        a: 1.84406,
        a_se: 0.6021,
        b: 1.05125,
        b_se: 0.004234,
        iterations: "13 / 15 (garbled)",
        a_err_pct: 9.60,
        b_err_pct: 0.975,
    },
    PaperRow {
        function: "g",
        level: 45.0,
        initial: (0.5, 1.0),
        a: 0.00039676,
        a_se: 0.0001104,
        b: 1.141,
        b_se: 0.00366,
        iterations: "615",
        a_err_pct: 33.05,
        b_err_pct: 0.348,
    },
    PaperRow {
        function: "h",
        level: 30.0,
        initial: (1.0, 1.0),
        a: 5.94028e-19,
        a_se: 6.49e-20,
        b: 1.70166,
        b_se: 0.0002097,
        iterations: "20866",
        a_err_pct: 2.431e-37,
        b_err_pct: 0.486,
    },
];

/// The paper's accuracy figure (100 % − the worst error of b).
pub const PAPER_ACCURACY_PCT: f64 = 99.025;

/// The paper's worst pouring error ("the maximum error of the pouring estimation … reaches
/// 0.976 %").
pub const PAPER_POUR_ERROR_PCT: f64 = 0.976;

/// Table 1 as printed (the text of `../shared/paper`), cell by cell: function, coefficient,
/// initial, final, ±, %, iterations, fitted equation. The garbled cells are kept as they stand.
pub const PAPER_TABLE1: [[&str; 8]; 6] = [
    [
        "f_fit(x)",
        "a",
        "1",
        "1.84406",
        "0.6021",
        "32.65",
        "13",
        "1.84406(1.05125^x)",
    ],
    [
        "",
        "b",
        "1",
        "1.05125",
        "0.004234",
        "0.4028",
        "15",
        "1.04400(1.05125'')",
    ],
    [
        "g_fit(x)",
        "a",
        "0.5",
        "0.00039676",
        "0.0001104",
        "27.84",
        "615",
        "0.00020676(1.141x)",
    ],
    [
        "",
        "b",
        "1",
        "1.141",
        "0.00366",
        "0.3208",
        "",
        "0.00039676(1.141^x)",
    ],
    [
        "h_fit(x)",
        "a",
        "1",
        "5.94028×10^-19",
        "6.49×10^-20",
        "10.93",
        "20866",
        "5.94028×10^-19(1.70166^x)",
    ],
    [
        "",
        "b",
        "1",
        "1.70166",
        "0.0002097",
        "0.1233",
        "20800",
        "5.94028 × 10⁻⁵ (1.70100",
    ],
];

/// Where the paper's own numbers disagree with each other (each checked by [`paper_flags`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperFlag {
    /// The cell or figure.
    pub what: String,
    /// As printed.
    pub printed: String,
    /// What the paper's other numbers give.
    pub recomputed: String,
}

/// The paper's internal inconsistencies, recomputed from its own printed numbers: the "%"
/// column against ± / final, Section 5's errors against its model and fitted coefficients, and
/// the garbled cells.
pub fn paper_flags() -> Vec<PaperFlag> {
    let mut out = Vec::new();
    for p in PAPER {
        for (coef, v, se, printed) in [
            ("a", p.a, p.a_se, printed_pct(p.function, "a")),
            ("b", p.b, p.b_se, printed_pct(p.function, "b")),
        ] {
            let pct = 100.0 * se / v;
            if let Some(printed) = printed {
                // the printed figures have four significant digits
                if (pct - printed).abs() > 0.006 * printed.abs().max(1e-12) {
                    out.push(PaperFlag {
                        what: format!("Table 1, {}_fit {coef}, \"%\" (± / final)", p.function),
                        printed: format!("{printed}"),
                        recomputed: format!("{pct:.4}"),
                    });
                }
            }
        }
    }
    for (p, m) in PAPER.iter().zip([F, G, H]) {
        for (coef, fitted, model, printed) in
            [("a", p.a, m.a, p.a_err_pct), ("b", p.b, m.b, p.b_err_pct)]
        {
            let by_model = 100.0 * (fitted - model).abs() / model;
            let by_fit = 100.0 * (fitted - model).abs() / fitted;
            let close = |x: f64| (x - printed).abs() <= 0.01 * printed.abs().max(1e-3);
            if !close(by_model) {
                out.push(PaperFlag {
                    what: format!("Section 5, error of {coef} for {}", p.function),
                    printed: format!("{printed} %"),
                    recomputed: if close(by_fit) {
                        format!(
                            "{by_model:.4} % relative to the model ({by_fit:.4} % is relative to the fitted value, which the printed figure uses)"
                        )
                    } else {
                        format!("{by_model:.4} % relative to the model, {by_fit:.4} % to the fitted value")
                    },
                });
            }
        }
    }
    out.push(PaperFlag {
        what: "Table 1, iterations of f_fit and h_fit".into(),
        printed: "13 and 15 on f's two rows; 20866 and 20800 on h's".into(),
        recomputed: "one count per fit is expected; the extracted text garbles these cells".into(),
    });
    out.push(PaperFlag {
        what: "Table 1, fitted equations of f_fit, g_fit and h_fit".into(),
        printed: "1.04400(1.05125''), 0.00020676(1.141x), 5.94028 × 10⁻⁵ (1.70100".into(),
        recomputed:
            "1.84406·1.05125^x, 0.00039676·1.141^x, 5.94028e-19·1.70166^x from the final column"
                .into(),
    });
    out
}

/// The "%" column of Table 1 as printed, for `function` and `coef`.
fn printed_pct(function: &str, coef: &str) -> Option<f64> {
    let mut current = "";
    for row in PAPER_TABLE1 {
        if !row[0].is_empty() {
            current = row[0];
        }
        if current.starts_with(function) && row[1] == coef {
            return row[5].parse().ok();
        }
    }
    None
}

/// A distribution over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// The mean.
    pub mean: f64,
    /// The Student-t 95 % confidence interval of the mean.
    pub ci95: [f64; 2],
    /// The central 95 % of the values: the 2.5th and 97.5th percentiles (nearest rank).
    pub central95: [f64; 2],
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
}

impl Spread {
    /// The spread of `x`.
    pub fn of(x: &[f64]) -> Self {
        Spread {
            mean: x.iter().sum::<f64>() / x.len().max(1) as f64,
            ci95: mean_ci95(x),
            central95: [percentile(x, 0.025), percentile(x, 0.975)],
            min: x.iter().copied().fold(f64::INFINITY, f64::min),
            max: x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// Whether `v` lies in the central 95 % (the agreement criterion of `docs/reproduction.md`).
    pub fn holds(&self, v: f64) -> bool {
        self.central95[0] <= v && v <= self.central95[1]
    }
}

/// The percentile of `v` among `x`: the share of values below it, ties counted half, in %.
pub fn percentile_of(x: &[f64], v: f64) -> f64 {
    let below = x.iter().filter(|&&y| y < v).count() as f64;
    let ties = x.iter().filter(|&&y| y == v).count() as f64;
    100.0 * (below + 0.5 * ties) / x.len().max(1) as f64
}

/// One category's result for one seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategoryResult {
    /// The initial level (%).
    pub level: f64,
    /// The pouring function (`f`, `g`, `h`).
    pub function: &'static str,
    /// Whether there were second pours enough (3) to fit; without a fit the coefficients are
    /// NaN (null in JSON) and the errors 100 %.
    pub fitted: bool,
    /// Fitted a.
    pub a_fit: f64,
    /// Fitted b.
    pub b_fit: f64,
    /// Asymptotic standard error of a.
    pub a_se: f64,
    /// Asymptotic standard error of b.
    pub b_se: f64,
    /// `|a_fit − a| / a` in %.
    pub a_err_pct: f64,
    /// `|b_fit − b| / b` in %.
    pub b_err_pct: f64,
    /// The minimiser's residual evaluations.
    pub iterations: usize,
    /// Whether the fit converged.
    pub converged: bool,
    /// First pours in the sweep.
    pub trials: usize,
    /// First pours with no second pour: Algorithm 4 (its literal reading) found no action, or
    /// the model gave the reading no probability. They are left out of the fit and count as a
    /// 100 % pour error.
    pub no_action: usize,
    /// Of those, the readings the model gave no probability.
    pub impossible_readings: usize,
    /// Worst `|second − first| / first` in %.
    pub pour_error_max_pct: f64,
    /// The same with Algorithm 4's grid angles.
    pub grid_pour_error_max_pct: f64,
    /// Worst `|θ₂ − θ₁| / θ₁` in %.
    pub angle_error_max_pct: f64,
}

/// One seed's reproduction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedResult {
    /// The seed.
    pub seed: u64,
    /// 100 − the worst b error over the categories (the paper's definition).
    pub accuracy_pct: f64,
    /// The worst pour error over the categories (%).
    pub pour_error_max_pct: f64,
    /// The worst angle error over the categories (%).
    pub angle_error_max_pct: f64,
    /// Per category.
    pub categories: Vec<CategoryResult>,
}

/// One configuration's distribution over the seeds, as a row of `table1.md`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantRow {
    /// Its name.
    pub name: String,
    /// What it changes.
    pub description: String,
    /// Accuracy over seeds (%).
    pub accuracy: Spread,
    /// The paper's accuracy's percentile among ours.
    pub paper_accuracy_percentile: f64,
    /// Worst pour error over seeds (%).
    pub pour_error: Spread,
    /// The paper's worst pour error's percentile among ours.
    pub paper_pour_error_percentile: f64,
    /// Whether both paper figures lie in our central 95 %.
    pub agrees: bool,
}

impl VariantRow {
    fn new(name: &str, description: &str, seeds: &[SeedResult]) -> Self {
        let acc: Vec<f64> = seeds.iter().map(|s| s.accuracy_pct).collect();
        let err: Vec<f64> = seeds.iter().map(|s| s.pour_error_max_pct).collect();
        let (accuracy, pour_error) = (Spread::of(&acc), Spread::of(&err));
        VariantRow {
            name: name.into(),
            description: description.into(),
            accuracy,
            paper_accuracy_percentile: percentile_of(&acc, PAPER_ACCURACY_PCT),
            pour_error,
            paper_pour_error_percentile: percentile_of(&err, PAPER_POUR_ERROR_PCT),
            agrees: accuracy.holds(PAPER_ACCURACY_PCT) && pour_error.holds(PAPER_POUR_ERROR_PCT),
        }
    }
}

/// One category's distribution over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategorySpread {
    /// The initial level (%).
    pub level: f64,
    /// The pouring function.
    pub function: &'static str,
    /// Error of a (%).
    pub a_err_pct: Spread,
    /// Error of b (%).
    pub b_err_pct: Spread,
    /// Worst pour error (%).
    pub pour_error_max_pct: Spread,
    /// Worst angle error `|θ₂ − θ₁| / θ₁` (%).
    pub angle_error_max_pct: Spread,
}

/// The whole reproduction.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// How many seeds.
    pub seeds: usize,
    /// The first seed (seeds `first_seed ..` were run).
    pub first_seed: u64,
    /// The mean accuracy over seeds (100 − the worst b error, the paper's definition), %.
    pub accuracy_pct: f64,
    /// Its Student-t 95 % confidence interval.
    pub accuracy_ci95: [f64; 2],
    /// The lowest accuracy of a seed.
    pub accuracy_min: f64,
    /// The highest.
    pub accuracy_max: f64,
    /// The accuracy's distribution.
    pub accuracy: Spread,
    /// The paper's figure.
    pub paper_accuracy_pct: f64,
    /// Its percentile among our seeds.
    pub paper_accuracy_percentile: f64,
    /// The mean worst pour error over seeds (%).
    pub pour_error_max_pct: f64,
    /// Its distribution.
    pub pour_error: Spread,
    /// The paper's figure.
    pub paper_pour_error_pct: f64,
    /// Its percentile among our seeds.
    pub paper_pour_error_percentile: f64,
    /// The worst angle error `|θ₂ − θ₁| / θ₁` over seeds (%): the other reading of the
    /// paper's "pouring error" (not part of the criterion).
    pub angle_error: Spread,
    /// The paper's 0.976 %'s percentile among those.
    pub paper_angle_error_percentile: f64,
    /// Whether both paper figures lie in the central 95 % of ours (the criterion of
    /// `docs/reproduction.md`).
    pub agrees: bool,
    /// The seed whose accuracy is the median, shown in Table 1 and Figure 2.
    pub representative_seed: u64,
    /// Per category, over seeds.
    pub categories: Vec<CategorySpread>,
    /// Each seed's accuracy and worst pour error.
    pub per_seed: Vec<SeedBrief>,
    /// The discretisations and readings, one row each (the first is this run's configuration).
    pub variants: Vec<VariantRow>,
    /// The paper's internal inconsistencies.
    pub paper_flags: Vec<PaperFlag>,
    /// The parameters used.
    pub config: ExperimentConfig,
}

/// A seed's two figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedBrief {
    /// The seed.
    pub seed: u64,
    /// Its accuracy (%).
    pub accuracy_pct: f64,
    /// Its worst pour error (%).
    pub pour_error_max_pct: f64,
}

/// The computed reproduction.
#[derive(Debug, Clone)]
pub struct Reproduction {
    /// The summary.
    pub summary: Summary,
    /// Every seed's result.
    pub seeds: Vec<SeedResult>,
    /// The representative seed's trials per category.
    pub trials: Vec<Vec<Trial>>,
    /// The representative seed's fits per category (none where too few second pours).
    pub fits: Vec<Option<ExpFit>>,
}

/// A configuration beside the run's, with its name and what it changes.
#[derive(Debug, Clone)]
pub struct Variant {
    /// Its name.
    pub name: &'static str,
    /// What it changes.
    pub description: &'static str,
    /// The configuration.
    pub config: ExperimentConfig,
}

/// The paper's discretisations and the other readings, each a change to `base`: the 1° grid
/// without refinement, a 5° grid (Figure 3e's 7° miss), a 23-level state grid (the 23-entry
/// beliefs of Algorithm 1), the grid anchored at the answer, Algorithm 4 as printed,
/// Definition 5's literal `s' < a`, and the consistency check.
pub fn variants(base: &ExperimentConfig) -> Vec<Variant> {
    let with = |f: &dyn Fn(&mut ExperimentConfig)| {
        let mut c = base.clone();
        f(&mut c);
        c
    };
    vec![
        Variant {
            name: "grid only",
            description: "Algorithm 4's grid angle, no continuous refinement",
            config: with(&|c| c.refine = false),
        },
        Variant {
            name: "5° grid",
            description: "actions every 5°, no refinement",
            config: with(&|c| {
                c.pomdp.action_step_deg = 5.0;
                c.refine = false;
            }),
        },
        Variant {
            name: "23 levels",
            description: "23 state cells of 4.35 % (Algorithm 1's 23-entry beliefs)",
            config: with(&|c| c.pomdp.grid = StateGrid::Levels(23)),
        },
        Variant {
            name: "anchored",
            description: "state cells centred on the true first pour",
            config: with(&|c| c.anchored = true),
        },
        Variant {
            name: "Algorithm 4 as printed",
            description: "prev_action_value never updated: the last action of positive value",
            config: with(&|c| c.find_action = FindActionReading::Literal),
        },
        Variant {
            name: "Definition 5 literal",
            description: "after-pour level uniform below what the action pours (s' < a)",
            config: with(&|c| c.pomdp.transition = TransitionReading::BelowPoured),
        },
        Variant {
            name: "consistency check",
            description: "the exact first pour, cells anchored at it, backed up at that belief: θ₂ = θ₁ by construction",
            config: with(&|c| {
                c.first_reading = FirstReading::Exact;
                c.anchored = true;
                c.decision = Decision::AtBelief;
            }),
        },
    ]
}

/// How many decisions a run makes (for progress bars), with or without the variants.
pub fn decision_count(cfg: &ExperimentConfig, with_variants: bool) -> Result<usize> {
    let one = |c: &ExperimentConfig| -> Result<usize> {
        let per_seed: usize = c
            .levels
            .iter()
            .map(|&l| sweep_angles(l, c).map(|v| v.len()))
            .sum::<Result<usize>>()?;
        Ok(per_seed * c.seeds)
    };
    let mut n = one(cfg)?;
    if with_variants {
        for v in variants(cfg) {
            n += one(&v.config)?;
        }
    }
    Ok(n)
}

/// Fits one seed's trials of every level.
fn analyse_seed(
    cfg: &ExperimentConfig,
    seed: u64,
    trials: &[Vec<Trial>],
    patience: usize,
) -> Result<(SeedResult, Vec<Option<ExpFit>>)> {
    let mut categories = Vec::new();
    let mut fits = Vec::new();
    for (&level, t) in cfg.levels.iter().zip(trials) {
        let model = category_for_level(level)?;
        let chosen: Vec<(f64, f64)> = t
            .iter()
            .filter_map(|t| t.second.map(|s| (s.angle, t.first_poured)))
            .collect();
        let x: Vec<f64> = chosen.iter().map(|c| c.0).collect();
        let y: Vec<f64> = chosen.iter().map(|c| c.1).collect();
        let init = PAPER
            .iter()
            .find(|p| p.function == model.name)
            .map_or((1.0, 1.0), |p| p.initial);
        // fewer than three second pours cannot be fitted: the category then fails (its errors
        // count as 100 %), it is not left out
        let fit = if x.len() >= 3 {
            Some(fit_exponential(&x, &y, init.0, init.1, patience)?)
        } else {
            None
        };
        let max = |f: &dyn Fn(&Trial) -> f64| t.iter().map(f).fold(0.0, f64::max);
        let nan = f64::NAN;
        categories.push(CategoryResult {
            level,
            function: model.name,
            fitted: fit.is_some(),
            a_fit: fit.as_ref().map_or(nan, |f| f.a),
            b_fit: fit.as_ref().map_or(nan, |f| f.b),
            a_se: fit.as_ref().map_or(nan, |f| f.a_se),
            b_se: fit.as_ref().map_or(nan, |f| f.b_se),
            a_err_pct: fit
                .as_ref()
                .map_or(100.0, |f| 100.0 * (f.a - model.a).abs() / model.a),
            b_err_pct: fit
                .as_ref()
                .map_or(100.0, |f| 100.0 * (f.b - model.b).abs() / model.b),
            iterations: fit.as_ref().map_or(0, |f| f.evaluations),
            converged: fit.as_ref().is_some_and(|f| f.converged),
            trials: t.len(),
            no_action: t.iter().filter(|t| t.second.is_none()).count(),
            impossible_readings: t.iter().filter(|t| t.impossible_reading).count(),
            pour_error_max_pct: max(&Trial::error_pct),
            grid_pour_error_max_pct: max(&Trial::grid_error_pct),
            angle_error_max_pct: max(&Trial::angle_error_pct),
        });
        fits.push(fit);
    }
    let worst = |f: &dyn Fn(&CategoryResult) -> f64| categories.iter().map(f).fold(0.0, f64::max);
    Ok((
        SeedResult {
            seed,
            accuracy_pct: 100.0 - worst(&|c| c.b_err_pct),
            pour_error_max_pct: worst(&|c| c.pour_error_max_pct),
            angle_error_max_pct: worst(&|c| c.angle_error_max_pct),
            categories,
        },
        fits,
    ))
}

/// One seed's result, fits and trials.
type SeedRun = (SeedResult, Vec<Option<ExpFit>>, Vec<Vec<Trial>>);

/// Runs one configuration over its seeds and fits each seed: every seed's result, and the
/// trials and fits of each.
fn run_seeds(
    cfg: &ExperimentConfig,
    patience: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SeedRun>> {
    let sweeps = run_sweeps(cfg, progress)?;
    sweeps
        .into_par_iter()
        .enumerate()
        .map(|(j, trials)| {
            let seed = cfg.seed.wrapping_add(j as u64);
            analyse_seed(cfg, seed, &trials, patience).map(|(r, f)| (r, f, trials))
        })
        .collect()
}

/// Runs the experiment over its seeds, and (`with_variants`) every [`variants`] row on the same
/// seeds. `progress` is called after each decision.
pub fn run(
    cfg: &ExperimentConfig,
    with_variants: bool,
    patience: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Reproduction> {
    let runs = run_seeds(cfg, patience, progress)?;
    let seeds: Vec<SeedResult> = runs.iter().map(|r| r.0.clone()).collect();
    // the representative seed: the lower median of the accuracy
    let mut order: Vec<usize> = (0..seeds.len()).collect();
    order.sort_by(|&i, &j| {
        seeds[i]
            .accuracy_pct
            .total_cmp(&seeds[j].accuracy_pct)
            .then(i.cmp(&j))
    });
    let rep = order[(order.len() - 1) / 2];
    let ang: Vec<f64> = seeds.iter().map(|s| s.angle_error_max_pct).collect();
    let categories = cfg
        .levels
        .iter()
        .enumerate()
        .map(|(l, &level)| {
            let of = |f: &dyn Fn(&CategoryResult) -> f64| {
                Spread::of(
                    &seeds
                        .iter()
                        .map(|s| f(&s.categories[l]))
                        .collect::<Vec<_>>(),
                )
            };
            Ok(CategorySpread {
                level,
                function: category_for_level(level)?.name,
                a_err_pct: of(&|c| c.a_err_pct),
                b_err_pct: of(&|c| c.b_err_pct),
                pour_error_max_pct: of(&|c| c.pour_error_max_pct),
                angle_error_max_pct: of(&|c| c.angle_error_max_pct),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // this run's own row: its figures are the summary's
    let this = VariantRow::new("this run", "the configuration of this run", &seeds);
    let (accuracy, pour_error) = (this.accuracy, this.pour_error);
    let mut rows = vec![this.clone()];
    if with_variants {
        for v in variants(cfg) {
            let r = run_seeds(&v.config, patience, progress)?;
            let s: Vec<SeedResult> = r.into_iter().map(|r| r.0).collect();
            rows.push(VariantRow::new(v.name, v.description, &s));
        }
    }
    let summary = Summary {
        seeds: seeds.len(),
        first_seed: cfg.seed,
        accuracy_pct: accuracy.mean,
        accuracy_ci95: accuracy.ci95,
        accuracy_min: accuracy.min,
        accuracy_max: accuracy.max,
        accuracy,
        paper_accuracy_pct: PAPER_ACCURACY_PCT,
        paper_accuracy_percentile: this.paper_accuracy_percentile,
        pour_error_max_pct: pour_error.mean,
        pour_error,
        paper_pour_error_pct: PAPER_POUR_ERROR_PCT,
        paper_pour_error_percentile: this.paper_pour_error_percentile,
        angle_error: Spread::of(&ang),
        paper_angle_error_percentile: percentile_of(&ang, PAPER_POUR_ERROR_PCT),
        agrees: this.agrees,
        representative_seed: seeds[rep].seed,
        categories,
        per_seed: seeds
            .iter()
            .map(|s| SeedBrief {
                seed: s.seed,
                accuracy_pct: s.accuracy_pct,
                pour_error_max_pct: s.pour_error_max_pct,
            })
            .collect(),
        variants: rows,
        paper_flags: paper_flags(),
        config: cfg.clone(),
    };
    let (_, fits, trials) = runs
        .into_iter()
        .nth(rep)
        .ok_or_else(|| crate::PourError::invalid("reproduction", "no seed was run"))?;
    Ok(Reproduction {
        summary,
        seeds,
        trials,
        fits,
    })
}

fn sig(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-3 && x.abs() < 1e4 {
        format!("{x:.6}")
    } else {
        format!("{x:.5e}")
    }
}

fn spread_cell(s: &Spread, digits: usize) -> String {
    format!(
        "{:.d$} [{:.d$}, {:.d$}] · {:.d$}–{:.d$} · {:.d$}–{:.d$}",
        s.mean,
        s.ci95[0],
        s.ci95[1],
        s.central95[0],
        s.central95[1],
        s.min,
        s.max,
        d = digits
    )
}

/// The criterion, stated before any number.
pub const CRITERION: &str = "We say our reproduction agrees with the paper on a figure when the paper's value lies within the central 95 % of our per-seed values (between their 2.5th and 97.5th percentiles), and that it agrees with the paper when it does so on both figures: the accuracy (100 % − the worst error of b) and the worst pour error.";

/// The one-sentence verdict.
pub fn verdict(s: &Summary) -> String {
    let on = |ok: bool| if ok { "within" } else { "outside" };
    format!(
        "Over {} seeds our reproduction {} with the paper: its accuracy of {} % is {} our central 95 % ({:.3}–{:.3} %, percentile {:.1}), and its worst pour error of {} % is {} ours ({:.3}–{:.3} %, percentile {:.1}).",
        s.seeds,
        if s.agrees { "agrees" } else { "does not agree" },
        PAPER_ACCURACY_PCT,
        on(s.accuracy.holds(PAPER_ACCURACY_PCT)),
        s.accuracy.central95[0],
        s.accuracy.central95[1],
        s.paper_accuracy_percentile,
        PAPER_POUR_ERROR_PCT,
        on(s.pour_error.holds(PAPER_POUR_ERROR_PCT)),
        s.pour_error.central95[0],
        s.pour_error.central95[1],
        s.paper_pour_error_percentile
    )
}

/// `table1.md`: the verdict, the paper's Table 1 as printed with its inconsistencies, ours for
/// the representative seed, the distribution over seeds, and the variants.
pub fn table1_markdown(r: &Reproduction) -> String {
    let sm = &r.summary;
    let mut s = String::new();
    let _ = writeln!(s, "# Table 1, reproduced\n");
    let _ = writeln!(s, "{CRITERION}\n");
    let _ = writeln!(s, "**{}**\n", verdict(sm));
    let _ = writeln!(s, "Distributions are over seeds {}–{} ({} seeds; nothing here was tuned on them). A cell reads: mean [95 % CI of the mean] · central 95 % of the seeds · min–max.\n", sm.first_seed, sm.first_seed + sm.seeds as u64 - 1, sm.seeds);
    let _ = writeln!(s, "## The paper's Table 1, as printed\n");
    let _ = writeln!(
        s,
        "| fit | coef. | initial | final | ± | % | iterations | fitted equation |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for row in PAPER_TABLE1 {
        let _ = writeln!(s, "| {} |", row.join(" | "));
    }
    let _ = writeln!(s, "\nWhere the paper's numbers disagree with each other:\n");
    for f in &sm.paper_flags {
        let _ = writeln!(s, "- {}: printed {}; {}.", f.what, f.printed, f.recomputed);
    }
    let _ = writeln!(
        s,
        "\n## Ours, seed {} (the median accuracy)\n",
        sm.representative_seed
    );
    let _ = writeln!(s, "Data: for each first pour, the second angle chosen (x) and the amount the first pour poured (y); fitted with a·b^x by Levenberg–Marquardt from the paper's initial values. Standard errors as gnuplot's `fit` computes them. \"Iterations\" are the minimiser's residual evaluations (the paper's are gnuplot's iterations).\n");
    let _ = writeln!(
        s,
        "| fit | coef. | initial | final | ± | % | iterations | err vs model % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    let rep = r
        .seeds
        .iter()
        .find(|x| x.seed == sm.representative_seed)
        .map(|x| &x.categories[..])
        .unwrap_or(&[]);
    for c in rep {
        let init = PAPER
            .iter()
            .find(|p| p.function == c.function)
            .map_or((1.0, 1.0), |p| p.initial);
        let pct = |se: f64, v: f64| 100.0 * se / v.abs();
        let _ = writeln!(
            s,
            "| {}_fit({} %) | a | {} | {} | {} | {:.4} | {} | {} |",
            c.function,
            c.level,
            init.0,
            sig(c.a_fit),
            sig(c.a_se),
            pct(c.a_se, c.a_fit),
            c.iterations,
            sig(c.a_err_pct)
        );
        let _ = writeln!(
            s,
            "| | b | {} | {} | {} | {:.4} | | {} |",
            init.1,
            sig(c.b_fit),
            sig(c.b_se),
            pct(c.b_se, c.b_fit),
            sig(c.b_err_pct)
        );
    }
    let _ = writeln!(s, "\n## Over the seeds\n");
    let _ = writeln!(s, "| function | err a % | err b % | worst pour error % | worst angle error % | paper: err b % |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (c, p) in sm.categories.iter().zip(PAPER.iter()) {
        let _ = writeln!(
            s,
            "| {} ({} %) | {} | {} | {} | {} | {} |",
            c.function,
            c.level,
            spread_cell(&c.a_err_pct, 3),
            spread_cell(&c.b_err_pct, 3),
            spread_cell(&c.pour_error_max_pct, 3),
            spread_cell(&c.angle_error_max_pct, 3),
            p.b_err_pct
        );
    }
    let _ = writeln!(s, "\nAccuracy: {} % (paper {} %, percentile {:.1}). Worst pour error: {} % (paper {} %, percentile {:.1}).\n", spread_cell(&sm.accuracy, 3), PAPER_ACCURACY_PCT, sm.paper_accuracy_percentile, spread_cell(&sm.pour_error, 3), PAPER_POUR_ERROR_PCT, sm.paper_pour_error_percentile);
    let _ = writeln!(s, "The worst pour error compares amounts, |F(θ₂) − F(θ₁)| / F(θ₁); the paper's \"pouring error\" may compare angles (\"the difference of the next glass tilt angles with the initial tilt angle\"): the worst |θ₂ − θ₁| / θ₁ is {} % (the paper's 0.976 % at percentile {:.1}). The criterion uses the amounts, as stated before these numbers.\n", spread_cell(&sm.angle_error, 3), sm.paper_angle_error_percentile);
    let _ = writeln!(s, "## The paper's discretisations and the other readings\n");
    let _ = writeln!(
        s,
        "Each row runs the same seeds with one change to this run's configuration.\n"
    );
    let _ = writeln!(s, "| configuration | what changes | accuracy % | paper's percentile | worst pour error % | paper's percentile | agrees |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for v in &sm.variants {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} | {} | {:.1} | {} |",
            v.name,
            v.description,
            spread_cell(&v.accuracy, 3),
            v.paper_accuracy_percentile,
            spread_cell(&v.pour_error, 3),
            v.paper_pour_error_percentile,
            if v.agrees { "yes" } else { "no" }
        );
    }
    let _ = writeln!(s, "\nThe consistency check cannot fail: with the exact first pour and cells centred on it, the second pour equals the first. It tests the machinery; it is not a result. See docs/reproduction.md.");
    s
}

/// Writes `table1.json`, `table1.md`, `summary.json` and, with the feature `plots`, `fig1.png`,
/// `fig2.png` (the representative seed) and `distribution.png` (accuracy and worst pour error
/// over seeds) into `out` (created if needed), each atomically. Returns the files written.
pub fn write_outputs(r: &Reproduction, out: &Path) -> Result<Vec<PathBuf>> {
    barkeep_pomdp::io::ensure_output_dir(out)?;
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf> {
        let p = out.join(name);
        barkeep_pomdp::io::write_atomic(&p, bytes)?;
        Ok(p)
    };
    let mut files = Vec::new();
    #[derive(Serialize)]
    struct Table1<'a> {
        seed: u64,
        ours: &'a [CategoryResult],
        paper: &'a [PaperRow],
        paper_as_printed: &'a [[&'static str; 8]],
        paper_flags: &'a [PaperFlag],
    }
    let rep = r
        .seeds
        .iter()
        .find(|x| x.seed == r.summary.representative_seed)
        .map(|x| &x.categories[..])
        .unwrap_or(&[]);
    files.push(write(
        "table1.json",
        json(&Table1 {
            seed: r.summary.representative_seed,
            ours: rep,
            paper: &PAPER,
            paper_as_printed: &PAPER_TABLE1,
            paper_flags: &r.summary.paper_flags,
        })
        .as_bytes(),
    )?);
    files.push(write("table1.md", table1_markdown(r).as_bytes())?);
    files.push(write("summary.json", json(&r.summary).as_bytes())?);
    #[cfg(feature = "plots")]
    write_figures(r, rep, out, &mut files)?;
    Ok(files)
}

/// Draws `fig1.png`, `fig2.png` and `distribution.png` into `out` (feature `plots`).
#[cfg(feature = "plots")]
fn write_figures(
    r: &Reproduction,
    rep: &[CategoryResult],
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    // figures are drawn to a temporary name, then renamed, like every other output
    let fig = |name: &str, draw: &dyn Fn(&Path) -> Result<()>| -> Result<PathBuf> {
        let tmp = out.join(format!(".{name}.tmp-{}.png", std::process::id()));
        let dst = out.join(name);
        let result = draw(&tmp).and_then(|_| {
            std::fs::rename(&tmp, &dst).map_err(|source| crate::PourError::Io {
                path: dst.clone(),
                source,
            })
        });
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result.map(|_| dst)
    };
    files.push(fig("fig1.png", &|p| figure1(p, &[F, G, H]))?);
    let data: Vec<Vec<(f64, f64)>> = r
        .trials
        .iter()
        .map(|t| {
            t.iter()
                .filter_map(|t| t.second.map(|s| (s.angle, t.first_poured)))
                .collect()
        })
        .collect();
    let panels: Vec<Panel> = rep
        .iter()
        .zip(&data)
        .enumerate()
        .map(|(i, (c, d))| Panel {
            title: format!(
                "({}) data fit {}(x), {} % water level, seed {}",
                ["a", "b", "c", "d", "e"].get(i).unwrap_or(&"-"),
                c.function,
                c.level,
                r.summary.representative_seed
            ),
            model: [F, G, H]
                .into_iter()
                .find(|f| f.name == c.function)
                .unwrap_or(F),
            fit: (c.a_fit, c.b_fit),
            data: d,
        })
        .collect();
    files.push(fig("fig2.png", &|p| figure2(p, &panels))?);
    let acc: Vec<f64> = r.seeds.iter().map(|s| s.accuracy_pct).collect();
    let err: Vec<f64> = r.seeds.iter().map(|s| s.pour_error_max_pct).collect();
    files.push(fig("distribution.png", &|p| {
        histograms(
            p,
            &format!(
                "Over {} seeds: accuracy and worst pour error",
                r.seeds.len()
            ),
            &[
                Histogram {
                    title: "accuracy (100 % − worst error of b)".into(),
                    x_desc: "accuracy (%)".into(),
                    values: &acc,
                    paper: PAPER_ACCURACY_PCT,
                },
                Histogram {
                    title: "worst |second − first| / first".into(),
                    x_desc: "worst pour error (%)".into(),
                    values: &err,
                    paper: PAPER_POUR_ERROR_PCT,
                },
            ],
        )
    })?);
    Ok(())
}

/// Pretty JSON with a final newline (these types always serialise).
fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}
