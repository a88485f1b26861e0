//! The reference optimum: the best policy when V0 is known and the state is seen (the reached
//! angles and what each glass holds), under the same actuator noise and the same pour budget.
//! Nothing a planner can know is missing from it, so over many episodes no planner can do
//! better on the task's objective (mean error plus the cost of its pours); the sensor adds
//! nothing once the state is seen.
//!
//! It is solved by dynamic programming over (receiver, volume held, receiver content, pours
//! used), backwards over receivers:
//! - Within receiver `k`, reached with `V_a` mL in the held glass, the state is the volume held
//!   `V` (the content is `V_a − V`) and the pours used `n`; `W(V, n)` is the best of moving on,
//!   `−error(V_a − V) + J_{k+1}(V)`, and of every tilt, `−cost + E_ξ W(V − pour(V, θ + σ_θ ξ), n+1)`;
//!   at the budget only moving on is left. The expectation over the actuator's error is 7-point
//!   Gauss–Hermite quadrature.
//! - `V` lives on a grid of step `h = max(0.25 mL, target/200)` anchored at `V_a` (linear
//!   interpolation between points); a tilt is named by the grid volume it aims to leave, for a
//!   content from `target − max(0.3·target, 10 mL)` to `target + max(0.3·target, 5 mL)` (a
//!   tilt's error depends on the angle it ends at, not on how much it pours, so aiming further
//!   short never helps). Layers of `n` are computed down from the budget and stop early once a
//!   layer equals the one above it to 1e-7 % (every lower layer would then be the same).
//! - `J_{k+1}` (the value of reaching the next receiver) is solved every 2 mL on a band of ±8 mL
//!   around that receiver's nominal arrival volume and interpolated (held at its ends outside
//!   the band).
//! - Each receiver is solved again on arrival, at the exact volume held, and each action is a
//!   one-step lookahead from the exact state.

use barkeep_pomdp::rng::SimRng;
use barkeep_pomdp::sim::Agent;

use crate::error::{PourError, Result};
use crate::geometry::Overshoot;
use crate::latent::{LatentPour, PourAction, PourObs, TaskKind};

/// 7-point Gauss–Hermite quadrature for a standard normal: (node, weight).
const GH7: [(f64, f64); 7] = [
    (-3.750_439_717_725_742, 0.000_548_268_855_972_218),
    (-2.366_759_410_734_541, 0.030_757_123_967_586_5),
    (-1.154_405_394_739_968, 0.240_123_178_605_013),
    (0.0, 0.457_142_857_142_857),
    (1.154_405_394_739_968, 0.240_123_178_605_013),
    (2.366_759_410_734_541, 0.030_757_123_967_586_5),
    (3.750_439_717_725_742, 0.000_548_268_855_972_218),
];

/// Half-width of the band of arrival volumes the next receivers are solved on (mL).
const BAND_ML: f64 = 8.0;

/// The step of that band (mL).
const BAND_STEP_ML: f64 = 2.0;

/// Two layers of pour counts this close everywhere (in % of target) are taken as equal.
const LAYER_TOLERANCE: f64 = 1e-7;

/// The contents a tilt may aim at, around the target `t` (mL): a tilt's error depends on the
/// angle it ends at, not on how much it pours, so aiming further short never helps.
fn aim_window(t: f64) -> (f64, f64) {
    ((t - (0.3 * t).max(10.0)).max(0.0), t + (0.3 * t).max(5.0))
}

/// A value over arrival volumes `lo + i·h`, interpolated linearly and held at its ends.
#[derive(Debug, Clone)]
struct Band {
    lo: f64,
    h: f64,
    values: Vec<f64>,
}

impl Band {
    fn at(&self, v: f64) -> f64 {
        let x = ((v - self.lo) / self.h).max(0.0);
        let i = x.floor() as usize;
        if i + 1 >= self.values.len() {
            return self.values[self.values.len() - 1];
        }
        let f = x - i as f64;
        self.values[i] * (1.0 - f) + self.values[i + 1] * f
    }
}

/// One receiver's values `W(V, n)` on the grid `V_j = V_a − j·h`.
#[derive(Debug, Clone)]
pub(crate) struct ReceiverDp {
    va: f64,
    h: f64,
    w: Vec<Vec<f64>>,
}

impl ReceiverDp {
    fn value(&self, n: usize, v: f64) -> f64 {
        let row = &self.w[n];
        let x = ((self.va - v) / self.h).max(0.0);
        // x ≥ 0 (NaN becomes 0), so truncation is the floor, without a libm call
        let i = x as usize;
        if i + 1 >= row.len() {
            return row[row.len() - 1];
        }
        let f = x - i as f64;
        row[i] * (1.0 - f) + row[i + 1] * f
    }
}

/// What the receivers are poured against.
#[derive(Debug, Clone)]
enum Goal {
    /// V0 and what receiver 0 got are known.
    Known { v0: f64, first_content: f64 },
    /// From receiver `glass` on, reached with `volume` held, the state is seen but the targets
    /// (equal split's V0/K, match-first's first content) are known only by a posterior that no
    /// later step changes: `targets` as (value, weight), the weights summing to 1, and their
    /// weighted `mean`. Fixed serving's target is the serving, or what is left, and needs none.
    Posterior {
        glass: usize,
        volume: f64,
        targets: Vec<(f64, f64)>,
        mean: f64,
    },
}

/// The known-V0 problem of one episode, solved; or ([`KnownV0Optimum::posterior`]) the rest of
/// an episode whose state is seen and whose targets are known by a fixed posterior.
#[derive(Debug, Clone)]
pub struct KnownV0Optimum<'m> {
    model: &'m LatentPour,
    goal: Goal,
    /// `J_k` for the receivers after the first planned one (None: not needed or not solved).
    future: Vec<Option<Band>>,
}

impl<'m> KnownV0Optimum<'m> {
    /// The problem of a glass holding `v0`; `first_content` is what receiver 0 got
    /// (match-first's target; ignored by the other tasks). Solves the bands of the receivers
    /// after the first planned one.
    pub fn new(model: &'m LatentPour, v0: f64, first_content: f64) -> Result<Self> {
        if !(v0.is_finite() && v0 > 0.0) {
            return Err(PourError::invalid("known V0", format!("{v0:?} mL")));
        }
        let first = model.scenario().first_planned_glass();
        Ok(Self::solved(
            model,
            Goal::Known { v0, first_content },
            first,
            v0,
        ))
    }

    /// The rest of an episode from receiver `glass`, reached with `volume` mL held, when the
    /// state is seen from there on (the volume held and what each receiver gets follow from the
    /// reached angles) and the targets are known only by a posterior that no later step changes:
    /// `targets` as (target in mL, weight), for equal split and match-first (fixed serving's
    /// target is the serving, or what is left, and they are not read). A receiver's error is
    /// then its expectation under that posterior, so the programme's policy is the belief
    /// MDP's optimum from there on.
    pub fn posterior(
        model: &'m LatentPour,
        glass: usize,
        volume: f64,
        targets: &[(f64, f64)],
    ) -> Result<Self> {
        let sc = model.scenario();
        if glass >= sc.glasses {
            return Err(PourError::invalid(
                "posterior optimum",
                format!("receiver {glass} of {}", sc.glasses),
            ));
        }
        if !(volume.is_finite() && volume >= 0.0) {
            return Err(PourError::invalid(
                "posterior optimum",
                format!("{volume:?} mL held"),
            ));
        }
        let total: f64 = targets.iter().map(|t| t.1).sum();
        let bad = targets
            .iter()
            .any(|&(t, w)| !(t.is_finite() && t > 0.0 && w.is_finite() && w >= 0.0));
        if sc.task != TaskKind::FixedServing && (bad || total.is_nan() || total <= 0.0) {
            return Err(PourError::invalid(
                "posterior optimum",
                "the targets need positive values and weights of positive sum",
            ));
        }
        let targets: Vec<(f64, f64)> = if sc.task == TaskKind::FixedServing {
            Vec::new()
        } else {
            targets.iter().map(|&(t, w)| (t, w / total)).collect()
        };
        let mean = targets.iter().map(|&(t, w)| t * w).sum();
        let goal = Goal::Posterior {
            glass,
            volume,
            targets,
            mean,
        };
        Ok(Self::solved(model, goal, glass, volume))
    }

    /// Solves the bands of the receivers after `first`, no arrival above `top` mL.
    fn solved(model: &'m LatentPour, goal: Goal, first: usize, top: f64) -> Self {
        let k = model.scenario().glasses;
        let mut me = KnownV0Optimum {
            model,
            goal,
            future: vec![None; k + 1],
        };
        for g in (first + 1..k).rev() {
            let nominal = me.nominal_arrival(g);
            let h = BAND_STEP_ML;
            let b = (BAND_ML / h).ceil() as usize;
            let lo = (nominal - b as f64 * h).max(0.0);
            let values = (0..=2 * b)
                .map(|i| {
                    let va = (lo + i as f64 * h).min(top);
                    let dp = me.solve_receiver(g, va);
                    dp.value(0, va)
                })
                .collect();
            me.future[g] = Some(Band { lo, h, values });
        }
        me
    }

    /// The volume held on arriving at receiver `g` if every earlier one got its target exactly.
    fn nominal_arrival(&self, g: usize) -> f64 {
        let sc = self.model.scenario();
        let k = sc.glasses as f64;
        match &self.goal {
            &Goal::Known { v0, first_content } => {
                let g = g as f64;
                match sc.task {
                    TaskKind::EqualSplit => v0 - g * v0 / k,
                    TaskKind::MatchFirst => v0 - g * first_content,
                    TaskKind::FixedServing => v0 - g * sc.serving_ml,
                }
            }
            Goal::Posterior {
                glass,
                volume,
                mean,
                ..
            } => {
                let each = match sc.task {
                    TaskKind::FixedServing => sc.serving_ml,
                    _ => *mean,
                };
                volume - g.saturating_sub(*glass) as f64 * each
            }
        }
        .max(0.0)
    }

    /// Receiver `g`'s target when reached with `va` held (under a posterior, its mean).
    fn target(&self, g: usize, va: f64) -> f64 {
        let sc = self.model.scenario();
        let _ = g;
        if sc.task == TaskKind::FixedServing {
            return sc.serving_ml.min(va);
        }
        match &self.goal {
            &Goal::Known { v0, first_content } => match sc.task {
                TaskKind::EqualSplit => v0 / sc.glasses as f64,
                _ => first_content,
            },
            Goal::Posterior { mean, .. } => *mean,
        }
    }

    /// The contents a tilt at receiver `g` (reached with `va`) may aim at: [`aim_window`] of
    /// the target, or of every target the posterior holds.
    fn window(&self, g: usize, va: f64) -> (f64, f64) {
        match &self.goal {
            Goal::Posterior { targets, .. } if !targets.is_empty() => {
                targets
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(t, _)| {
                        let (a, b) = aim_window(t);
                        (lo.min(a), hi.max(b))
                    })
            }
            _ => aim_window(self.target(g, va)),
        }
    }

    /// The error (%) of receiver `g` (reached with `va`) left holding `c`: its expectation
    /// under a posterior.
    fn error(&self, g: usize, va: f64, c: f64) -> f64 {
        let sc = self.model.scenario();
        match &self.goal {
            Goal::Posterior { targets, .. } if !targets.is_empty() => {
                targets.iter().map(|&(t, w)| w * sc.error_pct(c, t)).sum()
            }
            _ => sc.error_pct(c, self.target(g, va)),
        }
    }

    fn step(&self, target: f64) -> f64 {
        (target / 200.0).max(0.25)
    }

    /// The value of moving on from receiver `g` (reached with `va`) holding `v`.
    fn stop_value(&self, g: usize, va: f64, v: f64) -> f64 {
        let sc = self.model.scenario();
        let c = va - v;
        let err = if sc.task == TaskKind::MatchFirst && g == 0 {
            0.0
        } else {
            self.error(g, va, c)
        };
        let next = self
            .future
            .get(g + 1)
            .and_then(|b| b.as_ref())
            .map_or(0.0, |b| b.at(v));
        -err + next
    }

    /// The commanded angle that aims to leave `keep` mL in a glass holding `v`.
    fn command(&self, v: f64, keep: f64) -> f64 {
        let m = &self.model.scenario().model;
        if m.overshoot == Overshoot::NONE {
            m.glass.angle_for_capacity(keep)
        } else {
            m.angle_for(v, v - keep)
        }
    }

    /// The volumes held after a tilt commanded to `angle` from `v`, one per quadrature node.
    fn outcomes(&self, v: f64, angle: f64) -> [f64; 7] {
        let m = &self.model.scenario().model;
        let mut out = [0.0; 7];
        for (o, &(xi, _)) in out.iter_mut().zip(&GH7) {
            let reached = self.model.reached(angle, xi);
            *o = v - m.poured(v, reached).min(v).max(0.0);
        }
        out
    }

    pub(crate) fn solve_receiver(&self, g: usize, va: f64) -> ReceiverDp {
        let sc = self.model.scenario();
        let t = self.target(g, va);
        let h = self.step(t);
        let jmax = (va / h).floor() as usize;
        let (c_min, c_max) = self.window(g, va);
        let u_min = (c_min / h).floor() as usize;
        let u_max = ((c_max / h).ceil() as usize).min(jmax);
        let budget = sc.max_pours;
        let vol = |j: usize| (va - j as f64 * h).max(0.0);
        let stop: Vec<f64> = (0..=jmax).map(|j| self.stop_value(g, va, vol(j))).collect();
        // the outcomes of aiming at grid point u from grid point j: for the quasi-static model
        // they do not depend on j beyond min(V_j, ·)
        let quasi = sc.model.overshoot == Overshoot::NONE;
        let aims: Vec<[f64; 7]> = if quasi {
            (0..=u_max)
                .map(|u| {
                    let angle = self.command(va, vol(u));
                    self.outcomes(va, angle)
                })
                .collect()
        } else {
            Vec::new()
        };
        let aim_top: Vec<f64> = aims
            .iter()
            .map(|o| o.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .collect();
        // otherwise they do depend on j; they do not depend on n, so they are computed once:
        // `table[j][u − first(j)]` for the aims `u` from `first(j) = max(j + 1, u_min)`
        let first_aim = |j: usize| (j + 1).max(u_min);
        let table: Vec<Vec<[f64; 7]>> = if quasi {
            Vec::new()
        } else {
            (0..=jmax)
                .map(|j| {
                    let v = vol(j);
                    (first_aim(j)..=u_max)
                        .map(|u| self.outcomes(v, self.command(v, vol(u))))
                        .collect()
                })
                .collect()
        };
        let mut w: Vec<Vec<f64>> = vec![Vec::new(); budget + 1];
        w[budget] = stop.clone();
        let mut converged_at: Option<usize> = None;
        for n in (0..budget).rev() {
            if let Some(m) = converged_at {
                w[n] = w[m].clone();
                continue;
            }
            let above = ReceiverDp {
                va,
                h,
                w: vec![w[n + 1].clone()],
            };
            let expect = |outs: &[f64; 7]| {
                let mut e = -sc.pour_cost;
                for (x, &(_, wq)) in outs.iter().zip(&GH7) {
                    e += wq * above.value(0, *x);
                }
                e
            };
            // quasi-static: an aim's value from any volume held at or above all its outcomes,
            // where `min(V_j, ·)` changes none of them (the same sum, so the same bits)
            let free: Vec<f64> = aims.iter().map(expect).collect();
            let row: Vec<f64> = (0..=jmax)
                .map(|j| {
                    let mut best = stop[j];
                    let v = vol(j);
                    for u in first_aim(j)..=u_max {
                        let e = if !quasi {
                            expect(&table[j][u - first_aim(j)])
                        } else if aim_top[u] <= v {
                            free[u]
                        } else {
                            expect(&aims[u].map(|x| x.min(v)))
                        };
                        if e > best {
                            best = e;
                        }
                    }
                    best
                })
                .collect();
            let same = row
                .iter()
                .zip(&w[n + 1])
                .all(|(a, b)| (a - b).abs() < LAYER_TOLERANCE);
            w[n] = row;
            if same {
                converged_at = Some(n);
            }
        }
        ReceiverDp { va, h, w }
    }

    /// The best action at receiver `g` (reached with `va`), holding `v` after `n` pours, by a
    /// one-step lookahead on `dp` (that receiver's values at `va`), and its value.
    pub(crate) fn best_action(
        &self,
        dp: &ReceiverDp,
        g: usize,
        n: usize,
        v: f64,
    ) -> (PourAction, f64) {
        let sc = self.model.scenario();
        let va = dp.va;
        let stop = self.stop_value(g, va, v);
        if n >= sc.max_pours {
            return (PourAction::Next, stop);
        }
        let h = dp.h;
        let (c_min, c_max) = self.window(g, va);
        let first = (((va - v) / h).floor() as usize + 1).max((c_min / h).floor() as usize);
        let last = ((c_max / h).ceil() as usize).min((va / h).floor() as usize);
        let mut best = (PourAction::Next, stop);
        for u in first..=last {
            let keep = va - u as f64 * h;
            if keep >= v {
                continue;
            }
            let angle = self.command(v, keep);
            let mut e = -sc.pour_cost;
            for (x, &(_, wq)) in self.outcomes(v, angle).iter().zip(&GH7) {
                e += wq * dp.value(n + 1, *x);
            }
            if e > best.1 {
                best = (PourAction::Tilt(angle), e);
            }
        }
        best
    }
}

/// Where the optimum agent stands, seen exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenState {
    /// The receiver.
    pub glass: usize,
    /// Pours into it.
    pub pours: usize,
    /// The volume held on arriving at it (mL).
    pub arrival: f64,
    /// What it holds (mL).
    pub content: f64,
}

/// The known-V0 optimum as an agent; the environment shows it the exact state
/// ([`Sensing::Exact`](crate::latent::env::Sensing::Exact)).
pub struct OptimumAgent<'m> {
    model: &'m LatentPour,
    v0: f64,
    seen: SeenState,
    problem: Option<KnownV0Optimum<'m>>,
    current: Option<(usize, ReceiverDp)>,
}

impl<'m> OptimumAgent<'m> {
    /// The agent for a glass holding `v0`, at the start of the episode.
    pub fn new(model: &'m LatentPour, v0: f64) -> Result<Self> {
        let seen = SeenState {
            glass: 0,
            pours: 0,
            arrival: v0,
            content: 0.0,
        };
        Self::resume(model, v0, 0.0, seen)
    }

    /// The agent taking over mid-episode at `seen`, receiver 0 having got `first_content`.
    pub fn resume(
        model: &'m LatentPour,
        v0: f64,
        first_content: f64,
        seen: SeenState,
    ) -> Result<Self> {
        let problem = if model.scenario().task == TaskKind::MatchFirst && seen.glass == 0 {
            None
        } else {
            Some(KnownV0Optimum::new(model, v0, first_content)?)
        };
        Ok(OptimumAgent {
            model,
            v0,
            seen,
            problem,
            current: None,
        })
    }

    fn to_ml(&self, value: f64) -> f64 {
        let sc = self.model.scenario();
        sc.sensor.to_ml(&sc.receiver, value)
    }
}

impl Agent<PourAction, PourObs> for OptimumAgent<'_> {
    type Error = PourError;

    fn act(&mut self, _rng: &mut SimRng) -> Result<PourAction> {
        let Some(problem) = &self.problem else {
            // match-first's receiver 0: the rule pours, whatever is asked
            return Ok(PourAction::Next);
        };
        let s = self.seen;
        if self.current.as_ref().map(|(g, _)| *g) != Some(s.glass) {
            self.current = Some((s.glass, problem.solve_receiver(s.glass, s.arrival)));
        }
        let Some((_, dp)) = &self.current else {
            return Ok(PourAction::Next);
        };
        let v = s.arrival - s.content;
        Ok(problem.best_action(dp, s.glass, s.pours, v).0)
    }

    fn observe(&mut self, _a: &PourAction, o: &PourObs, _rng: &mut SimRng) -> Result<()> {
        match *o {
            PourObs::Reading { value, .. } => {
                self.seen.content = self.to_ml(value);
                self.seen.pours += 1;
            }
            PourObs::First { value, .. } => {
                let c0 = self.to_ml(value);
                let seen = SeenState {
                    glass: 1,
                    pours: 0,
                    arrival: self.v0 - c0,
                    content: 0.0,
                };
                *self = OptimumAgent::resume(self.model, self.v0, c0, seen)?;
            }
            PourObs::Nothing => {
                let s = &mut self.seen;
                s.arrival -= s.content;
                s.content = 0.0;
                s.glass += 1;
                s.pours = 0;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latent::Scenario;

    #[test]
    fn a_grid_volume_a_rounding_below_zero_is_an_empty_glass() {
        let model = LatentPour::new(Scenario {
            task: TaskKind::FixedServing,
            glasses: 3,
            ..Default::default()
        })
        .unwrap();
        let p = KnownV0Optimum::new(&model, 130.0, 0.0).unwrap();
        // the last grid point of a receiver reached with little left can round below zero
        assert_eq!(p.outcomes(-7.1e-15, 50.0), [-7.1e-15; 7]);
        let dp = p.solve_receiver(2, 1e-3);
        assert!(dp.value(0, 0.0).is_finite());
    }

    /// A posterior of one target is the known problem; a posterior of two is worth no more than
    /// knowing which (what the robot would gain by learning the target is never negative), and
    /// here less; a posterior that is no distribution is refused.
    #[test]
    fn a_posterior_of_one_target_is_the_known_problem_and_doubt_costs() {
        for task in [TaskKind::EqualSplit, TaskKind::FixedServing] {
            let model = crate::latent::test_model(task, 3);
            let v0 = 300.0;
            let share = v0 / 3.0;
            let known = KnownV0Optimum::new(&model, v0, 0.0).unwrap();
            let va = match task {
                TaskKind::EqualSplit => v0 - share,
                _ => v0 - model.scenario().serving_ml,
            };
            let post = KnownV0Optimum::posterior(&model, 1, va, &[(share, 3.0)]).unwrap();
            let (a, b) = (known.solve_receiver(1, va), post.solve_receiver(1, va));
            for n in [0, 1, 5] {
                for v in [va, va - 30.0, va - share] {
                    let (x, y) = (a.value(n, v), b.value(n, v));
                    assert!((x - y).abs() < 1e-9, "{task:?} n {n} v {v}: {x} {y}");
                }
            }
        }
        let model = crate::latent::test_model(TaskKind::EqualSplit, 3);
        let (lo, hi) = (90.0, 110.0);
        let va = 200.0;
        let value = |targets: &[(f64, f64)]| {
            let p = KnownV0Optimum::posterior(&model, 1, va, targets).unwrap();
            p.solve_receiver(1, va).value(0, va)
        };
        let (v_lo, v_hi) = (value(&[(lo, 1.0)]), value(&[(hi, 1.0)]));
        let v_both = value(&[(lo, 1.0), (hi, 1.0)]);
        assert!(
            v_both <= 0.5 * (v_lo + v_hi) + 1e-9,
            "{v_both} {v_lo} {v_hi}"
        );
        // and the doubt is not free: 20 mL apart, the error cannot be near zero for both
        assert!(v_both < 0.5 * (v_lo + v_hi) - 1.0, "{v_both} {v_lo} {v_hi}");
        // bad posteriors are refused
        for bad in [
            &[][..],
            &[(0.0, 1.0)][..],
            &[(100.0, f64::NAN)][..],
            &[(100.0, 0.0)][..],
        ] {
            assert!(
                KnownV0Optimum::posterior(&model, 1, va, bad).is_err(),
                "{bad:?}"
            );
        }
        assert!(KnownV0Optimum::posterior(&model, 3, va, &[(100.0, 1.0)]).is_err());
        assert!(KnownV0Optimum::posterior(&model, 1, -1.0, &[(100.0, 1.0)]).is_err());
    }

    #[test]
    fn the_optimum_pours_its_share_and_moves_on() {
        let model = LatentPour::new(Scenario::default()).unwrap();
        let p = KnownV0Optimum::new(&model, 300.0, 0.0).unwrap();
        let dp = p.solve_receiver(0, 300.0);
        let (a, value) = p.best_action(&dp, 0, 0, 300.0);
        let PourAction::Tilt(angle) = a else {
            panic!("{a:?}")
        };
        // it aims at or a little short of the 150 mL share
        let poured = model.scenario().model.poured(300.0, angle);
        assert!((135.0..=151.0).contains(&poured), "{poured}");
        assert!(value < 0.0 && value > -5.0, "{value}");
        // once there, it moves on
        let (a2, _) = p.best_action(&dp, 0, 1, 150.0);
        assert_eq!(a2, PourAction::Next);
    }
}
