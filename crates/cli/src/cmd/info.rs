//! `barkeep info MODEL [--json]`.

use serde::Serialize;

use super::{json, load_model};
use crate::fail::Fail;

/// Arguments of `info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .pomdp or POMDPX file, or a built-in model's name (tiger, tag, rocksample_N_K, and
    /// their mixed observability twins tag_momdp, rocksample_N_K_momdp).
    pub model: String,
    /// Print JSON: states, actions, observations, discount, values ("reward"|"cost"), the
    /// non-zeros, terminal states and the fully observed part SARSOP finds
    /// (`observed_classes`, `largest_class`; 0 when there is none), and the parts a POMDPX file
    /// declares with `fullyObs` (`declared_observed_values`, `declared_hidden_values`; 0 for a
    /// flat model).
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
    /// Classes of the fully observed part (`StateClasses::detect`), 0 when there is none.
    observed_classes: usize,
    /// States in the largest of them (0 when there is none).
    largest_class: usize,
    /// Values of the fully observed variables a POMDPX file declares (|X|; 0 for none).
    declared_observed_values: usize,
    /// Values of its other state variables (|Y|; 0 for none declared).
    declared_hidden_values: usize,
}

/// Runs `info`.
pub fn run(a: Args) -> Result<(), Fail> {
    let m = load_model(&a.model)?;
    let classes = barkeep_pomdp_solvers::classes::StateClasses::detect(&m);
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
        observed_classes: classes.as_ref().map_or(0, |c| c.len()),
        largest_class: classes.as_ref().map_or(0, |c| c.largest()),
        declared_observed_values: m.state_factors().map_or(0, |f| f.n_x()),
        declared_hidden_values: m.state_factors().map_or(0, |f| f.n_y()),
    };
    if a.json {
        crate::out::print(json(&info))?;
    } else {
        crate::out::print(format_args!(
            "model:         {}\nstates:        {}\nactions:       {}\nobservations:  {}\ndiscount:      {}\nvalues:        {}\nnon-zeros:     {} in T, {} in O\nterminal:      {} zero-reward absorbing states\nobserved part: {}{}\n",
            info.model,
            info.states,
            info.actions,
            info.observations,
            info.discount,
            info.values,
            info.transition_nonzeros,
            info.observation_nonzeros,
            info.terminal_states,
            if info.observed_classes == 0 {
                "none found".to_string()
            } else {
                format!(
                    "{} classes of states, the largest of {}",
                    info.observed_classes, info.largest_class
                )
            },
            if info.declared_observed_values == 0 {
                String::new()
            } else {
                format!(
                    "; declared (fullyObs): {} observed × {} hidden values",
                    info.declared_observed_values, info.declared_hidden_values
                )
            }
        ))?;
    }
    Ok(())
}
