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
    index: HashMap<Vec<(u32, i64)>, usize>,
    scratch: Vec<f64>,
}

impl UpperBound {
    /// Corner values from the fast informed bound: `V(e_s) = max_a α_a(s)`.
    pub fn from_fib(m: &TabularPomdp) -> Result<Self> {
        let fib = fib_upper_bound(m, &BoundOptions { tolerance: 1e-6, max_iterations: 10_000 })?;
        let n = m.n_states();
        let corners = (0..n)
            .map(|s| fib.policy.vectors().iter().map(|v| v.values[s]).fold(f64::NEG_INFINITY, f64::max))
            .collect();
        Ok(UpperBound {
            corners,
            points: Vec::new(),
            index: HashMap::new(),
            scratch: vec![0.0; n],
        })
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
        for &(s, p) in &b.entries {
            self.scratch[s as usize] = p;
        }
        let mut best = 0.0f64;
        for (bi, vi, ci) in &self.points {
            let delta = vi - ci;
            if delta >= best {
                continue;
            }
            let mut phi = f64::INFINITY;
            for &(s, q) in &bi.entries {
                let r = self.scratch[s as usize] / q;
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

    /// `Q_U(b, a)` for every action, from the successors.
    pub fn q_values(&mut self, m: &TabularPomdp, b: &SparseBelief, succ: &[Successors]) -> Vec<f64> {
        let g = m.discount();
        succ.iter()
            .enumerate()
            .map(|(a, s)| {
                let future: f64 = s.items.iter().map(|(_, p, post)| p * self.value(post)).sum();
                Workspace::reward(m, b, a) + g * future
            })
            .collect()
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
                self.points.push((b.clone(), v, corner));
            }
        }
        v
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.corners.len() * 8 + self.points.iter().map(|(b, _, _)| b.entries.len() * 16 + 64).sum::<usize>() * 2
    }
}
