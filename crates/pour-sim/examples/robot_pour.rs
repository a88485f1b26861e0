//! The arm pours: a PA-10-class arm holds the glass, pours into the first receiver, carries the
//! glass to the second and pours again; prints the counts and each motion's tracking error.
//!
//! `cargo run --release -p barkeep-pour-sim --example robot_pour`

use barkeep_pour_sim::robot::RobotConfig;
use barkeep_pour_sim::scene::{Scene, SceneConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let config = SceneConfig {
        particles: 400,
        receivers: 2,
        ..SceneConfig::default()
    };
    let mut scene = Scene::with_robot(config, RobotConfig::default())?;
    let first = scene.pour(70.0)?;
    scene.move_over(1)?;
    let second = scene.pour(80.0)?;
    println!("after the first pour:  {first:?}");
    println!("after the second pour: {second:?}");
    if let Some(robot) = scene.robot() {
        let q: Vec<f64> = robot.q().iter().map(|x| x.to_degrees()).collect();
        println!("joints now (degrees): {q:.1?}");
        for r in robot.records() {
            println!(
                "{} to receiver {} at {}°: lip error {:.3} mm, angle error {:.3}°, least joint margin {:.1}° ({}), {:.2} s against {:.2} s free, top joint speed {:.0} % of rated",
                r.kind,
                r.receiver,
                r.angle_deg,
                r.tracking_error_mm_max,
                r.tracking_error_deg_max,
                r.joint_limit_margin_deg_min,
                r.nearest_limit_joint,
                r.duration_s,
                r.nominal_s,
                100.0 * r.speed_ratio_max
            );
        }
    }
    Ok(())
}
