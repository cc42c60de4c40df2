//! The `"lanes"` Wiener stream: eight xoshiro256++ generators side by side, so that a CPU draws
//! the normals several at a time.
//!
//! **The stream** (what fixes its numbers, whatever the machine computes them with):
//! - lane `j` (`0..8`) is the run's sequential noise generator after `j` jumps of 2^128 steps
//!   (`Xoshiro256PlusPlus::jump`), the *repair* generator the same after 8 jumps. The noise
//!   stream is 2^192 steps from every other stream of the run, so none of these overlap;
//! - a fill of `n` values runs `ceil(n / 8)` rounds; in a round every lane draws one word, and
//!   slot `8 r + j` takes lane `j`'s word of round `r`. A last, partial round draws all eight
//!   words and leaves those of the slots past `n` unused;
//! - each slot's word is one attempt of a ziggurat with 1024 layers ([`table`], built as
//!   rand_distr builds its 256): the layer `b & 0x3ff`, `u = 2 (1 + (b >> 12) 2^-52) - 3` in
//!   `[-1, 1)`, `x = u x_i`, accepted at once when `|x| < x_(i+1)` ([`attempt`]; 99.57% of
//!   attempts, against 98.51% with rand_distr's 256 layers);
//! - a slot the common case rejects is finished from the repair generator, rejected slots in
//!   order ([`repair`]): the tail beyond `r` for layer 0; otherwise the wedge test
//!   `f_(i+1) + (f_i - f_(i+1)) v < e^(-x^2/2)` with `v` from one word and a fresh attempt from
//!   the next, which replaces `x` if the test fails, until a draw is accepted;
//! - the value is `scale * z`.
//!
//! Every value is a standard normal draw, independent of all the others: an accepted attempt
//! is the ziggurat's rectangle part, and a rejected one continues the ziggurat with fresh words
//! (a slot's repair words follow the stopping time of the earlier slots' repairs, so they are
//! independent of them). `tests/normals.rs` tests the distribution on 10^7 draws.
//!
//! **The kernels.** [`LaneGenerator::fill`] runs the AVX-512 kernel (module `avx512`) or the
//! AVX2 one (`avx2`) as [`crate::cpu::simd`] selects, and plain Rust otherwise
//! ([`LaneGenerator::fill_portable`]).
//! The three give the same bits (tested): every lane does the same IEEE operations in the same
//! order, with no fused multiply-add, so the SIMD width changes nothing but speed. The vector
//! kernels hold the state in registers and keep the common case free of branches: a block of
//! rounds first, remembering the rounds with a rejected slot, then that block's repairs.
//! Measured (`examples/bench_normals`, 995 normals): 0.71 µs with AVX-512, 1.03 µs with AVX2,
//! 1.66 µs portable, against 1.83 µs for the sequential stream.

use serde::{Deserialize, Serialize};
use table::{LAYERS, LAYER_F, LAYER_X, TAIL_START};
use wide::u64x8;

use super::ziggurat::{tail_beyond, under_density_of, xoshiro256plusplus_next, Corners};
use super::{words, Generator};
use crate::cpu::Simd;
use crate::math::MathLibrary;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod table;

/// The number of lanes. It defines the stream (which lane feeds which slot), not the SIMD
/// width: 8 is one AVX-512 register of `u64`, two of AVX2, four of SSE2 or NEON.
pub const LANES: usize = 8;

/// The `"lanes"` stream's state: eight lane generators (state words by word, then lane) and
/// the repair generator.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LaneGenerator {
    lanes: [[u64; LANES]; 4],
    repair: [u64; 4],
}

/// One round of the common case: the eight values `scale * u x_i` (meaningful where accepted),
/// the words they came from, and the rejected slots as a bit mask.
pub(crate) struct Round {
    pub values: [f64; LANES],
    pub words: [u64; LANES],
    pub rejected: u8,
}

impl LaneGenerator {
    /// The lanes of the noise generator `first` (lane 0 is `first` itself).
    pub fn new(first: &Generator) -> Self {
        let mut rng = first.clone();
        let mut lanes = [[0u64; LANES]; 4];
        for j in 0..LANES {
            for (k, word) in words(&rng).into_iter().enumerate() {
                lanes[k][j] = word;
            }
            rng.jump();
        }
        LaneGenerator { lanes, repair: words(&rng) }
    }

    /// `out[i] = scale * z_i`, the stream's next standard normals (see the module's
    /// documentation), by the kernel of the vector level in use ([`crate::cpu::simd`]).
    #[inline(never)]
    pub fn fill(&mut self, out: &mut [f64], scale: f64, math: MathLibrary) {
        if !self.fill_at(crate::cpu::simd(), out, scale, math) {
            self.fill_portable(out, scale, math);
        }
    }

    /// [`LaneGenerator::fill`] by the kernel of `level`; `false`, and nothing drawn, if this CPU
    /// lacks it. Every kernel gives the same bits (what the tests compare).
    pub fn fill_at(&mut self, level: Simd, out: &mut [f64], scale: f64, math: MathLibrary) -> bool {
        match level {
            Simd::Baseline => {
                self.fill_portable(out, scale, math);
                true
            }
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => avx2::fill(&mut self.lanes, Repairs { state: &mut self.repair, math }, out, scale),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => avx512::fill(&mut self.lanes, Repairs { state: &mut self.repair, math }, out, scale),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// [`LaneGenerator::fill`] in portable Rust (the generators in `wide` vectors, the common
    /// case lane by lane): the kernel the vector kernels are tested against, and the kernel of
    /// CPUs without them.
    pub fn fill_portable(&mut self, out: &mut [f64], scale: f64, math: MathLibrary) {
        // The state in portable vectors of eight lanes (`wide`: SSE2 or NEON pairs on the
        // baseline build), the common case lane by lane.
        let mut s = self.lanes.map(u64x8::from);
        fill_by_rounds(out, scale, Repairs { state: &mut self.repair, math }, || {
            let words = next_words(&mut s).to_array();
            let mut values = [0.0; LANES];
            let mut rejected = 0u8;
            for j in 0..LANES {
                let (_, x, accepted) = attempt(words[j]);
                values[j] = scale * x;
                rejected |= (!accepted as u8) << j;
            }
            Round { values, words, rejected }
        });
        self.lanes = s.map(|v| v.to_array());
    }
}

/// Rounds per block of [`fill_by_rounds`] (a block's words fit in 2 KiB of stack).
const BLOCK: usize = 32;

/// What the rejected slots are repaired with: the repair generator's state, and the library
/// its slow paths take `exp` and `ln` from.
pub(crate) struct Repairs<'a> {
    pub(crate) state: &'a mut [u64; 4],
    pub(crate) math: MathLibrary,
}

/// `out` filled by `round` (one call per round of eight slots), then each block's rejected
/// slots repaired in slot order. Shared by every kernel; `#[inline(always)]` so that it
/// compiles with the calling kernel's target features.
#[inline(always)]
pub(crate) fn fill_by_rounds(out: &mut [f64], scale: f64, repairs: Repairs<'_>, mut round: impl FnMut() -> Round) {
    let mut words = [[0u64; LANES]; BLOCK];
    let mut rejected = [0u8; BLOCK];
    // The rounds with a rejected slot, `pending[..count]`, listed without a branch: a branch on
    // a rejection (one round in nine) inside the vector pass measured twice as slow.
    let mut pending = [0u8; BLOCK];
    for block in out.chunks_mut(BLOCK * LANES) {
        let mut count = 0;
        // (`r < BLOCK` and `count < BLOCK` always hold; the `% BLOCK` lets the compiler drop the
        // bounds checks.)
        let mut note = |r: usize, this: &Round, rejected_lanes: u8| {
            words[r] = this.words;
            rejected[r] = rejected_lanes;
            pending[count % BLOCK] = r as u8;
            count += (rejected_lanes != 0) as usize;
        };
        let full_rounds = block.len() / LANES;
        let mut full = block.chunks_exact_mut(LANES);
        for (r, slot) in (&mut full).enumerate() {
            let this = round();
            *<&mut [f64; LANES]>::try_from(slot).expect("a round of LANES slots") = this.values;
            note(r % BLOCK, &this, this.rejected);
        }
        let rest = full.into_remainder();
        if !rest.is_empty() {
            let this = round();
            for (o, v) in rest.iter_mut().zip(this.values) {
                *o = v;
            }
            // The slots past the end of `out` are not drawn: their words stay unused.
            note(full_rounds % BLOCK, &this, this.rejected & ((1u32 << rest.len()) - 1) as u8);
        }
        for &r in &pending[..count] {
            let r = r as usize;
            let mut lanes = rejected[r];
            while lanes != 0 {
                let j = lanes.trailing_zeros() as usize;
                lanes &= lanes - 1;
                let (layer, x, _) = attempt(words[r][j]);
                block[r * LANES + j] = scale * repair(repairs.state, layer, x, repairs.math);
            }
        }
    }
}

/// The rest of a draw whose first attempt (`layer`, `x`) the common case rejected, from the
/// repair generator: the tail beyond `r` for layer 0; otherwise rand_distr's wedge test
/// `f_(i+1) + (f_i - f_(i+1)) v < e^(-x^2/2)` with `v` from one word, and a fresh attempt
/// from the next word, taken when the test fails (and repaired in turn if the common case
/// rejects it too).
///
/// Both words are drawn every time, so the test's outcome (about even odds) selects a value
/// instead of steering a branch; the loop goes round again about once in a hundred repairs.
#[cold]
#[inline(never)]
pub(crate) fn repair(state: &mut [u64; 4], mut layer: usize, mut x: f64, math: MathLibrary) -> f64 {
    loop {
        if layer == 0 {
            return tail_beyond(state, TAIL_START, x < 0.0, math);
        }
        let v = (xoshiro256plusplus_next(state) >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let (next_layer, next_x, next_accepted) = attempt(xoshiro256plusplus_next(state));
        let level = LAYER_F[layer + 1] + (LAYER_F[layer] - LAYER_F[layer + 1]) * v;
        let under = under_density_of(Corners::of(&LAYER_X, &LAYER_F, layer), level, x, math);
        let z = if under { x } else { next_x };
        if under | next_accepted {
            return z;
        }
        (layer, x) = (next_layer, next_x);
    }
}

/// The layer bits of a word.
const LAYER_MASK: u64 = LAYERS as u64 - 1;

/// One attempt of the ziggurat from the word `bits`: the layer `bits & 0x3ff`,
/// `u = 2 (1 + (bits >> 12) 2^-52) - 3` in `[-1, 1)` (exactly `(m - 2^51) 2^-51` for the
/// mantissa `m`), `x = u x_i`, and whether the common case accepts it, `|x| < x_(i+1)`.
#[inline(always)]
pub(crate) fn attempt(bits: u64) -> (usize, f64, bool) {
    let layer = (bits & LAYER_MASK) as usize;
    let u = f64::from_bits((bits >> 12) | 0x4000_0000_0000_0000) - 3.0;
    let x = u * LAYER_X[layer];
    (layer, x, x.abs() < LAYER_X[layer + 1])
}

/// One xoshiro256++ step of every lane (the portable kernel), returning their words.
#[inline(always)]
fn next_words(s: &mut [u64x8; 4]) -> u64x8 {
    let rotate_left = |v: u64x8, k: u32| (v << k) | (v >> (64 - k));
    let word = rotate_left(s[0] + s[3], 23) + s[0];
    let t = s[1] << 17u32;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotate_left(s[3], 45);
    word
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In every wedge of the 1024-layer table the repair's comparison (the straight-line band,
    /// then `f64::exp` inside it) equals `level < f64::exp(-x^2/2)`, and the lines bound the
    /// density (`ziggurat::check_wedge_comparisons`).
    #[test]
    fn the_wedge_test_equals_the_comparison_with_libm_exp() {
        let cases = crate::randomness::ziggurat::check_wedge_comparisons(&LAYER_X, &LAYER_F, 50);
        assert!(cases > 1_500_000, "{cases} cases");
    }
}
