//! `SimulationBatch`: slot `i` is bit-identical to a lone `Simulation` driven the same way, on
//! one thread and on two, and a bad action anywhere moves no slot.

use lylatherm_core::{Action, Case, Config, EngineError, SimulationBatch};
use lylatherm_core::{InitialWeights, Simulation};

fn config() -> Config {
    let mut config = Config::paper();
    config.numerics.t_f = 0.05; // 500 steps
    config
}

/// The action of slot `i` at interval `k`: a mix of cases and gains, some slots idle.
fn action(i: usize, k: usize) -> Option<Action> {
    if (i + k) % 4 == 3 {
        return None;
    }
    let case = [Case::S1, Case::S2, Case::S3, Case::S4][(i + k) % 4];
    Some(case.action(0.01 * (1 + i % 3) as f64))
}

fn state_bits(s: &Simulation) -> Vec<u64> {
    s.weights().iter().chain(s.state().iter()).map(|v| v.to_bits()).collect()
}

#[test]
fn slots_equal_lone_simulations_on_one_and_two_threads() {
    let n = 5;
    let lone: Vec<Simulation> = (0..n)
        .map(|i| {
            let mut s = Simulation::new(config(), 100 + i as u64, InitialWeights::Kaiming).unwrap();
            for k in 0..6 {
                if let Some(a) = action(i, k) {
                    s.advance(80, &a, None, &mut ()).unwrap();
                }
            }
            s
        })
        .collect();
    for threads in [1, 2] {
        let mut batch = SimulationBatch::new(n, threads).unwrap();
        for i in 0..n {
            batch.set(i, Simulation::new(config(), 100 + i as u64, InitialWeights::Kaiming).unwrap()).unwrap();
        }
        for k in 0..6 {
            let actions: Vec<_> = (0..n).map(|i| action(i, k)).collect();
            let intervals = batch.advance(80, &actions).unwrap();
            for (interval, a) in intervals.iter().zip(&actions) {
                assert_eq!(interval.is_some(), a.is_some());
            }
        }
        for (i, one) in lone.iter().enumerate() {
            let slot = batch.get(i).unwrap().unwrap();
            assert_eq!(state_bits(one), state_bits(slot), "slot {i}, threads {threads}");
            assert_eq!(one.totals(), slot.totals());
        }
    }
}

#[test]
fn a_bad_action_or_empty_slot_moves_no_slot() {
    let mut batch = SimulationBatch::new(3, 2).unwrap();
    for i in 0..3 {
        batch.set(i, Simulation::new(config(), i as u64, InitialWeights::Kaiming).unwrap()).unwrap();
    }
    let before: Vec<_> = (0..3).map(|i| state_bits(batch.get(i).unwrap().unwrap())).collect();
    let mut bad = Case::S2.action(0.03);
    bad.k_t = f64::NAN;
    let good = Case::S2.action(0.03);
    let err = batch.advance(10, &[Some(good), Some(good), Some(bad)]).unwrap_err();
    assert!(matches!(err, EngineError::OutOfRange { field: "k_t", .. }), "{err}");
    assert!(matches!(batch.advance(10, &[Some(good)]), Err(EngineError::WrongLength { field: "actions", .. })));
    let after: Vec<_> = (0..3).map(|i| state_bits(batch.get(i).unwrap().unwrap())).collect();
    assert_eq!(before, after);

    let mut empty = SimulationBatch::new(2, 1).unwrap();
    empty.set(0, Simulation::new(config(), 0, InitialWeights::Kaiming).unwrap()).unwrap();
    assert!(matches!(empty.advance(10, &[Some(good), Some(good)]), Err(EngineError::RunFinished { .. })));
    assert_eq!(empty.get(0).unwrap().unwrap().step_index(), 0);
    assert!(SimulationBatch::new(0, 1).is_err());
    assert!(empty.get(2).is_err());
}

/// A batch of instances: slot `i` holds configuration `i % 3` (other plant parameters and
/// gains, so another admissible kT) and is shielded by that configuration's certifier.
fn instance(j: usize) -> Config {
    let mut config = config();
    match j {
        0 => {}
        1 => config.set("paper_a1", lylatherm_core::fields::Value::Real(1.5)).unwrap(),
        _ => config.set("gamma", lylatherm_core::fields::Value::Real(0.5)).unwrap(),
    }
    config
}

#[test]
fn slots_of_different_configurations_equal_lone_shielded_runs() {
    use lylatherm_core::certificate::Certifier;
    use lylatherm_core::Shield;
    use std::sync::atomic::AtomicBool;
    let n = 6;
    let certifiers: Vec<Certifier> = (0..3).map(|j| Certifier::of(&instance(j))).collect();
    let limits: Vec<f64> = certifiers.iter().map(|c| c.admissible_k_t(&Case::S2.action(0.0).law)).collect();
    assert!(limits[0] != limits[2], "the instances must differ in their admissible kT: {limits:?}");
    // Each slot asks for ten times the largest limit: every applied kT must be its own slot's.
    let too_much =
        lylatherm_core::Action { k_t: 10.0 * limits.iter().cloned().fold(0.0, f64::max), ..Case::S2.action(0.0) };
    let never = AtomicBool::new(false);
    let lone: Vec<(Simulation, Vec<u64>)> = (0..n)
        .map(|i| {
            let mut s = Simulation::new(instance(i % 3), 7 + i as u64, InitialWeights::Kaiming).unwrap();
            let mut applied = vec![];
            for _ in 0..3 {
                let r = Shield::Clip.advance(&mut s, &certifiers[i % 3], 40, &too_much, None, &never).unwrap();
                applied.push(r.action.k_t.to_bits());
            }
            (s, applied)
        })
        .collect();
    let slot_certifiers: Vec<&Certifier> = (0..n).map(|i| &certifiers[i % 3]).collect();
    for threads in [1, 2] {
        let mut batch = SimulationBatch::new(n, threads).unwrap();
        for i in 0..n {
            batch.set(i, Simulation::new(instance(i % 3), 7 + i as u64, InitialWeights::Kaiming).unwrap()).unwrap();
        }
        let mut applied = vec![vec![]; n];
        for _ in 0..3 {
            let reports = batch
                .advance_shielded_each(40, &vec![Some(too_much); n], Shield::Clip, &slot_certifiers, &never)
                .unwrap();
            for (i, r) in reports.iter().enumerate() {
                let r = r.unwrap();
                assert!(r.shielded && r.action.k_t <= limits[i % 3], "slot {i}: {} > {}", r.action.k_t, limits[i % 3]);
                applied[i].push(r.action.k_t.to_bits());
            }
        }
        for (i, (one, one_applied)) in lone.iter().enumerate() {
            let slot = batch.get(i).unwrap().unwrap();
            assert_eq!(state_bits(one), state_bits(slot), "slot {i}, threads {threads}");
            assert_eq!(one_applied, &applied[i], "slot {i}, threads {threads}");
        }
        // A certifier of another configuration, or too few certifiers, moves no slot.
        let before: Vec<_> = (0..n).map(|i| state_bits(batch.get(i).unwrap().unwrap())).collect();
        let mut wrong = slot_certifiers.clone();
        wrong.swap(0, 1);
        let err = batch.advance_shielded_each(40, &vec![Some(too_much); n], Shield::Clip, &wrong, &never).unwrap_err();
        assert!(err.to_string().contains("slot 0"), "{err}");
        let err = batch.advance_shielded_each(40, &vec![Some(too_much); n], Shield::Clip, &wrong[..2], &never);
        assert!(matches!(err, Err(EngineError::WrongLength { field: "certifiers", .. })));
        let after: Vec<_> = (0..n).map(|i| state_bits(batch.get(i).unwrap().unwrap())).collect();
        assert_eq!(before, after);
    }
}
