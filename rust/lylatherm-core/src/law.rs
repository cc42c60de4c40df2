//! The temperature-law family of eq. (Temperature law) and the actions that select it.
//!
//! `mu = e c`, `c = c0 + cx |x|^2 + ctheta |theta|^2 + ce |e|^2`, so `T = e^T mu = |e|^2 c >= 0`
//! and `(dmu/dtheta)^T e = 2 ctheta |e|^2 theta`.

use crate::error::{check_range, EngineError, Result};
use crate::fields::define_blocks;

/// Largest law coefficient or `kT` the engine accepts (far beyond any stable loop; it exists so
/// that products stay finite).
pub const MAX_COEFFICIENT: f64 = 1e12;

/// Non-negative coefficients of the temperature law `mu = e (c0 + cx|x|^2 + ctheta|theta|^2 + ce|e|^2)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct TemperatureLaw {
    /// Constant part `c0` (S2: `mu2 = 9 e`).
    pub c0: f64,
    /// State part `cx` (S3: `mu3 = e (0.01 |x|^2 + 9)`).
    pub cx: f64,
    /// Weight part `ctheta` (S4: `mu4 = e (0.01 |theta|^2 + 9)`).
    pub ctheta: f64,
    /// Error part `ce`.
    pub ce: f64,
}

/// A temperature law evaluated at one state (eq. Temperature law).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawValues {
    /// The scalar `c` with `mu = c e`.
    pub coefficient: f64,
    /// The temperature `T = e^T mu = |e|^2 c`.
    pub temperature: f64,
}

impl TemperatureLaw {
    /// The coefficients' names, in the order of [`TemperatureLaw::coefficients`].
    pub const COEFFICIENTS: [&'static str; 4] = ["c0", "cx", "ctheta", "ce"];

    /// `[c0, cx, ctheta, ce]`.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.c0, self.cx, self.ctheta, self.ce]
    }

    /// The scalar `c` with `mu = c e`, from squared norms.
    #[inline(always)]
    pub fn coefficient(&self, x_sq: f64, theta_sq: f64, e_sq: f64) -> f64 {
        self.c0 + self.cx * x_sq + self.ctheta * theta_sq + self.ce * e_sq
    }

    /// `c` and `T = |e|^2 c` at squared norms `|x|^2`, `|theta|^2`, `|e|^2` (what the stepper
    /// uses at every step).
    #[inline(always)]
    pub fn evaluate(&self, x_sq: f64, theta_sq: f64, e_sq: f64) -> LawValues {
        let coefficient = self.coefficient(x_sq, theta_sq, e_sq);
        LawValues { coefficient, temperature: e_sq * coefficient }
    }

    /// `scale 2 ctheta |e|^2`: the factor `s` of `scale (dmu/dtheta)^T e = s theta`. The stepper
    /// takes `scale = 1/2 (p+1) gamma kT` times the convention's gradient factor; with
    /// `scale = 1` it is the gradient itself ([`TemperatureLaw::theta_gradient`]).
    #[inline(always)]
    pub fn theta_gradient_factor(&self, scale: f64, e_sq: f64) -> f64 {
        scale * 2.0 * self.ctheta * e_sq
    }

    /// `(dmu/dtheta)^T e = 2 ctheta |e|^2 theta` into `out`.
    pub fn theta_gradient(&self, e_sq: f64, theta: &[f64], out: &mut [f64]) {
        let factor = self.theta_gradient_factor(1.0, e_sq);
        for (o, t) in out.iter_mut().zip(theta) {
            *o = factor * t;
        }
    }

    /// Checks that every coefficient is finite and in `[0, MAX_COEFFICIENT]`.
    pub fn validate(&self) -> Result<()> {
        check_range("law.c0", self.c0, 0.0, MAX_COEFFICIENT)?;
        check_range("law.cx", self.cx, 0.0, MAX_COEFFICIENT)?;
        check_range("law.ctheta", self.ctheta, 0.0, MAX_COEFFICIENT)?;
        check_range("law.ce", self.ce, 0.0, MAX_COEFFICIENT)
    }
}

/// What the temperature controller chooses for a stretch of the run: the gain `kT` of
/// eq. (general form of varsigma) and the law coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Action {
    /// The temperature gain `kT >= 0`; `0` switches noise and the Ito compensation off.
    pub k_t: f64,
    /// The temperature law.
    pub law: TemperatureLaw,
}

impl Action {
    /// The diffusion `sqrt(kT T)` of eq. (general form of varsigma) at temperature `T`.
    #[inline(always)]
    pub fn diffusion(&self, temperature: f64) -> f64 {
        (self.k_t * temperature).sqrt()
    }

    /// Checks `kT` and the law.
    pub fn validate(&self) -> Result<()> {
        check_range("k_t", self.k_t, 0.0, MAX_COEFFICIENT)?;
        self.law.validate()
    }
}

/// The paper's temperature gain `kT` of S2..S4 (its Simulation section), the default of the
/// run action's `k_t`.
pub const PAPER_K_T: f64 = 0.03;

/// The four runs of the paper's Simulation section.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    /// Baseline Lb-DNN: `kT = 0`, deterministic.
    S1,
    /// `mu2 = 9 e`.
    S2,
    /// `mu3 = e (0.01 |x|^2 + 9)`.
    S3,
    /// `mu4 = e (0.01 |theta|^2 + 9)`.
    S4,
}

impl Case {
    /// All four cases in order.
    pub const ALL: [Case; 4] = [Case::S1, Case::S2, Case::S3, Case::S4];

    /// Parses `"S1"`..`"S4"` (case-insensitive).
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|case| case.name().eq_ignore_ascii_case(name)).ok_or_else(|| {
            EngineError::UnknownName {
                field: "case",
                value: name.to_owned(),
                allowed: Self::ALL.map(|case| format!("\"{}\"", case.name())).join(", ").into(),
            }
        })
    }

    /// The case's name, `"S1"`..`"S4"`.
    pub fn name(self) -> &'static str {
        match self {
            Case::S1 => "S1",
            Case::S2 => "S2",
            Case::S3 => "S3",
            Case::S4 => "S4",
        }
    }

    /// The case's temperature law (eq. Temperature law): all zero for S1, `c0 = 9` for S2,
    /// with `cx = 0.01` for S3 and `ctheta = 0.01` for S4.
    pub fn law(self) -> TemperatureLaw {
        match self {
            Case::S1 => TemperatureLaw::default(),
            Case::S2 => TemperatureLaw { c0: 9.0, ..Default::default() },
            Case::S3 => TemperatureLaw { c0: 9.0, cx: 0.01, ..Default::default() },
            Case::S4 => TemperatureLaw { c0: 9.0, ctheta: 0.01, ..Default::default() },
        }
    }

    /// The case's action with the gain `k_t` (the paper's is [`PAPER_K_T`]); S1 has `kT = 0`.
    pub fn action(self, k_t: f64) -> Action {
        Action { k_t: if self == Case::S1 { 0.0 } else { k_t }, law: self.law() }
    }
}

/// The run's action's rows of the configuration table, the `run_action` block (see [`crate::run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! run_action_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- the temperature action of a whole run (eq. general form of varsigma, eq. Temperature law); an environment chooses its own per interval
            @block run_action: RunAction {
                k_t: f64 = $crate::law::PAPER_K_T, $crate::fields::Check::Range(0.0, $crate::law::MAX_COEFFICIENT), "Temperature gain kT (0 switches the noise and the Ito compensation off).";
                c0: f64 = 9.0, $crate::fields::Check::Range(0.0, $crate::law::MAX_COEFFICIENT), "Temperature law: constant part c0 of mu = e (c0 + cx |x|^2 + ctheta |theta|^2 + ce |e|^2).";
                cx: f64 = 0.0, $crate::fields::Check::Range(0.0, $crate::law::MAX_COEFFICIENT), "Temperature law: state part cx.";
                ctheta: f64 = 0.0, $crate::fields::Check::Range(0.0, $crate::law::MAX_COEFFICIENT), "Temperature law: weight part ctheta.";
                ce: f64 = 0.0, $crate::fields::Check::Range(0.0, $crate::law::MAX_COEFFICIENT), "Temperature law: error part ce.";
            }
        } $($rest)* }
    };
}

crate::run_action_fields! { define_blocks {} }

impl RunAction {
    /// The action these fields describe: `kT` and the temperature law's coefficients.
    pub fn action(&self) -> Action {
        Action { k_t: self.k_t, law: TemperatureLaw { c0: self.c0, cx: self.cx, ctheta: self.ctheta, ce: self.ce } }
    }

    /// The fields of `action`.
    pub fn of(action: &Action) -> Self {
        let TemperatureLaw { c0, cx, ctheta, ce } = action.law;
        Self { k_t: action.k_t, c0, cx, ctheta, ce }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finite differences of `T(theta) = |e|^2 c(theta)` at fixed `e` (the stepper's
    /// [`TemperatureLaw::evaluate`]) against the analytic `(dmu/dtheta)^T e` (the stepper's
    /// [`TemperatureLaw::theta_gradient_factor`]).
    #[test]
    fn theta_gradient_matches_finite_differences() {
        let law = TemperatureLaw { c0: 9.0, cx: 0.3, ctheta: 0.01, ce: 0.2 };
        let theta: Vec<f64> = (0..17).map(|i| (i as f64 * 0.77).sin() * 3.0).collect();
        let (x_sq, e_sq) = (2.5, 0.7);
        let mut grad = vec![0.0; theta.len()];
        law.theta_gradient(e_sq, &theta, &mut grad);
        let sq = |t: &[f64]| t.iter().map(|v| v * v).sum::<f64>();
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        for i in 0..theta.len() {
            let (mut up, mut down) = (theta.clone(), theta.clone());
            up[i] += h;
            down[i] -= h;
            let temperature = |t: &[f64]| law.evaluate(x_sq, sq(t), e_sq).temperature;
            let fd = (temperature(&up) - temperature(&down)) / (2.0 * h);
            worst = worst.max((fd - grad[i]).abs());
        }
        let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(worst / scale < 1e-6, "relative error {}", worst / scale);
    }

    #[test]
    fn negative_or_nan_coefficients_are_rejected_by_name() {
        let bad = TemperatureLaw { cx: -1.0, ..Default::default() };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("law.cx") && err.contains("-1"), "{err}");
        let nan = Action { k_t: f64::NAN, law: TemperatureLaw::default() };
        assert!(nan.validate().unwrap_err().to_string().contains("k_t"));
    }
}
