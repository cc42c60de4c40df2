//! The layer kernels as plain loops, for any input size `i` (and as the reference the SIMD
//! kernels of [`crate::kernels`] are tested against).

use crate::kernels::dot;

/// `out_c = V[:, c] . [a; 1]` for every column `c` of one layer block (`(i + 1) x outputs`).
pub fn affine_kernel(i: usize, block: &[f64], input: &[f64], out: &mut [f64]) {
    let input = &input[..i];
    for (o, column) in out.iter_mut().zip(block.chunks_exact(i + 1)) {
        *o = dot(&column[..i], input) + column[i];
    }
}

/// `back_j = act'(phi_j) sum_c V[j, c] delta_c` for one layer.
pub fn backprop_kernel(i: usize, block: &[f64], delta: &[f64], slopes: &[f64], back: &mut [f64]) {
    let back = &mut back[..i];
    back.fill(0.0);
    for (column, &d) in block.chunks_exact(i + 1).zip(delta) {
        for (bj, wj) in back.iter_mut().zip(&column[..i]) {
            *bj += wj * d;
        }
    }
    for (bj, sj) in back.iter_mut().zip(&slopes[..i]) {
        *bj *= sj;
    }
}

/// `out = alpha theta + cg g (+ cn w when NOISY)` for one layer block, `g[:, c] = delta_c
/// [a; 1]`; returns `|out|^2` over the block.
pub fn update_kernel<const NOISY: bool>(
    i: usize,
    theta: &[f64],
    out: &mut [f64],
    input: &[f64],
    delta: &[f64],
    alpha: f64,
    cg: f64,
    w: &[f64],
    cn: f64,
) -> f64 {
    let input = &input[..i];
    let stride = i + 1;
    let mut squares = 0.0;
    for (c, &d) in delta.iter().enumerate() {
        let range = c * stride..(c + 1) * stride;
        let g = cg * d;
        for j in 0..stride {
            let gradient = if j < i { g * input[j] } else { g };
            let mut v = alpha * theta[range.start + j] + gradient;
            if NOISY {
                v += cn * w[range.start + j];
            }
            out[range.start + j] = v;
            squares += v * v;
        }
    }
    squares
}
