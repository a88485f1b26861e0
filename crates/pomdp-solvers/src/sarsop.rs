//! A SARSOP-class solver (Kurniawati, Hsu & Lee 2008): trials from the initial belief guided by
//! both bounds sample near the optimally reachable belief space, the lower bound is pruned at the
//! sampled beliefs, and each trial targets an improvement of the root gap by a factor.
//!
//! What it has of SARSOP, each part switchable so that its effect can be measured
//! (BENCHMARKS.md, "SARSOP's belief tree, action pruning and observed classes"):
//! - **the belief tree kept across trials** ([`SarsopConfig::belief_tree`]): a node per belief
//!   reached, shared by equal beliefs, holding the lower bound's record there (and, once the
//!   belief has been reached twice, at its posteriors), so that revisits and the pruning of
//!   vectors read only the vectors added since;
//! - **action branches pruned by the bounds** ([`SarsopConfig::prune_actions`]): an action whose
//!   upper Q at a node fell below the best lower Q is not expanded there again;
//! - **mixed observability** ([`SarsopConfig::observed_classes`]): the fully observed part is
//!   found in the flat model ([`StateClasses`]) and vectors are kept per class, as a MOMDP
//!   solver's are (Ong, Png, Hsu & Lee 2010);
//! - **selective deep sampling by a binning predictor** ([`SarsopConfig::predictor`], off by
//!   default): a trial stops at `b` when `V̂(b) ≤ L_target` and `U(b) ≤ max(U_target, L(b) +
//!   ε γ^-t)`, with V̂ learned by binning beliefs on their first upper bound and their entropy.
//!   Without it V̂ is the upper bound itself (HSVI's optimism), the default because the
//!   predictor was measured no better at 20 and 60 CPU-s on the benchmarks, and worse on
//!   RockSample 5,7 at 60 s (BENCHMARKS.md, "The binning predictor");
//! - **δ-dominance pruning of vectors** ([`SarsopConfig::delta_dominance`], off by default): a
//!   vector best at no sampled belief stays if it is not δ-dominated where it was made (below),
//!   measured worse at δ = 0.05 and 0.2 on the four flat benchmarks (BENCHMARKS.md, "SARSOP's
//!   memory at most APPL's on all five, δ-dominance").
//!
//! Beyond the paper, **LP backups of the root** ([`SarsopConfig::lp_root_share`], off by
//! default): now and then the root is backed up with its posteriors read by LP interpolation of
//! the upper bound's points ([`UpperBound::value_lp`], HSVI's first interpolation and GapMin's)
//! instead of the sawtooth, and the least such value is reported as the root's upper bound when it
//! is lower (BENCHMARKS.md, "LP interpolation of the upper bound").
//!
//! Also beyond the paper, the **two-step delayed-state upper bound**
//! ([`SarsopConfig::delayed_upper`], on by default; [`barkeep_pomdp::delayed`]): the paper starts
//! the upper bound from FIB, the value when the state is revealed one step late; this is the value
//! when it is revealed two steps late, never looser, read beside the sawtooth (the lesser wins),
//! and completing the sawtooth's best point at the rest of the belief
//! ([`SarsopConfig::refined_sawtooth`]).
//!
//! And beyond the paper, **rollouts of the lower bound's policy** ([`SarsopConfig::rollouts`], on
//! by default): between trials, a path from the root that takes the best vector's action at each
//! belief and draws the observation by its probability, with the lower bound backed up along it
//! for the actions taken, deepest first. SARSOP's trials go where the upper bound is optimistic,
//! so the beliefs the lower bound's own policy reaches can stay unvisited. Its vectors then value
//! the policy far below what it earns. On Hallway2 a 15-s bound of 0.39 belongs to a policy that
//! simulates to 0.54. The rollouts run more often while they raise the root's lower bound and
//! less often while they do not.
//!
//! What differs from the paper:
//! - **the trials draw their observation** ([`SarsopConfig::sample_observations`], on by default):
//!   with probability proportional to its share `p(o) (U − L)` of the gap the action leaves,
//!   where the paper, like HSVI, takes the observation of largest weighted excess uncertainty
//!   `p(o) (U − L − ε γ^-t)` (still the choice when every share is zero, and with the option
//!   off);
//! - **one binning grid**: the paper keeps several grids of different resolutions and predicts
//!   with the one that has erred least; here one 10 × 10 grid, the bin's value the mean lower
//!   bound after backup of its beliefs, clamped to the belief's bounds (`Bins`);
//! - **δ-dominance checked at one belief per vector**: vectors are pruned pointwise (a new
//!   vector removes those it dominates) and by the sampled beliefs (a vector best at none of
//!   them leaves the set); with δ > 0 a vector best at none of them stays if, at its own belief
//!   (the tree node whose backup made it), the best vector there does not δ-dominate it. The
//!   paper asks for the δ-neighbourhood of every sampled belief; checking every vector at every
//!   belief would cost a product per pair at every pruning, so only the vector's own belief is
//!   read (our simplification). Pruned vectors that a kept vector's plan continues with move to
//!   an archive written with the policy, so that the policy followed directly is worth its bound
//!   ([`crate::lower`]);
//! - trials that stall halve the improvement factor and back up the leaf's corners
//!   ([`Sarsop`]'s trial), which the paper does not need to say;
//! - the classes are found in the flat tables, also for a POMDPX model that declares `fullyObs`
//!   variables (whose values the reader adds to the observation, so the detection finds them,
//!   or a finer split: TagAvoid's 29 robot cells give 58 classes, the tagged states apart); the
//!   declared split serves the policy file, written in APPL's factored form
//!   ([`LowerBound::write_policy_factored`]); the upper bound stays one set of points over the
//!   flat states (scanned per class).

use barkeep_pomdp::bounds::{BoundOptions, Cancel};
use barkeep_pomdp::policy::AlphaVectorPolicy;
use barkeep_pomdp::TabularPomdp;

use crate::belief::{BeliefIndex, PackedBelief, SparseBelief, Successors, Workspace};
use crate::classes::StateClasses;
use crate::error::{Result, SolverError};
use crate::lower::{LowerBackup, LowerBound, Record, Snapshot};
use crate::solver::{Solver, Stats};
use crate::upper::UpperBound;
use barkeep_pomdp::delayed::{delayed_size, delayed_upper_bound};
use std::sync::Arc;

/// The most memory [`SarsopConfig::delayed_upper`]'s bound takes by default; a model whose bound
/// would take more is solved without it.
pub const DELAYED_MAX_BYTES: usize = 256 << 20;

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
    /// Keep the beliefs the trials reach, with what the lower bound said at them (and, from a
    /// second visit on, at their posteriors: most beliefs are reached once, and their
    /// posteriors' records would only hold memory), across trials (SARSOP's belief tree, shared
    /// by equal beliefs): a visit then reads only the vectors added since the last one, and the
    /// pruning of the vectors at the sampled beliefs too. The bounds are exactly those without
    /// it; only the work falls.
    pub belief_tree: bool,
    /// Prune action branches in the belief tree: at a belief where `Q_U(b, a)` fell below the
    /// best `Q_L(b, a')`, action `a` is not optimal (the optimum does not move, and upper values
    /// only fall), and its successors are no longer computed, valued or backed up there. The
    /// upper bound's backups are unchanged by it (a pruned action's upper Q stays below the
    /// best); a lower backup could differ only where pruning the vectors has since lowered the
    /// bound at a posterior (it can, at beliefs that are not sampled). Needs `belief_tree`.
    pub prune_actions: bool,
    /// Find the fully observed part of the model ([`StateClasses::detect`]) and keep each
    /// α-vector made at a belief inside one class over that class's states only: far less
    /// memory, and a belief is read against its class's vectors only (RockSample 7,8: 256 of
    /// its 12 545 states per vector). Nothing changes on a model without such a part.
    pub observed_classes: bool,
    /// Selective deep sampling by a binning predictor of the optimal value (SARSOP's V̂): a
    /// trial stops at a belief when the predicted value there cannot lift the root's lower
    /// target (and the upper target is met), instead of when the upper bound cannot. The
    /// prediction is the mean lower bound, after backup, of the tree's beliefs in the same bin of
    /// (upper bound on the first visit, entropy), clamped to the belief's bounds, or the upper
    /// bound in an empty bin (`Bins`). Needs `belief_tree`.
    pub predictor: bool,
    /// δ-dominance pruning of the lower bound's vectors (SARSOP's δ, an L1 distance between
    /// beliefs, in `[0, 2]`; 0 turns it off). The vectors best at no sampled belief leave the set
    /// as without it, except one that is not δ-dominated at its own belief (the tree node whose
    /// backup made it) by the best vector there
    /// ([`LowerBound::delta_dominated`]): it may be the best at beliefs near that one, which the
    /// trials have not sampled. Needs `belief_tree`.
    pub delta_dominance: f64,
    /// The share of the upper bound's work, in `[0, 1)`, spent on backing up the root with its
    /// posteriors read by LP interpolation ([`UpperBound::value_lp`]) instead of the sawtooth (0
    /// turns it off). After a trial, such a backup runs once the sawtooth's work since the last
    /// one is at least `(1 − share) / share` times that one's LP work. Over the same points the
    /// LP is tighter (Hallway2: 0.887 → 0.866 at 60 s). The least such value is reported as the
    /// root's upper bound where it is below the sawtooth's, but it is not added to the bound's
    /// points: the trials aim and read as without it (fed to their targets, it cost Hallway2's
    /// lower bound more than the LP gained).
    pub lp_root_share: f64,
    /// Read the two-step delayed-state bound ([`barkeep_pomdp::delayed`]) beside the sawtooth:
    /// its corner values start the upper bound, and every value is the lesser of the two
    /// (computed first, so that the sawtooth's scan stops at the first point that cannot beat
    /// it). Skipped where every node's posterior is a single state (RockSample: the bound is
    /// then FIB's vectors backed up once, which the trials do anyway) and where it would take
    /// more than [`DELAYED_MAX_BYTES`]. At 60 CPU-s it takes Hallway2's gap from 0.477 to 0.426
    /// and TagAvoid's from 2.07 to 1.51 (BENCHMARKS.md).
    pub delayed_upper: bool,
    /// With [`SarsopConfig::delayed_upper`]: complete the sawtooth's best point by the delayed
    /// bound instead of the corners ([`UpperBound::set_base`]). Default on; at 60 CPU-s it takes
    /// Hallway2's gap from 0.415 to 0.374 and TagAvoid's from 1.35 to 0.98 (BENCHMARKS.md).
    pub refined_sawtooth: bool,
    /// Rollouts of the lower bound's own policy between the trials ([`Sarsop`]'s `rollout`): from
    /// the root, the action of the best vector at each belief and an observation drawn by its
    /// probability, then the lower bound backed up along the path for the actions taken. The
    /// trials follow the upper bound, so the beliefs the lower bound's policy reaches can stay
    /// unvisited, and its vectors worth far less than the policy (Hallway2: a 15-s bound of 0.39
    /// for a policy that simulates to 0.54). One runs every second trial at first, twice as often
    /// after one that raised the root's lower bound and half as often (down to one in 64) after
    /// one that did not. Default on (BENCHMARKS.md, "Rollouts of the lower bound's policy").
    pub rollouts: bool,
    /// Draw the observation a trial goes on with, with probability proportional to its share
    /// `p(o) (U − L)` of the gap the chosen action leaves, instead of taking the largest share
    /// less the depth's tolerance (HSVI's and the SARSOP paper's weighted excess uncertainty,
    /// which is still the choice when every share is zero). The draws come from the seed.
    /// Default on: at 60 CPU-s it lowered the gap on Hallway, Tag and RockSample 6,8
    /// (BENCHMARKS.md, "Trials that draw their observation").
    pub sample_observations: bool,
    /// The most memory the delayed-state bound may take (default [`DELAYED_MAX_BYTES`]; a
    /// memory budget lowers it to a quarter of the budget).
    pub delayed_max_bytes: usize,
    /// Checked while the initial bounds are computed, so that a deadline or Ctrl-C stops a slow
    /// initialisation (the bounds are then looser, still bounds).
    pub cancel: Cancel,
}

impl Default for SarsopConfig {
    /// Precision 1e-3, improvement factor 0.5, depth 1000, pruning every 16 trials, no extra
    /// backups (they help Hallway2's lower bound and cost RockSample's; see BENCHMARKS.md), seed 0,
    /// the belief tree with action-branch pruning, the delayed-state upper bound, rollouts of the
    /// lower bound's policy.
    fn default() -> Self {
        SarsopConfig {
            precision: 1e-3,
            trial_improvement: 0.5,
            max_depth: 1000,
            prune_every: 16,
            extra_backup_work: 0.0,
            seed: 0,
            belief_tree: true,
            prune_actions: true,
            observed_classes: true,
            predictor: false,
            delta_dominance: 0.0,
            lp_root_share: 0.0,
            delayed_upper: true,
            refined_sawtooth: true,
            rollouts: true,
            sample_observations: true,
            delayed_max_bytes: DELAYED_MAX_BYTES,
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
        if self.predictor && !self.belief_tree {
            return Err(SolverError::invalid(
                "binning predictor",
                "needs the belief tree, whose beliefs it learns from",
            ));
        }
        if !(0.0..=2.0).contains(&self.delta_dominance) {
            return Err(SolverError::invalid(
                "δ-dominance",
                format!("{} is not an L1 distance in [0, 2]", self.delta_dominance),
            ));
        }
        if self.delta_dominance > 0.0 && !self.belief_tree {
            return Err(SolverError::invalid(
                "δ-dominance",
                "needs the belief tree, whose nodes are the vectors' own beliefs",
            ));
        }
        if !(0.0..1.0).contains(&self.lp_root_share) {
            return Err(SolverError::invalid(
                "LP root share",
                format!(
                    "{} is not a share of the work in [0, 1)",
                    self.lp_root_share
                ),
            ));
        }
        if self.prune_actions && !self.belief_tree {
            return Err(SolverError::invalid(
                "action-branch pruning",
                "needs the belief tree, which keeps what was pruned where",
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
    /// The beliefs the trials went on from, once each (by their rounded key): the vectors are
    /// pruned at these.
    sampled: SampledSet,
    /// The sampled beliefs by a hash of their rounded key (compared on a match: no copy).
    sampled_keys: BeliefIndex,
    tree: Tree,
    /// Action branches pruned so far.
    pruned_branches: u64,
    /// The last count of the bytes held, and the trial it was made at.
    memory: std::cell::Cell<(u64, usize)>,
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
    /// The binning predictor, with [`SarsopConfig::predictor`].
    bins: Option<Bins>,
    /// With δ-dominance: each vector's own belief (by id, the tree node whose backup made it).
    witness: rustc_hash::FxHashMap<u64, u32>,
    /// With [`SarsopConfig::lp_root_share`]: the sawtooth work at which the next LP backup of the
    /// root is due, and how many have run.
    lp_due_at: u64,
    lp_root_backups: u64,
    /// The least root value those backups gave (∞ before the first): the reported upper bound
    /// when below the sawtooth's. It is not a point of the upper bound: the trials' targets come
    /// from the sawtooth's root value, as without them.
    lp_upper: f64,
    /// With [`SarsopConfig::rollouts`]: a rollout runs every this many trials, counted by
    /// `rollout_due`; and how many have run.
    rollout_every: u64,
    rollout_due: u64,
    rollouts: u64,
}

/// SARSOP's binning predictor of the optimal value: a grid over two features of a belief, its
/// upper bound when the trials first reach it and its entropy, each cell holding the mean of the
/// lower-bound values (after backup) of the tree's beliefs that fall in it. A belief's predicted
/// value is its cell's mean, clamped to the belief's own bounds (the optimum lies between them),
/// or its upper bound when the cell is empty. The paper keeps several such grids of different
/// resolutions and uses the one whose predictions erred least; this is one grid of
/// [`Bins::CELLS`] × [`Bins::CELLS`] (our simplification).
struct Bins {
    /// The range of the first feature: the least lower-bound value of a state and the greatest
    /// upper-bound one, between which every belief's bounds lie.
    value_range: (f64, f64),
    /// The greatest entropy, `ln |S|`.
    entropy_max: f64,
    sum: Vec<f64>,
    count: Vec<u32>,
    /// Per tree node: its cell (`u32::MAX` before its first visit) and the value it last
    /// recorded there (NaN before its first backup). Kept here, not in the nodes, so that a
    /// solve without the predictor holds none of it.
    nodes: Vec<(u32, f64)>,
}

impl Bins {
    /// Cells along each feature.
    const CELLS: usize = 10;

    fn new(value_range: (f64, f64), n_states: usize) -> Self {
        Bins {
            value_range,
            entropy_max: (n_states.max(2) as f64).ln(),
            sum: vec![0.0; Self::CELLS * Self::CELLS],
            count: vec![0; Self::CELLS * Self::CELLS],
            nodes: Vec::new(),
        }
    }

    fn axis(x: f64, lo: f64, hi: f64) -> usize {
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || !x.is_finite() {
            return 0;
        }
        (((x - lo) / (hi - lo) * Self::CELLS as f64) as usize).min(Self::CELLS - 1)
    }

    /// The cell of a belief whose upper bound on its first visit is `upper`.
    fn cell(&self, b: &SparseBelief, upper: f64) -> u32 {
        let h: f64 = b
            .entries
            .iter()
            .filter(|e| e.1 > 0.0)
            .map(|&(_, p)| -p * p.ln())
            .sum();
        let (lo, hi) = self.value_range;
        let i = Self::axis(upper, lo, hi);
        let j = Self::axis(h, 0.0, self.entropy_max);
        (i * Self::CELLS + j) as u32
    }

    /// The cell's mean, if any belief has been recorded in it.
    fn mean(&self, cell: u32) -> Option<f64> {
        let c = cell as usize;
        (self.count[c] > 0).then(|| self.sum[c] / self.count[c] as f64)
    }

    /// The cell of tree node `id`, placing it by `upper` (its upper bound now) on its first call.
    fn cell_of(&mut self, id: usize, b: &SparseBelief, upper: f64) -> u32 {
        if self.nodes.len() <= id {
            self.nodes.resize(id + 1, (u32::MAX, f64::NAN));
        }
        if self.nodes[id].0 == u32::MAX {
            self.nodes[id].0 = self.cell(b, upper);
        }
        self.nodes[id].0
    }

    /// Records `value`, the lower bound after a backup, at tree node `id` (in place of the value
    /// it recorded before); nothing for a node never placed.
    fn record(&mut self, id: usize, value: f64) {
        let Some(&(cell, old)) = self.nodes.get(id) else {
            return;
        };
        if cell == u32::MAX {
            return;
        }
        let c = cell as usize;
        if old.is_nan() {
            self.sum[c] += value;
            self.count[c] += 1;
        } else {
            self.sum[c] += value - old;
        }
        self.nodes[id].1 = value;
    }

    fn memory_bytes(&self) -> usize {
        self.nodes.len() * 16 + self.sum.len() * 12
    }
}

/// The beliefs the trials went on from: tree nodes with the tree, copies without it.
enum SampledSet {
    Nodes(Vec<u32>),
    Beliefs(Vec<SparseBelief>),
}

impl SampledSet {
    fn len(&self) -> usize {
        match self {
            SampledSet::Nodes(v) => v.len(),
            SampledSet::Beliefs(v) => v.len(),
        }
    }

    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// SARSOP's belief tree: every belief a trial reached, once (equal beliefs share a node, so it
/// is a graph). Nodes are found by a hash of the belief's exact bits, then compared. What a
/// node holds beyond its belief is kept small and out of line (the tree is most of a long
/// solve's memory: a node per belief reached, most of them reached once).
#[derive(Default)]
struct Tree {
    nodes: Vec<TreeNode>,
    index: BeliefIndex,
    /// The actions pruned at each node, as bits: `words` words per node.
    pruned: Vec<u64>,
    words: usize,
    /// For each pruned branch (node, action), the best lower Q it was found below (what
    /// [`Sarsop::pruning_is_justified`] checks).
    floors: Vec<(u32, u32, f64)>,
}

/// A node of the belief tree.
struct TreeNode {
    /// The belief, packed (shared with the upper bound's point there, if it has one).
    b: PackedBelief,
    /// The lower bound's record at the belief from the last visit (none before the first).
    at: Option<Record>,
    /// Its records at the posteriors too, once the belief has been reached twice (most beliefs
    /// are never reached again; their posteriors' records would be most of the tree).
    posts: Option<Box<Snapshot>>,
}

impl Tree {
    fn new(n_actions: usize) -> Self {
        Tree {
            words: n_actions.div_ceil(64),
            ..Tree::default()
        }
    }

    /// The node of `b`, made if there is none.
    fn node(&mut self, b: &SparseBelief) -> usize {
        let nodes = &self.nodes;
        if let Some(i) = self.index.find(b, |i| nodes[i as usize].b.same_bits(b)) {
            return i as usize;
        }
        let i = self.nodes.len();
        self.index.insert(b, i as u32);
        self.nodes.push(TreeNode {
            b: PackedBelief::new(b),
            at: None,
            posts: None,
        });
        self.pruned.resize(self.pruned.len() + self.words, 0);
        i
    }

    fn is_pruned(&self, id: usize, a: usize) -> bool {
        self.pruned[id * self.words + a / 64] >> (a % 64) & 1 == 1
    }

    /// The actions pruned at node `id`, as flags.
    fn pruned_flags(&self, id: usize, n_actions: usize) -> Vec<bool> {
        (0..n_actions).map(|a| self.is_pruned(id, a)).collect()
    }

    /// Marks `a` pruned at node `id`, below the lower Q `floor`.
    fn prune(&mut self, id: usize, a: usize, floor: f64) {
        self.pruned[id * self.words + a / 64] |= 1 << (a % 64);
        self.floors.push((id as u32, a as u32, floor));
    }

    /// The records from node `id`'s last visit, taken out for a visit.
    fn take_snapshot(&mut self, id: usize) -> Option<Snapshot> {
        let node = &mut self.nodes[id];
        let at = node.at.take()?;
        Some(match node.posts.take() {
            Some(posts) => posts.with_at(at),
            None => Snapshot::at_only(at),
        })
    }

    /// Puts back the records of a visit to node `id`: after a first visit only the belief's own
    /// (what the pruning of vectors reads); a second visit records the posteriors afresh, the
    /// same records for more work.
    fn put_snapshot(&mut self, id: usize, snap: Snapshot, first_visit: bool) {
        let node = &mut self.nodes[id];
        node.at = Some(snap.at);
        node.posts = (!first_visit).then(|| Box::new(snap));
    }

    fn memory_bytes(&self) -> usize {
        let nodes: usize = self
            .nodes
            .iter()
            .map(|n| {
                let posts = n.posts.as_ref().map_or(0, |s| s.bytes());
                // the belief, the records
                n.b.bytes() + posts
            })
            .sum();
        nodes
            + self.index.memory_bytes()
            + self.nodes.capacity() * std::mem::size_of::<TreeNode>()
            + self.pruned.capacity() * 8
            + self.floors.capacity() * 16
    }
}

struct Node {
    b: SparseBelief,
    /// The tree's copy of `b`, packed (the upper bound's new point there shares it).
    packed: Option<PackedBelief>,
    /// Its node in the belief tree, when there is a tree.
    id: Option<usize>,
    succ: Vec<Successors>,
    /// Upper-bound values of the posteriors, per action, from the descent (empty at the leaf).
    up: Vec<Vec<f64>>,
    /// The lower bound's records at the belief and its posteriors during the descent.
    lower: Snapshot,
    /// The (action, observation item) the trial followed from here.
    next: Option<(usize, usize)>,
    /// The actions pruned here (all false without the tree's pruning).
    pruned: Vec<bool>,
    /// The trials had not reached this belief before.
    first_visit: bool,
}

impl<'m> Sarsop<'m> {
    /// Initialises the bounds (blind lower, FIB upper).
    pub fn new(m: &'m TabularPomdp, cfg: SarsopConfig) -> Result<Self> {
        cfg.validate()?;
        let classes = cfg
            .observed_classes
            .then(|| StateClasses::detect_until(m, cfg.cancel))
            .flatten()
            .map(Arc::new);
        let lower = LowerBound::from_blind_with(m, cfg.cancel, classes.clone())?;
        let mut upper = UpperBound::from_fib_until(m, cfg.cancel)?;
        upper.set_classes(classes);
        if cfg.delayed_upper {
            let size = delayed_size(m);
            // where every node's posterior is one state, the bound is FIB's vectors backed up
            // once, which the trials do anyway
            if size.entries > size.nodes && size.bytes <= cfg.delayed_max_bytes {
                let opts = BoundOptions {
                    tolerance: 1e-5,
                    max_iterations: 10_000,
                    cancel: cfg.cancel,
                };
                let d = delayed_upper_bound(m, &opts, cfg.delayed_max_bytes)?;
                upper.set_base(Arc::new(d), cfg.refined_sawtooth);
            }
        }
        let b0 = SparseBelief::from_dense(m.initial_belief());
        let bounds = (lower.value(&b0), upper.value(&b0));
        let bins = cfg.predictor.then(|| {
            let n = m.n_states();
            let corner = |s: usize| SparseBelief {
                entries: vec![(s as u32, 1.0)],
            };
            let lo = (0..n)
                .map(|s| lower.value(&corner(s)))
                .fold(f64::INFINITY, f64::min);
            let hi = upper.corner_max();
            Bins::new((lo, hi), n)
        });
        Ok(Sarsop {
            m,
            cfg,
            lower,
            upper,
            ws: Workspace::new(m),
            b0,
            sampled: if cfg.belief_tree {
                SampledSet::Nodes(Vec::new())
            } else {
                SampledSet::Beliefs(Vec::new())
            },
            sampled_keys: BeliefIndex::default(),
            tree: Tree::new(m.n_actions()),
            pruned_branches: 0,
            memory: std::cell::Cell::new((0, 0)),
            trials: 0,
            backups: 0,
            bounds,
            rng: barkeep_pomdp::rng::rng_for(cfg.seed, 0),
            kappa: cfg.trial_improvement,
            stalled: false,
            bins,
            witness: Default::default(),
            lp_due_at: 0,
            lp_root_backups: 0,
            lp_upper: f64::INFINITY,
            rollout_every: 2,
            rollout_due: 0,
            rollouts: 0,
        })
    }

    /// The longest interval, in trials, between two rollouts of the lower bound's policy.
    const ROLLOUT_EVERY_MAX: u64 = 64;

    /// Rollouts of the lower bound's policy run so far ([`SarsopConfig::rollouts`]).
    pub fn rollouts(&self) -> u64 {
        self.rollouts
    }

    /// The root's upper value with every posterior read by LP interpolation (by the sawtooth once
    /// [`SarsopConfig::cancel`] asks to stop, so that a deadline is kept), and when the next such
    /// backup is due ([`SarsopConfig::lp_root_share`]).
    fn lp_root_backup(&mut self) -> f64 {
        let work0 = self.upper.lp_work();
        let b0 = self.b0.clone();
        let succ = self.ws.all_successors(self.m, &b0);
        let values = self.upper.child_values_lp(&succ, self.cfg.cancel);
        let best = UpperBound::q_from(self.m, &b0, &succ, &values)
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max);
        self.lp_root_backups += 1;
        let share = self.cfg.lp_root_share;
        let spent = (self.upper.lp_work() - work0) as f64;
        self.lp_due_at = self.upper.work() + (spent * (1.0 - share) / share).ceil() as u64;
        best
    }

    /// Bytes held by the bounds, the tree and the sampled beliefs: counted anew every 64 trials
    /// (counting reads every point and node, which per trial cost a tenth of RockSample 7,8's
    /// time), in between the last count.
    fn memory_estimate(&self) -> usize {
        let (at, bytes) = self.memory.get();
        if bytes > 0 && self.trials < at + 64 {
            return bytes;
        }
        let bytes = self.lower.memory_bytes()
            + self.upper.memory_bytes()
            + match &self.sampled {
                SampledSet::Beliefs(v) => v.iter().map(|b| b.entries.len() * 16 * 3 + 64).sum(),
                SampledSet::Nodes(v) => v.capacity() * 4,
            }
            + self.sampled_keys.memory_bytes()
            + self.tree.memory_bytes()
            + self.bins.as_ref().map_or(0, Bins::memory_bytes)
            + self.witness.capacity() * 17;
        self.memory.set((self.trials, bytes));
        bytes
    }

    /// The upper bound as the trials left it (its points and corners), to be read by other
    /// interpolations than the sawtooth ([`UpperBound::value_lp`]).
    pub fn upper_bound(&self) -> &UpperBound {
        &self.upper
    }

    /// LP backups of the root so far ([`SarsopConfig::lp_root_share`]).
    pub fn lp_root_backups(&self) -> u64 {
        self.lp_root_backups
    }

    /// Action branches pruned so far (none without [`SarsopConfig::prune_actions`]).
    pub fn pruned_branches(&self) -> u64 {
        self.pruned_branches
    }

    /// Beliefs in the belief tree (none without [`SarsopConfig::belief_tree`]).
    pub fn tree_len(&self) -> usize {
        self.tree.nodes.len()
    }

    /// Work done so far on the lower bound: vectors times support entries read.
    pub fn lower_work(&self) -> u64 {
        self.lower.work()
    }

    /// Whether every action pruned at a node of the tree is still below the lower Q it was
    /// pruned against, by its upper Q computed afresh (every posterior by the sawtooth): upper
    /// values only fall, so an upper Q that was a valid bound when it pruned must still be below;
    /// a check for tests.
    pub fn pruning_is_justified(&mut self) -> bool {
        let mut floors = self.tree.floors.clone();
        floors.sort_by_key(|&(id, a, _)| (id, a));
        for branches in floors.chunk_by(|x, y| x.0 == y.0) {
            let b = self.tree.nodes[branches[0].0 as usize].b.to_sparse();
            let succ = self.ws.all_successors(self.m, &b);
            let q_upper = self.upper.q_values(self.m, &b, &succ);
            if branches
                .iter()
                .any(|&(_, a, floor)| q_upper[a as usize] >= floor)
            {
                return false;
            }
        }
        true
    }

    /// A path node at `b`: its tree node (made if new), its successors (none for the actions
    /// pruned there) and the lower bound's records there, brought up to date.
    fn expand(&mut self, b: SparseBelief) -> Node {
        let n_actions = self.m.n_actions();
        let (id, packed, pruned, old) = if self.cfg.belief_tree {
            let id = self.tree.node(&b);
            (
                Some(id),
                Some(self.tree.nodes[id].b.clone()),
                self.tree.pruned_flags(id, n_actions),
                self.tree.take_snapshot(id),
            )
        } else {
            (None, None, vec![false; n_actions], None)
        };
        let succ: Vec<Successors> = (0..n_actions)
            .map(|a| {
                if pruned[a] {
                    Successors { items: Vec::new() }
                } else {
                    self.ws.successors(self.m, &b, a)
                }
            })
            .collect();
        let first_visit = old.is_none();
        let snap = match old {
            Some(old) => self.refreshed(&b, &succ, &pruned, old),
            None => self.lower.snapshot_of(&b, &succ, |a| !pruned[a]),
        };
        Node {
            b,
            packed,
            id,
            succ,
            up: Vec::new(),
            lower: snap,
            next: None,
            pruned,
            first_visit,
        }
    }

    /// A snapshot taken at an earlier visit of `b`, brought up to date (the same records a new
    /// one would hold, for less work).
    fn refreshed(
        &self,
        b: &SparseBelief,
        succ: &[Successors],
        pruned: &[bool],
        old: Snapshot,
    ) -> Snapshot {
        let at = self.lower.refresh(b, &old.at).1;
        let posts = succ.iter().enumerate().map(|(a, s)| {
            if pruned[a] {
                return None;
            }
            Some(match old.posts(a) {
                Some(before) if before.len() == s.items.len() => s
                    .items
                    .iter()
                    .zip(before)
                    .map(|((_, _, post), r)| self.lower.refresh(post, r).1)
                    .collect(),
                _ => s
                    .items
                    .iter()
                    .map(|(_, _, post)| self.lower.record(post))
                    .collect(),
            })
        });
        Snapshot::new(at, posts)
    }

    /// The value the trial's stop rule compares with the lower target at a node whose bounds are
    /// `l_b` and `u_b`: the binning predictor's (its first call at a node places the node in a
    /// bin, by `u_b`), or the upper bound without the predictor.
    fn predicted(&mut self, node: &Node, l_b: f64, u_b: f64) -> f64 {
        let (Some(bins), Some(id)) = (self.bins.as_mut(), node.id) else {
            return u_b;
        };
        let cell = bins.cell_of(id, &node.b, u_b);
        match bins.mean(cell) {
            Some(v) => v.clamp(l_b.min(u_b), u_b),
            None => u_b,
        }
    }

    /// The belief of sampled entry `i`.
    fn sampled_belief(&self, i: usize) -> SparseBelief {
        match &self.sampled {
            SampledSet::Nodes(v) => self.tree.nodes[v[i] as usize].b.to_sparse(),
            SampledSet::Beliefs(v) => v[i].clone(),
        }
    }

    fn remember(&mut self, node: &Node) {
        self.remember_belief(&node.b, node.id);
    }

    /// Adds `b` (tree node `id`, with the tree) to the sampled beliefs, once.
    fn remember_belief(&mut self, b: &SparseBelief, id: Option<usize>) {
        let key = b.key();
        let mut h = rustc_hash::FxHasher::default();
        std::hash::Hash::hash(&key, &mut h);
        let h = std::hash::Hasher::finish(&h);
        let seen = self
            .sampled_keys
            .find_hashed(h, |i| self.sampled_belief(i as usize).key() == key);
        if seen.is_none() {
            self.sampled_keys
                .insert_hashed(h, self.sampled.len() as u32);
            match (&mut self.sampled, id) {
                (SampledSet::Nodes(v), Some(id)) => v.push(id as u32),
                (SampledSet::Beliefs(v), _) => v.push(b.clone()),
                // a node id exists exactly when there is a tree, which samples nodes
                (SampledSet::Nodes(_), None) => {}
            }
        }
    }

    /// Prunes the vectors at the sampled beliefs and the root. In the tree, each belief's record
    /// is brought up to date (reading only the vectors added since its last visit) instead of
    /// every vector being read at every belief.
    fn prune_vectors(&mut self) {
        let ids: Vec<usize> = match &self.sampled {
            SampledSet::Beliefs(v) => {
                let mut beliefs = v.clone();
                beliefs.push(self.b0.clone());
                self.lower.prune(&beliefs);
                return;
            }
            SampledSet::Nodes(v) => v.iter().map(|&id| id as usize).collect(),
        };
        self.lower.compact();
        let root = self.tree.node(&self.b0);
        let mut keep = Vec::with_capacity(ids.len() + 1);
        let mut b = SparseBelief {
            entries: Vec::new(),
        };
        for id in ids.into_iter().chain([root]) {
            keep.push(self.best_at_node(id, &mut b).0);
        }
        if self.cfg.delta_dominance > 0.0 {
            self.keep_undominated(&mut keep);
        }
        self.lower.prune_keeping(&keep);
        if self.cfg.delta_dominance > 0.0 {
            let ids: std::collections::HashSet<u64> =
                (0..self.lower.len()).map(|i| self.lower.id(i)).collect();
            self.witness.retain(|id, _| ids.contains(id));
        }
    }

    /// The best vector and value at tree node `id`'s belief (unpacked into `b`), its record there
    /// brought up to date (only the vectors added since are read), or found afresh without one.
    fn best_at_node(&mut self, id: usize, b: &mut SparseBelief) -> (usize, f64) {
        let node = &mut self.tree.nodes[id];
        b.entries.clear();
        b.entries.extend(node.b.iter());
        match node.at.as_mut() {
            Some(at) => {
                let (best, now) = self.lower.refresh(b, at);
                *at = now;
                best
            }
            None => self.lower.best(b),
        }
    }

    /// Adds to `keep` (the vectors best at the sampled beliefs) every other vector that is not
    /// δ-dominated at its own belief by the best vector there.
    fn keep_undominated(&mut self, keep: &mut Vec<usize>) {
        let kept: std::collections::HashSet<usize> = keep.iter().copied().collect();
        let mut b = SparseBelief {
            entries: Vec::new(),
        };
        for i in 0..self.lower.len() {
            if kept.contains(&i) {
                continue;
            }
            let Some(&w) = self.witness.get(&self.lower.id(i)) else {
                continue;
            };
            let (j, _) = self.best_at_node(w as usize, &mut b);
            if j == i
                || !self
                    .lower
                    .delta_dominated(i, j, &b, self.cfg.delta_dominance)
            {
                keep.push(i);
            }
        }
    }

    /// Backs up the lower bound at `b` and keeps the new vector if it raises the value there
    /// (from the descent's snapshot when there is one: the same backup, fewer products).
    /// Returns the lower bound's value at `b` after the backup. `node` is `b`'s tree node, if
    /// it has one (with δ-dominance, the new vector's own belief).
    fn improve_lower(
        &mut self,
        b: &SparseBelief,
        succ: &[Successors],
        snap: Option<&Snapshot>,
        node: Option<usize>,
    ) -> f64 {
        let lb = match snap {
            Some(snap) => self.lower.backup_since(self.m, b, succ, snap),
            None => self.lower.backup(self.m, b, succ),
        };
        self.keep_if_better(lb, node)
    }

    /// Keeps a backup's vector if it raises the value at its belief (tree node `node`, if it has
    /// one: with δ-dominance, the vector's own belief). Returns the value there after it.
    fn keep_if_better(&mut self, lb: LowerBackup, node: Option<usize>) -> f64 {
        let after = lb.value.max(lb.before);
        if lb.value > lb.before + 1e-12 && self.lower.add_keeping_indices(lb.alpha) {
            if let (Some(node), Some(id), true) =
                (node, self.lower.last_id(), self.cfg.delta_dominance > 0.0)
            {
                self.witness.insert(id, node as u32);
            }
        }
        after
    }

    /// Backs up both bounds at a node. The posteriors' upper values from the descent are reused
    /// (upper values only fall, so they are still bounds), except the one the trial went on to.
    fn backup(&mut self, node: &mut Node) {
        let lower = self.improve_lower(&node.b, &node.succ, Some(&node.lower), node.id);
        if let (Some(bins), Some(id)) = (self.bins.as_mut(), node.id) {
            bins.record(id, lower);
        }
        if node.up.is_empty() {
            node.up =
                self.upper
                    .child_values_lazy_except(self.m, &node.b, &node.succ, &node.pruned);
        } else if let Some((a, k)) = node.next {
            node.up[a][k] = self.upper.value(&node.succ[a].items[k].2);
        }
        let q = UpperBound::q_from_except(self.m, &node.b, &node.succ, &node.up, &node.pruned);
        let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        match &node.packed {
            Some(packed) => self.upper.update_shared(&node.b, packed, best),
            None => self.upper.update(&node.b, best),
        };
        self.backups += 1;
    }

    /// Marks pruned, at `node`'s tree node, every action whose upper Q is below `ql`, the best
    /// lower Q there: it is not optimal at this belief, and bounds only tighten.
    fn prune_branches(&mut self, node: &Node, q_upper: &[f64], ql: f64) {
        let Some(id) = node.id.filter(|_| self.cfg.prune_actions) else {
            return;
        };
        let tolerance = 1e-9 * (1.0 + ql.abs());
        for (a, &q) in q_upper.iter().enumerate() {
            if !self.tree.is_pruned(id, a) && q < ql - tolerance {
                self.tree.prune(id, a, ql);
                self.pruned_branches += 1;
            }
        }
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

    /// The observation a trial goes on with, drawn with probability proportional to its share
    /// `p_k (U_k − L_k)` of the gap that the action leaves (None when every share is zero).
    fn gap_share_draw(
        &mut self,
        items: &[(usize, f64, SparseBelief)],
        ups: &[f64],
        lows: &[f64],
    ) -> Option<usize> {
        let share = |k: usize| (items[k].1 * (ups[k] - lows[k])).max(0.0);
        let total: f64 = (0..items.len()).map(share).sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut u = rand::Rng::random::<f64>(&mut self.rng) * total;
        for k in 0..items.len() {
            let w = share(k);
            if u < w {
                return Some(k);
            }
            u -= w;
        }
        // rounding left u past the end: the last branch with a share
        (0..items.len()).rev().find(|&k| share(k) > 0.0)
    }

    /// One rollout of the lower bound's own policy: down from the root taking the action of the
    /// best vector at each belief and drawing the observation by its probability, until the gap
    /// there is small for its depth (the trials' HSVI criterion), then, deepest first, the
    /// lower bound backed up at each belief of the path for the action taken there
    /// ([`LowerBound::backup_action`]). The trials follow the upper bound's optimism, so the
    /// beliefs the policy itself reaches may never be backed up; these are, and they join the
    /// sampled beliefs, so that the vectors made there survive the pruning.
    fn rollout(&mut self) {
        let g = self.m.discount();
        let (l0, u0) = self.bounds;
        let eps = (self.kappa * (u0 - l0)).max(self.cfg.precision);
        // each belief of the path with its action and that action's successors, which the
        // backups below read again
        let mut path: Vec<(SparseBelief, usize, Successors)> = Vec::new();
        let mut b = self.b0.clone();
        let mut scale = 1.0;
        while path.len() < self.cfg.max_depth && !self.cfg.cancel.requested() {
            let (i, l_b) = self.lower.best(&b);
            let u_b = self.upper.value(&b);
            if u_b - l_b <= eps * scale || !(u_b - l_b).is_finite() {
                break;
            }
            let a = self.lower.action(i);
            let succ = self.ws.successors(self.m, &b, a);
            if succ.items.is_empty() {
                break;
            }
            let k = succ.sample(rand::Rng::random(&mut self.rng));
            let next = succ.items[k].2.clone();
            path.push((std::mem::replace(&mut b, next), a, succ));
            scale /= g;
        }
        let n_actions = self.m.n_actions();
        for (b, a, taken) in path.into_iter().rev() {
            let id = self.cfg.belief_tree.then(|| self.tree.node(&b));
            // backup_action reads only the taken action's entry
            let mut succ: Vec<Successors> = (0..n_actions)
                .map(|_| Successors { items: Vec::new() })
                .collect();
            succ[a] = taken;
            let lb = self.lower.backup_action(self.m, &b, &succ, a);
            self.keep_if_better(lb, id);
            self.remember_belief(&b, id);
            self.backups += 1;
        }
        self.rollouts += 1;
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
            let l_b = node.lower.at.value();
            let u_b = self.upper.value(&node.b);
            let scale = g.powi(-(depth as i32));
            // HSVI's criterion (the gap is small enough at this depth), or SARSOP's: even the
            // predicted value (the upper bound, without the predictor) cannot lift the root's
            // lower target, and the upper target is met
            let gap_small = u_b - l_b <= eps * scale;
            let v_hat = self.predicted(&node, l_b, u_b);
            let no_gain = v_hat <= lt && u_b <= ut.max(l_b + eps * scale);
            // a deadline or Ctrl-C ends the descent here: the path so far is backed up as usual
            // (a gap that is not a number ends the descent too: nothing below it can be trusted)
            if depth >= self.cfg.max_depth
                || gap_small
                || !(u_b - l_b).is_finite()
                || (depth > 0 && no_gain && !self.stalled)
                || (depth > 0 && self.cfg.cancel.requested())
            {
                path.push(node);
                break;
            }
            // the targets of SARSOP's sampling
            let lo: Vec<Vec<f64>> = (0..self.m.n_actions())
                .map(|a| {
                    node.lower
                        .posts(a)
                        .map(|p| p.iter().map(|r| r.value()).collect())
                        .unwrap_or_default()
                })
                .collect();
            let q_lower: Vec<f64> = (0..self.m.n_actions())
                .map(|a| {
                    if node.pruned[a] {
                        return f64::NEG_INFINITY;
                    }
                    let f: f64 = node.succ[a]
                        .items
                        .iter()
                        .zip(&lo[a])
                        .map(|((_, p, _), l)| p * l)
                        .sum();
                    Workspace::reward(self.m, &node.b, a) + g * f
                })
                .collect();
            node.up =
                self.upper
                    .child_values_lazy_except(self.m, &node.b, &node.succ, &node.pruned);
            let q_upper =
                UpperBound::q_from_except(self.m, &node.b, &node.succ, &node.up, &node.pruned);
            let ql = q_lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            self.prune_branches(&node, &q_upper, ql);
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
            // the observation drawn by its share of the gap, or the one of largest weighted excess
            // uncertainty (HSVI's choice)
            let child_eps = eps * scale / g;
            let excess = |k: usize| items[k].1 * (ups[k] - lows[k] - child_eps);
            let k = if self.cfg.sample_observations {
                self.gap_share_draw(items, ups, lows)
            } else {
                None
            }
            .unwrap_or_else(|| {
                (0..items.len()).fold(0, |best, k| if excess(k) > excess(best) { k } else { best })
            });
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
            self.remember(&node);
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
            let b = self.sampled_belief(i);
            let succ = self.ws.all_successors(self.m, &b);
            let node = match &self.sampled {
                SampledSet::Nodes(v) => Some(v[i] as usize),
                SampledSet::Beliefs(_) => None,
            };
            self.improve_lower(&b, &succ, None, node);
            self.backups += 1;
        }
        self.lower.compact();
        self.trials += 1;
        if self.trials % self.cfg.prune_every == 0 {
            self.prune_vectors();
        }
        let mut l = self.lower.value(&self.b0);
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
        if self.cfg.rollouts {
            // a rollout every `rollout_every` trials: twice as often after one that raised the
            // root's lower bound, half as often after one that did not
            self.rollout_due += 1;
            if self.rollout_due >= self.rollout_every {
                self.rollout_due = 0;
                self.rollout();
                let after = self.lower.value(&self.b0);
                self.rollout_every = if after > l + 1e-12 {
                    (self.rollout_every / 2).max(1)
                } else {
                    (self.rollout_every * 2).min(Self::ROLLOUT_EVERY_MAX)
                };
                l = after;
            }
        }
        if self.cfg.lp_root_share > 0.0 && self.upper.work() >= self.lp_due_at {
            self.lp_upper = self.lp_upper.min(self.lp_root_backup());
        }
        // the raw bounds: if they ever crossed, the executor says so instead of a zero gap
        self.bounds = (l, u);
        // the records go back to the tree for the next visit
        for node in path {
            if let Some(id) = node.id {
                self.tree.put_snapshot(id, node.lower, node.first_visit);
            }
        }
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
            upper: self.bounds.1.min(self.lp_upper),
            alphas: self.lower.len(),
            beliefs: self.upper.len(),
            memory_bytes: self.memory_estimate(),
        }
    }
    fn policy(&self) -> AlphaVectorPolicy {
        self.lower.policy()
    }
    fn write_policy(&self, w: &mut dyn std::io::Write, model: &str) -> std::io::Result<()> {
        self.lower.write_policy(w, model)
    }
    fn write_policy_factored(
        &self,
        w: &mut dyn std::io::Write,
        model: &str,
        factors: &barkeep_pomdp::factors::StateFactors,
    ) -> std::io::Result<()> {
        self.lower.write_policy_factored(w, model, factors)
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
