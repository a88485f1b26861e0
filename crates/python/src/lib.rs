//! # barkeep-python
//!
//! The extension module `barkeep._barkeep`, which the Python package `barkeep`
//! (`python/barkeep/__init__.py`) re-exports: models (`Model`, `load`), offline solvers
//! (`solve`, `Policy`), evaluation with confidence intervals (`evaluate`,
//! `evaluate_planner`), exact and particle beliefs, online planners on tabular models
//! (`Planner`) and on generative models written in Python (`PythonPomcp`), and the pouring
//! task (`pour::pour_evaluate`).
//!
//! Long calls release the GIL and run on a worker thread while the calling thread checks for
//! signals every 20 ms: Ctrl-C stops the work at its next check (an iteration of a solver, an
//! episode of an evaluation) and raises `KeyboardInterrupt`. Errors on the caller's data are
//! `ValueError`s, failures of the machine (files, I/O) `OSError`s, with the library's message.
#![warn(missing_docs)]

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock};
use std::time::Duration;

use barkeep_pomdp::belief::{update_belief, ParticleBelief, ParticleFilter, Updater};
use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::policy::{AlphaVector, AlphaVectorPolicy};
use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::sim::{evaluate_agents, BeliefAgent, EvalConfig};
use barkeep_pomdp::{Generative, PomdpError, TabularPomdp};
use barkeep_pomdp_solvers::online::evaluate::{
    evaluate_online, make_planner, BoxedSearch, LeafName, OnlineConfig, PlannerName,
};
use barkeep_pomdp_solvers::online::pomcp::{Pomcp, PomcpConfig};
use barkeep_pomdp_solvers::online::{Budget, UniformRollout};
use barkeep_pomdp_solvers::solve::{Algorithm, SolveConfig};
use barkeep_pomdp_solvers::SolverError;
use barkeep_pour::PourError;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rand::{Rng, RngCore, SeedableRng};

mod pour;

// ---------------------------------------------------------------------------------------------
// errors and interruption

/// An error of the libraries, as Python sees it.
trait ToPy {
    fn to_py(self) -> PyErr;
}

impl ToPy for PomdpError {
    fn to_py(self) -> PyErr {
        match self {
            PomdpError::Io { .. } => PyOSError::new_err(self.to_string()),
            // a filter that lost every particle: the belief, not the caller's data
            PomdpError::ParticleDepletion { .. } => PyRuntimeError::new_err(self.to_string()),
            // an impossible observation is one the caller passed
            _ => PyValueError::new_err(self.to_string()),
        }
    }
}

impl ToPy for SolverError {
    fn to_py(self) -> PyErr {
        match self {
            SolverError::Pomdp(e) => e.to_py(),
            e if e.is_bad_input() => PyValueError::new_err(e.to_string()),
            e => PyRuntimeError::new_err(e.to_string()),
        }
    }
}

impl ToPy for PourError {
    fn to_py(self) -> PyErr {
        if self.is_bad_input() {
            PyValueError::new_err(self.to_string())
        } else {
            PyRuntimeError::new_err(self.to_string())
        }
    }
}

/// Maps a library result into a Python one.
trait OrPy<T> {
    fn or_py(self) -> PyResult<T>;
}

impl<T, E: ToPy> OrPy<T> for Result<T, E> {
    fn or_py(self) -> PyResult<T> {
        self.map_err(ToPy::to_py)
    }
}

/// Set when the caller's thread saw a signal: the running work stops at its next check.
static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));

fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// The check the solvers' long steps make.
fn cancel() -> Cancel {
    Cancel(Some(stop_requested))
}

/// Runs `work` on a worker thread with the GIL released, checking the caller's signals every
/// 20 ms; on a signal (Ctrl-C) the work is asked to stop, joined, and the signal's exception
/// (`KeyboardInterrupt`) raised.
fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    STOP.store(false, Ordering::SeqCst);
    py.detach(|| {
        std::thread::scope(|scope| {
            let handle = scope.spawn(work);
            let mut signal = None;
            while !handle.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        STOP.store(true, Ordering::SeqCst);
                        signal = Some(e);
                    }
                }
            }
            let out = handle
                .join()
                .map_err(|_| PyRuntimeError::new_err("barkeep: the computation panicked"));
            match signal {
                Some(e) => Err(e),
                None => out,
            }
        })
    })
}

/// The error an evaluation's remaining episodes end with once a signal stopped it.
fn interrupted() -> PomdpError {
    PomdpError::invalid("run", "interrupted")
}

/// A serialisable value as a Python object (through JSON: dicts, lists, numbers, strings).
fn to_python<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

// ---------------------------------------------------------------------------------------------
// models

/// A tabular POMDP: states, actions and observations numbered from 0.
#[pyclass(module = "barkeep._barkeep", frozen)]
pub struct Model {
    inner: Arc<TabularPomdp>,
}

fn names(given: Option<&[String]>, n: usize, label: impl Fn(usize) -> String) -> Vec<String> {
    match given {
        Some(g) => g.to_vec(),
        None => (0..n).map(label).collect(),
    }
}

#[pymethods]
impl Model {
    /// Number of states.
    #[getter]
    fn n_states(&self) -> usize {
        self.inner.n_states()
    }
    /// Number of actions.
    #[getter]
    fn n_actions(&self) -> usize {
        self.inner.n_actions()
    }
    /// Number of observations.
    #[getter]
    fn n_observations(&self) -> usize {
        self.inner.n_observations()
    }
    /// The discount factor.
    #[getter]
    fn discount(&self) -> f64 {
        self.inner.discount()
    }
    /// The states' names (their numbers when the file gives none).
    #[getter]
    fn states(&self) -> Vec<String> {
        let m = &self.inner;
        names(m.state_names(), m.n_states(), |s| m.state_label(s))
    }
    /// The actions' names.
    #[getter]
    fn actions(&self) -> Vec<String> {
        let m = &self.inner;
        names(m.action_names(), m.n_actions(), |a| m.action_label(a))
    }
    /// The observations' names.
    #[getter]
    fn observations(&self) -> Vec<String> {
        let m = &self.inner;
        names(m.observation_names(), m.n_observations(), |o| {
            m.observation_label(o)
        })
    }
    /// The initial belief, one probability per state.
    #[getter]
    fn initial_belief<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.initial_belief().to_vec())
    }
    /// The expected immediate reward of action `a` in state `s`.
    fn reward(&self, s: usize, a: usize) -> PyResult<f64> {
        self.check(Some(s), Some(a), None)?;
        Ok(self.inner.reward(s, a))
    }
    /// `T(s, a, ·)`: the distribution of the next state.
    fn transition<'py>(
        &self,
        py: Python<'py>,
        s: usize,
        a: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.check(Some(s), Some(a), None)?;
        let row = dense_row(self.inner.transition(a), s, self.inner.n_states());
        Ok(PyArray1::from_vec(py, row))
    }
    /// `O(a, s', ·)`: the distribution of the observation after action `a` lands in `s2`.
    fn observation<'py>(
        &self,
        py: Python<'py>,
        a: usize,
        s2: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.check(Some(s2), Some(a), None)?;
        let row = dense_row(self.inner.observation(a), s2, self.inner.n_observations());
        Ok(PyArray1::from_vec(py, row))
    }
    /// A state drawn from the initial belief with `seed`.
    fn sample_initial(&self, seed: u64) -> usize {
        self.inner.initial_state(&mut rng_for(seed, 0))
    }
    /// One step of the world from state `s` with action `a`, drawn with `seed`:
    /// `(next_state, observation, reward, terminal)`.
    fn step(&self, s: usize, a: usize, seed: u64) -> PyResult<(usize, usize, f64, bool)> {
        self.check(Some(s), Some(a), None)?;
        let st = self.inner.step(&s, &a, &mut rng_for(seed, 0));
        Ok((st.next_state, st.observation, st.reward, st.terminal))
    }
    /// Writes the model as a Cassandra `.pomdp` file (atomically; never over a non-regular file).
    fn write(&self, path: std::path::PathBuf) -> PyResult<()> {
        barkeep_pomdp::format::write_pomdp_file(&self.inner, path).or_py()
    }
    /// The model as Cassandra `.pomdp` text.
    fn to_pomdp(&self) -> String {
        barkeep_pomdp::format::write_pomdp(&self.inner)
    }
    fn __repr__(&self) -> String {
        format!(
            "Model(states={}, actions={}, observations={}, discount={})",
            self.inner.n_states(),
            self.inner.n_actions(),
            self.inner.n_observations(),
            self.inner.discount()
        )
    }
}

impl Model {
    fn check(&self, s: Option<usize>, a: Option<usize>, o: Option<usize>) -> PyResult<()> {
        let m = &self.inner;
        for (what, v, n) in [
            ("state", s, m.n_states()),
            ("action", a, m.n_actions()),
            ("observation", o, m.n_observations()),
        ] {
            if let Some(v) = v.filter(|&v| v >= n) {
                return Err(PyValueError::new_err(format!(
                    "{what} {v} out of range: the model has {n}"
                )));
            }
        }
        Ok(())
    }

    fn belief(&self, b: &[f64]) -> PyResult<()> {
        let n = self.inner.n_states();
        if b.len() != n {
            return Err(PyValueError::new_err(format!(
                "a belief of {} entries for {n} states",
                b.len()
            )));
        }
        let sum: f64 = b.iter().sum();
        if b.iter().any(|p| !(p.is_finite() && *p >= 0.0)) || (sum - 1.0).abs() > 1e-6 {
            return Err(PyValueError::new_err(format!(
                "a belief must be probabilities summing to 1 (the sum is {sum})"
            )));
        }
        Ok(())
    }
}

/// Row `i` of a sparse matrix of `n` columns, dense.
fn dense_row(m: &barkeep_pomdp::SparseMatrix, i: usize, n: usize) -> Vec<f64> {
    let mut row = vec![0.0; n];
    for (j, p) in m.row_iter(i) {
        row[j] = p;
    }
    row
}

/// A search's diagnostics (simulations, wall seconds, deepest node) as a dict.
fn search_dict<'py>(
    py: Python<'py>,
    last: Option<(u64, f64, usize)>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    last.map(|(n, s, d)| {
        let out = PyDict::new(py);
        out.set_item("simulations", n)?;
        out.set_item("wall_s", s)?;
        out.set_item("max_depth", d)?;
        Ok(out)
    })
    .transpose()
}

/// The most bytes a model file may have (1 GiB), checked before it is read.
const MODEL_CAP: u64 = 1 << 30;

/// Loads a `.pomdp` or POMDPX file, or a built-in model by name (`tiger`, `tag`,
/// `rocksample_N_K`, and their mixed observability twins `tag_momdp`, `rocksample_N_K_momdp`).
#[pyfunction]
fn load(py: Python<'_>, name: String) -> PyResult<Model> {
    let m = interruptible(py, move || {
        barkeep_pomdp::format::load_model(&name, MODEL_CAP)
    })?;
    Ok(Model {
        inner: Arc::new(m.or_py()?),
    })
}

/// Parses Cassandra `.pomdp` or POMDPX text (`name` is what error messages call it).
#[pyfunction]
#[pyo3(signature = (text, name = "<text>"))]
fn parse(text: &str, name: &str) -> PyResult<Model> {
    let bytes = text.as_bytes();
    let m = if barkeep_pomdp::format::looks_like_xml(bytes) {
        barkeep_pomdp::format::read_pomdpx(bytes, name)
    } else {
        barkeep_pomdp::format::read_pomdp(bytes, name)
    }
    .or_py()?;
    Ok(Model { inner: Arc::new(m) })
}

// ---------------------------------------------------------------------------------------------
// policies and solvers

/// An alpha-vector policy: `value(b) = max_i α_i · b`, its action that of the maximising vector.
#[pyclass(module = "barkeep._barkeep", frozen)]
pub struct Policy {
    inner: Arc<AlphaVectorPolicy>,
    report: Option<Py<PyAny>>,
}

#[pymethods]
impl Policy {
    /// The vectors, one row per vector (NumPy, vectors × states).
    #[getter]
    fn alphas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .inner
            .vectors()
            .iter()
            .map(|v| v.values.clone())
            .collect();
        if rows.is_empty() {
            return Ok(PyArray2::zeros(py, [0, self.inner.n_states()], false));
        }
        PyArray2::from_vec2(py, &rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    /// Each vector's action.
    #[getter]
    fn actions(&self) -> Vec<usize> {
        self.inner.vectors().iter().map(|v| v.action).collect()
    }
    /// What the solver reported (bounds, gap, time, why it stopped), or None for a policy read
    /// from a file.
    #[getter]
    fn report(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.report.as_ref().map(|r| r.clone_ref(py))
    }
    /// The value at `belief` (a list or NumPy array of probabilities).
    fn value(&self, belief: Vec<f64>) -> PyResult<f64> {
        self.check(&belief)?;
        Ok(self.inner.value(&belief))
    }
    /// The action at `belief`.
    fn action(&self, belief: Vec<f64>) -> PyResult<usize> {
        self.check(&belief)?;
        Ok(self.inner.action(&belief))
    }
    /// Writes the policy as APPL `.policy` XML (what `pomdpsol` writes and pomdp_py reads).
    #[pyo3(signature = (path, model_name = "model"))]
    fn write(&self, path: std::path::PathBuf, model_name: &str) -> PyResult<()> {
        barkeep_pomdp::policy::write_policy_file(&self.inner, model_name, path).or_py()
    }
    fn __len__(&self) -> usize {
        self.inner.vectors().len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Policy({} vectors over {} states)",
            self.inner.vectors().len(),
            self.inner.n_states()
        )
    }
}

impl Policy {
    fn check(&self, b: &[f64]) -> PyResult<()> {
        if b.len() != self.inner.n_states() {
            return Err(PyValueError::new_err(format!(
                "a belief of {} entries for a policy over {} states",
                b.len(),
                self.inner.n_states()
            )));
        }
        Ok(())
    }
}

/// Builds a policy from vectors (rows of `alphas`) and their actions.
#[pyfunction]
fn policy_from_alphas(
    alphas: Vec<Vec<f64>>,
    actions: Vec<usize>,
    n_actions: usize,
) -> PyResult<Policy> {
    if alphas.len() != actions.len() {
        return Err(PyValueError::new_err(format!(
            "{} vectors and {} actions",
            alphas.len(),
            actions.len()
        )));
    }
    let n = alphas.first().map_or(0, Vec::len);
    let vectors = alphas
        .into_iter()
        .zip(actions)
        .map(|(values, action)| AlphaVector { action, values })
        .collect();
    let p = AlphaVectorPolicy::new(n, n_actions, vectors).or_py()?;
    Ok(Policy {
        inner: Arc::new(p),
        report: None,
    })
}

/// Reads an APPL `.policy` file for `model`.
#[pyfunction]
fn read_policy(model: &Model, path: std::path::PathBuf) -> PyResult<Policy> {
    let p = barkeep_pomdp::policy::read_policy_file(&path, model.inner.n_actions()).or_py()?;
    if p.n_states() != model.inner.n_states() {
        return Err(PyValueError::new_err(format!(
            "{}: the policy's vectors have {} entries, the model has {} states",
            path.display(),
            p.n_states(),
            model.inner.n_states()
        )));
    }
    Ok(Policy {
        inner: Arc::new(p),
        report: None,
    })
}

fn positive(what: &str, v: Option<f64>) -> PyResult<()> {
    match v {
        Some(x) if !(x > 0.0 && x <= 1e9) => Err(PyValueError::new_err(format!(
            "{what} must be a number in (0, 1e9], found {x}"
        ))),
        _ => Ok(()),
    }
}

/// Solves `model` offline: `algo` is sarsop, perseus, pbvi, qmdp, fib or blind; the run stops at
/// a gap of `precision` at the initial belief, after `timeout` CPU seconds or `iterations`, or
/// near `memory` MB, whichever comes first. The policy carries the solver's report.
#[pyfunction]
#[pyo3(signature = (model, algo = "sarsop", timeout = None, precision = 1e-3, iterations = None, memory = None, seed = 0))]
#[allow(clippy::too_many_arguments)]
fn solve(
    py: Python<'_>,
    model: &Model,
    algo: &str,
    timeout: Option<f64>,
    precision: f64,
    iterations: Option<u64>,
    memory: Option<f64>,
    seed: u64,
) -> PyResult<Policy> {
    positive("timeout", timeout)?;
    positive("precision", Some(precision))?;
    positive("memory", memory)?;
    let algorithm = Algorithm::from_name(algo).or_py()?;
    let config = SolveConfig {
        algorithm,
        precision,
        // PBVI's and Perseus's gap may never close: without a limit they stop after 60 s
        timeout_cpu_s: match (timeout, iterations, algorithm) {
            (None, None, Algorithm::Perseus | Algorithm::Pbvi) => Some(60.0),
            (t, _, _) => t,
        },
        max_iterations: iterations,
        memory_mb: memory,
        seed,
        interrupt: Some(STOP.clone()),
        cancel: cancel(),
        ..SolveConfig::default()
    };
    let m = model.inner.clone();
    let (policy, report) =
        interruptible(py, move || barkeep_pomdp_solvers::solve(&config, &m))?.or_py()?;
    Ok(Policy {
        inner: Arc::new(policy),
        report: Some(to_python(py, &report)?.unbind()),
    })
}

// ---------------------------------------------------------------------------------------------
// evaluation

fn eval_config(
    model: &TabularPomdp,
    episodes: usize,
    seed: u64,
    steps: Option<usize>,
) -> PyResult<EvalConfig> {
    if !(1..=10_000_000).contains(&episodes) {
        return Err(PyValueError::new_err(format!(
            "episodes must be 1 to 10^7, found {episodes}"
        )));
    }
    let max_steps =
        steps.unwrap_or_else(|| barkeep_pomdp::sim::default_episode_length(model.discount()));
    if !(1..=1_000_000).contains(&max_steps) {
        return Err(PyValueError::new_err(format!(
            "steps must be 1 to 10^6, found {max_steps}"
        )));
    }
    Ok(EvalConfig {
        episodes,
        max_steps,
        seed,
    })
}

/// Runs `policy` on `model` for `episodes` episodes from `seed` (episode `i` uses stream `i`, the
/// same at any thread count), following the exact belief: the mean discounted return, its
/// standard error and Student-t 95 % CI, the steps.
#[pyfunction]
#[pyo3(signature = (model, policy, episodes = 1000, seed = 0, steps = None))]
fn evaluate<'py>(
    py: Python<'py>,
    model: &Model,
    policy: &Policy,
    episodes: usize,
    seed: u64,
    steps: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = eval_config(&model.inner, episodes, seed, steps)?;
    if policy.inner.n_states() != model.inner.n_states() {
        return Err(PyValueError::new_err(format!(
            "the policy's vectors have {} entries, the model has {} states",
            policy.inner.n_states(),
            model.inner.n_states()
        )));
    }
    let (m, p) = (model.inner.clone(), policy.inner.clone());
    let r = interruptible(py, move || {
        let updater = barkeep_pomdp::belief::ExactUpdater::new(&m);
        evaluate_agents(
            &*m,
            |_| {
                if stop_requested() {
                    return Err(interrupted());
                }
                Ok(BeliefAgent::new(&*p, &updater))
            },
            &cfg,
            &|| {},
        )
    })?
    .or_py()?;
    to_python(py, &r)
}

/// The checked settings of an online planner; `exploration` defaults to `default_exploration`.
#[allow(clippy::too_many_arguments)]
fn online_config(
    default_exploration: f64,
    planner: &str,
    simulations: u64,
    time_per_step: Option<f64>,
    depth: usize,
    exploration: Option<f64>,
    particles: usize,
    rollout: &str,
    seed: u64,
) -> PyResult<OnlineConfig> {
    if !(1..=1_000_000_000).contains(&simulations) {
        return Err(PyValueError::new_err(format!(
            "simulations must be 1 to 10^9, found {simulations}"
        )));
    }
    if let Some(t) = time_per_step {
        if !(t > 0.0 && t <= 600.0) {
            return Err(PyValueError::new_err(format!(
                "time_per_step must be CPU seconds in (0, 600], found {t}"
            )));
        }
    }
    if !(1..=10_000).contains(&depth) {
        return Err(PyValueError::new_err(format!(
            "depth must be 1 to 10^4, found {depth}"
        )));
    }
    if !(1..=10_000_000).contains(&particles) {
        return Err(PyValueError::new_err(format!(
            "particles must be 1 to 10^7, found {particles}"
        )));
    }
    if let Some(x) = exploration {
        if !(x.is_finite() && (0.0..=1e12).contains(&x)) {
            return Err(PyValueError::new_err(format!(
                "exploration must be a number in [0, 1e12], found {x}"
            )));
        }
    }
    Ok(OnlineConfig {
        planner: PlannerName::from_name(planner).or_py()?,
        rollout: LeafName::from_name(rollout).or_py()?,
        depth,
        exploration: exploration.unwrap_or(default_exploration),
        budget: match time_per_step {
            Some(t) => Budget::CpuTime(Duration::from_secs_f64(t)),
            None => Budget::Simulations(simulations),
        },
        particles,
        scenarios: 500,
        lambda: 0.0,
        lazy_lower: false,
        default_policy: None,
        seed,
    })
}

/// Runs an online planner (`pomcp`, `pomcpow`, `pft` or `despot`) on `model` over `episodes` episodes:
/// the returns with their CI, and the search rate. The budget per step is `simulations`, or
/// `time_per_step` CPU seconds when given.
#[pyfunction]
#[pyo3(signature = (model, planner = "pomcp", episodes = 100, seed = 0, steps = None, simulations = 10_000, time_per_step = None, depth = 20, exploration = None, particles = 1000, rollout = "mdp"))]
#[allow(clippy::too_many_arguments)]
fn evaluate_planner<'py>(
    py: Python<'py>,
    model: &Model,
    planner: &str,
    episodes: usize,
    seed: u64,
    steps: Option<usize>,
    simulations: u64,
    time_per_step: Option<f64>,
    depth: usize,
    exploration: Option<f64>,
    particles: usize,
    rollout: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = eval_config(&model.inner, episodes, seed, steps)?;
    let online = online_config(
        OnlineConfig::for_model(&model.inner).exploration,
        planner,
        simulations,
        time_per_step,
        depth,
        exploration,
        particles,
        rollout,
        seed,
    )?;
    let m = model.inner.clone();
    let run = interruptible(py, move || {
        // a signal ends the episodes still to come: each ends at its first step
        if stop_requested() {
            return Err(SolverError::Pomdp(interrupted()));
        }
        evaluate_online(&m, &online, &cfg, &|| {})
    })?
    .or_py()?;
    to_python(py, &run)
}

// ---------------------------------------------------------------------------------------------
// beliefs

/// The exact Bayes update of `belief` after `action` and `observation`.
#[pyfunction]
fn update_belief_exact<'py>(
    py: Python<'py>,
    model: &Model,
    belief: Vec<f64>,
    action: usize,
    observation: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    model.belief(&belief)?;
    model.check(None, Some(action), Some(observation))?;
    let mut out = Vec::new();
    update_belief(&model.inner, &belief, action, observation, &mut out).or_py()?;
    Ok(PyArray1::from_vec(py, out))
}

/// A weighted particle belief over a model's states.
#[pyclass(module = "barkeep._barkeep")]
pub struct Particles {
    model: Arc<TabularPomdp>,
    n: usize,
    belief: ParticleBelief<usize>,
    rng: SimRng,
}

#[pymethods]
impl Particles {
    /// `n` particles drawn from the model's initial belief with `seed`.
    #[new]
    #[pyo3(signature = (model, n = 1000, seed = 0))]
    fn new(model: &Model, n: usize, seed: u64) -> PyResult<Self> {
        if !(1..=10_000_000).contains(&n) {
            return Err(PyValueError::new_err(format!(
                "particles must be 1 to 10^7, found {n}"
            )));
        }
        let mut rng = rng_for(seed, 0);
        let m = model.inner.clone();
        let belief = ParticleFilter::new(&*m, n)
            .or_py()?
            .initial_belief(&mut rng)
            .or_py()?;
        Ok(Particles {
            model: m,
            n,
            belief,
            rng,
        })
    }
    /// The particles' states.
    #[getter]
    fn states(&self) -> Vec<usize> {
        self.belief.particles.clone()
    }
    /// Their weights (summing to one).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.belief.weights.clone())
    }
    /// The belief as a distribution over the model's states.
    fn distribution<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut b = vec![0.0; self.model.n_states()];
        for (s, w) in self.belief.particles.iter().zip(&self.belief.weights) {
            b[*s] += w;
        }
        PyArray1::from_vec(py, b)
    }
    /// The particle filter's update after `action` and `observation` (reweighting, resampling
    /// when the effective size falls, regenerating when no particle explains the observation).
    fn update(&mut self, action: usize, observation: usize) -> PyResult<()> {
        let m = &self.model;
        if action >= m.n_actions() || observation >= m.n_observations() {
            return Err(PyValueError::new_err(format!(
                "action {action} or observation {observation} out of range ({} actions, {} observations)",
                m.n_actions(),
                m.n_observations()
            )));
        }
        let filter = ParticleFilter::new(&**m, self.n).or_py()?;
        self.belief = filter
            .update(&self.belief, &action, &observation, &mut self.rng)
            .or_py()?;
        Ok(())
    }
    fn __len__(&self) -> usize {
        self.belief.particles.len()
    }
}

// ---------------------------------------------------------------------------------------------
// online planners on tabular models

self_cell::self_cell!(
    struct PlannerCell {
        owner: Arc<TabularPomdp>,
        #[not_covariant]
        dependent: BoxedSearchOf,
    }
);

type BoxedSearchOf<'m> = BoxedSearch<'m>;

/// An online planner on a tabular model — POMCP, POMCPOW or PFT, which keep their trees between
/// steps, or DESPOT (500 scenarios, no regularisation), which builds its tree at every search:
/// `search()` gives the next action, `update(action, observation)` moves the belief on.
#[pyclass(module = "barkeep._barkeep", unsendable)]
pub struct Planner {
    cell: PlannerCell,
    rng: SimRng,
    last: Option<(u64, f64, usize)>,
}

#[pymethods]
impl Planner {
    /// A planner on `model`: `planner` is pomcp, pomcpow, pft or despot; the budget per search is
    /// `simulations`, or `time_per_step` CPU seconds when given.
    #[new]
    #[pyo3(signature = (model, planner = "pomcp", simulations = 10_000, time_per_step = None, depth = 20, exploration = None, particles = 1000, rollout = "mdp", seed = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        model: &Model,
        planner: &str,
        simulations: u64,
        time_per_step: Option<f64>,
        depth: usize,
        exploration: Option<f64>,
        particles: usize,
        rollout: &str,
        seed: u64,
    ) -> PyResult<Self> {
        let o = online_config(
            OnlineConfig::for_model(&model.inner).exploration,
            planner,
            simulations,
            time_per_step,
            depth,
            exploration,
            particles,
            rollout,
            seed,
        )?;
        let cell =
            PlannerCell::try_new(model.inner.clone(), |m| make_planner(m, &o, seed)).or_py()?;
        Ok(Planner {
            cell,
            rng: rng_for(seed, 7),
            last: None,
        })
    }
    /// Searches from the current belief and returns the action.
    fn search(&mut self, py: Python<'_>) -> PyResult<usize> {
        let rng = &mut self.rng;
        let (a, info) = py
            .detach(|| self.cell.with_dependent_mut(|_, p| p.search(rng)))
            .or_py()?;
        self.last = Some((info.simulations, info.wall_s, info.max_depth));
        Ok(a)
    }
    /// Moves the planner on by the action taken and the observation received.
    fn update(&mut self, action: usize, observation: usize) -> PyResult<()> {
        let m = self.cell.borrow_owner().clone();
        if action >= m.n_actions() || observation >= m.n_observations() {
            return Err(PyValueError::new_err(format!(
                "action {action} or observation {observation} out of range"
            )));
        }
        let rng = &mut self.rng;
        self.cell
            .with_dependent_mut(|_, p| p.observe(action, observation, rng))
            .or_py()
    }
    /// The last search's simulations, wall seconds and deepest node: a dict.
    #[getter]
    fn last_search<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        search_dict(py, self.last)
    }
}

// ---------------------------------------------------------------------------------------------
// generative models written in Python

/// The random numbers a Python model's `initial_state(rng)` and `step(s, a, rng)` draw from:
/// `random()`, `randint(a, b)`, `normal(mu, sigma)` and `choice(seq)`, seeded by the planner.
#[pyclass(module = "barkeep._barkeep")]
pub struct Random {
    rng: SimRng,
}

#[pymethods]
impl Random {
    /// A generator seeded with `seed`.
    #[new]
    #[pyo3(signature = (seed = 0))]
    fn new(seed: u64) -> Self {
        Random {
            rng: SimRng::seed_from_u64(seed),
        }
    }
    /// A float in [0, 1).
    fn random(&mut self) -> f64 {
        self.rng.random()
    }
    /// An integer in [a, b], both included.
    fn randint(&mut self, a: i64, b: i64) -> PyResult<i64> {
        if a > b {
            return Err(PyValueError::new_err(format!(
                "randint({a}, {b}): empty range"
            )));
        }
        Ok(self.rng.random_range(a..=b))
    }
    /// A normal draw.
    #[pyo3(signature = (mu = 0.0, sigma = 1.0))]
    fn normal(&mut self, mu: f64, sigma: f64) -> f64 {
        let z: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut self.rng);
        mu + sigma * z
    }
    /// An element of a non-empty sequence.
    fn choice<'py>(&mut self, seq: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let n = seq.len()?;
        if n == 0 {
            return Err(PyValueError::new_err("choice from an empty sequence"));
        }
        seq.get_item(self.rng.random_range(0..n))
    }
}

/// A state of a Python model (any Python object).
#[derive(Debug)]
struct PyState(Py<PyAny>);

impl Clone for PyState {
    fn clone(&self) -> Self {
        Python::attach(|py| PyState(self.0.clone_ref(py)))
    }
}

/// An observation of a Python model, compared with Python's `==`.
struct PyObs(Py<PyAny>);

impl Clone for PyObs {
    fn clone(&self) -> Self {
        Python::attach(|py| PyObs(self.0.clone_ref(py)))
    }
}

impl PartialEq for PyObs {
    fn eq(&self, other: &Self) -> bool {
        Python::attach(|py| self.0.bind(py).eq(other.0.bind(py)).unwrap_or(false))
    }
}

impl std::fmt::Debug for PyObs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        Python::attach(|py| write!(f, "{}", self.0.bind(py)))
    }
}

/// A generative model written in Python: an object with `actions` (a list), `discount`,
/// `initial_state(rng)` and `step(state, action, rng) -> (next_state, observation, reward[,
/// terminal])`. The first Python error is kept and raised once the search ends (the step that
/// raised ends its simulation).
struct PyModel {
    obj: Py<PyAny>,
    actions: Vec<Py<PyAny>>,
    discount: f64,
    error: std::cell::RefCell<Option<PyErr>>,
    steps: std::cell::Cell<u64>,
}

impl PyModel {
    fn keep(&self, e: PyErr) {
        self.error.borrow_mut().get_or_insert(e);
    }

    fn rng(py: Python<'_>, rng: &mut (impl RngCore + ?Sized)) -> PyResult<Py<Random>> {
        Py::new(
            py,
            Random {
                rng: SimRng::seed_from_u64(rng.next_u64()),
            },
        )
    }
}

impl Generative for PyModel {
    type State = Option<PyState>;
    type Action = usize;
    type Observation = Option<PyObs>;

    fn discount(&self) -> f64 {
        self.discount
    }

    fn initial_state<R: Rng + ?Sized>(&self, rng: &mut R) -> Self::State {
        Python::attach(|py| {
            let r = Self::rng(py, rng)?;
            self.obj
                .bind(py)
                .call_method1("initial_state", (r,))
                .map(|s| s.unbind())
        })
        .map_err(|e| self.keep(e))
        .ok()
        .map(PyState)
    }

    fn step<R: Rng + ?Sized>(
        &self,
        state: &Self::State,
        action: &usize,
        rng: &mut R,
    ) -> barkeep_pomdp::Step<Self::State, Self::Observation> {
        self.steps.set(self.steps.get() + 1);
        let failed = barkeep_pomdp::Step {
            next_state: None,
            observation: None,
            reward: 0.0,
            terminal: true,
        };
        let Some(s) = state else { return failed };
        let out = Python::attach(|py| -> PyResult<_> {
            let r = Self::rng(py, rng)?;
            let a = self.actions[*action].bind(py);
            let t = self
                .obj
                .bind(py)
                .call_method1("step", (s.0.bind(py), a, r))?;
            let t = t.cast_into::<PyTuple>().map_err(|_| {
                PyValueError::new_err(
                    "step() must return (next_state, observation, reward[, terminal])",
                )
            })?;
            if !(3..=4).contains(&t.len()) {
                return Err(PyValueError::new_err(format!(
                    "step() returned {} values: expected (next_state, observation, reward[, terminal])",
                    t.len()
                )));
            }
            let reward: f64 = t.get_item(2)?.extract()?;
            if !reward.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "step() returned the reward {reward}"
                )));
            }
            let terminal = if t.len() == 4 {
                t.get_item(3)?.is_truthy()?
            } else {
                false
            };
            Ok((
                t.get_item(0)?.unbind(),
                t.get_item(1)?.unbind(),
                reward,
                terminal,
            ))
        });
        match out {
            Ok((s2, o, reward, terminal)) => barkeep_pomdp::Step {
                next_state: Some(PyState(s2)),
                observation: Some(PyObs(o)),
                reward,
                terminal,
            },
            Err(e) => {
                self.keep(e);
                failed
            }
        }
    }

    fn is_terminal(&self, state: &Self::State) -> bool {
        state.is_none()
    }
}

impl barkeep_pomdp::DiscreteActions for PyModel {
    fn actions(&self) -> Vec<usize> {
        (0..self.actions.len()).collect()
    }
}

self_cell::self_cell!(
    struct PyPomcpCell {
        owner: PyModel,
        #[not_covariant]
        dependent: PyPomcpOf,
    }
);

type PyPomcpOf<'m> = Pomcp<'m, PyModel, UniformRollout<usize>>;

/// POMCP on a generative model written in Python (uniformly random rollouts): the search calls
/// the model's `step` from Rust, so it runs with the GIL held.
#[pyclass(module = "barkeep._barkeep", unsendable)]
pub struct PythonPomcp {
    cell: PyPomcpCell,
    last: Option<(u64, f64, usize)>,
}

#[pymethods]
impl PythonPomcp {
    /// POMCP on `model` (see the class's doc): `simulations` per search, or `time_per_step` CPU
    /// seconds; `particles` initial states; UCB1's `exploration` constant.
    #[new]
    #[pyo3(signature = (model, simulations = 1000, time_per_step = None, depth = 20, exploration = 1.0, particles = 1000, seed = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: Py<PyAny>,
        simulations: u64,
        time_per_step: Option<f64>,
        depth: usize,
        exploration: f64,
        particles: usize,
        seed: u64,
    ) -> PyResult<Self> {
        let b = model.bind(py);
        let actions: Vec<Py<PyAny>> = b
            .getattr("actions")?
            .try_iter()?
            .map(|a| a.map(|a| a.unbind()))
            .collect::<PyResult<_>>()?;
        if actions.is_empty() {
            return Err(PyValueError::new_err("the model has no actions"));
        }
        let discount: f64 = b.getattr("discount")?.extract()?;
        if !(0.0..=1.0).contains(&discount) {
            return Err(PyValueError::new_err(format!(
                "discount must be in [0, 1], found {discount}"
            )));
        }
        let o = online_config(
            exploration,
            "pomcp",
            simulations,
            time_per_step,
            depth,
            Some(exploration),
            particles,
            "uniform",
            seed,
        )?;
        let owner = PyModel {
            obj: model,
            actions,
            discount,
            error: Default::default(),
            steps: Default::default(),
        };
        let n = owner.actions.len();
        let config = PomcpConfig {
            max_depth: o.depth,
            exploration: o.exploration,
            budget: o.budget,
            initial_particles: o.particles,
            seed,
            ..Default::default()
        };
        let cell = PyPomcpCell::try_new(owner, |m| {
            let rollout = UniformRollout::new((0..n).collect())?;
            Pomcp::new(m, config, rollout)
        })
        .or_py()?;
        let e = cell.borrow_owner().error.borrow_mut().take();
        if let Some(e) = e {
            return Err(e);
        }
        Ok(PythonPomcp { cell, last: None })
    }
    /// Searches from the current belief and returns the action (an element of `model.actions`).
    fn search(&mut self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let (a, info) = self.cell.with_dependent_mut(|_, p| p.search()).or_py()?;
        let m = self.cell.borrow_owner();
        if let Some(e) = m.error.borrow_mut().take() {
            return Err(e);
        }
        self.last = Some((info.simulations, info.wall_s, info.max_depth));
        Ok(m.actions[a].clone_ref(py))
    }
    /// Moves the root by the action taken (its index in `model.actions`, or the action itself)
    /// and the observation received.
    fn update(
        &mut self,
        py: Python<'_>,
        action: Py<PyAny>,
        observation: Py<PyAny>,
    ) -> PyResult<()> {
        let m = self.cell.borrow_owner();
        let a = match m
            .actions
            .iter()
            .position(|x| x.bind(py).eq(action.bind(py)).unwrap_or(false))
        {
            Some(i) => i,
            None => {
                return Err(PyValueError::new_err(
                    "the action is not one of model.actions",
                ))
            }
        };
        let o = Some(PyObs(observation));
        self.cell
            .with_dependent_mut(|_, p| p.update(&a, &o))
            .or_py()?;
        let m = self.cell.borrow_owner();
        if let Some(e) = m.error.borrow_mut().take() {
            return Err(e);
        }
        Ok(())
    }
    /// The model's steps simulated so far (every search's and update's).
    #[getter]
    fn steps(&self) -> u64 {
        self.cell.borrow_owner().steps.get()
    }
    /// The last search's simulations, wall seconds and deepest node.
    #[getter]
    fn last_search<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        search_dict(py, self.last)
    }
}

// ---------------------------------------------------------------------------------------------

/// The extension module.
#[pymodule]
fn _barkeep(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<Policy>()?;
    m.add_class::<Particles>()?;
    m.add_class::<Planner>()?;
    m.add_class::<Random>()?;
    m.add_class::<PythonPomcp>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(parse, m)?)?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(read_policy, m)?)?;
    m.add_function(wrap_pyfunction!(policy_from_alphas, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_planner, m)?)?;
    m.add_function(wrap_pyfunction!(update_belief_exact, m)?)?;
    m.add_function(wrap_pyfunction!(pour::pour_evaluate, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
