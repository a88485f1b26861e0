//! Property tests: beliefs stay normalised, random valid models and policies survive a
//! write→read round trip, and the particle filter approaches the exact belief.

use barkeep_pomdp::belief::{update_belief, ParticleFilter, Updater};
use barkeep_pomdp::format::{read_pomdp, write_pomdp};
use barkeep_pomdp::policy::{
    read_alpha, read_policy, write_alpha, write_policy, AlphaVector, AlphaVectorPolicy,
};
use barkeep_pomdp::rng::rng_for;
use barkeep_pomdp::{SparseMatrix, TabularParts, TabularPomdp, ValueKind};
use proptest::prelude::*;

mod common;

/// A random row-stochastic row of `n` entries from raw weights (some zero).
fn row(weights: &[u8]) -> Vec<(usize, f64)> {
    let total: f64 = weights.iter().map(|&w| f64::from(w)).sum();
    if total == 0.0 {
        return vec![(0, 1.0)];
    }
    weights
        .iter()
        .enumerate()
        .filter(|(_, &w)| w > 0)
        .map(|(i, &w)| (i, f64::from(w) / total))
        .collect()
}

fn model_strategy() -> impl Strategy<Value = TabularPomdp> {
    (1usize..5, 1usize..4, 1usize..4, any::<bool>(), 0.0f64..0.99).prop_flat_map(
        |(ns, na, no, cost, discount)| {
            (
                proptest::collection::vec(proptest::collection::vec(0u8..4, ns), ns * na),
                proptest::collection::vec(proptest::collection::vec(0u8..4, no), ns * na),
                proptest::collection::vec(-100.0f64..100.0, ns * na),
                proptest::collection::vec(0u8..4, ns),
            )
                .prop_map(move |(t, o, r, init)| {
                    let transitions = (0..na)
                        .map(|a| SparseMatrix::from_rows(ns, (0..ns).map(|s| row(&t[a * ns + s]))))
                        .collect();
                    let observations = (0..na)
                        .map(|a| SparseMatrix::from_rows(no, (0..ns).map(|s| row(&o[a * ns + s]))))
                        .collect();
                    let mut initial = vec![0.0; ns];
                    for (s, p) in row(&init) {
                        initial[s] = p;
                    }
                    TabularPomdp::new(TabularParts {
                        discount,
                        value_kind: if cost {
                            ValueKind::Cost
                        } else {
                            ValueKind::Reward
                        },
                        transitions,
                        observations,
                        reward_sa: r,
                        outcome_rewards: None,
                        initial,
                        state_names: None,
                        action_names: None,
                        observation_names: None,
                    })
                    .expect("a valid random model")
                })
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn the_pomdpx_reader_never_panics_on_a_damaged_file(cuts in proptest::collection::vec((0usize..4000, 0usize..8, 0u8..128), 1..6)) {
        // the corpus's Tiger, with bytes deleted, replaced or inserted at random places
        let mut text = include_bytes!("../../../fuzz/corpus/pomdpx_reader/tiger.pomdpx").to_vec();
        for (at, len, byte) in cuts {
            let at = at % (text.len() + 1);
            match len % 3 {
                0 => { text.drain(at..(at + len).min(text.len())); }
                1 => if at < text.len() { text[at] = byte },
                _ => text.insert(at, byte),
            }
        }
        match barkeep_pomdp::format::read_pomdpx(&text, "damaged.pomdpx") {
            Ok(m) => prop_assert!(m.n_states() >= 1),
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with("damaged.pomdpx:"), "{}", msg);
            }
        }
    }

    #[test]
    fn written_models_read_back_equal(m in model_strategy()) {
        let text = write_pomdp(&m);
        let again = read_pomdp(text.as_bytes(), "random.pomdp").unwrap();
        prop_assert_eq!(again, m);
    }

    #[test]
    fn beliefs_stay_normalised(m in model_strategy(), steps in proptest::collection::vec((0usize..4, 0usize..4), 1..12)) {
        let mut b = m.initial_belief().to_vec();
        let mut out = Vec::new();
        for (a, o) in steps {
            let (a, o) = (a % m.n_actions(), o % m.n_observations());
            match update_belief(&m, &b, a, o, &mut out) {
                Ok(p) => {
                    prop_assert!(p > 0.0 && p <= 1.0 + 1e-9);
                    let sum: f64 = out.iter().sum();
                    prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
                    prop_assert!(out.iter().all(|&x| x >= 0.0));
                    b = out.clone();
                }
                // an impossible observation is a typed error, never a NaN belief
                Err(e) => prop_assert!(e.to_string().contains("impossible")),
            }
        }
    }

    #[test]
    fn written_policies_read_back_equal(values in proptest::collection::vec(proptest::collection::vec(-1e6f64..1e6, 3), 1..6), actions in proptest::collection::vec(0usize..4, 6)) {
        let vectors: Vec<AlphaVector> = values.into_iter().zip(actions).map(|(v, a)| AlphaVector { action: a, values: v }).collect();
        let p = AlphaVectorPolicy::new(3, 4, vectors).unwrap();
        prop_assert_eq!(read_policy(&write_policy(&p, "m"), "p.policy", 4).unwrap(), p.clone());
        prop_assert_eq!(read_alpha(&write_alpha(&p), "p.alpha", 3, 4).unwrap(), p);
    }
}

#[test]
fn particle_filter_converges_to_the_exact_belief() {
    // a small random model, a fixed action/observation sequence, growing particle counts
    let m = barkeep_pomdp::gen::Builtin::Tiger.build().unwrap();
    let seq = [(0usize, 0usize), (0, 1), (0, 0), (0, 0)];
    let mut exact = m.initial_belief().to_vec();
    let mut out = Vec::new();
    for &(a, o) in &seq {
        update_belief(&m, &exact, a, o, &mut out).unwrap();
        exact = out.clone();
    }
    // the mean error over seeds falls as the particle count grows
    let mut errors = Vec::new();
    for (n, seeds) in [(100usize, 40u64), (20_000, 5)] {
        let pf = ParticleFilter::new(&m, n).unwrap();
        let mut total = 0.0;
        for seed in 0..seeds {
            let mut rng = rng_for(seed, n as u64);
            let mut b = pf.initial_belief(&mut rng).unwrap();
            for &(a, o) in &seq {
                b = pf.update(&b, &a, &o, &mut rng).unwrap();
            }
            total += (b.probability(|&s| s == 0) - exact[0]).abs();
        }
        errors.push(total / seeds as f64);
    }
    assert!(errors[1] < 0.01, "{errors:?}");
    assert!(errors[1] < errors[0], "{errors:?}");
}

/// The built-in models have the sizes their papers give: Tiger (Kaelbling, Littman & Cassandra
/// 1998) 2 states, 3 actions, 2 observations; Tag (Pineau, Gordon & Thrun 2003) 870, 5, 30;
/// RockSample(n, k) (Smith & Simmons 2004) n²·2^k + 1 states, k + 5 actions, 2 observations:
/// 3 201 for (5, 7), 12 545 for (7, 8) and 247 809 for (11, 11), as in their Table 1 and in
/// the DESPOT papers.
#[test]
fn the_built_in_models_have_their_published_sizes() {
    use barkeep_pomdp::gen::Builtin;
    for (b, sizes) in [
        (Builtin::Tiger, (2, 3, 2)),
        (Builtin::Tag, (870, 5, 30)),
        (Builtin::RockSample(5, 7), (3_201, 12, 2)),
        (Builtin::RockSample(7, 8), (12_545, 13, 2)),
        (Builtin::RockSample(11, 11), (247_809, 16, 2)),
    ] {
        let m = b.build().unwrap();
        assert_eq!(
            (m.n_states(), m.n_actions(), m.n_observations()),
            sizes,
            "{b:?}"
        );
    }
}

/// The mixed observability twins: APPL's POMDPX sizes, the declared split, their names, and the
/// same problem as the flat RockSample (the robot's cell is known there anyway): equal QMDP and
/// FIB values at the initial belief, to 1e-9.
#[test]
fn the_mixed_observability_twins_declare_their_parts_and_keep_rocksamples_values() {
    use barkeep_pomdp::gen::Builtin;
    for (name, b, sizes, parts) in [
        ("tag_momdp", Builtin::TagMomdp, (870, 5, 58), (29, 30)),
        (
            "rocksample_4_4_momdp",
            Builtin::RockSampleMomdp(4, 4),
            (272, 9, 33),
            (17, 16),
        ),
        (
            "RockSample-7-8-MOMDP",
            Builtin::RockSampleMomdp(7, 8),
            (12_800, 13, 99),
            (50, 256),
        ),
    ] {
        assert_eq!(Builtin::from_name(name), Some(b.clone()), "{name}");
        let m = b.build().unwrap();
        assert_eq!(
            (m.n_states(), m.n_actions(), m.n_observations()),
            sizes,
            "{b:?}"
        );
        let f = m.state_factors().unwrap();
        assert_eq!((f.n_x(), f.n_y()), parts, "{b:?}");
    }
    for bad in [
        "rocksample_4_4_pomdp",
        "rocksample_4_4_momdp_x",
        "tag_momdp_2",
    ] {
        assert_eq!(Builtin::from_name(bad), None, "{bad}");
    }
    let at_b0 = |m: &TabularPomdp| common::qmdp_and_fib_at_b0(m, 1e-12);
    for (n, k) in [(4, 4), (5, 5)] {
        let flat = at_b0(&Builtin::RockSample(n, k).build().unwrap());
        let twin = at_b0(&Builtin::RockSampleMomdp(n, k).build().unwrap());
        assert!(
            (flat.0 - twin.0).abs() < 1e-9 && (flat.1 - twin.1).abs() < 1e-9,
            "RockSample({n}, {k}): QMDP/FIB {twin:?} against the flat model's {flat:?}"
        );
    }
}

/// `with_observed_part` keeps rewards that depend on the outcome aligned with the new
/// observations, and refuses factors of another size.
#[test]
fn observing_a_part_keeps_outcome_rewards_and_checks_its_size() {
    use barkeep_pomdp::factors::StateFactors;
    let text = "discount: 0.9\nvalues: reward\nstates: 2\nactions: 2\nobservations: 2\n\
                T: 0 uniform\nT: 1 identity\nO: * : 0 : 0 0.7\nO: * : 0 : 1 0.3\n\
                O: * : 1 : 0 0.2\nO: * : 1 : 1 0.8\n\
                R: * : 0 : 1 : 1 5\nR: 1 : 1 : 0 : 0 -2\n";
    let m = read_pomdp(text.as_bytes(), "o.pomdp").unwrap();
    assert!(m.has_outcome_rewards());
    let twin = m
        .with_observed_part(StateFactors::new(vec![2], vec![true]).unwrap())
        .unwrap();
    // (x = s', o): (0, 0), (0, 1), (1, 0), (1, 1)
    assert_eq!(twin.n_observations(), 4);
    for a in 0..2 {
        for s in 0..2 {
            for s2 in 0..2 {
                for o in 0..2 {
                    assert_eq!(
                        twin.outcome_reward(s, a, s2, 2 * s2 + o),
                        m.outcome_reward(s, a, s2, o),
                        "R({s}, {a}, {s2}, {o})"
                    );
                    assert_eq!(
                        twin.observation(a).get(s2, 2 * s2 + o),
                        m.observation(a).get(s2, o)
                    );
                }
            }
        }
    }
    let e = m
        .with_observed_part(StateFactors::new(vec![3], vec![true]).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 states, the model has 2"), "{e}");
}
