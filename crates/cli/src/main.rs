//! `barkeep`: read, generate, solve and evaluate POMDPs from the command line.
//!
//! Exit codes: 0 on success, 2 on bad input (with one clear message on stderr), 1 otherwise.

use barkeep_cli::fail::Fail;
use barkeep_cli::{cmd, out};
use clap::{Parser, Subcommand};

/// barkeep — deciding under a hidden variable.
#[derive(Parser, Debug)]
#[command(name = "barkeep", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print a model's sizes, discount and value convention.
    Info(cmd::info::Args),
    /// Write a built-in model (tiger, tag, rocksample N K, pour) as a .pomdp or POMDPX file.
    Gen(cmd::gen::Args),
    /// Write a model (a .pomdp or POMDPX file, or a built-in) as a .pomdp or POMDPX file.
    Convert(cmd::gen::ConvertArgs),
    /// Compute a policy and its bounds.
    Solve(cmd::solve::Args),
    /// Simulate a policy (or plan online with POMCP) and report the mean discounted return with a
    /// 95 % confidence interval.
    Eval(cmd::eval::Args),
    /// Pour into K glasses with a hidden fill: run seeded episodes of one planner (or --sweep).
    Pour(cmd::pour::Args),
    /// One pour in the rapier3d particle scene (or the paper's Figure 3): counts, frames, GIF.
    #[cfg(feature = "sim")]
    PourSim(cmd::sim::PourSimArgs),
    /// Sweep fill × angle in the particle scene and fit the pouring models to it.
    #[cfg(feature = "sim")]
    Calibrate(cmd::sim::CalibrateArgs),
    /// Reproduce the seed paper: its experiment, Table 1, the accuracy figure and Figures 1–2.
    Reproduce(cmd::reproduce::Args),
}

fn run(cli: Cli) -> Result<(), Fail> {
    match cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Gen(a) => cmd::gen::run(a),
        Command::Convert(a) => cmd::gen::convert(a),
        Command::Solve(a) => cmd::solve::run_cmd(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Reproduce(a) => cmd::reproduce::run_cmd(a),
        Command::Pour(a) => cmd::pour::run(a),
        #[cfg(feature = "sim")]
        Command::PourSim(a) => cmd::sim::pour_sim(a),
        #[cfg(feature = "sim")]
        Command::Calibrate(a) => cmd::sim::calibrate(a),
    }
}

fn main() {
    let cli = Cli::parse();
    if let Err(f) = run(cli) {
        out::note(format_args!("barkeep: {}", f.message));
        std::process::exit(f.code);
    }
}
