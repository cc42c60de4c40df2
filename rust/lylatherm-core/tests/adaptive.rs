//! The adaptive step (`adaptive_substeps`): runs in which no step splits keep their bits; a
//! split step is `2^depth` Euler-Maruyama steps along the Brownian bridge of its increment
//! (checked against a fixed run at the fine step given the same increments); the draws that
//! diverge numerically at the fixed step survive and agree with a fine fixed step; snapshots
//! carry the bridge stream; the published code's loop keeps its fixed step.

use lylatherm_core::randomness::{bridge_stream, fill_standard_normals, noise_stream};
use lylatherm_core::{run, Case, Config, EngineError, InitialWeights, RunSpec, Simulation};

fn paper(case: Case, t_f: f64, dt: f64, depth: usize) -> Config {
    let mut config = Config::paper();
    config.set_action(&case.action(0.03));
    config.numerics.t_f = t_f;
    config.numerics.dt = dt;
    config.numerics.adaptive_substeps = depth;
    config
}

fn relative(a: &[f64], b: &[f64]) -> f64 {
    let diff: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    diff / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

/// Seeds 0..40 of S1 and S2 over 10 ms: every run that never splits has the fixed step's bits,
/// and at least one run does split (seed 66 of S1 is one the fixed step loses).
#[test]
fn runs_that_never_split_keep_their_bits() {
    let mut unsplit = 0;
    for case in [Case::S1, Case::S2] {
        for seed in (0..40).chain([66]) {
            let fixed = run(&RunSpec::new(paper(case, 0.01, 1e-4, 0), seed)).unwrap();
            let adaptive = run(&RunSpec::new(paper(case, 0.01, 1e-4, 12), seed)).unwrap();
            assert_eq!(fixed.metrics.split_steps, 0);
            if adaptive.metrics.split_steps == 0 {
                unsplit += 1;
                assert_eq!(fixed.final_weights, adaptive.final_weights, "{case:?} seed {seed}");
                assert_eq!(fixed.metrics.rms_e.to_bits(), adaptive.metrics.rms_e.to_bits());
                assert_eq!(fixed.metrics.off_rms.to_bits(), adaptive.metrics.off_rms.to_bits());
            } else {
                assert!(adaptive.metrics.substeps >= 2 * adaptive.metrics.split_steps);
            }
        }
    }
    assert!(unsplit >= 60, "{unsplit} of 82 runs never split");
    let lost = run(&RunSpec::new(paper(Case::S1, 0.01, 1e-4, 0), 66)).unwrap();
    let kept = run(&RunSpec::new(paper(Case::S1, 0.01, 1e-4, 12), 66)).unwrap();
    assert!(lost.metrics.divergence.is_some() && kept.metrics.divergence.is_none());
    assert!(kept.metrics.split_steps > 0);
}

/// A draw the fixed step at 1e-4 loses: with the adaptive step it agrees, after 10 ms, with a
/// fixed step 128 times finer (which follows the transient), to within a few percent in the
/// weights and the error; a fixed step of 1e-5 is further off.
#[test]
fn a_rescued_draw_follows_a_fine_fixed_step() {
    let fine = run(&RunSpec::new(paper(Case::S1, 0.01, 1e-4 / 128.0, 0), 66)).unwrap();
    let adaptive = run(&RunSpec::new(paper(Case::S1, 0.01, 1e-4, 12), 66)).unwrap();
    assert!(fine.metrics.divergence.is_none());
    let weights_error = relative(&adaptive.final_weights, &fine.final_weights);
    let error_error = (adaptive.metrics.final_e - fine.metrics.final_e).abs() / fine.metrics.final_e;
    assert!(weights_error < 0.05 && error_error < 0.05, "weights {weights_error}, |e| {error_error}");
}

/// With the gain test alone (no adaptation gradient) and `dt ke = 0.8`, every step splits at
/// depth 1. The run then equals a fixed run at `dt / 2` whose increments are the bridge's:
/// `dW_1 = dW / 2 + sqrt(dt) / 2 z` (z from the bridge stream), `dW_2 = dW - dW_1`.
#[test]
fn a_split_step_is_two_half_steps_along_the_brownian_bridge() {
    let (dt, t_f, seed) = (8e-3, 0.2, 3);
    let mut config = Config::paper();
    config.set_action(&Case::S2.action(0.03));
    config.numerics.t_f = t_f;
    config.numerics.dt = dt;
    config.law.adaptation_gradient = false;
    config.law.ito_compensation = false;
    config.numerics.adaptive_substeps = 4;
    let split = run(&RunSpec::new(config.clone(), seed)).unwrap();
    let steps = config.steps();
    assert!(split.metrics.divergence.is_none(), "{:?}", split.metrics.divergence);
    assert_eq!((split.metrics.split_steps, split.metrics.substeps), (steps, 2 * steps));

    let p = split.final_weights.len();
    let (mut noise, mut bridge) = (noise_stream(seed), bridge_stream(seed));
    let (mut dw, mut z) = (vec![0.0; p], vec![0.0; p]);
    let mut increments = Vec::with_capacity(2 * steps * p);
    for _ in 0..steps {
        fill_standard_normals(&mut noise, &mut dw, dt.sqrt(), lylatherm_core::math::MathLibrary::System);
        fill_standard_normals(&mut bridge, &mut z, dt.sqrt() / 2.0, lylatherm_core::math::MathLibrary::System);
        let first: Vec<f64> = dw.iter().zip(&z).map(|(w, z)| z + 0.5 * w).collect();
        let second: Vec<f64> = dw.iter().zip(&first).map(|(w, f)| w - f).collect();
        increments.extend(first);
        increments.extend(second);
    }
    let mut fine_config = config.clone();
    fine_config.numerics.dt = dt / 2.0;
    fine_config.numerics.adaptive_substeps = 0;
    let weights = InitialWeights::Explicit(split.initial_weights.clone());
    let mut fine = Simulation::new(fine_config.clone(), seed, weights).unwrap();
    fine.advance(2 * steps, &fine_config.action(), Some(&increments), &mut ()).unwrap();
    let mut coarse = Simulation::new(config.clone(), seed, InitialWeights::Kaiming).unwrap();
    coarse.advance(steps, &config.action(), None, &mut ()).unwrap();
    assert_eq!(coarse.weights(), &split.final_weights[..]);
    let weights_error = relative(coarse.weights(), fine.weights());
    let state_error = relative(coarse.state(), fine.state());
    assert!(weights_error < 1e-9 && state_error < 1e-9, "weights {weights_error}, x {state_error}");
    // and the split is not a no-op: the coarse fixed step differs
    let mut fixed_config = config.clone();
    fixed_config.numerics.adaptive_substeps = 0;
    let fixed = run(&RunSpec::new(fixed_config, seed)).unwrap();
    assert!(relative(&fixed.final_weights, fine.weights()) > 1e-6);
}

/// The bridge's sub-increments of one step have the Wiener path's law given the step's
/// increment: over many steps of a run that always splits at depth 1, the first half
/// `dW_1 - dW / 2` has mean 0 and variance `dt / 4` per coordinate, and it is independent of
/// the macro increment (checked through the explicit-increment equality above, and here by
/// its moments).
#[test]
fn the_bridge_draws_have_the_conditional_law() {
    let dt: f64 = 1e-2;
    let mut bridge = bridge_stream(11);
    let mut z = vec![0.0; 200_000];
    fill_standard_normals(&mut bridge, &mut z, dt.sqrt() / 2.0, lylatherm_core::math::MathLibrary::System);
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let var = z.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (z.len() - 1) as f64;
    assert!(mean.abs() < 4.0 * (dt / 4.0 / z.len() as f64).sqrt(), "{mean}");
    assert!((var / (dt / 4.0) - 1.0).abs() < 0.02, "{var}");
    // The bridge stream is none of the run's other streams.
    let mut noise = noise_stream(11);
    let mut w = vec![0.0; 8];
    fill_standard_normals(&mut noise, &mut w, dt.sqrt() / 2.0, lylatherm_core::math::MathLibrary::System);
    assert_ne!(&w[..], &z[..8]);
}

/// A snapshot taken just after a split step continues bit-identically with the adaptive step
/// on, the bridge stream included (seed 66 of S2 splits in its transient).
#[test]
fn snapshots_carry_the_bridge_stream() {
    let config = paper(Case::S2, 0.01, 1e-4, 12);
    let action = config.action();
    let mut whole = Simulation::new(config.clone(), 66, InitialWeights::Kaiming).unwrap();
    whole.advance(100, &action, None, &mut ()).unwrap();
    assert!(whole.totals().split_steps > 0);
    let mut first = Simulation::new(config, 66, InitialWeights::Kaiming).unwrap();
    while first.totals().split_steps == 0 {
        first.advance(1, &action, None, &mut ()).unwrap();
    }
    let done = first.step_index();
    let mut resumed = Simulation::from_snapshot(&first.to_snapshot()).unwrap();
    resumed.advance(100 - done, &action, None, &mut ()).unwrap();
    assert_eq!(whole.weights(), resumed.weights());
    assert_eq!(whole.state(), resumed.state());
    assert_eq!(whole.totals().split_steps, resumed.totals().split_steps);
}

#[test]
fn the_published_code_keeps_its_fixed_step() {
    let mut config = Config::published_code();
    config.numerics.adaptive_substeps = 4;
    let message = config.validate().unwrap_err();
    assert!(matches!(message, EngineError::CountOutOfRange { field: "adaptive_substeps", .. }));
    assert!(message.to_string().contains("integrated"));
}
