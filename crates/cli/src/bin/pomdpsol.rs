//! `barkeep-pomdpsol`: APPL's `pomdpsol` command line on barkeep's SARSOP-class solver, for the
//! tools that call `pomdpsol` (pomdp_py's `sarsop()`, SARSOP.jl, scripts).
//!
//! `barkeep-pomdpsol [options] MODEL` with the model (`.pomdp` or `.pomdpx`) anywhere on the
//! line. It prints SARSOP's progress table and writes APPL `.policy` XML (`out.policy` unless
//! `--output` says otherwise, as APPL). Exit codes as `barkeep`'s: 0, 2 on bad input, 1 otherwise.

use std::path::PathBuf;

use barkeep_cli::cmd::solve::{self, Algo, ProgressFormat};
use barkeep_cli::fail::Fail;
use barkeep_cli::out;

const USAGE: &str = "usage: barkeep-pomdpsol [options] MODEL.pomdp|MODEL.pomdpx

APPL pomdpsol's options, on barkeep's SARSOP-class solver:
  --timeout S                   CPU seconds for the whole run (reading the model included)
  --memory MB                   memory budget (default: 90 % of the memory available)
  --precision P, -p P           target gap at the initial belief (default 1e-3)
  --output FILE, -o FILE        the policy file (default out.policy)
  --policy-interval S           also write the policy every S seconds
  --trial-improvement-factor F  each trial's target gap as a fraction of the current (default 0.5)
  --randomization, --fast       accepted with a warning: barkeep has no such variants
  -h, --help                    this text
  -V, --version                 the version";

/// What the command line says.
#[derive(Debug, Default, PartialEq)]
struct Options {
    model: Option<String>,
    timeout: Option<f64>,
    memory: Option<f64>,
    precision: Option<f64>,
    output: Option<PathBuf>,
    policy_interval: Option<f64>,
    trial_improvement_factor: Option<f64>,
    warnings: Vec<String>,
    help: bool,
    version: bool,
}

fn number(flag: &str, value: Option<String>) -> Result<f64, Fail> {
    let v = value.ok_or_else(|| Fail::input(format!("{flag} needs a value\n{USAGE}")))?;
    v.trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| Fail::input(format!("{flag}: `{v}` is not a number")))
}

/// Reads APPL-style arguments: `--flag value`, `--flag=value`, short `-o`/`-p`, the model
/// anywhere.
fn parse(args: impl IntoIterator<Item = String>) -> Result<Options, Fail> {
    let mut o = Options::default();
    let mut args = args.into_iter();
    while let Some(arg) = args.next() {
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (arg.clone(), None),
        };
        let mut value = || inline.clone().or_else(|| args.next());
        match flag.as_str() {
            "--timeout" => o.timeout = Some(number("--timeout", value())?),
            "--memory" => o.memory = Some(number("--memory", value())?),
            "--precision" | "-p" => o.precision = Some(number("--precision", value())?),
            "--policy-interval" => o.policy_interval = Some(number("--policy-interval", value())?),
            "--trial-improvement-factor" => {
                o.trial_improvement_factor = Some(number("--trial-improvement-factor", value())?)
            }
            "--output" | "-o" => {
                let v = value().ok_or_else(|| Fail::input(format!("{flag} needs a file name")))?;
                o.output = Some(PathBuf::from(v));
            }
            "--randomization" | "--fast" => o.warnings.push(format!(
                "{flag} is accepted and ignored: barkeep's solver has no such variant"
            )),
            "-h" | "--help" => o.help = true,
            "-V" | "--version" => o.version = true,
            f if f.starts_with('-') && f.len() > 1 => {
                return Err(Fail::input(format!(
                    "{f} is not an option barkeep-pomdpsol implements\n{USAGE}"
                )))
            }
            _ => {
                if let Some(first) = &o.model {
                    return Err(Fail::input(format!(
                        "two models given, `{first}` and `{arg}`; expected one\n{USAGE}"
                    )));
                }
                o.model = Some(arg);
            }
        }
    }
    Ok(o)
}

fn run(args: impl IntoIterator<Item = String>) -> Result<(), Fail> {
    let o = parse(args)?;
    if o.help {
        return out::println(USAGE);
    }
    if o.version {
        return out::println(format_args!(
            "barkeep-pomdpsol {} (barkeep's SARSOP-class solver with APPL pomdpsol's options)",
            env!("CARGO_PKG_VERSION")
        ));
    }
    for w in &o.warnings {
        out::note(format_args!("barkeep-pomdpsol: warning: {w}"));
    }
    let model = o
        .model
        .ok_or_else(|| Fail::input(format!("no model given\n{USAGE}")))?;
    solve::run_cmd(solve::Args {
        model,
        algo: Algo::Sarsop,
        timeout: o.timeout,
        precision: o.precision.unwrap_or(1e-3),
        memory: o.memory,
        iterations: None,
        output: Some(o.output.unwrap_or_else(|| PathBuf::from("out.policy"))),
        report: None,
        trial_improvement_factor: o.trial_improvement_factor.unwrap_or(0.5),
        no_belief_tree: false,
        no_action_pruning: false,
        no_observed_classes: false,
        predictor: false,
        delta_dominance: 0.0,
        lp_root: 0.0,
        no_delayed_upper: false,
        no_refined_sawtooth: false,
        no_rollouts: false,
        no_observation_sampling: false,
        seed: 0,
        progress: ProgressFormat::Table,
        policy_interval: o.policy_interval,
        policy_form: solve::PolicyForm::Auto,
        quiet: false,
    })
}

fn main() {
    if let Err(f) = run(std::env::args().skip(1)) {
        out::note(format_args!("barkeep-pomdpsol: {}", f.message));
        std::process::exit(f.code);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn appl_flags_read_with_the_model_anywhere() {
        let o = parse(args(
            "--timeout 5 tiger.pomdp --memory=512 -p 0.01 -o t.policy --fast",
        ))
        .unwrap();
        assert_eq!(o.model.as_deref(), Some("tiger.pomdp"));
        assert_eq!(
            (o.timeout, o.memory, o.precision),
            (Some(5.0), Some(512.0), Some(0.01))
        );
        assert_eq!(o.output, Some(PathBuf::from("t.policy")));
        assert_eq!(o.warnings.len(), 1);
        let o = parse(args(
            "m.pomdpx --trial-improvement-factor 0.3 --policy-interval 2",
        ))
        .unwrap();
        assert_eq!(o.trial_improvement_factor, Some(0.3));
        assert_eq!(o.policy_interval, Some(2.0));
    }

    #[test]
    fn what_it_does_not_implement_is_refused() {
        for bad in [
            "--lookahead no m.pomdp",
            "m.pomdp other.pomdp",
            "--timeout m.pomdp",
            "--timeout",
            "--precision x m.pomdp",
        ] {
            let e = parse(args(bad)).unwrap_err();
            assert_eq!(e.code, 2, "{bad}: {}", e.message);
        }
    }
}
