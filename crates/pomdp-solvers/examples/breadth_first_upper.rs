//! Whether other points lower SARSOP's upper bound further: both bounds grown by a prioritised
//! breadth-first search over the reachable beliefs (GapMin's way of choosing them, Poupart, Kim
//! & Kim 2011) instead of SARSOP's trials. From SARSOP's initial bounds, the queued belief of
//! largest `w · (U(b) − L(b))` is backed up in both bounds and added as a point, and its
//! posteriors under the upper bound's best action are queued with the reach `w · γ · p(o)` (the
//! root's is 1). Every time the points double, and when the queue runs out, both bounds are
//! backed up again at all of them, newest first (where GapMin solves an augmented POMDP). The root's bounds are printed as they
//! move, beside the CPU time:
//! `cargo run --release -p barkeep-pomdp-solvers --example breadth_first_upper -- [rocksample_4_4|FILE] [seconds] [lp]`
//! (with `lp`, each sweep's posteriors are valued by LP interpolation).

use std::collections::{BinaryHeap, HashSet};

use barkeep_pomdp::bounds::Cancel;
use barkeep_pomdp::format::read_pomdp_file;
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::belief::{SparseBelief, Workspace};
use barkeep_pomdp_solvers::lower::LowerBound;
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::upper::UpperBound;

/// The process's CPU time so far, in seconds.
fn cpu_seconds() -> f64 {
    cpu_time::ProcessTime::now().as_duration().as_secs_f64()
}

/// A queued belief: its priority, its reach, and the order it was queued in (older first on
/// ties).
struct Queued {
    priority: f64,
    weight: f64,
    order: u64,
    b: SparseBelief,
}

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == std::cmp::Ordering::Equal
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.priority
            .total_cmp(&other.priority)
            .then(other.order.cmp(&self.order))
    }
}

/// Backs up both bounds at `b` (the upper bound's posteriors by the sawtooth, or by LP), keeping
/// what improves them. Returns the successors and the upper bound's best action.
fn backup(
    m: &TabularPomdp,
    ws: &mut Workspace,
    u: &mut UpperBound,
    l: &mut LowerBound,
    b: &SparseBelief,
    lp: bool,
) -> (Vec<barkeep_pomdp_solvers::belief::Successors>, usize) {
    let succ = ws.all_successors(m, b);
    let lb = l.backup(m, b, &succ);
    if lb.value > lb.before + 1e-12 {
        l.add(lb.alpha);
    }
    let values = if lp {
        u.child_values_lp(&succ, Cancel::NEVER)
    } else {
        u.child_values(&succ)
    };
    let q = UpperBound::q_from(m, b, &succ, &values);
    let a = (0..q.len()).fold(0, |best, a| if q[a] > q[best] { a } else { best });
    if q[a] < u.value(b) {
        u.update(b, q[a]);
    }
    (succ, a)
}

/// Backs up both bounds at every point, newest first, until the CPU clock reaches `deadline`.
fn sweep(
    m: &TabularPomdp,
    ws: &mut Workspace,
    u: &mut UpperBound,
    l: &mut LowerBound,
    points: &[SparseBelief],
    lp: bool,
    deadline: f64,
) {
    for b in points.iter().rev() {
        if cpu_seconds() >= deadline {
            break;
        }
        backup(m, ws, u, l, b, lp);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("rocksample_4_4", String::as_str);
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let lp = args.get(3).is_some_and(|s| s == "lp");
    let m = match Builtin::from_name(name) {
        Some(b) => b.build().expect("model"),
        None => read_pomdp_file(name).expect("model"),
    };
    let start = cpu_seconds();
    let s = Sarsop::new(&m, SarsopConfig::default()).expect("solver");
    let mut u = s.upper_bound().clone();
    drop(s);
    let mut l = LowerBound::from_blind(&m).expect("lower bound");
    let mut ws = Workspace::new(&m);
    let b0 = SparseBelief::from_dense(m.initial_belief());
    println!(
        "initial bounds at the root {:.4} / {:.4} ({:.1} CPU-s)",
        l.value(&b0),
        u.value(&b0),
        cpu_seconds() - start
    );
    let g = m.discount();
    let mut queue = BinaryHeap::new();
    let mut seen: HashSet<u64> = HashSet::new();
    let mut points: Vec<SparseBelief> = Vec::new();
    let mut order = 0u64;
    queue.push(Queued {
        priority: f64::INFINITY,
        weight: 1.0,
        order,
        b: b0.clone(),
    });
    let mut next_sweep = 64;
    while cpu_seconds() - start < secs {
        let Some(Queued { weight, b, .. }) = queue.pop() else {
            break;
        };
        if !seen.insert(b.exact_hash()) {
            continue;
        }
        let (succ, a) = backup(&m, &mut ws, &mut u, &mut l, &b, false);
        for (_, p, post) in &succ[a].items {
            order += 1;
            let w = weight * g * p;
            queue.push(Queued {
                priority: w * (u.value(post) - l.value(post)),
                weight: w,
                order,
                b: post.clone(),
            });
        }
        points.push(b);
        if points.len() >= next_sweep {
            sweep(&m, &mut ws, &mut u, &mut l, &points, lp, start + secs);
            println!(
                "{:>8} points, queue {:>8}, reach {:.2e}: root {:.4} / {:.4} ({:.1} CPU-s)",
                points.len(),
                queue.len(),
                weight,
                l.value(&b0),
                u.value(&b0),
                cpu_seconds() - start
            );
            next_sweep *= 2;
        }
    }
    // the queue ran out: the points since the last sweep are backed up once more
    if points.len() < next_sweep {
        sweep(&m, &mut ws, &mut u, &mut l, &points, lp, start + secs);
    }
    println!(
        "final: {} points, root {:.4} / {:.4} ({:.1} CPU-s)",
        points.len(),
        l.value(&b0),
        u.value(&b0),
        cpu_seconds() - start
    );
}
