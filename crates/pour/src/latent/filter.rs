//! The exact belief over the hidden fill: a fixed grid over V0 with the receivers' sensor biases
//! integrated out in closed form.
//!
//! Given V0 and the reached angles (which the encoders read), every pour is determined, so the
//! only hidden quantities are V0 and the current receiver's bias `b ~ N(0, σ_b²)`. The belief is a
//! grid of `n` values of V0 spread evenly over the prior (each carries its replayed state) with
//! weights, and for each grid point the sum `S` of the current receiver's residuals `r − e(c)`
//! after `m` readings. A new reading is then Gaussian,
//! `N(e(c) + μ_b, σ² + v_b)` with `μ_b = σ_b² S / (σ² + m σ_b²)` and
//! `v_b = σ_b² σ² / (σ² + m σ_b²)`: Bayes' rule without sampling, so a static V0 never loses
//! particles to resampling. Match-first's given pour weighs each V0 by the density of the angle
//! the rule commanded, `p(θ₁ | V0) = p_share(s) · |∂s/∂θ₁|` with `s = K·pour(V0, θ₁)/V0`.
//!
//! The one approximation: a pour is replayed at the encoders' angle, not the unknown reached one
//! (σ_enc = 0.02° against σ_θ = 0.2° by default).

use barkeep_pomdp::belief::{ParticleBelief, Updater};
use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::{Generative, PomdpError};
use barkeep_pomdp_solvers::online::pft::BeliefSampler;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{LatentPour, PourAction, PourObs, PourState};

/// A belief of [`PourFilter`].
#[derive(Debug, Clone, PartialEq)]
pub struct PourBelief {
    /// One state per grid value of V0; `bias` holds the posterior mean of the current
    /// receiver's bias given that V0.
    pub particles: Vec<PourState>,
    /// The normalised weights.
    pub weights: Vec<f64>,
    residual_sum: Vec<f64>,
    readings: usize,
}

impl PourBelief {
    /// The weighted mean of V0.
    pub fn mean_v0(&self) -> f64 {
        self.particles
            .iter()
            .zip(&self.weights)
            .map(|(s, w)| s.v0 * w)
            .sum()
    }

    /// The belief as weighted particles whose biases are drawn from their posteriors (for a
    /// planner that simulates the sensor, such as POMCPOW).
    pub fn sampled(&self, filter: &PourFilter<'_>, rng: &mut SimRng) -> ParticleBelief<PourState> {
        let (_, v_b) = filter.bias_posterior(0.0, self.readings);
        let sd = v_b.sqrt();
        let particles = self
            .particles
            .iter()
            .map(|s| {
                let xi: f64 = StandardNormal.sample(rng);
                PourState {
                    bias: s.bias + sd * xi,
                    ..*s
                }
            })
            .collect();
        ParticleBelief {
            particles,
            weights: self.weights.clone(),
        }
    }

    /// The belief on a grid `factor` times coarser: each run of `factor` neighbouring grid values
    /// (the last run may be shorter) is represented by its middle value, which carries the
    /// run's total weight and keeps its own replayed state and residuals. A planner that steps
    /// many beliefs plans on it; a factor of 1 is the belief itself.
    pub fn coarsened(&self, factor: usize) -> PourBelief {
        let factor = factor.max(1);
        if factor == 1 {
            return self.clone();
        }
        let n = self.particles.len();
        let mut out = PourBelief {
            particles: Vec::with_capacity(n / factor + 1),
            weights: Vec::with_capacity(n / factor + 1),
            residual_sum: Vec::with_capacity(n / factor + 1),
            readings: self.readings,
        };
        for start in (0..n).step_by(factor) {
            let end = (start + factor).min(n);
            let mid = (start + end) / 2;
            out.particles.push(self.particles[mid]);
            out.weights.push(self.weights[start..end].iter().sum());
            out.residual_sum.push(self.residual_sum[mid]);
        }
        out
    }
}

/// The grid filter of a [`LatentPour`].
#[derive(Debug, Clone)]
pub struct PourFilter<'m> {
    model: &'m LatentPour,
    points: usize,
}

impl<'m> PourFilter<'m> {
    /// A filter with `points` grid values of V0 (at least 1).
    pub fn new(model: &'m LatentPour, points: usize) -> Result<Self, PomdpError> {
        if points == 0 {
            return Err(PomdpError::invalid("grid points", "at least one is needed"));
        }
        Ok(PourFilter { model, points })
    }

    /// `(μ_b, v_b)`: the bias's posterior mean and variance after `m` readings with residual sum
    /// `s` (in the sensor's unit).
    fn bias_posterior(&self, s: f64, m: usize) -> (f64, f64) {
        let sc = self.model.scenario();
        let (s2, b2) = (sc.sensor.sigma().powi(2), sc.sensor_bias.powi(2));
        let d = s2 + m as f64 * b2;
        if d <= 0.0 {
            return (0.0, 0.0);
        }
        (b2 * s / d, b2 * s2 / d)
    }

    /// The grid belief before anything happened.
    pub fn prior(&self) -> PourBelief {
        let (lo, hi) = self.model.scenario().prior_range();
        let n = self.points;
        let particles = (0..n)
            .map(|i| {
                let v0 = lo + (hi - lo) * (i as f64 + 0.5) / n as f64;
                self.model.start(v0, 0.0, 0.0)
            })
            .collect();
        PourBelief {
            particles,
            weights: vec![1.0 / n as f64; n],
            residual_sum: vec![0.0; n],
            readings: 0,
        }
    }

    /// The log density (up to a constant common to the grid) of match-first's commanded angle
    /// for a glass holding `v0`.
    fn first_angle_log_density(&self, v0: f64, commanded: f64) -> f64 {
        let sc = self.model.scenario();
        let k = sc.glasses as f64;
        let m = &sc.model;
        let share = k * m.poured(v0, commanded) / v0;
        let (lo, hi) = sc.first_share;
        if hi - lo < 1e-9 {
            // a fixed share pins V0: a narrow Gaussian in the share stands in for the delta
            let z = (share - lo) / 1e-3;
            return -0.5 * z * z;
        }
        if share < lo || share > hi {
            return f64::NEG_INFINITY;
        }
        let d = 1e-3;
        let slope = (m.poured(v0, commanded + d) - m.poured(v0, commanded - d)) / (2.0 * d);
        let density = k / v0 * slope.abs() / (hi - lo);
        if density > 0.0 {
            density.ln()
        } else {
            f64::NEG_INFINITY
        }
    }

    /// Replays a pour at `angle` in every grid state and weighs it by the reading `value`.
    fn pour_and_read(&self, b: &mut PourBelief, log_w: &mut [f64], angle: f64, value: f64) {
        let sc = self.model.scenario();
        let sensor = sc.sensor;
        let (_, v_b) = self.bias_posterior(0.0, b.readings);
        let var = sensor.sigma().powi(2) + v_b;
        for ((p, lw), r) in b
            .particles
            .iter_mut()
            .zip(log_w.iter_mut())
            .zip(b.residual_sum.iter_mut())
        {
            let s = *p;
            let (volume, content) = self.model.geometric_pour(&s, angle);
            let mut n = self.model.after_pour(&s, s.volume - volume, angle);
            n.volume = volume;
            n.content = content;
            let e = sensor.expected(&sc.receiver, n.content);
            let (mu, _) = self.bias_posterior(*r, b.readings);
            let z2 = (value - e - mu).powi(2);
            *lw += if var > 0.0 {
                -0.5 * z2 / var
            } else if z2 < 1e-18 {
                0.0
            } else {
                f64::NEG_INFINITY
            };
            *r += value - e;
            *p = n;
        }
        b.readings += 1;
    }

    fn move_on(&self, b: &mut PourBelief) {
        for s in &mut b.particles {
            *s = self.model.moved_on(s, 0.0);
        }
        b.residual_sum.iter_mut().for_each(|r| *r = 0.0);
        b.readings = 0;
    }

    /// Bayes' rule for `action` and `observation`.
    pub fn step(
        &self,
        belief: &PourBelief,
        _action: &PourAction,
        observation: &PourObs,
    ) -> Result<PourBelief, PomdpError> {
        let mut b = belief.clone();
        let mut log_w: Vec<f64> = b.weights.iter().map(|w| w.ln()).collect();
        match *observation {
            PourObs::First {
                commanded,
                angle,
                value,
            } => {
                for (i, s) in b.particles.iter_mut().enumerate() {
                    log_w[i] += self.first_angle_log_density(s.v0, commanded);
                    let k = self.model.scenario().glasses as f64;
                    s.share = k * self.model.scenario().model.poured(s.v0, commanded) / s.v0;
                }
                self.pour_and_read(&mut b, &mut log_w, angle, value);
                self.move_on(&mut b);
            }
            PourObs::Reading { angle, value } => {
                self.pour_and_read(&mut b, &mut log_w, angle, value);
            }
            PourObs::Nothing => self.move_on(&mut b),
        }
        let top = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !top.is_finite() {
            return Err(PomdpError::invalid(
                "pouring filter",
                format!("no fill in the prior explains the observation {observation:?}"),
            ));
        }
        let w: Vec<f64> = log_w.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        b.weights = w.iter().map(|x| x / total).collect();
        for (s, r) in b.particles.iter_mut().zip(&b.residual_sum) {
            s.bias = self.bias_posterior(*r, b.readings).0;
        }
        Ok(b)
    }
}

impl Updater for PourFilter<'_> {
    type Belief = PourBelief;
    type Action = PourAction;
    type Observation = PourObs;

    fn initial_belief(&self, _rng: &mut SimRng) -> barkeep_pomdp::Result<PourBelief> {
        Ok(self.prior())
    }

    fn update(
        &self,
        belief: &PourBelief,
        action: &PourAction,
        observation: &PourObs,
        _rng: &mut SimRng,
    ) -> barkeep_pomdp::Result<PourBelief> {
        self.step(belief, action, observation)
    }
}

/// The index that `u ∈ [0, 1)` picks from normalised `weights` (the last one when rounding leaves
/// `u` past their sum).
pub(crate) fn index_at(weights: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    for (k, w) in weights.iter().enumerate() {
        acc += w;
        if u < acc {
            return k;
        }
    }
    weights.len().saturating_sub(1)
}

/// The grid filter draws a state for a planner: a grid value of V0 by weight, the current
/// receiver's bias from its posterior given that V0. A pour's expected reward is its cost; moving
/// on is worth the receiver's score averaged over the grid (the bias does not enter it).
impl BeliefSampler for PourFilter<'_> {
    type State = PourState;

    fn sample_state(&self, belief: &PourBelief, rng: &mut SimRng) -> PourState {
        let i = index_at(&belief.weights, rng.random());
        let (_, v_b) = self.bias_posterior(0.0, belief.readings);
        let xi: f64 = StandardNormal.sample(rng);
        let s = belief.particles[i];
        PourState {
            bias: s.bias + v_b.sqrt() * xi,
            ..s
        }
    }

    fn expected_reward(&self, belief: &PourBelief, action: &PourAction, sampled: f64) -> f64 {
        let Some(s0) = belief.particles.first() else {
            return sampled;
        };
        let sc = self.model.scenario();
        if self.model.is_given_pour(s0) || self.model.is_terminal(s0) {
            return sampled;
        }
        match self.model.effective(s0, action) {
            PourAction::Tilt(_) => -sc.pour_cost,
            PourAction::Next => belief
                .particles
                .iter()
                .zip(&belief.weights)
                .map(|(s, w)| w * sc.score(s))
                .sum(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::{Scenario, TaskKind};

    #[test]
    fn the_grid_posterior_closes_in_on_v0_and_keeps_the_bias_uncertain() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let f = PourFilter::new(&model, 2000).unwrap();
        let v0 = 250.0;
        let bias = 1.5; // mm, 1.5 σ_b
        let s = model.start(v0, bias, 0.0);
        let angle = 50.0;
        let (vol, c) = model.geometric_pour(&s, angle);
        assert!(c > 10.0 && vol < v0);
        // a reading with the bias and no fresh noise
        let value = model.read(c, bias, 0.0);
        let b = f
            .step(
                &f.prior(),
                &PourAction::Tilt(angle),
                &PourObs::Reading { angle, value },
            )
            .unwrap();
        let mean = b.mean_v0();
        // the reading is 1.5 mm high (4.2 mL); under a flat prior the posterior follows it
        let ml = 1.5 * model.scenario().receiver.area() / 10.0;
        assert!((mean - v0 - ml).abs() < 1.0, "{mean}");
        // 100 re-readings without fresh noise: the fresh noise averages away, the bias does not
        let mut b2 = b.clone();
        let s2 = b2.particles[0];
        for _ in 0..100 {
            b2 = f
                .step(
                    &b2,
                    &PourAction::Tilt(0.0),
                    &PourObs::Reading { angle: 0.0, value },
                )
                .unwrap();
        }
        assert_eq!(b2.particles[0].volume, s2.volume);
        let m2 = b2.mean_v0();
        assert!(
            m2 > v0 + 0.5 * ml,
            "re-reading cannot tell the bias from the fill: {m2}"
        );
    }

    #[test]
    fn match_first_weighs_the_commanded_angle() {
        let sc = Scenario {
            task: TaskKind::MatchFirst,
            glasses: 3,
            ..Default::default()
        };
        let model = LatentPour::new(sc).unwrap();
        let f = PourFilter::new(&model, 2000).unwrap();
        let commanded = model.first_angle(300.0, 0.75);
        let s = model.start(300.0, 0.0, 0.75);
        let (_, c) = model.geometric_pour(&s, commanded);
        let value = model.read(c, 0.0, 0.0);
        let b = f
            .step(
                &f.prior(),
                &PourAction::Next,
                &PourObs::First {
                    commanded,
                    angle: commanded,
                    value,
                },
            )
            .unwrap();
        // V0 whose implied share is outside 0.5–1 are ruled out
        for (s, w) in b.particles.iter().zip(&b.weights) {
            if *w > 0.0 {
                assert!((0.5..=1.0).contains(&s.share), "{s:?}");
            }
        }
        assert!((b.mean_v0() - 300.0).abs() < 20.0, "{}", b.mean_v0());
        assert_eq!(b.particles[0].glass, 1);
    }
}
