//! pomdp-solve's `.alpha` files: for each vector, a line with its 0-based action, a line with its
//! |S| values, and a blank line.

use std::fmt::Write as _;

use super::{AlphaVector, AlphaVectorPolicy};
use crate::error::{Diagnostic, ParseError, PomdpError, Result};

/// Writes `policy` as a `.alpha` file (values in shortest round-trip form).
pub fn write_alpha(policy: &AlphaVectorPolicy) -> String {
    let mut out = String::new();
    for v in policy.vectors() {
        let _ = writeln!(out, "{}", v.action);
        let vals: Vec<String> = v.values.iter().map(|x| format!("{x:?}")).collect();
        let _ = writeln!(out, "{}\n", vals.join(" "));
    }
    out
}

/// Reads a `.alpha` file for a model with `n_states` states and `n_actions` actions.
pub fn read_alpha(
    text: &str,
    file: &str,
    n_states: usize,
    n_actions: usize,
) -> Result<AlphaVectorPolicy> {
    let err = |line: usize, column: usize, message: String| {
        PomdpError::Parse(ParseError {
            file: file.to_string(),
            diagnostics: vec![Diagnostic {
                line: line as u32,
                column: column as u32,
                message,
            }],
        })
    };
    let mut vectors = Vec::new();
    let mut pending: Option<usize> = None;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let trimmed = line.trim();
        if trimmed.is_empty() {
            continue;
        }
        let col = line.len() - line.trim_start().len() + 1;
        match pending.take() {
            None => {
                let a: usize = trimmed.parse().map_err(|_| {
                    err(
                        ln,
                        col,
                        format!("expected an action number, found `{trimmed}`"),
                    )
                })?;
                if a >= n_actions {
                    return Err(err(
                        ln,
                        col,
                        format!("action {a} is out of range: the model has {n_actions} actions"),
                    ));
                }
                pending = Some(a);
            }
            Some(action) => {
                let mut values = Vec::with_capacity(n_states);
                let mut offset = 0;
                for tok in line.split_ascii_whitespace() {
                    let at = line[offset..].find(tok).map_or(offset, |p| p + offset);
                    offset = at + tok.len();
                    let x: f64 = tok
                        .parse()
                        .ok()
                        .filter(|x: &f64| x.is_finite())
                        .ok_or_else(|| {
                            err(ln, at + 1, format!("`{tok}` is not a finite number"))
                        })?;
                    values.push(x);
                }
                if values.len() != n_states {
                    return Err(err(
                        ln,
                        col,
                        format!(
                            "expected {n_states} values (one per state), found {}",
                            values.len()
                        ),
                    ));
                }
                vectors.push(AlphaVector { action, values });
            }
        }
    }
    if pending.is_some() {
        let n = text.lines().count();
        return Err(err(
            n + 1,
            1,
            "the file ends after an action line; expected its values".into(),
        ));
    }
    AlphaVectorPolicy::new(n_states, n_actions, vectors).map_err(|e| err(1, 1, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let p = AlphaVectorPolicy::new(
            2,
            3,
            vec![
                AlphaVector {
                    action: 0,
                    values: vec![19.3711, 19.3711],
                },
                AlphaVector {
                    action: 1,
                    values: vec![-81.59, 28.4],
                },
            ],
        )
        .unwrap();
        let text = write_alpha(&p);
        assert!(text.starts_with("0\n19.3711 19.3711\n\n1\n"));
        assert_eq!(read_alpha(&text, "p.alpha", 2, 3).unwrap(), p);
        let e = read_alpha("0\n1.0 oops\n", "p.alpha", 2, 3)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "p.alpha:2:5: `oops` is not a finite number");
        assert!(read_alpha("7\n1 2\n", "p", 2, 3)
            .unwrap_err()
            .to_string()
            .contains("out of range"));
        assert!(read_alpha("0\n1 2 3\n", "p", 2, 3)
            .unwrap_err()
            .to_string()
            .contains("expected 2 values"));
        assert!(read_alpha("0\n", "p", 2, 3).is_err());
    }
}
