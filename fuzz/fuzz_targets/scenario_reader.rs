//! Any text: the TOML scenario loader returns a valid scenario or an error located in the file,
//! never panics.
#![no_main]

use barkeep_pour::latent::LatentPour;
use barkeep_pour::scenario::parse_scenario;
use barkeep_pour::PourError;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // a calibration key names a file to read: not the reader's own input, so left out here
    if text.contains("calibration") {
        return;
    }
    match parse_scenario(text, "fuzz.toml") {
        Ok(sc) => {
            LatentPour::new(sc).expect("a loaded scenario is valid");
        }
        Err(PourError::Scenario { file, line, column, .. }) => {
            assert_eq!(file, "fuzz.toml");
            assert!(line >= 1 && column >= 1);
        }
        Err(e) => panic!("not a located scenario error: {e}"),
    }
});
