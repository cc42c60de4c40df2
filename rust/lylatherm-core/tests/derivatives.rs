//! Finite differences against the analytic `Phi'^T e` (one reverse pass) and the Jacobian.

use lylatherm_core::network::{dot, Activation, Network, NetworkShape};
use lylatherm_core::randomness::weight_stream;
use rand_distr::{Distribution, StandardNormal};

fn random_vector(seed: u64, n: usize, scale: f64) -> Vec<f64> {
    let mut rng = weight_stream(seed);
    (0..n)
        .map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            scale * z
        })
        .collect()
}

/// Central differences of `theta -> e . Phi(x, theta)`.
fn finite_difference_vjp(network: &mut Network, x: &[f64], theta: &[f64], e: &[f64]) -> Vec<f64> {
    let h = 1e-6;
    let mut probe = theta.to_vec();
    (0..theta.len())
        .map(|i| {
            probe[i] = theta[i] + h;
            let up = dot(network.forward(x, &probe), e);
            probe[i] = theta[i] - h;
            let down = dot(network.forward(x, &probe), e);
            probe[i] = theta[i];
            (up - down) / (2.0 * h)
        })
        .collect()
}

fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    diff / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

#[test]
fn vjp_matches_finite_differences_for_both_activations() {
    for activation in [Activation::Swish, Activation::Tanh] {
        for seed in 0..3 {
            let shape = NetworkShape::paper(activation);
            let mut network = Network::new(shape).unwrap();
            let mut theta = vec![0.0; network.parameter_count()];
            network.kaiming_normal(&mut weight_stream(seed), &mut theta);
            // Non-zero biases too, so the bias rows of the gradient are exercised.
            for (t, b) in theta.iter_mut().zip(random_vector(seed + 100, 995, 0.1)) {
                *t += b;
            }
            let x = random_vector(seed + 10, 5, 1.0);
            let e = random_vector(seed + 20, 5, 1.0);
            network.forward(&x, &theta);
            let mut grad = vec![0.0; 995];
            network.vjp(&theta, &e, &mut grad);
            let fd = finite_difference_vjp(&mut network, &x, &theta, &e);
            let err = relative_error(&grad, &fd);
            assert!(err < 1e-6, "{activation:?} seed {seed}: relative error {err}");
            // theta . (Phi'^T e) from the neuron identity agrees with the explicit dot product.
            network.forward(&x, &theta);
            network.backpropagate(&theta, &e);
            let direct = dot(&theta, &grad);
            assert!((network.theta_dot_gradient() - direct).abs() < 1e-10 * direct.abs().max(1.0));
            // |Phi'^T e|^2 from the layers' outer products (the adaptive step's stiffness test)
            // agrees with the squared norm of the finite-difference gradient.
            let fd_sq = dot(&fd, &fd);
            assert!((network.gradient_norm_sq() - fd_sq).abs() < 1e-6 * fd_sq, "{activation:?} seed {seed}");
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_on_an_odd_shape() {
    let shape = NetworkShape { input: 5, hidden_layers: 3, width: 7, output: 5, activation: Activation::Swish };
    let mut network = Network::new(shape).unwrap();
    let p = network.parameter_count();
    let theta = random_vector(7, p, 0.5);
    let x = random_vector(8, 5, 1.0);
    let mut jacobian = vec![0.0; 5 * p];
    network.jacobian(&x, &theta, &mut jacobian);
    for row in 0..5 {
        let mut unit = vec![0.0; 5];
        unit[row] = 1.0;
        let fd = finite_difference_vjp(&mut network, &x, &theta, &unit);
        let err = relative_error(&jacobian[row * p..(row + 1) * p], &fd);
        assert!(err < 1e-6, "row {row}: relative error {err}");
    }
}

#[test]
fn fused_update_equals_the_update_formula() {
    let mut network = Network::new(NetworkShape::paper(Activation::Swish)).unwrap();
    let theta = random_vector(1, 995, 0.3);
    let w = random_vector(2, 995, 0.01);
    let (x, e) = (random_vector(3, 5, 1.0), random_vector(4, 5, 1.0));
    network.forward(&x, &theta);
    let mut grad = vec![0.0; 995];
    network.vjp(&theta, &e, &mut grad);
    let (alpha, cg, cn) = (0.999, 1e-4, 0.3);
    let mut fused = vec![0.0; 995];
    let sq = network.update_weights(&theta, &mut fused, alpha, cg, Some((&w, cn)));
    for i in 0..995 {
        assert_eq!(fused[i], alpha * theta[i] + cg * grad[i] + cn * w[i], "entry {i}");
    }
    assert_eq!(sq, dot(&fused, &fused));
}
