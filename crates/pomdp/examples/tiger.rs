//! Bounds and a simulated policy on Tiger: `cargo run -p barkeep-pomdp --example tiger`.

use barkeep_pomdp::prelude::*;

fn main() -> Result<()> {
    let tiger = Builtin::Tiger.build()?;
    let o = BoundOptions::default();
    let b0 = tiger.initial_belief();
    let lower = blind_lower_bound(&tiger, &o)?.policy.value(b0);
    let fib = fib_upper_bound(&tiger, &o)?.policy;
    println!(
        "blind lower bound {lower:.4}, FIB upper bound {:.4}",
        fib.value(b0)
    );
    let updater = ExactUpdater::new(&tiger);
    let r = evaluate(
        &tiger,
        |_| &fib,
        &updater,
        &EvalConfig {
            episodes: 2000,
            max_steps: 100,
            seed: 7,
        },
        &|| {},
    )?;
    println!(
        "the FIB policy earns {:.3} ± {:.3} (95% CI {:.3}..{:.3})",
        r.mean, r.std_error, r.ci95[0], r.ci95[1]
    );
    Ok(())
}
