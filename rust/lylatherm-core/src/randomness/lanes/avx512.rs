//! The AVX-512 kernel of the lanes stream: the eight lanes as one register of eight `u64`.
//! (Its `unsafe` code is of the same two kinds as [`super::avx2`]'s.)
#![allow(unsafe_code)]

use std::arch::x86_64::*;

use super::table::LAYER_X;
use super::{fill_by_rounds, Repairs, Round, LANES};

/// [`super::LaneGenerator::fill`] by this kernel, if this CPU has AVX-512F; `false`, and
/// nothing drawn, if it has not.
pub(super) fn fill(lanes: &mut [[u64; LANES]; 4], repairs: Repairs<'_>, out: &mut [f64], scale: f64) -> bool {
    if !std::is_x86_feature_detected!("avx512f") {
        return false;
    }
    // SAFETY: the CPU has AVX-512F (checked just above), the only target feature `fill_avx512`
    // enables.
    unsafe { fill_avx512(lanes, repairs, out, scale) };
    true
}

/// Eight `u64` as a register.
#[target_feature(enable = "avx512f")]
#[inline]
fn from_array(words: &[u64; LANES]) -> __m512i {
    let [lo, hi]: [__m256i; 2] = bytemuck::cast(*words);
    _mm512_inserti64x4::<1>(_mm512_castsi256_si512(lo), hi)
}

/// A register as eight `u64`.
#[target_feature(enable = "avx512f")]
#[inline]
fn to_array(v: __m512i) -> [u64; LANES] {
    bytemuck::cast([_mm512_castsi512_si256(v), _mm512_extracti64x4_epi64::<1>(v)])
}

#[target_feature(enable = "avx512f")]
fn fill_avx512(lanes: &mut [[u64; LANES]; 4], repairs: Repairs<'_>, out: &mut [f64], scale: f64) {
    let mut s = [from_array(&lanes[0]), from_array(&lanes[1]), from_array(&lanes[2]), from_array(&lanes[3])];
    let scale_v = _mm512_set1_pd(scale);
    fill_by_rounds(out, scale, repairs, || {
        let bits = next(&mut s);
        let (x, accepted) = common(bits);
        let scaled = _mm512_mul_pd(x, scale_v);
        let halves = [_mm512_castpd512_pd256(scaled), _mm512_extractf64x4_pd::<1>(scaled)];
        Round { values: bytemuck::cast(halves), words: to_array(bits), rejected: !accepted }
    });
    for k in 0..4 {
        lanes[k] = to_array(s[k]);
    }
}

/// One xoshiro256++ step of the eight lanes (state words `s`), returning their words.
#[target_feature(enable = "avx512f")]
#[inline]
fn next(s: &mut [__m512i; 4]) -> __m512i {
    let word = _mm512_add_epi64(_mm512_rol_epi64::<23>(_mm512_add_epi64(s[0], s[3])), s[0]);
    let t = _mm512_slli_epi64::<17>(s[1]);
    s[2] = _mm512_xor_si512(s[2], s[0]);
    s[3] = _mm512_xor_si512(s[3], s[1]);
    s[1] = _mm512_xor_si512(s[1], s[2]);
    s[0] = _mm512_xor_si512(s[0], s[3]);
    s[2] = _mm512_xor_si512(s[2], t);
    s[3] = _mm512_rol_epi64::<45>(s[3]);
    word
}

/// The ziggurat's common case for eight words: `x = u x_i` and the lanes with
/// `|x| < x_(i+1)` (bit mask), exactly as `ziggurat::attempt` computes them lane by lane.
#[target_feature(enable = "avx512f")]
#[inline]
fn common(bits: __m512i) -> (__m512d, u8) {
    let layer = _mm512_and_si512(bits, _mm512_set1_epi64(super::LAYER_MASK as i64));
    // SAFETY: every index is below 1024 (masked), and both gathers read within `LAYER_X[..1025]`.
    let (x_i, x_next) = unsafe {
        (_mm512_i64gather_pd::<8>(layer, LAYER_X.as_ptr()), _mm512_i64gather_pd::<8>(layer, LAYER_X[1..].as_ptr()))
    };
    let u_bits = _mm512_or_si512(_mm512_srli_epi64::<12>(bits), _mm512_set1_epi64(0x4000_0000_0000_0000));
    let x = _mm512_mul_pd(_mm512_sub_pd(_mm512_castsi512_pd(u_bits), _mm512_set1_pd(3.0)), x_i);
    let magnitude = _mm512_castsi512_pd(_mm512_and_si512(_mm512_castpd_si512(x), _mm512_set1_epi64(i64::MAX)));
    (x, _mm512_cmp_pd_mask::<_CMP_LT_OQ>(magnitude, x_next))
}
