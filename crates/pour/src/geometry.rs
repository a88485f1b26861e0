//! The geometry of a tilted glass: how much an upright open cylinder holds when tilted about its
//! lip, in both regimes (the free surface does or does not cross the bottom disc), the angle at
//! which pouring starts, and the quasi-static pour. Closed forms from
//! `shared/reference/tilted-glass.md`; lengths in cm, volumes in mL (cm³), angles in degrees.
//!
//! ```
//! use barkeep_pour::geometry::Glass;
//! let glass = Glass::new(4.0, 10.0).unwrap();
//! assert!((glass.capacity(45.0) - 301.5929).abs() < 1e-4);
//! assert!((glass.pour_start_angle(0.6 * glass.volume()) - 45.0).abs() < 1e-9);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{PourError, Result};

/// The shortest radius or height of a [`Glass`] (cm).
pub const MIN_CM: f64 = 0.5;
/// The longest radius or height of a [`Glass`] (cm).
pub const MAX_CM: f64 = 100.0;

/// An upright open cylinder: inner radius and height in cm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Glass {
    /// Inner radius R (cm).
    pub radius: f64,
    /// Inner height H (cm).
    pub height: f64,
}

impl Glass {
    /// A glass of radius and height in [0.5, 100] cm (a shot glass to a bucket: the angles and
    /// volumes stay well conditioned).
    pub fn new(radius: f64, height: f64) -> Result<Self> {
        for (what, v) in [("radius", radius), ("height", height)] {
            if !(MIN_CM..=MAX_CM).contains(&v) {
                return Err(PourError::invalid(
                    format!("glass {what}"),
                    format!("{v:?} cm: expected a length in [{MIN_CM}, {MAX_CM}] cm"),
                ));
            }
        }
        Ok(Glass { radius, height })
    }

    /// The full volume πR²H (mL).
    pub fn volume(&self) -> f64 {
        std::f64::consts::PI * self.radius * self.radius * self.height
    }

    /// The base area πR² (cm²).
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.radius * self.radius
    }

    /// The upright level (cm) of `volume` mL.
    pub fn level_of(&self, volume: f64) -> f64 {
        volume / self.area()
    }

    /// `V_cap(θ)`: the most the glass holds tilted by `angle_deg` about its lip (mL). Regime A
    /// (`tan θ ≤ H/2R`): `πR²(H − R tan θ)`; regime B: `R³ tan θ [sin β − sin³β/3 − β cos β]`
    /// with `cos β = 1 − (H/R) cot θ`; zero from 90° on; the full volume at or below 0°.
    pub fn capacity(&self, angle_deg: f64) -> f64 {
        let (r, h) = (self.radius, self.height);
        if angle_deg <= 0.0 {
            return self.volume();
        }
        if angle_deg >= 90.0 {
            return 0.0;
        }
        let t = angle_deg.to_radians().tan();
        if t <= h / (2.0 * r) {
            std::f64::consts::PI * r * r * (h - r * t)
        } else {
            let cos_b = (1.0 - h / (r * t)).clamp(-1.0, 1.0);
            let b = cos_b.acos();
            let sin_b = b.sin();
            r * r * r * t * (sin_b - sin_b.powi(3) / 3.0 - b * cos_b)
        }
    }

    /// `dV_cap/dθ` in mL per degree (negative between 0° and 90°):
    /// `−sec²θ [R·S(x_b) − (2/3)(R² − x_b²)^{3/2}]` with `x_b = max(−R, R − H cot θ)`.
    pub fn capacity_slope(&self, angle_deg: f64) -> f64 {
        if angle_deg <= 0.0 || angle_deg >= 90.0 {
            return 0.0;
        }
        let (r, h) = (self.radius, self.height);
        let th = angle_deg.to_radians();
        let xb = (r - h / th.tan()).max(-r);
        let root = (r * r - xb * xb).max(0.0).sqrt();
        let s = r * r * (xb / r).clamp(-1.0, 1.0).acos() - xb * root;
        let sec2 = 1.0 / (th.cos() * th.cos());
        -sec2 * (r * s - 2.0 / 3.0 * root.powi(3)) * std::f64::consts::PI / 180.0
    }

    /// The angle (degrees) at which a glass holding `volume` mL starts to pour:
    /// `V_cap(θ_s) = volume`. Closed form `tan θ_s = (H − h0)/R` when the glass is at least half
    /// full; otherwise the root in regime B by [`Glass::angle_for_capacity`]. 0° for a full
    /// glass, 90° for an empty one.
    pub fn pour_start_angle(&self, volume: f64) -> f64 {
        let h0 = self.level_of(volume);
        if h0 >= self.height {
            return 0.0;
        }
        if h0 <= 0.0 {
            return 90.0;
        }
        if h0 >= self.height / 2.0 {
            return ((self.height - h0) / self.radius).atan().to_degrees();
        }
        self.angle_for_capacity(volume)
    }

    /// The angle (degrees) at which the glass holds exactly `capacity` mL, the inverse of
    /// [`Glass::capacity`] on (0°, 90°): safeguarded Newton steps on the closed-form slope inside
    /// a shrinking bracket, to 1e-12°.
    pub fn angle_for_capacity(&self, capacity: f64) -> f64 {
        if capacity >= self.volume() {
            return 0.0;
        }
        if capacity <= 0.0 {
            return 90.0;
        }
        let (mut lo, mut hi) = (0.0_f64, 90.0_f64);
        // a start from the regime-A closed form (exact there)
        let level = self.level_of(capacity);
        let mut x = ((self.height - level) / self.radius)
            .atan()
            .to_degrees()
            .clamp(0.0, 90.0);
        for _ in 0..100 {
            let f = self.capacity(x) - capacity;
            if f.abs() < 1e-12 * self.volume() {
                return x;
            }
            if f > 0.0 {
                lo = x; // holds too much: tilt further
            } else {
                hi = x;
            }
            let slope = self.capacity_slope(x);
            let newton = x - f / slope;
            x = if slope < 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-12 {
                break;
            }
        }
        x
    }

    /// The quasi-static pour: a glass holding `volume` mL, tilted from upright to `angle_deg`,
    /// pours `max(0, volume − V_cap(θ))` mL.
    pub fn poured(&self, volume: f64, angle_deg: f64) -> f64 {
        (volume - self.capacity(angle_deg)).max(0.0)
    }

    /// The free-surface area at lip level, `A_s(θ) = S(x_b)/cos θ` (cm²).
    pub fn surface_area(&self, angle_deg: f64) -> f64 {
        let th = angle_deg.clamp(0.0, 89.999_999).to_radians();
        let (r, h) = (self.radius, self.height);
        let xb = if th == 0.0 {
            -r
        } else {
            (r - h / th.tan()).max(-r)
        };
        let root = (r * r - xb * xb).max(0.0).sqrt();
        (r * r * (xb / r).clamp(-1.0, 1.0).acos() - xb * root) / th.cos()
    }
}

/// How a correction moves the tilt angle before the glass geometry is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngleMap {
    /// The geometry read at `θ − delay`: pours start later and end later, by the same angle.
    #[default]
    Shift,
    /// Pours start `delay` later and still end at 90°: the angles from the delayed onset to 90°
    /// are stretched over the geometry's from its onset to 90° (a granular pour starts late,
    /// then catches up).
    Stretch,
}

/// A correction of the quasi-static pour for a dynamic one, fitted from the particle scene:
/// pouring starts `delay` degrees later than the liquid geometry says, where
/// `delay = onset_shift_deg + shift_per_fill_deg · (fill − 0.5)` and `fill` is the fraction of
/// the glass that is full; the angle is moved as [`AngleMap`] says, and a pour that starts gives
/// `gain · geometry + offset_ml` (never more than the glass holds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Overshoot {
    /// The onset delay at a half-full glass, in degrees (positive: starts later).
    pub onset_shift_deg: f64,
    /// The factor on the geometry's amount.
    pub gain: f64,
    /// mL added to every pour that starts (liquid in flight, tilting speed).
    pub offset_ml: f64,
    /// How much more the onset is delayed per unit of fill (degrees; 0 for the same delay at
    /// every fill; absent from files written before it existed).
    #[serde(default)]
    pub shift_per_fill_deg: f64,
    /// How the angle is moved (absent from files written before it existed: a shift).
    #[serde(default)]
    pub map: AngleMap,
}

impl Overshoot {
    /// Checks the correction for a glass of `volume` mL: a gain in (0, 10], |offset| at most the
    /// volume, |onset shift| < 90°, |shift per fill| < 180°. The message names each value.
    pub fn check(&self, volume: f64) -> std::result::Result<(), String> {
        if self.gain > 0.0
            && self.gain <= 10.0
            && self.offset_ml.abs() <= volume
            && self.onset_shift_deg.abs() < 90.0
            && self.shift_per_fill_deg.abs() < 180.0
        {
            Ok(())
        } else {
            Err(format!(
                "overshoot gain {:?}, offset {:?} mL, onset shift {:?}°, shift per fill {:?}°: expected a gain in (0, 10], |offset| at most the glass's volume ({volume:.0} mL), |shift| < 90°, |shift per fill| < 180°",
                self.gain, self.offset_ml, self.onset_shift_deg, self.shift_per_fill_deg
            ))
        }
    }

    /// No correction: the quasi-static pour.
    pub const NONE: Overshoot = Overshoot {
        onset_shift_deg: 0.0,
        gain: 1.0,
        offset_ml: 0.0,
        shift_per_fill_deg: 0.0,
        map: AngleMap::Shift,
    };

    /// The same onset delay at every fill, shifting the angle (the first family fitted).
    pub fn shift(onset_shift_deg: f64, gain: f64, offset_ml: f64) -> Self {
        Overshoot {
            onset_shift_deg,
            gain,
            offset_ml,
            ..Overshoot::NONE
        }
    }

    /// An onset delay linear in the fill (`onset_shift_deg` at half full, `shift_per_fill_deg`
    /// more per unit of fill), the angles from it to 90° stretched over the liquid's, and a gain
    /// on the amount (the second family fitted; no offset).
    pub fn stretch(onset_shift_deg: f64, shift_per_fill_deg: f64, gain: f64) -> Self {
        Overshoot {
            onset_shift_deg,
            shift_per_fill_deg,
            gain,
            offset_ml: 0.0,
            map: AngleMap::Stretch,
        }
    }
}

/// The pouring model the planners use: the glass geometry, with a calibrated [`Overshoot`]
/// correction on top when one is loaded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PourModel {
    /// The held glass.
    pub glass: Glass,
    /// The dynamic correction ([`Overshoot::NONE`] for the quasi-static pour).
    pub overshoot: Overshoot,
}

/// The latest onset a stretched correction may put a pour at (degrees).
const LATEST_STRETCHED_ONSET: f64 = 89.0;

impl PourModel {
    /// The quasi-static model of `glass`.
    pub fn quasi_static(glass: Glass) -> Self {
        PourModel {
            glass,
            overshoot: Overshoot::NONE,
        }
    }

    /// The onset delay for a glass holding `volume` mL.
    fn delay(&self, volume: f64) -> f64 {
        let o = &self.overshoot;
        let fill = volume / self.glass.volume();
        o.onset_shift_deg + o.shift_per_fill_deg * (fill - 0.5)
    }

    /// For a stretched correction: the geometric and the delayed onsets.
    fn onsets(&self, volume: f64) -> (f64, f64) {
        let geometric = self.glass.pour_start_angle(volume);
        let delayed = (geometric + self.delay(volume)).clamp(
            geometric.min(LATEST_STRETCHED_ONSET),
            LATEST_STRETCHED_ONSET,
        );
        (geometric, delayed)
    }

    /// The steepest useful tilt: 90°, plus the largest onset shift of a shifting correction (a
    /// glass whose pours start later empties later too).
    pub fn max_tilt(&self) -> f64 {
        let o = &self.overshoot;
        match o.map {
            AngleMap::Shift => {
                90.0 + (o.onset_shift_deg + 0.5 * o.shift_per_fill_deg.abs()).max(0.0)
            }
            AngleMap::Stretch => 90.0,
        }
    }

    /// The angle at which the geometry is read for a tilt of `angle_deg` (None: before the
    /// onset of a stretched correction).
    fn geometric_angle(&self, volume: f64, angle_deg: f64) -> Option<f64> {
        match self.overshoot.map {
            AngleMap::Shift => Some(angle_deg - self.delay(volume)),
            AngleMap::Stretch => {
                let (geometric, delayed) = self.onsets(volume);
                if angle_deg <= delayed {
                    return None;
                }
                Some(90.0 - (90.0 - angle_deg) * (90.0 - geometric) / (90.0 - delayed))
            }
        }
    }

    /// What a glass holding `volume` mL pours when tilted from upright to `angle_deg`.
    pub fn poured(&self, volume: f64, angle_deg: f64) -> f64 {
        let o = &self.overshoot;
        let Some(phi) = self.geometric_angle(volume, angle_deg) else {
            return 0.0;
        };
        let qs = self.glass.poured(volume, phi);
        if qs <= 0.0 {
            0.0
        } else {
            (o.gain * qs + o.offset_ml).min(volume).max(0.0)
        }
    }

    /// The tilt (degrees, in `[0, max_tilt]`) that makes a glass holding `volume` mL pour
    /// `amount` mL under this model; the pour-start angle for `amount ≤ 0` and the full tilt for
    /// `amount ≥ volume`.
    pub fn angle_for(&self, volume: f64, amount: f64) -> f64 {
        let o = &self.overshoot;
        let qs = if amount <= 0.0 {
            0.0
        } else {
            ((amount - o.offset_ml) / o.gain).min(volume).max(0.0)
        };
        let phi = self.glass.angle_for_capacity(volume - qs);
        match o.map {
            AngleMap::Shift => phi + self.delay(volume),
            AngleMap::Stretch => {
                let (geometric, delayed) = self.onsets(volume);
                if geometric >= 90.0 {
                    return 90.0;
                }
                90.0 - (90.0 - phi) * (90.0 - delayed) / (90.0 - geometric)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The volume below the lip plane `z = H − (R − x) tan θ`, clipped to the glass, by composite
    /// Simpson integration of chord length × height over x.
    fn capacity_by_quadrature(g: &Glass, angle: f64, n: usize) -> f64 {
        let (r, h) = (g.radius, g.height);
        let t = angle.to_radians().tan();
        let f = |x: f64| {
            let chord = 2.0 * (r * r - x * x).max(0.0).sqrt();
            chord * (h - (r - x) * t).clamp(0.0, h)
        };
        let dx = 2.0 * r / n as f64;
        let mut sum = f(-r) + f(r);
        for i in 1..n {
            let x = -r + i as f64 * dx;
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(x);
        }
        sum * dx / 3.0
    }

    #[test]
    fn check_values_of_the_reference() {
        let g = Glass::new(4.0, 10.0).unwrap();
        for (angle, v) in [
            (0.0, 502.6548),
            (30.0, 386.5717),
            (45.0, 301.5929),
            (60.0, 172.5305),
            (70.0, 93.7722),
            (85.0, 12.0506),
        ] {
            assert!(
                (g.capacity(angle) - v).abs() < 5e-4,
                "{angle}°: {}",
                g.capacity(angle)
            );
        }
        let g2 = Glass::new(5.0, 5.0).unwrap();
        for (angle, v) in [(20.0, 249.7683), (45.0, 83.3333), (60.0, 38.6883)] {
            assert!((g2.capacity(angle) - v).abs() < 5e-4, "{angle}°");
        }
        for (frac, angle) in [
            (0.9, 14.04),
            (0.75, 32.01),
            (0.6, 45.00),
            (0.5, 51.34),
            (0.4, 56.80),
            (0.25, 65.68),
            (0.1, 76.86),
            (0.05, 81.78),
        ] {
            let s = g.pour_start_angle(frac * g.volume());
            assert!((s - angle).abs() < 0.005, "{frac}: {s}");
        }
    }

    #[test]
    fn closed_form_matches_numerical_integration_in_both_regimes() {
        for g in [
            Glass::new(4.0, 10.0).unwrap(),
            Glass::new(3.5, 10.0).unwrap(),
            Glass::new(5.0, 5.0).unwrap(),
        ] {
            for k in 1..90 {
                let angle = k as f64;
                let exact = g.capacity(angle);
                let numeric = capacity_by_quadrature(&g, angle, 200_000);
                assert!(
                    (exact - numeric).abs() < 1e-6 * g.volume(),
                    "{g:?} {angle}°: {exact} vs {numeric}"
                );
            }
        }
    }

    #[test]
    fn regimes_meet_and_slope_matches_finite_differences() {
        let g = Glass::new(3.5, 10.0).unwrap();
        let boundary = (g.height / (2.0 * g.radius)).atan().to_degrees();
        let (a, b) = (g.capacity(boundary - 1e-9), g.capacity(boundary + 1e-9));
        assert!((a - b).abs() < 1e-6 && (a - g.volume() / 2.0).abs() < 1e-5);
        for k in 1..179 {
            let x = k as f64 * 0.5;
            let fd = (g.capacity(x + 1e-6) - g.capacity(x - 1e-6)) / 2e-6;
            assert!(
                (g.capacity_slope(x) - fd).abs() < 1e-4 * fd.abs().max(1.0),
                "{x}°"
            );
        }
    }

    #[test]
    fn inverse_and_quasi_static_pour() {
        let g = Glass::new(3.5, 10.0).unwrap();
        for k in 1..200 {
            let v = g.volume() * k as f64 / 200.0;
            let angle = g.angle_for_capacity(v);
            assert!((g.capacity(angle) - v).abs() < 1e-9 * g.volume(), "{v}");
        }
        let v0 = 0.6 * g.volume();
        let start = g.pour_start_angle(v0);
        assert_eq!(g.poured(v0, start - 0.5), 0.0);
        assert!(g.poured(v0, start + 0.5) > 0.0);
        assert!((g.poured(v0, 90.0) - v0).abs() < 1e-12);
        assert!(Glass::new(0.0, 1.0).is_err() && Glass::new(1.0, f64::NAN).is_err());
        // the lip-level surface of an upright glass is its base
        assert!((g.surface_area(0.0) - g.area()).abs() < 1e-9);
    }

    #[test]
    fn the_corrected_model_inverts() {
        let glass = Glass::new(3.5, 10.0).unwrap();
        let model = PourModel {
            glass,
            overshoot: Overshoot::shift(8.0, 0.8, 2.0),
        };
        let v = 250.0;
        // pouring starts 8° later than the liquid's onset
        let onset = glass.pour_start_angle(v);
        assert_eq!(model.poured(v, onset + 7.9), 0.0);
        assert!(model.poured(v, onset + 8.1) > 2.0);
        for amount in [5.0, 20.0, 60.0, 120.0] {
            let angle = model.angle_for(v, amount);
            assert!((model.poured(v, angle) - amount).abs() < 1e-6, "{amount}");
        }
        assert_eq!(
            PourModel::quasi_static(glass).poured(v, 50.0),
            glass.poured(v, 50.0)
        );
    }

    #[test]
    fn a_stretched_correction_starts_late_ends_at_ninety_and_inverts() {
        let glass = Glass::new(3.5, 10.0).unwrap();
        let m = PourModel {
            glass,
            overshoot: Overshoot::stretch(15.0, 30.0, 0.9),
        };
        assert_eq!(m.max_tilt(), 90.0);
        for fill in [0.2, 0.5, 0.8, 1.0] {
            let v = fill * glass.volume();
            let onset = glass.pour_start_angle(v) + 15.0 + 30.0 * (fill - 0.5);
            let onset = onset.clamp(glass.pour_start_angle(v), 89.0);
            assert_eq!(m.poured(v, onset - 0.01), 0.0, "fill {fill}");
            assert!(m.poured(v, onset + 1.0) > 0.0, "fill {fill}");
            assert!((m.poured(v, 90.0) - 0.9 * v).abs() < 1e-9, "fill {fill}");
            let mut last = 0.0;
            for a in 0..=90 {
                let p = m.poured(v, a as f64);
                assert!(p >= last - 1e-12, "fill {fill}: not monotone at {a}°");
                last = p;
            }
            for share in [0.1, 0.3, 0.6, 0.85] {
                let want = share * v;
                let a = m.angle_for(v, want);
                assert!(
                    (m.poured(v, a) - want).abs() < 1e-6 * v,
                    "fill {fill}, share {share}"
                );
            }
            assert!((m.angle_for(v, 0.0) - onset).abs() < 1e-9);
        }
    }

    #[test]
    fn a_volume_a_rounding_below_zero_pours_nothing_and_does_not_panic() {
        let g = Glass::new(3.5, 10.0).unwrap();
        for model in [
            PourModel::quasi_static(g),
            PourModel {
                glass: g,
                overshoot: Overshoot::shift(3.0, 1.1, 2.0),
            },
            PourModel {
                glass: g,
                overshoot: Overshoot::stretch(17.0, 35.0, 0.9),
            },
        ] {
            for v in [-7.1e-15, -1e-9, 0.0] {
                for angle in [0.0, 45.0, 89.0, 95.0] {
                    assert_eq!(model.poured(v, angle), 0.0);
                    assert!(model.angle_for(v, 1.0).is_finite());
                }
            }
        }
    }

    #[test]
    fn files_without_the_new_fields_read_as_a_shift() {
        let o: Overshoot =
            serde_json::from_str(r#"{"onset_shift_deg": 16.7, "gain": 1.1, "offset_ml": 0.0}"#)
                .unwrap();
        assert_eq!(o, Overshoot::shift(16.7, 1.1, 0.0));
    }
}
