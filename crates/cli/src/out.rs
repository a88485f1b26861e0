//! Standard output and error that never panic: `println!` panics when stdout fails (`> /dev/full`,
//! a closed pipe). Here a reader that went away (`| head`) silences the rest of the output, the
//! way Unix tools end quietly, and any other failure (a full disk) is an error with a message
//! (exit 1), reported after the work is saved.

use std::fmt::Display;
use std::io::{ErrorKind, Write};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::fail::Fail;

static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes `text` to stdout. A broken pipe is not an error (later output is dropped).
pub fn print(text: impl Display) -> Result<(), Fail> {
    write_bytes(text.to_string().as_bytes())
}

/// Writes `bytes` to stdout, as [`print`](fn@print) does.
pub fn write_bytes(bytes: &[u8]) -> Result<(), Fail> {
    if CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    match out.write_all(bytes).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == ErrorKind::BrokenPipe => {
            CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        Err(e) => Err(Fail::other(format!("stdout: {e}"))),
    }
}

/// Writes `text` and a newline to stdout, as [`print`](fn@print) does.
pub fn println(text: impl Display) -> Result<(), Fail> {
    print(format_args!("{text}\n"))
}

/// Writes a line to stderr; a failure there has nowhere to be told, so it is ignored.
pub fn note(text: impl Display) {
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}
