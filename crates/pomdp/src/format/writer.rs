//! The Cassandra `.pomdp` writer. What it writes reads back into an equal model:
//! `read(write(m)) == m`, since every number is written in Rust's shortest round-trip form.

use std::fmt::Write as _;

use super::lexer::Kw;
use crate::tabular::TabularPomdp;

/// True when every name can stand in a `.pomdp` file: it matches the identifier pattern, is not a
/// reserved word, and no two are equal.
fn usable_names(names: Option<&[String]>) -> Option<&[String]> {
    let names = names?;
    let mut seen = std::collections::HashSet::new();
    let ok = names.iter().all(|n| {
        let b = n.as_bytes();
        !b.is_empty()
            && b[0].is_ascii_alphabetic()
            && b.iter()
                .all(|&c| c.is_ascii_alphanumeric() || c == b'_' || c == b'-')
            && !Kw::is_reserved(n)
            && seen.insert(n.as_str())
    });
    ok.then_some(names)
}

/// A number as the format reads it back exactly: `{:?}` of an `f64` is its shortest round-trip
/// form and always has a `.` or an exponent (`1.0`, `1e-7`, `-2.5`).
fn num(out: &mut String, v: f64) {
    let _ = write!(out, "{v:?}");
}

/// Writes `m` as a Cassandra `.pomdp` text. Names are kept where the format can hold them
/// (otherwise that space is numbered); rewards are written in the model's own convention
/// (`values: cost` models get their costs back).
pub fn write_pomdp(m: &TabularPomdp) -> String {
    let mut bytes = Vec::new();
    // writing to memory cannot fail, and the text is ASCII or the model's UTF-8 names
    let _ = write_pomdp_to(&mut bytes, m);
    String::from_utf8(bytes).unwrap_or_default()
}

/// How much text [`write_pomdp_to`] gathers before it writes it on.
const CHUNK: usize = 1 << 16;

/// Streams [`write_pomdp`]'s text to `w`, a state's lines at a time: a large model's text is
/// never held whole (RockSample 11,11's is 1.1 GB).
pub fn write_pomdp_to(w: &mut dyn std::io::Write, m: &TabularPomdp) -> std::io::Result<()> {
    let (ns, na, no) = (m.n_states(), m.n_actions(), m.n_observations());
    let snames = usable_names(m.state_names());
    let anames = usable_names(m.action_names());
    let onames = usable_names(m.observation_names());
    let mut out = String::with_capacity(2 * CHUNK);
    let pass_on = |out: &mut String, w: &mut dyn std::io::Write, last: bool| {
        if last || out.len() >= CHUNK {
            w.write_all(out.as_bytes())?;
            out.clear();
        }
        std::io::Result::Ok(())
    };
    let space = |out: &mut String, key: &str, names: Option<&[String]>, n: usize| {
        out.push_str(key);
        match names {
            Some(v) => {
                for name in v {
                    out.push(' ');
                    out.push_str(name);
                }
            }
            None => {
                let _ = write!(out, " {n}");
            }
        }
        out.push('\n');
    };
    let label = |out: &mut String, names: Option<&[String]>, i: usize| match names {
        Some(v) => out.push_str(&v[i]),
        None => {
            let _ = write!(out, "{i}");
        }
    };
    out.push_str("# written by barkeep\n");
    out.push_str("discount: ");
    num(&mut out, m.discount());
    let _ = writeln!(out, "\nvalues: {}", m.value_kind().keyword());
    space(&mut out, "states:", snames, ns);
    space(&mut out, "actions:", anames, na);
    space(&mut out, "observations:", onames, no);
    out.push_str("start:");
    for &p in m.initial_belief() {
        out.push(' ');
        if p == 0.0 {
            out.push('0');
        } else {
            num(&mut out, p);
        }
    }
    out.push_str("\n\n");
    for a in 0..na {
        let t = m.transition(a);
        for s in 0..ns {
            for (s2, p) in t.row_iter(s) {
                out.push_str("T: ");
                label(&mut out, anames, a);
                out.push_str(" : ");
                label(&mut out, snames, s);
                out.push_str(" : ");
                label(&mut out, snames, s2);
                out.push(' ');
                num(&mut out, p);
                out.push('\n');
            }
            pass_on(&mut out, w, false)?;
        }
    }
    out.push('\n');
    for a in 0..na {
        let o = m.observation(a);
        for s2 in 0..ns {
            for (obs, p) in o.row_iter(s2) {
                out.push_str("O: ");
                label(&mut out, anames, a);
                out.push_str(" : ");
                label(&mut out, snames, s2);
                out.push_str(" : ");
                label(&mut out, onames, obs);
                out.push(' ');
                num(&mut out, p);
                out.push('\n');
            }
            pass_on(&mut out, w, false)?;
        }
    }
    out.push('\n');
    let sign = m.value_kind().sign();
    for a in 0..na {
        for s in 0..ns {
            if m.has_outcome_rewards() {
                for (s2, _) in m.transition(a).row_iter(s) {
                    for (obs, _) in m.observation(a).row_iter(s2) {
                        let r = sign * m.outcome_reward(s, a, s2, obs);
                        if r == 0.0 {
                            continue;
                        }
                        out.push_str("R: ");
                        label(&mut out, anames, a);
                        out.push_str(" : ");
                        label(&mut out, snames, s);
                        out.push_str(" : ");
                        label(&mut out, snames, s2);
                        out.push_str(" : ");
                        label(&mut out, onames, obs);
                        out.push(' ');
                        num(&mut out, r);
                        out.push('\n');
                    }
                }
            } else {
                let r = sign * m.reward(s, a);
                if r == 0.0 {
                    continue;
                }
                out.push_str("R: ");
                label(&mut out, anames, a);
                out.push_str(" : ");
                label(&mut out, snames, s);
                out.push_str(" : * : * ");
                num(&mut out, r);
                out.push('\n');
            }
            pass_on(&mut out, w, false)?;
        }
    }
    pass_on(&mut out, w, true)
}

/// Writes `m` to a file atomically (a temporary file beside it, then a rename), streamed.
pub fn write_pomdp_file(m: &TabularPomdp, path: impl AsRef<std::path::Path>) -> crate::Result<()> {
    crate::io::write_with(path.as_ref(), |w| write_pomdp_to(w, m))
}
