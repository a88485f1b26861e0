//! The particle scene's physical checks, on small scenes (a few hundred balls).

use barkeep_pour_sim::scene::{Place, Scene, SceneConfig};

fn small(seed: u64) -> SceneConfig {
    SceneConfig {
        particles: 300,
        fill: 0.6,
        hold_s: 1.0,
        after_s: 0.6,
        seed,
        ..Default::default()
    }
}

#[test]
fn no_ball_is_lost_or_duplicated_and_the_same_seed_gives_the_same_counts() {
    let mut a = Scene::new(small(3)).unwrap();
    let ca = a.pour(80.0).unwrap();
    assert_eq!(ca.total(), 300, "{ca:?}");
    assert!(ca.in_receivers[0] > 0, "{ca:?}");
    let mut b = Scene::new(small(3)).unwrap();
    assert_eq!(b.pour(80.0).unwrap(), ca);
    // every ball is in exactly one place
    let places: Vec<Place> = (0..300).map(|i| a.place(i)).collect();
    let in_source = places.iter().filter(|p| **p == Place::Source).count();
    assert_eq!(in_source, ca.in_source);
}

#[test]
fn the_poured_amount_grows_with_the_angle_and_nothing_pours_below_the_onset() {
    let poured = |angle: f64| {
        let mut s = Scene::new(small(5)).unwrap();
        let before = s.counts().in_source;
        let c = s.pour(angle).unwrap();
        before - c.in_source
    };
    // a liquid at 60 % starts to pour at 48.8°; the balls later still
    assert_eq!(poured(35.0), 0);
    let (p60, p75, p90) = (poured(60.0), poured(75.0), poured(90.0));
    assert!(p60 <= p75 && p75 <= p90, "{p60} {p75} {p90}");
    assert!(p90 > 200, "{p90}");
}

#[test]
fn the_bed_settles_near_the_packing_the_balls_were_sized_for_and_bad_configs_are_refused() {
    let s = Scene::new(small(7)).unwrap();
    let phi = s.settled_packing();
    assert!((0.45..0.7).contains(&phi), "packing {phi}");
    assert!(Scene::new(SceneConfig {
        fill: 1.5,
        ..small(1)
    })
    .is_err());
    assert!(Scene::new(SceneConfig {
        particles: 0,
        ..small(1)
    })
    .is_err());
    let mut s = s;
    assert!(s.pour(200.0).is_err());
    assert!(s.move_over(9).is_err());
}
