//! What the solver tests share.
#![allow(dead_code)]

use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::executor::{Observer, Progress};
use barkeep_pomdp_solvers::{Result, Solver};

/// Checks lower ≤ upper after every iteration, and counts the iterations.
pub struct Ordered(pub u64);

impl Observer for Ordered {
    fn observe(&mut self, p: &Progress, _: &dyn Solver, _: bool) -> Result<()> {
        assert!(
            p.stats.lower <= p.stats.upper + 1e-9,
            "iteration {}: lower {} > upper {}",
            p.iteration,
            p.stats.lower,
            p.stats.upper
        );
        self.0 += 1;
        Ok(())
    }
}

/// `../shared/benchmarks` beside the project (or `$BARKEEP_BENCHMARKS`), or `None` with a clear
/// note on stderr that the calling test skipped.
#[allow(dead_code)]
pub fn shared_benchmarks(test: &str) -> Option<std::path::PathBuf> {
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED {test}: {} is absent (set BARKEEP_BENCHMARKS to the folder of shared benchmark models)", dir.display());
        None
    }
}

/// The lines of the upper envelope over beliefs `(1 − p, p)`, `p ∈ [0, 1]`, of two-state vectors.
pub fn envelope(mut v: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    // a line a + m p with a = α(0), m = α(1) − α(0); sort by slope, then by intercept
    v.sort_by(|x, y| {
        let (mx, my) = (x[1] - x[0], y[1] - y[0]);
        mx.total_cmp(&my).then(x[0].total_cmp(&y[0]))
    });
    // equal slopes: keep the highest
    let mut lines: Vec<[f64; 2]> = Vec::new();
    for x in v {
        if let Some(last) = lines.last_mut() {
            // slopes equal up to rounding: the higher line stays (whichever sorted first)
            if ((last[1] - last[0]) - (x[1] - x[0])).abs() < 1e-12 {
                if x[0] > last[0] {
                    *last = x;
                }
                continue;
            }
        }
        lines.push(x);
    }
    let at = |l: &[f64; 2], p: f64| l[0] + (l[1] - l[0]) * p;
    let cross = |l: &[f64; 2], k: &[f64; 2]| {
        // where l and k meet (k has the larger slope)
        (l[0] - k[0]) / ((k[1] - k[0]) - (l[1] - l[0]))
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for x in lines {
        while hull.len() >= 2 {
            let (l1, l2) = (&hull[hull.len() - 2], &hull[hull.len() - 1]);
            if cross(l1, &x) <= cross(l1, l2) {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(x);
    }
    // keep the lines that are on top somewhere in [0, 1]
    let n = hull.len();
    (0..n)
        .filter(|&i| {
            let lo = if i == 0 {
                f64::NEG_INFINITY
            } else {
                cross(&hull[i - 1], &hull[i])
            };
            let hi = if i + 1 == n {
                f64::INFINITY
            } else {
                cross(&hull[i], &hull[i + 1])
            };
            hi >= 0.0 && lo <= 1.0 && hi >= lo
        })
        .map(|i| hull[i])
        .filter(|l| at(l, 0.0).is_finite())
        .collect()
}

/// The most lines the exact method keeps before it gives up on a model (its cross-sums square
/// the count; a few random models need thousands).
pub const MAX_LINES: usize = 600;

/// The optimal value at the initial belief of a two-state model, by exact value iteration with
/// incremental pruning, to within `1e-9`; `None` when its envelope passes [`MAX_LINES`].
pub fn exact_value(m: &TabularPomdp) -> Option<f64> {
    let g = m.discount();
    let rmax = (0..m.n_actions())
        .flat_map(|a| {
            m.reward_vector(a)
                .iter()
                .map(|r| r.abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max);
    let mut gamma: Vec<[f64; 2]> = vec![[0.0, 0.0]];
    let mut error = rmax / (1.0 - g);
    while error > 1e-10 {
        let mut next = Vec::new();
        for a in 0..m.n_actions() {
            let r = m.reward_vector(a);
            // the cross-sum over observations, pruned after each
            let mut sum: Vec<[f64; 2]> = vec![[r[0], r[1]]];
            for o in 0..m.n_observations() {
                let proj: Vec<[f64; 2]> = gamma
                    .iter()
                    .map(|alpha| {
                        let mut out = [0.0; 2];
                        for (s, x) in out.iter_mut().enumerate() {
                            let (cols, vals) = m.transition(a).row(s);
                            for (&s2, &t) in cols.iter().zip(vals) {
                                let (oc, ov) = m.observation(a).row(s2 as usize);
                                let p: f64 = oc
                                    .iter()
                                    .zip(ov)
                                    .filter(|(&c, _)| c as usize == o)
                                    .map(|(_, &v)| v)
                                    .sum();
                                *x += g * t * p * alpha[s2 as usize];
                            }
                        }
                        out
                    })
                    .collect();
                let mut crossed = Vec::with_capacity(sum.len() * proj.len());
                for x in &sum {
                    for y in &proj {
                        crossed.push([x[0] + y[0], x[1] + y[1]]);
                    }
                }
                sum = envelope(crossed);
                if sum.len() > MAX_LINES {
                    return None;
                }
            }
            next.extend(sum);
        }
        gamma = envelope(next);
        error *= g;
    }
    let b = m.initial_belief();
    Some(
        gamma
            .iter()
            .map(|a| a[0] * b[0] + a[1] * b[1])
            .fold(f64::NEG_INFINITY, f64::max),
    )
}
