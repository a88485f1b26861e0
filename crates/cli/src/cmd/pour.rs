//! `barkeep pour`: seeded episodes of the latent-fill pouring task with one planner, or a sweep of
//! tasks × K × sensor noise × planners with a table and a plot (`--sweep`).

use std::path::PathBuf;

use barkeep_pour::calibration::Calibration;
use barkeep_pour::latent::agents::{PlannerConfig, PlannerKind};
use barkeep_pour::latent::eval::{summary_table, Summary};
use barkeep_pour::latent::experiments::{
    run_planner, run_sweep, seed_role, RunInfo, RunReport, RunSpec, SweepSpec, REPORTING_SEED,
};
use barkeep_pour::latent::tabular::{Discretisation, Shaping};
use barkeep_pour::latent::{Scenario, Sensor, TaskKind};
use barkeep_pour::scenario::load_scenario;

use super::{json, write_output};
use crate::fail::Fail;

/// Arguments of `pour`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// match-first, equal-split or fixed-serving (default: the config's, else equal-split).
    #[arg(long)]
    pub task: Option<String>,
    /// K, the number of receivers (default: the config's, else 2).
    #[arg(long, value_name = "K")]
    pub glasses: Option<usize>,
    /// A level sensor with this σ in mm (default: the config's, else 2 mm).
    #[arg(long, value_name = "SIGMA", conflicts_with = "noise_g")]
    pub noise_mm: Option<f64>,
    /// A scale with this σ in g instead of a level sensor.
    #[arg(long, value_name = "SIGMA")]
    pub noise_g: Option<f64>,
    /// Episodes to run, 1 to 10^6 (default 500; --sweep: 500, and --expensive-episodes for
    /// pomcp, pomcpow, optimum and perfect-sensor).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub episodes: Option<u64>,
    /// Episodes of the expensive planners in --sweep (a search per step or a dynamic programme
    /// per episode: pomcp, pomcpow, optimum, perfect-sensor), 1 to 10^6.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub expensive_episodes: u64,
    /// optimum, perfect-sensor, prior, paper, greedy, pomcp, pomcpow, sarsop, rollout, pft,
    /// greedy-dp or pft-dp (docs/pouring.md says what each is).
    #[arg(long, default_value = "greedy")]
    pub planner: String,
    /// The first episode's seed (episode i has seed S + i). The default, 10^6, starts the
    /// reporting seeds; seeds below it are for tuning (docs/pouring.md).
    #[arg(long, default_value_t = REPORTING_SEED, value_parser = clap::value_parser!(u64).range(0..=1u64 << 62))]
    pub seed: u64,
    /// A scenario file in TOML (see docs/scenario.toml); flags override it.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Run the episodes in the rapier3d particle scene instead of the geometric model; the
    /// planners then use the pouring model calibrated from the scene (--calibration).
    #[arg(long)]
    pub sim: bool,
    /// With --sim: a PA-10-class arm holds the glass and makes every pour and transfer
    /// (docs/robot.md); a planner's angle is clipped to the deepest tilt the arm reaches over
    /// the receiver. The summary adds the arm's tracking errors and the pours it clipped.
    #[arg(long)]
    pub robot: bool,
    /// With --robot: the joint servo's bandwidth in Hz, in [0.5, 200].
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub servo_hz: f64,
    /// The pouring model calibrated from the particle scene (`barkeep calibrate` writes it).
    #[arg(long, value_name = "FILE.json")]
    pub calibration: Option<PathBuf>,
    /// Balls of water in the particle scene (--sim), 50 to 20 000; by default, and necessarily,
    /// the count the calibration was measured at (the balls' size follows their count, and the
    /// flow follows the size).
    #[arg(long, value_parser = clap::value_parser!(u64).range(50..=20_000))]
    pub sim_particles: Option<u64>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Simulations per decision, 1 to 10^8: POMCP's, POMCPOW's and PFT's (default 2000), and the
    /// rollout planner's in all, spread over its candidates in rounds of one each (by default it
    /// runs --rollouts rounds instead).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub simulations: Option<u64>,
    /// Particles of the belief, 1 to 10^6.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub particles: u64,
    /// The rollout planner's simulations per candidate action, 1 to 10^5.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub rollouts: u64,
    /// The step of POMCP's angle grid in degrees, 0.1 to 10.
    #[arg(long, value_name = "DEG", default_value_t = PlannerConfig::default().pomcp_angle_step_deg)]
    pub pomcp_angle_step: f64,
    /// The online planners (POMCP, POMCPOW, PFT, rollout): CPU seconds of search per decision,
    /// in (0, 600], instead of --simulations (the rollout planner: rounds of one simulation per
    /// candidate, at least two, instead of --rollouts). The results then depend on the machine
    /// and are not reproducible.
    #[arg(long, value_name = "S")]
    pub time_per_step: Option<f64>,
    /// The pour cost (% of the target, in [0, 1000]) that PFT and the rollout planner search
    /// with, instead of the task's 0.2; the episodes are still scored with the task's.
    #[arg(long, value_name = "COST")]
    pub plan_pour_cost: Option<f64>,
    /// The greedy rule's cautious quantile, in [0.5, 1) (see `PlannerConfig`).
    #[arg(long, default_value_t = PlannerConfig::default().cautious_quantile)]
    pub cautious_quantile: f64,
    /// The greedy rule's stop tolerance in % of the target, in (0, 20].
    #[arg(long, default_value_t = PlannerConfig::default().stop_tolerance_pct)]
    pub stop_tolerance: f64,
    /// SARSOP trials on the discretised model, 1 to 10^7.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub sarsop_iterations: u64,
    /// The discretised model SARSOP plans on.
    #[command(flatten)]
    pub tabular: TabularArgs,
    /// Sweep tasks × K = 2..6 at σ = 2 mm, and equal split also at σ = 1 and 4 mm, × every
    /// planner (the references, POMCP and POMCPOW only at 2 mm; --planner, --task, --glasses and
    /// --noise-mm are ignored), each row with --episodes (500) or --expensive-episodes (200) and
    /// more, up to 4×, while
    /// its 95 % CI is wider than a tenth of its mean; write results.json, table.md, errors.png
    /// and pareto.png to --out.
    #[arg(long)]
    pub sweep: bool,
    /// Instead of a planner's episodes, a floor under every planner's expected mean error
    /// (docs/pouring.md). Match-first: its information floor on the same episodes, since nothing
    /// after the given pour tells more about what receiver 0 got (uses --glasses, --episodes,
    /// --seed and --particles). Equal split and fixed serving: the onset floor, from what the
    /// first receiver's readings can ever tell about V0 (uses --glasses and --floor-cells; no
    /// episodes).
    #[arg(long, conflicts_with_all = ["sweep", "sim"])]
    pub floor: bool,
    /// The onset floor's V0 cells, 8 to 2000 (it also reports the floor on half as many).
    #[arg(long, default_value_t = barkeep_pour::latent::onset_floor::DEFAULT_CELLS as u64,
          value_parser = clap::value_parser!(u64).range(8..=2000))]
    pub floor_cells: u64,
    /// The sweep's output folder.
    #[arg(long, default_value = "pour-out")]
    pub out: PathBuf,
    /// Go on with an interrupted sweep: keep the rows of --out/results.json that have the same
    /// first seed and run the rest (results.json is rewritten after every row).
    #[arg(long)]
    pub resume: bool,
}

/// The resolution and form of the discretised pouring model (`pour --planner sarsop`, `gen pour`).
#[derive(clap::Args, Debug, Clone)]
pub struct TabularArgs {
    /// Cells of the target (V0 or first pour), of the held glass's volume and of a receiver's
    /// content, each 1 to 1000 (at least 2 for volume and content).
    #[arg(long, value_name = "T,V,C", value_delimiter = ',',
          value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub tabular_cells: Option<Vec<u64>>,
    /// The step of the tabular angle grid in degrees, 0.5 to 45.
    #[arg(long, value_name = "DEG")]
    pub tabular_angle_step: Option<f64>,
    /// Pours per receiver counted in the state, 0 to 100 (0: not counted).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100))]
    pub tabular_pour_cap: Option<u64>,
    /// How rewards are paid: error-decrease or potential.
    #[arg(long, value_name = "SHAPING")]
    pub tabular_shaping: Option<String>,
}

impl TabularArgs {
    /// The discretisation these flags ask for (the default where they are silent).
    pub fn discretisation(&self) -> Result<Discretisation, Fail> {
        let mut d = Discretisation::default();
        if let Some(c) = &self.tabular_cells {
            let [t, v, c] = c.as_slice() else {
                return Err(Fail::input(format!(
                    "--tabular-cells: expected three numbers T,V,C, got {}",
                    c.len()
                )));
            };
            (d.target_cells, d.volume_cells, d.content_cells) =
                (*t as usize, *v as usize, *c as usize);
        }
        if let Some(a) = self.tabular_angle_step {
            d.angle_step_deg = a;
        }
        if let Some(p) = self.tabular_pour_cap {
            d.pour_cap = p as usize;
        }
        if let Some(s) = &self.tabular_shaping {
            d.shaping = Shaping::from_name(s).map_err(pour_err)?;
        }
        Ok(d)
    }
}

fn pour_err(e: barkeep_pour::PourError) -> Fail {
    Fail::pour(e)
}

/// The scenario from the config file and the flags, and the calibration it took its model from
/// (read once).
fn scenario(a: &Args) -> Result<(Scenario, Option<Calibration>), Fail> {
    let mut sc = match &a.config {
        Some(p) => load_scenario(p).map_err(pour_err)?,
        None => Scenario::default(),
    };
    if let Some(t) = &a.task {
        sc.task = TaskKind::from_name(t).map_err(pour_err)?;
    }
    if let Some(k) = a.glasses {
        sc.glasses = k;
    }
    if let Some(s) = a.noise_mm {
        sc.sensor = Sensor::Level { sigma_mm: s };
    }
    if let Some(s) = a.noise_g {
        sc.sensor = Sensor::Scale { sigma_g: s };
    }
    let mut calibration = None;
    if let Some(p) = &a.calibration {
        let cal = Calibration::load(p).map_err(pour_err)?;
        if cal.source != sc.source {
            return Err(Fail::input(format!(
                "{}: calibrated for a held glass of R = {} cm, H = {} cm, not the scenario's R = {} cm, H = {} cm",
                p.display(),
                cal.source.radius,
                cal.source.height,
                sc.source.radius,
                sc.source.height
            )));
        }
        sc.model = cal.model();
        if let Some(n) = a.sim_particles {
            if n as usize != cal.particles {
                return Err(Fail::input(format!(
                    "--sim-particles {n}: {} was calibrated with {} balls, and the flow depends on the ball count; leave the flag out or calibrate at {n}",
                    p.display(),
                    cal.particles
                )));
            }
        }
        calibration = Some(cal);
    }
    sc.validate().map_err(pour_err)?;
    Ok((sc, calibration))
}

fn config(a: &Args) -> Result<PlannerConfig, Fail> {
    let c = PlannerConfig {
        particles: a.particles as usize,
        simulations: a
            .simulations
            .unwrap_or(PlannerConfig::default().simulations),
        rollout_simulations: a.simulations,
        cautious_quantile: a.cautious_quantile,
        stop_tolerance_pct: a.stop_tolerance,
        rollouts: a.rollouts as usize,
        pomcp_angle_step_deg: a.pomcp_angle_step,
        time_per_step_s: a.time_per_step,
        plan_pour_cost: a.plan_pour_cost,
    };
    c.validate().map_err(pour_err)?;
    Ok(c)
}

/// The balls of a `--sim` scene: the calibration's count.
#[cfg(feature = "sim")]
fn sim_balls(a: &Args, cal: Option<&Calibration>) -> usize {
    match cal {
        Some(c) => c.particles,
        None => a.sim_particles.unwrap_or(1000) as usize,
    }
}

fn run_spec(a: &Args, cal: Option<&Calibration>) -> Result<RunSpec, Fail> {
    Ok(RunSpec {
        config: config(a)?,
        episodes: a.episodes.unwrap_or(500) as usize,
        first_seed: a.seed,
        sarsop_iterations: a.sarsop_iterations,
        discretisation: a.tabular.discretisation()?,
        relative_precision: None,
        max_episodes: a.episodes.unwrap_or(500) as usize,
        model_error_ml: model_error(a, cal),
    })
}

/// The calibration's error per pour (mL) under `--sim`: on its held-out pours, else on the
/// fitted ones; 0 in the geometric world.
fn model_error(a: &Args, cal: Option<&Calibration>) -> f64 {
    match cal {
        Some(c) if a.sim => c.held_out.unwrap_or(c.corrected).rmse_ml,
        _ => 0.0,
    }
}

/// The arms' log of a `--sim --robot` run.
#[cfg(feature = "sim")]
type Sink = barkeep_pour_sim::world::RobotSink;
/// Without the `sim` feature there is no arm.
#[cfg(not(feature = "sim"))]
type Sink = ();

/// Evaluates one planner on one scenario, in the geometric world or (`--sim`) the particle scene.
fn evaluate_one(
    sc: &Scenario,
    cal: Option<&Calibration>,
    kind: PlannerKind,
    a: &Args,
    sink: Option<&Sink>,
) -> Result<(Summary, RunInfo), Fail> {
    let spec = run_spec(a, cal)?;
    let bar = crate::progress::Progress::new(spec.episodes as u64, "episodes", a.json);
    let tick = || bar.tick();
    let out = if a.sim {
        sim_episodes(a, cal, sc, kind, &spec, sink, &tick)
    } else {
        run_planner(sc, kind, &spec, None, &tick).map_err(Fail::pour)
    };
    bar.finish();
    out
}

/// The episodes in the particle scene (`--sim`).
#[cfg(feature = "sim")]
fn sim_episodes(
    a: &Args,
    cal: Option<&Calibration>,
    sc: &Scenario,
    kind: PlannerKind,
    spec: &RunSpec,
    sink: Option<&Sink>,
    tick: &(dyn Fn() + Sync),
) -> Result<(Summary, RunInfo), Fail> {
    let robot = super::sim::robot_config(a.robot, a.servo_hz, false, None)?;
    if sc.model.overshoot == barkeep_pour::geometry::Overshoot::NONE {
        return Err(Fail::input(
            "--sim: the planners need a pouring model calibrated from the particle scene; run `barkeep calibrate` and pass --calibration calibrate-out/calibration.json",
        ));
    }
    let scene = barkeep_pour_sim::scene::SceneConfig {
        source: sc.source,
        receiver: sc.receiver,
        receivers: sc.glasses,
        particles: sim_balls(a, cal),
        ..Default::default()
    };
    let world = move |v0: f64, seed: u64| {
        let cfg = barkeep_pour_sim::scene::SceneConfig {
            seed: barkeep_pomdp::rng::mix64(seed ^ 0x5CE4E),
            ..scene.clone()
        };
        barkeep_pour_sim::world::SimWorld::boxed_with(cfg, v0, robot.clone(), sink.cloned())
    };
    run_planner(sc, kind, spec, Some(&world), tick).map_err(Fail::pour)
}

/// Without the `sim` feature there is no particle scene to pour in.
#[cfg(not(feature = "sim"))]
fn sim_episodes(
    _: &Args,
    _: Option<&Calibration>,
    _: &Scenario,
    _: PlannerKind,
    _: &RunSpec,
    _: Option<&Sink>,
    _: &(dyn Fn() + Sync),
) -> Result<(Summary, RunInfo), Fail> {
    Err(Fail::input(
        "--sim: this barkeep was built without the `sim` feature (rapier3d); rebuild it with the default features",
    ))
}

/// Runs `pour`.
pub fn run(a: Args) -> Result<(), Fail> {
    config(&a)?;
    for (flag, v, most) in [
        ("--noise-mm", a.noise_mm, 50.0),
        ("--noise-g", a.noise_g, 500.0),
    ] {
        if let Some(v) = v {
            if !(v > 0.0 && v <= most) {
                return Err(Fail::input(format!(
                    "{flag} must be a noise in (0, {most}], found {v:?}"
                )));
            }
        }
    }
    if a.robot && !a.sim {
        return Err(Fail::input(
            "--robot puts the arm in the particle scene: add --sim (and --calibration)",
        ));
    }
    if a.sweep {
        if a.sim {
            return Err(Fail::input(
                "--sweep runs in the geometric model; leave out --sim",
            ));
        }
        return sweep(&a);
    }
    let (sc, cal) = scenario(&a)?;
    if a.floor {
        return floor(&a, &sc);
    }
    let kind = PlannerKind::from_name(&a.planner).map_err(pour_err)?;
    let sink = a.robot.then(Sink::default);
    let (s, info) = evaluate_one(&sc, cal.as_ref(), kind, &a, sink.as_ref())?;
    let report = RunReport::new(&sc, kind, &run_spec(&a, cal.as_ref())?, &s, &info);
    let robot = robot_summary(sink.as_ref());
    if a.json {
        let mut v = serde_json::to_value(&report).map_err(|e| Fail::other(e.to_string()))?;
        if let (Some(r), Some(obj)) = (&robot, v.as_object_mut()) {
            obj.insert("robot".into(), r.clone());
        }
        write_output(None, json(&v).as_bytes())
    } else {
        let per: Vec<String> = s.per_glass.iter().map(|e| format!("{e:.2}")).collect();
        let text = format!(
            "{} K={} {} over {} episodes (seeds {}–{}, {}): mean error {:.2} % [{:.2}, {:.2}], p95 {:.2} %, worst {:.2} %, {:.1} pours/episode\nper receiver: [{}] %\n",
            s.task.name(),
            s.glasses,
            kind.name(),
            s.episodes,
            s.seeds[0],
            s.seeds[1],
            seed_role(s.seeds[0], s.seeds[1]),
            s.mean_error_pct,
            s.ci95[0],
            s.ci95[1],
            s.p95_error_pct,
            s.worst_error_pct,
            s.mean_pours,
            per.join(", ")
        );
        let mut text = text;
        if let Some(r) = &robot {
            text.push_str(&format!(
                "the arm: {} motions, {} of {} pours clipped to its reach; tracking error at most {:.3} mm at the lip and {:.3}°; joints at least {:.1}° from their limits\n",
                r["motions"], r["clipped_pours"], r["pours"], r["tracking_error_mm_max"].as_f64().unwrap_or(0.0), r["tracking_error_deg_max"].as_f64().unwrap_or(0.0), r["joint_limit_margin_deg_min"].as_f64().unwrap_or(0.0)
            ));
        }
        write_output(None, text.as_bytes())
    }
}

/// `pour --floor` for equal split and fixed serving: the onset floor.
fn onset_floor(a: &Args, sc: &Scenario) -> Result<(), Fail> {
    let f = barkeep_pour::latent::onset_floor::onset_floor(sc, a.floor_cells as usize)
        .map_err(Fail::pour)?;
    if a.json {
        let mut v = serde_json::to_value(&f).map_err(|e| Fail::input(e.to_string()))?;
        v["kind"] = serde_json::json!("onset");
        write_output(None, json(&v).as_bytes())
    } else {
        let text = format!(
            "{} K={} onset floor ({} tilts at the first receiver, {} V0 cells): mean error at least {:.3} % ({:.3} % on {} cells); receiver 0 at least {:.3} %, each later receiver at least {:.3} %; the readings alone never tell V0 better than τ = {:.2} mL\n",
            sc.task.name(),
            f.glasses,
            f.pours,
            f.cells,
            f.floor_pct,
            f.coarse_pct,
            f.cells / 2,
            f.first_receiver_pct,
            f.later_receiver_pct,
            f.best_tau_ml,
        );
        write_output(None, text.as_bytes())
    }
}

/// `pour --floor`: match-first's information floor, or the other tasks' onset floor.
fn floor(a: &Args, sc: &Scenario) -> Result<(), Fail> {
    if sc.task != TaskKind::MatchFirst {
        return onset_floor(a, sc);
    }
    let model = barkeep_pour::latent::LatentPour::new(sc.clone()).map_err(pour_err)?;
    let episodes = a.episodes.unwrap_or(500) as usize;
    let f = barkeep_pour::latent::floor::floor(&model, a.particles as usize, episodes, a.seed)
        .map_err(Fail::pour)?;
    let role = seed_role(f.seeds[0], f.seeds[1]);
    if a.json {
        let v = serde_json::json!({
            "task": sc.task.name(),
            "glasses": f.glasses,
            "episodes": f.episodes,
            "seeds": f.seeds,
            "seed_role": role,
            "particles": a.particles,
            "mean_bayes_risk_pct": f.mean_bayes_risk_pct,
            "bayes_risk_ci95": f.bayes_risk_ci95,
            "mean_realised_pct": f.mean_realised_pct,
            "realised_ci95": f.realised_ci95,
        });
        write_output(None, json(&v).as_bytes())
    } else {
        let text = format!(
            "match-first K={} information floor over {} episodes (seeds {}–{}, {}): Bayes risk {:.2} % [{:.2}, {:.2}]; the Bayes point's error against the truth {:.2} % [{:.2}, {:.2}]\n",
            f.glasses,
            f.episodes,
            f.seeds[0],
            f.seeds[1],
            role,
            f.mean_bayes_risk_pct,
            f.bayes_risk_ci95[0],
            f.bayes_risk_ci95[1],
            f.mean_realised_pct,
            f.realised_ci95[0],
            f.realised_ci95[1],
        );
        write_output(None, text.as_bytes())
    }
}

/// The arms' summary of a `--sim --robot` run, as JSON.
#[cfg(feature = "sim")]
fn robot_summary(sink: Option<&Sink>) -> Option<serde_json::Value> {
    let log = sink?.lock().unwrap_or_else(|p| p.into_inner()).summary();
    serde_json::to_value(log).ok()
}

/// Without the `sim` feature there is no arm.
#[cfg(not(feature = "sim"))]
fn robot_summary(_: Option<&Sink>) -> Option<serde_json::Value> {
    None
}

fn sweep(a: &Args) -> Result<(), Fail> {
    let (base, _) = scenario(a)?;
    barkeep_pomdp::io::ensure_output_dir(&a.out).map_err(Fail::pomdp)?;
    let spec = SweepSpec {
        config: config(a)?,
        episodes: a.episodes.unwrap_or(500) as usize,
        expensive_episodes: a.expensive_episodes as usize,
        first_seed: a.seed,
        sarsop_iterations: a.sarsop_iterations,
        discretisation: a.tabular.discretisation()?,
        planners: PlannerKind::ALL.to_vec(),
        relative_precision: 0.1,
    };
    let results = a.out.join("results.json");
    let done: Vec<Summary> = if a.resume && results.exists() {
        let text = barkeep_pomdp::io::read_capped(&results, 64 << 20).map_err(Fail::pomdp)?;
        serde_json::from_str(&text).map_err(|e| {
            Fail::input(format!(
                "{}:{}:{}: not a sweep's results.json: {e}",
                results.display(),
                e.line(),
                e.column()
            ))
        })?
    } else {
        Vec::new()
    };
    let mut so_far: Vec<Summary> = Vec::new();
    let mut write_err = None;
    let rows = run_sweep(&base, &spec, &done, &mut |s: &Summary, info: &RunInfo| {
        so_far.push(s.clone());
        // every finished row is on disk: an interrupted sweep loses nothing (--resume)
        let mut all = done.clone();
        all.extend(so_far.iter().cloned());
        if let Err(e) = write_output(Some(&results), json(&all).as_bytes()) {
            write_err.get_or_insert(e);
        }
        crate::out::note(format_args!(
            "{} K={} σ={} {}: {} episodes, mean {:.2} % [{:.2}, {:.2}] worst {:.2} %, {:.1} pours ({:.1} s)",
            s.task.name(),
            s.glasses,
            s.noise,
            s.planner.name(),
            s.episodes,
            s.mean_error_pct,
            s.ci95[0],
            s.ci95[1],
            s.worst_error_pct,
            s.mean_pours,
            info.wall_s
        ));
    })
    .map_err(Fail::pour)?;
    if let Some(e) = write_err {
        return Err(e);
    }
    write_output(Some(&results), json(&rows).as_bytes())?;
    write_output(
        Some(&a.out.join("table.md")),
        summary_table(&rows).as_bytes(),
    )?;
    #[cfg(feature = "plots")]
    {
        draw(&a.out.join("errors.png"), &rows, false)?;
        draw(&a.out.join("pareto.png"), &rows, true)?;
        crate::out::note(format_args!(
            "wrote results.json, table.md, errors.png and pareto.png to {}",
            a.out.display()
        ));
    }
    #[cfg(not(feature = "plots"))]
    crate::out::note(format_args!(
        "wrote results.json and table.md to {} (built without the feature `plots`: no PNGs)",
        a.out.display()
    ));
    Ok(())
}

#[cfg(feature = "plots")]
fn draw(path: &std::path::Path, rows: &[Summary], pareto: bool) -> Result<(), Fail> {
    barkeep_pour::figures::draw_atomic(path, &|p| {
        if pareto {
            barkeep_pour::figures::pour_pareto(p, rows)
        } else {
            barkeep_pour::figures::pour_errors(p, rows)
        }
    })
    .map_err(Fail::other)
}
