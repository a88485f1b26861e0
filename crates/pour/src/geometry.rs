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

/// An upright open cylinder: inner radius and height in cm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Glass {
    /// Inner radius R (cm).
    pub radius: f64,
    /// Inner height H (cm).
    pub height: f64,
}

impl Glass {
    /// A glass of inner radius and height in cm; both must be positive and finite.
    pub fn new(radius: f64, height: f64) -> Result<Self> {
        for (what, v) in [("radius", radius), ("height", height)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(PourError::invalid(
                    format!("glass {what}"),
                    format!("{v} cm is not a positive length"),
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

/// A correction of the quasi-static pour for a dynamic one, fitted from the particle scene:
/// pouring starts `onset_shift_deg` later, and a pour that starts gives
/// `gain · quasi-static + offset_ml` (never more than the glass holds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Overshoot {
    /// Degrees added to the quasi-static pour-start angle (positive: starts later).
    pub onset_shift_deg: f64,
    /// The factor on the quasi-static amount.
    pub gain: f64,
    /// mL added to every pour that starts (liquid in flight, tilting speed).
    pub offset_ml: f64,
}

impl Overshoot {
    /// No correction: the quasi-static pour.
    pub const NONE: Overshoot = Overshoot {
        onset_shift_deg: 0.0,
        gain: 1.0,
        offset_ml: 0.0,
    };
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

impl PourModel {
    /// The quasi-static model of `glass`.
    pub fn quasi_static(glass: Glass) -> Self {
        PourModel {
            glass,
            overshoot: Overshoot::NONE,
        }
    }

    /// The steepest useful tilt: 90°, plus the onset shift of a correction (a glass whose pours
    /// start later empties later too).
    pub fn max_tilt(&self) -> f64 {
        90.0 + self.overshoot.onset_shift_deg.max(0.0)
    }

    /// What a glass holding `volume` mL pours when tilted from upright to `angle_deg`.
    pub fn poured(&self, volume: f64, angle_deg: f64) -> f64 {
        let o = &self.overshoot;
        let qs = self.glass.poured(volume, angle_deg - o.onset_shift_deg);
        if qs <= 0.0 {
            0.0
        } else {
            (o.gain * qs + o.offset_ml).clamp(0.0, volume)
        }
    }

    /// The tilt (degrees, in `[0, 90 + shift]`) that makes a glass holding `volume` mL pour
    /// `amount` mL under this model; the pour-start angle for `amount ≤ 0` and the full tilt for
    /// `amount ≥ volume`.
    pub fn angle_for(&self, volume: f64, amount: f64) -> f64 {
        let o = &self.overshoot;
        let qs = if amount <= 0.0 {
            0.0
        } else {
            ((amount - o.offset_ml) / o.gain).clamp(0.0, volume)
        };
        self.glass.angle_for_capacity(volume - qs) + o.onset_shift_deg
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
            overshoot: Overshoot {
                onset_shift_deg: 8.0,
                gain: 0.8,
                offset_ml: 2.0,
            },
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
}
