//! Decide the second pour after a first pour of 40.3° from a glass filled to 70 %, with the
//! paper's POMDP and Algorithms 1–4, the first receiver read through the sensor model:
//! `cargo run -p barkeep-pour --example second_pour`.

use barkeep_pour::paper::experiment::{decide_second_pour, ExperimentConfig, Models};

fn main() -> Result<(), barkeep_pour::PourError> {
    let cfg = ExperimentConfig::default();
    let models = Models::new(&cfg)?;
    for seed in 1..=3 {
        let t = decide_second_pour(70.0, 40.3, &cfg, &models, seed, 0)?;
        println!(
            "seed {seed}: first pour {:.3}° poured {:.4} %, read as {:.4} %",
            t.first_angle,
            t.first_poured,
            t.reading.unwrap_or(f64::NAN)
        );
        if let Some(s) = t.second {
            println!(
                "  Algorithm 4 on the grid: {:.1}°; refined: {:.6}° pours {:.4} % (error {:.3} %)",
                s.grid_angle,
                s.angle,
                s.poured,
                t.error_pct()
            );
        }
    }
    Ok(())
}
