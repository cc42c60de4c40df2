//! The lanes stream's normals: its table is the normal's ziggurat, its kernels agree bit for bit
//! at every vector width, and its portable kernel equals an independent reference written from
//! the stream's definition with `rand_xoshiro`'s generator and `f64::exp`. (The distribution
//! tests on 10^7 draws are `tests/test_normals.py`.)

use lylatherm_core::cpu::Simd;
use lylatherm_core::randomness::lanes::table::{LAYERS, LAYER_AREA, LAYER_F, LAYER_X, TAIL_START};
use lylatherm_core::randomness::lanes::{LaneGenerator, LANES};
use lylatherm_core::randomness::{noise_stream, Generator};
use rand::Rng;

#[test]
fn the_table_is_the_ziggurat_of_the_normal() {
    assert_eq!(LAYER_X.len(), LAYERS + 1);
    assert_eq!(LAYER_X[1], TAIL_START);
    assert_eq!((LAYER_X[LAYERS], LAYER_F[LAYERS]), (0.0, 1.0), "the top layer closes at 0");
    for i in 0..=LAYERS {
        let x = LAYER_X[i];
        assert!((LAYER_F[i] - (-x * x / 2.0).exp()).abs() <= 2e-16, "f_{i} = exp(-x_{i}^2 / 2)");
        if i < LAYERS {
            assert!(LAYER_X[i + 1] < x, "x decreasing at {i}");
        }
    }
    // Equal areas: the base layer's rectangle x_0 f(r) stands for [0, r] x f(r) plus the tail.
    assert!((LAYER_X[0] * LAYER_F[1] / LAYER_AREA - 1.0).abs() < 1e-14);
    for i in 1..LAYERS {
        let area = LAYER_X[i] * (LAYER_F[i + 1] - LAYER_F[i]);
        assert!((area / LAYER_AREA - 1.0).abs() < 1e-11, "layer {i}: area {area} against {LAYER_AREA}");
    }
    // The tail: v = r f(r) + the integral beyond r (by Simpson's rule on [r, r + 12]).
    let (r, h) = (TAIL_START, 12.0 / 20_000.0);
    let f = |x: f64| (-x * x / 2.0).exp();
    let integral = (0..20_000)
        .map(|k| {
            let a = r + k as f64 * h;
            h / 6.0 * (f(a) + 4.0 * f(a + h / 2.0) + f(a + h))
        })
        .sum::<f64>();
    assert!(((r * f(r) + integral) / LAYER_AREA - 1.0).abs() < 1e-10);
}

/// The stream from its definition: eight `Xoshiro256PlusPlus` lanes and the repair generator,
/// the test `|u x_i| < x_(i+1)` in floating point, the wedge compared with `f64::exp` itself
/// and rand_distr's tail, one slot after another.
struct Reference {
    lanes: Vec<Generator>,
    repair: Generator,
    /// Draws by path: accepted at once, wedge, tail.
    paths: [usize; 3],
}

impl Reference {
    fn new(seed: u64) -> Self {
        let mut rng = noise_stream(seed);
        let mut lanes = Vec::new();
        for _ in 0..LANES {
            lanes.push(rng.clone());
            rng.jump();
        }
        Reference { lanes, repair: rng, paths: [0; 3] }
    }

    fn attempt(bits: u64) -> (usize, f64) {
        let layer = (bits % LAYERS as u64) as usize;
        let m = bits >> 12;
        let u = (m as f64 - (1u64 << 51) as f64) / (1u64 << 51) as f64;
        (layer, u * LAYER_X[layer])
    }

    fn repair(&mut self, mut layer: usize, mut x: f64) -> f64 {
        loop {
            if layer == 0 {
                self.paths[2] += 1;
                let open01 = |b: u64| f64::from_bits((b >> 12) | 0x3ff0_0000_0000_0000) - (1.0 - f64::EPSILON / 2.0);
                let (mut a, mut y) = (1.0f64, 0.0f64);
                while -2.0 * y < a * a {
                    a = open01(self.repair.next_u64()).ln() / TAIL_START;
                    y = open01(self.repair.next_u64()).ln();
                }
                return if x < 0.0 { a - TAIL_START } else { TAIL_START - a };
            }
            let v = (self.repair.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            let next = self.repair.next_u64();
            if LAYER_F[layer + 1] + (LAYER_F[layer] - LAYER_F[layer + 1]) * v < (-x * x / 2.0).exp() {
                self.paths[1] += 1;
                return x;
            }
            (layer, x) = Self::attempt(next);
            if x.abs() < LAYER_X[layer + 1] {
                self.paths[1] += 1;
                return x;
            }
        }
    }

    fn fill(&mut self, out: &mut [f64], scale: f64) {
        for round in out.chunks_mut(LANES) {
            let words: Vec<u64> = self.lanes.iter_mut().map(|g| g.next_u64()).collect();
            for (o, &bits) in round.iter_mut().zip(&words) {
                let (layer, x) = Self::attempt(bits);
                let z = if x.abs() < LAYER_X[layer + 1] {
                    self.paths[0] += 1;
                    x
                } else {
                    self.repair(layer, x)
                };
                *o = scale * z;
            }
        }
    }
}

/// Lengths that start and end rounds and blocks (of 32 rounds) anywhere.
const LENGTHS: [usize; 12] = [995, 1, 7, 8, 9, 63, 64, 255, 256, 257, 1000, 4099];

#[test]
fn the_portable_kernel_is_the_stream_as_defined() {
    let mut total = 0;
    let mut paths = [0; 3];
    for seed in [0u64, 1, 12345] {
        let mut reference = Reference::new(seed);
        let mut lanes = LaneGenerator::new(&noise_stream(seed));
        for i in 0..1_800 {
            let n = LENGTHS[i % LENGTHS.len()];
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            lanes.fill_portable(&mut a, 0.5, lylatherm_core::math::MathLibrary::System);
            reference.fill(&mut b, 0.5);
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                assert_eq!(x.to_bits(), y.to_bits(), "seed {seed}, fill {i}, slot {k}");
            }
            total += n;
        }
        for (p, q) in paths.iter_mut().zip(reference.paths) {
            *p += q;
        }
    }
    // 0.428% of first attempts leave the common case (1 - mean of x_(i+1) / x_i over the
    // layers), against 1.49% with rand_distr's 256 layers.
    let rejected = (paths[1] + paths[2]) as f64 / total as f64;
    assert!(total > 3_000_000 && (0.0040..0.0046).contains(&rejected), "{rejected} of {total} draws rejected");
    assert!(paths[2] > 0 && paths[1] > 10_000, "paths {paths:?}");
}

#[test]
fn every_kernel_gives_the_same_bits() {
    let mut compared = 0;
    for seed in [3u64, 99] {
        let portable = LaneGenerator::new(&noise_stream(seed));
        let (mut avx2, mut avx512, mut dispatched, mut portable) =
            (portable.clone(), portable.clone(), portable.clone(), portable);
        for i in 0..600 {
            let n = LENGTHS[i % LENGTHS.len()];
            let mut expected = vec![0.0; n];
            portable.fill_portable(&mut expected, 0.25, lylatherm_core::math::MathLibrary::System);
            let mut got = vec![0.0; n];
            dispatched.fill(&mut got, 0.25, lylatherm_core::math::MathLibrary::System);
            assert_eq!(got, expected, "dispatched kernel, seed {seed}, fill {i}");
            if avx2.fill_at(Simd::Avx2, &mut got, 0.25, lylatherm_core::math::MathLibrary::System) {
                assert_eq!(got, expected, "AVX2, seed {seed}, fill {i}");
                compared += 1;
            }
            if avx512.fill_at(Simd::Avx512, &mut got, 0.25, lylatherm_core::math::MathLibrary::System) {
                assert_eq!(got, expected, "AVX-512, seed {seed}, fill {i}");
                compared += 1;
            }
        }
        assert_eq!(portable, dispatched, "the generators end in the same state");
        if std::is_x86_feature_detected!("avx2") {
            assert_eq!(portable, avx2);
        }
        if std::is_x86_feature_detected!("avx512f") {
            assert_eq!(portable, avx512);
        }
    }
    eprintln!("{compared} vector fills compared with the portable kernel");
}

#[test]
fn lane_zero_is_the_sequential_noise_stream() {
    // Lane 0's words are the noise stream's own: the first slot's attempt comes from its first word.
    let mut rng = noise_stream(5);
    let first = rng.next_u64();
    let (layer, x) = Reference::attempt(first);
    assert!(x.abs() < LAYER_X[layer + 1], "seed 5's first attempt is accepted at once");
    let mut out = [0.0; 1];
    LaneGenerator::new(&noise_stream(5)).fill_portable(&mut out, 1.0, lylatherm_core::math::MathLibrary::System);
    assert_eq!(out[0], x);
}
