//! What the arm costs: wall seconds per simulated second of a pour and a transfer, for the free
//! glass, the arm that tracks perfectly, and the arm with its limits and a 10 Hz servo; and the
//! arm's own time per physics step (IK, servo, forward kinematics) without the scene.
//!
//! `cargo bench -p barkeep-pour-sim --bench robot` (`BARKEEP_BENCH_PARTICLES=500,1000` to choose
//! the sizes). Each size and set-up: settling, a pour to 75°, a transfer to the second receiver
//! and a pour to 85°, median of 3 seeds, one thread.

use std::time::Instant;

use barkeep_pour_sim::robot::{glass_pose, Robot, RobotConfig};
use barkeep_pour_sim::scene::{Scene, SceneConfig};

fn main() {
    let sizes: Vec<usize> = std::env::var("BARKEEP_BENCH_PARTICLES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![500, 1000]);
    println!(
        "{:>9} {:>22} {:>14} {:>12} {:>16}",
        "particles", "set-up", "wall/sim", "sim s", "vs free glass"
    );
    for n in sizes {
        let mut free = f64::NAN;
        for (name, robot) in [
            ("free glass", None),
            ("arm, perfect tracking", Some(RobotConfig::perfect())),
            ("arm, limits, 10 Hz", Some(RobotConfig::default())),
        ] {
            let mut rates = Vec::new();
            let mut sim = 0.0;
            for seed in 1..=3 {
                let config = SceneConfig {
                    particles: n,
                    receivers: 2,
                    seed,
                    ..Default::default()
                };
                let mut scene = match &robot {
                    Some(r) => Scene::with_robot(config, r.clone()),
                    None => Scene::new(config),
                }
                .expect("scene");
                let (t, t0) = (Instant::now(), scene.time());
                scene.pour(75.0).expect("pour");
                scene.move_over(1).expect("transfer");
                scene.pour(85.0).expect("pour");
                sim = scene.time() - t0;
                rates.push(t.elapsed().as_secs_f64() / sim);
            }
            rates.sort_by(f64::total_cmp);
            let rate = rates[1];
            if robot.is_none() {
                free = rate;
            }
            println!(
                "{n:>9} {name:>22} {rate:>14.3} {sim:>12.2} {:>15.1}%",
                100.0 * (rate / free - 1.0)
            );
        }
    }
    // the arm alone: tracking a tilt to 90° and back, 1/120 s steps
    let config = SceneConfig::default();
    let mut robot = Robot::new(RobotConfig::default(), &config).expect("arm");
    let steps = 20_000;
    let t = Instant::now();
    for i in 0..steps {
        let phase = (i % 720) as f64 / 720.0;
        let tilt = 90.0 * (1.0 - (2.0 * std::f64::consts::PI * phase).cos()) / 2.0;
        robot.track(&glass_pose(&config, 0.0, 0.0, tilt));
    }
    println!(
        "the arm alone: {:.2} µs per physics step (IK from the last step's angles, servo, forward kinematics)",
        t.elapsed().as_secs_f64() * 1e6 / steps as f64
    );
}
