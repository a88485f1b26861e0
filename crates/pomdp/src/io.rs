//! Output files, written so that nothing is lost or clobbered:
//!
//! - a regular file (or a path that does not exist yet) is written to a temporary file in the same
//!   folder, flushed to disk, then renamed over the target, so a reader never sees half a file
//!   and an interrupted write leaves none; the old file's permissions are kept;
//! - a symbolic link is followed to its target, which is then written as above (the link stays);
//! - a character device (`/dev/null`, a terminal) or a FIFO is written in place, never replaced;
//! - `-` is standard output;
//! - a directory, a socket or a block device is refused as bad input.
//!
//! Temporary files are named `.NAME.tmp-PID-N`; those left by a process that no longer runs
//! (killed with SIGKILL mid-write) are removed the next time NAME is written.
//!
//! Input streams are read with a cap on their size ([`read_capped`]), so `/dev/zero` or a
//! multi-gigabyte file is refused before it is held in memory.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Read, Write};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{PomdpError, Result};

/// Where an output goes, once the path has been looked at.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// Standard output (the path `-`).
    Stdout,
    /// A character device or a FIFO, written in place.
    Stream(PathBuf),
    /// A regular file, existing or not (symbolic links followed), replaced atomically.
    File(PathBuf),
}

/// How many links [`resolve_output`] follows before it calls the chain a loop (Linux's limit).
const MAX_LINKS: usize = 40;

fn io_error(path: &Path, source: io::Error) -> PomdpError {
    PomdpError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Looks at `path` and says how it will be written; refuses directories, sockets, block devices
/// and symbolic-link loops (bad input), and a folder that does not exist (an I/O error).
pub fn resolve_output(path: &Path) -> Result<Target> {
    if path.as_os_str() == "-" {
        return Ok(Target::Stdout);
    }
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = fs::read_link(&p).map_err(|e| io_error(&p, e))?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            Ok(m) => {
                let t = m.file_type();
                return if t.is_file() {
                    Ok(Target::File(p))
                } else if t.is_dir() {
                    Err(PomdpError::invalid(
                        format!("output {}", path.display()),
                        "it is a directory: name a file inside it",
                    ))
                } else if t.is_char_device() || t.is_fifo() {
                    Ok(Target::Stream(p))
                } else {
                    Err(PomdpError::invalid(
                        format!("output {}", path.display()),
                        "it is a socket or a block device, not a file, a FIFO or a character device",
                    ))
                };
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                let dir = parent_of(&p);
                return match fs::metadata(&dir) {
                    Ok(d) if d.is_dir() => Ok(Target::File(p)),
                    Ok(_) => Err(PomdpError::invalid(
                        format!("output {}", path.display()),
                        format!("{} is not a directory", dir.display()),
                    )),
                    Err(e) => Err(io_error(&dir, e)),
                };
            }
            Err(e) => return Err(io_error(&p, e)),
        }
    }
    Err(PomdpError::invalid(
        format!("output {}", path.display()),
        format!("more than {MAX_LINKS} symbolic links: a loop"),
    ))
}

fn parent_of(p: &Path) -> PathBuf {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether process `pid` still runs (Linux: `/proc/PID` exists).
fn alive(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists() || !Path::new("/proc/self").exists()
}

/// Removes `.NAME.tmp-PID…` files beside `target` whose process is gone.
fn remove_stale_temps(dir: &Path, name: &str) {
    let prefix = format!(".{name}.tmp-");
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid {
            if pid != std::process::id() && !alive(pid) {
                let _ = fs::remove_file(e.path());
            }
        }
    }
}

/// Writes what `write` produces to `path` as the module says: atomically for a regular file, in
/// place for a character device or FIFO, to stdout for `-`. `write` gets a buffered writer, so a
/// large output (a policy of many vectors) is streamed, never held whole in memory. A broken pipe
/// on stdout is not an error (the reader went away).
pub fn write_with(path: &Path, write: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<()> {
    match resolve_output(path)? {
        Target::Stdout => {
            let out = io::stdout();
            let mut w = BufWriter::new(out.lock());
            match write(&mut w).and_then(|_| w.flush()) {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                r => r.map_err(|e| io_error(Path::new("<stdout>"), e)),
            }
        }
        Target::Stream(p) => {
            let f = OpenOptions::new()
                .write(true)
                .open(&p)
                .map_err(|e| io_error(&p, e))?;
            let mut w = BufWriter::new(f);
            write(&mut w)
                .and_then(|_| w.flush())
                .map_err(|e| io_error(&p, e))
        }
        Target::File(p) => write_file_atomic(&p, write),
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

fn write_file_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<()> {
    replace_file(path, |tmp| {
        let f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(tmp)
            .map_err(|e| io_error(path, e))?;
        let mut w = BufWriter::new(f);
        write(&mut w)
            .and_then(|_| w.flush())
            .map_err(|e| io_error(path, e))
    })
}

/// Replaces the regular file `path` (or creates it) with what `produce` writes to the temporary
/// path it is given, beside the target and with the target's extension (`.NAME.tmp-PID-N.EXT`):
/// stale temporaries removed first, the old file's permissions kept, the new one flushed to disk
/// and renamed over the target; the temporary is removed on failure.
fn replace_file<E: From<PomdpError>>(
    path: &Path,
    produce: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    let dir = parent_of(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    remove_stale_temps(&dir, &name);
    let tmp = dir.join(temp_name(&name, path));
    let permissions = fs::metadata(path).ok().map(|m| m.permissions());
    let result = produce(&tmp).and_then(|_| {
        (|| {
            let f = OpenOptions::new().write(true).open(&tmp)?;
            if let Some(p) = permissions {
                f.set_permissions(p)?;
            }
            f.sync_all()?;
            fs::rename(&tmp, path)
        })()
        .map_err(|e| E::from(io_error(path, e)))
    });
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// A temporary name for `name`, unique in this process, keeping `path`'s extension (plotters picks
/// an image encoder from it).
fn temp_name(name: &str, path: &Path) -> String {
    let ext = path
        .extension()
        .map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
    format!(
        ".{name}.tmp-{}-{}{ext}",
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// Writes what `produce` writes to a file path to `path`, as [`write_with`] does: for a regular
/// file, `produce` writes a temporary beside it that replaces it atomically; for a device, a FIFO
/// or stdout, it writes a temporary in the system's temporary folder, whose bytes are then copied
/// in. For writers that need a path of their own (image encoders).
pub fn write_by_path<E: From<PomdpError>>(
    path: &Path,
    produce: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    match resolve_output(path)? {
        Target::File(p) => replace_file(&p, produce),
        Target::Stdout | Target::Stream(_) => {
            let name = path
                .file_name()
                .map_or("output".into(), |n| n.to_string_lossy().into_owned());
            let tmp = std::env::temp_dir().join(temp_name(&name, path));
            let result = produce(&tmp).and_then(|_| {
                let bytes = fs::read(&tmp).map_err(|e| E::from(io_error(&tmp, e)))?;
                Ok(write_with(path, |w| w.write_all(&bytes))?)
            });
            let _ = fs::remove_file(&tmp);
            result
        }
    }
}

/// Writes `bytes` to `path` as [`write_with`] does.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Checks that `dir` can hold outputs: a folder (symbolic links followed), or a path that does
/// not exist yet; anything else (a file, a device) is refused as bad input.
pub fn check_output_dir(dir: &Path) -> Result<()> {
    match fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(PomdpError::invalid(
            format!("output folder {}", dir.display()),
            "it exists and is not a directory",
        )),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(PomdpError::Input {
            path: dir.to_path_buf(),
            source: e,
        }),
    }
}

/// [`check_output_dir`], then creates the folder (and its parents) if needed.
pub fn ensure_output_dir(dir: &Path) -> Result<()> {
    check_output_dir(dir)?;
    fs::create_dir_all(dir).map_err(|e| io_error(dir, e))
}

/// The default cap of [`read_capped`]: 1 GiB.
pub const DEFAULT_READ_CAP: u64 = 1 << 30;

/// Reads `path` whole as text, refusing it once it passes `cap` bytes (checked from the file's
/// size before reading when it has one, and while reading for streams such as `/dev/zero`), and
/// naming the line and column of the first byte that is not UTF-8.
pub fn read_capped(path: &Path, cap: u64) -> Result<String> {
    let bytes = read_bytes_capped(path, cap)?;
    String::from_utf8(bytes).map_err(|e| not_utf8(path, e))
}

/// The error for a file that is not UTF-8, naming the line and column of the first bad byte.
pub fn not_utf8(path: &Path, e: std::string::FromUtf8Error) -> PomdpError {
    let at = e.utf8_error().valid_up_to();
    let text = String::from_utf8_lossy(&e.as_bytes()[..at]);
    let line = text.matches('\n').count() + 1;
    let column = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    PomdpError::Parse(crate::error::ParseError {
        file: path.display().to_string(),
        diagnostics: vec![crate::error::Diagnostic {
            line: line as u32,
            column: column as u32,
            message: format!("byte {at} of the file is not UTF-8 (the file must be UTF-8 text)"),
        }],
    })
}

/// Opens `path` for reading with the cap of [`read_capped`]: a folder is refused, and so is a
/// regular file above `cap` bytes, from its size. Returns the file and, for a regular file, its
/// size (`None` for a stream such as a pipe, which the caller must cap while reading).
pub fn open_capped(path: &Path, cap: u64) -> Result<(File, Option<u64>)> {
    let input_error = |source| PomdpError::Input {
        path: path.to_path_buf(),
        source,
    };
    let f = File::open(path).map_err(input_error)?;
    let meta = f.metadata().map_err(input_error)?;
    if meta.is_dir() {
        return Err(PomdpError::invalid(
            format!("input {}", path.display()),
            "it is a directory, not a file",
        ));
    }
    if meta.is_file() && meta.len() > cap {
        return Err(PomdpError::TooLarge {
            what: format!("input {}", path.display()),
            requested: meta.len() as u128,
            limit: cap as u128,
        });
    }
    Ok((f, meta.is_file().then_some(meta.len())))
}

/// Reads `path` whole as bytes, with the cap of [`read_capped`].
pub fn read_bytes_capped(path: &Path, cap: u64) -> Result<Vec<u8>> {
    let (f, size) = open_capped(path, cap)?;
    let mut bytes = Vec::with_capacity(size.unwrap_or(0) as usize);
    f.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| PomdpError::Input {
            path: path.to_path_buf(),
            source,
        })?;
    if bytes.len() as u64 > cap {
        return Err(PomdpError::TooLarge {
            what: format!("input {} (a stream)", path.display()),
            requested: bytes.len() as u128,
            limit: cap as u128,
        });
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("barkeep-io-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|f| f.contains(".tmp-"))
            .collect()
    }

    #[test]
    fn writes_and_replaces() {
        let dir = scratch("replace");
        let p = dir.join("x.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert!(leftovers(&dir).is_empty());
        let bad = dir.join("no-such-dir").join("y.txt");
        assert!(matches!(
            write_atomic(&bad, b"x"),
            Err(PomdpError::Io { .. })
        ));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn links_are_followed_and_special_files_kept() {
        let dir = scratch("special");
        let target = dir.join("real.txt");
        fs::write(&target, "old").unwrap();
        let link = dir.join("link.txt");
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(fs::read(&target).unwrap(), b"new");
        // a dangling link creates its target
        let dangling = dir.join("dangling.txt");
        std::os::unix::fs::symlink("made.txt", &dangling).unwrap();
        write_atomic(&dangling, b"made").unwrap();
        assert_eq!(fs::read(dir.join("made.txt")).unwrap(), b"made");
        // a loop is refused as bad input, not "no such file"
        let a = dir.join("a");
        let b = dir.join("b");
        std::os::unix::fs::symlink(&b, &a).unwrap();
        std::os::unix::fs::symlink(&a, &b).unwrap();
        let e = write_atomic(&a, b"x").unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("loop"), "{e}");
        // a directory is refused
        let e = write_atomic(&dir, b"x").unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("directory"),
            "{e}"
        );
        // /dev/null stays a character device
        write_atomic(Path::new("/dev/null"), b"nothing").unwrap();
        assert!(fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
        assert_eq!(resolve_output(Path::new("-")).unwrap(), Target::Stdout);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed() {
        let dir = scratch("stale");
        // pid 4194305 is above Linux's largest pid, so never alive
        let stale = dir.join(".out.json.tmp-4194305-0");
        fs::write(&stale, "half").unwrap();
        let other = dir.join(".other.json.tmp-4194305-0");
        fs::write(&other, "half").unwrap();
        write_atomic(&dir.join("out.json"), b"{}").unwrap();
        assert!(!stale.exists());
        // only the temporaries of the file written are touched
        assert!(other.exists());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_are_capped_and_located() {
        let dir = scratch("read");
        let p = dir.join("big.txt");
        fs::write(&p, vec![b'a'; 100]).unwrap();
        assert!(matches!(
            read_capped(&p, 99),
            Err(PomdpError::TooLarge { .. })
        ));
        assert_eq!(read_capped(&p, 100).unwrap().len(), 100);
        // a stream with no size
        assert!(matches!(
            read_capped(Path::new("/dev/zero"), 1000),
            Err(PomdpError::TooLarge { .. })
        ));
        let q = dir.join("latin1.txt");
        fs::write(&q, b"ok\nab\xe9c").unwrap();
        let e = read_capped(&q, 100).unwrap_err().to_string();
        assert!(e.contains("latin1.txt:2:3:") && e.contains("UTF-8"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
