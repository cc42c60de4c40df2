//! Seeded randomness: the fixed, documented generators of every run.
//!
//! One `u64` seed determines a run. Both streams are xoshiro256++ (`rand_xoshiro`), seeded by
//! `Xoshiro256PlusPlus::seed_from_u64(seed)` (SplitMix64 expansion of the seed):
//! - the initial-weight stream is that generator as seeded;
//! - the Wiener-increment stream is the same generator after one `long_jump()` (2^192 steps
//!   ahead), so the two never overlap and S1..S4 under one seed share their initial weights.
//!
//! Standard normals come from `rand_distr::StandardNormal` (ziggurat). The algorithms are
//! integer-exact and platform-independent, so the same seed gives the same bits everywhere.
//!
//! The off-trajectory points use NumPy's legacy MT19937 (`numpy.random.RandomState`) so that
//! anyone can regenerate them in two lines of NumPy.

use rand::SeedableRng;
use rand_mt::Mt;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The generator type of every stream.
pub type Generator = Xoshiro256PlusPlus;

/// The initial-weight stream of `seed`.
pub fn weight_stream(seed: u64) -> Generator {
    Generator::seed_from_u64(seed)
}

/// The Wiener-increment stream of `seed`.
pub fn noise_stream(seed: u64) -> Generator {
    let mut rng = Generator::seed_from_u64(seed);
    rng.long_jump();
    rng
}

/// `numpy.random.RandomState(seed).rand(rows, cols)`, row-major.
pub fn numpy_legacy_uniform(seed: u32, count: usize) -> Vec<f64> {
    let mut mt = Mt::new(seed);
    (0..count)
        .map(|_| {
            let a = (mt.next_u32() >> 5) as f64;
            let b = (mt.next_u32() >> 6) as f64;
            (a * 67_108_864.0 + b) / 9_007_199_254_740_992.0
        })
        .collect()
}

/// Number of off-trajectory points of the paper.
pub const OFF_TRAJECTORY_POINTS: usize = 90;

/// Seed of the off-trajectory points (both presets).
pub const OFF_TRAJECTORY_SEED: u32 = 42;

#[cfg(test)]
mod tests {
    use super::*;

    /// Values printed by NumPy 2.4 for `numpy.random.RandomState(42).rand(5, 90)`.
    #[test]
    fn matches_numpy_random_state() {
        let r = numpy_legacy_uniform(42, 450);
        assert_eq!(r[0], 0.3745401188473625);
        assert_eq!(r[1], 0.9507143064099162);
        assert_eq!(r[90], 0.1195942459383017);
        assert_eq!(r[449], 0.08350071669866876);
    }

    #[test]
    fn streams_differ_and_repeat() {
        use rand::RngExt;
        let a: u64 = weight_stream(7).random();
        let b: u64 = noise_stream(7).random();
        assert_ne!(a, b);
        assert_eq!(a, weight_stream(7).random::<u64>());
    }
}
