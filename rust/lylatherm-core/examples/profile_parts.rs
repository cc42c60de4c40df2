//! Per-part timing of one inner step at the paper's sizes: forward pass, reverse pass, weight
//! update, normals. `cargo run --release -p lylatherm-core --example profile_parts`.
//!
//! The update's coefficients pass through `black_box`, as the stepper computes them at run
//! time: as literals the compiler folds them into the kernel and the figure comes out low.

use lylatherm_core::{Config, Network};
use std::hint::black_box;
use std::time::Instant;

fn best_of<F: FnMut()>(label: &str, reps: usize, mut f: F) {
    let mut best = f64::MAX;
    for _ in 0..7 {
        let start = Instant::now();
        for _ in 0..reps {
            f();
        }
        best = best.min(start.elapsed().as_secs_f64() / reps as f64);
    }
    println!("{label:<28} {:8.1} ns", best * 1e9);
}

fn main() {
    let config = Config::paper();
    let mut network = Network::new(config.network_shape()).unwrap();
    let p = network.parameter_count();
    let mut theta = vec![0.0; p];
    network.kaiming_normal(&mut lylatherm_core::randomness::weight_stream(3), &mut theta);
    let mut out = vec![0.0; p];
    let w = vec![0.001; p];
    let x = [0.1, -0.9, 2.5, -2.0, 1.0];
    let e = [0.01, 0.02, -0.03, 0.04, 0.05];
    let reps = 200_000;
    best_of("forward", reps, || {
        black_box(network.forward(black_box(&x), &theta));
    });
    best_of("backpropagate", reps, || network.backpropagate(black_box(&theta), black_box(&e)));
    best_of("update (no noise)", reps, || {
        black_box(network.update_weights(&theta, &mut out, black_box(0.999), black_box(1e-4), None));
    });
    best_of("update (noise)", reps, || {
        black_box(network.update_weights(
            &theta,
            &mut out,
            black_box(0.999),
            black_box(1e-4),
            Some((&w, black_box(0.5))),
        ));
    });
    let mut rng = lylatherm_core::randomness::noise_stream(5);
    let mut increments = vec![0.0; p];
    best_of("995 normals (fill)", reps, || {
        lylatherm_core::randomness::fill_standard_normals(
            &mut rng,
            &mut increments,
            0.01,
            lylatherm_core::math::MathLibrary::System,
        );
        black_box(&increments);
    });
    best_of("995 normals (rand_distr)", reps, || {
        use rand_distr::{Distribution, StandardNormal};
        for v in increments.iter_mut() {
            let z: f64 = StandardNormal.sample(&mut rng);
            *v = 0.01 * z;
        }
        black_box(&increments);
    });
    best_of("forward, then 995 normals", reps, || {
        black_box(network.forward(black_box(&x), &theta));
        lylatherm_core::randomness::fill_standard_normals(
            &mut rng,
            &mut increments,
            0.01,
            lylatherm_core::math::MathLibrary::System,
        );
        black_box(&increments);
    });
    let layers = network.layer_count();
    best_of("forward with 995 normals", reps, || {
        let (rng, increments) = (&mut rng, &mut increments);
        black_box(network.forward_with(black_box(&x), &theta, |l| {
            lylatherm_core::randomness::fill_standard_normals(
                rng,
                &mut increments[p * l / layers..p * (l + 1) / layers],
                0.01,
                lylatherm_core::math::MathLibrary::System,
            );
        }));
        black_box(&increments);
    });
    best_of("forward+backprop+update", reps, || {
        network.forward(black_box(&x), &theta);
        network.backpropagate(&theta, &e);
        black_box(network.update_weights(&theta, &mut out, black_box(0.999), black_box(1e-4), None));
    });
}
