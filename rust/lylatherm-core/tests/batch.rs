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
