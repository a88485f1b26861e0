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

    /// Joins the sets of `x` and `y`; whether they were apart.
    fn union(&mut self, x: u32, y: u32) -> bool {
        let (a, b) = (self.find(x), self.find(y));
        if a == b {
            return false;
        }
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        self.parent[hi as usize] = lo;
        true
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
        let mut join = |sets: &mut Sets, reached: &mut [bool], states: &[u32]| -> bool {
            let mut changed = false;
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
                            if !reached[s2 as usize] {
                                reached[s2 as usize] = true;
                                changed = true;
                            }
                            let f = &mut first[o as usize];
                            if *f == u32::MAX {
                                *f = s2;
                                touched_obs.push(o);
                            } else if sets.union(*f, s2) {
                                changed = true;
                            }
                        }
                    }
                }
                for o in touched_obs.drain(..) {
                    first[o as usize] = u32::MAX;
                }
            }
            changed
        };
        let mut changed = true;
        while changed {
            if cancel.requested() {
                return None;
            }
            changed = join(&mut sets, &mut reached, &root);
            // every class of the states reached so far, as a source
            let mut groups: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
            for s in 0..n as u32 {
                if reached[s as usize] {
                    let r = sets.find(s);
                    groups.entry(r).or_default().push(s);
                }
            }
            for states in groups.values() {
                changed |= join(&mut sets, &mut reached, states);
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
