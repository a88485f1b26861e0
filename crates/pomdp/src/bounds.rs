//! Value bounds that need no search: the blind-policy lower bound, and the QMDP and FIB upper
//! bounds (Hauskrecht 2000). Each is an [`AlphaVectorPolicy`] with one vector per action.
//!
//! Every iterate is a valid bound: the lower bound starts below the blind values
//! (`min R / (1 − γ)`) and the upper bounds start above (`max R / (1 − γ)`, then QMDP for FIB),
//! and the Bellman-type operators are monotone, so stopping early loosens a bound but never
//! breaks it.

use crate::error::{PomdpError, Result};
use crate::policy::{AlphaVector, AlphaVectorPolicy};
use crate::tabular::TabularPomdp;

/// How a bound computation stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundResult {
    /// The bound as alpha vectors (one per action).
    pub policy: AlphaVectorPolicy,
    /// Sweeps made.
    pub iterations: usize,
    /// The largest change in the last sweep.
    pub residual: f64,
    /// True when `residual` fell below the tolerance (rather than hitting the sweep cap).
    pub converged: bool,
    /// True when [`BoundOptions::cancel`] asked the iteration to stop (the bound is still valid,
    /// only looser).
    pub cancelled: bool,
}

/// A check that a long computation makes between its steps, to stop early when it says so (a
/// deadline passed, the user pressed Ctrl-C). A plain function, so that options stay `Copy`.
#[derive(Clone, Copy, Default)]
pub struct Cancel(pub Option<fn() -> bool>);

impl Cancel {
    /// No check: run to the end.
    pub const NEVER: Cancel = Cancel(None);

    /// Whether the computation should stop now.
    #[inline]
    pub fn requested(&self) -> bool {
        self.0.is_some_and(|f| f())
    }
}

impl PartialEq for Cancel {
    /// Checks are not data: two options are equal whatever their checks.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Cancel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "Cancel(check)"
        } else {
            "Cancel(never)"
        })
    }
}

/// Options for the bound iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundOptions {
    /// Stop when no value changes by more than this.
    pub tolerance: f64,
    /// Stop after this many sweeps at the latest.
    pub max_iterations: usize,
    /// Checked before every sweep: stop early (with a valid, looser bound) when it says so.
    pub cancel: Cancel,
}

impl Default for BoundOptions {
    /// Tolerance 1e-9, at most 100 000 sweeps, no cancellation.
    fn default() -> Self {
        BoundOptions {
            tolerance: 1e-9,
            max_iterations: 100_000,
            cancel: Cancel::NEVER,
        }
    }
}

fn check_discount(m: &TabularPomdp) -> Result<f64> {
    let g = m.discount();
    if g >= 1.0 {
        return Err(PomdpError::invalid(
            "discount",
            format!("infinite-horizon bounds need a discount below 1, the model has {g}"),
        ));
    }
    Ok(g)
}

fn into_policy(
    m: &TabularPomdp,
    alphas: Vec<Vec<f64>>,
    iterations: usize,
    residual: f64,
    opts: &BoundOptions,
) -> Result<BoundResult> {
    let vectors = alphas
        .into_iter()
        .enumerate()
        .map(|(action, values)| AlphaVector { action, values })
        .collect();
    Ok(BoundResult {
        policy: AlphaVectorPolicy::new(m.n_states(), m.n_actions(), vectors)?,
        iterations,
        residual,
        converged: residual <= opts.tolerance,
        cancelled: residual > opts.tolerance && iterations < opts.max_iterations,
    })
}

/// The blind-policy lower bound: for each action, the value of repeating it forever,
/// `α_a = R_a + γ T_a α_a`.
///
/// Solved per action by Gauss–Seidel sweeps from below, the states in an order that puts each
/// state's successors before it (a depth-first post-order of `T_a`'s graph) and each state's
/// self-loop solved in closed form, `α(s) = (R(s) + γ Σ_{s'≠s} T(s'|s) α(s')) / (1 − γ T(s|s))`.
/// Where `T_a` has no cycles but self-loops (RockSample's moves and checks) one sweep is exact;
/// elsewhere the sweeps converge at least as fast as plain iteration. The operator is monotone
/// and the start lies below its fixed point, so every sweep stays below it: an early stop is
/// still a valid lower bound. `iterations` counts the most sweeps any action needed.
pub fn blind_lower_bound(m: &TabularPomdp, opts: &BoundOptions) -> Result<BoundResult> {
    let g = check_discount(m)?;
    let (ns, na) = (m.n_states(), m.n_actions());
    let mut alphas: Vec<Vec<f64>> = (0..na)
        .map(|a| {
            let lo = m
                .reward_vector(a)
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            vec![lo / (1.0 - g); ns]
        })
        .collect();
    let (mut sweeps, mut worst) = (0, 0.0f64);
    for (a, alpha) in alphas.iter_mut().enumerate() {
        let t = m.transition(a);
        let r = m.reward_vector(a);
        let order = successors_first(t);
        let (mut k, mut residual) = (0, f64::INFINITY);
        while k < opts.max_iterations && residual > opts.tolerance && !opts.cancel.requested() {
            residual = 0.0;
            for &s in &order {
                let v = solve_own(t, s, alpha, r[s], g);
                residual = residual.max((v - alpha[s]).abs());
                alpha[s] = v;
            }
            k += 1;
        }
        sweeps = sweeps.max(k);
        worst = worst.max(residual);
    }
    into_policy(m, alphas, sweeps, worst, opts)
}

/// State `s`'s own equation `x = r + γ Σ_s' T(s'|s) v(s')` solved for `x = v(s)` with the other
/// values held: `(r + γ Σ_{s'≠s} T(s'|s) v(s')) / (1 − γ T(s|s))` (γ < 1, so it is defined).
#[inline]
fn solve_own(t: &crate::SparseMatrix, s: usize, v: &[f64], r: f64, g: f64) -> f64 {
    let (mut stay, mut rest) = (0.0, 0.0);
    for (s2, p) in t.row_iter(s) {
        if s2 == s {
            stay += p;
        } else {
            rest += p * v[s2];
        }
    }
    (r + g * rest) / (1.0 - g * stay)
}

/// The states of `t`'s graph (an edge `s → s'` where `T(s'|s) > 0`) in depth-first post-order:
/// outside cycles, every state comes after its successors.
fn successors_first(t: &crate::SparseMatrix) -> Vec<usize> {
    let n = t.n_rows();
    let mut reached = vec![false; n];
    let mut order = Vec::with_capacity(n);
    // (state, next entry of its row) of each state on the path
    let mut path: Vec<(usize, usize)> = Vec::new();
    for root in 0..n {
        if reached[root] {
            continue;
        }
        reached[root] = true;
        path.push((root, 0));
        while let Some(top) = path.last_mut() {
            let (s, e) = *top;
            let (cols, _) = t.row(s);
            let Some(&c) = cols.get(e) else {
                order.push(s);
                path.pop();
                continue;
            };
            top.1 += 1;
            let s2 = c as usize;
            if s2 < n && !reached[s2] {
                reached[s2] = true;
                path.push((s2, 0));
            }
        }
    }
    order
}

/// The model's transitions laid out state by state for the MDP sweeps: for each state, for each
/// action, its reward, its self-loop's probability and the other successors. One sweep then reads
/// one stream instead of three arrays of every action's matrix and a reward array per action (on
/// the built-in RockSample 11,11, 64 streams: its 66 sweeps took 2.2–3.9 CPU-s, and 0.9–1.2 with
/// the copy, BENCHMARKS.md).
struct StateMajor {
    /// `start[s * na + a]..start[s * na + a + 1]` indexes `to`/`p` for `(s, a)`
    start: Vec<u32>,
    /// `R(s, a)`, or for a pair whose only successor is `s` itself, its value (which the sweeps
    /// cannot change: RockSample's checks, and its samples where no rock is)
    reward: Vec<f64>,
    /// `1 − γ T(s | s, a)`, 0 for a pair whose value is constant
    denom: Vec<f64>,
    to: Vec<u32>,
    p: Vec<f64>,
}

impl StateMajor {
    /// The copy of `m`'s transitions `ts` (one per action), `nnz` entries in all.
    fn new(m: &TabularPomdp, ts: &[&crate::SparseMatrix], nnz: usize, g: f64) -> Self {
        let (ns, na) = (m.n_states(), m.n_actions());
        let mut sm = StateMajor {
            start: Vec::with_capacity(ns * na + 1),
            reward: Vec::with_capacity(ns * na),
            denom: Vec::with_capacity(ns * na),
            to: Vec::with_capacity(nnz),
            p: Vec::with_capacity(nnz),
        };
        sm.start.push(0);
        for s in 0..ns {
            for (a, t) in ts.iter().enumerate() {
                let first = sm.to.len();
                let mut stay = 0.0;
                for (s2, p) in t.row_iter(s) {
                    if s2 == s {
                        stay += p;
                    } else {
                        sm.to.push(s2 as u32);
                        sm.p.push(p);
                    }
                }
                let (r, d) = (m.reward(s, a), 1.0 - g * stay);
                if sm.to.len() == first {
                    // what `best` would compute with no other successor, once
                    sm.reward.push((r + g * 0.0) / d);
                    sm.denom.push(0.0);
                } else {
                    sm.reward.push(r);
                    sm.denom.push(d);
                }
                // `new`'s caller checked that the entries fit 32-bit offsets
                sm.start.push(sm.to.len() as u32);
            }
        }
        sm
    }

    /// `max_a` of `(s, a)`'s own equation solved with the other values held, exactly as
    /// [`solve_own`] computes it (the same sums in the same order; a division by 1 is exact, so it
    /// is left out, and a constant pair's value was computed once by the same expression).
    #[inline]
    fn best(&self, s: usize, na: usize, v: &[f64], g: f64) -> f64 {
        let mut best = f64::NEG_INFINITY;
        for k in s * na..(s + 1) * na {
            let d = self.denom[k];
            let q = if d == 0.0 {
                self.reward[k]
            } else {
                let (lo, hi) = (self.start[k] as usize, self.start[k + 1] as usize);
                let mut rest = 0.0;
                for (&s2, &p) in self.to[lo..hi].iter().zip(&self.p[lo..hi]) {
                    rest += p * v[s2 as usize];
                }
                let num = self.reward[k] + g * rest;
                if d == 1.0 {
                    num
                } else {
                    num / d
                }
            };
            best = best.max(q);
        }
        best
    }
}

/// The MDP value function under full observability, by Gauss–Seidel sweeps, each update solving
/// the state's self-loops in closed form (`max_a (R(s,a) + γ Σ_{s'≠s} T v(s')) / (1 − γ T(s|s,a))`,
/// the fixed point of the state's own equation with the others held). The result is always an
/// upper bound on the values, also when the sweeps stop early.
///
/// 1. **From below**, sweeping forwards and backwards in turn, from `min R / (1 − γ)`: a start
///    below the values that the monotone operator only raises, so values travel along the
///    best actions' chains instead of waiting for a start above them to decay by γ a sweep
///    (RockSample 11,11: 23 sweeps instead of 66, to the same fixed point).
/// 2. **Lifted above**: with `r = max_s |T v(s) − v(s)|` read in one pass, `v + r / (1 − γ)`
///    lies above the values (the operator is a γ-contraction) and the operator only lowers it.
///    Where the sweeps reached the fixed point exactly (deterministic chains: RockSample) `r` is
///    zero and nothing is added.
/// 3. **From above**, forward sweeps from there until no value moves by more than the tolerance;
///    each stays above the values, so an early stop is still an upper bound.
///
/// The sweeps read the transitions state by state ([`StateMajor`]), built once, when the copy is
/// no larger than the model's matrices (otherwise from the matrices, with the same arithmetic).
/// In states' order, not a depth-first one: that scatters the reads (on RockSample 11,11 it took
/// 101 sweeps of 200 ms against 63 of 40 ms).
fn mdp_values(m: &TabularPomdp, opts: &BoundOptions) -> Result<(Vec<f64>, usize, f64)> {
    mdp_values_within(m, opts, STATE_MAJOR_BYTES)
}

/// [`mdp_values`] with at most `layout_bytes` for the state-major copy (none if it needs more).
fn mdp_values_within(
    m: &TabularPomdp,
    opts: &BoundOptions,
    layout_bytes: usize,
) -> Result<(Vec<f64>, usize, f64)> {
    let g = check_discount(m)?;
    let (ns, na) = (m.n_states(), m.n_actions());
    let (lo, _) = m.reward_range();
    let ts: Vec<&crate::SparseMatrix> = (0..na).map(|a| m.transition(a)).collect();
    // the copy costs 12 bytes an entry and 20 a state-action pair; it is made when that is no
    // more than the model's own matrices hold (so a run's memory grows by at most that much, for
    // the sweeps only) and within `layout_bytes`
    let nnz: usize = ts.iter().map(|t| t.nnz()).sum();
    let matrices: usize = (0..na)
        .map(|a| (ts[a].nnz() + m.observation(a).nnz()).saturating_mul(12) + 16 * (ns + 1))
        .fold(0, usize::saturating_add);
    let copy = nnz
        .saturating_mul(12)
        .saturating_add(ns.saturating_mul(na).saturating_mul(20));
    let fits = u32::try_from(nnz).is_ok() && copy <= matrices.min(layout_bytes);
    let layout = fits.then(|| StateMajor::new(m, &ts, nnz, g));
    let best = |s: usize, v: &[f64]| match &layout {
        Some(l) => l.best(s, na, v, g),
        None => {
            let mut best = f64::NEG_INFINITY;
            for (a, t) in ts.iter().enumerate() {
                best = best.max(solve_own(t, s, v, m.reward(s, a), g));
            }
            best
        }
    };
    // one Gauss–Seidel sweep, forwards or backwards; returns the largest change
    let sweep = |v: &mut [f64], backwards: bool| {
        let mut residual = 0.0f64;
        for i in 0..ns {
            let s = if backwards { ns - 1 - i } else { i };
            let b = best(s, v);
            residual = residual.max((b - v[s]).abs());
            v[s] = b;
        }
        residual
    };
    let go_on = |it: usize, residual: f64| {
        it < opts.max_iterations && residual > opts.tolerance && !opts.cancel.requested()
    };
    let mut v = vec![lo / (1.0 - g); ns];
    let (mut it, mut residual) = (0, f64::INFINITY);
    while go_on(it, residual) {
        residual = sweep(&mut v, it % 2 == 1);
        it += 1;
    }
    // how far one more update would move any value, without moving it
    let r = (0..ns)
        .map(|s| (best(s, &v) - v[s]).abs())
        .fold(0.0, f64::max);
    if r == 0.0 {
        return Ok((v, it, 0.0));
    }
    let lift = r / (1.0 - g);
    v.iter_mut().for_each(|x| *x += lift);
    residual = f64::INFINITY;
    while go_on(it, residual) {
        residual = sweep(&mut v, false);
        it += 1;
    }
    if residual == f64::INFINITY {
        // stopped before any sweep from above: the lift is what bounds the distance
        residual = lift;
    }
    Ok((v, it, residual))
}

/// The most memory [`mdp_values`] spends on its state-major copy of the transitions.
const STATE_MAJOR_BYTES: usize = 1 << 30;

/// The QMDP upper bound: `α_a(s) = R(s, a) + γ Σ T(s' | s, a) V_MDP(s')`.
pub fn qmdp_upper_bound(m: &TabularPomdp, opts: &BoundOptions) -> Result<BoundResult> {
    let g = check_discount(m)?;
    let (v, it, residual) = mdp_values(m, opts)?;
    let mut alphas = Vec::with_capacity(m.n_actions());
    for a in 0..m.n_actions() {
        let mut q = vec![0.0; m.n_states()];
        m.transition(a).mul_vec(&v, &mut q);
        for (s, x) in q.iter_mut().enumerate() {
            *x = m.reward(s, a) + g * *x;
        }
        alphas.push(q);
    }
    into_policy(m, alphas, it, residual, opts)
}

/// The fast informed bound: `α_a(s) = R(s, a) + γ Σ_o max_a' Σ_s' T(s' | s, a) O(o | s', a) α_a'(s')`,
/// iterated from the QMDP vectors. Never looser than QMDP.
pub fn fib_upper_bound(m: &TabularPomdp, opts: &BoundOptions) -> Result<BoundResult> {
    let g = check_discount(m)?;
    let (ns, na, no) = (m.n_states(), m.n_actions(), m.n_observations());
    let mut alphas: Vec<Vec<f64>> = qmdp_upper_bound(m, opts)?
        .policy
        .vectors()
        .iter()
        .map(|v| v.values.clone())
        .collect();
    // w[o * na + a'] accumulates Σ_s' T O α_a'(s') for the observations touched
    let mut w = vec![0.0; no * na];
    let mut touched: Vec<usize> = Vec::new();
    let mut seen = vec![false; no];
    // the vectors state by state (`by_state[s' * na + a'] = α_a'(s')`): a successor's values
    // are then read side by side, not from na arrays apart
    let mut by_state = vec![0.0; ns * na];
    let mut next = vec![vec![0.0; ns]; na];
    let (mut it, mut residual) = (0, f64::INFINITY);
    while it < opts.max_iterations && residual > opts.tolerance && !opts.cancel.requested() {
        residual = 0.0;
        for (a2, alpha) in alphas.iter().enumerate() {
            for (s2, &v) in alpha.iter().enumerate() {
                by_state[s2 * na + a2] = v;
            }
        }
        for (a, next_a) in next.iter_mut().enumerate() {
            let (t, om) = (m.transition(a), m.observation(a));
            for (s, out) in next_a.iter_mut().enumerate() {
                for (s2, p) in t.row_iter(s) {
                    for (o, q) in om.row_iter(s2) {
                        if !seen[o] {
                            seen[o] = true;
                            touched.push(o);
                        }
                        let pq = p * q;
                        let row = &mut w[o * na..(o + 1) * na];
                        let values = &by_state[s2 * na..(s2 + 1) * na];
                        for (x, &v) in row.iter_mut().zip(values) {
                            *x += pq * v;
                        }
                    }
                }
                let mut future = 0.0;
                for &o in &touched {
                    let row = &mut w[o * na..(o + 1) * na];
                    future += row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    row.iter_mut().for_each(|x| *x = 0.0);
                    seen[o] = false;
                }
                touched.clear();
                let v = m.reward(s, a) + g * future;
                residual = f64::max(residual, (v - alphas[a][s]).abs());
                *out = v;
            }
        }
        std::mem::swap(&mut alphas, &mut next);
        it += 1;
    }
    into_policy(m, alphas, it, residual, opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gen::Builtin;

    #[test]
    fn tiger_bounds_bracket_the_optimum() {
        let m = Builtin::Tiger.build().unwrap();
        let b0 = m.initial_belief().to_vec();
        let o = BoundOptions::default();
        let blind = blind_lower_bound(&m, &o).unwrap();
        let qmdp = qmdp_upper_bound(&m, &o).unwrap();
        let fib = fib_upper_bound(&m, &o).unwrap();
        let (lb, ub, fb) = (
            blind.policy.value(&b0),
            qmdp.policy.value(&b0),
            fib.policy.value(&b0),
        );
        assert!(blind.converged && qmdp.converged && fib.converged);
        assert!(lb <= 19.3711, "blind {lb}");
        assert!(ub >= 19.3721, "qmdp {ub}");
        assert!(fb >= 19.3721 && fb <= ub + 1e-9, "fib {fb} qmdp {ub}");
        // the blind value of listening forever is -1 / (1 - 0.95) = -20
        assert!((blind.policy.vectors()[0].values[0] + 20.0).abs() < 1e-6);
    }

    /// Plain value iteration of `α_a = R_a + γ T_a α_a`, to `tol`.
    fn blind_by_plain_iteration(m: &TabularPomdp, tol: f64) -> Vec<Vec<f64>> {
        let (ns, g) = (m.n_states(), m.discount());
        (0..m.n_actions())
            .map(|a| {
                let mut v = vec![0.0; ns];
                let mut next = vec![0.0; ns];
                loop {
                    m.transition(a).mul_vec(&v, &mut next);
                    let mut res = 0.0f64;
                    for s in 0..ns {
                        let x = m.reward(s, a) + g * next[s];
                        res = res.max((x - v[s]).abs());
                        v[s] = x;
                    }
                    if res < tol {
                        return v;
                    }
                }
            })
            .collect()
    }

    #[test]
    fn the_ordered_sweeps_reach_the_blind_values_from_below_and_rocksample_in_one_sweep() {
        let tight = BoundOptions {
            tolerance: 1e-10,
            ..BoundOptions::default()
        };
        let models = [
            crate::gen::random::random_pomdp(7, 40, 3, 4, 0.9).unwrap(),
            Builtin::Tag.build().unwrap(),
            Builtin::RockSample(4, 4).build().unwrap(),
        ];
        for m in &models {
            let exact = blind_by_plain_iteration(m, 1e-12);
            let ours = blind_lower_bound(m, &tight).unwrap();
            assert!(ours.converged);
            for (v, e) in ours.policy.vectors().iter().zip(&exact) {
                for (x, y) in v.values.iter().zip(e) {
                    assert!((x - y).abs() < 1e-7, "{x} against {y}");
                }
            }
            // stopped after one sweep, the vectors lie below the values
            let one = BoundOptions {
                max_iterations: 1,
                ..tight
            };
            let early = blind_lower_bound(m, &one).unwrap();
            for (v, e) in early.policy.vectors().iter().zip(&exact) {
                assert!(v.values.iter().zip(e).all(|(x, y)| *x <= y + 1e-9));
            }
        }
        // the MDP values behind QMDP against plain value iteration
        for m in &models {
            let (ns, g) = (m.n_states(), m.discount());
            let mut v = vec![0.0; ns];
            let mut q = vec![0.0; ns];
            loop {
                let mut best = vec![f64::NEG_INFINITY; ns];
                for a in 0..m.n_actions() {
                    m.transition(a).mul_vec(&v, &mut q);
                    for s in 0..ns {
                        best[s] = best[s].max(m.reward(s, a) + g * q[s]);
                    }
                }
                let res = best
                    .iter()
                    .zip(&v)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                v = best;
                if res < 1e-12 {
                    break;
                }
            }
            let (ours, _, _) = mdp_values(m, &tight).unwrap();
            // the state-major sweeps and the matrices' give the same values to the bit
            let (plain, _, _) = mdp_values_within(m, &tight, 0).unwrap();
            assert_eq!(ours, plain);
            assert!(ours.iter().zip(&v).all(|(x, y)| (x - y).abs() < 1e-7));
            // stopped after any number of sweeps, from below or from above, the values are
            // still an upper bound (the lift covers a stop while the sweeps run from below)
            let (_, sweeps, _) = mdp_values(m, &tight).unwrap();
            for k in 1..=sweeps {
                let early = BoundOptions {
                    max_iterations: k,
                    ..tight
                };
                let (early, _, _) = mdp_values(m, &early).unwrap();
                assert!(early.iter().zip(&v).all(|(x, y)| *x >= y - 1e-9), "{k}");
            }
        }
        // RockSample's chains are deterministic: the sweeps from below reach the fixed point
        // exactly, and nothing is lifted
        let (_, _, residual) = mdp_values(&models[2], &tight).unwrap();
        assert_eq!(residual, 0.0);
        // RockSample's blind chains have no cycles but self-loops: the first sweep is exact and
        // the second only confirms it
        let rs = blind_lower_bound(&models[2], &tight).unwrap();
        assert!(rs.iterations <= 2, "{} sweeps", rs.iterations);
    }

    #[test]
    fn undiscounted_models_are_refused() {
        let t = crate::gen::Tiger {
            discount: 1.0,
            ..Default::default()
        };
        let m = TabularPomdp::from_explicit(&t).unwrap();
        assert!(qmdp_upper_bound(&m, &BoundOptions::default()).is_err());
    }
}
