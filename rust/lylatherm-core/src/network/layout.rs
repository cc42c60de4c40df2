//! Conversion between the canonical weight layout and PyTorch's (per layer the weight matrix
//! `out x in` row-major, then the bias vector), in which the published weights are stored.

use super::Network;
use crate::error::{check_length, Result};

impl Network {
    /// Converts a PyTorch-ordered parameter vector (per layer the weight matrix `out x in`
    /// row-major, then the bias vector) to the canonical layout: column `c` of `V` is
    /// `[W[c, :], b[c]]`.
    pub fn from_torch_layout(&self, torch: &[f64]) -> Result<Vec<f64>> {
        check_length("torch_weights", torch, self.parameter_count)?;
        let mut theta = vec![0.0; self.parameter_count];
        for layer in &self.layers {
            let (i, o) = (layer.inputs, layer.outputs);
            let weights = &torch[layer.weight_offset..layer.weight_offset + i * o];
            let biases = &torch[layer.weight_offset + i * o..layer.weight_offset + (i + 1) * o];
            for c in 0..o {
                let column = &mut theta[layer.weight_offset + c * (i + 1)..layer.weight_offset + (c + 1) * (i + 1)];
                column[..i].copy_from_slice(&weights[c * i..(c + 1) * i]);
                column[i] = biases[c];
            }
        }
        Ok(theta)
    }

    /// The inverse of [`Network::from_torch_layout`].
    pub fn to_torch_layout(&self, theta: &[f64]) -> Result<Vec<f64>> {
        check_length("weights", theta, self.parameter_count)?;
        let mut torch = vec![0.0; self.parameter_count];
        for layer in &self.layers {
            let (i, o) = (layer.inputs, layer.outputs);
            for c in 0..o {
                let column = &theta[layer.weight_offset + c * (i + 1)..layer.weight_offset + (c + 1) * (i + 1)];
                torch[layer.weight_offset + c * i..layer.weight_offset + (c + 1) * i].copy_from_slice(&column[..i]);
                torch[layer.weight_offset + i * o + c] = column[i];
            }
        }
        Ok(torch)
    }
}
