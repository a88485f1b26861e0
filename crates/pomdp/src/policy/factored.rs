use super::{AlphaVector, AlphaVectorPolicy, Policy, WindowedPolicy};
use crate::error::{PomdpError, Result};
use crate::factors::StateFactors;
use crate::rng::SimRng;

/// The vectors of one value of the observed part.
#[derive(Debug, Clone, Default, PartialEq)]
struct XSet {
    actions: Vec<usize>,
    /// `actions.len()` rows of `n_y` values.
    values: Vec<f64>,
}

/// An alpha-vector policy of a model with mixed observability, as APPL's factored `.policy`
/// files hold it: for each value `x` of the fully observed part, a set Γ_x of vectors over the
/// hidden part `y` ([`StateFactors`]). A belief inside one `x` is read against Γ_x alone, as a
/// MOMDP solver reads it, so a vector costs |Y| values, not |X|·|Y|.
///
/// At a belief inside one `x` the policy takes the action of the best vector of Γ_x there (the
/// first of equals). At a belief over several `x` (a flat model's initial belief, before the
/// first observation tells `x`) it takes the action `a` of largest
/// `Σ_x max_{α ∈ Γ_x, α's action a} α · b(x, ·)`: one action for every `x`. Values of `x` that
/// have no vectors are left out of that sum.
#[derive(Debug, Clone, PartialEq)]
pub struct FactoredPolicy {
    factors: StateFactors,
    n_actions: usize,
    per_x: Vec<XSet>,
    len: usize,
}

impl FactoredPolicy {
    /// The policy of `vectors`, each `(x, vector over y)`. Checked: every `x` below
    /// `factors.n_x()`, every vector of `factors.n_y()` finite values, every action below
    /// `n_actions`, and at least one vector.
    pub fn new(
        factors: StateFactors,
        n_actions: usize,
        vectors: impl IntoIterator<Item = (usize, AlphaVector)>,
    ) -> Result<Self> {
        let bad = |m: String| PomdpError::invalid("policy", m);
        let (n_x, n_y) = (factors.n_x(), factors.n_y());
        let mut per_x = vec![XSet::default(); n_x];
        let mut len = 0;
        for (i, (x, v)) in vectors.into_iter().enumerate() {
            if x >= n_x {
                return Err(bad(format!(
                    "alpha vector {i} is for observed value {x}, the model's observed part takes {n_x} values"
                )));
            }
            if v.values.len() != n_y {
                return Err(bad(format!(
                    "alpha vector {i} has {} values, the model's hidden part takes {n_y}",
                    v.values.len()
                )));
            }
            if v.action >= n_actions {
                return Err(bad(format!(
                    "alpha vector {i} names action {}, the model has {n_actions} actions",
                    v.action
                )));
            }
            if let Some(x) = v.values.iter().find(|x| !x.is_finite()) {
                return Err(bad(format!("alpha vector {i} holds {x}")));
            }
            per_x[x].actions.push(v.action);
            per_x[x].values.extend_from_slice(&v.values);
            len += 1;
        }
        if len == 0 {
            return Err(bad("it has no alpha vectors".to_string()));
        }
        Ok(FactoredPolicy {
            factors,
            n_actions,
            per_x,
            len,
        })
    }

    /// The factored form of a flat policy: each vector restricted to every `x` (a vector whose
    /// values at an `x` are all at or below `floor` is left out there, as a vector kept over
    /// one class of states holds a floor elsewhere).
    pub fn from_flat(
        policy: &AlphaVectorPolicy,
        factors: StateFactors,
        floor: f64,
    ) -> Result<Self> {
        if policy.n_states() != factors.n_states() {
            return Err(PomdpError::invalid(
                "policy",
                format!(
                    "its vectors have {} values, the factors span {} states",
                    policy.n_states(),
                    factors.n_states()
                ),
            ));
        }
        let mut vectors = Vec::new();
        for v in policy.vectors() {
            for x in 0..factors.n_x() {
                let values: Vec<f64> = (0..factors.n_y())
                    .map(|y| v.values[factors.join(x, y)])
                    .collect();
                if values.iter().any(|&u| u > floor) {
                    vectors.push((
                        x,
                        AlphaVector {
                            action: v.action,
                            values,
                        },
                    ));
                }
            }
        }
        FactoredPolicy::new(factors, policy.n_actions(), vectors)
    }

    /// How the model's state splits.
    pub fn factors(&self) -> &StateFactors {
        &self.factors
    }

    /// |A| of the model the policy is for.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The number of vectors, over every `x`.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no vectors (never, for a policy [`FactoredPolicy::new`] accepted).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The vectors of Γ_x, as (action, values over `y`).
    pub fn vectors_at(&self, x: usize) -> impl Iterator<Item = (usize, &[f64])> {
        let set = &self.per_x[x];
        set.actions
            .iter()
            .copied()
            .zip(set.values.chunks_exact(self.factors.n_y().max(1)))
    }

    /// The belief's support grouped by `x`: (x, [(y, b(x, y))]), in increasing `x`.
    fn by_x(&self, b: &[f64]) -> Vec<(usize, Vec<(usize, f64)>)> {
        let mut groups: Vec<(usize, Vec<(usize, f64)>)> = Vec::new();
        // the group of each x met so far (a belief meets few, but may meet every one)
        let mut group_of: std::collections::HashMap<usize, usize> = Default::default();
        for (s, &p) in b.iter().enumerate() {
            if p == 0.0 || s >= self.factors.n_states() {
                continue;
            }
            let (x, y) = self.factors.split(s);
            let g = *group_of.entry(x).or_insert_with(|| {
                groups.push((x, Vec::new()));
                groups.len() - 1
            });
            groups[g].1.push((y, p));
        }
        groups.sort_by_key(|(x, _)| *x);
        groups
    }

    /// For each action, `Σ_x max_{α ∈ Γ_x, α's action a} α · b(x, ·)` over the values of `x` in
    /// the belief that have vectors (−∞ for an action missing from one of them).
    pub fn action_values(&self, b: &[f64]) -> Vec<f64> {
        self.action_values_of(&self.by_x(b))
    }

    /// [`FactoredPolicy::action_values`] of a belief grouped by [`FactoredPolicy::by_x`].
    fn action_values_of(&self, groups: &[(usize, Vec<(usize, f64)>)]) -> Vec<f64> {
        let mut total = vec![0.0; self.n_actions];
        for (x, entries) in groups {
            if self.per_x[*x].actions.is_empty() {
                continue;
            }
            let mut best = vec![f64::NEG_INFINITY; self.n_actions];
            for (a, v) in self.vectors_at(*x) {
                let d = dot(v, entries);
                if d > best[a] {
                    best[a] = d;
                }
            }
            for (t, q) in total.iter_mut().zip(best) {
                *t += q;
            }
        }
        total
    }

    /// The best vector of Γ_x at the entries `entries` of `b(x, ·)`: (action, value).
    fn best_at(&self, x: usize, entries: &[(usize, f64)]) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (a, v) in self.vectors_at(x) {
            let d = dot(v, entries);
            if best.is_none_or(|(_, m)| d > m) {
                best = Some((a, d));
            }
        }
        best
    }

    /// The action at `b` (see the type's docs).
    pub fn action(&self, b: &[f64]) -> usize {
        let groups = self.by_x(b);
        if let [(x, entries)] = &groups[..] {
            if let Some((a, _)) = self.best_at(*x, entries) {
                return a;
            }
        }
        let q = self.action_values_of(&groups);
        let mut best = (None, f64::NEG_INFINITY);
        for (a, &v) in q.iter().enumerate() {
            if v > best.1 {
                best = (Some(a), v);
            }
        }
        if let Some(a) = best.0 {
            return a;
        }
        // no action is in every Γ_x of the belief: the best vector at its heaviest x
        groups
            .iter()
            .filter(|(x, _)| !self.per_x[*x].actions.is_empty())
            .max_by(|(_, e1), (_, e2)| {
                let m1: f64 = e1.iter().map(|e| e.1).sum();
                let m2: f64 = e2.iter().map(|e| e.1).sum();
                m1.total_cmp(&m2)
            })
            .and_then(|(x, entries)| self.best_at(*x, entries))
            .map_or(0, |(a, _)| a)
    }

    /// `Σ_x max_{α ∈ Γ_x} α · b(x, ·)`: the value when `x` is seen before acting, as in a MOMDP
    /// (−∞ when the belief meets an `x` without vectors).
    pub fn value(&self, b: &[f64]) -> f64 {
        self.by_x(b)
            .iter()
            .map(|(x, entries)| {
                self.best_at(*x, entries)
                    .map_or(f64::NEG_INFINITY, |(_, v)| v)
            })
            .sum()
    }
}

/// `v · b(x, ·)` over the entries `(y, b(x, y))`.
fn dot(v: &[f64], entries: &[(usize, f64)]) -> f64 {
    entries.iter().map(|&(y, p)| v[y] * p).sum()
}

impl Policy<Vec<f64>> for &FactoredPolicy {
    type Action = usize;
    fn action(&mut self, belief: &Vec<f64>, _rng: &mut SimRng) -> usize {
        FactoredPolicy::action(self, belief)
    }
}

/// A policy as a file holds it: flat, or factored by the model's observed variables.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadedPolicy {
    /// Vectors over every state (`numObsValue="1"`), each stored as a window of values and a
    /// floor ([`WindowedPolicy`]; [`WindowedPolicy::to_flat`] gives them whole).
    Flat(WindowedPolicy),
    /// Vectors over the hidden part, one set per observed value.
    Factored(FactoredPolicy),
}

impl LoadedPolicy {
    /// The number of vectors in the file.
    pub fn len(&self) -> usize {
        match self {
            LoadedPolicy::Flat(p) => p.len(),
            LoadedPolicy::Factored(p) => p.len(),
        }
    }

    /// Whether there are no vectors (never, for a policy that was read).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The states the policy is for.
    pub fn n_states(&self) -> usize {
        match self {
            LoadedPolicy::Flat(p) => p.n_states(),
            LoadedPolicy::Factored(p) => p.factors().n_states(),
        }
    }

    /// The action at the dense belief `b`.
    pub fn action(&self, b: &[f64]) -> usize {
        match self {
            LoadedPolicy::Flat(p) => p.action(b),
            LoadedPolicy::Factored(p) => p.action(b),
        }
    }

    /// The value at the dense belief `b`.
    pub fn value(&self, b: &[f64]) -> f64 {
        match self {
            LoadedPolicy::Flat(p) => p.value(b),
            LoadedPolicy::Factored(p) => p.value(b),
        }
    }
}

impl From<AlphaVectorPolicy> for LoadedPolicy {
    /// A flat policy in the compact form a file is read in.
    fn from(p: AlphaVectorPolicy) -> Self {
        LoadedPolicy::Flat(WindowedPolicy::from_flat(&p))
    }
}

impl Policy<Vec<f64>> for &LoadedPolicy {
    type Action = usize;
    fn action(&mut self, belief: &Vec<f64>, _rng: &mut SimRng) -> usize {
        LoadedPolicy::action(self, belief)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factors() -> StateFactors {
        // x: 2 values, y: 3 values; flat s = 3x + y
        StateFactors::new(vec![2, 3], vec![true, false]).unwrap()
    }

    fn flat() -> AlphaVectorPolicy {
        AlphaVectorPolicy::new(
            6,
            2,
            vec![
                AlphaVector {
                    action: 0,
                    values: vec![1.0, 2.0, 3.0, -1e300, -1e300, -1e300],
                },
                AlphaVector {
                    action: 1,
                    values: vec![2.0, 0.0, 2.0, 5.0, 5.0, 5.0],
                },
                AlphaVector {
                    action: 0,
                    values: vec![-1e300, -1e300, -1e300, 4.0, 9.0, 4.0],
                },
            ],
        )
        .unwrap()
    }

    #[test]
    fn inside_one_x_it_acts_as_the_flat_policy_and_each_vector_lives_where_it_counts() {
        let p = FactoredPolicy::from_flat(&flat(), factors(), -1e299).unwrap();
        // the class vectors appear at their own x only, the whole one at both
        assert_eq!(p.len(), 4);
        assert_eq!(p.vectors_at(0).count(), 2);
        let f = flat();
        let beliefs = [
            vec![0.2, 0.3, 0.5, 0.0, 0.0, 0.0],
            vec![0.9, 0.1, 0.0, 0.0, 0.0, 0.0],
            vec![0.0, 0.0, 0.0, 0.5, 0.0, 0.5],
            vec![0.0, 0.0, 0.0, 0.1, 0.8, 0.1],
        ];
        for b in &beliefs {
            assert_eq!(p.action(b), f.action(b), "{b:?}");
            assert!((p.value(b) - f.value(b)).abs() < 1e-12, "{b:?}");
        }
    }

    #[test]
    fn across_x_one_action_serves_every_x() {
        let p = FactoredPolicy::from_flat(&flat(), factors(), -1e299).unwrap();
        let b = vec![0.25, 0.0, 0.25, 0.25, 0.0, 0.25];
        let q = p.action_values(&b);
        // action 0: max over x=0 {1·.25+3·.25} + x=1 {4·.25+4·.25} = 1 + 2; action 1: 1 + 2.5
        assert!(
            (q[0] - 3.0).abs() < 1e-12 && (q[1] - 3.5).abs() < 1e-12,
            "{q:?}"
        );
        assert_eq!(p.action(&b), 1);
        // the MOMDP value sees x first: best at x=0 (1.0) plus best at x=1 (2.5)
        assert!((p.value(&b) - 3.5).abs() < 1e-12);
    }

    #[test]
    fn bad_vectors_are_refused() {
        let v = |action, n| AlphaVector {
            action,
            values: vec![0.0; n],
        };
        assert!(FactoredPolicy::new(factors(), 2, vec![(2, v(0, 3))]).is_err());
        assert!(FactoredPolicy::new(factors(), 2, vec![(0, v(0, 6))]).is_err());
        assert!(FactoredPolicy::new(factors(), 2, vec![(0, v(2, 3))]).is_err());
        assert!(FactoredPolicy::new(factors(), 2, Vec::new()).is_err());
    }
}
