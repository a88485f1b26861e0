//! The reproduction of the paper's Section 4: the experiment, Table 1, the accuracy figure of
//! Section 5, Figures 1 and 2, written to a folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::Result;
use crate::figures::{figure1, figure2, Panel};
use crate::fit::{fit_exponential, ExpFit};
use crate::paper::experiment::{run_level, sweep_angles, ExperimentConfig, Trial};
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

/// One category's result, as `summary.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CategoryResult {
    /// The initial level (%).
    pub level: f64,
    /// The pouring function (`f`, `g`, `h`).
    pub function: &'static str,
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
    /// Worst `|second − first| / first` in % with refined angles.
    pub pour_error_max_pct: f64,
    /// The same with Algorithm 4's grid angles.
    pub grid_pour_error_max_pct: f64,
    /// The same fit on Algorithm 4's grid angles (no refinement): a.
    pub grid_a_fit: f64,
    /// … and b.
    pub grid_b_fit: f64,
    /// … and the error of that b against the model, in %.
    pub grid_b_err_pct: f64,
}

/// The whole reproduction.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Per category.
    pub categories: Vec<CategoryResult>,
    /// 100 − the worst b error (the paper's definition).
    pub accuracy_pct: f64,
    /// The paper's figure.
    pub paper_accuracy_pct: f64,
    /// Worst relative difference between second and first pour, refined angles (%).
    pub pour_error_max_pct: f64,
    /// The same with grid angles (%).
    pub grid_pour_error_max_pct: f64,
    /// The accuracy figure had the grid angles been fitted (no refinement).
    pub grid_accuracy_pct: f64,
    /// The parameters used.
    pub config: ExperimentConfig,
}

/// The computed reproduction: the summary, the trials and the fits.
#[derive(Debug, Clone)]
pub struct Reproduction {
    /// The summary.
    pub summary: Summary,
    /// The trials per category.
    pub trials: Vec<Vec<Trial>>,
    /// The fits per category.
    pub fits: Vec<ExpFit>,
}

/// How many decisions the experiment makes (for progress bars).
pub fn decision_count(cfg: &ExperimentConfig) -> Result<usize> {
    cfg.levels
        .iter()
        .map(|&l| sweep_angles(l, cfg).map(|v| v.len()))
        .sum()
}

/// Runs the experiment and fits. `progress` is called after each decision.
pub fn run(
    cfg: &ExperimentConfig,
    patience: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Reproduction> {
    let mut categories = Vec::new();
    let mut trials = Vec::new();
    let mut fits = Vec::new();
    for (i, &level) in cfg.levels.iter().enumerate() {
        let model = category_for_level(level)?;
        let t = run_level(level, i, cfg, progress)?;
        let x: Vec<f64> = t.iter().map(|t| t.angle).collect();
        let y: Vec<f64> = t.iter().map(|t| t.first_poured).collect();
        let init = PAPER
            .iter()
            .find(|p| p.function == model.name)
            .map_or((1.0, 1.0), |p| p.initial);
        let fit = fit_exponential(&x, &y, init.0, init.1, patience)?;
        let xg: Vec<f64> = t.iter().map(|t| t.grid_angle).collect();
        let grid = fit_exponential(&xg, &y, init.0, init.1, patience)?;
        let max = |f: &dyn Fn(&Trial) -> f64| t.iter().map(f).fold(0.0, f64::max);
        categories.push(CategoryResult {
            level,
            function: model.name,
            a_fit: fit.a,
            b_fit: fit.b,
            a_se: fit.a_se,
            b_se: fit.b_se,
            a_err_pct: 100.0 * (fit.a - model.a).abs() / model.a,
            b_err_pct: 100.0 * (fit.b - model.b).abs() / model.b,
            iterations: fit.evaluations,
            converged: fit.converged,
            trials: t.len(),
            pour_error_max_pct: max(&Trial::error_pct),
            grid_pour_error_max_pct: max(&Trial::grid_error_pct),
            grid_a_fit: grid.a,
            grid_b_fit: grid.b,
            grid_b_err_pct: 100.0 * (grid.b - model.b).abs() / model.b,
        });
        trials.push(t);
        fits.push(fit);
    }
    let worst = |f: &dyn Fn(&CategoryResult) -> f64| categories.iter().map(f).fold(0.0, f64::max);
    let summary = Summary {
        accuracy_pct: 100.0 - worst(&|c| c.b_err_pct),
        paper_accuracy_pct: PAPER_ACCURACY_PCT,
        pour_error_max_pct: worst(&|c| c.pour_error_max_pct),
        grid_pour_error_max_pct: worst(&|c| c.grid_pour_error_max_pct),
        grid_accuracy_pct: 100.0 - worst(&|c| c.grid_b_err_pct),
        categories,
        config: cfg.clone(),
    };
    Ok(Reproduction {
        summary,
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

/// `table1.md`: our Table 1 beside the paper's, row by row, with Section 5's errors.
pub fn table1_markdown(r: &Reproduction) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Table 1, reproduced\n");
    let _ = writeln!(s, "Data: for each first pour, the estimated second angle (x) and the amount poured (y); fitted with a·b^x by Levenberg–Marquardt from the paper's initial values. Standard errors as gnuplot's `fit` computes them. \"Iterations\" are the minimiser's residual evaluations (the paper's are gnuplot's iterations).\n");
    let _ = writeln!(s, "| fit | coef. | initial | ours: final | ± | % | iterations | paper: final | ± | % | iterations |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (c, p) in r.summary.categories.iter().zip(PAPER.iter()) {
        let pct = |se: f64, v: f64| 100.0 * se / v.abs();
        let _ = writeln!(
            s,
            "| {}_fit({} %) | a | {} | {} | {} | {:.4} | {} | {} | {} | {:.2} | {} |",
            c.function,
            c.level,
            p.initial.0,
            sig(c.a_fit),
            sig(c.a_se),
            pct(c.a_se, c.a_fit),
            c.iterations,
            sig(p.a),
            sig(p.a_se),
            pct(p.a_se, p.a),
            p.iterations
        );
        let _ = writeln!(
            s,
            "| | b | {} | {} | {} | {:.4} | | {} | {} | {:.4} | |",
            p.initial.1,
            sig(c.b_fit),
            sig(c.b_se),
            pct(c.b_se, c.b_fit),
            sig(p.b),
            sig(p.b_se),
            pct(p.b_se, p.b)
        );
    }
    let _ = writeln!(s, "\n## Section 5: percentage errors against the model\n");
    let _ = writeln!(
        s,
        "| function | model a | model b | ours: err a % | err b % | paper: err a % | err b % |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (c, p) in r.summary.categories.iter().zip(PAPER.iter()) {
        let m = [F, G, H]
            .into_iter()
            .find(|f| f.name == c.function)
            .unwrap_or(F);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            c.function,
            sig(m.a),
            m.b,
            sig(c.a_err_pct),
            sig(c.b_err_pct),
            sig(p.a_err_pct),
            p.b_err_pct
        );
    }
    let _ = writeln!(
        s,
        "\nAccuracy (100 % − worst error of b): **ours {:.4} %**, the paper's {} %.\n",
        r.summary.accuracy_pct, PAPER_ACCURACY_PCT
    );
    let _ = writeln!(
        s,
        "Worst |second pour − first pour| / first pour: {} % with refined (continuous) angles, {} % with Algorithm 4's {}° grid.\n",
        sig(r.summary.pour_error_max_pct),
        sig(r.summary.grid_pour_error_max_pct),
        r.summary.config.pomdp.action_step_deg
    );
    let _ = writeln!(s, "## Without the continuous refinement\n");
    let _ = writeln!(s, "The same fit on Algorithm 4's {}° grid angles, as a discretised method would report them:\n", r.summary.config.pomdp.action_step_deg);
    let _ = writeln!(s, "| function | a | b | err b % |");
    let _ = writeln!(s, "|---|---|---|---|");
    for c in &r.summary.categories {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            c.function,
            sig(c.grid_a_fit),
            sig(c.grid_b_fit),
            sig(c.grid_b_err_pct)
        );
    }
    let _ = writeln!(
        s,
        "\nAccuracy on grid angles: {:.4} %.\n",
        r.summary.grid_accuracy_pct
    );
    let _ = writeln!(s, "Why ours differ from the paper's: under the paper's assumptions the first pour's amount and the pouring function are known, so a correct estimator returns the angle that pours the same amount and the fit recovers the model's a and b almost exactly. The paper's errors (0.975 % on b, a 0.976 % pouring error) are of the size a discretised search leaves; the grid-only fit above shows how large that can be. See docs/reproduction.md.");
    s
}

/// Writes `table1.json`, `table1.md`, `fig1.png`, `fig2.png` and `summary.json` into `out`
/// (created if needed), each atomically. Returns the files written.
pub fn write_outputs(r: &Reproduction, out: &Path) -> Result<Vec<PathBuf>> {
    barkeep_pomdp::io::ensure_output_dir(out)?;
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf> {
        let p = out.join(name);
        barkeep_pomdp::io::write_atomic(&p, bytes)?;
        Ok(p)
    };
    let mut files = Vec::new();
    #[derive(Serialize)]
    struct Table1Row<'a> {
        ours: &'a CategoryResult,
        paper: &'a PaperRow,
    }
    let rows: Vec<Table1Row> = r
        .summary
        .categories
        .iter()
        .zip(PAPER.iter())
        .map(|(ours, paper)| Table1Row { ours, paper })
        .collect();
    files.push(write("table1.json", json(&rows).as_bytes())?);
    files.push(write("table1.md", table1_markdown(r).as_bytes())?);
    files.push(write("summary.json", json(&r.summary).as_bytes())?);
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
        .map(|t| t.iter().map(|t| (t.angle, t.first_poured)).collect())
        .collect();
    let panels: Vec<Panel> = r
        .summary
        .categories
        .iter()
        .zip(&data)
        .map(|(c, d)| Panel {
            title: format!(
                "({}) data fit {}(x), {} % water level",
                ["a", "b", "c"]
                    .get(
                        r.summary
                            .categories
                            .iter()
                            .position(|x| x.level == c.level)
                            .unwrap_or(0)
                    )
                    .unwrap_or(&"-"),
                c.function,
                c.level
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
    Ok(files)
}

/// Pretty JSON with a final newline (these types always serialise).
fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}
