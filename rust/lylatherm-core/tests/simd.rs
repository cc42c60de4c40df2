//! Every vector level gives the same bits: whole runs of both Wiener streams, with the paper's
//! plant and the Lorenz system, under the portable build, AVX2 and AVX-512 (where the CPU has
//! them), and a lanes-stream snapshot restores bit for bit.

use lylatherm_core::cpu::{self, Simd};
use lylatherm_core::fields::Value;
use lylatherm_core::randomness::NoiseStream;
use lylatherm_core::{Case, Config, InitialWeights, PlantKind, Simulation};

mod common;

fn config(stream: NoiseStream, plant: PlantKind) -> Config {
    let mut config = Config::paper();
    config.numerics.t_f = 0.2;
    config.numerics.noise_stream = stream;
    common::with_plant(config, plant)
}

fn bits(s: &Simulation) -> Vec<u64> {
    s.weights().iter().chain(s.state().iter()).map(|v| v.to_bits()).collect()
}

fn run(stream: NoiseStream, plant: PlantKind, case: Case) -> (Vec<u64>, String) {
    let mut s = Simulation::new(config(stream, plant), 11, InitialWeights::Kaiming).unwrap();
    s.advance(1_500, &case.action(0.05), None, &mut ()).unwrap();
    (bits(&s), format!("{:?}", s.totals()))
}

#[test]
fn every_vector_level_gives_the_same_bits() {
    let mut levels = 0;
    for stream in [NoiseStream::Sequential, NoiseStream::Lanes] {
        for &plant in PlantKind::ALL {
            for case in [Case::S1, Case::S2, Case::S4] {
                cpu::set_simd(Simd::Baseline);
                let expected = run(stream, plant, case);
                for level in [Simd::Avx2, Simd::Avx512] {
                    if cpu::set_simd(level) == level {
                        assert_eq!(run(stream, plant, case), expected, "{stream:?} {plant:?} {case:?} at {level:?}");
                        levels += 1;
                    }
                }
            }
        }
    }
    cpu::set_simd(Simd::Avx512);
    eprintln!("{levels} runs compared with the portable build");
}

#[test]
fn the_streams_differ_and_a_lanes_snapshot_restores() {
    let sequential = run(NoiseStream::Sequential, PlantKind::Paper, Case::S2);
    let lanes = run(NoiseStream::Lanes, PlantKind::Paper, Case::S2);
    assert_ne!(sequential.0, lanes.0);
    // Without noise (S1 has kT = 0) the stream is never drawn from: the same run.
    assert_eq!(
        run(NoiseStream::Sequential, PlantKind::Paper, Case::S1),
        run(NoiseStream::Lanes, PlantKind::Paper, Case::S1)
    );

    let mut original =
        Simulation::new(config(NoiseStream::Lanes, PlantKind::Paper), 4, InitialWeights::Kaiming).unwrap();
    original.advance(300, &Case::S2.action(0.05), None, &mut ()).unwrap();
    let mut restored = Simulation::from_snapshot(&original.to_snapshot()).unwrap();
    for s in [&mut original, &mut restored] {
        s.advance(300, &Case::S3.action(0.05), None, &mut ()).unwrap();
    }
    assert_eq!(bits(&original), bits(&restored));
}

/// The AVX2 copy of the closed loop's steps (`ClosedLoop::run_steps_avx2`) against the
/// portable one with every scenario ingredient, the robust modifications, the adaptive step and
/// a network the paper's kernels do not cover (tanh, width 7).
#[test]
fn every_vector_level_gives_the_same_bits_with_every_ingredient() {
    let mut config = Config::paper();
    for (field, value) in [
        // A step at which the adaptive step splits (dt k_e = 0.8, see tests/adaptive.rs).
        ("dt", Value::Real(8e-3)),
        ("t_f", Value::Real(12.0)),
        ("activation", Value::Name("tanh".into())),
        ("width", Value::Count(7)),
        ("adaptive_substeps", Value::Count(3)),
        ("sensor_noise_std", Value::Real(0.01)),
        ("u_max", Value::Real(20.0)),
        ("anti_windup", Value::Name("freeze".into())),
        ("e_modification", Value::Real(0.5)),
        ("dead_zone", Value::Real(0.01)),
        ("disturbance_rate", Value::Real(20.0)),
        ("disturbance_amplitude", Value::Real(2.0)),
        ("disturbance_duration", Value::Real(0.02)),
        ("disturbance_noise_std", Value::Real(0.5)),
        ("disturbance_noise_bandwidth", Value::Real(20.0)),
        ("change_field", Value::Name("paper_a1".into())),
        ("change_rate", Value::Real(10.0)),
        ("change_range", Value::Pair(0.0, 10.0)),
        ("reference_switch_rate", Value::Real(10.0)),
    ] {
        config.set(field, value.clone()).unwrap_or_else(|e| panic!("{field} = {value:?}: {e}"));
    }
    config.validate().unwrap();
    let run = |case: Case| {
        let mut s = Simulation::new(config.clone(), 5, InitialWeights::Kaiming).unwrap();
        s.advance(1_500, &case.action(0.05), None, &mut ()).unwrap();
        let totals = s.totals();
        // The ingredients acted: no divergence, the actuator saturated, every step split.
        assert_eq!(totals.steps, 1_500, "{case:?}");
        assert!(totals.saturated_steps > 0 && totals.split_steps == 1_500, "{case:?}: {totals:?}");
        (bits(&s), format!("{totals:?}"))
    };
    for case in [Case::S1, Case::S2] {
        cpu::set_simd(Simd::Baseline);
        let expected = run(case);
        if cpu::set_simd(Simd::Avx2) == Simd::Avx2 {
            assert_eq!(run(case), expected, "{case:?} at AVX2");
        }
    }
    cpu::set_simd(Simd::Avx512);
}
