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

#[cfg(test)]
mod tests {
    use super::*;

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
}
