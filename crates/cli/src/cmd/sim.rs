//! `barkeep pour-sim` (one pour in the particle scene, or the paper's Figure 3) and
//! `barkeep calibrate` (the sweep, the fits, a plot).

use std::path::{Path, PathBuf};
use std::time::Instant;

use barkeep_pour_sim::calibrate::{fit, load_runs, sweep, table, write_outputs, SweepConfig};
use barkeep_pour_sim::render::{write_frames, write_gif, View};
use barkeep_pour_sim::robot::{summary, MotionRecord, RobotConfig};
use barkeep_pour_sim::scene::{
    Place, Scene, SceneConfig, MAX_ANGLE_DEG, MAX_PARTICLES, MAX_SPEED_DEG_S, MIN_FILL,
    MIN_SPEED_DEG_S,
};
use serde::Serialize;

use super::{json, write_output};
use crate::fail::Fail;

/// Arguments of `pour-sim`.
#[derive(clap::Args, Debug)]
pub struct PourSimArgs {
    /// Initial fill in % of the held glass, in [1, 100].
    #[arg(long, value_name = "PCT", default_value_t = 60.0)]
    pub fill: f64,
    /// The tilt angle in degrees, in [0, 135].
    #[arg(long, value_name = "DEG", default_value_t = 70.0)]
    pub angle: f64,
    /// Tilting speed in °/s, in [1, 3600] (a pour may take at most 600 simulated seconds).
    #[arg(long, value_name = "DEG_PER_S", default_value_t = 30.0)]
    pub speed: f64,
    /// Balls of water, 1 to 20 000.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub particles: usize,
    /// Receivers in the row under the lip, 1 to 8.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub receivers: usize,
    /// The seed of the balls' sizes and positions.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write PNG frames (every 0.5 s) to DIR.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// Write an animated GIF of the whole pour.
    #[arg(long, value_name = "FILE")]
    pub gif: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Run the paper's dynamic simulation instead (docs/reproduction.md): the paper's functions
    /// fitted to the scene at fills 70, 45 and 30 %, first pours, the first receiver read by the
    /// level sensor, the second angle chosen by the paper's POMDP and poured, the failure case
    /// 7° below; writes figure3.json, figure3.md, figure3.png, and the 70 % failure case's
    /// frames and GIFs to DIR. --particles sets the balls (default 1000), --seed the seed.
    #[arg(long, value_name = "DIR")]
    pub figure3: Option<PathBuf>,
    /// For --figure3: tested first angles per fill, in [1, 50].
    #[arg(long, value_name = "N", default_value_t = 4, value_parser = clap::value_parser!(u64).range(1..=50))]
    pub first_pours: u64,
    /// For --figure3: fitting pours per fill, in [3, 50].
    #[arg(long, value_name = "N", default_value_t = 6, value_parser = clap::value_parser!(u64).range(3..=50))]
    pub fit_pours: u64,
    /// A PA-10-class arm holds the glass and makes every motion (docs/robot.md): each pour and
    /// transfer is planned before the glass moves (refused if out of reach), time-scaled to the
    /// joints' limits and tracked through a servo; reports the tracking errors.
    #[arg(long)]
    pub robot: bool,
    /// With --robot: the joint servo's bandwidth in Hz, in [0.5, 200].
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub servo_hz: f64,
    /// With --robot: an arm that tracks perfectly (an ideal servo, no time scaling), which pours
    /// exactly as the free glass.
    #[arg(long)]
    pub perfect_tracking: bool,
    /// With --robot: where the arm's base stands, x,y,z in cm (the held glass's axis at x = 0,
    /// y up, the arm behind at −z); by default on the table 70 cm behind the row, centred on the
    /// pours.
    #[arg(
        long,
        value_name = "X,Y,Z",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub robot_base: Option<Vec<f64>>,
    /// How --frames and --gif see the scene: side, perspective, or both (the perspective ones
    /// named *-perspective); by default side, and both with --robot.
    #[arg(long, value_name = "VIEW")]
    pub view: Option<String>,
}

/// The arm's set-up from the flags, if `--robot` was given.
pub fn robot_config(
    robot: bool,
    servo_hz: f64,
    perfect: bool,
    base: Option<&[f64]>,
) -> Result<Option<RobotConfig>, Fail> {
    if !robot {
        if perfect || base.is_some() {
            return Err(Fail::input(
                "--perfect-tracking and --robot-base need --robot",
            ));
        }
        return Ok(None);
    }
    if !(0.5..=200.0).contains(&servo_hz) {
        return Err(Fail::input(format!(
            "--servo-hz must be in [0.5, 200], found {servo_hz}"
        )));
    }
    let base_cm = match base {
        Some(&[x, y, z]) => {
            if [x, y, z].iter().any(|v| !v.is_finite() || v.abs() > 500.0) {
                return Err(Fail::input(format!(
                    "--robot-base: {x},{y},{z} cm: expected three finite coordinates within 500 cm"
                )));
            }
            Some([x, y, z])
        }
        Some(_) => return Err(Fail::input("--robot-base takes three numbers: X,Y,Z in cm")),
        None => None,
    };
    let mut c = if perfect {
        RobotConfig::perfect()
    } else {
        RobotConfig {
            servo_hz: Some(servo_hz),
            ..RobotConfig::default()
        }
    };
    c.base_cm = base_cm;
    Ok(Some(c))
}

/// The views asked for.
fn views(view: Option<&str>, robot: bool) -> Result<Vec<View>, Fail> {
    match view {
        None if robot => Ok(vec![View::Side, View::Perspective]),
        None | Some("side") => Ok(vec![View::Side]),
        Some("perspective") => Ok(vec![View::Perspective]),
        Some("both") => Ok(vec![View::Side, View::Perspective]),
        Some(other) => Err(Fail::input(format!(
            "--view {other:?}: expected side, perspective or both"
        ))),
    }
}

/// Where a view's pictures go: the side view at the path given, the perspective view beside it
/// with `-perspective` in its name.
fn view_path(path: &Path, view: View) -> PathBuf {
    match view {
        View::Side => path.to_path_buf(),
        View::Perspective => {
            let stem = path
                .file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
            let name = match path.extension() {
                Some(ext) => format!("{stem}-perspective.{}", ext.to_string_lossy()),
                None => format!("{stem}-perspective"),
            };
            path.with_file_name(name)
        }
    }
}

#[derive(Serialize)]
struct PourReport {
    poured_fraction: f64,
    in_source: usize,
    in_receivers: Vec<usize>,
    spilled: usize,
    particles: usize,
    poured_ml: f64,
    in_receivers_ml: Vec<f64>,
    sim_seconds: f64,
    wall_seconds: f64,
    settled_packing: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracking_error_mm_max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracking_error_deg_max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    joint_limit_margin_deg_min: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    motions: Option<Vec<MotionRecord>>,
}

fn sim_err(e: barkeep_pour_sim::SimError) -> Fail {
    Fail::sim(e)
}

fn places(scene: &Scene) -> Vec<Place> {
    (0..scene.config().particles)
        .map(|i| scene.place(i))
        .collect()
}

fn pictures(
    scene: &Scene,
    views: &[View],
    frames: Option<&Path>,
    gif: Option<&Path>,
) -> Result<(), Fail> {
    for &v in views {
        picture(
            scene,
            v,
            frames.map(|p| view_path(p, v)).as_deref(),
            gif.map(|p| view_path(p, v)).as_deref(),
        )?;
    }
    Ok(())
}

fn picture(
    scene: &Scene,
    view: View,
    frames: Option<&Path>,
    gif: Option<&Path>,
) -> Result<(), Fail> {
    let pl = places(scene);
    if let Some(dir) = frames {
        let end = scene.frames().last().map_or(0.0, |f| f.t);
        let start = scene.frames().first().map_or(0.0, |f| f.t);
        let times: Vec<f64> = (0..)
            .map(|i| start + 0.5 * i as f64)
            .take_while(|&t| t <= end + 1e-9)
            .collect();
        write_frames(
            dir,
            view,
            scene.config(),
            scene.frames(),
            &pl,
            scene.radii(),
            &times,
        )
        .map_err(sim_err)?;
    }
    if let Some(path) = gif {
        // every other recorded frame: 15 frames per simulated second
        let frames: Vec<_> = scene.frames().iter().step_by(2).cloned().collect();
        write_gif(path, view, scene.config(), &frames, &pl, scene.radii(), 67).map_err(sim_err)?;
    }
    Ok(())
}

/// Runs `pour-sim`.
pub fn pour_sim(a: PourSimArgs) -> Result<(), Fail> {
    if !(MIN_FILL * 100.0..=100.0).contains(&a.fill) {
        return Err(Fail::input(format!(
            "--fill must be a percentage in [{}, 100], found {:?}",
            MIN_FILL * 100.0,
            a.fill
        )));
    }
    let robot = robot_config(
        a.robot,
        a.servo_hz,
        a.perfect_tracking,
        a.robot_base.as_deref(),
    )?;
    let views = views(a.view.as_deref(), a.robot)?;
    // outputs that cannot be written are refused before the scene runs
    for &v in &views {
        for d in [&a.frames].into_iter().flatten() {
            barkeep_pomdp::io::check_output_dir(&view_path(d, v)).map_err(Fail::pomdp)?;
        }
        if let Some(g) = &a.gif {
            barkeep_pomdp::io::resolve_output(&view_path(g, v)).map_err(Fail::pomdp)?;
        }
    }
    if let Some(d) = &a.figure3 {
        barkeep_pomdp::io::check_output_dir(d).map_err(Fail::pomdp)?;
    }
    if let Some(dir) = &a.figure3 {
        return figure3(&a, robot.as_ref(), dir);
    }
    let config = SceneConfig {
        fill: a.fill / 100.0,
        speed_deg_s: a.speed,
        particles: a.particles,
        receivers: a.receivers,
        seed: a.seed,
        ..Default::default()
    };
    let wall = Instant::now();
    let mut scene = match &robot {
        Some(r) => Scene::with_robot(config, r.clone()),
        None => Scene::new(config),
    }
    .map_err(sim_err)?;
    let packing = scene.settled_packing();
    let want_pictures = a.frames.is_some() || a.gif.is_some();
    if want_pictures {
        scene.record_frames(Some(1.0 / 30.0));
    }
    let counts = scene.pour(a.angle).map_err(sim_err)?;
    let ml = scene.ml_per_ball();
    let motions = scene.robot().map(|r| r.records().to_vec());
    let tracked = motions.as_deref().map(summary);
    let report = PourReport {
        poured_fraction: (a.particles - counts.in_source) as f64 / a.particles as f64,
        in_source: counts.in_source,
        in_receivers: counts.in_receivers.clone(),
        spilled: counts.spilled,
        particles: a.particles,
        poured_ml: (a.particles - counts.in_source) as f64 * ml,
        in_receivers_ml: counts.in_receivers.iter().map(|&n| n as f64 * ml).collect(),
        sim_seconds: scene.time(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        settled_packing: packing,
        tracking_error_mm_max: tracked.map(|t| t.0),
        tracking_error_deg_max: tracked.map(|t| t.1),
        joint_limit_margin_deg_min: tracked.map(|t| t.2),
        motions,
    };
    pictures(&scene, &views, a.frames.as_deref(), a.gif.as_deref())?;
    let text = if a.json {
        json(&report)
    } else {
        let mut t = format!(
            "fill {} %, tilt {}° at {}°/s, {} balls: poured {:.1} % ({:.1} mL); receivers {:?}; spilled {}; {:.1} sim-s in {:.1} wall-s\n",
            a.fill, a.angle, a.speed, a.particles, 100.0 * report.poured_fraction, report.poured_ml, counts.in_receivers, counts.spilled, report.sim_seconds, report.wall_seconds
        );
        if let Some((mm, deg, margin)) = tracked {
            t.push_str(&format!(
                "the arm: tracking error at most {mm:.3} mm at the lip and {deg:.3}°; joints at least {margin:.1}° from their limits\n"
            ));
        }
        t
    };
    write_output(None, text.as_bytes())
}

/// The paper's dynamic simulation ([`barkeep_pour::paper::dynamic`]) in particle scenes, its
/// figure drawn, and the 70 % failure case's scenes rendered.
fn figure3(a: &PourSimArgs, robot: Option<&RobotConfig>, dir: &Path) -> Result<(), Fail> {
    use barkeep_pour::paper::dynamic::{self, DynamicConfig};
    barkeep_pomdp::io::ensure_output_dir(dir).map_err(Fail::pomdp)?;
    let scene = SceneConfig {
        particles: a.particles,
        speed_deg_s: a.speed,
        receivers: 2,
        ..Default::default()
    };
    let cfg = DynamicConfig {
        source: scene.source,
        receiver: scene.receiver,
        first_pours: a.first_pours as usize,
        fit_pours: a.fit_pours as usize,
        seed: a.seed,
        ..DynamicConfig::default()
    };
    cfg.validate().map_err(Fail::pour)?;
    let sink = barkeep_pour_sim::world::RobotSink::default();
    let make =
        |v0: f64, seed: u64| -> barkeep_pour::Result<Box<dyn barkeep_pour::latent::world::World>> {
            let c = SceneConfig {
                seed,
                ..scene.clone()
            };
            barkeep_pour_sim::world::SimWorld::boxed_with(
                c,
                v0,
                robot.cloned(),
                robot.map(|_| sink.clone()),
            )
        };
    let bar = crate::progress::Progress::new(cfg.pour_count() as u64, "pours", false);
    let r = dynamic::run(&cfg, &make, &|| bar.tick()).map_err(Fail::pour)?;
    bar.finish();
    let what = match robot {
        Some(_) => format!(
            "the particle scene ({} balls), the glass held by the PA-10-class arm",
            a.particles
        ),
        None => format!("the particle scene ({} balls)", a.particles),
    };
    write_output(Some(&dir.join("figure3.json")), json(&r).as_bytes())?;
    write_output(
        Some(&dir.join("figure3.md")),
        dynamic::markdown(&r, &what).as_bytes(),
    )?;
    barkeep_pour::figures::draw_atomic(&dir.join("figure3.png"), &|p| {
        barkeep_pour::figures::dynamic_errors(p, &r)
    })
    .map_err(Fail::pour)?;
    // the failure case of the first fill, rendered
    let mut rendered = String::new();
    if let Some(f) = r.failures.first() {
        let run = barkeep_pour_sim::experiments::figure3_scenes(
            &SceneConfig {
                seed: a.seed,
                ..scene.clone()
            },
            robot,
            f.fill_pct,
            f.first_angle,
            f.chosen_angle,
            f.failed_angle,
        )
        .map_err(sim_err)?;
        let views = views(a.view.as_deref(), robot.is_some())?;
        for (s, name) in [(&run.estimated, "estimated"), (&run.failed, "failed")] {
            pictures(
                s,
                &views,
                Some(&dir.join(format!("{name}_frames"))),
                Some(&dir.join(format!("{name}.gif"))),
            )?;
        }
        write_output(Some(&dir.join("scenes.json")), json(&run.figure).as_bytes())?;
        rendered = format!(
            ", and the {} % failure case's scenes (estimated.gif, failed.gif, frames, scenes.json)",
            f.fill_pct
        );
    }
    let mut text = String::new();
    if robot.is_some() {
        let log = sink.lock().unwrap_or_else(|p| p.into_inner()).summary();
        write_output(Some(&dir.join("robot.json")), json(&log).as_bytes())?;
        text.push_str(&format!(
            "the arm: {} motions ({} pours, {} clipped to its reach): tracking error at most {:.3} mm at the lip and {:.3}°; joints at least {:.1}° from their limits (robot.json)\n",
            log.motions, log.pours, log.clipped_pours, log.tracking_error_mm_max, log.tracking_error_deg_max, log.joint_limit_margin_deg_min
        ));
    }
    for row in &r.rows {
        text.push_str(&format!(
            "fill {} %, second pour by the {:?} function: mean |second − first| / first {:.1} %, worst {:.1} % ({} first pours scored, {} under 1 %)\n",
            row.fill_pct, row.reading, row.mean_error_pct, row.worst_error_pct, row.trials, row.too_small
        ));
    }
    for f in &r.failures {
        text.push_str(&format!(
            "failure case, fill {} %: chosen {:.2}°, poured at {:.2}°: error {}\n",
            f.fill_pct,
            f.chosen_angle,
            f.failed_angle,
            f.error_pct
                .map_or("not scored (first pour under 1 %)".into(), |e| format!(
                    "{e:.1} %"
                ))
        ));
    }
    text.push_str(&format!(
        "wrote figure3.json, figure3.md, figure3.png{rendered} to {}\n",
        dir.display()
    ));
    write_output(None, text.as_bytes())
}

/// Arguments of `calibrate`.
#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {
    /// The output folder (calibration.json, runs.json, calibration.md, calibration.png).
    #[arg(long, default_value = "calibrate-out")]
    pub out: PathBuf,
    /// Balls of water per run, 1 to 20 000.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub particles: usize,
    /// Fills in % (comma-separated), each in [1, 100].
    #[arg(long, value_delimiter = ',', default_values_t = [30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0])]
    pub fills: Vec<f64>,
    /// Angles in degrees (comma-separated), each in [0, 135].
    #[arg(long, value_delimiter = ',', default_values_t = [20.0, 30.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0])]
    pub angles: Vec<f64>,
    /// Tilting speeds in °/s (comma-separated), each in [1, 3600].
    #[arg(long, value_delimiter = ',', default_values_t = [30.0])]
    pub speeds: Vec<f64>,
    /// After each first pour, top up by tilting again this many degrees further
    /// (comma-separated, one top-up each, in order; each in [0, 45], 0 for none).
    #[arg(long, value_delimiter = ',', default_values_t = [10.0])]
    pub top_ups: Vec<f64>,
    /// Fills in % run at every angle but left out of the fit, for the held-out error.
    #[arg(long, value_delimiter = ',', default_values_t = [45.0, 75.0])]
    pub held_out_fills: Vec<f64>,
    /// Angles in degrees run at every fill but left out of the fit, for the held-out error.
    #[arg(long, value_delimiter = ',', default_values_t = [52.5, 72.5])]
    pub held_out_angles: Vec<f64>,
    /// The seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fit the pours of an earlier sweep (its runs.json) instead of running the scene again
    /// (--particles should be that sweep's; --fills, --angles, --speeds and --seed are unused).
    #[arg(long, value_name = "runs.json")]
    pub runs: Option<PathBuf>,
}

/// Runs `calibrate`.
pub fn calibrate(a: CalibrateArgs) -> Result<(), Fail> {
    let least = MIN_FILL * 100.0;
    for (flag, v) in [
        ("--fills", &a.fills),
        ("--held-out-fills", &a.held_out_fills),
    ] {
        if v.iter().any(|f| !(least..=100.0).contains(f)) {
            return Err(Fail::input(format!(
                "{flag}: every fill must be in [{least}, 100] %"
            )));
        }
    }
    for (flag, v) in [
        ("--angles", &a.angles),
        ("--held-out-angles", &a.held_out_angles),
    ] {
        if v.iter().any(|x| !(0.0..=MAX_ANGLE_DEG).contains(x)) {
            return Err(Fail::input(format!(
                "{flag}: every angle must be in [0, {MAX_ANGLE_DEG}]°"
            )));
        }
    }
    if a.top_ups.iter().any(|x| !(0.0..=45.0).contains(x)) {
        return Err(Fail::input(
            "--top-ups: every top-up must be in [0, 45]° further than the pour before it (0: none)",
        ));
    }
    if a.speeds
        .iter()
        .any(|x| !(MIN_SPEED_DEG_S..=MAX_SPEED_DEG_S).contains(x))
    {
        return Err(Fail::input(format!(
            "--speeds: every speed must be in [{MIN_SPEED_DEG_S}, {MAX_SPEED_DEG_S}] °/s"
        )));
    }
    if !(1..=MAX_PARTICLES).contains(&a.particles) {
        return Err(Fail::input(format!(
            "--particles must be 1 to {MAX_PARTICLES}, found {}",
            a.particles
        )));
    }
    // the fits need 4 pours (3 parameters): refused before the scene runs, not after
    let fitted = a.fills.len() * a.angles.len() * a.speeds.len();
    if a.runs.is_none() && fitted * (1 + a.top_ups.iter().filter(|x| **x > 0.0).count()) < 4 {
        return Err(Fail::input(format!(
            "--fills × --angles × --speeds give {fitted} fitted pours (with their top-ups, fewer than 4); the fits need at least 4"
        )));
    }
    // an output folder that cannot be made is refused before the sweep runs
    barkeep_pomdp::io::check_output_dir(&a.out).map_err(Fail::pomdp)?;
    let cfg = SweepConfig {
        fills: a.fills.iter().map(|f| f / 100.0).collect(),
        angles: a.angles.clone(),
        speeds: a.speeds.clone(),
        top_ups_deg: a.top_ups.iter().copied().filter(|x| *x > 0.0).collect(),
        held_out_fills: a.held_out_fills.iter().map(|f| f / 100.0).collect(),
        held_out_angles: a.held_out_angles.clone(),
        scene: SceneConfig {
            particles: a.particles,
            receivers: 1,
            seed: a.seed,
            ..Default::default()
        },
    };
    let t = Instant::now();
    let runs = match &a.runs {
        Some(path) => load_runs(path).map_err(Fail::sim)?,
        None => {
            let total = (cfg.fills.len() + cfg.held_out_fills.len())
                * (cfg.angles.len() + cfg.held_out_angles.len())
                * cfg.speeds.len();
            let bar = crate::progress::Progress::new(total as u64, "pours", false);
            let runs = sweep(&cfg, &|_, _| bar.tick()).map_err(sim_err)?;
            bar.finish();
            runs
        }
    };
    let c = fit(&cfg.scene, &runs).map_err(sim_err)?;
    let files = write_outputs(&a.out, &c, &runs).map_err(sim_err)?;
    let mut text = table(&c);
    text.push_str(&format!(
        "\n{} pours of {} balls in {:.0} s; wrote {}\n",
        runs.len(),
        a.particles,
        t.elapsed().as_secs_f64(),
        files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    write_output(None, text.as_bytes())
}
