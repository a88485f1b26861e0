use std::fmt::Debug;

use rand::Rng;

use super::Updater;
use crate::error::{PomdpError, Result};
use crate::model::ObsWeight;
use crate::rng::SimRng;

/// A weighted set of particles; the weights sum to one.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleBelief<S> {
    /// The particles (states).
    pub particles: Vec<S>,
    /// Their normalised weights.
    pub weights: Vec<f64>,
}

impl<S> ParticleBelief<S> {
    /// The effective sample size `1 / Σ w²`.
    pub fn ess(&self) -> f64 {
        1.0 / self.weights.iter().map(|w| w * w).sum::<f64>()
    }

    /// The total weight of the particles for which `f` holds.
    pub fn probability(&self, f: impl Fn(&S) -> bool) -> f64 {
        self.particles
            .iter()
            .zip(&self.weights)
            .filter(|(s, _)| f(s))
            .map(|(_, w)| w)
            .sum()
    }
}

/// A bootstrap particle filter: particles move through the model's generative step and are
/// weighted by [`ObsWeight::obs_weight`]; when the effective sample size falls below
/// `ess_fraction · n`, they are resampled with low-variance (systematic) resampling.
///
/// **Particle depletion.** When every particle gets zero weight, the filter regenerates: it draws
/// particles from the previous belief by weight, moves each through the model again, and keeps
/// those consistent with the observation, weighted by their likelihood, up to
/// `max_regeneration_tries` draws. If none is found, the update fails with
/// [`PomdpError::ParticleDepletion`] instead of returning a belief it cannot justify.
#[derive(Debug, Clone)]
pub struct ParticleFilter<'m, M> {
    model: &'m M,
    n: usize,
    ess_fraction: f64,
    max_regeneration_tries: usize,
}

impl<'m, M: ObsWeight> ParticleFilter<'m, M> {
    /// A filter with `n` particles, resampling below ESS `n / 2` and up to `50 n` regeneration
    /// tries.
    pub fn new(model: &'m M, n: usize) -> Result<Self> {
        if n == 0 {
            return Err(PomdpError::invalid("particle count", "must be at least 1"));
        }
        Ok(ParticleFilter {
            model,
            n,
            ess_fraction: 0.5,
            max_regeneration_tries: 50 * n,
        })
    }

    /// Sets the ESS fraction below which the filter resamples (in `[0, 1]`; 1 resamples always).
    pub fn with_ess_fraction(mut self, f: f64) -> Result<Self> {
        if !(0.0..=1.0).contains(&f) {
            return Err(PomdpError::invalid(
                "ESS fraction",
                format!("{f} is not in [0, 1]"),
            ));
        }
        self.ess_fraction = f;
        Ok(self)
    }

    /// Sets how many draws regeneration may make after a depletion.
    pub fn with_max_regeneration_tries(mut self, tries: usize) -> Self {
        self.max_regeneration_tries = tries;
        self
    }

    /// The number of particles.
    pub fn n_particles(&self) -> usize {
        self.n
    }
}

/// Low-variance resampling of `n` particles from `(particles, weights)` (weights normalised).
pub(crate) fn low_variance_resample<S: Clone>(
    particles: &[S],
    weights: &[f64],
    n: usize,
    rng: &mut SimRng,
) -> Vec<S> {
    let step = 1.0 / n as f64;
    let r = rng.random::<f64>() * step;
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    let mut c = weights[0];
    for m in 0..n {
        let u = r + m as f64 * step;
        while u > c && i + 1 < weights.len() {
            i += 1;
            c += weights[i];
        }
        out.push(particles[i].clone());
    }
    out
}

fn pick(weights: &[f64], u: f64) -> usize {
    let mut t = u;
    for (i, &w) in weights.iter().enumerate() {
        if t < w {
            return i;
        }
        t -= w;
    }
    weights.len() - 1
}

impl<M> Updater for ParticleFilter<'_, M>
where
    M: ObsWeight,
    M::Action: Debug,
    M::Observation: Debug,
{
    type Belief = ParticleBelief<M::State>;
    type Action = M::Action;
    type Observation = M::Observation;

    fn initial_belief(&self, rng: &mut SimRng) -> Result<Self::Belief> {
        let particles = (0..self.n).map(|_| self.model.initial_state(rng)).collect();
        Ok(ParticleBelief {
            particles,
            weights: vec![1.0 / self.n as f64; self.n],
        })
    }

    fn update(
        &self,
        b: &Self::Belief,
        a: &M::Action,
        o: &M::Observation,
        rng: &mut SimRng,
    ) -> Result<Self::Belief> {
        let mut particles = Vec::with_capacity(b.particles.len());
        let mut weights = Vec::with_capacity(b.particles.len());
        for (s, &w) in b.particles.iter().zip(&b.weights) {
            let step = self.model.step(s, a, rng);
            weights.push(w * self.model.obs_weight(s, a, &step.next_state, o));
            particles.push(step.next_state);
        }
        let mut total: f64 = weights.iter().sum();
        if total <= 0.0 || !total.is_finite() {
            // depletion: regenerate from the previous belief
            particles.clear();
            weights.clear();
            for _ in 0..self.max_regeneration_tries {
                let i = pick(&b.weights, rng.random::<f64>());
                let s = &b.particles[i];
                let step = self.model.step(s, a, rng);
                let w = self.model.obs_weight(s, a, &step.next_state, o);
                if w > 0.0 && w.is_finite() {
                    particles.push(step.next_state);
                    weights.push(w);
                    if particles.len() == self.n {
                        break;
                    }
                }
            }
            total = weights.iter().sum();
            if particles.is_empty() {
                return Err(PomdpError::ParticleDepletion {
                    action: format!("{a:?}"),
                    observation: format!("{o:?}"),
                    tries: self.max_regeneration_tries,
                });
            }
        }
        weights.iter_mut().for_each(|w| *w /= total);
        let mut belief = ParticleBelief { particles, weights };
        if belief.particles.len() != self.n || belief.ess() < self.ess_fraction * self.n as f64 {
            belief.particles =
                low_variance_resample(&belief.particles, &belief.weights, self.n, rng);
            belief.weights = vec![1.0 / self.n as f64; self.n];
        }
        Ok(belief)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::{update_belief, ExactUpdater};
    use crate::gen::Builtin;
    use crate::rng::rng_for;

    #[test]
    fn tracks_the_exact_belief_on_tiger() {
        let m = Builtin::Tiger.build().unwrap();
        let pf = ParticleFilter::new(&m, 20_000).unwrap();
        let ex = ExactUpdater::new(&m);
        let mut rng = rng_for(7, 0);
        let mut pb = pf.initial_belief(&mut rng).unwrap();
        let mut eb = ex.initial_belief(&mut rng).unwrap();
        for &o in &[0usize, 0, 1, 0] {
            pb = pf.update(&pb, &0, &o, &mut rng).unwrap();
            eb = ex.update(&eb, &0, &o, &mut rng).unwrap();
            let p_left = pb.probability(|&s| s == 0);
            assert!((p_left - eb[0]).abs() < 0.02, "{p_left} vs {}", eb[0]);
            assert!((pb.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn depletion_regenerates_or_fails_clearly() {
        let m = Builtin::RockSample(4, 4).build().unwrap();
        // one particle only, at a state where checking rock 3 from afar is noisy: both readings
        // are possible, so regeneration always succeeds
        let pf = ParticleFilter::new(&m, 50).unwrap();
        let mut rng = rng_for(1, 0);
        let b = pf.initial_belief(&mut rng).unwrap();
        let b2 = pf.update(&b, &7, &1, &mut rng).unwrap();
        assert_eq!(b2.particles.len(), 50);
        // `obad` after a move is impossible: a typed error, not a panic or a made-up belief
        let err = pf.update(&b, &0, &1, &mut rng).unwrap_err();
        assert!(matches!(err, PomdpError::ParticleDepletion { .. }), "{err}");
        // and the exact filter agrees that it is impossible
        assert!(update_belief(&m, m.initial_belief(), 0, 1, &mut Vec::new()).is_err());
    }
}
