//! Run configuration: every gain, size, convention and plant parameter, declared once in
//! [`config_fields!`], with the two presets and their validation (the model description in
//! `docs/model.md`, sections 1 to 3; the table of fields is its section 7).
//!
//! The table gives each field its type, its value in the paper preset, the range it is checked
//! against and its meaning. From it come the [`Config`] struct, the field list
//! [`Config::FIELDS`], access by name ([`Config::get`], [`Config::set`]) and, in the Python
//! binding, a typed getter per field. Adding a field is one row, in the file of the part that owns
//! it; the run's own rows are grouped into blocks (`Config::numerics`, `Config::law`, ...).

use crate::error::{check_finite, EngineError, Result};
use crate::fields::{define_blocks, Field, FieldInfo, Value};
use crate::law::{Action, RunAction};
use crate::math::MathLibrary;
use crate::network::{Activation, NetworkConfig, NetworkShape};
use crate::numerics::NumericsConfig;
use crate::plant::{PlantConfig, PlantKind, PlantParameters};
use crate::projection::ProjectionKind;
use crate::robust::{CertificateConfig, RobustConfig};
use crate::scenario::ScenarioConfig;
use crate::update_law::{Feedforward, UpdateLawConfig};

/// The two presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// The equations as the paper writes them (`docs/model.md`, section 1).
    Paper,
    /// The conventions of the authors' published script (`docs/model.md`, section 2).
    PublishedCode,
}

crate::fields::named_enum!(Preset, "preset", {
    Preset::Paper => "paper",
    Preset::PublishedCode => "published-code" | "published_code",
});

/// The table of configuration fields, handed row by row to the macro `$callback`.
///
/// Each row is `name: Type = paper_value, check, "meaning";`. The core builds [`Config`] from
/// it; the Python binding builds the typed `Config` getters from it. Each part owns its rows, in
/// its own file: the table is the plant and `x0` (here), every plant's parameters
/// ([`plant_fields!`](crate::plant_fields), from the plant files), the run's own rows
/// ([`run_fields!`](crate::run_fields), here) and every scenario ingredient's block
/// ([`scenario_fields!`](crate::scenario_fields), from the ingredient files), joined by
/// [`chain_fields!`](crate::chain_fields).
#[macro_export]
macro_rules! config_fields {
    ($callback:ident) => {
        $crate::chain_fields! { $callback {
            // -- the plant and its reference (docs/model.md section 1)
            plant: $crate::plant::PlantKind = $crate::plant::PlantKind::Paper, $crate::fields::Check::Any,
                "The controlled system: \"paper\" (the paper's five-dimensional plant and trajectory), \"lorenz\" (the Lorenz system tracking a periodic orbit), \"vdp-ring-<n>\" (a ring of n/2 coupled Van der Pol oscillators tracking a travelling wave, n = 4, 6, 10, 20 or 50) or \"declared-<n>\" (a plant declared as expressions, n = 1 to 6 or 10: set by declaring it, not by name; docs/expressions.md).";
            x0: Vec<f64> = $crate::plant::paper::X0.to_vec(), $crate::fields::Check::Any,
                "Initial state x(0), one value per plant dimension (setting plant resets it to that plant's default).";
            // -- each plant's parameters (docs/model.md section 1) come next, from its file: crate::plant_fields!
        } plant_fields run_fields scenario_fields }
    };
}

/// The run's own rows of the table, after the plants' and before the scenario ingredients': each
/// block's rows in the file of the module that owns it ([`network_fields!`](crate::network_fields),
/// [`update_law_fields!`](crate::update_law_fields), [`numerics_fields!`](crate::numerics_fields),
/// [`run_action_fields!`](crate::run_action_fields), [`certificate_fields!`](crate::certificate_fields),
/// [`robust_fields!`](crate::robust_fields)), and the metrics' here (what reads them, `run`,
/// sits above the configuration).
#[macro_export]
#[doc(hidden)]
macro_rules! run_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)* }
            network_fields update_law_fields numerics_fields run_action_fields metrics_fields certificate_fields robust_fields
            $($rest)* }
    };
}

/// The metrics' rows of the configuration table, the `metrics` block (see [`run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! metrics_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- the off-trajectory metric (docs/model.md section 3)
            @block metrics: MetricsConfig {
                off_trajectory_after_update: Option<usize> = None, $crate::fields::Check::Any,
                    "Evaluate off_rms with the weights after this many updates instead of the final ones (the published script: 5500).";
                off_trajectory_box: (f64, f64) = (-0.5, 0.5), $crate::fields::Check::Any,
                    "The box [low, high]^n of the off-trajectory points low + (high - low) RandomState(42).rand(n, 90).T.";
            }
            // -- the scenario ingredients (docs/model.md section 6) append their rows: crate::scenario_fields!
        } $($rest)* }
    };
}

crate::metrics_fields! { define_blocks {} }

/// Builds [`Config`] and its access by name from the rows of [`config_fields!`]: the plant and
/// `x0` as plain fields, every plant's parameters (`@plant Variant: Type { rows }`) in
/// [`Config::plant_parameters`] (the configured plant's variant), each run block
/// (`@block name: Type { rows }`) as a field of its own, and each scenario ingredient's block
/// (`@scenario part: State, Block { rows }`) in [`Config::scenario`]. The flat names users set
/// reach every row.
macro_rules! define_config {
    (
        $($name:ident: $ty:ty = $default:expr, $check:expr, $doc:literal;)*
        $(@plant $variant:ident: $Parameters:ident {
            $($lname:ident: $lty:ty = $ldefault:expr, $lcheck:expr, $ldoc:literal;)*
        })*
        $(@block $block:ident: $Block:ident {
            $($bname:ident: $bty:ty = $bdefault:expr, $bcheck:expr, $bdoc:literal;)*
        })*
        $(@scenario $part:ident: $State:ident, $PartBlock:ident {
            $($pname:ident: $pty:ty = $pdefault:expr, $pcheck:expr, $pdoc:literal;)*
        })*
    ) => {
        /// Everything that defines a closed loop except the seed, the initial weights and the
        /// actions an environment chooses: the plant and its parameters, one block per part of the
        /// run, and the scenario ingredients' blocks. One field per row of [`config_fields!`].
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct Config {
            $(#[doc = $doc] pub $name: $ty,)*
            /// The configured plant's parameters (always the variant of `plant`: setting `plant`
            /// resets them to that plant's table values).
            pub plant_parameters: PlantParameters,
            $(#[doc = concat!("The `", stringify!($block), "` block.")] pub $block: $Block,)*
            /// The scenario ingredients' blocks (`docs/model.md`, section 6), each owned by its
            /// ingredient's module.
            pub scenario: ScenarioConfig,
        }

        impl Config {
            /// Every field: name, kind and meaning, in table order.
            pub const FIELDS: &'static [FieldInfo] = &[
                $(FieldInfo { name: stringify!($name), kind: <$ty as Field>::KIND, doc: $doc },)*
                $($(FieldInfo { name: stringify!($lname), kind: <$lty as Field>::KIND, doc: $ldoc },)*)*
                $($(FieldInfo { name: stringify!($bname), kind: <$bty as Field>::KIND, doc: $bdoc },)*)*
                $($(FieldInfo { name: stringify!($pname), kind: <$pty as Field>::KIND, doc: $pdoc },)*)*
            ];

            /// The names of every field, comma-separated (for error messages).
            const NAMES: &'static str = concat!(
                $(stringify!($name), ", ",)* $($(stringify!($lname), ", ",)*)* $($(stringify!($bname), ", ",)*)*
                $($(stringify!($pname), ", ",)*)*
            );

            /// The paper preset: every field at its table value.
            pub fn paper() -> Self {
                Self {
                    $($name: $default,)*
                    plant_parameters: PlantParameters::default(),
                    $($block: $Block::default(),)*
                    scenario: ScenarioConfig::default(),
                }
            }

            /// The value of field `name`, or `None` for an unknown name.
            pub fn get(&self, name: &str) -> Option<Value> {
                match name {
                    $(stringify!($name) => Some(self.$name.to_value()),)*
                    $($(stringify!($lname))|* => self.plant_parameters.get(name),)*
                    $($(stringify!($bname) => Some(self.$block.$bname.to_value()),)*)*
                    $($(stringify!($pname) => Some(self.scenario.$part.$pname.to_value()),)*)*
                    // A declared plant's parameters, by their declared names.
                    _ => self.plant_parameters.get(name),
                }
            }

            fn set_field(&mut self, name: &str, value: Value) -> Result<()> {
                match name {
                    $(stringify!($name) => self.$name = <$ty as Field>::from_value(stringify!($name), value)?,)*
                    $($(stringify!($lname))|* => {
                        self.plant_parameters.set(name, value)?;
                    })*
                    $($(stringify!($bname) => {
                        self.$block.$bname = <$bty as Field>::from_value(stringify!($bname), value)?
                    })*)*
                    $($(stringify!($pname) => {
                        self.scenario.$part.$pname = <$pty as Field>::from_value(stringify!($pname), value)?
                    })*)*
                    _ if self.plant_parameters.get(name).is_some() => {
                        self.plant_parameters.set(name, value)?;
                    }
                    _ => return Err(EngineError::UnknownName {
                        field: "configuration field",
                        value: name.to_owned(),
                        allowed: Self::NAMES.trim_end_matches(", ").into(),
                    }),
                }
                Ok(())
            }

            fn check_fields(&self) -> Result<()> {
                $(Field::check(&self.$name, stringify!($name), $check)?;)*
                self.plant_parameters.check()?;
                $($(Field::check(&self.$block.$bname, stringify!($bname), $bcheck)?;)*)*
                $($(Field::check(&self.scenario.$part.$pname, stringify!($pname), $pcheck)?;)*)*
                Ok(())
            }
        }
    };
}

config_fields!(define_config);

/// The keys a configuration maps beyond its fields (in Python): values derived from them.
pub const DERIVED_KEYS: [&str; 3] = ["steps", "parameter_count", "dimension"];

impl Config {
    /// The names of the configured plant's parameters when it is a declared plant (they are
    /// configuration fields of this configuration); none for a compiled plant.
    pub fn declared_parameter_names(&self) -> Vec<&str> {
        match &self.plant_parameters {
            PlantParameters::Declared(d) => d
                .declared
                .as_ref()
                .map(|d| d.declaration().parameters.iter().map(|p| p.name.as_str()).collect())
                .unwrap_or_default(),
            _ => Vec::new(),
        }
    }

    /// The configuration as bytes (for snapshots of batches); [`Config::from_bytes`] reads them.
    pub fn to_bytes(&self) -> Vec<u8> {
        crate::codec::seal(postcard::to_allocvec(self).expect("serialising plain data into a Vec cannot fail"))
    }

    /// A configuration from [`Config::to_bytes`], validated.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let config: Self = postcard::from_bytes(crate::codec::unseal(bytes)?)
            .map_err(|e| EngineError::BadSnapshot { reason: format!("cannot decode the configuration ({e})") })?;
        config.validate().map_err(EngineError::into_bad_snapshot)?;
        Ok(config)
    }

    /// The published-code preset (`docs/model.md` section 2, items 1-8 and 11-12).
    pub fn published_code() -> Self {
        let paper = Self::paper();
        Self {
            network: NetworkConfig { activation: Activation::Tanh, ..paper.network },
            law: UpdateLawConfig {
                feedforward: Feedforward::Integrated,
                ito_compensation: false,
                adaptation_gradient: false,
                mu_gradient_scale: 0.5,
                projection: ProjectionKind::RadialShrink,
                post_step_clamp: false,
                ..paper.law
            },
            numerics: NumericsConfig { dt: 0.005, published_step_count: true, ..paper.numerics },
            metrics: MetricsConfig { off_trajectory_after_update: Some(5500), off_trajectory_box: (0.0, 0.5) },
            ..paper
        }
    }

    /// The preset of the given kind.
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Paper => Self::paper(),
            Preset::PublishedCode => Self::published_code(),
        }
    }

    /// Sets field `name` (not yet validated: call [`Config::validate`] after the last one).
    ///
    /// Setting `plant` also resets `x0` and the plant's parameters to that plant's defaults, so
    /// give them after `plant`; another plant's parameter (`lorenz_rho` under
    /// `plant = "paper"`) is refused here, naming the plant it applies to.
    ///
    /// Setting `plant` to the name a declared plant runs as (`"declared-<n>"`) while that plant
    /// is configured keeps it (so a configuration's fields set back give the same
    /// configuration); a declared plant is otherwise set by [`Config::declare`].
    pub fn set(&mut self, name: &str, value: Value) -> Result<()> {
        if name == "plant" && self.plant.is_declared() && value == Value::Name(self.plant.name().into()) {
            return Ok(());
        }
        self.set_field(name, value)?;
        if name == "plant" {
            self.x0 = self.plant.default_x0();
            self.plant_parameters = PlantParameters::of(self.plant);
        }
        Ok(())
    }

    /// Makes this the configuration of the plant `declared` (issue 47, `docs/expressions.md`):
    /// `plant` becomes the registered size of its dimension (`"declared-<n>"`), `x0` its
    /// declared initial state and its parameters, at their defaults, configuration fields by
    /// their declared names. Not yet validated.
    ///
    /// A parameter may not be named as a configuration field (`dt`, `k_e`, ...) or as one of
    /// the derived keys `steps`, `parameter_count` and `dimension`.
    pub fn declare(&mut self, declared: crate::plant::expression::Declared) -> Result<()> {
        for parameter in &declared.declaration().parameters {
            let name = parameter.name.as_str();
            if Self::FIELDS.iter().any(|f| f.name == name) || DERIVED_KEYS.contains(&name) {
                return Err(EngineError::UnknownName {
                    field: "parameter name",
                    value: name.to_owned(),
                    allowed:
                        "a name that is not a configuration field (dt, k_e, ...) nor steps, parameter_count, dimension"
                            .into(),
                });
            }
        }
        self.plant = PlantKind::declared(declared.system().dimension())?;
        self.x0 = declared.declaration().x0.clone();
        self.plant_parameters = PlantParameters::Declared(crate::plant::expression::DeclaredParameters::new(declared));
        Ok(())
    }

    /// The action of a whole run (its `run_action` block).
    pub fn action(&self) -> Action {
        self.run_action.action()
    }

    /// Sets the action of a whole run.
    pub fn set_action(&mut self, action: &Action) {
        self.run_action = RunAction::of(action);
    }

    /// The plant's dimension `n`.
    pub fn dimension(&self) -> usize {
        self.plant.dimension()
    }

    /// The network's shape: input and output of the plant's dimension.
    pub fn network_shape(&self) -> NetworkShape {
        let n = self.dimension();
        NetworkShape {
            input: n,
            hidden_layers: self.network.hidden_layers,
            width: self.network.width,
            output: n,
            activation: self.network.activation,
        }
    }

    /// The robust modifications of the update law (`docs/model.md`, section 8).
    pub fn modifications(&self) -> crate::robust::Modifications {
        crate::robust::Modifications::new(self.robust.anti_windup, self.robust.dead_zone, self.robust.e_modification)
    }

    /// Boundary-layer width `eps = eps_rel theta_bar^2`.
    pub fn eps(&self) -> f64 {
        self.law.eps_rel * self.law.theta_bar * self.law.theta_bar
    }

    /// `r = sqrt(theta_bar^2 + eps)`, the radius `theta` never leaves.
    pub fn weight_radius(&self) -> f64 {
        (self.law.theta_bar * self.law.theta_bar + self.eps()).sqrt()
    }

    /// Number of parameters `p`.
    pub fn parameter_count(&self) -> usize {
        self.network_shape().parameter_count()
    }

    /// Number of Euler-Maruyama steps of a whole run.
    pub fn steps(&self) -> usize {
        let n = (self.numerics.t_f / self.numerics.dt).round() as usize;
        if self.numerics.published_step_count {
            n.saturating_sub(1)
        } else {
            n
        }
    }

    /// Checks every field against its row of the table, then the conditions between fields.
    pub fn validate(&self) -> Result<()> {
        self.check_fields()?;
        self.network_shape().validate()?;
        let steps = (self.numerics.t_f / self.numerics.dt).round();
        if steps > 1e12 {
            return Err(EngineError::OutOfRange {
                field: "t_f",
                value: self.numerics.t_f,
                allowed: format!("at most 1e12 steps of dt = {}", self.numerics.dt),
            });
        }
        if self.steps() == 0 {
            return Err(EngineError::OutOfRange {
                field: "t_f",
                value: self.numerics.t_f,
                allowed: format!("at least one step of dt = {}", self.numerics.dt),
            });
        }
        self.check_initial_state(&self.x0)?;
        let (low, high) = self.metrics.off_trajectory_box;
        crate::error::check_range("off_trajectory_box.low", low, -1e6, 1e6)?;
        crate::error::check_range("off_trajectory_box.high", high, low, 1e6)?;
        if let Some(update) = self.metrics.off_trajectory_after_update {
            if update > self.steps() {
                return Err(EngineError::CountOutOfRange {
                    field: "off_trajectory_after_update",
                    value: update,
                    allowed: format!("[0, {}] (the run's step count)", self.steps()),
                });
            }
        }
        if self.numerics.adaptive_substeps > 0 && self.law.feedforward == Feedforward::Integrated {
            return Err(EngineError::CountOutOfRange {
                field: "adaptive_substeps",
                value: self.numerics.adaptive_substeps,
                allowed: "0 with feedforward = \"integrated\" (the published code's loop keeps its fixed step)".into(),
            });
        }
        if self.numerics.adaptive_substeps > 0 && self.modifications().augmented() {
            return Err(EngineError::CountOutOfRange {
                field: "adaptive_substeps",
                value: self.numerics.adaptive_substeps,
                allowed:
                    "0 with anti_windup = \"augmented\" (the augmented error's filter is stepped with the fixed step)"
                        .into(),
            });
        }
        if !self.plant_parameters.are_for(self.plant) {
            // Only a decoded configuration can get here: `set` keeps the two together.
            return Err(EngineError::BadSnapshot {
                reason: format!(
                    "the plant parameters {:?} are not those of plant {:?}",
                    self.plant_parameters,
                    self.plant.name()
                ),
            });
        }
        if let PlantParameters::Declared(declared) = &self.plant_parameters {
            declared.check_run(self.dimension(), self.numerics.math_library, &self.x0)?;
            declared.check_change_field(&self.scenario.change.change_field)?;
        }
        self.scenario.validate(self.plant)?;
        self.check_scenario_against_the_other_blocks()
    }

    /// Checks an initial state `x0` for this configuration (the configured one, or one given
    /// at a reset): the plant's length, finite, and `|x0| <= state_bound`.
    pub fn check_initial_state(&self, x0: &[f64]) -> Result<()> {
        crate::error::check_length("x0", x0, self.dimension())?;
        check_finite("x0", x0)?;
        let norm = x0.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > self.numerics.state_bound {
            return Err(EngineError::OutOfRange {
                field: "x0",
                value: norm,
                allowed: format!("|x0| <= state_bound = {}", self.numerics.state_bound),
            });
        }
        Ok(())
    }

    /// What the scenario's hooks need from the run's numerics.
    pub fn scenario_numerics(&self) -> crate::scenario::Numerics {
        crate::scenario::Numerics { dt: self.numerics.dt, math: self.numerics.math_library }
    }

    /// The scenario's conditions on the other blocks: drawn initial states inside the state
    /// bound, and a switching reference only with the analytic feed-forward.
    fn check_scenario_against_the_other_blocks(&self) -> Result<()> {
        let n = self.dimension() as f64;
        let reach = self.x0.iter().map(|v| v * v).sum::<f64>().sqrt() + self.scenario.initial.x0_spread * n.sqrt();
        if reach > self.numerics.state_bound {
            return Err(EngineError::OutOfRange {
                field: "x0_spread",
                value: self.scenario.initial.x0_spread,
                allowed: format!("|x0| + x0_spread sqrt(n) <= state_bound = {}", self.numerics.state_bound),
            });
        }
        let switching = &self.scenario.switching;
        if switching.reference_switch_rate > 0.0 && self.law.feedforward == Feedforward::Integrated {
            return Err(EngineError::OutOfRange {
                field: "reference_switch_rate",
                value: switching.reference_switch_rate,
                allowed: "0 with feedforward = \"integrated\" (switching needs the analytic reference)".into(),
            });
        }
        Ok(())
    }
}

/// The run's configuration is where its plant reads its parameters.
impl PlantConfig for Config {
    fn plant(&self) -> PlantKind {
        self.plant
    }

    fn parameter(&self, name: &str) -> f64 {
        self.plant_parameters.real(name)
    }

    fn math_library(&self) -> MathLibrary {
        self.numerics.math_library
    }

    fn declared(&self) -> Option<&crate::plant::expression::Declared> {
        match &self.plant_parameters {
            PlantParameters::Declared(declared) => declared.declared.as_ref(),
            _ => None,
        }
    }

    fn horizon(&self) -> f64 {
        self.numerics.t_f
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
        assert_eq!(Config::paper().parameter_count(), 995);
    }

    #[test]
    fn bad_fields_are_named() {
        // The paper preset with one field set by its flat name (the check names the field).
        let with = |field: &str, value: Value| {
            let mut config = Config::paper();
            config.set(field, value).unwrap();
            (config, field.to_owned())
        };
        let cases: Vec<(Config, String)> = vec![
            with("dt", Value::Real(-1.0)),
            with("k_e", Value::Real(f64::NAN)),
            with("sigma", Value::Real(-0.1)),
            with("theta_bar", Value::Real(0.0)),
            with("x0", Value::Reals(vec![f64::INFINITY, 0.0, 0.0, 0.0, 0.0])),
            with("x0", Value::Reals(vec![0.0; 3])),
            with("width", Value::Count(0)),
            with("c0", Value::Real(-1.0)),
            with("paper_b3", Value::Real(-1.0)),
        ];
        for (config, field) in cases {
            let message = config.validate().unwrap_err().to_string();
            assert!(message.starts_with(&field), "{field}: {message}");
        }
    }

    #[test]
    fn the_plant_parameters_are_the_configured_plants_variant() {
        let mut config = Config::paper();
        // Another plant's field reads as its table value and is refused on set, before any change.
        assert_eq!(config.get("lorenz_rho"), Some(Value::Real(28.0)));
        let refused = config.set("lorenz_rho", Value::Real(35.0)).unwrap_err();
        assert!(matches!(
            refused,
            EngineError::Inapplicable { field: "lorenz_rho", applies_to: "lorenz", configured: "paper" }
        ));
        assert!(refused.to_string().starts_with("lorenz_rho"), "{refused}");
        assert_eq!(config, Config::paper());
        config.set("paper_a1", Value::Real(3.0)).unwrap();
        assert_eq!(
            config.plant_parameters,
            PlantParameters::Paper(crate::plant::paper::PaperParameters { paper_a1: 3.0, ..Default::default() })
        );
        // Setting the plant resets its parameters (and x0) to that plant's table values.
        config.set("plant", Value::Name("vdp-ring-6".into())).unwrap();
        assert!(matches!(config.plant_parameters, PlantParameters::VdpRing(_)));
        assert_eq!(config.get("paper_a1"), Some(Value::Real(5.0)));
        config.set("vdp_mu", Value::Real(0.5)).unwrap();
        config.set("plant", Value::Name("vdp-ring-4".into())).unwrap();
        assert_eq!(config.get("vdp_mu"), Some(Value::Real(1.0)));
        assert!(config.validate().is_ok());
        // A decoded configuration whose parameters are another plant's is refused.
        let mismatched = Config { plant_parameters: PlantParameters::default(), ..config };
        assert!(matches!(mismatched.validate(), Err(EngineError::BadSnapshot { .. })));
    }

    #[test]
    fn fields_by_name_round_trip_and_refuse_the_wrong_type() {
        let mut config = Config::paper();
        for info in Config::FIELDS {
            let value = config.get(info.name).expect("a listed field");
            config.set(info.name, value.clone()).unwrap();
            assert_eq!(config.get(info.name), Some(value));
        }
        assert_eq!(config, Config::paper());
        assert!(matches!(config.set("dt", Value::Name("x".into())), Err(EngineError::WrongType { field: "dt", .. })));
        assert!(matches!(config.set("nope", Value::Real(1.0)), Err(EngineError::UnknownName { .. })));
        config.set("plant", Value::Name("lorenz".into())).unwrap();
        assert_eq!(config.x0, vec![0.5, 5.5, 25.5]);
        config.set("lorenz_rho", Value::Real(35.0)).unwrap();
        assert!(config.validate().is_ok());
        assert_eq!(config.network_shape().input, 3);
        assert_eq!(config.parameter_count(), 4 * 10 + 8 * 110 + 11 * 3);
    }
}
