//! `barkeep gen tiger | tag | rocksample N K [-o FILE] [--format pomdp|pomdpx]`,
//! `barkeep gen pour [--task T] [--glasses K] [--noise-mm S] [--config FILE.toml] [-o FILE]`, and
//! `barkeep convert MODEL [-o FILE] [--format pomdp|pomdpx]`.

use std::path::PathBuf;

use barkeep_pomdp::format::{write_pomdp_to, write_pomdpx_to};
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::TabularPomdp;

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
    /// The file format [default: from FILE's extension, `.pomdpx` or `.pomdp`; else pomdp].
    #[arg(long, value_enum)]
    pub format: Option<Format>,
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

/// The model file formats `gen` and `convert` write.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Cassandra's `.pomdp` text.
    Pomdp,
    /// APPL's POMDPX XML (one state, observation and action variable; costs written negated as
    /// rewards, rewards that depend on the outcome as their expectation).
    Pomdpx,
}

/// Arguments of `convert`.
#[derive(clap::Args, Debug)]
pub struct ConvertArgs {
    /// A .pomdp or POMDPX file, or a built-in model's name (tiger, tag, rocksample_N_K, and
    /// their mixed observability twins tag_momdp, rocksample_N_K_momdp).
    pub model: String,
    /// Write to FILE instead of stdout.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// The format to write [default: from FILE's extension, `.pomdp` or `.pomdpx`; else pomdpx].
    #[arg(long, value_enum)]
    pub format: Option<Format>,
}

impl Format {
    /// The format asked for, else the one the output's extension names, else `default`.
    fn chosen(asked: Option<Format>, output: Option<&std::path::Path>, default: Format) -> Format {
        let named = output
            .and_then(|p| p.extension())
            .and_then(|e| e.to_str())
            .and_then(|e| match e.to_ascii_lowercase().as_str() {
                "pomdp" => Some(Format::Pomdp),
                "pomdpx" => Some(Format::Pomdpx),
                _ => None,
            });
        asked.or(named).unwrap_or(default)
    }
}

/// Writes `m` in `format` to `output` (stdout when none), streamed; `id` names a POMDPX problem.
fn write_model(
    m: &TabularPomdp,
    format: Format,
    output: Option<&std::path::Path>,
    id: &str,
) -> Result<(), Fail> {
    let write = |w: &mut dyn std::io::Write| match format {
        Format::Pomdp => write_pomdp_to(w, m),
        Format::Pomdpx => write_pomdpx_to(w, m, id),
    };
    match output {
        Some(p) => barkeep_pomdp::io::write_with(p, write).map_err(Fail::pomdp),
        None => {
            let mut bytes = Vec::new();
            write(&mut bytes).map_err(|e| Fail::other(e.to_string()))?;
            crate::out::write_bytes(&bytes)
        }
    }
}

/// Runs `convert`.
pub fn convert(a: ConvertArgs) -> Result<(), Fail> {
    let m = super::load_model(&a.model)?;
    let id = std::path::Path::new(&a.model)
        .file_stem()
        .map_or(a.model.clone(), |s| s.to_string_lossy().into_owned());
    let format = Format::chosen(a.format, a.output.as_deref(), Format::Pomdpx);
    write_model(&m, format, a.output.as_deref(), &id)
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
    let format = Format::chosen(a.format, a.output.as_deref(), Format::Pomdp);
    write_model(&m, format, a.output.as_deref(), &a.model)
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
    let format = Format::chosen(a.format, a.output.as_deref(), Format::Pomdp);
    write_model(&d.pomdp, format, a.output.as_deref(), "pour")
}
