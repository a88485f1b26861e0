//! A written policy is worth its bound: the policy that takes the action of the best vector at
//! each belief, simulated, earns at least the lower bound the solver reported at the initial
//! belief (within the simulation's 95 % confidence interval). Belief-based pruning once broke
//! this: a RockSample 5,7 policy with a bound of 23.83 simulated to 19.2.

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
