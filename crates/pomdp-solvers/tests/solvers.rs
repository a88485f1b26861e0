//! Every solver on small models with fixed seeds, against reference values and each other.

mod common;

use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::{ExplicitPomdp, TabularPomdp};
use barkeep_pomdp_solvers::executor::{run, StopConditions, Termination};
use barkeep_pomdp_solvers::pbvi::{Pbvi, PbviConfig};
use barkeep_pomdp_solvers::perseus::{Perseus, PerseusConfig};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;
use common::{exact_value, Ordered};

fn solve(solver: &mut dyn Solver, precision: f64, iterations: u64) -> (Termination, f64, f64) {
    let mut check = Ordered(0);
    let stop = StopConditions {
        precision,
        max_iterations: Some(iterations),
        ..Default::default()
    };
    let out = run(solver, &stop, &mut [&mut check]).unwrap();
    assert!(check.0 > 0);
    (
        out.termination,
        out.progress.stats.lower,
        out.progress.stats.upper,
    )
}

/// The default solver, the solver with the binning predictor and the one with δ-dominance: the
/// predictor changes where trials stop and δ-dominance which vectors stay, never what a backup
/// computes, so all must close on the same optimum.
fn sarsop_variants() -> [SarsopConfig; 3] {
    [
        SarsopConfig::default(),
        SarsopConfig {
            predictor: true,
            ..SarsopConfig::default()
        },
        SarsopConfig {
            delta_dominance: 0.1,
            ..SarsopConfig::default()
        },
    ]
}

#[test]
fn sarsop_tiger_reaches_the_optimum() {
    let m = Builtin::Tiger.build().unwrap();
    for cfg in sarsop_variants() {
        let mut s = Sarsop::new(&m, cfg).unwrap();
        let (t, lo, up) = solve(&mut s, 1e-3, 100_000);
        assert_eq!(t, Termination::Precision, "{cfg:?}");
        assert!(lo <= 19.3721 && up >= 19.3711, "{cfg:?}: [{lo}, {up}]");
        assert!(up - lo <= 1e-3, "{cfg:?}");
    }
}

#[test]
fn sarsop_tiger_converges_for_every_improvement_factor() {
    // with 0.8, trials once ran ever deeper toward the corners without moving the root: the
    // corners, which posteriors never reach, held the upper bound at 21.02
    let m = Builtin::Tiger.build().unwrap();
    for kappa in [0.1, 0.3, 0.5, 0.8, 0.9, 0.95] {
        let cfg = SarsopConfig {
            trial_improvement: kappa,
            ..SarsopConfig::default()
        };
        let mut s = Sarsop::new(&m, cfg).unwrap();
        let (t, lo, up) = solve(&mut s, 1e-3, 20_000);
        assert_eq!(t, Termination::Precision, "κ = {kappa}: [{lo}, {up}]");
        assert!(lo <= 19.3721 && up >= 19.3711, "κ = {kappa}: [{lo}, {up}]");
    }
}

#[test]
fn sarsop_rocksample_4_4_reaches_the_optimum() {
    let m = Builtin::RockSample(4, 4).build().unwrap();
    for cfg in sarsop_variants() {
        let mut s = Sarsop::new(&m, cfg).unwrap();
        let (_, lo, up) = solve(&mut s, 1e-2, 20_000);
        assert!(
            lo <= 17.9245 + 1e-3 && up >= 17.9245 - 1e-3,
            "{cfg:?}: [{lo}, {up}]"
        );
        assert!(up - lo <= 0.05, "{cfg:?}: [{lo}, {up}]");
    }
}

#[test]
fn the_binning_predictor_needs_the_belief_tree() {
    let m = Builtin::RockSample(4, 4).build().unwrap();
    let no_tree = SarsopConfig {
        belief_tree: false,
        prune_actions: false,
        ..sarsop_variants()[1]
    };
    assert!(
        Sarsop::new(&m, no_tree).is_err(),
        "the predictor learns from the tree"
    );
    let no_tree = SarsopConfig {
        predictor: false,
        ..no_tree
    };
    assert!(Sarsop::new(&m, no_tree).is_ok());
    for bad in [-0.1, 2.5, f64::NAN] {
        let cfg = SarsopConfig {
            delta_dominance: bad,
            ..SarsopConfig::default()
        };
        assert!(Sarsop::new(&m, cfg).is_err(), "δ = {bad}");
    }
    let cfg = SarsopConfig {
        delta_dominance: 0.1,
        ..no_tree
    };
    assert!(
        Sarsop::new(&m, cfg).is_err(),
        "δ-dominance reads the tree's nodes"
    );
}

#[test]
fn delta_dominance_keeps_vectors_the_pointwise_pruning_drops() {
    // the same trials with δ = 0 and δ = 2 (the whole simplex): δ keeps every vector that is not
    // dominated everywhere by the best at its own belief, so at least as many stay after the same
    // number of trials on RockSample 4,4, and the bounds are bounds on the same optimum
    let m = Builtin::RockSample(4, 4).build().unwrap();
    let mut sizes = Vec::new();
    for delta in [0.0, 2.0] {
        let cfg = SarsopConfig {
            delta_dominance: delta,
            ..SarsopConfig::default()
        };
        let mut s = Sarsop::new(&m, cfg).unwrap();
        let (_, lo, up) = solve(&mut s, 1e-9, 64);
        assert!(lo <= 17.9245 + 1e-3 && up >= 17.9245 - 1e-3, "δ = {delta}");
        sizes.push(s.stats().alphas);
    }
    assert!(sizes[1] > sizes[0], "{sizes:?}");
}

#[test]
fn pbvi_and_perseus_approach_tiger_from_below() {
    let m = Builtin::Tiger.build().unwrap();
    let mut p = Pbvi::new(
        &m,
        PbviConfig {
            sweeps_per_expansion: 40,
            ..PbviConfig::default()
        },
    )
    .unwrap();
    let (_, lo, up) = solve(&mut p, 1e-3, 320);
    assert!(lo <= 19.3721 && lo > 19.0, "PBVI lower {lo}");
    assert!(up >= 19.3711);
    let mut q = Perseus::new(&m, PerseusConfig::default()).unwrap();
    let (_, lo, _) = solve(&mut q, 1e-3, 100);
    assert!(lo <= 19.3721 && lo > 19.0, "Perseus lower {lo}");
}

/// A small two-state model of our own with a low discount.
struct Door;
impl ExplicitPomdp for Door {
    fn n_states(&self) -> usize {
        2
    }
    fn n_actions(&self) -> usize {
        3
    }
    fn n_observations(&self) -> usize {
        2
    }
    fn discount(&self) -> f64 {
        0.6
    }
    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        match a {
            0 => vec![(s, 0.9), (1 - s, 0.1)],
            _ => vec![(0, 0.5), (1, 0.5)],
        }
    }
    fn observation(&self, a: usize, s2: usize) -> Vec<(usize, f64)> {
        if a == 0 {
            vec![(s2, 0.75), (1 - s2, 0.25)]
        } else {
            vec![(0, 0.5), (1, 0.5)]
        }
    }
    fn reward(&self, s: usize, a: usize, _: usize, _: usize) -> f64 {
        match (a, s) {
            (0, _) => -0.5,
            (1, 0) | (2, 1) => 4.0,
            _ => -6.0,
        }
    }
    fn reward_depends_on_outcome(&self) -> bool {
        false
    }
    fn initial_belief(&self) -> Vec<(usize, f64)> {
        vec![(0, 0.3), (1, 0.7)]
    }
}

#[test]
fn solvers_agree_with_exact_value_iteration() {
    let m = TabularPomdp::from_explicit(&Door).unwrap();
    // exact value iteration at the initial belief (0.3, 0.7), to 1e-10
    let exact = exact_value(&m).unwrap();
    let mut s = Sarsop::new(
        &m,
        SarsopConfig {
            precision: 1e-6,
            ..SarsopConfig::default()
        },
    )
    .unwrap();
    let (t, lo, up) = solve(&mut s, 1e-6, 100_000);
    assert_eq!(t, Termination::Precision);
    assert!(
        lo <= exact + 1e-6 && up >= exact - 1e-6,
        "exact {exact}, sarsop [{lo}, {up}]"
    );
    let mut p = Pbvi::new(
        &m,
        PbviConfig {
            sweeps_per_expansion: 20,
            ..PbviConfig::default()
        },
    )
    .unwrap();
    let (_, plo, _) = solve(&mut p, 1e-6, 160);
    assert!(
        plo <= exact + 1e-6 && plo >= exact - 1e-3,
        "exact {exact}, pbvi {plo}"
    );
    let mut q = Perseus::new(&m, PerseusConfig::default()).unwrap();
    let (_, qlo, _) = solve(&mut q, 1e-6, 100);
    assert!(
        qlo <= exact + 1e-6 && qlo >= exact - 1e-3,
        "exact {exact}, perseus {qlo}"
    );
}

#[test]
fn bad_parameters_are_refused() {
    let m = Builtin::Tiger.build().unwrap();
    assert!(Sarsop::new(
        &m,
        SarsopConfig {
            precision: -1.0,
            ..SarsopConfig::default()
        }
    )
    .is_err());
    assert!(Sarsop::new(
        &m,
        SarsopConfig {
            trial_improvement: 1.5,
            ..SarsopConfig::default()
        }
    )
    .is_err());
    assert!(Pbvi::new(
        &m,
        PbviConfig {
            sweeps_per_expansion: 0,
            ..PbviConfig::default()
        }
    )
    .is_err());
    assert!(Perseus::new(
        &m,
        PerseusConfig {
            beliefs: 0,
            ..PerseusConfig::default()
        }
    )
    .is_err());
    let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
    let stop = StopConditions {
        precision: 0.0,
        ..Default::default()
    };
    assert!(run(&mut s, &stop, &mut []).is_err());
}

/// Per trial, the bounds at the initial belief (bit patterns, so that equality is exact).
fn bound_trace(
    m: &TabularPomdp,
    cfg: SarsopConfig,
    trials: usize,
) -> (Vec<(u64, u64)>, Sarsop<'_>) {
    let mut s = Sarsop::new(m, cfg).unwrap();
    let mut trace = Vec::with_capacity(trials);
    for _ in 0..trials {
        s.next_iter().unwrap();
        let st = s.stats();
        trace.push((st.lower.to_bits(), st.upper.to_bits()));
    }
    (trace, s)
}

#[test]
fn the_belief_tree_and_action_pruning_change_the_work_not_the_bounds() {
    // The tree only remembers what the lower bound said where (records brought up to date by
    // the vectors added since): trial by trial, the bounds must be exactly those without it, the
    // policy too, for less work. A pruned action's upper Q stays below the best, so the upper
    // backups cannot change; a lower backup could, in principle, where pruning the vectors
    // lowered the bound at a posterior since, and on these models none does. The rollouts of the
    // lower bound's policy are left out: the beliefs they add to the sampled set change which
    // vectors the pruning keeps, and so where that can happen (on the random model it does).
    for (name, m, trials) in [
        ("tiger", Builtin::Tiger.build().unwrap(), 150),
        (
            "rocksample 4,4",
            Builtin::RockSample(4, 4).build().unwrap(),
            250,
        ),
        ("tag", Builtin::Tag.build().unwrap(), 60),
        (
            "random",
            barkeep_pomdp::gen::random::random_pomdp(5, 30, 4, 5, 0.95).unwrap(),
            200,
        ),
    ] {
        let pruned = SarsopConfig {
            rollouts: false,
            ..SarsopConfig::default()
        };
        let flat = SarsopConfig {
            belief_tree: false,
            prune_actions: false,
            ..pruned
        };
        let tree = SarsopConfig {
            prune_actions: false,
            ..pruned
        };
        let (t0, s0) = bound_trace(&m, flat, trials);
        let (t1, s1) = bound_trace(&m, tree, trials);
        let (t2, mut s2) = bound_trace(&m, pruned, trials);
        assert_eq!(t0, t1, "{name}: the tree changed the bounds");
        assert_eq!(t0, t2, "{name}: action pruning changed the bounds");
        assert_eq!(s0.policy().vectors(), s2.policy().vectors(), "{name}");
        assert_eq!(s0.tree_len(), 0);
        assert!(s1.tree_len() > 0 && s1.pruned_branches() == 0, "{name}");
        assert!(
            s1.lower_work() < s0.lower_work(),
            "{name}: the tree read {} vector entries, without it {}",
            s1.lower_work(),
            s0.lower_work()
        );
        assert!(
            s2.pruning_is_justified(),
            "{name}: an action was pruned on a bound that was not one"
        );
        if name != "tiger" {
            assert!(s2.pruned_branches() > 0, "{name}: nothing was pruned");
        }
    }
}

#[test]
fn action_pruning_without_the_tree_is_refused() {
    let m = Builtin::Tiger.build().unwrap();
    let cfg = SarsopConfig {
        belief_tree: false,
        ..SarsopConfig::default()
    };
    assert!(Sarsop::new(&m, cfg).is_err());
}

/// The LP interpolation of SARSOP's upper bound: never above the sawtooth, never below the lower
/// bound (a value under it would not be a bound), and below the sawtooth somewhere.
#[test]
fn the_lp_interpolation_lies_between_the_lower_bound_and_the_sawtooth() {
    use barkeep_pomdp_solvers::belief::{SparseBelief, Workspace};
    for m in [
        Builtin::RockSample(4, 4).build().unwrap(),
        barkeep_pomdp::gen::random::random_pomdp(7, 12, 3, 4, 0.95).unwrap(),
    ] {
        // the plain sawtooth, without the delayed bound beside it (which the LP does not read)
        let plain = SarsopConfig {
            delayed_upper: false,
            ..SarsopConfig::default()
        };
        let mut s = Sarsop::new(&m, plain).unwrap();
        solve(&mut s, 1e-9, 40);
        let mut u = s.upper_bound().clone();
        let lower = s.policy();
        let mut ws = Workspace::new(&m);
        let b0 = SparseBelief::from_dense(m.initial_belief());
        let (mut checked, mut tighter) = (0, 0);
        let mut frontier = vec![b0];
        for _depth in 0..2 {
            let mut next = Vec::new();
            for b in &frontier {
                for a in 0..m.n_actions() {
                    next.extend(ws.successors(&m, b, a).items.into_iter().map(|x| x.2));
                }
            }
            for b in &next {
                let (saw, lp) = (u.value(b), u.value_lp(b));
                let mut dense = vec![0.0; m.n_states()];
                for &(st, p) in &b.entries {
                    dense[st as usize] = p;
                }
                let low = lower.value(&dense);
                assert!(lp <= saw + 1e-12, "LP {lp} above the sawtooth {saw}");
                assert!(lp >= low - 1e-9, "LP {lp} below the lower bound {low}");
                checked += 1;
                tighter += usize::from(lp < saw - 1e-9);
            }
            frontier = next;
        }
        assert!(
            checked > 20 && tighter > 0,
            "{checked} beliefs, {tighter} tighter"
        );
    }
}

/// LP backups of the root ([`SarsopConfig::lp_root_share`]): they run, the bounds still hold the
/// exact value, and the same configuration gives the same bounds.
#[test]
fn lp_backups_of_the_root_run_and_keep_the_bounds() {
    let lp = |share: f64| SarsopConfig {
        lp_root_share: share,
        ..SarsopConfig::default()
    };
    for bad in [-0.1, 1.0, f64::NAN] {
        assert!(Sarsop::new(&Builtin::Tiger.build().unwrap(), lp(bad)).is_err());
    }
    let door = TabularPomdp::from_explicit(&Door).unwrap();
    let exact = exact_value(&door).unwrap();
    let mut s = Sarsop::new(
        &door,
        SarsopConfig {
            precision: 1e-6,
            ..lp(0.5)
        },
    )
    .unwrap();
    let (t, lo, up) = solve(&mut s, 1e-6, 100_000);
    assert_eq!(t, Termination::Precision);
    assert!(s.lp_root_backups() > 0);
    assert!(
        lo <= exact + 1e-6 && up >= exact - 1e-6,
        "exact {exact}, [{lo}, {up}]"
    );
    for m in [
        barkeep_pomdp::gen::random::random_pomdp(7, 12, 3, 4, 0.95).unwrap(),
        Builtin::Tag.build().unwrap(),
    ] {
        let run = |share: f64| {
            let mut s = Sarsop::new(&m, lp(share)).unwrap();
            let bounds = solve(&mut s, 1e-9, 30);
            (bounds, s.lp_root_backups())
        };
        let (plain, with_lp) = (run(0.0), run(0.3));
        assert_eq!(plain.1, 0);
        assert!(with_lp.1 > 0);
        assert_eq!(with_lp, run(0.3));
        let (_, lo, up) = with_lp.0;
        assert!(lo <= up, "{with_lp:?}");
    }
}

/// Models on which the delayed-state bound is built: Tiger, a random model and Tag.
fn delayed_models() -> [(&'static str, TabularPomdp); 3] {
    [
        ("tiger", Builtin::Tiger.build().unwrap()),
        (
            "random",
            barkeep_pomdp::gen::random::random_pomdp(21, 20, 3, 4, 0.95).unwrap(),
        ),
        ("tag", Builtin::Tag.build().unwrap()),
    ]
}

#[test]
fn the_delayed_state_bound_starts_lower_and_stays_above_a_solved_lower_bound() {
    use barkeep_pomdp::bounds::BoundOptions;
    use barkeep_pomdp::delayed::delayed_upper_bound;
    use rand::Rng;
    for ((name, m), trials) in delayed_models().into_iter().zip([100_000, 500, 100]) {
        let without = SarsopConfig {
            delayed_upper: false,
            ..SarsopConfig::default()
        };
        let mut s0 = Sarsop::new(&m, without).unwrap();
        let s1 = Sarsop::new(&m, SarsopConfig::default()).unwrap();
        let (u0, u1) = (s0.stats().upper, s1.stats().upper);
        assert!(u1 < u0 - 1e-3, "{name}: {u1} is not below FIB's {u0}");
        // the lower bound of a solve without the delayed bound (Tiger's converged), at random beliefs
        let (_, lo, _) = solve(&mut s0, 1e-3, trials);
        assert!(
            lo <= u1 + 1e-9,
            "{name}: lower {lo} above the delayed bound {u1}"
        );
        let lower = s0.policy();
        let opts = BoundOptions {
            tolerance: 1e-6,
            max_iterations: 10_000,
            ..BoundOptions::default()
        };
        let d = delayed_upper_bound(&m, &opts, 1 << 28).unwrap();
        let mut rng = barkeep_pomdp::rng::rng_for(3, 0);
        let mut acc = Vec::new();
        for k in 0..300 {
            let mut b: Vec<f64> = (0..m.n_states())
                .map(|_| rng.random::<f64>().powi(1 + k % 6))
                .collect();
            let t: f64 = b.iter().sum();
            b.iter_mut().for_each(|x| *x /= t);
            let up = d.value(b.iter().copied().enumerate(), &mut acc);
            let lo = lower.value(&b);
            assert!(
                lo <= up + 1e-6,
                "{name}: lower {lo} above the delayed bound {up}"
            );
        }
    }
}

#[test]
fn the_refined_sawtooth_is_tighter_and_still_above_the_lower_bound() {
    use barkeep_pomdp_solvers::belief::{SparseBelief, Workspace};
    for ((name, m), trials) in delayed_models().into_iter().zip([30, 60, 60]) {
        let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
        solve(&mut s, 1e-9, trials);
        let mut refined = s.upper_bound().clone();
        let mut plain = refined.clone();
        plain.set_refine(false);
        // a lower bound from a longer solve without the delayed bound
        let mut lo = Sarsop::new(
            &m,
            SarsopConfig {
                delayed_upper: false,
                ..SarsopConfig::default()
            },
        )
        .unwrap();
        solve(&mut lo, 1e-4, 4 * trials);
        let lower = lo.policy();
        let mut ws = Workspace::new(&m);
        let mut frontier = vec![SparseBelief::from_dense(m.initial_belief())];
        let (mut checked, mut tighter) = (0, 0);
        for _depth in 0..3 {
            let mut next = Vec::new();
            for b in &frontier {
                for a in 0..m.n_actions() {
                    next.extend(ws.successors(&m, b, a).items.into_iter().map(|x| x.2));
                }
            }
            next.truncate(400);
            for b in &next {
                let (r, p) = (refined.value(b), plain.value(b));
                let low = lower.value(&b.to_dense(m.n_states()));
                assert!(r <= p + 1e-12, "{name}: refined {r} above the plain {p}");
                assert!(
                    r >= low - 1e-9,
                    "{name}: refined {r} below the lower bound {low}"
                );
                checked += 1;
                tighter += usize::from(r < p - 1e-9);
            }
            frontier = next;
        }
        // with two states the rest of a belief is a corner, where the base is no lower
        assert!(
            checked > 20 && (tighter > 0 || name == "tiger"),
            "{name}: {checked} beliefs, {tighter} tighter"
        );
    }
}

#[test]
fn rollouts_of_the_lower_bounds_policy_raise_it_at_equal_trials() {
    // The trials follow the upper bound; the rollouts back the lower bound up where its own
    // policy goes. At the same number of trials the lower bound must be higher with them, the
    // bounds must stay ordered, and the same seed must give the same bounds bit for bit.
    for (name, m) in [
        (
            "random 30",
            barkeep_pomdp::gen::random::random_pomdp(5, 30, 4, 5, 0.95).unwrap(),
        ),
        (
            "random 60",
            barkeep_pomdp::gen::random::random_pomdp(7, 60, 3, 6, 0.95).unwrap(),
        ),
    ] {
        let off = SarsopConfig {
            rollouts: false,
            ..SarsopConfig::default()
        };
        for trials in [50, 100, 200] {
            let (_, without) = bound_trace(&m, off, trials);
            let (trace, with) = bound_trace(&m, SarsopConfig::default(), trials);
            let (a, b) = (without.stats(), with.stats());
            assert!(
                b.lower > a.lower,
                "{name}, {trials} trials: lower bound {} with rollouts, {} without",
                b.lower,
                a.lower
            );
            assert!(b.lower <= b.upper, "{name}: {} > {}", b.lower, b.upper);
            assert_eq!(without.rollouts(), 0);
            assert!(with.rollouts() > 0, "{name}: no rollout ran");
            let (again, _) = bound_trace(&m, SarsopConfig::default(), trials);
            assert_eq!(trace, again, "{name}: the same seed gave other bounds");
        }
    }
}

#[test]
fn trials_that_draw_their_observation_are_seeded_and_bracket_the_same_optimum() {
    // Drawing the observation by its share of the gap changes which beliefs the trials reach,
    // not what a bound is: with and without the draws the bounds must bracket the same optimum,
    // the same seed must give the same bounds bit for bit, and another seed other trials.
    for (name, m, trials) in [
        ("tag", Builtin::Tag.build().unwrap(), 150),
        (
            "random 60",
            barkeep_pomdp::gen::random::random_pomdp(7, 60, 3, 6, 0.95).unwrap(),
            150,
        ),
    ] {
        let hsvi = SarsopConfig {
            sample_observations: false,
            ..SarsopConfig::default()
        };
        let (t0, s0) = bound_trace(&m, hsvi, trials);
        let (t1, s1) = bound_trace(&m, SarsopConfig::default(), trials);
        let (again, _) = bound_trace(&m, SarsopConfig::default(), trials);
        let other_seed = SarsopConfig {
            seed: 1,
            ..SarsopConfig::default()
        };
        let (t2, s2) = bound_trace(&m, other_seed, trials);
        assert_ne!(t0, t1, "{name}: the draws changed nothing");
        assert_eq!(t1, again, "{name}: the same seed gave other bounds");
        assert_ne!(t1, t2, "{name}: another seed gave the same trials");
        let bounds: Vec<(f64, f64)> = [&s0, &s1, &s2]
            .iter()
            .map(|s| (s.stats().lower, s.stats().upper))
            .collect();
        for &(lo, _) in &bounds {
            for &(_, hi) in &bounds {
                assert!(lo <= hi, "{name}: {bounds:?} do not share an optimum");
            }
        }
    }
}
