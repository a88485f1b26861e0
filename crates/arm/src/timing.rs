//! Time scaling of a joint path under velocity and acceleration limits.
//!
//! A motion is a path `q(s)` sampled at increasing progress values `s₀ < … < sₙ` (a tilt angle,
//! a distance), with a nominal speed `ṡ` at each sample (the scene's tilting speed, or its
//! smooth transfer profile). [`retime`] finds the fastest speed profile that starts and ends at
//! rest, never exceeds the nominal speed, and keeps every joint within
//! `|q̇ⱼ| = |q′ⱼ| ṡ ≤ vⱼ` and `|q̈ⱼ| = |q′ⱼ s̈ + q″ⱼ ṡ²| ≤ aⱼ` (a safety factor below 1 leaves room
//! for the finite differences): the classic forward–backward integration of the phase plane
//! (Bobrow, Dubowsky and Gibson 1985; Pfeiffer and Johanni 1987) on the sampled path, with
//! constant path acceleration between samples. It then samples the profile every `dt` seconds.

use nalgebra::DVector;

use crate::chain::JointLimits;
use crate::error::{ArmError, Result};

/// The least path acceleration the profile may use when a joint's limit leaves none (a floor, so
/// that a profile always exists).
const MIN_PATH_ACCEL: f64 = 1e-9;

fn derivative(s: &[f64], q: &[DVector<f64>], i: usize) -> DVector<f64> {
    let n = s.len() - 1;
    let (a, b) = if i == 0 {
        (0, 1)
    } else if i == n {
        (n - 1, n)
    } else {
        (i - 1, i + 1)
    };
    (&q[b] - &q[a]) / (s[b] - s[a])
}

fn second_derivative(s: &[f64], q: &[DVector<f64>], i: usize) -> DVector<f64> {
    let n = s.len() - 1;
    if n < 2 {
        return DVector::zeros(q[0].len());
    }
    let i = i.clamp(1, n - 1);
    let (h0, h1) = (s[i] - s[i - 1], s[i + 1] - s[i]);
    let d0 = (&q[i] - &q[i - 1]) / h0;
    let d1 = (&q[i + 1] - &q[i]) / h1;
    (d1 - d0) * (2.0 / (h0 + h1))
}

/// The largest path acceleration at speed `v` that keeps every joint within its acceleration
/// limit, given the path's first and second derivatives there.
fn path_accel(d1: &DVector<f64>, d2: &DVector<f64>, v: f64, limits: &[JointLimits], k: f64) -> f64 {
    let mut best = f64::INFINITY;
    for ((&a, &b), l) in d1.iter().zip(d2.iter()).zip(limits) {
        if a.abs() < 1e-12 || !l.acceleration.is_finite() {
            continue;
        }
        best = best.min((k * l.acceleration - b.abs() * v * v) / a.abs());
    }
    best.max(MIN_PATH_ACCEL)
}

/// A retimed motion: the progress at every `dt` step, and what the profile needed.
#[derive(Debug, Clone, PartialEq)]
pub struct Retimed {
    /// Progress at the end of each step (the last equals the path's end).
    pub s: Vec<f64>,
    /// The profile's duration (s).
    pub duration_s: f64,
}

/// Retimes the path `q` sampled at `s` (increasing) with nominal speeds `nominal` (one per
/// sample, in units of s per second), under `limits` scaled by `safety` (in (0, 1]).
pub fn retime(
    s: &[f64],
    q: &[DVector<f64>],
    nominal: &[f64],
    limits: &[JointLimits],
    safety: f64,
    dt: f64,
) -> Result<Retimed> {
    let n = s.len();
    if n < 2 || q.len() != n || nominal.len() != n {
        return Err(ArmError::invalid(
            "path",
            format!(
                "{} progress values, {} joint vectors and {} speeds: expected the same number, at least 2",
                n,
                q.len(),
                nominal.len()
            ),
        ));
    }
    if !(safety > 0.0 && safety <= 1.0 && dt > 0.0 && dt.is_finite()) {
        return Err(ArmError::invalid(
            "time scaling",
            format!("safety {safety} must be in (0, 1] and dt {dt} positive"),
        ));
    }
    if s.windows(2)
        .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(ArmError::invalid("path", "progress values must increase"));
    }
    let d1: Vec<DVector<f64>> = (0..n).map(|i| derivative(s, q, i)).collect();
    let d2: Vec<DVector<f64>> = (0..n).map(|i| second_derivative(s, q, i)).collect();
    // the speed caps: nominal and each joint's velocity limit
    let mut v: Vec<f64> = (0..n)
        .map(|i| {
            let mut c = nominal[i].max(0.0);
            for (&a, l) in d1[i].iter().zip(limits) {
                if a.abs() > 1e-12 {
                    c = c.min(safety * l.velocity / a.abs());
                }
            }
            c
        })
        .collect();
    v[0] = 0.0;
    v[n - 1] = 0.0;
    for i in 0..n - 1 {
        let a = path_accel(&d1[i], &d2[i], v[i], limits, safety);
        let reach = (v[i] * v[i] + 2.0 * a * (s[i + 1] - s[i])).sqrt();
        v[i + 1] = v[i + 1].min(reach);
    }
    for i in (0..n - 1).rev() {
        let a = path_accel(&d1[i + 1], &d2[i + 1], v[i + 1], limits, safety);
        let reach = (v[i + 1] * v[i + 1] + 2.0 * a * (s[i + 1] - s[i])).sqrt();
        v[i] = v[i].min(reach);
    }
    // the times of the samples
    let mut t = vec![0.0; n];
    for i in 0..n - 1 {
        let sum = v[i] + v[i + 1];
        if sum.is_nan() || sum <= 0.0 {
            return Err(ArmError::invalid(
                "time scaling",
                format!("the profile stops between samples {i} and {} (a nominal speed of zero inside the path?)", i + 1),
            ));
        }
        t[i + 1] = t[i] + 2.0 * (s[i + 1] - s[i]) / sum;
    }
    let duration = t[n - 1];
    let steps = (duration / dt).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(steps);
    let mut seg = 0;
    for k in 1..=steps {
        let tk = (k as f64 * dt).min(duration);
        while seg < n - 2 && t[seg + 1] < tk {
            seg += 1;
        }
        let ds = s[seg + 1] - s[seg];
        let a = (v[seg + 1] * v[seg + 1] - v[seg] * v[seg]) / (2.0 * ds);
        let tau = tk - t[seg];
        let at = (s[seg] + v[seg] * tau + 0.5 * a * tau * tau).clamp(s[seg], s[seg + 1]);
        out.push(at);
    }
    if let Some(last) = out.last_mut() {
        *last = s[n - 1];
    }
    Ok(Retimed {
        s: out,
        duration_s: duration,
    })
}

/// The largest ratio over a sampled joint trajectory (one vector per `dt` step, starting from
/// `start`) of each joint's speed and acceleration, by finite differences, to its limit. Both
/// at most 1 means the trajectory respects the limits.
pub fn limit_ratios(
    start: &DVector<f64>,
    q: &[DVector<f64>],
    limits: &[JointLimits],
    dt: f64,
) -> (f64, f64) {
    let mut prev = start.clone();
    let mut prev_v = DVector::zeros(start.len());
    let (mut rv, mut ra) = (0.0_f64, 0.0_f64);
    for qk in q {
        let vk = (qk - &prev) / dt;
        let ak = (&vk - &prev_v) / dt;
        for ((&x, &y), l) in vk.iter().zip(ak.iter()).zip(limits) {
            rv = rv.max(x.abs() / l.velocity);
            if l.acceleration.is_finite() {
                ra = ra.max(y.abs() / l.acceleration);
            }
        }
        prev = qk.clone();
        prev_v = vk;
    }
    (rv, ra)
}
