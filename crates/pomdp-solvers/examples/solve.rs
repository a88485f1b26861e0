//! Solve a model with the SARSOP-class solver and print the progress table:
//! `cargo run --release -p barkeep-pomdp-solvers --example solve -- [tiger|tag|rocksample_7_8|FILE] [seconds] [precision]`.

use barkeep_pomdp::format::read_pomdp_file;
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp_solvers::executor::{run, Observer, Progress, StopConditions};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;

struct Table(f64);
impl Observer for Table {
    fn observe(
        &mut self,
        p: &Progress,
        _: &dyn Solver,
        last: bool,
    ) -> barkeep_pomdp_solvers::Result<()> {
        if last || p.cpu_s >= self.0 {
            self.0 = p.cpu_s + 1.0;
            println!(
                "{:>8.2} {:>8} {:>9} {:>12.6} {:>12.6} {:>10.6} {:>7} {:>8}",
                p.cpu_s,
                p.stats.trials,
                p.stats.backups,
                p.stats.lower,
                p.stats.upper,
                p.gap,
                p.stats.alphas,
                p.stats.beliefs
            );
        }
        Ok(())
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("tiger", String::as_str);
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let precision: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1e-3);
    let m = match Builtin::from_name(name) {
        Some(b) => b.build().expect("model"),
        None => read_pomdp_file(name).expect("model"),
    };
    let mut s = Sarsop::new(
        &m,
        SarsopConfig {
            precision,
            ..SarsopConfig::default()
        },
    )
    .expect("solver");
    println!(
        "{:>8} {:>8} {:>9} {:>12} {:>12} {:>10} {:>7} {:>8}",
        "time", "trials", "backups", "lower", "upper", "gap", "alphas", "beliefs"
    );
    let stop = StopConditions {
        precision,
        timeout_cpu_s: Some(secs),
        ..Default::default()
    };
    let out = run(&mut s, &stop, &mut [&mut Table(0.0)]).expect("run");
    println!("termination: {:?}", out.termination);
}
