//! A written policy is worth its bound: the policy that takes the action of the best vector at
//! each belief, simulated, earns at least the lower bound the solver reported at the initial
//! belief (within the simulation's 95 % confidence interval). Belief-based pruning once broke
//! this: a RockSample 5,7 policy with a bound of 23.83 simulated to 19.2. On the built-ins small
//! enough, the policy's value is also bracketed exactly on the graph of the beliefs it reaches
//! (`online::belief_graph`), with no sampling noise.

mod common;

use barkeep_pomdp::belief::{update_belief, ExactUpdater};
use barkeep_pomdp::format::read_pomdp_file;
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::sim::{evaluate, EvalConfig};
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::executor::{run, StopConditions};
use barkeep_pomdp_solvers::pbvi::{Pbvi, PbviConfig};
use barkeep_pomdp_solvers::perseus::{Perseus, PerseusConfig};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;
use rand::Rng;

/// Runs `iterations` iterations; returns the reported lower bound and the policy.
fn solve(solver: &mut dyn Solver, iterations: u64) -> (f64, AlphaVectorPolicy) {
    let stop = StopConditions {
        precision: 1e-6,
        max_iterations: Some(iterations),
        ..Default::default()
    };
    let out = run(solver, &stop, &mut []).unwrap();
    (out.progress.stats.lower, solver.policy())
}

/// The policy's value over `episodes` episodes of `steps` steps, with its 95 % interval.
fn simulate(m: &TabularPomdp, policy: &AlphaVectorPolicy, episodes: usize) -> (f64, [f64; 2]) {
    // γ^steps · (the largest |reward| / (1 − γ)) below 1e-3 of a typical return
    let steps = ((1e-4f64).ln() / m.discount().ln()).ceil() as usize;
    let up = ExactUpdater::new(m);
    let cfg = EvalConfig {
        episodes,
        max_steps: steps.min(400),
        seed: 5,
    };
    let r = evaluate(m, |_| policy, &up, &cfg, &|| {}).unwrap();
    (r.mean, r.ci95)
}

fn check(name: &str, m: &TabularPomdp, solver: &mut dyn Solver, iterations: u64) {
    let (bound, policy) = solve(solver, iterations);
    let (mean, ci) = simulate(m, &policy, 400);
    eprintln!(
        "{name} ({}, {iterations} iterations): bound {bound:.4}, policy {mean:.4} [{:.4}, {:.4}]",
        solver.name(),
        ci[0],
        ci[1]
    );
    assert!(
        ci[1] >= bound,
        "{name}: the {} policy simulates to {mean:.4} [{:.4}, {:.4}], below its bound {bound:.4}",
        solver.name(),
        ci[0],
        ci[1]
    );
}

#[test]
fn sarsop_policies_are_worth_their_bounds_on_the_builtins() {
    for (name, m, iterations) in [
        ("tiger", Builtin::Tiger.build().unwrap(), 200),
        (
            "rocksample_4_4",
            Builtin::RockSample(4, 4).build().unwrap(),
            200,
        ),
        // the case that failed: 100 trials, bound 23.83, policy 19.2 before plans were kept closed
        (
            "rocksample_5_7",
            Builtin::RockSample(5, 7).build().unwrap(),
            100,
        ),
        ("tag", Builtin::Tag.build().unwrap(), 60),
    ] {
        let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
        check(name, &m, &mut s, iterations);
    }
}

#[test]
fn sarsop_policies_on_their_belief_graphs_are_worth_their_bounds_exactly() {
    use barkeep_pomdp::policy::LoadedPolicy;
    use barkeep_pomdp_solvers::online::belief_graph::{
        evaluate_on_beliefs, GraphConfig, PolicyDecision,
    };
    // the policy followed on its own belief graph: not a sample but a bracket of its value,
    // whose lower end (beliefs left out, below a reach of 1e-9, valued at the worst reward) must
    // reach the bound less the tail past the horizon; on the smaller models the graph is whole
    // and the value exact
    for (name, m, iterations, whole) in [
        ("tiger", Builtin::Tiger.build().unwrap(), 200, true),
        (
            "rocksample_4_4",
            Builtin::RockSample(4, 4).build().unwrap(),
            200,
            true,
        ),
        // the case that failed: 100 trials, bound 23.83, policy 19.2 before plans were kept closed
        (
            "rocksample_5_7",
            Builtin::RockSample(5, 7).build().unwrap(),
            100,
            true,
        ),
        ("tag", Builtin::Tag.build().unwrap(), 60, false),
    ] {
        let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
        let (bound, policy) = solve(&mut s, iterations);
        let cfg = GraphConfig {
            horizon: 400,
            ..GraphConfig::default()
        };
        let v =
            evaluate_on_beliefs(&m, &PolicyDecision(&LoadedPolicy::from(policy)), &cfg).unwrap();
        let (lo, hi) = m.reward_range();
        let tail = m.discount().powi(400) * lo.abs().max(hi.abs()) / (1.0 - m.discount());
        eprintln!(
            "{name}: bound {bound:.6}, the policy on its {} beliefs [{:.6}, {:.6}]",
            v.beliefs, v.lower, v.upper
        );
        assert_eq!(v.lower == v.upper, whole, "{name}: whole graph or not");
        assert!(
            v.lower >= bound - tail - 1e-9,
            "{name}: the policy is worth at least {:.6}, below its bound {bound:.6}",
            v.lower
        );
    }
}

#[test]
fn pbvi_and_perseus_policies_are_worth_their_bounds() {
    let m = Builtin::RockSample(5, 7).build().unwrap();
    let mut p = Pbvi::new(&m, PbviConfig::default()).unwrap();
    check("rocksample_5_7", &m, &mut p, 12);
    let mut q = Perseus::new(&m, PerseusConfig::default()).unwrap();
    check("rocksample_5_7", &m, &mut q, 12);
}

#[test]
fn shared_benchmark_policies_are_worth_their_bounds() {
    let Some(dir) = common::shared_benchmarks("shared_benchmark_policies_are_worth_their_bounds")
    else {
        return;
    };
    for (file, iterations) in [
        ("Tiger.pomdp", 200),
        ("RockSample_4_4.pomdp", 200),
        ("RockSample_5_5.pomdp", 100),
        ("RockSample_5_7.pomdp", 100),
        ("Hallway2.pomdp", 60),
        ("TagAvoid.pomdp", 60),
    ] {
        let m = read_pomdp_file(dir.join(file)).unwrap();
        let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
        check(file, &m, &mut s, iterations);
    }
}

/// The same for POMDPX models with fully observed variables, through the factored file: SARSOP's
/// policy written in APPL's factored form, read back with the model's factors and followed
/// directly. RockSample 7,8 starts in one robot cell; TagAvoid's robot starts anywhere, so its
/// first action comes from the rule for beliefs over several observed values.
#[test]
fn factored_pomdpx_policies_read_back_are_worth_their_bounds() {
    let Some(dir) =
        common::shared_benchmarks("factored_pomdpx_policies_read_back_are_worth_their_bounds")
    else {
        return;
    };
    for (file, iterations) in [("RockSample_7_8.pomdpx", 60), ("TagAvoid.pomdpx", 60)] {
        let path = dir.join(file);
        let text = std::fs::read(&path).unwrap();
        let m = barkeep_pomdp::format::read_pomdpx(&text, file).unwrap();
        let factors = m.state_factors().expect("fullyObs variables").clone();
        let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
        let (bound, flat) = solve(&mut s, iterations);
        let mut out = Vec::new();
        s.write_policy_factored(&mut out, file, &factors).unwrap();
        let xml = String::from_utf8(out).unwrap();
        let (read, _) =
            barkeep_pomdp::policy::read_policy_for(&xml, file, m.n_actions(), Some(&factors))
                .unwrap();
        let barkeep_pomdp::policy::LoadedPolicy::Factored(policy) = read else {
            panic!("{file}: the file was not read as factored");
        };
        // inside one observed value it acts and values as the flat policy does
        let mut rng = barkeep_pomdp::rng::rng_for(3, 0);
        for _ in 0..50 {
            let x = rng.random_range(0..factors.n_x());
            let mut b = vec![0.0; m.n_states()];
            for y in 0..factors.n_y() {
                b[factors.join(x, y)] = rng.random::<f64>();
            }
            let total: f64 = b.iter().sum();
            b.iter_mut().for_each(|p| *p /= total);
            let (i, v) = flat.best(&b);
            assert!(
                (policy.value(&b) - v).abs() <= 1e-9 * v.abs().max(1.0),
                "{file}"
            );
            let a = policy.action(&b);
            // the same action, or one whose vector ties there
            assert!(
                a == flat.vectors()[i].action
                    || (flat.action_values(&b)[a] - v).abs() <= 1e-9 * v.abs().max(1.0),
                "{file}: action {a} against {}",
                flat.vectors()[i].action
            );
        }
        let steps = ((1e-4f64).ln() / m.discount().ln()).ceil() as usize;
        let cfg = EvalConfig {
            episodes: 400,
            max_steps: steps.min(400),
            seed: 5,
        };
        let up = ExactUpdater::new(&m);
        let r = evaluate(&m, |_| &policy, &up, &cfg, &|| {}).unwrap();
        eprintln!(
            "{file} ({iterations} trials): bound {bound:.4}, factored policy {:.4} [{:.4}, {:.4}]",
            r.mean, r.ci95[0], r.ci95[1]
        );
        assert!(
            r.ci95[1] >= bound,
            "{file}: the factored policy simulates to {:.4} [{:.4}, {:.4}], below its bound {bound:.4}",
            r.mean,
            r.ci95[0],
            r.ci95[1]
        );
    }
}

/// The inequality behind the guarantee, checked where it is cheap: at any belief, the policy's
/// value function `V(b) = max_α α · b` is at most `R(b, a) + γ Σ_o P(o | b, a) V(b_ao)` for the
/// action `a` of the best vector. Pruning by beliefs alone breaks it away from the pruning beliefs.
#[test]
fn the_policy_value_function_is_a_bellman_floor() {
    let m = Builtin::RockSample(5, 7).build().unwrap();
    let mut s = Sarsop::new(&m, SarsopConfig::default()).unwrap();
    let (_, policy) = solve(&mut s, 100);
    // beliefs the policy reaches: simulate it and test every belief on the way
    let mut rng = barkeep_pomdp::rng::rng_for(9, 0);
    let mut worst = f64::INFINITY;
    for _ in 0..40 {
        let mut b = m.initial_belief().to_vec();
        for _ in 0..30 {
            let (i, v) = policy.best(&b);
            let a = policy.vectors()[i].action;
            // the posteriors of the possible observations, with their probabilities
            let posts: Vec<(f64, Vec<f64>)> = (0..m.n_observations())
                .filter_map(|o| {
                    let mut out = Vec::new();
                    update_belief(&m, &b, a, o, &mut out).ok().map(|p| (p, out))
                })
                .collect();
            let r: f64 = (0..m.n_states()).map(|s| b[s] * m.reward(s, a)).sum();
            let q = r + posts
                .iter()
                .map(|(p, post)| m.discount() * p * policy.value(post))
                .sum::<f64>();
            worst = worst.min(q - v);
            // move on along a sampled observation
            let mut u: f64 = rng.random();
            let mut next = posts[0].1.clone();
            for (p, post) in posts {
                if u < p {
                    next = post;
                    break;
                }
                u -= p;
            }
            b = next;
        }
    }
    assert!(worst >= -1e-6, "the Bellman inequality fails by {}", -worst);
}
