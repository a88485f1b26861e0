//! `barkeep reproduce [--out DIR]`: the seed paper's experiment, Table 1 and figures.

use std::path::PathBuf;

use barkeep_pour::paper::algorithms::FindActionReading;
use barkeep_pour::paper::experiment::{ExperimentConfig, SecondPourCategory};
use barkeep_pour::paper::pomdp::{StateGrid, TransitionReading};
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

/// The reading of Algorithm 4.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum FindAction {
    /// The action of highest value, as the prose says (default).
    Argmax,
    /// As printed: prev_action_value is never updated, so the last action of positive value.
    Literal,
}

/// Arguments of `reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder for table1.json, table1.md, summary.json, fig1.png, fig2.png and distribution.png.
    #[arg(long, default_value = "reproduce-out")]
    pub out: PathBuf,
    /// The first seed: seed S + j reads the first receivers and samples Algorithm 1's beliefs
    /// of the j-th run of the sweep.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How many seeds, in [1, 100000].
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub seeds: u64,
    /// Step of the action grid the solver sees (degrees), in [0.1, 30].
    #[arg(long, default_value_t = 1.0)]
    pub action_step: f64,
    /// Cut the receiver's level into this many equal states (the paper hints at 23), in
    /// [2, 100000]; the default is cells of 0.2 %.
    #[arg(long, value_parser = clap::value_parser!(u64).range(2..=100_000))]
    pub state_levels: Option<u64>,
    /// Centre the state cells on the true first pour (the answer) instead of tiling from 0.
    #[arg(long)]
    pub anchored: bool,
    /// Keep Algorithm 4's grid angle (no continuous refinement).
    #[arg(long)]
    pub no_refine: bool,
    /// Pours that follow the second one (Algorithm 3's stages), in [0, 20].
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=20))]
    pub stages_after: u64,
    /// The reading of Definition 5.
    #[arg(long, value_enum, default_value = "window")]
    pub transition: Transition,
    /// Which pouring function the second pour follows.
    #[arg(long, value_enum, default_value = "initial")]
    pub second_pour: SecondPour,
    /// The reading of Algorithm 4.
    #[arg(long, value_enum, default_value = "argmax")]
    pub find_action: FindAction,
    /// The circular run: the exact first pour, cells anchored at it (θ₂ = θ₁ by construction).
    #[arg(long)]
    pub consistency_check: bool,
    /// Skip the rows of the paper's discretisations and readings in table1.md.
    #[arg(long)]
    pub no_variants: bool,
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
    let mut cfg = if a.consistency_check {
        ExperimentConfig::consistency_check()
    } else {
        ExperimentConfig::default()
    };
    cfg.seed = a.seed;
    cfg.seeds = a.seeds as usize;
    cfg.anchored |= a.anchored;
    cfg.refine = !a.no_refine;
    cfg.stages_after = a.stages_after as usize;
    cfg.pomdp.action_step_deg = a.action_step;
    if let Some(n) = a.state_levels {
        cfg.pomdp.grid = StateGrid::Levels(n as usize);
    }
    cfg.pomdp.transition = match a.transition {
        Transition::Window => TransitionReading::SymmetricWindow,
        Transition::Below => TransitionReading::BelowPoured,
    };
    cfg.second_pour = match a.second_pour {
        SecondPour::Initial => SecondPourCategory::InitialLevel,
        SecondPour::Current => SecondPourCategory::CurrentLevel,
    };
    cfg.find_action = match a.find_action {
        FindAction::Argmax => FindActionReading::Argmax,
        FindAction::Literal => FindActionReading::Literal,
    };
    cfg.validate().map_err(Fail::pour)?;
    let variants = !a.no_variants;
    let n = decision_count(&cfg, variants).map_err(Fail::pour)?;
    let progress = Progress::new(n as u64, "second pours", a.quiet);
    let r = run(&cfg, variants, 100_000, &|| progress.tick()).map_err(Fail::pour)?;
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
