//! The arm: its URDF, forward kinematics against poses from the PA-10's published dimensions,
//! inverse kinematics, joint limits, time scaling and the servo.

use barkeep_arm::chain::Chain;
use barkeep_arm::ik::{solve, IkOptions};
use barkeep_arm::servo::Servo;
use barkeep_arm::timing::{limit_ratios, retime};
use barkeep_arm::ArmError;
use nalgebra::{DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn deg(v: &[f64]) -> DVector<f64> {
    DVector::from_iterator(v.len(), v.iter().map(|d| d.to_radians()))
}

#[test]
fn the_urdf_has_the_pa10s_joints_and_limits() {
    let arm = Chain::pa10().unwrap();
    assert_eq!(arm.name(), "pa10_7c");
    assert_eq!(
        arm.joint_names(),
        ["S1", "S2", "S3", "E1", "E2", "W1", "W2"]
    );
    let ranges: Vec<f64> = arm
        .limits()
        .iter()
        .map(|l| l.upper.to_degrees().round())
        .collect();
    assert_eq!(ranges, [177.0, 94.0, 174.0, 137.0, 255.0, 165.0, 255.0]);
    for l in arm.limits() {
        assert!((l.lower + l.upper).abs() < 1e-12);
        assert!(l.acceleration.is_finite() && l.acceleration > 0.0);
    }
    let speeds: Vec<f64> = arm.limits().iter().map(|l| l.velocity).collect();
    assert_eq!(speeds[..4], [1.0, 1.0, 2.0, 2.0]);
}

/// Flange positions (m) at joint angles (degrees) that follow from the PA-10's published link
/// lengths 0.317, 0.450, 0.480 and 0.070 m: within 1 mm (the flange is 0.10 m before the tool).
#[test]
fn forward_kinematics_matches_the_published_dimensions() {
    let arm = Chain::pa10().unwrap();
    let cases: [([f64; 7], [f64; 3]); 6] = [
        ([0.0; 7], [0.0, 0.0, 1.317]),
        ([0.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.317]),
        ([0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0], [0.55, 0.0, 0.767]),
        ([90.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.317]),
        ([0.0, 0.0, 0.0, 0.0, 0.0, 90.0, 0.0], [0.07, 0.0, 1.247]),
        (
            [0.0, 45.0, 0.0, 45.0, 0.0, 0.0, 0.0],
            [
                0.45 * std::f64::consts::FRAC_1_SQRT_2 + 0.55,
                0.0,
                0.317 + 0.45 * std::f64::consts::FRAC_1_SQRT_2,
            ],
        ),
    ];
    for (q, want) in cases {
        let f = arm.frames(&deg(&q));
        let flange = f.joints[6].translation.vector;
        let err = (flange - Vector3::from(want)).norm();
        assert!(err < 1e-3, "{q:?}: flange at {flange:?}, expected {want:?}");
        // the tool frame is 0.10 m further along the flange's z axis
        let z = f.joints[6].rotation * Vector3::z();
        let tool = f.tool.translation.vector;
        assert!((tool - (flange + 0.10 * z)).norm() < 1e-12);
    }
}

#[test]
fn the_jacobian_matches_finite_differences() {
    let arm = Chain::pa10().unwrap();
    let q = deg(&[10.0, 30.0, -20.0, 70.0, 15.0, -40.0, 25.0]);
    let (tool, j) = arm.jacobian(&q);
    let h = 1e-7;
    for c in 0..7 {
        let mut q2 = q.clone();
        q2[c] += h;
        let t2 = arm.forward(&q2);
        let dp = (t2.translation.vector - tool.translation.vector) / h;
        let dr = (t2.rotation * tool.rotation.inverse()).scaled_axis() / h;
        for r in 0..3 {
            assert!((j[(r, c)] - dp[r]).abs() < 1e-5, "column {c} row {r}");
            assert!(
                (j[(r + 3, c)] - dr[r]).abs() < 1e-5,
                "column {c} row {}",
                r + 3
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Poses the arm reaches at random angles within its limits are solved again from a seed
    /// elsewhere, to 1e-9 m and rad, with every joint within its limits.
    #[test]
    fn inverse_kinematics_converges_on_reachable_poses(
        a in prop::array::uniform7(-0.7f64..0.7),
        d in prop::array::uniform7(-0.25f64..0.25),
    ) {
        let arm = Chain::pa10().unwrap();
        let mut q = DVector::from_column_slice(&a);
        // keep the elbow bent, away from the stretched-out singularity
        q[3] = 0.6 + q[3].abs();
        let target = arm.forward(&q);
        let seed = &q + DVector::from_column_slice(&d);
        let sol = solve(&arm, &target, &seed, &IkOptions::default()).unwrap();
        prop_assert!(sol.position_error_m < 1e-9 && sol.rotation_error_rad < 1e-9);
        let got = arm.forward(&sol.q);
        prop_assert!((got.translation.vector - target.translation.vector).norm() < 1e-9);
        for (x, l) in sol.q.iter().zip(arm.limits()) {
            prop_assert!(*x >= l.lower && *x <= l.upper);
        }
    }
}

#[test]
fn the_null_space_moves_joints_away_from_their_limits_without_moving_the_tool() {
    let arm = Chain::pa10().unwrap();
    // S3 and E2 far from mid-range, the same tool pose reachable with them nearer
    let q = deg(&[20.0, 40.0, 120.0, 80.0, -150.0, 30.0, 10.0]);
    let target = arm.forward(&q);
    let plain = IkOptions {
        null_iterations: 0,
        ..IkOptions::default()
    };
    let without = solve(&arm, &target, &q, &plain).unwrap();
    let with = solve(&arm, &target, &q, &IkOptions::default()).unwrap();
    let cost = |q: &DVector<f64>| -> f64 {
        q.iter()
            .zip(arm.limits())
            .map(|(x, l)| (x / (l.upper - l.lower)).powi(2))
            .sum()
    };
    assert!(with.position_error_m < 1e-9 && with.rotation_error_rad < 1e-9);
    assert!(
        cost(&with.q) < 0.95 * cost(&without.q),
        "the limit cost went from {} to {}",
        cost(&without.q),
        cost(&with.q)
    );
}

#[test]
fn poses_out_of_reach_are_refused() {
    let arm = Chain::pa10().unwrap();
    let far = Isometry3::from_parts(Translation3::new(2.0, 0.0, 0.5), UnitQuaternion::identity());
    let e = solve(&arm, &far, &DVector::zeros(7), &IkOptions::default()).unwrap_err();
    assert!(matches!(e, ArmError::Unreachable { .. }), "{e}");
    assert!(e.to_string().contains("residual"), "{e}");
    let e = solve(&arm, &far, &DVector::zeros(6), &IkOptions::default()).unwrap_err();
    assert!(matches!(e, ArmError::Invalid { .. }), "{e}");
}

#[test]
fn bad_robot_descriptions_are_refused_with_a_reason() {
    for (text, needle) in [
        ("<robot name=\"r\"><link name=\"a\"/></robot>", "no parent joint"),
        ("not xml at all", ""),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"prismatic\"><parent link=\"a\"/><child link=\"b\"/><limit lower=\"0\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint></robot>",
            "prismatic",
        ),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/></joint></robot>",
            "not a range",
        ),
    ] {
        let e = Chain::from_urdf_str(text, "test", "a", "b").unwrap_err();
        assert!(e.to_string().contains(needle), "{e}");
    }
    let dir = std::env::temp_dir();
    let e = Chain::from_urdf_file(&dir, "a", "b").unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
}

/// A tilt of the hand by 90° at a nominal 90°/s, from rest to rest: the retimed joint
/// trajectory keeps every joint within its speed and acceleration limits, ends where the path
/// ends, and is slower than the nominal (which starts at full speed).
#[test]
fn retiming_respects_the_joint_limits() {
    let arm = Chain::pa10().unwrap();
    let q0 = deg(&[0.0, 40.0, 0.0, 80.0, 0.0, 60.0, 0.0]);
    let start = arm.forward(&q0);
    // the joint angles along tilts `angles` of the hand about its x axis, from q0
    let follow = |angles: &[f64]| -> Vec<DVector<f64>> {
        let mut q = q0.clone();
        angles
            .iter()
            .map(|&a| {
                let target = Isometry3::from_parts(
                    start.translation,
                    start.rotation * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a),
                );
                q = solve(&arm, &target, &q, &IkOptions::tracking(0.0))
                    .unwrap()
                    .q;
                q.clone()
            })
            .collect()
    };
    let s: Vec<f64> = (0..=90).map(|i| (i as f64).to_radians()).collect();
    let path = follow(&s);
    let nominal = vec![90f64.to_radians(); s.len()];
    let dt = 1.0 / 120.0;
    let r = retime(&s, &path, &nominal, arm.limits(), 0.95, dt).unwrap();
    assert_eq!(*r.s.last().unwrap(), s[90]);
    assert!(r.duration_s > 1.0, "{}", r.duration_s);
    // the joint trajectory at the retimed steps
    let traj = follow(&r.s);
    let (rv, ra) = limit_ratios(&q0, &traj, arm.limits(), dt);
    assert!(
        rv <= 1.0 && ra <= 1.05,
        "speed ratio {rv}, acceleration ratio {ra}"
    );
    assert!(rv > 0.5, "the profile should use the speed it has: {rv}");
}

#[test]
fn the_servo_lags_while_accelerating_and_the_ideal_servo_does_not() {
    let arm = Chain::pa10().unwrap();
    let limits = arm.limits().to_vec();
    let dt = 1.0 / 120.0;
    let mut real = Servo::new(10.0, DVector::zeros(7), limits.clone()).unwrap();
    let mut ideal = Servo::ideal(DVector::zeros(7), limits.clone());
    let mut worst = 0.0_f64;
    for k in 1..=120 {
        let t = k as f64 * dt;
        // a smooth move of 0.3 rad on every joint in 1 s, within every limit
        let r = 0.15 * (1.0 - (std::f64::consts::PI * t).cos());
        let q_ref = DVector::from_element(7, r);
        real.step(&q_ref, dt);
        ideal.step(&q_ref, dt);
        assert_eq!(ideal.q(), &q_ref);
        worst = worst.max((real.q() - &q_ref).amax());
    }
    assert!(worst > 1e-5 && worst < 2e-3, "lag {worst}");
    assert!(Servo::new(0.0, DVector::zeros(7), limits).is_err());
}
