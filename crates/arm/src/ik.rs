//! Inverse kinematics by damped least squares, with the arm's redundancy spent on staying away
//! from its joint limits.
//!
//! Each iteration solves `(J Jᵀ + λ² I) y = e` and steps `Δq = Jᵀ y` (Wampler's damped least
//! squares; Nakamura and Hanafusa's singularity-robust inverse), where `e` stacks the position
//! error (m) and the rotation error (the rotation vector from the tool to the target, in rad,
//! weighted by a characteristic length so that 1 mrad counts as much as a tenth of a mm at the
//! default 0.1 m). The first `null_iterations` iterations also move in the Jacobian's null space
//! along the gradient of a joint-limit cost `Σ ((q − mid)/range)²` (Liégeois's projected
//! gradient), which changes the joints without moving the tool to first order; the iterations
//! after them converge on the pose alone. Angles are clamped into their limits after every
//! step, so a pose that needs a joint past its limit does not converge and is reported as
//! unreachable.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix6, Vector6};

use crate::chain::Chain;
use crate::error::{ArmError, Result};

/// How the solver iterates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Iterations at most.
    pub max_iterations: usize,
    /// The position error accepted (m).
    pub tolerance_m: f64,
    /// The rotation error accepted (rad).
    pub tolerance_rad: f64,
    /// The damping λ.
    pub damping: f64,
    /// The length that weighs rotation errors against position errors (m).
    pub rotation_weight_m: f64,
    /// Leading iterations that also descend the joint-limit cost in the null space.
    pub null_iterations: usize,
    /// The null-space step's largest joint motion per iteration (rad).
    pub null_step_rad: f64,
    /// The largest joint motion per iteration (rad).
    pub max_step_rad: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 400,
            tolerance_m: 1e-10,
            tolerance_rad: 1e-10,
            damping: 1e-3,
            rotation_weight_m: 0.1,
            null_iterations: 200,
            null_step_rad: 0.02,
            max_step_rad: 0.2,
        }
    }
}

impl IkOptions {
    /// Options for following a trajectory from the previous step's angles: one null-space step
    /// of at most `null_step_rad`, then convergence on the pose.
    pub fn tracking(null_step_rad: f64) -> Self {
        IkOptions {
            max_iterations: 50,
            null_iterations: 1,
            null_step_rad,
            ..IkOptions::default()
        }
    }
}

/// A converged solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// The joint angles.
    pub q: DVector<f64>,
    /// The remaining position error (m).
    pub position_error_m: f64,
    /// The remaining rotation error (rad).
    pub rotation_error_rad: f64,
    /// Iterations taken.
    pub iterations: usize,
}

/// The pose error of the tool at `tool` against `target`: position (m) and rotation vector (rad).
pub fn pose_error(tool: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - tool.translation.vector;
    let dr = (target.rotation * tool.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// The gradient of the joint-limit cost `Σ ((q − mid)/range)²` (zero for unlimited joints).
fn limit_gradient(chain: &Chain, q: &DVector<f64>) -> DVector<f64> {
    DVector::from_iterator(
        q.len(),
        chain.limits().iter().zip(q.iter()).map(|(l, &x)| {
            if l.lower.is_finite() && l.upper.is_finite() {
                let mid = 0.5 * (l.lower + l.upper);
                let range = l.upper - l.lower;
                2.0 * (x - mid) / (range * range)
            } else {
                0.0
            }
        }),
    )
}

fn clamp_into_limits(chain: &Chain, q: &mut DVector<f64>) {
    for (x, l) in q.iter_mut().zip(chain.limits()) {
        *x = x.clamp(l.lower, l.upper);
    }
}

fn cap(dq: &mut DVector<f64>, most: f64) {
    let m = dq.amax();
    if m > most {
        *dq *= most / m;
    }
}

/// Solves for joint angles that put the tool at `target`, starting from `seed`.
///
/// Returns [`ArmError::Unreachable`] (naming the joint nearest its limit) when the error is not
/// within tolerance after `max_iterations`.
pub fn solve(
    chain: &Chain,
    target: &Isometry3<f64>,
    seed: &DVector<f64>,
    opts: &IkOptions,
) -> Result<IkSolution> {
    chain.check(seed)?;
    let n = chain.dof();
    let w = opts.rotation_weight_m;
    let mut q = seed.clone();
    clamp_into_limits(chain, &mut q);
    let mut e = Vector6::zeros();
    for it in 0..=opts.max_iterations {
        let (tool, mut j) = chain.jacobian(&q);
        e = pose_error(&tool, target);
        let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        let nulling = it < opts.null_iterations && opts.null_step_rad > 0.0;
        if !nulling && ep <= opts.tolerance_m && er <= opts.tolerance_rad {
            return Ok(IkSolution {
                q,
                position_error_m: ep,
                rotation_error_rad: er,
                iterations: it,
            });
        }
        if it == opts.max_iterations {
            break;
        }
        // weight the rotation rows
        for c in 0..n {
            for r in 3..6 {
                j[(r, c)] *= w;
            }
        }
        let mut ew = e;
        for r in 3..6 {
            ew[r] *= w;
        }
        let jjt: Matrix6<f64> = &j * j.transpose();
        let damped = jjt + Matrix6::identity() * (opts.damping * opts.damping);
        let Some(chol) = damped.cholesky() else {
            break;
        };
        let y = chol.solve(&ew);
        let mut dq: DVector<f64> = j.transpose() * y;
        cap(&mut dq, opts.max_step_rad);
        if nulling {
            // the projector I − J⁺J with the undamped pseudo-inverse, when J has full rank
            if let Some(c) = jjt.cholesky() {
                let grad = limit_gradient(chain, &q);
                let jg = &j * &grad;
                let back: DVector<f64> = j.transpose() * c.solve(&jg);
                let mut step: DVector<f64> = -(grad - back);
                cap(&mut step, opts.null_step_rad);
                dq += step;
            }
        }
        q += dq;
        clamp_into_limits(chain, &mut q);
    }
    let (m, i) = chain.limit_margin(&q);
    Err(ArmError::unreachable(
        "inverse kinematics",
        format!(
            "residual {:.3} mm and {:.4}° after {} iterations; the nearest joint to a limit is {} at {:.2}° ({:.2}° from its limit)",
            1e3 * e.fixed_rows::<3>(0).norm(),
            e.fixed_rows::<3>(3).norm().to_degrees(),
            opts.max_iterations,
            chain.joint_names()[i],
            q[i].to_degrees(),
            m.to_degrees()
        ),
    ))
}

/// The manipulability `√det(J Jᵀ)` at `q` (zero at a singularity).
pub fn manipulability(chain: &Chain, q: &DVector<f64>) -> f64 {
    let (_, j) = chain.jacobian(q);
    let m: DMatrix<f64> = DMatrix::from_iterator(6, j.ncols(), j.iter().copied());
    (&m * m.transpose()).determinant().max(0.0).sqrt()
}
