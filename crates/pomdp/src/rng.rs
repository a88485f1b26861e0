//! Seeded randomness. Every random thing takes a generator made here from a seed; parallel work
//! draws its generator from `(seed, index)`, so results do not depend on the thread count.

use rand::SeedableRng;

/// The generator used for simulation and sampling: xoshiro256++ (fast, 256-bit state).
pub type SimRng = rand_xoshiro::Xoshiro256PlusPlus;

/// SplitMix64's finaliser: a bijective mix of 64 bits.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of stream `stream` (an episode, a particle batch, …) under `seed`.
pub fn rng_for(seed: u64, stream: u64) -> SimRng {
    SimRng::seed_from_u64(mix64(
        seed ^ mix64(stream.wrapping_add(0x0123_4567_89AB_CDEF)),
    ))
}

#[cfg(test)]
mod tests {
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = super::rng_for(1, 2).random();
        let b: u64 = super::rng_for(1, 2).random();
        let c: u64 = super::rng_for(1, 3).random();
        let d: u64 = super::rng_for(2, 2).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
