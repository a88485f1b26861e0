//! Property tests: on random models, no solver's raw lower bound ever exceeds its raw upper
//! bound, at any iteration; and on two-state models, whose exact value function an independent
//! method computes (value iteration over the upper envelope of lines, pruned exactly), the raw
//! bounds bracket the exact optimum at every iteration.

mod common;

use barkeep_pomdp::gen::random::random_pomdp;
use barkeep_pomdp::TabularPomdp;
use barkeep_pomdp_solvers::executor::{run, StopConditions};
use barkeep_pomdp_solvers::executor::{Observer, Progress};
use barkeep_pomdp_solvers::pbvi::{Pbvi, PbviConfig};
use barkeep_pomdp_solvers::perseus::{Perseus, PerseusConfig};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;
use common::Ordered;
use proptest::prelude::*;

fn check(solver: &mut dyn Solver) {
    let mut ordered = Ordered(0);
    let stop = StopConditions {
        precision: 1e-6,
        max_iterations: Some(25),
        ..Default::default()
    };
    run(solver, &stop, &mut [&mut ordered]).unwrap();
    assert!(ordered.0 > 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn lower_never_exceeds_upper(seed in any::<u64>(), ns in 2usize..12, na in 1usize..4, no in 1usize..4, discount in 0.5f64..0.97) {
        let m = random_pomdp(seed, ns, na, no, discount).unwrap();
        check(&mut Sarsop::new(&m, SarsopConfig::default()).unwrap());
        check(&mut Pbvi::new(&m, PbviConfig::default()).unwrap());
        check(&mut Perseus::new(&m, PerseusConfig::default()).unwrap());
    }
}

/// The lines of the upper envelope over beliefs `(1 − p, p)`, `p ∈ [0, 1]`, of two-state vectors.
fn envelope(mut v: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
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
const MAX_LINES: usize = 600;

/// The optimal value at the initial belief of a two-state model, by exact value iteration with
/// incremental pruning, to within `1e-9`; `None` when its envelope passes [`MAX_LINES`].
fn exact_value(m: &TabularPomdp) -> Option<f64> {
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

/// Checks at every iteration that the raw bounds bracket `exact`.
struct Brackets(f64, u64);

impl Observer for Brackets {
    fn observe(
        &mut self,
        p: &Progress,
        _: &dyn Solver,
        _: bool,
    ) -> barkeep_pomdp_solvers::Result<()> {
        let tol = 1e-7 * (1.0 + self.0.abs());
        assert!(
            p.stats.lower <= self.0 + tol && p.stats.upper >= self.0 - tol,
            "iteration {}: [{}, {}] does not hold the optimum {}",
            p.iteration,
            p.stats.lower,
            p.stats.upper,
            self.0
        );
        self.1 += 1;
        Ok(())
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn raw_bounds_bracket_the_exact_optimum(seed in any::<u64>(), na in 1usize..4, no in 1usize..4, discount in 0.5f64..0.9) {
        let m = random_pomdp(seed, 2, na, no, discount).unwrap();
        let exact = exact_value(&m);
        prop_assume!(exact.is_some());
        let exact = exact.unwrap();
        let stop = StopConditions {
            precision: 1e-9,
            max_iterations: Some(40),
            ..Default::default()
        };
        let solvers: Vec<Box<dyn Solver>> = vec![
            Box::new(Sarsop::new(&m, SarsopConfig::default()).unwrap()),
            Box::new(Pbvi::new(&m, PbviConfig::default()).unwrap()),
            Box::new(Perseus::new(&m, PerseusConfig::default()).unwrap()),
        ];
        for mut s in solvers {
            let mut check = Brackets(exact, 0);
            run(s.as_mut(), &stop, &mut [&mut check]).unwrap();
            prop_assert!(check.1 > 0);
        }
    }
}

#[test]
fn the_envelope_keeps_every_line_on_top() {
    // against the plain maximum on a fine grid, with slopes equal up to rounding among them
    let mut x = 7u64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % 1000) as f64 / 100.0 - 5.0
    };
    for trial in 0..300 {
        let mut v: Vec<[f64; 2]> = (0..(trial % 9 + 2)).map(|_| [next(), next()]).collect();
        // a near twin: the same slope but for rounding, higher or lower
        let t = v[0];
        v.push([
            t[0] + 0.3 * (trial % 3) as f64 - 0.3,
            t[1] + 0.3 * (trial % 3) as f64 - 0.3 + 1e-16,
        ]);
        let e = envelope(v.clone());
        for k in 0..=1000 {
            let p = k as f64 / 1000.0;
            let f = |l: &[f64; 2]| l[0] * (1.0 - p) + l[1] * p;
            let full = v.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
            let kept = e.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
            assert!(
                (full - kept).abs() < 1e-9,
                "trial {trial}, p {p}: {full} vs {kept}"
            );
        }
    }
}

#[test]
fn the_exact_reference_is_right_on_tiger() {
    // Tiger has two states: its optimum at the uniform belief is 19.3713 (pomdp-solve)
    let m = barkeep_pomdp::gen::Builtin::Tiger.build().unwrap();
    let v = exact_value(&m).unwrap();
    assert!((v - 19.3713).abs() < 1e-3, "{v}");
}
