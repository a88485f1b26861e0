//! The fully observed part of a flat model, found from its tables: a partition of the states into
//! *classes* such that every belief reached after the first step lies inside one class (mixed
//! observability, Ong, Png, Hsu & Lee 2010: the robot's cell in RockSample and Tag is known, the
//! rocks or the target are not).
//!
//! The partition is the finest with that property for the beliefs reachable from the initial
//! one. For a set `S` of states, an action `a` and an observation `o`, let `R(S, a, o)` be the
//! states `s'` with `T(s' | s, a) O(o | s', a) > 0` for some `s ∈ S`: the support of a posterior
//! of a belief on `S`. The classes are the smallest union-find closure in which `R(supp b₀, a,
//! o)` and `R(C, a, o)`, for every class `C`, each lie in one class. Then a posterior of a belief
//! inside a class (or of `b₀`) lies inside a class, by induction. States no belief can reach
//! share one class of their own.
//!
//! SARSOP uses it as a MOMDP solver keeps one set of α-vectors per value of the observed part:
//! a vector backed up at a belief inside a class keeps only that class's values (see
//! [`crate::lower`]). Its values at other classes would be valid too, and are given up: each
//! class's vectors come from backups at that class's own beliefs, and a vector then costs the
//! class's size in memory and in every dot product instead of the model's. Beliefs across
//! classes (Tag's `b₀`, whose robot cell is not known yet) are read against whole vectors.

use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::TabularPomdp;

use crate::belief::SparseBelief;

/// A partition of a model's states into classes of a fully observed part (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct StateClasses {
    of: Vec<u32>,
    local: Vec<u32>,
    members: Vec<Vec<u32>>,
}

/// Union–find over the states.
struct Sets {
    parent: Vec<u32>,
}

impl Sets {
    fn find(&mut self, mut s: u32) -> u32 {
        while self.parent[s as usize] != s {
            let up = self.parent[self.parent[s as usize] as usize];
            self.parent[s as usize] = up;
            s = up;
        }
        s
    }

    /// Joins the sets of `x` and `y`. A set's root is its least state.
    fn union(&mut self, x: u32, y: u32) {
        let (a, b) = (self.find(x), self.find(y));
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        self.parent[hi as usize] = lo;
    }
}

impl StateClasses {
    /// The classes of `m`, or `None` when they would not help: when a single class holds more
    /// than half of the states a belief can reach (Hallway2: nothing is observed for sure), or
    /// when there are more than `u32::MAX` states.
    pub fn detect(m: &TabularPomdp) -> Option<Self> {
        Self::detect_until(m, Cancel::NEVER)
    }

    /// [`StateClasses::detect`], giving up (`None`: no classes, which is always sound) when
    /// `cancel` says so between passes.
    pub fn detect_until(m: &TabularPomdp, cancel: Cancel) -> Option<Self> {
        let n = m.n_states();
        if n == 0 || n > u32::MAX as usize {
            return None;
        }
        let mut sets = Sets {
            parent: (0..n as u32).collect(),
        };
        let mut reached = vec![false; n];
        let root: Vec<u32> = m
            .initial_belief()
            .iter()
            .enumerate()
            .filter(|(_, &p)| p > 0.0)
            .map(|(s, _)| s as u32)
            .collect();
        for &s in &root {
            reached[s as usize] = true;
        }
        let n_obs = m.n_observations();
        // per observation, the first successor met in the current (set, action)
        let mut first = vec![u32::MAX; n_obs];
        let mut touched_obs: Vec<u32> = Vec::new();
        let mut join = |sets: &mut Sets, reached: &mut [bool], states: &[u32]| {
            for a in 0..m.n_actions() {
                let (t, om) = (m.transition(a), m.observation(a));
                for &s in states {
                    let (cols, probs) = t.row(s as usize);
                    for (&s2, &p) in cols.iter().zip(probs) {
                        if p <= 0.0 {
                            continue;
                        }
                        let (obs, q) = om.row(s2 as usize);
                        for (&o, &q) in obs.iter().zip(q) {
                            if q <= 0.0 {
                                continue;
                            }
                            reached[s2 as usize] = true;
                            let f = &mut first[o as usize];
                            if *f == u32::MAX {
                                *f = s2;
                                touched_obs.push(o);
                            } else {
                                sets.union(*f, s2);
                            }
                        }
                    }
                }
                for o in touched_obs.drain(..) {
                    first[o as usize] = u32::MAX;
                }
            }
        };
        if cancel.requested() {
            return None;
        }
        // The support of b₀ is fixed, so its unions hold once made. A class is a source again
        // only when it changed: classes only grow, and a class keeps its root (its least
        // state) until it joins a class with a smaller one, so a root with the size it had
        // when last read names the same states, whose unions were all made then.
        join(&mut sets, &mut reached, &root);
        let mut read_at_size = vec![0u32; n];
        let mut size = vec![0u32; n];
        let mut roots = vec![u32::MAX; n];
        // per changed class's root, its place in `sources`
        let mut slot = vec![0u32; n];
        let mut sources: Vec<Vec<u32>> = Vec::new();
        loop {
            if cancel.requested() {
                return None;
            }
            size.iter_mut().for_each(|k| *k = 0);
            for s in 0..n {
                if reached[s] {
                    let r = sets.find(s as u32);
                    roots[s] = r;
                    size[r as usize] += 1;
                }
            }
            // the changed classes, in the order of their roots, each with its states in order
            // (a root is its class's least state, so it is met first and sets its slot)
            sources.clear();
            for s in 0..n {
                if !reached[s] {
                    continue;
                }
                let r = roots[s] as usize;
                if read_at_size[r] == size[r] {
                    continue;
                }
                if r == s {
                    slot[r] = sources.len() as u32;
                    sources.push(Vec::with_capacity(size[r] as usize));
                }
                sources[slot[r] as usize].push(s as u32);
            }
            if sources.is_empty() {
                break;
            }
            for states in &sources {
                read_at_size[roots[states[0] as usize] as usize] = states.len() as u32;
                join(&mut sets, &mut reached, states);
            }
        }
        let n_reached = reached.iter().filter(|&&r| r).count();
        let mut of = vec![u32::MAX; n];
        let mut local = vec![0u32; n];
        let mut members: Vec<Vec<u32>> = Vec::new();
        let mut class_of_root: std::collections::HashMap<u32, u32> = Default::default();
        for s in 0..n as u32 {
            // the states no belief reaches share one class (they are never read as a belief's,
            // and a class each would cost a group each)
            let r = if reached[s as usize] {
                sets.find(s)
            } else {
                u32::MAX
            };
            let c = *class_of_root.entry(r).or_insert_with(|| {
                members.push(Vec::new());
                (members.len() - 1) as u32
            });
            of[s as usize] = c;
            local[s as usize] = members[c as usize].len() as u32;
            members[c as usize].push(s);
        }
        let largest = (0..n)
            .filter(|&s| reached[s])
            .map(|s| members[of[s] as usize].len())
            .max()
            .unwrap_or(0);
        if n_reached == 0 || 2 * largest > n_reached.max(1) {
            return None;
        }
        Some(StateClasses { of, local, members })
    }

    /// Number of classes (the states no belief reaches, if any, make one).
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True when there are no classes (never, for a partition [`StateClasses::detect`] made).
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The class of state `s`.
    pub fn of(&self, s: usize) -> u32 {
        self.of[s]
    }

    /// The position of state `s` among its class's members.
    pub fn local(&self, s: usize) -> u32 {
        self.local[s]
    }

    /// The states of class `c`, in increasing order.
    pub fn members(&self, c: u32) -> &[u32] {
        &self.members[c as usize]
    }

    /// The largest class.
    pub fn largest(&self) -> usize {
        self.members.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// The class that holds all of `b`, if one does.
    pub fn class_of(&self, b: &SparseBelief) -> Option<u32> {
        self.class_of_states(b.entries.iter().map(|e| e.0))
    }

    /// The class holding every state of `support`, if there is one (none for an empty one).
    pub fn class_of_states(&self, mut support: impl Iterator<Item = u32>) -> Option<u32> {
        let c = self.of[support.next()? as usize];
        support.all(|s| self.of[s as usize] == c).then_some(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::Workspace;
    use barkeep_pomdp::gen::Builtin;

    #[test]
    fn rocksample_splits_by_the_robots_cell_and_hallway_like_models_do_not_split() {
        let m = Builtin::RockSample(4, 4).build().unwrap();
        let c = StateClasses::detect(&m).expect("RockSample's cell is observed");
        // 16 cells × 16 rock configurations, and the exit
        assert_eq!(c.largest(), 16);
        assert_eq!(c.len(), 17);
        assert!(StateClasses::detect(&Builtin::Tiger.build().unwrap()).is_none());
    }

    /// The classes' fixpoint the plain way: every pass reads `b₀`'s support and every class,
    /// until a pass joins nothing and reaches nothing new. Returns each reached state's least
    /// class-mate, `u32::MAX` for the states never reached.
    fn classes_by_full_passes(m: &TabularPomdp) -> Vec<u32> {
        let n = m.n_states();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(p: &mut [u32], mut s: u32) -> u32 {
            while p[s as usize] != s {
                s = p[s as usize];
            }
            s
        }
        let mut reached: Vec<bool> = m.initial_belief().iter().map(|&p| p > 0.0).collect();
        let root: Vec<u32> = (0..n as u32).filter(|&s| reached[s as usize]).collect();
        loop {
            let mut changed = false;
            let mut groups: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
            for s in 0..n as u32 {
                if reached[s as usize] {
                    groups.entry(find(&mut parent, s)).or_default().push(s);
                }
            }
            for states in std::iter::once(&root).chain(groups.values()) {
                for a in 0..m.n_actions() {
                    let mut first = std::collections::HashMap::new();
                    for &s in states {
                        for (s2, p) in m.transition(a).row_iter(s as usize) {
                            for (o, q) in m.observation(a).row_iter(s2) {
                                if p * q <= 0.0 {
                                    continue;
                                }
                                changed |= !std::mem::replace(&mut reached[s2], true);
                                let f = *first.entry(o).or_insert(s2 as u32);
                                let (x, y) = (find(&mut parent, f), find(&mut parent, s2 as u32));
                                if x != y {
                                    parent[x.max(y) as usize] = x.min(y);
                                    changed = true;
                                }
                            }
                        }
                    }
                }
            }
            if !changed {
                break;
            }
        }
        (0..n as u32)
            .map(|s| {
                if reached[s as usize] {
                    find(&mut parent, s)
                } else {
                    u32::MAX
                }
            })
            .collect()
    }

    #[test]
    fn the_changed_classes_only_pass_finds_the_plain_fixpoint() {
        for m in [
            Builtin::RockSample(4, 4).build().unwrap(),
            Builtin::RockSample(5, 7).build().unwrap(),
            Builtin::Tag.build().unwrap(),
        ] {
            let c = StateClasses::detect(&m).expect("a fully observed part");
            let plain = classes_by_full_passes(&m);
            for (s, &mate) in plain.iter().enumerate() {
                if mate == u32::MAX {
                    continue;
                }
                // the same class as its least class-mate, and the same partition both ways
                assert_eq!(c.of(s), c.of(mate as usize), "state {s}");
                assert_eq!(c.members(c.of(s))[0], mate, "state {s}");
            }
            let unreached = plain.iter().filter(|&&r| r == u32::MAX).count();
            let reached_classes = plain
                .iter()
                .filter(|&&r| r != u32::MAX)
                .collect::<std::collections::BTreeSet<_>>()
                .len();
            assert_eq!(c.len(), reached_classes + usize::from(unreached > 0));
        }
    }

    #[test]
    fn a_cancelled_detection_finds_no_classes() {
        let m = Builtin::RockSample(4, 4).build().unwrap();
        assert!(StateClasses::detect_until(&m, Cancel(Some(|| true))).is_none());
    }

    #[test]
    fn every_reached_belief_after_the_first_step_lies_in_one_class() {
        for m in [
            Builtin::RockSample(4, 4).build().unwrap(),
            Builtin::Tag.build().unwrap(),
        ] {
            let c = StateClasses::detect(&m).expect("a fully observed part");
            let mut ws = Workspace::new(&m);
            let mut frontier = vec![SparseBelief::from_dense(m.initial_belief())];
            let mut seen = 0;
            for depth in 0..4 {
                let mut next = Vec::new();
                for b in &frontier {
                    for a in 0..m.n_actions() {
                        for (_, _, post) in ws.successors(&m, b, a).items {
                            assert!(c.class_of(&post).is_some(), "depth {depth}: {post:?}");
                            seen += 1;
                            if next.len() < 200 {
                                next.push(post);
                            }
                        }
                    }
                }
                frontier = next;
            }
            assert!(seen > 100);
        }
    }
}
