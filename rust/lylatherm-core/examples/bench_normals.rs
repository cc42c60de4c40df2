//! The time of one step's Wiener increments (995 normals, the paper's network) under each
//! stream and kernel: `cargo run --release -p lylatherm-core --example bench_normals [fills]`.
//!
//! Interleaved rounds (the sequential stream, then the lanes stream's portable, AVX2 and AVX-512
//! kernels where the CPU has them), the fastest of 10 rounds of `fills` fills each (default
//! 50,000). (The kernels' bits are compared by `cargo test --test normals`.)

use std::hint::black_box;
use std::time::Instant;

use lylatherm_core::cpu::Simd;
use lylatherm_core::randomness::{fill_standard_normals, lanes::LaneGenerator, noise_stream};

/// Microseconds per fill of `f`, over `fills` fills.
fn time(fills: usize, out: &mut [f64], mut f: impl FnMut(&mut [f64])) -> f64 {
    let start = Instant::now();
    for _ in 0..fills {
        f(out);
        black_box(&out);
    }
    start.elapsed().as_secs_f64() / fills as f64 * 1e6
}

fn main() {
    let fills = std::env::args().nth(1).map_or(50_000, |s| s.parse().expect("a number of fills"));
    let mut out = vec![0.0; 995];
    let names = ["sequential", "lanes, portable", "lanes, AVX2", "lanes, AVX-512"];
    let mut best = [f64::MAX; 4];
    let mut sequential = noise_stream(1);
    let mut lanes = LaneGenerator::new(&noise_stream(1));
    let (avx2, avx512) = (std::is_x86_feature_detected!("avx2"), std::is_x86_feature_detected!("avx512f"));
    for _ in 0..10 {
        best[0] = best[0].min(time(fills, &mut out, |o| {
            fill_standard_normals(&mut sequential, o, 0.01, lylatherm_core::math::MathLibrary::System)
        }));
        best[1] = best[1]
            .min(time(fills, &mut out, |o| lanes.fill_portable(o, 0.01, lylatherm_core::math::MathLibrary::System)));
        if avx2 {
            best[2] = best[2].min(time(fills, &mut out, |o| {
                lanes.fill_at(Simd::Avx2, o, 0.01, lylatherm_core::math::MathLibrary::System);
            }));
        }
        if avx512 {
            best[3] = best[3].min(time(fills, &mut out, |o| {
                lanes.fill_at(Simd::Avx512, o, 0.01, lylatherm_core::math::MathLibrary::System);
            }));
        }
    }
    for (name, us) in names.iter().zip(best) {
        if us < f64::MAX {
            println!("{name:<18} {us:.3} µs per 995 normals");
        }
    }
}
