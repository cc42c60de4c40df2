//! The contract every registered plant keeps, run over `PlantKind::ALL`, so that a plant added
//! to the registry is tested without anyone listing it here:
//! - its reference's derivative against central differences, and the reference's bounds;
//! - its a-priori drift bound on states sampled in the ball;
//! - the stepper integrates its drift: `(x_(k+1) - x_k) / dt - u_k = f(x_k)` step by step;
//! - its default `x0` and parameter fields;
//! - a snapshot continues bit-identically;
//! - a batch equals single runs, on one thread or two.
//!
//! (Every vector level giving the plant's own bits: `tests/simd.rs`, also over `PlantKind::ALL`.)
//!
//! A plant declared as expressions (`"declared-<n>"`) is run with the example declaration of its
//! dimension (`common::declared_example`: Lorenz, the paper's plant, the Van der Pol ring of 10).

mod common;

use lylatherm_core::plant::{drift_at, drift_bound, reference_at, PlantKind};
use lylatherm_core::report::StepRecord;
use lylatherm_core::{run, run_batch, Case, Config, InitialWeights, RunSpec, Simulation};
use rand::RngExt;

fn config_of(kind: PlantKind, t_f: f64) -> Config {
    let mut config = Config::paper();
    config.numerics.t_f = t_f;
    common::with_plant(config, kind)
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

#[test]
fn the_registry_lists_every_plant_once_with_its_own_dimension_and_fields() {
    assert!(PlantKind::ALL.len() >= 2);
    for &kind in PlantKind::ALL {
        assert_eq!(PlantKind::from_name(kind.name()).unwrap(), kind);
        let config = config_of(kind, 0.01);
        if !kind.is_declared() {
            assert_eq!(config.x0, kind.default_x0());
        }
        assert_eq!(config.x0.len(), kind.dimension());
        assert_eq!(config.network_shape().input, kind.dimension());
        for field in kind.parameter_fields() {
            assert!(config.get(field).is_some(), "{kind:?}: {field} is no configuration field");
        }
    }
}

#[test]
fn the_reference_derivative_matches_central_differences_and_the_bounds_hold() {
    for &kind in PlantKind::ALL {
        // A run as long as the times sampled: a declared plant's bounds cover [0, t_f].
        let config = config_of(kind, 35.0);
        let certificate = lylatherm_core::certify(&config, &Case::S2.action(0.0));
        for i in 0..2000 {
            let t = i as f64 * 0.0173;
            let h = 1e-5;
            let (up, _) = reference_at(&config, t + h);
            let (down, _) = reference_at(&config, t - h);
            let (x_d, rate) = reference_at(&config, t);
            let worst =
                up.iter().zip(&down).zip(&rate).map(|((a, b), r)| ((a - b) / (2.0 * h) - r).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-7, "{kind:?} t = {t}: x_d' off by {worst}");
            assert!(norm(&x_d) <= certificate.reference_bound + 1e-12, "{kind:?}: |x_d| above its bound");
        }
    }
}

#[test]
fn the_drift_bound_holds_on_sampled_states() {
    for &kind in PlantKind::ALL {
        let config = config_of(kind, 1.0);
        let n = kind.dimension();
        let mut rng = lylatherm_core::randomness::weight_stream(3);
        for radius in [0.5, 7.0, 60.0] {
            let bound = drift_bound(&config, radius);
            for _ in 0..3000 {
                let z: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
                let scale = radius * rng.random::<f64>() / norm(&z);
                let x: Vec<f64> = z.iter().map(|a| a * scale).collect();
                assert!(norm(&drift_at(&config, &x)) <= bound, "{kind:?}: |f| above its bound at radius {radius}");
            }
        }
    }
}

#[test]
fn the_stepper_integrates_the_plants_drift() {
    for &kind in PlantKind::ALL {
        let config = config_of(kind, 0.01);
        let dt = config.numerics.dt;
        let mut records: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        let mut s = Simulation::new(config.clone(), 4, InitialWeights::Kaiming).unwrap();
        s.advance(50, &Case::S2.action(0.05), None, &mut |r: &StepRecord<'_>| {
            records.push((r.x.to_vec(), r.u.to_vec()))
        })
        .unwrap();
        for k in 0..records.len() - 1 {
            let ((x, u), (x_next, _)) = (&records[k], &records[k + 1]);
            let f = drift_at(&config, x);
            for i in 0..x.len() {
                let implied = (x_next[i] - x[i]) / dt - u[i];
                // Rounding of x + (f + u) dt, divided by dt again.
                let tolerance =
                    8.0 * f64::EPSILON * (x[i].abs() + x_next[i].abs()) / dt + 1e-10 * (1.0 + u[i].abs() + f[i].abs());
                assert!((implied - f[i]).abs() <= tolerance, "{kind:?} step {k}, x{i}: {implied} against f = {}", f[i]);
            }
        }
    }
}

#[test]
fn a_snapshot_continues_bit_identically() {
    for &kind in PlantKind::ALL {
        let mut original = Simulation::new(config_of(kind, 0.05), 9, InitialWeights::Kaiming).unwrap();
        original.advance(120, &Case::S4.action(0.02), None, &mut ()).unwrap();
        let mut restored = Simulation::from_snapshot(&original.to_snapshot()).unwrap();
        for s in [&mut original, &mut restored] {
            s.advance(200, &Case::S2.action(0.05), None, &mut ()).unwrap();
        }
        assert_eq!(original.weights(), restored.weights(), "{kind:?}");
        assert_eq!(original.state(), restored.state(), "{kind:?}");
        assert_eq!(original.totals(), restored.totals(), "{kind:?}");
    }
}

#[test]
fn a_batch_equals_single_runs() {
    for &kind in PlantKind::ALL {
        let specs: Vec<RunSpec> = (0..3)
            .map(|seed| {
                let mut config = config_of(kind, 0.03);
                config.set_action(&Case::S2.action(0.03));
                RunSpec::new(config, seed)
            })
            .collect();
        let single: Vec<_> = specs.iter().map(|s| run(s).unwrap()).collect();
        for threads in [1, 2] {
            for (one, other) in single.iter().zip(run_batch(&specs, threads)) {
                assert_eq!(one, &other.unwrap(), "{kind:?} on {threads} threads");
            }
        }
    }
}
