//! The lower bound: a set of alpha vectors, initialised from the blind policy, improved by
//! point-based backups, pruned pointwise and at sampled beliefs.
//!
//! Every vector is the value of a plan: its action, then, for each observation, the plan of one
//! other vector of the set (its *links*). The set is kept closed under those links: a vector that
//! pruning would drop stays while a kept vector's plan continues with it, and a vector removed
//! because another dominates it pointwise hands its place in every plan to that one. So the
//! policy that takes, at each belief, the action of the best vector there is worth at least the
//! bound: `V_L(b) ≤ R(b, a) + γ Σ_o P(o | b, a) V_L(b_ao)` at every belief, and the bound is a
//! floor under the policy's own value, not only under the optimum. (Pruning by beliefs alone broke
//! this: a 5-s RockSample 5,7 policy with a bound of 24.66 simulated to 21.5.)

use barkeep_pomdp::bounds::{blind_lower_bound, BoundOptions, Cancel};
use barkeep_pomdp::policy::{AlphaVector, AlphaVectorPolicy};
use barkeep_pomdp::TabularPomdp;

use rustc_hash::FxHashMap as HashMap;

use crate::belief::{SparseBelief, Successors, Workspace};
use crate::classes::StateClasses;
use crate::error::Result;
use std::sync::Arc;

/// One alpha vector of the lower bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Alpha {
    /// Its action.
    pub action: usize,
    /// Its values, one per state.
    pub values: Vec<f64>,
    /// Its identity in the bound that made it (`None` until it joins one).
    pub id: Option<u64>,
    /// The vectors (by id) whose plans this vector's plan continues with, distinct and sorted;
    /// empty for a vector that continues with itself (the blind vectors) or comes from outside.
    pub links: Vec<u64>,
    /// The class of states it is kept over, when the bound has [`StateClasses`] and it was made
    /// at a belief inside one (its values elsewhere are [`FLOOR`]); `None` for a whole vector.
    pub class: Option<u32>,
}

impl Alpha {
    /// A vector that is no backup of the bound's vectors (it links to none).
    pub fn new(action: usize, values: Vec<f64>) -> Self {
        Alpha {
            action,
            values,
            id: None,
            links: Vec::new(),
            class: None,
        }
    }
}

/// Vectors per block of [`Blocks`].
const LANES: usize = 8;

/// What a vector kept over one class of states ([`StateClasses`]) is worth at the other states:
/// nothing that could count (a valid lower bound of anything, read only at beliefs outside its
/// class, where it never wins). Finite, so that sums and products with it stay numbers.
pub const FLOOR: f64 = -1e300;

/// The columns of one group of vectors: one class's states, or all of them.
#[derive(Debug, Clone)]
struct Group {
    /// Rows per block: the class's size, or the number of states.
    width: usize,
    blocks: Vec<Box<[[f64; LANES]]>>,
    /// The vector (its index in [`Blocks`]) of each column, increasing.
    at: Vec<u32>,
}

impl Group {
    fn new(width: usize) -> Self {
        Group {
            width,
            blocks: Vec::new(),
            at: Vec::new(),
        }
    }

    #[inline]
    fn get(&self, col: usize, row: usize) -> f64 {
        self.blocks[col / LANES][row][col % LANES]
    }

    /// The best column from `first` on at the rows and weights `entries`, with its vector's
    /// index (the first of equals; `None` when there is none).
    ///
    /// On an x86-64 CPU with AVX2 the same code runs compiled for AVX2: the eight sums of a
    /// block are then two 4-wide operations instead of four 2-wide ones. Without FMA each lane
    /// still multiplies and then adds, in the same order, so the values are the same to the bit
    /// on every CPU.
    #[inline]
    fn best_from(&self, entries: &[(u32, f64)], first: usize) -> Option<(usize, f64)> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above
            return unsafe { self.best_from_avx2(entries, first) };
        }
        self.best_from_portable(entries, first)
    }

    /// [`Group::best_from`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn best_from_avx2(&self, entries: &[(u32, f64)], first: usize) -> Option<(usize, f64)> {
        self.best_from_portable(entries, first)
    }

    /// [`Group::best_from`] for any CPU.
    #[inline(always)]
    fn best_from_portable(&self, entries: &[(u32, f64)], first: usize) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        let len = self.at.len();
        for (bi, block) in self.blocks.iter().enumerate().skip(first / LANES) {
            let mut acc = [0.0f64; LANES];
            for &(r, p) in entries {
                let row = &block[r as usize];
                for l in 0..LANES {
                    acc[l] += p * row[l];
                }
            }
            let skip = first.saturating_sub(bi * LANES);
            let lanes = LANES.min(len - bi * LANES);
            for (l, &v) in acc.iter().enumerate().take(lanes).skip(skip) {
                if best.is_none_or(|(_, b)| v > b) {
                    best = Some((self.at[bi * LANES + l] as usize, v));
                }
            }
        }
        best
    }

    /// Per column, whether `holds(α(row), x)` at every `(row, x)` of `rows`.
    #[inline]
    fn everywhere(&self, rows: &[(usize, f64)], holds: impl Fn(f64, f64) -> bool) -> Vec<bool> {
        let len = self.at.len();
        let mut out = Vec::with_capacity(len);
        for (bi, block) in self.blocks.iter().enumerate() {
            let lanes = LANES.min(len - bi * LANES);
            // lanes past the end start false, so that the early exit below can fire
            let mut all = [false; LANES];
            all[..lanes].fill(true);
            for &(r, x) in rows {
                let row = &block[r];
                for l in 0..LANES {
                    all[l] &= holds(row[l], x);
                }
                if all == [false; LANES] {
                    break;
                }
            }
            out.extend_from_slice(&all[..lanes]);
        }
        out
    }
}

/// Alpha vectors in blocks of [`LANES`], state-major inside a block: the eight vectors' values at
/// one state share a cache line, so a dot product with a sparse belief reads one line per support
/// entry for eight vectors instead of one line per vector, and the eight sums vectorise.
///
/// With [`StateClasses`], a vector made at a belief inside one class keeps only that class's
/// values (its group); the others hold [`FLOOR`]. A belief inside a class is read against its
/// class's group and the whole vectors, a belief across classes against the whole vectors only:
/// the result is the best of all vectors there, as without classes, for a fraction of the reads.
#[derive(Debug, Clone)]
struct Blocks {
    actions: Vec<usize>,
    ids: Vec<u64>,
    links: Vec<Box<[u64]>>,
    /// Per vector, its group and its column there.
    group: Vec<u32>,
    col: Vec<u32>,
    /// One group per class, then the whole vectors (the only group without classes).
    groups: Vec<Group>,
    classes: Option<Arc<StateClasses>>,
    n_states: usize,
    /// The ids are increasing (every push so far brought a larger id than the last).
    sorted: bool,
}

impl Blocks {
    fn new(n_states: usize, classes: Option<Arc<StateClasses>>) -> Self {
        let mut groups: Vec<Group> = classes
            .iter()
            .flat_map(|c| (0..c.len() as u32).map(|k| Group::new(c.members(k).len())))
            .collect();
        groups.push(Group::new(n_states));
        Blocks {
            actions: Vec::new(),
            ids: Vec::new(),
            links: Vec::new(),
            group: Vec::new(),
            col: Vec::new(),
            groups,
            classes,
            n_states,
            sorted: true,
        }
    }

    fn len(&self) -> usize {
        self.actions.len()
    }

    /// The group of the whole vectors.
    fn whole(&self) -> usize {
        self.groups.len() - 1
    }

    /// The group of a vector of class `class` (`None`: whole).
    fn group_of(&self, class: Option<u32>) -> usize {
        match (class, &self.classes) {
            (Some(c), Some(_)) => c as usize,
            _ => self.whole(),
        }
    }

    /// The class of vector `i` (`None` for a whole one).
    fn class(&self, i: usize) -> Option<u32> {
        let g = self.group[i] as usize;
        (g != self.whole()).then_some(g as u32)
    }

    /// The row of state `s` in group `g`, if the group holds it.
    #[inline]
    fn row(&self, g: usize, s: usize) -> Option<usize> {
        match &self.classes {
            Some(c) if g != self.whole() => (c.of(s) as usize == g).then(|| c.local(s) as usize),
            _ => Some(s),
        }
    }

    #[inline]
    fn get(&self, i: usize, s: usize) -> f64 {
        let g = self.group[i] as usize;
        match self.row(g, s) {
            Some(r) => self.groups[g].get(self.col[i] as usize, r),
            None => FLOOR,
        }
    }

    fn values(&self, i: usize) -> Vec<f64> {
        (0..self.n_states).map(|s| self.get(i, s)).collect()
    }

    /// The states of group `g` with their rows.
    fn rows_of(&self, g: usize) -> Vec<(usize, usize)> {
        match &self.classes {
            Some(c) if g != self.whole() => c
                .members(g as u32)
                .iter()
                .enumerate()
                .map(|(r, &s)| (r, s as usize))
                .collect(),
            _ => (0..self.n_states).map(|s| (s, s)).collect(),
        }
    }

    /// Appends a vector of class `class` (`None`: whole) with the values `values` over all
    /// states (only its group's are kept).
    fn push(
        &mut self,
        action: usize,
        values: &[f64],
        id: u64,
        links: Box<[u64]>,
        class: Option<u32>,
    ) {
        let i = self.len();
        if self.ids.last().is_some_and(|&last| last >= id) {
            self.sorted = false;
        }
        let g = self.group_of(class);
        let rows = self.rows_of(g);
        let group = &mut self.groups[g];
        let c = group.at.len();
        if c % LANES == 0 {
            group
                .blocks
                .push(vec![[0.0; LANES]; group.width].into_boxed_slice());
        }
        let block = &mut group.blocks[c / LANES];
        for (r, s) in rows {
            block[r][c % LANES] = values[s];
        }
        group.at.push(i as u32);
        self.actions.push(action);
        self.ids.push(id);
        self.links.push(links);
        self.group.push(g as u32);
        self.col.push(c as u32);
    }

    /// The largest id (while they are sorted, the last one's).
    fn newest(&self) -> u64 {
        self.ids.last().copied().unwrap_or(0)
    }

    /// Bytes of the vectors' values (whole blocks).
    fn value_bytes(&self) -> usize {
        self.groups
            .iter()
            .map(|g| g.blocks.len() * LANES * g.width * 8)
            .sum()
    }

    /// Index of each id.
    fn index(&self) -> HashMap<u64, usize> {
        self.ids
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i))
            .collect()
    }

    /// Keeps the vectors for which `keep(i)` holds, in their order.
    fn retain(&mut self, mut keep: impl FnMut(usize) -> bool) {
        let mut new_index = vec![u32::MAX; self.len()];
        let mut j = 0u32;
        for (i, slot) in new_index.iter_mut().enumerate() {
            if keep(i) {
                *slot = j;
                j += 1;
            }
        }
        let mut col = vec![0u32; j as usize];
        for group in &mut self.groups {
            let mut k = 0;
            let mut at = Vec::with_capacity(group.at.len());
            for c in 0..group.at.len() {
                let new = new_index[group.at[c] as usize];
                if new == u32::MAX {
                    continue;
                }
                if c != k {
                    for r in 0..group.width {
                        let v = group.blocks[c / LANES][r][c % LANES];
                        group.blocks[k / LANES][r][k % LANES] = v;
                    }
                }
                at.push(new);
                col[new as usize] = k as u32;
                k += 1;
            }
            group.at = at;
            // lanes past the end are never read, and a push writes its whole column
            group.blocks.truncate(k.div_ceil(LANES));
        }
        let mut w = 0;
        for (i, &new) in new_index.iter().enumerate() {
            if new == u32::MAX {
                continue;
            }
            self.actions[w] = self.actions[i];
            self.ids[w] = self.ids[i];
            self.links.swap(i, w);
            self.group[w] = self.group[i];
            w += 1;
        }
        self.actions.truncate(w);
        self.ids.truncate(w);
        self.links.truncate(w);
        self.group.truncate(w);
        self.col = col;
    }

    /// Per vector, whether it is at least `v` (of class `class`) at every state.
    fn dominating(&self, v: &[f64], class: Option<u32>) -> Vec<bool> {
        self.everywhere(|s| v[s], class, true)
    }

    /// Per vector, whether `v` (of class `class`) is at least it at every state.
    fn dominated_by(&self, v: &[f64], class: Option<u32>) -> Vec<bool> {
        self.everywhere(|s| v[s], class, false)
    }

    /// [`Blocks::dominated_by`] vector `i` of the set, reading only the states compared (a
    /// class's vector is not read at the other classes' states).
    fn dominated_by_vector(&self, i: usize) -> Vec<bool> {
        self.everywhere(|s| self.get(i, s), self.class(i), false)
    }

    /// Per vector `α`, whether `α ≥ v` (`at_least`) or `α ≤ v` everywhere, a vector of a class
    /// being −∞ outside it: a class's vectors and `v` of the same class compare on the class; a
    /// whole vector dominates `v` of a class if it does on the class, and a whole `v` dominates a
    /// class's vector if it does on the class; nothing else holds.
    fn everywhere(
        &self,
        v: impl Fn(usize) -> f64,
        class: Option<u32>,
        at_least: bool,
    ) -> Vec<bool> {
        let mut out = vec![false; self.len()];
        let whole = self.whole();
        let vg = self.group_of(class);
        for (g, group) in self.groups.iter().enumerate() {
            let states = if g == vg {
                g
            } else if at_least && g == whole {
                vg
            } else if !at_least && vg == whole {
                g
            } else {
                continue;
            };
            if group.at.is_empty() {
                continue;
            }
            // the rows of this group at the states compared, with v's values there
            let rows: Vec<(usize, f64)> = self
                .rows_of(states)
                .into_iter()
                .filter_map(|(_, s)| self.row(g, s).map(|r| (r, v(s))))
                .collect();
            let holds = group.everywhere(&rows, |a, x| if at_least { a >= x } else { x >= a });
            for (c, h) in holds.into_iter().enumerate() {
                out[group.at[c] as usize] = h;
            }
        }
        out
    }

    /// The best vector among `start..` and its value at `b` (the first of equals;
    /// `(start, −∞)` when there is none).
    #[inline]
    fn best_from(&self, b: &SparseBelief, start: usize) -> (usize, f64) {
        let whole = self.whole();
        let mut best = (start, f64::NEG_INFINITY);
        let mut scan = |g: usize, entries: &[(u32, f64)]| {
            let group = &self.groups[g];
            let first = group.at.partition_point(|&i| (i as usize) < start);
            if let Some((i, v)) = group.best_from(entries, first) {
                if v > best.1 || (v == best.1 && i < best.0) {
                    best = (i, v);
                }
            }
        };
        if let Some(c) = self.classes.as_ref().and_then(|c| c.class_of(b)) {
            let classes = self.classes.as_ref().map(Arc::as_ref);
            let local: Vec<(u32, f64)> = b
                .entries
                .iter()
                .map(|&(s, p)| (classes.map_or(s, |k| k.local(s as usize)), p))
                .collect();
            scan(c as usize, &local);
        }
        scan(whole, &b.entries);
        best
    }

    /// The best whole vector at `b` (`None` when there is none).
    fn best_whole(&self, b: &SparseBelief) -> Option<(usize, f64)> {
        self.groups[self.whole()].best_from(&b.entries, 0)
    }
}

/// `ids` once each, sorted: a vector's links.
fn distinct(ids: impl Iterator<Item = u64>) -> Box<[u64]> {
    let mut v: Vec<u64> = ids.collect();
    v.sort_unstable();
    v.dedup();
    v.into_boxed_slice()
}

/// The vector that stands for `id` after the removals in `forward`.
fn resolve(forward: &HashMap<u64, u64>, mut id: u64) -> u64 {
    while let Some(&to) = forward.get(&id) {
        id = to;
    }
    id
}

/// The lower bound `V_L(b) = max_α α · b`.
#[derive(Debug, Clone)]
pub struct LowerBound {
    n_states: usize,
    n_actions: usize,
    alphas: Blocks,
    /// Vectors added by [`LowerBound::add_keeping_indices`] whose dominated vectors are still to
    /// be removed by [`LowerBound::compact`].
    fresh: Vec<usize>,
    work: std::cell::Cell<u64>,
    /// The next vector's id.
    next_id: u64,
    /// Ids below this are the blind vectors.
    blind: u64,
    /// Vectors removed because another dominates them pointwise: removed id → that one's id
    /// (links to a removed vector are read through this until they are rewritten).
    forward: HashMap<u64, u64>,
    /// Vectors pruned from the set that a plan of the set still continues with. The solver never
    /// reads them; the policy holds them, so that following it is worth the bound.
    archive: Blocks,
}

/// What the bound said at one belief: its best vector (by id) and value there, and the newest
/// vector the bound held then. Vectors keep their order and new ones are appended with larger
/// ids, so while the recorded vector is still in the set the best now is the better of it and
/// the best of those added since: a record is brought up to date reading only the new vectors,
/// whatever was removed in between (only the recorded vector's own removal forces a full scan).
///
/// Ids are held in 32 bits (16 bytes a record, a solver keeps one per belief of its tree and
/// per posterior of a revisited one); a record whose ids do not fit names no vector, and
/// its refresh reads every vector, as a first record would.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    id: u32,
    newest: u32,
    value: f64,
}

impl Record {
    /// The id of a record that names no vector (its ids did not fit in 32 bits).
    const UNKNOWN: u32 = u32::MAX;

    /// The value recorded.
    pub fn value(&self) -> f64 {
        self.value
    }
}

/// Records at a belief and at its posteriors: a backup after a trial's descent only reads the
/// vectors added since the descent.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The record at the belief.
    pub at: Record,
    /// The records at the posteriors, action after action (in one allocation: a solver keeps
    /// one snapshot per belief of its tree).
    records: Box<[Record]>,
    /// Per action, where its records start and how many (`u32::MAX` for an action left out).
    spans: Box<[(u32, u32)]>,
}

impl Snapshot {
    /// From the record at the belief and, per action, the records at its posteriors (`None`
    /// for an action left out).
    pub fn new(at: Record, posts: impl IntoIterator<Item = Option<Vec<Record>>>) -> Self {
        let mut records = Vec::new();
        let spans = posts
            .into_iter()
            .map(|p| match p {
                Some(p) => {
                    let span = (records.len() as u32, p.len() as u32);
                    records.extend(p);
                    span
                }
                None => (0, u32::MAX),
            })
            .collect();
        Snapshot {
            at,
            records: records.into_boxed_slice(),
            spans,
        }
    }

    /// The records at the posteriors of action `a`, one per successor item (`None` when the
    /// snapshot left it out).
    pub fn posts(&self, a: usize) -> Option<&[Record]> {
        match self.spans.get(a) {
            Some(&(start, len)) if len != u32::MAX => {
                Some(&self.records[start as usize..(start + len) as usize])
            }
            _ => None,
        }
    }

    /// A snapshot of the record at the belief alone, the posteriors' left out (a later refresh
    /// records them afresh: the same records, for more work).
    pub fn at_only(at: Record) -> Self {
        Snapshot {
            at,
            records: Box::new([]),
            spans: Box::new([]),
        }
    }

    /// This snapshot with `at` as the record at the belief (one brought up to date since).
    pub fn with_at(mut self, at: Record) -> Self {
        self.at = at;
        self
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + std::mem::size_of_val(&*self.records)
            + std::mem::size_of_val(&*self.spans)
    }
}

/// The result of backing up the lower bound at a belief.
pub struct LowerBackup {
    /// The new vector (for the best action at the belief).
    pub alpha: Alpha,
    /// Its value at the belief.
    pub value: f64,
    /// `Q_L(b, a)` for every action.
    pub q: Vec<f64>,
    /// The bound's value at the belief before the backup (the new vector is worth keeping when
    /// `value` exceeds it).
    pub before: f64,
}

impl LowerBound {
    /// The blind-policy vectors (one per action), iterated to a loose tolerance: every iterate is a
    /// lower bound.
    pub fn from_blind(m: &TabularPomdp) -> Result<Self> {
        Self::from_blind_until(m, Cancel::NEVER)
    }

    /// [`LowerBound::from_blind`], stopping the iteration early (with looser vectors, still a
    /// bound) when `cancel` says so.
    pub fn from_blind_until(m: &TabularPomdp, cancel: Cancel) -> Result<Self> {
        Self::from_blind_with(m, cancel, None)
    }

    /// [`LowerBound::from_blind_until`] over the classes `classes`: vectors made at beliefs
    /// inside a class keep only that class's values (the blind ones stay whole, and are never
    /// pruned, so that every belief has a vector).
    pub fn from_blind_with(
        m: &TabularPomdp,
        cancel: Cancel,
        classes: Option<Arc<StateClasses>>,
    ) -> Result<Self> {
        let blind = blind_lower_bound(
            m,
            &BoundOptions {
                tolerance: 1e-6,
                max_iterations: 10_000,
                cancel,
            },
        )?;
        // each blind vector's plan repeats its action for ever: it links to itself (no link)
        let mut alphas = Blocks::new(m.n_states(), classes.clone());
        for (id, v) in blind.policy.vectors().iter().enumerate() {
            alphas.push(v.action, &v.values, id as u64, Box::new([]), None);
        }
        Ok(LowerBound {
            n_states: m.n_states(),
            n_actions: m.n_actions(),
            next_id: alphas.len() as u64,
            blind: alphas.len() as u64,
            alphas,
            fresh: Vec::new(),
            work: std::cell::Cell::new(0),
            forward: HashMap::default(),
            archive: Blocks::new(m.n_states(), classes),
        })
    }

    /// Appends `alpha`, giving it an id if it has none.
    fn push(&mut self, alpha: &Alpha) {
        let id = alpha.id.unwrap_or_else(|| {
            self.next_id += 1;
            self.next_id - 1
        });
        self.alphas.push(
            alpha.action,
            &alpha.values,
            id,
            alpha.links.clone().into_boxed_slice(),
            alpha.class,
        );
    }

    /// The vector that stands for `id` (itself, or the one that dominated it).
    fn resolve(&self, id: u64) -> u64 {
        resolve(&self.forward, id)
    }

    /// Removes the vectors for which `gone(i)`, each dominated pointwise by vector `by(i)`, which
    /// takes its place in every plan.
    fn remove_dominated(&mut self, gone: &[bool], by: &[usize]) {
        for (i, &g) in gone.iter().enumerate() {
            if g {
                self.forward
                    .insert(self.alphas.ids[i], self.alphas.ids[by[i]]);
            }
        }
        self.retain(|i| !gone[i]);
    }

    /// Moves the vectors for which `out(i)` from the set to the archive, then keeps in the archive
    /// only the vectors that a plan of the set continues with, directly or through archived ones
    /// (through removed vectors to those that dominated them), and rewrites the links to ids that
    /// are there.
    fn collect(&mut self, out: &[bool]) {
        for (i, &o) in out.iter().enumerate() {
            if o {
                self.archive.push(
                    self.alphas.actions[i],
                    &self.alphas.values(i),
                    self.alphas.ids[i],
                    self.alphas.links[i].clone(),
                    self.alphas.class(i),
                );
            }
        }
        self.retain(|i| !out[i]);
        let hot = self.alphas.index();
        let mut cold: HashMap<u64, usize> = HashMap::default();
        for (j, &id) in self.archive.ids.iter().enumerate() {
            // a vector that came back to the set (Perseus, PBVI) keeps only its copy there
            if !hot.contains_key(&id) {
                cold.insert(id, j);
            }
        }
        let mut live = vec![false; self.archive.len()];
        let mut todo: Vec<(bool, usize)> = (0..self.len()).map(|i| (true, i)).collect();
        while let Some((in_set, i)) = todo.pop() {
            let links = if in_set {
                &self.alphas.links[i]
            } else {
                &self.archive.links[i]
            };
            for &id in links.iter() {
                let id = self.resolve(id);
                if let Some(&j) = cold.get(&id) {
                    if !live[j] {
                        live[j] = true;
                        todo.push((false, j));
                    }
                }
            }
        }
        self.archive.retain(|j| live[j]);
        if !self.forward.is_empty() {
            let rewrite = |blocks: &mut Blocks, forward: &HashMap<u64, u64>| {
                for l in blocks.links.iter_mut() {
                    *l = distinct(l.iter().map(|&id| resolve(forward, id)));
                }
            };
            rewrite(&mut self.alphas, &self.forward);
            rewrite(&mut self.archive, &self.forward);
            self.forward.clear();
        }
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.alphas.len()
    }

    /// True when there are no vectors (never, for a bound built by this crate).
    pub fn is_empty(&self) -> bool {
        self.alphas.len() == 0
    }

    /// A copy of vector `i`.
    pub fn alpha(&self, i: usize) -> Alpha {
        Alpha {
            action: self.alphas.actions[i],
            values: self.alphas.values(i),
            id: Some(self.alphas.ids[i]),
            links: self.alphas.links[i].to_vec(),
            class: self.alphas.class(i),
        }
    }

    /// The action of vector `i`.
    pub fn action(&self, i: usize) -> usize {
        self.alphas.actions[i]
    }

    /// Copies of all vectors.
    pub fn alphas(&self) -> Vec<Alpha> {
        (0..self.len()).map(|i| self.alpha(i)).collect()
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
        self.alphas.best_from(b, 0)
    }

    /// `V_L(b)`.
    pub fn value(&self, b: &SparseBelief) -> f64 {
        self.best(b).1
    }

    /// The point-based backup at `b`: for each action, the best vector at each posterior, then the
    /// vector of the best action, built over every state. Observations `b` cannot produce take the
    /// best vector at `b` itself. `succ[a]` are the successors of `(b, a)`.
    pub fn backup(&self, m: &TabularPomdp, b: &SparseBelief, succ: &[Successors]) -> LowerBackup {
        self.backup_with(
            m,
            b,
            succ,
            |_| true,
            |_, _, post| self.best(post),
            || self.best(b),
        )
    }

    /// A record of what the bound says now at `b`.
    pub fn record(&self, b: &SparseBelief) -> Record {
        self.record_of(self.best(b))
    }

    /// The record of vector `i` worth `value` at a belief, now.
    fn record_of(&self, (i, value): (usize, f64)) -> Record {
        match (
            u32::try_from(self.alphas.ids[i]),
            u32::try_from(self.alphas.newest()),
        ) {
            (Ok(id), Ok(newest)) if id != Record::UNKNOWN => Record { id, newest, value },
            _ => Record {
                id: Record::UNKNOWN,
                newest: 0,
                value,
            },
        }
    }

    /// The best vector (its index now) and value at `b`, and the record brought up to date,
    /// from a record taken at `b` (exactly what [`LowerBound::best`] gives, ties included).
    pub fn refresh(&self, b: &SparseBelief, r: &Record) -> ((usize, f64), Record) {
        let found = if self.alphas.sorted && r.id != Record::UNKNOWN {
            self.alphas.ids.binary_search(&u64::from(r.id)).ok()
        } else {
            None
        };
        let Some(i) = found else {
            let best = self.best(b);
            return (best, self.record_of(best));
        };
        let start = self
            .alphas
            .ids
            .partition_point(|&id| id <= u64::from(r.newest));
        self.work
            .set(self.work.get() + ((self.len() - start) * b.entries.len()) as u64);
        let new = self.alphas.best_from(b, start);
        let best = if new.1 > r.value { new } else { (i, r.value) };
        (best, self.record_of(best))
    }

    /// Records at `b` and at the posteriors of the actions `keep` lets through (the others get
    /// none).
    pub fn snapshot_of(
        &self,
        b: &SparseBelief,
        succ: &[Successors],
        keep: impl Fn(usize) -> bool,
    ) -> Snapshot {
        Snapshot::new(
            self.record(b),
            succ.iter().enumerate().map(|(a, s)| {
                keep(a).then(|| {
                    s.items
                        .iter()
                        .map(|(_, _, post)| self.record(post))
                        .collect()
                })
            }),
        )
    }

    /// Records at `b` and at all its posteriors.
    pub fn snapshot(&self, b: &SparseBelief, succ: &[Successors]) -> Snapshot {
        self.snapshot_of(b, succ, |_| true)
    }

    /// The best vector and value at `b` now, given a snapshot taken there.
    pub fn best_since(&self, b: &SparseBelief, snap: &Snapshot) -> (usize, f64) {
        self.refresh(b, &snap.at).0
    }

    /// [`LowerBound::backup`] from a snapshot of `b` and `succ`: the same result, reading only
    /// the vectors added since. Actions the snapshot left out are left out of the backup (their
    /// `q` is −∞): sound where their upper Q is below the lower value at `b`, since no backup
    /// can then choose them.
    pub fn backup_since(
        &self,
        m: &TabularPomdp,
        b: &SparseBelief,
        succ: &[Successors],
        snap: &Snapshot,
    ) -> LowerBackup {
        self.backup_with(
            m,
            b,
            succ,
            |a| snap.posts(a).is_some(),
            |a, k, post| match snap.posts(a) {
                Some(posts) => self.refresh(post, &posts[k]).0,
                None => self.best(post),
            },
            || self.refresh(b, &snap.at).0,
        )
    }

    /// The point-based backup at `b` of action `a` alone (`succ[a]` its successors; the other
    /// entries are not read): the vector of the plan that takes `a` and then the best vector at
    /// each posterior, a bound like any backup's, for `1/|A|` of the work.
    pub fn backup_action(
        &self,
        m: &TabularPomdp,
        b: &SparseBelief,
        succ: &[Successors],
        a: usize,
    ) -> LowerBackup {
        self.backup_with(
            m,
            b,
            succ,
            |x| x == a,
            |_, _, post| self.best(post),
            || self.best(b),
        )
    }

    fn backup_with(
        &self,
        m: &TabularPomdp,
        b: &SparseBelief,
        succ: &[Successors],
        included: impl Fn(usize) -> bool,
        mut best_at: impl FnMut(usize, usize, &SparseBelief) -> (usize, f64),
        at_b: impl FnOnce() -> (usize, f64),
    ) -> LowerBackup {
        let g = m.discount();
        let mut q = vec![0.0; m.n_actions()];
        let mut choices: Vec<Vec<(usize, usize)>> = Vec::with_capacity(m.n_actions());
        for (a, s) in succ.iter().enumerate() {
            if !included(a) {
                q[a] = f64::NEG_INFINITY;
                choices.push(Vec::new());
                continue;
            }
            let mut future = 0.0;
            let mut ch = Vec::with_capacity(s.items.len());
            for (k, (o, p, post)) in s.items.iter().enumerate() {
                let (i, v) = best_at(a, k, post);
                future += p * v;
                ch.push((*o, i));
            }
            q[a] = Workspace::reward(m, b, a) + g * future;
            choices.push(ch);
        }
        let a = (0..m.n_actions()).fold(0, |best, a| if q[a] > q[best] { a } else { best });
        let (fallback, before) = at_b();
        let class = self.alphas.classes.as_ref().and_then(|c| c.class_of(b));
        // observations b cannot produce: the best vector at b (whole when the new vector is a
        // class's, so that it has values at whatever class they would lead to)
        let fallback = match class {
            Some(_) => self.alphas.best_whole(b).map_or(fallback, |(i, _)| i),
            None => fallback,
        };
        let mut choice = vec![fallback; m.n_observations()];
        for &(o, i) in &choices[a] {
            choice[o] = i;
        }
        // u(s') = Σ_o O(o | s', a) α_o(s'), then α(s) = R(s, a) + γ Σ_s' T(s' | s, a) u(s')
        let om = m.observation(a);
        let u_at = |s2: usize| -> f64 {
            let (cols, vals) = om.row(s2);
            cols.iter()
                .zip(vals)
                .map(|(&o, &p)| p * self.alphas.get(choice[o as usize], s2))
                .sum()
        };
        let r = m.reward_vector(a);
        let values = match (class, &self.alphas.classes) {
            (Some(c), Some(classes)) => {
                // only the class's states: its successors' u, once each
                let mut values = vec![FLOOR; self.n_states];
                let mut u: HashMap<u32, f64> =
                    HashMap::with_capacity_and_hasher(classes.members(c).len(), Default::default());
                let t = m.transition(a);
                for &s in classes.members(c) {
                    let (cols, probs) = t.row(s as usize);
                    let mut future = 0.0;
                    for (&s2, &p) in cols.iter().zip(probs) {
                        future += p * *u.entry(s2).or_insert_with(|| u_at(s2 as usize));
                    }
                    values[s as usize] = r[s as usize] + g * future;
                }
                values
            }
            _ => {
                let u: Vec<f64> = (0..self.n_states).map(u_at).collect();
                let mut values = vec![0.0; self.n_states];
                m.transition(a).mul_vec(&u, &mut values);
                for (v, &r) in values.iter_mut().zip(r) {
                    *v = r + g * *v;
                }
                values
            }
        };
        let value = b.dot(&values);
        let links = distinct(choice.iter().map(|&i| self.alphas.ids[i])).into_vec();
        LowerBackup {
            alpha: Alpha {
                action: a,
                values,
                id: None,
                links,
                class,
            },
            value,
            q,
            before,
        }
    }

    /// Adds a vector unless an existing one dominates it pointwise; removes those it dominates.
    /// Returns whether it was added.
    pub fn add(&mut self, alpha: Alpha) -> bool {
        self.compact();
        if self
            .alphas
            .dominating(&alpha.values, alpha.class)
            .contains(&true)
        {
            return false;
        }
        let gone = self.alphas.dominated_by(&alpha.values, alpha.class);
        self.push(&alpha);
        if gone.contains(&true) {
            let new = self.len() - 1;
            let mut gone = gone;
            gone.push(false);
            self.remove_dominated(&gone, &vec![new; gone.len()]);
        }
        true
    }

    /// [`LowerBound::add`] without removing anything yet, so that every index stays valid (and
    /// [`Snapshot`]s current) until [`LowerBound::compact`] removes what the new vectors dominate.
    pub fn add_keeping_indices(&mut self, alpha: Alpha) -> bool {
        if self
            .alphas
            .dominating(&alpha.values, alpha.class)
            .contains(&true)
        {
            return false;
        }
        self.fresh.push(self.len());
        self.push(&alpha);
        true
    }

    /// Removes the vectors that those added by [`LowerBound::add_keeping_indices`] dominate.
    pub fn compact(&mut self) {
        if self.fresh.is_empty() {
            return;
        }
        let mut gone = vec![false; self.len()];
        let mut by = vec![0; self.len()];
        for &f in &self.fresh {
            if gone[f] {
                // a later vector dominates it, and so everything it dominates
                continue;
            }
            let dominated = self.alphas.dominated_by_vector(f);
            for (i, d) in dominated.into_iter().enumerate() {
                if d && i != f && !gone[i] {
                    gone[i] = true;
                    by[i] = f;
                }
            }
        }
        self.fresh.clear();
        if gone.contains(&true) {
            // a vector's dominator may itself be gone: it forwards in turn
            self.remove_dominated(&gone, &by);
        }
    }

    fn retain(&mut self, keep: impl FnMut(usize) -> bool) {
        self.alphas.retain(keep);
    }

    /// The id of vector `i` (ids are never reused, so they name vectors across removals).
    pub fn id(&self, i: usize) -> u64 {
        self.alphas.ids[i]
    }

    /// The id of the vector added last.
    pub fn last_id(&self) -> Option<u64> {
        self.alphas.ids.last().copied()
    }

    /// Whether vector `i` is δ-dominated at `b` by vector `j`: `α_j · b' ≥ α_i · b'` for every
    /// belief `b'` of `i`'s states within L1 distance `delta` of `b` (SARSOP's δ-dominance).
    /// Moving mass `δ/2` from a state of `b`'s support to any other state changes `(α_i − α_j)
    /// · b` by at most `δ/2` times the largest difference of `α_i − α_j` between them, so
    /// `(α_i − α_j) · b + δ/2 (max_s d(s) − min_{s ∈ b} d(s)) ≤ 0` is enough (a sufficient
    /// test: a vector it keeps may still be dominated).
    pub fn delta_dominated(&self, i: usize, j: usize, b: &SparseBelief, delta: f64) -> bool {
        let d = |s: usize| self.alphas.get(i, s) - self.alphas.get(j, s);
        let at: f64 = b.entries.iter().map(|&(s, p)| p * d(s as usize)).sum();
        let low = b
            .entries
            .iter()
            .map(|&(s, _)| d(s as usize))
            .fold(f64::INFINITY, f64::min);
        let g = self.alphas.group_of(self.alphas.class(i));
        let high = self
            .alphas
            .rows_of(g)
            .into_iter()
            .map(|(_, s)| d(s))
            .fold(f64::NEG_INFINITY, f64::max);
        at + 0.5 * delta * (high - low) <= 0.0
    }

    /// Keeps only the vectors that are the best at one of `beliefs` (the belief-based pruning of
    /// SARSOP and Perseus); the others go to the archive while a plan continues with them. Never
    /// leaves the set empty.
    pub fn prune(&mut self, beliefs: &[SparseBelief]) {
        if beliefs.is_empty() {
            return;
        }
        self.compact();
        let keep: Vec<usize> = beliefs.iter().map(|b| self.best(b).0).collect();
        self.prune_keeping(&keep);
    }

    /// Keeps only the vectors at the indices `keep` (the best at the beliefs pruned at, found by
    /// the caller after a [`LowerBound::compact`]); the others go to the archive while a plan
    /// continues with them. Does nothing while vectors added by
    /// [`LowerBound::add_keeping_indices`] wait for compaction (the indices would not be the
    /// ones the caller meant) or when `keep` names none of the set.
    pub fn prune_keeping(&mut self, keep: &[usize]) {
        if !self.fresh.is_empty() || !keep.iter().any(|&i| i < self.len()) {
            return;
        }
        let mut out = vec![true; self.alphas.len()];
        for &i in keep {
            if let Some(o) = out.get_mut(i) {
                *o = false;
            }
        }
        if self.alphas.classes.is_some() {
            // the blind vectors stay: beliefs across classes, and observations a belief cannot
            // produce, need whole vectors
            for (o, &id) in out.iter_mut().zip(&self.alphas.ids) {
                if id < self.blind {
                    *o = false;
                }
            }
        }
        self.collect(&out);
    }

    /// Replaces the whole set (Perseus builds a new one per iteration) by `alphas`; the old
    /// vectors go to the archive while a plan continues with them. A vector with an id is the
    /// old vector of that id (a copy the caller kept).
    pub fn replace(&mut self, alphas: Vec<Alpha>) {
        if alphas.is_empty() {
            return;
        }
        self.compact();
        let old_len = self.len();
        for a in &alphas {
            self.push(a);
        }
        let out: Vec<bool> = (0..self.len()).map(|i| i < old_len).collect();
        self.fresh.clear();
        self.collect(&out);
    }

    /// The bound as a policy: the set's vectors, then the archived ones its plans continue with
    /// (they are never better than the set at the beliefs it was pruned at, and they make the
    /// policy worth the bound everywhere).
    pub fn policy(&self) -> AlphaVectorPolicy {
        let vectors = [&self.alphas, &self.archive]
            .into_iter()
            .flat_map(|blocks| {
                (0..blocks.len()).map(|i| AlphaVector {
                    action: blocks.actions[i],
                    values: blocks.values(i),
                })
            })
            .collect();
        // the vectors come from the model, so they have its sizes and finite values
        AlphaVectorPolicy::new(self.n_states, self.n_actions, vectors)
            .expect("lower-bound vectors match the model")
    }

    /// Bytes held by the vectors.
    pub fn memory_bytes(&self) -> usize {
        [&self.alphas, &self.archive]
            .iter()
            .map(|b| {
                b.value_bytes() + b.len() * 40 + b.links.iter().map(|l| l.len() * 8).sum::<usize>()
            })
            .sum::<usize>()
            + self.forward.len() * 32
    }

    /// Streams the policy ([`LowerBound::policy`]) as APPL XML without copying the vectors.
    pub fn write_policy(&self, w: &mut dyn std::io::Write, model: &str) -> std::io::Result<()> {
        let mut xml =
            barkeep_pomdp::policy::PolicyWriter::start(w, self.n_states, self.policy_len(), model)?;
        for blocks in [&self.alphas, &self.archive] {
            for i in 0..blocks.len() {
                xml.vector(
                    blocks.actions[i],
                    (0..self.n_states).map(|s| blocks.get(i, s)),
                )?;
            }
        }
        xml.finish()
    }

    /// Streams the policy in APPL's factored form for a model whose state splits as `factors`
    /// (its fully observed variables): each vector over the hidden part, once for every observed
    /// value its class meets (a whole vector: every one). So a vector kept over one robot cell of
    /// RockSample 11,11 is written as 2 048 values instead of 247 808, and APPL's `pomdpsim` reads
    /// the file with the POMDPX model. Values outside a vector's class are [`FLOOR`], as in the
    /// flat form.
    pub fn write_policy_factored(
        &self,
        w: &mut dyn std::io::Write,
        model: &str,
        factors: &barkeep_pomdp::factors::StateFactors,
    ) -> std::io::Result<()> {
        crate::solver::mismatch(self.n_states, factors)?;
        let every: Vec<usize> = (0..factors.n_x()).collect();
        // the observed values each class meets
        let met: Vec<Vec<usize>> = self.alphas.classes.as_ref().map_or(Vec::new(), |c| {
            (0..c.len() as u32)
                .map(|k| {
                    let mut xs: Vec<usize> = c
                        .members(k)
                        .iter()
                        .map(|&s| factors.split(s as usize).0)
                        .collect();
                    xs.sort_unstable();
                    xs.dedup();
                    xs
                })
                .collect()
        });
        let xs_of = |blocks: &Blocks, i: usize| -> &[usize] {
            match blocks.class(i) {
                Some(c) if (c as usize) < met.len() => &met[c as usize],
                _ => &every,
            }
        };
        let count: usize = [&self.alphas, &self.archive]
            .iter()
            .map(|b| (0..b.len()).map(|i| xs_of(b, i).len()).sum::<usize>())
            .sum();
        let mut xml =
            barkeep_pomdp::policy::PolicyWriter::start_factored(w, factors, count, model)?;
        for blocks in [&self.alphas, &self.archive] {
            for i in 0..blocks.len() {
                for &x in xs_of(blocks, i) {
                    xml.vector_at(
                        blocks.actions[i],
                        x,
                        (0..factors.n_y()).map(|y| blocks.get(i, factors.join(x, y))),
                    )?;
                }
            }
        }
        xml.finish()
    }

    /// Bytes of the set's vectors (what a pruning or a replacement may copy to the archive).
    pub fn set_bytes(&self) -> usize {
        self.alphas.value_bytes()
    }

    /// Vectors in the policy ([`LowerBound::policy`]): the set's and the archive's.
    pub fn policy_len(&self) -> usize {
        self.alphas.len() + self.archive.len()
    }

    /// Vectors in the archive: pruned from the set, kept because a plan continues with them.
    pub fn archived(&self) -> usize {
        self.archive.len()
    }

    /// Whether every link of every vector leads to a vector of the set (through removed vectors
    /// to those that dominated them): the invariant that makes the bound a floor under its
    /// policy's value.
    pub fn is_closed(&self) -> bool {
        let mut index = self.alphas.index();
        index.extend(self.archive.index());
        [&self.alphas, &self.archive].iter().all(|b| {
            b.links
                .iter()
                .all(|l| l.iter().all(|&id| index.contains_key(&self.resolve(id))))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use barkeep_pomdp::gen::random::random_pomdp;
    use rand::Rng;

    fn random_belief(rng: &mut impl Rng, n: usize) -> SparseBelief {
        crate::belief::random_belief(rng, n, 0.6, 0.1)
    }

    #[test]
    fn the_best_column_is_the_same_to_the_bit_on_every_cpu() {
        // on a CPU with AVX2 `best_from` runs the AVX2 build: it must agree with the portable
        // one exactly, ties and the start column included
        let mut rng = barkeep_pomdp::rng::rng_for(3, 0);
        let width = 50;
        let columns: usize = 37;
        let blocks: Vec<Box<[[f64; LANES]]>> = (0..columns.div_ceil(LANES))
            .map(|_| {
                (0..width)
                    .map(|_| std::array::from_fn(|_| (rng.random::<f64>() * 20.0).round() - 10.0))
                    .collect()
            })
            .collect();
        let group = Group {
            width,
            blocks,
            at: (0..columns as u32).map(|i| 3 * i).collect(),
        };
        for _ in 0..200 {
            let b = random_belief(&mut rng, width);
            let first = rng.random_range(0..columns + 2);
            let fast = group.best_from(&b.entries, first);
            let portable = group.best_from_portable(&b.entries, first);
            assert_eq!(
                fast.map(|(i, v)| (i, v.to_bits())),
                portable.map(|(i, v)| (i, v.to_bits()))
            );
        }
    }

    #[test]
    fn delta_dominance_reads_the_neighbourhood_of_the_belief() {
        let m = barkeep_pomdp::gen::Builtin::Tiger.build().unwrap();
        let mut l = LowerBound::from_blind(&m).unwrap();
        assert!(l.add(Alpha::new(0, vec![10.0, 0.0])));
        assert!(l.add(Alpha::new(0, vec![0.0, 9.0])));
        let at = |v: &[f64]| (0..l.len()).find(|&k| l.alpha(k).values == v).unwrap();
        let (j, i) = (at(&[10.0, 0.0]), at(&[0.0, 9.0]));
        // at (0.6, 0.4) j is worth 6 and i 3.6; i wins past (0.4737, 0.5263), L1 distance 0.2526
        let b = SparseBelief {
            entries: vec![(0, 0.6), (1, 0.4)],
        };
        assert!(l.delta_dominated(i, j, &b, 0.0));
        assert!(l.delta_dominated(i, j, &b, 0.25));
        assert!(!l.delta_dominated(i, j, &b, 0.26));
        // nor is j, the better of the two at b, dominated by i there
        assert!(!l.delta_dominated(j, i, &b, 0.0));
    }

    fn naive_best(alphas: &[Alpha], b: &SparseBelief) -> (usize, f64) {
        let mut best = (0, f64::NEG_INFINITY);
        for (i, a) in alphas.iter().enumerate() {
            let v = b.dot(&a.values);
            if v > best.1 {
                best = (i, v);
            }
        }
        best
    }

    #[test]
    fn blocks_agree_with_plain_vectors() {
        let m = random_pomdp(3, 13, 3, 4, 0.9).unwrap();
        let mut rng = barkeep_pomdp::rng::rng_for(5, 0);
        let mut lower = LowerBound::from_blind(&m).unwrap();
        let mut plain = lower.alphas();
        // 1..=21 vectors: partial and full blocks of eight
        for _ in 0..18 {
            let values: Vec<f64> = (0..13).map(|_| rng.random_range(-5.0..5.0)).collect();
            let alpha = Alpha::new(1, values);
            lower.replace(plain.iter().cloned().chain([alpha.clone()]).collect());
            plain.push(alpha);
            let plain_values = |v: &[Alpha]| -> Vec<(usize, Vec<f64>)> {
                v.iter().map(|a| (a.action, a.values.clone())).collect()
            };
            assert_eq!(plain_values(&lower.alphas()), plain_values(&plain));
            for _ in 0..10 {
                let b = random_belief(&mut rng, 13);
                let (i, v) = lower.best(&b);
                let (j, w) = naive_best(&plain, &b);
                assert_eq!(i, j);
                assert!((v - w).abs() < 1e-12);
            }
        }
        // pruning keeps the order of the survivors
        let beliefs: Vec<_> = (0..4).map(|_| random_belief(&mut rng, 13)).collect();
        lower.prune(&beliefs);
        let kept = lower.alphas();
        let mut it = plain.iter();
        for a in &kept {
            assert!(
                it.any(|p| p.values == a.values),
                "pruning reordered the vectors"
            );
        }
        for b in &beliefs {
            assert!((lower.value(b) - naive_best(&plain, b).1).abs() < 1e-12);
        }
    }

    #[test]
    fn backups_from_a_snapshot_equal_full_backups() {
        let m = random_pomdp(11, 9, 3, 3, 0.95).unwrap();
        let mut ws = Workspace::new(&m);
        let mut rng = barkeep_pomdp::rng::rng_for(11, 0);
        let mut lower = LowerBound::from_blind(&m).unwrap();
        for round in 0..40 {
            let b = random_belief(&mut rng, 9);
            let succ = ws.all_successors(&m, &b);
            let snap = lower.snapshot(&b, &succ);
            // vectors appear after the snapshot (and, every fourth round, one is removed)
            for _ in 0..3 {
                let c = random_belief(&mut rng, 9);
                let sc = ws.all_successors(&m, &c);
                let bk = lower.backup(&m, &c, &sc);
                lower.add_keeping_indices(bk.alpha);
            }
            if round % 4 == 3 {
                let keep = random_belief(&mut rng, 9);
                lower.prune(&[keep, b.clone()]);
            }
            let full = lower.backup(&m, &b, &succ);
            let since = lower.backup_since(&m, &b, &succ, &snap);
            assert_eq!(full.alpha, since.alpha);
            assert_eq!(full.q, since.q);
            assert_eq!(full.before, since.before);
            assert_eq!(lower.best(&b), lower.best_since(&b, &snap));
            lower.compact();
        }
    }

    #[test]
    fn vectors_kept_over_a_class_are_the_whole_ones_there_and_bound_below_them() {
        // A backup inside a class gives the whole backup's values on the class; a bound of class
        // vectors, fed the restrictions of a bound's whole vectors, says no more than that bound
        // anywhere and as much at each vector's own belief, in a fraction of the memory.
        use barkeep_pomdp::gen::Builtin;
        // (RockSample 4,4's backups along this walk are all dominated by its blind vectors: it
        // checks the restriction, Tag the rest as well)
        for (tag, m) in [
            (true, Builtin::Tag.build().unwrap()),
            (false, Builtin::RockSample(4, 4).build().unwrap()),
        ] {
            let classes = Arc::new(StateClasses::detect(&m).unwrap());
            let fresh_with =
                || LowerBound::from_blind_with(&m, Cancel::NEVER, Some(classes.clone())).unwrap();
            let (blind_with, blind_without) = (fresh_with(), LowerBound::from_blind(&m).unwrap());
            let mut with = fresh_with();
            let mut without = LowerBound::from_blind(&m).unwrap();
            let mut ws = Workspace::new(&m);
            let mut rng = barkeep_pomdp::rng::rng_for(3, 0);
            let mut beliefs = vec![SparseBelief::from_dense(m.initial_belief())];
            let mut witnesses = Vec::new();
            for round in 0..150 {
                let b = beliefs[rng.random_range(0..beliefs.len())].clone();
                let succ = ws.all_successors(&m, &b);
                let Some(c) = classes.class_of(&b) else {
                    // Tag's initial belief spans the robot's cells
                    for s in succ {
                        beliefs.extend(s.items.into_iter().map(|(_, _, post)| post));
                    }
                    continue;
                };
                let x = blind_with.backup(&m, &b, &succ);
                let y = blind_without.backup(&m, &b, &succ);
                assert_eq!(x.alpha.class, Some(c));
                for &s in classes.members(c) {
                    let (p, q) = (x.alpha.values[s as usize], y.alpha.values[s as usize]);
                    assert!(
                        (p - q).abs() < 1e-9,
                        "round {round}, state {s}: {p} against {q}"
                    );
                }
                let whole = without.backup(&m, &b, &succ);
                let mut part = whole.alpha.clone();
                part.class = Some(c);
                for (s, v) in part.values.iter_mut().enumerate() {
                    if classes.of(s) != c {
                        *v = FLOOR;
                    }
                }
                witnesses.push((b.clone(), whole.value));
                without.add(whole.alpha);
                with.add(part);
                for s in succ {
                    for (_, _, post) in s.items {
                        if beliefs.len() < 400 {
                            beliefs.push(post);
                        }
                    }
                }
            }
            for b in &beliefs {
                let (p, q) = (with.value(b), without.value(b));
                assert!(p <= q + 1e-9, "{p} above {q}");
            }
            for (b, v) in &witnesses {
                assert!(with.value(b) >= v - 1e-9);
            }
            if !tag {
                continue;
            }
            assert!(with.len() > 20, "{} vectors", with.len());
            assert!(
                with.memory_bytes() * 3 < without.memory_bytes(),
                "{} against {}",
                with.memory_bytes(),
                without.memory_bytes()
            );
        }
    }

    #[test]
    fn compaction_removes_what_new_vectors_dominate() {
        let m = random_pomdp(2, 3, 2, 2, 0.9).unwrap();
        let mut lower = LowerBound::from_blind(&m).unwrap();
        lower.replace(vec![
            Alpha::new(0, vec![0.0, 0.0, 0.0]),
            Alpha::new(1, vec![5.0, -5.0, 0.0]),
        ]);
        assert!(lower.add_keeping_indices(Alpha::new(1, vec![1.0, 1.0, 1.0])));
        // indices hold until compaction
        assert_eq!(lower.len(), 3);
        assert_eq!(lower.alpha(0).values, vec![0.0, 0.0, 0.0]);
        // a dominated vector is refused
        assert!(!lower.add_keeping_indices(Alpha::new(0, vec![0.5, 0.5, 0.5])));
        lower.compact();
        let left: Vec<_> = lower.alphas().into_iter().map(|a| a.values).collect();
        assert_eq!(left, vec![vec![5.0, -5.0, 0.0], vec![1.0, 1.0, 1.0]]);
    }

    #[test]
    fn the_set_stays_closed_under_plans() {
        let m = random_pomdp(21, 8, 3, 3, 0.95).unwrap();
        let mut ws = Workspace::new(&m);
        let mut rng = barkeep_pomdp::rng::rng_for(21, 0);
        let mut lower = LowerBound::from_blind(&m).unwrap();
        let mut witnesses = Vec::new();
        for round in 0..60 {
            let b = random_belief(&mut rng, 8);
            let succ = ws.all_successors(&m, &b);
            let bk = lower.backup(&m, &b, &succ);
            if round % 3 == 0 {
                lower.add(bk.alpha);
            } else {
                lower.add_keeping_indices(bk.alpha);
                lower.compact();
            }
            witnesses.push(b);
            assert!(lower.is_closed(), "round {round}");
            if round % 7 == 6 {
                // prune at two beliefs only: most vectors leave the set, their plans stay
                let keep: Vec<_> = witnesses.iter().rev().take(2).cloned().collect();
                let at: Vec<f64> = keep.iter().map(|w| lower.value(w)).collect();
                lower.prune(&keep);
                assert!(lower.is_closed(), "after pruning, round {round}");
                for (w, v) in keep.iter().zip(at) {
                    assert_eq!(lower.value(w), v);
                }
            }
            if round % 11 == 10 {
                // Perseus: a new set of backups and copies
                let mut next = vec![lower.alpha(0)];
                for _ in 0..3 {
                    let c = random_belief(&mut rng, 8);
                    let sc = ws.all_successors(&m, &c);
                    next.push(lower.backup(&m, &c, &sc).alpha);
                }
                lower.replace(next);
                assert!(lower.is_closed(), "after replacing, round {round}");
            }
        }
        assert!(lower.archived() > 0);
    }
}
