//! What a solver spends before its first trial, on the large built-in models and (when
//! `../shared/benchmarks` is there) APPL's RockSample 11,11 POMDPX file:
//! `cargo bench -p barkeep-pomdp --bench bounds`.
//!
//! Prints, per model, the best and median of five runs (seconds, release build) of building or
//! reading the model, the blind lower bound, the QMDP upper bound (the MDP values' sweeps) and the
//! fast informed bound. `BARKEEP_BENCHMARKS` names another model folder.

use std::path::PathBuf;
use std::time::Instant;

use barkeep_pomdp::bounds::{blind_lower_bound, fib_upper_bound, qmdp_upper_bound, BoundOptions};
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::TabularPomdp;

/// Best and median of five timings of `f`.
fn time<T>(mut f: impl FnMut() -> T) -> (f64, f64) {
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[0], times[2])
}

fn row(name: &str, build: &mut dyn FnMut() -> TabularPomdp) {
    let load = time(&mut *build);
    let m = build();
    // SARSOP's own tolerance for its starting bounds
    let opts = BoundOptions {
        tolerance: 1e-6,
        ..BoundOptions::default()
    };
    let blind = time(|| blind_lower_bound(&m, &opts).expect("blind"));
    let qmdp = time(|| qmdp_upper_bound(&m, &opts).expect("qmdp"));
    let fib = time(|| fib_upper_bound(&m, &opts).expect("fib"));
    let cell = |(best, median): (f64, f64)| format!("{best:.3} / {median:.3}");
    println!(
        "{:<28} {:>16} {:>16} {:>16} {:>16}",
        name,
        cell(load),
        cell(blind),
        cell(qmdp),
        cell(fib)
    );
}

fn main() {
    println!(
        "{:<28} {:>16} {:>16} {:>16} {:>16}",
        "model (best / median s)", "build or read", "blind", "qmdp", "fib"
    );
    for (name, b) in [
        ("rocksample_7_8", Builtin::RockSample(7, 8)),
        ("rocksample_11_11", Builtin::RockSample(11, 11)),
        ("rocksample_11_11_momdp", Builtin::RockSampleMomdp(11, 11)),
    ] {
        row(name, &mut || b.build().expect("built-in"));
    }
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    let file = dir.join("RockSample_11_11.pomdpx");
    match std::fs::read(&file) {
        Ok(bytes) => row("RockSample_11_11.pomdpx", &mut || {
            barkeep_pomdp::format::read_pomdpx(&bytes, "RockSample_11_11.pomdpx").expect("parse")
        }),
        Err(_) => println!("SKIPPED: {} is absent", file.display()),
    }
}
