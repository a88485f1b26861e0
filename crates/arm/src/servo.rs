//! A joint servo: how the arm's joints follow their reference.
//!
//! Each joint is a critically damped second-order loop with velocity feed-forward,
//! `q̈ = ω²(q_ref − q) + 2ω(q̇_ref − q̇)`, its acceleration and speed saturated at the joint's
//! limits, integrated by semi-implicit Euler in substeps with the reference interpolated between
//! steps. It stands for the PA-10's joint position servos (whose gains are not published): the
//! bandwidth ω/2π is a parameter. With velocity feed-forward a joint follows a ramp without
//! error, and lags by about `q̈_ref / ω²` while the reference accelerates. [`Servo::ideal`] has
//! the joints at their reference exactly.

use nalgebra::DVector;

use crate::chain::JointLimits;
use crate::error::{ArmError, Result};

/// The joint servo's state.
#[derive(Debug, Clone)]
pub struct Servo {
    omega: Option<f64>,
    substeps: usize,
    q: DVector<f64>,
    qd: DVector<f64>,
    q_ref: DVector<f64>,
    limits: Vec<JointLimits>,
}

impl Servo {
    /// A servo of bandwidth `hz` (0.5 to 200 Hz) at rest at `q`.
    pub fn new(hz: f64, q: DVector<f64>, limits: Vec<JointLimits>) -> Result<Self> {
        if !(0.5..=200.0).contains(&hz) {
            return Err(ArmError::invalid(
                "servo bandwidth",
                format!("{hz} Hz: expected 0.5 to 200 Hz"),
            ));
        }
        Ok(Servo {
            omega: Some(2.0 * std::f64::consts::PI * hz),
            substeps: 8,
            qd: DVector::zeros(q.len()),
            q_ref: q.clone(),
            q,
            limits,
        })
    }

    /// A servo that puts every joint at its reference exactly (perfect tracking).
    pub fn ideal(q: DVector<f64>, limits: Vec<JointLimits>) -> Self {
        Servo {
            omega: None,
            substeps: 1,
            qd: DVector::zeros(q.len()),
            q_ref: q.clone(),
            q,
            limits,
        }
    }

    /// The joints' angles now.
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }

    /// The joints' speeds now.
    pub fn qd(&self) -> &DVector<f64> {
        &self.qd
    }

    /// Puts the joints at rest at `q` (and takes `q` as the reference).
    pub fn reset(&mut self, q: DVector<f64>) {
        self.qd = DVector::zeros(q.len());
        self.q_ref = q.clone();
        self.q = q;
    }

    /// Follows the reference from its last value to `q_ref` over `dt` seconds.
    pub fn step(&mut self, q_ref: &DVector<f64>, dt: f64) {
        let Some(w) = self.omega else {
            self.qd = (q_ref - &self.q) / dt;
            self.q = q_ref.clone();
            self.q_ref = q_ref.clone();
            return;
        };
        let h = dt / self.substeps as f64;
        let qd_ref = (q_ref - &self.q_ref) / dt;
        for k in 1..=self.substeps {
            let u = k as f64 / self.substeps as f64;
            for j in 0..self.q.len() {
                let r = self.q_ref[j] + u * (q_ref[j] - self.q_ref[j]);
                let l = &self.limits[j];
                let a = (w * w * (r - self.q[j]) + 2.0 * w * (qd_ref[j] - self.qd[j]))
                    .clamp(-l.acceleration, l.acceleration);
                self.qd[j] = (self.qd[j] + a * h).clamp(-l.velocity, l.velocity);
                self.q[j] += self.qd[j] * h;
            }
        }
        self.q_ref = q_ref.clone();
    }
}
