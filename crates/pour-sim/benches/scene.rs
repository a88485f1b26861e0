//! Particle-scene speed: wall seconds per simulated second for N balls, one thread.
//!
//! `cargo bench -p barkeep-pour-sim --bench scene` (set `BARKEEP_BENCH_PARTICLES=500,1000,2000`
//! to choose the sizes). Each size: settling, then a pour to 75° at 30 °/s (tilt, hold 1.5 s,
//! return, 0.8 s settle), median of 3 seeds. With `--features profile` it also prints where the
//! pours' time went, from rapier's own stage timers, summed over the three seeds.

use std::time::Instant;

use barkeep_pour_sim::scene::{Scene, SceneConfig};

fn main() {
    let sizes: Vec<usize> = std::env::var("BARKEEP_BENCH_PARTICLES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![500, 1000, 2000, 3000]);
    println!(
        "{:>9} {:>16} {:>16} {:>10}",
        "particles", "settle wall/sim", "pour wall/sim", "poured %"
    );
    for n in sizes {
        let (mut settle, mut pour, mut poured) = (Vec::new(), Vec::new(), Vec::new());
        #[cfg(feature = "profile")]
        let mut stages = Vec::new();
        for seed in 1..=3 {
            let t = Instant::now();
            let mut scene = Scene::new(SceneConfig {
                particles: n,
                seed,
                ..Default::default()
            })
            .expect("scene");
            settle.push(t.elapsed().as_secs_f64() / scene.time());
            #[cfg(feature = "profile")]
            scene.reset_stage_times();
            let (t, t0) = (Instant::now(), scene.time());
            let c = scene.pour(75.0).expect("pour");
            pour.push(t.elapsed().as_secs_f64() / (scene.time() - t0));
            poured.push(100.0 * (n - c.in_source) as f64 / n as f64);
            #[cfg(feature = "profile")]
            stages.push((scene.stage_times(), scene.time() - t0));
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "{n:>9} {:>16.2} {:>16.2} {:>10.1}",
            median(settle),
            median(pour),
            median(poured)
        );
        #[cfg(feature = "profile")]
        print_stages(&stages);
    }
}

/// The pours' stage times, in wall seconds per simulated second and as shares of the step.
#[cfg(feature = "profile")]
fn print_stages(runs: &[(barkeep_pour_sim::scene::StageTimes, f64)]) {
    let sim: f64 = runs.iter().map(|r| r.1).sum();
    let sum = |f: fn(&barkeep_pour_sim::scene::StageTimes) -> f64| {
        runs.iter().map(|(s, _)| f(s)).sum::<f64>()
    };
    let step = sum(|s| s.step);
    for (name, t) in [
        ("step", step),
        ("collision detection", sum(|s| s.collision)),
        ("  broad phase", sum(|s| s.broad_phase)),
        ("  narrow phase", sum(|s| s.narrow_phase)),
        ("solver", sum(|s| s.solver)),
        ("constraints collection", sum(|s| s.constraints_collection)),
        ("islands", sum(|s| s.islands)),
    ] {
        println!(
            "{:>32} {:>7.3} wall-s/sim-s {:>5.1} %",
            name,
            t / sim,
            100.0 * t / step
        );
    }
    let steps: u64 = runs.iter().map(|(s, _)| s.steps).sum();
    println!(
        "{:>32} {:>7.0}",
        "solver contacts per step",
        sum(|s| s.contacts) / steps as f64
    );
}
