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
        PomdpError::Parse(ParseError {
            file: self.file.to_string(),
            diagnostics: vec![Diagnostic {
                line,
                column,
                message: message.into(),
            }],
        })
    }
}
