//! Replays the fuzz corpora in `fuzz/corpus` with the fuzz targets' checks, so every CI run
//! re-tests what fuzzing found (and the seeds) without needing cargo-fuzz.

use std::path::PathBuf;

use barkeep_pomdp::format::{
    read_pomdp, read_pomdp_with, read_pomdpx_with, write_pomdp, Limits, ReadOptions,
};
use barkeep_pomdp::policy::{read_policy, read_policy_file_within, write_policy, LoadedPolicy};

fn corpus(name: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(name);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| (p.clone(), std::fs::read(&p).unwrap()))
        .collect()
}

#[test]
fn pomdpx_reader_corpus() {
    let opts = ReadOptions {
        limits: Limits::small(),
        ..ReadOptions::default()
    };
    let files = corpus("pomdpx_reader");
    let mut accepted = 0;
    for (path, data) in &files {
        match read_pomdpx_with(data, "fuzz.pomdpx", &opts) {
            Ok(m) => {
                accepted += 1;
                let again = read_pomdp(write_pomdp(&m).as_bytes(), "again.pomdp")
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert_eq!(m.difference(&again, 0.0), None, "{}", path.display());
            }
            Err(e) => assert!(
                e.to_string().starts_with("fuzz.pomdpx:"),
                "{}: {e}",
                path.display()
            ),
        }
    }
    assert!(
        accepted >= 2 && accepted < files.len(),
        "{accepted} of {}",
        files.len()
    );
}

#[test]
fn pomdp_reader_corpus() {
    let opts = ReadOptions {
        limits: Limits::small(),
        ..ReadOptions::default()
    };
    let files = corpus("pomdp_reader");
    assert!(!files.is_empty());
    let mut accepted = 0;
    for (path, data) in &files {
        match read_pomdp_with(data, "fuzz.pomdp", &opts) {
            Ok(m) => {
                accepted += 1;
                let again = read_pomdp_with(
                    write_pomdp(&m).as_bytes(),
                    "again.pomdp",
                    &ReadOptions::default(),
                )
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert_eq!(m.difference(&again, 0.0), None, "{}", path.display());
            }
            Err(e) => assert!(
                e.to_string().starts_with("fuzz.pomdp:"),
                "{}: {e}",
                path.display()
            ),
        }
    }
    assert!(accepted > 0);
}

/// The streamed file reader gives what the text reader gives, on every corpus input: the same
/// policy, or the same message at the same line and column (inputs that declare ISO-8859-1 are
/// read as Latin-1 from a file, so only their ASCII ones are compared); none panics.
#[test]
fn policy_file_reader_corpus() {
    let mut compared = 0;
    for (path, data) in corpus("policy_reader") {
        let from_file = read_policy_file_within(&path, 8, None, 1 << 24).map_err(|e| {
            e.to_string()
                .replacen(&path.display().to_string(), "fuzz.policy", 1)
        });
        let head = String::from_utf8_lossy(&data[..data.len().min(200)]).to_ascii_lowercase();
        let latin1 = head.starts_with("<?xml") && head.contains("8859-1");
        let Ok(text) = std::str::from_utf8(&data) else {
            assert!(latin1 || from_file.is_err(), "{}", path.display());
            continue;
        };
        if latin1 && !text.is_ascii() {
            continue;
        }
        let from_text = read_policy(text, "fuzz.policy", 8).map_err(|e| e.to_string());
        match (from_file, from_text) {
            (Ok((LoadedPolicy::Flat(f), _)), Ok(t)) => {
                assert_eq!(f.to_flat(), t, "{}", path.display())
            }
            (Err(f), Err(t)) => assert_eq!(f, t, "{}", path.display()),
            (f, t) => panic!("{}: the file gives {f:?}, the text {t:?}", path.display()),
        }
        compared += 1;
    }
    assert!(compared > 0);
}

#[test]
fn policy_reader_corpus() {
    for (path, data) in corpus("policy_reader") {
        let Ok(text) = std::str::from_utf8(&data) else {
            continue;
        };
        match read_policy(text, "fuzz.policy", 8) {
            Ok(p) => assert_eq!(
                read_policy(&write_policy(&p, "m"), "again", 8).unwrap(),
                p,
                "{}",
                path.display()
            ),
            Err(e) => assert!(
                e.to_string().starts_with("fuzz.policy:"),
                "{}: {e}",
                path.display()
            ),
        }
    }
}
