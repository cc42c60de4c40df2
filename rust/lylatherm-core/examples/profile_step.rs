//! A long single run for profilers and instruction counts:
//! `cargo run --release -p lylatherm-core --example profile_step -- S2 [steps] [ingredient]`
//! (default 1,000,000 steps; `ingredient` one of `none`, `sensor`, `saturation`, `disturbance`,
//! `change`, `switching`, `initial`, `all`, with the task family's settings, or `adaptive`: the
//! adaptive step with `adaptive_substeps = 12`, whose stiffness test then runs every step).
//! `NOISE_STREAM=lanes` draws the Wiener increments from the lanes stream;
//! `MATH_LIBRARY=portable` takes the elementary functions from the `libm` crate.
//! `DECLARED=1` runs the paper plant declared as expressions (issue 47) instead of the compiled one.

use lylatherm_core::{Case, Config, InitialWeights, Simulation};

/// The configuration with one scenario ingredient (or all) switched on.
fn with_ingredient(mut config: Config, ingredient: &str) -> Config {
    let all = ingredient == "all";
    if all || ingredient == "sensor" {
        config.scenario.sensor.sensor_noise_std = 0.01;
    }
    if all || ingredient == "saturation" {
        config.scenario.saturation.u_max = 100.0;
    }
    if all || ingredient == "disturbance" {
        (
            config.scenario.disturbance.disturbance_rate,
            config.scenario.disturbance.disturbance_amplitude,
            config.scenario.disturbance.disturbance_duration,
        ) = (0.5, 30.0, 0.3);
        (config.scenario.disturbance.disturbance_noise_std, config.scenario.disturbance.disturbance_noise_bandwidth) =
            (1.0, 1.0);
    }
    if all || ingredient == "change" {
        config.scenario.change.change_field = "paper_a1".into();
        (
            config.scenario.change.change_rate,
            config.scenario.change.change_range,
            config.scenario.change.change_drift,
        ) = (0.3, (0.0, 10.0), 0.1);
    }
    if all || ingredient == "switching" {
        config.scenario.switching.reference_switch_rate = 0.2;
        (config.scenario.switching.reference_amplitude_range, config.scenario.switching.reference_frequency_range) =
            ((0.5, 1.5), (0.5, 2.0));
    }
    if all || ingredient == "initial" {
        (config.scenario.initial.x0_spread, config.scenario.initial.weight_scale_range) = (0.5, (0.5, 1.5));
    }
    if ingredient == "adaptive" {
        config.numerics.adaptive_substeps = 12;
    }
    config
}

fn main() {
    let case = match std::env::args().nth(1).as_deref() {
        Some("S1") => Case::S1,
        Some("S3") => Case::S3,
        Some("S4") => Case::S4,
        _ => Case::S2,
    };
    let steps = std::env::args().nth(2).map_or(1_000_000, |s| s.parse().expect("a step count"));
    let ingredient = std::env::args().nth(3).unwrap_or_else(|| "none".into());
    let mut config = with_ingredient(Config::paper(), &ingredient);
    if let Ok(stream) = std::env::var("NOISE_STREAM") {
        config.numerics.noise_stream =
            lylatherm_core::randomness::NoiseStream::from_name(&stream).expect("a noise stream");
    }
    if let Ok(math) = std::env::var("MATH_LIBRARY") {
        config.numerics.math_library = lylatherm_core::math::MathLibrary::from_name(&math).expect("a math library");
    }
    if std::env::var("DECLARED").is_ok_and(|v| v == "1") {
        let declared =
            lylatherm_core::plant::expression::Declared::compile(lylatherm_core::plant::expression::examples::paper())
                .expect("the declared paper plant compiles");
        config.declare(declared).expect("declared");
    }
    config.numerics.t_f = 1e6 * config.numerics.dt;
    config.validate().expect("a valid configuration");
    let mut simulation = Simulation::new(config, 1, InitialWeights::Kaiming).expect("valid preset");
    let action = case.action(0.03);
    let start = std::time::Instant::now();
    let interval = simulation.advance(steps, &action, None, &mut ()).expect("runs");
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "{case:?} ({ingredient}): {} steps, {:.3} us/step (rms_e {:.6}, {} split)",
        interval.totals.steps,
        elapsed / interval.totals.steps as f64 * 1e6,
        (interval.totals.sum_e_sq / interval.totals.steps as f64).sqrt(),
        interval.totals.split_steps
    );
}
