//! The known-V0 optimum is a floor: on a small case no planner's objective (mean error plus the
//! cost of its pours, per receiver) is better than the optimum's beyond the 95 % confidence
//! interval of the paired difference (the same episodes, seed by seed).

use barkeep_pomdp::sim::t_quantile_975;
use barkeep_pour::latent::agents::{PlannerConfig, PlannerFactory, PlannerKind};
use barkeep_pour::latent::eval::{episode_objective as objective, evaluate, geometric_world};
use barkeep_pour::latent::{LatentPour, Scenario, TaskKind};

#[test]
fn no_planner_beats_the_known_v0_optimum() {
    for (task, k) in [(TaskKind::EqualSplit, 2), (TaskKind::MatchFirst, 3)] {
        let model = LatentPour::new(Scenario {
            task,
            glasses: k,
            ..Default::default()
        })
        .unwrap();
        let config = PlannerConfig {
            particles: 600,
            simulations: 300,
            ..Default::default()
        };
        let factory = PlannerFactory::new(&model, config, None).unwrap();
        let world = geometric_world(&model);
        let n = 80;
        // tuning seeds: nothing reported is measured here
        let seed = 500_000;
        let run = |kind| {
            evaluate(&model, &factory, kind, n, seed, &world, &|| {})
                .unwrap()
                .1
        };
        let optimum = run(PlannerKind::Optimum);
        for kind in [
            PlannerKind::PerfectSensor,
            PlannerKind::Greedy,
            PlannerKind::Prior,
            PlannerKind::Paper,
            PlannerKind::Pomcpow,
            PlannerKind::Rollout,
        ] {
            let other = run(kind);
            let d: Vec<f64> = other
                .iter()
                .zip(&optimum)
                .map(|(a, b)| objective(&model, a) - objective(&model, b))
                .collect();
            let mean = d.iter().sum::<f64>() / n as f64;
            let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let hi = mean + t_quantile_975(n - 1) * (var / n as f64).sqrt();
            assert!(
                hi >= 0.0,
                "{task:?} K={k}: {} beats the optimum by {mean:.3} (upper 95 % bound {hi:.3})",
                kind.name()
            );
        }
    }
}
