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
mod reader;
mod writer;

pub use pomdpx::{looks_like_xml, read_pomdpx, read_pomdpx_with};
pub use reader::{read_pomdp, read_pomdp_file, read_pomdp_with, Limits, ReadOptions};
pub use writer::{write_pomdp, write_pomdp_file};
