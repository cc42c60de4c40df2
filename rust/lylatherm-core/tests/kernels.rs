//! The SIMD layer kernels (`lylatherm_core::kernels`, used at input sizes 5 and 10) against the
//! plain loops (`lylatherm_core::network::plain`, used at every other size), and the kernels'
//! own `exp` against `f64::exp`.

use lylatherm_core::kernels;
use lylatherm_core::network::plain;
use lylatherm_core::randomness::weight_stream;
use rand_distr::{Distribution, StandardNormal};

fn normals(seed: u64, n: usize) -> Vec<f64> {
    let mut rng = weight_stream(seed);
    (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
}

/// Relative agreement of two vectors (the kernels sum in a different order).
fn assert_close(simd: &[f64], plain: &[f64], what: &str) {
    let scale = plain.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
    for (i, (a, b)) in simd.iter().zip(plain).enumerate() {
        assert!((a - b).abs() <= 1e-14 * scale, "{what}[{i}]: simd {a} plain {b}");
    }
}

fn check_size<const I: usize>(outputs: usize) {
    let block = normals(1, (I + 1) * outputs);
    let input = normals(2, I);
    let delta = normals(3, outputs);
    let slopes = normals(4, I);
    let theta = normals(5, (I + 1) * outputs);
    let w = normals(6, (I + 1) * outputs);

    let (mut simd, mut reference) = (vec![0.0; outputs], vec![0.0; outputs]);
    kernels::affine::<I>(&block, &input, &mut simd);
    plain::affine_kernel(I, &block, &input, &mut reference);
    assert_close(&simd, &reference, "affine");

    let (mut simd, mut reference) = (vec![0.0; I], vec![0.0; I]);
    kernels::backpropagate::<I>(&block, &delta, &slopes, &mut simd);
    plain::backprop_kernel(I, &block, &delta, &slopes, &mut reference);
    assert_close(&simd, &reference, "backpropagate");

    let p = (I + 1) * outputs;
    for noisy in [false, true] {
        let (mut simd, mut reference) = (vec![0.0; p], vec![0.0; p]);
        let (sq_simd, sq_plain) = if noisy {
            (
                kernels::update::<I, true>(&theta, &mut simd, &input, &delta, 0.99, 0.3, &w, 0.7),
                plain::update_kernel::<true>(I, &theta, &mut reference, &input, &delta, 0.99, 0.3, &w, 0.7),
            )
        } else {
            (
                kernels::update::<I, false>(&theta, &mut simd, &input, &delta, 0.99, 0.3, &[], 0.0),
                plain::update_kernel::<false>(I, &theta, &mut reference, &input, &delta, 0.99, 0.3, &[], 0.0),
            )
        };
        assert_close(&simd, &reference, "update");
        let direct: f64 = reference.iter().map(|v| v * v).sum();
        assert!((sq_simd - direct).abs() <= 1e-13 * direct, "update |out|^2 {sq_simd} vs {direct}");
        assert!((sq_plain - direct).abs() <= 1e-13 * direct);
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn simd_kernels_agree_with_plain_loops_at_the_paper_sizes() {
    check_size::<5>(10);
    check_size::<10>(10);
    check_size::<10>(5);
    check_size::<10>(1);
    check_size::<10>(2);
    check_size::<10>(3);
    check_size::<5>(3);
}

#[test]
fn dot_agrees_with_a_plain_sum_at_every_length() {
    for n in 0..40 {
        let (a, b) = (normals(7, n), normals(8, n));
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((kernels::dot(&a, &b) - plain).abs() < 1e-13, "n = {n}");
    }
}

/// Distance in units in the last place.
fn ulps(a: f64, b: f64) -> u64 {
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
}

#[test]
fn exp_is_within_two_ulp_of_libm_over_the_whole_range() {
    let mut worst = 0;
    let n = 400_000;
    for i in 0..=n {
        let x = -708.0 + 1417.0 * i as f64 / n as f64;
        worst = worst.max(ulps(kernels::exp(x), x.exp()));
    }
    for x in normals(9, 100_000).iter().map(|z| 3.0 * z) {
        worst = worst.max(ulps(kernels::exp(x), x.exp()));
    }
    for x in [0.0, -0.0, 1e-300, -1e-300, 1e-10, 0.5 * std::f64::consts::LN_2, 709.0, -708.0] {
        worst = worst.max(ulps(kernels::exp(x), x.exp()));
    }
    assert!(worst <= 2, "worst error {worst} ulp");
    // Outside the range the argument is clamped: still finite and monotone at the ends.
    assert!(kernels::exp(1e6).is_finite() && kernels::exp(1e6) >= kernels::exp(709.0));
    assert_eq!(kernels::exp(-1e6), kernels::exp(-708.0));
}

#[test]
fn swish_matches_its_definition_and_lets_nan_through() {
    for y in normals(10, 10_000).iter().map(|z| 4.0 * z).chain([0.0, -40.0, 40.0, -800.0, 800.0]) {
        let (a, slope) = kernels::swish(y);
        let s = 1.0 / (1.0 + (-y).exp());
        let (a_ref, slope_ref) = (y * s, s + y * s * (1.0 - s));
        // Relative, and absolute below 1e-300 (for y < -708 the clamped e^-y leaves a ~1e-305).
        assert!((a - a_ref).abs() <= 4.0 * f64::EPSILON * a_ref.abs() + 1e-300, "swish({y})");
        assert!((slope - slope_ref).abs() <= 8.0 * f64::EPSILON * slope_ref.abs().max(1.0), "swish'({y})");
    }
    let (a, slope) = kernels::swish(f64::NAN);
    assert!(a.is_nan() && slope.is_nan());
    let mut out = [0.0; 3];
    let mut slopes = [0.0; 3];
    kernels::swish_layer(&[1.0, f64::NAN, -2.0], &mut out, &mut slopes);
    assert!(out[1].is_nan() && out[0].is_finite() && out[2].is_finite());
}

/// The forward pass's register kernels give the layer-by-layer kernels' bits.
fn check_pairs<const I: usize, const O: usize>() {
    let block = normals(11, (I + 1) * O);
    let input = normals(12, I);
    let mut by_layer = vec![0.0; O];
    kernels::affine::<I>(&block, &input, &mut by_layer);
    let y = kernels::affine_pairs::<I, O>(&block, &kernels::to_pairs(&input, I));
    let mut in_registers = vec![0.0; O];
    kernels::store_pairs(&y, &mut in_registers, O);
    assert_eq!(bits(&in_registers), bits(&by_layer), "affine_pairs, I = {I}, O = {O}");

    let (mut a, mut s) = (vec![0.0; O], vec![0.0; O]);
    kernels::swish_layer(&by_layer, &mut a, &mut s);
    let (a_pairs, s_pairs) = kernels::swish_pairs(&y, O);
    let (mut a2, mut s2) = (vec![0.0; O], vec![0.0; O]);
    kernels::store_pairs(&a_pairs, &mut a2, O);
    kernels::store_pairs(&s_pairs, &mut s2, O);
    assert_eq!(bits(&a2), bits(&a), "swish_pairs values, O = {O}");
    assert_eq!(bits(&s2), bits(&s), "swish_pairs slopes, O = {O}");
}

#[test]
fn register_kernels_agree_with_layer_kernels_bit_for_bit() {
    check_pairs::<5, 10>();
    check_pairs::<10, 10>();
    check_pairs::<10, 5>();
    check_pairs::<10, 1>();
    check_pairs::<5, 3>();
}

/// The paper network's forward pass (values kept in registers between layers) equals the layer
/// kernels chained through memory, bit for bit.
#[test]
fn paper_forward_pass_equals_the_layer_kernels_chained() {
    use lylatherm_core::network::{Activation, Network, NetworkShape};
    let shape = NetworkShape::paper(Activation::Swish);
    let mut network = Network::new(shape).unwrap();
    let theta: Vec<f64> = normals(13, network.parameter_count()).iter().map(|v| 0.4 * v).collect();
    for seed in [14, 15, 16] {
        let x = normals(seed, 5);
        let phi = network.forward(&x, &theta).to_vec();

        let sizes = shape.layer_sizes();
        let (mut a, mut offset) = (x.clone(), 0);
        let mut chained = Vec::new();
        for (l, w) in sizes.windows(2).enumerate() {
            let (i, o) = (w[0], w[1]);
            let block = &theta[offset..offset + (i + 1) * o];
            offset += (i + 1) * o;
            let mut y = vec![0.0; o];
            match i {
                5 => kernels::affine::<5>(block, &a, &mut y),
                10 => kernels::affine::<10>(block, &a, &mut y),
                _ => unreachable!("the paper's layers have 5 or 10 inputs"),
            }
            if l + 2 < sizes.len() {
                let mut slopes = vec![0.0; o];
                a = vec![0.0; o];
                kernels::swish_layer(&y, &mut a, &mut slopes);
            } else {
                chained = y;
            }
        }
        assert_eq!(bits(&phi), bits(&chained), "x = {x:?}");
    }
}
