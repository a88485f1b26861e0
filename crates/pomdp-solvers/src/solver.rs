//! What every offline solver is to the executor: an anytime iteration with bounds and a policy.

use barkeep_pomdp::policy::AlphaVectorPolicy;

use crate::belief::SparseBelief;
use crate::error::Result;
use crate::lower::LowerBound;

/// Counters and bounds after an iteration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Trials (SARSOP), sweeps (PBVI, Perseus).
    pub trials: u64,
    /// Point-based backups made.
    pub backups: u64,
    /// Lower bound at the initial belief.
    pub lower: f64,
    /// Upper bound at the initial belief.
    pub upper: f64,
    /// Vectors in the lower bound.
    pub alphas: usize,
    /// Beliefs held (sampled beliefs; upper-bound points for SARSOP).
    pub beliefs: usize,
    /// Bytes held by the solver's own structures.
    pub memory_bytes: usize,
}

impl Stats {
    /// The stats of a solver that backs up a fixed belief set whose first belief is the initial
    /// one (PBVI, Perseus), with a fixed upper bound at the initial belief.
    pub fn of_belief_set(
        lower: &LowerBound,
        beliefs: &[SparseBelief],
        upper_at_b0: f64,
        iterations: u64,
        backups: u64,
    ) -> Stats {
        let l = beliefs
            .first()
            .map_or(f64::NEG_INFINITY, |b| lower.value(b));
        Stats {
            trials: iterations,
            backups,
            lower: l,
            // raw: a lower bound above it is a defect the executor reports
            upper: upper_at_b0,
            alphas: lower.len(),
            beliefs: beliefs.len(),
            memory_bytes: lower.memory_bytes()
                + beliefs
                    .iter()
                    .map(|b| b.entries.len() * 16 + 32)
                    .sum::<usize>(),
        }
    }
}

/// The most `lower` rose at one of `beliefs` since it was worth `before` there.
pub fn largest_gain(lower: &LowerBound, beliefs: &[SparseBelief], before: &[f64]) -> f64 {
    beliefs
        .iter()
        .zip(before)
        .map(|(b, o)| lower.value(b) - o)
        .fold(0.0, f64::max)
}

/// The Bellman residual of `lower` on `beliefs`: the most a point-based backup would raise the
/// bound at one of them. At most `precision` means the bound has converged on the set.
pub fn bellman_residual(
    m: &barkeep_pomdp::TabularPomdp,
    lower: &LowerBound,
    beliefs: &[SparseBelief],
    ws: &mut crate::belief::Workspace,
) -> f64 {
    beliefs
        .iter()
        .map(|b| {
            let succ = ws.all_successors(m, b);
            let bk = lower.backup(m, b, &succ);
            bk.value - bk.before
        })
        .fold(0.0, f64::max)
}

/// An offline solver as an anytime iteration (the shape of argmin's solvers): the executor calls
/// [`Solver::next_iter`] until a stopping condition holds; the best policy so far is always there.
pub trait Solver {
    /// The algorithm's name.
    fn name(&self) -> &'static str;
    /// One iteration.
    fn next_iter(&mut self) -> Result<()>;
    /// The counters and bounds now.
    fn stats(&self) -> Stats;
    /// The lower bound's policy now.
    fn policy(&self) -> AlphaVectorPolicy;
    /// Bytes the next iteration may add at once beyond its usual growth (vectors copied when the
    /// set is pruned or replaced), so that a memory budget can stop the run before it, not after.
    fn next_iteration_bytes(&self) -> usize {
        0
    }
    /// Vectors in [`Solver::policy`].
    fn policy_len(&self) -> usize {
        self.policy().vectors().len()
    }
    /// Streams the policy as APPL `.policy` XML (`model` is the model's name for the file).
    /// Solvers override this to write from their own storage, without a copy of the vectors.
    fn write_policy(&self, w: &mut dyn std::io::Write, model: &str) -> std::io::Result<()> {
        barkeep_pomdp::policy::write_policy_to(w, &self.policy(), model)
    }
    /// Streams the policy in APPL's factored form for a model whose state splits as `factors`
    /// (see [`barkeep_pomdp::policy::FactoredPolicy`]). This default writes every vector at every
    /// observed value; solvers that keep vectors over classes of states write each where its
    /// class lies.
    fn write_policy_factored(
        &self,
        w: &mut dyn std::io::Write,
        model: &str,
        factors: &barkeep_pomdp::factors::StateFactors,
    ) -> std::io::Result<()> {
        let p = self.policy();
        write_every_x(w, &p, model, factors)
    }
    /// Whether the solver has converged by its own criterion although the gap may stay open (a
    /// solver whose upper bound is fixed); the executor then stops with
    /// [`Termination::Converged`](crate::executor::Termination::Converged).
    fn converged(&mut self, _precision: f64) -> bool {
        false
    }
}

/// Writes every vector of `p` at every observed value of `factors`, over the hidden part.
pub fn write_every_x(
    w: &mut dyn std::io::Write,
    p: &AlphaVectorPolicy,
    model: &str,
    factors: &barkeep_pomdp::factors::StateFactors,
) -> std::io::Result<()> {
    mismatch(p.n_states(), factors)?;
    let mut xml = barkeep_pomdp::policy::PolicyWriter::start_factored(
        w,
        factors,
        p.vectors().len() * factors.n_x(),
        model,
    )?;
    for v in p.vectors() {
        for x in 0..factors.n_x() {
            xml.vector_at(
                v.action,
                x,
                (0..factors.n_y()).map(|y| v.values[factors.join(x, y)]),
            )?;
        }
    }
    xml.finish()
}

/// An error unless `factors` span exactly `n_states` states.
pub(crate) fn mismatch(
    n_states: usize,
    factors: &barkeep_pomdp::factors::StateFactors,
) -> std::io::Result<()> {
    if factors.n_states() == n_states {
        return Ok(());
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!(
            "the state factors span {} states, the policy's vectors {n_states}",
            factors.n_states()
        ),
    ))
}
