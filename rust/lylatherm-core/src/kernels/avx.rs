//! The weight update ([`super::update`]) in 256-bit AVX registers, chosen at run time.
//!
//! The crate is built for the x86-64 baseline (SSE2), where [`wide::f64x4`] is two 128-bit
//! registers. The update is the one kernel bound by arithmetic throughput rather than by a
//! dependency chain, so on a processor with AVX it runs [`super::update`] again, compiled with
//! AVX enabled and with [`Avx4`] as its lanes: half the instructions for the quads. Each lane still rounds as
//! the scalar operation would and the lanes are combined in the same order, so the result is
//! the same bits as the SSE2 build (`tests/kernels.rs` checks this).
//!
//! This module holds the crate's only `unsafe` code: the AVX intrinsics and the call into the
//! AVX-enabled function, each behind a check that the processor has AVX.
#![allow(unsafe_code)]

use super::{Lanes4, LayerUpdate};
use std::arch::x86_64::{__m256d, _mm256_add_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd};

/// Whether this processor has AVX (the standard library caches the answer).
#[inline(always)]
pub fn available() -> bool {
    std::is_x86_feature_detected!("avx")
}

/// Four lanes in one AVX register.
///
/// Private to this module and only created inside [`update_avx`], which runs only once
/// [`available`] has returned true; that is what makes the intrinsics below sound.
#[derive(Clone, Copy)]
struct Avx4(__m256d);

impl Lanes4 for Avx4 {
    #[inline(always)]
    fn zero() -> Self {
        // SAFETY: Avx4 values exist only on processors with AVX (see the type's docs).
        Self(unsafe { _mm256_setzero_pd() })
    }
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: as in `zero`.
        Self(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn load(s: &[f64], k: usize) -> Self {
        let lanes: [f64; 4] = s[k..k + 4].try_into().expect("four lanes");
        Self(bytemuck::cast(lanes))
    }
    #[inline(always)]
    fn store(self, s: &mut [f64], k: usize) {
        s[k..k + 4].copy_from_slice(&self.to_array());
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        bytemuck::cast(self.0)
    }
    #[inline(always)]
    fn from_array(lanes: [f64; 4]) -> Self {
        Self(bytemuck::cast(lanes))
    }
}

impl std::ops::Add for Avx4 {
    type Output = Self;
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        // SAFETY: as in `Avx4::zero`.
        Self(unsafe { _mm256_add_pd(self.0, other.0) })
    }
}

impl std::ops::Mul for Avx4 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, other: Self) -> Self {
        // SAFETY: as in `Avx4::zero`.
        Self(unsafe { _mm256_mul_pd(self.0, other.0) })
    }
}

impl std::ops::AddAssign for Avx4 {
    #[inline(always)]
    fn add_assign(&mut self, other: Self) {
        *self = *self + other;
    }
}

/// [`super::update`] compiled with AVX, on [`Avx4`] lanes.
#[target_feature(enable = "avx")]
fn update_avx<const I: usize, const NOISY: bool>(u: &LayerUpdate, out: &mut [f64]) -> f64 {
    super::update::<Avx4, I, NOISY>(u, out)
}

/// [`super::update`] on AVX lanes when the processor has AVX (then `Some(|out|^2)`), else
/// `None` and `out` untouched.
#[inline(always)]
pub fn update<const I: usize, const NOISY: bool>(u: &LayerUpdate, out: &mut [f64]) -> Option<f64> {
    // SAFETY: the processor has AVX, the only feature `update_avx` enables.
    available().then(|| unsafe { update_avx::<I, NOISY>(u, out) })
}
