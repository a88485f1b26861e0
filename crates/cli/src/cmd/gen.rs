//! `barkeep gen tiger | tag | rocksample N K [-o FILE]`.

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
}

/// Runs `gen`.
pub fn run(a: Args) -> Result<(), Fail> {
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
