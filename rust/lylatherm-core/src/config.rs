//! Run configuration: every gain, size and convention of SPEC sections 1 and 2, with the two
//! presets and their validation.

use crate::error::{check_finite, check_positive, check_range, EngineError, Result};
use crate::law::{Action, Case};
use crate::network::{Activation, NetworkShape};
use crate::plant::{N, X0};
use crate::projection::ProjectionKind;

/// How the desired trajectory and the controller's feed-forward are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Feedforward {
    /// `x_d(t)` is the paper's formula and the feed-forward its analytic derivative (the paper).
    Analytic,
    /// The published code: the formula is a velocity `v(t)`; `x_d[0] = 0`,
    /// `x_d[k+1] = x_d[k] + dt v(t_(k+1))`, feed-forward `v(t_k)` for `k >= 1` and `0` at `k = 0`
    /// (SPEC section 2 item 3).
    Integrated,
}

impl Feedforward {
    /// Parses `"analytic"` or `"integrated"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "analytic" => Ok(Self::Analytic),
            "integrated" => Ok(Self::Integrated),
            _ => Err(EngineError::UnknownName {
                field: "feedforward",
                value: name.to_owned(),
                allowed: "\"analytic\", \"integrated\"",
            }),
        }
    }

    /// The name accepted by [`Feedforward::from_name`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Analytic => "analytic",
            Self::Integrated => "integrated",
        }
    }
}

/// The two presets of SPEC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// SPEC section 1: the equations as the paper writes them.
    Paper,
    /// SPEC section 2: the conventions of the authors' published script.
    PublishedCode,
}

impl Preset {
    /// Parses `"paper"` or `"published-code"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "paper" => Ok(Self::Paper),
            "published-code" | "published_code" => Ok(Self::PublishedCode),
            _ => Err(EngineError::UnknownName {
                field: "preset",
                value: name.to_owned(),
                allowed: "\"paper\", \"published-code\"",
            }),
        }
    }
}

/// Everything that defines a closed loop except the seed, the initial weights and the actions.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Config {
    /// Network sizes and activation (eq. DNN).
    pub network: NetworkShape,
    /// Control gain `ke` of eq. (controller).
    pub k_e: f64,
    /// Learning rate `gamma` of eq. (Developed Lb-ThNN).
    pub gamma: f64,
    /// Forgetting factor `sigma`.
    pub sigma: f64,
    /// Projection radius `theta_bar`.
    pub theta_bar: f64,
    /// Boundary-layer width relative to `theta_bar^2`: `eps = eps_rel theta_bar^2`.
    pub eps_rel: f64,
    /// Euler-Maruyama step `dt` (s).
    pub dt: f64,
    /// Final time `t_f` (s).
    pub t_f: f64,
    /// The default action (`kT` and temperature law) of a whole run.
    pub action: Action,
    /// Desired trajectory and feed-forward convention.
    pub feedforward: Feedforward,
    /// Include `-1/2 (p+1) gamma kT mu` in eq. (controller).
    pub ito_compensation: bool,
    /// Include `Phi'^T e` in the drift (the published script's gradient is identically zero).
    pub adaptation_gradient: bool,
    /// Factor on `(dmu/dtheta)^T e` in the drift: 1 in the paper, 1/2 in the published code
    /// (SPEC section 2 item 6).
    pub mu_gradient_scale: f64,
    /// Projection operator.
    pub projection: ProjectionKind,
    /// Rescale `theta` back onto `|theta|^2 = theta_bar^2 + eps` after a step that overshoots.
    pub post_step_clamp: bool,
    /// The published loop runs `round(t_f / dt) - 1` updates instead of `round(t_f / dt)`
    /// (SPEC section 2 item 2).
    pub published_step_count: bool,
    /// Evaluate `off_rms` with the weights after this many updates instead of the final ones
    /// (the published script's last evaluation is after update 5500; SPEC item 12).
    pub off_trajectory_after_update: Option<usize>,
    /// The box `[low, high]^5` of the off-trajectory points: `low + (high - low) r` with `r` from
    /// `numpy.random.RandomState(42).rand(5, 90)`, columns as points. Paper `(-0.5, 0.5)`,
    /// published code `(0, 0.5)` (SPEC section 2 item 11).
    pub off_trajectory_box: (f64, f64),
    /// A run diverges when `|x|` exceeds this bound (or anything stops being finite).
    pub state_bound: f64,
    /// Initial state `x(0)`.
    pub x0: [f64; N],
    /// The chosen decay rate `b2 > 0` of the gain condition (SPEC section 3).
    pub certificate_rate: f64,
}

impl Config {
    /// The configuration as bytes (for snapshots of batches); [`Config::from_bytes`] reads them.
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_allocvec(self).expect("serialising plain data into a Vec cannot fail")
    }

    /// A configuration from [`Config::to_bytes`], validated.
    pub fn from_bytes(bytes: &[u8]) -> crate::error::Result<Self> {
        let config: Self = postcard::from_bytes(bytes)
            .map_err(|e| crate::error::EngineError::BadSnapshot { reason: format!("cannot decode the configuration ({e})") })?;
        config.validate()?;
        Ok(config)
    }

    /// The paper preset (SPEC section 1) with the given case's action.
    pub fn paper() -> Self {
        Self {
            network: NetworkShape::paper(Activation::Swish),
            k_e: 100.0,
            gamma: 1.0,
            sigma: 0.001,
            theta_bar: 100.0,
            eps_rel: 0.1,
            dt: 1e-4,
            t_f: 30.0,
            action: Case::S2.action(0.03),
            feedforward: Feedforward::Analytic,
            ito_compensation: true,
            adaptation_gradient: true,
            mu_gradient_scale: 1.0,
            projection: ProjectionKind::Krstic,
            post_step_clamp: true,
            published_step_count: false,
            off_trajectory_after_update: None,
            off_trajectory_box: (-0.5, 0.5),
            state_bound: 1e3,
            x0: X0,
            certificate_rate: 2.5e-4,
        }
    }

    /// The published-code preset (SPEC section 2, items 1-8 and 11-12).
    pub fn published_code() -> Self {
        Self {
            network: NetworkShape::paper(Activation::Tanh),
            dt: 0.005,
            feedforward: Feedforward::Integrated,
            ito_compensation: false,
            adaptation_gradient: false,
            mu_gradient_scale: 0.5,
            projection: ProjectionKind::RadialShrink,
            post_step_clamp: false,
            published_step_count: true,
            off_trajectory_after_update: Some(5500),
            off_trajectory_box: (0.0, 0.5),
            ..Self::paper()
        }
    }

    /// The preset of the given kind.
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Paper => Self::paper(),
            Preset::PublishedCode => Self::published_code(),
        }
    }

    /// Boundary-layer width `eps = eps_rel theta_bar^2`.
    pub fn eps(&self) -> f64 {
        self.eps_rel * self.theta_bar * self.theta_bar
    }

    /// `r = sqrt(theta_bar^2 + eps)`, the radius `theta` never leaves.
    pub fn weight_radius(&self) -> f64 {
        (self.theta_bar * self.theta_bar + self.eps()).sqrt()
    }

    /// Number of parameters `p`.
    pub fn parameter_count(&self) -> usize {
        self.network.parameter_count()
    }

    /// Number of Euler-Maruyama steps of a whole run.
    pub fn steps(&self) -> usize {
        let n = (self.t_f / self.dt).round() as usize;
        if self.published_step_count {
            n.saturating_sub(1)
        } else {
            n
        }
    }

    /// Checks every field: finite, in range, consistent.
    pub fn validate(&self) -> Result<()> {
        self.network.validate()?;
        if self.network.input != N || self.network.output != N {
            return Err(EngineError::CountOutOfRange {
                field: if self.network.input != N { "network.input" } else { "network.output" },
                value: if self.network.input != N { self.network.input } else { self.network.output },
                allowed: format!("[{N}, {N}] (the plant has n = {N})"),
            });
        }
        check_positive("k_e", self.k_e, 1e9)?;
        check_positive("gamma", self.gamma, 1e9)?;
        check_range("sigma", self.sigma, 0.0, 1e9)?;
        check_positive("theta_bar", self.theta_bar, 1e150)?;
        check_positive("eps_rel", self.eps_rel, 1e6)?;
        check_positive("dt", self.dt, 1.0)?;
        check_positive("t_f", self.t_f, 1e7)?;
        let steps = (self.t_f / self.dt).round();
        if steps > 1e12 {
            return Err(EngineError::OutOfRange {
                field: "t_f",
                value: self.t_f,
                allowed: format!("at most 1e12 steps of dt = {}", self.dt),
            });
        }
        if self.steps() == 0 {
            return Err(EngineError::OutOfRange {
                field: "t_f",
                value: self.t_f,
                allowed: format!("at least one step of dt = {}", self.dt),
            });
        }
        self.action.validate()?;
        check_range("mu_gradient_scale", self.mu_gradient_scale, 0.0, 1e6)?;
        check_positive("state_bound", self.state_bound, 1e150)?;
        check_finite("x0", &self.x0)?;
        let x0_norm = self.x0.iter().map(|v| v * v).sum::<f64>().sqrt();
        if x0_norm > self.state_bound {
            return Err(EngineError::OutOfRange {
                field: "x0",
                value: x0_norm,
                allowed: format!("|x0| <= state_bound = {}", self.state_bound),
            });
        }
        check_range("off_trajectory_box.low", self.off_trajectory_box.0, -1e6, 1e6)?;
        check_range("off_trajectory_box.high", self.off_trajectory_box.1, self.off_trajectory_box.0, 1e6)?;
        check_positive("certificate_rate", self.certificate_rate, 1e9)?;
        if let Some(update) = self.off_trajectory_after_update {
            if update > self.steps() {
                return Err(EngineError::CountOutOfRange {
                    field: "off_trajectory_after_update",
                    value: update,
                    allowed: format!("[0, {}] (the run's step count)", self.steps()),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_count_steps() {
        assert!(Config::paper().validate().is_ok());
        assert!(Config::published_code().validate().is_ok());
        assert_eq!(Config::paper().steps(), 300_000);
        assert_eq!(Config::published_code().steps(), 5999);
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: Vec<(Config, &str)> = vec![
            (Config { dt: -1.0, ..Config::paper() }, "dt"),
            (Config { k_e: f64::NAN, ..Config::paper() }, "k_e"),
            (Config { sigma: -0.1, ..Config::paper() }, "sigma"),
            (Config { theta_bar: 0.0, ..Config::paper() }, "theta_bar"),
            (Config { x0: [f64::INFINITY, 0.0, 0.0, 0.0, 0.0], ..Config::paper() }, "x0"),
            (
                Config { network: NetworkShape { width: 0, ..NetworkShape::paper(Activation::Swish) }, ..Config::paper() },
                "network.width",
            ),
            (
                Config { network: NetworkShape { input: 3, ..NetworkShape::paper(Activation::Swish) }, ..Config::paper() },
                "network.input",
            ),
        ];
        for (config, field) in cases {
            let message = config.validate().unwrap_err().to_string();
            assert!(message.starts_with(field), "{field}: {message}");
        }
    }
}
