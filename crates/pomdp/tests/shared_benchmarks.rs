//! Tests against the benchmark files in `../shared/benchmarks`. Each test says SKIPPED on stderr
//! and passes when the folder is absent (a user's fresh clone); CI has the folder.

mod common;

use barkeep_pomdp::format::read_pomdp_file;
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::TabularPomdp;

fn load(name: &str, test: &str) -> Option<TabularPomdp> {
    let dir = common::shared_benchmarks(test)?;
    Some(read_pomdp_file(dir.join(name)).unwrap_or_else(|e| panic!("{e}")))
}

/// The POMDPX file `path`, read (its errors carry the file's name).
fn read_pomdpx_at(path: &std::path::Path) -> TabularPomdp {
    let text = std::fs::read(path).unwrap();
    barkeep_pomdp::format::read_pomdpx(&text, &path.display().to_string())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Maps states by name when both models name them, else keeps the index order.
fn same_model(generated: &TabularPomdp, file: &TabularPomdp) -> Option<String> {
    let aligned = match (generated.state_names(), file.state_names()) {
        (Some(g), Some(f)) => {
            let index: std::collections::HashMap<&str, usize> =
                g.iter().enumerate().map(|(i, n)| (n.as_str(), i)).collect();
            let order: Vec<usize> = f.iter().map(|n| index[n.as_str()]).collect();
            generated.permute_states(&order).unwrap()
        }
        _ => generated.clone(),
    };
    let d = aligned.difference(file, 1e-9);
    if d.is_some() {
        return d;
    }
    let init = aligned
        .initial_belief()
        .iter()
        .zip(file.initial_belief())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (init > 1e-6).then(|| format!("initial beliefs differ by {init}"))
}

#[test]
fn generators_match_the_published_files() {
    let cases = [
        ("Tiger.pomdp", Builtin::Tiger),
        ("TagAvoid.pomdp", Builtin::Tag),
        ("RockSample_4_4.pomdp", Builtin::RockSample(4, 4)),
        ("RockSample_5_5.pomdp", Builtin::RockSample(5, 5)),
        ("RockSample_5_7.pomdp", Builtin::RockSample(5, 7)),
        ("RockSample_7_8.pomdp", Builtin::RockSample(7, 8)),
    ];
    for (file, builtin) in cases {
        let Some(m) = load(file, "generators_match_the_published_files") else {
            return;
        };
        let g = builtin.build().unwrap();
        assert_eq!(same_model(&g, &m), None, "{file}");
    }
}

#[test]
fn every_shared_file_loads_or_is_refused_with_a_place() {
    let Some(dir) = common::shared_benchmarks("every_shared_file_loads_or_is_refused_with_a_place")
    else {
        return;
    };
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .chain(std::fs::read_dir(dir.join("cassandra")).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("pomdp"))
        })
        .collect();
    files.sort();
    assert!(files.len() >= 25, "{} files", files.len());
    let mut refused = Vec::new();
    for f in &files {
        match read_pomdp_file(f) {
            Ok(m) => {
                let text = std::fs::read_to_string(f).unwrap();
                // the sizes agree with the header's declarations
                for (key, n) in [
                    ("states:", m.n_states()),
                    ("actions:", m.n_actions()),
                    ("observations:", m.n_observations()),
                ] {
                    let decl = header_count(&text, key);
                    assert_eq!(decl, n, "{} {key}", f.display());
                }
            }
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.starts_with(&f.display().to_string()) && msg.contains(':'),
                    "{msg}"
                );
                refused.push((f.file_name().unwrap().to_string_lossy().into_owned(), msg));
            }
        }
    }
    // exactly the pomdp-solve examples that leave the grammar: `values: rewards`, no `discount:`
    let names: Vec<&str> = refused.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        ["ejs4.POMDP", "ejs5.POMDP", "ejs6.POMDP", "ejs7.POMDP"],
        "{refused:#?}"
    );
    for (_, msg) in &refused {
        assert!(
            msg.contains("`reward` or `cost`") && msg.contains("lacks `discount:`"),
            "{msg}"
        );
    }
}

/// The count a header declares: a number, or the number of names up to the next keyword.
fn header_count(text: &str, key: &str) -> usize {
    let no_comments: String = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let at = no_comments.find(key).unwrap() + key.len();
    let mut n = 0;
    for tok in no_comments[at..].split_whitespace() {
        if let Ok(k) = tok.parse::<usize>() {
            return if n == 0 { k } else { n };
        }
        if tok.contains(':')
            || [
                "discount",
                "values",
                "states",
                "actions",
                "observations",
                "start",
                "T",
                "O",
                "R",
            ]
            .contains(&tok)
        {
            break;
        }
        n += 1;
    }
    n
}

#[test]
fn tiger_file_bounds() {
    let Some(m) = load("Tiger.pomdp", "tiger_file_bounds") else {
        return;
    };
    use barkeep_pomdp::bounds::*;
    let o = BoundOptions::default();
    let b0 = m.initial_belief();
    assert!(qmdp_upper_bound(&m, &o).unwrap().policy.value(b0) >= 19.3721);
    assert!(fib_upper_bound(&m, &o).unwrap().policy.value(b0) >= 19.3721);
    assert!(blind_lower_bound(&m, &o).unwrap().policy.value(b0) <= 19.3711);
}

#[test]
fn every_pomdpx_loads_and_agrees_with_its_flat_twin() {
    let Some(dir) = common::shared_benchmarks("every_pomdpx_loads_and_agrees_with_its_flat_twin")
    else {
        return;
    };
    let at_b0 = |m: &TabularPomdp| common::qmdp_and_fib_at_b0(m, 1e-10);
    // (file, its flat twin, the flat sizes, the fully observed and hidden parts). A fully
    // observed variable is seen at every step, so the flat observations are the products of its
    // values and the observation variables' that can occur (RockSample 7,8: 50 robot cells × 2
    // readings, less one that never occurs)
    let cases = [
        ("Tiger", Some("Tiger.pomdp"), (2, 3, 2), None),
        ("Hallway", Some("Hallway.pomdp"), (60, 5, 21), None),
        ("Hallway2", Some("Hallway2.pomdp"), (92, 5, 17), None),
        // the factored RockSample has one exit cell per rock configuration where the flat file
        // merges them into one terminal state: the same values
        (
            "RockSample_7_8",
            Some("RockSample_7_8.pomdp"),
            (12_800, 13, 99),
            Some((50, 256)),
        ),
        // APPL's two Tag files are not the same model: the flat one moves the target with
        // probabilities 1/6, 1/4 and 1/2 at seven transitions, the POMDPX one (whose tables hold
        // only multiples of 0.2) never; its QMDP bound at b0 is 0.8193 against 0.8264
        ("TagAvoid", None, (870, 5, 58), Some((29, 30))),
        (
            "RockSample_11_11",
            None,
            (249_856, 16, 243),
            Some((122, 2048)),
        ),
    ];
    for (name, twin, sizes, parts) in cases {
        let m = read_pomdpx_at(&dir.join(format!("{name}.pomdpx")));
        assert_eq!(
            (m.n_states(), m.n_actions(), m.n_observations()),
            sizes,
            "{name}"
        );
        assert_eq!(
            m.state_factors().map(|f| (f.n_x(), f.n_y())),
            parts,
            "{name}: the fully observed and hidden parts"
        );
        let total: f64 = m.initial_belief().iter().sum();
        assert!((total - 1.0).abs() < 1e-9, "{name}: {total}");
        if let Some(twin) = twin {
            let flat = read_pomdp_file(dir.join(twin)).unwrap();
            let (q, f) = (at_b0(&m), at_b0(&flat));
            assert!(
                (q.0 - f.0).abs() < 1e-6 && (q.1 - f.1).abs() < 1e-6,
                "{name}: QMDP/FIB {q:?} against the flat file's {f:?}"
            );
        }
    }
}

#[test]
fn every_flat_benchmark_round_trips_through_the_pomdpx_writer() {
    let Some(dir) =
        common::shared_benchmarks("every_flat_benchmark_round_trips_through_the_pomdpx_writer")
    else {
        return;
    };
    for name in [
        "Tiger",
        "Hallway",
        "Hallway2",
        "TagAvoid",
        "RockSample_4_4",
        "RockSample_5_7",
        // 12 545 states: its transition table (2·10⁹ cells) is read by its non-zeros
        "RockSample_7_8",
    ] {
        let flat =
            barkeep_pomdp::format::read_pomdp_file(dir.join(format!("{name}.pomdp"))).unwrap();
        let text = barkeep_pomdp::format::write_pomdpx(&flat, name);
        let back =
            barkeep_pomdp::format::read_pomdpx(text.as_bytes(), &format!("{name}.pomdpx")).unwrap();
        // the expected rewards R(s, a) are what the format holds: compare them, not outcome rewards
        assert_eq!(back.n_states(), flat.n_states(), "{name}");
        assert_eq!(back.initial_belief(), flat.initial_belief(), "{name}");
        assert_eq!(back.discount(), flat.discount(), "{name}");
        for a in 0..flat.n_actions() {
            assert_eq!(
                back.reward_vector(a),
                flat.reward_vector(a),
                "{name} R(·, {a})"
            );
            for s in 0..flat.n_states() {
                assert!(
                    back.transition(a)
                        .row_iter(s)
                        .eq(flat.transition(a).row_iter(s)),
                    "{name} T({a}, {s})"
                );
                assert!(
                    back.observation(a)
                        .row_iter(s)
                        .eq(flat.observation(a).row_iter(s)),
                    "{name} O({a}, {s})"
                );
            }
        }
    }
}

/// Where `file` differs from `generated`, compared by index, reading `file`'s observation table
/// of action `a` against `generated`'s of `obs_of[a]`.
fn differs_reading_observations_of(
    generated: &TabularPomdp,
    file: &TabularPomdp,
    obs_of: &[usize],
) -> Option<String> {
    let sizes = |m: &TabularPomdp| (m.n_states(), m.n_actions(), m.n_observations());
    if sizes(generated) != sizes(file) {
        return Some(format!("sizes {:?} vs {:?}", sizes(generated), sizes(file)));
    }
    let rows = |x: &barkeep_pomdp::sparse::SparseMatrix, s: usize| -> Vec<(usize, f64)> {
        x.row_iter(s).filter(|e| e.1 != 0.0).collect()
    };
    let close = |x: &[(usize, f64)], y: &[(usize, f64)]| {
        x.len() == y.len()
            && x.iter()
                .zip(y)
                .all(|(p, q)| p.0 == q.0 && (p.1 - q.1).abs() <= 1e-9)
    };
    for (a, &b) in obs_of.iter().enumerate() {
        for s in 0..generated.n_states() {
            if !close(
                &rows(generated.transition(a), s),
                &rows(file.transition(a), s),
            ) {
                return Some(format!("T(a={a}, s={s})"));
            }
            let g = rows(generated.observation(b), s);
            if !close(&g, &rows(file.observation(a), s)) {
                return Some(format!("O(a={a}, s'={s}) against generated O(a={b})"));
            }
            if (generated.reward(s, a) - file.reward(s, a)).abs() > 1e-9 {
                return Some(format!("R(s={s}, a={a})"));
            }
        }
    }
    None
}

#[test]
fn mixed_observability_built_ins_equal_appls_pomdpx_files() {
    let Some(dir) =
        common::shared_benchmarks("mixed_observability_built_ins_equal_appls_pomdpx_files")
    else {
        return;
    };
    for (file, builtin) in [
        ("TagAvoid.pomdpx", Builtin::TagMomdp),
        ("RockSample_7_8.pomdpx", Builtin::RockSampleMomdp(7, 8)),
    ] {
        let m = read_pomdpx_at(&dir.join(file));
        let g = builtin.build().unwrap();
        // the files name states and observations by their variables' values: compare by index
        assert_eq!(g.difference(&m, 1e-9), None, "{file}");
        let gap = g
            .initial_belief()
            .iter()
            .zip(m.initial_belief())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(gap < 1e-9, "{file}: initial beliefs differ by {gap}");
        assert_eq!(g.state_factors(), m.state_factors(), "{file}");
    }
}

/// APPL's RockSample 11,11 is the published instance but for one defect of its file: its check of
/// rock 10 (`ac10`) reads rock 1, with rock 1's accuracies, so that no action senses rock 10 (the
/// file's `ac10` observation entries are `ac10 sXY * - * … *`, the `-` on rock 1).
#[test]
fn appls_rocksample_11_11_checks_rock_1_where_it_means_rock_10() {
    let Some(dir) =
        common::shared_benchmarks("appls_rocksample_11_11_checks_rock_1_where_it_means_rock_10")
    else {
        return;
    };
    let m = read_pomdpx_at(&dir.join("RockSample_11_11.pomdpx"));
    let g = Builtin::RockSampleMomdp(11, 11).build().unwrap();
    assert_eq!(g.state_factors(), m.state_factors());
    assert_eq!(g.initial_belief(), m.initial_belief());
    // actions: 4 moves, ac0…ac10 (4…14), sample
    let as_written: Vec<usize> = (0..16).collect();
    let mut defect = as_written.clone();
    defect[14] = 5;
    assert_eq!(
        differs_reading_observations_of(&g, &m, &defect),
        None,
        "the file, with ac10 read as ac1"
    );
    assert_eq!(
        differs_reading_observations_of(&g, &m, &as_written),
        Some("O(a=14, s'=0) against generated O(a=14)".into()),
        "the file as the rule has it"
    );
}
