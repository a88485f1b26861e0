//! Pouring scenarios in TOML: glass sizes, prior, sensor, task and pour model. Every field is
//! optional (the defaults are [`Scenario::default`]'s), unknown fields are refused, and a value out
//! of range is reported with its file, line and column. `docs/scenario.toml` is the documented
//! example.
//!
//! ```
//! let text = "task = \"fixed-serving\"\nglasses = 4\nserving_ml = 45\n[sensor]\nkind = \"scale\"\nsigma_g = 1.5\n";
//! let sc = barkeep_pour::scenario::parse_scenario(text, "bar.toml").unwrap();
//! assert_eq!(sc.glasses, 4);
//! ```

use std::path::Path;

use serde::Deserialize;

use crate::error::{PourError, Result};
use crate::geometry::{Glass, Overshoot, PourModel};
use crate::latent::{Prior, Scenario, Sensor, TaskKind};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    task: Option<String>,
    glasses: Option<usize>,
    serving_ml: Option<f64>,
    max_pours: Option<usize>,
    pour_cost: Option<f64>,
    angle_noise_deg: Option<f64>,
    encoder_noise_deg: Option<f64>,
    source: Option<GlassFile>,
    receiver: Option<GlassFile>,
    prior: Option<PriorFile>,
    sensor: Option<SensorFile>,
    match_first: Option<MatchFirstFile>,
    overshoot: Option<OvershootFile>,
    calibration: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GlassFile {
    radius_cm: f64,
    height_cm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PriorFile {
    min_fraction: f64,
    max_fraction: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorFile {
    kind: String,
    sigma_mm: Option<f64>,
    sigma_g: Option<f64>,
    bias: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MatchFirstFile {
    share_min: f64,
    share_max: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OvershootFile {
    onset_shift_deg: f64,
    gain: f64,
    offset_ml: f64,
    #[serde(default)]
    shift_per_fill_deg: f64,
    #[serde(default)]
    map: crate::geometry::AngleMap,
}

/// The 1-based line and column of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Where `key = ...` is first written in `text` (for errors found after parsing).
fn locate(text: &str, key: &str) -> (usize, usize) {
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with(key) && t[key.len()..].trim_start().starts_with('=') {
            return (i + 1, line.len() - t.len() + 1);
        }
    }
    (1, 1)
}

/// Parses a scenario; `file` names the text in errors.
pub fn parse_scenario(text: &str, file: &str) -> Result<Scenario> {
    let parsed: ScenarioFile = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        PourError::Scenario {
            file: file.to_string(),
            line,
            column,
            message: e.message().to_string(),
        }
    })?;
    let err = |key: &str, message: String| {
        let (line, column) = locate(text, key);
        PourError::Scenario {
            file: file.to_string(),
            line,
            column,
            message,
        }
    };
    let mut sc = Scenario::default();
    if let Some(t) = &parsed.task {
        sc.task = TaskKind::from_name(t).map_err(|e| err("task", e.to_string()))?;
    }
    if let Some(k) = parsed.glasses {
        sc.glasses = k;
    }
    if let Some(v) = parsed.serving_ml {
        sc.serving_ml = v;
    }
    if let Some(v) = parsed.max_pours {
        sc.max_pours = v;
    }
    if let Some(v) = parsed.pour_cost {
        sc.pour_cost = v;
    }
    if let Some(v) = parsed.angle_noise_deg {
        sc.angle_noise_deg = v;
    }
    if let Some(v) = parsed.encoder_noise_deg {
        sc.encoder_noise_deg = v;
    }
    let glass = |g: &GlassFile, key: &str| {
        Glass::new(g.radius_cm, g.height_cm).map_err(|e| err(key, format!("[{key}]: {e}")))
    };
    if let Some(g) = &parsed.source {
        sc.source = glass(g, "radius_cm")?;
    }
    if let Some(g) = &parsed.receiver {
        sc.receiver = glass(g, "radius_cm")?;
    }
    if let Some(p) = parsed.prior {
        sc.prior = Prior {
            min_fraction: p.min_fraction,
            max_fraction: p.max_fraction,
        };
    }
    if let Some(s) = parsed.sensor {
        if let Some(b) = s.bias {
            sc.sensor_bias = b;
        }
        sc.sensor = match (s.kind.as_str(), s.sigma_mm, s.sigma_g) {
            ("level", Some(sigma_mm), None) => Sensor::Level { sigma_mm },
            ("scale", None, Some(sigma_g)) => Sensor::Scale { sigma_g },
            ("level", _, _) => {
                return Err(err(
                    "kind",
                    "a level sensor takes `sigma_mm` (and no `sigma_g`)".into(),
                ))
            }
            ("scale", _, _) => {
                return Err(err(
                    "kind",
                    "a scale takes `sigma_g` (and no `sigma_mm`)".into(),
                ))
            }
            (other, _, _) => {
                return Err(err(
                    "kind",
                    format!("sensor kind `{other}`: expected level or scale"),
                ))
            }
        };
    }
    if let Some(m) = parsed.match_first {
        sc.first_share = (m.share_min, m.share_max);
    }
    sc.model = PourModel {
        glass: sc.source,
        overshoot: parsed
            .overshoot
            .as_ref()
            .map_or(Overshoot::NONE, |o| Overshoot {
                onset_shift_deg: o.onset_shift_deg,
                gain: o.gain,
                offset_ml: o.offset_ml,
                shift_per_fill_deg: o.shift_per_fill_deg,
                map: o.map,
            }),
    };
    if let Some(file) = &parsed.calibration {
        if parsed.overshoot.is_some() {
            return Err(err(
                "calibration",
                "give either `calibration` or `[overshoot]`, not both".into(),
            ));
        }
        // relative to the scenario file's folder
        let path = Path::new(file);
        let cal = crate::calibration::Calibration::load(path)
            .map_err(|e| err("calibration", e.to_string()))?;
        if cal.source != sc.source {
            return Err(err(
                "calibration",
                format!("{file} was measured with a glass of R = {} cm, H = {} cm, not this scenario's R = {} cm, H = {} cm", cal.source.radius, cal.source.height, sc.source.radius, sc.source.height),
            ));
        }
        sc.model = cal.model();
    }
    if let Err(PourError::Invalid { what, message }) = sc.validate() {
        let key = match what.as_str() {
            "prior" => "min_fraction",
            "sensor" => "kind",
            "first_share" => "share_min",
            "model" => "gain",
            "sensor_bias" => "bias",
            other => other,
        };
        return Err(err(key, format!("{what}: {message}")));
    }
    Ok(sc)
}

/// Reads and parses a scenario file.
pub fn load_scenario(path: &Path) -> Result<Scenario> {
    // a scenario is a few lines: 16 MiB is generous
    let text = barkeep_pomdp::io::read_capped(path, 16 << 20)?;
    parse_scenario(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_example_loads() {
        let text = include_str!("../../../docs/scenario.toml");
        let sc = parse_scenario(text, "docs/scenario.toml").unwrap();
        assert_eq!(sc.task, TaskKind::EqualSplit);
        assert_eq!(sc.glasses, 4);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let cases = [
            ("glasses = 4\ncolour = 3\n", 2, "unknown field"),
            ("glasses = \"four\"\n", 1, "invalid type"),
            ("task = \"pour-it-all\"\n", 1, "pour-it-all"),
            ("glasses = 40\n", 1, "1 to 12"),
            ("[sensor]\nkind = \"level\"\nsigma_g = 2\n", 2, "sigma_mm"),
            (
                "[prior]\nmin_fraction = 0.9\nmax_fraction = 0.2\n",
                2,
                "0 < min",
            ),
            (
                "[source]\nradius_cm = -1\nheight_cm = 10\n",
                2,
                "expected a length",
            ),
            ("angle_noise_deg = 7\n", 1, "angle_noise_deg"),
            ("pour_noise = 0.02\n", 1, "unknown field"),
            (
                "[sensor]\nkind = \"level\"\nsigma_mm = 2\nbias = -1\n",
                4,
                "sensor_bias",
            ),
        ];
        for (text, line, needle) in cases {
            let e = parse_scenario(text, "s.toml").unwrap_err();
            let PourError::Scenario {
                line: l,
                ref message,
                ref file,
                ..
            } = e
            else {
                panic!("{e}")
            };
            assert_eq!((file.as_str(), l), ("s.toml", line), "{text}: {e}");
            assert!(message.contains(needle), "{text}: {message}");
        }
    }
}
