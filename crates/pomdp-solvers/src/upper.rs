//! The upper bound: belief–value pairs over the FIB corner values, read by sawtooth
//! interpolation (Hauskrecht 2000), improved by Bellman updates at sampled beliefs.

use std::collections::HashMap;

use barkeep_pomdp::bounds::{fib_upper_bound, BoundOptions};
use barkeep_pomdp::TabularPomdp;

use crate::belief::{SparseBelief, Successors, Workspace};
use crate::error::Result;

/// The upper bound.
#[derive(Debug, Clone)]
pub struct UpperBound {
    corners: Vec<f64>,
    /// Interior points: belief, value, and the corners' value at the belief.
    points: Vec<(SparseBelief, f64, f64)>,
    /// For each point, its support with inverse probabilities `(s, 1 / b(s))`.
    inverse: Vec<Vec<(u32, f64)>>,
    /// For each point, a 128-bit signature of its support (bit `s mod 128`): a point whose
    /// signature is not inside the query's cannot have its support inside the query's, so its
    /// sawtooth ratio is zero and it is skipped without reading its entries.
    signatures: Vec<u128>,
    index: HashMap<Vec<(u32, i64)>, usize>,
    scratch: Vec<f64>,
    work: u64,
}

impl UpperBound {
    /// Corner values from the fast informed bound: `V(e_s) = max_a α_a(s)`.
    pub fn from_fib(m: &TabularPomdp) -> Result<Self> {
        let fib = fib_upper_bound(
            m,
            &BoundOptions {
                tolerance: 1e-6,
                max_iterations: 10_000,
            },
        )?;
        let n = m.n_states();
        let corners = (0..n)
            .map(|s| {
                fib.policy
                    .vectors()
                    .iter()
                    .map(|v| v.values[s])
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
        Ok(UpperBound {
            corners,
            points: Vec::new(),
            inverse: Vec::new(),
            signatures: Vec::new(),
            index: HashMap::new(),
            scratch: vec![0.0; n],
            work: 0,
        })
    }

    /// Work done so far by [`UpperBound::value`]: points examined plus support entries read.
    pub fn work(&self) -> u64 {
        self.work
    }

    /// Number of interior points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no interior points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The sawtooth value at `b`.
    pub fn value(&mut self, b: &SparseBelief) -> f64 {
        let corner = b.dot(&self.corners);
        if self.points.is_empty() {
            return corner;
        }
        let mut sig = 0u128;
        for &(s, p) in &b.entries {
            self.scratch[s as usize] = p;
            sig |= 1u128 << (s % 128);
        }
        let mut best = 0.0f64;
        self.work += self.points.len() as u64;
        for (((_, vi, ci), inv), &psig) in
            self.points.iter().zip(&self.inverse).zip(&self.signatures)
        {
            let delta = vi - ci;
            if delta >= best || psig & !sig != 0 {
                continue;
            }
            let mut phi = f64::INFINITY;
            self.work += inv.len() as u64;
            for &(s, q) in inv {
                let r = self.scratch[s as usize] * q;
                if r < phi {
                    phi = r;
                    if phi == 0.0 {
                        break;
                    }
                }
            }
            let cand = phi * delta;
            if cand < best {
                best = cand;
            }
        }
        for &(s, _) in &b.entries {
            self.scratch[s as usize] = 0.0;
        }
        corner + best
    }

    /// The value of every posterior in `succ`, per action.
    pub fn child_values(&mut self, succ: &[Successors]) -> Vec<Vec<f64>> {
        succ.iter()
            .map(|s| {
                s.items
                    .iter()
                    .map(|(_, _, post)| self.value(post))
                    .collect()
            })
            .collect()
    }

    /// `Q_U(b, a)` for every action, from the posteriors' values (as [`UpperBound::child_values`]
    /// gives them; values computed earlier are still valid, if looser, bounds).
    pub fn q_from(
        m: &TabularPomdp,
        b: &SparseBelief,
        succ: &[Successors],
        values: &[Vec<f64>],
    ) -> Vec<f64> {
        let g = m.discount();
        succ.iter()
            .zip(values)
            .enumerate()
            .map(|(a, (s, v))| {
                let future: f64 = s.items.iter().zip(v).map(|((_, p, _), x)| p * x).sum();
                Workspace::reward(m, b, a) + g * future
            })
            .collect()
    }

    /// `Q_U(b, a)` for every action, from the successors.
    pub fn q_values(
        &mut self,
        m: &TabularPomdp,
        b: &SparseBelief,
        succ: &[Successors],
    ) -> Vec<f64> {
        let v = self.child_values(succ);
        Self::q_from(m, b, succ, &v)
    }

    /// Records `V_U(b) ≤ v` (corners are lowered directly). Returns the value now held at `b`.
    pub fn update(&mut self, b: &SparseBelief, v: f64) -> f64 {
        if let [(s, _)] = b.entries[..] {
            let c = &mut self.corners[s as usize];
            *c = c.min(v);
            return *c;
        }
        let current = self.value(b);
        if v >= current {
            return current;
        }
        let corner = b.dot(&self.corners);
        let key = b.key();
        match self.index.get(&key) {
            Some(&i) => self.points[i].1 = v,
            None => {
                self.index.insert(key, self.points.len());
                self.inverse
                    .push(b.entries.iter().map(|&(s, p)| (s, 1.0 / p)).collect());
                self.signatures.push(
                    b.entries
                        .iter()
                        .fold(0u128, |acc, &(s, _)| acc | 1u128 << (s % 128)),
                );
                self.points.push((b.clone(), v, corner));
            }
        }
        v
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.corners.len() * 8
            + self
                .points
                .iter()
                .map(|(b, _, _)| b.entries.len() * 16 + 64)
                .sum::<usize>()
                * 2
    }
}
