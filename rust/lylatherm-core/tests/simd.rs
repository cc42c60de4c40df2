//! Every vector level gives the same bits: whole runs of both Wiener streams, with the paper's
//! plant and the Lorenz system, under the portable build, AVX2 and AVX-512 (where the CPU has
//! them), and a lanes-stream snapshot restores bit for bit.

use lylatherm_core::cpu::{self, Simd};
use lylatherm_core::fields::Value;
use lylatherm_core::randomness::NoiseStream;
use lylatherm_core::{Case, Config, InitialWeights, PlantKind, Simulation};

fn config(stream: NoiseStream, plant: PlantKind) -> Config {
    let mut config = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.2;
        changed.numerics.noise_stream = stream;
        changed
    };
    config.set("plant", Value::Name(plant.name().into())).unwrap();
    config.validate().unwrap();
    config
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
