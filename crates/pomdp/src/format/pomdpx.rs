//! The POMDPX reader (APPL's factored XML format), flattened into a [`TabularPomdp`].
//!
//! What is read: `<Discount>`; `<Variable>` with `<StateVar vnamePrev vnameCurr fullyObs>`,
//! `<ObsVar vname>`, one `<ActionVar vname>` and `<RewardVar vname>`, their values as
//! `<ValueEnum>` names or `<NumValues>` (named `s0…`, `o0…`, `a0…` as APPL names them);
//! `<InitialStateBelief>`, `<StateTransitionFunction>` and `<ObsFunction>` as `<CondProb>`s and
//! `<RewardFunction>` as `<Func>`s, each with a `TBL` `<Parameter>` of `<Entry>`s: an `<Instance>`
//! of one token per parent (and, in a `<CondProb>`, one for the variable itself) — a value, `*`
//! (every value, one number for all) or `-` (every value, one number each, in row-major order
//! over the `-` positions) — and a `<ProbTable>` / `<ValueTable>` of numbers or the keywords
//! `identity` (two `-` positions of one size) and `uniform`. Later entries override earlier ones.
//!
//! The state is the product of the state variables (the first the most significant digit), the
//! observation the product of the observation variables; transitions multiply each variable's
//! `CondProb` (parents: the action and previous-step variables), observations likewise (parents:
//! the action and current-step variables), rewards sum the `Func`s (parents: the action and
//! previous-step variables). Not read, with a clear error: the decision-diagram (`DD`) parameter
//! form, parents outside those, and more than one action variable.
//!
//! A `fullyObs="true"` state variable is seen at every step, as in APPL's MOMDP: the flat
//! observation is the product of the fully observed variables' new values and the observation
//! variables (in that order, the first the most significant). The model also declares them as
//! its [`StateFactors`] (observed part and hidden part, as APPL indexes them), which the factored
//! form of a policy is written and read with.
//!
//! The file is read in one pass of XML events into its element tree (small for a factored file;
//! a flat file's is a few times its text), counted against [`Limits::max_bytes`] as it grows;
//! every table's size and the flat model's are then checked against what the tree leaves of it
//! before they are allocated, and every problem is reported with its line and column.

use std::borrow::Cow;
use std::collections::HashMap;

use quick_xml::events::Event;
use quick_xml::Reader;

use super::reader::{Limits, ReadOptions};
use crate::error::Result;
use crate::factors::StateFactors;
use crate::model::ValueKind;
use crate::sparse::{RowsBuilder, SparseMatrix};
use crate::tabular::{TabularParts, TabularPomdp};
use crate::xml::{read_located, XmlCtx};

/// Reads a POMDPX model from text. `file` names the source in messages.
pub fn read_pomdpx(text: &[u8], file: &str) -> Result<TabularPomdp> {
    read_pomdpx_with(text, file, &ReadOptions::default())
}

/// Reads a POMDPX model with explicit options (the row tolerance and the size limits).
pub fn read_pomdpx_with(text: &[u8], file: &str, opts: &ReadOptions) -> Result<TabularPomdp> {
    let text = match std::str::from_utf8(text) {
        Ok(t) => t,
        Err(e) => {
            let valid = std::str::from_utf8(&text[..e.valid_up_to()]).unwrap_or("");
            let ctx = Ctx { file, text: valid };
            return Err(ctx.err(
                valid.len() as u64,
                "the file is not UTF-8 text (POMDPX files are XML)",
            ));
        }
    };
    let ctx = Ctx { file, text };
    let (root, tree_bytes) = parse_tree(&ctx, opts.limits.max_bytes)?;
    // the element tree is held while the model is built: what it takes is not the model's
    let mut opts = *opts;
    opts.limits.max_bytes = opts.limits.max_bytes.saturating_sub(tree_bytes);
    let model = Model::read(&ctx, &root, &opts.limits)?;
    model.flatten(&ctx, &opts)
}

/// True when `text` looks like XML (its first non-blank byte is `<`): how a caller tells a
/// POMDPX file from a `.pomdp` one, whose first token never starts with `<`.
pub fn looks_like_xml(text: &[u8]) -> bool {
    let start = text.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(text);
    start
        .iter()
        .find(|b| !b.is_ascii_whitespace())
        .is_some_and(|&b| b == b'<')
}

/// The entries of one table may write at most this many times its cells in all (at least
/// [`MIN_WRITES`]): APPL's files write each cell about once.
const WRITES_PER_CELL: usize = 64;
/// The fewest writes a table's entries are allowed in all.
const MIN_WRITES: usize = 1 << 24;

/// A table of at most this many cells is kept dense; a larger one (a flat model's transitions,
/// `|A|·|S|²` cells) keeps only its non-zero cells, at most [`Limits::max_entries`] of them.
const DENSE_CELLS: usize = 1 << 24;

/// Flattening indexes the non-zeros of a table's rows when a row has at least this many cells.
const INDEXED_ROW_CELLS: usize = 16;

/// The deepest element nesting accepted (POMDPX needs 6).
const MAX_DEPTH: usize = 64;

type Ctx<'t> = XmlCtx<'t>;

/// One element: its name, attributes, text and children, and where it starts. The name and (when
/// it holds no entity) the text are slices of the document, not copies: a flat file's tree is
/// tens of millions of `<Entry>`, `<Instance>` and `<ProbTable>` elements.
#[derive(Debug, Default)]
struct El<'t> {
    name: &'t str,
    attrs: Vec<(String, String)>,
    text: Cow<'t, str>,
    children: Vec<El<'t>>,
    pos: u64,
}

/// Adds a piece of an element's text (pieces are joined by a space). Returns the bytes this
/// added to what the text holds of its own (a slice of the document holds none).
fn add_text<'t>(text: &mut Cow<'t, str>, piece: Cow<'t, str>) -> u64 {
    let own = |t: &Cow<'_, str>| match t {
        Cow::Owned(s) => s.capacity() as u64,
        Cow::Borrowed(_) => 0,
    };
    let before = own(text);
    if text.is_empty() {
        *text = piece;
    } else {
        let t = text.to_mut();
        t.push(' ');
        t.push_str(&piece);
    }
    own(text).saturating_sub(before)
}

/// The name of the element whose tag starts at byte `pos` of `text`, as a slice of `text` (its
/// bytes `name` follow the `<` there, or, should the offset be off, come later).
fn name_in<'t>(text: &'t str, pos: u64, name: &[u8]) -> &'t str {
    let at = usize::try_from(pos).unwrap_or(text.len()).min(text.len());
    let named = |i: usize| text.as_bytes().get(i..i + name.len()) == Some(name);
    let start = if named(at + 1) {
        at + 1
    } else {
        // the reader took `name` from the text, so it is there
        text.as_bytes()[at..]
            .windows(name.len().max(1))
            .position(|w| w == name)
            .map_or(text.len(), |i| at + i)
    };
    text.get(start..start + name.len()).unwrap_or("")
}

/// `raw` as text of the document: a slice of it when it is borrowed from it (what a reader of a
/// `&str` gives), else a copy.
fn text_of<'t>(raw: Cow<'t, [u8]>) -> Cow<'t, str> {
    match raw {
        Cow::Borrowed(b) => match std::str::from_utf8(b) {
            Ok(t) => Cow::Borrowed(t),
            Err(_) => Cow::Owned(String::from_utf8_lossy(b).into_owned()),
        },
        Cow::Owned(b) => Cow::Owned(String::from_utf8_lossy(&b).into_owned()),
    }
}

impl<'t> El<'t> {
    fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    fn child(&self, name: &str) -> Option<&El<'t>> {
        self.children.iter().find(|c| c.name == name)
    }

    fn need(&self, ctx: &Ctx<'_>, name: &str) -> Result<&El<'t>> {
        self.child(name).ok_or_else(|| {
            ctx.err(
                self.pos,
                format!("<{}> needs a <{name}> element", self.name),
            )
        })
    }
}

/// Bytes counted for an element besides its attributes and its own text: itself, twice (a vector
/// of elements grows by doubling, so up to half of its room is spare).
const ELEMENT_BYTES: u64 = 2 * std::mem::size_of::<El<'static>>() as u64;

/// The element tree of the document, from one pass of XML events, and the bytes it holds (as
/// counted: the elements, their attributes and the texts that are not slices of the document). Refused once those pass
/// `max_bytes`, where they pass it: a file of many small elements needs many times its size.
fn parse_tree<'t>(ctx: &Ctx<'t>, max_bytes: u64) -> Result<(El<'t>, u64)> {
    let text = ctx.text;
    let mut reader = Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut stack: Vec<El<'t>> = vec![El::default()];
    let mut held: u64 = 0;
    let mut elements: u64 = 0;
    loop {
        let (pos, ev) = read_located(&mut reader, ctx)?;
        if held > max_bytes {
            return Err(ctx.err(
                pos,
                format!(
                    "the document's elements so far ({elements}) take about {:.0} MB to hold, more than the {:.0} MB allowed (the memory budget less the text)",
                    held as f64 / 1e6,
                    max_bytes as f64 / 1e6
                ),
            ));
        }
        match ev {
            Event::Eof => break,
            Event::Start(ref e) | Event::Empty(ref e) => {
                if stack.len() > MAX_DEPTH {
                    return Err(ctx.err(pos, format!("elements nested deeper than {MAX_DEPTH}")));
                }
                let name = name_in(text, pos, e.name().as_ref());
                let mut attrs = Vec::new();
                for a in e.attributes() {
                    let a =
                        a.map_err(|err| ctx.err(pos, format!("bad attribute in <{name}>: {err}")))?;
                    let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
                    let value = a
                        .unescape_value()
                        .map_err(|err| {
                            ctx.err(pos, format!("bad attribute `{key}` in <{name}>: {err}"))
                        })?
                        .into_owned();
                    attrs.push((key, value));
                }
                elements += 1;
                held += ELEMENT_BYTES
                    + attrs
                        .iter()
                        .map(|(k, v)| (k.len() + v.len() + 48) as u64)
                        .sum::<u64>();
                let el = El {
                    name,
                    attrs,
                    pos,
                    ..El::default()
                };
                if matches!(ev, Event::Empty(_)) {
                    stack.last_mut().expect("the document").children.push(el);
                } else {
                    stack.push(el);
                }
            }
            Event::End(_) => {
                // quick-xml checks that end tags match their start tags
                let mut el = stack.pop().expect("an open element");
                // a closed element keeps no spare room (most have a short text or two children)
                el.children.shrink_to_fit();
                if let Cow::Owned(t) = &mut el.text {
                    t.shrink_to_fit();
                }
                stack
                    .last_mut()
                    .ok_or_else(|| ctx.err(pos, "an end tag without its start tag"))?
                    .children
                    .push(el);
            }
            Event::Text(t) => {
                // a slice of the document unless it holds an entity
                let s = t
                    .unescape()
                    .map_err(|e| ctx.err(pos, format!("bad text: {e}")))?;
                let top = stack.last_mut().expect("the document");
                held += add_text(&mut top.text, s);
            }
            Event::CData(t) => {
                let top = stack.last_mut().expect("the document");
                held += add_text(&mut top.text, text_of(t.into_inner()));
            }
            _ => {}
        }
    }
    if stack.len() != 1 {
        let open = &stack[stack.len() - 1];
        return Err(ctx.err(open.pos, format!("<{}> is not closed", open.name)));
    }
    let doc = stack.pop().expect("the document");
    let mut roots = doc.children.into_iter().filter(|c| c.name == "pomdpx");
    let root = roots
        .next()
        .ok_or_else(|| ctx.err(0, "no <pomdpx> element: this is not a POMDPX file"))?;
    Ok((root, held))
}

/// Where a variable name points.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    Action,
    Prev(usize),
    Curr(usize),
    Obs(usize),
}

/// A variable's values.
#[derive(Debug)]
struct Domain {
    values: Vec<String>,
    index: HashMap<String, usize>,
}

impl Domain {
    fn read(ctx: &Ctx<'_>, el: &El<'_>, prefix: &str, limits: &Limits) -> Result<Domain> {
        let values: Vec<String> = if let Some(e) = el.child("ValueEnum") {
            e.text
                .split_ascii_whitespace()
                .map(str::to_string)
                .collect()
        } else if let Some(n) = el.child("NumValues") {
            let k: usize = n.text.trim().parse().map_err(|_| {
                ctx.err(
                    n.pos,
                    format!(
                        "<NumValues> must be a positive integer, found {:?}",
                        n.text.trim()
                    ),
                )
            })?;
            if k > limits.max_states {
                return Err(ctx.err(
                    n.pos,
                    format!(
                        "<NumValues> {k} is more than the limit of {}",
                        limits.max_states
                    ),
                ));
            }
            (0..k).map(|i| format!("{prefix}{i}")).collect()
        } else {
            return Err(ctx.err(
                el.pos,
                format!("<{}> needs <ValueEnum> or <NumValues>", el.name),
            ));
        };
        if values.is_empty() {
            return Err(ctx.err(el.pos, format!("<{}> has no values", el.name)));
        }
        let mut index = HashMap::with_capacity(values.len());
        for (i, v) in values.iter().enumerate() {
            if index.insert(v.clone(), i).is_some() {
                return Err(ctx.err(el.pos, format!("the value `{v}` is listed twice")));
            }
        }
        Ok(Domain { values, index })
    }

    fn len(&self) -> usize {
        self.values.len()
    }
}

struct StateVar {
    prev: String,
    curr: String,
    domain: Domain,
    fully_observed: bool,
}

/// A table over `slots` (row-major, the last slot fastest) and where it was written.
struct Table {
    slots: Vec<Slot>,
    sizes: Vec<usize>,
    data: Cells,
    pos: u64,
}

/// A table's cells: all of them, or (a large table) its non-zero ones by row-major index.
enum Cells {
    Dense(Vec<f64>),
    /// The non-zero cells, and the most that may be kept.
    Sparse(std::collections::BTreeMap<usize, f64>, usize),
}

impl Cells {
    /// Room for `cells` cells; a sparse table keeps at most `max_stored` non-zeros.
    fn new(cells: usize, max_stored: usize) -> Self {
        if cells <= DENSE_CELLS {
            Cells::Dense(vec![0.0; cells])
        } else {
            Cells::Sparse(Default::default(), max_stored)
        }
    }

    /// Sets cell `i`; false when a sparse table would pass its most non-zeros.
    fn set(&mut self, i: usize, v: f64) -> bool {
        match self {
            Cells::Dense(d) => d[i] = v,
            Cells::Sparse(m, _) if v == 0.0 => {
                m.remove(&i);
            }
            Cells::Sparse(m, cap) => {
                if m.insert(i, v).is_none() && m.len() > *cap {
                    return false;
                }
            }
        }
        true
    }

    fn get(&self, i: usize) -> f64 {
        match self {
            Cells::Dense(d) => d[i],
            Cells::Sparse(m, _) => m.get(&i).copied().unwrap_or(0.0),
        }
    }

    /// Cells stored (a sparse table's non-zeros).
    fn stored(&self) -> usize {
        match self {
            Cells::Dense(d) => d.len(),
            Cells::Sparse(m, _) => m.len(),
        }
    }

    /// The non-zero cells of `base..base + n`, as (offset in the row, value), in order, in
    /// place of what `out` held (no allocation once `out` has grown: the flattening reads a row
    /// per variable, state and action, hundreds of millions on RockSample 11,11).
    fn row_into(&self, base: usize, n: usize, out: &mut Vec<(usize, f64)>) {
        out.clear();
        match self {
            Cells::Dense(d) => out.extend(
                d[base..base + n]
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|&(_, q)| q != 0.0),
            ),
            Cells::Sparse(m, _) => out.extend(
                m.range(base..base + n)
                    .map(move |(&i, &q)| (i - base, q))
                    .filter(|&(_, q)| q != 0.0),
            ),
        }
    }
}

/// A table's rows (one per assignment of its parents, the last slot's values along a row) as
/// their non-zero cells, so that flattening reads a row's non-zeros instead of scanning its cells
/// (RockSample 11,11's robot moves: 121 cells a row, for each of 4 million state-action pairs).
struct TableRows {
    start: Vec<usize>,
    cells: Vec<(usize, f64)>,
}

impl TableRows {
    /// The index of `t`, whose rows number `n_rows` (the product of its parents' sizes).
    fn new(t: &Table, n_rows: usize) -> Self {
        let n = t.sizes.last().copied().unwrap_or(1).max(1);
        let mut start = Vec::with_capacity(n_rows + 1);
        let mut cells = Vec::new();
        start.push(0);
        match &t.data {
            Cells::Dense(d) => {
                for row in d.chunks(n).take(n_rows) {
                    cells.extend(row.iter().copied().enumerate().filter(|&(_, q)| q != 0.0));
                    start.push(cells.len());
                }
            }
            Cells::Sparse(m, _) => {
                let mut it = m.iter().filter(|&(_, &q)| q != 0.0).peekable();
                for r in 0..n_rows {
                    let end = (r + 1) * n;
                    while let Some((&i, &q)) = it.next_if(|&(&i, _)| i < end) {
                        cells.push((i - r * n, q));
                    }
                    start.push(cells.len());
                }
            }
        }
        TableRows { start, cells }
    }

    /// Row `r`'s non-zero cells, as (value of the last slot, probability).
    fn row(&self, r: usize) -> &[(usize, f64)] {
        &self.cells[self.start[r]..self.start[r + 1]]
    }
}

/// The row-major index of `values` over `sizes` (the last fastest; `values` may be shorter,
/// then it is the index over the leading sizes).
fn encode(values: impl IntoIterator<Item = usize>, sizes: &[usize]) -> usize {
    values
        .into_iter()
        .zip(sizes)
        .fold(0, |at, (v, &n)| at * n + v)
}

/// The digits of row-major index `i` over `sizes` into `digits` (the inverse of [`encode`]).
fn decode(mut i: usize, sizes: &[usize], digits: &mut [usize]) {
    for (d, &n) in digits.iter_mut().zip(sizes).rev() {
        *d = i % n;
        i /= n;
    }
}

impl Table {
    /// The value at the full assignment `values` (one per slot).
    fn at(&self, values: impl Iterator<Item = usize>) -> f64 {
        self.data.get(encode(values, &self.sizes))
    }
}

/// The parsed factored model.
struct Model {
    discount: f64,
    states: Vec<StateVar>,
    observations: Vec<(String, Domain)>,
    action: (String, Domain),
    names: HashMap<String, Slot>,
    initial: Vec<Table>,
    transitions: Vec<Table>,
    obs_functions: Vec<Table>,
    rewards: Vec<Table>,
}

impl Model {
    fn domain(&self, s: Slot) -> &Domain {
        match s {
            Slot::Action => &self.action.1,
            Slot::Prev(i) | Slot::Curr(i) => &self.states[i].domain,
            Slot::Obs(i) => &self.observations[i].1,
        }
    }

    fn read(ctx: &Ctx<'_>, root: &El<'_>, limits: &Limits) -> Result<Model> {
        let d = root.need(ctx, "Discount")?;
        let discount: f64 = d
            .text
            .trim()
            .parse()
            .ok()
            .filter(|g: &f64| (0.0..=1.0).contains(g))
            .ok_or_else(|| {
                ctx.err(
                    d.pos,
                    format!(
                        "<Discount> must be a number in [0, 1], found {:?}",
                        d.text.trim()
                    ),
                )
            })?;
        let vars = root.need(ctx, "Variable")?;
        let mut states = Vec::new();
        let mut observations = Vec::new();
        let mut actions = Vec::new();
        let mut names: HashMap<String, Slot> = HashMap::new();
        let mut name = |ctx: &Ctx<'_>, el: &El<'_>, n: &str, slot: Slot| -> Result<()> {
            if names.insert(n.to_string(), slot).is_some() {
                return Err(ctx.err(el.pos, format!("the variable name `{n}` is used twice")));
            }
            Ok(())
        };
        for v in &vars.children {
            let attr = |a: &str| {
                v.attr(a)
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .ok_or_else(|| ctx.err(v.pos, format!("<{}> needs a `{a}` attribute", v.name)))
            };
            match v.name {
                "StateVar" => {
                    let (prev, curr) = (attr("vnamePrev")?, attr("vnameCurr")?);
                    let i = states.len();
                    name(ctx, v, prev, Slot::Prev(i))?;
                    name(ctx, v, curr, Slot::Curr(i))?;
                    let fully_observed = match v.attr("fullyObs").map(str::trim) {
                        None => false,
                        Some(f) if f.eq_ignore_ascii_case("true") => true,
                        Some(f) if f.eq_ignore_ascii_case("false") => false,
                        Some(f) => return Err(ctx.err(v.pos, format!("`fullyObs` of <StateVar> must be true or false, found {f:?}"))),
                    };
                    states.push(StateVar {
                        prev: prev.to_string(),
                        curr: curr.to_string(),
                        domain: Domain::read(ctx, v, "s", limits)?,
                        fully_observed,
                    });
                }
                "ObsVar" => {
                    let n = attr("vname")?;
                    name(ctx, v, n, Slot::Obs(observations.len()))?;
                    observations.push((n.to_string(), Domain::read(ctx, v, "o", limits)?));
                }
                "ActionVar" => {
                    let n = attr("vname")?;
                    name(ctx, v, n, Slot::Action)?;
                    actions.push((n.to_string(), Domain::read(ctx, v, "a", limits)?, v.pos));
                }
                "RewardVar" => {
                    attr("vname")?;
                }
                other => {
                    return Err(ctx.err(v.pos, format!("unexpected <{other}> in <Variable>; expected <StateVar>, <ObsVar>, <ActionVar> or <RewardVar>")))
                }
            }
        }
        if states.is_empty() || observations.is_empty() {
            return Err(ctx.err(
                vars.pos,
                "<Variable> needs at least one <StateVar> and one <ObsVar>",
            ));
        }
        let action = match actions.len() {
            1 => {
                let (n, d, _) = actions.pop().expect("one");
                (n, d)
            }
            0 => return Err(ctx.err(vars.pos, "<Variable> needs an <ActionVar>")),
            _ => {
                return Err(ctx.err(
                    actions[1].2,
                    "more than one <ActionVar>: multi-agent POMDPX models are not supported",
                ))
            }
        };
        let mut m = Model {
            discount,
            states,
            observations,
            action,
            names,
            initial: Vec::new(),
            transitions: Vec::new(),
            obs_functions: Vec::new(),
            rewards: Vec::new(),
        };
        m.initial = m.read_section(ctx, root, "InitialStateBelief", "CondProb", limits)?;
        m.transitions = m.read_section(ctx, root, "StateTransitionFunction", "CondProb", limits)?;
        m.obs_functions = m.read_section(ctx, root, "ObsFunction", "CondProb", limits)?;
        m.rewards = match root.child("RewardFunction") {
            Some(_) => m.read_section(ctx, root, "RewardFunction", "Func", limits)?,
            None => Vec::new(),
        };
        Ok(m)
    }

    fn read_section(
        &self,
        ctx: &Ctx<'_>,
        root: &El<'_>,
        section: &str,
        item: &str,
        limits: &Limits,
    ) -> Result<Vec<Table>> {
        let sec = root.need(ctx, section)?;
        let mut out = Vec::new();
        for c in &sec.children {
            if c.name != item {
                return Err(ctx.err(
                    c.pos,
                    format!("unexpected <{}> in <{section}>; expected <{item}>", c.name),
                ));
            }
            out.push(self.read_table(ctx, c, item == "CondProb", limits)?);
        }
        Ok(out)
    }

    fn slot(&self, ctx: &Ctx<'_>, el: &El<'_>, name: &str) -> Result<Slot> {
        self.names
            .get(name)
            .copied()
            .ok_or_else(|| ctx.err(el.pos, format!("`{name}` is not a declared variable")))
    }

    /// A `<CondProb>` (its parents, then its variable) or a `<Func>` (its parents only).
    fn read_table(&self, ctx: &Ctx<'_>, el: &El<'_>, cond: bool, limits: &Limits) -> Result<Table> {
        let var = el.need(ctx, "Var")?;
        let var_name = var.text.trim();
        let parent = el.need(ctx, "Parent")?;
        let mut slots = Vec::new();
        for p in parent.text.split_ascii_whitespace() {
            if p != "null" {
                slots.push(self.slot(ctx, parent, p)?);
            }
        }
        if cond {
            slots.push(self.slot(ctx, var, var_name)?);
        } else if self.names.contains_key(var_name) {
            return Err(ctx.err(
                var.pos,
                format!("the <Func> of `{var_name}`: expected the <RewardVar>'s name"),
            ));
        }
        let sizes: Vec<usize> = slots.iter().map(|&s| self.domain(s).len()).collect();
        let cells = sizes
            .iter()
            .try_fold(1usize, |a, &n| a.checked_mul(n))
            // a dense table must fit the memory allowed; a sparse one has at most as many rows
            // as the flat model may have, each checked below
            .filter(|&n| {
                if n <= DENSE_CELLS {
                    (n as u64).saturating_mul(8) <= limits.max_bytes
                } else {
                    n / sizes.last().copied().unwrap_or(1).max(1) <= limits.max_rows
                }
            })
            .ok_or_else(|| {
                ctx.err(
                    el.pos,
                    format!(
                        "this table has {} cells (the product of its variables' sizes {sizes:?}), more than the limits allow",
                        sizes.iter().map(|&n| n as f64).product::<f64>()
                    ),
                )
            })?;
        let param = el.need(ctx, "Parameter")?;
        if let Some(t) = param.attr("type") {
            if t.trim() != "TBL" {
                return Err(ctx.err(
                    param.pos,
                    format!("<Parameter type=\"{}\">: only the table form TBL is supported (not decision diagrams)", t.trim()),
                ));
            }
        }
        // a sparse table's cells cost a B-tree entry each (about 48 bytes)
        let max_stored = limits
            .max_entries
            .min(usize::try_from(limits.max_bytes / 48).unwrap_or(usize::MAX));
        let mut data = Cells::new(cells, max_stored);
        // what the entries may write in all: a file of many entries that each cover the whole
        // table would otherwise cost (entries × cells) without using more memory
        let mut budget = cells
            .min(limits.max_entries)
            .saturating_mul(WRITES_PER_CELL)
            .max(MIN_WRITES);
        for entry in &param.children {
            if entry.name != "Entry" {
                return Err(ctx.err(
                    entry.pos,
                    format!(
                        "unexpected <{}> in <Parameter>; expected <Entry>",
                        entry.name
                    ),
                ));
            }
            let written = self.fill(ctx, entry, &slots, &sizes, cond, &mut data)?;
            budget = budget.checked_sub(written).ok_or_else(|| {
                ctx.err(
                    entry.pos,
                    format!("the entries of this table write more than {WRITES_PER_CELL} times its {cells} cells; expected entries that each cover a part of it"),
                )
            })?;
        }
        Ok(Table {
            slots,
            sizes,
            data,
            pos: el.pos,
        })
    }

    /// Writes one `<Entry>` into `data`; returns how many cells it wrote.
    fn fill(
        &self,
        ctx: &Ctx<'_>,
        entry: &El<'_>,
        slots: &[Slot],
        sizes: &[usize],
        cond: bool,
        data: &mut Cells,
    ) -> Result<usize> {
        #[derive(Clone, Copy, PartialEq)]
        enum Tok {
            At(usize),
            Star,
            Dash,
        }
        let inst = entry.need(ctx, "Instance")?;
        let tokens: Vec<&str> = inst.text.split_ascii_whitespace().collect();
        if tokens.len() != slots.len() {
            return Err(ctx.err(
                inst.pos,
                format!(
                    "<Instance> has {} tokens; expected {} (one per {})",
                    tokens.len(),
                    slots.len(),
                    if cond {
                        "parent and one for the variable"
                    } else {
                        "parent"
                    }
                ),
            ));
        }
        let mut toks = Vec::with_capacity(tokens.len());
        for (k, t) in tokens.iter().enumerate() {
            toks.push(match *t {
                "*" => Tok::Star,
                "-" => Tok::Dash,
                v => Tok::At(self.domain(slots[k]).index.get(v).copied().ok_or_else(|| {
                    ctx.err(
                        inst.pos,
                        format!("`{v}` is not a value of the variable in position {}", k + 1),
                    )
                })?),
            });
        }
        let table_name = if cond { "ProbTable" } else { "ValueTable" };
        let table = entry.need(ctx, table_name)?;
        let words: Vec<&str> = table.text.split_ascii_whitespace().collect();
        let dashes: Vec<usize> = (0..toks.len()).filter(|&k| toks[k] == Tok::Dash).collect();
        let dash_sizes: Vec<usize> = dashes.iter().map(|&k| sizes[k]).collect();
        let needed: usize = dash_sizes.iter().product();
        enum Values {
            Numbers(Vec<f64>),
            Identity,
            Uniform(f64),
        }
        let values = match words[..] {
            ["identity"] if cond => {
                if dashes.len() != 2 || sizes[dashes[0]] != sizes[dashes[1]] {
                    return Err(ctx.err(table.pos, "`identity` needs exactly two `-` positions of the same size in the <Instance>"));
                }
                Values::Identity
            }
            ["uniform"] if cond => {
                let last = toks.len() - 1;
                if matches!(toks[last], Tok::At(_)) {
                    return Err(ctx.err(table.pos, "`uniform` needs `*` or `-` for the variable itself (the last <Instance> token)"));
                }
                Values::Uniform(1.0 / sizes[last] as f64)
            }
            _ => {
                let mut v = Vec::with_capacity(words.len().min(needed));
                for w in &words {
                    v.push(
                        w.parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite())
                            .ok_or_else(|| {
                                ctx.err(
                                    table.pos,
                                    format!(
                                        "<{table_name}>: `{w}` is not a finite number{}",
                                        if cond {
                                            " (nor identity / uniform)"
                                        } else {
                                            ""
                                        }
                                    ),
                                )
                            })?,
                    );
                }
                if v.len() != needed {
                    return Err(ctx.err(
                        table.pos,
                        format!("<{table_name}> has {} numbers; the `-` positions of the <Instance> need {needed}", v.len()),
                    ));
                }
                Values::Numbers(v)
            }
        };
        // every assignment of the `*` and `-` positions, the last position fastest
        let free: Vec<usize> = (0..toks.len())
            .filter(|&k| !matches!(toks[k], Tok::At(_)))
            .collect();
        let writes: usize = free.iter().map(|&k| sizes[k]).product();
        let mut digits: Vec<usize> = toks
            .iter()
            .map(|t| match t {
                Tok::At(i) => *i,
                _ => 0,
            })
            .collect();
        loop {
            let room = data.set(
                encode(digits.iter().copied(), sizes),
                match &values {
                    Values::Numbers(v) => v[encode(dashes.iter().map(|&k| digits[k]), &dash_sizes)],
                    Values::Identity => f64::from(u8::from(digits[dashes[0]] == digits[dashes[1]])),
                    Values::Uniform(p) => *p,
                },
            );
            if !room {
                return Err(ctx.err(
                    entry.pos,
                    format!(
                        "this table has more than {} non-zero cells, more than the limits allow",
                        data.stored() - 1
                    ),
                ));
            }
            // the next assignment
            let mut carry = true;
            for &k in free.iter().rev() {
                digits[k] += 1;
                if digits[k] < sizes[k] {
                    carry = false;
                    break;
                }
                digits[k] = 0;
            }
            if carry {
                break;
            }
        }
        Ok(writes)
    }

    /// The one `<CondProb>` of `var` in `tables`, its leading slots all allowed by `parents_ok`.
    fn cond_for<'a>(
        &self,
        ctx: &Ctx<'_>,
        tables: &'a [Table],
        var: Slot,
        section: &str,
        parents_ok: impl Fn(Slot) -> bool,
        opts: &ReadOptions,
    ) -> Result<&'a Table> {
        let mut found = tables.iter().filter(|t| t.slots.last() == Some(&var));
        let name = self.slot_name(var);
        let t = found
            .next()
            .ok_or_else(|| ctx.err(0, format!("<{section}> has no <CondProb> for `{name}`")))?;
        if let Some(again) = found.next() {
            return Err(ctx.err(
                again.pos,
                format!("a second <CondProb> for `{name}` in <{section}>"),
            ));
        }
        let parents = &t.slots[..t.slots.len() - 1];
        if let Some(&bad) = parents.iter().find(|&&p| !parents_ok(p)) {
            return Err(ctx.err(
                t.pos,
                format!(
                    "`{}` as a parent of `{name}` in <{section}> is not supported",
                    self.slot_name(bad)
                ),
            ));
        }
        // every row is a distribution
        let n = *t.sizes.last().expect("the variable");
        let rows = t.sizes.iter().product::<usize>() / n.max(1);
        let mut cells = Vec::new();
        for r in 0..rows {
            let (mut sum, mut negative) = (0.0, false);
            t.data.row_into(r * n, n, &mut cells);
            for &(_, p) in &cells {
                sum += p;
                negative |= p < 0.0;
            }
            if negative || (sum - 1.0).abs() > opts.row_tolerance {
                let mut rest = r;
                let mut values = Vec::new();
                for (k, &size) in t.sizes[..t.sizes.len() - 1].iter().enumerate().rev() {
                    values.push(format!(
                        "{}={}",
                        self.slot_name(parents[k]),
                        self.domain(parents[k]).values[rest % size]
                    ));
                    rest /= size;
                }
                values.reverse();
                return Err(ctx.err(
                    t.pos,
                    format!("the distribution of `{name}` given ({}) sums to {sum} or has a negative entry; expected probabilities summing to 1", values.join(", ")),
                ));
            }
        }
        Ok(t)
    }

    fn slot_name(&self, s: Slot) -> &str {
        match s {
            Slot::Action => &self.action.0,
            Slot::Prev(i) => &self.states[i].prev,
            Slot::Curr(i) => &self.states[i].curr,
            Slot::Obs(i) => &self.observations[i].0,
        }
    }

    /// The flat model.
    fn flatten(&self, ctx: &Ctx<'_>, opts: &ReadOptions) -> Result<TabularPomdp> {
        let limits = &opts.limits;
        let state_sizes: Vec<usize> = self.states.iter().map(|v| v.domain.len()).collect();
        // a fully observed state variable is seen at every step: the flat observation is the
        // observed variables' new values, then the observation variables (the first the most
        // significant digit), so that the flat model is the MOMDP's
        let observed: Vec<usize> = (0..self.states.len())
            .filter(|&i| self.states[i].fully_observed)
            .collect();
        let obs_sizes: Vec<usize> = self.observations.iter().map(|v| v.1.len()).collect();
        let seen_sizes: Vec<usize> = observed
            .iter()
            .map(|&i| state_sizes[i])
            .chain(obs_sizes.iter().copied())
            .collect();
        let product = |sizes: &[usize], max: usize, what: &str| -> Result<usize> {
            sizes
                .iter()
                .try_fold(1usize, |a, &n| a.checked_mul(n))
                .filter(|&n| n <= max)
                .ok_or_else(|| {
                    ctx.err(0, format!("the product of the {what} variables' sizes {sizes:?} is more than the limit of {max} {what}s"))
                })
        };
        let n_s = product(&state_sizes, limits.max_states, "state")?;
        let n_o = product(&obs_sizes, limits.max_observations, "observation")?;
        let n_seen = product(
            &seen_sizes,
            limits.max_observations,
            "observation and fully observed state",
        )?;
        let n_a = self.action.1.len();
        if n_a > limits.max_actions || n_s.saturating_mul(n_a) > limits.max_rows {
            return Err(ctx.err(
                0,
                format!(
                    "{n_s} states × {n_a} actions is more than the limit of {} rows",
                    limits.max_rows
                ),
            ));
        }
        let estimate = Limits::estimate_bytes(n_s, n_a, 2 * n_s * n_a);
        if estimate > limits.max_bytes as u128 {
            return Err(ctx.err(0, format!("the flat model of {n_s} states and {n_a} actions needs about {:.0} MB, more than the {:.0} MB allowed", estimate as f64 / 1e6, limits.max_bytes as f64 / 1e6)));
        }
        let is_prev = |s: Slot| matches!(s, Slot::Prev(_));
        let trans: Vec<&Table> = (0..self.states.len())
            .map(|i| {
                self.cond_for(
                    ctx,
                    &self.transitions,
                    Slot::Curr(i),
                    "StateTransitionFunction",
                    |p| p == Slot::Action || is_prev(p),
                    opts,
                )
            })
            .collect::<Result<_>>()?;
        let obs: Vec<&Table> = (0..self.observations.len())
            .map(|j| {
                self.cond_for(
                    ctx,
                    &self.obs_functions,
                    Slot::Obs(j),
                    "ObsFunction",
                    |p| p == Slot::Action || matches!(p, Slot::Curr(_)),
                    opts,
                )
            })
            .collect::<Result<_>>()?;
        let init: Vec<&Table> = (0..self.states.len())
            .map(|i| {
                self.cond_for(
                    ctx,
                    &self.initial,
                    Slot::Prev(i),
                    "InitialStateBelief",
                    |_| false,
                    opts,
                )
            })
            .collect::<Result<_>>()?;
        for r in &self.rewards {
            if let Some(&bad) = r
                .slots
                .iter()
                .find(|&&p| !(p == Slot::Action || is_prev(p)))
            {
                return Err(ctx.err(r.pos, format!("`{}` as a parent of a reward <Func> is not supported (the action and previous-step state variables are)", self.slot_name(bad))));
            }
        }
        // the value of a slot in (action a, state digits)
        let value = |s: Slot, a: usize, digits: &[usize]| match s {
            Slot::Action => a,
            Slot::Prev(i) | Slot::Curr(i) => digits[i],
            Slot::Obs(_) => 0,
        };
        let mut digits = vec![0usize; self.states.len()];
        // an index of the rows' non-zeros where rows are long (a short row is scanned as fast,
        // and an index of a table with many short rows, RockSample 11,11's sensor, would be as
        // large as the flat model's observations), and only for a table of at most as many rows
        // as the flat model (checked against the limits above), so that its size is bounded
        let index = |t: &&Table| {
            let n = t.sizes.last().copied().unwrap_or(1);
            let rows = t.sizes[..t.sizes.len().saturating_sub(1)]
                .iter()
                .try_fold(1usize, |x, &k| x.checked_mul(k));
            rows.filter(|&r| n >= INDEXED_ROW_CELLS && r <= n_s.saturating_mul(n_a))
                .map(|r| TableRows::new(t, r))
        };
        let trans_rows: Vec<Option<TableRows>> = trans.iter().map(index).collect();
        let obs_rows: Vec<Option<TableRows>> = obs.iter().map(index).collect();
        // the product of one distribution per variable, as (flat index, probability), each
        // variable's row read once for all the partial products (from its index, or scanned
        // into `scanned`)
        let product_rows = |tables: &[&Table],
                            rows: &[Option<TableRows>],
                            sizes: &[usize],
                            a: usize,
                            digits: &[usize],
                            out: &mut Vec<(usize, f64)>,
                            scanned: &mut Vec<(usize, f64)>| {
            out.clear();
            out.push((0, 1.0));
            for ((t, r), &n) in tables.iter().zip(rows).zip(sizes) {
                let parents = &t.slots[..t.slots.len() - 1];
                let at = encode(parents.iter().map(|&p| value(p, a, digits)), &t.sizes);
                let cells: &[(usize, f64)] = match r {
                    Some(r) => r.row(at),
                    None => {
                        t.data.row_into(at * n, n, scanned);
                        scanned
                    }
                };
                let len = out.len();
                for k in 0..len {
                    let (idx, p) = out[k];
                    let mut first = true;
                    for &(v, q) in cells {
                        if first {
                            out[k] = (idx * n + v, p * q);
                            first = false;
                        } else {
                            out.push((idx * n + v, p * q));
                        }
                    }
                    if first {
                        out[k] = (usize::MAX, 0.0);
                    }
                }
                out.retain(|e| e.0 != usize::MAX);
                // keep the row-major order of the indices
                if out.len() > len {
                    out.sort_unstable_by_key(|e| e.0);
                }
            }
        };
        let mut entries = 0usize;
        let mut row = Vec::new();
        let mut cells = Vec::new();
        let mut transitions = Vec::with_capacity(n_a);
        let mut observations = Vec::with_capacity(n_a);
        let mut reward_sa = vec![0.0; n_s * n_a];
        for a in 0..n_a {
            let mut rows = RowsBuilder::new(n_s);
            let mut orows = RowsBuilder::new(n_seen);
            for s in 0..n_s {
                decode(s, &state_sizes, &mut digits);
                product_rows(
                    &trans,
                    &trans_rows,
                    &state_sizes,
                    a,
                    &digits,
                    &mut row,
                    &mut cells,
                );
                entries += row.len();
                rows.push_row(row.iter().copied());
                product_rows(
                    &obs, &obs_rows, &obs_sizes, a, &digits, &mut row, &mut cells,
                );
                if !observed.is_empty() {
                    // the observed variables' values at this (current-step) state
                    let x = observed
                        .iter()
                        .fold(0usize, |x, &i| x * state_sizes[i] + digits[i]);
                    for e in row.iter_mut() {
                        e.0 += x * n_o;
                    }
                }
                entries += row.len();
                orows.push_row(row.iter().copied());
                reward_sa[a * n_s + s] = self
                    .rewards
                    .iter()
                    .map(|r| r.at(r.slots.iter().map(|&p| value(p, a, &digits))))
                    .sum();
                if entries > limits.max_entries {
                    return Err(ctx.err(
                        0,
                        format!(
                            "the flat model has more than {} non-zero entries",
                            limits.max_entries
                        ),
                    ));
                }
            }
            transitions.push(rows.finish());
            observations.push(orows.finish());
        }
        // the observations that can occur: where the observation variables already tell the
        // observed state (Tag's position reading), most products of the two never do
        // (every stored entry counts: stored entries are never zero, and the tables' rows were
        // checked for negative ones)
        let mut seen = None;
        if !observed.is_empty() {
            let (number, used) = crate::sparse::number_used(
                n_seen,
                observations.iter().flat_map(SparseMatrix::columns),
            );
            // the numbering keeps the columns' order, so the rows keep their layout
            observations = observations
                .iter()
                .map(|o| o.with_columns(used.len(), |_, c| number[c]))
                .collect();
            seen = Some(number);
        }
        let mut initial = Vec::with_capacity(n_s);
        for s in 0..n_s {
            decode(s, &state_sizes, &mut digits);
            initial.push(
                init.iter()
                    .enumerate()
                    .map(|(i, t)| t.data.get(digits[i]))
                    .product(),
            );
        }
        let joined = |domains: Vec<&Domain>, n: usize| -> Option<Vec<String>> {
            let mut names = Vec::with_capacity(n);
            let sizes: Vec<usize> = domains.iter().map(|d| d.len()).collect();
            let mut d = vec![0usize; domains.len()];
            for i in 0..n {
                decode(i, &sizes, &mut d);
                names.push(
                    domains
                        .iter()
                        .zip(&d)
                        .map(|(dom, &v)| dom.values[v].as_str())
                        .collect::<Vec<_>>()
                        .join("_"),
                );
            }
            let unique: std::collections::HashSet<&String> = names.iter().collect();
            (unique.len() == names.len()).then_some(names)
        };
        let parts = TabularParts {
            discount: self.discount,
            value_kind: ValueKind::Reward,
            transitions,
            observations,
            reward_sa,
            outcome_rewards: None,
            initial,
            state_names: joined(self.states.iter().map(|v| &v.domain).collect(), n_s),
            action_names: Some(self.action.1.values.clone()),
            observation_names: joined(
                observed
                    .iter()
                    .map(|&i| &self.states[i].domain)
                    .chain(self.observations.iter().map(|v| &v.1))
                    .collect(),
                n_seen,
            )
            .map(|names| match &seen {
                None => names,
                Some(number) => names
                    .into_iter()
                    .zip(number)
                    .filter_map(|(n, &j)| (j != u32::MAX).then_some(n))
                    .collect(),
            }),
        };
        let model = TabularPomdp::new(parts).map_err(|e| ctx.err(0, e.to_string()))?;
        if !self.states.iter().any(|v| v.fully_observed) {
            return Ok(model);
        }
        let factors = StateFactors::new(
            self.states.iter().map(|v| v.domain.len()).collect(),
            self.states.iter().map(|v| v.fully_observed).collect(),
        )
        .map_err(|e| ctx.err(0, e.to_string()))?;
        model
            .with_state_factors(factors)
            .map_err(|e| ctx.err(0, e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIGER: &str = r#"<?xml version='1.0' encoding='ISO-8859-1'?>
<pomdpx version='0.1' id='tiger'>
<Discount>0.95</Discount>
<Variable>
<StateVar vnamePrev="state_0" vnameCurr="state_1" fullyObs="false"><ValueEnum>tiger-left tiger-right</ValueEnum></StateVar>
<ObsVar vname="obs_sensor"><ValueEnum>obs-left obs-right</ValueEnum></ObsVar>
<ActionVar vname="action_agent"><ValueEnum>listen open-left open-right</ValueEnum></ActionVar>
<RewardVar vname="reward_agent"/>
</Variable>
<InitialStateBelief><CondProb><Var>state_0</Var><Parent>null</Parent>
<Parameter type="TBL"><Entry><Instance>-</Instance><ProbTable>0.5 0.5</ProbTable></Entry></Parameter></CondProb></InitialStateBelief>
<StateTransitionFunction><CondProb><Var>state_1</Var><Parent>action_agent state_0</Parent>
<Parameter type="TBL">
<Entry><Instance>listen - -</Instance><ProbTable>identity</ProbTable></Entry>
<Entry><Instance>open-left * *</Instance><ProbTable>0.5</ProbTable></Entry>
<Entry><Instance>open-right * -</Instance><ProbTable>uniform</ProbTable></Entry>
</Parameter></CondProb></StateTransitionFunction>
<ObsFunction><CondProb><Var>obs_sensor</Var><Parent>action_agent state_1</Parent>
<Parameter type="TBL">
<Entry><Instance>listen - -</Instance><ProbTable>0.85 0.15 0.15 0.85</ProbTable></Entry>
<Entry><Instance>open-left * *</Instance><ProbTable>0.5</ProbTable></Entry>
<Entry><Instance>open-right * *</Instance><ProbTable>0.5</ProbTable></Entry>
</Parameter></CondProb></ObsFunction>
<RewardFunction><Func><Var>reward_agent</Var><Parent>action_agent state_0</Parent>
<Parameter type="TBL">
<Entry><Instance>listen *</Instance><ValueTable>-1</ValueTable></Entry>
<Entry><Instance>open-left -</Instance><ValueTable>-100 10</ValueTable></Entry>
<Entry><Instance>open-right tiger-left</Instance><ValueTable>10</ValueTable></Entry>
<Entry><Instance>open-right tiger-right</Instance><ValueTable>-100</ValueTable></Entry>
</Parameter></Func></RewardFunction>
</pomdpx>"#;

    #[test]
    fn tiger_reads_as_the_builtin_tiger() {
        let m = read_pomdpx(TIGER.as_bytes(), "tiger.pomdpx").unwrap();
        let b = crate::gen::Builtin::Tiger.build().unwrap();
        assert_eq!((m.n_states(), m.n_actions(), m.n_observations()), (2, 3, 2));
        assert_eq!(m.discount(), 0.95);
        for a in 0..3 {
            for s in 0..2 {
                assert_eq!(m.reward(s, a), b.reward(s, a), "R({s}, {a})");
                for s2 in 0..2 {
                    let (x, y) = (m.transition(a).get(s, s2), b.transition(a).get(s, s2));
                    assert!((x - y).abs() < 1e-12, "T({s}, {a}, {s2}) {x} {y}");
                    let (x, y) = (m.observation(a).get(s, s2), b.observation(a).get(s, s2));
                    assert!((x - y).abs() < 1e-12, "O({a}, {s}, {s2}) {x} {y}");
                }
            }
        }
        assert_eq!(m.initial_belief(), &[0.5, 0.5]);
        // names written with character references, and a table split by a comment into two
        // texts, read as the same model (the texts that are not slices of the file are copies)
        let escaped = TIGER.replace("listen", "l&#105;sten").replace(
            "0.85 0.15 0.15 0.85",
            "0.85 0.15<!-- two texts -->0.15 0.85",
        );
        assert_ne!(escaped, TIGER);
        let e = read_pomdpx(escaped.as_bytes(), "escaped.pomdpx").unwrap();
        assert_eq!(e.difference(&m, 0.0), None);
        assert_eq!(e.action_names(), m.action_names());
    }

    #[test]
    fn factored_states_multiply() {
        // two independent coins, each flipped by the action `flip`, one noisy sensor of coin 0
        let text = r#"<pomdpx><Discount>0.9</Discount><Variable>
<StateVar vnamePrev="a0" vnameCurr="a1"><NumValues>2</NumValues></StateVar>
<StateVar vnamePrev="b0" vnameCurr="b1"><NumValues>3</NumValues></StateVar>
<ObsVar vname="o"><NumValues>2</NumValues></ObsVar>
<ActionVar vname="act"><ValueEnum>stay flip</ValueEnum></ActionVar>
<RewardVar vname="r"/></Variable>
<InitialStateBelief>
<CondProb><Var>a0</Var><Parent>null</Parent><Parameter><Entry><Instance>-</Instance><ProbTable>0.25 0.75</ProbTable></Entry></Parameter></CondProb>
<CondProb><Var>b0</Var><Parent>null</Parent><Parameter><Entry><Instance>-</Instance><ProbTable>uniform</ProbTable></Entry></Parameter></CondProb>
</InitialStateBelief>
<StateTransitionFunction>
<CondProb><Var>a1</Var><Parent>act a0</Parent><Parameter>
<Entry><Instance>stay - -</Instance><ProbTable>identity</ProbTable></Entry>
<Entry><Instance>flip - -</Instance><ProbTable>0 1 1 0</ProbTable></Entry></Parameter></CondProb>
<CondProb><Var>b1</Var><Parent>b0</Parent><Parameter>
<Entry><Instance>- -</Instance><ProbTable>identity</ProbTable></Entry></Parameter></CondProb>
</StateTransitionFunction>
<ObsFunction><CondProb><Var>o</Var><Parent>a1</Parent><Parameter>
<Entry><Instance>- -</Instance><ProbTable>0.9 0.1 0.2 0.8</ProbTable></Entry></Parameter></CondProb></ObsFunction>
<RewardFunction>
<Func><Var>r</Var><Parent>a0</Parent><Parameter><Entry><Instance>s1</Instance><ValueTable>1</ValueTable></Entry></Parameter></Func>
<Func><Var>r</Var><Parent>act b0</Parent><Parameter><Entry><Instance>flip -</Instance><ValueTable>-1 -2 -3</ValueTable></Entry></Parameter></Func>
</RewardFunction></pomdpx>"#;
        let m = read_pomdpx(text.as_bytes(), "coins.pomdpx").unwrap();
        assert_eq!((m.n_states(), m.n_actions(), m.n_observations()), (6, 2, 2));
        // state = a·3 + b
        let b0 = m.initial_belief();
        assert!((b0[0] - 0.25 / 3.0).abs() < 1e-12 && (b0[5] - 0.75 / 3.0).abs() < 1e-12);
        // flip moves a and keeps b: (a=0, b=2) = 2 → (a=1, b=2) = 5
        assert_eq!(m.transition(1).get(2, 5), 1.0);
        assert_eq!(m.transition(0).get(2, 2), 1.0);
        assert!((m.observation(0).get(4, 1) - 0.8).abs() < 1e-12);
        assert_eq!(m.reward(4, 1), 1.0 - 2.0);
        assert_eq!(m.reward(4, 0), 1.0);
        assert_eq!(m.state_names().unwrap()[4], "s1_s1");
        assert!(m.state_factors().is_none());

        // b fully observed: it is seen at every step, after the sensor's reading's variables
        let seen = text.replace(r#"vnameCurr="b1">"#, r#"vnameCurr="b1" fullyObs="true">"#);
        let m = read_pomdpx(seen.as_bytes(), "coins.pomdpx").unwrap();
        assert_eq!((m.n_states(), m.n_actions(), m.n_observations()), (6, 2, 6));
        let f = m.state_factors().unwrap();
        assert_eq!((f.n_x(), f.n_y()), (3, 2));
        // state 4 is a = 1, b = 1: x = 1, y = 1; its reading o = 1 is observation 1·2 + 1
        assert_eq!(f.split(4), (1, 1));
        assert!((m.observation(0).get(4, 3) - 0.8).abs() < 1e-12);
        assert_eq!(m.observation(0).get(4, 1), 0.0);
        assert_eq!(m.observation_names().unwrap()[3], "s1_o1");
        let bad = text.replace(r#"vnameCurr="b1">"#, r#"vnameCurr="b1" fullyObs="yes">"#);
        let e = read_pomdpx(bad.as_bytes(), "c.pomdpx")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("c.pomdpx:3:") && e.contains("fullyObs"),
            "{e}"
        );
    }

    fn error_of(text: &str) -> String {
        read_pomdpx(text.as_bytes(), "bad.pomdpx")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_document_of_many_small_elements_is_refused_as_its_tree_grows() {
        // 800 kB of `<a/>` hold 200 000 elements, over 40 MB as a tree: refused at 10 MB, with
        // where; with room, the file is read on to its real fault
        let text = format!("<pomdpx>\n{}\n</pomdpx>", "<a/>".repeat(200_000));
        let opts = |max_bytes| ReadOptions {
            limits: Limits {
                max_bytes,
                ..Limits::default()
            },
            ..ReadOptions::default()
        };
        let e = read_pomdpx_with(text.as_bytes(), "many.pomdpx", &opts(10_000_000))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("many.pomdpx:2:") && e.contains("elements so far") && e.contains("10 MB"),
            "{e}"
        );
        let e = read_pomdpx_with(text.as_bytes(), "many.pomdpx", &opts(1 << 30))
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs a <Discount>"), "{e}");
        // the tree's count is at least what its elements take
        let ctx = Ctx {
            file: "many.pomdpx",
            text: &text,
        };
        let (root, tree) = parse_tree(&ctx, u64::MAX).unwrap();
        assert_eq!(root.children.len(), 200_000);
        assert!(
            tree >= 200_000 * std::mem::size_of::<El<'static>>() as u64,
            "{tree}"
        );
    }

    #[test]
    fn errors_say_where_and_what() {
        let e = error_of(&TIGER.replace("</pomdpx>", ""));
        assert!(e.contains("<pomdpx> is not closed"), "{e}");
        let deep = format!("<pomdpx>{}{}</pomdpx>", "<a>".repeat(70), "</a>".repeat(70));
        assert!(error_of(&deep).contains("nested deeper than 64"));
        let e = error_of(&TIGER.replace(
            "listen - -</Instance><ProbTable>0.85",
            "lisen - -</Instance><ProbTable>0.85",
        ));
        assert!(e.contains("`lisen` is not a value"), "{e}");
        let e = error_of(&TIGER.replace("0.85 0.15 0.15 0.85", "0.85 0.15 0.15"));
        assert!(
            e.contains("bad.pomdpx:") && e.contains("has 3 numbers") && e.contains("need 4"),
            "{e}"
        );
        let e = error_of(&TIGER.replace(
            "listen - -</Instance><ProbTable>0.85",
            "listen - - -</Instance><ProbTable>0.85",
        ));
        assert!(e.contains("<Instance> has 4 tokens; expected 3"), "{e}");
        let e = error_of(&TIGER.replace("open-right tiger-left", "open-right tiger-middle"));
        assert!(e.contains("`tiger-middle` is not a value"), "{e}");
        let e = error_of(&TIGER.replace("0.85 0.15 0.15 0.85", "0.85 0.25 0.15 0.85"));
        assert!(
            e.contains("sums to") && e.contains("action_agent=listen"),
            "{e}"
        );
        let e = error_of(&TIGER.replace("<Discount>0.95", "<Discount>1.5"));
        assert!(e.contains("<Discount> must be a number in [0, 1]"), "{e}");
        let e = error_of(&TIGER.replace("</ObsFunction>", ""));
        assert!(e.contains("not well-formed XML"), "{e}");
        let e = error_of(&TIGER.replace(
            "<Parameter type=\"TBL\">\n<Entry><Instance>listen - -</Instance><ProbTable>identity",
            "<Parameter type=\"DD\">\n<Entry><Instance>listen - -</Instance><ProbTable>identity",
        ));
        assert!(e.contains("only the table form TBL"), "{e}");
        // the line of the ObsFunction's faulty table
        let line = TIGER.lines().position(|l| l.contains("0.85 0.15")).unwrap() + 1;
        let e = error_of(&TIGER.replace("0.85 0.15 0.15 0.85", "0.85 x 0.15 0.85"));
        assert!(
            e.contains(&format!(":{line}:")) && e.contains("`x` is not a finite number"),
            "{e}"
        );
        assert!(error_of("<notpomdpx/>").contains("no <pomdpx> element"));
        assert!(error_of("discount: 0.95").contains("no <pomdpx>"));
        // a table too large for the limits is refused before it is allocated: 64 bytes are
        // left once the element tree is held
        let ctx = Ctx {
            file: "big.pomdpx",
            text: TIGER,
        };
        let (_, tree) = parse_tree(&ctx, u64::MAX).unwrap();
        let opts = ReadOptions {
            limits: Limits {
                max_bytes: tree + 64,
                ..Limits::default()
            },
            ..ReadOptions::default()
        };
        let e = read_pomdpx_with(TIGER.as_bytes(), "big.pomdpx", &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than the limits allow"), "{e}");
        // entries that each rewrite a whole table are refused once they have written it 64 times
        // over: 65 entries of `* *` on a 600 × 600 table
        let entry = "<Entry><Instance>* *</Instance><ProbTable>uniform</ProbTable></Entry>";
        let text = format!(
            r#"<pomdpx><Discount>0.9</Discount><Variable>
<StateVar vnamePrev="s0" vnameCurr="s1"><NumValues>600</NumValues></StateVar>
<ObsVar vname="o"><NumValues>2</NumValues></ObsVar>
<ActionVar vname="a"><NumValues>1</NumValues></ActionVar></Variable>
<InitialStateBelief><CondProb><Var>s0</Var><Parent>null</Parent><Parameter>
<Entry><Instance>-</Instance><ProbTable>uniform</ProbTable></Entry></Parameter></CondProb></InitialStateBelief>
<StateTransitionFunction><CondProb><Var>s1</Var><Parent>s0</Parent><Parameter>
{}</Parameter></CondProb></StateTransitionFunction></pomdpx>"#,
            entry.repeat(65)
        );
        let e = error_of(&text);
        assert!(
            e.contains("write more than 64 times its 360000 cells"),
            "{e}"
        );
        // 64 of them are read
        let e = error_of(&text.replacen(entry, "", 1));
        assert!(!e.contains("write more than"), "{e}");
    }

    /// A flat model of `n` states that move on by one (`s → s+1 mod n`), one observation.
    fn ring(n: usize, skip: Option<usize>) -> String {
        let mut t = String::new();
        for a in ["a0", "a1"] {
            for s in 0..n {
                if Some(s) != skip {
                    t += &format!(
                        "<Entry><Instance>{a} s{s} s{}</Instance><ProbTable>1.0</ProbTable></Entry>\n",
                        (s + 1) % n
                    );
                }
            }
        }
        format!(
            r#"<pomdpx><Discount>0.9</Discount><Variable>
<StateVar vnamePrev="s0" vnameCurr="s1"><NumValues>{n}</NumValues></StateVar>
<ObsVar vname="o"><NumValues>1</NumValues></ObsVar>
<ActionVar vname="act"><NumValues>2</NumValues></ActionVar>
<RewardVar vname="r"/></Variable>
<InitialStateBelief><CondProb><Var>s0</Var><Parent>null</Parent><Parameter>
<Entry><Instance>-</Instance><ProbTable>uniform</ProbTable></Entry></Parameter></CondProb></InitialStateBelief>
<StateTransitionFunction><CondProb><Var>s1</Var><Parent>act s0</Parent><Parameter>
{t}</Parameter></CondProb></StateTransitionFunction>
<ObsFunction><CondProb><Var>o</Var><Parent>act s1</Parent><Parameter>
<Entry><Instance>* * o0</Instance><ProbTable>1.0</ProbTable></Entry></Parameter></CondProb></ObsFunction>
<RewardFunction><Func><Var>r</Var><Parent>act s0</Parent><Parameter>
<Entry><Instance>a1 s0</Instance><ValueTable>1.0</ValueTable></Entry></Parameter></Func></RewardFunction></pomdpx>"#
        )
    }

    #[test]
    fn a_flat_table_too_large_to_keep_dense_is_kept_by_its_non_zeros() {
        // 2 × 4000 × 4000 = 3.2·10⁷ cells, above the dense limit
        let n = 4000;
        assert!(2 * n * n > DENSE_CELLS);
        let m = read_pomdpx(ring(n, None).as_bytes(), "ring.pomdpx").unwrap();
        assert_eq!(m.n_states(), n);
        assert_eq!(
            m.transition(1).row_iter(n - 1).collect::<Vec<_>>(),
            [(0, 1.0)]
        );
        assert_eq!(m.reward(0, 1), 1.0);
        // a row no entry wrote is not a distribution
        let e = error_of(&ring(n, Some(17)));
        assert!(e.contains("s0=s17") && e.contains("sums to 0"), "{e}");
        // nor may a sparse table grow past the limits: `* * *` writes all 3.2·10⁷ cells
        let opts = ReadOptions {
            limits: Limits {
                max_entries: 100_000,
                ..Limits::default()
            },
            ..ReadOptions::default()
        };
        let all = ring(n, None).replacen(
            "<Entry><Instance>a0 s0 s1</Instance>",
            "<Entry><Instance>* * *</Instance><ProbTable>uniform</ProbTable></Entry><Entry><Instance>a0 s0 s1</Instance>",
            1,
        );
        let e = read_pomdpx_with(all.as_bytes(), "all.pomdpx", &opts)
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than 100000 non-zero cells"), "{e}");
    }

    #[test]
    fn xml_is_told_from_pomdp_text() {
        assert!(looks_like_xml(b"  \n<?xml version='1.0'?>"));
        assert!(looks_like_xml(b"\xEF\xBB\xBF<pomdpx>"));
        assert!(!looks_like_xml(b"discount: 0.95"));
        assert!(!looks_like_xml(b""));
    }
}
