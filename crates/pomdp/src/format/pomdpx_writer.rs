//! The POMDPX writer: a flat model as APPL's XML, one state variable, one observation variable,
//! one action variable, every table as `TBL` entries of its non-zeros. What it writes reads back
//! (with [`read_pomdpx`](super::read_pomdpx)) into the same numbers: every number is written in
//! Rust's shortest round-trip form.
//!
//! What changes on the way: POMDPX rewards are rewards, so a `values: cost` model is written with
//! its costs negated (the model read back says `reward`, and its values are the negated costs);
//! a reward that depends on the next state or the observation is written as its expectation
//! `R(s, a)` (the format's reward parents are the action and the previous step), which every
//! solver and simulator of expected returns treats alike. Names are kept where they can stand in
//! a `<ValueEnum>`; otherwise that variable is given by `<NumValues>` (read back as `s0…`,
//! `o0…`, `a0…`).
//!
//! The reader keeps a large table (a flat model's transitions have `|A|·|S|²` cells) by its
//! non-zero cells, so a flat file reads back at any size the limits allow.

use std::io::{self, Write};

use crate::tabular::TabularPomdp;

/// True when every name can stand in a `<ValueEnum>` and an `<Instance>`: not empty, no
/// whitespace or XML markup, not `*` or `-`, and no two equal.
fn enum_names(names: Option<&[String]>) -> Option<&[String]> {
    let names = names?;
    let mut seen = std::collections::HashSet::new();
    let ok = names.iter().all(|n| {
        !n.is_empty()
            && n != "*"
            && n != "-"
            && !n
                .chars()
                .any(|c| c.is_whitespace() || matches!(c, '<' | '>' | '&' | '"' | '\''))
            && seen.insert(n.as_str())
    });
    ok.then_some(names)
}

/// The name of value `i` in an `<Instance>`: its own, or the reader's `prefix{i}`.
fn label<'a>(names: Option<&'a [String]>, prefix: &str, i: usize) -> std::borrow::Cow<'a, str> {
    match names {
        Some(v) => std::borrow::Cow::Borrowed(&v[i]),
        None => std::borrow::Cow::Owned(format!("{prefix}{i}")),
    }
}

fn values(w: &mut dyn Write, names: Option<&[String]>, n: usize) -> io::Result<()> {
    match names {
        Some(v) => write!(w, "<ValueEnum>{}</ValueEnum>", v.join(" ")),
        None => write!(w, "<NumValues>{n}</NumValues>"),
    }
}

/// Streams `m` as POMDPX to `w`; `id` names the problem (`<pomdpx id="…">`, XML-escaped).
pub fn write_pomdpx_to(w: &mut dyn Write, m: &TabularPomdp, id: &str) -> io::Result<()> {
    let (ns, na) = (m.n_states(), m.n_actions());
    let sn = enum_names(m.state_names());
    let an = enum_names(m.action_names());
    let on = enum_names(m.observation_names());
    let id: String = id
        .chars()
        .filter(|c| !matches!(c, '<' | '>' | '&' | '"' | '\''))
        .collect();
    writeln!(w, r#"<?xml version="1.0" encoding="ISO-8859-1"?>"#)?;
    writeln!(w, r#"<pomdpx version="1.0" id="{id}">"#)?;
    writeln!(w, "<Description>written by barkeep</Description>")?;
    writeln!(w, "<Discount>{:?}</Discount>", m.discount())?;
    writeln!(w, "<Variable>")?;
    write!(
        w,
        r#"<StateVar vnamePrev="state_0" vnameCurr="state_1" fullyObs="false">"#
    )?;
    values(w, sn, ns)?;
    writeln!(w, "</StateVar>")?;
    write!(w, r#"<ObsVar vname="obs">"#)?;
    values(w, on, m.n_observations())?;
    writeln!(w, "</ObsVar>")?;
    write!(w, r#"<ActionVar vname="action">"#)?;
    values(w, an, na)?;
    writeln!(w, "</ActionVar>")?;
    writeln!(w, r#"<RewardVar vname="reward"/>"#)?;
    writeln!(w, "</Variable>")?;
    writeln!(w, "<InitialStateBelief><CondProb><Var>state_0</Var><Parent>null</Parent><Parameter type=\"TBL\"><Entry><Instance>-</Instance><ProbTable>")?;
    for (s, &p) in m.initial_belief().iter().enumerate() {
        if s > 0 {
            w.write_all(b" ")?;
        }
        if p == 0.0 {
            w.write_all(b"0")?;
        } else {
            write!(w, "{p:?}")?;
        }
    }
    writeln!(
        w,
        "</ProbTable></Entry></Parameter></CondProb></InitialStateBelief>"
    )?;
    writeln!(w, "<StateTransitionFunction><CondProb><Var>state_1</Var><Parent>action state_0</Parent><Parameter type=\"TBL\">")?;
    // one entry per non-zero of each action's matrix: action, row (a state) and column names
    let entries = |w: &mut dyn Write,
                   matrices: &[&crate::SparseMatrix],
                   cols: Option<&[String]>,
                   col_prefix: &str|
     -> io::Result<()> {
        for (a, matrix) in matrices.iter().enumerate() {
            for s in 0..ns {
                for (c, p) in matrix.row_iter(s) {
                    writeln!(
                        w,
                        "<Entry><Instance>{} {} {}</Instance><ProbTable>{p:?}</ProbTable></Entry>",
                        label(an, "a", a),
                        label(sn, "s", s),
                        label(cols, col_prefix, c)
                    )?;
                }
            }
        }
        Ok(())
    };
    let transitions: Vec<_> = (0..na).map(|a| m.transition(a)).collect();
    entries(w, &transitions, sn, "s")?;
    writeln!(w, "</Parameter></CondProb></StateTransitionFunction>")?;
    writeln!(w, "<ObsFunction><CondProb><Var>obs</Var><Parent>action state_1</Parent><Parameter type=\"TBL\">")?;
    let observations: Vec<_> = (0..na).map(|a| m.observation(a)).collect();
    entries(w, &observations, on, "o")?;
    writeln!(w, "</Parameter></CondProb></ObsFunction>")?;
    writeln!(w, "<RewardFunction><Func><Var>reward</Var><Parent>action state_0</Parent><Parameter type=\"TBL\">")?;
    for a in 0..na {
        for s in 0..ns {
            // the model's rewards are stored in the maximisation convention already
            let r = m.reward(s, a);
            if r != 0.0 {
                writeln!(
                    w,
                    "<Entry><Instance>{} {}</Instance><ValueTable>{r:?}</ValueTable></Entry>",
                    label(an, "a", a),
                    label(sn, "s", s)
                )?;
            }
        }
    }
    writeln!(w, "</Parameter></Func></RewardFunction>")?;
    writeln!(w, "</pomdpx>")
}

/// `m` as POMDPX text (see [`write_pomdpx_to`]).
pub fn write_pomdpx(m: &TabularPomdp, id: &str) -> String {
    let mut out = Vec::new();
    // writing to a Vec cannot fail
    let _ = write_pomdpx_to(&mut out, m, id);
    String::from_utf8(out).unwrap_or_default()
}

/// Writes `m` as POMDPX to `path`, streamed and atomically (never over a file that is not a
/// regular file).
pub fn write_pomdpx_file(
    m: &TabularPomdp,
    id: &str,
    path: impl AsRef<std::path::Path>,
) -> crate::Result<()> {
    crate::io::write_with(path.as_ref(), |w| write_pomdpx_to(w, m, id))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::read_pomdpx;
    use crate::gen::Builtin;

    #[test]
    fn built_in_models_read_back_equal() {
        for b in [Builtin::Tiger, Builtin::RockSample(4, 4), Builtin::Tag] {
            let m = b.build().unwrap();
            let text = write_pomdpx(&m, "test");
            let back = read_pomdpx(text.as_bytes(), "test.pomdpx").unwrap();
            assert_eq!(m.difference(&back, 0.0), None, "{b:?}");
            assert_eq!(back.state_names(), m.state_names());
            assert_eq!(back.initial_belief(), m.initial_belief());
        }
    }

    #[test]
    fn unusable_names_are_numbered_and_costs_negated() {
        let text = "discount: 0.9\nvalues: cost\nstates: a b\nactions: 2\nobservations: x x2\n\
                    T: * identity\nO: * : * : x 0.5\nO: * : * : x2 0.5\nR: 0 : a : * : * 3\n";
        let m = crate::format::read_pomdp(text.as_bytes(), "c.pomdp").unwrap();
        let back = read_pomdpx(write_pomdpx(&m, "c&<").as_bytes(), "c.pomdpx").unwrap();
        assert_eq!(back.action_names().unwrap(), ["a0", "a1"]);
        assert_eq!(back.state_names().unwrap(), ["a", "b"]);
        assert_eq!(back.reward(0, 0), m.reward(0, 0));
        assert_eq!(back.value_kind(), crate::ValueKind::Reward);
        assert_eq!(m.difference(&back, 0.0), None);
    }
}
