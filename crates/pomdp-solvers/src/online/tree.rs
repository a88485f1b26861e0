//! What POMCPOW and PFT share: the action nodes of their arenas, the linked list of a belief
//! node's actions, UCB1 over it, the root's choices, and drawing an index by weight.

use super::UcbTables;

/// No node (the end of a list).
pub(crate) const NONE: u32 = u32::MAX;

/// An action tried at a belief node, in an arena; `next` links the node's actions, newest first.
#[derive(Debug, Clone)]
pub(crate) struct ActionNode<A> {
    pub(crate) action: A,
    pub(crate) visits: u32,
    /// The mean of the returns.
    pub(crate) value: f64,
    /// `Σ (return − mean)²` over the visits (Welford).
    pub(crate) m2: f64,
    /// How many actions the belief node had when this one was proposed (0: the first).
    pub(crate) order: u32,
    pub(crate) next: u32,
    pub(crate) first_child: u32,
    pub(crate) n_children: u32,
    /// `Σ` of the children's generation counts.
    pub(crate) child_count: u32,
}

impl<A> ActionNode<A> {
    /// A new, unvisited action, linked in front of `next`.
    pub(crate) fn new(action: A, next: u32, order: u32) -> Self {
        ActionNode {
            action,
            visits: 0,
            value: 0.0,
            m2: 0.0,
            order,
            next,
            first_child: NONE,
            n_children: 0,
            child_count: 0,
        }
    }

    /// A copy without its children, linked in front of `next` (for rebuilding an arena).
    pub(crate) fn detached(&self, next: u32) -> Self
    where
        A: Clone,
    {
        ActionNode {
            action: self.action.clone(),
            next,
            first_child: NONE,
            n_children: 0,
            ..*self
        }
    }

    /// Counts a visit with discounted return `total`.
    pub(crate) fn record(&mut self, total: f64) {
        self.visits += 1;
        let delta = total - self.value;
        self.value += delta / self.visits as f64;
        self.m2 += delta * (total - self.value);
    }

    /// The squared standard error of the mean (infinite below two visits).
    pub(crate) fn mean_variance(&self) -> f64 {
        if self.visits > 1 {
            self.m2 / (self.visits - 1) as f64 / self.visits as f64
        } else {
            f64::INFINITY
        }
    }
}

/// The actions of a list starting at `first`, as indices.
pub(crate) fn list<A>(actions: &[ActionNode<A>], first: u32) -> impl Iterator<Item = u32> + '_ {
    std::iter::successors((first != NONE).then_some(first), move |&a| {
        let n = actions[a as usize].next;
        (n != NONE).then_some(n)
    })
}

/// The index of `action` in the list at `first`, or [`NONE`].
pub(crate) fn find<A: PartialEq>(actions: &[ActionNode<A>], first: u32, action: &A) -> u32 {
    list(actions, first)
        .find(|&a| actions[a as usize].action == *action)
        .unwrap_or(NONE)
}

/// UCB1's choice in the list at `first` (untried actions first, then the first best score).
pub(crate) fn ucb_pick<A>(
    actions: &[ActionNode<A>],
    first: u32,
    ucb: &UcbTables,
    c_sqrt_ln: f64,
) -> u32 {
    let (mut best, mut best_score) = (first, f64::NEG_INFINITY);
    for a in list(actions, first) {
        let n = &actions[a as usize];
        let score = ucb.score(n.value, n.visits, c_sqrt_ln);
        if score > best_score {
            best_score = score;
            best = a;
        }
    }
    best
}

/// The visited action of highest value (ties to the more visited), if any was visited; with
/// `by_visits`, the most visited (ties to the higher value).
pub(crate) fn best<A>(actions: &[ActionNode<A>], first: u32, by_visits: bool) -> Option<u32> {
    let mut best: Option<u32> = None;
    for a in list(actions, first) {
        let n = &actions[a as usize];
        let better = match best {
            None => n.visits > 0,
            Some(b) => {
                let m = &actions[b as usize];
                n.visits > 0
                    && if by_visits {
                        n.visits > m.visits || (n.visits == m.visits && n.value > m.value)
                    } else {
                        n.value > m.value || (n.value == m.value && n.visits > m.visits)
                    }
            }
        };
        if better {
            best = Some(a);
        }
    }
    best
}

/// `(action, value, visits)` of the list at `first`.
pub(crate) fn summary<A>(actions: &[ActionNode<A>], first: u32) -> Vec<(&A, f64, u64)> {
    list(actions, first)
        .map(|a| {
            let n = &actions[a as usize];
            (&n.action, n.value, n.visits as u64)
        })
        .collect()
}

/// The index drawn by `u ∈ [0, 1)` from unnormalised `weights` summing to `total` (the last one
/// when rounding leaves `u` past the end; 0 for no weights).
pub(crate) fn pick(weights: &[f64], total: f64, u: f64) -> usize {
    let mut t = u * total;
    for (i, &w) in weights.iter().enumerate() {
        if t < w {
            return i;
        }
        t -= w;
    }
    weights.len().saturating_sub(1)
}
