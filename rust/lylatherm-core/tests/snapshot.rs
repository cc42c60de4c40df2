//! Snapshots: a restored run continues bit-identically; damaged bytes are refused, never a panic.

use lylatherm_core::{Case, Config, EngineError};
use lylatherm_core::{InitialWeights, Simulation};

fn run() -> Simulation {
    let mut config = Config::paper();
    config.t_f = 0.05;
    let mut s = Simulation::new(config, 9, InitialWeights::Kaiming).unwrap();
    s.advance(120, &Case::S4.action(0.03), None, &mut ()).unwrap();
    s
}

fn bits(s: &Simulation) -> Vec<u64> {
    s.weights().iter().chain(s.state().iter()).map(|v| v.to_bits()).collect()
}

#[test]
fn restored_run_continues_bit_identically() {
    let mut original = run();
    let mut restored = Simulation::from_snapshot(&original.to_snapshot()).unwrap();
    assert_eq!(bits(&original), bits(&restored));
    for s in [&mut original, &mut restored] {
        s.advance(200, &Case::S2.action(0.05), None, &mut ()).unwrap();
    }
    assert_eq!(bits(&original), bits(&restored));
    assert_eq!(original.totals(), restored.totals());
    assert_eq!(original.step_index(), restored.step_index());
}

#[test]
fn damaged_snapshots_are_refused_without_panicking() {
    let bytes = run().to_snapshot();
    assert!(matches!(Simulation::from_snapshot(&[]), Err(EngineError::BadSnapshot { .. })));
    assert!(matches!(Simulation::from_snapshot(&bytes[..bytes.len() / 2]), Err(EngineError::BadSnapshot { .. })));
    // Every single-byte flip is caught by the checksum.
    for i in 0..bytes.len() {
        for flip in [0x01u8, 0xA5, 0x80] {
            let mut damaged = bytes.clone();
            damaged[i] ^= flip;
            let err = Simulation::from_snapshot(&damaged).unwrap_err();
            assert!(matches!(err, EngineError::BadSnapshot { .. }), "byte {i}: {err}");
        }
    }
}
