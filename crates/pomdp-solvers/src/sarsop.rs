//! A SARSOP-class solver (Kurniawati, Hsu & Lee 2008): trials from the initial belief guided by
//! both bounds sample near the optimally reachable belief space, the lower bound is pruned at the
//! sampled beliefs, and each trial targets an improvement of the root gap by a factor.

use std::collections::HashSet;

use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::TabularPomdp;

use crate::belief::{SparseBelief, Successors, Workspace};
use crate::error::{Result, SolverError};
use crate::lower::{LowerBound, Snapshot};
use crate::solver::{Solver, Stats};
use crate::upper::UpperBound;

/// Parameters of [`Sarsop`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SarsopConfig {
    /// The smallest gap a trial aims for at the root (the `--precision` target).
    pub precision: f64,
    /// Each trial aims to shrink the root gap to this fraction of itself (APPL's trial
    /// improvement factor).
    pub trial_improvement: f64,
    /// The deepest a trial goes.
    pub max_depth: usize,
    /// Prune the lower bound at the sampled beliefs every this many trials.
    pub prune_every: u64,
    /// After each trial, extra lower-bound backups at sampled beliefs drawn at random, until
    /// their work (vector–belief products) reaches this fraction of the work the trial spent on
    /// the upper bound (0 for plain trials; at most 5 per trial node). They spread the lower
    /// bound's improvement over the sampled belief space, as Perseus does, where trials are
    /// expensive; the rule counts work, not time, so runs stay reproducible.
    pub extra_backup_work: f64,
    /// The seed of those draws.
    pub seed: u64,
    /// Checked while the initial bounds are computed, so that a deadline or Ctrl-C stops a slow
    /// initialisation (the bounds are then looser, still bounds).
    pub cancel: Cancel,
}

impl Default for SarsopConfig {
    /// Precision 1e-3, improvement factor 0.5, depth 1000, pruning every 16 trials, no extra
    /// backups (they help Hallway2's lower bound and cost RockSample's; see BENCHMARKS.md), seed 0.
    fn default() -> Self {
        SarsopConfig {
            precision: 1e-3,
            trial_improvement: 0.5,
            max_depth: 1000,
            prune_every: 16,
            extra_backup_work: 0.0,
            seed: 0,
            cancel: Cancel::NEVER,
        }
    }
}

impl SarsopConfig {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<()> {
        if !(self.precision > 0.0 && self.precision.is_finite()) {
            return Err(SolverError::invalid(
                "precision",
                format!("{} must be positive", self.precision),
            ));
        }
        if !(self.trial_improvement > 0.0 && self.trial_improvement < 1.0) {
            return Err(SolverError::invalid(
                "trial improvement factor",
                "must be in (0, 1)",
            ));
        }
        if self.max_depth == 0 || self.prune_every == 0 {
            return Err(SolverError::invalid(
                "depth / pruning interval",
                "must be at least 1",
            ));
        }
        Ok(())
    }
}

/// The solver's state.
pub struct Sarsop<'m> {
    m: &'m TabularPomdp,
    cfg: SarsopConfig,
    lower: LowerBound,
    upper: UpperBound,
    ws: Workspace,
    b0: SparseBelief,
    sampled: Vec<SparseBelief>,
    sampled_keys: HashSet<Vec<(u32, i64)>>,
    trials: u64,
    backups: u64,
    bounds: (f64, f64),
    rng: barkeep_pomdp::rng::SimRng,
    /// The improvement factor in force: halved after a trial that left the root's bounds as they
    /// were (so the next goes deeper), back to the configured one after progress.
    kappa: f64,
    /// The last trial left the root's bounds as they were: the next one drops SARSOP's early stop
    /// and runs to HSVI's gap criterion, which always makes progress.
    stalled: bool,
}

struct Node {
    b: SparseBelief,
    succ: Vec<Successors>,
    /// Upper-bound values of the posteriors, per action, from the descent (empty at the leaf).
    up: Vec<Vec<f64>>,
    /// The lower bound at the belief and its posteriors during the descent.
    lower: Option<Snapshot>,
    /// The (action, observation item) the trial followed from here.
    next: Option<(usize, usize)>,
}

impl<'m> Sarsop<'m> {
    /// Initialises the bounds (blind lower, FIB upper).
    pub fn new(m: &'m TabularPomdp, cfg: SarsopConfig) -> Result<Self> {
        cfg.validate()?;
        let lower = LowerBound::from_blind_until(m, cfg.cancel)?;
        let mut upper = UpperBound::from_fib_until(m, cfg.cancel)?;
        let b0 = SparseBelief::from_dense(m.initial_belief());
        let bounds = (lower.value(&b0), upper.value(&b0));
        Ok(Sarsop {
            m,
            cfg,
            lower,
            upper,
            ws: Workspace::new(m),
            b0,
            sampled: Vec::new(),
            sampled_keys: HashSet::new(),
            trials: 0,
            backups: 0,
            bounds,
            rng: barkeep_pomdp::rng::rng_for(cfg.seed, 0),
            kappa: cfg.trial_improvement,
            stalled: false,
        })
    }

    fn expand(&mut self, b: SparseBelief) -> Node {
        let succ = self.ws.all_successors(self.m, &b);
        Node {
            b,
            succ,
            up: Vec::new(),
            lower: None,
            next: None,
        }
    }

    fn remember(&mut self, b: &SparseBelief) {
        if self.sampled_keys.insert(b.key()) {
            self.sampled.push(b.clone());
        }
    }

    /// Backs up the lower bound at `b` and keeps the new vector if it raises the value there
    /// (from the descent's snapshot when there is one: the same backup, fewer products).
    fn improve_lower(&mut self, b: &SparseBelief, succ: &[Successors], snap: Option<&Snapshot>) {
        let lb = match snap {
            Some(snap) => self.lower.backup_since(self.m, b, succ, snap),
            None => self.lower.backup(self.m, b, succ),
        };
        if lb.value > lb.before + 1e-12 {
            self.lower.add_keeping_indices(lb.alpha);
        }
    }

    /// Backs up both bounds at a node. The posteriors' upper values from the descent are reused
    /// (upper values only fall, so they are still bounds), except the one the trial went on to.
    fn backup(&mut self, node: &mut Node) {
        self.improve_lower(&node.b, &node.succ, node.lower.as_ref());
        if node.up.is_empty() {
            node.up = self.upper.child_values_lazy(self.m, &node.b, &node.succ);
        } else if let Some((a, k)) = node.next {
            node.up[a][k] = self.upper.value(&node.succ[a].items[k].2);
        }
        let q = UpperBound::q_from(self.m, &node.b, &node.succ, &node.up);
        let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.upper.update(&node.b, best);
        self.backups += 1;
    }

    /// Bellman updates of the upper bound at the corners `e_s` of `states` (all from the current
    /// bound, then recorded together). Returns how many fell.
    fn backup_corners(&mut self, states: &[usize]) -> usize {
        let mut values = Vec::with_capacity(states.len());
        for &s in states {
            let b = SparseBelief {
                entries: vec![(s as u32, 1.0)],
            };
            let succ = self.ws.all_successors(self.m, &b);
            let up = self.upper.child_values_lazy(self.m, &b, &succ);
            let q = UpperBound::q_from(self.m, &b, &succ, &up);
            let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            values.push((s, best));
            self.backups += 1;
        }
        self.upper.update_corners(&values)
    }

    /// One trial: down from the root along the bounds' guidance, then back up the path.
    fn trial(&mut self) {
        let g = self.m.discount();
        let (l0, u0) = self.bounds;
        let eps = (self.kappa * (u0 - l0)).max(self.cfg.precision);
        let (mut lt, mut ut) = (l0, l0 + eps);
        let upper_work0 = self.upper.work();
        let mut path: Vec<Node> = Vec::new();
        let mut b = self.b0.clone();
        let mut depth = 0;
        loop {
            let mut node = self.expand(b);
            let snap = self.lower.snapshot(&node.b, &node.succ);
            let l_b = snap.at.1;
            let u_b = self.upper.value(&node.b);
            let scale = g.powi(-(depth as i32));
            // HSVI's criterion (the gap is small enough at this depth), or SARSOP's: even the
            // upper bound cannot lift the root's lower target, and the upper target is met
            let gap_small = u_b - l_b <= eps * scale;
            let no_gain = u_b <= lt && u_b <= ut.max(l_b + eps * scale);
            // a deadline or Ctrl-C ends the descent here: the path so far is backed up as usual
            // (a gap that is not a number ends the descent too: nothing below it can be trusted)
            if depth >= self.cfg.max_depth
                || gap_small
                || !(u_b - l_b).is_finite()
                || (depth > 0 && no_gain && !self.stalled)
                || (depth > 0 && self.cfg.cancel.requested())
            {
                node.lower = Some(snap);
                path.push(node);
                break;
            }
            // the targets of SARSOP's sampling
            let lo: Vec<Vec<f64>> = snap
                .posts
                .iter()
                .map(|p| p.iter().map(|&(_, v)| v).collect())
                .collect();
            node.lower = Some(snap);
            let q_lower: Vec<f64> = (0..self.m.n_actions())
                .map(|a| {
                    let f: f64 = node.succ[a]
                        .items
                        .iter()
                        .zip(&lo[a])
                        .map(|((_, p, _), l)| p * l)
                        .sum();
                    Workspace::reward(self.m, &node.b, a) + g * f
                })
                .collect();
            node.up = self.upper.child_values_lazy(self.m, &node.b, &node.succ);
            let q_upper = UpperBound::q_from(self.m, &node.b, &node.succ, &node.up);
            let ql = q_lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let l_new = lt.max(ql);
            let u_new = ut.max(ql + eps * scale);
            let a = (0..q_upper.len()).fold(
                0,
                |best, a| if q_upper[a] > q_upper[best] { a } else { best },
            );
            let items = &node.succ[a].items;
            if items.is_empty() {
                path.push(node);
                break;
            }
            let lows = &lo[a];
            let ups = &node.up[a];
            // the observation of largest weighted excess uncertainty (HSVI's choice)
            let child_eps = eps * scale / g;
            let excess = |k: usize| items[k].1 * (ups[k] - lows[k] - child_eps);
            let k =
                (0..items.len()).fold(0, |best, k| if excess(k) > excess(best) { k } else { best });
            let r = Workspace::reward(self.m, &node.b, a);
            let (mut sum_l, mut sum_u) = (0.0, 0.0);
            for j in 0..items.len() {
                if j != k {
                    sum_l += items[j].1 * lows[j];
                    sum_u += items[j].1 * ups[j];
                }
            }
            let pk = items[k].1;
            lt = (l_new - r - g * sum_l) / (g * pk);
            ut = (u_new - r - g * sum_u) / (g * pk);
            b = items[k].2.clone();
            node.next = Some((a, k));
            self.remember(&node.b);
            path.push(node);
            depth += 1;
        }
        for node in path.iter_mut().rev() {
            self.backup(node);
        }
        let budget = self.cfg.extra_backup_work * (self.upper.work() - upper_work0) as f64;
        let lower_work0 = self.lower.work();
        for _ in 0..5 * path.len() {
            if self.sampled.is_empty() || (self.lower.work() - lower_work0) as f64 >= budget {
                break;
            }
            let i = rand::Rng::random_range(&mut self.rng, 0..self.sampled.len());
            let b = self.sampled[i].clone();
            let succ = self.ws.all_successors(self.m, &b);
            self.improve_lower(&b, &succ, None);
            self.backups += 1;
        }
        self.lower.compact();
        self.trials += 1;
        if self.trials % self.cfg.prune_every == 0 {
            let mut beliefs = self.sampled.clone();
            beliefs.push(self.b0.clone());
            self.lower.prune(&beliefs);
        }
        let l = self.lower.value(&self.b0);
        let mut u = self.upper.value(&self.b0);
        let mut progressed = l > l0 + 1e-12 || u < u0 - 1e-12;
        if !progressed {
            // The path's beliefs agree with their backups, yet the root's gap stands: what holds
            // it up is outside the path, typically the corners. Posteriors never reach a corner
            // exactly, so nothing else lowers them, and near a corner the sawtooth is the corner
            // value (Tiger with an improvement factor of 0.8 stalled here at 21.02). The trial's
            // leaf is where it gave up: its corners are backed up.
            let states: Vec<usize> = path
                .last()
                .map(|n| n.b.entries.iter().map(|&(s, _)| s as usize).collect())
                .unwrap_or_default();
            if self.backup_corners(&states) > 0 {
                u = self.upper.value(&self.b0);
                progressed = u < u0 - 1e-12;
            }
        }
        self.kappa = if progressed {
            self.cfg.trial_improvement
        } else {
            (self.kappa * 0.5).max(1e-6)
        };
        self.stalled = !progressed;
        // the raw bounds: if they ever crossed, the executor says so instead of a zero gap
        self.bounds = (l, u);
    }
}

impl Solver for Sarsop<'_> {
    fn name(&self) -> &'static str {
        "sarsop"
    }
    fn next_iter(&mut self) -> Result<()> {
        self.trial();
        Ok(())
    }
    fn stats(&self) -> Stats {
        Stats {
            trials: self.trials,
            backups: self.backups,
            lower: self.bounds.0,
            upper: self.bounds.1,
            alphas: self.lower.len(),
            beliefs: self.upper.len(),
            memory_bytes: self.lower.memory_bytes()
                + self.upper.memory_bytes()
                + self
                    .sampled
                    .iter()
                    .map(|b| b.entries.len() * 16 * 3 + 64)
                    .sum::<usize>(),
        }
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
        if (self.trials + 1) % self.cfg.prune_every == 0 {
            self.lower.set_bytes()
        } else {
            0
        }
    }
}
