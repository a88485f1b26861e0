//! A serial kinematic chain read from a URDF: forward kinematics, the geometric Jacobian, joint
//! limits.
//!
//! The URDF is parsed by [`urdf_rs`]; this module walks it from a root link to a tip link and
//! keeps, for each joint on the way, its fixed origin and (for a revolute joint) its axis. Fixed
//! joints are folded into the next origin. Lengths are in metres, angles in radians.

use nalgebra::{DVector, Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::error::{ArmError, Result};

/// The PA-10-class arm's URDF, embedded (`urdf/pa10.urdf` in the crate).
pub const PA10_URDF: &str = include_str!("../urdf/pa10.urdf");

/// The largest URDF read (bytes), checked before it is parsed.
pub const MAX_URDF_BYTES: u64 = 4 << 20;

/// The most moving joints a chain may have.
pub const MAX_JOINTS: usize = 32;

/// One moving joint's limits (radians, rad/s, rad/s²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointLimits {
    /// The least angle.
    pub lower: f64,
    /// The greatest angle.
    pub upper: f64,
    /// The rated speed.
    pub velocity: f64,
    /// The greatest acceleration (infinite when the URDF gives none).
    pub acceleration: f64,
}

impl JointLimits {
    /// How far `q` is from the nearer limit (radians; negative outside the range).
    pub fn margin(&self, q: f64) -> f64 {
        (q - self.lower).min(self.upper - q)
    }
}

#[derive(Debug, Clone)]
struct Segment {
    /// The joint's origin relative to the previous joint's frame (fixed joints folded in).
    origin: Isometry3<f64>,
    /// The joint's axis in its own frame.
    axis: Unit<Vector3<f64>>,
}

/// A serial chain of revolute joints from a base link to a tool link.
#[derive(Debug, Clone)]
pub struct Chain {
    name: String,
    segments: Vec<Segment>,
    /// From the last moving joint's frame to the tool frame.
    tip: Isometry3<f64>,
    names: Vec<String>,
    limits: Vec<JointLimits>,
}

/// The frames of one configuration: each moving joint's frame (after its rotation) and the tool.
#[derive(Debug, Clone)]
pub struct Frames {
    /// Joint frames in the base frame, in chain order.
    pub joints: Vec<Isometry3<f64>>,
    /// The tool frame in the base frame.
    pub tool: Isometry3<f64>,
}

fn pose_of(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

impl Chain {
    /// The built-in PA-10-class arm, from its base to the hand's tool frame.
    pub fn pa10() -> Result<Self> {
        Self::from_urdf_str(PA10_URDF, "built-in", "base_link", "hand_tcp")
    }

    /// Reads a URDF file (at most [`MAX_URDF_BYTES`]) and builds the chain from `root` to `tip`.
    pub fn from_urdf_file(path: &std::path::Path, root: &str, tip: &str) -> Result<Self> {
        let name = path.display().to_string();
        let io = |e: std::io::Error| ArmError::Urdf {
            source_name: name.clone(),
            message: e.to_string(),
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(ArmError::Urdf {
                source_name: name,
                message: "not a regular file".into(),
            });
        }
        if meta.len() > MAX_URDF_BYTES {
            return Err(ArmError::Urdf {
                source_name: name,
                message: format!(
                    "{} bytes: larger than the {MAX_URDF_BYTES}-byte cap for a robot description",
                    meta.len()
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        Self::from_urdf_str(&text, &name, root, tip)
    }

    /// Parses URDF text (`source_name` names it in errors) and builds the chain from link `root`
    /// to link `tip`. Revolute and continuous joints move; fixed joints are folded in; any other
    /// joint type on the way is refused.
    pub fn from_urdf_str(text: &str, source_name: &str, root: &str, tip: &str) -> Result<Self> {
        if text.len() as u64 > MAX_URDF_BYTES {
            return Err(ArmError::Urdf {
                source_name: source_name.into(),
                message: format!("larger than the {MAX_URDF_BYTES}-byte cap"),
            });
        }
        let robot = urdf_rs::read_from_string(text).map_err(|e| ArmError::Urdf {
            source_name: source_name.into(),
            message: e.to_string(),
        })?;
        let bad = |message: String| ArmError::Chain {
            source_name: source_name.into(),
            message,
        };
        if !robot.links.iter().any(|l| l.name == root) {
            return Err(bad(format!("no link named {root:?} (the chain's root)")));
        }
        // walk from the tip up to the root through the joints' parents
        let mut path = Vec::new();
        let mut link = tip.to_string();
        while link != root {
            let Some(j) = robot.joints.iter().find(|j| j.child.link == link) else {
                return Err(bad(format!(
                    "link {link:?} has no parent joint, so there is no chain from {root:?} to {tip:?}"
                )));
            };
            if path.len() > robot.joints.len() {
                return Err(bad("the joints form a loop".into()));
            }
            path.push(j);
            link = j.parent.link.clone();
        }
        path.reverse();
        let mut segments = Vec::new();
        let mut names = Vec::new();
        let mut limits = Vec::new();
        let mut pending = Isometry3::identity();
        for j in path {
            let origin = pending * pose_of(&j.origin);
            match j.joint_type {
                urdf_rs::JointType::Fixed => pending = origin,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    let a = Vector3::from(j.axis.xyz.0);
                    let Some(axis) = Unit::try_new(a, 1e-9) else {
                        return Err(bad(format!("joint {:?} has a zero axis", j.name)));
                    };
                    let continuous = j.joint_type == urdf_rs::JointType::Continuous;
                    let l = &j.limit;
                    let (lower, upper) = if continuous {
                        (f64::NEG_INFINITY, f64::INFINITY)
                    } else {
                        (l.lower, l.upper)
                    };
                    let ranged = lower.is_finite() && upper.is_finite() && lower < upper;
                    if !continuous && !ranged {
                        return Err(bad(format!(
                            "joint {:?}: limits [{lower}, {upper}] are not a range",
                            j.name
                        )));
                    }
                    if l.velocity.is_nan() || l.velocity <= 0.0 {
                        return Err(bad(format!(
                            "joint {:?}: velocity limit {} must be positive",
                            j.name, l.velocity
                        )));
                    }
                    let acceleration = if l.acceleration > 0.0 {
                        l.acceleration
                    } else {
                        f64::INFINITY
                    };
                    segments.push(Segment { origin, axis });
                    names.push(j.name.clone());
                    limits.push(JointLimits {
                        lower,
                        upper,
                        velocity: l.velocity,
                        acceleration,
                    });
                    pending = Isometry3::identity();
                }
                ref other => {
                    return Err(bad(format!(
                    "joint {:?} is {}: only revolute, continuous and fixed joints are supported",
                    j.name,
                    format!("{other:?}").to_lowercase()
                )))
                }
            }
        }
        if segments.is_empty() {
            return Err(bad(format!("no moving joint between {root:?} and {tip:?}")));
        }
        if segments.len() > MAX_JOINTS {
            return Err(bad(format!(
                "{} moving joints: more than {MAX_JOINTS}",
                segments.len()
            )));
        }
        Ok(Chain {
            name: robot.name,
            segments,
            tip: pending,
            names,
            limits,
        })
    }

    /// The robot's name in its URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The number of moving joints.
    pub fn dof(&self) -> usize {
        self.segments.len()
    }

    /// The moving joints' names, in chain order.
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// The moving joints' limits, in chain order.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    /// Checks that `q` has one angle per joint, each finite.
    pub fn check(&self, q: &DVector<f64>) -> Result<()> {
        if q.len() != self.dof() {
            return Err(ArmError::invalid(
                "joint angles",
                format!("{} given, the chain has {} joints", q.len(), self.dof()),
            ));
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(ArmError::invalid(
                "joint angles",
                format!("{} is {}", self.names[i], q[i]),
            ));
        }
        Ok(())
    }

    /// Every joint frame and the tool frame at `q` (which must have [`Chain::dof`] angles).
    pub fn frames(&self, q: &DVector<f64>) -> Frames {
        let mut t = Isometry3::identity();
        let mut joints = Vec::with_capacity(self.dof());
        for (s, &angle) in self.segments.iter().zip(q.iter()) {
            t = t * s.origin * UnitQuaternion::from_axis_angle(&s.axis, angle);
            joints.push(t);
        }
        Frames {
            joints,
            tool: t * self.tip,
        }
    }

    /// The tool frame at `q`.
    pub fn forward(&self, q: &DVector<f64>) -> Isometry3<f64> {
        self.frames(q).tool
    }

    /// The tool frame and the geometric Jacobian at `q`: rows 0–2 the tool origin's linear
    /// velocity, rows 3–5 its angular velocity, both in the base frame.
    pub fn jacobian(&self, q: &DVector<f64>) -> (Isometry3<f64>, Matrix6xX<f64>) {
        let f = self.frames(q);
        let pe = f.tool.translation.vector;
        let mut j = Matrix6xX::zeros(self.dof());
        for (i, (frame, s)) in f.joints.iter().zip(&self.segments).enumerate() {
            let z = frame.rotation * s.axis.into_inner();
            let p = frame.translation.vector;
            let lin = z.cross(&(pe - p));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        (f.tool, j)
    }

    /// The least margin to a limit over the joints at `q` (radians) and the joint it belongs to.
    pub fn limit_margin(&self, q: &DVector<f64>) -> (f64, usize) {
        let mut best = (f64::INFINITY, 0);
        for (i, (l, &x)) in self.limits.iter().zip(q.iter()).enumerate() {
            let m = l.margin(x);
            if m < best.0 {
                best = (m, i);
            }
        }
        best
    }
}
