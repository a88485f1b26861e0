//! Property tests: on random models, no solver's raw lower bound ever exceeds its raw upper
//! bound, at any iteration; and on two-state models, whose exact value function an independent
//! method computes (value iteration over the upper envelope of lines, pruned exactly), the raw
//! bounds bracket the exact optimum at every iteration.

mod common;

use barkeep_pomdp::gen::random::random_pomdp;
use barkeep_pomdp_solvers::executor::{run, StopConditions};
use barkeep_pomdp_solvers::executor::{Observer, Progress};
use barkeep_pomdp_solvers::pbvi::{Pbvi, PbviConfig};
use barkeep_pomdp_solvers::perseus::{Perseus, PerseusConfig};
use barkeep_pomdp_solvers::sarsop::{Sarsop, SarsopConfig};
use barkeep_pomdp_solvers::Solver;
use common::{envelope, exact_value, Ordered};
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
