//! Any bytes: the `.pomdp` reader returns a model or located diagnostics, never panics, and what
//! it accepts writes out and reads back equal.
#![no_main]

use barkeep_pomdp::format::{read_pomdp_with, write_pomdp, Limits, ReadOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // small limits keep each run fast; the limit checks themselves are under test too
    let opts = ReadOptions {
        limits: Limits::small(),
        ..ReadOptions::default()
    };
    match read_pomdp_with(data, "fuzz.pomdp", &opts) {
        Ok(m) => {
            let text = write_pomdp(&m);
            let again = read_pomdp_with(text.as_bytes(), "again.pomdp", &ReadOptions::default())
                .expect("a written model reads back");
            assert_eq!(m.n_states(), again.n_states());
            assert_eq!(m.difference(&again, 0.0), None);
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("fuzz.pomdp:"), "unlocated error: {msg}");
        }
    }
});
