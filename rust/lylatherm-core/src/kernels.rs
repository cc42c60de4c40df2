//! The inner loops of one Lb-DNN step at the paper's layer sizes, in explicit SIMD lanes.
//!
//! [`crate::network::Network`] calls these for layers whose input size is 5 or 10 (every layer
//! of the paper's network) and its plain loops for any other size; `tests/kernels.rs` checks
//! the two against each other. The lanes run along a column `[w_c0, ..., w_c(Lj-1), b_c]` of the
//! canonical layout (see [`crate::network`]), so that every load is contiguous. The forward
//! pass of the paper's network keeps each layer's values in registers from one layer to the
//! next ([`affine_pairs`], [`swish_pairs`]): the pass is one dependency chain through the
//! layers, and a round trip through memory between them cost about 17% of it.
//!
//! `wide::f64x2` maps to SSE2 on x86-64 (the baseline: no runtime dispatch), NEON on aarch64
//! and scalar pairs elsewhere; `wide::f64x4` is two of those (one AVX register in a build with
//! `-C target-feature=+avx`). No fused multiply-add is used, so every lane rounds exactly as
//! the scalar IEEE operations would and a result is the same bits on every platform.

use wide::{f64x2, f64x4, u64x2};

/// Four lanes `s[k..k + 4]`.
#[inline(always)]
fn load4(s: &[f64], k: usize) -> f64x4 {
    f64x4::new([s[k], s[k + 1], s[k + 2], s[k + 3]])
}

/// Writes the lanes of `v` to `s[k..k + 4]`.
#[inline(always)]
fn store4(s: &mut [f64], k: usize, v: f64x4) {
    let [a, b, c, d] = v.to_array();
    s[k] = a;
    s[k + 1] = b;
    s[k + 2] = c;
    s[k + 3] = d;
}

/// Two lanes `s[k], s[k + 1]`.
#[inline(always)]
fn load(s: &[f64], k: usize) -> f64x2 {
    f64x2::new([s[k], s[k + 1]])
}

/// Writes the lanes of `v` to `s[k], s[k + 1]`.
#[inline(always)]
fn store(s: &mut [f64], k: usize, v: f64x2) {
    let [a, b] = v.to_array();
    s[k] = a;
    s[k + 1] = b;
}

/// `out_c = V[:, c] . [a; 1]` for every column `c` of a layer block with `I` inputs
/// (eq. DNN, one layer before the activation).
#[inline(always)]
pub fn affine<const I: usize>(block: &[f64], input: &[f64], out: &mut [f64]) {
    let input: &[f64; I] = input[..I].try_into().expect("layer input of I values");
    for (o, column) in out.iter_mut().zip(block.chunks_exact(I + 1)) {
        // Two accumulators: even and odd lane pairs, added at the end.
        let (mut even, mut odd) = (f64x2::ZERO, f64x2::ZERO);
        let mut k = 0;
        while k + 4 <= I {
            even += load(column, k) * load(input, k);
            odd += load(column, k + 2) * load(input, k + 2);
            k += 4;
        }
        if k + 2 <= I {
            even += load(column, k) * load(input, k);
            k += 2;
        }
        let [lo, hi] = (even + odd).to_array();
        let mut sum = lo + hi;
        if k < I {
            sum += column[k] * input[k];
        }
        *o = sum + column[I];
    }
}

/// A layer's values held in registers as lane pairs: value `2q + h` is lane `h` of pair `q`
/// (an odd last value pairs with 0). Layers of up to `2 MAX_PAIRS` values fit.
pub type Pairs = [f64x2; MAX_PAIRS];

/// `s[..n]` as [`Pairs`].
#[inline(always)]
pub fn to_pairs(s: &[f64], n: usize) -> Pairs {
    let mut pairs = [f64x2::ZERO; MAX_PAIRS];
    for (q, pair) in pairs.iter_mut().enumerate().take(n / 2) {
        *pair = load(s, 2 * q);
    }
    if n % 2 == 1 {
        pairs[n / 2] = f64x2::new([s[n - 1], 0.0]);
    }
    pairs
}

/// Writes the first `n` values of `pairs` to `s[..n]`.
#[inline(always)]
pub fn store_pairs(pairs: &Pairs, s: &mut [f64], n: usize) {
    for (q, &pair) in pairs.iter().enumerate().take(n / 2) {
        store(s, 2 * q, pair);
    }
    if n % 2 == 1 {
        s[n - 1] = pairs[n / 2].to_array()[0];
    }
}

/// `V[:I, c] . a` before its last steps, as [`affine`] forms it: the lane pair `even + odd`.
#[inline(always)]
fn column_partial<const I: usize>(column: &[f64], a: &Pairs) -> f64x2 {
    let (mut even, mut odd) = (f64x2::ZERO, f64x2::ZERO);
    let mut k = 0;
    while k + 4 <= I {
        even += load(column, k) * a[k / 2];
        odd += load(column, k + 2) * a[k / 2 + 1];
        k += 4;
    }
    if k + 2 <= I {
        even += load(column, k) * a[k / 2];
    }
    even + odd
}

/// [`affine`] with the layer's input and output in registers: `y_c = V[:, c] . [a; 1]` for the
/// `O` columns of a block with `I` inputs, two columns at a time, with the same arithmetic (so
/// the same bits) as [`affine`]. Keeping the values out of memory matters because the forward
/// pass is one dependency chain through the layers.
#[inline(always)]
pub fn affine_pairs<const I: usize, const O: usize>(block: &[f64], a: &Pairs) -> Pairs {
    const { assert!(I <= 2 * MAX_PAIRS && O <= 2 * MAX_PAIRS) };
    let block = &block[..(I + 1) * O];
    let last_input = if I % 2 == 1 { f64x2::splat(a[I / 2].to_array()[0]) } else { f64x2::ZERO };
    let mut y = [f64x2::ZERO; MAX_PAIRS];
    for (q, pair) in y.iter_mut().enumerate().take(O.div_ceil(2)) {
        let first = &block[2 * q * (I + 1)..(2 * q + 1) * (I + 1)];
        let [lo0, hi0] = column_partial::<I>(first, a).to_array();
        let (lo1, hi1, single1, bias1) = if 2 * q + 1 < O {
            let second = &block[(2 * q + 1) * (I + 1)..(2 * q + 2) * (I + 1)];
            let [lo1, hi1] = column_partial::<I>(second, a).to_array();
            (lo1, hi1, if I % 2 == 1 { second[I - 1] } else { 0.0 }, second[I])
        } else {
            (0.0, 0.0, 0.0, 0.0)
        };
        let mut sum = f64x2::new([lo0, lo1]) + f64x2::new([hi0, hi1]);
        if I % 2 == 1 {
            sum += f64x2::new([first[I - 1], single1]) * last_input;
        }
        *pair = sum + f64x2::new([first[I], bias1]);
    }
    y
}

/// Swish values and slopes of `n` pre-activations held as pairs ([`swish_layer`] in registers).
#[inline(always)]
pub fn swish_pairs(pre: &Pairs, n: usize) -> (Pairs, Pairs) {
    let (mut activations, mut slopes) = ([f64x2::ZERO; MAX_PAIRS], [f64x2::ZERO; MAX_PAIRS]);
    for q in 0..n.div_ceil(2) {
        (activations[q], slopes[q]) = swish_lanes(pre[q]);
    }
    (activations, slopes)
}

/// `back_j = act'(phi_j) sum_c V[j, c] delta_c` for a layer with `I` inputs: one reverse step
/// of eq. (DNN Gradient). `back` and `slopes` hold the `I` entries of the layer's input.
#[inline(always)]
pub fn backpropagate<const I: usize>(block: &[f64], delta: &[f64], slopes: &[f64], back: &mut [f64]) {
    // The sums stay in registers as lane pairs: even and odd columns accumulate separately
    // (two dependency chains), pair `k` holding inputs `2k, 2k + 1`; an odd last input is
    // the low lane of pair `I / 2`.
    let mut even = [f64x2::ZERO; MAX_PAIRS];
    let mut odd = [f64x2::ZERO; MAX_PAIRS];
    let mut columns = block.chunks_exact(I + 1).zip(delta);
    while let Some((column, &d)) = columns.next() {
        accumulate::<I>(&mut even, column, d);
        if let Some((column, &d)) = columns.next() {
            accumulate::<I>(&mut odd, column, d);
        }
    }
    let back = &mut back[..I];
    let slopes = &slopes[..I];
    let mut k = 0;
    while k + 2 <= I {
        store(back, k, (even[k / 2] + odd[k / 2]) * load(slopes, k));
        k += 2;
    }
    if k < I {
        back[k] = (even[k / 2] + odd[k / 2]).to_array()[0] * slopes[k];
    }
}

/// Lane pairs of the largest input size the SIMD kernels take.
const MAX_PAIRS: usize = 8;

/// `sum += d V[:I, c]` for one column, as lane pairs.
#[inline(always)]
fn accumulate<const I: usize>(sum: &mut [f64x2; MAX_PAIRS], column: &[f64], d: f64) {
    const { assert!(I <= 2 * MAX_PAIRS) };
    let dd = f64x2::splat(d);
    let mut k = 0;
    while k + 2 <= I {
        sum[k / 2] += load(column, k) * dd;
        k += 2;
    }
    if k < I {
        sum[k / 2] += f64x2::new([column[k] * d, 0.0]);
    }
}

/// The weight update of eq. (Developed Lb-ThNN) for one layer block with `I` inputs:
/// `out = alpha theta + cg g + cn w` with `g[:, c] = delta_c [a; 1]` (the gradient formed on the
/// fly; `w` is ignored unless `NOISY`). Returns `|out|^2` over the block.
///
/// Each column `[w_c0, ..., w_c(I-1), b_c]` runs as quads of lanes, then a pair, then a single
/// lane, then the bias; the layer input is loaded into registers once.
#[inline(always)]
pub fn update<const I: usize, const NOISY: bool>(
    theta: &[f64],
    out: &mut [f64],
    input: &[f64],
    delta: &[f64],
    alpha: f64,
    cg: f64,
    w: &[f64],
    cn: f64,
) -> f64 {
    const { assert!(I <= 4 * MAX_QUADS) };
    let quads = I / 4;
    let pair = I % 4 >= 2;
    let single = I % 2 == 1;
    let (pair_at, single_at) = (4 * quads, I - 1);
    let input = &input[..I];
    let mut input4 = [f64x4::ZERO; MAX_QUADS];
    for (q, lanes) in input4.iter_mut().enumerate().take(quads) {
        *lanes = load4(input, 4 * q);
    }
    let input2 = if pair { load(input, pair_at) } else { f64x2::ZERO };
    let input1 = if single { input[single_at] } else { 0.0 };

    let (alpha4, cn4) = (f64x4::splat(alpha), f64x4::splat(cn));
    let (alpha2, cn2) = (f64x2::splat(alpha), f64x2::splat(cn));
    let mut squares4 = f64x4::ZERO;
    let mut squares2 = f64x2::ZERO;
    let mut squares1 = 0.0;
    // Without noise `w` is empty; walk theta in its place so that the zip does not stop.
    let w_columns = if NOISY { w.chunks_exact(I + 1) } else { theta.chunks_exact(I + 1) };
    let columns = theta.chunks_exact(I + 1).zip(out.chunks_exact_mut(I + 1)).zip(w_columns);
    for (((t, u), wc), &d) in columns.zip(delta) {
        let g = cg * d;
        let g4 = f64x4::splat(g);
        for q in 0..quads {
            let k = 4 * q;
            let mut v = alpha4 * load4(t, k) + g4 * input4[q];
            if NOISY {
                v += cn4 * load4(wc, k);
            }
            store4(u, k, v);
            squares4 += v * v;
        }
        if pair {
            let mut v = alpha2 * load(t, pair_at) + f64x2::splat(g) * input2;
            if NOISY {
                v += cn2 * load(wc, pair_at);
            }
            store(u, pair_at, v);
            squares2 += v * v;
        }
        if single {
            let mut v = alpha * t[single_at] + g * input1;
            if NOISY {
                v += cn * wc[single_at];
            }
            u[single_at] = v;
            squares1 += v * v;
        }
        let mut b = alpha * t[I] + g;
        if NOISY {
            b += cn * wc[I];
        }
        u[I] = b;
        squares1 += b * b;
    }
    let [q0, q1, q2, q3] = squares4.to_array();
    let [p0, p1] = squares2.to_array();
    ((q0 + q1) + (q2 + q3)) + (p0 + p1) + squares1
}

/// Lane quads of the largest input size [`update`] takes.
const MAX_QUADS: usize = 4;

/// `e^x` for two lanes, for `x` in `[-708, 709]` (arguments outside are clamped to that range;
/// NaN gives an unspecified finite value, so callers must let NaN through by other means).
///
/// Table-driven (Tang's method): `x = (32 m + j) ln 2 / 32 + r` with `|r| <= ln 2 / 64`
/// (Cody-Waite, fdlibm's split of `ln 2`), `e^x = 2^m 2^(j/32) e^r` with `2^(j/32)` from
/// [`EXP2_FRACTIONS`], `e^r - 1` by its degree-6 Taylor polynomial (truncation error below 4e-18
/// relative) and `2^m` built in the exponent bits. Within 2 ulp of `f64::exp` over the whole
/// range (`tests/kernels.rs`).
#[inline(always)]
fn exp2_lanes(x: f64x2) -> f64x2 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: adding it rounds to an integer
                                                // fdlibm's split of ln 2 over 32: the high part has 21 trailing zero bits, so n LN2_HI_32 is
                                                // exact for the |n| < 2^15 that occur here.
    const LN2_HI_32: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000) / 32.0;
    const LN2_LO_32: f64 = f64::from_bits(0x3dea_39ef_3579_3c76) / 32.0;
    const C: [f64; 7] = [1.0, 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0];
    let s = |v: f64| f64x2::splat(v);
    let x = x.fast_max(s(-708.0)).fast_min(s(709.0));
    let t = x * s(32.0 * std::f64::consts::LOG2_E) + s(SHIFT);
    let n = t - s(SHIFT); // n = 32 m + j
    let r = (x - n * s(LN2_HI_32)) - n * s(LN2_LO_32);
    // e^r - 1 = r + r^2 (C2 + C3 r + C4 r^2 + C5 r^3 + C6 r^4).
    let r2 = r * r;
    let q = r + r2 * ((s(C[2]) + s(C[3]) * r) + r2 * ((s(C[4]) + s(C[5]) * r) + r2 * s(C[6])));
    // The low bits of t hold n (SHIFT's low 17 bits are zero): j = n mod 32, m = floor(n / 32).
    let bits: u64x2 = bytemuck::cast(t);
    let [b0, b1] = bits.to_array();
    let fraction = f64x2::new([EXP2_FRACTIONS[(b0 & 31) as usize], EXP2_FRACTIONS[(b1 & 31) as usize]]);
    let scale: f64x2 = bytemuck::cast(((bits >> 5) << 52) + u64x2::splat(1023 << 52));
    (fraction + fraction * q) * scale
}

/// `2^(j/32)` for `j = 0..32`, correctly rounded (computed to 60 digits with Python's
/// `decimal`: `float((Decimal(2).ln() * j / 32).exp())`).
#[rustfmt::skip]
static EXP2_FRACTIONS: [f64; 32] = {
    const BITS: [u64; 32] = [
        0x3ff0000000000000, 0x3ff059b0d3158574, 0x3ff0b5586cf9890f, 0x3ff11301d0125b51,
        0x3ff172b83c7d517b, 0x3ff1d4873168b9aa, 0x3ff2387a6e756238, 0x3ff29e9df51fdee1,
        0x3ff306fe0a31b715, 0x3ff371a7373aa9cb, 0x3ff3dea64c123422, 0x3ff44e086061892d,
        0x3ff4bfdad5362a27, 0x3ff5342b569d4f82, 0x3ff5ab07dd485429, 0x3ff6247eb03a5585,
        0x3ff6a09e667f3bcd, 0x3ff71f75e8ec5f74, 0x3ff7a11473eb0187, 0x3ff82589994cce13,
        0x3ff8ace5422aa0db, 0x3ff93737b0cdc5e5, 0x3ff9c49182a3f090, 0x3ffa5503b23e255d,
        0x3ffae89f995ad3ad, 0x3ffb7f76f2fb5e47, 0x3ffc199bdd85529c, 0x3ffcb720dcef9069,
        0x3ffd5818dcfba487, 0x3ffdfc97337b9b5f, 0x3ffea4afa2a490da, 0x3fff50765b6e4540,
    ];
    let mut values = [0.0; 32];
    let mut j = 0;
    while j < 32 {
        values[j] = f64::from_bits(BITS[j]);
        j += 1;
    }
    values
};

/// `e^x` of one scalar by [`exp2_lanes`]' arithmetic (for tests and for anyone checking it).
pub fn exp(x: f64) -> f64 {
    exp2_lanes(f64x2::splat(x)).to_array()[0]
}

/// Swish `a = y sigmoid(y)` and its slope `s + a (1 - s)`, `s = sigmoid(y)`, for two lanes.
#[inline(always)]
fn swish_lanes(y: f64x2) -> (f64x2, f64x2) {
    let one = f64x2::ONE;
    let sigmoid = one / (one + exp2_lanes(-y));
    let a = y * sigmoid; // NaN in y stays NaN here whatever exp returned
    (a, sigmoid + a * (one - sigmoid))
}

/// Swish value and slope of one scalar, by the same arithmetic as the vector lanes.
#[inline(always)]
pub fn swish(y: f64) -> (f64, f64) {
    let (a, s) = swish_lanes(f64x2::splat(y));
    (a.to_array()[0], s.to_array()[0])
}

/// Swish values and slopes of a layer's pre-activations.
#[inline(always)]
pub fn swish_layer(pre: &[f64], activations: &mut [f64], slopes: &mut [f64]) {
    let n = pre.len();
    let (activations, slopes) = (&mut activations[..n], &mut slopes[..n]);
    let mut k = 0;
    while k + 2 <= n {
        let (a, s) = swish_lanes(load(pre, k));
        store(activations, k, a);
        store(slopes, k, s);
        k += 2;
    }
    if k < n {
        (activations[k], slopes[k]) = swish(pre[k]);
    }
}

/// `a . b` with eight independent lanes (four two-lane accumulators), summed in a fixed order:
/// the same bits on every platform.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot of unequal lengths");
    let mut acc = [f64x2::ZERO; 4];
    let mut a8 = a.chunks_exact(8);
    let mut b8 = b.chunks_exact(8);
    for (ca, cb) in (&mut a8).zip(&mut b8) {
        for (j, lane) in acc.iter_mut().enumerate() {
            *lane += load(ca, 2 * j) * load(cb, 2 * j);
        }
    }
    let mut tail = 0.0;
    for (x, y) in a8.remainder().iter().zip(b8.remainder()) {
        tail += x * y;
    }
    let [lo, hi] = ((acc[0] + acc[1]) + (acc[2] + acc[3])).to_array();
    (lo + hi) + tail
}
