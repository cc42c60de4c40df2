//! The configuration field `math_library`: every use of an elementary function follows it.
//! With `"portable"` a run is other numbers than with `"system"` (both libms round some
//! arguments differently), close to them where the loop is not chaotic, and restores from a
//! snapshot bit for bit. (That the portable numbers are the same on every platform is checked by
//! `tests/test_math_library.py`, against recorded bits and under glibc's other code paths.)

use lylatherm_core::fields::Value;
use lylatherm_core::math::MathLibrary;
use lylatherm_core::{Case, Config, InitialWeights, PlantKind, Simulation};

fn run(mut config: Config, math: MathLibrary, case: Case, steps: usize) -> Simulation {
    config.math_library = math;
    config.validate().unwrap();
    let mut s = Simulation::new(config, 11, InitialWeights::Kaiming).unwrap();
    s.advance(steps, &case.action(0.05), None, &mut ()).unwrap();
    s
}

/// The largest relative difference of the weights and the state.
fn relative_difference(a: &Simulation, b: &Simulation) -> f64 {
    let values = |s: &Simulation| s.weights().iter().chain(s.state()).copied().collect::<Vec<f64>>();
    let (a, b) = (values(a), values(b));
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

fn same_bits(a: &Simulation, b: &Simulation) -> bool {
    let bits = |s: &Simulation| s.weights().iter().chain(s.state()).map(|v| v.to_bits()).collect::<Vec<_>>();
    bits(a) == bits(b)
}

#[test]
fn each_plant_and_activation_follows_the_field() {
    let mut lorenz = Config { t_f: 0.2, ..Config::paper() };
    lorenz.set("plant", Value::Name(PlantKind::Lorenz.name().into())).unwrap();
    let configs = [
        ("paper", Config { t_f: 0.2, ..Config::paper() }),
        ("lorenz", lorenz),
        ("published-code (tanh)", Config { t_f: 0.2, off_trajectory_after_update: None, ..Config::published_code() }),
    ];
    for (name, config) in configs {
        // Deterministic (S1) and short: the two libraries' runs part by rounding only.
        let system = run(config.clone(), MathLibrary::System, Case::S1, 1_000);
        let portable = run(config, MathLibrary::Portable, Case::S1, 1_000);
        assert!(!same_bits(&system, &portable), "{name}: math_library changed nothing");
        let difference = relative_difference(&system, &portable);
        assert!(difference < 1e-9, "{name}: the libraries' runs differ by {difference:e}");
    }
}

#[test]
fn the_default_is_the_system_library() {
    assert_eq!(Config::paper().math_library, MathLibrary::System);
    assert_eq!(Config::published_code().math_library, MathLibrary::System);
}

#[test]
fn a_portable_snapshot_continues_bit_for_bit() {
    let config = Config { t_f: 0.2, ..Config::paper() };
    let mut straight = run(config.clone(), MathLibrary::Portable, Case::S2, 300);
    let mut restored = Simulation::from_snapshot(&straight.to_snapshot()).unwrap();
    assert_eq!(restored.config().math_library, MathLibrary::Portable);
    for s in [&mut straight, &mut restored] {
        s.advance(300, &Case::S2.action(0.05), None, &mut ()).unwrap();
    }
    assert!(same_bits(&straight, &restored));
}
