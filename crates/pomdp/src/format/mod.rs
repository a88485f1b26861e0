//! The Cassandra `.pomdp` file format (reader and writer) and APPL's POMDPX (reader).
//!
//! ```
//! use barkeep_pomdp::format::{read_pomdp, write_pomdp};
//! let text = "discount: 0.95\nvalues: reward\nstates: 2\nactions: 1\nobservations: 1\n\
//!             T: * identity\nO: * uniform\nR: 0 : 1 : * : * 1.0\n";
//! let m = read_pomdp(text.as_bytes(), "inline.pomdp").unwrap();
//! assert_eq!(m.reward(1, 0), 1.0);
//! let again = read_pomdp(write_pomdp(&m).as_bytes(), "again.pomdp").unwrap();
//! assert_eq!(m, again);
//! ```

mod lexer;
mod pomdpx;
mod pomdpx_writer;
mod reader;
mod writer;

pub use pomdpx::{looks_like_xml, read_pomdpx, read_pomdpx_with};
pub use pomdpx_writer::{write_pomdpx, write_pomdpx_file, write_pomdpx_to};
pub use reader::{read_pomdp, read_pomdp_file, read_pomdp_with, Limits, ReadOptions};
pub use writer::{write_pomdp, write_pomdp_file, write_pomdp_to};

/// Loads a model by name, as the command line and the Python package take one: a `.pomdp` or
/// POMDPX file (told apart by their first bytes), or else a built-in model's name (`tiger`,
/// `tag`, `rocksample_N_K`, see [`Builtin::from_name`](crate::gen::Builtin::from_name)). A file is
/// refused before it is read when it is larger than `cap_bytes`, and its parse may allocate at
/// most what the text leaves of `cap_bytes`; a built-in model is refused before it is built when
/// its [estimate](crate::gen::Builtin::estimated_bytes) is more than `cap_bytes`. A name that
/// exists (even a broken link) is a file, so its own error is the one told.
pub fn load_model(name: &str, cap_bytes: u64) -> crate::Result<crate::TabularPomdp> {
    let path = std::path::Path::new(name);
    if std::fs::symlink_metadata(path).is_ok() {
        // a file of known size is read up to what the budget leaves; a stream (a pipe,
        // /dev/zero) up to the default cap as well
        let cap = match std::fs::metadata(path) {
            Ok(m) if m.is_file() && m.len() > cap_bytes => {
                return Err(crate::PomdpError::invalid(
                    "model file",
                    format!(
                        "{}: the file alone is {:.0} MB, more than the {:.0} MB the memory budget leaves to read it",
                        path.display(),
                        m.len() as f64 / 1e6,
                        cap_bytes as f64 / 1e6
                    ),
                ));
            }
            Ok(m) if m.is_file() => cap_bytes,
            _ => cap_bytes.min(crate::io::DEFAULT_READ_CAP),
        };
        let bytes = crate::io::read_bytes_capped(path, cap)?;
        let mut opts = ReadOptions::default();
        opts.limits.max_bytes = cap_bytes.saturating_sub(bytes.len() as u64);
        let file = path.display().to_string();
        return if looks_like_xml(&bytes) {
            read_pomdpx_with(&bytes, &file, &opts)
        } else {
            read_pomdp_with(&bytes, &file, &opts)
        };
    }
    match crate::gen::Builtin::from_name(name) {
        Some(b) => match b.estimated_bytes() {
            Some(bytes) if bytes > cap_bytes as u128 => Err(crate::PomdpError::invalid(
                "model",
                format!(
                    "the {:.0} MB the memory budget leaves are below the model's own footprint: {name} needs about {:.0} MB to build",
                    cap_bytes as f64 / 1e6,
                    bytes as f64 / 1e6
                ),
            )),
            _ => b.build(),
        },
        None if name.eq_ignore_ascii_case(crate::gen::LaserTag::NAME) => Err(crate::PomdpError::invalid(
            "model",
            "lasertag has no tabular form (its laser readings are too many): it runs only as `eval lasertag --planner despot`",
        )),
        None => Err(crate::PomdpError::invalid(
            "model",
            format!("{name}: no such file, and not a built-in model (tiger, tag, rocksample_N_K, tag_momdp, rocksample_N_K_momdp)"),
        )),
    }
}
