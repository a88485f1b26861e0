//! The `.pomdp` reader against the grammar: every construct, and malformed input of every kind.

use barkeep_pomdp::format::{read_pomdp, read_pomdp_with, write_pomdp, Limits, ReadOptions};
use barkeep_pomdp::{PomdpError, TabularPomdp, ValueKind};

fn read(text: &str) -> TabularPomdp {
    read_pomdp(text.as_bytes(), "t.pomdp").unwrap_or_else(|e| panic!("{e}"))
}

fn errors(text: &str) -> String {
    match read_pomdp(text.as_bytes(), "t.pomdp") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e @ PomdpError::Parse(_)) => e.to_string(),
        Err(e) => panic!("not a parse error: {e}"),
    }
}

const TIGER: &str = "
# hand-written Tiger
discount: 0.95
values: reward
states: tiger-left tiger-right
actions: listen open-left open-right
observations: tiger-left tiger-right
start: uniform
T: listen identity
T: open-left uniform
T: open-right
0.5 0.5
0.5 0.5
O: listen
0.85 0.15
0.15 0.85
O: open-left uniform
O: open-right : * uniform
R: listen : * : * : * -1
R: open-left : tiger-left : * : * -100
R: open-left : tiger-right : * : * 10
R: open-right : tiger-left : * : * 10
R: open-right : tiger-right : * : * -100
";

#[test]
fn tiger_by_hand() {
    let m = read(TIGER);
    assert_eq!((m.n_states(), m.n_actions(), m.n_observations()), (2, 3, 2));
    assert_eq!(m.reward(0, 0), -1.0);
    assert_eq!(m.reward(0, 1), -100.0);
    assert_eq!(m.reward(1, 1), 10.0);
    assert_eq!(m.observation(0).get(1, 1), 0.85);
    assert_eq!(m.transition(0).get(1, 1), 1.0);
    assert_eq!(m.transition(0).get(1, 0), 0.0);
    assert!(!m.has_outcome_rewards());
    // the observation names reuse the state names: separate namespaces
    assert_eq!(m.observation_names().unwrap()[0], "tiger-left");
    let generated = barkeep_pomdp::gen::Builtin::Tiger.build().unwrap();
    assert_eq!(m.difference(&generated, 1e-12), None);
}

#[test]
fn every_construct() {
    let m = read(
        "values: cost discount: 0.9 observations: 2 actions: a b states: 4
start include: 1 3
T: * : * reset          # every row to the start belief ...
T: a identity           # ... then a's matrix to the identity
T: b : 0 : * 0.0        # erase row 0 of b ...
T: b : 0 : 2 1          # ... and send 0 to 2
T: b : 3 uniform
O: * : * : * 0.5
O: b : 2 : 0 1.0        # later lines win
O: b : 2 : 1 0
R: * : * : * : * 1
R: b : 0 : * : * 5      # overrides the wildcard for (b, 0)
R: * : 0 : 2 : 1 7      # and a later, more specific line wins again
R: a : 1 : 2            # a row over observations
3 4
R: a : 2                # a whole (s', o) matrix
1 1
1 1
2 3
1 1
",
    );
    assert_eq!(m.value_kind(), ValueKind::Cost);
    assert_eq!(m.initial_belief(), &[0.0, 0.5, 0.0, 0.5]);
    let (a, b) = (0, 1);
    for s in 0..4 {
        assert_eq!(m.transition(a).get(s, s), 1.0);
    }
    assert_eq!(m.transition(b).get(0, 2), 1.0);
    assert_eq!(m.transition(b).row_sum(0), 1.0);
    assert_eq!(m.transition(b).get(1, 1), 0.5);
    assert_eq!(m.transition(b).get(1, 3), 0.5);
    assert_eq!(m.transition(b).get(3, 0), 0.25);
    assert_eq!(m.observation(b).get(2, 0), 1.0);
    assert_eq!(m.observation(b).get(2, 1), 0.0);
    assert_eq!(m.observation(a).get(2, 1), 0.5);
    // costs are negated for maximisation
    assert_eq!(m.reward(3, a), -1.0);
    // (b, 0) goes to 2 and observes 0 only: cost 5 (the `R: * : 0 : 2 : 1` line needs o = 1)
    assert_eq!(m.reward(0, b), -5.0);
    // (a, 0) stays in 0: cost 1
    assert_eq!(m.reward(0, a), -1.0);
    // (a, 1) stays in 1, the row `3 4` is for s' = 2 only: cost 1
    assert_eq!(m.reward(1, a), -1.0);
    // (a, 2) stays in 2 and observes 0 or 1 equally: the matrix row for s' = 2 is `2 3`
    assert_eq!(m.reward(2, a), -2.5);
    assert_eq!(m.outcome_reward(2, a, 2, 1), -3.0);
    assert!(m.has_outcome_rewards());
    // writing keeps the cost convention and reads back equal
    let text = write_pomdp(&m);
    assert!(text.contains("values: cost"));
    assert_eq!(read(&text), m);
}

#[test]
fn start_forms() {
    let head = "discount: 1 values: reward states: s0 s1 s2 actions: 1 observations: 1\n";
    let tail = "T: * identity O: * uniform\n";
    let b = |start: &str| {
        read(&format!("{head}{start}\n{tail}"))
            .initial_belief()
            .to_vec()
    };
    assert_eq!(b(""), vec![1.0 / 3.0; 3]);
    assert_eq!(b("start: uniform"), vec![1.0 / 3.0; 3]);
    assert_eq!(b("start: s2"), vec![0.0, 0.0, 1.0]);
    assert_eq!(b("start: 0.25 0.25 0.5"), vec![0.25, 0.25, 0.5]);
    assert_eq!(b("start include: s0 2"), vec![0.5, 0.0, 0.5]);
    assert_eq!(b("start exclude: s1"), vec![0.5, 0.0, 0.5]);
    assert_eq!(b("start include: *"), vec![1.0 / 3.0; 3]);
    let e = errors(&format!("{head}start: 2\n{tail}"));
    assert!(e.contains("start include: 2"), "{e}");
    assert!(errors(&format!("{head}start exclude: *\n{tail}")).contains("leaves no state"));
    assert!(errors(&format!("{head}start: 0.5 0.5 0.5\n{tail}")).contains("sums to 1.5"));
    assert!(errors(&format!("{head}start: reset\n{tail}")).contains("`reset`"));
}

#[test]
fn numbers_tokens_and_layout() {
    // numbers split over lines, a head and its numbers on one line, `1.` and exponents
    let m = read("discount: 9.5e-1 values: reward states: 2 actions: 1 observations: 1 T: 0 1. 0e0\n0\n1 O: 0 uniform R: 0 : 0 : * : * -2.5E+1");
    assert_eq!(m.discount(), 0.95);
    assert_eq!(m.reward(0, 0), -25.0);
    assert_eq!(m.transition(0).get(0, 0), 1.0);
}

fn located(text: &str, line: u32, needle: &str) {
    let e = errors(text);
    assert!(
        e.contains(&format!("t.pomdp:{line}:")) && e.contains(needle),
        "expected line {line} and {needle:?} in:\n{e}"
    );
}

const HEAD: &str = "discount: 0.9\nvalues: reward\nstates: x y\nactions: go\nobservations: o p\n";

#[test]
fn malformed_inputs_are_located() {
    let ok_tail = "T: go identity\nO: go uniform\n";
    located(
        "discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 identity\n",
        5,
        "lacks `values:`",
    );
    located(
        "values: rewards\n",
        1,
        "expected `reward` or `cost`, found the name `rewards`",
    );
    located("discount: 1.5\n", 1, "discount must be in [0, 1]");
    located("discount: 0.9 values: reward states: 0\n", 1, "at least 1");
    located(
        "discount: 0.9 values: reward states: a b a\n",
        1,
        "declared twice",
    );
    located(
        "discount: 0.9 values: reward states: a 3\n",
        1,
        "names only",
    );
    located(
        "discount: 0.9 values: reward states: 2 actions: 1\nT: 0 identity\n",
        2,
        "MDP",
    );
    located(&format!("{HEAD}discount: 0.9\n"), 6, "given twice");
    located(
        &format!("{HEAD}{ok_tail}T: go : z : x 1\n"),
        8,
        "unknown state `z`",
    );
    located(
        &format!("{HEAD}{ok_tail}T: stay : x : x 1\n"),
        8,
        "unknown action `stay`",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : 5 : x 1\n"),
        8,
        "out of range",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x : x 1.5\n"),
        8,
        "must be in [0, 1]",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x : x 2\n"),
        8,
        "must be in [0, 1]",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x : x -0.0\n"),
        8,
        "no sign",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x 1 0 0\n"),
        8,
        "too many entries",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go\n1 0 0\n"),
        9,
        "too few entries",
    );
    located(
        &format!("{HEAD}{ok_tail}O: go : x identity\n"),
        8,
        "not valid in an observation",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x identity\n"),
        8,
        "only valid for a whole transition matrix",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go reset\n"),
        8,
        "only valid in a transition row",
    );
    located(&format!("{HEAD}{ok_tail}R: go 1 2\n"), 8, "for MDPs");
    located(
        &format!("{HEAD}{ok_tail}R: go : x : y : o\n"),
        9,
        "too few entries for a single reward",
    );
    located(&format!("{HEAD}{ok_tail}start: x\n"), 8, "must come before");
    located(
        &format!("{HEAD}{ok_tail}Q: go\n"),
        8,
        "expected `T:`, `O:` or `R:`",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x : x .5\n"),
        8,
        "illegal character '.'",
    );
    located(
        &format!("{HEAD}{ok_tail}T: go : x : x 0.5\n"),
        8,
        "sums to 0.5",
    );
    located(&format!("{HEAD}T: go identity\n"), 7, "never given");
    located(
        &format!("{HEAD}{ok_tail}T go : x : x 1\n"),
        8,
        "expected `:`",
    );
    // several problems are all reported, in file order
    let e = errors(&format!(
        "{HEAD}{ok_tail}T: go : z : x 1\nO: go : x : q 1\n"
    ));
    assert!(
        e.contains("t.pomdp:8:") && e.contains("t.pomdp:9:") && e.find(":8:") < e.find(":9:"),
        "{e}"
    );
    // a file of binary junk is refused without a panic
    assert!(read_pomdp(&[0xff, 0x00, 0x80, b'T', b':'], "bin").is_err());
    assert!(read_pomdp(b"", "empty").is_err());
}

#[test]
fn huge_declared_sizes_are_refused_before_allocation() {
    let e = errors(
        "discount: 0.9 values: reward states: 100000000000000000000 actions: 1 observations: 1",
    );
    assert!(e.contains("too large to count"), "{e}");
    let e = errors("discount: 0.9 values: reward states: 16000000 actions: 1000 observations: 1");
    assert!(e.contains("too large"), "{e}");
    // a uniform matrix that would hold more entries than the limit allows
    let opts = ReadOptions {
        limits: Limits {
            max_entries: 1000,
            ..Limits::default()
        },
        ..ReadOptions::default()
    };
    let text = "discount: 0.9 values: reward states: 100 actions: 1 observations: 1 T: 0 uniform O: 0 uniform";
    let e = read_pomdp_with(text.as_bytes(), "big", &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than 1000 non-zero entries"), "{e}");
}

#[test]
fn writer_round_trips_generated_models() {
    for b in [
        barkeep_pomdp::gen::Builtin::Tiger,
        barkeep_pomdp::gen::Builtin::Tag,
        barkeep_pomdp::gen::Builtin::RockSample(4, 4),
    ] {
        let m = b.build().unwrap();
        let text = write_pomdp(&m);
        assert_eq!(read(&text), m, "{b:?}");
    }
}

#[test]
fn the_byte_estimate_refuses_models_beyond_the_memory_budget() {
    // 120 bytes, inside every count limit, about 12 GB to read: refused by a 1 GB budget, first
    // at the preamble (the rows alone), then at the entries, before anything is allocated
    let opts = |mb: u64| ReadOptions {
        limits: Limits {
            max_bytes: mb * 1_000_000,
            ..Limits::default()
        },
        ..ReadOptions::default()
    };
    let text = "discount: 0.95\nvalues: reward\nstates: 16777216\nactions: 2\nobservations: 2\nT: * identity\nO: * uniform\nR: * : * : * : * 1\n";
    let e = read_pomdp_with(text.as_bytes(), "big", &opts(1000))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("too large") && e.contains("memory budget"),
        "{e}"
    );
    let e = read_pomdp_with(text.as_bytes(), "big", &opts(6000))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("big:6:") && e.contains("non-zero entries so far"),
        "{e}"
    );
    assert!(Limits::estimate_bytes(16_777_216, 2, 100_663_296) > 8_900_000_000);
}

#[test]
fn preamble_messages_name_the_real_problem() {
    // an illegal character in a state list is named, not reported as a missing `actions:`
    let e = errors("discount: 0.9\nvalues: reward\nstates: a b$c\nactions: 2\nobservations: 2\n");
    assert!(
        e.contains("3:12") && e.contains("illegal character '$'"),
        "{e}"
    );
    assert!(!e.contains("lacks"), "{e}");
    // a bad discount is one problem, not two
    let e = errors("discount: 1.5\nvalues: reward\nstates: 2\nactions: 2\nobservations: 2\n");
    assert!(
        e.contains("must be in [0, 1]") && !e.contains("lacks"),
        "{e}"
    );
    // a count past 64 bits is not shown as 18446744073709551615
    let e = errors("discount: 0.9\nvalues: reward\nstates: 2\nactions: 99999999999999999999\nobservations: 2\n");
    assert!(
        e.contains("too large to count") && !e.contains("18446744073709551615"),
        "{e}"
    );
}
