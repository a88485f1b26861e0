//! What the XML readers (APPL policies, POMDPX) share: positions as line and column, and errors
//! located there.

use quick_xml::events::Event;
use quick_xml::Reader;

use crate::error::{Diagnostic, ParseError, PomdpError};

/// The 1-based line and column (in characters) of byte offset `pos` of `text`.
pub(crate) fn line_col(text: &str, pos: usize) -> (u32, u32) {
    let mut pos = pos.min(text.len());
    while !text.is_char_boundary(pos) {
        pos -= 1;
    }
    let before = &text.as_bytes()[..pos];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    (line as u32, (text[start..pos].chars().count() + 1) as u32)
}

/// The reader's next event and the offset where it starts, or a located error for text that is
/// not well-formed XML.
pub(crate) fn read_located<'a>(
    reader: &mut Reader<&'a [u8]>,
    ctx: &XmlCtx<'_>,
) -> crate::error::Result<(u64, Event<'a>)> {
    let pos = next_event_at(reader, ctx.text);
    let ev = reader
        .read_event()
        .map_err(|e| ctx.err(reader.error_position(), format!("not well-formed XML: {e}")))?;
    Ok((pos, ev))
}

/// Where the reader's next event starts: its offset, past the white space that trimming drops.
fn next_event_at(reader: &Reader<&[u8]>, text: &str) -> u64 {
    let mut p = usize::try_from(reader.buffer_position())
        .unwrap_or(text.len())
        .min(text.len());
    // the reader's offset may fall inside a multi-byte character (after a byte-order mark)
    while !text.is_char_boundary(p) {
        p += 1;
    }
    (p + text[p..].len() - text[p..].trim_start().len()) as u64
}

/// A file's name and text, to locate errors in it.
pub(crate) struct XmlCtx<'t> {
    pub(crate) file: &'t str,
    pub(crate) text: &'t str,
}

impl XmlCtx<'_> {
    /// A parse error at byte offset `pos`.
    pub(crate) fn err(&self, pos: u64, message: impl Into<String>) -> PomdpError {
        let (line, column) = line_col(self.text, usize::try_from(pos).unwrap_or(usize::MAX));
        located(self.file, line, column, message)
    }
}

/// A parse error in `file` at `line` and `column` (1-based).
pub(crate) fn located(
    file: &str,
    line: u32,
    column: u32,
    message: impl Into<String>,
) -> PomdpError {
    PomdpError::Parse(ParseError {
        file: file.to_string(),
        diagnostics: vec![Diagnostic {
            line,
            column,
            message: message.into(),
        }],
    })
}

/// The 1-based line and column of byte offset `pos` of the file at `path`, read again up to
/// there (a streamed reader keeps none of the text behind it). Columns count characters: every
/// byte in Latin-1, every byte that does not continue a UTF-8 sequence otherwise. A file that
/// cannot be read again gives what was read of it.
pub(crate) fn file_line_col(path: &std::path::Path, pos: u64, latin1: bool) -> (u32, u32) {
    use std::io::Read;
    let (mut line, mut column) = (1u64, 1u64);
    // continuation bytes still due for the last character counted: a character cut by `pos` is
    // not before it (as `line_col` rounds down to a character's start)
    let mut due = 0u8;
    if let Ok(f) = std::fs::File::open(path) {
        let mut r = f.take(pos);
        let mut buf = vec![0u8; 1 << 16];
        while let Ok(n) = r.read(&mut buf) {
            if n == 0 {
                break;
            }
            for &b in &buf[..n] {
                if b == b'\n' {
                    line += 1;
                    column = 1;
                    due = 0;
                } else if latin1 || b & 0xC0 != 0x80 {
                    column += 1;
                    due = match b {
                        _ if latin1 || b < 0xC0 => 0,
                        0xC0..=0xDF => 1,
                        0xE0..=0xEF => 2,
                        _ => 3,
                    };
                } else {
                    due = due.saturating_sub(1);
                }
            }
        }
    }
    if due > 0 {
        column -= 1;
    }
    let cap = |x: u64| u32::try_from(x).unwrap_or(u32::MAX);
    (cap(line), cap(column))
}
