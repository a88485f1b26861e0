//! The pouring task from Python: `barkeep.pour.evaluate(...)` returns the figures
//! `barkeep pour --json` prints, for the same scenario, planner and seeds.

use barkeep_pour::latent::agents::{PlannerConfig, PlannerKind};
use barkeep_pour::latent::experiments::{run_planner, RunReport, RunSpec, REPORTING_SEED};
use barkeep_pour::latent::tabular::Discretisation;
use barkeep_pour::latent::world::{GeometricWorld, World};
use barkeep_pour::latent::{LatentPour, Scenario, Sensor, TaskKind};
use barkeep_pour::PourError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{interruptible, stop_requested, to_python, OrPy};

/// Runs `planner` on the pouring task `task` with `glasses` receivers for `episodes` episodes
/// from `seed` (reporting seeds start at 10⁶, the default), in the geometric world: the mean
/// error per receiver with its 95 % CI, the 95th percentile, the worst error, the pours and the
/// objective, as `barkeep pour --json` prints them. `config` is a scenario TOML file (as `pour
/// --config`); `noise_mm` the level sensor's noise; `time_per_step` the online planners' CPU
/// seconds per decision, instead of `simulations`.
#[pyfunction]
#[pyo3(name = "pour_evaluate", signature = (task = "equal-split", glasses = 2, planner = "greedy", episodes = 100, seed = REPORTING_SEED, config = None, noise_mm = None, particles = 2000, simulations = None, time_per_step = None, plan_pour_cost = None, sarsop_iterations = 200))]
#[allow(clippy::too_many_arguments)]
pub fn pour_evaluate<'py>(
    py: Python<'py>,
    task: &str,
    glasses: usize,
    planner: &str,
    episodes: usize,
    seed: u64,
    config: Option<std::path::PathBuf>,
    noise_mm: Option<f64>,
    particles: usize,
    simulations: Option<u64>,
    time_per_step: Option<f64>,
    plan_pour_cost: Option<f64>,
    sarsop_iterations: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let mut sc = match &config {
        Some(p) => barkeep_pour::scenario::load_scenario(p).or_py()?,
        None => Scenario::default(),
    };
    sc.task = TaskKind::from_name(task).or_py()?;
    sc.glasses = glasses;
    if let Some(s) = noise_mm {
        if !(s > 0.0 && s <= 50.0) {
            return Err(PyValueError::new_err(format!(
                "noise_mm must be in (0, 50], found {s}"
            )));
        }
        sc.sensor = Sensor::Level { sigma_mm: s };
    }
    sc.validate().or_py()?;
    if !(1..=10_000_000).contains(&episodes) {
        return Err(PyValueError::new_err(format!(
            "episodes must be 1 to 10^7, found {episodes}"
        )));
    }
    if !(1..=10_000_000).contains(&sarsop_iterations) {
        return Err(PyValueError::new_err(format!(
            "sarsop_iterations must be 1 to 10^7, found {sarsop_iterations}"
        )));
    }
    let kind = PlannerKind::from_name(planner).or_py()?;
    let defaults = PlannerConfig::default();
    let spec = RunSpec {
        config: PlannerConfig {
            particles,
            simulations: simulations.unwrap_or(defaults.simulations),
            rollout_simulations: simulations,
            time_per_step_s: time_per_step,
            plan_pour_cost,
            ..defaults
        },
        episodes,
        first_seed: seed,
        sarsop_iterations,
        discretisation: Discretisation::default(),
        relative_precision: None,
        max_episodes: episodes,
        model_error_ml: 0.0,
    };
    spec.config.validate().or_py()?;
    let world_model = LatentPour::new(sc.clone()).or_py()?;
    let run_sc = sc.clone();
    let run_spec = spec.clone();
    let (summary, info) = interruptible(py, move || {
        // the geometric world; once a signal asked to stop, the episodes still to come fail
        let world = |v0: f64, _seed: u64| -> barkeep_pour::Result<Box<dyn World + '_>> {
            if stop_requested() {
                return Err(PourError::invalid("run", "interrupted"));
            }
            Ok(Box::new(GeometricWorld::new(&world_model, v0)))
        };
        run_planner(&run_sc, kind, &run_spec, Some(&world), &|| {})
    })?
    .or_py()?;
    to_python(py, &RunReport::new(&sc, kind, &spec, &summary, &info))
}
