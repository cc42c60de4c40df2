//! The adaptive step (`adaptive_substeps > 0`; `docs/model.md`, section 4): the stiffness test
//! that decides whether a step of the closed loop is split, and the split step itself, `2^depth`
//! Euler-Maruyama sub-steps along a Brownian bridge of the step's Wiener increment.

use super::closed_loop::{ClosedLoop, Evaluation, Outcome};
use crate::law::Action;
use crate::plant::{Plant, Reference};
use crate::randomness::fill_standard_normals;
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
        let cfg = &self.config;
        let gain = cfg.law.k_e + if cfg.law.ito_compensation { ev.compensation * ev.c } else { 0.0 };
        // Each number over its limit: the factor by which the step is too long.
        let mut excess = cfg.numerics.dt * gain / GAIN_LIMIT;
        if ev.gradient && ev.e_seen_sq > 0.0 {
            let rayleigh = self.network.gradient_norm_sq() / ev.e_seen_sq;
            excess = excess.max(cfg.law.gamma * rayleigh * cfg.numerics.dt / gain / COUPLING_LIMIT);
        }
        if excess.is_nan() || excess <= 1.0 {
            return 0; // NaN: the divergence checks report it
        }
        let depth = cfg.numerics.math_library.log2(excess).ceil() as usize;
        depth.clamp(1, cfg.numerics.adaptive_substeps)
    }

    /// Step `k` as `2^depth` sub-steps of `h = dt / 2^depth` from the evaluated state
    /// `at_start`. The step's Wiener increment `dW` (in `self.increment`) is refined by a
    /// Brownian bridge from the bridge stream: with `R` the part of `dW` not yet used and `L`
    /// the time left, each sub-step takes `dW_i = (h / L) R + sqrt(h (L - h) / L) z`
    /// (`z ~ N(0, I)`), the last one all of `R`, so the sub-increments are the Wiener path's
    /// own increments given `dW`. Each sub-step is a full Euler-Maruyama step at its own state
    /// and time. On `Err` the state at `t_k` is restored.
    #[cold]
    pub(super) fn split_step(
        &mut self,
        action: &Action,
        at_start: &Evaluation<N>,
        depth: usize,
        noisy: bool,
        totals: &mut Totals,
    ) -> std::result::Result<Outcome<N>, Divergence> {
        let k = self.step;
        let dt = self.config.numerics.dt;
        let t = k as f64 * dt;
        let count = 1usize << depth;
        let h = dt / count as f64;
        let (x_start, theta_sq_start) = (self.x, self.theta_sq);
        self.saved_theta.copy_from_slice(&self.theta);
        if noisy {
            std::mem::swap(&mut self.bridge_remaining, &mut self.increment);
        }
        let mut projected = false;
        let mut clamped = false;
        let mut result = Ok(());
        let (mut x_next, mut next_sq) = (x_start, theta_sq_start);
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
                        std::mem::swap(&mut self.theta, &mut self.theta_next);
                        self.theta_sq = outcome.next_sq;
                        self.x = outcome.x_next;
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
        self.x = x_start;
        self.theta_sq = theta_sq_start;
        // theta_next holds the last sub-step's weights (commit swaps them in); theta goes back
        // to the weights at t_k, saved_theta becomes scratch again.
        std::mem::swap(&mut self.theta, &mut self.saved_theta);
        if noisy {
            std::mem::swap(&mut self.bridge_remaining, &mut self.increment);
        }
        result?;
        totals.split_steps += 1;
        totals.substeps += count;
        Ok(Outcome { x_next, next_sq, projected, clamped, augmented_error_next: self.augmented_error })
    }

    /// The next sub-increment of the Brownian bridge into `self.increment` (see
    /// [`ClosedLoop::split_step`]): of length `h` with `left` seconds of the step remaining.
    fn bridge_increment(&mut self, h: f64, left: f64, last: bool) {
        if last {
            self.increment.copy_from_slice(&self.bridge_remaining);
            return;
        }
        let mean = h / left;
        let spread = (h * (left - h) / left).sqrt();
        fill_standard_normals(&mut self.bridge, &mut self.increment, spread, self.config.numerics.math_library);
        for (dw, r) in self.increment.iter_mut().zip(self.bridge_remaining.iter_mut()) {
            *dw += mean * *r;
            *r -= *dw;
        }
    }
}
