//! A model's state as a fully observed part and a hidden part: the mixed observability of a
//! POMDPX file's `fullyObs` variables (Ong, Png, Hsu & Lee, IJRR 2010), as APPL indexes it.
//!
//! The flat state is the product of the state variables in declaration order, the first the most
//! significant digit (the POMDPX reader's order). The observed part `x` is the product of the
//! `fullyObs="true"` variables and the hidden part `y` the product of the others, each in the same
//! order, the first the most significant. This is the indexing of APPL's factored policies
//! (`<AlphaVector vectorLength="|Y|" numObsValue="|X|">`, each `<Vector obsValue="x">` holding
//! `|Y|` values), checked against APPL 0.96's `pomdpsol` on a model of two observed and two
//! hidden variables of sizes 2 and 3.
//!
//! ```
//! use barkeep_pomdp::factors::StateFactors;
//!
//! // variables a (2 values, observed), b (3, hidden), c (2, observed)
//! let f = StateFactors::new(vec![2, 3, 2], vec![true, false, true]).unwrap();
//! assert_eq!((f.n_x(), f.n_y()), (4, 3));
//! let s = f.join(3, 1); // a = 1, c = 1, b = 1: flat (1·3 + 1)·2 + 1
//! assert_eq!(s, 9);
//! assert_eq!(f.split(s), (3, 1));
//! ```

use crate::error::{PomdpError, Result};

/// How a flat state splits into an observed part `x` and a hidden part `y`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateFactors {
    sizes: Vec<usize>,
    observed: Vec<bool>,
    /// Per variable: its stride in the flat index, and in `x` or `y`.
    flat_stride: Vec<usize>,
    part_stride: Vec<usize>,
    n_x: usize,
    n_y: usize,
}

impl StateFactors {
    /// The factors of state variables of `sizes` (declaration order, each at least 1), of which
    /// those marked in `observed` are fully observed. Refused: no variables, a size of 0, lengths
    /// that differ, and a product beyond `usize`.
    pub fn new(sizes: Vec<usize>, observed: Vec<bool>) -> Result<Self> {
        let bad = |m: String| PomdpError::invalid("state factors", m);
        if sizes.is_empty() || sizes.len() != observed.len() {
            return Err(bad(format!(
                "{} variable sizes and {} observed flags: one of each per state variable is needed",
                sizes.len(),
                observed.len()
            )));
        }
        if let Some(i) = sizes.iter().position(|&n| n == 0) {
            return Err(bad(format!("state variable {i} has no values")));
        }
        let k = sizes.len();
        let (mut flat_stride, mut part_stride) = (vec![0; k], vec![0; k]);
        let (mut flat, mut x, mut y) = (1usize, 1usize, 1usize);
        let overflow = || bad("the product of the variables' sizes overflows".to_string());
        for i in (0..k).rev() {
            flat_stride[i] = flat;
            flat = flat.checked_mul(sizes[i]).ok_or_else(overflow)?;
            let part = if observed[i] { &mut x } else { &mut y };
            part_stride[i] = *part;
            *part = part.checked_mul(sizes[i]).ok_or_else(overflow)?;
        }
        Ok(StateFactors {
            sizes,
            observed,
            flat_stride,
            part_stride,
            n_x: x,
            n_y: y,
        })
    }

    /// The number of flat states, `n_x · n_y`.
    pub fn n_states(&self) -> usize {
        self.n_x * self.n_y
    }

    /// Values of the observed part (1 when no variable is observed).
    pub fn n_x(&self) -> usize {
        self.n_x
    }

    /// Values of the hidden part (1 when every variable is observed).
    pub fn n_y(&self) -> usize {
        self.n_y
    }

    /// Whether some variable is observed and the split says anything (`n_x > 1`).
    pub fn is_mixed(&self) -> bool {
        self.n_x > 1
    }

    /// The variables' sizes, in declaration order.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Which variables are fully observed.
    pub fn observed(&self) -> &[bool] {
        &self.observed
    }

    /// `(x, y)` of the flat state `s` (below [`StateFactors::n_states`]).
    pub fn split(&self, s: usize) -> (usize, usize) {
        let (mut x, mut y) = (0, 0);
        for i in 0..self.sizes.len() {
            let d = (s / self.flat_stride[i]) % self.sizes[i];
            if self.observed[i] {
                x += d * self.part_stride[i];
            } else {
                y += d * self.part_stride[i];
            }
        }
        (x, y)
    }

    /// The flat state of `(x, y)` (below [`StateFactors::n_x`] and [`StateFactors::n_y`]).
    pub fn join(&self, x: usize, y: usize) -> usize {
        let mut s = 0;
        for i in 0..self.sizes.len() {
            let part = if self.observed[i] { x } else { y };
            s += (part / self.part_stride[i]) % self.sizes[i] * self.flat_stride[i];
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_and_join_are_inverse_and_ordered_as_appl_orders_them() {
        // APPL 0.96 on x1 (2, observed), y1 (2), x2 (3, observed), y2 (3): obsValue = 3·x1 + x2
        // and the vector's entries run over 3·y1 + y2
        let f = StateFactors::new(vec![2, 2, 3, 3], vec![true, false, true, false]).unwrap();
        assert_eq!((f.n_x(), f.n_y(), f.n_states()), (6, 6, 36));
        for s in 0..36 {
            let (x, y) = f.split(s);
            assert!(x < 6 && y < 6);
            assert_eq!(f.join(x, y), s);
        }
        // flat digits (x1, y1, x2, y2) = (1, 0, 2, 1): s = ((1·2 + 0)·3 + 2)·3 + 1
        assert_eq!(f.split(25), (5, 1));
    }

    #[test]
    fn bad_factors_are_refused() {
        assert!(StateFactors::new(vec![], vec![]).is_err());
        assert!(StateFactors::new(vec![2, 0], vec![true, false]).is_err());
        assert!(StateFactors::new(vec![2], vec![true, false]).is_err());
        assert!(StateFactors::new(vec![usize::MAX, 3], vec![true, false]).is_err());
        let plain = StateFactors::new(vec![4], vec![false]).unwrap();
        assert!(!plain.is_mixed());
    }
}
