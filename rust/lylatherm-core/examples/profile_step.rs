//! A long single run for profilers: `cargo run --release -p lylatherm-core --example profile_step -- S2 [steps]`
//! (default 1,000,000 steps).

use lylatherm_core::{Case, Config, InitialWeights, Simulation};

fn main() {
    let case = match std::env::args().nth(1).as_deref() {
        Some("S1") => Case::S1,
        Some("S3") => Case::S3,
        Some("S4") => Case::S4,
        _ => Case::S2,
    };
    let mut config = Config::paper();
    config.t_f = 1e6 * config.dt;
    let mut simulation = Simulation::new(config, 1, InitialWeights::Kaiming).expect("valid preset");
    let action = case.action(0.03);
    let start = std::time::Instant::now();
    let steps = std::env::args().nth(2).map_or(1_000_000, |s| s.parse().expect("a step count"));
    let interval = simulation.advance(steps, &action, None, &mut ()).expect("runs");
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "{case:?}: {} steps, {:.3} us/step (rms_e {:.6})",
        interval.totals.steps,
        elapsed / interval.totals.steps as f64 * 1e6,
        (interval.totals.sum_e_sq / interval.totals.steps as f64).sqrt()
    );
}
