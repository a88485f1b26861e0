//! The Cassandra `.pomdp` reader: the whole grammar of pomdp-solve's `parser.y`, token by token.
//!
//! Semantics follow the reference implementation: later specifications override earlier ones
//! (an entry written as zero erases it), wildcards expand to every index, `uniform`, `identity`
//! (full transition matrix only) and `reset` (transition row only) are honoured, `start` takes all
//! five forms, and rewards keep last-wins order across granularities. Every problem is reported
//! with its line and column; the reader never panics on input and never allocates by a declared
//! size it has not checked against [`Limits`].

use std::collections::HashMap;

use super::lexer::{kw_text, Kw, Lexer, Tok, Token};
use crate::error::{Diagnostic, ParseError, PomdpError, Result};
use crate::model::ValueKind;
use crate::sparse::SparseMatrix;
use crate::tabular::{TabularParts, TabularPomdp};

/// Size limits that a file must respect before the reader allocates for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The most states a file may declare.
    pub max_states: usize,
    /// The most actions a file may declare.
    pub max_actions: usize,
    /// The most observations a file may declare.
    pub max_observations: usize,
    /// The most `(action, state)` rows (|A|·|S|) a model may have.
    pub max_rows: usize,
    /// The most non-zero transition plus observation entries a model may have.
    pub max_entries: usize,
    /// The most bytes reading the model may take, by the estimate [`Limits::estimate_bytes`]:
    /// checked when the sizes are declared (rows) and as entries are written.
    pub max_bytes: u64,
}

impl Limits {
    /// Bytes held per `(action, state)` row while reading and in the model (row lists of `T` and
    /// `O` and their line records, the reward, four compressed-row pointers).
    pub const ROW_BYTES: u64 = 128;
    /// Bytes per non-zero entry (its parse-time pair with growth slack, then the compressed
    /// matrix and its transpose, both alive during the conversion).
    pub const ENTRY_BYTES: u64 = 64;
    /// Bytes per state (initial belief twice, names' index, terminal flags, …).
    pub const STATE_BYTES: u64 = 64;

    /// The bytes a model of `states` × `actions` with `entries` non-zeros needs to be read.
    pub fn estimate_bytes(states: usize, actions: usize, entries: usize) -> u128 {
        (states as u128 * actions as u128) * Self::ROW_BYTES as u128
            + states as u128 * Self::STATE_BYTES as u128
            + entries as u128 * Self::ENTRY_BYTES as u128
    }
}

impl Limits {
    /// Small limits for fuzzing and tests, where every run must be quick: 4096 states and
    /// observations, 256 actions, 2^16 rows, 2^18 entries, 256 MiB (the limit checks are then
    /// exercised too).
    pub const fn small() -> Self {
        Limits {
            max_states: 4096,
            max_actions: 256,
            max_observations: 4096,
            max_rows: 1 << 16,
            max_entries: 1 << 18,
            max_bytes: 256 << 20,
        }
    }
}

impl Default for Limits {
    /// 2^24 states and observations, 2^20 actions, 2^25 rows, 2^27 entries, and 4 GiB by the
    /// byte estimate (a caller with a memory budget sets `max_bytes` from it).
    fn default() -> Self {
        Limits {
            max_states: 1 << 24,
            max_actions: 1 << 20,
            max_observations: 1 << 24,
            max_rows: 1 << 25,
            max_entries: 1 << 27,
            max_bytes: 4 << 30,
        }
    }
}

/// Options of [`read_pomdp_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// How far a probability row's sum may be from one (pomdp-solve uses 1e-5).
    pub row_tolerance: f64,
    /// Size limits.
    pub limits: Limits,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            row_tolerance: crate::tabular::ROW_SUM_TOLERANCE,
            limits: Limits::default(),
        }
    }
}

/// Reads a `.pomdp` model from text. `file` names the source in messages.
pub fn read_pomdp(text: &[u8], file: &str) -> Result<TabularPomdp> {
    read_pomdp_with(text, file, &ReadOptions::default())
}

/// Reads a `.pomdp` file from disk.
pub fn read_pomdp_file(path: impl AsRef<std::path::Path>) -> Result<TabularPomdp> {
    let path = path.as_ref();
    let bytes = crate::io::read_bytes_capped(path, crate::io::DEFAULT_READ_CAP)?;
    read_pomdp(&bytes, &path.display().to_string())
}

/// Reads a `.pomdp` model with explicit options.
pub fn read_pomdp_with(text: &[u8], file: &str, opts: &ReadOptions) -> Result<TabularPomdp> {
    let mut p = Parser::new(text, opts);
    let parts = p.parse();
    match parts {
        Some(parts) if p.diags.is_empty() => TabularPomdp::new(parts).map_err(|e| {
            PomdpError::Parse(ParseError {
                file: file.to_string(),
                diagnostics: vec![Diagnostic {
                    line: 1,
                    column: 1,
                    message: e.to_string(),
                }],
            })
        }),
        _ => Err(PomdpError::Parse(ParseError {
            file: file.to_string(),
            diagnostics: std::mem::take(&mut p.diags),
        })),
    }
}

/// A failure already recorded as a diagnostic.
struct Fail;
type PResult<T> = std::result::Result<T, Fail>;

/// A declared space of states, actions or observations.
struct Space {
    n: usize,
    names: Option<Vec<String>>,
    index: HashMap<String, usize>,
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Ref {
    All,
    One(usize),
}

impl Ref {
    fn range(self, n: usize) -> std::ops::Range<usize> {
        match self {
            Ref::All => 0..n,
            Ref::One(i) => i..i + 1,
        }
    }
    fn matches(self, i: usize) -> bool {
        match self {
            Ref::All => true,
            Ref::One(j) => i == j,
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum RVal {
    Scalar(f64),
    /// Values over observations, at this offset of the pool.
    Row(usize),
    /// Values over (end state, observation), at this offset of the pool.
    Matrix(usize),
}

#[derive(Clone, Copy, Debug)]
struct RRule {
    a: Ref,
    s: Ref,
    s2: Ref,
    o: Ref,
    val: RVal,
}

#[derive(Clone, Copy, PartialEq)]
enum Which {
    T,
    O,
}

/// Sparse rows under construction, one per (action, state).
type Rows = Vec<Vec<(u32, f64)>>;

/// Exact zero as pomdp-solve's `IS_ZERO` sees it: such an entry erases what was there.
const ZERO: f64 = 1e-10;

struct Parser<'a> {
    lx: Lexer<'a>,
    opts: ReadOptions,
    diags: Vec<Diagnostic>,
    discount: Option<f64>,
    values: Option<ValueKind>,
    states: Option<Space>,
    actions: Option<Space>,
    obs: Option<Space>,
    ns: usize,
    na: usize,
    no: usize,
    start: Vec<f64>,
    t_rows: Vec<Vec<(u32, f64)>>,
    t_line: Vec<u32>,
    o_rows: Vec<Vec<(u32, f64)>>,
    o_line: Vec<u32>,
    rules: Vec<RRule>,
    pool: Vec<f64>,
    nums: Vec<f64>,
    entries: usize,
    too_large: bool,
    /// Preamble keywords met (given right or wrong).
    attempted: Vec<Kw>,
}

impl<'a> Parser<'a> {
    fn new(text: &'a [u8], opts: &ReadOptions) -> Self {
        Parser {
            lx: Lexer::new(text),
            opts: *opts,
            diags: Vec::new(),
            discount: None,
            values: None,
            states: None,
            actions: None,
            obs: None,
            ns: 0,
            na: 0,
            no: 0,
            start: Vec::new(),
            t_rows: Vec::new(),
            t_line: Vec::new(),
            o_rows: Vec::new(),
            o_line: Vec::new(),
            rules: Vec::new(),
            pool: Vec::new(),
            nums: Vec::new(),
            entries: 0,
            too_large: false,
            attempted: Vec::new(),
        }
    }

    fn diag(&mut self, line: u32, col: u32, message: impl Into<String>) {
        self.diags.push(Diagnostic {
            line,
            column: col,
            message: message.into(),
        });
    }

    fn err<T>(&mut self, at: Token<'_>, message: impl Into<String>) -> PResult<T> {
        self.diag(at.line, at.col, message);
        Err(Fail)
    }

    fn unexpected<T>(&mut self, at: Token<'_>, expected: &str) -> PResult<T> {
        let found = at.tok.describe();
        self.err(at, format!("expected {expected}, found {found}"))
    }

    fn colon(&mut self) -> PResult<()> {
        let t = self.lx.next_token();
        if t.tok == Tok::Colon {
            Ok(())
        } else {
            self.unexpected(t, "`:`")
        }
    }

    /// Skips to the next `T`, `O` or `R` keyword (or the end), to resume after an error.
    fn recover(&mut self) {
        loop {
            match self.lx.peek().tok {
                Tok::Eof | Tok::Kw(Kw::T | Kw::O | Kw::R) => return,
                _ => {
                    self.lx.next_token();
                }
            }
        }
    }

    // ---------------------------------------------------------------- preamble

    fn parse(&mut self) -> Option<TabularParts> {
        self.preamble();
        let at = self.lx.peek();
        // a line that is there but wrong has its own message: it is not "missing"
        let absent = |k: Kw, have: bool| !have && !self.attempted.contains(&k);
        let mut missing = Vec::new();
        if absent(Kw::Discount, self.discount.is_some()) {
            missing.push("`discount:`");
        }
        if absent(Kw::Values, self.values.is_some()) {
            missing.push("`values:`");
        }
        if absent(Kw::States, self.states.is_some()) {
            missing.push("`states:`");
        }
        if absent(Kw::Actions, self.actions.is_some()) {
            missing.push("`actions:`");
        }
        if !missing.is_empty() {
            self.diag(
                at.line,
                at.col,
                format!(
                    "the preamble lacks {} (it must come before `start` and every T/O/R line)",
                    missing.join(", ")
                ),
            );
        }
        if self.states.is_some() && self.actions.is_some() && self.obs.is_none() {
            self.diag(
                at.line,
                at.col,
                "the preamble has no `observations:` line, so this file describes an MDP; barkeep reads POMDPs (add `observations: 1` for a blind model)",
            );
        }
        let (Some(s), Some(a), Some(o)) = (&self.states, &self.actions, &self.obs) else {
            return None;
        };
        (self.ns, self.na, self.no) = (s.n, a.n, o.n);
        let rows = self.ns as u128 * self.na as u128;
        if rows > self.opts.limits.max_rows as u128 {
            self.diag(
                at.line,
                at.col,
                format!(
                    "the model is too large: {} states × {} actions = {rows} rows exceeds the limit of {}",
                    self.ns, self.na, self.opts.limits.max_rows
                ),
            );
            return None;
        }
        let bytes = Limits::estimate_bytes(self.ns, self.na, 0);
        if bytes > self.opts.limits.max_bytes as u128 {
            self.diag(
                at.line,
                at.col,
                format!(
                    "the model is too large: {} states × {} actions need about {} MB before any entry is read, more than the memory budget of {} MB",
                    self.ns,
                    self.na,
                    bytes / 1_000_000,
                    self.opts.limits.max_bytes / 1_000_000
                ),
            );
            return None;
        }
        let rows = rows as usize;
        self.start = vec![1.0 / self.ns as f64; self.ns];
        if self.lx.peek().tok == Tok::Kw(Kw::Start) && self.start_state().is_err() {
            self.recover();
        }
        self.t_rows = vec![Vec::new(); rows];
        self.t_line = vec![0; rows];
        self.o_rows = vec![Vec::new(); rows];
        self.o_line = vec![0; rows];
        self.params();
        if !self.diags.is_empty() {
            return None;
        }
        self.check_rows();
        if !self.diags.is_empty() {
            return None;
        }
        Some(self.build())
    }

    fn preamble(&mut self) {
        loop {
            let t = self.lx.peek();
            let k = match t.tok {
                Tok::Kw(
                    k @ (Kw::Discount | Kw::Values | Kw::States | Kw::Actions | Kw::Observations),
                ) => k,
                Tok::Eof | Tok::Kw(Kw::T | Kw::O | Kw::R | Kw::Start) => return,
                _ => {
                    // something the preamble cannot hold (an illegal character in a list, a
                    // stray word): say what it is, then go on at the next keyword
                    self.lx.next_token();
                    let _: PResult<()> = self.unexpected(
                        t,
                        "a preamble line (`discount:`, `values:`, `states:`, `actions:`, `observations:`), `start` or a T/O/R line",
                    );
                    self.skip_to_keyword();
                    continue;
                }
            };
            self.lx.next_token();
            self.attempted.push(k);
            if self.preamble_item(k, t).is_err() {
                self.skip_to_keyword();
            }
        }
    }

    /// Skips to the next preamble keyword, `start` or a T/O/R line.
    fn skip_to_keyword(&mut self) {
        loop {
            match self.lx.peek().tok {
                Tok::Eof
                | Tok::Kw(
                    Kw::T
                    | Kw::O
                    | Kw::R
                    | Kw::Start
                    | Kw::Discount
                    | Kw::Values
                    | Kw::States
                    | Kw::Actions
                    | Kw::Observations,
                ) => break,
                _ => {
                    self.lx.next_token();
                }
            }
        }
    }

    fn preamble_item(&mut self, k: Kw, at: Token<'a>) -> PResult<()> {
        let duplicate = match k {
            Kw::Discount => self.discount.is_some(),
            Kw::Values => self.values.is_some(),
            Kw::States => self.states.is_some(),
            Kw::Actions => self.actions.is_some(),
            _ => self.obs.is_some(),
        };
        if duplicate {
            return self.err(
                at,
                format!("`{}:` is given twice in the preamble", kw_text(k)),
            );
        }
        self.colon()?;
        match k {
            Kw::Discount => {
                let t = self.lx.peek();
                let d = self.signed_number("a discount factor in [0, 1]")?;
                if !(0.0..=1.0).contains(&d) {
                    return self.err(t, format!("the discount must be in [0, 1], found {d}"));
                }
                self.discount = Some(d);
            }
            Kw::Values => {
                let t = self.lx.next_token();
                self.values = Some(match t.tok {
                    Tok::Kw(Kw::Reward) => ValueKind::Reward,
                    Tok::Kw(Kw::Cost) => ValueKind::Cost,
                    _ => return self.unexpected(t, "`reward` or `cost`"),
                });
            }
            _ => {
                let (what, limit) = match k {
                    Kw::States => ("state", self.opts.limits.max_states),
                    Kw::Actions => ("action", self.opts.limits.max_actions),
                    _ => ("observation", self.opts.limits.max_observations),
                };
                let space = self.space(what, limit)?;
                match k {
                    Kw::States => self.states = Some(space),
                    Kw::Actions => self.actions = Some(space),
                    _ => self.obs = Some(space),
                }
            }
        }
        Ok(())
    }

    fn space(&mut self, what: &str, limit: usize) -> PResult<Space> {
        let t = self.lx.peek();
        match t.tok {
            Tok::Int(n) => {
                self.lx.next_token();
                if n == 0 {
                    return self.err(t, format!("the number of {what}s must be at least 1"));
                }
                if n == u64::MAX {
                    return self.err(
                        t,
                        format!("the number of {what}s is too large to count (it does not fit in 64 bits); the limit is {limit}"),
                    );
                }
                if n > limit as u64 {
                    return self.err(
                        t,
                        format!("{n} {what}s exceed the limit of {limit}; the file is refused before anything is allocated"),
                    );
                }
                Ok(Space {
                    n: n as usize,
                    names: None,
                    index: HashMap::new(),
                })
            }
            Tok::Ident(_) => {
                let mut names = Vec::new();
                let mut index = HashMap::new();
                let mut failed = false;
                while let Tok::Ident(name) = self.lx.peek().tok {
                    let t = self.lx.next_token();
                    if names.len() >= limit {
                        return self.err(t, format!("more than {limit} {what}s"));
                    }
                    if index.insert(name.to_string(), names.len()).is_some() {
                        self.diag(
                            t.line,
                            t.col,
                            format!("the {what} name `{name}` is declared twice"),
                        );
                        failed = true;
                    }
                    names.push(name.to_string());
                }
                let next = self.lx.peek();
                if let Tok::Int(_) | Tok::Float(_) = next.tok {
                    return self.err(
                        next,
                        format!(
                            "a {what} list holds names only (names start with a letter), found {}",
                            next.tok.describe()
                        ),
                    );
                }
                if failed {
                    return Err(Fail);
                }
                Ok(Space {
                    n: names.len(),
                    names: Some(names),
                    index,
                })
            }
            _ => self.unexpected(
                t,
                &format!("the number of {what}s or a list of {what} names"),
            ),
        }
    }

    // ---------------------------------------------------------------- numbers and references

    fn signed_number(&mut self, expected: &str) -> PResult<f64> {
        let mut t = self.lx.next_token();
        let mut sign = 1.0;
        match t.tok {
            Tok::Minus => {
                sign = -1.0;
                t = self.lx.next_token();
            }
            Tok::Plus => t = self.lx.next_token(),
            _ => {}
        }
        match t.tok {
            Tok::Int(v) => Ok(sign * v as f64),
            Tok::Float(v) if v.is_finite() => Ok(sign * v),
            Tok::Float(_) => self.err(t, "the number is too large to represent"),
            _ => self.unexpected(t, expected),
        }
    }

    fn is_number_start(tok: Tok<'_>) -> bool {
        matches!(tok, Tok::Int(_) | Tok::Float(_) | Tok::Minus | Tok::Plus)
    }

    /// Reads consecutive probabilities into `self.nums`, checking each is in [0, 1].
    fn probs(&mut self) -> PResult<()> {
        self.nums.clear();
        let mut ok = true;
        loop {
            let t = self.lx.peek();
            match t.tok {
                Tok::Int(v) => {
                    self.lx.next_token();
                    if v > 1 {
                        self.diag(
                            t.line,
                            t.col,
                            format!("a probability must be in [0, 1], found {v}"),
                        );
                        ok = false;
                    }
                    self.nums.push(v as f64);
                }
                Tok::Float(v) => {
                    self.lx.next_token();
                    if !(0.0..=1.0).contains(&v) {
                        self.diag(
                            t.line,
                            t.col,
                            format!("a probability must be in [0, 1], found {v}"),
                        );
                        ok = false;
                    }
                    self.nums.push(v);
                }
                Tok::Minus | Tok::Plus => {
                    self.lx.next_token();
                    self.diag(t.line, t.col, "a probability takes no sign");
                    ok = false;
                }
                Tok::Illegal(c) => {
                    self.lx.next_token();
                    self.diag(
                        t.line,
                        t.col,
                        format!("illegal character {c:?} (numbers are written like 0.5 or 5e-1)"),
                    );
                    ok = false;
                }
                _ => break,
            }
        }
        if ok {
            Ok(())
        } else {
            Err(Fail)
        }
    }

    /// Reads consecutive signed numbers into `self.nums`.
    fn numbers(&mut self) -> PResult<()> {
        self.nums.clear();
        if let Tok::Illegal(c) = self.lx.peek().tok {
            let t = self.lx.next_token();
            return self.err(
                t,
                format!("illegal character {c:?} (numbers are written like 0.5 or 5e-1)"),
            );
        }
        while Self::is_number_start(self.lx.peek().tok) {
            let v = self.signed_number("a number")?;
            self.nums.push(v);
        }
        Ok(())
    }

    fn check_count(&mut self, at: Token<'_>, what: &str, expected: u128) -> PResult<()> {
        let found = self.nums.len() as u128;
        if found == expected {
            return Ok(());
        }
        let how = if found < expected {
            "too few"
        } else {
            "too many"
        };
        self.err(
            at,
            format!("{how} entries for {what}: expected {expected}, found {found}"),
        )
    }

    fn reference(&mut self, which: u8) -> PResult<Ref> {
        let (what, space) = match which {
            0 => ("a state", self.states.as_ref()),
            1 => ("an action", self.actions.as_ref()),
            _ => ("an observation", self.obs.as_ref()),
        };
        let Some(space) = space else { return Err(Fail) };
        let t = self.lx.next_token();
        let kind = &what[what.find(' ').map_or(0, |i| i + 1)..];
        match t.tok {
            Tok::Star => Ok(Ref::All),
            Tok::Int(i) => {
                if i < space.n as u64 {
                    Ok(Ref::One(i as usize))
                } else {
                    let n = space.n;
                    self.err(
                        t,
                        format!(
                            "{kind} number {i} is out of range (there are {n}: 0 to {})",
                            n - 1
                        ),
                    )
                }
            }
            Tok::Ident(name) => match (&space.names, space.index.get(name)) {
                (_, Some(&i)) => Ok(Ref::One(i)),
                (None, _) => {
                    let n = space.n;
                    self.err(
                        t,
                        format!(
                            "`{name}` is not {what}: this file numbers its {kind}s 0 to {}",
                            n - 1
                        ),
                    )
                }
                (Some(_), None) => self.err(t, format!("unknown {kind} `{name}`")),
            },
            _ => self.unexpected(t, &format!("{what} (a name, a number or `*`)")),
        }
    }

    // ---------------------------------------------------------------- start

    fn start_state(&mut self) -> PResult<()> {
        let kw = self.lx.next_token();
        let n = self.ns;
        let t = self.lx.peek();
        if let Tok::Kw(k @ (Kw::Include | Kw::Exclude)) = t.tok {
            self.lx.next_token();
            self.colon()?;
            let mut listed = vec![false; n];
            let mut any = false;
            while matches!(self.lx.peek().tok, Tok::Int(_) | Tok::Ident(_) | Tok::Star) {
                for s in self.reference(0)?.range(n) {
                    listed[s] = true;
                }
                any = true;
            }
            if !any {
                let t = self.lx.peek();
                return self.unexpected(
                    t,
                    "one or more states after `start include:`/`start exclude:`",
                );
            }
            let keep = |l: bool| if k == Kw::Include { l } else { !l };
            let count = listed.iter().filter(|&&l| keep(l)).count();
            if count == 0 {
                return self.err(
                    kw,
                    "`start exclude:` leaves no state with probability above zero",
                );
            }
            for (p, &l) in self.start.iter_mut().zip(&listed) {
                *p = if keep(l) { 1.0 / count as f64 } else { 0.0 };
            }
            return Ok(());
        }
        self.colon()?;
        let t = self.lx.peek();
        match t.tok {
            Tok::Kw(Kw::Uniform) => {
                self.lx.next_token();
            }
            Tok::Kw(Kw::Reset) => {
                self.lx.next_token();
                return self.err(
                    t,
                    "`reset` is only valid in a transition row (`T: a : s reset`)",
                );
            }
            Tok::Ident(_) => {
                let Ref::One(s) = self.reference(0)? else {
                    unreachable!()
                };
                self.start.iter_mut().for_each(|p| *p = 0.0);
                self.start[s] = 1.0;
            }
            _ => {
                if let Tok::Int(k) = t.tok {
                    if k > 1 && n > 1 {
                        self.lx.next_token();
                        return self.err(
                            t,
                            format!("`start:` takes {n} probabilities, not a state number; to start in state {k} write its name, or `start include: {k}`"),
                        );
                    }
                }
                self.probs()?;
                self.check_count(t, "the start belief", n as u128)?;
                let sum: f64 = self.nums.iter().sum();
                if (sum - 1.0).abs() > self.opts.row_tolerance {
                    return self.err(t, format!("the start belief sums to {sum}, expected 1"));
                }
                self.start.copy_from_slice(&self.nums);
            }
        }
        Ok(())
    }

    // ---------------------------------------------------------------- T, O, R

    fn params(&mut self) {
        loop {
            let t = self.lx.next_token();
            let r = match t.tok {
                Tok::Eof => return,
                Tok::Kw(Kw::T) => self.trans_spec(t),
                Tok::Kw(Kw::O) => self.obs_spec(t),
                Tok::Kw(Kw::R) => self.reward_spec(),
                Tok::Kw(
                    k @ (Kw::Discount
                    | Kw::Values
                    | Kw::States
                    | Kw::Actions
                    | Kw::Observations
                    | Kw::Start),
                ) => self.err(
                    t,
                    format!("`{}:` must come before every T/O/R line", kw_text(k)),
                ),
                _ => self.unexpected(t, "`T:`, `O:` or `R:`"),
            };
            if r.is_err() {
                if self.too_large {
                    return;
                }
                self.recover();
            }
        }
    }

    fn grow(&mut self, at: Token<'_>, added: usize) -> PResult<()> {
        self.entries = self.entries.saturating_add(added);
        if self.entries > self.opts.limits.max_entries {
            self.too_large = true;
            let limit = self.opts.limits.max_entries;
            return self.err(
                at,
                format!("the model is too large: more than {limit} non-zero entries"),
            );
        }
        let bytes = Limits::estimate_bytes(self.ns, self.na, self.entries);
        if bytes > self.opts.limits.max_bytes as u128 {
            self.too_large = true;
            let budget = self.opts.limits.max_bytes / 1_000_000;
            return self.err(
                at,
                format!(
                    "the model is too large: {} non-zero entries so far need about {} MB, more than the memory budget of {budget} MB",
                    self.entries,
                    bytes / 1_000_000
                ),
            );
        }
        Ok(())
    }

    fn rows_of(&mut self, which: Which) -> (&mut Rows, &mut Vec<u32>) {
        match which {
            Which::T => (&mut self.t_rows, &mut self.t_line),
            Which::O => (&mut self.o_rows, &mut self.o_line),
        }
    }

    /// Writes one entry with replace semantics; a zero erases.
    fn set_entry(
        &mut self,
        which: Which,
        at: Token<'_>,
        a: Ref,
        s: Ref,
        col: Ref,
        p: f64,
    ) -> PResult<()> {
        let (ns, na) = (self.ns, self.na);
        let width = if which == Which::T { ns } else { self.no };
        for a in a.range(na) {
            for s in s.range(ns) {
                let idx = a * ns + s;
                let before = self.rows_of(which).0[idx].len();
                {
                    let (rows, lines) = self.rows_of(which);
                    lines[idx] = at.line;
                    let row = &mut rows[idx];
                    match col {
                        Ref::All => {
                            row.clear();
                            if p.abs() >= ZERO {
                                row.extend((0..width as u32).map(|c| (c, p)));
                            }
                        }
                        Ref::One(c) => {
                            let c = c as u32;
                            match row.binary_search_by_key(&c, |e| e.0) {
                                Ok(k) if p.abs() < ZERO => {
                                    row.remove(k);
                                }
                                Ok(k) => row[k].1 = p,
                                Err(_) if p.abs() < ZERO => {}
                                Err(k) => row.insert(k, (c, p)),
                            }
                        }
                    }
                }
                let after = self.rows_of(which).0[idx].len();
                if after > before {
                    self.grow(at, after - before)?;
                }
            }
        }
        Ok(())
    }

    /// Replaces whole rows with `values` (dense, length = row width).
    fn set_rows(
        &mut self,
        which: Which,
        at: Token<'_>,
        a: Ref,
        s: Ref,
        values: &[f64],
    ) -> PResult<()> {
        let (ns, na) = (self.ns, self.na);
        let nnz = values.iter().filter(|v| v.abs() >= ZERO).count();
        for a in a.range(na) {
            for s in s.range(ns) {
                let idx = a * ns + s;
                let before = self.rows_of(which).0[idx].len();
                {
                    let (rows, lines) = self.rows_of(which);
                    lines[idx] = at.line;
                    let row = &mut rows[idx];
                    row.clear();
                    row.extend(
                        values
                            .iter()
                            .enumerate()
                            .filter(|(_, v)| v.abs() >= ZERO)
                            .map(|(c, &v)| (c as u32, v)),
                    );
                }
                if nnz > before {
                    self.grow(at, nnz - before)?;
                }
            }
        }
        Ok(())
    }

    /// Replaces whole rows with the same probability in every column (`uniform`), without
    /// building a dense row first.
    fn set_uniform_rows(&mut self, which: Which, at: Token<'_>, a: Ref, s: Ref) -> PResult<()> {
        let width = if which == Which::T { self.ns } else { self.no };
        self.set_entry(which, at, a, s, Ref::All, 1.0 / width as f64)
    }

    fn trans_spec(&mut self, kw: Token<'a>) -> PResult<()> {
        let (ns, na) = (self.ns, self.na);
        self.colon()?;
        let a = self.reference(1)?;
        if self.lx.peek().tok == Tok::Colon {
            self.lx.next_token();
            let s = self.reference(0)?;
            if self.lx.peek().tok == Tok::Colon {
                self.lx.next_token();
                let s2 = self.reference(0)?;
                let t = self.lx.peek();
                self.probs()?;
                self.check_count(t, "a single transition probability", 1)?;
                let p = self.nums[0];
                return self.set_entry(Which::T, kw, a, s, s2, p);
            }
            let t = self.lx.peek();
            match t.tok {
                Tok::Kw(Kw::Uniform) => {
                    self.lx.next_token();
                    self.set_uniform_rows(Which::T, kw, a, s)
                }
                Tok::Kw(Kw::Reset) => {
                    self.lx.next_token();
                    let start = std::mem::take(&mut self.start);
                    let r = self.set_rows(Which::T, kw, a, s, &start);
                    self.start = start;
                    r
                }
                Tok::Kw(Kw::Identity) => {
                    self.lx.next_token();
                    self.err(
                        t,
                        "`identity` is only valid for a whole transition matrix (`T: a identity`)",
                    )
                }
                _ => {
                    self.probs()?;
                    self.check_count(t, "a transition row", ns as u128)?;
                    let row = std::mem::take(&mut self.nums);
                    let r = self.set_rows(Which::T, kw, a, s, &row);
                    self.nums = row;
                    r
                }
            }
        } else {
            let t = self.lx.peek();
            match t.tok {
                Tok::Kw(Kw::Uniform) => {
                    self.lx.next_token();
                    self.set_uniform_rows(Which::T, kw, a, Ref::All)
                }
                Tok::Kw(Kw::Identity) => {
                    self.lx.next_token();
                    for s in 0..ns {
                        for a in a.range(na) {
                            let idx = a * ns + s;
                            let before = self.t_rows[idx].len();
                            self.t_rows[idx].clear();
                            self.t_rows[idx].push((s as u32, 1.0));
                            self.t_line[idx] = kw.line;
                            if before == 0 {
                                self.grow(kw, 1)?;
                            }
                        }
                    }
                    Ok(())
                }
                Tok::Kw(Kw::Reset) => {
                    self.lx.next_token();
                    self.err(
                        t,
                        "`reset` is only valid in a transition row (`T: a : s reset`)",
                    )
                }
                _ => {
                    self.probs()?;
                    self.check_count(t, "a transition matrix", ns as u128 * ns as u128)?;
                    let m = std::mem::take(&mut self.nums);
                    for s in 0..ns {
                        let r =
                            self.set_rows(Which::T, kw, a, Ref::One(s), &m[s * ns..(s + 1) * ns]);
                        if r.is_err() {
                            self.nums = m;
                            return r;
                        }
                    }
                    self.nums = m;
                    Ok(())
                }
            }
        }
    }

    fn obs_spec(&mut self, kw: Token<'a>) -> PResult<()> {
        let (ns, no) = (self.ns, self.no);
        self.colon()?;
        let a = self.reference(1)?;
        let not_here = |p: &mut Self, t: Token<'_>| -> PResult<()> {
            let word = t.tok.describe();
            p.err(t, format!("{word} is not valid in an observation specification (only `uniform` or probabilities)"))
        };
        if self.lx.peek().tok == Tok::Colon {
            self.lx.next_token();
            let s2 = self.reference(0)?;
            if self.lx.peek().tok == Tok::Colon {
                self.lx.next_token();
                let o = self.reference(2)?;
                let t = self.lx.peek();
                self.probs()?;
                self.check_count(t, "a single observation probability", 1)?;
                let p = self.nums[0];
                return self.set_entry(Which::O, kw, a, s2, o, p);
            }
            let t = self.lx.peek();
            match t.tok {
                Tok::Kw(Kw::Uniform) => {
                    self.lx.next_token();
                    self.set_uniform_rows(Which::O, kw, a, s2)
                }
                Tok::Kw(Kw::Reset | Kw::Identity) => {
                    self.lx.next_token();
                    not_here(self, t)
                }
                _ => {
                    self.probs()?;
                    self.check_count(t, "an observation row", no as u128)?;
                    let row = std::mem::take(&mut self.nums);
                    let r = self.set_rows(Which::O, kw, a, s2, &row);
                    self.nums = row;
                    r
                }
            }
        } else {
            let t = self.lx.peek();
            match t.tok {
                Tok::Kw(Kw::Uniform) => {
                    self.lx.next_token();
                    self.set_uniform_rows(Which::O, kw, a, Ref::All)
                }
                Tok::Kw(Kw::Reset | Kw::Identity) => {
                    self.lx.next_token();
                    not_here(self, t)
                }
                _ => {
                    self.probs()?;
                    self.check_count(t, "an observation matrix", ns as u128 * no as u128)?;
                    let m = std::mem::take(&mut self.nums);
                    for s2 in 0..ns {
                        let r = self.set_rows(
                            Which::O,
                            kw,
                            a,
                            Ref::One(s2),
                            &m[s2 * no..(s2 + 1) * no],
                        );
                        if r.is_err() {
                            self.nums = m;
                            return r;
                        }
                    }
                    self.nums = m;
                    Ok(())
                }
            }
        }
    }

    fn reward_spec(&mut self) -> PResult<()> {
        let (ns, no) = (self.ns, self.no);
        self.colon()?;
        let a = self.reference(1)?;
        let t = self.lx.peek();
        if t.tok != Tok::Colon {
            if Self::is_number_start(t.tok) {
                return self.err(t, "the form `R: a` followed by a matrix is for MDPs; write `R: a : s` with an |S|×|O| matrix");
            }
            return self.unexpected(t, "`:`");
        }
        self.lx.next_token();
        let s = self.reference(0)?;
        if self.lx.peek().tok == Tok::Colon {
            self.lx.next_token();
            let s2 = self.reference(0)?;
            if self.lx.peek().tok == Tok::Colon {
                self.lx.next_token();
                let o = self.reference(2)?;
                let t = self.lx.peek();
                self.numbers()?;
                self.check_count(t, "a single reward", 1)?;
                let v = self.nums[0];
                self.rules.push(RRule {
                    a,
                    s,
                    s2,
                    o,
                    val: RVal::Scalar(v),
                });
                return Ok(());
            }
            let t = self.lx.peek();
            self.numbers()?;
            self.check_count(t, "a reward row over observations", no as u128)?;
            let off = self.pool.len();
            self.pool.extend_from_slice(&self.nums);
            self.rules.push(RRule {
                a,
                s,
                s2,
                o: Ref::All,
                val: RVal::Row(off),
            });
            return Ok(());
        }
        let t = self.lx.peek();
        self.numbers()?;
        self.check_count(
            t,
            "a reward matrix over end states and observations",
            ns as u128 * no as u128,
        )?;
        let off = self.pool.len();
        self.pool.extend_from_slice(&self.nums);
        self.rules.push(RRule {
            a,
            s,
            s2: Ref::All,
            o: Ref::All,
            val: RVal::Matrix(off),
        });
        Ok(())
    }

    // ---------------------------------------------------------------- checks and assembly

    fn label(space: &Option<Space>, i: usize) -> String {
        match space.as_ref().and_then(|s| s.names.as_ref()) {
            Some(n) => n[i].clone(),
            None => i.to_string(),
        }
    }

    fn check_rows(&mut self) {
        let (eof_line, eof_col) = self.lx.end_position();
        let tol = self.opts.row_tolerance;
        for (which, name, rows, lines) in [
            ("T", "transition", &self.t_rows, &self.t_line),
            ("O", "observation", &self.o_rows, &self.o_line),
        ] {
            for (idx, row) in rows.iter().enumerate() {
                let sum: f64 = row.iter().map(|e| e.1).sum();
                if (sum - 1.0).abs() <= tol {
                    continue;
                }
                let (a, s) = (idx / self.ns, idx % self.ns);
                let action = Self::label(&self.actions, a);
                let state = Self::label(&self.states, s);
                let state_role = if which == "T" { "state" } else { "end state" };
                let (line, col, message) = if lines[idx] == 0 {
                    (eof_line, eof_col, format!("the {name} row for action `{action}`, {state_role} `{state}` is never given (it sums to 0, expected 1)"))
                } else {
                    (lines[idx], 1, format!("the {name} row for action `{action}`, {state_role} `{state}` sums to {sum}, expected 1 (tolerance {tol}); this line wrote it last"))
                };
                self.diags.push(Diagnostic {
                    line,
                    column: col,
                    message,
                });
            }
        }
    }

    fn rule_value(&self, r: &RRule, s2: usize, o: usize) -> Option<f64> {
        if !r.s2.matches(s2) || !r.o.matches(o) {
            return None;
        }
        Some(match r.val {
            RVal::Scalar(v) => v,
            RVal::Row(off) => self.pool[off + o],
            RVal::Matrix(off) => self.pool[off + s2 * self.no + o],
        })
    }

    fn build(&mut self) -> TabularParts {
        let (ns, na, no) = (self.ns, self.na, self.no);
        let t_rows = std::mem::take(&mut self.t_rows);
        let o_rows = std::mem::take(&mut self.o_rows);
        let to_matrix = |rows: &[Vec<(u32, f64)>], a: usize, width: usize| {
            SparseMatrix::from_rows(
                width,
                rows[a * ns..(a + 1) * ns]
                    .iter()
                    .map(|r| r.iter().map(|&(c, v)| (c as usize, v))),
            )
        };
        let transitions: Vec<SparseMatrix> = (0..na).map(|a| to_matrix(&t_rows, a, ns)).collect();
        let observations: Vec<SparseMatrix> = (0..na).map(|a| to_matrix(&o_rows, a, no)).collect();
        drop(t_rows);
        drop(o_rows);

        // index the reward rules by (action, state), keeping file order
        let mut by_as: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        let mut by_a: Vec<Vec<usize>> = vec![Vec::new(); na];
        let mut by_s: HashMap<usize, Vec<usize>> = HashMap::new();
        let mut any: Vec<usize> = Vec::new();
        for (i, r) in self.rules.iter().enumerate() {
            match (r.a, r.s) {
                (Ref::One(a), Ref::One(s)) => by_as.entry((a, s)).or_default().push(i),
                (Ref::One(a), Ref::All) => by_a[a].push(i),
                (Ref::All, Ref::One(s)) => by_s.entry(s).or_default().push(i),
                (Ref::All, Ref::All) => any.push(i),
            }
        }
        let mut reward_sa = vec![0.0; ns * na];
        let mut offsets: Vec<Vec<usize>> = Vec::with_capacity(na);
        let mut values: Vec<Vec<f64>> = Vec::with_capacity(na);
        let mut outcome_dependent = false;
        let mut cands: Vec<usize> = Vec::new();
        for a in 0..na {
            let (t, o) = (&transitions[a], &observations[a]);
            let mut off = Vec::with_capacity(t.nnz() + 1);
            off.push(0);
            let mut val = Vec::new();
            for s in 0..ns {
                cands.clear();
                cands.extend_from_slice(&any);
                cands.extend_from_slice(&by_a[a]);
                if let Some(v) = by_s.get(&s) {
                    cands.extend_from_slice(v);
                }
                if let Some(v) = by_as.get(&(a, s)) {
                    cands.extend_from_slice(v);
                }
                cands.sort_unstable_by(|x, y| y.cmp(x));
                let mut expected = 0.0;
                let mut first: Option<f64> = None;
                let mut constant = true;
                for (s2, p) in t.row_iter(s) {
                    for (obs, q) in o.row_iter(s2) {
                        let v = cands
                            .iter()
                            .find_map(|&i| self.rule_value(&self.rules[i], s2, obs))
                            .unwrap_or(0.0);
                        match first {
                            None => first = Some(v),
                            Some(f) if f != v => constant = false,
                            _ => {}
                        }
                        expected += p * q * v;
                        val.push(v);
                    }
                    off.push(val.len());
                }
                reward_sa[a * ns + s] = if constant {
                    first.unwrap_or(0.0)
                } else {
                    expected
                };
                outcome_dependent |= !constant;
            }
            offsets.push(off);
            values.push(val);
        }
        let names = |sp: &mut Option<Space>| sp.as_mut().and_then(|s| s.names.take());
        TabularParts {
            discount: self.discount.unwrap_or(1.0),
            value_kind: self.values.unwrap_or_default(),
            transitions,
            observations,
            reward_sa,
            outcome_rewards: outcome_dependent.then_some((offsets, values)),
            initial: std::mem::take(&mut self.start),
            state_names: names(&mut self.states),
            action_names: names(&mut self.actions),
            observation_names: names(&mut self.obs),
        }
    }
}
