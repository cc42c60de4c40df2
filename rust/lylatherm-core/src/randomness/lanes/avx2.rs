//! The AVX2 kernel of the lanes stream: the eight lanes as two registers of four `u64`.
//!
//! This module and [`super::avx512`] hold the crate's only `unsafe` code: the call into a
//! function compiled for a CPU feature, after checking that the CPU has it, and the table
//! gathers, whose indices are masked below the table's 1024 layers.
#![allow(unsafe_code)]

use std::arch::x86_64::*;

use super::table::LAYER_X;
use super::{fill_by_rounds, Repairs, Round, LANES};

/// [`super::LaneGenerator::fill`] by this kernel, if this CPU has AVX2; `false`, and
/// nothing drawn, if it has not.
pub(super) fn fill(lanes: &mut [[u64; LANES]; 4], repairs: Repairs<'_>, out: &mut [f64], scale: f64) -> bool {
    if !std::is_x86_feature_detected!("avx2") {
        return false;
    }
    // SAFETY: the CPU has AVX2 (checked just above), the only target feature `fill_avx2`
    // enables.
    unsafe { fill_avx2(lanes, repairs, out, scale) };
    true
}

#[target_feature(enable = "avx2")]
fn fill_avx2(lanes: &mut [[u64; LANES]; 4], repairs: Repairs<'_>, out: &mut [f64], scale: f64) {
    let half = |k: usize, h: usize| -> __m256i {
        bytemuck::cast::<[u64; 4], __m256i>(lanes[k][4 * h..4 * h + 4].try_into().expect("4 lanes"))
    };
    let mut a = [half(0, 0), half(1, 0), half(2, 0), half(3, 0)];
    let mut b = [half(0, 1), half(1, 1), half(2, 1), half(3, 1)];
    let scale_v = _mm256_set1_pd(scale);
    fill_by_rounds(out, scale, repairs, || {
        let (bits_a, bits_b) = (next(&mut a), next(&mut b));
        let (xa, accepted_a) = common(bits_a);
        let (xb, accepted_b) = common(bits_b);
        Round {
            values: bytemuck::cast([_mm256_mul_pd(xa, scale_v), _mm256_mul_pd(xb, scale_v)]),
            words: bytemuck::cast([bits_a, bits_b]),
            rejected: !(accepted_a | accepted_b << 4) as u8,
        }
    });
    for k in 0..4 {
        lanes[k][..4].copy_from_slice(&bytemuck::cast::<__m256i, [u64; 4]>(a[k]));
        lanes[k][4..].copy_from_slice(&bytemuck::cast::<__m256i, [u64; 4]>(b[k]));
    }
}

/// `v` rotated left by `L` bits (`R = 64 - L`).
#[target_feature(enable = "avx2")]
#[inline]
fn rotate_left<const L: i32, const R: i32>(v: __m256i) -> __m256i {
    _mm256_or_si256(_mm256_slli_epi64::<L>(v), _mm256_srli_epi64::<R>(v))
}

/// One xoshiro256++ step of four lanes (state words `s`), returning their words.
#[target_feature(enable = "avx2")]
#[inline]
fn next(s: &mut [__m256i; 4]) -> __m256i {
    let word = _mm256_add_epi64(rotate_left::<23, 41>(_mm256_add_epi64(s[0], s[3])), s[0]);
    let t = _mm256_slli_epi64::<17>(s[1]);
    s[2] = _mm256_xor_si256(s[2], s[0]);
    s[3] = _mm256_xor_si256(s[3], s[1]);
    s[1] = _mm256_xor_si256(s[1], s[2]);
    s[0] = _mm256_xor_si256(s[0], s[3]);
    s[2] = _mm256_xor_si256(s[2], t);
    s[3] = rotate_left::<45, 19>(s[3]);
    word
}

/// The ziggurat's common case for four words: `x = u x_i` and the lanes with `|x| < x_(i+1)`
/// (bit mask), exactly as `ziggurat::attempt` computes them lane by lane.
#[target_feature(enable = "avx2")]
#[inline]
fn common(bits: __m256i) -> (__m256d, i32) {
    let layer = _mm256_and_si256(bits, _mm256_set1_epi64x(super::LAYER_MASK as i64));
    // SAFETY: every index is below 1024 (masked), and both gathers read within `LAYER_X[..1025]`.
    let (x_i, x_next) = unsafe {
        (_mm256_i64gather_pd::<8>(LAYER_X.as_ptr(), layer), _mm256_i64gather_pd::<8>(LAYER_X[1..].as_ptr(), layer))
    };
    // `u = 2 (1 + (b >> 12) 2^-52) - 3`, as `ziggurat::attempt` forms it.
    let u_bits = _mm256_or_si256(_mm256_srli_epi64::<12>(bits), _mm256_set1_epi64x(0x4000_0000_0000_0000));
    let x = _mm256_mul_pd(_mm256_sub_pd(_mm256_castsi256_pd(u_bits), _mm256_set1_pd(3.0)), x_i);
    let magnitude = _mm256_andnot_pd(_mm256_set1_pd(-0.0), x);
    (x, _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(magnitude, x_next)))
}
