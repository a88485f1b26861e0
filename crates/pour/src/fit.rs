//! Fitting `y = a · b^x` by Levenberg–Marquardt (the `levenberg-marquardt` crate), with
//! asymptotic standard errors computed as gnuplot's `fit` computes them:
//! `cov = WSSR / (n − p) · (JᵀJ)⁻¹`, `se = sqrt(diag(cov))`.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned, Vector2, U2};
use serde::Serialize;

use crate::error::{PourError, Result};

/// A fitted exponential and what the fit reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExpFit {
    /// The coefficient.
    pub a: f64,
    /// The base.
    pub b: f64,
    /// Asymptotic standard error of `a`.
    pub a_se: f64,
    /// Asymptotic standard error of `b`.
    pub b_se: f64,
    /// Residual evaluations the minimiser made (its iteration count).
    pub evaluations: usize,
    /// The weighted sum of squared residuals at the end.
    pub wssr: f64,
    /// Why the minimiser stopped.
    pub termination: String,
    /// True when the minimiser reported success.
    pub converged: bool,
}

struct ExpProblem<'d> {
    x: &'d [f64],
    y: &'d [f64],
    p: Vector2<f64>,
}

impl LeastSquaresProblem<f64, Dyn, U2> for ExpProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U2>;
    type ParameterStorage = Owned<f64, U2>;

    fn set_params(&mut self, p: &Vector2<f64>) {
        self.p = *p;
    }
    fn params(&self) -> Vector2<f64> {
        self.p
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        let (a, b) = (self.p[0], self.p[1]);
        Some(DVector::from_iterator(
            self.x.len(),
            self.x.iter().zip(self.y).map(|(&x, &y)| a * b.powf(x) - y),
        ))
    }
    fn jacobian(&self) -> Option<nalgebra::Matrix<f64, Dyn, U2, Owned<f64, Dyn, U2>>> {
        let (a, b) = (self.p[0], self.p[1]);
        let mut j = nalgebra::Matrix::<f64, Dyn, U2, Owned<f64, Dyn, U2>>::zeros(self.x.len());
        for (i, &x) in self.x.iter().enumerate() {
            j[(i, 0)] = b.powf(x);
            j[(i, 1)] = a * x * b.powf(x - 1.0);
        }
        Some(j)
    }
}

/// Fits `y = a · b^x` from the start `(a0, b0)`. `patience` bounds the evaluations
/// (`patience · (p + 1)`, the crate's rule).
pub fn fit_exponential(x: &[f64], y: &[f64], a0: f64, b0: f64, patience: usize) -> Result<ExpFit> {
    if x.len() != y.len() || x.len() < 3 {
        return Err(PourError::invalid(
            "fit data",
            format!(
                "{} x and {} y values; at least 3 pairs needed",
                x.len(),
                y.len()
            ),
        ));
    }
    if x.iter().chain(y).any(|v| !v.is_finite()) {
        return Err(PourError::invalid("fit data", "values must be finite"));
    }
    let problem = ExpProblem {
        x,
        y,
        p: Vector2::new(a0, b0),
    };
    let (problem, report) = LevenbergMarquardt::new()
        .with_patience(patience)
        .minimize(problem);
    let (a, b) = (problem.p[0], problem.p[1]);
    let r = problem
        .residuals()
        .unwrap_or_else(|| DVector::zeros(x.len()));
    let wssr = r.norm_squared();
    let j = problem
        .jacobian()
        .map(|j| DMatrix::from_iterator(x.len(), 2, j.iter().copied()));
    let (a_se, b_se) = match j.and_then(|j| (j.transpose() * &j).try_inverse()) {
        Some(inv) => {
            let s2 = wssr / (x.len() - 2) as f64;
            (
                (s2 * inv[(0, 0)]).max(0.0).sqrt(),
                (s2 * inv[(1, 1)]).max(0.0).sqrt(),
            )
        }
        None => (f64::NAN, f64::NAN),
    };
    Ok(ExpFit {
        a,
        b,
        a_se,
        b_se,
        evaluations: report.number_of_evaluations,
        wssr,
        termination: format!("{:?}", report.termination),
        converged: report.termination.was_successful(),
    })
}

/// One measured pour for calibration: a glass holding `volume_ml` tilted to `angle_deg` poured
/// `poured_ml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct PourSample {
    /// What the glass held (mL).
    pub volume_ml: f64,
    /// The tilt (degrees).
    pub angle_deg: f64,
    /// What left the glass (mL).
    pub poured_ml: f64,
}

/// How well a model explains pour samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Goodness {
    /// Root-mean-square residual (mL).
    pub rmse_ml: f64,
    /// The coefficient of determination `1 − SS_res / SS_tot`.
    pub r2: f64,
    /// Samples.
    pub n: usize,
}

/// The residual statistics of `predict` on `samples`.
pub fn goodness(samples: &[PourSample], predict: impl Fn(&PourSample) -> f64) -> Goodness {
    let n = samples.len().max(1) as f64;
    let mean = samples.iter().map(|s| s.poured_ml).sum::<f64>() / n;
    let ss_res: f64 = samples
        .iter()
        .map(|s| (predict(s) - s.poured_ml).powi(2))
        .sum();
    let ss_tot: f64 = samples.iter().map(|s| (s.poured_ml - mean).powi(2)).sum();
    Goodness {
        rmse_ml: (ss_res / n).sqrt(),
        r2: if ss_tot > 0.0 {
            1.0 - ss_res / ss_tot
        } else {
            f64::NAN
        },
        n: samples.len(),
    }
}

/// The correction family a fit works in.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Family {
    /// Parameters: onset shift, gain, offset ([`AngleMap::Shift`](crate::geometry::AngleMap)).
    Shift,
    /// Parameters: onset delay at half full, delay per fill, gain; no offset
    /// ([`AngleMap::Stretch`](crate::geometry::AngleMap)).
    Stretch,
}

struct OvershootProblem<'d> {
    glass: crate::geometry::Glass,
    samples: &'d [PourSample],
    p: nalgebra::Vector3<f64>,
    family: Family,
    /// Shift family: hold the offset at zero (fit the onset shift and the gain only).
    fixed_offset: bool,
}

impl<'d> OvershootProblem<'d> {
    fn new(
        glass: crate::geometry::Glass,
        samples: &'d [PourSample],
        family: Family,
        p: nalgebra::Vector3<f64>,
    ) -> Self {
        OvershootProblem {
            glass,
            samples,
            p,
            family,
            fixed_offset: false,
        }
    }

    /// The correction at parameters `p`, with how well it explains the samples.
    fn finish(&self, p: nalgebra::Vector3<f64>) -> (crate::geometry::Overshoot, Goodness) {
        let model = self.model(&p);
        let fit = goodness(self.samples, |s| model.poured(s.volume_ml, s.angle_deg));
        (model.overshoot, fit)
    }

    fn model(&self, p: &nalgebra::Vector3<f64>) -> crate::geometry::PourModel {
        let overshoot = match self.family {
            Family::Shift => crate::geometry::Overshoot::shift(p[0], p[1], p[2]),
            Family::Stretch => crate::geometry::Overshoot::stretch(p[0], p[1], p[2]),
        };
        crate::geometry::PourModel {
            glass: self.glass,
            overshoot,
        }
    }
    fn residuals_at(&self, p: &nalgebra::Vector3<f64>) -> DVector<f64> {
        let m = self.model(p);
        DVector::from_iterator(
            self.samples.len(),
            self.samples
                .iter()
                .map(|s| m.poured(s.volume_ml, s.angle_deg) - s.poured_ml),
        )
    }
}

impl LeastSquaresProblem<f64, Dyn, nalgebra::U3> for OvershootProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, nalgebra::U3>;
    type ParameterStorage = Owned<f64, nalgebra::U3>;

    fn set_params(&mut self, p: &nalgebra::Vector3<f64>) {
        self.p = *p;
    }
    fn params(&self) -> nalgebra::Vector3<f64> {
        self.p
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.residuals_at(&self.p))
    }
    /// Central differences: the model has a kink at the pour onset, so no closed form holds.
    fn jacobian(
        &self,
    ) -> Option<nalgebra::Matrix<f64, Dyn, nalgebra::U3, Owned<f64, Dyn, nalgebra::U3>>> {
        let mut j =
            nalgebra::Matrix::<f64, Dyn, nalgebra::U3, Owned<f64, Dyn, nalgebra::U3>>::zeros(
                self.samples.len(),
            );
        let (free, steps) = match self.family {
            Family::Shift if self.fixed_offset => (2, [1e-3, 1e-5, 1e-4]),
            Family::Shift => (3, [1e-3, 1e-5, 1e-4]),
            Family::Stretch => (3, [1e-3, 1e-3, 1e-5]),
        };
        for (k, &h) in steps.iter().enumerate().take(free) {
            let (mut lo, mut hi) = (self.p, self.p);
            lo[k] -= h;
            hi[k] += h;
            let d = (self.residuals_at(&hi) - self.residuals_at(&lo)) / (2.0 * h);
            j.set_column(k, &d);
        }
        Some(j)
    }
}

/// Fits the [`Overshoot`](crate::geometry::Overshoot) correction of `glass`'s geometry to pour
/// samples by Levenberg–Marquardt, from the best onset shift of a coarse scan; returns it with its
/// goodness of fit. The offset stands for liquid in flight and cannot be negative: when the free
/// fit wants one, the shift and gain are refitted with the offset at zero.
pub fn fit_overshoot(
    glass: crate::geometry::Glass,
    samples: &[PourSample],
) -> Result<(crate::geometry::Overshoot, Goodness)> {
    check_samples(samples)?;
    // start from the onset shift that best explains the first pours, by a coarse scan
    let shifts = (0..=60).map(|k| nalgebra::Vector3::new(-10.0 + k as f64 * 0.5, 1.0, 0.0));
    let (_, start) = best_start(glass, samples, Family::Shift, shifts);
    let fit_with = |fixed_offset| {
        let problem = OvershootProblem {
            fixed_offset,
            ..OvershootProblem::new(glass, samples, Family::Shift, start)
        };
        LevenbergMarquardt::new()
            .with_patience(200)
            .minimize(problem)
            .0
    };
    let mut problem = fit_with(false);
    if problem.p[2] < 0.0 {
        problem = fit_with(true);
    }
    Ok(problem.finish(problem.p))
}

/// Fits the stretched correction ([`AngleMap::Stretch`](crate::geometry::AngleMap)): pours
/// start later than the geometry says, by a delay that is linear in the fill, and still end at
/// 90°, with a gain on the amount. Levenberg–Marquardt from the best delays of a coarse grid;
/// returns the correction with its goodness of fit.
pub fn fit_stretch(
    glass: crate::geometry::Glass,
    samples: &[PourSample],
) -> Result<(crate::geometry::Overshoot, Goodness)> {
    check_samples(samples)?;
    let grid = (0..=22).flat_map(|i| {
        (0..=20).map(move |j| {
            nalgebra::Vector3::new(-4.0 + 2.0 * i as f64, -40.0 + 5.0 * j as f64, 1.0)
        })
    });
    let (r0, start) = best_start(glass, samples, Family::Stretch, grid);
    let (problem, _) =
        LevenbergMarquardt::new()
            .with_patience(200)
            .minimize(OvershootProblem::new(
                glass,
                samples,
                Family::Stretch,
                start,
            ));
    // the descent may only have found a worse point than the grid's (the model has kinks)
    let p = if problem.residuals_at(&problem.p).norm_squared() <= r0 {
        problem.p
    } else {
        start
    };
    Ok(problem.finish(p))
}

/// The candidate parameters with the smallest squared residual (the first of equals), and it.
fn best_start(
    glass: crate::geometry::Glass,
    samples: &[PourSample],
    family: Family,
    candidates: impl IntoIterator<Item = nalgebra::Vector3<f64>>,
) -> (f64, nalgebra::Vector3<f64>) {
    let problem = OvershootProblem::new(glass, samples, family, nalgebra::Vector3::zeros());
    let mut best = (f64::INFINITY, nalgebra::Vector3::zeros());
    for p in candidates {
        let r = problem.residuals_at(&p).norm_squared();
        if r < best.0 {
            best = (r, p);
        }
    }
    best
}

fn check_samples(samples: &[PourSample]) -> Result<()> {
    if samples.len() < 4 {
        return Err(PourError::invalid(
            "calibration data",
            format!(
                "{} samples; at least 4 are needed for 3 parameters",
                samples.len()
            ),
        ));
    }
    if samples
        .iter()
        .any(|s| !(s.volume_ml.is_finite() && s.angle_deg.is_finite() && s.poured_ml.is_finite()))
    {
        return Err(PourError::invalid(
            "calibration data",
            "values must be finite",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What `model` pours at every fill, at the angles `from..=90` in steps of 5°.
    fn synthetic_samples(
        model: &crate::geometry::PourModel,
        fills: &[f64],
        from: usize,
    ) -> Vec<PourSample> {
        let mut samples = Vec::new();
        for &f in fills {
            for a in (from..=90).step_by(5) {
                let v = f * model.glass.volume();
                samples.push(PourSample {
                    volume_ml: v,
                    angle_deg: a as f64,
                    poured_ml: model.poured(v, a as f64),
                });
            }
        }
        samples
    }

    #[test]
    fn the_overshoot_fit_recovers_a_known_synthetic_law() {
        let glass = crate::geometry::Glass::new(3.5, 10.0).unwrap();
        let truth = crate::geometry::PourModel {
            glass,
            overshoot: crate::geometry::Overshoot::shift(7.0, 0.85, 3.0),
        };
        let samples = synthetic_samples(&truth, &[0.4, 0.6, 0.8, 1.0], 30);
        let (o, g) = fit_overshoot(glass, &samples).unwrap();
        assert!(
            (o.onset_shift_deg - 7.0).abs() < 0.05
                && (o.gain - 0.85).abs() < 0.005
                && (o.offset_ml - 3.0).abs() < 0.2,
            "{o:?}"
        );
        assert!(g.r2 > 0.9999 && g.rmse_ml < 0.5, "{g:?}");
        assert!(fit_overshoot(glass, &samples[..2]).is_err());
    }

    #[test]
    fn recovers_a_known_law_and_its_errors() {
        let x: Vec<f64> = (0..40).map(|i| i as f64).collect();
        // a deterministic ±0.5 % wobble so that the standard errors are not zero
        let y: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                2.0 * 1.05f64.powf(x) * (1.0 + 0.005 * if i % 2 == 0 { 1.0 } else { -1.0 })
            })
            .collect();
        let f = fit_exponential(&x, &y, 1.0, 1.0, 1000).unwrap();
        assert!(f.converged, "{f:?}");
        assert!(
            (f.a - 2.0).abs() < 0.02 && (f.b - 1.05).abs() < 1e-3,
            "{f:?}"
        );
        assert!(
            f.a_se > 0.0 && f.b_se > 0.0 && f.a_se < 0.1 && f.b_se < 1e-3,
            "{f:?}"
        );
        assert!(fit_exponential(&x[..2], &y[..2], 1.0, 1.0, 10).is_err());
    }

    #[test]
    fn the_stretch_fit_recovers_a_known_synthetic_law() {
        let glass = crate::geometry::Glass::new(3.5, 10.0).unwrap();
        let truth = crate::geometry::PourModel {
            glass,
            overshoot: crate::geometry::Overshoot::stretch(12.0, 25.0, 0.93),
        };
        let samples = synthetic_samples(&truth, &[0.3, 0.5, 0.7, 0.9, 1.0], 20);
        let (o, g) = fit_stretch(glass, &samples).unwrap();
        assert!(
            (o.onset_shift_deg - 12.0).abs() < 0.2
                && (o.shift_per_fill_deg - 25.0).abs() < 0.5
                && (o.gain - 0.93).abs() < 0.005,
            "{o:?}"
        );
        assert!(g.rmse_ml < 0.5, "{g:?}");
        assert!(fit_stretch(glass, &samples[..3]).is_err());
    }
}
