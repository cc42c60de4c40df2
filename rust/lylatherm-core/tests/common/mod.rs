//! Helpers shared by the integration tests.
#![allow(dead_code, missing_docs)]

/// The published initial weights in the canonical layout (the crate's shipped copy).
pub fn published_weights() -> Vec<f64> {
    lylatherm_core::published::initial_weights()
}
