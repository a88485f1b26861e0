//! The PA-10-class arm: its URDF, forward kinematics at a few angles, and an IK solve.
//!
//! `cargo run -p barkeep-arm --example pa10`

use barkeep_arm::chain::Chain;
use barkeep_arm::ik::{solve, IkOptions};
use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};

fn main() -> Result<(), barkeep_arm::ArmError> {
    let arm = Chain::pa10()?;
    println!(
        "{}: {} joints {:?}",
        arm.name(),
        arm.dof(),
        arm.joint_names()
    );
    for (name, l) in arm.joint_names().iter().zip(arm.limits()) {
        println!(
            "  {name}: ±{:.0}°, {:.0}°/s, {:.0}°/s²",
            l.upper.to_degrees(),
            l.velocity.to_degrees(),
            l.acceleration.to_degrees()
        );
    }
    for q in [
        [0.0; 7],
        [0.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 30.0, 0.0, 90.0, 0.0, 60.0, 0.0],
    ] {
        let rad = DVector::from_iterator(7, q.iter().map(|d: &f64| d.to_radians()));
        let t = arm.forward(&rad).translation.vector;
        println!("tool at {q:?}°: ({:.3}, {:.3}, {:.3}) m", t.x, t.y, t.z);
    }
    // the hand 0.6 m ahead, 0.4 m up, pointing forward and level
    let target = Isometry3::from_parts(
        Translation3::new(0.6, 0.0, 0.4),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
    );
    let seed = DVector::from_column_slice(&[0.0, 0.6, 0.0, 1.2, 0.0, 0.8, 0.0]);
    let sol = solve(&arm, &target, &seed, &IkOptions::default())?;
    let deg: Vec<f64> = sol.q.iter().map(|x| x.to_degrees()).collect();
    println!(
        "IK to (0.6, 0, 0.4) m, pointing forward: {deg:.1?}° in {} iterations, residual {:.1e} m; {:.1}° from the nearest limit",
        sol.iterations,
        sol.position_error_m,
        arm.limit_margin(&sol.q).0.to_degrees()
    );
    Ok(())
}
