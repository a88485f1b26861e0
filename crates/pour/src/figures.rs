//! The figures, drawn with plotters into PNG files in software (no system fonts needed: DejaVu
//! Sans is embedded).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::{PourError, Result};
use crate::paper::pouring::PouringFunction;

static FONT: Once = Once::new();

/// Registers the embedded font under the family name plotters uses by default (once).
pub fn ensure_font() {
    FONT.call_once(|| {
        // the bytes are valid TrueType fonts shipped by the `dejavu` crate
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn plot_err(file: &Path, e: impl std::fmt::Display) -> PourError {
    PourError::Plot {
        file: file.display().to_string(),
        message: e.to_string(),
    }
}

const COLOURS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

/// Figure 1: the three pouring functions over 0–90°, poured percentage clipped at 100 %.
pub fn figure1(path: &Path, functions: &[PouringFunction]) -> Result<()> {
    ensure_font();
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Fig. 1: pouring functions of Definition 1",
            ("sans-serif", 26),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..90.0, 0.0..100.0)
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("tilt angle x (degrees)")
        .y_desc("water poured (% of the glass)")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    for (i, f) in functions.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        let pts = (0..=900)
            .map(|k| k as f64 / 10.0)
            .map(|x| (x, f.poured(x)))
            .take_while(|&(_, y)| y <= 100.0);
        let range = if f.level_max >= 100.0 {
            format!("[{}, {}]", f.level_min, f.level_max)
        } else {
            format!("[{}, {})", f.level_min, f.level_max)
        };
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(3)))
            .map_err(|e| plot_err(path, e))?
            .label(format!(
                "{}(x) = {:.5e} · {}^x, level in {range} %",
                f.name, f.a, f.b
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 16).map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))
}

/// One panel of Figure 2.
pub struct Panel<'a> {
    /// Title of the panel.
    pub title: String,
    /// The model curve.
    pub model: PouringFunction,
    /// The fitted `(a, b)`.
    pub fit: (f64, f64),
    /// The data: (estimated second angle, first pour).
    pub data: &'a [(f64, f64)],
}

/// Figure 2: for each level, the data (second angle, amount) with the fitted curve and the
/// model curve, in side-by-side panels.
pub fn figure2(path: &Path, panels: &[Panel<'_>]) -> Result<()> {
    ensure_font();
    let root = BitMapBackend::new(path, (1500, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (title, body) = root.split_vertically(40);
    title
        .draw_text(
            "Fig. 2: estimated second angles against each curve",
            &("sans-serif", 24).into_text_style(&title),
            (450, 8),
        )
        .map_err(|e| plot_err(path, e))?;
    let areas = body.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let x_lo = p
            .data
            .iter()
            .map(|d| d.0)
            .fold(f64::INFINITY, f64::min)
            .floor()
            - 1.0;
        let x_hi = p
            .data
            .iter()
            .map(|d| d.0)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            + 1.0;
        let y_hi = p.data.iter().map(|d| d.1).fold(0.0, f64::max) * 1.1 + 0.5;
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x_lo.max(0.0)..x_hi.min(90.0), 0.0..y_hi)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("second tilt angle (degrees)")
            .y_desc("water poured (%)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        let xs: Vec<f64> = (0..=400)
            .map(|k| x_lo.max(0.0) + (x_hi.min(90.0) - x_lo.max(0.0)) * k as f64 / 400.0)
            .collect();
        let model = p.model;
        chart
            .draw_series(LineSeries::new(
                xs.iter()
                    .map(|&x| (x, model.poured(x)))
                    .take_while(|p| p.1 <= y_hi),
                COLOURS[0].stroke_width(4),
            ))
            .map_err(|e| plot_err(path, e))?
            .label(format!("model {}(x)", model.name))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], COLOURS[0].stroke_width(4))
            });
        let (a, b) = p.fit;
        chart
            .draw_series(DashedLineSeries::new(
                xs.iter()
                    .map(|&x| (x, a * b.powf(x)))
                    .take_while(|p| p.1 <= y_hi),
                10,
                6,
                COLOURS[1].stroke_width(2),
            ))
            .map_err(|e| plot_err(path, e))?
            .label(format!("fit {a:.5e} · {b:.5}^x"))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], COLOURS[1].stroke_width(2))
            });
        chart
            .draw_series(
                p.data
                    .iter()
                    .map(|&(x, y)| Circle::new((x, y), 3, BLACK.filled())),
            )
            .map_err(|e| plot_err(path, e))?
            .label("estimated second pours")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
        legend(&mut chart, SeriesLabelPosition::UpperLeft, 14).map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// The dynamic simulation: `|second − first| / first` against the first angle, one panel per
/// reading of which function the second pour follows, one series per fill; the failure cases
/// (the second pour below the chosen angle) as crosses on the current-level panel.
pub fn dynamic_errors(path: &Path, r: &crate::paper::dynamic::DynamicResult) -> Result<()> {
    use crate::paper::experiment::SecondPourCategory;
    ensure_font();
    let root = BitMapBackend::new(path, (1300, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(
        "The paper's dynamic simulation in the particle scene: |second − first| / first",
        &("sans-serif", 22).into_text_style(&head),
        (180, 8),
    )
    .map_err(|e| plot_err(path, e))?;
    let (x_lo, x_hi) = r.trials.iter().fold((90.0f64, 0.0f64), |(l, h), t| {
        (l.min(t.first_angle), h.max(t.first_angle))
    });
    // a log axis: the errors span 0.1 % to thousands; a smaller error is drawn at 0.1 %
    let floor = 0.1;
    let y_hi = r
        .trials
        .iter()
        .filter_map(|t| t.error_pct)
        .chain(r.failures.iter().filter_map(|f| f.error_pct))
        .fold(100.0, f64::max)
        * 2.0;
    let areas = body.split_evenly((1, 2));
    for (area, (reading, title)) in areas.iter().zip([
        (
            SecondPourCategory::InitialLevel,
            "second pour by the initial level's function (the paper's premise)",
        ),
        (
            SecondPourCategory::CurrentLevel,
            "second pour by the current level's function",
        ),
    ]) {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d((x_lo - 2.0)..(x_hi + 2.0), (floor..y_hi).log_scale())
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("first tilt angle (degrees)")
            .y_desc("error of the second pour (%, log)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (i, fit) in r.fits.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let pts: Vec<(f64, f64)> = r
                .trials
                .iter()
                .filter(|t| t.reading == reading && t.fill_pct == fit.fill_pct)
                .filter_map(|t| t.error_pct.map(|e| (t.first_angle, e.max(floor))))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label(format!("fill {} %", fit.fill_pct))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(|e| plot_err(path, e))?;
        }
        if reading == SecondPourCategory::CurrentLevel && !r.failures.is_empty() {
            chart
                .draw_series(r.failures.iter().filter_map(|f| {
                    f.error_pct.map(|e| {
                        Cross::new((f.first_angle, e.max(floor)), 7, BLACK.stroke_width(2))
                    })
                }))
                .map_err(|e| plot_err(path, e))?
                .label(format!(
                    "{}° below the chosen angle",
                    r.config.failure_offset_deg
                ))
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 14).map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// One panel of the distribution figure: per-seed values, and the paper's figure to mark.
pub struct Histogram<'a> {
    /// Title of the panel.
    pub title: String,
    /// The x axis.
    pub x_desc: String,
    /// One value per seed.
    pub values: &'a [f64],
    /// The paper's value (drawn as a vertical line).
    pub paper: f64,
}

/// The reproduction's distribution over seeds: one histogram per panel (20 bins over the
/// range of the values and the paper's figure), the paper's value as a red line.
pub fn histograms(path: &Path, title: &str, panels: &[Histogram<'_>]) -> Result<()> {
    ensure_font();
    let root = BitMapBackend::new(path, (1200, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(title, &("sans-serif", 24).into_text_style(&head), (300, 8))
        .map_err(|e| plot_err(path, e))?;
    let areas = body.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let finite: Vec<f64> = p.values.iter().copied().filter(|x| x.is_finite()).collect();
        let lo = finite.iter().copied().fold(p.paper, f64::min);
        let hi = finite.iter().copied().fold(p.paper, f64::max);
        let pad = ((hi - lo) * 0.05).max(1e-6);
        let (lo, hi) = (lo - pad, hi + pad);
        let bins = 20usize;
        let width = (hi - lo) / bins as f64;
        let mut counts = vec![0usize; bins];
        for &x in &finite {
            let i = (((x - lo) / width).floor() as usize).min(bins - 1);
            counts[i] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.15;
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc(p.x_desc.as_str())
            .y_desc("seeds")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                let x0 = lo + i as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], COLOURS[0].filled())
            }))
            .map_err(|e| plot_err(path, e))?
            .label(format!("ours, {} seeds", finite.len()))
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], COLOURS[0].filled()));
        let paper = p.paper;
        chart
            .draw_series(LineSeries::new(
                [(paper, 0.0), (paper, top)],
                COLOURS[1].stroke_width(3),
            ))
            .map_err(|e| plot_err(path, e))?
            .label(format!("the paper: {paper}"))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], COLOURS[1].stroke_width(3))
            });
        legend(&mut chart, SeriesLabelPosition::UpperLeft, 14).map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// Error against pours: for each task, every planner's rows at the sensor noise of 2 mm (one
/// point per K, K written beside it), the mean error (with its 95 % CI) against the mean pours
/// per receiver — a planner can buy accuracy with pours, and the lower left is better.
pub fn pour_pareto(path: &Path, rows: &[crate::latent::eval::Summary]) -> Result<()> {
    use crate::latent::agents::PlannerKind;
    use crate::latent::TaskKind;
    ensure_font();
    let root = BitMapBackend::new(path, (1500, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let noise = plotted_noise(rows);
    let per_receiver = |r: &crate::latent::eval::Summary| {
        let scored = if r.task == TaskKind::MatchFirst {
            r.glasses - 1
        } else {
            r.glasses
        };
        r.mean_pours / scored.max(1) as f64
    };
    let max_x = rows.iter().map(per_receiver).fold(1.0f64, f64::max).ceil() + 0.5;
    let areas = root.split_evenly((1, 3));
    for (i, task) in [
        TaskKind::MatchFirst,
        TaskKind::EqualSplit,
        TaskKind::FixedServing,
    ]
    .into_iter()
    .enumerate()
    {
        let mut chart = ChartBuilder::on(&areas[i])
            .caption(
                format!("{} — error against pours, σ = {noise}", task.name()),
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0f64..max_x, (0.05f64..2000.0f64).log_scale())
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("pours per receiver")
            .y_desc("mean error (% of target)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (c, kind) in PlannerKind::ALL.iter().enumerate() {
            let mine: Vec<&crate::latent::eval::Summary> = rows
                .iter()
                .filter(|r| r.task == task && r.planner == *kind && r.noise == noise)
                .collect();
            if mine.is_empty() {
                continue;
            }
            let colour = PLANNER_COLOURS[c];
            chart
                .draw_series(mine.iter().map(|r| {
                    Circle::new(
                        (per_receiver(r), r.mean_error_pct.max(0.05)),
                        4,
                        colour.filled(),
                    )
                }))
                .map_err(|e| plot_err(path, e))?
                .label(kind.name())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
            chart
                .draw_series(mine.iter().map(|r| mean_ci_bar(per_receiver(r), r, colour)))
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(mine.iter().map(|r| {
                    Text::new(
                        format!("{}", r.glasses),
                        (per_receiver(r) + 0.04, r.mean_error_pct.max(0.05) * 1.12),
                        ("sans-serif", 11).into_font().color(&colour),
                    )
                }))
                .map_err(|e| plot_err(path, e))?;
        }
        if i == 0 {
            legend(&mut chart, SeriesLabelPosition::UpperRight, 12)
                .map_err(|e| plot_err(path, e))?;
        }
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// Draws a figure (PNG or GIF) with `draw` to a temporary name beside `path`, then renames it:
/// no half-drawn file is ever left at `path`.
pub fn draw_atomic(path: &Path, draw: &dyn Fn(&Path) -> Result<()>) -> Result<()> {
    // a directory is refused; a device, a FIFO or stdout gets the drawn bytes copied in
    barkeep_pomdp::io::write_by_path(path, draw)
}

/// One colour per planner, in [`PlannerKind::ALL`]'s order (the length is checked by the type).
const PLANNER_COLOURS: [RGBColor; crate::latent::agents::PlannerKind::ALL.len()] = [
    RGBColor(0, 0, 0),
    RGBColor(127, 127, 127),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(227, 119, 194),
    RGBColor(0, 0, 128),
];

/// The sensor noise the pouring plots show: 2 mm when the rows have it, else the first row's.
fn plotted_noise(rows: &[crate::latent::eval::Summary]) -> f64 {
    if rows.iter().any(|r| r.noise == 2.0) {
        2.0
    } else {
        rows.first().map_or(2.0, |r| r.noise)
    }
}

/// A row's mean error with its 95 % CI as an error bar at `x` (log axes: floored at 0.05).
fn mean_ci_bar(
    x: f64,
    r: &crate::latent::eval::Summary,
    colour: RGBColor,
) -> ErrorBar<f64, f64, plotters::element::ErrorBarOrientV<f64, f64>> {
    ErrorBar::new_vertical(
        x,
        r.ci95[0].max(0.05),
        r.mean_error_pct.max(0.05),
        r.ci95[1].max(0.05),
        colour.stroke_width(1),
        6,
    )
}

/// The planners' legend at `position`.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font: u32,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", font))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
}

/// The pouring evaluation: for each task (columns) the mean error with its 95 % confidence
/// interval (top row) and the worst error (bottom row) against K, one line per planner, at the
/// sensor noise of 2 mm (or the only noise present); log scale.
pub fn pour_errors(path: &Path, rows: &[crate::latent::eval::Summary]) -> Result<()> {
    use crate::latent::agents::PlannerKind;
    use crate::latent::TaskKind;
    ensure_font();
    let root = BitMapBackend::new(path, (1500, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let noise = plotted_noise(rows);
    let areas = root.split_evenly((2, 3));
    let tasks = [
        TaskKind::MatchFirst,
        TaskKind::EqualSplit,
        TaskKind::FixedServing,
    ];
    for (i, area) in areas.iter().enumerate() {
        let (worst, task) = (i >= 3, tasks[i % 3]);
        let metric = |r: &crate::latent::eval::Summary| {
            if worst {
                r.worst_error_pct
            } else {
                r.mean_error_pct
            }
        };
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{} — {} error, σ = {noise}",
                    task.name(),
                    if worst { "worst" } else { "mean" }
                ),
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(1.8f64..6.2f64, (0.05f64..2000.0f64).log_scale())
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("receivers K")
            .y_desc("error (% of target)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (c, kind) in PlannerKind::ALL.iter().enumerate() {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.task == task && r.planner == *kind && r.noise == noise)
                .map(|r| (r.glasses as f64, metric(r).max(0.05)))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let colour = PLANNER_COLOURS[c];
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label(kind.name())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(|e| plot_err(path, e))?;
            if !worst {
                let bars = rows
                    .iter()
                    .filter(|r| r.task == task && r.planner == *kind && r.noise == noise)
                    .map(|r| mean_ci_bar(r.glasses as f64, r, colour));
                chart.draw_series(bars).map_err(|e| plot_err(path, e))?;
            }
        }
        if i == 0 {
            legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)
                .map_err(|e| plot_err(path, e))?;
        }
    }
    root.present().map_err(|e| plot_err(path, e))
}
