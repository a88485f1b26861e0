//! PBVI (Pineau, Gordon & Thrun 2003): value backups over a belief set that grows by stochastic
//! simulation with exploratory action (SSEA): each belief adds the successor, over its actions,
//! farthest (L1) from the set.

use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::rng::{rng_for, SimRng};
use barkeep_pomdp::TabularPomdp;
use rand::Rng;

use crate::belief::{SparseBelief, Workspace};
use crate::error::{Result, SolverError};
use crate::lower::LowerBound;
use crate::solver::{bellman_residual, largest_gain, Solver, Stats};
use crate::upper::UpperBound;

/// Parameters of [`Pbvi`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PbviConfig {
    /// Backup sweeps over the set between expansions (PBVI's horizon per expansion).
    pub sweeps_per_expansion: usize,
    /// The largest belief set.
    pub max_beliefs: usize,
    /// The seed of the expansion's sampling.
    pub seed: u64,
    /// Checked while the initial bounds are computed.
    pub cancel: Cancel,
}

impl Default for PbviConfig {
    /// 10 sweeps per expansion, at most 100 000 beliefs, seed 0.
    fn default() -> Self {
        PbviConfig {
            sweeps_per_expansion: 10,
            max_beliefs: 100_000,
            seed: 0,
            cancel: Cancel::NEVER,
        }
    }
}

/// The solver's state.
pub struct Pbvi<'m> {
    m: &'m TabularPomdp,
    cfg: PbviConfig,
    lower: LowerBound,
    upper_at_b0: f64,
    ws: Workspace,
    beliefs: Vec<SparseBelief>,
    rng: SimRng,
    sweeps: u64,
    backups: u64,
    /// The most the last sweep raised a belief's value.
    last_gain: f64,
    /// Whether the last expansion added a belief (true before the first).
    grew: bool,
}

impl<'m> Pbvi<'m> {
    /// Starts from the initial belief, the blind lower bound and the FIB upper bound (which PBVI
    /// does not improve).
    pub fn new(m: &'m TabularPomdp, cfg: PbviConfig) -> Result<Self> {
        if cfg.sweeps_per_expansion == 0 || cfg.max_beliefs == 0 {
            return Err(SolverError::invalid(
                "PBVI parameters",
                "sweeps per expansion and the belief cap must be at least 1",
            ));
        }
        let b0 = SparseBelief::from_dense(m.initial_belief());
        let upper_at_b0 = UpperBound::from_fib_until(m, cfg.cancel)?.value(&b0);
        Ok(Pbvi {
            m,
            cfg,
            lower: LowerBound::from_blind_until(m, cfg.cancel)?,
            upper_at_b0,
            ws: Workspace::new(m),
            beliefs: vec![b0],
            rng: rng_for(cfg.seed, 0),
            sweeps: 0,
            backups: 0,
            last_gain: f64::INFINITY,
            grew: true,
        })
    }

    fn expand(&mut self) {
        let mut added = Vec::new();
        for b in &self.beliefs {
            if self.beliefs.len() + added.len() >= self.cfg.max_beliefs
                || self.cfg.cancel.requested()
            {
                break;
            }
            let mut best: Option<(f64, SparseBelief)> = None;
            for a in 0..self.m.n_actions() {
                let succ = self.ws.successors(self.m, b, a);
                if succ.items.is_empty() {
                    continue;
                }
                // sample an observation
                let pick = succ.sample(self.rng.random());
                let cand = succ.items.into_iter().nth(pick).map(|x| x.2);
                if let Some(c) = cand {
                    let d = self
                        .beliefs
                        .iter()
                        .chain(&added)
                        .map(|x| x.l1(&c))
                        .fold(f64::INFINITY, f64::min);
                    if d > 1e-9 && best.as_ref().is_none_or(|(bd, _)| d > *bd) {
                        best = Some((d, c));
                    }
                }
            }
            if let Some((_, c)) = best {
                added.push(c);
            }
        }
        self.grew = !added.is_empty() && self.beliefs.len() < self.cfg.max_beliefs;
        self.beliefs.extend(added);
    }
}

impl Solver for Pbvi<'_> {
    fn name(&self) -> &'static str {
        "pbvi"
    }
    fn next_iter(&mut self) -> Result<()> {
        // one synchronous sweep: every belief backed up against the current set
        let old: Vec<f64> = self.beliefs.iter().map(|b| self.lower.value(b)).collect();
        let mut next = LowerBound::clone(&self.lower);
        let mut fresh = Vec::with_capacity(self.beliefs.len());
        for b in &self.beliefs {
            if self.cfg.cancel.requested() {
                // a sweep cut short is dropped: the bound stays what the last whole sweep made it
                return Ok(());
            }
            let succ = self.ws.all_successors(self.m, b);
            let bk = self.lower.backup(self.m, b, &succ);
            self.backups += 1;
            fresh.push(bk.alpha);
        }
        // the new vectors and the old ones, pruned to the best at each belief: where an old vector
        // is still better it stays, so the bound never decreases at a belief of the set
        fresh.extend(self.lower.alphas());
        next.replace(fresh);
        next.prune(&self.beliefs);
        self.lower = next;
        self.sweeps += 1;
        self.last_gain = largest_gain(&self.lower, &self.beliefs, &old);
        if self.sweeps % self.cfg.sweeps_per_expansion as u64 == 0 {
            self.expand();
        }
        Ok(())
    }
    fn stats(&self) -> Stats {
        Stats::of_belief_set(
            &self.lower,
            &self.beliefs,
            self.upper_at_b0,
            self.sweeps,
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
        // a sweep builds the next bound beside the current one
        self.lower.memory_bytes() + 2 * self.lower.set_bytes()
    }
    /// The belief set stopped growing (its last expansion found no new belief, or it is full)
    /// and the values on it have converged: the last sweep raised none by more than `precision`
    /// and no backup at any belief of the set would. The FIB upper bound is fixed, so the gap does
    /// not close. (On models whose reachable beliefs never repeat, Tiger's, the set grows until
    /// its cap: PBVI then stops on time or iterations.)
    fn converged(&mut self, precision: f64) -> bool {
        !self.grew
            && self.last_gain <= precision
            && bellman_residual(self.m, &self.lower, &self.beliefs, &mut self.ws) <= precision
    }
}
