//! Plants declared as expressions (issue 47) against the compiled plants they restate: the
//! paper's plant, Lorenz and `vdp-ring-10`, stepped by the same stepper for 2,000 inner steps
//! under S1 and S2 from the same seed, agree within a relative 1e-12 at every step. And a
//! declared plant's parameters are configuration fields, checked against their ranges.
//! (The contract every plant keeps runs over the declared plants too: `tests/plant_contract.rs`.)

mod common;

use lylatherm_core::fields::Value;
use lylatherm_core::plant::expression::{examples, Declared};
use lylatherm_core::plant::{drift_at, PlantKind};
use lylatherm_core::report::StepRecord;
use lylatherm_core::{Case, Config, EngineError, InitialWeights, Simulation};

const STEPS: usize = 2000;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// The states of every step and the final weights of a run of `config` under `case`.
fn trajectory(config: Config, case: Case) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut s = Simulation::new(config, 5, InitialWeights::Kaiming).unwrap();
    let mut states = Vec::with_capacity(STEPS);
    let action = case.action(0.03);
    let interval = s.advance(STEPS, &action, None, &mut |r: &StepRecord<'_>| states.push(r.x.to_vec())).unwrap();
    assert_eq!(interval.totals.steps, STEPS, "the run stopped early: {:?}", s.divergence());
    (states, s.weights().to_vec())
}

#[test]
fn declared_plants_match_the_compiled_ones_over_2000_steps_under_s1_and_s2() {
    for (kind, declaration) in [
        (PlantKind::Paper, examples::paper()),
        (PlantKind::Lorenz, examples::lorenz()),
        (PlantKind::VdpRing10, examples::vdp_ring(10)),
    ] {
        let mut compiled = Config::paper();
        compiled.numerics.t_f = 3.0;
        compiled.set("plant", Value::Name(kind.name().into())).unwrap();
        compiled.validate().unwrap();
        let mut declared = compiled.clone();
        declared.declare(Declared::compile(declaration).unwrap()).unwrap();
        // The same initial state to the bit (the ring's x0 comes from the portable libm).
        assert!(distance(&declared.x0, &compiled.x0) <= 1e-15 * norm(&compiled.x0));
        declared.x0 = compiled.x0.clone();
        declared.validate().unwrap();
        assert_ne!(declared.plant, compiled.plant);
        for case in [Case::S1, Case::S2] {
            let (a, wa) = trajectory(compiled.clone(), case);
            let (b, wb) = trajectory(declared.clone(), case);
            let mut worst: f64 = 0.0;
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                let relative = distance(x, y) / norm(x);
                assert!(relative <= 1e-12, "{kind:?} {case:?} step {k}: relative difference {relative:e}");
                worst = worst.max(relative);
            }
            let relative = distance(&wa, &wb) / norm(&wa);
            assert!(relative <= 1e-12, "{kind:?} {case:?}: the weights differ by {relative:e}");
            eprintln!("{kind:?} {case:?}: largest relative difference of x {worst:e}, of the weights {relative:e}");
        }
    }
}

#[test]
fn the_declared_paper_plant_is_the_compiled_one_to_the_bit() {
    // Same operations in the same order: the same drift, bit for bit, at any state.
    let compiled = Config::paper();
    compiled.validate().unwrap();
    let declared = common::with_plant(Config::paper(), PlantKind::Declared5);
    let mut rng = lylatherm_core::randomness::weight_stream(7);
    for _ in 0..5000 {
        let x: Vec<f64> = (0..5).map(|_| 8.0 * (rand::RngExt::random::<f64>(&mut rng) - 0.5)).collect();
        assert_eq!(drift_at(&declared, &x), drift_at(&compiled, &x), "at {x:?}");
    }
}

#[test]
fn a_declared_plants_parameters_are_configuration_fields() {
    let mut config = common::with_plant(Config::paper(), PlantKind::Declared5);
    assert_eq!(config.get("a1"), Some(Value::Real(5.0)));
    assert_eq!(config.get("b3"), Some(Value::Real(25.0)));
    // Setting one changes the drift: f4 = a4 sin(b4 (x1 x5 - x2 x3)).
    let x = [0.1, 0.2, 0.3, 0.4, 0.5];
    config.set("a4", Value::Real(4.0)).unwrap();
    config.validate().unwrap();
    let f = drift_at(&config, &x);
    assert_eq!(f[3], 4.0 * (15.0 * (0.1 * 0.5 - 0.2 * 0.3f64)).sin());
    // Outside its declared range: refused, naming it and the range.
    config.set("b3", Value::Real(-1.0)).unwrap();
    assert_eq!(
        config.validate().unwrap_err(),
        EngineError::ParameterOutOfRange { parameter: "b3".into(), value: -1.0, allowed: "[0, 1e6]".into() }
    );
    // A name that is no field of this plant is still unknown.
    assert!(matches!(config.set("b9", Value::Real(1.0)), Err(EngineError::UnknownName { .. })));
    // A compiled plant's fields do not reach a declared plant (nor the other way round).
    assert!(config.set("paper_a1", Value::Real(1.0)).is_err());
}

#[test]
fn a_declared_configuration_round_trips_through_bytes_and_is_refused_without_its_declaration() {
    let config = common::with_plant(Config::paper(), PlantKind::Declared3);
    let restored = Config::from_bytes(&config.to_bytes()).unwrap();
    assert_eq!(restored, config);
    // Set by name, a declared plant has no declaration: refused at validation.
    let mut by_name = Config::paper();
    by_name.set("plant", Value::Name("declared-5".into())).unwrap();
    assert!(matches!(by_name.validate(), Err(EngineError::UnknownName { field: "plant", .. })));
    // A dimension without a registered size.
    let mut config = Config::paper();
    let mut declaration = examples::lorenz();
    for i in 4..=7 {
        declaration.states.push(format!("x{i}"));
        declaration.drift.push(format!("-x{i}"));
        declaration.reference.push("0".into());
        declaration.x0.push(0.0);
    }
    match config.declare(Declared::compile(declaration).unwrap()).unwrap_err() {
        EngineError::CountOutOfRange { field: "states", value: 7, allowed } => {
            assert!(allowed.contains("1, 2, 3, 4, 5, 6, 10"), "{allowed}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_declared_x0_where_the_drift_is_not_finite_is_refused_at_validation() {
    let mut declaration = examples::lorenz();
    declaration.drift[0] = "prandtl * (x2 - x1) + log(x1)".into();
    let declared = Declared::compile(declaration).unwrap();
    let mut config = Config::paper();
    config.declare(declared).unwrap();
    config.validate().unwrap();
    config.x0 = vec![0.0, 5.5, 25.5];
    match config.validate().unwrap_err() {
        EngineError::BadExpression { expression, position, .. } => {
            assert_eq!(expression, "drift of x1");
            assert_eq!(position, Some(22)); // "log(x1)" in "prandtl * (x2 - x1) + log(x1)"
        }
        other => panic!("{other:?}"),
    }
}
