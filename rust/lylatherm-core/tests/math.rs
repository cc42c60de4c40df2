//! The configuration field `math_library`: each component that calls an elementary function
//! (the paper plant, both references, the tanh activation) follows it, and so do whole runs.
//! With `"portable"` a run is other numbers than with `"system"` (both libms round some
//! arguments differently), close to them, and restores from a snapshot bit for bit. (That the portable numbers are the same on every platform is checked by
//! `tests/test_math_library.py`, against recorded bits and under glibc's other code paths.)

use lylatherm_core::fields::Value;
use lylatherm_core::math::MathLibrary;
use lylatherm_core::network::{Activation, Network, NetworkShape};
use lylatherm_core::plant::lorenz::LorenzReference;
use lylatherm_core::plant::paper::{PaperPlant, PaperReference};
use lylatherm_core::plant::{Plant, Reference, Vector};
use lylatherm_core::{Case, Config, InitialWeights, PlantKind, Simulation};

/// `f` under each library at 2,000 points of `[-3, 3]^5`: the outputs differ in some bit (the
/// component takes its functions from the field) and everywhere agree to rounding.
fn check_component(name: &str, f: impl Fn(MathLibrary, &[f64; 5]) -> Vec<f64>) {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut coordinate = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        6.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 3.0
    };
    let mut differing = 0;
    for _ in 0..2_000 {
        let x: [f64; 5] = std::array::from_fn(|_| coordinate());
        let (system, portable) = (f(MathLibrary::System, &x), f(MathLibrary::Portable, &x));
        for (a, b) in system.iter().zip(&portable) {
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{name} at {x:?}: {a} against {b}");
            differing += (a.to_bits() != b.to_bits()) as usize;
        }
    }
    assert!(differing > 0, "{name}: math_library changed no output");
}

#[test]
fn each_component_takes_its_functions_from_the_field() {
    let on = |plant: &str, math: MathLibrary| {
        let mut changed = Config::paper();
        changed.set("plant", Value::Name(plant.into())).unwrap();
        changed.numerics.math_library = math;
        changed
    };
    let with = |math: MathLibrary| on("paper", math);
    check_component("paper plant f(x)", |m, x| {
        PaperPlant::from_config(&with(m)).drift(&Vector::<5>::from_row_slice(x)).as_slice().to_vec()
    });
    check_component("paper reference x_d(t), x_d'(t)", |m, x| {
        let r = PaperReference::from_config(&with(m));
        [r.position(10.0 * x[0]), r.velocity(10.0 * x[0])].iter().flat_map(|v| v.as_slice().to_vec()).collect()
    });
    check_component("Lorenz reference x_d(t), x_d'(t)", |m, x| {
        let r = LorenzReference::from_config(&on("lorenz", m));
        [r.position(10.0 * x[0]), r.velocity(10.0 * x[0])].iter().flat_map(|v| v.as_slice().to_vec()).collect()
    });
    let tanh = NetworkShape { input: 5, hidden_layers: 2, width: 7, output: 5, activation: Activation::Tanh };
    let theta: Vec<f64> = (0..tanh.parameter_count()).map(|i| ((i * 37 % 101) as f64 / 101.0 - 0.5) * 1.5).collect();
    check_component("tanh network Phi(x)", |m, x| Network::new(tanh).unwrap().with_math(m).forward(x, &theta).to_vec());
}

fn run(mut config: Config, math: MathLibrary, case: Case, steps: usize) -> Simulation {
    config.numerics.math_library = math;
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
fn whole_runs_follow_the_field() {
    let mut lorenz = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.2;
        changed
    };
    lorenz.set("plant", Value::Name(PlantKind::Lorenz.name().into())).unwrap();
    let configs = [
        ("paper", {
            let mut changed = Config::paper();
            changed.numerics.t_f = 0.2;
            changed
        }),
        ("lorenz", lorenz),
        ("published-code (tanh)", {
            let mut changed = Config::published_code();
            changed.numerics.t_f = 0.2;
            changed.metrics.off_trajectory_after_update = None;
            changed
        }),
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
    assert_eq!(Config::paper().numerics.math_library, MathLibrary::System);
    assert_eq!(Config::published_code().numerics.math_library, MathLibrary::System);
}

#[test]
fn a_portable_snapshot_continues_bit_for_bit() {
    let config = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.2;
        changed
    };
    let mut straight = run(config.clone(), MathLibrary::Portable, Case::S2, 300);
    let mut restored = Simulation::from_snapshot(&straight.to_snapshot()).unwrap();
    assert_eq!(restored.config().numerics.math_library, MathLibrary::Portable);
    for s in [&mut straight, &mut restored] {
        s.advance(300, &Case::S2.action(0.05), None, &mut ()).unwrap();
    }
    assert!(same_bits(&straight, &restored));
}
