//! Policies: alpha-vector value functions and the files they are stored in (APPL's `.policy`
//! XML, flat or factored by a model's fully observed variables; pomdp-solve's `.alpha`).

mod alpha;
mod alpha_file;
mod appl;
mod factored;
mod windowed;

pub use alpha::{AlphaVector, AlphaVectorPolicy};
pub use alpha_file::{read_alpha, write_alpha};
pub use appl::{
    read_policy, read_policy_file, read_policy_file_for, read_policy_file_named,
    read_policy_file_within, read_policy_for, read_policy_for_within, read_policy_named,
    write_factored_policy_to, write_policy, write_policy_file, write_policy_to, PolicyWriter,
};
pub use factored::{FactoredPolicy, LoadedPolicy};
pub use windowed::{WindowedPolicy, WindowedVector};

use crate::rng::SimRng;

/// Chooses an action from a belief.
pub trait Policy<B> {
    /// The action type.
    type Action;
    /// The action to take in `belief`. Randomised policies draw from `rng`.
    fn action(&mut self, belief: &B, rng: &mut SimRng) -> Self::Action;
}

impl<B, P: Policy<B> + ?Sized> Policy<B> for &mut P {
    type Action = P::Action;
    fn action(&mut self, belief: &B, rng: &mut SimRng) -> Self::Action {
        (**self).action(belief, rng)
    }
}
