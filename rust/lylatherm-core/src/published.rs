//! The published initial weights: the authors' PyTorch Kaiming-normal draw (seed 0), which the
//! crate ships as `data/published_initial_weights_torch_layout.npy` (995 float64 values in
//! PyTorch's order; `docs/model.md`, section 2, item 9). This is the one copy of the file; the
//! Python package reads it through the binding.

use crate::config::Config;
use crate::network::Network;

/// The `.npy` file's bytes.
const NPY: &[u8] = include_bytes!("../data/published_initial_weights_torch_layout.npy");

/// The published initial weights in PyTorch's order (per layer the weight matrix `out x in`
/// row-major, then the bias vector).
pub fn initial_weights_torch_layout() -> Vec<f64> {
    assert_eq!(&NPY[..6], b"\x93NUMPY", "a .npy file");
    let header_len = u16::from_le_bytes([NPY[8], NPY[9]]) as usize;
    let header = std::str::from_utf8(&NPY[10..10 + header_len]).expect("an ASCII header");
    assert!(header.contains("'<f8'") && header.contains("(995,)"), "995 little-endian float64 values: {header}");
    NPY[10 + header_len..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect()
}

/// The published initial weights in the canonical layout of the paper's network.
pub fn initial_weights() -> Vec<f64> {
    let network = Network::new(Config::published_code().network_shape()).expect("the paper's network");
    network.from_torch_layout(&initial_weights_torch_layout()).expect("995 values")
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_shipped_weights_have_the_published_norm() {
        let w = super::initial_weights();
        assert_eq!(w.len(), 995);
        let norm = w.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 14.15).abs() < 0.01, "|theta0| = {norm}");
    }
}
