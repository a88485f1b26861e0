//! Definition 1 of the paper: the three pouring functions.

use serde::Serialize;

use crate::error::{PourError, Result};

/// One pouring category: `poured(x) = a · b^x` percent of the glass, for a tilt of `x` degrees,
/// valid while the giver glass's level lies in `[level_min, level_max)` percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PouringFunction {
    /// The paper's name: `f`, `g` or `h`.
    pub name: &'static str,
    /// The coefficient `a`.
    pub a: f64,
    /// The base `b`.
    pub b: f64,
    /// The lowest giver level (%) the function is valid for.
    pub level_min: f64,
    /// The highest giver level (%); inclusive for `f` (100 %), exclusive otherwise.
    pub level_max: f64,
}

/// Eq. (1): `f(x) = 1.667 · 1.0615^x`, for giver levels in [70, 100] %.
pub const F: PouringFunction = PouringFunction {
    name: "f",
    a: 1.667,
    b: 1.0615,
    level_min: 70.0,
    level_max: 100.0,
};

/// Eq. (2): `g(x) = 5.9259259e-4 · 1.14499^x`, for giver levels in [40, 70) %.
pub const G: PouringFunction = PouringFunction {
    name: "g",
    a: 5.9259259e-4,
    b: 1.14499,
    level_min: 40.0,
    level_max: 70.0,
};

/// Eq. (3): `h(x) = 7.8491e-19 · 1.709975^x`, for giver levels in [0, 40) %.
pub const H: PouringFunction = PouringFunction {
    name: "h",
    a: 7.8491e-19,
    b: 1.709975,
    level_min: 0.0,
    level_max: 40.0,
};

impl PouringFunction {
    /// Eqs. (1)–(3): the percentage poured at tilt `angle_deg`.
    pub fn poured(&self, angle_deg: f64) -> f64 {
        self.a * self.b.powf(angle_deg)
    }

    /// The tilt that pours `amount` percent: `log_b(amount / a)`; `None` for a non-positive amount.
    pub fn angle_for(&self, amount: f64) -> Option<f64> {
        (amount > 0.0).then(|| (amount / self.a).ln() / self.b.ln())
    }

    /// True when the giver level lies in this function's validity range (Definition 1).
    pub fn valid_for_level(&self, level: f64) -> bool {
        if self.level_max >= 100.0 {
            (self.level_min..=self.level_max).contains(&level)
        } else {
            (self.level_min..self.level_max).contains(&level)
        }
    }
}

/// The category of Definition 1 for a giver level in percent.
pub fn category_for_level(level: f64) -> Result<PouringFunction> {
    [F, G, H]
        .into_iter()
        .find(|p| p.valid_for_level(level))
        .ok_or_else(|| PourError::invalid("giver level", format!("{level} % is not in [0, 100]")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_and_inverse() {
        assert!((F.poured(0.0) - 1.667).abs() < 1e-12);
        assert!((F.poured(10.0) - 1.667 * 1.0615f64.powi(10)).abs() < 1e-12);
        for p in [F, G, H] {
            for x in [5.0, 40.0, 77.7] {
                let y = p.poured(x);
                assert!((p.angle_for(y).unwrap() - x).abs() < 1e-9);
            }
        }
        assert_eq!(F.angle_for(0.0), None);
    }

    #[test]
    fn categories_follow_definition_1() {
        assert_eq!(category_for_level(100.0).unwrap().name, "f");
        assert_eq!(category_for_level(70.0).unwrap().name, "f");
        assert_eq!(category_for_level(69.9).unwrap().name, "g");
        assert_eq!(category_for_level(40.0).unwrap().name, "g");
        assert_eq!(category_for_level(39.9).unwrap().name, "h");
        assert_eq!(category_for_level(0.0).unwrap().name, "h");
        assert!(category_for_level(100.1).is_err());
        assert!(category_for_level(-1.0).is_err());
    }
}
