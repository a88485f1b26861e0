//! One simulation standard, written once, and seeded evaluation over many episodes.
//!
//! [`run_env_episode`] is the one episode loop, over an [`Environment`]: a [`Generative`] model
//! with its state ([`ModelEnv`], what [`run_episode`] runs) or a stateful simulator. What acts in
//! it is an [`Agent`]: an online planner
//! that keeps its own belief, or a [`Policy`] on the beliefs of an [`Updater`]
//! ([`BeliefAgent`], which [`simulate`] and [`evaluate`] build).
//!
//! Each step checks for a terminal state before acting, then adds `γ^t · r` to the return.
//! Episode `i` of an evaluation draws its generator from `(seed, i)` and the returns are summed in
//! episode order, so the figures are the same at any thread count.

use rayon::prelude::*;
use serde::Serialize;

use crate::belief::Updater;
use crate::error::{PomdpError, Result};
use crate::model::Generative;
use crate::policy::Policy;
use crate::rng::{rng_for, SimRng};

/// What one episode gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Episode {
    /// `Σ γ^t r_t`.
    pub discounted_return: f64,
    /// `Σ r_t`.
    pub undiscounted_return: f64,
    /// Steps taken.
    pub steps: usize,
}

/// Something that acts and is told what happened: an online planner keeps its own belief this
/// way, and a [`Policy`] with an [`Updater`] is one through [`BeliefAgent`].
pub trait Agent<A, O> {
    /// What can go wrong while acting or updating (the kernel's errors among them).
    type Error: From<PomdpError>;
    /// The next action. Randomised agents may draw from `rng`.
    fn act(&mut self, rng: &mut SimRng) -> std::result::Result<A, Self::Error>;
    /// `action` was taken and `observation` seen (not called after a terminal step).
    fn observe(
        &mut self,
        action: &A,
        observation: &O,
        rng: &mut SimRng,
    ) -> std::result::Result<(), Self::Error>;
}

impl<A, O, G: Agent<A, O> + ?Sized> Agent<A, O> for Box<G> {
    type Error = G::Error;

    fn act(&mut self, rng: &mut SimRng) -> std::result::Result<A, Self::Error> {
        (**self).act(rng)
    }

    fn observe(
        &mut self,
        action: &A,
        observation: &O,
        rng: &mut SimRng,
    ) -> std::result::Result<(), Self::Error> {
        (**self).observe(action, observation, rng)
    }
}

/// The belief an updater keeps over an episode, drawn from its initial belief when first needed.
pub struct TrackedBelief<U: Updater> {
    updater: U,
    belief: Option<U::Belief>,
}

impl<U: Updater> TrackedBelief<U> {
    /// Tracks the beliefs of `updater`, from its initial belief.
    pub fn new(updater: U) -> Self {
        TrackedBelief {
            updater,
            belief: None,
        }
    }

    /// The current belief (the initial one, drawn from `rng`, until the first update).
    pub fn current(&mut self, rng: &mut SimRng) -> Result<&U::Belief> {
        let belief = self.take(rng)?;
        Ok(self.belief.insert(belief))
    }

    /// Moves the belief on by `action` and `observation` (on an error it stays as it was).
    pub fn update(
        &mut self,
        action: &U::Action,
        observation: &U::Observation,
        rng: &mut SimRng,
    ) -> Result<()> {
        let belief = self.take(rng)?;
        match self.updater.update(&belief, action, observation, rng) {
            Ok(next) => {
                self.belief = Some(next);
                Ok(())
            }
            Err(e) => {
                self.belief = Some(belief);
                Err(e)
            }
        }
    }

    /// The belief, moved out (the initial one when there is none yet).
    fn take(&mut self, rng: &mut SimRng) -> Result<U::Belief> {
        match self.belief.take() {
            Some(b) => Ok(b),
            None => self.updater.initial_belief(rng),
        }
    }
}

/// A policy on the beliefs an updater keeps, as an [`Agent`]. Its initial belief is drawn at the
/// first action, after the episode's initial state.
pub struct BeliefAgent<P, U: Updater> {
    policy: P,
    belief: TrackedBelief<U>,
}

impl<P, U: Updater> BeliefAgent<P, U> {
    /// `policy` acting on the beliefs `updater` computes.
    pub fn new(policy: P, updater: U) -> Self {
        BeliefAgent {
            policy,
            belief: TrackedBelief::new(updater),
        }
    }
}

impl<P, U> Agent<U::Action, U::Observation> for BeliefAgent<P, U>
where
    U: Updater,
    P: Policy<U::Belief, Action = U::Action>,
{
    type Error = PomdpError;

    fn act(&mut self, rng: &mut SimRng) -> Result<U::Action> {
        let belief = self.belief.current(rng)?;
        Ok(self.policy.action(belief, rng))
    }

    fn observe(
        &mut self,
        action: &U::Action,
        observation: &U::Observation,
        rng: &mut SimRng,
    ) -> Result<()> {
        self.belief.update(action, observation, rng)
    }
}

/// What one step of an [`Environment`] gave the agent.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvStep<O> {
    /// What the agent sees.
    pub observation: O,
    /// The reward of the step.
    pub reward: f64,
    /// Whether the episode is over.
    pub terminal: bool,
}

/// A world an agent acts in, holding its own hidden state: a [`Generative`] model with its state
/// ([`ModelEnv`]), or a stateful simulator (a physics scene) that cannot be stepped from a copied
/// state. [`run_env_episode`] is the one loop over either.
pub trait Environment {
    /// The actions it takes.
    type Action;
    /// What it shows.
    type Observation;
    /// What can go wrong in a step (the kernel's errors among them).
    type Error: From<PomdpError>;
    /// The discount of its rewards.
    fn discount(&self) -> f64;
    /// Whether the episode is over.
    fn is_terminal(&self) -> bool;
    /// Takes `action`; `rng` draws the step's randomness.
    fn step(
        &mut self,
        action: &Self::Action,
        rng: &mut SimRng,
    ) -> std::result::Result<EnvStep<Self::Observation>, Self::Error>;
}

/// A [`Generative`] model and its current state, as an [`Environment`].
pub struct ModelEnv<'m, M: Generative> {
    model: &'m M,
    state: M::State,
}

impl<'m, M: Generative> ModelEnv<'m, M> {
    /// An episode of `model` from an initial state drawn from `rng`.
    pub fn new(model: &'m M, rng: &mut SimRng) -> Self {
        let state = model.initial_state(rng);
        ModelEnv { model, state }
    }

    /// An episode of `model` from `state`.
    pub fn from_state(model: &'m M, state: M::State) -> Self {
        ModelEnv { model, state }
    }

    /// The hidden state.
    pub fn state(&self) -> &M::State {
        &self.state
    }
}

impl<M: Generative> Environment for ModelEnv<'_, M> {
    type Action = M::Action;
    type Observation = M::Observation;
    type Error = PomdpError;

    fn discount(&self) -> f64 {
        self.model.discount()
    }

    fn is_terminal(&self) -> bool {
        self.model.is_terminal(&self.state)
    }

    fn step(&mut self, action: &M::Action, rng: &mut SimRng) -> Result<EnvStep<M::Observation>> {
        let step = self.model.step(&self.state, action, rng);
        self.state = step.next_state;
        Ok(EnvStep {
            observation: step.observation,
            reward: step.reward,
            terminal: step.terminal,
        })
    }
}

/// Runs one episode of at most `max_steps` steps of `agent` in `env`: each step checks for the
/// end before acting, then adds `γ^t · r` to the return; the agent is not told what a terminal
/// step showed.
pub fn run_env_episode<E, G>(
    env: &mut E,
    agent: &mut G,
    max_steps: usize,
    rng: &mut SimRng,
) -> std::result::Result<Episode, G::Error>
where
    E: Environment,
    G: Agent<E::Action, E::Observation>,
    G::Error: From<E::Error>,
{
    let gamma = env.discount();
    let mut ep = Episode {
        discounted_return: 0.0,
        undiscounted_return: 0.0,
        steps: 0,
    };
    let mut weight = 1.0;
    while ep.steps < max_steps {
        if env.is_terminal() {
            break;
        }
        let action = agent.act(rng)?;
        let step = env.step(&action, rng)?;
        ep.discounted_return += weight * step.reward;
        ep.undiscounted_return += step.reward;
        weight *= gamma;
        ep.steps += 1;
        if step.terminal {
            break;
        }
        agent.observe(&action, &step.observation, rng)?;
    }
    Ok(ep)
}

/// Runs one episode of at most `max_steps` steps of `agent` in `model`, from an initial state
/// drawn from `rng` ([`run_env_episode`] on a [`ModelEnv`]).
pub fn run_episode<M, G>(
    model: &M,
    agent: &mut G,
    max_steps: usize,
    rng: &mut SimRng,
) -> std::result::Result<Episode, G::Error>
where
    M: Generative,
    G: Agent<M::Action, M::Observation>,
{
    let mut env = ModelEnv::new(model, rng);
    run_env_episode(&mut env, agent, max_steps, rng)
}

/// Runs `episodes` jobs in parallel, job `i` with the generator of stream `i` of `seed`, and
/// returns their results in job order (the first error in job order, if any): the same at any
/// thread count. `progress` is called once per finished job (from any thread).
pub fn run_episodes<T, E, F>(
    episodes: usize,
    seed: u64,
    job: F,
    progress: &(dyn Fn() + Sync),
) -> std::result::Result<Vec<T>, E>
where
    T: Send,
    E: Send,
    F: Fn(usize, &mut SimRng) -> std::result::Result<T, E> + Sync,
{
    (0..episodes)
        .into_par_iter()
        .map(|i| {
            let mut rng = rng_for(seed, i as u64);
            let out = job(i, &mut rng);
            progress();
            out
        })
        .collect()
}

/// Runs one episode of at most `max_steps` steps of `policy` on the beliefs of `updater`.
pub fn simulate<M, P, U>(
    model: &M,
    policy: &mut P,
    updater: &U,
    max_steps: usize,
    rng: &mut SimRng,
) -> Result<Episode>
where
    M: Generative,
    U: Updater<Action = M::Action, Observation = M::Observation>,
    P: Policy<U::Belief, Action = M::Action>,
{
    run_episode(
        model,
        &mut BeliefAgent::new(policy, updater),
        max_steps,
        rng,
    )
}

/// How to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalConfig {
    /// Number of episodes.
    pub episodes: usize,
    /// Steps per episode at most.
    pub max_steps: usize,
    /// The seed; episode `i` uses stream `i` of it.
    pub seed: u64,
}

/// Mean discounted return with its standard error and 95 % confidence interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalResult {
    /// Mean discounted return.
    pub mean: f64,
    /// Standard error of the mean.
    pub std_error: f64,
    /// Student-t 95 % confidence interval of the mean.
    pub ci95: [f64; 2],
    /// Episodes run.
    pub episodes: usize,
    /// Steps run over all episodes.
    pub steps: usize,
    /// Mean undiscounted return.
    pub mean_undiscounted: f64,
    /// Each episode's discounted return, episode `i` (stream `i` of the seed) at index `i`: for
    /// paired comparisons and for the mean of any leading run of episodes.
    pub returns: Vec<f64>,
}

/// The default episode length for discount `g`: enough steps that `γ^L < 1e-3` (at most
/// 10 000), 100 when `γ = 1`, 1 when `γ = 0`.
pub fn default_episode_length(g: f64) -> usize {
    if g >= 1.0 || g <= 0.0 {
        return if g <= 0.0 { 1 } else { 100 };
    }
    ((1e-3f64).ln() / g.ln()).ceil().clamp(1.0, 10_000.0) as usize
}

/// The two-sided 97.5 % quantile of Student's t with `dof` degrees of freedom.
pub fn t_quantile_975(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::INFINITY,
        d if d <= 30 => TABLE[d - 1],
        d => {
            // Cornish–Fisher expansion around the normal quantile
            let z: f64 = 1.959_963_984_540_054;
            let n = d as f64;
            z + (z.powi(3) + z) / (4.0 * n)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
        }
    }
}

/// Summarises episode returns.
pub fn summarise(episodes: &[Episode]) -> Result<EvalResult> {
    let n = episodes.len();
    if n == 0 {
        return Err(PomdpError::invalid("evaluation", "no episodes"));
    }
    let mean = episodes.iter().map(|e| e.discounted_return).sum::<f64>() / n as f64;
    // one episode tells nothing of the spread: its standard error is unbounded, as is its CI
    let (se, h) = if n > 1 {
        let var = episodes
            .iter()
            .map(|e| (e.discounted_return - mean).powi(2))
            .sum::<f64>()
            / (n - 1) as f64;
        let se = (var / n as f64).sqrt();
        (se, t_quantile_975(n - 1) * se)
    } else {
        (f64::INFINITY, f64::INFINITY)
    };
    Ok(EvalResult {
        mean,
        std_error: se,
        ci95: [mean - h, mean + h],
        episodes: n,
        steps: episodes.iter().map(|e| e.steps).sum(),
        mean_undiscounted: episodes.iter().map(|e| e.undiscounted_return).sum::<f64>() / n as f64,
        returns: episodes.iter().map(|e| e.discounted_return).collect(),
    })
}

/// Runs `cfg.episodes` episodes in parallel; `make_policy(i)` gives episode `i` its policy.
/// `progress` is called once per finished episode (from any thread).
pub fn evaluate<M, P, U, F>(
    model: &M,
    make_policy: F,
    updater: &U,
    cfg: &EvalConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<EvalResult>
where
    M: Generative + Sync,
    U: Updater<Action = M::Action, Observation = M::Observation> + Sync,
    P: Policy<U::Belief, Action = M::Action>,
    F: Fn(usize) -> P + Sync,
{
    evaluate_agents(
        model,
        |i| Ok(BeliefAgent::new(make_policy(i), updater)),
        cfg,
        progress,
    )
}

/// Runs `cfg.episodes` episodes in parallel; `make_agent(i)` gives episode `i` its agent (an
/// online planner seeds itself from `i`). Episode `i` draws the world from stream `i` of
/// `cfg.seed` and the returns are summed in episode order, so the result is the same at any
/// thread count.
pub fn evaluate_agents<M, G, F>(
    model: &M,
    make_agent: F,
    cfg: &EvalConfig,
    progress: &(dyn Fn() + Sync),
) -> std::result::Result<EvalResult, G::Error>
where
    M: Generative + Sync,
    G: Agent<M::Action, M::Observation>,
    G::Error: Send,
    F: Fn(usize) -> std::result::Result<G, G::Error> + Sync,
{
    if cfg.episodes == 0 {
        return Err(PomdpError::invalid("episode count", "must be at least 1").into());
    }
    let episodes = run_episodes(
        cfg.episodes,
        cfg.seed,
        |i, rng| {
            let mut agent = make_agent(i)?;
            run_episode(model, &mut agent, cfg.max_steps, rng)
        },
        progress,
    )?;
    Ok(summarise(&episodes)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::ExactUpdater;
    use crate::bounds::{qmdp_upper_bound, BoundOptions};
    use crate::gen::Builtin;

    #[test]
    fn the_summary_keeps_each_episodes_return_in_order() {
        let eps: Vec<Episode> = [3.0, -1.0, 4.0]
            .iter()
            .map(|&r| Episode {
                discounted_return: r,
                undiscounted_return: 2.0 * r,
                steps: 1,
            })
            .collect();
        let s = summarise(&eps).unwrap();
        assert_eq!(s.returns, vec![3.0, -1.0, 4.0]);
        assert!((s.mean - 2.0).abs() < 1e-12);
        assert!((s.mean_undiscounted - 4.0).abs() < 1e-12);
        assert!(summarise(&[]).is_err());
    }

    #[test]
    fn evaluation_is_thread_count_independent() {
        let m = Builtin::Tiger.build().unwrap();
        let pol = qmdp_upper_bound(&m, &BoundOptions::default())
            .unwrap()
            .policy;
        let up = ExactUpdater::new(&m);
        let cfg = EvalConfig {
            episodes: 200,
            max_steps: 60,
            seed: 11,
        };
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| evaluate(&m, |_| &pol, &up, &cfg, &|| {}).unwrap())
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a, b);
        assert_eq!(a.steps, 200 * 60);
        assert!(a.ci95[0] < a.mean && a.mean < a.ci95[1]);
        // QMDP on Tiger listens and opens: its return is well above the blind policy's -20
        assert!(a.mean > 0.0, "{a:?}");
    }

    #[test]
    fn t_quantiles() {
        assert_eq!(t_quantile_975(1), 12.706);
        assert!((t_quantile_975(1000) - 1.962).abs() < 1e-3);
        assert!((t_quantile_975(31) - 2.040).abs() < 2e-3);
    }
}
