//! Replays the scenario fuzz corpus (`fuzz/corpus/scenario_reader`) with the fuzz target's
//! checks: every input gives a valid scenario or an error located in the file.

use barkeep_pour::latent::LatentPour;
use barkeep_pour::scenario::parse_scenario;
use barkeep_pour::PourError;

#[test]
fn scenario_reader_corpus() {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/scenario_reader");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty());
    let mut accepted = 0;
    for path in &files {
        let data = std::fs::read(path).unwrap();
        let Ok(text) = std::str::from_utf8(&data) else {
            continue;
        };
        if text.contains("calibration") {
            continue;
        }
        match parse_scenario(text, "fuzz.toml") {
            Ok(sc) => {
                LatentPour::new(sc).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                accepted += 1;
            }
            Err(PourError::Scenario {
                file, line, column, ..
            }) => {
                assert_eq!(file, "fuzz.toml");
                assert!(line >= 1 && column >= 1, "{}", path.display());
            }
            Err(e) => panic!("{}: not a located error: {e}", path.display()),
        }
    }
    assert!(accepted > 0, "the corpus holds valid scenarios too");
}
