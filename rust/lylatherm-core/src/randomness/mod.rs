//! Seeded randomness: the fixed, documented generators of every run.
//!
//! One `u64` seed determines a run. Both streams are xoshiro256++ (`rand_xoshiro`), seeded by
//! `Xoshiro256PlusPlus::seed_from_u64(seed)` (SplitMix64 expansion of the seed):
//! - the initial-weight stream is that generator as seeded;
//! - the Wiener-increment stream is the same generator after one `long_jump()` (2^192 steps
//!   ahead), so the two never overlap and S1..S4 under one seed share their initial weights.
//!   The configuration field `noise_stream` ([`NoiseStream`]) says how the increments are drawn
//!   from it: one after another (`"sequential"`, the default) or from eight lanes of it, jumps
//!   of 2^128 apart (`"lanes"`, module [`lanes`]);
//! - each scenario ingredient has streams of its own, further long jumps ahead, named in its file
//!   (`crate::scenario`; [`StreamId`]);
//! - the adaptive step's Brownian bridge has its own stream beyond those ([`bridge_stream`]).
//!
//! Standard normals are `rand_distr::StandardNormal`'s (ziggurat); the lanes stream makes one
//! attempt of a 1024-layer ziggurat, built the same way, per lane word, and finishes its rare
//! rejected draws from a generator of its own. The algorithms are integer-exact and
//! platform-independent, so the same seed gives the same bits everywhere.
//! The Wiener increments are drawn by [`fill_standard_normals`], a faster loop (module
//! `ziggurat`) that produces exactly `StandardNormal`'s numbers (tested bit for bit).
//!
//! The off-trajectory points use NumPy's legacy MT19937 (`numpy.random.RandomState`) so that
//! anyone can regenerate them in two lines of NumPy.

use crate::math::MathLibrary;
use rand::SeedableRng;
use rand_mt::Mt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

pub mod lanes;
pub use lanes::LaneGenerator;
mod ziggurat;
mod ziggurat_table;

/// The generator type of every stream.
pub type Generator = Xoshiro256PlusPlus;

/// The initial-weight stream of `seed`.
pub fn weight_stream(seed: u64) -> Generator {
    StreamId::WEIGHTS.generator(seed)
}

/// The Wiener-increment stream of `seed`.
pub fn noise_stream(seed: u64) -> Generator {
    StreamId::NOISE.generator(seed)
}

/// Which generator draws the Wiener increments (the configuration field `noise_stream`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoiseStream {
    /// The noise stream itself, one normal after another ([`fill_standard_normals`]): the
    /// default, and the numbers of every figure recorded before the lanes stream.
    Sequential,
    /// Eight lanes of the noise stream drawn several at a time ([`lanes`]): the same
    /// distribution, other numbers, and the normals 1.8 (AVX2) to 2.6 (AVX-512) times as fast.
    Lanes,
}

crate::fields::named_enum!(NoiseStream, "noise_stream", {
    NoiseStream::Sequential => "sequential",
    NoiseStream::Lanes => "lanes",
});

/// The Wiener-increment generator of a run, of the kind [`NoiseStream`] names.
// One per run, held in place (288 bytes for the lanes): boxing would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum WienerGenerator {
    /// [`NoiseStream::Sequential`].
    Sequential(Generator),
    /// [`NoiseStream::Lanes`].
    Lanes(LaneGenerator),
}

impl WienerGenerator {
    /// The generator of `kind` for `seed`.
    pub fn new(kind: NoiseStream, seed: u64) -> Self {
        match kind {
            NoiseStream::Sequential => WienerGenerator::Sequential(noise_stream(seed)),
            NoiseStream::Lanes => WienerGenerator::Lanes(LaneGenerator::new(&noise_stream(seed))),
        }
    }

    /// Its kind.
    pub fn kind(&self) -> NoiseStream {
        match self {
            WienerGenerator::Sequential(_) => NoiseStream::Sequential,
            WienerGenerator::Lanes(_) => NoiseStream::Lanes,
        }
    }

    /// `out[i] = scale * z_i`, the next standard normals (`math` evaluates the rare slow
    /// paths' `exp` and `ln`).
    #[inline]
    pub fn fill(&mut self, out: &mut [f64], scale: f64, math: MathLibrary) {
        match self {
            WienerGenerator::Sequential(rng) => fill_standard_normals(rng, out, scale, math),
            WienerGenerator::Lanes(lanes) => lanes.fill(out, scale, math),
        }
    }
}

/// The fixed identity of a stream: the number of `long_jump()`s (each 2^192 draws) its generator
/// lies ahead of `Generator::seed_from_u64(seed)`. Every stream of a run has its own number: the
/// weights 0, the Wiener increments 1 and the Brownian bridge 8 here, and each scenario
/// ingredient's in its own file (`crate::scenario`: 2-7 today; the next free number is 9). A
/// number is never reused, so adding a stream moves no other stream's numbers; tests check that
/// no two agree (`scenario::tests`) and that each number's words stay what they were (below).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct StreamId(pub u32);

impl StreamId {
    /// The initial weights (the seeded generator itself).
    pub const WEIGHTS: StreamId = StreamId(0);
    /// The Wiener increments.
    pub const NOISE: StreamId = StreamId(1);
    /// The adaptive step's Brownian bridge (beyond the scenario streams 2-7).
    pub const BRIDGE: StreamId = StreamId(8);

    /// The generator of this stream for `seed`.
    pub fn generator(self, seed: u64) -> Generator {
        let mut rng = Generator::seed_from_u64(seed);
        for _ in 0..self.0 {
            rng.long_jump();
        }
        rng
    }
}

/// The Brownian-bridge stream of `seed` (the adaptive step's refinement of a Wiener increment,
/// `crate::simulation`): [`StreamId::BRIDGE`], so that it overlaps no other stream and
/// splitting a step shifts no other number.
pub fn bridge_stream(seed: u64) -> Generator {
    StreamId::BRIDGE.generator(seed)
}

/// `out[i] = scale * z_i` with `z_i` the next standard normals of `rng`: the same numbers, in
/// the same order, leaving `rng` in the same state, as
/// `for o in out { *o = scale * StandardNormal.sample(rng) }`.
///
/// Faster because the generator's four state words stay in registers and the ziggurat's
/// common case (about 98.5% of draws: one 64-bit word, one table lookup, one integer
/// comparison) is written out here; see the `ziggurat` module for the rest.
#[inline(never)]
pub fn fill_standard_normals(rng: &mut Generator, out: &mut [f64], scale: f64, math: MathLibrary) {
    let mut state = words(rng);
    // Two draws per iteration (still strictly in order) halve the loop's bookkeeping.
    let mut pairs = out.chunks_exact_mut(2);
    for pair in &mut pairs {
        pair[0] = scale * ziggurat::standard_normal(&mut state, math);
        pair[1] = scale * ziggurat::standard_normal(&mut state, math);
    }
    for o in pairs.into_remainder() {
        *o = scale * ziggurat::standard_normal(&mut state, math);
    }
    *rng = from_words(state);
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

/// The first `count` standard normals of the Wiener stream of `seed`, drawn in one fill by the
/// generator `stream` names (what `lylatherm_env.standard_normals` returns, for checking the
/// normals against the exact distribution). Refused beyond the default memory limit.
pub fn standard_normals(seed: u64, count: usize, stream: NoiseStream) -> crate::Result<Vec<f64>> {
    crate::error::check_memory(|| format!("{count} normals"), count as f64 * 8.0, crate::error::DEFAULT_MEMORY_LIMIT)?;
    let mut out = vec![0.0; count];
    WienerGenerator::new(stream, seed).fill(&mut out, 1.0, MathLibrary::System);
    Ok(out)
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
    use rand::Rng;

    /// Every stream has its own identity, and each identity is the number of long jumps it
    /// always was: the first word of each stream under seed 7, recorded at 7cedf0a (where the
    /// bridge was positioned after the scenario list), must not move when a stream is added.
    #[test]
    fn streams_keep_their_identities() {
        let first: Vec<u64> = (0..9).map(|id| StreamId(id).generator(7).next_u64()).collect();
        let recorded: [u64; 9] = RECORDED_FIRST_WORDS;
        assert_eq!(first, recorded, "a stream's numbers moved");
        assert_eq!(bridge_stream(7).next_u64(), recorded[StreamId::BRIDGE.0 as usize]);
        assert_eq!(noise_stream(7).next_u64(), recorded[StreamId::NOISE.0 as usize]);
        assert_eq!(weight_stream(7).next_u64(), recorded[StreamId::WEIGHTS.0 as usize]);
    }

    const RECORDED_FIRST_WORDS: [u64; 9] = [
        1021219803524665661,
        215316657740975168,
        16526434242658135618,
        1979740748415649776,
        8037723231205642404,
        1096051974739026362,
        3946706400610888484,
        13203001764648551166,
        7217936255312128194,
    ];

    /// Values printed by NumPy 2.4 for `numpy.random.RandomState(42).rand(5, 90)`.
    #[test]
    fn matches_numpy_random_state() {
        let r = numpy_legacy_uniform(42, 450);
        assert_eq!(r[0], 0.3745401188473625);
        assert_eq!(r[1], 0.9507143064099162);
        assert_eq!(r[90], 0.1195942459383017);
        assert_eq!(r[449], 0.08350071669866876);
    }

    /// The generator, counting the words drawn from it.
    struct CountingWords {
        rng: Generator,
        words: usize,
    }

    impl rand::TryRng for CountingWords {
        type Error = std::convert::Infallible;
        fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
            Ok(self.try_next_u64()? as u32)
        }
        fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
            self.words += 1;
            Ok(rand::Rng::next_u64(&mut self.rng))
        }
        fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
            rand::Rng::fill_bytes(&mut self.rng, dst);
            Ok(())
        }
    }

    /// The fast loop against rand_distr itself, over 3.9 x 10^6 draws; the test counts the
    /// draws that took each of the ziggurat's paths and requires hundreds of each.
    #[test]
    fn fill_standard_normals_equals_rand_distr_bit_for_bit() {
        use rand_distr::{Distribution, StandardNormal};
        // Draws by the number of words they took: 1 (common case), 2 (wedge test passed at
        // once), more (wedge test failed, or the tail).
        let (mut common, mut wedge_passed, mut longer, mut tail) = (0, 0, 0, 0);
        for seed in [0u64, 1, 7, 12345] {
            let mut fast = noise_stream(seed);
            let mut reference = CountingWords { rng: fast.clone(), words: 0 };
            for i in 0..3_400 {
                // Mostly the stepper's 995, and short and odd lengths.
                let mut buf = vec![0.0; [995, 1, 2, 63, 64, 65, 128, 1000][i % 8]];
                fill_standard_normals(&mut fast, &mut buf, 0.25, MathLibrary::System);
                for &v in &buf {
                    let (before, first_word) = (reference.words, rand::Rng::next_u64(&mut reference.rng.clone()));
                    let z: f64 = StandardNormal.sample(&mut reference);
                    assert_eq!(v.to_bits(), (0.25 * z).to_bits(), "seed {seed} words {before} first {first_word:#x}");
                    match reference.words - before {
                        1 => common += 1,
                        2 => wedge_passed += 1,
                        _ => longer += 1,
                    }
                    // Layer 0 with a first word that missed the common case: the tail.
                    tail += (first_word & 0xff == 0 && reference.words - before > 1) as usize;
                }
            }
            assert_eq!(fast, reference.rng, "generators end in the same state");
        }
        let total = common + wedge_passed + longer;
        assert!(
            total > 3_900_000 && common as f64 > 0.98 * total as f64,
            "{common} of {total} draws in the common case"
        );
        assert!(wedge_passed > 10_000 && longer > 10_000, "{wedge_passed} wedge passes, {longer} longer draws");
        assert!(tail > 500, "{tail} tail draws");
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
