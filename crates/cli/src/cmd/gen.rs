//! `barkeep gen tiger | tag | rocksample N K [-o FILE]`, and
//! `barkeep gen pour [--task T] [--glasses K] [--noise-mm S] [--config FILE.toml] [-o FILE]`.

use std::path::PathBuf;

use barkeep_pomdp::format::write_pomdp;
use barkeep_pomdp::gen::Builtin;

use super::write_output;
use crate::fail::{Fail, InputContext};

/// Arguments of `gen`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// tiger, tag or rocksample.
    pub model: String,
    /// For rocksample: the grid side N and the number of rocks K.
    pub params: Vec<usize>,
    /// Write to FILE instead of stdout.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// For pour: match-first, equal-split or fixed-serving.
    #[arg(long)]
    pub task: Option<String>,
    /// For pour: the number of receivers.
    #[arg(long, value_name = "K")]
    pub glasses: Option<usize>,
    /// For pour: a level sensor with this σ in mm.
    #[arg(long, value_name = "SIGMA")]
    pub noise_mm: Option<f64>,
    /// For pour: a scenario file (TOML); the flags above override it.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// For pour: the discretisation.
    #[command(flatten)]
    pub tabular: super::pour::TabularArgs,
}

/// Runs `gen`.
pub fn run(a: Args) -> Result<(), Fail> {
    if a.model.eq_ignore_ascii_case("pour") {
        return pour(&a);
    }
    let builtin = match (a.model.to_ascii_lowercase().as_str(), a.params.as_slice()) {
        ("tiger", []) => Builtin::Tiger,
        ("tag", []) => Builtin::Tag,
        ("rocksample", [n, k]) => Builtin::RockSample(*n, *k),
        ("rocksample", _) => return Err(Fail::input("rocksample takes two numbers: the grid side N and the rock count K (e.g. `gen rocksample 7 8`)")),
        ("tiger" | "tag", _) => return Err(Fail::input(format!("{} takes no parameters", a.model))),
        (other, _) => return Err(Fail::input(format!("unknown model `{other}`: expected tiger, tag or rocksample N K"))),
    };
    let m = builtin.build().input()?;
    write_output(a.output.as_deref(), write_pomdp(&m).as_bytes())
}

/// The discretised latent-fill pouring POMDP.
fn pour(a: &Args) -> Result<(), Fail> {
    use barkeep_pour::latent::tabular::DiscretePour;
    use barkeep_pour::latent::{LatentPour, Sensor, TaskKind};
    if !a.params.is_empty() {
        return Err(Fail::input(
            "pour takes flags (--task, --glasses, --noise-mm, --config), not numbers",
        ));
    }
    let mut sc = match &a.config {
        Some(p) => barkeep_pour::scenario::load_scenario(p).map_err(Fail::pour)?,
        None => Default::default(),
    };
    if let Some(t) = &a.task {
        sc.task = TaskKind::from_name(t).map_err(Fail::pour)?;
    }
    if let Some(k) = a.glasses {
        sc.glasses = k;
    }
    if let Some(s) = a.noise_mm {
        sc.sensor = Sensor::Level { sigma_mm: s };
    }
    let model = LatentPour::new(sc).map_err(Fail::pour)?;
    let d = DiscretePour::new(&model, a.tabular.discretisation()?).map_err(Fail::pour)?;
    write_output(a.output.as_deref(), write_pomdp(&d.pomdp).as_bytes())
}
