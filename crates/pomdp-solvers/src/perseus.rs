//! Perseus (Spaan & Vlassis 2005): randomized point-based value iteration over a fixed belief set
//! gathered by random exploration; each iteration backs up beliefs in random order until every
//! belief's value has improved or held.

use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::TabularPomdp;
use rand::Rng;

use crate::belief::{SparseBelief, Workspace};
use crate::error::{Result, SolverError};
use crate::lower::{Alpha, LowerBound};
use crate::solver::{bellman_residual, largest_gain, Solver, Stats};
use crate::upper::UpperBound;

/// Parameters of [`Perseus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerseusConfig {
    /// Beliefs to gather.
    pub beliefs: usize,
    /// Steps of each random-exploration trajectory.
    pub trajectory_len: usize,
    /// The seed of exploration and of the backup order.
    pub seed: u64,
    /// Checked while the belief set and the initial bounds are computed.
    pub cancel: Cancel,
}

impl Default for PerseusConfig {
    /// 1000 beliefs from trajectories of 30 steps, seed 0.
    fn default() -> Self {
        PerseusConfig {
            beliefs: 1000,
            trajectory_len: 30,
            seed: 0,
            cancel: Cancel::NEVER,
        }
    }
}

/// The solver's state.
pub struct Perseus<'m> {
    m: &'m TabularPomdp,
    cancel: Cancel,
    lower: LowerBound,
    upper_at_b0: f64,
    ws: Workspace,
    beliefs: Vec<SparseBelief>,
    rng: SimRng,
    iterations: u64,
    backups: u64,
    /// The most the last iteration raised a belief's value.
    last_gain: f64,
}

impl<'m> Perseus<'m> {
    /// Gathers the belief set by random exploration from the initial belief.
    pub fn new(m: &'m TabularPomdp, cfg: PerseusConfig) -> Result<Self> {
        if cfg.beliefs == 0 || cfg.trajectory_len == 0 {
            return Err(SolverError::invalid(
                "Perseus parameters",
                "the belief count and trajectory length must be at least 1",
            ));
        }
        let b0 = SparseBelief::from_dense(m.initial_belief());
        let upper_at_b0 = UpperBound::from_fib_until(m, cfg.cancel)?.value(&b0);
        let mut ws = Workspace::new(m);
        let mut rng = rng_for(cfg.seed, 0);
        let mut beliefs = vec![b0.clone()];
        let mut keys = std::collections::HashSet::new();
        keys.insert(b0.key());
        let mut attempts = 0;
        while beliefs.len() < cfg.beliefs && attempts < cfg.beliefs * 4 && !cfg.cancel.requested() {
            attempts += 1;
            let mut b = b0.clone();
            for _ in 0..cfg.trajectory_len {
                let a = rng.random_range(0..m.n_actions());
                let succ = ws.successors(m, &b, a);
                if succ.items.is_empty() {
                    break;
                }
                let k = succ.sample(rng.random());
                b = succ.items.into_iter().nth(k).map(|x| x.2).unwrap_or(b);
                if keys.insert(b.key()) {
                    beliefs.push(b.clone());
                    if beliefs.len() >= cfg.beliefs {
                        break;
                    }
                }
            }
        }
        Ok(Perseus {
            m,
            cancel: cfg.cancel,
            lower: LowerBound::from_blind_until(m, cfg.cancel)?,
            upper_at_b0,
            ws,
            beliefs,
            rng: rng_for(cfg.seed, 1),
            iterations: 0,
            backups: 0,
            last_gain: f64::INFINITY,
        })
    }
}

impl Solver for Perseus<'_> {
    fn name(&self) -> &'static str {
        "perseus"
    }
    fn next_iter(&mut self) -> Result<()> {
        let old: Vec<f64> = self.beliefs.iter().map(|b| self.lower.value(b)).collect();
        let mut next: Vec<Alpha> = Vec::new();
        // each belief's value under the new set so far, raised as vectors join it
        let mut now = vec![f64::NEG_INFINITY; self.beliefs.len()];
        let mut todo: Vec<usize> = (0..self.beliefs.len()).collect();
        while !todo.is_empty() {
            if self.cancel.requested() {
                // an iteration cut short is dropped: the bound stays the last whole one's
                return Ok(());
            }
            let pick = self.rng.random_range(0..todo.len());
            let i = todo[pick];
            let b = &self.beliefs[i];
            let succ = self.ws.all_successors(self.m, b);
            let bk = self.lower.backup(self.m, b, &succ);
            self.backups += 1;
            let alpha = if bk.value >= old[i] {
                bk.alpha
            } else {
                self.lower.alpha(self.lower.best(b).0)
            };
            if !next.contains(&alpha) {
                for &j in &todo {
                    now[j] = now[j].max(self.beliefs[j].dot(&alpha.values));
                }
                next.push(alpha);
            }
            todo.retain(|&j| now[j] < old[j]);
        }
        self.lower.replace(next);
        self.last_gain = largest_gain(&self.lower, &self.beliefs, &old);
        self.iterations += 1;
        Ok(())
    }
    fn stats(&self) -> Stats {
        Stats::of_belief_set(
            &self.lower,
            &self.beliefs,
            self.upper_at_b0,
            self.iterations,
            self.backups,
        )
    }
    fn policy(&self) -> AlphaVectorPolicy {
        self.lower.policy()
    }
    fn write_policy(&self, w: &mut dyn std::io::Write, model: &str) -> std::io::Result<()> {
        self.lower.write_policy(w, model)
    }
    fn policy_len(&self) -> usize {
        self.lower.policy_len()
    }
    fn next_iteration_bytes(&self) -> usize {
        // the new set beside the old, which then moves to the archive
        2 * self.lower.set_bytes()
    }
    /// The values on the belief set have converged: the last iteration raised none by more than
    /// `precision`, and no backup at any of them would (Perseus backs up only some beliefs per
    /// iteration, so the first test alone can be fooled). The upper bound is the fixed FIB value,
    /// so the gap does not close.
    fn converged(&mut self, precision: f64) -> bool {
        self.last_gain <= precision
            && bellman_residual(self.m, &self.lower, &self.beliefs, &mut self.ws) <= precision
    }
}
