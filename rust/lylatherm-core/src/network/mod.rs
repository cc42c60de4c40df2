//! The Lb-DNN `Phi(x, theta)` of eq. (DNN), its vector-Jacobian product `Phi'^T e` and its
//! Jacobian `Phi'` (eq. DNN Gradient).
//!
//! Canonical weight layout (`docs/model.md`, section 1.2): `theta = [vec(V1); ...; vec(V(k+1))]`
//! with `vec` stacking columns. `V(j+1)` is `(Lj + 1) x L(j+1)`, so column `c` of layer `j` is
//! the contiguous slice `[w_c0, ..., w_c(Lj-1), b_c]`: the incoming weights of neuron `c`
//! followed by its bias. Every weight vector the engine reads or writes uses this layout;
//! [`layout`] converts from and to PyTorch's order.

use crate::error::{EngineError, Result};
use crate::math::MathLibrary;
use crate::randomness::{fill_standard_normals, Generator};

pub mod layout;
pub mod plain;

use crate::fields::define_blocks;

/// The network's rows of the configuration table, the `network` block (see [`crate::run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! network_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- the network (eq. DNN); its input and output sizes are the plant's dimension
            @block network: NetworkConfig {
                activation: $crate::network::Activation = $crate::network::Activation::Swish, $crate::fields::Check::Any,
                    "Hidden-layer activation of eq. (DNN): \"swish\" (the paper) or \"tanh\" (the published code).";
                hidden_layers: usize = 9, $crate::fields::Check::Count(0, 64), "Number of hidden layers k of eq. (DNN).";
                width: usize = 10, $crate::fields::Check::Count(1, 4096), "Neurons per hidden layer L1 = ... = Lk.";
            }
        } $($rest)* }
    };
}

crate::network_fields! { define_blocks {} }

/// Hidden-layer activation `act` of eq. (DNN).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Activation {
    /// `y * sigmoid(y)` (the paper).
    Swish,
    /// `tanh(y)` (the published code).
    Tanh,
}

crate::fields::named_enum!(Activation, "activation", {
    Activation::Swish => "swish",
    Activation::Tanh => "tanh",
});

impl Activation {
    /// Value and derivative at `y`. Swish evaluates `e^-y` by [`crate::kernels`]' own `exp`
    /// (within 2 ulp of `f64::exp`), the same arithmetic the vectorised forward pass uses; tanh
    /// comes from `math`.
    #[inline(always)]
    pub fn eval(self, y: f64, math: MathLibrary) -> (f64, f64) {
        match self {
            Self::Swish => crate::kernels::swish(y),
            Self::Tanh => {
                let a = math.tanh(y);
                (a, 1.0 - a * a)
            }
        }
    }
}

impl Activation {
    /// An upper bound of `|act'(y)|` over all `y`: 1.1 for swish (its largest slope,
    /// `sigmoid(y) (1 + y (1 - sigmoid(y)))` at `y = 2.40`, is 1.0998), 1 for tanh. Both also
    /// satisfy `|act(y)| <= |y|`, which [`NetworkShape::weight_jacobian_bound`] uses.
    pub fn slope_bound(self) -> f64 {
        match self {
            Self::Swish => 1.1,
            Self::Tanh => 1.0,
        }
    }

    /// An upper bound of `|act''(y)|` over all `y`: 0.5 for swish (`act'' = s (1 - s) (2 + y (1 -
    /// 2 s))` with `s = sigmoid(y)`, largest at `y = 0`), `4 / (3 sqrt 3) = 0.7698` for tanh
    /// (`act'' = -2 tanh (1 - tanh^2)`), rounded up (`docs/model.md`, section 3.1).
    pub fn curvature_bound(self) -> f64 {
        match self {
            Self::Swish => 0.5,
            Self::Tanh => 0.77,
        }
    }

    /// An upper bound of `|act(y)|` over all `y`, if the activation is bounded: 1 for tanh, none
    /// for swish.
    pub fn value_bound(self) -> Option<f64> {
        match self {
            Self::Swish => None,
            Self::Tanh => Some(1.0),
        }
    }
}

/// A polynomial `c0 + c1 X + c2 X^2` with nonnegative coefficients, as `[c0, c1, c2]`.
type Polynomial = [f64; 3];

fn poly_add(a: Polynomial, b: Polynomial) -> Polynomial {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn poly_scale(a: Polynomial, s: f64) -> Polynomial {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The product of two polynomials of degree at most one (the result has degree at most two).
fn poly_product(a: Polynomial, b: Polynomial) -> Polynomial {
    debug_assert!(a[2] == 0.0 && b[2] == 0.0);
    [a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[1] * b[1]]
}

/// An upper bound of the largest eigenvalue of a symmetric matrix with nonnegative entries
/// (`m x m`, row-major): `max_i (M v)_i / v_i` for a positive `v` (Collatz-Wielandt), which holds
/// for every positive `v`; `v` comes from a power iteration, so the bound is close to the
/// eigenvalue. Rounded up by a relative `1e-12`. `inf` when an entry is infinite or NaN.
fn perron_bound(matrix: &[f64], m: usize) -> f64 {
    if matrix.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    let largest = matrix.iter().fold(0.0f64, |a, &b| a.max(b));
    if largest == 0.0 {
        return 0.0;
    }
    let product = |v: &[f64]| -> Vec<f64> {
        (0..m).map(|i| (0..m).map(|j| matrix[i * m + j] / largest * v[j]).sum::<f64>()).collect()
    };
    let mut v = vec![1.0; m];
    for _ in 0..500 {
        let w = product(&v);
        let top = w.iter().fold(0.0f64, |a, &b| a.max(b));
        // Keep every entry positive: the bound needs v > 0.
        v = w.iter().map(|x| x / top + 1e-9).collect();
    }
    let w = product(&v);
    let ratio = (0..m).map(|i| w[i] / v[i]).fold(0.0f64, f64::max);
    ratio * largest * (1.0 + 1e-12)
}

/// Layer sizes and activation of an Lb-DNN: `L0 = input`, `L1..Lk = width`, `L(k+1) = output`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NetworkShape {
    /// Input size `L0` (the plant's `n` for the controller).
    pub input: usize,
    /// Number of hidden layers `k`.
    pub hidden_layers: usize,
    /// Neurons per hidden layer `L1 = ... = Lk`.
    pub width: usize,
    /// Output size `L(k+1)` (the plant's `n` for the controller).
    pub output: usize,
    /// Hidden-layer activation.
    pub activation: Activation,
}

impl NetworkShape {
    /// The paper's network: 5 inputs, `k = 9` hidden layers of 10, 5 outputs, the given activation.
    pub fn paper(activation: Activation) -> Self {
        Self { input: 5, hidden_layers: 9, width: 10, output: 5, activation }
    }

    /// Layer sizes `[L0, L1, ..., L(k+1)]`.
    pub fn layer_sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.input];
        sizes.extend(std::iter::repeat_n(self.width, self.hidden_layers));
        sizes.push(self.output);
        sizes
    }

    /// Number of parameters `p = sum (Lj + 1) L(j+1)`.
    pub fn parameter_count(&self) -> usize {
        self.layer_sizes().windows(2).map(|w| (w[0] + 1) * w[1]).sum()
    }

    /// An a-priori bound of the operator norm of `Phi'(x, theta) = dPhi/dtheta` (eq. DNN
    /// Gradient) over `|x| <= input_bound` and `|theta| <= weight_radius` (`docs/model.md`,
    /// section 8.1: the cross term a frozen gradient leaves standing).
    ///
    /// Layer `j` maps `u_j = [h_j; 1]` (`h_0 = x`, `h_j = act(phi_(j-1))`) to
    /// `phi_j = V(j+1)^T u_j`. A change `dV` of its weights moves `phi_j` by at most
    /// `|dV| |u_j|`, and each later layer multiplies a change by at most `s |V| <= s r`
    /// (`s` = [`Activation::slope_bound`], `|V| <= |theta| <= r`); with `|act(y)| <= |y|`,
    /// `|u_0| <= sqrt(X^2 + 1)` and `|u_j| <= sqrt(r^2 |u_(j-1)|^2 + 1)`. By Cauchy-Schwarz over
    /// the layers, `|Phi' dtheta| <= sqrt(sum_j ((s r)^(k-j) |u_j|)^2) |dtheta|`. Honest and very
    /// loose (each layer is allowed the whole ball); `inf` when it overflows.
    pub fn weight_jacobian_bound(&self, weight_radius: f64, input_bound: f64) -> f64 {
        let (k, r, s) = (self.hidden_layers, weight_radius, self.activation.slope_bound());
        let mut input = (input_bound * input_bound + 1.0).sqrt();
        let mut sum = 0.0;
        for j in 0..=k {
            let later = (s * r).powi((k - j) as i32);
            sum += (later * input) * (later * input);
            input = ((r * input) * (r * input) + 1.0).sqrt();
        }
        sum.sqrt()
    }

    /// The coefficients `[a0, a1, a2]` of a bound `rho0(|x|) = a2 |x|^2 + a1 |x| + a0` of the
    /// Lagrange remainder of the network's Taylor expansion in the weights (the paper's lemma on
    /// the remainder): for every `x`, every `theta_hat` and `theta*` with `|theta_hat|,
    /// |theta*| <= weight_radius`, and `theta~ = theta* - theta_hat`,
    ///
    /// `|Phi(x, theta*) - Phi(x, theta_hat) - Phi'(x, theta_hat) theta~| <= rho0(|x|) |theta~|^2`.
    ///
    /// The derivation is `docs/model.md`, section 3.1: along a unit direction `d` the second
    /// derivative of `phi_j` is bounded by a quadratic form `e^T beta_j e` in the layers' shares
    /// `e_j = |dV(j+1)|` of `d`, with coefficients polynomial in `|x|`; the remainder is at most
    /// half its largest eigenvalue. Every layer is allowed the whole ball (`|V| <= r`). All three
    /// are 0 without hidden layers (the network is linear in its weights); `inf` when they
    /// overflow.
    pub fn remainder_bound(&self, weight_radius: f64) -> [f64; 3] {
        let (r, s1, s2) = (weight_radius, self.activation.slope_bound(), self.activation.curvature_bound());
        let sizes = self.layer_sizes();
        let m = self.hidden_layers + 1;
        // |u_j| <= U_j(|x|): |u_0| = sqrt(|x|^2 + 1) <= |x| + 1, |u_(j+1)| <= r |u_j| + 1 (|act(y)| <= |y|),
        // or sqrt(L_j + 1) for a bounded activation when that is smaller at |x| = 0 (so everywhere).
        let mut inputs: Vec<Polynomial> = vec![[1.0, 1.0, 0.0]];
        for j in 1..m {
            let grown = poly_add(poly_scale(inputs[j - 1], r), [1.0, 0.0, 0.0]);
            let bounded = self.activation.value_bound().map(|b| b * ((sizes[j] as f64) + 1.0).sqrt());
            inputs.push(match bounded {
                Some(c) if c <= grown[0] => [c, 0.0, 0.0],
                _ => grown,
            });
        }
        // alpha: |phi_j'| <= sum_i alpha_j[i] e_i; beta: |phi_j''| <= e^T beta_j e (m x m, row-major).
        let zero: Polynomial = [0.0; 3];
        let mut alpha: Vec<Polynomial> = vec![zero; m];
        let mut beta: Vec<Polynomial> = vec![zero; m * m];
        for j in 0..m {
            let previous = alpha.clone();
            let mut next_beta = vec![zero; m * m];
            if j > 0 {
                for a in 0..m {
                    // 2 e_j s1 (alpha_(j-1) . e) = e^T s1 (E_j alpha^T + alpha E_j^T) e
                    next_beta[j * m + a] = poly_add(next_beta[j * m + a], poly_scale(previous[a], s1));
                    next_beta[a * m + j] = poly_add(next_beta[a * m + j], poly_scale(previous[a], s1));
                    for b in 0..m {
                        // r s2 (alpha_(j-1) . e)^2 + r s1 beta_(j-1)
                        let curvature = poly_scale(poly_product(previous[a], previous[b]), r * s2);
                        let carried = poly_scale(beta[a * m + b], r * s1);
                        next_beta[a * m + b] = poly_add(next_beta[a * m + b], poly_add(curvature, carried));
                    }
                }
            }
            // alpha_j = e_j U_j + r s1 alpha_(j-1)
            for (i, entry) in alpha.iter_mut().enumerate() {
                *entry = if j > 0 { poly_scale(previous[i], r * s1) } else { zero };
                if i == j {
                    *entry = poly_add(*entry, inputs[j]);
                }
            }
            beta = next_beta;
        }
        let mut coefficients = [0.0; 3];
        for (degree, c) in coefficients.iter_mut().enumerate() {
            let matrix: Vec<f64> = beta.iter().map(|p| p[degree]).collect();
            *c = 0.5 * perron_bound(&matrix, m);
        }
        coefficients
    }

    /// Checks the sizes: at least one input and output, `0 <= k <= 64`, `1 <= width <= 4096`,
    /// and at most [`MAX_PARAMETERS`] parameters in all.
    pub fn validate(&self) -> Result<()> {
        let check = |field: &'static str, value: usize, lo: usize, hi: usize| {
            if (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(EngineError::CountOutOfRange { field, value, allowed: format!("[{lo}, {hi}]") })
            }
        };
        check("network_input", self.input, 1, 4096)?;
        check("hidden_layers", self.hidden_layers, 0, 64)?;
        check("width", self.width, 1, 4096)?;
        check("network_output", self.output, 1, 4096)?;
        let sizes = self.layer_sizes();
        let parameters: usize = sizes.windows(2).map(|w| (w[0] + 1) * w[1]).sum();
        check("parameter_count", parameters, 1, MAX_PARAMETERS)
    }
}

/// The largest network the engine builds (its buffers take about 8 bytes x 4 per parameter).
pub const MAX_PARAMETERS: usize = 10_000_000;

/// One affine layer `y = V^T [a; 1]` inside the flat parameter vector.
#[derive(Debug, Clone, Copy)]
struct Layer {
    /// Size of the layer's input `Lj`.
    inputs: usize,
    /// Size of the layer's output `L(j+1)`.
    outputs: usize,
    /// Offset of `vec(V(j+1))` in theta.
    weight_offset: usize,
    /// Offset of this layer's input in the activation buffer.
    input_offset: usize,
    /// Offset of this layer's output in the pre-activation buffer.
    output_offset: usize,
}

/// An Lb-DNN evaluator: the shape plus the scratch buffers of one forward and reverse pass.
///
/// Construction allocates everything; [`Network::forward`], [`Network::vjp`] and
/// [`Network::jacobian`] never allocate. The weights are passed in, not owned, so one evaluator
/// serves any weight vector of the right length.
#[derive(Debug, Clone)]
pub struct Network {
    shape: NetworkShape,
    layers: Vec<Layer>,
    parameter_count: usize,
    /// Layer inputs: `x`, then `act(phi_0)`, ..., `act(phi_(k-1))`, concatenated.
    activations: Vec<f64>,
    /// `act'(phi_j)` for the hidden layers, aligned with `activations` (entries of `x` unused).
    slopes: Vec<f64>,
    /// Pre-activations `phi_j`, concatenated; the last `output` entries are `Phi`.
    pre_activations: Vec<f64>,
    /// Back-propagated `d(e . Phi)/d phi_j`, aligned with `pre_activations`.
    deltas: Vec<f64>,
    /// Where the tanh activation and the initial weights' normals take `tanh`, `exp`, `ln`.
    math: MathLibrary,
}

impl Network {
    /// Builds the evaluator for a validated shape.
    pub fn new(shape: NetworkShape) -> Result<Self> {
        shape.validate()?;
        let sizes = shape.layer_sizes();
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let (mut weight_offset, mut input_offset, mut output_offset) = (0, 0, 0);
        for w in sizes.windows(2) {
            layers.push(Layer { inputs: w[0], outputs: w[1], weight_offset, input_offset, output_offset });
            weight_offset += (w[0] + 1) * w[1];
            input_offset += w[0];
            output_offset += w[1];
        }
        Ok(Self {
            shape,
            layers,
            parameter_count: weight_offset,
            activations: vec![0.0; input_offset],
            slopes: vec![0.0; input_offset],
            pre_activations: vec![0.0; output_offset],
            deltas: vec![0.0; output_offset],
            math: MathLibrary::System,
        })
    }

    /// This evaluator with its elementary functions from `math` (default: the system's).
    pub fn with_math(mut self, math: MathLibrary) -> Self {
        self.math = math;
        self
    }

    /// The shape this evaluator was built for.
    pub fn shape(&self) -> &NetworkShape {
        &self.shape
    }

    /// Number of parameters `p`.
    pub fn parameter_count(&self) -> usize {
        self.parameter_count
    }

    /// Forward pass of eq. (DNN): returns `Phi(x, theta)` (length `output`) and keeps what the
    /// reverse pass needs. `x` and `theta` must have the shape's lengths (checked in debug builds;
    /// the public entry points check them before calling).
    pub fn forward(&mut self, x: &[f64], theta: &[f64]) -> &[f64] {
        self.forward_with(x, theta, |_| {})
    }

    /// Number of affine layers `k + 1`.
    pub fn layer_count(&self) -> usize {
        self.layers.len()
    }

    /// [`Network::forward`], calling `between_layers(l)` after layer `l` (`0..layer_count()`).
    ///
    /// The forward pass is one long dependency chain (each layer waits for the previous
    /// layer's activations). Work that does not depend on the network, placed here, can run
    /// in the processor's idle slots (the stepper evaluates the plant and the desired
    /// trajectory this way). Same results as calling it afterwards.
    #[inline(always)]
    pub fn forward_with(&mut self, x: &[f64], theta: &[f64], mut between_layers: impl FnMut(usize)) -> &[f64] {
        debug_assert_eq!(x.len(), self.shape.input);
        debug_assert_eq!(theta.len(), self.parameter_count);
        // The paper's network passes each layer's values to the next in registers.
        let shape = self.shape;
        if shape.activation == Activation::Swish
            && shape.hidden_layers > 0
            && (shape.input, shape.width, shape.output) == (5, 10, 5)
        {
            return self.forward_in_registers::<5, 10, 5>(x, theta, between_layers);
        }
        let (activation, math) = (self.shape.activation, self.math);
        let last = self.layers.len() - 1;
        self.activations[..x.len()].copy_from_slice(x);
        for (l, layer) in self.layers.iter().enumerate() {
            let input = &self.activations[layer.input_offset..layer.input_offset + layer.inputs];
            let block = &theta[layer.weight_offset..layer.weight_offset + (layer.inputs + 1) * layer.outputs];
            let out = &mut self.pre_activations[layer.output_offset..layer.output_offset + layer.outputs];
            with_input_size!(layer.inputs, affine_kernel[](block, input, out));
            if l < last {
                let next = layer.input_offset + layer.inputs;
                let activations = &mut self.activations[next..next + layer.outputs];
                let slopes = &mut self.slopes[next..next + layer.outputs];
                match activation {
                    Activation::Swish => crate::kernels::swish_layer(out, activations, slopes),
                    Activation::Tanh => {
                        for ((a, slope), &y) in activations.iter_mut().zip(slopes.iter_mut()).zip(out.iter()) {
                            (*a, *slope) = activation.eval(y, math);
                        }
                    }
                }
            }
            between_layers(l);
        }
        let out = &self.layers[last];
        &self.pre_activations[out.output_offset..out.output_offset + out.outputs]
    }

    /// [`Network::forward_with`] for a swish network with `I` inputs, hidden layers of width `W`
    /// and `O` outputs, each layer's values passed to the next in registers
    /// ([`crate::kernels::affine_pairs`]); the buffers the reverse pass reads are written on the
    /// side. The same arithmetic, so the same bits, as the layer-by-layer loop.
    #[inline(always)]
    fn forward_in_registers<const I: usize, const W: usize, const O: usize>(
        &mut self,
        x: &[f64],
        theta: &[f64],
        mut between_layers: impl FnMut(usize),
    ) -> &[f64] {
        use crate::kernels::{affine_pairs, store_pairs, swish_pairs, to_pairs};
        let last = self.layers.len() - 1;
        self.activations[..I].copy_from_slice(&x[..I]);
        let mut a = to_pairs(x, I);
        for (l, layer) in self.layers.iter().enumerate() {
            let block = &theta[layer.weight_offset..layer.weight_offset + (layer.inputs + 1) * layer.outputs];
            let out = &mut self.pre_activations[layer.output_offset..layer.output_offset + layer.outputs];
            let y = if l == 0 {
                affine_pairs::<I, W>(block, &a)
            } else if l < last {
                affine_pairs::<W, W>(block, &a)
            } else {
                affine_pairs::<W, O>(block, &a)
            };
            store_pairs(&y, out, layer.outputs);
            if l < last {
                let (activations, slopes) = swish_pairs(&y, W);
                let next = layer.input_offset + layer.inputs;
                store_pairs(&activations, &mut self.activations[next..next + W], W);
                store_pairs(&slopes, &mut self.slopes[next..next + W], W);
                a = activations;
            }
            between_layers(l);
        }
        let out = &self.layers[last];
        &self.pre_activations[out.output_offset..out.output_offset + out.outputs]
    }

    /// The output of the most recent [`Network::forward`].
    pub fn output(&self) -> &[f64] {
        let out = &self.layers[self.layers.len() - 1];
        &self.pre_activations[out.output_offset..out.output_offset + out.outputs]
    }

    /// The reverse pass of eq. (DNN Gradient) without forming the gradient: back-propagates
    /// `e` through the most recent forward pass, keeping `delta_j = d(e . Phi)/d phi_j` for every
    /// layer. The gradient block of layer `j` is then the outer product `[a_j; 1] delta_j^T`.
    #[inline(always)]
    pub fn backpropagate(&mut self, theta: &[f64], e: &[f64]) {
        debug_assert_eq!(e.len(), self.shape.output);
        let last = self.layers[self.layers.len() - 1];
        self.deltas[last.output_offset..last.output_offset + last.outputs].copy_from_slice(e);
        for l in (1..self.layers.len()).rev() {
            let layer = self.layers[l];
            let block = &theta[layer.weight_offset..layer.weight_offset + (layer.inputs + 1) * layer.outputs];
            // The input of layer l is the output of layer l-1, so its deltas sit just below.
            let (below, here) = self.deltas.split_at_mut(layer.output_offset);
            let delta = &here[..layer.outputs];
            let back = &mut below[layer.output_offset - layer.inputs..];
            let slopes = &self.slopes[layer.input_offset..layer.input_offset + layer.inputs];
            with_input_size!(layer.inputs, backprop_kernel[](block, delta, slopes, back));
        }
    }

    /// `theta . (Phi'^T e)` after [`Network::backpropagate`], from the identity
    /// `V[:, c] . [a; 1] = phi_c`: `sum_j delta_j . phi_j`. Costs one pass over the neurons,
    /// not over the weights.
    pub fn theta_dot_gradient(&self) -> f64 {
        dot(&self.deltas, &self.pre_activations)
    }

    /// `|Phi'^T e|^2` after [`Network::backpropagate`], without forming the gradient: layer
    /// `j`'s gradient block is the outer product `[a_j; 1] delta_j^T`, whose squared norm is
    /// `(|a_j|^2 + 1) |delta_j|^2`. One pass over the neurons.
    pub fn gradient_norm_sq(&self) -> f64 {
        self.layers
            .iter()
            .map(|layer| {
                let input = &self.activations[layer.input_offset..layer.input_offset + layer.inputs];
                let delta = &self.deltas[layer.output_offset..layer.output_offset + layer.outputs];
                (dot(input, input) + 1.0) * dot(delta, delta)
            })
            .sum()
    }

    /// `Phi'(x, theta)^T e` by one reverse pass through the most recent forward pass
    /// (eq. DNN Gradient applied to `e`). Writes `p` values into `grad`.
    pub fn vjp(&mut self, theta: &[f64], e: &[f64], grad: &mut [f64]) {
        debug_assert_eq!(grad.len(), self.parameter_count);
        self.backpropagate(theta, e);
        for layer in &self.layers {
            let stride = layer.inputs + 1;
            let input = &self.activations[layer.input_offset..layer.input_offset + layer.inputs];
            let delta = &self.deltas[layer.output_offset..layer.output_offset + layer.outputs];
            let grad_block = &mut grad[layer.weight_offset..layer.weight_offset + stride * layer.outputs];
            for (g, &d) in grad_block.chunks_exact_mut(stride).zip(delta) {
                for (gi, ai) in g[..layer.inputs].iter_mut().zip(input) {
                    *gi = d * ai;
                }
                g[layer.inputs] = d;
            }
        }
    }

    /// The weight update of eq. (Developed Lb-ThNN) in one pass, after
    /// [`Network::backpropagate`]:
    /// `out = alpha theta + cg (Phi'^T e) + cn w` (the gradient formed on the fly, never
    /// stored; `w` skipped when `None`). Returns `|out|^2`, summed while writing.
    #[inline(always)]
    pub fn update_weights(
        &self,
        theta: &[f64],
        out: &mut [f64],
        alpha: f64,
        cg: f64,
        noise: Option<(&[f64], f64)>,
    ) -> f64 {
        debug_assert_eq!(theta.len(), self.parameter_count);
        debug_assert_eq!(out.len(), self.parameter_count);
        let mut squares = 0.0;
        for layer in &self.layers {
            let (i, o) = (layer.inputs, layer.outputs);
            let range = layer.weight_offset..layer.weight_offset + (i + 1) * o;
            let input = &self.activations[layer.input_offset..layer.input_offset + i];
            let delta = &self.deltas[layer.output_offset..layer.output_offset + o];
            let theta_block = &theta[range.clone()];
            let out_block = &mut out[range.clone()];
            squares += match noise {
                None => {
                    with_input_size!(i, update_kernel[false](theta_block, out_block, input, delta, alpha, cg, &[], 0.0))
                }
                Some((w, cn)) => {
                    with_input_size!(
                        i,
                        update_kernel[true](theta_block, out_block, input, delta, alpha, cg, &w[range], cn)
                    )
                }
            };
        }
        squares
    }

    /// The full `output x p` Jacobian `Phi'(x, theta)`, row-major, into `jacobian`
    /// (`output * p` values): one reverse pass per output.
    pub fn jacobian(&mut self, x: &[f64], theta: &[f64], jacobian: &mut [f64]) {
        let (n, p) = (self.shape.output, self.parameter_count);
        debug_assert_eq!(jacobian.len(), n * p);
        self.forward(x, theta);
        let mut unit = vec![0.0; n];
        for (i, row) in jacobian.chunks_exact_mut(p).enumerate() {
            unit.fill(0.0);
            unit[i] = 1.0;
            self.vjp(theta, &unit, row);
        }
    }

    /// Kaiming-normal initial weights into `theta`: each weight entry of `V(j+1)` from
    /// `N(0, 2 / Lj)`, bias rows 0. Draws one standard normal per weight entry in canonical order
    /// (layer by layer, column by column, row by row): `rand_distr::StandardNormal`'s numbers
    /// ([`fill_standard_normals`]).
    pub fn kaiming_normal(&self, rng: &mut Generator, theta: &mut [f64]) {
        debug_assert_eq!(theta.len(), self.parameter_count);
        for layer in &self.layers {
            let scale = (2.0 / layer.inputs as f64).sqrt();
            let stride = layer.inputs + 1;
            let block = &mut theta[layer.weight_offset..layer.weight_offset + stride * layer.outputs];
            for column in block.chunks_exact_mut(stride) {
                fill_standard_normals(rng, &mut column[..layer.inputs], scale, self.math);
                column[layer.inputs] = 0.0;
            }
        }
    }
}

/// Calls a layer kernel with the layer's input size: the SIMD kernel of [`crate::kernels`]
/// for the sizes of the paper's network (5 and 10), the plain loop of this module otherwise.
/// `tests/kernels.rs` checks that both agree.
macro_rules! with_input_size {
    ($i:expr, $kernel:ident [$($flag:tt)?] ($($arg:expr),*)) => {
        match $i {
            5 => simd::$kernel::<5 $(, $flag)?>($($arg),*),
            10 => simd::$kernel::<10 $(, $flag)?>($($arg),*),
            i => plain::$kernel $(::<$flag>)? (i, $($arg),*),
        }
    };
}
use with_input_size;

/// Wraps the SIMD kernels under the names the dispatch macro uses.
mod simd {
    pub use crate::kernels::{affine as affine_kernel, backpropagate as backprop_kernel, update as update_kernel};
}

pub use crate::kernels::dot;

#[cfg(test)]
mod tests {
    use super::*;

    /// The spectral norm of the `output x p` Jacobian of `net` at `(x, theta)`.
    fn jacobian_norm(net: &mut Network, x: &[f64], theta: &[f64]) -> f64 {
        let (n, p) = (net.shape.output, net.parameter_count());
        let mut jacobian = vec![0.0; n * p];
        net.jacobian(x, theta, &mut jacobian);
        let matrix = nalgebra::DMatrix::from_row_slice(n, p, &jacobian);
        matrix.singular_values().max()
    }

    /// `|Phi'(x, theta)| <= weight_jacobian_bound(r, X)` on sampled points of the ball and the
    /// input box, tight for the linear network (`k = 0`: `|Phi'| = |[x; 1]|`), and the two
    /// properties of the activations it rests on, on a grid.
    #[test]
    fn weight_jacobian_bound_holds() {
        for activation in [Activation::Swish, Activation::Tanh] {
            for y in (-4000..=4000).map(|i| i as f64 * 0.005) {
                let (value, slope) = activation.eval(y, MathLibrary::System);
                assert!(value.abs() <= y.abs() + 1e-15 && slope.abs() <= activation.slope_bound(), "{y}");
            }
            for (hidden_layers, width) in [(0, 4), (1, 3), (2, 5), (9, 10)] {
                let shape = NetworkShape { input: 3, hidden_layers, width, output: 2, activation };
                let mut net = Network::new(shape).unwrap();
                let p = net.parameter_count();
                for (radius, input_bound) in [(0.5, 1.0), (3.0, 2.0), (105.0, 10.0)] {
                    let bound = shape.weight_jacobian_bound(radius, input_bound);
                    for sample in 0..20 {
                        let phase = sample as f64 * 1.37;
                        let raw: Vec<f64> = (0..p).map(|i| (i as f64 * 0.77 + phase).sin()).collect();
                        let scale = radius / raw.iter().map(|v| v * v).sum::<f64>().sqrt();
                        let theta: Vec<f64> = raw.iter().map(|v| v * scale).collect();
                        let raw_x: Vec<f64> = (0..3).map(|i| (i as f64 * 2.1 + phase).cos()).collect();
                        let x_scale = input_bound / raw_x.iter().map(|v| v * v).sum::<f64>().sqrt();
                        let x: Vec<f64> = raw_x.iter().map(|v| v * x_scale).collect();
                        let norm = jacobian_norm(&mut net, &x, &theta);
                        assert!(norm <= bound * (1.0 + 1e-12), "{shape:?} r {radius}: |Phi'| {norm} > bound {bound}");
                        if hidden_layers == 0 {
                            assert!((norm - bound).abs() <= 1e-12 * bound, "linear: {norm} against {bound}");
                        }
                    }
                }
            }
        }
    }

    /// `|Phi(x, theta*) - Phi(x, theta) - Phi'(x, theta) (theta* - theta)| <= rho0(|x|) |theta* - theta|^2`
    /// with the engine's own forward pass and Jacobian, on sampled points of the ball (the
    /// independent check against a NumPy network is `tests/test_remainder_bound.py`); the
    /// activations' curvature bounds on a grid; and no remainder without hidden layers.
    #[test]
    fn remainder_bound_holds() {
        for activation in [Activation::Swish, Activation::Tanh] {
            let h = 1e-4;
            for y in (-4000..=4000).map(|i| i as f64 * 0.005) {
                let slope = |y: f64| activation.eval(y, MathLibrary::System).1;
                let curvature = (slope(y + h) - slope(y - h)) / (2.0 * h);
                assert!(curvature.abs() <= activation.curvature_bound() + 1e-6, "{activation:?} at {y}: {curvature}");
            }
            for (hidden_layers, width, radius, input_bound) in
                [(0, 3, 2.0, 3.0), (1, 2, 1.05, 3.0), (2, 3, 2.1, 2.0), (9, 10, 104.9, 1000.0)]
            {
                let shape = NetworkShape { input: 3, hidden_layers, width, output: 2, activation };
                let [a0, a1, a2] = shape.remainder_bound(radius);
                if hidden_layers == 0 {
                    assert_eq!([a0, a1, a2], [0.0; 3]);
                }
                let mut net = Network::new(shape).unwrap();
                let p = net.parameter_count();
                let mut jacobian = vec![0.0; 2 * p];
                let mut worst = 0.0f64;
                for sample in 0..200 {
                    let phase = sample as f64 * 1.37;
                    let point = |seed: f64, length: usize, norm: f64| -> Vec<f64> {
                        let raw: Vec<f64> = (0..length).map(|i| (i as f64 * seed + phase).sin()).collect();
                        let scale = norm / raw.iter().map(|v| v * v).sum::<f64>().sqrt();
                        raw.iter().map(|v| v * scale).collect()
                    };
                    let fraction = (sample % 10) as f64 / 10.0 + 0.05;
                    let theta = point(0.77, p, radius * fraction);
                    let theta_star = point(1.91, p, radius * (1.0 - fraction) / 1.05);
                    let x = point(2.1, 3, input_bound * fraction);
                    let d: Vec<f64> = theta_star.iter().zip(&theta).map(|(a, b)| a - b).collect();
                    let phi_star = net.forward(&x, &theta_star).to_vec();
                    let phi = net.forward(&x, &theta).to_vec();
                    net.jacobian(&x, &theta, &mut jacobian);
                    let mut remainder = 0.0;
                    let mut scale = 0.0;
                    for i in 0..2 {
                        let jd: f64 = jacobian[i * p..(i + 1) * p].iter().zip(&d).map(|(j, v)| j * v).sum();
                        let r = phi_star[i] - phi[i] - jd;
                        remainder += r * r;
                        scale += phi_star[i].abs() + phi[i].abs() + jd.abs();
                    }
                    let remainder = remainder.sqrt();
                    let norm_x = x.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let bound = (a2 * norm_x * norm_x + a1 * norm_x + a0) * d.iter().map(|v| v * v).sum::<f64>();
                    assert!(remainder <= bound + 1e-12 * scale, "{shape:?}: remainder {remainder} > bound {bound}");
                    if bound > 0.0 {
                        worst = worst.max(remainder / bound);
                    }
                }
                // Not vacuous on the small networks.
                if hidden_layers == 1 {
                    assert!(worst > 0.01, "{shape:?}: the worst sample reaches only {worst} of the bound");
                }
            }
        }
    }

    #[test]
    fn paper_network_has_995_parameters() {
        assert_eq!(NetworkShape::paper(Activation::Swish).parameter_count(), 995);
    }

    #[test]
    fn torch_layout_round_trips() {
        let net = Network::new(NetworkShape::paper(Activation::Tanh)).unwrap();
        let torch: Vec<f64> = (0..995).map(|i| i as f64).collect();
        let theta = net.from_torch_layout(&torch).unwrap();
        // First column of V1: W[0, 0..5] = torch[0..5], b[0] = torch[50].
        assert_eq!(&theta[..6], &[0.0, 1.0, 2.0, 3.0, 4.0, 50.0]);
        assert_eq!(net.to_torch_layout(&theta).unwrap(), torch);
    }
}
