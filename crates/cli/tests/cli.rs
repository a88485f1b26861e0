//! The `barkeep` binary as users' scripts call it: output forms and exit codes.

use std::path::PathBuf;
use std::process::{Command, Output};

fn barkeep(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_barkeep"))
        .args(args)
        .output()
        .expect("run barkeep")
}

fn ok(args: &[&str]) -> String {
    let o = barkeep(args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// Runs a failing command; returns its stderr after checking the exit code.
fn fails(args: &[&str], code: i32) -> String {
    let o = barkeep(args);
    assert_eq!(
        o.status.code(),
        Some(code),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(!err.trim().is_empty());
    err
}

/// A test's own scratch directory, removed when the test ends (pass or fail).
struct Scratch(tempfile::TempDir);

impl Scratch {
    fn new() -> Self {
        Scratch(
            tempfile::Builder::new()
                .prefix("barkeep-cli-")
                .tempdir()
                .unwrap(),
        )
    }

    /// The path of `name` in the directory.
    fn file(&self, name: &str) -> PathBuf {
        self.0.path().join(name)
    }
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn info_json_keys() {
    let v = json(&ok(&["info", "tag", "--json"]));
    assert_eq!(v["states"], 870);
    assert_eq!(v["actions"], 5);
    assert_eq!(v["observations"], 30);
    assert_eq!(v["discount"], 0.95);
    assert_eq!(v["values"], "reward");
    // the robot's cell is observed: 29 cells (and the tagged state)
    assert_eq!(v["observed_classes"], 30);
    assert_eq!(v["largest_class"], 29);
    let v = json(&ok(&["info", "tiger", "--json"]));
    assert_eq!(v["observed_classes"], 0);
}

#[test]
fn gen_writes_a_readable_file() {
    let scratch = Scratch::new();
    let f = scratch.file("rs.pomdp");
    ok(&["gen", "rocksample", "4", "4", "-o", f.to_str().unwrap()]);
    let v = json(&ok(&["info", f.to_str().unwrap(), "--json"]));
    assert_eq!(v["states"], 257);
    assert_eq!(v["actions"], 9);
    let text = ok(&["gen", "tiger"]);
    assert!(text.contains("states: tiger-left tiger-right"));
    fails(&["gen", "rocksample", "4"], 2);
    fails(&["gen", "tiger", "3"], 2);
    fails(&["gen", "chess"], 2);
}

/// A tiger behind one of two doors, heard well from the left cell and poorly from the right; the
/// robot's cell is fully observed and walking moves it with probability 0.8 (so only its
/// observation tells where it is). APPL 0.96's pomdpsol solves it to 28.6275 (precision 1e-4).
const CORRIDOR: &str = r#"<?xml version="1.0"?>
<pomdpx version="0.1" id="corridor">
<Discount>0.95</Discount>
<Variable>
<StateVar vnamePrev="pos_0" vnameCurr="pos_1" fullyObs="true"><ValueEnum>left right</ValueEnum></StateVar>
<StateVar vnamePrev="tiger_0" vnameCurr="tiger_1" fullyObs="false"><ValueEnum>tl tr</ValueEnum></StateVar>
<ObsVar vname="hear"><ValueEnum>hl hr</ValueEnum></ObsVar>
<ActionVar vname="act"><ValueEnum>listen open-left open-right walk</ValueEnum></ActionVar>
<RewardVar vname="r"/>
</Variable>
<InitialStateBelief>
<CondProb><Var>pos_0</Var><Parent>null</Parent><Parameter type="TBL"><Entry><Instance>-</Instance><ProbTable>0 1</ProbTable></Entry></Parameter></CondProb>
<CondProb><Var>tiger_0</Var><Parent>null</Parent><Parameter type="TBL"><Entry><Instance>-</Instance><ProbTable>uniform</ProbTable></Entry></Parameter></CondProb>
</InitialStateBelief>
<StateTransitionFunction>
<CondProb><Var>pos_1</Var><Parent>act pos_0</Parent><Parameter type="TBL">
<Entry><Instance>* - -</Instance><ProbTable>identity</ProbTable></Entry>
<Entry><Instance>walk - -</Instance><ProbTable>0.2 0.8 0.8 0.2</ProbTable></Entry>
</Parameter></CondProb>
<CondProb><Var>tiger_1</Var><Parent>act tiger_0</Parent><Parameter type="TBL">
<Entry><Instance>* - -</Instance><ProbTable>identity</ProbTable></Entry>
<Entry><Instance>open-left * *</Instance><ProbTable>0.5</ProbTable></Entry>
<Entry><Instance>open-right * *</Instance><ProbTable>0.5</ProbTable></Entry>
</Parameter></CondProb>
</StateTransitionFunction>
<ObsFunction>
<CondProb><Var>hear</Var><Parent>act pos_1 tiger_1</Parent><Parameter type="TBL">
<Entry><Instance>* * * *</Instance><ProbTable>0.5</ProbTable></Entry>
<Entry><Instance>listen left - -</Instance><ProbTable>0.9 0.1 0.1 0.9</ProbTable></Entry>
<Entry><Instance>listen right - -</Instance><ProbTable>0.6 0.4 0.4 0.6</ProbTable></Entry>
</Parameter></CondProb>
</ObsFunction>
<RewardFunction>
<Func><Var>r</Var><Parent>act tiger_0</Parent><Parameter type="TBL">
<Entry><Instance>listen *</Instance><ValueTable>-1</ValueTable></Entry>
<Entry><Instance>walk *</Instance><ValueTable>-2</ValueTable></Entry>
<Entry><Instance>open-left -</Instance><ValueTable>-100 10</ValueTable></Entry>
<Entry><Instance>open-right -</Instance><ValueTable>10 -100</ValueTable></Entry>
</Parameter></Func>
</RewardFunction>
</pomdpx>
"#;

#[test]
fn a_pomdpx_models_policy_is_written_factored_as_appl_writes_it_and_is_worth_its_bound() {
    let scratch = Scratch::new();
    let model = scratch.file("corridor.pomdpx");
    std::fs::write(&model, CORRIDOR).unwrap();
    let (model, policy, report) = (
        model.to_str().unwrap().to_string(),
        scratch.file("corridor.policy"),
        scratch.file("corridor.json"),
    );
    let (policy, report) = (policy.to_str().unwrap(), report.to_str().unwrap());
    let solve = |form: &str, out: &str| {
        ok(&[
            "solve",
            &model,
            "--algo",
            "sarsop",
            "--precision",
            "1e-4",
            "-o",
            out,
            "--report",
            report,
            "--policy-form",
            form,
            "--quiet",
        ])
    };
    let info = json(&ok(&["info", &model, "--json"]));
    assert_eq!(
        (
            info["declared_observed_values"].as_u64(),
            info["declared_hidden_values"].as_u64(),
            info["observations"].as_u64()
        ),
        (Some(2), Some(2), Some(4))
    );
    solve("auto", policy);
    let r = json(&std::fs::read_to_string(report).unwrap());
    assert_eq!(r["policy_form"], "factored");
    let lower = r["lower_bound"].as_f64().unwrap();
    // the value APPL's pomdpsol finds: the robot's cell is seen at every step
    assert!((lower - 28.6275).abs() < 1e-3, "{lower}");
    let text = std::fs::read_to_string(policy).unwrap();
    assert!(
        text.contains(r#"vectorLength="2" numObsValue="2""#),
        "{text}"
    );
    let eval = |p: &str| {
        json(&ok(&[
            "eval",
            &model,
            "--policy",
            p,
            "--sim-num",
            "2000",
            "--seed",
            "1",
            "--json",
        ]))
    };
    let e = eval(policy);
    let ci = [
        e["ci95"][0].as_f64().unwrap(),
        e["ci95"][1].as_f64().unwrap(),
    ];
    assert!(ci[0] <= lower && lower <= ci[1], "{ci:?} against {lower}");
    // the flat form on request: the same policy, four values per vector
    let flat = scratch.file("corridor-flat.policy");
    let flat = flat.to_str().unwrap();
    solve("flat", flat);
    let text = std::fs::read_to_string(flat).unwrap();
    assert!(text.contains(r#"vectorLength="4" numObsValue="1""#));
    assert_eq!(eval(flat)["mean"], e["mean"]);
    // a model without fully observed variables can have neither
    let m = fails(
        &[
            "solve",
            "tiger",
            "--algo",
            "sarsop",
            "--policy-form",
            "factored",
            "-o",
            flat,
        ],
        2,
    );
    assert!(m.contains("fully observed"), "{m}");
    let m = fails(&["eval", "tiger", "--policy", policy], 2);
    assert!(m.contains("numObsValue=2"), "{m}");
}

#[test]
fn the_built_in_twins_declare_their_parts_and_solve_to_factored_policies() {
    let scratch = Scratch::new();
    let info = json(&ok(&["info", "rocksample_4_4_momdp", "--json"]));
    assert_eq!(
        (
            info["states"].as_u64(),
            info["observations"].as_u64(),
            info["declared_observed_values"].as_u64(),
            info["declared_hidden_values"].as_u64()
        ),
        (Some(272), Some(33), Some(17), Some(16))
    );
    let info = json(&ok(&["info", "tag_momdp", "--json"]));
    assert_eq!(info["declared_observed_values"].as_u64(), Some(29));
    let (policy, report) = (scratch.file("rs.policy"), scratch.file("rs.json"));
    let (policy, report) = (policy.to_str().unwrap(), report.to_str().unwrap());
    ok(&[
        "solve",
        "rocksample_4_4_momdp",
        "--algo",
        "sarsop",
        "--timeout",
        "5",
        "-o",
        policy,
        "--report",
        report,
        "--quiet",
    ]);
    let r = json(&std::fs::read_to_string(report).unwrap());
    assert_eq!(r["policy_form"], "factored");
    assert!(std::fs::read_to_string(policy)
        .unwrap()
        .contains(r#"vectorLength="16" numObsValue="17""#));
    let lower = r["lower_bound"].as_f64().unwrap();
    let e = json(&ok(&[
        "eval",
        "rocksample_4_4_momdp",
        "--policy",
        policy,
        "--sim-num",
        "2000",
        "--seed",
        "1",
        "--json",
    ]));
    let hi = e["ci95"][1].as_f64().unwrap();
    assert!(
        lower <= hi,
        "the policy's CI {} ends below its bound {lower}",
        e["ci95"]
    );
    // the flat RockSample's states do not factor: its policy cannot be read with the twin's
    let m = fails(&["eval", "rocksample_4_4", "--policy", policy], 2);
    assert!(m.contains("numObsValue=17"), "{m}");
}

#[test]
fn gen_and_convert_write_the_format_their_output_file_names() {
    // without --format the extension says which: a `.pomdp` file holds Cassandra's text and a
    // `.pomdpx` file XML, whatever the command's default for stdout; --format still wins
    let scratch = Scratch::new();
    let path = |name: &str| scratch.file(name).to_str().unwrap().to_string();
    let head = |name: &str| std::fs::read_to_string(scratch.file(name)).unwrap()[..5].to_string();
    ok(&["gen", "tiger", "-o", &path("g.pomdpx")]);
    ok(&["gen", "tiger", "-o", &path("g.pomdp")]);
    ok(&["convert", "tiger", "-o", &path("c.pomdp")]);
    ok(&["convert", "tiger", "-o", &path("c.POMDPX")]);
    ok(&["convert", "tiger", "-o", &path("c.txt")]);
    ok(&[
        "convert",
        "tiger",
        "--format",
        "pomdp",
        "-o",
        &path("f.pomdpx"),
    ]);
    assert_eq!(head("g.pomdpx"), "<?xml");
    assert_eq!(head("g.pomdp"), "# wri");
    assert_eq!(head("c.pomdp"), "# wri");
    assert_eq!(head("c.POMDPX"), "<?xml");
    assert_eq!(head("c.txt"), "<?xml");
    assert_eq!(head("f.pomdpx"), "# wri");
    assert_eq!(
        ok(&["gen", "tiger"]),
        ok(&["convert", &path("g.pomdpx"), "--format", "pomdp"])
    );
}

#[test]
fn convert_writes_pomdpx_that_reads_back_as_the_same_model() {
    let scratch = Scratch::new();
    let x = scratch.file("rs44.pomdpx");
    ok(&[
        "gen",
        "rocksample",
        "4",
        "4",
        "--format",
        "pomdpx",
        "-o",
        x.to_str().unwrap(),
    ]);
    let v = json(&ok(&["info", x.to_str().unwrap(), "--json"]));
    assert_eq!(
        (v["states"].as_u64(), v["actions"].as_u64()),
        (Some(257), Some(9))
    );
    // back to .pomdp: the same text as the generator's
    let back = ok(&["convert", x.to_str().unwrap(), "--format", "pomdp"]);
    assert_eq!(back, ok(&["gen", "rocksample", "4", "4"]));
    // the same bounds from either file
    let t = scratch.file("tiger.pomdpx");
    ok(&["convert", "tiger", "-o", t.to_str().unwrap()]);
    let solve = |m: &str, name: &str| {
        let r = scratch.file(name);
        ok(&[
            "solve",
            m,
            "--algo",
            "fib",
            "--quiet",
            "--report",
            r.to_str().unwrap(),
        ]);
        json(&std::fs::read_to_string(r).unwrap())["upper_bound"].as_f64()
    };
    let from_file = solve(t.to_str().unwrap(), "x.json");
    assert!(from_file.is_some());
    assert_eq!(from_file, solve("tiger", "t.json"));
    fails(&["convert", "no-such-model"], 2);
    // never over a directory
    fails(
        &[
            "convert",
            "tiger",
            "-o",
            std::env::temp_dir().to_str().unwrap(),
        ],
        2,
    );
}

#[test]
fn sarsops_parts_can_be_switched_off() {
    let scratch = Scratch::new();
    // without the belief tree the bounds are the same (the tree only saves work); without the
    // observed classes they are another solver's, and both are bounds
    let bounds = |name: &str, flags: &[&str]| {
        let r = scratch.file(name);
        let mut args = vec![
            "solve",
            "tag",
            "--algo",
            "sarsop",
            "--iterations",
            "40",
            "--quiet",
            "--report",
            r.to_str().unwrap(),
        ];
        args.extend_from_slice(flags);
        ok(&args);
        let v = json(&std::fs::read_to_string(r).unwrap());
        (
            v["lower_bound"].as_f64().unwrap(),
            v["upper_bound"].as_f64().unwrap(),
        )
    };
    let flat = bounds("p1.json", &["--no-observed-classes"]);
    let no_tree = bounds("p2.json", &["--no-observed-classes", "--no-belief-tree"]);
    let no_pruning = bounds("p3.json", &["--no-observed-classes", "--no-action-pruning"]);
    assert_eq!(flat, no_tree);
    assert_eq!(flat, no_pruning);
    let classes = bounds("p4.json", &[]);
    assert!(classes.0 <= classes.1 && flat.0 <= flat.1);
    // the optimum lies in both intervals
    assert!(
        classes.0 <= flat.1 && flat.0 <= classes.1,
        "{classes:?} {flat:?}"
    );
    // the binning predictor changes where trials stop: still bounds on the same optimum
    let predictor = bounds("p5.json", &["--predictor"]);
    assert!(predictor.0 <= predictor.1, "{predictor:?}");
    assert!(
        predictor.0 <= classes.1 && classes.0 <= predictor.1,
        "{predictor:?} {classes:?}"
    );
    // δ-dominance changes which vectors stay: still bounds on the same optimum
    let delta = bounds("p6.json", &["--delta-dominance", "0.1"]);
    assert!(delta.0 <= delta.1, "{delta:?}");
    assert!(
        delta.0 <= classes.1 && classes.0 <= delta.1,
        "{delta:?} {classes:?}"
    );
    // the delayed-state bound and the refined sawtooth start the upper bound lower: without them
    // it is higher after the same trials, and every run brackets the same optimum
    let plain_saw = bounds("p7.json", &["--no-refined-sawtooth"]);
    let no_delayed = bounds("p8.json", &["--no-delayed-upper"]);
    // without the rollouts of the lower bound's policy: other trials, the same optimum
    let no_rollouts = bounds("p9.json", &["--no-rollouts"]);
    assert_ne!(no_rollouts, classes, "--no-rollouts changed nothing");
    // trials that take the largest weighted gap instead of drawing: the same optimum
    let no_draws = bounds("p10.json", &["--no-observation-sampling"]);
    assert_ne!(
        no_draws, classes,
        "--no-observation-sampling changed nothing"
    );
    for b in [plain_saw, no_delayed, no_rollouts, no_draws] {
        assert!(
            b.0 <= b.1 && b.0 <= classes.1 && classes.0 <= b.1,
            "{b:?} {classes:?}"
        );
    }
    assert!(
        classes.1 < no_delayed.1,
        "delayed {classes:?}, without {no_delayed:?}"
    );
    // it learns from the belief tree, so the two cannot be asked for together
    fails(
        &["solve", "tag", "--predictor", "--no-belief-tree", "--quiet"],
        2,
    );
    fails(
        &[
            "solve",
            "tag",
            "--delta-dominance",
            "0.1",
            "--no-belief-tree",
            "--quiet",
        ],
        2,
    );
}

#[test]
fn solve_then_eval() {
    let scratch = Scratch::new();
    let policy = scratch.file("tiger.policy");
    let report = scratch.file("tiger.json");
    ok(&[
        "solve",
        "tiger",
        "--algo",
        "blind",
        "--output",
        policy.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    let r = json(&std::fs::read_to_string(&report).unwrap());
    for key in [
        "lower_bound",
        "upper_bound",
        "cpu_s",
        "wall_s",
        "termination",
    ] {
        assert!(r.get(key).is_some(), "{key} missing in {r}");
    }
    assert!(r["upper_bound"].is_null());
    assert!(r["lower_bound"].as_f64().unwrap() <= 19.3711);
    assert_eq!(r["termination"], "precision");
    ok(&[
        "solve",
        "tiger",
        "--algo",
        "qmdp",
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    let r = json(&std::fs::read_to_string(&report).unwrap());
    assert!(r["upper_bound"].as_f64().unwrap() >= 19.3721);
    assert!(r["lower_bound"].is_null());

    let p = policy.to_str().unwrap();
    let e = json(&ok(&[
        "eval",
        "tiger",
        "--policy",
        p,
        "--sim-num",
        "300",
        "--sim-len",
        "40",
        "--seed",
        "3",
        "--json",
    ]));
    for key in ["mean", "std_error", "ci95", "episodes", "steps"] {
        assert!(e.get(key).is_some(), "{key} missing in {e}");
    }
    assert_eq!(e["episodes"], 300);
    assert_eq!(e["steps"], 300 * 40);
    let (lo, hi) = (
        e["ci95"][0].as_f64().unwrap(),
        e["ci95"][1].as_f64().unwrap(),
    );
    let mean = e["mean"].as_f64().unwrap();
    assert!(lo < mean && mean < hi);
    // one episode has no spread to tell: no standard error and no CI, said so in words
    let one = &[
        "eval",
        "tiger",
        "--policy",
        p,
        "--sim-num",
        "1",
        "--seed",
        "3",
    ];
    let text = ok(one);
    assert!(
        text.contains("one episode gives no standard error or CI"),
        "{text}"
    );
    let mut with_json = one.to_vec();
    with_json.push("--json");
    let e1 = json(&ok(&with_json));
    assert!(e1["std_error"].is_null() && e1["ci95"][0].is_null(), "{e1}");
    // the blind policy listens forever: exactly -1 per step
    let expected = -(1.0 - 0.95f64.powi(40)) / 0.05;
    assert!((mean - expected).abs() < 1e-9, "{mean} vs {expected}");
    // the same seed gives the same figures
    let again = json(&ok(&[
        "eval",
        "tiger",
        "--policy",
        p,
        "--sim-num",
        "300",
        "--sim-len",
        "40",
        "--seed",
        "3",
        "--json",
    ]));
    assert_eq!(e, again);
}

#[test]
fn eval_plans_online_with_despot() {
    // the blind default policy keeps the test quick (the simulated one has its unit tests)
    let args = [
        "eval",
        "tiger",
        "--planner",
        "despot",
        "--simulations",
        "100",
        "--scenarios",
        "200",
        "--rollout",
        "uniform",
        "--sim-num",
        "12",
        "--sim-len",
        "25",
        "--seed",
        "4",
        "--json",
    ];
    let e = json(&ok(&args));
    assert_eq!(e["planner"], "despot");
    assert_eq!(e["steps"], 12 * 25);
    assert_eq!(
        (e["scenarios"].as_u64(), e["lambda"].as_f64()),
        (Some(200), Some(0.0))
    );
    // listening forever earns −14.4 over 25 discounted steps; DESPOT listens, then opens
    assert!(e["mean"].as_f64().unwrap() > -14.4, "{e}");
    // the same seed, the same returns, at one thread or two
    let one = json(&String::from_utf8(with_threads("1", &args).stdout).unwrap());
    let two = json(&String::from_utf8(with_threads("2", &args).stdout).unwrap());
    assert_eq!(one["mean"], e["mean"]);
    assert_eq!(two["ci95"], e["ci95"]);
    fails(
        &["eval", "tiger", "--planner", "despot", "--lambda", "-1"],
        2,
    );
    fails(
        &["eval", "tiger", "--planner", "despot", "--scenarios", "0"],
        2,
    );
}

#[test]
fn eval_values_a_policy_and_despot_on_the_graph_of_the_beliefs_they_reach() {
    let scratch = Scratch::new();
    let policy = scratch.file("tiger.policy");
    let policy = policy.to_str().unwrap();
    ok(&[
        "solve", "tiger", "--algo", "sarsop", "--output", policy, "--quiet",
    ]);
    // the optimal policy: listen until two readings net agree, then open; 135 steps of it are
    // worth its bound less the tail past them
    let p = json(&ok(&[
        "eval",
        "tiger",
        "--policy",
        policy,
        "--belief-graph",
        "1",
        "--json",
    ]));
    assert_eq!(p["kind"], "belief-graph");
    assert_eq!(p["planner"], "policy");
    assert_eq!(
        (p["expanded"].as_u64(), p["searches"].as_u64()),
        (Some(5), Some(5))
    );
    let v = p["lower"].as_f64().unwrap();
    assert!(
        (19.33..19.372).contains(&v) && p["upper"] == p["lower"],
        "{p}"
    );
    assert_eq!(p["nodes"][0]["counts"], serde_json::json!([1, 0, 0]));
    // DESPOT at a few trials: its draws differ, the value is below the optimum's
    let args = [
        "eval",
        "tiger",
        "--planner",
        "despot",
        "--simulations",
        "4",
        "--scenarios",
        "30",
        "--depth",
        "20",
        "--sim-len",
        "20",
        "--belief-graph",
        "40",
        "--graph-reach",
        "1e-4",
        "--seed",
        "2",
        "--json",
    ];
    let d = json(&ok(&args));
    assert_eq!(d["planner"], "despot");
    assert_eq!(d["horizon"], 20);
    assert_eq!(
        d["searches"].as_u64().unwrap(),
        40 * d["expanded"].as_u64().unwrap()
    );
    let (lo, hi) = (
        d["ci95"][0].as_f64().unwrap(),
        d["ci95"][1].as_f64().unwrap(),
    );
    assert!(
        lo <= d["lower"].as_f64().unwrap() && d["lower"].as_f64().unwrap() <= hi,
        "{d}"
    );
    assert!(d["upper"].as_f64().unwrap() < 19.372, "{d}");
    // a budget of trials: the same at one thread or two
    let one = json(&String::from_utf8(with_threads("1", &args).stdout).unwrap());
    let two = json(&String::from_utf8(with_threads("2", &args).stdout).unwrap());
    assert_eq!(one["lower"], d["lower"]);
    assert_eq!(two["ci95"], d["ci95"]);
    let human = ok(&["eval", "tiger", "--policy", policy, "--belief-graph", "1"]);
    assert!(
        human.contains("5 beliefs, 5 expanded") && human.contains("listen 1"),
        "{human}"
    );
    // POMCP decides from its particles and its tree, not from the belief alone
    let e = fails(
        &[
            "eval",
            "tiger",
            "--planner",
            "pomcp",
            "--belief-graph",
            "10",
        ],
        2,
    );
    assert!(e.contains("--belief-graph") && e.contains("despot"), "{e}");
    let e = fails(
        &[
            "eval",
            "tiger",
            "--policy",
            policy,
            "--belief-graph",
            "1",
            "--sim-num",
            "5",
        ],
        2,
    );
    assert!(e.contains("--sim-num"), "{e}");
    fails(
        &[
            "eval",
            "tiger",
            "--policy",
            policy,
            "--belief-graph",
            "1",
            "--graph-reach",
            "2",
        ],
        2,
    );
    fails(
        &["eval", "tiger", "--policy", policy, "--belief-graph", "0"],
        2,
    );
    // the graph's settings without the graph
    fails(
        &["eval", "tiger", "--policy", policy, "--graph-reach", "0.1"],
        2,
    );
    // a policy for another model is refused for its sizes, with no warning that they agree
    let e = fails(
        &[
            "eval",
            "rocksample_4_4",
            "--policy",
            policy,
            "--belief-graph",
            "1",
        ],
        2,
    );
    assert!(
        e.contains("257 states") && !e.contains("sizes agree"),
        "{e}"
    );
    fails(
        &[
            "eval",
            "lasertag",
            "--planner",
            "despot",
            "--belief-graph",
            "3",
        ],
        2,
    );
}

#[test]
fn despot_takes_a_policy_file_as_its_default_policy() {
    let scratch = Scratch::new();
    let policy = scratch.file("rs44.policy");
    let policy = policy.to_str().unwrap();
    ok(&[
        "solve",
        "rocksample_4_4",
        "--algo",
        "sarsop",
        "--precision",
        "0.5",
        "--output",
        policy,
        "--quiet",
    ]);
    let run = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "rocksample_4_4",
            "--planner",
            "despot",
            "--simulations",
            "3",
            "--scenarios",
            "100",
            "--lazy-lower",
            "--sim-num",
            "20",
            "--seed",
            "3",
            "--json",
        ];
        args.extend_from_slice(extra);
        json(&ok(&args))
    };
    let seeded = run(&["--default-policy", policy]);
    let alone = run(&[]);
    assert!(
        seeded["default_policy_vectors"].as_u64().unwrap() > 0,
        "{seeded}"
    );
    assert!(alone.get("default_policy").is_none(), "{alone}");
    // three trials a step leave DESPOT's own bounds far behind the policy's (about 18)
    let (with, without) = (
        seeded["mean"].as_f64().unwrap(),
        alone["mean"].as_f64().unwrap(),
    );
    assert!(with > 15.0 && with > without, "{with} against {without}");
    for (bad, says) in [
        (
            &[
                "eval",
                "rocksample_4_4",
                "--planner",
                "pomcp",
                "--default-policy",
                policy,
            ][..],
            "despot",
        ),
        // another model's policy: its actions are beyond Tiger's
        (
            &[
                "eval",
                "tiger",
                "--planner",
                "despot",
                "--default-policy",
                policy,
            ],
            "rs44.policy",
        ),
        (
            &[
                "eval",
                "lasertag",
                "--planner",
                "despot",
                "--default-policy",
                policy,
            ],
            "lasertag",
        ),
    ] {
        let msg = fails(bad, 2);
        assert!(msg.contains(says), "{msg}");
    }
}

#[test]
fn lasertag_runs_with_despot_and_is_refused_elsewhere() {
    let args = [
        "eval",
        "lasertag",
        "--planner",
        "despot",
        "--simulations",
        "10",
        "--scenarios",
        "40",
        "--depth",
        "20",
        "--lazy-lower",
        "--sim-num",
        "2",
        "--sim-len",
        "8",
        "--seed",
        "2",
        "--json",
    ];
    let e = json(&ok(&args));
    assert_eq!(
        (e["episodes"].as_u64(), e["lazy_lower"].as_bool()),
        (Some(2), Some(true))
    );
    // eight steps: at worst every one a failed tag (−10), at best a catch at once (+10)
    let mean = e["mean"].as_f64().unwrap();
    assert!((-80.0..=10.0).contains(&mean), "{e}");
    assert_eq!(
        json(&String::from_utf8(with_threads("1", &args).stdout).unwrap())["mean"],
        e["mean"]
    );
    for bad in [
        &["eval", "lasertag", "--planner", "pomcp"][..],
        &["eval", "lasertag", "--policy", "x.policy"],
        &["info", "lasertag"],
    ] {
        let msg = fails(bad, 2);
        assert!(
            msg.contains("lasertag") || msg.contains("LaserTag"),
            "{msg}"
        );
    }
}

#[test]
fn eval_plans_online_with_pomcp() {
    let scratch = Scratch::new();
    let args = [
        "eval",
        "tiger",
        "--planner",
        "pomcp",
        "--simulations",
        "2000",
        "--exploration",
        "300",
        "--sim-num",
        "16",
        "--sim-len",
        "25",
        "--seed",
        "4",
        "--json",
    ];
    let e = json(&ok(&args));
    for key in [
        "mean",
        "std_error",
        "ci95",
        "episodes",
        "steps",
        "planner",
        "simulations_per_step",
        "exploration",
        "depth",
        "particles",
        "simulations_per_s",
    ] {
        assert!(e.get(key).is_some(), "{key} missing in {e}");
    }
    assert_eq!(e["planner"], "pomcp");
    assert_eq!(
        (e["episodes"].as_u64(), e["depth"].as_u64()),
        (Some(16), Some(20))
    );
    assert_eq!(e["exploration"].as_f64(), Some(300.0));
    // Tiger never ends: every episode runs its 25 steps
    assert_eq!(e["steps"], 16 * 25);
    // listening forever earns -1 a step: -14.4 over 25 discounted steps; POMCP opens doors
    let mean = e["mean"].as_f64().unwrap();
    assert!(mean > -14.4, "{e}");
    // the same seed gives the same returns, at one thread or two
    let figures =
        |v: &serde_json::Value| ["mean", "std_error", "ci95", "steps"].map(|k| v[k].to_string());
    let one = json(&String::from_utf8(with_threads("1", &args).stdout).unwrap());
    let two = json(&String::from_utf8(with_threads("2", &args).stdout).unwrap());
    assert_eq!(figures(&one), figures(&e));
    assert_eq!(figures(&two), figures(&e));
    // a short run of POMCP on Tiger with `extra` flags
    let quick_as = |planner: &str, extra: &[&str]| {
        let mut args = vec![
            "eval",
            "tiger",
            "--planner",
            planner,
            "--simulations",
            "100",
            "--sim-num",
            "2",
            "--sim-len",
            "3",
            "--json",
        ];
        args.extend_from_slice(extra);
        json(&ok(&args))
    };
    let quick = |extra: &[&str]| quick_as("pomcp", extra);
    // the default exploration constant is the reward range: Tiger's 10 − (−100)
    let d = quick(&[]);
    assert_eq!(d["exploration"].as_f64(), Some(110.0));
    assert_eq!(d["rollout"], "mdp");
    // uniformly random rollouts, and a model MDP rollouts cannot serve (γ = 1)
    let u = quick(&["--rollout", "uniform"]);
    assert_eq!(u["rollout"], "uniform");
    // on RockSample 7,8 with 100 particles and uniform rollouts, rejection sampling finds no
    // particle consistent with a rock's check; the root is rebuilt from the exact belief and the
    // episodes finish (they failed with "particle depletion" before)
    let r = json(&ok(&[
        "eval",
        "rocksample_7_8",
        "--planner",
        "pomcp",
        "--simulations",
        "300",
        "--sim-num",
        "20",
        "--seed",
        "1",
        "--rollout",
        "uniform",
        "--particles",
        "100",
        "--json",
    ]));
    assert_eq!(r["episodes"], 20);
    // leaves valued by an offline bound instead of a rollout, for POMCP and POMCPOW only
    for leaf in ["mdp-value", "blind-value"] {
        assert_eq!(quick(&["--rollout", leaf])["rollout"], leaf);
        let w = quick_as("pomcpow", &["--rollout", leaf]);
        assert_eq!(w["planner"], "pomcpow");
        assert_eq!(w["rollout"], leaf);
        for (planner, needle) in [("despot", "DESPOT's leaves"), ("pft", "PFT values")] {
            let e = fails(
                &[
                    "eval",
                    "tiger",
                    "--planner",
                    planner,
                    "--rollout",
                    leaf,
                    "--sim-num",
                    "1",
                ],
                2,
            );
            assert!(e.contains(needle), "{planner} {leaf}: {e}");
        }
    }
    let undiscounted = scratch.file("undiscounted.pomdp");
    std::fs::write(
        &undiscounted,
        "discount: 1.0\nvalues: reward\nstates: 2\nactions: 2\nobservations: 2\n\
         T: * identity\nO: * uniform\nR: 0 : * : * : * 1\n",
    )
    .unwrap();
    let u = undiscounted.to_str().unwrap();
    let m = fails(&["eval", u, "--planner", "pomcp", "--sim-len", "3"], 2);
    assert!(m.contains("--rollout uniform"), "{m}");
    ok(&[
        "eval",
        u,
        "--planner",
        "pomcp",
        "--rollout",
        "uniform",
        "--simulations",
        "50",
        "--sim-num",
        "2",
        "--sim-len",
        "3",
    ]);
    // POMCPOW with its particle filter, PFT with exact beliefs and QMDP-on-the-belief leaves:
    // the same keys, the same figures at one thread or two
    for planner in ["pomcpow", "pft"] {
        let w = [
            "eval",
            "tiger",
            "--planner",
            planner,
            "--simulations",
            "300",
            "--sim-num",
            "4",
            "--sim-len",
            "10",
            "--seed",
            "2",
            "--json",
        ];
        let p1 = json(&String::from_utf8(with_threads("1", &w).stdout).unwrap());
        let p2 = json(&String::from_utf8(with_threads("2", &w).stdout).unwrap());
        assert_eq!(
            (&p1["planner"], &p1["steps"]),
            (&serde_json::json!(planner), &serde_json::json!(40))
        );
        assert_eq!(figures(&p1), figures(&p2), "{planner}");
    }
    let t = json(&ok(&[
        "eval",
        "tiger",
        "--planner",
        "pft",
        "--time-per-step",
        "0.002",
        "--sim-num",
        "2",
        "--sim-len",
        "5",
        "--json",
    ]));
    assert_eq!(t["time_per_step_s"], 0.002, "{t}");
    // a policy or a planner, never both or neither; planner settings are checked
    fails(&["eval", "tiger"], 2);
    fails(
        &[
            "eval",
            "tiger",
            "--planner",
            "pomcp",
            "--policy",
            "x.policy",
        ],
        2,
    );
    let m = fails(
        &["eval", "tiger", "--planner", "pomcp", "--simulations", "0"],
        2,
    );
    assert!(m.contains("--simulations") && m.contains("1..="), "{m}");
    let m = fails(
        &["eval", "tiger", "--planner", "pomcp", "--exploration=-1"],
        2,
    );
    assert!(m.contains("exploration"), "{m}");
}

#[test]
fn bad_input_exits_2_with_a_located_message() {
    let scratch = Scratch::new();
    let f = scratch.file("bad.pomdp");
    std::fs::write(
        &f,
        "discount: 0.9\nvalues: reward\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 7 1\n",
    )
    .unwrap();
    let err = fails(&["info", f.to_str().unwrap()], 2);
    assert!(
        err.contains("bad.pomdp:6:") && err.contains("out of range"),
        "{err}"
    );
    fails(&["info", "/no/such/file.pomdp"], 2);
    let p = scratch.file("bad.policy");
    std::fs::write(&p, "<Policy><AlphaVector vectorLength=\"2\"><Vector action=\"9\">1 2</Vector></AlphaVector></Policy>").unwrap();
    let err = fails(&["eval", "tiger", "--policy", p.to_str().unwrap()], 2);
    assert!(
        err.contains("bad.policy:1:") && err.contains("out of range"),
        "{err}"
    );
    std::fs::write(&p, "<Policy><AlphaVector vectorLength=\"3\"><Vector action=\"0\">1 2 3</Vector></AlphaVector></Policy>").unwrap();
    assert!(fails(&["eval", "tiger", "--policy", p.to_str().unwrap()], 2).contains("2 states"));
    fails(&["eval", "tiger", "--policy", "/no/such.policy"], 2);
    fails(&["solve", "tiger"], 2);
    fails(
        &["solve", "tiger", "--algo", "qmdp", "--precision", "-1"],
        2,
    );
    // a model with discount 1 has no infinite-horizon bound
    let g = scratch.file("undiscounted.pomdp");
    std::fs::write(&g, "discount: 1.0\nvalues: reward\nstates: 1\nactions: 1\nobservations: 1\nT: 0 identity\nO: 0 uniform\n").unwrap();
    assert!(
        fails(&["solve", g.to_str().unwrap(), "--algo", "qmdp"], 2).contains("discount below 1")
    );
    // an output that cannot be written is not the input's fault
    fails(&["gen", "tiger", "-o", "/no/such/dir/t.pomdp"], 1);
}

#[test]
fn shared_files_load_or_are_refused_with_exit_2() {
    let dir = std::env::var_os("BARKEEP_BENCHMARKS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks")
        });
    if !dir.is_dir() {
        eprintln!(
            "SKIPPED shared_files_load_or_are_refused_with_exit_2: {} is absent",
            dir.display()
        );
        return;
    }
    for name in [
        "Tiger.pomdp",
        "Hallway2.pomdp",
        "cassandra/bridge-repair.POMDP",
        "cassandra/parr95.95.POMDP",
    ] {
        let v = json(&ok(&["info", dir.join(name).to_str().unwrap(), "--json"]));
        assert!(v["states"].as_u64().unwrap() > 0, "{name}");
    }
    let v = json(&ok(&[
        "info",
        dir.join("cassandra/bridge-repair.POMDP").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["values"], "cost");
    let err = fails(
        &["info", dir.join("cassandra/ejs5.POMDP").to_str().unwrap()],
        2,
    );
    assert!(err.contains("ejs5.POMDP:3:"), "{err}");
}

#[test]
fn point_based_solvers_report_and_write_policies() {
    let scratch = Scratch::new();
    for algo in ["sarsop", "perseus", "pbvi"] {
        let policy = scratch.file(&format!("tiger-{algo}.policy"));
        let report = scratch.file(&format!("tiger-{algo}.json"));
        ok(&[
            "solve",
            "tiger",
            "--algo",
            algo,
            "--iterations",
            "400",
            "--output",
            policy.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
            "--quiet",
        ]);
        let r = json(&std::fs::read_to_string(&report).unwrap());
        for key in [
            "lower_bound",
            "upper_bound",
            "gap",
            "cpu_s",
            "wall_s",
            "alphas",
            "beliefs",
            "backups",
            "termination",
        ] {
            assert!(r.get(key).is_some(), "{algo}: {key} missing in {r}");
        }
        let (lo, up) = (
            r["lower_bound"].as_f64().unwrap(),
            r["upper_bound"].as_f64().unwrap(),
        );
        assert!(
            lo <= 19.3721 && up >= 19.3711 && lo <= up,
            "{algo}: [{lo}, {up}]"
        );
        assert!(
            ["precision", "iterations", "converged"].contains(&r["termination"].as_str().unwrap()),
            "{r}"
        );
        let e = json(&ok(&[
            "eval",
            "tiger",
            "--policy",
            policy.to_str().unwrap(),
            "--sim-num",
            "200",
            "--json",
        ]));
        assert!(e["mean"].as_f64().unwrap() > 10.0, "{algo}: {e}");
    }
    let r = scratch.file("tiger-sarsop.json");
    let v = json(&std::fs::read_to_string(r).unwrap());
    assert_eq!(v["termination"], "precision");
    assert!(v["gap"].as_f64().unwrap() <= 1e-3);
}

#[test]
fn progress_as_json_lines() {
    let out = ok(&[
        "solve",
        "tiger",
        "--algo",
        "sarsop",
        "--progress",
        "jsonl",
        "--iterations",
        "5",
    ]);
    let rows: Vec<serde_json::Value> = out
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(json)
        .collect();
    assert!(!rows.is_empty());
    for key in [
        "cpu_s", "trials", "backups", "lower", "upper", "gap", "alphas", "beliefs",
    ] {
        assert!(rows[0].get(key).is_some(), "{key} missing in {}", rows[0]);
    }
}

#[test]
fn interrupt_leaves_a_valid_policy_and_says_so() {
    let scratch = Scratch::new();
    let policy = scratch.file("interrupt.policy");
    let report = scratch.file("interrupt.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_barkeep"))
        .args([
            "solve",
            "rocksample_7_8",
            "--algo",
            "sarsop",
            "--timeout",
            "120",
            "--quiet",
            "--policy-interval",
            "0.5",
        ])
        .args([
            "--output",
            policy.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ])
        .spawn()
        .unwrap();
    // wait until solving has begun (the first snapshot is written), however slow the machine
    let _ = std::fs::remove_file(&policy);
    let start = std::time::Instant::now();
    while !policy.exists() && start.elapsed() < std::time::Duration::from_secs(100) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(policy.exists(), "no snapshot after 100 s");
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = child.wait().unwrap();
    assert!(exit.success(), "{exit:?}");
    let r = json(&std::fs::read_to_string(&report).unwrap());
    assert_eq!(r["termination"], "interrupt", "{r}");
    let e = json(&ok(&[
        "eval",
        "rocksample_7_8",
        "--policy",
        policy.to_str().unwrap(),
        "--sim-num",
        "20",
        "--json",
    ]));
    assert!(e["mean"].as_f64().unwrap() > 0.0, "{e}");
}

#[test]
fn solve_limits_and_flags_are_checked() {
    let scratch = Scratch::new();
    fails(&["solve", "tiger", "--algo", "sarsop", "--timeout", "0"], 2);
    fails(&["solve", "tiger", "--algo", "sarsop", "--memory", "-5"], 2);
    fails(
        &[
            "solve",
            "tiger",
            "--algo",
            "sarsop",
            "--policy-interval",
            "1",
        ],
        2,
    );
    fails(
        &[
            "solve",
            "tiger",
            "--algo",
            "sarsop",
            "--trial-improvement-factor",
            "2",
        ],
        2,
    );
    // a memory budget below what the process already holds stops at once, cleanly
    let report = scratch.file("memory.json");
    ok(&[
        "solve",
        "tag",
        "--algo",
        "sarsop",
        "--memory",
        "15",
        "--timeout",
        "60",
        "--quiet",
        "--report",
        report.to_str().unwrap(),
    ]);
    let r = json(&std::fs::read_to_string(&report).unwrap());
    assert_eq!(r["termination"], "memory", "{r}");
    assert!(r["peak_rss_mb"].as_f64().unwrap() <= 15.0 * 1.1, "{r}");
    // a budget below what the model itself takes is refused before solving
    let m = fails(&["solve", "tag", "--algo", "sarsop", "--memory", "2"], 2);
    assert!(m.contains("below the model's own footprint"), "{m}");
}

/// Runs barkeep with `RAYON_NUM_THREADS` set.
fn with_threads(threads: &str, args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_barkeep"))
        .env("RAYON_NUM_THREADS", threads)
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

#[test]
fn outputs_are_byte_identical_at_one_and_two_threads() {
    let scratch = Scratch::new();
    let p1 = scratch.file("det-1.policy");
    let p2 = scratch.file("det-2.policy");
    with_threads(
        "1",
        &[
            "solve",
            "tiger",
            "--algo",
            "perseus",
            "--iterations",
            "50",
            "--seed",
            "4",
            "--quiet",
            "-o",
            p1.to_str().unwrap(),
        ],
    );
    with_threads(
        "2",
        &[
            "solve",
            "tiger",
            "--algo",
            "perseus",
            "--iterations",
            "50",
            "--seed",
            "4",
            "--quiet",
            "-o",
            p2.to_str().unwrap(),
        ],
    );
    assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
    let eval = |t| {
        with_threads(
            t,
            &[
                "eval",
                "tiger",
                "--policy",
                p1.to_str().unwrap(),
                "--sim-num",
                "500",
                "--seed",
                "9",
                "--json",
            ],
        )
        .stdout
    };
    assert_eq!(eval("1"), eval("2"));
    let (d1, d2) = (scratch.file("rep-1"), scratch.file("rep-2"));
    let rep = |d: &std::path::Path| {
        vec![
            "reproduce".to_string(),
            "--quiet".into(),
            "--seeds".into(),
            "4".into(),
            "--out".into(),
            d.to_str().unwrap().into(),
        ]
    };
    let (r1, r2) = (rep(&d1), rep(&d2));
    with_threads("1", &r1.iter().map(String::as_str).collect::<Vec<_>>());
    with_threads("2", &r2.iter().map(String::as_str).collect::<Vec<_>>());
    for f in [
        "summary.json",
        "table1.json",
        "table1.md",
        "fig1.png",
        "fig2.png",
        "distribution.png",
    ] {
        assert_eq!(
            std::fs::read(d1.join(f)).unwrap(),
            std::fs::read(d2.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn pour_floor_reports_match_firsts_information_floor_and_the_other_tasks_onset_floor() {
    let v = json(&ok(&[
        "pour",
        "--floor",
        "--task",
        "match-first",
        "--glasses",
        "3",
        "--episodes",
        "20",
        "--particles",
        "400",
        "--json",
    ]));
    assert_eq!(v["task"], "match-first");
    assert_eq!(v["episodes"], 20);
    assert_eq!(v["seed_role"], "reporting");
    let risk = v["mean_bayes_risk_pct"].as_f64().unwrap();
    let ci = [
        v["bayes_risk_ci95"][0].as_f64().unwrap(),
        v["bayes_risk_ci95"][1].as_f64().unwrap(),
    ];
    assert!(risk > 0.0 && ci[0] <= risk && risk <= ci[1], "{v}");
    let v = json(&ok(&[
        "pour",
        "--floor",
        "--task",
        "equal-split",
        "--glasses",
        "3",
        "--floor-cells",
        "64",
        "--json",
    ]));
    assert_eq!(v["kind"], "onset");
    assert_eq!(v["task"], "equal-split");
    assert_eq!(v["cells"], 64);
    let (mean, first, later) = (
        v["floor_pct"].as_f64().unwrap(),
        v["first_receiver_pct"].as_f64().unwrap(),
        v["later_receiver_pct"].as_f64().unwrap(),
    );
    // receiver 0 carries K − 1 times a later receiver's floor
    assert!((first - 2.0 * later).abs() < 1e-9 && later > 0.0, "{v}");
    assert!((mean - (first + 2.0 * later) / 3.0).abs() < 1e-9, "{v}");
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("big.toml");
    std::fs::write(&cfg, "task = \"fixed-serving\"\nserving_ml = 200\n").unwrap();
    let msg = fails(&["pour", "--floor", "--config", cfg.to_str().unwrap()], 2);
    assert!(msg.contains("no larger than the least fill"), "{msg}");
    let msg = fails(
        &[
            "pour",
            "--floor",
            "--task",
            "equal-split",
            "--floor-cells",
            "4",
        ],
        2,
    );
    assert!(msg.contains("floor-cells"), "{msg}");
}

#[test]
fn pour_reports_the_figure_of_merit_as_json() {
    for planner in [
        "optimum",
        "perfect-sensor",
        "prior",
        "paper",
        "greedy",
        "pomcp",
        "pomcpow",
    ] {
        let v = json(&ok(&[
            "pour",
            "--task",
            "equal-split",
            "--glasses",
            "3",
            "--noise-mm",
            "2",
            "--episodes",
            "4",
            "--planner",
            planner,
            "--simulations",
            "200",
            "--particles",
            "300",
            "--json",
        ]));
        assert_eq!(v["task"], "equal-split");
        assert_eq!(v["glasses"], 3);
        assert_eq!(v["planner"], planner);
        assert_eq!(v["episodes"], 4);
        assert_eq!(v["per_glass"].as_array().unwrap().len(), 3);
        let (mean, worst) = (
            v["mean_error_pct"].as_f64().unwrap(),
            v["worst_error_pct"].as_f64().unwrap(),
        );
        assert!(mean >= 0.0 && worst >= mean, "{v}");
        let (lo, hi, p95) = (
            v["ci95"][0].as_f64().unwrap(),
            v["ci95"][1].as_f64().unwrap(),
            v["p95_error_pct"].as_f64().unwrap(),
        );
        assert!(lo <= mean && mean <= hi && p95 <= worst, "{v}");
        assert!(v["mean_pours"].as_f64().unwrap() >= 1.0, "{v}");
        // the default seeds are the reporting seeds
        assert_eq!(v["seeds"][0], 1_000_000);
        assert_eq!(v["seeds"][1], 1_000_003);
        assert_eq!(v["seed_role"], "reporting");
        assert!(v["time_per_step_s"].is_null(), "{v}");
    }
    // the search planners take a budget of CPU seconds per decision, or a count of simulations
    // per decision (the rollout planner's in all)
    for planner in ["pomcp", "pomcpow", "pft", "rollout"] {
        for (flag, value) in [("--time-per-step", "0.005"), ("--simulations", "24")] {
            let v = json(&ok(&[
                "pour",
                "--glasses",
                "2",
                "--episodes",
                "2",
                "--planner",
                planner,
                flag,
                value,
                "--particles",
                "300",
                "--json",
            ]));
            if flag == "--time-per-step" {
                assert_eq!(v["time_per_step_s"], 0.005, "{v}");
            }
            assert!(v["mean_error_pct"].as_f64().unwrap().is_finite(), "{v}");
        }
    }
    // the same seed, the same numbers, at one and two threads
    let args = [
        "pour",
        "--glasses",
        "2",
        "--episodes",
        "6",
        "--planner",
        "greedy",
        "--particles",
        "300",
        "--json",
    ];
    let strip = |o: Output| {
        let mut v = json(&String::from_utf8(o.stdout).unwrap());
        v.as_object_mut().unwrap().remove("wall_s");
        v
    };
    assert_eq!(
        strip(with_threads("1", &args)),
        strip(with_threads("2", &args))
    );
}

#[test]
fn pour_scenarios_and_the_sim_are_checked() {
    let scratch = Scratch::new();
    let bad = scratch.file("bad.toml");
    std::fs::write(&bad, "glasses = 3\n[sensor]\nkind = \"sonar\"\n").unwrap();
    let err = fails(
        &["pour", "--config", bad.to_str().unwrap(), "--episodes", "1"],
        2,
    );
    assert!(
        err.contains("bad.toml:3:1") && err.contains("sonar"),
        "{err}"
    );
    let err = fails(&["pour", "--planner", "magic", "--episodes", "1"], 2);
    assert!(err.contains("magic"), "{err}");
    let err = fails(&["pour", "--sim", "--episodes", "1"], 2);
    assert!(err.contains("calibrate"), "{err}");
    let err = fails(&["pour", "--glasses", "40", "--episodes", "1"], 2);
    assert!(err.contains("1 to 12"), "{err}");
    // the shipped example runs
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/scenario.toml");
    let v = json(&ok(&[
        "pour",
        "--config",
        example,
        "--episodes",
        "2",
        "--planner",
        "greedy",
        "--particles",
        "300",
        "--json",
    ]));
    assert_eq!(v["glasses"], 4);
}

#[test]
fn gen_pour_writes_a_solvable_model() {
    let scratch = Scratch::new();
    let f = scratch.file("pour.pomdp");
    ok(&[
        "gen",
        "pour",
        "--glasses",
        "2",
        "--noise-mm",
        "2",
        "-o",
        f.to_str().unwrap(),
    ]);
    let v = json(&ok(&["info", f.to_str().unwrap(), "--json"]));
    assert_eq!(v["actions"], 25); // 24 tilts on a 4° grid (0° to 90°) and "next"
    assert_eq!(v["observations"], 11);
    let err = fails(&["gen", "pour", "3"], 2);
    assert!(err.contains("flags"), "{err}");
}

#[test]
fn pour_sim_counts_every_ball_and_draws_frames() {
    let scratch = Scratch::new();
    let frames = scratch.file("frames");
    let gif = scratch.file("pour.gif");
    let v = json(&ok(&[
        "pour-sim",
        "--fill",
        "60",
        "--angle",
        "85",
        "--particles",
        "200",
        "--receivers",
        "2",
        "--json",
        "--frames",
        frames.to_str().unwrap(),
        "--gif",
        gif.to_str().unwrap(),
    ]));
    let received: u64 = v["in_receivers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .sum();
    assert_eq!(
        v["in_source"].as_u64().unwrap() + received + v["spilled"].as_u64().unwrap(),
        200
    );
    assert_eq!(v["particles"], 200);
    assert!(v["poured_fraction"].as_f64().unwrap() > 0.3, "{v}");
    assert!(std::fs::read_dir(&frames).unwrap().count() >= 5);
    assert!(std::fs::metadata(&gif).unwrap().len() > 1000);
    let err = fails(&["pour-sim", "--fill", "150"], 2);
    assert!(err.contains("fill"), "{err}");
}

#[test]
fn pour_sim_with_the_arm_reports_its_tracking_and_perfect_tracking_pours_as_the_free_glass() {
    let scratch = Scratch::new();
    let args = ["pour-sim", "--angle", "80", "--particles", "150", "--json"];
    let free = json(&ok(&args));
    let mut with = args.to_vec();
    with.extend(["--robot", "--perfect-tracking"]);
    let perfect = json(&ok(&with));
    for k in ["in_source", "in_receivers", "spilled"] {
        assert_eq!(free[k], perfect[k], "{k}: {free} against {perfect}");
    }
    assert!(free.get("tracking_error_mm_max").is_none());
    let frames = scratch.file("robot-frames");
    let mut real = args.to_vec();
    real.extend([
        "--robot",
        "--servo-hz",
        "5",
        "--frames",
        frames.to_str().unwrap(),
    ]);
    let v = json(&ok(&real));
    for k in [
        "tracking_error_mm_max",
        "tracking_error_deg_max",
        "joint_limit_margin_deg_min",
    ] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}: {v}");
    }
    assert!(v["tracking_error_mm_max"].as_f64().unwrap() < 10.0, "{v}");
    assert_eq!(v["motions"].as_array().unwrap().len(), 1);
    // both views, by default with the arm
    assert!(std::fs::read_dir(&frames).unwrap().count() >= 5);
    let persp = frames.with_file_name(format!(
        "{}-perspective",
        frames.file_name().unwrap().to_string_lossy()
    ));
    assert!(std::fs::read_dir(&persp).unwrap().count() >= 5);
    for (bad, needle) in [
        (vec!["pour-sim", "--robot", "--servo-hz", "0"], "--servo-hz"),
        (vec!["pour-sim", "--perfect-tracking"], "need --robot"),
        (
            vec!["pour-sim", "--robot", "--robot-base", "0,0,-900"],
            "within 500 cm",
        ),
        (
            vec![
                "pour-sim",
                "--robot",
                "--robot-base",
                "0,-3,-300",
                "--particles",
                "50",
            ],
            "cannot hold the glass",
        ),
        (vec!["pour-sim", "--view", "top"], "--view"),
    ] {
        let err = fails(&bad, 2);
        assert!(err.contains(needle), "{bad:?}: {err}");
    }
}

#[test]
fn the_dynamic_simulation_writes_its_table_figure_and_scenes() {
    let scratch = Scratch::new();
    let out = scratch.file("figure3");
    let text = ok(&[
        "pour-sim",
        "--figure3",
        out.to_str().unwrap(),
        "--particles",
        "200",
        "--first-pours",
        "1",
        "--fit-pours",
        "6",
    ]);
    assert!(text.contains("failure case"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("figure3.json")).unwrap()).unwrap();
    assert_eq!(v["fits"].as_array().unwrap().len(), 3);
    // one first pour per fill, under both readings of the second pour's function
    assert_eq!(v["trials"].as_array().unwrap().len(), 6);
    assert_eq!(v["failures"].as_array().unwrap().len(), 3);
    for t in v["trials"].as_array().unwrap() {
        // a first pour under 1 % of the glass is not scored
        let first = t["first_pct"].as_f64().unwrap();
        match t["error_pct"].as_f64() {
            Some(e) => assert!(e >= 0.0 && first >= 1.0, "{t}"),
            None => assert!(first < 1.0, "{t}"),
        }
    }
    let md = std::fs::read_to_string(out.join("figure3.md")).unwrap();
    assert!(md.contains("failure case"), "{md}");
    for f in ["figure3.png", "estimated.gif", "failed.gif", "scenes.json"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    let err = fails(
        &[
            "pour-sim",
            "--figure3",
            out.to_str().unwrap(),
            "--first-pours",
            "0",
        ],
        2,
    );
    assert!(err.contains("first-pours"), "{err}");
}

#[test]
fn calibrate_writes_a_loadable_calibration() {
    let scratch = Scratch::new();
    let out = scratch.file("cal");
    ok(&[
        "calibrate",
        "--out",
        out.to_str().unwrap(),
        "--particles",
        "150",
        "--fills",
        "50,90",
        "--angles",
        "50,70,90",
        "--held-out-fills",
        "70",
        "--held-out-angles",
        "60",
    ]);
    let cal = json(&std::fs::read_to_string(out.join("calibration.json")).unwrap());
    // 2 fills × 3 angles fitted, each with its top-up; 3 × 4 − 6 runs held out, with theirs
    assert_eq!(cal["samples"].as_array().unwrap().len(), 12);
    assert_eq!(cal["top_ups"]["n"], 6);
    assert_eq!(cal["held_out"]["n"], 12);
    assert!(out.join("calibration.png").exists() && out.join("calibration.md").exists());
    // the planners load it
    let v = json(&ok(&[
        "pour",
        "--calibration",
        out.join("calibration.json").to_str().unwrap(),
        "--episodes",
        "2",
        "--planner",
        "greedy",
        "--particles",
        "300",
        "--json",
    ]));
    assert_eq!(v["episodes"], 2);
    // the same pours refitted from runs.json, without the scene, give the same calibration
    let again = scratch.file("cal-again");
    ok(&[
        "calibrate",
        "--runs",
        out.join("runs.json").to_str().unwrap(),
        "--particles",
        "150",
        "--out",
        again.to_str().unwrap(),
    ]);
    let cal2 = json(&std::fs::read_to_string(again.join("calibration.json")).unwrap());
    assert_eq!(cal2["families"].as_array().unwrap().len(), 2);
    let close = |a: &serde_json::Value, b: &serde_json::Value| {
        (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-6
    };
    assert!(close(
        &cal["corrected"]["rmse_ml"],
        &cal2["corrected"]["rmse_ml"]
    ));
    let err = fails(
        &[
            "calibrate",
            "--runs",
            out.join("calibration.md").to_str().unwrap(),
        ],
        2,
    );
    assert!(err.contains("calibration.md:1:"), "{err}");
}

#[test]
fn pomdpsol_takes_appls_flags_and_writes_a_policy() {
    let scratch = Scratch::new();
    let pomdpsol = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_barkeep-pomdpsol"))
            .args(args)
            .current_dir(scratch.file("pomdpsol-cwd").parent().unwrap())
            .output()
            .unwrap()
    };
    let policy = scratch.file("pomdpsol-tiger.policy");
    // the model after the flags, as pomdp_py passes it, and a harmless flag APPL has
    let o = pomdpsol(&[
        "--timeout",
        "10",
        "--memory",
        "2048",
        "--precision",
        "0.001",
        "--fast",
        "--output",
        policy.to_str().unwrap(),
        "tiger",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert!(
        stdout.contains("trials") && stdout.contains("lower"),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("--fast is accepted and ignored"));
    // the policy is APPL XML worth Tiger's optimum (19.37)
    let v = json(&ok(&[
        "eval",
        "tiger",
        "--policy",
        policy.to_str().unwrap(),
        "--sim-num",
        "2000",
        "--json",
    ]));
    let (lo, hi) = (
        v["ci95"][0].as_f64().unwrap(),
        v["ci95"][1].as_f64().unwrap(),
    );
    assert!(lo <= 19.37 && hi >= 19.37, "{v}");
    // the model first, short flags; no --output writes out.policy in the working directory
    let o = pomdpsol(&["tiger", "-p", "0.01", "--timeout=5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(scratch
        .file("pomdpsol-cwd")
        .parent()
        .unwrap()
        .join("out.policy")
        .is_file());
    // what it does not implement is refused with exit 2 and the usage
    for bad in [&["--lookahead", "no", "tiger"][..], &["tiger", "tag"], &[]] {
        let o = pomdpsol(bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("usage: barkeep-pomdpsol"));
    }
}
