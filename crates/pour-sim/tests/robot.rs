//! The arm in the scene: perfect tracking pours exactly as the free glass; a real arm respects
//! its limits and reports its tracking; what it cannot reach is refused before the glass moves.

use barkeep_pour_sim::robot::{summary, RobotConfig};
use barkeep_pour_sim::scene::{Scene, SceneConfig};

fn small() -> SceneConfig {
    SceneConfig {
        particles: 250,
        receivers: 2,
        ..SceneConfig::default()
    }
}

fn two_pours(mut scene: Scene) -> (Vec<barkeep_pour_sim::scene::Counts>, Scene) {
    let a = scene.pour(75.0).unwrap();
    scene.move_over(1).unwrap();
    let b = scene.pour(85.0).unwrap();
    (vec![a, b], scene)
}

#[test]
fn an_arm_that_tracks_perfectly_pours_exactly_as_the_free_glass() {
    let (free, _) = two_pours(Scene::new(small()).unwrap());
    let (held, scene) = two_pours(Scene::with_robot(small(), RobotConfig::perfect()).unwrap());
    assert_eq!(free, held);
    assert!(
        free[1].in_receivers[1] > 0,
        "the test should pour something: {free:?}"
    );
    let robot = scene.robot().unwrap();
    let (mm, deg, margin) = summary(robot.records());
    assert!(
        mm < 1e-6 && deg < 1e-6,
        "perfect tracking erred by {mm} mm, {deg}°"
    );
    assert!(margin > 0.0);
    assert_eq!(robot.records().len(), 3, "two pours and a transfer");
}

#[test]
fn a_real_arm_keeps_to_its_limits_and_tracks_within_millimetres() {
    let (counts, scene) = two_pours(Scene::with_robot(small(), RobotConfig::default()).unwrap());
    assert_eq!(counts[1].total(), 250);
    let robot = scene.robot().unwrap();
    for r in robot.records() {
        assert!(r.speed_ratio_max <= 1.0, "{r:?}");
        assert!(
            r.tracking_error_mm_max > 0.0 && r.tracking_error_mm_max < 5.0,
            "{r:?}"
        );
        assert!(r.joint_limit_margin_deg_min > 5.0, "{r:?}");
        // the time scaling starts and ends every tilt at rest, so a pour takes longer, and it
        // keeps within 95 % of the limits, so a transfer's smooth profile a little longer too
        assert!(r.duration_s > r.nominal_s, "{r:?}");
    }
}

#[test]
fn a_pour_out_of_reach_is_refused_before_the_glass_moves() {
    let config = SceneConfig {
        receivers: 8,
        particles: 100,
        ..SceneConfig::default()
    };
    // the arm where it stands for two receivers
    let arm = RobotConfig {
        base_cm: Some([13.0, -3.0, -70.0]),
        ..RobotConfig::default()
    };
    let mut scene = Scene::with_robot(config, arm).unwrap();
    let before = scene.counts();
    let t = scene.time();
    // the eighth receiver is almost two metres along the row
    let e = scene.move_over(7).unwrap_err().to_string();
    assert!(
        e.contains("out of the arm's reach") && e.contains("refused before the glass moved"),
        "{e}"
    );
    assert_eq!(scene.glass_state(), (0.0, 0.0));
    assert_eq!(scene.time(), t);
    assert_eq!(scene.counts(), before);
}

#[test]
fn an_arm_placed_where_it_cannot_work_is_refused() {
    let far = RobotConfig {
        base_cm: Some([0.0, -3.0, -250.0]),
        ..RobotConfig::default()
    };
    let e = Scene::with_robot(small(), far).err().unwrap().to_string();
    assert!(e.contains("cannot hold the glass"), "{e}");
    // standing inside the first receiver
    let inside = RobotConfig {
        base_cm: Some([small().receiver_x(0), -3.0, 0.0]),
        ..RobotConfig::default()
    };
    let e = Scene::with_robot(small(), inside)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("collide") || e.contains("cannot hold"), "{e}");
    let bad = RobotConfig {
        servo_hz: Some(0.0),
        ..RobotConfig::default()
    };
    assert!(Scene::with_robot(small(), bad).is_err());
}

#[test]
fn the_world_logs_the_arm_and_finds_its_reach() {
    use barkeep_pour::latent::world::World;
    use barkeep_pour_sim::world::{RobotSink, SimWorld};
    let sink = RobotSink::default();
    {
        let mut w =
            SimWorld::with_robot(small(), 120.0, RobotConfig::default(), Some(sink.clone()))
                .unwrap();
        w.pour(0, 60.0).unwrap();
        w.pour(1, 70.0).unwrap();
    }
    let log = sink.lock().unwrap().summary();
    assert_eq!(
        (log.motions, log.pours, log.clipped_pours),
        (3, 2, 0),
        "{log:?}"
    );
    assert!(log.tracking_error_mm_max > 0.0 && log.joint_limit_margin_deg_min > 0.0);
    // where the arm stands by default it reaches every tilt the world allows over both
    // receivers, so nothing was clipped; an arm that cannot even hold the glass reaches none
    let scene = Scene::with_robot(small(), RobotConfig::default()).unwrap();
    let r = scene.robot().unwrap();
    assert_eq!(r.reach_limit(scene.config(), 0.0, 100.0), 100.0);
    let far = small().receiver_x(1) - small().receiver_x(0) + 200.0;
    assert_eq!(r.reach_limit(scene.config(), far, 100.0), 0.0);
}
