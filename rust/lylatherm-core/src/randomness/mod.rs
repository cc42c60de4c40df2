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
//! The Wiener increments are drawn by [`fill_standard_normals`], a faster loop that produces
//! exactly `StandardNormal`'s numbers (tested bit for bit).
//!
//! The off-trajectory points use NumPy's legacy MT19937 (`numpy.random.RandomState`) so that
//! anyone can regenerate them in two lines of NumPy.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_mt::Mt;
use rand_xoshiro::Xoshiro256PlusPlus;

mod ziggurat_table;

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

/// `out[i] = scale * z_i` with `z_i` the next standard normals of `rng`: the same numbers, in
/// the same order, leaving `rng` in the same state, as
/// `for o in out { *o = scale * StandardNormal.sample(rng) }`.
///
/// Faster because the generator's four state words stay in registers and the ziggurat's
/// common case (about 99% of draws: one 64-bit word, one table lookup, one comparison) is
/// written out here. The rare rest (the wedge and tail tests) is handed back to rand_distr with
/// the generator rewound to before that draw, so rand_distr redoes the draw from the start.
#[inline(never)]
pub fn fill_standard_normals(rng: &mut Generator, out: &mut [f64], scale: f64) {
    let mut state = words(rng);
    // Two draws per iteration (still strictly in order) halve the loop's bookkeeping.
    let mut pairs = out.chunks_exact_mut(2);
    for pair in &mut pairs {
        pair[0] = scale * standard_normal(&mut state);
        pair[1] = scale * standard_normal(&mut state);
    }
    for o in pairs.into_remainder() {
        *o = scale * standard_normal(&mut state);
    }
    *rng = from_words(state);
}

/// One `StandardNormal` draw from the state words.
#[inline(always)]
fn standard_normal(state: &mut [u64; 4]) -> f64 {
    let before = *state;
    let bits = xoshiro256plusplus_next(state);
    // rand_distr's ziggurat: the low 8 bits pick the layer, the high 52 a uniform in [-1, 1).
    let layer = (bits & 0xff) as usize;
    let u = f64::from_bits((bits >> 12) | 0x4000_0000_0000_0000) - 3.0;
    let x = u * ziggurat_table::LAYER_X[layer];
    if x.abs() < ziggurat_table::LAYER_X[layer + 1] {
        x
    } else {
        let [s0, s1, s2, s3] = before;
        let (after, z) = redraw(s0, s1, s2, s3);
        *state = after;
        z
    }
}

/// The uncommon ziggurat cases: rand_distr redraws from the state before the draw. Returns
/// the state after it and the normal. (The words pass as four scalars so that the caller's
/// stay in registers.)
#[cold]
#[inline(never)]
fn redraw(s0: u64, s1: u64, s2: u64, s3: u64) -> ([u64; 4], f64) {
    let mut rng = from_words([s0, s1, s2, s3]);
    let z: f64 = StandardNormal.sample(&mut rng);
    (words(&rng), z)
}

/// One step of xoshiro256++ on the state words (Blackman and Vigna; `rand_xoshiro`'s
/// `Xoshiro256PlusPlus::next_u64`).
#[inline(always)]
fn xoshiro256plusplus_next(s: &mut [u64; 4]) -> u64 {
    let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
    let t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = s[3].rotate_left(45);
    result
}

/// The state words of a generator.
fn words(rng: &Generator) -> [u64; 4] {
    let bytes = rng.state();
    std::array::from_fn(|i| u64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8 bytes")))
}

/// The generator with these state words (never all zero: xoshiro never reaches that state).
fn from_words(words: [u64; 4]) -> Generator {
    let mut seed = [0u8; 32];
    for (chunk, word) in seed.chunks_exact_mut(8).zip(words) {
        chunk.copy_from_slice(&word.to_le_bytes());
    }
    Generator::from_seed(seed)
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

    /// The fast loop against rand_distr itself, over enough draws to visit every ziggurat
    /// layer thousands of times and the wedge and tail cases hundreds of times.
    #[test]
    fn fill_standard_normals_equals_rand_distr_bit_for_bit() {
        for seed in [0u64, 1, 7, 12345] {
            let mut fast = noise_stream(seed);
            let mut reference = fast.clone();
            let mut buf = vec![0.0; 995];
            for _ in 0..1_000 {
                fill_standard_normals(&mut fast, &mut buf, 0.25);
                for &v in &buf {
                    let z: f64 = StandardNormal.sample(&mut reference);
                    assert_eq!(v.to_bits(), (0.25 * z).to_bits());
                }
            }
            assert_eq!(fast, reference, "generators end in the same state");
        }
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
