//! Snapshots: a restored run continues bit-identically; damaged bytes are refused, never a panic.

use lylatherm_core::{Case, Config, EngineError};
use lylatherm_core::{InitialWeights, Simulation};

fn run() -> Simulation {
    let mut config = Config::paper();
    config.numerics.t_f = 0.05;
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

/// The layout guard: the CRC-32 of the snapshot of two fixed runs (every scenario ingredient
/// on; the lanes stream with the adaptive step), recorded for each snapshot version. A change to
/// what a snapshot holds (a field added, removed, reordered or retyped, in the run, its
/// configuration or its scenario) moves the checksum, and this test then fails until
/// `SNAPSHOT_VERSION` is bumped and the new version's line added below. So the bump is forced,
/// not remembered. (A change that moves a run's numbers moves them too; the fingerprint tools
/// say whether that was meant.)
#[test]
fn snapshot_layout_is_guarded_by_its_version() {
    use lylatherm_core::simulation::SNAPSHOT_VERSION;
    /// `(version, CRC-32 of the every-ingredient run, CRC-32 of the lanes/adaptive run)`.
    const RECORDED: &[(u32, u32, u32)] = &[
        (8, 0xa845_b3bd, 0x4476_f361),
        (9, 0x5a25_0e72, 0x2d79_2049),
        (10, 0x729c_86b0, 0x81a7_fd04),
        (11, 0x8614_8c4e, 0x2cff_752a),
        (12, 0x30da_1148, 0xc37e_ae58),
        (13, 0x611c_6475, 0x9c91_1626),
        (14, 0x77d0_324f, 0xc6e3_b631),
    ];
    let mut everything = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.2;
        changed
    };
    for (field, value) in [
        ("sensor_noise_std", 0.01),
        ("u_max", 120.0),
        ("disturbance_rate", 20.0),
        ("disturbance_amplitude", 3.0),
        ("disturbance_duration", 0.01),
        ("disturbance_noise_std", 0.5),
        ("change_rate", 30.0),
        ("reference_switch_rate", 20.0),
        ("x0_spread", 0.1),
    ] {
        everything.set(field, lylatherm_core::fields::Value::Real(value)).unwrap();
    }
    everything.scenario.change.change_field = "paper_b5".into();
    everything.scenario.change.change_range = (10.0, 30.0);
    everything.scenario.switching.reference_amplitude_range = (0.8, 1.2);
    everything.scenario.switching.reference_frequency_range = (0.8, 1.5);
    everything.scenario.initial.weight_scale_range = (0.8, 1.2);
    everything.robust.anti_windup = lylatherm_core::robust::AntiWindup::Augmented;
    everything.robust.e_modification = 0.1;
    let mut lanes = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.2;
        changed.numerics.adaptive_substeps = 3;
        changed.metrics.off_trajectory_after_update = Some(50);
        changed
    };
    lanes.set("noise_stream", lylatherm_core::fields::Value::Name("lanes".into())).unwrap();
    let crc = |config: Config| {
        let mut s = Simulation::new(config, 5, InitialWeights::Kaiming).unwrap();
        s.advance(300, &Case::S2.action(0.05), None, &mut ()).unwrap();
        let bytes = s.to_snapshot();
        crc32fast::hash(&bytes[..bytes.len() - 4]) // the payload (the sealed bytes' CRC is a constant)
    };
    let now = (SNAPSHOT_VERSION, crc(everything), crc(lanes));
    assert!(
        RECORDED.contains(&now),
        "snapshot version {SNAPSHOT_VERSION} now gives checksums ({:#010x}, {:#010x}), recorded: {RECORDED:#x?}. \
         If the layout changed, bump SNAPSHOT_VERSION and add ({}, {:#010x}, {:#010x}) to RECORDED.",
        now.1,
        now.2,
        now.0 + 1,
        now.1,
        now.2
    );
}
