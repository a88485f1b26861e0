//! Property test: on random models, no solver's lower bound ever exceeds its upper bound, at any
//! iteration.

mod common;

use barkeep_pomdp::gen::random::random_pomdp;
use barkeep_pomdp_solvers::executor::{run, StopConditions};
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
