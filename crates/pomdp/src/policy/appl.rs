//! APPL's `.policy` XML, as `pomdpsol` writes it: dense `<Vector>` elements inside one
//! `<AlphaVector>`, so that APPL's `pomdpsim`/`pomdpeval` and existing SARSOP wrappers read our
//! policies. The reader also takes the sparse form (`<SparseVector>` with `<Entry>i v</Entry>`).

use std::fmt::Write as _;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::io::BufRead;

use crate::xml::{file_line_col, located, XmlCtx};

use super::{
    AlphaVector, AlphaVectorPolicy, FactoredPolicy, LoadedPolicy, WindowedPolicy, WindowedVector,
};
use crate::error::Result;
use crate::factors::StateFactors;

/// Writes `policy` as APPL policy XML. `model` is the model's file name, recorded as pomdpsol
/// records it.
pub fn write_policy(policy: &AlphaVectorPolicy, model: &str) -> String {
    let mut out = Vec::new();
    // writing to memory cannot fail
    let _ = write_policy_to(&mut out, policy, model);
    String::from_utf8(out).unwrap_or_default()
}

/// Streams `policy` as APPL policy XML to `w`.
pub fn write_policy_to(
    w: &mut dyn std::io::Write,
    policy: &AlphaVectorPolicy,
    model: &str,
) -> std::io::Result<()> {
    let mut xml = PolicyWriter::start(w, policy.n_states(), policy.vectors().len(), model)?;
    for v in policy.vectors() {
        xml.vector(v.action, v.values.iter().copied())?;
    }
    xml.finish()
}

/// Streams `policy` in APPL's factored form for a model whose state splits as `factors`: each
/// vector once for every observed value `x`, over the hidden part (APPL's `pomdpsim` reads it
/// with the POMDPX model). A flat file holds |X| times the values of each of these.
pub fn write_factored_policy_to(
    w: &mut dyn std::io::Write,
    policy: &FactoredPolicy,
    model: &str,
) -> std::io::Result<()> {
    let f = policy.factors();
    let mut xml = PolicyWriter::start_factored(w, f, policy.len(), model)?;
    for x in 0..f.n_x() {
        for (a, v) in policy.vectors_at(x) {
            xml.vector_at(a, x, v.iter().copied())?;
        }
    }
    xml.finish()
}

/// Writes APPL policy XML one vector at a time, so that a solver can stream its vectors from
/// its own storage without building a policy first.
pub struct PolicyWriter<'w> {
    w: &'w mut dyn std::io::Write,
    /// The vector being written, whole: one write per vector.
    line: Vec<u8>,
}

impl<'w> PolicyWriter<'w> {
    /// Writes the header for `vectors` vectors of `n_states` values. The file is ASCII (anything
    /// else in `model` is written as a character reference), so its ISO-8859-1 declaration, which
    /// pomdpsol writes, is true whatever the model's name.
    pub fn start(
        w: &'w mut dyn std::io::Write,
        n_states: usize,
        vectors: usize,
        model: &str,
    ) -> std::io::Result<Self> {
        Self::header(w, n_states, 1, vectors, model)
    }

    /// Writes the header of a factored policy (APPL's MOMDP form): `vectors` vectors of `n_y`
    /// values each, for `n_x` values of the observed part ([`StateFactors`]). Each is then
    /// written with [`PolicyWriter::vector_at`].
    pub fn start_factored(
        w: &'w mut dyn std::io::Write,
        factors: &StateFactors,
        vectors: usize,
        model: &str,
    ) -> std::io::Result<Self> {
        Self::header(w, factors.n_y(), factors.n_x(), vectors, model)
    }

    fn header(
        w: &'w mut dyn std::io::Write,
        length: usize,
        n_obs_values: usize,
        vectors: usize,
        model: &str,
    ) -> std::io::Result<Self> {
        let mut name = String::new();
        for c in model.chars() {
            match c {
                '&' => name.push_str("&amp;"),
                '"' => name.push_str("&quot;"),
                '<' => name.push_str("&lt;"),
                '>' => name.push_str("&gt;"),
                c if c.is_ascii() && !c.is_ascii_control() => name.push(c),
                c => {
                    let _ = write!(name, "&#{};", c as u32);
                }
            }
        }
        w.write_all(b"<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>\n\n")?;
        writeln!(
            w,
            "<Policy version=\"0.1\" type=\"value\" model=\"{name}\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" xsi:noNamespaceSchemaLocation=\"policyx.xsd\">"
        )?;
        writeln!(
            w,
            "<AlphaVector vectorLength=\"{length}\" numObsValue=\"{n_obs_values}\" numVectors=\"{vectors}\">"
        )?;
        Ok(PolicyWriter {
            w,
            line: Vec::new(),
        })
    }

    /// Writes one vector.
    pub fn vector(
        &mut self,
        action: usize,
        values: impl Iterator<Item = f64>,
    ) -> std::io::Result<()> {
        self.vector_at(action, 0, values)
    }

    /// Writes one vector for the observed value `obs_value` (0 in a flat policy).
    pub fn vector_at(
        &mut self,
        action: usize,
        obs_value: usize,
        values: impl Iterator<Item = f64>,
    ) -> std::io::Result<()> {
        use std::io::Write as _;
        let line = &mut self.line;
        line.clear();
        // writing to a vector cannot fail
        let _ = write!(
            line,
            "<Vector action=\"{action}\" obsValue=\"{obs_value}\">"
        );
        // the last value written and where its text is: most values of a dense vector repeat
        // the one before (98.5 % in RockSample 7,8's), so most are copied, not formatted again
        let mut last: Option<(u64, std::ops::Range<usize>)> = None;
        for x in values {
            let start = line.len();
            match &last {
                Some((bits, text)) if *bits == x.to_bits() => line.extend_from_within(text.clone()),
                _ => {
                    let _ = write!(line, "{x:?} ");
                }
            }
            last = Some((x.to_bits(), start..line.len()));
        }
        line.extend_from_slice(b"</Vector>\n");
        self.w.write_all(line)
    }

    /// Closes the document.
    pub fn finish(self) -> std::io::Result<()> {
        self.w.write_all(b"</AlphaVector> </Policy>\n")
    }
}

/// Writes `policy` to `path` (atomically for a regular file; see [`crate::io`]).
pub fn write_policy_file(
    policy: &AlphaVectorPolicy,
    model: &str,
    path: impl AsRef<std::path::Path>,
) -> Result<()> {
    crate::io::write_with(path.as_ref(), |w| write_policy_to(w, policy, model))
}

/// Where a policy's text comes from, to locate errors in it.
enum Origin<'t> {
    /// Text in memory.
    Text(&'t str),
    /// A file streamed, read again up to an error to find its line (Latin-1 or UTF-8).
    File {
        path: &'t std::path::Path,
        latin1: bool,
    },
}

/// A policy's file name and origin, to locate errors.
struct Ctx<'t> {
    file: &'t str,
    origin: Origin<'t>,
}

impl Ctx<'_> {
    /// A parse error at byte offset `pos`.
    fn err(&self, pos: u64, message: impl Into<String>) -> crate::error::PomdpError {
        match self.origin {
            Origin::Text(text) => XmlCtx {
                file: self.file,
                text,
            }
            .err(pos, message),
            Origin::File { path, latin1 } => {
                let (line, column) = file_line_col(path, pos, latin1);
                located(self.file, line, column, message)
            }
        }
    }

    fn latin1(&self) -> bool {
        matches!(self.origin, Origin::File { latin1: true, .. })
    }
}

fn attr_usize(ctx: &Ctx<'_>, pos: u64, e: &BytesStart<'_>, name: &str) -> Result<Option<usize>> {
    let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    let attr = e
        .try_get_attribute(name)
        .map_err(|err| ctx.err(pos, format!("bad attribute in <{tag}>: {err}")))?;
    let Some(attr) = attr else { return Ok(None) };
    let value = attr
        .unescape_value()
        .map_err(|err| ctx.err(pos, format!("bad attribute `{name}` in <{tag}>: {err}")))?;
    value.trim().parse::<usize>().map(Some).map_err(|_| {
        ctx.err(
            pos,
            format!(
                "attribute `{name}` of <{tag}> must be a non-negative integer, found {value:?}"
            ),
        )
    })
}

fn numbers(ctx: &Ctx<'_>, pos: u64, text: &str, what: &str) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    push_numbers(ctx, pos, text, what, &mut out, usize::MAX)?;
    Ok(out)
}

/// Appends the numbers of `text` to `out`, up to `limit` of them in `out`. Returns false, with
/// `out` at the limit, when `text` holds more.
fn push_numbers(
    ctx: &Ctx<'_>,
    pos: u64,
    text: &str,
    what: &str,
    out: &mut Vec<f64>,
    limit: usize,
) -> Result<bool> {
    // a number written as the one before it is that number again: most values of a dense
    // vector repeat the one before, and comparing the text is cheaper than parsing it
    let mut last: Option<(&str, f64)> = None;
    for t in text.split_ascii_whitespace() {
        if out.len() == limit {
            return Ok(false);
        }
        let x = match last {
            Some((before, x)) if before == t => x,
            _ => {
                let x = t
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| ctx.err(pos, format!("{what}: `{t}` is not a finite number")))?;
                last = Some((t, x));
                x
            }
        };
        out.push(x);
    }
    Ok(true)
}

enum Open {
    Dense {
        action: usize,
        pos: u64,
        values: Vec<f64>,
    },
    Sparse {
        action: usize,
        entries: Vec<(usize, f64)>,
    },
}

/// Reads APPL policy XML (dense or sparse vectors). `n_actions` bounds the actions named; the
/// vector length comes from the file's `vectorLength`.
pub fn read_policy(text: &str, file: &str, n_actions: usize) -> Result<AlphaVectorPolicy> {
    read_policy_named(text, file, n_actions).map(|(p, _)| p)
}

/// [`read_policy`], also returning the `model="…"` the file names (the model it was solved for),
/// when it names one.
pub fn read_policy_named(
    text: &str,
    file: &str,
    n_actions: usize,
) -> Result<(AlphaVectorPolicy, Option<String>)> {
    flat_only(read_policy_for(text, file, n_actions, None)?, file)
}

/// The flat policy read without factors (a factored file is refused while it is read, so the
/// error is not reached).
fn flat_only(
    read: (LoadedPolicy, Option<String>),
    file: &str,
) -> Result<(AlphaVectorPolicy, Option<String>)> {
    match read {
        (LoadedPolicy::Flat(p), model) => Ok((p.to_flat(), model)),
        (LoadedPolicy::Factored(_), _) => Err(crate::error::PomdpError::invalid(
            "policy",
            format!("{file}: a factored policy needs the model's factors"),
        )),
    }
}

/// Reads APPL policy XML for a model whose state may split as `factors` (a POMDPX model's
/// `fullyObs` variables): a flat file (`numObsValue="1"`, vectors over every state) gives
/// [`LoadedPolicy::Flat`], a factored one (`numObsValue="|X|"`, vectors over the hidden part,
/// each for one `obsValue`) [`LoadedPolicy::Factored`]. Without `factors` a factored file is
/// refused. Also returns the `model="…"` the file names. The vectors may take as much memory as
/// a file of dense vectors this long could need (8 bytes for every 2 of text), and at least
/// [`crate::io::DEFAULT_READ_CAP`]; [`read_policy_for_within`] sets the limit.
pub fn read_policy_for(
    text: &str,
    file: &str,
    n_actions: usize,
    factors: Option<&StateFactors>,
) -> Result<(LoadedPolicy, Option<String>)> {
    let max_bytes = (4 * text.len() as u64).max(crate::io::DEFAULT_READ_CAP);
    read_policy_for_within(text, file, n_actions, factors, max_bytes)
}

/// [`read_policy_for`], refusing the file where its vectors would pass `max_bytes`: what the
/// vectors read hold (a flat file's as windows, [`WindowedPolicy`]; a factored one's whole), plus
/// 8 bytes a value for the one being read, however few the file writes (an empty
/// `<SparseVector>` is a whole vector of zeros while it is read). A file whose `numVectors`
/// already says the vectors could not fit is refused before any is read.
pub fn read_policy_for_within(
    text: &str,
    file: &str,
    n_actions: usize,
    factors: Option<&StateFactors>,
    max_bytes: u64,
) -> Result<(LoadedPolicy, Option<String>)> {
    let ctx = Ctx {
        file,
        origin: Origin::Text(text),
    };
    read_from(text.as_bytes(), &ctx, n_actions, factors, max_bytes)
}

/// The reader behind every form: events from `src`, one at a time, so that only the vector being
/// read is held besides the vectors read. Positions are byte offsets of `src`, located by `ctx`.
fn read_from<R: BufRead>(
    src: R,
    ctx: &Ctx<'_>,
    n_actions: usize,
    factors: Option<&StateFactors>,
    max_bytes: u64,
) -> Result<(LoadedPolicy, Option<String>)> {
    let mb = |bytes: f64| bytes / 1e6;
    let mut n_obs: usize = 1;
    let mut obs_of: Vec<usize> = Vec::new();
    let mut model: Option<String> = None;
    let mut reader = Reader::from_reader(src);
    let mut buf: Vec<u8> = Vec::new();
    let mut length: Option<usize> = None;
    let mut declared: Option<usize> = None;
    let mut seen_policy = false;
    let mut vectors = Vectors::default();
    let mut open: Option<Open> = None;
    let mut in_entry: Option<u64> = None;
    // the elements open, outermost first (only the four of a policy are let in)
    let mut open_elements: Vec<Vec<u8>> = Vec::new();
    loop {
        buf.clear();
        let at = reader.buffer_position();
        let ev = reader
            .read_event_into(&mut buf)
            .map_err(|e| ctx.err(reader.error_position(), format!("not well-formed XML: {e}")))?;
        // a streamed file is checked here, an event at a time (text in memory is a `str`)
        if !ctx.latin1() {
            if let Err(e) = std::str::from_utf8(&ev) {
                // the event's bytes start past its markup: `<`, `</`, `<?`, `<!--`, …
                let markup = match ev {
                    Event::Text(_) | Event::Eof => 0,
                    Event::Start(_) | Event::Empty(_) => 1,
                    Event::End(_) | Event::Decl(_) | Event::PI(_) => 2,
                    Event::Comment(_) => 4,
                    Event::CData(_) | Event::DocType(_) => 9,
                };
                let bad = at + markup + e.valid_up_to() as u64;
                return Err(ctx.err(bad, format!("byte {bad} of the file is not UTF-8 (the file must be UTF-8, or declare ISO-8859-1)")));
            }
        }
        // text is located at its first character that is not white space; white space alone,
        // between elements, is nothing
        let pos = match &ev {
            Event::Text(t) => {
                let lead = t.iter().take_while(|b| b.is_ascii_whitespace()).count();
                if lead == t.len() {
                    continue;
                }
                at + lead as u64
            }
            _ => at,
        };
        match ev {
            Event::Eof => {
                if let Some(name) = open_elements.last() {
                    let name = String::from_utf8_lossy(name);
                    return Err(ctx.err(
                        pos,
                        format!("the file ends inside <{name}>: it is cut short"),
                    ));
                }
                break;
            }
            Event::Start(_) | Event::Empty(_) => {
                let (e, self_closing) = match ev {
                    Event::Start(e) => (e, false),
                    Event::Empty(e) => (e, true),
                    _ => unreachable!(),
                };
                if !self_closing {
                    open_elements.push(e.name().as_ref().to_vec());
                }
                match e.name().as_ref() {
                    b"Policy" => {
                        seen_policy = true;
                        model = e.try_get_attribute("model").ok().flatten().and_then(|a| {
                            if ctx.latin1() {
                                let text: String = a.value.iter().map(|&b| b as char).collect();
                                quick_xml::escape::unescape(&text)
                                    .ok()
                                    .map(|v| v.into_owned())
                            } else {
                                a.unescape_value().ok().map(|v| v.into_owned())
                            }
                        });
                    }
                    b"AlphaVector" => {
                        let n = attr_usize(ctx, pos, &e, "vectorLength")?.ok_or_else(|| {
                            ctx.err(pos, "<AlphaVector> needs a `vectorLength` attribute")
                        })?;
                        let k = attr_usize(ctx, pos, &e, "numObsValue")?.unwrap_or(1);
                        if k > 1 {
                            match factors.filter(|f| f.is_mixed()) {
                                None => return Err(ctx.err(pos, format!("numObsValue={k}: this policy is factored by a model's fully observed variables (APPL's MOMDP form), and the model declares none; read it with the POMDPX model it was solved for"))),
                                Some(f) if k != f.n_x() => return Err(ctx.err(pos, format!("numObsValue={k}, but the model's fully observed variables take {} values", f.n_x()))),
                                Some(f) if n != f.n_y() => return Err(ctx.err(pos, format!("vectorLength={n}, but the model's hidden variables take {} values", f.n_y()))),
                                Some(_) => {}
                            }
                        }
                        n_obs = k.max(1);
                        length = Some(n);
                        declared = attr_usize(ctx, pos, &e, "numVectors")?;
                        // a flat file's vectors may each shrink to a window: the least they take
                        let least = if n_obs > 1 {
                            8 * n as u64
                        } else {
                            std::mem::size_of::<WindowedVector>() as u64
                        };
                        if let Some(d) =
                            declared.filter(|&d| (d as u64).saturating_mul(least) > max_bytes)
                        {
                            return Err(ctx.err(pos, format!("numVectors declares {d} vectors of {n} values: at least {:.0} MB, more than the {:.0} MB allowed for the policy's vectors", mb(d as f64 * least as f64), mb(max_bytes as f64))));
                        }
                    }
                    name @ (b"Vector" | b"SparseVector") => {
                        let Some(n) = length else {
                            return Err(
                                ctx.err(pos, "a vector outside <AlphaVector vectorLength=…>")
                            );
                        };
                        let action = attr_usize(ctx, pos, &e, "action")?
                            .ok_or_else(|| ctx.err(pos, "a vector needs an `action` attribute"))?;
                        if action >= n_actions {
                            return Err(ctx.err(pos, format!("action {action} is out of range: the model has {n_actions} actions")));
                        }
                        let x = attr_usize(ctx, pos, &e, "obsValue")?.unwrap_or(0);
                        if x >= n_obs {
                            return Err(ctx.err(pos, if n_obs == 1 {
                                format!("obsValue={x}: the file declares numObsValue=1, a plain POMDP policy (obsValue 0)")
                            } else {
                                format!("obsValue={x} is out of range: numObsValue is {n_obs}")
                            }));
                        }
                        // the vector is read whole before it is stored
                        if vectors.bytes.saturating_add(8 * n as u64) > max_bytes {
                            return Err(ctx.err(pos, format!("the {} vectors before this one hold {:.0} MB, and it needs {:.0} MB while it is read: more than the {:.0} MB allowed for the policy's vectors", vectors.len(), mb(vectors.bytes as f64), mb(8.0 * n as f64), mb(max_bytes as f64))));
                        }
                        obs_of.push(x);
                        let dense = name == b"Vector";
                        let o = if dense {
                            Open::Dense {
                                action,
                                pos,
                                values: Vec::new(),
                            }
                        } else {
                            Open::Sparse {
                                action,
                                entries: Vec::new(),
                            }
                        };
                        if self_closing {
                            vectors.push(finish(ctx, o, n)?, n_obs > 1);
                        } else {
                            open = Some(o);
                        }
                    }
                    b"Entry" => {
                        if !matches!(open, Some(Open::Sparse { .. })) {
                            return Err(ctx.err(pos, "<Entry> outside <SparseVector>"));
                        }
                        if !self_closing {
                            in_entry = Some(pos);
                        }
                    }
                    other => {
                        let name = String::from_utf8_lossy(other);
                        return Err(ctx.err(pos, format!("unexpected element <{name}>; expected <Policy>, <AlphaVector>, <Vector>, <SparseVector> or <Entry>")));
                    }
                }
            }
            Event::Text(t) => {
                let s = t
                    .unescape()
                    .map_err(|e| ctx.err(pos, format!("bad text: {e}")))?;
                match (&mut open, in_entry) {
                    (Some(Open::Dense { pos, values, .. }), _) => {
                        // the vector's whole length at its first value: the count of vectors
                        // times this length was checked against the limit where it opened
                        let n = length.unwrap_or(0);
                        if values.capacity() == 0 {
                            values.reserve_exact(n);
                        }
                        if !push_numbers(ctx, *pos, &s, "a <Vector>", values, n)? {
                            return Err(ctx.err(
                                *pos,
                                format!("a <Vector> holds more than vectorLength={n} values"),
                            ));
                        }
                    }
                    (Some(Open::Sparse { entries, .. }), Some(epos)) => {
                        let v = numbers(ctx, epos, &s, "an <Entry>")?;
                        let n = length.unwrap_or(0);
                        match v[..] {
                            [i, x] if i >= 0.0 && i.fract() == 0.0 && (i as usize) < n => entries.push((i as usize, x)),
                            _ => return Err(ctx.err(epos, format!("an <Entry> holds `index value` with 0 ≤ index < {n}, found {:?}", s.trim()))),
                        }
                    }
                    _ => {
                        return Err(ctx.err(
                            pos,
                            format!(
                                "unexpected text {:?}",
                                s.trim().chars().take(40).collect::<String>()
                            ),
                        ))
                    }
                }
            }
            Event::End(e) => {
                open_elements.pop();
                match e.name().as_ref() {
                    b"Vector" | b"SparseVector" => {
                        if let Some(o) = open.take() {
                            vectors.push(finish(ctx, o, length.unwrap_or(0))?, n_obs > 1);
                        }
                    }
                    b"Entry" => in_entry = None,
                    _ => {}
                }
            }
            _ => {}
        }
    }
    let end = reader.buffer_position();
    if !seen_policy {
        return Err(ctx.err(0, "no <Policy> element: this is not an APPL policy file"));
    }
    let n = length.ok_or_else(|| ctx.err(end, "no <AlphaVector> element"))?;
    if let Some(d) = declared {
        if d != vectors.len() {
            return Err(ctx.err(
                end,
                format!("numVectors says {d}, the file holds {}", vectors.len()),
            ));
        }
    }
    let policy = match factors {
        Some(f) if n_obs > 1 => LoadedPolicy::Factored(
            FactoredPolicy::new(f.clone(), n_actions, obs_of.into_iter().zip(vectors.whole))
                .map_err(|e| ctx.err(end, e.to_string()))?,
        ),
        _ => LoadedPolicy::Flat(
            WindowedPolicy::new(n, n_actions, vectors.windowed)
                .map_err(|e| ctx.err(end, e.to_string()))?,
        ),
    };
    Ok((policy, model))
}

/// The vectors read: whole for a factored file, as windows for a flat one.
#[derive(Default)]
struct Vectors {
    whole: Vec<AlphaVector>,
    windowed: Vec<WindowedVector>,
    /// What they hold, in bytes.
    bytes: u64,
}

impl Vectors {
    fn push(&mut self, v: AlphaVector, factored: bool) {
        if factored {
            self.bytes += (std::mem::size_of::<AlphaVector>() + 8 * v.values.len()) as u64;
            self.whole.push(v);
        } else {
            let w = WindowedVector::new(v.action, &v.values);
            self.bytes += w.bytes() as u64;
            self.windowed.push(w);
        }
    }

    fn len(&self) -> usize {
        self.whole.len() + self.windowed.len()
    }
}

fn finish(ctx: &Ctx<'_>, o: Open, n: usize) -> Result<AlphaVector> {
    match o {
        Open::Dense {
            action,
            pos,
            values,
        } => {
            if values.len() != n {
                return Err(ctx.err(
                    pos,
                    format!(
                        "a <Vector> holds {} values, vectorLength is {n}",
                        values.len()
                    ),
                ));
            }
            Ok(AlphaVector { action, values })
        }
        Open::Sparse {
            action, entries, ..
        } => {
            let mut values = vec![0.0; n];
            for (i, x) in entries {
                values[i] = x;
            }
            Ok(AlphaVector { action, values })
        }
    }
}

/// Whether the XML declaration at the start of `bytes` names ISO-8859-1 (Latin-1).
fn declares_latin1(bytes: &[u8]) -> bool {
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(200)]).to_ascii_lowercase();
    head.starts_with("<?xml")
        && head.split("?>").next().is_some_and(|decl| {
            decl.contains("iso-8859-1") || decl.contains("latin1") || decl.contains("latin-1")
        })
}

/// Reads a policy file from disk: UTF-8, or Latin-1 when its XML declaration says ISO-8859-1.
pub fn read_policy_file(
    path: impl AsRef<std::path::Path>,
    n_actions: usize,
) -> Result<AlphaVectorPolicy> {
    read_policy_file_named(path, n_actions).map(|(p, _)| p)
}

/// [`read_policy_file`], also returning the model the file names ([`read_policy_named`]).
pub fn read_policy_file_named(
    path: impl AsRef<std::path::Path>,
    n_actions: usize,
) -> Result<(AlphaVectorPolicy, Option<String>)> {
    let path = path.as_ref();
    flat_only(
        read_policy_file_within(path, n_actions, None, crate::io::DEFAULT_READ_CAP)?,
        &path.display().to_string(),
    )
}

/// [`read_policy_for`] on a file (UTF-8, or Latin-1 when its XML declaration says ISO-8859-1),
/// refused above [`crate::io::DEFAULT_READ_CAP`] bytes.
pub fn read_policy_file_for(
    path: impl AsRef<std::path::Path>,
    n_actions: usize,
    factors: Option<&StateFactors>,
) -> Result<(LoadedPolicy, Option<String>)> {
    read_policy_file_within(path, n_actions, factors, crate::io::DEFAULT_READ_CAP)
}

/// [`read_policy_file_for`], refusing a file above `cap_bytes` (from its size, before anything
/// is read), and vectors that would take more than `cap_bytes` ([`read_policy_for_within`]). A
/// regular file is streamed: only the vectors are held, not the text (a flat policy of a large
/// model is large: 15 000 vectors over RockSample 7,8's 12 545 states are 1.4 GB of text and
/// 1.5 GB of vectors). A stream such as a pipe is read whole first, up to `cap_bytes`.
pub fn read_policy_file_within(
    path: impl AsRef<std::path::Path>,
    n_actions: usize,
    factors: Option<&StateFactors>,
    cap_bytes: u64,
) -> Result<(LoadedPolicy, Option<String>)> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let (f, size) = crate::io::open_capped(path, cap_bytes)?;
    if size.is_none() {
        return read_policy_for_within(
            &policy_text(path, cap_bytes)?,
            &file,
            n_actions,
            factors,
            cap_bytes,
        );
    }
    let mut src = std::io::BufReader::with_capacity(1 << 16, f);
    let head = src
        .fill_buf()
        .map_err(|source| crate::error::PomdpError::Input {
            path: path.to_path_buf(),
            source,
        })?;
    let ctx = Ctx {
        file: &file,
        origin: Origin::File {
            path,
            latin1: declares_latin1(head),
        },
    };
    read_from(src, &ctx, n_actions, factors, cap_bytes)
}

/// A policy file's text, capped at `cap` bytes.
fn policy_text(path: &std::path::Path, cap: u64) -> Result<String> {
    let bytes = crate::io::read_bytes_capped(path, cap)?;
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        // pomdpsol (and we) declare ISO-8859-1: such a file is read as Latin-1, byte by byte
        Err(e) if declares_latin1(e.as_bytes()) => {
            e.as_bytes().iter().map(|&b| b as char).collect()
        }
        Err(e) => return Err(crate::io::not_utf8(path, e)),
    };
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiger_like() -> AlphaVectorPolicy {
        AlphaVectorPolicy::new(
            2,
            3,
            vec![
                AlphaVector {
                    action: 0,
                    values: vec![19.37, 19.37],
                },
                AlphaVector {
                    action: 1,
                    values: vec![-81.5975, 28.4025],
                },
                AlphaVector {
                    action: 2,
                    values: vec![1e-7, -3.0],
                },
            ],
        )
        .unwrap()
    }

    #[test]
    fn dense_round_trip() {
        let p = tiger_like();
        let text = write_policy(&p, "tiger.pomdp");
        assert!(text.contains("<Vector action=\"1\" obsValue=\"0\">-81.5975 28.4025 </Vector>"));
        assert_eq!(read_policy(&text, "x.policy", 3).unwrap(), p);
    }

    #[test]
    fn the_model_name_round_trips_in_ascii() {
        let p = tiger_like();
        let text = write_policy(&p, "tigré <&\"> .pomdp");
        assert!(text.is_ascii());
        let (q, model) = read_policy_named(&text, "x.policy", 3).unwrap();
        assert_eq!(q, p);
        assert_eq!(model.as_deref(), Some("tigré <&\"> .pomdp"));
    }

    #[test]
    fn a_policy_file_is_read_up_to_its_cap_and_refused_above_it() {
        let p = tiger_like();
        let text = write_policy(&p, "tiger.pomdp");
        let dir = std::env::temp_dir().join(format!("barkeep-policy-cap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tiger.policy");
        std::fs::write(&path, &text).unwrap();
        let size = text.len() as u64;
        let read = read_policy_file_within(&path, 3, None, size);
        let refused = read_policy_file_within(&path, 3, None, size - 1);
        std::fs::remove_dir_all(&dir).unwrap();
        match read.unwrap() {
            (LoadedPolicy::Flat(q), _) => assert_eq!(q.to_flat(), p),
            (LoadedPolicy::Factored(_), _) => panic!("a flat file read as factored"),
        }
        let e = refused.unwrap_err().to_string();
        assert!(e.contains("too large"), "{e}");
    }

    #[test]
    fn a_file_is_streamed_to_the_same_policy_and_the_same_located_errors() {
        let dir =
            std::env::temp_dir().join(format!("barkeep-policy-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let from_file = |name: &str, bytes: &[u8]| {
            let path = dir.join(name);
            std::fs::write(&path, bytes).unwrap();
            read_policy_file_within(&path, 3, None, 1 << 20)
                .map_err(|e| e.to_string().replacen(&path.display().to_string(), name, 1))
        };
        let from_text = |name: &str, text: &str| {
            read_policy_for_within(text, name, 3, None, 1 << 20).map_err(|e| e.to_string())
        };
        let p = tiger_like();
        let text = write_policy(&p, "tiger.pomdp");
        assert_eq!(
            from_file("t.policy", text.as_bytes()),
            from_text("t.policy", &text)
        );
        // errors on later lines, in attributes, in text after multi-byte characters, at the end
        let bad = [
            "<Policy>\n<AlphaVector vectorLength=\"2\">\n<Vector action=\"0\">1 x</Vector></AlphaVector></Policy>",
            "<Policy model=\"é\">\n\n  <AlphaVector vectorLength=\"2\">\n <Vector action=\"7\">1 2</Vector></AlphaVector></Policy>",
            "<!-- é -->\n<Policy><AlphaVector vectorLength=\"2\">\n  <Vector action=\"0\">1 2 3</Vector></AlphaVector></Policy>",
            "<Policy><AlphaVector vectorLength=\"1\" numVectors=\"2\">\n<Vector action=\"0\">1</Vector></AlphaVector></Policy>",
            "<Policy>\n  stray text <AlphaVector vectorLength=\"1\"/></Policy>",
            "<Policy><AlphaVector vectorLength=\"1\">\n<Vector action=\"0\">1</Vector>",
            "<Policy><AlphaVector vectorLength=\"1\">\n<Vector action=\"0\">1</Vectr></AlphaVector></Policy>",
        ];
        for (i, doc) in bad.iter().enumerate() {
            let name = format!("b{i}.policy");
            let (f, t) = (from_file(&name, doc.as_bytes()), from_text(&name, doc));
            assert!(t.is_err(), "{doc}");
            assert_eq!(f, t, "{doc}");
        }
        // a byte that is not UTF-8 is refused where it is; in a file that declares ISO-8859-1 it
        // is a Latin-1 character
        let doc = |decl: &str| {
            let mut b = format!("<?xml version=\"1.0\"{decl}?>\n<Policy model=\"tigr").into_bytes();
            b.push(0xE9);
            b.extend_from_slice(&text.as_bytes()[text.find(".pomdp\"").unwrap()..]);
            b
        };
        let e = from_file("u.policy", &doc("")).unwrap_err();
        assert!(
            e.starts_with("u.policy:2:20:") && e.contains("not UTF-8"),
            "{e}"
        );
        let (q, model) = from_file("l.policy", &doc(" encoding=\"ISO-8859-1\"")).unwrap();
        assert_eq!(model.as_deref(), Some("tigré.pomdp"));
        assert_eq!(q, LoadedPolicy::from(p));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sparse_vectors_are_read() {
        let text = r#"<?xml version="1.0"?><Policy version="0.1" type="value"><AlphaVector vectorLength="3" numObsValue="1" numVectors="2">
<SparseVector action="1" obsValue="0"><Entry>2 -4.5</Entry><Entry>0 1</Entry></SparseVector>
<SparseVector action="0" obsValue="0"></SparseVector>
</AlphaVector></Policy>"#;
        let p = read_policy(text, "s.policy", 2).unwrap();
        assert_eq!(p.vectors()[0].values, vec![1.0, 0.0, -4.5]);
        assert_eq!(p.vectors()[1].values, vec![0.0; 3]);
    }

    #[test]
    fn factored_policies_round_trip_and_need_the_models_factors() {
        let f = StateFactors::new(vec![2, 3], vec![true, false]).unwrap();
        let flat = AlphaVectorPolicy::new(
            6,
            2,
            vec![
                AlphaVector {
                    action: 1,
                    values: vec![1.0, 2.0, 3.0, -1e300, -1e300, -1e300],
                },
                AlphaVector {
                    action: 0,
                    values: vec![0.5, -2.0, 7.25, 4.0, 5.0, 6.0],
                },
            ],
        )
        .unwrap();
        let p = FactoredPolicy::from_flat(&flat, f.clone(), -1e299).unwrap();
        let mut out = Vec::new();
        write_factored_policy_to(&mut out, &p, "m.pomdpx").unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.contains(r#"<AlphaVector vectorLength="3" numObsValue="2" numVectors="3">"#));
        assert!(text.contains(r#"<Vector action="0" obsValue="1">4.0 5.0 6.0 </Vector>"#));
        let (q, model) = read_policy_for(&text, "m.policy", 2, Some(&f)).unwrap();
        assert_eq!(q, LoadedPolicy::Factored(p));
        assert_eq!(model.as_deref(), Some("m.pomdpx"));
        // a flat reader, or a model without observed variables, refuses it by name
        let e = read_policy(&text, "m.policy", 2).unwrap_err().to_string();
        assert!(
            e.starts_with("m.policy:") && e.contains("numObsValue=2"),
            "{e}"
        );
        // a model whose observed part has another size
        let g = StateFactors::new(vec![3, 2], vec![true, false]).unwrap();
        let e = read_policy_for(&text, "m.policy", 2, Some(&g))
            .unwrap_err()
            .to_string();
        assert!(e.contains("take 3 values"), "{e}");
        let bad = text.replace(r#"obsValue="1""#, r#"obsValue="2""#);
        let e = read_policy_for(&bad, "m.policy", 2, Some(&f))
            .unwrap_err()
            .to_string();
        assert!(e.contains("obsValue=2 is out of range"), "{e}");
        // a flat file still reads as flat for a factored model
        let (q, _) = read_policy_for(&write_policy(&flat, "m"), "f", 2, Some(&f)).unwrap();
        assert_eq!(q, LoadedPolicy::from(flat));
    }

    #[test]
    fn repeated_values_are_written_and_read_as_each_on_its_own() {
        // the writer copies a value's text when it repeats the one before, and the reader reuses
        // a number when its text repeats: runs, alternations, and 0 against −0 (equal numbers
        // with other bits and other text) must come out as each formatted on its own
        let values = vec![
            -73.5, -73.5, -73.5, 0.0, -0.0, -0.0, 0.0, 1e-7, 1e-7, 2.5, -73.5, 2.5, 2.5, 1e300,
        ];
        let p = AlphaVectorPolicy::new(
            values.len(),
            2,
            vec![
                AlphaVector {
                    action: 1,
                    values: values.clone(),
                },
                AlphaVector {
                    action: 0,
                    values: values.iter().rev().copied().collect(),
                },
            ],
        )
        .unwrap();
        let text = write_policy(&p, "runs.pomdp");
        let plain: String = values.iter().map(|x| format!("{x:?} ")).collect();
        assert!(
            text.contains(&format!(
                "<Vector action=\"1\" obsValue=\"0\">{plain}</Vector>"
            )),
            "{text}"
        );
        let back = read_policy(&text, "runs.policy", 2).unwrap();
        for (a, b) in back.vectors().iter().zip(p.vectors()) {
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.values), bits(&b.values));
        }
        // a bad number after a repeated good one is still refused, where it is
        let bad = "<Policy><AlphaVector vectorLength=\"3\"><Vector action=\"0\">1 1 1x</Vector></AlphaVector></Policy>";
        let e = read_policy(bad, "b.policy", 1).unwrap_err().to_string();
        assert!(e.contains("`1x`"), "{e}");
    }

    #[test]
    fn vectors_past_the_limit_are_refused_before_they_are_made() {
        // a flat file's vectors are kept as windows, but each is read whole first: three of
        // 1000 distinct values are 24 kB held, and the third needs 8 kB more while it is read
        let distinct: String = (0..1000).map(|i| format!("{i} ")).collect();
        let doc = |declared: &str, vector: &str| {
            format!(
                "<Policy><AlphaVector vectorLength=\"1000\"{declared}>\n{}</AlphaVector></Policy>",
                vector.repeat(3)
            )
        };
        let dense = format!("<Vector action=\"0\">{distinct}</Vector>\n");
        let read = |text: &str, max| read_policy_for_within(text, "p.policy", 1, None, max);
        let e = read(&doc("", &dense), 20_000).unwrap_err().to_string();
        assert!(
            e.starts_with("p.policy:4:") && e.contains("the 2 vectors before this one"),
            "{e}"
        );
        assert_eq!(read(&doc("", &dense), 25_000).unwrap().0.len(), 3);
        // an empty <SparseVector> is a whole vector of zeros while it is read, and no window
        let empty = "<SparseVector action=\"0\" obsValue=\"0\"/>\n";
        assert!(read(&doc("", empty), 7_999).is_err());
        assert_eq!(read(&doc("", empty), 8_200).unwrap().0.len(), 3);
        // a declared count past the least the vectors could take is refused before any is read
        let e = read(&doc(" numVectors=\"3\"", empty), 100)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("p.policy:1:") && e.contains("numVectors declares 3"),
            "{e}"
        );
    }

    #[test]
    fn errors_are_located() {
        let bad = "<Policy>\n<AlphaVector vectorLength=\"2\">\n<Vector action=\"0\">1 x</Vector></AlphaVector></Policy>";
        let e = read_policy(bad, "b.policy", 1).unwrap_err().to_string();
        assert!(e.starts_with("b.policy:3:") && e.contains("`x`"), "{e}");
        let short = "<Policy><AlphaVector vectorLength=\"3\"><Vector action=\"0\">1 2</Vector></AlphaVector></Policy>";
        assert!(read_policy(short, "s", 1)
            .unwrap_err()
            .to_string()
            .contains("2 values"));
        let act = "<Policy><AlphaVector vectorLength=\"1\"><Vector action=\"5\">1</Vector></AlphaVector></Policy>";
        assert!(read_policy(act, "a", 2)
            .unwrap_err()
            .to_string()
            .contains("out of range"));
        assert!(read_policy("<Policy><AlphaVector", "t", 2).is_err());
        assert!(read_policy("hello", "h", 2).is_err());
        // found by fuzzing: a byte-order mark and multi-byte text must not split a character
        assert!(read_policy("\u{feff}<?x j'?><?'e {\u{1a7}\u{700}?><Policy>", "bom", 2).is_err());
    }
}
