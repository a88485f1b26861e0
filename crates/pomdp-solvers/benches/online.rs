//! Online planner throughput: POMCP simulations per second on Tiger at depth 20, one thread.
//!
//! `cargo bench -p barkeep-pomdp-solvers --bench online` prints, for several budgets per search,
//! the median over repeated searches from the initial belief and over a 10-step episode that
//! keeps the tree between steps.

use std::time::Instant;

use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::rng::rng_for;
use barkeep_pomdp::{DiscreteActions, Generative};
use barkeep_pomdp_solvers::online::pomcp::{Pomcp, PomcpConfig};
use barkeep_pomdp_solvers::online::{Budget, UniformRollout};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let tiger = Builtin::Tiger.build().expect("Tiger builds");
    let rollout = UniformRollout::new(tiger.actions()).expect("actions");
    let config = |sims, seed| PomcpConfig {
        budget: Budget::Simulations(sims),
        exploration: 300.0,
        max_depth: 20,
        seed,
        ..Default::default()
    };
    println!("POMCP on Tiger, depth 20, uniform rollouts, one thread");
    println!(
        "{:>12} {:>8} {:>14} {:>12}",
        "sims/search", "repeats", "sims/s (median)", "tree nodes"
    );
    for (sims, repeats) in [(1_000u64, 200), (10_000, 50), (100_000, 11), (1_000_000, 3)] {
        let mut rates = Vec::new();
        let mut nodes = 0;
        for r in 0..repeats {
            let mut p = Pomcp::new(&tiger, config(sims, r), rollout.clone()).expect("planner");
            let t = Instant::now();
            let (_, info) = p.search().expect("search");
            rates.push(sims as f64 / t.elapsed().as_secs_f64());
            nodes = info.tree_nodes;
        }
        println!(
            "{sims:>12} {repeats:>8} {:>14.0} {nodes:>12}",
            median(rates)
        );
    }
    // an episode: search, act, observe, keep the subtree
    let mut rates = Vec::new();
    for r in 0..5 {
        let mut p = Pomcp::new(&tiger, config(100_000, r), rollout.clone()).expect("planner");
        let mut rng = rng_for(r, 99);
        let mut s = tiger.initial_state(&mut rng);
        let (mut sims, t) = (0u64, Instant::now());
        for _ in 0..10 {
            let (a, info) = p.search().expect("search");
            sims += info.simulations;
            let step = tiger.step(&s, &a, &mut rng);
            p.update(&a, &step.observation).expect("update");
            s = step.next_state;
        }
        rates.push(sims as f64 / t.elapsed().as_secs_f64());
    }
    println!(
        "episode of 10 steps at 100000 sims/step, tree kept: {:.0} sims/s (median of 5)",
        median(rates)
    );
}
