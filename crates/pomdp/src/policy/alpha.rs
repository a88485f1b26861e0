use super::Policy;
use crate::error::{PomdpError, Result};
use crate::rng::SimRng;

/// A hyperplane over beliefs with the action that earns it: `V(b) ≥ α · b`.
#[derive(Debug, Clone, PartialEq)]
pub struct AlphaVector {
    /// The action to take where this vector is the maximum.
    pub action: usize,
    /// One value per state.
    pub values: Vec<f64>,
}

impl AlphaVector {
    /// `α · b` over every state (see [`AlphaVectorPolicy::best`] for the sparse form).
    #[inline]
    pub fn dot(&self, b: &[f64]) -> f64 {
        self.values.iter().zip(b).map(|(v, p)| v * p).sum()
    }
}

/// A value function as the upper surface of a set of alpha vectors, and the policy it implies:
/// act as the maximising vector says.
#[derive(Debug, Clone, PartialEq)]
pub struct AlphaVectorPolicy {
    n_states: usize,
    n_actions: usize,
    vectors: Vec<AlphaVector>,
}

impl AlphaVectorPolicy {
    /// Checks that every vector has `n_states` finite values and an action below `n_actions`.
    pub fn new(n_states: usize, n_actions: usize, vectors: Vec<AlphaVector>) -> Result<Self> {
        if vectors.is_empty() {
            return Err(PomdpError::invalid("policy", "it has no alpha vectors"));
        }
        for (i, v) in vectors.iter().enumerate() {
            if v.values.len() != n_states {
                return Err(PomdpError::invalid(
                    "policy",
                    format!(
                        "alpha vector {i} has {} values, the model has {n_states} states",
                        v.values.len()
                    ),
                ));
            }
            check_vector(i, v.action, n_actions, &v.values)?;
        }
        Ok(AlphaVectorPolicy {
            n_states,
            n_actions,
            vectors,
        })
    }

    /// The vectors.
    pub fn vectors(&self) -> &[AlphaVector] {
        &self.vectors
    }
    /// |S| of the vectors.
    pub fn n_states(&self) -> usize {
        self.n_states
    }
    /// |A| of the model the policy is for.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The maximising vector's index and value at `b` (the first of equals). Only the belief's
    /// support is read: a simulated belief is usually sparse (RockSample's spans at most 2^k of
    /// its states), so each vector costs its support, not |S|.
    pub fn best(&self, b: &[f64]) -> (usize, f64) {
        best_of(&self.vectors, b)
    }

    /// `V(b) = max_α α · b`.
    pub fn value(&self, b: &[f64]) -> f64 {
        self.best(b).1
    }

    /// The action of the maximising vector.
    pub fn action(&self, b: &[f64]) -> usize {
        self.vectors[self.best(b).0].action
    }

    /// For each action, the best value of its vectors at `b` (−∞ for an action with none).
    pub fn action_values(&self, b: &[f64]) -> Vec<f64> {
        let mut out = vec![f64::NEG_INFINITY; self.n_actions];
        for_each_value_of(&self.vectors, b, |i, x| {
            let a = self.vectors[i].action;
            if x > out[a] {
                out[a] = x;
            }
        });
        out
    }
}

/// Refuses vector `i` (of either storage) when its action is not below `n_actions` or one of
/// its values is not finite.
pub(super) fn check_vector(
    i: usize,
    action: usize,
    n_actions: usize,
    values: &[f64],
) -> Result<()> {
    if action >= n_actions {
        return Err(PomdpError::invalid(
            "policy",
            format!("alpha vector {i} names action {action}, the model has {n_actions} actions"),
        ));
    }
    if let Some(x) = values.iter().find(|x| !x.is_finite()) {
        return Err(PomdpError::invalid(
            "policy",
            format!("alpha vector {i} holds {x}"),
        ));
    }
    Ok(())
}

/// A vector's value at a state, however it is stored.
pub(super) trait ValueAt {
    /// The value at state `s`.
    fn at(&self, s: usize) -> f64;
}

impl ValueAt for AlphaVector {
    #[inline]
    fn at(&self, s: usize) -> f64 {
        self.values[s]
    }
}

/// Calls `f(i, α_i · b)` for every vector in order: summed over every state in order when more
/// than half of `b` is non-zero, over its support in order otherwise (a simulated belief is
/// usually sparse: RockSample's spans at most 2^k of its states). Any storage of the vectors gives
/// the same sums to the bit.
pub(super) fn for_each_value_of<V: ValueAt>(
    vectors: &[V],
    b: &[f64],
    mut f: impl FnMut(usize, f64),
) {
    let support: Vec<(usize, f64)> = b
        .iter()
        .enumerate()
        .filter(|(_, &p)| p != 0.0)
        .map(|(s, &p)| (s, p))
        .collect();
    let dense = support.len() * 2 > b.len();
    for (i, v) in vectors.iter().enumerate() {
        let x = if dense {
            b.iter().enumerate().map(|(s, &p)| v.at(s) * p).sum()
        } else {
            support.iter().map(|&(s, p)| v.at(s) * p).sum()
        };
        f(i, x);
    }
}

/// The maximising vector's index and value at `b`, the first of equals
/// ([`for_each_value_of`]'s sums).
pub(super) fn best_of<V: ValueAt>(vectors: &[V], b: &[f64]) -> (usize, f64) {
    let mut best = (0, f64::NEG_INFINITY);
    for_each_value_of(vectors, b, |i, x| {
        if x > best.1 {
            best = (i, x);
        }
    });
    best
}

impl Policy<Vec<f64>> for &AlphaVectorPolicy {
    type Action = usize;
    fn action(&mut self, belief: &Vec<f64>, _rng: &mut SimRng) -> usize {
        AlphaVectorPolicy::action(self, belief)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_upper_surface() {
        let p = AlphaVectorPolicy::new(
            2,
            3,
            vec![
                AlphaVector {
                    action: 1,
                    values: vec![10.0, -100.0],
                },
                AlphaVector {
                    action: 0,
                    values: vec![1.0, 1.0],
                },
                AlphaVector {
                    action: 2,
                    values: vec![-100.0, 10.0],
                },
            ],
        )
        .unwrap();
        assert_eq!(p.action(&[0.5, 0.5]), 0);
        assert_eq!(p.action(&[1.0, 0.0]), 1);
        assert_eq!(p.value(&[0.0, 1.0]), 10.0);
        assert_eq!(p.action_values(&[0.5, 0.5]), vec![1.0, -45.0, -45.0]);
        assert!(AlphaVectorPolicy::new(
            2,
            1,
            vec![AlphaVector {
                action: 1,
                values: vec![0.0, 0.0]
            }]
        )
        .is_err());
        assert!(AlphaVectorPolicy::new(
            3,
            1,
            vec![AlphaVector {
                action: 0,
                values: vec![0.0, 0.0]
            }]
        )
        .is_err());
    }
}
