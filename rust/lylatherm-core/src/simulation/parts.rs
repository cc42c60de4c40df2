//! The named parts of a [`super::ClosedLoop`]'s state, each with private fields and the
//! operations the step performs on it: the weights, the noise, the off-trajectory set and the
//! augmented error. (The split step's part, [`super::adaptive::SplitStep`], lives with the
//! adaptive step.) Every buffer is allocated by a constructor; no method allocates.

use crate::network::dot;
use crate::plant::Vector;
use crate::randomness::WienerGenerator;

/// The weights `theta` of the network (eq. DNN), the buffer `theta_next` a step of the update
/// law (eq. Developed Lb-ThNN) writes, `|theta|^2`, and the projection's ball
/// `|theta|^2 <= theta_bar^2 + eps` (eq. projection definition).
#[derive(Debug, Clone)]
pub(super) struct Weights {
    /// `theta_k`, the canonical layout.
    theta: Vec<f64>,
    /// `theta_{k+1}` once a step has been integrated, not yet committed.
    next: Vec<f64>,
    /// `|theta_k|^2`.
    norm_sq: f64,
    /// The projection's boundary layer `eps`.
    eps: f64,
    /// `theta_bar^2 + eps`, the squared radius the post-step clamp rescales onto.
    radius_sq: f64,
}

impl Weights {
    /// `theta` (checked by the caller) with the ball of `theta_bar` and `eps`.
    pub(super) fn new(theta: Vec<f64>, theta_bar: f64, eps: f64) -> Self {
        let norm_sq = dot(&theta, &theta);
        Self { next: vec![0.0; theta.len()], theta, norm_sq, eps, radius_sq: theta_bar * theta_bar + eps }
    }

    /// `theta_k`.
    #[inline(always)]
    pub(super) fn current(&self) -> &[f64] {
        &self.theta
    }

    /// `|theta_k|^2`.
    #[inline(always)]
    pub(super) fn norm_sq(&self) -> f64 {
        self.norm_sq
    }

    /// The projection's boundary layer `eps`.
    #[inline(always)]
    pub(super) fn eps(&self) -> f64 {
        self.eps
    }

    /// `theta_bar^2 + eps`.
    pub(super) fn radius_sq(&self) -> f64 {
        self.radius_sq
    }

    /// Number of parameters `p`.
    #[inline(always)]
    pub(super) fn len(&self) -> usize {
        self.theta.len()
    }

    /// `theta_k` to read and `theta_{k+1}` to write, for the update's one pass.
    #[inline(always)]
    pub(super) fn current_and_next(&mut self) -> (&[f64], &mut [f64]) {
        (&self.theta, &mut self.next)
    }

    /// `theta_{k+1} = theta_k` (a step inside the dead zone); its `|theta_{k+1}|^2`.
    #[inline(always)]
    pub(super) fn keep(&mut self) -> f64 {
        self.next.copy_from_slice(&self.theta);
        self.norm_sq
    }

    /// The post-step clamp: `theta_{k+1}` with `|theta_{k+1}|^2 = next_sq` beyond the ball is
    /// rescaled onto its sphere. The new `|theta_{k+1}|^2`, and whether it was clamped.
    #[inline(always)]
    pub(super) fn clamp_next(&mut self, next_sq: f64) -> (f64, bool) {
        if next_sq <= self.radius_sq {
            return (next_sq, false);
        }
        let scale = (self.radius_sq / next_sq).sqrt();
        for v in self.next.iter_mut() {
            *v *= scale;
        }
        (dot(&self.next, &self.next), true)
    }

    /// Moves to `theta_{k+1}` (whose square norm is `next_sq`); the old `theta_k` becomes the
    /// buffer of the next step.
    #[inline(always)]
    pub(super) fn advance(&mut self, next_sq: f64) {
        std::mem::swap(&mut self.theta, &mut self.next);
        self.norm_sq = next_sq;
    }

    /// Copies `theta_k` into `out` (of length `p`).
    #[inline]
    pub(super) fn save_into(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.theta);
    }

    /// Exchanges `theta` for `other` (of length `p`), whose square norm is `norm_sq`: the
    /// weights a split step saved come back, and the buffer that held them is the caller's.
    #[inline]
    pub(super) fn exchange(&mut self, other: &mut Vec<f64>, norm_sq: f64) {
        debug_assert_eq!(other.len(), self.theta.len());
        std::mem::swap(&mut self.theta, other);
        self.norm_sq = norm_sq;
    }

    /// Sets `|theta|^2` to the stored bits of a snapshot (`theta` came through [`Weights::new`]).
    pub(super) fn restore_norm_sq(&mut self, norm_sq: f64) {
        self.norm_sq = norm_sq;
    }
}

/// The Wiener increment `dW` of eq. (Developed Lb-ThNN)'s noise term `sqrt(kT T) dW`
/// (eq. diffusion term) and the generator that draws it (`docs/model.md`, section 5).
#[derive(Debug, Clone)]
pub(super) struct Noise {
    generator: WienerGenerator,
    /// `dW` of the current step (`p` values, scaled by `sqrt(dt)`).
    increment: Vec<f64>,
}

impl Noise {
    /// `generator` and room for `p` increments.
    pub(super) fn new(generator: WienerGenerator, p: usize) -> Self {
        Self { generator, increment: vec![0.0; p] }
    }

    /// The step's `dW`: `row` when given, else `p` normals of the generator times `sqrt_dt`.
    #[inline(always)]
    pub(super) fn draw(&mut self, row: Option<&[f64]>, sqrt_dt: f64, math: crate::math::MathLibrary) {
        match row {
            Some(row) => self.increment.copy_from_slice(row),
            None => self.generator.fill(&mut self.increment, sqrt_dt, math),
        }
    }

    /// The current `dW`.
    #[inline(always)]
    pub(super) fn increment(&self) -> &[f64] {
        &self.increment
    }

    /// The current `dW`, to be overwritten (by the Brownian bridge's sub-increments).
    #[inline]
    pub(super) fn increment_mut(&mut self) -> &mut [f64] {
        &mut self.increment
    }

    /// Exchanges `dW` for `other` (of length `p`).
    #[inline]
    pub(super) fn exchange_increment(&mut self, other: &mut Vec<f64>) {
        debug_assert_eq!(other.len(), self.increment.len());
        std::mem::swap(&mut self.increment, other);
    }

    /// The generator (its state is part of a snapshot).
    pub(super) fn generator(&self) -> &WienerGenerator {
        &self.generator
    }

    /// Replaces the generator by a snapshot's.
    pub(super) fn restore_generator(&mut self, generator: WienerGenerator) {
        self.generator = generator;
    }
}

/// The weights the off-trajectory RMS `off_rms` is evaluated with (`docs/model.md`, section 4;
/// the published script's, section 2, item 11): a copy of `theta` taken after `off_trajectory_after_update` updates when that is
/// configured and reached, else the current weights.
#[derive(Debug, Clone)]
pub(super) struct OffTrajectory {
    /// The step after which the copy is taken (`None`: never).
    after_update: Option<usize>,
    /// The copy's buffer (`Some` exactly when `after_update` is).
    weights: Option<Vec<f64>>,
    /// Whether the buffer has been filled.
    taken: bool,
}

impl OffTrajectory {
    /// An empty set for `p` parameters, taken after `after_update` updates.
    pub(super) fn new(after_update: Option<usize>, p: usize) -> Self {
        Self { after_update, weights: after_update.map(|_| vec![0.0; p]), taken: false }
    }

    /// Takes the copy of `theta` when `step` is the configured one.
    #[inline(always)]
    pub(super) fn take(&mut self, step: usize, theta: &[f64]) {
        if self.after_update == Some(step) {
            if let Some(w) = &mut self.weights {
                w.copy_from_slice(theta);
                self.taken = true;
            }
        }
    }

    /// The weights to evaluate with: the copy once taken, else `current`.
    pub(super) fn weights<'a>(&'a self, current: &'a [f64]) -> &'a [f64] {
        match &self.weights {
            Some(w) if self.taken => w,
            _ => current,
        }
    }

    /// The buffer and whether it has been filled (a snapshot's two fields).
    pub(super) fn stored(&self) -> (Option<&Vec<f64>>, bool) {
        (self.weights.as_ref(), self.taken)
    }

    /// Whether the configuration asks for a copy (so the buffer exists).
    pub(super) fn has_buffer(&self) -> bool {
        self.weights.is_some()
    }

    /// Replaces the buffer and its flag by a snapshot's (of the same presence and length).
    pub(super) fn restore(&mut self, weights: Option<Vec<f64>>, taken: bool) {
        debug_assert_eq!(weights.is_some(), self.weights.is_some());
        self.weights = weights;
        self.taken = taken;
    }
}

/// The augmented-error anti-windup's filter state `e_D` (`docs/model.md`, section 8.1): the
/// update law and the temperature law see `eps = e - e_D`, and `e_D` follows
/// `e_D' = -g e_D + (u_sat - u_cmd)`. Off (`e_D = 0` for good) unless
/// `anti_windup = "augmented"` or `"augmented-freeze"`.
#[derive(Debug, Clone, Copy)]
pub(super) struct AugmentedError<const N: usize> {
    on: bool,
    /// `e_D`.
    e_d: Vector<N>,
}

impl<const N: usize> AugmentedError<N> {
    /// `e_D = 0`, on or off.
    pub(super) fn new(on: bool) -> Self {
        Self { on, e_d: Vector::<N>::zeros() }
    }

    /// Whether the augmented error is in use.
    #[inline(always)]
    pub(super) fn is_on(&self) -> bool {
        self.on
    }

    /// `e_D`.
    #[inline(always)]
    pub(super) fn value(&self) -> Vector<N> {
        self.e_d
    }

    /// The adaptation's error and its square norm: `eps = e~ - e_D` when on, else `e~` (whose
    /// square norm `e_sq` is given).
    #[inline(always)]
    pub(super) fn adaptation_error(&self, e: Vector<N>, e_sq: f64) -> (Vector<N>, f64) {
        if self.on {
            let eps = e - self.e_d;
            (eps, eps.norm_squared())
        } else {
            (e, e_sq)
        }
    }

    /// `e_D` after one Euler step of size `h`, `e_D + (deficit - gain e_D) h`, when on (the
    /// filter's gain `g = ke + 1/2 (p+1) gamma kT c` from `gain()`); `e_D` unchanged when off.
    #[inline(always)]
    pub(super) fn advanced(&self, deficit: Vector<N>, gain: impl FnOnce() -> f64, h: f64) -> Vector<N> {
        if self.on {
            self.e_d + (deficit - gain() * self.e_d) * h
        } else {
            self.e_d
        }
    }

    /// Sets `e_D` (the end of a committed step, or a snapshot's value).
    #[inline(always)]
    pub(super) fn set(&mut self, e_d: Vector<N>) {
        self.e_d = e_d;
    }
}
