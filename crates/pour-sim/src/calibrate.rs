//! Calibration: pours swept over fill × angle (× speed) in the particle scene, then the models
//! fitted to what left the glass —
//! - the **liquid geometry** of the tilted glass, as it is (no parameter);
//! - the **geometry with a correction** in two families — a shifted onset (shift, gain, offset)
//!   and a stretched one (an onset delay linear in the fill, still ending at 90°, gain) — of
//!   which the better one is the model the planners load;
//! - the **paper's family** `a·b^x` per fill category (f, g, h of Definition 1);
//!
//! with their residuals and R² in a table and the data against each in a plot. Each run is its
//! own seeded scene, so the sweep runs in parallel and gives the same numbers at any thread count.
//!
//! Each run can go on with **top-up pours** (the same glass tilted again, further), because
//! episodes top up from glasses already poured from; those pours are fitted and reported beside
//! the first ones. Runs at **held-out** fills or angles are left out of the fit, and the models'
//! error on them is reported on its own: the error a planner meets on pours the fit never saw.

use std::path::{Path, PathBuf};

use barkeep_pour::calibration::{Calibration, CategoryFit, FamilyFit};
use barkeep_pour::fit::{fit_exponential, fit_overshoot, fit_stretch, goodness, PourSample};
use barkeep_pour::geometry::{AngleMap, PourModel};
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};
use crate::scene::{Scene, SceneConfig};

/// What to sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepConfig {
    /// Initial fills (fractions of the glass).
    pub fills: Vec<f64>,
    /// Tilt angles (degrees).
    pub angles: Vec<f64>,
    /// Tilting speeds (°/s).
    pub speeds: Vec<f64>,
    /// After the first pour, tilt again this much further (degrees), one top-up each, in order.
    pub top_ups_deg: Vec<f64>,
    /// Fills left out of the fit (every angle at them is a held-out run).
    pub held_out_fills: Vec<f64>,
    /// Angles left out of the fit (every fill at them is a held-out run).
    pub held_out_angles: Vec<f64>,
    /// The scene of every run (its fill, speed and seed are set per run).
    pub scene: SceneConfig,
}

impl Default for SweepConfig {
    /// Fills 0.3–1.0 by 0.1, angles 20°–90° by 5°, 30 °/s, 1000 balls, no top-ups, nothing held
    /// out.
    fn default() -> Self {
        SweepConfig {
            fills: (3..=10).map(|i| i as f64 / 10.0).collect(),
            angles: (4..=18).map(|i| i as f64 * 5.0).collect(),
            speeds: vec![30.0],
            top_ups_deg: Vec::new(),
            held_out_fills: Vec::new(),
            held_out_angles: Vec::new(),
            scene: SceneConfig {
                receivers: 1,
                ..Default::default()
            },
        }
    }
}

/// One run of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Initial fill (fraction).
    pub fill: f64,
    /// Tilt (degrees).
    pub angle: f64,
    /// Tilting speed (°/s).
    pub speed: f64,
    /// Balls that left the held glass, as a fraction of all.
    pub poured_fraction: f64,
    /// Balls in the receiver, as a fraction.
    pub received_fraction: f64,
    /// Balls spilled, as a fraction.
    pub spilled_fraction: f64,
    /// The top-up pours that followed (absent from files written before they existed).
    #[serde(default)]
    pub top_ups: Vec<TopUp>,
    /// Whether the run is held out of the fit.
    #[serde(default)]
    pub held_out: bool,
}

/// A top-up pour: the same glass, already poured from, tilted from upright again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopUp {
    /// The tilt (degrees).
    pub angle: f64,
    /// Balls in the held glass before it, as a fraction of all.
    pub held_fraction: f64,
    /// Balls that left the held glass in it, as a fraction of all.
    pub poured_fraction: f64,
}

/// Runs the sweep; `progress(done, total)` is called after each run.
pub fn sweep(cfg: &SweepConfig, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Vec<Run>> {
    let mut jobs = Vec::new();
    let mut fills = cfg.fills.clone();
    fills.extend(&cfg.held_out_fills);
    let mut angles = cfg.angles.clone();
    angles.extend(&cfg.held_out_angles);
    for &fill in &fills {
        for &angle in &angles {
            for &speed in &cfg.speeds {
                jobs.push((fill, angle, speed));
            }
        }
    }
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    jobs.par_iter()
        .enumerate()
        .map(|(i, &(fill, angle, speed))| {
            let scene_cfg = SceneConfig {
                fill,
                speed_deg_s: speed,
                seed: barkeep_pomdp::rng::mix64(cfg.scene.seed ^ i as u64),
                ..cfg.scene.clone()
            };
            let mut scene = Scene::new(scene_cfg)?;
            let counts = scene.pour(angle)?;
            let n = counts.total() as f64;
            let mut top_ups = Vec::new();
            let mut held = counts.in_source as f64;
            let mut at = angle;
            for &d in &cfg.top_ups_deg {
                at = (at + d).min(crate::scene::MAX_ANGLE_DEG);
                let after = scene.pour(at)?;
                let now = after.in_source as f64;
                top_ups.push(TopUp {
                    angle: at,
                    held_fraction: held / n,
                    poured_fraction: (held - now) / n,
                });
                held = now;
            }
            let run = Run {
                fill,
                angle,
                speed,
                poured_fraction: (n - counts.in_source as f64) / n,
                received_fraction: counts.in_receivers[0] as f64 / n,
                spilled_fraction: counts.spilled as f64 / n,
                top_ups,
                held_out: cfg.held_out_fills.contains(&fill)
                    || cfg.held_out_angles.contains(&angle),
            };
            progress(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                total,
            );
            Ok(run)
        })
        .collect()
}

/// Reads the runs of an earlier sweep (the `runs.json` that [`write_outputs`] writes).
pub fn load_runs(path: &Path) -> Result<Vec<Run>> {
    let text = barkeep_pomdp::io::read_capped(path, 256 << 20).map_err(SimError::from_pomdp)?;
    let runs: Vec<Run> = serde_json::from_str(&text).map_err(|e| SimError::Format {
        file: format!("{}:{}:{}", path.display(), e.line(), e.column()),
        message: format!("not a runs.json of `barkeep calibrate`: {e}"),
    })?;
    let bad = runs.iter().position(|r| {
        !(r.fill > 0.0
            && r.fill <= 1.0
            && r.angle.is_finite()
            && (0.0..=1.0).contains(&r.poured_fraction))
    });
    if let Some(i) = bad {
        return Err(SimError::Format {
            file: path.display().to_string(),
            message: format!("run {i}: expected a fill in (0, 1], a finite angle and a poured fraction in [0, 1]"),
        });
    }
    Ok(runs)
}

/// The first pours of the runs, in mL of water.
pub fn samples(cfg: &SceneConfig, runs: &[Run]) -> Vec<PourSample> {
    runs.iter()
        .map(|r| {
            let v = r.fill * cfg.source.volume();
            PourSample {
                volume_ml: v,
                angle_deg: r.angle,
                poured_ml: r.poured_fraction * v,
            }
        })
        .collect()
}

/// The top-up pours of the runs, in mL of water.
pub fn top_up_samples(cfg: &SceneConfig, runs: &[Run]) -> Vec<PourSample> {
    runs.iter()
        .flat_map(|r| {
            // the water of the run: its fill of the glass
            let water = r.fill * cfg.source.volume();
            r.top_ups.iter().map(move |t| PourSample {
                volume_ml: t.held_fraction * water,
                angle_deg: t.angle,
                poured_ml: t.poured_fraction * water,
            })
        })
        .collect()
}

/// Fits the models to the runs: the liquid geometry, both corrections (the better one becomes
/// the calibration's `overshoot`) and the paper's family per category.
pub fn fit(cfg: &SceneConfig, runs: &[Run]) -> Result<Calibration> {
    let (training, held): (Vec<Run>, Vec<Run>) = runs.iter().cloned().partition(|r| !r.held_out);
    let runs = &training[..];
    let mut data = samples(cfg, runs);
    let top_ups = top_up_samples(cfg, runs);
    data.extend(&top_ups);
    let mut held_data = samples(cfg, &held);
    held_data.extend(top_up_samples(cfg, &held));
    let glass = cfg.source;
    let families: Vec<FamilyFit> = [fit_overshoot(glass, &data)?, fit_stretch(glass, &data)?]
        .into_iter()
        .map(|(overshoot, goodness)| FamilyFit {
            overshoot,
            goodness,
        })
        .collect();
    // the planners get the family that explains the pours best
    let best = families
        .iter()
        .min_by(|a, b| a.goodness.rmse_ml.total_cmp(&b.goodness.rmse_ml))
        .copied()
        .expect("two families");
    let (overshoot, corrected) = (best.overshoot, best.goodness);
    let liquid = goodness(&data, |s| glass.poured(s.volume_ml, s.angle_deg));
    let model = PourModel { glass, overshoot };
    let on = |d: &[PourSample]| {
        (!d.is_empty()).then(|| goodness(d, |s| model.poured(s.volume_ml, s.angle_deg)))
    };
    let (held_out, top_up) = (on(&held_data), on(&top_ups));
    let mut paper = Vec::new();
    for (name, lo, hi) in [("f", 70.0, 100.0), ("g", 40.0, 70.0), ("h", 0.0, 40.0)] {
        let (xs, ys): (Vec<f64>, Vec<f64>) = runs
            .iter()
            .filter(|r| {
                let l = 100.0 * r.fill;
                l >= lo && (l < hi || hi == 100.0)
            })
            .map(|r| (r.angle, 100.0 * r.poured_fraction * r.fill))
            .unzip();
        if xs.len() < 3 {
            continue;
        }
        // start from a curve through the last point with a gentle growth
        let (x1, y1) = (xs[xs.len() - 1], ys[ys.len() - 1].max(1e-3));
        let b0: f64 = 1.08;
        let e = fit_exponential(&xs, &ys, y1 / b0.powf(x1), b0, 2000)?;
        let cat: Vec<PourSample> = data
            .iter()
            .copied()
            .filter(|s| {
                let l = 100.0 * s.volume_ml / glass.volume();
                l >= lo && (l < hi || hi == 100.0)
            })
            .collect();
        let g = goodness(&cat, |s| {
            (e.a * e.b.powf(s.angle_deg) / 100.0 * glass.volume()).min(s.volume_ml)
        });
        paper.push(CategoryFit {
            name: name.into(),
            levels: (lo, hi),
            a: e.a,
            b: e.b,
            goodness: g,
        });
    }
    Ok(Calibration {
        source: glass,
        overshoot,
        corrected,
        families,
        liquid,
        paper,
        particles: cfg.particles,
        speed_deg_s: cfg.speed_deg_s,
        samples: data,
        held_out,
        top_ups: top_up,
    })
}

/// The fits as a Markdown table.
pub fn table(c: &Calibration) -> String {
    let mut s =
        String::from("| model | parameters | RMSE (mL) | R² | pours |\n|---|---|---|---|---|\n");
    s.push_str(&format!(
        "| liquid geometry (quasi-static) | none | {:.2} | {:.4} | {} |\n",
        c.liquid.rmse_ml, c.liquid.r2, c.liquid.n
    ));
    let families = if c.families.is_empty() {
        vec![FamilyFit {
            overshoot: c.overshoot,
            goodness: c.corrected,
        }]
    } else {
        c.families.clone()
    };
    for f in &families {
        let o = f.overshoot;
        let used = if o == c.overshoot { " (used)" } else { "" };
        let (name, params) = match o.map {
            AngleMap::Shift => (
                "geometry + shifted onset",
                format!(
                    "onset shift {:.2}°, gain {:.3}, offset {:.2} mL",
                    o.onset_shift_deg, o.gain, o.offset_ml
                ),
            ),
            AngleMap::Stretch => (
                "geometry + stretched onset",
                format!(
                    "onset delay {:.2}° at half full, {:+.2}° per unit of fill, gain {:.3}",
                    o.onset_shift_deg, o.shift_per_fill_deg, o.gain
                ),
            ),
        };
        s.push_str(&format!(
            "| {name}{used} | {params} | {:.2} | {:.4} | {} |\n",
            f.goodness.rmse_ml, f.goodness.r2, f.goodness.n
        ));
    }
    for (what, g) in [
        ("the model used, on top-up pours (in the fit)", &c.top_ups),
        (
            "the model used, on held-out pours (not in the fit)",
            &c.held_out,
        ),
    ] {
        if let Some(g) = g {
            s.push_str(&format!(
                "| {what} | as above | {:.2} | {:.4} | {} |\n",
                g.rmse_ml, g.r2, g.n
            ));
        }
    }
    for p in &c.paper {
        s.push_str(&format!(
            "| paper's a·b^x, {} ({}–{} %) | a = {:.4e}, b = {:.5} | {:.2} | {:.4} | {} |\n",
            p.name,
            p.levels.0,
            p.levels.1,
            p.a,
            p.b,
            p.goodness.rmse_ml,
            p.goodness.r2,
            p.goodness.n
        ));
    }
    s
}

/// Writes `calibration.json`, `calibration.md` and `calibration.png` to `dir`; returns them.
pub fn write_outputs(dir: &Path, c: &Calibration, runs: &[Run]) -> Result<Vec<PathBuf>> {
    barkeep_pomdp::io::ensure_output_dir(dir).map_err(SimError::from_pomdp)?;
    let io = |path: &Path, bytes: &[u8]| {
        barkeep_pomdp::io::write_atomic(path, bytes).map_err(SimError::from_pomdp)
    };
    let json = dir.join("calibration.json");
    io(
        &json,
        serde_json::to_string_pretty(c)
            .expect("a calibration serialises")
            .as_bytes(),
    )?;
    let runs_file = dir.join("runs.json");
    io(
        &runs_file,
        serde_json::to_string_pretty(runs)
            .expect("runs serialise")
            .as_bytes(),
    )?;
    let md = dir.join("calibration.md");
    io(&md, table(c).as_bytes())?;
    let png = dir.join("calibration.png");
    barkeep_pour::figures::draw_atomic(&png, &|p| {
        plot(p, c, runs).map_err(|e| barkeep_pour::PourError::Plot {
            file: p.display().to_string(),
            message: e.to_string(),
        })
    })?;
    Ok(vec![json, runs_file, md, png])
}

/// The plot: the first pours' poured fraction against angle, one colour per fill; dots the scene
/// (hollow when held out of the fit), dashed the liquid geometry, solid the corrected geometry.
fn plot(path: &Path, c: &Calibration, runs: &[Run]) -> Result<()> {
    barkeep_pour::figures::ensure_font();
    let err = |e: &dyn std::fmt::Display| SimError::Plot {
        file: path.display().to_string(),
        message: e.to_string(),
    };
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("first pours — dots: particle scene (hollow: held out of the fit), dashed: liquid geometry, solid: corrected geometry", ("sans-serif", 17))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..90.0, 0.0..1.0)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("tilt angle (degrees)")
        .y_desc("fraction of the water poured")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    let mut fills: Vec<f64> = runs.iter().map(|r| r.fill).collect();
    fills.sort_by(f64::total_cmp);
    fills.dedup();
    let corrected: PourModel = c.model();
    for (i, &fill) in fills.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let v = fill * c.source.volume();
        chart
            .draw_series(runs.iter().filter(|r| r.fill == fill).map(|r| {
                let style = if r.held_out {
                    colour.stroke_width(2)
                } else {
                    colour.filled()
                };
                Circle::new((r.angle, r.poured_fraction), 4, style)
            }))
            .map_err(|e| err(&e))?
            .label(format!("fill {:.0} %", 100.0 * fill))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
        let xs: Vec<f64> = (0..=180).map(|k| k as f64 * 0.5).collect();
        chart
            .draw_series(DashedLineSeries::new(
                xs.iter().map(|&x| (x, c.source.poured(v, x) / v)),
                6,
                4,
                colour.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(
                xs.iter().map(|&x| (x, corrected.poured(v, x) / v)),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pour::geometry::Overshoot;

    /// Runs generated from a known corrected geometry, not from the scene: every fill at the
    /// angles `from..=90` in steps of 5°.
    fn synthetic_runs(model: &PourModel, fills: &[f64], from: usize) -> Vec<Run> {
        let mut runs = Vec::new();
        for &f in fills {
            for a in (from..=90).step_by(5) {
                let v = f * model.glass.volume();
                runs.push(Run {
                    fill: f,
                    angle: a as f64,
                    speed: 30.0,
                    poured_fraction: model.poured(v, a as f64) / v,
                    received_fraction: 0.0,
                    spilled_fraction: 0.0,
                    top_ups: Vec::new(),
                    held_out: false,
                });
            }
        }
        runs
    }

    #[test]
    fn the_calibration_recovers_a_known_synthetic_law() {
        let cfg = SceneConfig::default();
        let truth = PourModel {
            glass: cfg.source,
            overshoot: Overshoot::shift(9.0, 0.8, 1.5),
        };
        let runs = synthetic_runs(&truth, &[0.3, 0.5, 0.7, 0.9], 30);
        let c = fit(&cfg, &runs).unwrap();
        let o = c.overshoot;
        assert!(
            (o.onset_shift_deg - 9.0).abs() < 0.1 && (o.gain - 0.8).abs() < 0.01,
            "{o:?}"
        );
        assert!(
            c.corrected.r2 > 0.999 && c.corrected.r2 > c.liquid.r2,
            "{c:?}"
        );
        assert_eq!(c.paper.len(), 3);
        let dir = std::env::temp_dir().join(format!("barkeep-cal-{}", std::process::id()));
        let files = write_outputs(&dir, &c, &runs).unwrap();
        let back = Calibration::load(&files[0]).unwrap();
        assert_eq!(back.overshoot, c.overshoot);
        // the runs file reads back for a refit (to the last bit or so: JSON is decimal)
        let back = load_runs(&files[1]).unwrap();
        assert_eq!(back.len(), runs.len());
        for (a, b) in back.iter().zip(&runs) {
            assert_eq!((a.fill, a.angle), (b.fill, b.angle));
            assert!((a.poured_fraction - b.poured_fraction).abs() < 1e-12);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_stretched_law_is_found_and_chosen() {
        let cfg = SceneConfig::default();
        let truth = Overshoot::stretch(15.0, 30.0, 0.9);
        let model = PourModel {
            glass: cfg.source,
            overshoot: truth,
        };
        let runs = synthetic_runs(&model, &[0.3, 0.5, 0.7, 0.9, 1.0], 20);
        let c = fit(&cfg, &runs).unwrap();
        let o = c.overshoot;
        assert_eq!(o.map, AngleMap::Stretch, "{c:?}");
        assert!(
            (o.onset_shift_deg - 15.0).abs() < 0.2
                && (o.shift_per_fill_deg - 30.0).abs() < 0.5
                && (o.gain - 0.9).abs() < 0.005,
            "{o:?}"
        );
        assert_eq!(c.families.len(), 2);
        assert!(c.corrected.r2 > 0.9999, "{:?}", c.corrected);
        assert!(table(&c).contains("stretched onset (used)"));
    }

    #[test]
    fn held_out_runs_stay_out_of_the_fit_and_top_ups_go_in() {
        let cfg = SceneConfig::default();
        let truth = PourModel {
            glass: cfg.source,
            overshoot: Overshoot::shift(4.0, 1.1, 2.0),
        };
        let mut runs = synthetic_runs(&truth, &[0.3, 0.5, 0.7, 0.9], 30);
        let water = |r: &Run| r.fill * cfg.source.volume();
        for r in &mut runs {
            let v = water(r);
            let held = v * (1.0 - r.poured_fraction);
            let at = (r.angle + 10.0).min(90.0);
            r.top_ups.push(TopUp {
                angle: at,
                held_fraction: held / v,
                poured_fraction: truth.poured(held, at) / v,
            });
            r.held_out = r.fill == 0.5;
        }
        // a held-out run that no law explains: if it were fitted, the fit would be off
        runs.push(Run {
            fill: 0.6,
            angle: 60.0,
            speed: 30.0,
            poured_fraction: 1.0,
            received_fraction: 0.0,
            spilled_fraction: 0.0,
            top_ups: Vec::new(),
            held_out: true,
        });
        let c = fit(&cfg, &runs).unwrap();
        let fitted = runs.iter().filter(|r| !r.held_out).count();
        assert_eq!(
            c.samples.len(),
            2 * fitted,
            "first pours and top-ups of the fitted runs"
        );
        assert!(c.corrected.rmse_ml < 0.5, "{:?}", c.corrected);
        let top = c.top_ups.unwrap();
        assert_eq!(top.n, fitted);
        let held = c.held_out.unwrap();
        assert_eq!(
            held.n,
            2 * 13 + 1,
            "13 angles at the held-out fill, and the odd run"
        );
        assert!(held.rmse_ml > 5.0, "the odd held-out run shows: {held:?}");
        assert!(table(&c).contains("held-out"));
    }

    #[test]
    fn a_bad_runs_file_is_located() {
        let dir = std::env::temp_dir().join(format!("barkeep-runs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("runs.json");
        std::fs::write(&f, "[\n  {\"fill\": 0.5, \"angle\": \"steep\"}\n]").unwrap();
        let e = load_runs(&f).unwrap_err().to_string();
        assert!(e.contains("runs.json:2:"), "{e}");
        std::fs::write(&f, r#"[{"fill": 1.5, "angle": 70, "speed": 30, "poured_fraction": 0.2, "received_fraction": 0.2, "spilled_fraction": 0}]"#).unwrap();
        let e = load_runs(&f).unwrap_err().to_string();
        assert!(e.contains("run 0"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
