//! `rand_distr::StandardNormal`'s ziggurat, drawn from xoshiro256++ state words held in
//! registers: the same numbers, consuming the same words, bit for bit (tested below).
//!
//! rand_distr's algorithm (Marsaglia and Tsang's ziggurat with 256 layers, symmetric): one
//! 64-bit word `b` gives the layer `i = b & 0xff` and `u = 2 (1 + (b >> 12) 2^-52) - 3` in
//! `[-1, 1)`; `x = u x_i` is the normal if `|x| < x_(i+1)` (about 98.5% of draws). Otherwise
//! layer 0 samples the tail beyond `r` (Marsaglia's method) and the other layers take the
//! wedge test `f_(i+1) + (f_i - f_(i+1)) v < e^(-x^2/2)` with one more word's uniform `v`,
//! drawing again from the start if it fails.
//!
//! What makes it cheaper than rand_distr's loop, without changing a bit (measured in the
//! stepper, S2 went from 3.15 to 2.94 µs per step; see the README's Speed section):
//! - **The state in registers**, and the common case written out; the rest is a cold
//!   function that gets the four state words as scalars and returns them.
//! - **The common case's test in integers.** For a fixed layer, `|fl(u x_i)| < x_(i+1)` holds
//!   exactly for the mantissas `m = b >> 12` in one interval around `2^51` (`|u|` falls, then
//!   rises, with `m`, and rounding is monotone), so the test is one subtraction and one unsigned
//!   comparison of the word against [`LAYERS`], computed at compile time by bisection of the
//!   floating-point test itself. The branch then hangs on a short integer chain, not on the
//!   floating-point product, and a rejection (a mispredicted branch) flushes less work.
//! - **The wedge test by straight lines** ([`wedge_band_of`]): the chord and the tangents at a
//!   layer's corners bound `e^(-x^2/2)` on both sides, so only a level inside the narrow band
//!   between them (about 8% of wedge tests) needs `f64::exp`. The test's outcome is then known
//!   a few operations after `x`, which shortens the pipeline flush when it is mispredicted
//!   (about half the time: the outcome has about even odds).

use super::ziggurat_table::{LAYER_F, LAYER_X, TAIL_START};
use crate::math::MathLibrary;

/// `u = 2 (1 + m 2^-52) - 3` in `[-1, 1)` from the 52-bit mantissa `m` (exact).
#[inline(always)]
const fn symmetric_uniform(m: u64) -> f64 {
    f64::from_bits(m | 0x4000_0000_0000_0000) - 3.0
}

/// rand_distr's test of the common case: `|u x_i| < x_(i+1)`.
const fn accepted_at_once(layer: usize, m: u64) -> bool {
    (symmetric_uniform(m) * LAYER_X[layer]).abs() < LAYER_X[layer + 1]
}

const MANTISSA_MAX: u64 = (1 << 52) - 1;
/// The mantissa of `u = 0`.
const MANTISSA_ZERO: u64 = 1 << 51;

/// The accepted mantissa next to the edge of `layer`'s accepted interval that lies between
/// `accepted` (accepted at once) and `rejected` (not), on either side of it: bisection of the
/// floating-point test, which is monotone there (`|u|` is monotone in `m` on each side of
/// `u = 0`).
const fn accepted_edge(layer: usize, mut accepted: u64, mut rejected: u64) -> u64 {
    while accepted.abs_diff(rejected) > 1 {
        let mid = if accepted < rejected {
            accepted + (rejected - accepted) / 2
        } else {
            rejected + (accepted - rejected) / 2
        };
        if accepted_at_once(layer, mid) {
            accepted = mid;
        } else {
            rejected = mid;
        }
    }
    accepted
}

/// The interval `[first, first + count)` of mantissas `layer` accepts at once.
const fn accepted_mantissas(layer: usize) -> (u64, u64) {
    if !accepted_at_once(layer, MANTISSA_ZERO) {
        return (0, 0); // the top layer: x_256 = 0
    }
    let first = if accepted_at_once(layer, 0) { 0 } else { accepted_edge(layer, MANTISSA_ZERO, 0) };
    let last = if accepted_at_once(layer, MANTISSA_MAX) {
        MANTISSA_MAX
    } else {
        accepted_edge(layer, MANTISSA_ZERO, MANTISSA_MAX)
    };
    (first, last - first + 1)
}

/// Per layer, what the common case needs, in one static so that a single base register and the
/// layer index address all three (8-byte entries, no index arithmetic).
struct Layers {
    /// `x_i`.
    x: [f64; 256],
    /// The word `b` is accepted at once iff `b.wrapping_sub(accept_from[i]) < accept_span[i]`:
    /// the accepted mantissas shifted into the word's top 52 bits (the low 12 bits hold the
    /// layer, and do not move a word across a multiple of 2^12).
    accept_from: [u64; 256],
    accept_span: [u64; 256],
}

/// [`Layers`] of rand_distr's table, computed at compile time from its floating-point test.
static LAYERS: Layers = {
    let mut layers = Layers { x: [0.0; 256], accept_from: [0; 256], accept_span: [0; 256] };
    let mut layer = 0;
    while layer < 256 {
        let (first, count) = accepted_mantissas(layer);
        layers.x[layer] = LAYER_X[layer];
        // No layer accepts all 2^52 mantissas, so the shifted span fits in 64 bits.
        assert!(count < 1 << 52);
        layers.accept_from[layer] = first << 12;
        layers.accept_span[layer] = count << 12;
        layer += 1;
    }
    layers
};

/// One step of xoshiro256++ on the state words (Blackman and Vigna; `rand_xoshiro`'s
/// `Xoshiro256PlusPlus::next_u64`).
#[inline(always)]
pub(super) fn xoshiro256plusplus_next(s: &mut [u64; 4]) -> u64 {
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

/// One attempt's layer and `x = u x_i`, and whether the common case accepts it.
#[inline(always)]
fn attempt(bits: u64) -> (usize, f64, bool) {
    let layer = (bits & 0xff) as usize;
    // `u`'s bits `0x400 << 52 | bits >> 12` by a rotation, which needs no 64-bit constant.
    let u = f64::from_bits(((bits & !0xfff) | 0x400).rotate_right(12)) - 3.0;
    let x = u * LAYERS.x[layer];
    (layer, x, bits.wrapping_sub(LAYERS.accept_from[layer]) < LAYERS.accept_span[layer])
}

/// One `StandardNormal` draw from the state words (`math` evaluates the rare slow path's
/// `exp` and `ln`).
#[inline(always)]
pub(super) fn standard_normal(state: &mut [u64; 4], math: MathLibrary) -> f64 {
    let (layer, x, accepted) = attempt(xoshiro256plusplus_next(state));
    if accepted {
        x
    } else {
        let [s0, s1, s2, s3] = *state;
        let (after, z) = after_rejection(s0, s1, s2, s3, layer, x, math);
        *state = after;
        z
    }
}

/// The rest of a draw whose first attempt (`layer`, `x`) the common case rejected, from the
/// state after that attempt's word: the tail or the wedge test, then new attempts until one
/// is accepted. Returns the state after the draw and the normal. (The words pass as four
/// scalars so that the caller's stay in registers.)
#[cold]
#[inline(never)]
fn after_rejection(
    s0: u64,
    s1: u64,
    s2: u64,
    s3: u64,
    mut layer: usize,
    mut x: f64,
    math: MathLibrary,
) -> ([u64; 4], f64) {
    let mut state = [s0, s1, s2, s3];
    loop {
        if layer == 0 {
            let z = tail_beyond(&mut state, TAIL_START, x < 0.0, math);
            return (state, z);
        }
        // `rng.random::<f64>()`: the top 53 bits over 2^53. (Selecting the state by the test's
        // outcome instead of branching on it, with the next attempt drawn ahead, measured no
        // faster: the branch lets the next draws start before the outcome is known.)
        let v = (xoshiro256plusplus_next(&mut state) >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        if under_density(layer, LAYER_F[layer + 1] + (LAYER_F[layer] - LAYER_F[layer + 1]) * v, x, math) {
            return (state, x);
        }
        let accepted;
        (layer, x, accepted) = attempt(xoshiro256plusplus_next(&mut state));
        if accepted {
            return (state, x);
        }
    }
}

/// The tail beyond `r` (Marsaglia 1964) of a ziggurat whose base layer starts its tail at `r`.
pub(super) fn tail_beyond(state: &mut [u64; 4], r: f64, negative: bool, math: MathLibrary) -> f64 {
    // `rng.sample(Open01)`: the top 52 bits as a mantissa in [1, 2), minus 1 - 2^-53.
    let mut open01 =
        || f64::from_bits((xoshiro256plusplus_next(state) >> 12) | 0x3ff0_0000_0000_0000) - (1.0 - f64::EPSILON / 2.0);
    let (mut x, mut y) = (1.0f64, 0.0f64);
    while -2.0 * y < x * x {
        let (a, b) = (open01(), open01());
        x = math.ln(a) / r;
        y = math.ln(b);
    }
    if negative {
        x - r
    } else {
        r - x
    }
}

/// Absolute slack on the lines' band (see [`under_density`]): far more than their rounding (a
/// few 1e-16 on values below 1) plus the difference between `f` and `f64::exp` as rand_distr
/// evaluates it (below 1e-15); far less than a layer's height (above 1e-4).
const LINE_SLACK: f64 = 1e-12;

/// A wedge's corners: `x_i`, `x_(i+1)` and the density there.
#[derive(Clone, Copy)]
pub(super) struct Corners {
    pub high: f64,
    pub low: f64,
    pub f_high: f64,
    pub f_low: f64,
}

impl Corners {
    /// Layer `layer`'s corners in a table `x`, `f`.
    #[inline(always)]
    pub(super) fn of(x: &[f64], f: &[f64], layer: usize) -> Corners {
        Corners { high: x[layer], low: x[layer + 1], f_high: f[layer], f_low: f[layer + 1] }
    }
}

/// The lines that bound `f(a) = e^(-a^2/2)` over a layer's wedge, `a = |x|` in
/// `[x_(i+1), x_i)`: the chord through the layer's corners and the tangents there
/// (`f'(a) = -a f(a)`). Below `a = 1` `f` is concave (chord under it, tangents over it), above
/// it convex (the other way round). Returns the line midway between the bounds and the
/// half-width of the band they leave, plus [`LINE_SLACK`]; infinite in the layer that contains
/// `a = 1`, where neither ordering holds.
///
/// Only the corners' table entries are read (no table of its own: the rare path then touches
/// no cache line the common case does not keep warm, which measured faster).
#[inline(always)]
pub(super) fn wedge_band_of(corners: Corners, a: f64) -> (f64, f64) {
    let Corners { high, low, f_high, f_low } = corners;
    let chord = f_high + (f_low - f_high) * ((high - a) / (high - low));
    let tangent_high = f_high + high * f_high * (high - a);
    let tangent_low = f_low - low * f_low * (a - low);
    let (lower, upper) =
        if low >= 1.0 { (tangent_high.max(tangent_low), chord) } else { (chord, tangent_high.min(tangent_low)) };
    let half_width = if low < 1.0 && high > 1.0 { f64::INFINITY } else { 0.5 * (upper - lower) + LINE_SLACK };
    (0.5 * (lower + upper), half_width)
}

/// rand_distr's wedge comparison `level < e^(-x^2/2)` in layer `layer`, with `e^` as
/// `f64::exp` computes it.
///
/// Decided by the lines of [`wedge_band_of`] when `level` is outside their band (about 92% of the
/// wedge tests of real draws), else by `f64::exp`. One test for the band, then one comparison, so that
/// the outcome (about even odds) costs one branch, decided a few operations after `x` is known.
#[inline(always)]
fn under_density(layer: usize, level: f64, x: f64, math: MathLibrary) -> bool {
    under_density_of(Corners::of(&LAYER_X, &LAYER_F, layer), level, x, math)
}

/// [`under_density`] for any table's wedge.
#[inline(always)]
pub(super) fn under_density_of(corners: Corners, level: f64, x: f64, math: MathLibrary) -> bool {
    let (middle, half_width) = wedge_band_of(corners, x.abs());
    if (level - middle).abs() <= half_width {
        level < math.exp(-x * x / 2.0)
    } else {
        level < middle
    }
}

/// For a ziggurat table `x`, `f` (rand_distr's, or the lanes stream's): in every wedge,
/// [`under_density_of`] equals `level < exp(-x^2/2)` with either math library's `exp`, for
/// levels spread over the layer's height, for levels within a few ulp of the density (inside the
/// lines' band, where `exp` decides) and just outside the band; the lines of [`wedge_band_of`] bound `f` and leave a band
/// narrower than the layer; exactly one layer contains `a = 1`; and the lines alone decide most
/// spread levels. `samples` points of `a` per wedge. Returns the number of cases.
#[cfg(test)]
pub(super) fn check_wedge_comparisons(x: &[f64], f: &[f64], samples: usize) -> usize {
    let mut decided_by_lines = 0;
    let mut cases = 0;
    let mut mixed_layers = std::collections::BTreeSet::new();
    for layer in 1..x.len() - 1 {
        let corners = Corners::of(x, f, layer);
        let Corners { high, low, f_high, f_low } = corners;
        for k in 0..samples {
            let a = low + (high - low) * (k as f64 / samples as f64);
            let both = [MathLibrary::System, MathLibrary::Portable];
            for (x, math) in [a, -a].into_iter().flat_map(|x| both.map(|math| (x, math))) {
                let density = math.exp(-x * x / 2.0);
                let offsets = [0i64, 1, -1, 3, -3, 1 << 20, -(1 << 20), 1 << 40, -(1 << 40)];
                let near = offsets.map(|d| f64::from_bits((density.to_bits() as i64 + d) as u64));
                let spread = (0..=20).map(|j| f_high + (f_low - f_high) * (j as f64 / 20.0));
                for level in near.into_iter().chain(spread) {
                    assert_eq!(
                        under_density_of(corners, level, x, math),
                        level < density,
                        "layer {layer}, x {x}, level {level}"
                    );
                    cases += 1;
                    // The band contains f, and whether it alone decides.
                    let (middle, half_width) = wedge_band_of(corners, a);
                    if half_width.is_infinite() {
                        mixed_layers.insert(layer);
                        continue;
                    }
                    let line_half_width = half_width - LINE_SLACK;
                    assert!(line_half_width >= -1e-15 && line_half_width < 0.5 * (f_low - f_high), "layer {layer}");
                    assert!(
                        (density - middle).abs() <= line_half_width + 1e-15,
                        "the lines bound f in layer {layer} at {a}"
                    );
                    decided_by_lines += ((level - middle).abs() > half_width) as usize;
                }
            }
        }
    }
    assert_eq!(mixed_layers.len(), 1, "one layer contains a = 1");
    // The spread levels are mostly far from the density: the lines decide most of them.
    assert!(decided_by_lines as f64 > 0.5 * cases as f64, "{decided_by_lines} of {cases}");
    cases
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Around both ends of every layer's interval, and at the extremes, the integer test on
    /// the word agrees with rand_distr's floating-point one, for every value of the word's
    /// low 12 bits that selects the layer.
    #[test]
    fn integer_test_matches_the_floating_point_test() {
        let mut nonempty = 0;
        for layer in 0..256 {
            let (first, count) = accepted_mantissas(layer);
            nonempty += (count > 0) as usize;
            let last = first.wrapping_add(count);
            for m in [first, last, MANTISSA_ZERO, 0, MANTISSA_MAX]
                .into_iter()
                .flat_map(|c| (0..4).flat_map(move |d| [c.wrapping_sub(d), c.wrapping_add(d)]))
                .map(|m| m & MANTISSA_MAX)
            {
                for low in [0u64, 0x100, 0xf00] {
                    let bits = m << 12 | low | layer as u64;
                    let (l, x, accepted) = attempt(bits);
                    assert_eq!(l, layer);
                    assert_eq!(x.to_bits(), (symmetric_uniform(m) * LAYER_X[layer]).to_bits());
                    assert_eq!(accepted, accepted_at_once(layer, m), "layer {layer}, m {m}");
                }
            }
        }
        assert_eq!(nonempty, 255, "every layer but the top accepts some draws at once");
    }

    /// rand_distr's table satisfies `f_i = e^(-x_i^2 / 2)`, which [`WedgeLines`] assume.
    #[test]
    fn layer_heights_are_the_density_at_the_corners() {
        for i in 0..257 {
            let x = LAYER_X[i];
            assert!((LAYER_F[i] - (-x * x / 2.0).exp()).abs() < 1e-15, "layer {i}");
        }
    }

    /// In every wedge of rand_distr's table the comparison equals `level < f64::exp(-x^2/2)`
    /// ([`check_wedge_comparisons`]).
    #[test]
    fn under_density_equals_the_comparison_with_libm_exp() {
        check_wedge_comparisons(&LAYER_X, &LAYER_F, 200);
    }
}
