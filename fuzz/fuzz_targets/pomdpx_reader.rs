//! Any bytes: the POMDPX reader returns a model or a located diagnostic, never panics, and what
//! it accepts is a valid model that writes out as `.pomdp` and reads back equal.
#![no_main]

use barkeep_pomdp::format::{read_pomdp, read_pomdpx_with, write_pomdp, Limits, ReadOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // small limits keep each run fast; the limit checks themselves are under test too
    let opts = ReadOptions {
        limits: Limits::small(),
        ..ReadOptions::default()
    };
    match read_pomdpx_with(data, "fuzz.pomdpx", &opts) {
        Ok(m) => {
            let again = read_pomdp(write_pomdp(&m).as_bytes(), "again.pomdp")
                .expect("a written model reads back");
            assert_eq!(m.difference(&again, 0.0), None);
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("fuzz.pomdpx:"), "unlocated error: {msg}");
        }
    }
});
