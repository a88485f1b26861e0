//! One episode of the latent-fill task, printed step by step: the held glass's fill is hidden,
//! the planner (default `greedy`; any of oracle, prior, paper, greedy, pomcp, pomcpow) sees only
//! the sensor's readings.
//!
//! `cargo run --release -p barkeep-pour --example latent_pour -- pomcpow 220`

use barkeep_pomdp::rng::rng_for;
use barkeep_pour::latent::eval::run_episode;
use barkeep_pour::latent::planners::{Planner, PlannerConfig, PlannerFactory, PlannerKind};
use barkeep_pour::latent::world::GeometricWorld;
use barkeep_pour::latent::{LatentPour, PourAction, PourObs, Scenario};

/// Prints what the planner does and sees.
struct Narrated<'a>(Box<dyn Planner + 'a>);

impl Planner for Narrated<'_> {
    fn act(&mut self, glass: usize, pours: usize) -> barkeep_pour::Result<PourAction> {
        let a = self.0.act(glass, pours)?;
        match a {
            PourAction::Tilt(t) => print!("receiver {glass}, pour {}: tilt to {t:.2}°", pours + 1),
            PourAction::Next => println!("receiver {glass}: move on"),
        }
        Ok(a)
    }
    fn observe(&mut self, a: &PourAction, o: &PourObs) -> barkeep_pour::Result<()> {
        if let PourObs::Reading(r) = o {
            println!(" → the camera reads {r:.1} mm");
        }
        self.0.observe(a, o)
    }
}

fn main() -> barkeep_pour::Result<()> {
    let mut args = std::env::args().skip(1);
    let kind = PlannerKind::from_name(&args.next().unwrap_or_else(|| "greedy".into()))?;
    let v0: f64 = args.next().and_then(|v| v.parse().ok()).unwrap_or(220.0);
    let model = LatentPour::new(Scenario {
        glasses: 3,
        ..Default::default()
    })?;
    let factory = PlannerFactory::new(&model, PlannerConfig::default(), None)?;
    println!(
        "{} into 3 receivers; the held glass secretly holds {v0} mL",
        kind.name()
    );
    let mut world = GeometricWorld::new(&model, v0, rng_for(1, 0));
    let mut planner = Narrated(factory.make(kind, v0, 2)?);
    let e = run_episode(&model, &mut world, &mut planner, &mut rng_for(3, 0))?;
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
