//! Scenario ingredients in the core: their streams, saturation in the recording, and snapshots
//! that carry every ingredient's state.

use lylatherm_core::fields::Value;
use lylatherm_core::randomness::{bridge_stream, noise_stream, weight_stream};
use lylatherm_core::run::Recording;
use lylatherm_core::scenario::Scenario;
use lylatherm_core::{Case, Config, InitialWeights, Simulation};
use rand::Rng;

#[test]
fn every_stream_of_a_run_is_its_own() {
    for seed in [0u64, 1, 42] {
        let mut firsts =
            vec![weight_stream(seed).next_u64(), noise_stream(seed).next_u64(), bridge_stream(seed).next_u64()];
        firsts
            .extend(Scenario::STREAMS.iter().flat_map(|streams| streams.iter().map(|s| s.generator(seed).next_u64())));
        let mut sorted = firsts.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), firsts.len(), "seed {seed}: {firsts:?}");
    }
}

fn everything_on() -> Config {
    let mut c = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.2;
        changed
    };
    c.scenario.sensor.sensor_noise_std = 0.01;
    c.scenario.saturation.u_max = 120.0;
    c.scenario.disturbance.disturbance_rate = 20.0;
    c.scenario.disturbance.disturbance_amplitude = 3.0;
    c.scenario.disturbance.disturbance_duration = 0.01;
    c.scenario.disturbance.disturbance_noise_std = 0.5;
    c.scenario.change.change_field = "paper_b5".into();
    c.scenario.change.change_rate = 30.0;
    c.scenario.change.change_range = (10.0, 30.0);
    c.scenario.switching.reference_switch_rate = 20.0;
    c.scenario.switching.reference_amplitude_range = (0.8, 1.2);
    c.scenario.switching.reference_frequency_range = (0.8, 1.5);
    c.scenario.initial.x0_spread = 0.1;
    c.scenario.initial.weight_scale_range = (0.8, 1.2);
    c.validate().unwrap();
    c
}

#[test]
fn the_actuator_limit_holds_in_every_recorded_step() {
    let config = everything_on();
    let mut recording = Recording::with_capacity(1, 5, config.steps());
    let mut run = Simulation::new(config.clone(), 4, InitialWeights::Kaiming).unwrap();
    let interval = run.advance(config.steps(), &Case::S2.action(0.5), None, &mut recording).unwrap();
    assert!(recording.u.iter().all(|u| u.abs() <= 120.0));
    assert!(interval.totals.saturated_steps > 0, "{:?}", interval.totals);
    assert!(run.scenario().plant_parameter() >= 10.0 && run.scenario().plant_parameter() <= 30.0);
}

#[test]
fn a_snapshot_carries_every_ingredient_and_continues_bit_identically() {
    let mut original = Simulation::new(everything_on(), 8, InitialWeights::Kaiming).unwrap();
    original.advance(700, &Case::S2.action(0.2), None, &mut ()).unwrap();
    let mut restored = Simulation::from_snapshot(&original.to_snapshot()).unwrap();
    assert_eq!(original.scenario(), restored.scenario());
    for s in [&mut original, &mut restored] {
        s.advance(900, &Case::S4.action(0.1), None, &mut ()).unwrap();
    }
    assert_eq!(original.weights(), restored.weights());
    assert_eq!(original.state(), restored.state());
    assert_eq!(original.totals(), restored.totals());
    assert_eq!(original.scenario(), restored.scenario());
}

#[test]
fn scenario_fields_are_checked() {
    let bad = |name: &str, value: Value| {
        let mut c = Config::paper();
        c.set(name, value).unwrap();
        c.validate().unwrap_err().to_string()
    };
    assert!(bad("u_max", Value::Real(-1.0)).starts_with("u_max"));
    assert!(bad("change_field", Value::Name("lorenz_rho".into())).contains("change_field"));
    assert!(bad("weight_scale_range", Value::Pair(2.0, 1.0)).starts_with("weight_scale_range.high"));
    assert!(bad("x0_spread", Value::Real(1e3)).starts_with("x0_spread"));
    let mut integrated = Config::published_code();
    integrated.scenario.switching.reference_switch_rate = 1.0;
    assert!(integrated.validate().unwrap_err().to_string().starts_with("reference_switch_rate"));
}

/// The scenario's parts and the certificate count the same ingredients as active: each part's
/// `is_active` is the union of its certificate terms' (one definition). A named `change_field`
/// with neither a rate nor a drift moves nothing, and events of amplitude 0 add `d = 0`: neither
/// is active, for the stepper nor for the certificate (`change.rs` had the first active while
/// the certificate did not).
#[test]
fn the_parts_and_the_certificate_agree_on_what_is_active() {
    use lylatherm_core::certificate::Ingredient;
    use lylatherm_core::scenario::Active;
    let mut configs = vec![Config::paper(), everything_on()];
    let mut field_only = Config::paper();
    (field_only.scenario.change.change_field, field_only.scenario.change.change_range) =
        ("paper_a1".into(), (0.0, 10.0));
    configs.push(field_only.clone());
    let mut drift = field_only.clone();
    drift.scenario.change.change_drift = 0.1;
    configs.push(drift);
    let mut silent_events = Config::paper();
    (silent_events.scenario.disturbance.disturbance_rate, silent_events.scenario.disturbance.disturbance_duration) =
        (0.5, 0.3);
    configs.push(silent_events.clone());
    let mut ou = Config::paper();
    ou.scenario.disturbance.disturbance_noise_std = 1.0;
    configs.push(ou);
    for config in &configs {
        config.validate().unwrap();
        let active = Active::of(&config.scenario);
        let on = |i: Ingredient| i.is_active(config);
        let pairs = [
            (active.initial, on(Ingredient::InitialConditions)),
            (active.sensor, on(Ingredient::SensorNoise)),
            (active.saturation, on(Ingredient::Saturation)),
            (active.disturbance, on(Ingredient::DisturbanceEvents) || on(Ingredient::DisturbanceNoise)),
            (active.change, on(Ingredient::PlantJumps) || on(Ingredient::PlantDrift)),
            (active.switching, on(Ingredient::ReferenceSwitches)),
        ];
        for (part, (stepper, certificate)) in Scenario::NAMES.iter().zip(pairs) {
            assert_eq!(stepper, certificate, "{part} in {:?}", config.scenario);
        }
    }
    assert!(!Active::of(&field_only.scenario).any() && !Active::of(&silent_events.scenario).any());
    assert!(Active::of(&configs[3].scenario).change && Active::of(&configs[5].scenario).disturbance);
    assert!(Active::of(&everything_on().scenario).names().len() == Scenario::NAMES.len());
    // Inert, they keep the paper's bits.
    let run = |config: Config| {
        let mut config = config;
        config.numerics.t_f = 0.1;
        let mut s = Simulation::new(config.clone(), 3, InitialWeights::Kaiming).unwrap();
        s.advance(config.steps(), &Case::S2.action(0.2), None, &mut ()).unwrap();
        (s.state().to_vec(), s.weights().to_vec(), *s.totals())
    };
    let paper = run(Config::paper());
    assert!(run(field_only) == paper && run(silent_events) == paper);
}
