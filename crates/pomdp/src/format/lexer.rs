//! The tokens of the Cassandra `.pomdp` format, read from bytes with their line and column.
//! The format is newline-insensitive: white space of any kind only separates tokens.

/// A reserved word of the format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kw {
    Discount,
    Values,
    States,
    Actions,
    Observations,
    T,
    O,
    R,
    Uniform,
    Identity,
    Reward,
    Cost,
    Start,
    Include,
    Exclude,
    Reset,
}

impl Kw {
    fn from_bytes(b: &[u8]) -> Option<Kw> {
        Some(match b {
            b"discount" => Kw::Discount,
            b"values" => Kw::Values,
            b"states" => Kw::States,
            b"actions" => Kw::Actions,
            b"observations" => Kw::Observations,
            b"T" => Kw::T,
            b"O" => Kw::O,
            b"R" => Kw::R,
            b"uniform" => Kw::Uniform,
            b"identity" => Kw::Identity,
            b"reward" => Kw::Reward,
            b"cost" => Kw::Cost,
            b"start" => Kw::Start,
            b"include" => Kw::Include,
            b"exclude" => Kw::Exclude,
            b"reset" => Kw::Reset,
            _ => return None,
        })
    }

    /// True when `name` is a reserved word (and so cannot name a state, action or observation).
    pub(crate) fn is_reserved(name: &str) -> bool {
        Kw::from_bytes(name.as_bytes()).is_some()
    }
}

/// What a token is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Tok<'a> {
    /// An unsigned integer (saturated at `u64::MAX`).
    Int(u64),
    /// An unsigned floating-point number.
    Float(f64),
    /// An identifier.
    Ident(&'a str),
    /// A reserved word.
    Kw(Kw),
    Star,
    Minus,
    Plus,
    Colon,
    /// A byte that starts no token.
    Illegal(char),
    Eof,
}

impl Tok<'_> {
    /// How the token is named in messages.
    pub(crate) fn describe(&self) -> String {
        match self {
            Tok::Int(v) => format!("the integer `{v}`"),
            Tok::Float(v) => format!("the number `{v}`"),
            Tok::Ident(s) => format!("the name `{s}`"),
            Tok::Kw(k) => format!("the keyword `{}`", kw_text(*k)),
            Tok::Star => "`*`".into(),
            Tok::Minus => "`-`".into(),
            Tok::Plus => "`+`".into(),
            Tok::Colon => "`:`".into(),
            Tok::Illegal(c) => format!("the illegal character {c:?}"),
            Tok::Eof => "the end of the file".into(),
        }
    }
}

pub(crate) fn kw_text(k: Kw) -> &'static str {
    match k {
        Kw::Discount => "discount",
        Kw::Values => "values",
        Kw::States => "states",
        Kw::Actions => "actions",
        Kw::Observations => "observations",
        Kw::T => "T",
        Kw::O => "O",
        Kw::R => "R",
        Kw::Uniform => "uniform",
        Kw::Identity => "identity",
        Kw::Reward => "reward",
        Kw::Cost => "cost",
        Kw::Start => "start",
        Kw::Include => "include",
        Kw::Exclude => "exclude",
        Kw::Reset => "reset",
    }
}

/// A token and where it starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Token<'a> {
    pub tok: Tok<'a>,
    pub line: u32,
    pub col: u32,
}

/// A streaming tokenizer with one token of look-ahead.
pub(crate) struct Lexer<'a> {
    src: &'a [u8],
    pos: usize,
    line: u32,
    line_start: usize,
    peeked: Option<Token<'a>>,
}

#[inline]
fn is_ident_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_' || b == b'-'
}

impl<'a> Lexer<'a> {
    pub(crate) fn new(src: &'a [u8]) -> Self {
        // a UTF-8 byte-order mark is white space to us
        let pos = if src.starts_with(&[0xEF, 0xBB, 0xBF]) {
            3
        } else {
            0
        };
        Lexer {
            src,
            pos,
            line: 1,
            line_start: 0,
            peeked: None,
        }
    }

    /// The next token, without consuming it.
    #[inline]
    pub(crate) fn peek(&mut self) -> Token<'a> {
        if let Some(t) = self.peeked {
            return t;
        }
        let t = self.scan();
        self.peeked = Some(t);
        t
    }

    /// Consumes and returns the next token.
    #[inline]
    pub(crate) fn next_token(&mut self) -> Token<'a> {
        match self.peeked.take() {
            Some(t) => t,
            None => self.scan(),
        }
    }

    fn scan(&mut self) -> Token<'a> {
        let src = self.src;
        // skip white space and comments
        loop {
            match src.get(self.pos) {
                Some(b'\n') => {
                    self.pos += 1;
                    self.line += 1;
                    self.line_start = self.pos;
                }
                Some(b' ' | b'\t' | b'\r' | b'\x0b' | b'\x0c') => self.pos += 1,
                Some(b'#') => {
                    while let Some(&b) = src.get(self.pos) {
                        if b == b'\n' {
                            break;
                        }
                        self.pos += 1;
                    }
                }
                _ => break,
            }
        }
        let line = self.line;
        let col = (self.pos - self.line_start + 1) as u32;
        let start = self.pos;
        let make = |tok| Token { tok, line, col };
        let Some(&b) = src.get(self.pos) else {
            return make(Tok::Eof);
        };
        match b {
            b'*' => {
                self.pos += 1;
                make(Tok::Star)
            }
            b'-' => {
                self.pos += 1;
                make(Tok::Minus)
            }
            b'+' => {
                self.pos += 1;
                make(Tok::Plus)
            }
            b':' => {
                self.pos += 1;
                make(Tok::Colon)
            }
            b'0'..=b'9' => make(self.number(start)),
            b if b.is_ascii_alphabetic() => {
                while src.get(self.pos).is_some_and(|&b| is_ident_byte(b)) {
                    self.pos += 1;
                }
                let text = &src[start..self.pos];
                match Kw::from_bytes(text) {
                    Some(k) => make(Tok::Kw(k)),
                    // identifier bytes are ASCII, so this is valid UTF-8
                    None => make(Tok::Ident(std::str::from_utf8(text).unwrap_or(""))),
                }
            }
            _ => {
                // one whole (possibly multi-byte) character
                let rest = std::str::from_utf8(&src[start..(start + 4).min(src.len())])
                    .or_else(|e| std::str::from_utf8(&src[start..start + e.valid_up_to()]))
                    .unwrap_or("");
                let c = rest.chars().next().unwrap_or(char::REPLACEMENT_CHARACTER);
                self.pos += c.len_utf8().max(1);
                make(Tok::Illegal(c))
            }
        }
    }

    /// `INT := [0-9]+`, `FLOAT := [0-9]+ ("." [0-9]* exp? | exp)`, `exp := [eE][+-]?[0-9]+`.
    fn number(&mut self, start: usize) -> Tok<'a> {
        let src = self.src;
        let digits = |p: &mut usize| {
            while src.get(*p).is_some_and(u8::is_ascii_digit) {
                *p += 1;
            }
        };
        let mut p = start;
        digits(&mut p);
        let int_end = p;
        let mut is_float = false;
        if src.get(p) == Some(&b'.') {
            p += 1;
            digits(&mut p);
            is_float = true;
        }
        if matches!(src.get(p), Some(b'e' | b'E')) {
            let mut q = p + 1;
            if matches!(src.get(q), Some(b'+' | b'-')) {
                q += 1;
            }
            if src.get(q).is_some_and(u8::is_ascii_digit) {
                digits(&mut q);
                p = q;
                is_float = true;
            }
        }
        self.pos = p;
        // the scanned bytes are ASCII digits, '.', 'e', signs: valid UTF-8 and valid for `parse`
        let text = std::str::from_utf8(&src[start..p]).unwrap_or("0");
        if is_float {
            Tok::Float(text.parse().unwrap_or(f64::INFINITY))
        } else {
            let mut v: u64 = 0;
            for &d in &src[start..int_end] {
                v = v.saturating_mul(10).saturating_add(u64::from(d - b'0'));
            }
            Tok::Int(v)
        }
    }

    /// The line and column just after the last byte, for messages about the end of the file.
    pub(crate) fn end_position(&self) -> (u32, u32) {
        let mut line = 1;
        let mut start = 0;
        for (i, &b) in self.src.iter().enumerate() {
            if b == b'\n' {
                line += 1;
                start = i + 1;
            }
        }
        (line, (self.src.len() - start + 1) as u32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<Tok<'_>> {
        let mut l = Lexer::new(s.as_bytes());
        let mut v = Vec::new();
        loop {
            let t = l.next_token().tok;
            if t == Tok::Eof {
                return v;
            }
            v.push(t);
        }
    }

    #[test]
    fn numbers_follow_the_scanner() {
        assert_eq!(
            toks("1 1. 1.5 1e-5 2.5E+3 007"),
            vec![
                Tok::Int(1),
                Tok::Float(1.0),
                Tok::Float(1.5),
                Tok::Float(1e-5),
                Tok::Float(2500.0),
                Tok::Int(7)
            ]
        );
        // `.5` is not a number: the dot is illegal
        assert_eq!(toks(".5"), vec![Tok::Illegal('.'), Tok::Int(5)]);
        // `1e` is an integer followed by a name
        assert_eq!(toks("1e"), vec![Tok::Int(1), Tok::Ident("e")]);
    }

    #[test]
    fn names_keywords_and_comments() {
        assert_eq!(
            toks("tiger-left # a comment\nT:listen"),
            vec![
                Tok::Ident("tiger-left"),
                Tok::Kw(Kw::T),
                Tok::Colon,
                Tok::Ident("listen")
            ]
        );
        assert_eq!(toks("-1"), vec![Tok::Minus, Tok::Int(1)]);
    }

    #[test]
    fn positions_are_one_based() {
        let mut l = Lexer::new(b"a\n  b");
        let a = l.next_token();
        let b = l.next_token();
        assert_eq!((a.line, a.col), (1, 1));
        assert_eq!((b.line, b.col), (2, 3));
    }

    #[test]
    fn huge_integers_saturate_and_odd_bytes_are_illegal() {
        assert_eq!(toks("99999999999999999999999"), vec![Tok::Int(u64::MAX)]);
        assert_eq!(toks("é"), vec![Tok::Illegal('é')]);
        assert_eq!(toks("\u{feff}x"), vec![Tok::Ident("x")]);
        assert_eq!(
            toks("x \u{feff}"),
            vec![Tok::Ident("x"), Tok::Illegal('\u{feff}')]
        );
    }
}
