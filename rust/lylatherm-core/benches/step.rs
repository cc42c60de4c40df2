//! Per-step cost of the closed loop at the paper's sizes (p = 995), single thread.
//!
//! `cargo bench -p lylatherm-core --bench step`. Each sample advances a run by 1,000 inner
//! steps, so divide the reported time by 1,000 for the cost of one step.

use divan::{black_box, Bencher};
use lylatherm_core::{run, Case, Config, InitialWeights, Network, RunSpec, Simulation};

const STEPS: usize = 1_000;

fn main() {
    divan::main();
}

fn stepper(case: Case) -> Simulation {
    let mut config = Config::paper();
    config.set_action(&case.action(0.03));
    // A long horizon so that the benchmark never reaches t_f.
    config.numerics.t_f = 1e6 * config.numerics.dt;
    // Seed 1's Kaiming draw survives the initial transient at dt = 1e-4.
    Simulation::new(config, 1, InitialWeights::Kaiming).expect("valid paper preset")
}

/// 1,000 inner steps of each paper case.
#[divan::bench(args = [Case::S1, Case::S2, Case::S3, Case::S4], sample_count = 200, sample_size = 1)]
fn thousand_steps(bencher: Bencher, case: Case) {
    let mut simulation = stepper(case);
    let action = case.action(0.03);
    simulation.advance(20_000, &action, None, &mut ()).unwrap(); // past the transient
    bencher.bench_local(|| {
        let interval = simulation.advance(STEPS, &action, None, &mut ()).unwrap();
        black_box(interval.totals.sum_e_sq)
    });
}

/// One forward pass and one reverse pass of the 995-parameter network.
#[divan::bench(sample_count = 200, sample_size = 1000)]
fn forward_and_vjp(bencher: Bencher) {
    let config = Config::paper();
    let mut network = Network::new(config.network_shape()).unwrap();
    let mut theta = vec![0.0; network.parameter_count()];
    network.kaiming_normal(&mut lylatherm_core::randomness::weight_stream(3), &mut theta);
    let mut grad = vec![0.0; theta.len()];
    let x = [0.1, -0.9, 2.5, -2.0, 1.0];
    let e = [0.01, 0.02, -0.03, 0.04, 0.05];
    bencher.bench_local(|| {
        network.forward(black_box(&x), &theta);
        network.vjp(&theta, &e, &mut grad);
        black_box(grad[0])
    });
}

/// 995 standard normals from the noise stream, as the stepper draws them
/// (`randomness::fill_standard_normals`).
#[divan::bench(sample_count = 200, sample_size = 100)]
fn draw_995_normals(bencher: Bencher) {
    let mut rng = lylatherm_core::randomness::noise_stream(5);
    let mut buf = vec![0.0f64; 995];
    bencher.bench_local(|| {
        lylatherm_core::randomness::fill_standard_normals(
            &mut rng,
            &mut buf,
            1.0,
            lylatherm_core::math::MathLibrary::System,
        );
        black_box(buf[0])
    });
}

/// The same 995 numbers by `rand_distr::StandardNormal::sample` in a loop (for comparison).
#[divan::bench(sample_count = 200, sample_size = 100)]
fn draw_995_normals_rand_distr(bencher: Bencher) {
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = lylatherm_core::randomness::noise_stream(5);
    let mut buf = vec![0.0f64; 995];
    bencher.bench_local(|| {
        for v in buf.iter_mut() {
            *v = StandardNormal.sample(&mut rng);
        }
        black_box(buf[0])
    });
}

/// A whole 30 s paper-preset run (300,000 steps) of S1 and S2.
#[divan::bench(args = [Case::S1, Case::S2], sample_count = 3, sample_size = 1)]
fn whole_paper_run(case: Case) -> f64 {
    let mut config = Config::paper();
    config.set_action(&case.action(0.03));
    run(&RunSpec::new(config, 1)).unwrap().metrics.rms_e
}
