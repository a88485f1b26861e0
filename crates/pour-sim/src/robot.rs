//! The arm in the scene: a PA-10-class arm ([`barkeep_arm`]) holds the glass in its hand and
//! makes every motion of it; the held glass's body follows the pose the arm achieved.
//!
//! - **Placement.** The arm stands on the table behind the row of glasses (at −z), its base
//!   centred on the pouring positions ([`RobotConfig::base_cm`] to move it). The scene is in cm
//!   with y up; the arm's base frame has z up, its x along the scene's x.
//! - **Grasp.** The hand holds the glass rigidly on its side facing the arm, at
//!   [`RobotConfig::grasp_height`] of its height: the hand's tool frame lies on the glass's outer
//!   wall, its approach axis (z) pointing into the glass (scene +z), its x axis along the
//!   glass's axis. A tilt about the lip is then mostly a roll of the wrist, plus the translation
//!   that keeps the lip still.
//! - **Planning.** Before each motion (a tilt, its return, each leg of a transfer) the glass's
//!   path is sampled (every 0.5° or 0.5 cm), solved by inverse kinematics from the arm's current
//!   angles, and checked: every sample must converge (else the motion is refused as
//!   unreachable, before the glass moves), and the arm's links, as capsules, must clear the
//!   receivers and the table (else it is refused as a collision). With
//!   [`RobotConfig::limits`] the motion is then time-scaled ([`barkeep_arm::timing`]) so that
//!   no joint exceeds its rated speed or acceleration: a tilt starts and ends at rest and never
//!   exceeds the scene's tilting speed.
//! - **Tracking.** At every physics step the glass's desired pose is solved from the previous
//!   step's angles (damped least squares with a small null-space step away from the limits),
//!   the joints follow through the servo ([`RobotConfig::servo_hz`], or perfectly), and the
//!   glass's body is put where the hand actually is: the desired pose composed with the
//!   tracking error. Errors below the f32 resolution of the scene's poses (1e-9 m, 1e-9 rad)
//!   are taken as none, so that an arm that tracks perfectly pours exactly as the free glass.
//! - **Reported** per motion: the tracking error at the lip (mm) and in angle (degrees), the
//!   least margin of any joint to its limit, and the duration against the nominal one.
//!
//! The transfer between receivers is the scene's own path (up over the rims, across, down),
//! followed in joint space by inverse kinematics with the glass upright throughout.

use barkeep_arm::chain::Chain;
use barkeep_arm::ik::{self, IkOptions};
use barkeep_arm::servo::Servo;
use barkeep_arm::timing::{self, Retimed};
use barkeep_arm::ArmError;
use nalgebra::{DVector, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::error::{Result, SimError};
use crate::scene::SceneConfig;

/// Samples per degree of tilt and per cm of transfer when a motion is planned.
const SAMPLES_PER_UNIT: f64 = 2.0;

/// The null-space step per physics step while tracking (rad).
const TRACKING_NULL_STEP: f64 = 2e-4;

/// Below this a tracking error is not representable in the scene's f32 poses (m, rad).
const F32_RESOLUTION: f64 = 1e-9;

/// The fraction of each joint limit the time scaling uses.
const SAFETY: f64 = 0.95;

/// How the arm is set up.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotConfig {
    /// Where the arm's base stands (scene cm: x, y, z); `None` puts it on the table 70 cm
    /// behind the glasses, centred on the pouring positions.
    pub base_cm: Option<[f64; 3]>,
    /// The joint servo's bandwidth (Hz); `None` for perfect tracking.
    pub servo_hz: Option<f64>,
    /// Time-scale every motion to the joints' speed and acceleration limits.
    pub limits: bool,
    /// The grasp's height on the glass, as a fraction of its height (0.2 to 0.8).
    pub grasp_height: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            base_cm: None,
            servo_hz: Some(10.0),
            limits: true,
            grasp_height: 0.5,
        }
    }
}

impl RobotConfig {
    /// An arm that tracks perfectly: an ideal servo and no time scaling, so the glass moves as
    /// the free glass does.
    pub fn perfect() -> Self {
        RobotConfig {
            servo_hz: None,
            limits: false,
            ..RobotConfig::default()
        }
    }
}

/// What one motion of the arm did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionRecord {
    /// `pour` (tilt, hold, return and settle) or `transfer`.
    pub kind: String,
    /// The receiver poured into, or moved to.
    pub receiver: usize,
    /// The tilt (degrees; 0 for a transfer).
    pub angle_deg: f64,
    /// The largest distance of the lip from where it should be (mm).
    pub tracking_error_mm_max: f64,
    /// The largest angle between the glass's pose and the desired one (degrees).
    pub tracking_error_deg_max: f64,
    /// The least margin of any joint to its limit (degrees).
    pub joint_limit_margin_deg_min: f64,
    /// The joint nearest its limit.
    pub nearest_limit_joint: String,
    /// The motion's duration (s).
    pub duration_s: f64,
    /// The same motion's duration for the free glass (s).
    pub nominal_s: f64,
    /// The largest joint speed as a fraction of its rated speed.
    pub speed_ratio_max: f64,
}

/// The arm in one frame, for pictures: link capsules (scene cm: from, to, radius).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmFrame {
    /// The links and the hand's palm and fingers.
    pub segments: Vec<([f32; 3], [f32; 3], f32)>,
}

/// The radii of the links between successive joint origins (m): base to S2, S2 to S3 (upper
/// arm), S3 to E1, E1 to E2 (forearm), E2 to W1, W1 to the flange, the flange to the hand.
const LINK_RADII: [f64; 8] = [0.08, 0.07, 0.065, 0.06, 0.055, 0.05, 0.045, 0.04];

/// The arm holding the glass.
pub struct Robot {
    chain: Chain,
    config: RobotConfig,
    /// The arm's base in the scene (m).
    base: Isometry3<f64>,
    /// The hand's tool frame in the glass's frame.
    grasp: Isometry3<f64>,
    /// The lip in the glass's frame (m).
    lip: Point3<f64>,
    /// Obstacles: receivers as (x, z, radius, bottom, top), m; the table's height (m).
    receivers: Vec<(f64, f64, f64, f64, f64)>,
    table_y: f64,
    glass_radius: f64,
    servo: Servo,
    q_ref: DVector<f64>,
    dt: f64,
    current: Option<MotionRecord>,
    records: Vec<MotionRecord>,
    prev_ref: DVector<f64>,
}

fn to_m(p: [f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2]) * 0.01
}

/// The held glass's pose in the scene (m) at sideways offset and lift (cm) and tilt (degrees):
/// the same pose as the scene's free glass, in f64.
pub fn glass_pose(c: &SceneConfig, offset_cm: f64, lift_cm: f64, tilt_deg: f64) -> Isometry3<f64> {
    let pivot = to_m([
        offset_cm + c.source.radius + c.wall_cm,
        lift_cm + c.source.height,
        0.0,
    ]);
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -tilt_deg.to_radians());
    let origin = to_m([offset_cm, lift_cm, 0.0]);
    Isometry3::from_parts(Translation3::from(pivot + rot * (origin - pivot)), rot)
}

fn arm_err(e: ArmError) -> SimError {
    match e {
        ArmError::Invalid { what, message } => SimError::invalid(what, message),
        other => SimError::invalid("robot", other.to_string()),
    }
}

impl Robot {
    /// The built-in PA-10-class arm set up for `scene`, holding its glass upright at the first
    /// receiver. Refused when the arm cannot reach that pose.
    pub fn new(config: RobotConfig, scene: &SceneConfig) -> Result<Self> {
        let chain = Chain::pa10().map_err(arm_err)?;
        Self::with_chain(chain, config, scene)
    }

    /// [`Robot::new`] with another chain (from a URDF) whose tool frame is its hand's.
    pub fn with_chain(chain: Chain, config: RobotConfig, scene: &SceneConfig) -> Result<Self> {
        if !(0.2..=0.8).contains(&config.grasp_height) {
            return Err(SimError::invalid(
                "grasp height",
                format!(
                    "{}: expected a fraction of the glass's height in [0.2, 0.8]",
                    config.grasp_height
                ),
            ));
        }
        if let Some(hz) = config.servo_hz {
            if !(0.5..=200.0).contains(&hz) {
                return Err(SimError::invalid(
                    "servo bandwidth",
                    format!("{hz} Hz: expected 0.5 to 200 Hz"),
                ));
            }
        }
        let c = scene;
        let table = c.receiver_bottom() - crate::scene::BOTTOM_CM;
        let base_cm = config.base_cm.unwrap_or_else(|| {
            let last = c.receiver_x(c.receivers - 1) - c.receiver_x(0);
            [0.5 * last, table, -70.0]
        });
        if base_cm.iter().any(|v| !v.is_finite() || v.abs() > 500.0) {
            return Err(SimError::invalid(
                "robot base",
                format!("{base_cm:?} cm: expected finite coordinates within 5 m of the glass"),
            ));
        }
        // the arm's z up is the scene's y; its y is the scene's −z
        let base = Isometry3::from_parts(
            Translation3::from(to_m(base_cm)),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2),
        );
        let outer = c.source.radius + c.wall_cm;
        // the tool frame on the glass's outer wall facing the arm: z into the glass (+z), x
        // along the glass's axis (+y)
        let grasp = Isometry3::from_parts(
            Translation3::from(to_m([0.0, config.grasp_height * c.source.height, -outer])),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let lip = Point3::from(to_m([outer, c.source.height, 0.0]));
        let rr = c.receiver.radius + crate::scene::RECEIVER_WALL;
        let receivers = (0..c.receivers)
            .map(|k| {
                (
                    c.receiver_x(k) * 0.01,
                    0.0,
                    rr * 0.01,
                    table * 0.01,
                    (c.receiver_bottom() + c.receiver.height) * 0.01,
                )
            })
            .collect();
        let dof = chain.dof();
        let limits = chain.limits().to_vec();
        let mut robot = Robot {
            servo: Servo::ideal(DVector::zeros(dof), limits.clone()),
            q_ref: DVector::zeros(dof),
            prev_ref: DVector::zeros(dof),
            chain,
            base,
            grasp,
            lip,
            receivers,
            table_y: table * 0.01,
            glass_radius: outer * 0.01,
            dt: c.dt,
            current: None,
            records: Vec::new(),
            config,
        };
        // the first pose, solved from a posture that reaches forward and down
        let start = robot.tool_target(&glass_pose(c, 0.0, 0.0, 0.0));
        let toward = start.translation.vector;
        let mut seed = DVector::zeros(dof);
        if dof == 7 {
            seed = DVector::from_column_slice(&[
                toward.y.atan2(toward.x),
                0.6,
                0.0,
                1.2,
                0.0,
                0.8,
                0.0,
            ]);
        }
        let sol = ik::solve(&robot.chain, &start, &seed, &IkOptions::default()).map_err(|e| {
            SimError::invalid(
                "robot",
                format!("the arm cannot hold the glass at the first receiver: {e}"),
            )
        })?;
        if let Some(hit) = robot.collision(&sol.q) {
            return Err(SimError::invalid(
                "robot",
                format!("holding the glass at the first receiver the arm would collide: {hit}"),
            ));
        }
        robot.q_ref = sol.q.clone();
        robot.prev_ref = sol.q.clone();
        robot.servo = match robot.config.servo_hz {
            Some(hz) => Servo::new(hz, sol.q, limits).map_err(arm_err)?,
            None => Servo::ideal(sol.q, limits),
        };
        Ok(robot)
    }

    /// The configuration.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The joints' angles now (rad).
    pub fn q(&self) -> &DVector<f64> {
        self.servo.q()
    }

    /// The hand's target in the arm's base frame for a glass pose in the scene.
    fn tool_target(&self, glass: &Isometry3<f64>) -> Isometry3<f64> {
        self.base.inverse() * glass * self.grasp
    }

    /// The glass's pose in the scene when the arm is at `q`.
    pub fn glass_at(&self, q: &DVector<f64>) -> Isometry3<f64> {
        self.base * self.chain.forward(q) * self.grasp.inverse()
    }

    /// The arm's link capsules at `q` in the scene (m): from, to, radius.
    fn capsules(&self, q: &DVector<f64>) -> Vec<(Vector3<f64>, Vector3<f64>, f64)> {
        let f = self.chain.frames(q);
        let mut pts = vec![self.base.translation.vector];
        pts.extend(f.joints.iter().map(|j| (self.base * j).translation.vector));
        pts.push((self.base * f.tool).translation.vector);
        let mut out: Vec<_> = pts
            .windows(2)
            .enumerate()
            .filter(|(_, w)| (w[1] - w[0]).norm() > 1e-6)
            .map(|(i, w)| (w[0], w[1], LINK_RADII[i.min(LINK_RADII.len() - 1)]))
            .collect();
        // the fingers: from the palm along the glass's sides
        let tool = self.base * f.tool;
        let side = tool.rotation * Vector3::y();
        let ahead = tool.rotation * Vector3::z();
        let r = self.glass_radius;
        for sgn in [-1.0, 1.0] {
            let root = tool.translation.vector + side * (sgn * 0.8 * r);
            out.push((root, root + ahead * r, 0.008));
        }
        out
    }

    /// The first collision of the arm at `q` with a receiver or the table, if any.
    fn collision(&self, q: &DVector<f64>) -> Option<String> {
        let caps = self.capsules(q);
        // the base link stands on the table, and the fingers touch the held glass only
        for (i, (a, b, r)) in caps.iter().enumerate() {
            for k in 0..=16 {
                let p = a + (b - a) * (k as f64 / 16.0);
                if i > 0 && p.y - r < self.table_y - 1e-9 {
                    return Some(format!(
                        "link {i} reaches {:.1} cm below the table",
                        100.0 * (self.table_y - (p.y - r))
                    ));
                }
                for (n, &(x, z, rad, bottom, top)) in self.receivers.iter().enumerate() {
                    let d = ((p.x - x).powi(2) + (p.z - z).powi(2)).sqrt();
                    if d < rad + r && p.y + r > bottom && p.y - r < top {
                        return Some(format!("link {i} meets receiver {n}"));
                    }
                }
            }
        }
        None
    }

    /// Plans the glass's path `poses` (scene, m) from the arm's current reference: the joint
    /// angles at every pose. Refused as unreachable or a collision before anything moves.
    pub fn plan(&self, what: &str, poses: &[Isometry3<f64>]) -> Result<Vec<DVector<f64>>> {
        let mut q = self.q_ref.clone();
        let mut out = Vec::with_capacity(poses.len());
        for (i, p) in poses.iter().enumerate() {
            let target = self.tool_target(p);
            let sol = ik::solve(&self.chain, &target, &q, &IkOptions::tracking(TRACKING_NULL_STEP))
                .map_err(|e| {
                    SimError::invalid(
                        "robot",
                        format!(
                            "{what}: step {i} of {} is out of the arm's reach ({e}); refused before the glass moved",
                            poses.len()
                        ),
                    )
                })?;
            q = sol.q;
            if let Some(hit) = self.collision(&q) {
                return Err(SimError::invalid(
                    "robot",
                    format!(
                        "{what}: step {i} of {} would collide: {hit}; refused before the glass moved",
                        poses.len()
                    ),
                ));
            }
            out.push(q.clone());
        }
        Ok(out)
    }

    /// Time-scales a planned path: `s` its progress, `q` its angles, `nominal` the free glass's
    /// speed at each sample. The progress at every physics step.
    pub fn retime(&self, s: &[f64], q: &[DVector<f64>], nominal: &[f64]) -> Result<Retimed> {
        timing::retime(s, q, nominal, self.chain.limits(), SAFETY, self.dt).map_err(arm_err)
    }

    /// Starts the record of a motion.
    pub fn begin(&mut self, kind: &str, receiver: usize, angle_deg: f64, nominal_s: f64) {
        self.current = Some(MotionRecord {
            kind: kind.into(),
            receiver,
            angle_deg,
            tracking_error_mm_max: 0.0,
            tracking_error_deg_max: 0.0,
            joint_limit_margin_deg_min: f64::INFINITY,
            nearest_limit_joint: String::new(),
            duration_s: 0.0,
            nominal_s,
            speed_ratio_max: 0.0,
        });
    }

    /// Ends the record of the current motion.
    pub fn end(&mut self) {
        if let Some(r) = self.current.take() {
            self.records.push(r);
        }
    }

    /// The records of the motions so far.
    pub fn records(&self) -> &[MotionRecord] {
        &self.records
    }

    /// One physics step: the arm follows the glass's desired pose (scene, m). Returns the
    /// tracking error as a transform in the glass's frame (identity when it is below the
    /// scene's resolution).
    pub fn track(&mut self, desired: &Isometry3<f64>) -> Isometry3<f64> {
        let target = self.tool_target(desired);
        // an unreachable step (it was planned, so only between samples) leaves the reference
        // where it was: the error is then the arm's, and is reported
        if let Ok(sol) = ik::solve(
            &self.chain,
            &target,
            &self.q_ref,
            &IkOptions::tracking(TRACKING_NULL_STEP),
        ) {
            self.q_ref = sol.q;
        }
        self.servo.step(&self.q_ref, self.dt);
        let achieved = self.glass_at(self.servo.q());
        let e = desired.inverse() * achieved;
        let lip_err = (achieved * self.lip - desired * self.lip).norm();
        let angle = e.rotation.angle();
        let speed = (&self.q_ref - &self.prev_ref) / self.dt;
        self.prev_ref = self.q_ref.clone();
        if let Some(r) = &mut self.current {
            r.tracking_error_mm_max = r.tracking_error_mm_max.max(lip_err * 1e3);
            r.tracking_error_deg_max = r.tracking_error_deg_max.max(angle.to_degrees());
            let (m, j) = self.chain.limit_margin(self.servo.q());
            if m.to_degrees() < r.joint_limit_margin_deg_min {
                r.joint_limit_margin_deg_min = m.to_degrees();
                r.nearest_limit_joint = self.chain.joint_names()[j].clone();
            }
            r.duration_s += self.dt;
            for (v, l) in speed.iter().zip(self.chain.limits()) {
                r.speed_ratio_max = r.speed_ratio_max.max(v.abs() / l.velocity);
            }
        }
        if e.translation.vector.norm() < F32_RESOLUTION && angle < F32_RESOLUTION {
            Isometry3::identity()
        } else {
            e
        }
    }

    /// The arm now, for pictures (scene cm).
    pub fn frame(&self) -> ArmFrame {
        let cm = |v: &Vector3<f64>| {
            [
                (v.x * 100.0) as f32,
                (v.y * 100.0) as f32,
                (v.z * 100.0) as f32,
            ]
        };
        ArmFrame {
            segments: self
                .capsules(self.servo.q())
                .iter()
                .map(|(a, b, r)| (cm(a), cm(b), (r * 100.0) as f32))
                .collect(),
        }
    }

    /// The deepest tilt (degrees, to `most`, in steps of 0.5°) the arm reaches with the glass at
    /// sideways offset `offset_cm`, from its current angles: what a planner's angle is clipped
    /// to. Moves nothing.
    pub fn reach_limit(&self, c: &SceneConfig, offset_cm: f64, most: f64) -> f64 {
        let upright = glass_pose(c, offset_cm, 0.0, 0.0);
        let Ok(sol) = ik::solve(
            &self.chain,
            &self.tool_target(&upright),
            &self.q_ref,
            &IkOptions::default(),
        ) else {
            return 0.0;
        };
        let mut q = sol.q;
        let mut reached = 0.0;
        let steps = (most / 0.5).ceil() as usize;
        for i in 1..=steps {
            let a = (i as f64 * 0.5).min(most);
            let t = self.tool_target(&glass_pose(c, offset_cm, 0.0, a));
            match ik::solve(
                &self.chain,
                &t,
                &q,
                &IkOptions::tracking(TRACKING_NULL_STEP),
            ) {
                Ok(s) if self.collision(&s.q).is_none() => {
                    q = s.q;
                    reached = a;
                }
                _ => break,
            }
        }
        reached
    }

    /// Samples per degree or cm when a motion is planned.
    pub fn samples_per_unit() -> f64 {
        SAMPLES_PER_UNIT
    }
}

/// The largest tracking errors and the least joint margin over `records`.
pub fn summary(records: &[MotionRecord]) -> (f64, f64, f64) {
    records
        .iter()
        .fold((0.0_f64, 0.0_f64, f64::INFINITY), |(mm, deg, margin), r| {
            (
                mm.max(r.tracking_error_mm_max),
                deg.max(r.tracking_error_deg_max),
                margin.min(r.joint_limit_margin_deg_min),
            )
        })
}
