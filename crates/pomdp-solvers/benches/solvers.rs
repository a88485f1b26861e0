//! Bounds over time of every solver on the shared benchmark models, for a fixed CPU budget:
//! `cargo bench -p barkeep-pomdp-solvers --bench solvers`.
//!
//! Environment: `BARKEEP_BENCH_SECONDS` (CPU seconds per run, default 15, reading and bound
//! initialisation included), `BARKEEP_BENCH_MODELS` (comma-separated file stems to run),
//! `BARKEEP_BENCHMARKS` (the model folder, default `../shared/benchmarks`), `BARKEEP_BENCH_OUT`
//! (where the PNG plots go, default `target/bench-solvers`). Prints a table; writes one plot per model.

use std::path::PathBuf;
use std::time::Instant;

use barkeep_pomdp::format::read_pomdp_file;
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::executor::{run, Observer, Progress, StopConditions};
use barkeep_pomdp_solvers::pbvi::{Pbvi, PbviConfig};
use barkeep_pomdp_solvers::perseus::{Perseus, PerseusConfig};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;
use plotters::prelude::*;

struct Trace {
    offset: f64,
    points: Vec<(f64, f64, f64)>,
    next: f64,
}

impl Observer for Trace {
    fn observe(
        &mut self,
        p: &Progress,
        _: &dyn Solver,
        last: bool,
    ) -> barkeep_pomdp_solvers::Result<()> {
        let t = p.cpu_s + self.offset;
        if last || t >= self.next {
            self.points.push((t, p.stats.lower, p.stats.upper));
            self.next = t + 0.1;
        }
        Ok(())
    }
}

fn make<'m>(name: &str, m: &'m TabularPomdp) -> Box<dyn Solver + 'm> {
    match name {
        "sarsop" => Box::new(Sarsop::new(m, SarsopConfig::default()).expect("sarsop")),
        "perseus" => Box::new(Perseus::new(m, PerseusConfig::default()).expect("perseus")),
        _ => Box::new(Pbvi::new(m, PbviConfig::default()).expect("pbvi")),
    }
}

fn at(points: &[(f64, f64, f64)], t: f64) -> Option<(f64, f64)> {
    points.iter().rev().find(|p| p.0 <= t).map(|p| (p.1, p.2))
}

fn main() {
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    if !dir.is_dir() {
        println!("SKIPPED: {} is absent", dir.display());
        return;
    }
    let budget: f64 = std::env::var("BARKEEP_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15.0);
    let only: Option<Vec<String>> = std::env::var("BARKEEP_BENCH_MODELS")
        .ok()
        .map(|s| s.split(',').map(str::to_string).collect());
    let out = std::env::var_os("BARKEEP_BENCH_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench-solvers")
        });
    std::fs::create_dir_all(&out).expect("output folder");
    let _ = plotters::style::register_font(
        "sans-serif",
        plotters::style::FontStyle::Normal,
        dejavu::sans::regular(),
    );
    let models = [
        "Tiger",
        "Hallway2",
        "TagAvoid",
        "RockSample_5_7",
        "RockSample_7_8",
    ];
    let checkpoints = [1.0, 2.0, 5.0, 10.0, budget];
    println!("budget {budget} CPU s per run (reading and initialisation included), one thread");
    println!(
        "{:<16} {:<8} {:>6} {:>12} {:>12} {:>10} {:>7} {:>9} {:>8}",
        "model", "solver", "time", "lower", "upper", "gap", "alphas", "backups", "init s"
    );
    for model in models {
        if only.as_ref().is_some_and(|o| !o.iter().any(|x| x == model)) {
            continue;
        }
        let mut traces = Vec::new();
        for solver_name in ["sarsop", "perseus", "pbvi"] {
            let t0 = cpu_time::ProcessTime::now();
            let _wall = Instant::now();
            let m = read_pomdp_file(dir.join(format!("{model}.pomdp"))).expect("model");
            let mut solver = make(solver_name, &m);
            let init = t0.elapsed().as_secs_f64();
            let mut trace = Trace {
                offset: init,
                points: vec![(init, solver.stats().lower, solver.stats().upper)],
                next: 0.0,
            };
            let stop = StopConditions {
                precision: 1e-3,
                timeout_cpu_s: Some((budget - init).max(0.01)),
                ..Default::default()
            };
            let o = run(solver.as_mut(), &stop, &mut [&mut trace]).expect("run");
            for &c in &checkpoints {
                if let Some((l, u)) = at(&trace.points, c) {
                    println!(
                        "{:<16} {:<8} {:>6.1} {:>12.4} {:>12.4} {:>10.4} {:>7} {:>9} {:>8.2}",
                        model,
                        solver_name,
                        c,
                        l,
                        u,
                        u - l,
                        o.progress.stats.alphas,
                        o.progress.stats.backups,
                        init
                    );
                }
            }
            traces.push((solver_name, trace.points));
        }
        let path = out.join(format!("{model}.png"));
        let root = BitMapBackend::new(&path, (900, 560)).into_drawing_area();
        root.fill(&WHITE).expect("plot");
        let all: Vec<f64> = traces
            .iter()
            .flat_map(|(_, p)| p.iter().flat_map(|x| [x.1, x.2]))
            .filter(|v| v.is_finite())
            .collect();
        // show the interesting band: from the best lower bound's start to the best upper bound's start
        let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = (hi - lo).max(1e-6) * 0.05;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{model}: bounds at the initial belief over CPU time"),
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..budget, (lo - pad)..(hi + pad))
            .expect("plot");
        chart
            .configure_mesh()
            .x_desc("CPU seconds")
            .y_desc("value")
            .label_style(("sans-serif", 14))
            .draw()
            .expect("plot");
        let colours = [
            RGBColor(214, 39, 40),
            RGBColor(31, 119, 180),
            RGBColor(44, 160, 44),
        ];
        for ((name, pts), c) in traces.iter().zip(colours) {
            let name = name.to_string();
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    c.stroke_width(2),
                ))
                .expect("plot")
                .label(format!("{name} lower"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            chart
                .draw_series(DashedLineSeries::new(
                    pts.iter().map(|p| (p.0, p.2)),
                    6,
                    4,
                    c.stroke_width(2),
                ))
                .expect("plot")
                .label(format!("{name} upper"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(1))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(("sans-serif", 13))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .expect("plot");
        root.present().expect("plot");
        println!("plot: {}", path.display());
    }
}
