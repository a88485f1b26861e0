//! The seed paper's method, made fair: Definition 1's three a·b^x pouring functions (one per
//! band of the giver's level), **fitted to this scenario's own pouring model** (the geometry, or
//! the particle scene's calibration under `--sim`) by the same Levenberg–Marquardt fit the
//! reproduction uses, once per scenario. The agent believes the prior-mean V0 (the paper assumes
//! the fill known), tracks the level by subtracting the pours the sensor reports, and inverts the
//! function of the level's band for the amount it wants. Targets come from the same beliefs: V0/K
//! from the assumed V0, or the sensed first pour.

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;
use serde::Serialize;

use crate::error::{PourError, Result};
use crate::fit::fit_exponential;
use crate::latent::{LatentPour, PourAction, PourObs, TaskKind};
use crate::paper::pouring::{PouringFunction, F, G, H};

/// Fits `y = a·b^x` (y > 0) the way the paper's functions are fitted here: the log-linear
/// least-squares line as the start, refined by Levenberg–Marquardt (the start is kept if the
/// refinement does not converge or leaves `b ≤ 1`). Returns `(a, b, rms)`, the root-mean-square
/// residual in `y`'s units.
pub fn fit_family(xs: &[f64], ys: &[f64]) -> (f64, f64, f64) {
    let n = xs.len() as f64;
    let (mx, my) = (
        xs.iter().sum::<f64>() / n,
        ys.iter().map(|y| y.ln()).sum::<f64>() / n,
    );
    let sxy: f64 = xs
        .iter()
        .zip(ys)
        .map(|(x, y)| (x - mx) * (y.ln() - my))
        .sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let lnb = sxy / sxx;
    let (mut a, mut b) = ((my - lnb * mx).exp(), lnb.exp());
    if let Ok(fit) = fit_exponential(xs, ys, a, b, 2000) {
        if fit.converged && fit.a > 0.0 && fit.b > 1.0 {
            (a, b) = (fit.a, fit.b);
        }
    }
    let rms = (xs
        .iter()
        .zip(ys)
        .map(|(x, y)| (a * b.powf(*x) - y).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    (a, b, rms)
}

/// The three functions fitted to a scenario, with the fit's goodness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperCurves {
    /// f, g and h, in the paper's order (levels [70, 100], [40, 70), [0, 40) %).
    pub functions: [PouringFunction; 3],
    /// The root-mean-square error of each fit (in % of the glass).
    pub rms_pct: [f64; 3],
}

impl PaperCurves {
    /// Fits each band to the scenario's pouring model: four levels spread over the band, tilts
    /// every degree from the onset to 90°, pours above 0.1 % of the glass; the start is the
    /// log-linear least-squares line, refined by Levenberg–Marquardt (the start is kept if the
    /// refinement does not converge).
    pub fn fit(model: &LatentPour) -> Result<Self> {
        let sc = model.scenario();
        let glass = sc.source.volume();
        let mut functions = [F, G, H];
        let mut rms_pct = [0.0; 3];
        for (f, rms) in functions.iter_mut().zip(&mut rms_pct) {
            let (mut xs, mut ys) = (Vec::new(), Vec::new());
            for i in 0..4 {
                let level = f.level_min + (f.level_max - f.level_min) * (i as f64 + 0.5) / 4.0;
                let v = level / 100.0 * glass;
                for x in 0..=90 {
                    let y = 100.0 * sc.model.poured(v, x as f64) / glass;
                    if y > 0.1 {
                        xs.push(x as f64);
                        ys.push(y);
                    }
                }
            }
            if xs.len() < 3 {
                return Err(PourError::invalid(
                    "paper baseline",
                    format!("the pouring model pours too little to fit {}", f.name),
                ));
            }
            let (a, b, r) = fit_family(&xs, &ys);
            f.a = a;
            f.b = b;
            *rms = r;
        }
        Ok(PaperCurves { functions, rms_pct })
    }

    /// The function of the band `level` (%) is in.
    pub fn for_level(&self, level: f64) -> &PouringFunction {
        let level = level.clamp(0.0, 100.0);
        self.functions
            .iter()
            .find(|p| p.valid_for_level(level))
            .unwrap_or(&self.functions[2])
    }
}

/// The paper's method as an agent.
pub struct PaperAgent<'m> {
    model: &'m LatentPour,
    curves: PaperCurves,
    /// Believed level of the held glass (% of its volume).
    level: f64,
    v0: f64,
    /// Sensed content of the current receiver (mL) and the sensed first pour.
    sensed: f64,
    first: f64,
    left: f64,
    pours: usize,
}

impl<'m> PaperAgent<'m> {
    /// The agent with the scenario's fitted curves.
    pub fn new(model: &'m LatentPour, curves: &PaperCurves) -> Self {
        let sc = model.scenario();
        let (lo, hi) = sc.prior_range();
        let v0 = 0.5 * (lo + hi);
        PaperAgent {
            model,
            curves: curves.clone(),
            level: 100.0 * v0 / sc.source.volume(),
            v0,
            sensed: 0.0,
            first: 0.0,
            left: v0,
            pours: 0,
        }
    }

    fn target(&self) -> f64 {
        let sc = self.model.scenario();
        match sc.task {
            TaskKind::EqualSplit => self.v0 / sc.glasses as f64,
            TaskKind::FixedServing => sc.serving_ml.min(self.left),
            TaskKind::MatchFirst => self.first,
        }
    }

    fn sense(&mut self, value: f64) {
        let sc = self.model.scenario();
        let content = sc.sensor.to_ml(&sc.receiver, value);
        let poured = (content - self.sensed).max(0.0);
        self.sensed = content;
        self.level -= 100.0 * poured / sc.source.volume();
        self.left = (self.left - poured).max(0.0);
    }

    fn move_on(&mut self) {
        if self.first == 0.0 {
            self.first = self.sensed;
        }
        self.sensed = 0.0;
        self.pours = 0;
    }
}

impl Agent<PourAction, PourObs> for PaperAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        if self.pours > 0 {
            return Ok(PourAction::Next);
        }
        let volume = self.model.scenario().source.volume();
        let want_pct = 100.0 * (self.target() - self.sensed).max(0.0) / volume;
        let f = self.curves.for_level(self.level);
        let angle = f.angle_for(want_pct).unwrap_or(0.0).clamp(0.0, 90.0);
        Ok(PourAction::Tilt(angle))
    }

    fn observe(&mut self, _a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        match *o {
            PourObs::Reading { value, .. } => {
                self.sense(value);
                self.pours += 1;
            }
            PourObs::First { value, .. } => {
                self.sense(value);
                self.move_on();
            }
            PourObs::Nothing => self.move_on(),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::Scenario;

    #[test]
    fn the_fitted_curves_follow_the_scenario_better_than_the_papers() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let c = PaperCurves::fit(&model).unwrap();
        let glass = model.scenario().source.volume();
        for (fitted, paper) in c.functions.iter().zip([F, G, H]) {
            let level = 0.5 * (fitted.level_min + fitted.level_max);
            let v = level / 100.0 * glass;
            let onset = model.scenario().source.pour_start_angle(v);
            let x = onset + 0.6 * (90.0 - onset);
            let truth = 100.0 * model.scenario().model.poured(v, x) / glass;
            let err = |p: &PouringFunction| (p.poured(x) - truth).abs();
            assert!(
                err(fitted) < err(&paper),
                "{}: {} vs {}",
                fitted.name,
                err(fitted),
                err(&paper)
            );
        }
    }
}
