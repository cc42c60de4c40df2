//! Helpers shared by the integration tests.
#![allow(dead_code, missing_docs)]

use lylatherm_core::{Config, Network};

/// The published initial weights (PyTorch layout) from the `.npy` file the crate ships.
pub fn published_torch_weights() -> Vec<f64> {
    let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/data/published_initial_weights_torch_layout.npy"))
        .expect("the crate ships data/published_initial_weights_torch_layout.npy");
    assert_eq!(&bytes[1..6], b"NUMPY");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f8'") && header.contains("(995,)"), "{header}");
    bytes[10 + header_len..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
}

/// The published initial weights in the canonical layout.
pub fn published_weights() -> Vec<f64> {
    let network = Network::new(Config::published_code().network).unwrap();
    network.from_torch_layout(&published_torch_weights()).unwrap()
}
