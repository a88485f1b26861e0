use crate::model::ExplicitPomdp;

/// The Tiger problem: a tiger hides behind the left or right door; listening costs 1 and hears
/// the right side with probability `accuracy`; opening the tiger's door costs 100, the other
/// door pays 10, and either resets the problem. Matches APPL's `Tiger.pomdp`.
#[derive(Debug, Clone, PartialEq)]
pub struct Tiger {
    /// γ (0.95 in the published model).
    pub discount: f64,
    /// The probability that listening hears the tiger's true side (0.85).
    pub accuracy: f64,
}

impl Default for Tiger {
    fn default() -> Self {
        Tiger {
            discount: 0.95,
            accuracy: 0.85,
        }
    }
}

impl ExplicitPomdp for Tiger {
    fn n_states(&self) -> usize {
        2
    }
    fn n_actions(&self) -> usize {
        3
    }
    fn n_observations(&self) -> usize {
        2
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn transition(&self, s: usize, a: usize) -> Vec<(usize, f64)> {
        if a == 0 {
            vec![(s, 1.0)]
        } else {
            vec![(0, 0.5), (1, 0.5)]
        }
    }
    fn observation(&self, a: usize, s2: usize) -> Vec<(usize, f64)> {
        if a == 0 {
            vec![(s2, self.accuracy), (1 - s2, 1.0 - self.accuracy)]
        } else {
            vec![(0, 0.5), (1, 0.5)]
        }
    }
    fn reward(&self, s: usize, a: usize, _s2: usize, _o: usize) -> f64 {
        match (a, s) {
            (0, _) => -1.0,
            (1, 0) | (2, 1) => -100.0,
            _ => 10.0,
        }
    }
    fn reward_depends_on_outcome(&self) -> bool {
        false
    }
    fn initial_belief(&self) -> Vec<(usize, f64)> {
        vec![(0, 0.5), (1, 0.5)]
    }
    fn state_name(&self, s: usize) -> Option<String> {
        Some(["tiger-left", "tiger-right"][s].into())
    }
    fn action_name(&self, a: usize) -> Option<String> {
        Some(["listen", "open-left", "open-right"][a].into())
    }
    fn observation_name(&self, o: usize) -> Option<String> {
        Some(["obs-left", "obs-right"][o].into())
    }
}
