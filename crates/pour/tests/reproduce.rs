//! The reproduction end to end on a coarse sweep: files written, keys present, targets met.

use barkeep_pour::paper::experiment::ExperimentConfig;
use barkeep_pour::reproduce::{decision_count, run, write_outputs};

#[test]
fn reproduction_writes_its_files_and_meets_its_targets() {
    let cfg = ExperimentConfig {
        sweep_step_deg: 2.0,
        sweep_offset_deg: 0.7,
        ..ExperimentConfig::default()
    };
    let n = decision_count(&cfg).unwrap();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let r = run(&cfg, 100_000, &|| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(calls.into_inner(), n);
    let s = &r.summary;
    assert_eq!(s.categories.len(), 3);
    assert!(
        s.categories.iter().all(|c| c.converged && c.trials >= 3),
        "{s:#?}"
    );
    assert!(s.accuracy_pct >= 99.9, "{}", s.accuracy_pct);
    assert!(s.pour_error_max_pct <= 0.1, "{}", s.pour_error_max_pct);
    assert!(s.grid_pour_error_max_pct > s.pour_error_max_pct);

    let dir = std::env::temp_dir().join(format!("barkeep-reproduce-{}", std::process::id()));
    let files = write_outputs(&r, &dir).unwrap();
    assert_eq!(files.len(), 5);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "categories",
        "accuracy_pct",
        "pour_error_max_pct",
        "grid_pour_error_max_pct",
    ] {
        assert!(summary.get(key).is_some(), "{key}");
    }
    for key in [
        "level",
        "a_fit",
        "b_fit",
        "a_se",
        "b_se",
        "a_err_pct",
        "b_err_pct",
        "iterations",
    ] {
        assert!(summary["categories"][0].get(key).is_some(), "{key}");
    }
    let md = std::fs::read_to_string(dir.join("table1.md")).unwrap();
    assert!(
        md.contains("99.025") && md.contains("1.84406") && md.contains("f_fit(70 %)"),
        "{md}"
    );
    for png in ["fig1.png", "fig2.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert!(bytes.len() > 10_000, "{png} is {} bytes", bytes.len());
    }
    // no temporary files are left behind
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with('.')));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let cfg = ExperimentConfig {
        levels: vec![45.0],
        sweep_step_deg: 3.0,
        ..ExperimentConfig::default()
    };
    let once = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(&cfg, 100_000, &|| {}).unwrap().trials)
    };
    assert_eq!(once(1), once(2));
}
