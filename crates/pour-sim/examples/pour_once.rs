//! One pour in the particle scene: a glass 60 % full tilted to 70°, with the counts afterwards.
//!
//! `cargo run --release -p barkeep-pour-sim --example pour_once -- [ANGLE] [PARTICLES] [DT] [SOLVER_ITERATIONS]`

use std::time::Instant;

use barkeep_pour_sim::scene::{Scene, SceneConfig};

fn main() -> barkeep_pour_sim::Result<()> {
    let mut args = std::env::args().skip(1);
    let angle: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(70.0);
    let particles: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let t = Instant::now();
    let d = SceneConfig::default();
    let dt: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(d.dt);
    let solver_iterations: usize = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(d.solver_iterations);
    let mut scene = Scene::new(SceneConfig {
        particles,
        dt,
        solver_iterations,
        ..Default::default()
    })?;
    let settled = (t.elapsed().as_secs_f64(), scene.time());
    println!(
        "{particles} balls of mean radius {:.2} mm settled at packing {:.3} ({:.1} wall-s for {:.1} sim-s)",
        10.0 * scene.config().mean_radius_cm(),
        scene.settled_packing(),
        settled.0,
        settled.1
    );
    let t = Instant::now();
    let t0 = scene.time();
    let counts = scene.pour(angle)?;
    let (wall, sim) = (t.elapsed().as_secs_f64(), scene.time() - t0);
    println!(
        "pour to {angle}°: {:?}; {:.1} mL per ball; {:.2} wall-s per simulated s",
        counts,
        scene.ml_per_ball(),
        wall / sim
    );
    Ok(())
}
