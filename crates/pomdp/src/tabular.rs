//! [`TabularPomdp`]: the one fast, index-based model that offline solvers work on.

use rand::Rng;

use crate::error::{PomdpError, Result};
use crate::model::{DiscreteActions, ExplicitPomdp, Generative, ObsWeight, Step, ValueKind};
use crate::sparse::SparseMatrix;

/// The tolerance on probability row sums, as pomdp-solve checks them.
pub const ROW_SUM_TOLERANCE: f64 = 1e-5;

/// Rewards that depend on the outcome `(s', o)` of a step, stored per action along the
/// transition matrix's entries: for entry `e` of `T_a` (from `s` to `s'`), the values
/// `values[a][offsets[a][e]..offsets[a][e + 1]]` line up with the entries of row `s'` of `O_a`.
/// Values are in the maximisation convention.
#[derive(Debug, Clone, PartialEq)]
pub struct OutcomeRewards {
    offsets: Vec<Vec<usize>>,
    values: Vec<Vec<f64>>,
}

/// Per-outcome rewards as `(offsets, values)` per action, laid out as [`OutcomeRewards`] says.
pub type OutcomeTable = (Vec<Vec<usize>>, Vec<Vec<f64>>);

/// The parts of a [`TabularPomdp`], for building one from data. [`TabularPomdp::new`] checks them.
#[derive(Debug, Clone)]
pub struct TabularParts {
    /// γ in `[0, 1]`.
    pub discount: f64,
    /// Whether the rewards below were written as rewards or costs.
    pub value_kind: ValueKind,
    /// `transitions[a]`: rows are states `s`, columns next states `s'`.
    pub transitions: Vec<SparseMatrix>,
    /// `observations[a]`: rows are end states `s'`, columns observations `o`.
    pub observations: Vec<SparseMatrix>,
    /// `R(s, a)` as written (a cost when `value_kind` is `Cost`), indexed `[a * |S| + s]`.
    pub reward_sa: Vec<f64>,
    /// Per-outcome rewards as written, aligned as [`OutcomeRewards`] describes; `None` when the
    /// reward depends on `(s, a)` only.
    pub outcome_rewards: Option<OutcomeTable>,
    /// The initial belief, dense.
    pub initial: Vec<f64>,
    /// State names, if the model has them.
    pub state_names: Option<Vec<String>>,
    /// Action names, if the model has them.
    pub action_names: Option<Vec<String>>,
    /// Observation names, if the model has them.
    pub observation_names: Option<Vec<String>>,
}

/// A POMDP with finite spaces, stored for speed: sparse transitions per action and their
/// transposes, observations per action and their transposes, `R(s, a)` for solvers, the full
/// `R(s, a, s', o)` for simulation when it differs, the initial belief and the names.
///
/// All rewards held here are in the **maximisation convention**: a model written with
/// `values: cost` has its costs negated, and [`TabularPomdp::value_kind`] remembers that.
#[derive(Debug, Clone, PartialEq)]
pub struct TabularPomdp {
    n_states: usize,
    n_actions: usize,
    n_obs: usize,
    discount: f64,
    value_kind: ValueKind,
    trans: Vec<SparseMatrix>,
    trans_t: Vec<SparseMatrix>,
    obs: Vec<SparseMatrix>,
    obs_t: Vec<SparseMatrix>,
    reward_sa: Vec<f64>,
    outcome: Option<OutcomeRewards>,
    initial: Vec<f64>,
    state_names: Option<Vec<String>>,
    action_names: Option<Vec<String>>,
    obs_names: Option<Vec<String>>,
    terminal: Vec<bool>,
    samplers: Samplers,
    factors: Option<crate::factors::StateFactors>,
}

/// Cumulative, normalised row distributions for sampling, built on the first generative step only
/// (offline solvers never pay their memory).
#[derive(Debug, Clone, Default)]
struct Samplers(std::sync::OnceLock<SamplerTables>);

impl PartialEq for Samplers {
    /// A cache: two models are equal whatever their caches hold.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

#[derive(Debug, Clone)]
struct SamplerTables {
    trans: Vec<Vec<f64>>,
    obs: Vec<Vec<f64>>,
}

fn cumulative_rows(m: &SparseMatrix) -> Vec<f64> {
    let mut out = Vec::with_capacity(m.nnz());
    for i in 0..m.n_rows() {
        let (_, v) = m.row(i);
        let total: f64 = v.iter().sum();
        let mut acc = 0.0;
        for &p in v {
            acc += p;
            out.push(acc / total);
        }
        if let Some(last) = out.last_mut().filter(|_| !v.is_empty()) {
            *last = f64::INFINITY; // the last entry catches rounding
        }
    }
    out
}

/// Samples row `i` of `m` with its cumulative table `cdf` and a uniform draw `u`.
#[inline]
fn sample_cumulative(m: &SparseMatrix, cdf: &[f64], i: usize, u: f64) -> Option<usize> {
    let range = m.row_range(i);
    let cols = m.row(i).0;
    cdf[range]
        .iter()
        .position(|&c| u < c)
        .map(|k| cols[k] as usize)
}

fn check_names(what: &str, names: &Option<Vec<String>>, n: usize) -> Result<()> {
    match names {
        Some(v) if v.len() != n => Err(PomdpError::invalid(
            format!("{what} names"),
            format!("{} names for {n} {what}s", v.len()),
        )),
        _ => Ok(()),
    }
}

fn check_prob_entries(what: &str, m: &SparseMatrix) -> Result<()> {
    for i in 0..m.n_rows() {
        for (j, p) in m.row_iter(i) {
            if !p.is_finite() || !(0.0..=1.0 + ROW_SUM_TOLERANCE).contains(&p) {
                return Err(PomdpError::invalid(
                    format!("{what} entry ({i}, {j})"),
                    format!("{p} is not a probability"),
                ));
            }
        }
    }
    Ok(())
}

impl TabularPomdp {
    /// Checks the parts and builds the model. Every transition and observation row must sum to
    /// one within [`ROW_SUM_TOLERANCE`]; a bad row is reported with its action, state and sum.
    pub fn new(parts: TabularParts) -> Result<Self> {
        let n_actions = parts.transitions.len();
        if n_actions == 0 {
            return Err(PomdpError::invalid("model", "it has no actions"));
        }
        let n_states = parts.transitions[0].n_rows();
        if n_states == 0 {
            return Err(PomdpError::invalid("model", "it has no states"));
        }
        if parts.observations.len() != n_actions {
            return Err(PomdpError::invalid(
                "observation matrices",
                format!(
                    "{} matrices for {n_actions} actions",
                    parts.observations.len()
                ),
            ));
        }
        let n_obs = parts.observations[0].n_cols();
        if n_obs == 0 {
            return Err(PomdpError::invalid("model", "it has no observations"));
        }
        if !(0.0..=1.0).contains(&parts.discount) {
            return Err(PomdpError::invalid(
                "discount",
                format!("{} is not in [0, 1]", parts.discount),
            ));
        }
        check_names("state", &parts.state_names, n_states)?;
        check_names("action", &parts.action_names, n_actions)?;
        check_names("observation", &parts.observation_names, n_obs)?;
        let label = |names: &Option<Vec<String>>, i: usize| match names {
            Some(v) => v[i].clone(),
            None => i.to_string(),
        };
        for (a, (t, o)) in parts
            .transitions
            .iter()
            .zip(&parts.observations)
            .enumerate()
        {
            if t.n_rows() != n_states || t.n_cols() != n_states {
                return Err(PomdpError::invalid(
                    "transition matrix",
                    format!(
                        "action {a}: {}x{}, expected {n_states}x{n_states}",
                        t.n_rows(),
                        t.n_cols()
                    ),
                ));
            }
            if o.n_rows() != n_states || o.n_cols() != n_obs {
                return Err(PomdpError::invalid(
                    "observation matrix",
                    format!(
                        "action {a}: {}x{}, expected {n_states}x{n_obs}",
                        o.n_rows(),
                        o.n_cols()
                    ),
                ));
            }
            check_prob_entries("transition", t)?;
            check_prob_entries("observation", o)?;
            for (matrix, m) in [("T", t), ("O", o)] {
                for s in 0..n_states {
                    let sum = m.row_sum(s);
                    if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
                        return Err(PomdpError::BadRow {
                            matrix,
                            action: label(&parts.action_names, a),
                            state: label(&parts.state_names, s),
                            sum,
                            tolerance: ROW_SUM_TOLERANCE,
                        });
                    }
                }
            }
        }
        if parts.reward_sa.len() != n_states * n_actions {
            return Err(PomdpError::invalid(
                "reward table",
                format!(
                    "{} values, expected {}",
                    parts.reward_sa.len(),
                    n_states * n_actions
                ),
            ));
        }
        if let Some(r) = parts.reward_sa.iter().find(|r| !r.is_finite()) {
            return Err(PomdpError::invalid("reward", format!("{r} is not finite")));
        }
        if parts.initial.len() != n_states {
            return Err(PomdpError::invalid(
                "initial belief",
                format!("{} entries, expected {n_states}", parts.initial.len()),
            ));
        }
        let init_sum: f64 = parts.initial.iter().sum();
        if parts.initial.iter().any(|p| !p.is_finite() || *p < 0.0)
            || (init_sum - 1.0).abs() > ROW_SUM_TOLERANCE
        {
            return Err(PomdpError::invalid(
                "initial belief",
                format!("entries must be probabilities summing to 1, they sum to {init_sum}"),
            ));
        }
        let sign = parts.value_kind.sign();
        let outcome = match parts.outcome_rewards {
            None => None,
            Some((offsets, values)) => {
                if offsets.len() != n_actions || values.len() != n_actions {
                    return Err(PomdpError::invalid(
                        "outcome rewards",
                        "one table per action expected",
                    ));
                }
                for a in 0..n_actions {
                    let t = &parts.transitions[a];
                    let ok = offsets[a].len() == t.nnz() + 1
                        && offsets[a].first() == Some(&0)
                        && offsets[a].last() == Some(&values[a].len())
                        && (0..n_states).all(|s| {
                            t.row_range(s).zip(t.row(s).0).all(|(e, &s2)| {
                                offsets[a][e + 1] - offsets[a][e]
                                    == parts.observations[a].row_range(s2 as usize).len()
                            })
                        });
                    if !ok {
                        return Err(PomdpError::invalid(
                            "outcome rewards",
                            format!("action {a}: the table does not line up with T and O"),
                        ));
                    }
                }
                Some(OutcomeRewards {
                    offsets,
                    values: values
                        .into_iter()
                        .map(|v| v.into_iter().map(|x| sign * x).collect())
                        .collect(),
                })
            }
        };
        let reward_sa: Vec<f64> = parts.reward_sa.iter().map(|r| sign * r).collect();
        let trans_t = parts
            .transitions
            .iter()
            .map(SparseMatrix::transpose)
            .collect();
        let obs_t = parts
            .observations
            .iter()
            .map(SparseMatrix::transpose)
            .collect();
        let mut model = TabularPomdp {
            n_states,
            n_actions,
            n_obs,
            discount: parts.discount,
            value_kind: parts.value_kind,
            trans: parts.transitions,
            trans_t,
            obs: parts.observations,
            obs_t,
            reward_sa,
            outcome,
            initial: parts.initial,
            state_names: parts.state_names,
            action_names: parts.action_names,
            obs_names: parts.observation_names,
            terminal: Vec::new(),
            samplers: Samplers::default(),
            factors: None,
        };
        model.terminal = (0..n_states)
            .map(|s| model.absorbing_without_reward(s))
            .collect();
        Ok(model)
    }

    fn sampler_tables(&self) -> SamplerTables {
        SamplerTables {
            trans: self.trans.iter().map(cumulative_rows).collect(),
            obs: self.obs.iter().map(cumulative_rows).collect(),
        }
    }

    /// SARSOP's rule for terminal states: every action leaves `s` in place with certainty and earns
    /// nothing. Stopping an episode there changes no return; it only saves work.
    fn absorbing_without_reward(&self, s: usize) -> bool {
        (0..self.n_actions).all(|a| {
            let (c, v) = self.trans[a].row(s);
            c.len() == 1
                && c[0] as usize == s
                && (v[0] - 1.0).abs() < 1e-12
                && self.reward(s, a) == 0.0
                && self.outcome.as_ref().is_none_or(|o| {
                    let e = self.trans[a].row_range(s).start;
                    o.values[a][o.offsets[a][e]..o.offsets[a][e + 1]]
                        .iter()
                        .all(|&r| r == 0.0)
                })
        })
    }

    /// Converts any explicit model, checking it as [`TabularPomdp::new`] does.
    pub fn from_explicit<M: ExplicitPomdp + ?Sized>(m: &M) -> Result<Self> {
        let (ns, na, no) = (m.n_states(), m.n_actions(), m.n_observations());
        let mut transitions = Vec::with_capacity(na);
        let mut observations = Vec::with_capacity(na);
        for a in 0..na {
            let mut rows = Vec::with_capacity(ns);
            let mut orows = Vec::with_capacity(ns);
            for s in 0..ns {
                let t = m.transition(s, a);
                let o = m.observation(a, s);
                if let Some(&(j, _)) = t.iter().find(|(j, _)| *j >= ns) {
                    return Err(PomdpError::invalid(
                        "transition",
                        format!("next state {j} out of range"),
                    ));
                }
                if let Some(&(j, _)) = o.iter().find(|(j, _)| *j >= no) {
                    return Err(PomdpError::invalid(
                        "observation",
                        format!("observation {j} out of range"),
                    ));
                }
                rows.push(t);
                orows.push(o);
            }
            transitions.push(SparseMatrix::from_rows(ns, rows));
            observations.push(SparseMatrix::from_rows(no, orows));
        }
        let mut reward_sa = vec![0.0; ns * na];
        let mut outcome = m
            .reward_depends_on_outcome()
            .then(|| (Vec::new(), Vec::new()));
        for a in 0..na {
            let t: &SparseMatrix = &transitions[a];
            let o: &SparseMatrix = &observations[a];
            let mut offsets = vec![0];
            let mut values = Vec::new();
            for s in 0..ns {
                let mut expected = 0.0;
                for (s2, p) in t.row_iter(s) {
                    for (obs, q) in o.row_iter(s2) {
                        let r = m.reward(s, a, s2, obs);
                        expected += p * q * r;
                        values.push(r);
                    }
                    offsets.push(values.len());
                }
                reward_sa[a * ns + s] = if outcome.is_some() {
                    expected
                } else {
                    // constant over outcomes: take it as it is, so it survives a write and read
                    t.row_iter(s)
                        .next()
                        .and_then(|(s2, _)| {
                            o.row_iter(s2)
                                .next()
                                .map(|(obs, _)| m.reward(s, a, s2, obs))
                        })
                        .unwrap_or(0.0)
                };
            }
            if let Some((offs, vals)) = outcome.as_mut() {
                offs.push(offsets);
                vals.push(values);
            }
        }
        let mut initial = vec![0.0; ns];
        for (s, p) in m.initial_belief() {
            if s >= ns {
                return Err(PomdpError::invalid(
                    "initial belief",
                    format!("state {s} out of range"),
                ));
            }
            initial[s] += p;
        }
        let names = |n: usize, f: &dyn Fn(usize) -> Option<String>| -> Option<Vec<String>> {
            (0..n).map(f).collect()
        };
        TabularPomdp::new(TabularParts {
            discount: m.discount(),
            value_kind: m.value_kind(),
            transitions,
            observations,
            reward_sa,
            outcome_rewards: outcome,
            initial,
            state_names: names(ns, &|i| m.state_name(i)),
            action_names: names(na, &|i| m.action_name(i)),
            observation_names: names(no, &|i| m.observation_name(i)),
        })
    }

    /// |S|.
    pub fn n_states(&self) -> usize {
        self.n_states
    }
    /// |A|.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    /// |O|.
    pub fn n_observations(&self) -> usize {
        self.n_obs
    }
    /// γ.
    pub fn discount(&self) -> f64 {
        self.discount
    }
    /// Whether the source spoke of rewards or costs.
    pub fn value_kind(&self) -> ValueKind {
        self.value_kind
    }
    /// `T_a`: rows `s`, columns `s'`.
    pub fn transition(&self, a: usize) -> &SparseMatrix {
        &self.trans[a]
    }
    /// `T_aᵀ`: rows `s'`, columns `s`.
    pub fn transition_t(&self, a: usize) -> &SparseMatrix {
        &self.trans_t[a]
    }
    /// `O_a`: rows `s'`, columns `o`.
    pub fn observation(&self, a: usize) -> &SparseMatrix {
        &self.obs[a]
    }
    /// `O_aᵀ`: rows `o`, columns `s'`.
    pub fn observation_t(&self, a: usize) -> &SparseMatrix {
        &self.obs_t[a]
    }
    /// `R(s, a)` in the maximisation convention.
    #[inline]
    pub fn reward(&self, s: usize, a: usize) -> f64 {
        self.reward_sa[a * self.n_states + s]
    }
    /// `R(·, a)` as a slice over states, maximisation convention.
    pub fn reward_vector(&self, a: usize) -> &[f64] {
        &self.reward_sa[a * self.n_states..(a + 1) * self.n_states]
    }
    /// True when rewards depend on the outcome `(s', o)` and not only on `(s, a)`.
    pub fn has_outcome_rewards(&self) -> bool {
        self.outcome.is_some()
    }
    /// `R(s, a, s', o)` in the maximisation convention (zero for an impossible outcome).
    pub fn outcome_reward(&self, s: usize, a: usize, s2: usize, o: usize) -> f64 {
        let Some(out) = &self.outcome else {
            return self.reward(s, a);
        };
        let (Some(e), Some(k)) = (self.trans[a].position(s, s2), self.obs[a].position(s2, o))
        else {
            return 0.0;
        };
        let k = k - self.obs[a].row_range(s2).start;
        out.values[a][out.offsets[a][e] + k]
    }
    /// The initial belief, dense.
    pub fn initial_belief(&self) -> &[f64] {
        &self.initial
    }
    /// The split of the state into a fully observed and a hidden part, when the model declares
    /// one (a POMDPX file's `fullyObs` variables); `None` for a flat model.
    pub fn state_factors(&self) -> Option<&crate::factors::StateFactors> {
        self.factors.as_ref()
    }

    /// The model with `factors` declared ([`TabularPomdp::state_factors`]); refused when they do
    /// not cover exactly its states.
    pub fn with_state_factors(mut self, factors: crate::factors::StateFactors) -> Result<Self> {
        if factors.n_states() != self.n_states {
            return Err(PomdpError::invalid(
                "state factors",
                format!(
                    "they span {} states, the model has {}",
                    factors.n_states(),
                    self.n_states
                ),
            ));
        }
        self.factors = Some(factors);
        Ok(self)
    }

    /// The mixed-observability twin of the model: the observed part `x` of `factors` is seen at
    /// every step as well, and the model declares `factors`. This is how a POMDPX file's
    /// `fullyObs` variables are read: the new observation is the pair `(x(s'), o)` (`x` the more
    /// significant), numbered over the pairs some entry of the observation tables holds, in
    /// increasing order. Everything else is unchanged, rewards included.
    ///
    /// The twin is a different model when the old observations did not already tell `x` (Tag's
    /// `yes` hides the robot's cell until its next reading); when they did (RockSample's robot
    /// cell, known from the start and the moves), it has the same value at every reachable
    /// belief. Refused: factors that do not cover exactly the model's states, and more pairs
    /// than fit a `usize`.
    ///
    /// ```
    /// use barkeep_pomdp::factors::StateFactors;
    /// use barkeep_pomdp::gen::Builtin;
    ///
    /// // Tag's 870 states are (robot cell, target cell or tagged): 29 × 30
    /// let tag = Builtin::Tag.build().unwrap();
    /// let f = StateFactors::new(vec![29, 30], vec![true, false]).unwrap();
    /// let twin = tag.with_observed_part(f).unwrap();
    /// // the robot's cell, with its cell's reading or `yes`
    /// assert_eq!(twin.n_observations(), 58);
    /// assert_eq!(twin.state_factors().unwrap().n_x(), 29);
    /// ```
    pub fn with_observed_part(&self, factors: crate::factors::StateFactors) -> Result<Self> {
        let n = self.n_states;
        if factors.n_states() != n {
            return Err(PomdpError::invalid(
                "state factors",
                format!("they span {} states, the model has {n}", factors.n_states()),
            ));
        }
        let n_pairs = factors.n_x().checked_mul(self.n_obs).ok_or_else(|| {
            PomdpError::invalid(
                "state factors",
                "the (observed part, observation) pairs overflow",
            )
        })?;
        let x_of: Vec<usize> = (0..n).map(|s| factors.split(s).0).collect();
        let nnz: usize = self.obs.iter().map(SparseMatrix::nnz).sum();
        // the pairs some entry holds, numbered in increasing order: a table over all pairs when
        // it is no larger than the matrices' entries (RockSample 11,11: 122 × 2 pairs, for
        // millions of entries), else the sorted distinct pairs, searched
        let x_of = &x_of;
        let keys = || {
            self.obs.iter().flat_map(move |o| {
                (0..n).flat_map(move |s2| {
                    o.row(s2)
                        .0
                        .iter()
                        .map(move |&c| x_of[s2] * self.n_obs + c as usize)
                })
            })
        };
        let (table, pairs) = if n_pairs <= nnz.max(1 << 16) {
            let (table, pairs) = crate::sparse::number_used(n_pairs, keys());
            (Some(table), pairs)
        } else {
            let mut pairs: Vec<usize> = keys().collect();
            pairs.sort_unstable();
            pairs.dedup();
            (None, pairs)
        };
        let number = |k: usize| match &table {
            Some(t) => t[k],
            None => pairs.partition_point(|&p| p < k) as u32,
        };
        if u32::try_from(pairs.len()).is_err() {
            return Err(PomdpError::invalid(
                "state factors",
                "the (observed part, observation) pairs overflow",
            ));
        }
        // a row's columns keep their order (one x per row), so the matrices keep their rows'
        // layout and the per-outcome rewards stay aligned with the entries
        let obs: Vec<SparseMatrix> = self
            .obs
            .iter()
            .map(|o| o.with_columns(pairs.len(), |s2, c| number(x_of[s2] * self.n_obs + c)))
            .collect();
        let obs_t = obs.iter().map(SparseMatrix::transpose).collect();
        let obs_names = Some(
            pairs
                .iter()
                .map(|&pair| {
                    let (x, o) = (pair / self.n_obs, pair % self.n_obs);
                    format!("x{x}_{}", self.observation_label(o))
                })
                .collect(),
        );
        // everything else is the model's own: already checked, and its transposes already made
        Ok(TabularPomdp {
            n_obs: pairs.len(),
            obs,
            obs_t,
            obs_names,
            samplers: Samplers::default(),
            factors: Some(factors),
            ..self.clone_without_observations()
        })
    }

    /// A copy of the model with no observation matrices (for [`TabularPomdp::with_observed_part`],
    /// which replaces them: the copy does not hold the old ones too).
    fn clone_without_observations(&self) -> Self {
        TabularPomdp {
            n_states: self.n_states,
            n_actions: self.n_actions,
            n_obs: self.n_obs,
            discount: self.discount,
            value_kind: self.value_kind,
            trans: self.trans.clone(),
            trans_t: self.trans_t.clone(),
            obs: Vec::new(),
            obs_t: Vec::new(),
            reward_sa: self.reward_sa.clone(),
            outcome: self.outcome.clone(),
            initial: self.initial.clone(),
            state_names: self.state_names.clone(),
            action_names: self.action_names.clone(),
            obs_names: None,
            terminal: self.terminal.clone(),
            samplers: Samplers::default(),
            factors: None,
        }
    }

    /// State names, if any.
    pub fn state_names(&self) -> Option<&[String]> {
        self.state_names.as_deref()
    }
    /// Action names, if any.
    pub fn action_names(&self) -> Option<&[String]> {
        self.action_names.as_deref()
    }
    /// Observation names, if any.
    pub fn observation_names(&self) -> Option<&[String]> {
        self.obs_names.as_deref()
    }
    /// A state's name, or its index when the model has no names.
    pub fn state_label(&self, s: usize) -> String {
        label(&self.state_names, s)
    }
    /// An action's name, or its index.
    pub fn action_label(&self, a: usize) -> String {
        label(&self.action_names, a)
    }
    /// An observation's name, or its index.
    pub fn observation_label(&self, o: usize) -> String {
        label(&self.obs_names, o)
    }
    /// True for zero-reward absorbing states (see [`Generative::is_terminal`]).
    pub fn is_terminal_state(&self, s: usize) -> bool {
        self.terminal[s]
    }
    /// The largest and smallest `R(s, a)`.
    pub fn reward_range(&self) -> (f64, f64) {
        self.reward_sa
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
                (lo.min(r), hi.max(r))
            })
    }

    /// Compares two models entry by entry (transitions, observations, `R(s, a)`, outcome rewards,
    /// discount) and returns the first difference larger than `tol`, described. The initial
    /// belief is not compared: see [`TabularPomdp::initial_belief`].
    pub fn difference(&self, other: &TabularPomdp, tol: f64) -> Option<String> {
        if (self.n_states, self.n_actions, self.n_obs)
            != (other.n_states, other.n_actions, other.n_obs)
        {
            return Some(format!(
                "sizes differ: {}x{}x{} vs {}x{}x{}",
                self.n_states,
                self.n_actions,
                self.n_obs,
                other.n_states,
                other.n_actions,
                other.n_obs
            ));
        }
        if (self.discount - other.discount).abs() > tol {
            return Some(format!("discount {} vs {}", self.discount, other.discount));
        }
        let row_diff =
            |x: &SparseMatrix, y: &SparseMatrix, i: usize| -> Option<(usize, f64, f64)> {
                let cols: std::collections::BTreeSet<usize> =
                    x.row_iter(i).chain(y.row_iter(i)).map(|(j, _)| j).collect();
                cols.into_iter()
                    .map(|j| (j, x.get(i, j), y.get(i, j)))
                    .find(|(_, p, q)| (p - q).abs() > tol)
            };
        for a in 0..self.n_actions {
            for s in 0..self.n_states {
                if let Some((j, p, q)) = row_diff(&self.trans[a], &other.trans[a], s) {
                    return Some(format!(
                        "T(a={}, s={}, s'={}): {p} vs {q}",
                        self.action_label(a),
                        self.state_label(s),
                        self.state_label(j)
                    ));
                }
                if let Some((j, p, q)) = row_diff(&self.obs[a], &other.obs[a], s) {
                    return Some(format!(
                        "O(a={}, s'={}, o={}): {p} vs {q}",
                        self.action_label(a),
                        self.state_label(s),
                        self.observation_label(j)
                    ));
                }
                let (r1, r2) = (self.reward(s, a), other.reward(s, a));
                if (r1 - r2).abs() > tol {
                    return Some(format!(
                        "R(s={}, a={}): {r1} vs {r2}",
                        self.state_label(s),
                        self.action_label(a)
                    ));
                }
                for (s2, _) in self.trans[a].row_iter(s) {
                    for (o, _) in self.obs[a].row_iter(s2) {
                        let (r1, r2) = (
                            self.outcome_reward(s, a, s2, o),
                            other.outcome_reward(s, a, s2, o),
                        );
                        if (r1 - r2).abs() > tol {
                            return Some(format!(
                                "R(s={}, a={}, s'={}, o={}): {r1} vs {r2}",
                                self.state_label(s),
                                self.action_label(a),
                                self.state_label(s2),
                                self.observation_label(o)
                            ));
                        }
                    }
                }
            }
        }
        None
    }

    /// The same model with its states (and their names) put in another order: state `s` of the
    /// result is state `order[s]` of `self`. Used to compare models whose files number states
    /// differently.
    pub fn permute_states(&self, order: &[usize]) -> Result<TabularPomdp> {
        let n = self.n_states;
        let mut inverse = vec![usize::MAX; n];
        if order.len() != n {
            return Err(PomdpError::invalid(
                "state order",
                format!("{} entries for {n} states", order.len()),
            ));
        }
        for (new, &old) in order.iter().enumerate() {
            if old >= n || inverse[old] != usize::MAX {
                return Err(PomdpError::invalid("state order", "not a permutation"));
            }
            inverse[old] = new;
        }
        let transitions: Vec<SparseMatrix> = self
            .trans
            .iter()
            .map(|t| {
                SparseMatrix::from_rows(
                    n,
                    order.iter().map(|&old| {
                        t.row_iter(old)
                            .map(|(j, p)| (inverse[j], p))
                            .collect::<Vec<_>>()
                    }),
                )
            })
            .collect();
        let observations: Vec<SparseMatrix> = self
            .obs
            .iter()
            .map(|o| {
                SparseMatrix::from_rows(
                    self.n_obs,
                    order.iter().map(|&old| o.row_iter(old).collect::<Vec<_>>()),
                )
            })
            .collect();
        let (reward_sa, outcome_rewards) = self.rewards_as_written(order, &inverse);
        TabularPomdp::new(TabularParts {
            discount: self.discount,
            value_kind: self.value_kind,
            transitions,
            observations,
            reward_sa,
            outcome_rewards,
            initial: order.iter().map(|&old| self.initial[old]).collect(),
            state_names: self
                .state_names
                .as_ref()
                .map(|v| order.iter().map(|&o| v[o].clone()).collect()),
            action_names: self.action_names.clone(),
            observation_names: self.obs_names.clone(),
        })
    }

    /// `R(s, a)` and the per-outcome rewards as written (costs negated back), laid out for the
    /// model whose state `new` is this one's `order[new]` (`inverse` the inverse permutation),
    /// with this model's observations.
    fn rewards_as_written(
        &self,
        order: &[usize],
        inverse: &[usize],
    ) -> (Vec<f64>, Option<OutcomeTable>) {
        let n = self.n_states;
        let sign = self.value_kind.sign();
        let mut reward_sa = vec![0.0; n * self.n_actions];
        for a in 0..self.n_actions {
            for (new, &old) in order.iter().enumerate() {
                reward_sa[a * n + new] = sign * self.reward(old, a);
            }
        }
        let outcome_rewards = self.outcome.as_ref().map(|_| {
            let mut offs = Vec::new();
            let mut vals = Vec::new();
            for a in 0..self.n_actions {
                let mut off = vec![0];
                let mut val = Vec::new();
                for &old in order {
                    let mut row: Vec<(usize, usize)> = self.trans[a]
                        .row_iter(old)
                        .map(|(j, _)| (inverse[j], j))
                        .collect();
                    row.sort_unstable();
                    for (_, old2) in row {
                        for (o, _) in self.obs[a].row_iter(old2) {
                            val.push(sign * self.outcome_reward(old, a, old2, o));
                        }
                        off.push(val.len());
                    }
                }
                offs.push(off);
                vals.push(val);
            }
            (offs, vals)
        });
        (reward_sa, outcome_rewards)
    }
}

fn label(names: &Option<Vec<String>>, i: usize) -> String {
    match names {
        Some(v) => v[i].clone(),
        None => i.to_string(),
    }
}

impl ExplicitPomdp for TabularPomdp {
    fn n_states(&self) -> usize {
        self.n_states
    }
    fn n_actions(&self) -> usize {
        self.n_actions
    }
    fn n_observations(&self) -> usize {
        self.n_obs
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn value_kind(&self) -> ValueKind {
        self.value_kind
    }
    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        self.trans[a].row_iter(s).collect()
    }
    fn observation(&self, a: usize, next_state: usize) -> Vec<(usize, f64)> {
        self.obs[a].row_iter(next_state).collect()
    }
    fn reward(&self, s: usize, a: usize, next_state: usize, o: usize) -> f64 {
        self.value_kind.sign() * self.outcome_reward(s, a, next_state, o)
    }
    fn reward_depends_on_outcome(&self) -> bool {
        self.outcome.is_some()
    }
    fn initial_belief(&self) -> Vec<(usize, f64)> {
        self.initial
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, p)| *p != 0.0)
            .collect()
    }
    fn state_name(&self, s: usize) -> Option<String> {
        self.state_names.as_ref().map(|v| v[s].clone())
    }
    fn action_name(&self, a: usize) -> Option<String> {
        self.action_names.as_ref().map(|v| v[a].clone())
    }
    fn observation_name(&self, o: usize) -> Option<String> {
        self.obs_names.as_ref().map(|v| v[o].clone())
    }
}

/// Draws an index from a dense distribution with a uniform draw `u` in `[0, 1)`.
pub(crate) fn sample_dense(p: &[f64], u: f64) -> usize {
    let total: f64 = p.iter().sum();
    let mut target = u * total;
    let mut last = 0;
    for (i, &q) in p.iter().enumerate() {
        if q > 0.0 {
            if target < q {
                return i;
            }
            target -= q;
            last = i;
        }
    }
    last
}

impl Generative for TabularPomdp {
    type State = usize;
    type Action = usize;
    type Observation = usize;

    fn discount(&self) -> f64 {
        self.discount
    }

    fn initial_state<R: Rng + ?Sized>(&self, rng: &mut R) -> usize {
        sample_dense(&self.initial, rng.random::<f64>())
    }

    #[inline]
    fn step<R: Rng + ?Sized>(&self, &s: &usize, &a: &usize, rng: &mut R) -> Step<usize, usize> {
        let tables = self.samplers.0.get_or_init(|| self.sampler_tables());
        let s2 = sample_cumulative(&self.trans[a], &tables.trans[a], s, rng.random::<f64>())
            .unwrap_or(s);
        let o =
            sample_cumulative(&self.obs[a], &tables.obs[a], s2, rng.random::<f64>()).unwrap_or(0);
        let reward = if self.outcome.is_some() {
            self.outcome_reward(s, a, s2, o)
        } else {
            self.reward(s, a)
        };
        Step {
            next_state: s2,
            observation: o,
            reward,
            terminal: self.terminal[s2],
        }
    }

    #[inline]
    fn step_state<R: Rng + ?Sized>(
        &self,
        &s: &usize,
        &a: &usize,
        rng: &mut R,
    ) -> (usize, f64, bool) {
        if self.outcome.is_some() {
            let step = self.step(&s, &a, rng);
            return (step.next_state, step.reward, step.terminal);
        }
        let tables = self.samplers.0.get_or_init(|| self.sampler_tables());
        let s2 = sample_cumulative(&self.trans[a], &tables.trans[a], s, rng.random::<f64>())
            .unwrap_or(s);
        (s2, self.reward(s, a), self.terminal[s2])
    }

    fn is_terminal(&self, &s: &usize) -> bool {
        self.terminal[s]
    }
}

impl crate::model::TransitionReward for TabularPomdp {
    /// `R(s, a)`, or `Σ_o O(o | s', a)·R(s, a, s', o)` when rewards depend on the outcome.
    fn transition_reward(&self, &s: &usize, &a: &usize, &s2: &usize) -> f64 {
        if self.outcome.is_none() {
            return self.reward(s, a);
        }
        self.obs[a]
            .row_iter(s2)
            .map(|(o, p)| p * self.outcome_reward(s, a, s2, o))
            .sum()
    }
}

impl ObsWeight for TabularPomdp {
    fn obs_weight(&self, _s: &usize, &a: &usize, &s2: &usize, &o: &usize) -> f64 {
        self.obs[a].get(s2, o)
    }
}

impl DiscreteActions for TabularPomdp {
    fn actions(&self) -> Vec<usize> {
        (0..self.n_actions).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factors::StateFactors;
    use crate::gen::{RockSample, Tag};

    /// The twin as it was built before it reused the model's own checked parts: every
    /// observation row rebuilt through a sorted map of the pairs, and the whole model checked and
    /// transposed again by [`TabularPomdp::new`].
    fn twin_from_parts(m: &TabularPomdp, factors: StateFactors) -> TabularPomdp {
        let n = m.n_states;
        let x_of: Vec<usize> = (0..n).map(|s| factors.split(s).0).collect();
        let mut index = std::collections::BTreeMap::new();
        for o in &m.obs {
            for (s2, &x) in x_of.iter().enumerate() {
                for (c, _) in o.row_iter(s2) {
                    index.insert(x * m.n_obs + c, 0usize);
                }
            }
        }
        for (k, v) in index.values_mut().enumerate() {
            *v = k;
        }
        let observations = m
            .obs
            .iter()
            .map(|o| {
                SparseMatrix::from_rows(
                    index.len(),
                    (0..n).map(|s2| {
                        o.row_iter(s2)
                            .map(|(c, p)| (index[&(x_of[s2] * m.n_obs + c)], p))
                            .collect::<Vec<_>>()
                    }),
                )
            })
            .collect();
        let identity: Vec<usize> = (0..n).collect();
        let (reward_sa, outcome_rewards) = m.rewards_as_written(&identity, &identity);
        let observation_names = Some(
            index
                .keys()
                .map(|&pair| {
                    format!(
                        "x{}_{}",
                        pair / m.n_obs,
                        m.observation_label(pair % m.n_obs)
                    )
                })
                .collect(),
        );
        TabularPomdp::new(TabularParts {
            discount: m.discount,
            value_kind: m.value_kind,
            transitions: m.trans.clone(),
            observations,
            reward_sa,
            outcome_rewards,
            initial: m.initial.clone(),
            state_names: m.state_names.clone(),
            action_names: m.action_names.clone(),
            observation_names,
        })
        .unwrap()
        .with_state_factors(factors)
        .unwrap()
    }

    #[test]
    fn the_observed_twin_is_the_model_built_from_its_parts() {
        let tag = TabularPomdp::from_explicit(&Tag { appl_quirks: false }).unwrap();
        let tag_f = StateFactors::new(vec![29, 30], vec![true, false]).unwrap();
        let rs = RockSample {
            exit_keeps_rocks: true,
            ..RockSample::new(4, 4).unwrap()
        };
        let rs_f = rs.factors().unwrap();
        let rs = TabularPomdp::from_explicit(&rs).unwrap();
        // per-outcome rewards, and a cost convention
        let text = "discount: 0.9\nvalues: cost\nstates: 3\nactions: 2\nobservations: 2\n\
                    T: 0 uniform\nT: 1 identity\nO: * : 0 : 0 0.7\nO: * : 0 : 1 0.3\n\
                    O: * : 1 : 1 1\nO: * : 2 : 0 0.5\nO: * : 2 : 1 0.5\n\
                    R: * : 0 : 1 : 1 5\nR: 1 : 1 : 0 : 0 -2\n";
        let outcome = crate::format::read_pomdp(text.as_bytes(), "o.pomdp").unwrap();
        assert!(outcome.has_outcome_rewards());
        let outcome_f = StateFactors::new(vec![3], vec![true]).unwrap();
        // 300 × 300 pairs, more than the entries: numbered by the sorted pairs, not by a table
        let wide = crate::gen::random::random_pomdp(5, 300, 2, 300, 0.9).unwrap();
        let wide_f = StateFactors::new(vec![300], vec![true]).unwrap();
        assert!(wide.obs.iter().map(SparseMatrix::nnz).sum::<usize>() < 300 * 300 - (1 << 16));
        for (m, f) in [
            (tag, tag_f),
            (rs, rs_f),
            (outcome, outcome_f),
            (wide, wide_f),
        ] {
            let twin = m.with_observed_part(f.clone()).unwrap();
            let reference = twin_from_parts(&m, f);
            assert!(twin == reference, "{:?}", twin.difference(&reference, 0.0));
            assert_eq!(twin.obs_t, reference.obs_t);
            assert_eq!(twin.trans_t, reference.trans_t);
            assert_eq!(twin.terminal, reference.terminal);
            assert_eq!(twin.obs_names, reference.obs_names);
        }
    }
}
