//! Any text: the `.policy` reader returns a policy or a located error, never panics.
#![no_main]

use barkeep_pomdp::policy::{read_policy, write_policy};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match read_policy(text, "fuzz.policy", 8) {
        Ok(p) => {
            let again = read_policy(&write_policy(&p, "m"), "again.policy", 8).expect("a written policy reads back");
            assert_eq!(p, again);
        }
        Err(e) => assert!(e.to_string().starts_with("fuzz.policy:"), "{e}"),
    }
});
