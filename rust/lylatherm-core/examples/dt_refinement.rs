//! Prints the paper-preset metrics of S1..S4 at dt = 5e-3, 1e-3, 1e-4, 5e-5 with the
//! published initial weights and seed 0 for the noise (the table in README.md).
//!
//! `cargo run --release -p lylatherm-core --example dt_refinement`

use lylatherm_core::{run_batch, Case, Config, InitialWeights, RunSpec};

fn main() {
    let weights = lylatherm_core::published::initial_weights();
    let dts = [5e-3, 1e-3, 1e-4, 5e-5];
    let mut specs = Vec::new();
    for case in Case::ALL {
        for dt in dts {
            let mut config = Config::paper();
            config.numerics.dt = dt;
            config.set_action(&case.action(0.03));
            let mut spec = RunSpec::new(config, 0);
            spec.initial_weights = InitialWeights::Explicit(weights.clone());
            specs.push((case, dt, spec));
        }
    }
    let runs: Vec<RunSpec> = specs.iter().map(|(_, _, s)| s.clone()).collect();
    let results = run_batch(&runs, 0);
    println!("| case | dt | rms_e | rms_f | off_rms | final_e | final_f | diverged |");
    println!("|---|---|---|---|---|---|---|---|");
    for ((case, dt, _), result) in specs.iter().zip(results) {
        let m = result.expect("valid configuration").metrics;
        println!(
            "| {case:?} | {dt:e} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {} |",
            m.rms_e,
            m.rms_f,
            m.off_rms,
            m.final_e,
            m.final_f,
            m.divergence.map_or("no".to_string(), |d| format!("step {}", d.step))
        );
    }
}
