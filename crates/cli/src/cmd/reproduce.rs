//! `barkeep reproduce [--out DIR]`: the seed paper's experiment, Table 1 and figures.

use std::path::PathBuf;

use barkeep_pour::paper::experiment::{ExperimentConfig, SecondPourCategory};
use barkeep_pour::paper::pomdp::TransitionReading;
use barkeep_pour::reproduce::{decision_count, run, table1_markdown, write_outputs};

use crate::fail::Fail;
use crate::progress::Progress;

/// The reading of Definition 5.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Transition {
    /// Uniform window around what the action pours (default).
    Window,
    /// Uniform below what the action pours (the literal `s' < a`).
    Below,
}

/// Which function the second pour follows.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum SecondPour {
    /// The initial level's category (default).
    Initial,
    /// The category of the level left after the first pour.
    Current,
}

/// Arguments of `reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder for table1.json, table1.md, fig1.png, fig2.png and summary.json.
    #[arg(long, default_value = "reproduce-out")]
    pub out: PathBuf,
    /// Seed of Algorithm 1's sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Step of the action grid the solver sees (degrees), in [0.1, 30].
    #[arg(long, default_value_t = 1.0)]
    pub action_step: f64,
    /// The reading of Definition 5.
    #[arg(long, value_enum, default_value = "window")]
    pub transition: Transition,
    /// Which pouring function the second pour follows.
    #[arg(long, value_enum, default_value = "initial")]
    pub second_pour: SecondPour,
    /// No progress bar and no table on stdout.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Runs `reproduce`.
pub fn run_cmd(a: Args) -> Result<(), Fail> {
    barkeep_pomdp::io::check_output_dir(&a.out).map_err(Fail::pomdp)?;
    if !(0.1..=30.0).contains(&a.action_step) {
        return Err(Fail::input(format!(
            "--action-step must be a number of degrees in [0.1, 30], found {:?}",
            a.action_step
        )));
    }
    let mut cfg = ExperimentConfig {
        seed: a.seed,
        ..ExperimentConfig::default()
    };
    cfg.pomdp.action_step_deg = a.action_step;
    cfg.pomdp.transition = match a.transition {
        Transition::Window => TransitionReading::SymmetricWindow,
        Transition::Below => TransitionReading::BelowPoured,
    };
    cfg.second_pour = match a.second_pour {
        SecondPour::Initial => SecondPourCategory::InitialLevel,
        SecondPour::Current => SecondPourCategory::CurrentLevel,
    };
    let n = decision_count(&cfg).map_err(Fail::pour)?;
    let progress = Progress::new(n as u64, "second pours", a.quiet);
    let r = run(&cfg, 100_000, &|| progress.tick()).map_err(Fail::pour)?;
    progress.finish();
    let files = write_outputs(&r, &a.out).map_err(Fail::pour)?;
    if !a.quiet {
        crate::out::println(table1_markdown(&r))?;
        for f in files {
            crate::out::println(format_args!("wrote {}", f.display()))?;
        }
    }
    Ok(())
}
