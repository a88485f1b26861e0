//! Sparse beliefs and the successor computations the point-based solvers share.

use barkeep_pomdp::TabularPomdp;

/// A belief as sorted `(state, probability)` pairs with positive probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseBelief {
    /// The support, sorted by state.
    pub entries: Vec<(u32, f64)>,
}

impl SparseBelief {
    /// From a dense vector.
    pub fn from_dense(b: &[f64]) -> Self {
        SparseBelief {
            entries: b
                .iter()
                .enumerate()
                .filter(|(_, &p)| p > 0.0)
                .map(|(s, &p)| (s as u32, p))
                .collect(),
        }
    }

    /// The dense vector of `n` states.
    pub fn to_dense(&self, n: usize) -> Vec<f64> {
        let mut v = vec![0.0; n];
        for &(s, p) in &self.entries {
            v[s as usize] = p;
        }
        v
    }

    /// `Σ b(s) v(s)`.
    #[inline]
    pub fn dot(&self, v: &[f64]) -> f64 {
        self.entries.iter().map(|&(s, p)| p * v[s as usize]).sum()
    }

    /// The L1 distance to another belief.
    pub fn l1(&self, other: &SparseBelief) -> f64 {
        let (mut i, mut j, mut d) = (0, 0, 0.0);
        let (a, b) = (&self.entries, &other.entries);
        while i < a.len() || j < b.len() {
            match (a.get(i), b.get(j)) {
                (Some(&(s, p)), Some(&(t, q))) if s == t => {
                    d += (p - q).abs();
                    i += 1;
                    j += 1;
                }
                (Some(&(s, p)), Some(&(t, _))) if s < t => {
                    d += p;
                    i += 1;
                }
                (Some(_), Some(&(_, q))) => {
                    d += q;
                    j += 1;
                }
                (Some(&(_, p)), None) => {
                    d += p;
                    i += 1;
                }
                (None, Some(&(_, q))) => {
                    d += q;
                    j += 1;
                }
                (None, None) => break,
            }
        }
        d
    }

    /// A hashable key: the support and the probabilities rounded to 1e-9.
    pub fn key(&self) -> Vec<(u32, i64)> {
        self.entries
            .iter()
            .map(|&(s, p)| (s, (p * 1e9).round() as i64))
            .collect()
    }

    /// A hash of the support and the probabilities' bits (equal for beliefs that are
    /// [`SparseBelief::same_bits`]): an index of beliefs by it, comparing on a match, holds no
    /// second copy of each belief.
    pub fn exact_hash(&self) -> u64 {
        let mut h = rustc_hash::FxHasher::default();
        for &(s, p) in &self.entries {
            std::hash::Hash::hash(&(s, p.to_bits()), &mut h);
        }
        std::hash::Hasher::finish(&h)
    }

    /// Whether the two beliefs have the same support and the same bits in every probability.
    pub fn same_bits(&self, other: &SparseBelief) -> bool {
        self.entries.len() == other.entries.len()
            && self
                .entries
                .iter()
                .zip(&other.entries)
                .all(|(x, y)| x.0 == y.0 && x.1.to_bits() == y.1.to_bits())
    }

    /// A hashable key of the belief itself: the support and the probabilities' bits.
    pub fn exact_key(&self) -> Vec<(u32, u64)> {
        self.entries
            .iter()
            .map(|&(s, p)| (s, p.to_bits()))
            .collect()
    }
}

/// A belief as a solver keeps it for long (SARSOP's tree nodes and upper-bound points, shared):
/// one allocation of 64-bit words, the probabilities' bits followed by the states packed four to
/// a word (two when a state passes 65 535). 10 bytes an entry instead of [`SparseBelief`]'s 16,
/// and no second allocation; the same entries in the same order, so sums over it are the same to
/// the bit.
#[derive(Debug, Clone)]
pub struct PackedBelief(std::sync::Arc<[u64]>);

impl PackedBelief {
    /// The bit of the header word saying the states are 32-bit.
    const WIDE: u64 = 1 << 63;

    /// `b`, packed.
    pub fn new(b: &SparseBelief) -> Self {
        let n = b.entries.len();
        let wide = b.entries.iter().any(|e| e.0 > u32::from(u16::MAX));
        let per = if wide { 2 } else { 4 };
        let mut words = Vec::with_capacity(1 + n + n.div_ceil(per));
        words.push(n as u64 | if wide { Self::WIDE } else { 0 });
        words.extend(b.entries.iter().map(|e| e.1.to_bits()));
        for chunk in b.entries.chunks(per) {
            let bits = 64 / per;
            words.push(
                chunk
                    .iter()
                    .enumerate()
                    .fold(0u64, |w, (j, &(s, _))| w | u64::from(s) << (j * bits)),
            );
        }
        PackedBelief(words.into())
    }

    /// Entries in the support.
    #[inline]
    pub fn len(&self) -> usize {
        (self.0[0] & !Self::WIDE) as usize
    }

    /// True when the support is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `k`-th entry's probability.
    #[inline]
    pub fn prob(&self, k: usize) -> f64 {
        f64::from_bits(self.0[1 + k])
    }

    /// The `k`-th entry's state.
    #[inline]
    pub fn state(&self, k: usize) -> u32 {
        let (_, states, wide) = self.parts();
        Self::state_in(states, wide, k)
    }

    /// The `k`-th state in the packed `states` of [`PackedBelief::parts`].
    #[inline]
    pub(crate) fn state_in(states: &[u64], wide: bool, k: usize) -> u32 {
        if wide {
            (states[k / 2] >> (32 * (k % 2))) as u32
        } else {
            u32::from((states[k / 4] >> (16 * (k % 4))) as u16)
        }
    }

    /// The probabilities' bits, the packed states and whether they are 32-bit (for loops that
    /// read entries out of order).
    #[inline]
    pub(crate) fn parts(&self) -> (&[u64], &[u64], bool) {
        let n = self.len();
        (
            &self.0[1..1 + n],
            &self.0[1 + n..],
            self.0[0] & Self::WIDE != 0,
        )
    }

    /// The entries, `(state, probability)`, in order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, f64)> + '_ {
        (0..self.len()).map(|k| (self.state(k), self.prob(k)))
    }

    /// Unpacked.
    pub fn to_sparse(&self) -> SparseBelief {
        SparseBelief {
            entries: self.iter().collect(),
        }
    }

    /// `Σ b(s) v(s)`, summed as [`SparseBelief::dot`] sums.
    pub fn dot(&self, v: &[f64]) -> f64 {
        self.iter().map(|(s, p)| p * v[s as usize]).sum()
    }

    /// Whether it holds exactly `b` (the same support, the same bits).
    pub fn same_bits(&self, b: &SparseBelief) -> bool {
        self.len() == b.entries.len()
            && b.entries
                .iter()
                .enumerate()
                .all(|(k, &(s, p))| self.state(k) == s && self.0[1 + k] == p.to_bits())
    }

    /// Bytes held (the shared allocation's counts included).
    pub fn bytes(&self) -> usize {
        16 + self.0.len() * 8
    }
}

/// Beliefs kept elsewhere (a solver's points or nodes, by number), found by
/// [`SparseBelief::exact_hash`] and then compared by the caller: the index holds no copy of them.
#[derive(Debug, Clone, Default)]
pub struct BeliefIndex {
    first: rustc_hash::FxHashMap<u64, u32>,
    /// The rare second and later beliefs of a hash.
    more: rustc_hash::FxHashMap<u64, Vec<u32>>,
}

impl BeliefIndex {
    /// The number of a belief equal to `b`, `is(i)` telling whether number `i` is one.
    pub fn find(&self, b: &SparseBelief, is: impl Fn(u32) -> bool) -> Option<u32> {
        self.find_hashed(b.exact_hash(), is)
    }

    /// Records that number `i` is `b`.
    pub fn insert(&mut self, b: &SparseBelief, i: u32) {
        self.insert_hashed(b.exact_hash(), i)
    }

    /// [`BeliefIndex::find`] under another hash `h` (the same one [`BeliefIndex::insert_hashed`]
    /// was given), for beliefs told apart otherwise than by their bits.
    pub fn find_hashed(&self, h: u64, is: impl Fn(u32) -> bool) -> Option<u32> {
        let &i = self.first.get(&h)?;
        if is(i) {
            return Some(i);
        }
        self.more.get(&h)?.iter().copied().find(|&j| is(j))
    }

    /// Records number `i` under the hash `h`.
    pub fn insert_hashed(&mut self, h: u64, i: u32) {
        match self.first.entry(h) {
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(i);
            }
            std::collections::hash_map::Entry::Occupied(_) => {
                self.more.entry(h).or_default().push(i)
            }
        }
    }

    /// Bytes held (the tables' buckets, at a byte of control each).
    pub fn memory_bytes(&self) -> usize {
        self.first.capacity() * 17
            + self
                .more
                .values()
                .map(|v| 17 + 24 + v.capacity() * 4)
                .sum::<usize>()
    }
}

/// Scratch space for successor computations over a model with `n` states.
pub struct Workspace {
    pred: Vec<f64>,
    touched: Vec<u32>,
    obs_mass: Vec<f64>,
    obs_touched: Vec<u32>,
    post: Vec<Vec<(u32, f64)>>,
}

/// Observations less likely than this are left out of [`Successors`]: their posteriors cannot be
/// normalised in floating point (`1 / P(o)` overflows below about 5.6e-309), and what they could
/// add to a backup is below any bound's precision.
pub const NEGLIGIBLE_OBSERVATION: f64 = 1e-300;

/// Posterior entries below this share of their observation's mass are dropped (the rest
/// renormalised). Re-readings that thin a belief's tail by a factor each time (a null tilt read
/// again, a listen repeated) otherwise make every belief of the chain a new one with ever
/// smaller tail entries, and the sawtooth upper bound, whose ratio `min b(s)/b_i(s)` runs over
/// those entries, can then use none of its points for the next belief: SARSOP descends the chain
/// without closing any gap on it. Dropped, the chain's beliefs repeat once the tail is gone and
/// its backups converge. What a belief loses is at most `|support| · 1e-12` in L1, so a value
/// moves by at most that times the model's value range: far below any bound's precision.
pub const NEGLIGIBLE_BELIEF: f64 = 1e-12;

/// The successors of `(b, a)`: for each observation with a probability of at least
/// [`NEGLIGIBLE_OBSERVATION`], its probability and the posterior belief.
pub struct Successors {
    /// `(o, P(o | b, a), b')`.
    pub items: Vec<(usize, f64, SparseBelief)>,
}

impl Successors {
    /// The item whose observation a uniform draw `u` in `[0, 1)` picks, by probability (the last
    /// one when rounding leaves `u` past the end). The list must not be empty.
    pub fn sample(&self, mut u: f64) -> usize {
        for (k, (_, p, _)) in self.items.iter().enumerate() {
            if u < *p {
                return k;
            }
            u -= p;
        }
        self.items.len() - 1
    }
}

impl Workspace {
    /// Scratch for a model.
    pub fn new(m: &TabularPomdp) -> Self {
        Workspace {
            pred: vec![0.0; m.n_states()],
            touched: Vec::new(),
            obs_mass: vec![0.0; m.n_observations()],
            obs_touched: Vec::new(),
            post: vec![Vec::new(); m.n_observations()],
        }
    }

    /// `pred = b T_a` into the scratch vector; returns the touched states (sorted).
    fn predict(&mut self, m: &TabularPomdp, b: &SparseBelief, a: usize) {
        let t = m.transition(a);
        for &(s, p) in &b.entries {
            let (cols, vals) = t.row(s as usize);
            for (&s2, &q) in cols.iter().zip(vals) {
                if self.pred[s2 as usize] == 0.0 {
                    self.touched.push(s2);
                }
                self.pred[s2 as usize] += p * q;
            }
        }
        self.touched.sort_unstable();
    }

    /// [`Workspace::successors`] of `(b, a)` for every action, in action order: what a backup
    /// at `b` reads.
    pub fn all_successors(&mut self, m: &TabularPomdp, b: &SparseBelief) -> Vec<Successors> {
        (0..m.n_actions())
            .map(|a| self.successors(m, b, a))
            .collect()
    }

    /// The observation distribution and posteriors of `(b, a)`.
    pub fn successors(&mut self, m: &TabularPomdp, b: &SparseBelief, a: usize) -> Successors {
        self.predict(m, b, a);
        let om = m.observation(a);
        for &s2 in &self.touched {
            let p = self.pred[s2 as usize];
            if p <= 0.0 {
                continue;
            }
            let (cols, vals) = om.row(s2 as usize);
            for (&o, &q) in cols.iter().zip(vals) {
                let w = p * q;
                if w <= 0.0 {
                    continue;
                }
                if self.obs_mass[o as usize] == 0.0 {
                    self.obs_touched.push(o);
                }
                self.obs_mass[o as usize] += w;
                self.post[o as usize].push((s2, w));
            }
        }
        self.obs_touched.sort_unstable();
        let mut items = Vec::with_capacity(self.obs_touched.len());
        for &o in &self.obs_touched {
            let mass = self.obs_mass[o as usize];
            if mass < NEGLIGIBLE_OBSERVATION {
                // 1/mass may overflow to infinity and the posterior to inf/NaN, which poisoned
                // every bound it touched (SARSOP descended such beliefs to its depth limit)
                self.post[o as usize].clear();
                self.obs_mass[o as usize] = 0.0;
                continue;
            }
            // entries below NEGLIGIBLE_BELIEF of the posterior are dropped and the rest
            // renormalised (see the constant)
            let floor = mass * NEGLIGIBLE_BELIEF;
            let post = &mut self.post[o as usize];
            post.retain(|&(_, w)| w >= floor);
            let inv = 1.0 / post.iter().map(|&(_, w)| w).sum::<f64>();
            let entries: Vec<(u32, f64)> = post.drain(..).map(|(s, w)| (s, w * inv)).collect();
            items.push((o as usize, mass, SparseBelief { entries }));
            self.obs_mass[o as usize] = 0.0;
        }
        self.obs_touched.clear();
        for &s2 in &self.touched {
            self.pred[s2 as usize] = 0.0;
        }
        self.touched.clear();
        Successors { items }
    }

    /// `R(b, a) = Σ b(s) R(s, a)`.
    pub fn reward(m: &TabularPomdp, b: &SparseBelief, a: usize) -> f64 {
        b.dot(m.reward_vector(a))
    }
}

/// A random belief over `n` states for the solvers' tests: each state gets a uniform weight with
/// probability `density` (else none), one random state `boost` more, then normalised.
#[cfg(test)]
pub(crate) fn random_belief(
    rng: &mut impl rand::Rng,
    n: usize,
    density: f64,
    boost: f64,
) -> SparseBelief {
    let mut v: Vec<f64> = (0..n)
        .map(|_| {
            if rng.random_bool(density) {
                rng.random::<f64>()
            } else {
                0.0
            }
        })
        .collect();
    v[rng.random_range(0..n)] += boost;
    let sum: f64 = v.iter().sum();
    v.iter_mut().for_each(|x| *x /= sum);
    SparseBelief::from_dense(&v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::gen::Builtin;

    #[test]
    fn a_packed_belief_holds_the_same_entries_narrow_and_wide() {
        let mut rng = barkeep_pomdp::rng::rng_for(11, 0);
        for n in [1usize, 3, 4, 5, 9, 70_000] {
            let b = random_belief(&mut rng, n, (4.0 / n as f64).clamp(0.002, 1.0), 0.5);
            let packed = PackedBelief::new(&b);
            assert_eq!(packed.to_sparse(), b);
            assert!(packed.same_bits(&b));
            let v: Vec<f64> = (0..n).map(|s| (s as f64).sin()).collect();
            assert_eq!(packed.dot(&v).to_bits(), b.dot(&v).to_bits());
            let mut other = b.clone();
            other.entries[0].1 = f64::from_bits(other.entries[0].1.to_bits() ^ 1);
            assert!(!packed.same_bits(&other));
        }
        // a state past 16 bits makes the states 32-bit: 1 + 2 probabilities + 1 word of states
        let wide = SparseBelief {
            entries: vec![(3, 0.5), (70_000, 0.5)],
        };
        let packed = PackedBelief::new(&wide);
        assert_eq!(packed.bytes(), 16 + 4 * 8);
        assert_eq!(packed.state(1), 70_000);
        assert_eq!(
            PackedBelief::new(&SparseBelief { entries: vec![] }).len(),
            0
        );
    }

    #[test]
    fn tiger_successors() {
        let m = Builtin::Tiger.build().unwrap();
        let mut ws = Workspace::new(&m);
        let b = SparseBelief::from_dense(&[0.5, 0.5]);
        let s = ws.successors(&m, &b, 0);
        assert_eq!(s.items.len(), 2);
        assert!((s.items[0].1 - 0.5).abs() < 1e-12);
        assert!((s.items[0].2.entries[0].1 - 0.85).abs() < 1e-12);
        // the workspace is clean for the next call
        let s2 = ws.successors(&m, &b, 0);
        assert_eq!(s2.items.len(), 2);
        assert!((s2.items[1].1 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn an_observation_too_unlikely_to_normalise_is_left_out() {
        // o1 is seen only in s1, which the belief holds with a subnormal probability: 1/P(o1)
        // overflows, and the posterior was inf/NaN before this was handled
        let text = "discount: 0.95\nvalues: reward\nstates: 2\nactions: 1\nobservations: 2\n\
                    T: 0 identity\nO: 0 : 0 : 0 1.0\nO: 0 : 1 : 1 1.0\nR: 0 : * : * : * 1.0\n";
        let m = barkeep_pomdp::format::read_pomdp(text.as_bytes(), "tiny.pomdp").unwrap();
        let mut ws = Workspace::new(&m);
        let b = SparseBelief {
            entries: vec![(0, 1.0), (1, 1e-310)],
        };
        let s = ws.successors(&m, &b, 0);
        for (_, p, post) in &s.items {
            assert!(p.is_finite() && *p > 0.0);
            let total: f64 = post.entries.iter().map(|e| e.1).sum();
            assert!(
                post.entries.iter().all(|e| e.1.is_finite()),
                "{:?}",
                post.entries
            );
            assert!((total - 1.0).abs() < 1e-12, "{total}");
        }
        assert_eq!(s.items.len(), 1);
        // a small but normal probability is kept
        let b = SparseBelief {
            entries: vec![(0, 1.0 - 1e-200), (1, 1e-200)],
        };
        assert_eq!(ws.successors(&m, &b, 0).items.len(), 2);
    }

    #[test]
    fn a_negligible_tail_is_dropped_from_the_posterior() {
        // one observation, seen in every state alike: the posterior is the belief itself, less
        // the entries under 1e-12 of it, renormalised; a chain of such updates then repeats
        let text = "discount: 0.95\nvalues: reward\nstates: 3\nactions: 1\nobservations: 1\n\
                    T: 0 identity\nO: 0 : * : * 1.0\nR: 0 : * : * : * 1.0\n";
        let m = barkeep_pomdp::format::read_pomdp(text.as_bytes(), "tiny.pomdp").unwrap();
        let mut ws = Workspace::new(&m);
        let b = SparseBelief {
            entries: vec![(0, 0.6), (1, 0.4 - 1e-13), (2, 1e-13)],
        };
        let s = ws.successors(&m, &b, 0);
        assert_eq!(s.items.len(), 1);
        let post = &s.items[0].2;
        assert_eq!(post.entries.len(), 2, "{:?}", post.entries);
        assert!((post.entries.iter().map(|e| e.1).sum::<f64>() - 1.0).abs() < 1e-15);
        assert!((post.entries[0].1 - 0.6).abs() < 1e-12);
        let again = &ws.successors(&m, post, 0).items[0].2;
        assert_eq!(again.exact_key(), post.exact_key());
        // an entry just above the floor stays
        let b = SparseBelief {
            entries: vec![(0, 0.6), (1, 0.4 - 1e-11), (2, 1e-11)],
        };
        assert_eq!(ws.successors(&m, &b, 0).items[0].2.entries.len(), 3);
    }

    #[test]
    fn l1_distance() {
        let a = SparseBelief {
            entries: vec![(0, 0.5), (2, 0.5)],
        };
        let b = SparseBelief {
            entries: vec![(1, 0.5), (2, 0.5)],
        };
        assert!((a.l1(&b) - 1.0).abs() < 1e-12);
        assert_eq!(a.l1(&a), 0.0);
    }
}
