//! The particle pouring scene on rapier3d.
//!
//! - The **held glass** is an open cylinder (a bottom disc and thin wall slabs) on one kinematic
//!   body. It tilts about its lip at a set angular speed to a target angle, holds, and returns
//!   upright; between pours it is lifted over the receivers' rims to the next one.
//! - **K receivers** are fixed open cylinders in a row beside it, their rims 2 cm below the lip.
//! - **Water** is N frictionless balls of density 1000 kg/m³, as in the paper, with radii uniform
//!   in r·(1 ± polydispersity) (equal balls crystallise and stop pouring). They are dropped from a
//!   loose lattice inside the glass, held by a temporary sleeve above the rim, and settled before
//!   the first pour.
//! - **Volume accounting.** The fill is defined by volume: fill × πR²H of water. The balls stand
//!   for it by count: each ball is `V_water / N`, whatever its size, so a receiver holding n balls
//!   holds `n · V_water / N`. The ball size is chosen so that the settled bed, at the packing
//!   fraction φ of a random packing ([`SceneConfig::packing`], 0.58 by default, as measured by
//!   the first probe), reaches the fill level; [`Scene::settled_packing`] reports the packing the
//!   bed actually took.
//!
//! Everything random comes from the seed; one scene runs on one thread, so the same seed gives
//! the same counts.

use barkeep_pomdp::rng::rng_for;
use barkeep_pour::geometry::Glass;
use rand::Rng;
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};
use crate::robot::{ArmFrame, Robot, RobotConfig};

/// The slowest tilt (°/s): slower pours would run for many simulated minutes.
pub const MIN_SPEED_DEG_S: f64 = 1.0;
/// The fastest tilt (°/s).
pub const MAX_SPEED_DEG_S: f64 = 3600.0;
/// The most balls a scene holds.
pub const MAX_PARTICLES: usize = 20_000;
/// The deepest tilt (degrees).
pub const MAX_ANGLE_DEG: f64 = 135.0;
/// The least fill of the held glass (a fraction): below it the balls, whose size follows the fill,
/// become so small that the scene's broad phase needs gigabytes.
pub const MIN_FILL: f64 = 0.01;
/// The most simulated seconds one pour may take.
pub const MAX_SIM_S: f64 = 600.0;

/// The scene's parameters. Lengths in cm, angles in degrees, times in s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneConfig {
    /// The held glass (default R = 3.5 cm, H = 10 cm).
    pub source: Glass,
    /// The held glass's wall thickness (cm; default 0.3).
    pub wall_cm: f64,
    /// Each receiver (default R = 4 cm, H = 10 cm).
    pub receiver: Glass,
    /// K, the receivers in a row under the lip (default 2).
    pub receivers: usize,
    /// The initial fill as a fraction of the held glass's volume (default 0.6).
    pub fill: f64,
    /// The number of balls (default 1000).
    pub particles: usize,
    /// The packing fraction the ball size is chosen for (default 0.58).
    pub packing: f64,
    /// Radii are uniform in r·(1 ± this) (default 0.2).
    pub polydispersity: f64,
    /// Tilting speed (°/s; default 30).
    pub speed_deg_s: f64,
    /// Speed of the return upright (°/s; default 60).
    pub return_speed_deg_s: f64,
    /// Time held at the target angle (s; default 1.5).
    pub hold_s: f64,
    /// Settling before the first pour (s; default 1.0).
    pub settle_s: f64,
    /// Settling after each pour, upright, before counting (s; default 0.8).
    pub after_s: f64,
    /// The physics step (s; default 1/120, with 4 solver substeps).
    pub dt: f64,
    /// Solver iterations per step (default 4).
    pub solver_iterations: usize,
    /// The seed of the ball radii and positions.
    pub seed: u64,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            source: Glass {
                radius: 3.5,
                height: 10.0,
            },
            wall_cm: 0.3,
            receiver: Glass {
                radius: 4.0,
                height: 10.0,
            },
            receivers: 2,
            fill: 0.6,
            particles: 1000,
            packing: 0.58,
            polydispersity: 0.2,
            speed_deg_s: 30.0,
            return_speed_deg_s: 60.0,
            hold_s: 1.5,
            settle_s: 1.0,
            after_s: 0.8,
            dt: 1.0 / 120.0,
            solver_iterations: 4,
            seed: 1,
        }
    }
}

impl SceneConfig {
    /// Checks every field, naming the first one out of range.
    /// Checks every field against its documented range: wall 0.05–5 cm, packing 0.05–0.74,
    /// speeds 1–3600 °/s, dt 1e-4–0.02 s, fill 0.01–1, 1–20 000 balls, 1–8 receivers, times
    /// 0–60 s, and a pour to 135° within [`MAX_SIM_S`] simulated seconds.
    pub fn validate(&self) -> Result<()> {
        let ranged = [
            ("wall_cm", self.wall_cm, 0.05, 5.0),
            ("packing", self.packing, 0.05, 0.74),
            (
                "speed_deg_s",
                self.speed_deg_s,
                MIN_SPEED_DEG_S,
                MAX_SPEED_DEG_S,
            ),
            (
                "return_speed_deg_s",
                self.return_speed_deg_s,
                MIN_SPEED_DEG_S,
                MAX_SPEED_DEG_S,
            ),
            ("dt", self.dt, 1e-4, 0.02),
        ];
        for (what, v, lo, hi) in ranged {
            if !(lo..=hi).contains(&v) {
                return Err(SimError::invalid(
                    what,
                    format!("{v:?}: expected a number in [{lo}, {hi}]"),
                ));
            }
        }
        Glass::new(self.source.radius, self.source.height)
            .map_err(|e| SimError::invalid("source", e.to_string()))?;
        Glass::new(self.receiver.radius, self.receiver.height)
            .map_err(|e| SimError::invalid("receiver", e.to_string()))?;
        if !(self.fill >= MIN_FILL && self.fill <= 1.0) {
            return Err(SimError::invalid(
                "fill",
                format!("{:?}: expected a fraction in [{MIN_FILL}, 1]", self.fill),
            ));
        }
        if !(1..=MAX_PARTICLES).contains(&self.particles) {
            return Err(SimError::invalid(
                "particles",
                format!("{}: expected 1 to {MAX_PARTICLES}", self.particles),
            ));
        }
        if !(1..=8).contains(&self.receivers) {
            return Err(SimError::invalid(
                "receivers",
                format!("{}: expected 1 to 8", self.receivers),
            ));
        }
        if !(0.0..0.5).contains(&self.polydispersity) {
            return Err(SimError::invalid(
                "polydispersity",
                format!("{}: expected [0, 0.5)", self.polydispersity),
            ));
        }
        if self.packing > 0.74 {
            return Err(SimError::invalid(
                "packing",
                format!("{}: no packing of spheres exceeds 0.74", self.packing),
            ));
        }
        for (what, v) in [
            ("hold_s", self.hold_s),
            ("settle_s", self.settle_s),
            ("after_s", self.after_s),
        ] {
            if !(0.0..=60.0).contains(&v) {
                return Err(SimError::invalid(
                    what,
                    format!("{v:?} s: expected a time in [0, 60] s"),
                ));
            }
        }
        if !(1..=32).contains(&self.solver_iterations) {
            return Err(SimError::invalid(
                "solver_iterations",
                format!("{}: expected 1 to 32", self.solver_iterations),
            ));
        }
        // the longest pour (to 135°) must end within the cap on simulated time
        let longest = MAX_ANGLE_DEG / self.speed_deg_s
            + self.hold_s
            + MAX_ANGLE_DEG / self.return_speed_deg_s
            + self.settle_s
            + self.after_s;
        if longest > MAX_SIM_S {
            return Err(SimError::invalid(
                "speed_deg_s",
                format!("a pour to 135° would take {longest:.0} simulated seconds, more than the cap of {MAX_SIM_S} s: tilt faster or hold for less"),
            ));
        }
        Ok(())
    }

    /// The water the glass holds (mL).
    pub fn water_ml(&self) -> f64 {
        self.fill * self.source.volume()
    }

    /// The mean ball radius (cm) for which N balls at the packing fraction fill the level.
    pub fn mean_radius_cm(&self) -> f64 {
        // E[r³] = r̄³·m3 for r uniform in r̄(1 ± p)
        let p = self.polydispersity;
        let m3 = if p == 0.0 {
            1.0
        } else {
            ((1.0 + p).powi(4) - (1.0 - p).powi(4)) / (8.0 * p)
        };
        let bed = self.packing * self.water_ml();
        (3.0 * bed / (4.0 * std::f64::consts::PI * self.particles as f64 * m3)).cbrt()
    }

    /// x of receiver `k`'s axis (cm), the held glass's axis at x = 0: receiver 0 stands just
    /// beside the held glass, its near wall 1 mm past the lip, so that what rolls over the lip
    /// falls into it; the others follow in a row with room for the held glass to stand and tilt
    /// between them.
    pub fn receiver_x(&self, k: usize) -> f64 {
        let lip = self.source.radius + self.wall_cm;
        let first = lip + 0.1 + RECEIVER_WALL + self.receiver.radius;
        // room for the held glass to stand between two receivers and tilt: about its lip, its
        // far bottom corner swings out to the glass's diagonal from the lip
        let diagonal = (4.0 * lip * lip + self.source.height.powi(2)).sqrt();
        let spacing = 2.0 * (self.receiver.radius + RECEIVER_WALL) + lip + diagonal + 1.0;
        first + k as f64 * spacing
    }

    /// Height of the receivers' bottoms (cm): their rims 2 cm below the lip. (Tilting about its
    /// lip the held glass only rises and swings away, so it never meets them; to reach another
    /// receiver it is lifted over them.)
    pub fn receiver_bottom(&self) -> f64 {
        self.source.height - 2.0 - self.receiver.height
    }
}

/// Where the balls are after settling.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Balls in the held glass.
    pub in_source: usize,
    /// Balls in each receiver.
    pub in_receivers: Vec<usize>,
    /// Balls anywhere else.
    pub spilled: usize,
}

impl Counts {
    /// All balls.
    pub fn total(&self) -> usize {
        self.in_source + self.in_receivers.iter().sum::<usize>() + self.spilled
    }
}

/// Which glass a ball is in (for counting and colouring).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Place {
    /// In the held glass.
    Source,
    /// In receiver k.
    Receiver(usize),
    /// Elsewhere.
    Spilled,
}

/// A snapshot for rendering: time, the held glass's pose (x offset cm, tilt °), ball centres
/// (x, y, z in cm) and, when an arm holds the glass, the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Simulated time (s).
    pub t: f64,
    /// The held glass's sideways offset (cm).
    pub offset_cm: f64,
    /// How far it is lifted (cm).
    pub lift_cm: f64,
    /// Its tilt (degrees).
    pub tilt_deg: f64,
    /// Ball centres (x, y, z), cm.
    pub balls: Vec<[f32; 3]>,
    /// The arm holding the glass, if one does.
    pub arm: Option<ArmFrame>,
}

/// The running scene.
pub struct Scene {
    config: SceneConfig,
    world: PhysicsWorld,
    glass: RigidBodyHandle,
    balls: Vec<RigidBodyHandle>,
    radii: Vec<f32>,
    time: f64,
    offset_cm: f64,
    lift_cm: f64,
    tilt_deg: f64,
    frames: Vec<Frame>,
    frame_every: Option<f64>,
    next_frame: f64,
    steps: u64,
    robot: Option<Robot>,
    receiver_at: usize,
    #[cfg(feature = "profile")]
    stages: StageTimes,
}

/// Wall seconds spent in each of rapier's stages, summed over the steps since the scene was built
/// or [`Scene::reset_stage_times`] was called (feature `profile`, which turns on rapier's timers).
#[cfg(feature = "profile")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Whole steps.
    pub step: f64,
    /// Collision detection (broad and narrow phase).
    pub collision: f64,
    /// The broad phase.
    pub broad_phase: f64,
    /// The narrow phase.
    pub narrow_phase: f64,
    /// Constraint resolution and position update.
    pub solver: f64,
    /// Keeping the solver's contact graph in step with the pairs that changed.
    pub constraints_collection: f64,
    /// Islands and sleeping.
    pub islands: f64,
    /// Solver contacts, summed over the steps (divide by `steps` for the mean per step).
    pub contacts: f64,
    /// Steps summed.
    pub steps: u64,
}

const CM: f32 = 0.01;

/// Wall slabs per glass: 16 facets (their inner faces touch the radius R, so the polygon holds
/// 1.3 % more than the cylinder); 32 facets cost twice the contacts for no change in the counts
/// beyond the seed-to-seed spread.
const WALL_SLABS: usize = 16;

/// The thickness of every glass's bottom (cm), below its inner floor.
pub(crate) const BOTTOM_CM: f64 = 1.0;

/// The receivers' wall thickness (cm).
pub(crate) const RECEIVER_WALL: f64 = 0.3;

fn v(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32 * CM, y as f32 * CM, z as f32 * CM)
}

/// Adds an open cylinder (bottom disc and wall slabs) to `body`; the glass's bottom centre at the
/// body's origin.
fn add_cup(
    world: &mut PhysicsWorld,
    body: RigidBodyHandle,
    glass: &Glass,
    wall: f64,
    bottom: bool,
    y0: f64,
    height: f64,
) {
    let n = WALL_SLABS;
    let (r, t) = (glass.radius, wall);
    let half_chord = (r + t) * (std::f64::consts::PI / n as f64).tan() * 1.05;
    let material = |b: ColliderBuilder| {
        b.friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution(0.0)
            .restitution_combine_rule(CoefficientCombineRule::Min)
    };
    for i in 0..n {
        let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
        let (c, s) = (a.cos(), a.sin());
        let centre = v((r + t / 2.0) * c, y0 + height / 2.0, (r + t / 2.0) * s);
        let slab = ColliderBuilder::cuboid(
            t as f32 / 2.0 * CM,
            height as f32 / 2.0 * CM,
            half_chord as f32 * CM,
        )
        .translation(centre)
        .rotation(Vector::new(0.0, -a as f32, 0.0));
        world
            .colliders
            .insert_with_parent(material(slab), body, &mut world.bodies);
    }
    if bottom {
        // a thick bottom: under a tilting load, big balls squeeze through a 3 mm disc
        let tb = BOTTOM_CM.max(t);
        let disc = ColliderBuilder::cylinder(tb as f32 / 2.0 * CM, (r + t) as f32 * CM)
            .translation(v(0.0, -tb / 2.0, 0.0));
        world
            .colliders
            .insert_with_parent(material(disc), body, &mut world.bodies);
    }
}

impl Scene {
    /// Builds the scene and settles the water in the held glass.
    pub fn new(config: SceneConfig) -> Result<Self> {
        Self::build(config, None)
    }

    /// Builds the scene with the glass in the hand of an arm ([`crate::robot`]), which makes
    /// every motion of it. Refused when the arm cannot hold the glass at the first receiver.
    pub fn with_robot(config: SceneConfig, robot: RobotConfig) -> Result<Self> {
        Self::build(config, Some(robot))
    }

    fn build(config: SceneConfig, robot: Option<RobotConfig>) -> Result<Self> {
        config.validate()?;
        let robot = match robot {
            Some(r) => Some(Robot::new(r, &config)?),
            None => None,
        };
        let mut world = PhysicsWorld {
            gravity: Vector::new(0.0, -9.81, 0.0),
            ..Default::default()
        };
        let ip = &mut world.integration_parameters;
        ip.dt = config.dt as f32;
        ip.length_unit = 0.01;
        // stiff contacts: the default 30 Hz lets the bed sink to a third of its height
        ip.contact_softness = SpringCoefficients::new(240.0, 10.0);
        ip.static_contact_softness = SpringCoefficients::new(480.0, 10.0);
        ip.num_solver_iterations = config.solver_iterations;
        let glass = world
            .bodies
            .insert(RigidBodyBuilder::kinematic_position_based());
        add_cup(
            &mut world,
            glass,
            &config.source,
            config.wall_cm,
            true,
            0.0,
            config.source.height,
        );
        for k in 0..config.receivers {
            let body = world.bodies.insert(RigidBodyBuilder::fixed().translation(v(
                config.receiver_x(k),
                config.receiver_bottom(),
                0.0,
            )));
            add_cup(
                &mut world,
                body,
                &config.receiver,
                RECEIVER_WALL,
                true,
                0.0,
                config.receiver.height,
            );
        }
        // a sleeve above the rim holds the loose lattice while it settles
        let sleeve_h = 2.5 * config.source.height;
        let sleeve = world.bodies.insert(RigidBodyBuilder::fixed());
        add_cup(
            &mut world,
            sleeve,
            &config.source,
            config.wall_cm,
            false,
            config.source.height,
            sleeve_h,
        );
        // balls on a jittered lattice
        let mut rng = rng_for(config.seed, 0x5CE);
        let r_mean = config.mean_radius_cm();
        let p = config.polydispersity;
        let r_max = r_mean * (1.0 + p);
        let spacing = 2.0 * r_max * 1.02;
        let reach = config.source.radius - r_max * 1.01;
        if reach <= 0.0 {
            return Err(SimError::invalid(
                "particles",
                "too few: a ball would not fit in the glass",
            ));
        }
        let mut sites = Vec::new();
        let per_layer: Vec<(f64, f64)> = {
            let m = (reach / spacing).floor() as i64;
            let mut v = Vec::new();
            for i in -m..=m {
                for j in -m..=m {
                    let (x, z) = (i as f64 * spacing, j as f64 * spacing);
                    if (x * x + z * z).sqrt() <= reach {
                        v.push((x, z));
                    }
                }
            }
            v
        };
        if per_layer.is_empty() {
            return Err(SimError::invalid(
                "particles",
                "too few: the balls are wider than the glass",
            ));
        }
        let mut layer = 0;
        while sites.len() < config.particles {
            let y = r_max * 1.01 + layer as f64 * spacing;
            if y > config.source.height + sleeve_h - r_max {
                return Err(SimError::invalid(
                    "particles",
                    "too many to stack in the glass and its sleeve",
                ));
            }
            let shift = if layer % 2 == 1 { spacing / 2.0 } else { 0.0 };
            for &(x, z) in &per_layer {
                let (x, z) = (x + shift * 0.5, z + shift * 0.5);
                if (x * x + z * z).sqrt() <= reach && sites.len() < config.particles {
                    sites.push((x, y, z));
                }
            }
            layer += 1;
        }
        let mut balls = Vec::with_capacity(config.particles);
        let mut radii = Vec::with_capacity(config.particles);
        for &(x, y, z) in &sites {
            let r = r_mean * (1.0 + p * (2.0 * rng.random::<f64>() - 1.0));
            let jitter = 0.01 * spacing;
            let pos = v(
                x + jitter * (rng.random::<f64>() - 0.5),
                y,
                z + jitter * (rng.random::<f64>() - 0.5),
            );
            let body = world
                .bodies
                .insert(RigidBodyBuilder::dynamic().translation(pos));
            let c = ColliderBuilder::ball(r as f32 * CM)
                .density(1000.0)
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(0.0)
                .restitution_combine_rule(CoefficientCombineRule::Min);
            world
                .colliders
                .insert_with_parent(c, body, &mut world.bodies);
            balls.push(body);
            radii.push(r as f32);
        }
        let mut scene = Scene {
            config,
            world,
            glass,
            balls,
            radii,
            time: 0.0,
            offset_cm: 0.0,
            lift_cm: 0.0,
            tilt_deg: 0.0,
            frames: Vec::new(),
            frame_every: None,
            next_frame: 0.0,
            steps: 0,
            robot,
            receiver_at: 0,
            #[cfg(feature = "profile")]
            stages: StageTimes::default(),
        };
        scene.run_for(scene.config.settle_s);
        let w = &mut scene.world;
        w.bodies.remove(
            sleeve,
            &mut w.islands,
            &mut w.colliders,
            &mut w.impulse_joints,
            &mut w.multibody_joints,
            &mut w.soft_bodies,
            true,
        );
        scene.run_for(0.3);
        Ok(scene)
    }

    /// The configuration.
    pub fn config(&self) -> &SceneConfig {
        &self.config
    }

    /// Simulated time so far (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Physics steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time spent in each of rapier's stages so far (feature `profile`).
    #[cfg(feature = "profile")]
    pub fn stage_times(&self) -> StageTimes {
        self.stages
    }

    /// Starts the stage timers from zero (feature `profile`).
    #[cfg(feature = "profile")]
    pub fn reset_stage_times(&mut self) {
        self.stages = StageTimes::default();
    }

    /// Records a frame every `every` simulated seconds from now on (None: stop).
    pub fn record_frames(&mut self, every: Option<f64>) {
        self.frame_every = every;
        self.next_frame = self.time;
    }

    /// The frames recorded so far.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// Ball radii (cm).
    pub fn radii(&self) -> &[f32] {
        &self.radii
    }

    /// The water each ball stands for (mL).
    pub fn ml_per_ball(&self) -> f64 {
        self.config.water_ml() / self.config.particles as f64
    }

    fn glass_pose(&self, offset_cm: f64, lift_cm: f64, tilt_deg: f64) -> Pose {
        // rotate about the lip (x = R + wall, y = H) so that the top goes toward +x
        let c = &self.config;
        let pivot = v(
            offset_cm + c.source.radius + c.wall_cm,
            lift_cm + c.source.height,
            0.0,
        );
        let rot = Rotation::from_rotation_z(-(tilt_deg.to_radians() as f32));
        let origin = v(offset_cm, lift_cm, 0.0);
        Pose::from_parts(pivot + rot * (origin - pivot), rot)
    }

    fn step(&mut self) {
        let mut pose = self.glass_pose(self.offset_cm, self.lift_cm, self.tilt_deg);
        if let Some(robot) = &mut self.robot {
            // the glass is where the hand is: the desired pose and the arm's tracking error
            let desired =
                crate::robot::glass_pose(&self.config, self.offset_cm, self.lift_cm, self.tilt_deg);
            let e = robot.track(&desired);
            if e != ::nalgebra::Isometry3::identity() {
                let (t, r) = (e.translation.vector, e.rotation);
                pose *= Pose::from_parts(
                    Vector::new(t.x as f32, t.y as f32, t.z as f32),
                    Rotation::from_xyzw(r.i as f32, r.j as f32, r.k as f32, r.w as f32),
                );
            }
        }
        self.world.bodies[self.glass].set_next_kinematic_position(pose);
        #[cfg(feature = "profile")]
        self.world.physics_pipeline.counters.enable();
        self.world.step();
        #[cfg(feature = "profile")]
        {
            let c = &self.world.physics_pipeline.counters;
            let st = &mut self.stages;
            st.step += c.step_time_ms() / 1e3;
            st.collision += c.stages.collision_detection_time.time_ms() / 1e3;
            st.broad_phase += c.cd.broad_phase_time.time_ms() / 1e3;
            st.narrow_phase += c.cd.narrow_phase_time.time_ms() / 1e3;
            st.solver += c.stages.solver_time.time_ms() / 1e3;
            st.constraints_collection +=
                c.stages.island_constraints_collection_time.time_ms() / 1e3;
            st.islands += c.stages.island_construction_time.time_ms() / 1e3;
            st.contacts += c.solver.ncontacts as f64;
            st.steps += 1;
        }
        self.time += self.config.dt;
        self.steps += 1;
        if let Some(every) = self.frame_every {
            if self.time >= self.next_frame {
                self.next_frame += every;
                self.frames.push(self.frame());
            }
        }
    }

    fn frame(&self) -> Frame {
        Frame {
            t: self.time,
            offset_cm: self.offset_cm,
            lift_cm: self.lift_cm,
            tilt_deg: self.tilt_deg,
            balls: self
                .balls
                .iter()
                .map(|&h| {
                    let p = self.world.bodies[h].translation();
                    [p.x / CM, p.y / CM, p.z / CM]
                })
                .collect(),
            arm: self.robot.as_ref().map(Robot::frame),
        }
    }

    /// Steps for `seconds` with the held glass still.
    pub fn run_for(&mut self, seconds: f64) {
        let n = (seconds / self.config.dt).round() as u64;
        for _ in 0..n {
            self.step();
        }
    }

    /// Moves the upright held glass to pour into receiver `k`: lifted over the rims, across and
    /// down, each leg accelerating and braking smoothly (peak 15 cm/s). With an arm, each leg is
    /// planned (refused if out of reach or colliding) and, under its limits, time-scaled.
    pub fn move_over(&mut self, k: usize) -> Result<()> {
        if k >= self.config.receivers {
            return Err(SimError::invalid(
                "receiver",
                format!("{k}: the scene has {} receivers", self.config.receivers),
            ));
        }
        let target = self.config.receiver_x(k) - self.config.receiver_x(0);
        if (self.offset_cm - target).abs() <= 1e-9 {
            return Ok(());
        }
        // up over the receivers' rims, across, and down again, each leg with a smooth
        // (cosine) velocity profile: a step in speed would throw balls over the far rim
        let clear = self.config.receiver_bottom() + self.config.receiver.height + 1.0;
        let legs = [(clear, false), (target, true), (0.0, false)];
        // every leg is planned before the glass moves
        let mut planned = Vec::new();
        let mut nominal_s = 0.0;
        let (mut offset, mut lift) = (self.offset_cm, self.lift_cm);
        for (goal, sideways) in legs {
            let start = if sideways { offset } else { lift };
            // the free glass's steps, whatever the arm's time scaling makes of them
            let (path, nominal_steps) = self.leg(start, goal, sideways, offset, lift, k)?;
            nominal_s += nominal_steps as f64 * self.config.dt;
            planned.push((sideways, path));
            if sideways {
                offset = goal;
            } else {
                lift = goal;
            }
        }
        if let Some(r) = &mut self.robot {
            r.begin("transfer", k, 0.0, nominal_s);
        }
        for (sideways, path) in planned {
            for at in path {
                if sideways {
                    self.offset_cm = at;
                } else {
                    self.lift_cm = at;
                }
                self.step();
            }
        }
        self.offset_cm = target;
        self.lift_cm = 0.0;
        self.receiver_at = k;
        if let Some(r) = &mut self.robot {
            r.end();
        }
        Ok(())
    }

    /// One leg of a transfer from `start` to `goal` (cm; sideways or vertical) with the glass at
    /// `offset` and `lift`: the position at every physics step, and the free glass's number of steps.
    fn leg(
        &self,
        start: f64,
        goal: f64,
        sideways: bool,
        offset: f64,
        lift: f64,
        k: usize,
    ) -> Result<(Vec<f64>, usize)> {
        let distance = (goal - start).abs();
        // peak speed 15 cm/s: the mean speed of a cosine profile is 2/π of its peak
        let duration = (distance / (15.0 * 2.0 / std::f64::consts::PI)).max(0.3);
        let steps = (duration / self.config.dt).ceil() as usize;
        let nominal: Vec<f64> = (1..=steps)
            .map(|i| {
                let u = i as f64 / steps as f64;
                start + (goal - start) * 0.5 * (1.0 - (std::f64::consts::PI * u).cos())
            })
            .collect();
        let Some(robot) = &self.robot else {
            return Ok((nominal, steps));
        };
        if distance <= 1e-9 {
            return Ok((nominal, steps));
        }
        let n = ((distance * Robot::samples_per_unit()).ceil() as usize).max(2) + 1;
        let sign = (goal - start).signum();
        let s: Vec<f64> = (0..n)
            .map(|i| distance * i as f64 / (n - 1) as f64)
            .collect();
        let poses: Vec<_> = s
            .iter()
            .map(|&d| {
                let at = start + sign * d;
                let (o, l) = if sideways { (at, lift) } else { (offset, at) };
                crate::robot::glass_pose(&self.config, o, l, 0.0)
            })
            .collect();
        let what = format!(
            "the transfer to receiver {k} ({} leg)",
            if sideways { "sideways" } else { "vertical" }
        );
        let q = robot.plan(&what, &poses)?;
        if !robot.config().limits {
            return Ok((nominal, steps));
        }
        // the cosine profile's speed as a function of the distance covered
        let peak = distance * std::f64::consts::PI / (2.0 * steps as f64 * self.config.dt);
        let speeds: Vec<f64> = s
            .iter()
            .map(|&d| {
                let c = 1.0 - 2.0 * d / distance;
                peak * (1.0 - c * c).max(0.0).sqrt()
            })
            .collect();
        let r = robot.retime(&s, &q, &speeds)?;
        Ok((r.s.iter().map(|&d| start + sign * d).collect(), steps))
    }

    /// The tilts at every physics step from `from` to `to` degrees at `speed` °/s: constant
    /// speed for the free glass; with an arm, planned (refused if out of reach or colliding)
    /// and, under its limits, time-scaled from rest to rest.
    fn tilt_path(&self, from: f64, to: f64, speed: f64, what: &str) -> Result<Vec<f64>> {
        let step = speed * self.config.dt;
        let mut nominal = Vec::new();
        let mut t = from;
        while (to - t).abs() > 0.0 {
            t = if to > t {
                (t + step).min(to)
            } else {
                (t - step).max(to)
            };
            nominal.push(t);
        }
        let Some(robot) = &self.robot else {
            return Ok(nominal);
        };
        let span = (to - from).abs();
        if span == 0.0 {
            return Ok(nominal);
        }
        let n = ((span * Robot::samples_per_unit()).ceil() as usize).max(2) + 1;
        let sign = (to - from).signum();
        let s: Vec<f64> = (0..n).map(|i| span * i as f64 / (n - 1) as f64).collect();
        let poses: Vec<_> = s
            .iter()
            .map(|&d| {
                crate::robot::glass_pose(
                    &self.config,
                    self.offset_cm,
                    self.lift_cm,
                    from + sign * d,
                )
            })
            .collect();
        let q = robot.plan(what, &poses)?;
        if !robot.config().limits {
            return Ok(nominal);
        }
        let r = robot.retime(&s, &q, &vec![speed; n])?;
        Ok(r.s.iter().map(|&d| from + sign * d).collect())
    }

    /// One pour: tilt about the lip to `angle_deg` at the set speed, hold, return upright, and
    /// settle. Returns the counts afterwards. With an arm, the tilt and the return are planned
    /// before the glass moves: a pour out of the arm's reach is refused.
    pub fn pour(&mut self, angle_deg: f64) -> Result<Counts> {
        if !(0.0..=MAX_ANGLE_DEG).contains(&angle_deg) {
            return Err(SimError::invalid(
                "angle",
                format!("{angle_deg}°: expected 0° to {MAX_ANGLE_DEG}°"),
            ));
        }
        let c = self.config.clone();
        let what = format!(
            "the pour of {angle_deg}° into receiver {}",
            self.receiver_at
        );
        let up = self.tilt_path(self.tilt_deg, angle_deg, c.speed_deg_s, &what)?;
        let down = self.tilt_path(
            angle_deg,
            0.0,
            c.return_speed_deg_s,
            &format!("the return from {what}"),
        )?;
        if let Some(r) = &mut self.robot {
            let nominal =
                angle_deg / c.speed_deg_s + c.hold_s + angle_deg / c.return_speed_deg_s + c.after_s;
            r.begin("pour", self.receiver_at, angle_deg, nominal);
        }
        for t in up {
            self.tilt_deg = t;
            self.step();
        }
        self.run_for(c.hold_s);
        for t in down {
            self.tilt_deg = t;
            self.step();
        }
        self.run_for(c.after_s);
        if let Some(r) = &mut self.robot {
            r.end();
        }
        Ok(self.counts())
    }

    /// The arm holding the glass, if one does.
    pub fn robot(&self) -> Option<&Robot> {
        self.robot.as_ref()
    }

    /// Where ball `i` is.
    pub fn place(&self, i: usize) -> Place {
        let p = self.world.bodies[self.balls[i]].translation();
        let (x, y, z) = ((p.x / CM) as f64, (p.y / CM) as f64, (p.z / CM) as f64);
        let r = self.radii[i] as f64;
        let c = &self.config;
        // a ball counts as in a glass when its centre is within the inner radius and below the
        // rim (one perched on the rim is not in the glass, and will fall one way or the other)
        let inside = |cx: f64, y0: f64, g: &Glass| {
            let rho = ((x - cx).powi(2) + z * z).sqrt();
            rho <= g.radius && y >= y0 - r && y <= y0 + g.height + 0.5 * r
        };
        if self.tilt_deg == 0.0 && inside(self.offset_cm, self.lift_cm, &c.source) {
            return Place::Source;
        }
        for k in 0..c.receivers {
            if inside(c.receiver_x(k), c.receiver_bottom(), &c.receiver) {
                return Place::Receiver(k);
            }
        }
        Place::Spilled
    }

    /// Counts the balls in each glass (the held glass counts only when upright).
    pub fn counts(&self) -> Counts {
        let mut counts = Counts {
            in_source: 0,
            in_receivers: vec![0; self.config.receivers],
            spilled: 0,
        };
        for i in 0..self.balls.len() {
            match self.place(i) {
                Place::Source => counts.in_source += 1,
                Place::Receiver(k) => counts.in_receivers[k] += 1,
                Place::Spilled => counts.spilled += 1,
            }
        }
        counts
    }

    /// The packing fraction the settled bed in the upright held glass took: the balls' volume over
    /// the volume up to the bed's surface (the 95th percentile of the ball tops).
    pub fn settled_packing(&self) -> f64 {
        let mut tops: Vec<f64> = Vec::new();
        let mut volume = 0.0;
        for (i, &h) in self.balls.iter().enumerate() {
            if self.place(i) == Place::Source {
                let p = self.world.bodies[h].translation();
                let r = self.radii[i] as f64;
                tops.push((p.y / CM) as f64 + r);
                volume += 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            }
        }
        if tops.is_empty() {
            return 0.0;
        }
        tops.sort_by(f64::total_cmp);
        let level = tops[(tops.len() * 95 / 100).min(tops.len() - 1)];
        volume / (self.config.source.area() * level)
    }

    /// The held glass's offset (cm) and tilt (degrees) now.
    pub fn glass_state(&self) -> (f64, f64) {
        (self.offset_cm, self.tilt_deg)
    }
}
