//! Parse times of the shared benchmark models: `cargo bench -p barkeep-pomdp --bench parse`.
//! Prints, per file, its size and the best and median of several reads (release build).

use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    if !dir.is_dir() {
        println!("SKIPPED: {} is absent", dir.display());
        return;
    }
    let files = [
        "Tiger.pomdp",
        "Hallway2.pomdp",
        "TagAvoid.pomdp",
        "RockSample_5_7.pomdp",
        "RockSample_7_8.pomdp",
    ];
    println!(
        "{:<24} {:>10} {:>10} {:>10} {:>8}",
        "file", "MB", "best s", "median s", "MB/s"
    );
    for f in files {
        let bytes = std::fs::read(dir.join(f)).expect("read");
        let mut times: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                let m = barkeep_pomdp::format::read_pomdp(&bytes, f).expect("parse");
                std::hint::black_box(&m);
                t.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        let mb = bytes.len() as f64 / 1e6;
        println!(
            "{:<24} {:>10.2} {:>10.4} {:>10.4} {:>8.0}",
            f,
            mb,
            times[0],
            times[3],
            mb / times[0]
        );
    }
}
