//! Alpha vectors stored compactly, as a policy file is read: each vector as the values of one
//! window of states and one value (its floor) for every state outside the window.
//!
//! A flat policy of a model with a fully observed part holds, in each vector, real values only
//! for the states of one observed value: a flat RockSample 7,8 vector has 12 545 values, of which
//! 256 (one robot cell) differ from the rest. Stored whole, 8 538 such vectors are 857 MB; as
//! windows they are 18 MB. A vector without such a run is stored whole, as a window of every
//! state. Values are read back exactly, and [`WindowedPolicy::best`] sums the same products in
//! the same order as [`AlphaVectorPolicy::best`], so the two choose the same vectors to the bit.

use super::alpha::{best_of, check_vector, ValueAt};
use super::{AlphaVector, AlphaVectorPolicy};
use crate::error::{PomdpError, Result};

/// One alpha vector: `values` for the states `start..start + values.len()`, `floor` for every
/// other state.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowedVector {
    action: usize,
    floor: f64,
    start: usize,
    values: Box<[f64]>,
}

impl WindowedVector {
    /// `values` (one per state) stored as the shorter window of the two floors tried: the first
    /// value and the last, each taken as the value outside the run of states that differ from
    /// it (compared bit for bit, so −0 stays −0).
    pub fn new(action: usize, values: &[f64]) -> Self {
        let window = |floor: f64| {
            let other = |x: &f64| x.to_bits() != floor.to_bits();
            match values.iter().position(other) {
                None => (0, 0),
                Some(lo) => (lo, values.iter().rposition(other).map_or(lo, |hi| hi + 1)),
            }
        };
        let (Some(&first), Some(&last)) = (values.first(), values.last()) else {
            return WindowedVector {
                action,
                floor: 0.0,
                start: 0,
                values: Box::new([]),
            };
        };
        let (a, b) = (window(first), window(last));
        let (floor, (lo, hi)) = if b.1 - b.0 < a.1 - a.0 {
            (last, b)
        } else {
            (first, a)
        };
        WindowedVector {
            action,
            floor,
            start: lo,
            values: values[lo..hi].into(),
        }
    }

    /// The action to take where this vector is the maximum.
    pub fn action(&self) -> usize {
        self.action
    }

    /// The value at state `s`.
    #[inline]
    pub fn value(&self, s: usize) -> f64 {
        match s.checked_sub(self.start) {
            Some(i) if i < self.values.len() => self.values[i],
            _ => self.floor,
        }
    }

    /// Every value, over `n_states` states.
    pub fn to_dense(&self, n_states: usize) -> Vec<f64> {
        (0..n_states).map(|s| self.value(s)).collect()
    }

    /// The values stored in the window.
    pub fn window_len(&self) -> usize {
        self.values.len()
    }

    /// The bytes it takes, its window's values included.
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<WindowedVector>() + 8 * self.values.len()
    }
}

impl ValueAt for WindowedVector {
    #[inline]
    fn at(&self, s: usize) -> f64 {
        self.value(s)
    }
}

/// A value function as the upper surface of [`WindowedVector`]s, and the policy it implies: act
/// as the maximising vector says. The compact form of an [`AlphaVectorPolicy`].
#[derive(Debug, Clone, PartialEq)]
pub struct WindowedPolicy {
    n_states: usize,
    n_actions: usize,
    vectors: Vec<WindowedVector>,
}

impl WindowedPolicy {
    /// Checks that there is a vector, that every one fits in `n_states` states with finite
    /// values, and that its action is below `n_actions`.
    pub fn new(n_states: usize, n_actions: usize, vectors: Vec<WindowedVector>) -> Result<Self> {
        if vectors.is_empty() {
            return Err(PomdpError::invalid("policy", "it has no alpha vectors"));
        }
        for (i, v) in vectors.iter().enumerate() {
            if v.start + v.values.len() > n_states {
                return Err(PomdpError::invalid(
                    "policy",
                    format!(
                        "alpha vector {i} has values past state {}, the model has {n_states} states",
                        v.start + v.values.len() - 1
                    ),
                ));
            }
            let floor = [v.floor];
            check_vector(i, v.action, n_actions, &floor)?;
            check_vector(i, v.action, n_actions, &v.values)?;
        }
        Ok(WindowedPolicy {
            n_states,
            n_actions,
            vectors,
        })
    }

    /// The compact form of `p`.
    pub fn from_flat(p: &AlphaVectorPolicy) -> Self {
        WindowedPolicy {
            n_states: p.n_states(),
            n_actions: p.n_actions(),
            vectors: p
                .vectors()
                .iter()
                .map(|v| WindowedVector::new(v.action, &v.values))
                .collect(),
        }
    }

    /// Every vector whole.
    pub fn to_flat(&self) -> AlphaVectorPolicy {
        let vectors = self
            .vectors
            .iter()
            .map(|v| AlphaVector {
                action: v.action,
                values: v.to_dense(self.n_states),
            })
            .collect();
        // the checks of `new` hold for the whole vectors of a policy that passed them
        AlphaVectorPolicy::new(self.n_states, self.n_actions, vectors)
            .unwrap_or_else(|_| unreachable!("a checked policy"))
    }

    /// The vectors.
    pub fn vectors(&self) -> &[WindowedVector] {
        &self.vectors
    }
    /// The number of vectors.
    pub fn len(&self) -> usize {
        self.vectors.len()
    }
    /// Whether there are no vectors (never, for a checked policy).
    pub fn is_empty(&self) -> bool {
        self.vectors.is_empty()
    }
    /// |S| of the vectors.
    pub fn n_states(&self) -> usize {
        self.n_states
    }
    /// |A| of the model the policy is for.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    /// The bytes the vectors' values take.
    pub fn bytes(&self) -> usize {
        self.vectors.iter().map(WindowedVector::bytes).sum()
    }

    /// The maximising vector's index and value at `b` (the first of equals), from the same
    /// products in the same order as [`AlphaVectorPolicy::best`].
    pub fn best(&self, b: &[f64]) -> (usize, f64) {
        best_of(&self.vectors, b)
    }

    /// The action of the maximising vector.
    pub fn action(&self, b: &[f64]) -> usize {
        self.vectors[self.best(b).0].action
    }

    /// `V(b) = max_α α · b`.
    pub fn value(&self, b: &[f64]) -> f64 {
        self.best(b).1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_holds_the_run_that_differs_from_the_floor() {
        let v = WindowedVector::new(1, &[-5.0, -5.0, 3.0, -5.0, 2.0, -5.0, -5.0]);
        assert_eq!((v.floor, v.start, v.window_len()), (-5.0, 2, 3));
        assert_eq!(v.to_dense(7), vec![-5.0, -5.0, 3.0, -5.0, 2.0, -5.0, -5.0]);
        // the run at the start: the last value is the floor
        let v = WindowedVector::new(0, &[1.0, 2.0, 0.0, 0.0]);
        assert_eq!((v.floor, v.start, v.window_len()), (0.0, 0, 2));
        // a constant vector needs no window; −0 is not 0
        assert_eq!(WindowedVector::new(0, &[4.0; 5]).window_len(), 0);
        let v = WindowedVector::new(0, &[0.0, -0.0, 0.0]);
        assert_eq!(v.window_len(), 1);
        assert!(v.value(1).is_sign_negative() && v.value(0).is_sign_positive());
        assert_eq!(WindowedVector::new(0, &[]).window_len(), 0);
    }

    #[test]
    fn the_windowed_policy_chooses_as_the_whole_one_to_the_bit() {
        use rand::Rng;
        let mut rng = crate::rng::rng_for(11, 0);
        let n = 40;
        let vectors: Vec<AlphaVector> = (0..30)
            .map(|i| {
                let floor = rng.random_range(-10.0..0.0);
                let lo = (i * 7) % 32;
                AlphaVector {
                    action: i % 3,
                    values: (0..n)
                        .map(|s| {
                            if (lo..lo + 8).contains(&s) {
                                rng.random_range(-10.0..10.0)
                            } else {
                                floor
                            }
                        })
                        .collect(),
                }
            })
            .collect();
        let flat = AlphaVectorPolicy::new(n, 3, vectors).unwrap();
        let w = WindowedPolicy::from_flat(&flat);
        assert_eq!(w.to_flat(), flat);
        assert!(w.bytes() < 30 * (8 * 8 + 64));
        for k in 0..200 {
            // sparse beliefs and dense ones
            let support = if k % 2 == 0 { 3 } else { n };
            let mut b = vec![0.0; n];
            for _ in 0..support {
                b[rng.random_range(0..n)] += rng.random_range(0.0..1.0);
            }
            let total: f64 = b.iter().sum();
            b.iter_mut().for_each(|p| *p /= total);
            let (i, x) = flat.best(&b);
            let (j, y) = w.best(&b);
            assert_eq!((i, x.to_bits()), (j, y.to_bits()));
        }
    }

    #[test]
    fn bad_vectors_are_refused() {
        let v = WindowedVector::new(2, &[1.0, 2.0]);
        assert!(WindowedPolicy::new(2, 3, vec![v.clone()]).is_ok());
        assert!(WindowedPolicy::new(1, 3, vec![v.clone()]).is_err());
        assert!(WindowedPolicy::new(2, 2, vec![v]).is_err());
        assert!(WindowedPolicy::new(2, 2, vec![]).is_err());
        let nan = WindowedVector::new(0, &[f64::NAN, 1.0]);
        assert!(WindowedPolicy::new(2, 1, vec![nan]).is_err());
    }
}
