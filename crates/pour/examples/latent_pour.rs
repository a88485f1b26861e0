//! One episode of the latent-fill task, printed step by step: the held glass's fill is hidden,
//! the planner (default `greedy`; any of optimum, perfect-sensor, prior, paper, greedy, pomcp,
//! pomcpow) sees only the encoders' angles and the sensor's biased, noisy readings.
//!
//! `cargo run --release -p barkeep-pour --example latent_pour -- pomcpow 1000000`

use barkeep_pomdp::rng::{mix64, rng_for, SimRng};
use barkeep_pomdp::sim::{run_env_episode, Agent};
use barkeep_pour::latent::agents::{BoxedAgent, PlannerConfig, PlannerFactory, PlannerKind};
use barkeep_pour::latent::env::{EpisodeSetup, PourEnv};
use barkeep_pour::latent::world::GeometricWorld;
use barkeep_pour::latent::{LatentPour, PourAction, PourObs, Scenario};
use barkeep_pour::PourError;

/// Prints what the planner does and sees.
struct Narrated<'a>(BoxedAgent<'a>);

impl Agent<PourAction, PourObs> for Narrated<'_> {
    type Error = PourError;
    fn act(&mut self, rng: &mut SimRng) -> barkeep_pour::Result<PourAction> {
        let a = self.0.act(rng)?;
        match a {
            PourAction::Tilt(t) => print!("tilt to {t:.2}°"),
            PourAction::Next => println!("move on"),
        }
        Ok(a)
    }
    fn observe(
        &mut self,
        a: &PourAction,
        o: &PourObs,
        rng: &mut SimRng,
    ) -> barkeep_pour::Result<()> {
        match o {
            PourObs::Reading { angle, value } => {
                println!(" → reached {angle:.2}°, the camera reads {value:.1} mm")
            }
            PourObs::First {
                commanded, value, ..
            } => {
                println!(" (the given first pour at {commanded:.2}°, read {value:.1} mm)")
            }
            PourObs::Nothing => {}
        }
        self.0.observe(a, o, rng)
    }
}

fn main() -> barkeep_pour::Result<()> {
    let mut args = std::env::args().skip(1);
    let kind = PlannerKind::from_name(&args.next().unwrap_or_else(|| "greedy".into()))?;
    let seed: u64 = args
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let model = LatentPour::new(Scenario {
        glasses: 3,
        ..Default::default()
    })?;
    let factory = PlannerFactory::new(&model, PlannerConfig::default(), None)?;
    let setup = EpisodeSetup::draw(&model, seed);
    println!(
        "{} into 3 receivers; the held glass secretly holds {:.1} mL (episode seed {seed})",
        kind.name(),
        setup.v0
    );
    let world = GeometricWorld::new(&model, setup.v0);
    let mut agent = Narrated(factory.make(kind, &setup, mix64(seed))?);
    let mut env = PourEnv::new(&model, world, setup, kind.sensing());
    run_env_episode(&mut env, &mut agent, 100, &mut rng_for(seed, 3))?;
    let e = env.outcome();
    for (g, (c, t)) in e.contents.iter().zip(&e.targets).enumerate() {
        println!("receiver {g}: {c:.1} mL for a target of {t:.1} mL");
    }
    let errors: Vec<String> = e.errors_pct.iter().map(|x| format!("{x:.2}")).collect();
    println!(
        "errors: [{}] % of the target, {} pours",
        errors.join(", "),
        e.pours
    );
    Ok(())
}
