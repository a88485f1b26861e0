//! Random POMDPs for tests and benchmarks (as POMDPs.jl's `RandomPOMDP`): every transition and
//! observation row a random distribution over a few entries, rewards uniform in [−1, 1].

use rand::Rng;

use crate::error::{PomdpError, Result};
use crate::rng::rng_for;
use crate::{SparseMatrix, TabularParts, TabularPomdp, ValueKind};

/// A random row over `n` columns with at most `support` non-zero entries.
fn random_row(rng: &mut crate::rng::SimRng, n: usize, support: usize) -> Vec<(usize, f64)> {
    let k = rng.random_range(1..=support.min(n));
    let mut cols: Vec<usize> = Vec::with_capacity(k);
    while cols.len() < k {
        let c = rng.random_range(0..n);
        if !cols.contains(&c) {
            cols.push(c);
        }
    }
    let weights: Vec<f64> = (0..k).map(|_| rng.random::<f64>() + 0.05).collect();
    let total: f64 = weights.iter().sum();
    cols.into_iter()
        .zip(weights)
        .map(|(c, w)| (c, w / total))
        .collect()
}

/// A random POMDP of the given sizes and discount, the same for the same seed: rows with up to 3
/// entries, rewards uniform in [−1, 1], a random initial belief.
pub fn random_pomdp(
    seed: u64,
    states: usize,
    actions: usize,
    observations: usize,
    discount: f64,
) -> Result<TabularPomdp> {
    if states == 0 || actions == 0 || observations == 0 {
        return Err(PomdpError::invalid(
            "random model",
            "it needs at least one state, action and observation",
        ));
    }
    let mut rng = rng_for(seed, 0x7A_0D0);
    let transitions = (0..actions)
        .map(|_| {
            SparseMatrix::from_rows(states, (0..states).map(|_| random_row(&mut rng, states, 3)))
        })
        .collect();
    let obs = (0..actions)
        .map(|_| {
            SparseMatrix::from_rows(
                observations,
                (0..states).map(|_| random_row(&mut rng, observations, 3)),
            )
        })
        .collect();
    let reward_sa = (0..states * actions)
        .map(|_| rng.random_range(-1.0..=1.0))
        .collect();
    let mut initial = vec![0.0; states];
    for (s, p) in random_row(&mut rng, states, states) {
        initial[s] = p;
    }
    TabularPomdp::new(TabularParts {
        discount,
        value_kind: ValueKind::Reward,
        transitions,
        observations: obs,
        reward_sa,
        outcome_rewards: None,
        initial,
        state_names: None,
        action_names: None,
        observation_names: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_model() {
        let a = random_pomdp(3, 5, 2, 3, 0.9).unwrap();
        assert_eq!(a, random_pomdp(3, 5, 2, 3, 0.9).unwrap());
        assert_ne!(a, random_pomdp(4, 5, 2, 3, 0.9).unwrap());
        assert_eq!((a.n_states(), a.n_actions(), a.n_observations()), (5, 2, 3));
        assert!(random_pomdp(1, 0, 1, 1, 0.9).is_err());
    }
}
