//! The adaptive step (`adaptive_substeps > 0`; `docs/model.md`, section 4): the stiffness test
//! that decides whether a step of the closed loop is split, and the split step itself, `2^depth`
//! Euler-Maruyama sub-steps along a Brownian bridge of the step's Wiener increment, with the
//! part of the run's state it needs, [`SplitStep`].

use super::closed_loop::{ClosedLoop, Evaluation, Outcome};
use super::parts::{Noise, Weights};
use crate::law::Action;
use crate::math::MathLibrary;
use crate::plant::{Plant, Reference};
use crate::randomness::{fill_standard_normals, Generator};
use crate::report::{Divergence, Totals};

/// The adaptive step splits a step until `h k <= GAIN_LIMIT` (the loop's gain; Euler's step
/// is stable below 2 and monotone below 1) ...
const GAIN_LIMIT: f64 = 0.5;

/// ... and `gamma r h / k <= COUPLING_LIMIT` (the error-weight coupling; stable below 1). The
/// Rayleigh quotient `r` along `e` underestimates the coupling's largest eigenvalue until `e`
/// turns into its direction, hence the wide margin: measured on the 110-115 of 1,000 Kaiming draws
/// of S1 that split, 0.5 left three draws' weights 27-345% away from a 256 times finer fixed
/// step after 10 ms, 0.2 two draws 15-50%, 0.05 none beyond 8%.
const COUPLING_LIMIT: f64 = 0.05;

impl<const N: usize, P: Plant<N>, R: Reference<N>> ClosedLoop<N, P, R> {
    /// The halving depth the stiffness test asks for at the evaluated state (0: the plain step).
    ///
    /// Linearised, the error and the network's output form the pair `e' = -k e - Phi`,
    /// `Phi' = gamma lambda e` (`k = ke + 1/2 (p+1) gamma kT c` the loop's gain with the Ito
    /// compensation, `lambda` an eigenvalue of `Phi' Phi'^T`), and Euler's step of size `h` is
    /// stable when `h k < 1` (the overdamped mode) and `gamma lambda h < k` (the oscillatory
    /// mode: the step's matrix has determinant `1 - k h + gamma lambda h^2`). `lambda` is
    /// estimated along `e` by the Rayleigh quotient `|Phi'^T e|^2 / |e|^2` of the reverse pass
    /// just made. The step is split until `h k <= GAIN_LIMIT` and `gamma r h / k <= COUPLING_LIMIT`.
    #[inline]
    pub(super) fn split_depth(&self, ev: &Evaluation<N>) -> usize {
        let cfg = self.config();
        let gain = cfg.law.k_e + if cfg.law.ito_compensation { ev.compensation * ev.c } else { 0.0 };
        // Each number over its limit: the factor by which the step is too long.
        let mut excess = cfg.numerics.dt * gain / GAIN_LIMIT;
        if ev.gradient && ev.e_seen_sq > 0.0 {
            let rayleigh = self.network().gradient_norm_sq() / ev.e_seen_sq;
            excess = excess.max(cfg.law.gamma * rayleigh * cfg.numerics.dt / gain / COUPLING_LIMIT);
        }
        if excess.is_nan() || excess <= 1.0 {
            return 0; // NaN: the divergence checks report it
        }
        let depth = cfg.numerics.math_library.log2(excess).ceil() as usize;
        depth.clamp(1, cfg.numerics.adaptive_substeps)
    }

    /// Step `k` as `2^depth` sub-steps of `h = dt / 2^depth` from the evaluated state
    /// `at_start`. The step's Wiener increment `dW` is refined by a Brownian bridge from the
    /// bridge stream ([`SplitStep::bridge_increment`]), so the sub-increments are the Wiener
    /// path's own increments given `dW`. Each sub-step is a full Euler-Maruyama step at its own
    /// state and time. On `Err` the state at `t_k` is restored.
    #[cold]
    pub(super) fn split_step(
        &mut self,
        action: &Action,
        at_start: &Evaluation<N>,
        depth: usize,
        noisy: bool,
        totals: &mut Totals,
    ) -> std::result::Result<Outcome<N>, Divergence> {
        let k = self.step_index();
        let dt = self.config().numerics.dt;
        let t = k as f64 * dt;
        let count = 1usize << depth;
        let h = dt / count as f64;
        let start = self.begin_split(noisy);
        let mut projected = false;
        let mut clamped = false;
        let mut result = Ok(());
        let (mut x_next, mut next_sq) = start;
        for i in 0..count {
            let time = t + i as f64 * h;
            let step = if i == 0 { Ok(*at_start) } else { self.evaluate(action, time, noisy) };
            let outcome = step.and_then(|ev| {
                if noisy {
                    self.bridge_increment(h, dt - i as f64 * h, i + 1 == count);
                }
                self.integrate(&ev, h, noisy)
            });
            match outcome {
                Ok(outcome) => {
                    projected |= outcome.projected;
                    clamped |= outcome.clamped;
                    x_next = outcome.x_next;
                    if i + 1 < count {
                        self.move_within_step(&outcome);
                    } else {
                        next_sq = outcome.next_sq;
                    }
                }
                Err(reason) => {
                    result = Err(Divergence { step: k, time, reason });
                    break;
                }
            }
        }
        // Back to the state at t_k: commit() moves to the end of the step as for a plain step.
        self.end_split(start, noisy);
        result?;
        totals.split_steps += 1;
        totals.substeps += count;
        Ok(Outcome { x_next, next_sq, projected, clamped, augmented_error_next: self.augmented_error() })
    }
}

/// The adaptive step's part of the run's state: the Brownian-bridge stream
/// (`randomness::bridge_stream`), the part of a split step's Wiener increment not yet used, and
/// the weights at the start of a split step (both buffers empty when the step is fixed).
#[derive(Debug, Clone)]
pub(super) struct SplitStep {
    bridge: Generator,
    /// `R`, the part of the step's `dW` not yet used.
    remaining: Vec<f64>,
    /// `theta_k`, saved while the sub-steps move the weights.
    saved_theta: Vec<f64>,
}

impl SplitStep {
    /// The bridge stream and buffers for `p` parameters (0 when the step is fixed).
    pub(super) fn new(bridge: Generator, p: usize) -> Self {
        Self { bridge, remaining: vec![0.0; p], saved_theta: vec![0.0; p] }
    }

    /// Saves `theta_k` and, when `noisy`, parks the step's `dW` as the remainder `R`.
    #[inline]
    pub(super) fn begin(&mut self, weights: &Weights, noise: &mut Noise, noisy: bool) {
        weights.save_into(&mut self.saved_theta);
        if noisy {
            noise.exchange_increment(&mut self.remaining);
        }
    }

    /// The next sub-increment into `dW`: of length `h` with `left` seconds of the step
    /// remaining, `dW_i = (h / L) R + sqrt(h (L - h) / L) z` (`z ~ N(0, I)` from the bridge
    /// stream, `L = left`), and `R -= dW_i`; the last one all of `R`.
    pub(super) fn bridge_increment(&mut self, noise: &mut Noise, h: f64, left: f64, last: bool, math: MathLibrary) {
        let increment = noise.increment_mut();
        if last {
            increment.copy_from_slice(&self.remaining);
            return;
        }
        let mean = h / left;
        let spread = (h * (left - h) / left).sqrt();
        fill_standard_normals(&mut self.bridge, increment, spread, math);
        for (dw, r) in increment.iter_mut().zip(self.remaining.iter_mut()) {
            *dw += mean * *r;
            *r -= *dw;
        }
    }

    /// Puts `theta_k` (of square norm `theta_sq`) back and, when `noisy`, the step's `dW`
    /// buffer; the last sub-step's weights stay in `theta_{k+1}`, and the intermediate
    /// weights' buffer becomes the saved copy's scratch.
    #[inline]
    pub(super) fn end(&mut self, weights: &mut Weights, noise: &mut Noise, theta_sq: f64, noisy: bool) {
        weights.exchange(&mut self.saved_theta, theta_sq);
        if noisy {
            noise.exchange_increment(&mut self.remaining);
        }
    }

    /// The bridge stream (its state is part of a snapshot).
    pub(super) fn bridge(&self) -> &Generator {
        &self.bridge
    }

    /// Replaces the bridge stream by a snapshot's.
    pub(super) fn restore_bridge(&mut self, bridge: Generator) {
        self.bridge = bridge;
    }
}
