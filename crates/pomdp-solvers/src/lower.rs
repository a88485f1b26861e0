//! The lower bound: a set of alpha vectors, initialised from the blind policy, improved by
//! point-based backups, pruned pointwise and at sampled beliefs.

use barkeep_pomdp::bounds::{blind_lower_bound, BoundOptions};
use barkeep_pomdp::policy::{AlphaVector, AlphaVectorPolicy};
use barkeep_pomdp::TabularPomdp;

use crate::belief::{SparseBelief, Successors, Workspace};
use crate::error::Result;

/// One alpha vector of the lower bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Alpha {
    /// Its action.
    pub action: usize,
    /// Its values, one per state.
    pub values: Vec<f64>,
}

/// The lower bound `V_L(b) = max_α α · b`.
#[derive(Debug, Clone)]
pub struct LowerBound {
    n_states: usize,
    n_actions: usize,
    alphas: Vec<Alpha>,
    work: std::cell::Cell<u64>,
}

/// The result of backing up the lower bound at a belief.
pub struct LowerBackup {
    /// The new vector (for the best action at the belief).
    pub alpha: Alpha,
    /// Its value at the belief.
    pub value: f64,
    /// `Q_L(b, a)` for every action.
    pub q: Vec<f64>,
}

impl LowerBound {
    /// The blind-policy vectors (one per action), iterated to a loose tolerance: every iterate is a
    /// lower bound.
    pub fn from_blind(m: &TabularPomdp) -> Result<Self> {
        let blind = blind_lower_bound(
            m,
            &BoundOptions {
                tolerance: 1e-6,
                max_iterations: 10_000,
            },
        )?;
        Ok(LowerBound {
            n_states: m.n_states(),
            n_actions: m.n_actions(),
            alphas: blind
                .policy
                .vectors()
                .iter()
                .map(|v| Alpha {
                    action: v.action,
                    values: v.values.clone(),
                })
                .collect(),
            work: std::cell::Cell::new(0),
        })
    }

    /// The vectors.
    pub fn alphas(&self) -> &[Alpha] {
        &self.alphas
    }

    /// Work done so far by [`LowerBound::best`]: vectors times support entries.
    pub fn work(&self) -> u64 {
        self.work.get()
    }

    /// The best vector's index and value at `b`.
    #[inline]
    pub fn best(&self, b: &SparseBelief) -> (usize, f64) {
        self.work
            .set(self.work.get() + (self.alphas.len() * b.entries.len()) as u64);
        let mut best = (0, f64::NEG_INFINITY);
        for (i, a) in self.alphas.iter().enumerate() {
            let v = b.dot(&a.values);
            if v > best.1 {
                best = (i, v);
            }
        }
        best
    }

    /// `V_L(b)`.
    pub fn value(&self, b: &SparseBelief) -> f64 {
        self.best(b).1
    }

    /// The point-based backup at `b`: for each action, the best vector at each posterior, then the
    /// vector of the best action, built over every state. Observations `b` cannot produce take the
    /// best vector at `b` itself. `succ[a]` are the successors of `(b, a)`.
    pub fn backup(&self, m: &TabularPomdp, b: &SparseBelief, succ: &[Successors]) -> LowerBackup {
        let g = m.discount();
        let mut q = vec![0.0; m.n_actions()];
        let mut choices: Vec<Vec<(usize, usize)>> = Vec::with_capacity(m.n_actions());
        for (a, s) in succ.iter().enumerate() {
            let mut future = 0.0;
            let mut ch = Vec::with_capacity(s.items.len());
            for (o, p, post) in &s.items {
                let (i, v) = self.best(post);
                future += p * v;
                ch.push((*o, i));
            }
            q[a] = Workspace::reward(m, b, a) + g * future;
            choices.push(ch);
        }
        let a = (0..m.n_actions()).fold(0, |best, a| if q[a] > q[best] { a } else { best });
        let fallback = self.best(b).0;
        let mut choice = vec![fallback; m.n_observations()];
        for &(o, i) in &choices[a] {
            choice[o] = i;
        }
        // u(s') = Σ_o O(o | s', a) α_o(s'), then α(s) = R(s, a) + γ Σ_s' T(s' | s, a) u(s')
        let om = m.observation(a);
        let mut u = vec![0.0; self.n_states];
        for (s2, x) in u.iter_mut().enumerate() {
            let (cols, vals) = om.row(s2);
            *x = cols
                .iter()
                .zip(vals)
                .map(|(&o, &p)| p * self.alphas[choice[o as usize]].values[s2])
                .sum();
        }
        let mut values = vec![0.0; self.n_states];
        m.transition(a).mul_vec(&u, &mut values);
        let r = m.reward_vector(a);
        for (v, &r) in values.iter_mut().zip(r) {
            *v = r + g * *v;
        }
        let value = b.dot(&values);
        LowerBackup {
            alpha: Alpha { action: a, values },
            value,
            q,
        }
    }

    /// Adds a vector unless an existing one dominates it pointwise; removes those it dominates.
    /// Returns whether it was added.
    pub fn add(&mut self, alpha: Alpha) -> bool {
        let dominates = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(a, b)| a >= b);
        if self
            .alphas
            .iter()
            .any(|e| dominates(&e.values, &alpha.values))
        {
            return false;
        }
        self.alphas.retain(|e| !dominates(&alpha.values, &e.values));
        self.alphas.push(alpha);
        true
    }

    /// Keeps only the vectors that are the best at one of `beliefs` (the belief-based pruning of
    /// SARSOP and Perseus). Never leaves the set empty.
    pub fn prune(&mut self, beliefs: &[SparseBelief]) {
        if beliefs.is_empty() {
            return;
        }
        let mut keep = vec![false; self.alphas.len()];
        for b in beliefs {
            keep[self.best(b).0] = true;
        }
        let mut i = 0;
        self.alphas.retain(|_| {
            i += 1;
            keep[i - 1]
        });
    }

    /// Replaces the whole set (Perseus builds a new one per iteration).
    pub fn replace(&mut self, alphas: Vec<Alpha>) {
        if !alphas.is_empty() {
            self.alphas = alphas;
        }
    }

    /// The bound as a policy.
    pub fn policy(&self) -> AlphaVectorPolicy {
        let vectors = self
            .alphas
            .iter()
            .map(|a| AlphaVector {
                action: a.action,
                values: a.values.clone(),
            })
            .collect();
        // the vectors come from the model, so they have its sizes and finite values
        AlphaVectorPolicy::new(self.n_states, self.n_actions, vectors)
            .expect("lower-bound vectors match the model")
    }

    /// Bytes held by the vectors.
    pub fn memory_bytes(&self) -> usize {
        self.alphas.len() * (self.n_states * 8 + 32)
    }
}
