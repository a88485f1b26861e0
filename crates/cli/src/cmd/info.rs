//! `barkeep info MODEL [--json]`.

use serde::Serialize;

use super::{json, load_model};
use crate::fail::Fail;

/// Arguments of `info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .pomdp or POMDPX file, or a built-in model's name (tiger, tag, rocksample_N_K).
    pub model: String,
    /// Print JSON: states, actions, observations, discount, values ("reward"|"cost").
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Info {
    model: String,
    states: usize,
    actions: usize,
    observations: usize,
    discount: f64,
    values: &'static str,
    transition_nonzeros: usize,
    observation_nonzeros: usize,
    outcome_dependent_rewards: bool,
    terminal_states: usize,
}

/// Runs `info`.
pub fn run(a: Args) -> Result<(), Fail> {
    let m = load_model(&a.model)?;
    let info = Info {
        model: a.model.clone(),
        states: m.n_states(),
        actions: m.n_actions(),
        observations: m.n_observations(),
        discount: m.discount(),
        values: m.value_kind().keyword(),
        transition_nonzeros: (0..m.n_actions()).map(|i| m.transition(i).nnz()).sum(),
        observation_nonzeros: (0..m.n_actions()).map(|i| m.observation(i).nnz()).sum(),
        outcome_dependent_rewards: m.has_outcome_rewards(),
        terminal_states: (0..m.n_states())
            .filter(|&s| m.is_terminal_state(s))
            .count(),
    };
    if a.json {
        crate::out::print(json(&info))?;
    } else {
        crate::out::print(format_args!(
            "model:         {}\nstates:        {}\nactions:       {}\nobservations:  {}\ndiscount:      {}\nvalues:        {}\nnon-zeros:     {} in T, {} in O\nterminal:      {} zero-reward absorbing states\n",
            info.model,
            info.states,
            info.actions,
            info.observations,
            info.discount,
            info.values,
            info.transition_nonzeros,
            info.observation_nonzeros,
            info.terminal_states
        ))?;
    }
    Ok(())
}
