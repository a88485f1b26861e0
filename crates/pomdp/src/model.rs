//! The capability traits of a model, in the vocabulary of POMDPs.jl.
//!
//! A model is **explicit** when it gives distributions ([`ExplicitPomdp`]: enumerable states,
//! actions and observations, `transition`, `observation`, `reward`), and **generative** when it
//! samples ([`Generative::step`]). [`ObsWeight`] gives the likelihood of an observation without
//! building a distribution, which is all a particle filter needs. Solvers bound the traits they need,
//! so a mismatch is a compile error.

use rand::Rng;

/// Whether a model's numbers are rewards (to maximise) or costs (to minimise).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum ValueKind {
    /// The file said `values: reward`.
    #[default]
    Reward,
    /// The file said `values: cost`: solvers maximise the negated cost.
    Cost,
}

impl ValueKind {
    /// `1.0` for rewards, `-1.0` for costs: multiply a value as written by this to get the value
    /// that solvers maximise (and back again).
    pub fn sign(self) -> f64 {
        match self {
            ValueKind::Reward => 1.0,
            ValueKind::Cost => -1.0,
        }
    }

    /// The keyword used in `.pomdp` files.
    pub fn keyword(self) -> &'static str {
        match self {
            ValueKind::Reward => "reward",
            ValueKind::Cost => "cost",
        }
    }
}

/// One sampled step of a generative model.
#[derive(Debug, Clone, PartialEq)]
pub struct Step<S, O> {
    /// The state after the step.
    pub next_state: S,
    /// What the agent observes.
    pub observation: O,
    /// The reward of the step, in the maximisation convention.
    pub reward: f64,
    /// True when `next_state` is terminal (nothing more happens after it).
    pub terminal: bool,
}

/// A model that can be sampled: the minimum that online planners and simulation need.
pub trait Generative {
    /// A state of the world (hidden from the agent).
    type State: Clone;
    /// An action the agent can take.
    type Action: Clone;
    /// What the agent observes.
    type Observation: Clone;

    /// The discount factor γ in `[0, 1]`.
    fn discount(&self) -> f64;

    /// Draws a state from the initial distribution.
    fn initial_state<R: Rng + ?Sized>(&self, rng: &mut R) -> Self::State;

    /// Samples the next state, observation and reward (maximisation convention).
    fn step<R: Rng + ?Sized>(
        &self,
        state: &Self::State,
        action: &Self::Action,
        rng: &mut R,
    ) -> Step<Self::State, Self::Observation>;

    /// Samples only the next state, the reward and whether the next state is terminal: what a
    /// rollout needs (`@gen(:sp, :r)` in POMDPs.jl). The default calls [`Generative::step`];
    /// models override it when skipping the observation saves work.
    fn step_state<R: Rng + ?Sized>(
        &self,
        state: &Self::State,
        action: &Self::Action,
        rng: &mut R,
    ) -> (Self::State, f64, bool) {
        let step = self.step(state, action, rng);
        (step.next_state, step.reward, step.terminal)
    }

    /// True when nothing more happens from `state` (checked before acting).
    fn is_terminal(&self, _state: &Self::State) -> bool {
        false
    }
}

/// The likelihood of an observation, without building a distribution.
pub trait ObsWeight: Generative {
    /// `P(o | s, a, s')` (or a density for continuous observations).
    fn obs_weight(
        &self,
        state: &Self::State,
        action: &Self::Action,
        next_state: &Self::State,
        observation: &Self::Observation,
    ) -> f64;
}

/// The reward of a given transition, `R(s, a, s')`: what POMCPOW needs when it re-uses a stored
/// next state for a different simulated state.
pub trait TransitionReward: Generative {
    /// The reward (maximisation convention) of moving from `state` to `next_state` by `action`.
    fn transition_reward(
        &self,
        state: &Self::State,
        action: &Self::Action,
        next_state: &Self::State,
    ) -> f64;
}

/// A model with a finite list of actions, so planners can enumerate them.
pub trait DiscreteActions: Generative {
    /// Every action, in a fixed order.
    fn actions(&self) -> Vec<Self::Action>;
}

/// A model with enumerable states, actions and observations that gives its distributions.
/// Any such model converts into a [`TabularPomdp`](crate::TabularPomdp) with
/// [`TabularPomdp::from_explicit`](crate::TabularPomdp::from_explicit).
pub trait ExplicitPomdp {
    /// |S|.
    fn n_states(&self) -> usize;
    /// |A|.
    fn n_actions(&self) -> usize;
    /// |O|.
    fn n_observations(&self) -> usize;
    /// γ.
    fn discount(&self) -> f64;
    /// Whether [`ExplicitPomdp::reward`] returns rewards or costs.
    fn value_kind(&self) -> ValueKind {
        ValueKind::Reward
    }
    /// `P(s' | s, a)` as `(s', p)` pairs (zero entries may be omitted).
    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)>;
    /// `P(o | s', a)` as `(o, p)` pairs.
    fn observation(&self, a: usize, next_state: usize) -> Vec<(usize, f64)>;
    /// The reward (or cost, see [`ExplicitPomdp::value_kind`]) of `(s, a, s', o)`, as written.
    fn reward(&self, s: usize, a: usize, next_state: usize, o: usize) -> f64;
    /// False when [`ExplicitPomdp::reward`] depends on `(s, a)` only, so that the converted model
    /// need not store a reward per outcome.
    fn reward_depends_on_outcome(&self) -> bool {
        true
    }
    /// The initial belief as `(s, p)` pairs.
    fn initial_belief(&self) -> Vec<(usize, f64)>;
    /// A state's name, if the model names its states.
    fn state_name(&self, _s: usize) -> Option<String> {
        None
    }
    /// An action's name, if the model names its actions.
    fn action_name(&self, _a: usize) -> Option<String> {
        None
    }
    /// An observation's name, if the model names its observations.
    fn observation_name(&self, _o: usize) -> Option<String> {
        None
    }
}
