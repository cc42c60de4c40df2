//! The inner loops of one Lb-DNN step at the paper's layer sizes, in explicit two-lane SIMD.
//!
//! [`crate::network::Network`] calls these for layers whose input size is 5 or 10 (every layer
//! of the paper's network) and its plain loops for any other size; `tests/kernels.rs` checks
//! the two against each other. The lanes run along a column `[w_c0, ..., w_c(Lj-1), b_c]` of the
//! canonical layout (see [`crate::network`]), so that every load is contiguous.
//!
//! `wide::f64x2` maps to SSE2 on x86-64 (the baseline: no runtime dispatch), NEON on aarch64
//! and scalar pairs elsewhere. No fused multiply-add is used, so every lane rounds exactly as
//! the scalar IEEE operations would and a result is the same bits on every platform.

use wide::{f64x2, f64x4, u64x2};

#[inline(always)]
fn load4(s: &[f64], k: usize) -> f64x4 {
    f64x4::new([s[k], s[k + 1], s[k + 2], s[k + 3]])
}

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
    let input: &[f64; I] = input[..I].try_into().expect("layer input of I values");
    let (alpha2, cn2) = (f64x2::splat(alpha), f64x2::splat(cn));
    const { assert!(I <= 2 * MAX_PAIRS) };
    let mut squares = [f64x2::ZERO; MAX_PAIRS];
    let mut squares4 = [f64x4::ZERO; MAX_PAIRS / 2];
    let (alpha4, cn4) = (f64x4::splat(alpha), f64x4::splat(cn));
    let mut bias_squares = 0.0;
    let stride = I + 1;
    for (c, &d) in delta.iter().enumerate() {
        let range = c * stride..(c + 1) * stride;
        let (t, u) = (&theta[range.clone()], &mut out[range.clone()]);
        let wc = if NOISY { &w[range] } else { &[][..] };
        let g = cg * d;
        let g2 = f64x2::splat(g);
        let mut k = 0;
        let g4 = f64x4::splat(g);
        while k + 4 <= I {
            let mut v = alpha4 * load4(t, k) + g4 * load4(input, k);
            if NOISY {
                v += cn4 * load4(wc, k);
            }
            store4(u, k, v);
            squares4[k / 4] += v * v;
            k += 4;
        }
        while k + 2 <= I {
            let mut v = alpha2 * load(t, k) + g2 * load(input, k);
            if NOISY {
                v += cn2 * load(wc, k);
            }
            store(u, k, v);
            squares[k / 2] += v * v;
            k += 2;
        }
        if k < I {
            let mut v = alpha * t[k] + g * input[k];
            if NOISY {
                v += cn * wc[k];
            }
            u[k] = v;
            squares[k / 2] += f64x2::new([v * v, 0.0]);
        }
        let mut b = alpha * t[I] + g;
        if NOISY {
            b += cn * wc[I];
        }
        u[I] = b;
        bias_squares += b * b;
    }
    let [lo, hi] = squares.iter().fold(f64x2::ZERO, |total, &pair| total + pair).to_array();
    let [q0, q1, q2, q3] = squares4.iter().fold(f64x4::ZERO, |total, &quad| total + quad).to_array();
    (lo + hi) + ((q0 + q1) + (q2 + q3)) + bias_squares
}

/// `e^x` for two lanes, for `x` in `[-708, 709]` (arguments outside are clamped to that range;
/// NaN gives an unspecified finite value, so callers must let NaN through by other means).
///
/// Cody-Waite reduction `x = n ln 2 + r`, `|r| <= ln 2 / 2`, the degree-13 Taylor polynomial
/// of `e^r` (truncation error below 5e-18 relative) by Estrin's scheme, and `2^n` built in the
/// exponent bits. Within 2 ulp of `f64::exp` over the whole range (`tests/kernels.rs`).
#[inline(always)]
fn exp2_lanes(x: f64x2) -> f64x2 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: adding it rounds to an integer
    // fdlibm's split of ln 2: LN2_HI has 21 trailing zero bits, so n LN2_HI is exact.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-1
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
    const C: [f64; 14] = {
        let mut c = [1.0f64; 14];
        let mut k = 2;
        while k < 14 {
            c[k] = c[k - 1] / k as f64;
            k += 1;
        }
        c
    };
    let s = |v: f64| f64x2::splat(v);
    let x = x.fast_max(s(-708.0)).fast_min(s(709.0));
    let t = x * s(std::f64::consts::LOG2_E) + s(SHIFT);
    let n = t - s(SHIFT);
    let r = (x - n * s(LN2_HI)) - n * s(LN2_LO);
    let r2 = r * r;
    let r4 = r2 * r2;
    // e^r - 1 = r + r^2 P(r), P(r) = sum_{k=2}^{13} r^(k-2) / k!, grouped in pairs (Estrin).
    let pair = |k: usize| s(C[k]) + s(C[k + 1]) * r;
    let low = pair(2) + r2 * pair(4);
    let mid = pair(6) + r2 * pair(8);
    let high = pair(10) + r2 * pair(12);
    let q = r + r2 * (low + r4 * (mid + r4 * high));
    // 2^n: n + 1023 in the exponent field. The low bits of t hold n (SHIFT's are zero).
    let bits: u64x2 = bytemuck::cast(t);
    let scale: f64x2 = bytemuck::cast((bits + u64x2::splat(1023)) << 52);
    (s(1.0) + q) * scale
}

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
