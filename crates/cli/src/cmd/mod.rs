//! The subcommands.

pub mod eval;
pub mod gen;
pub mod info;
pub mod pour;
pub mod reproduce;
pub mod sim;
pub mod solve;

use std::path::Path;

use barkeep_pomdp::format::read_pomdp_file;
use barkeep_pomdp::gen::Builtin;
use barkeep_pomdp::TabularPomdp;

use crate::fail::{Fail, InputContext};

/// Loads MODEL: a `.pomdp` file, or, when no such file exists, a built-in model's name
/// (`tiger`, `tag`, `rocksample_N_K`).
pub fn load_model(model: &str) -> Result<TabularPomdp, Fail> {
    let path = Path::new(model);
    if path.exists() {
        return read_pomdp_file(path).input();
    }
    match Builtin::from_name(model) {
        Some(b) => b.build().input(),
        None => Err(Fail::input(format!(
            "{model}: no such file, and not a built-in model (tiger, tag, rocksample_N_K)"
        ))),
    }
}

/// Writes `bytes` to `path` atomically, or to stdout when `path` is `None`.
pub fn write_output(path: Option<&Path>, bytes: &[u8]) -> Result<(), Fail> {
    match path {
        Some(p) => barkeep_pomdp::io::write_atomic(p, bytes).output(),
        None => {
            use std::io::Write;
            let mut out = std::io::stdout().lock();
            match out.write_all(bytes).and_then(|_| out.flush()) {
                // the reader went away (`barkeep gen tag | head`): nothing left to say
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                r => r.map_err(|e| Fail::other(format!("stdout: {e}"))),
            }
        }
    }
}

/// Serialises to pretty JSON (these values always serialise).
pub fn json(v: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}
