//! Helpers shared by the integration tests.
#![allow(dead_code, missing_docs)]

/// The published initial weights in the canonical layout (the crate's shipped copy).
pub fn published_weights() -> Vec<f64> {
    lylatherm_core::published::initial_weights()
}

/// The registered plants written as declarations, by the dimension of a `"declared-<n>"` plant:
/// a scalar plant (1), a damped pendulum (2), the Lorenz system (3), the Van der Pol rings of 2,
/// 3 and 5 oscillators (4, 6, 10), the paper's plant (5).
pub fn declared_example(n: usize) -> lylatherm_core::plant::expression::Declared {
    use lylatherm_core::plant::expression::{examples, Declared};
    let declaration = match n {
        1 => examples::scalar(),
        2 => examples::pendulum(),
        3 => examples::lorenz(),
        5 => examples::paper(),
        4 | 6 | 10 => examples::vdp_ring(n),
        other => panic!("no example declaration of dimension {other}"),
    };
    Declared::compile(declaration).unwrap()
}

/// `config` with its plant set to `kind`: by name for a compiled plant, by declaring the example
/// of its dimension ([`declared_example`]) for a declared one.
pub fn with_plant(mut config: lylatherm_core::Config, kind: lylatherm_core::PlantKind) -> lylatherm_core::Config {
    if kind.is_declared() {
        config.declare(declared_example(kind.dimension())).unwrap();
    } else {
        config.set("plant", lylatherm_core::fields::Value::Name(kind.name().into())).unwrap();
    }
    config.validate().unwrap();
    config
}
