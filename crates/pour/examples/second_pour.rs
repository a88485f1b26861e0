//! Decide the second pour after a first pour of 40.3° from a glass filled to 70 %, with the
//! paper's POMDP and Algorithms 1–4: `cargo run -p barkeep-pour --example second_pour`.

use barkeep_pour::paper::experiment::{decide_second_pour, ExperimentConfig};

fn main() -> Result<(), barkeep_pour::PourError> {
    let t = decide_second_pour(70.0, 40.3, &ExperimentConfig::default(), 0)?;
    println!(
        "first pour: {:.3}° poured {:.4} %",
        t.first_angle, t.first_poured
    );
    println!(
        "Algorithm 4 on the grid: {:.1}° pours {:.4} %",
        t.grid_angle, t.grid_poured
    );
    println!(
        "refined: {:.6}° pours {:.4} % (error {:.2e} %)",
        t.angle,
        t.poured,
        t.error_pct()
    );
    Ok(())
}
