//! Switching references (`docs/model.md`, section 6): at Poisson times the reference's amplitude
//! and frequency factors are drawn anew, `x_d(t) = A r(phi(t))` with `phi' = w`, the phase
//! continuous and `x_d'(t) = A w r'(phi(t))` analytic.

use super::{next_event, uniform, Ingredient, Numerics};
use crate::error::Result;
use crate::fields::define_blocks;
use crate::plant::{Plant, PlantConfig, PlantKind, Reference, Vector};
use crate::randomness::{Generator, StreamId};
use crate::robust::terms::{Loop, Term, Terms};

/// The ingredient's rows of the configuration table (see [`crate::scenario_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! switching_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            @scenario switching: SwitchingReference, SwitchingReferenceConfig {
                reference_switch_rate: f64 = 0.0, $crate::fields::Check::Range(0.0, 1e6),
                    "Switching reference: switches per second (Poisson); each draws the amplitude and frequency factors of x_d(t) = A r(phi(t)), phi' = w, with the phase continuous.";
                reference_amplitude_range: (f64, f64) = (1.0, 1.0), $crate::fields::Check::Any, "Switching reference: the range of the amplitude factor A.";
                reference_frequency_range: (f64, f64) = (1.0, 1.0), $crate::fields::Check::Any, "Switching reference: the range of the frequency factor w.";
            }
        } $($rest)* }
    };
}

crate::switching_fields! { define_blocks {} }

/// The switching reference's state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SwitchingReference {
    /// The current amplitude factor `A`.
    pub amplitude: f64,
    /// The current frequency factor `w`.
    pub frequency: f64,
    /// The phase at the last switch and the time of that switch (s).
    pub phase: (f64, f64),
    /// When the reference next switches (s).
    pub next_switch: f64,
    /// The switches' stream: their times and factors.
    pub stream: Generator,
}

/// The switches' times and factors.
const STREAM: StreamId = StreamId(7);

impl SwitchingReference {
    /// The phase `phi(t) = phase_at_switch + w (t - time_at_switch)`.
    #[inline]
    pub fn phase_at(&self, t: f64) -> f64 {
        let (phase, since) = self.phase;
        phase + self.frequency * (t - since)
    }
}

impl Ingredient for SwitchingReference {
    type Config = SwitchingReferenceConfig;
    const NAME: &'static str = "reference_switches";
    const STREAMS: &'static [StreamId] = &[STREAM];

    fn is_active(config: &Self::Config) -> bool {
        config.reference_switch_rate > 0.0
    }

    fn validate(config: &Self::Config, _plant: PlantKind) -> Result<()> {
        let (a_low, a_high) = config.reference_amplitude_range;
        crate::error::check_range("reference_amplitude_range.low", a_low, 0.0, 1e3)?;
        crate::error::check_range("reference_amplitude_range.high", a_high, a_low, 1e3)?;
        let (w_low, w_high) = config.reference_frequency_range;
        crate::error::check_range("reference_frequency_range.low", w_low, 0.0, 1e3)?;
        crate::error::check_range("reference_frequency_range.high", w_high, w_low, 1e3)?;
        // Before its first switch the reference runs at A = w = 1 (`new`), so a switching
        // reference's ranges must hold 1 (the certificate's x_d_bar takes A <= high).
        if config.reference_switch_rate > 0.0 {
            for (field, (low, high)) in [
                ("reference_amplitude_range", config.reference_amplitude_range),
                ("reference_frequency_range", config.reference_frequency_range),
            ] {
                if !(low <= 1.0 && 1.0 <= high) {
                    return Err(crate::error::EngineError::OutOfRange {
                        field,
                        value: if low > 1.0 { low } else { high },
                        allowed: "a range [low, high] with low <= 1 <= high while reference_switch_rate > 0 (the reference starts at factor 1 before its first switch)".into(),
                    });
                }
            }
        }
        Ok(())
    }

    fn new(config: &Self::Config, numerics: Numerics, _plant: &impl PlantConfig, seed: u64, _n: usize) -> Self {
        let mut stream = STREAM.generator(seed);
        let next_switch = next_event(&mut stream, 0.0, config.reference_switch_rate, numerics.math);
        Self { amplitude: 1.0, frequency: 1.0, phase: (0.0, 0.0), next_switch, stream }
    }

    /// `(A r(phi(t)), A w r'(phi(t)))`.
    #[inline]
    fn reference<const N: usize, R: Reference<N>>(&self, reference: &R, t: f64) -> Option<(Vector<N>, Vector<N>)> {
        let phi = self.phase_at(t);
        let a = self.amplitude;
        let (position, velocity) = reference.position_and_velocity(phi);
        Some((position * a, velocity * (a * self.frequency)))
    }

    fn advance<const N: usize, P: Plant<N>, R: Reference<N>>(
        &mut self,
        config: &Self::Config,
        numerics: Numerics,
        _plant_config: &impl PlantConfig,
        t_next: f64,
        _world: (&mut P, &mut R),
    ) {
        if t_next >= self.next_switch {
            let phase = self.phase_at(t_next);
            self.amplitude = uniform(&mut self.stream, config.reference_amplitude_range);
            self.frequency = uniform(&mut self.stream, config.reference_frequency_range);
            self.phase = (phase, t_next);
            self.next_switch = next_event(&mut self.stream, t_next, config.reference_switch_rate, numerics.math);
        }
    }
}

/// The switches' term (`docs/model.md`, section 8.4): at a switch `x_d` jumps by at most
/// `|high - low| x_d_bar / high` (`x_d_bar` with the largest amplitude), a cross term
/// `lambda jump |e|` and `lambda jump^2 / 2`.
impl Term for SwitchingReference {
    type Block = SwitchingReferenceConfig;
    const NAME: &'static str = <Self as Ingredient>::NAME;

    fn is_active(block: &Self::Block, _constants: &Loop) -> bool {
        <Self as Ingredient>::is_active(block)
    }

    fn add(block: &Self::Block, constants: &Loop, _covered: bool, terms: &mut Terms) {
        let (low, high) = block.reference_amplitude_range;
        let jump = (high - low).abs() * constants.reference_bound / high.max(f64::MIN_POSITIVE);
        terms.e_cross += block.reference_switch_rate * jump;
        terms.constant += 0.5 * block.reference_switch_rate * jump * jump;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A switching reference starts at factor 1, so its ranges must hold 1; without switching
    /// the ranges are unused and anything valid passes.
    #[test]
    fn the_ranges_of_a_switching_reference_hold_its_first_factor() {
        let config = |rate: f64, amplitude: (f64, f64), frequency: (f64, f64)| SwitchingReferenceConfig {
            reference_switch_rate: rate,
            reference_amplitude_range: amplitude,
            reference_frequency_range: frequency,
        };
        let check = |c| SwitchingReference::validate(&c, PlantKind::Paper);
        assert!(check(config(0.2, (0.5, 1.5), (0.5, 2.0))).is_ok());
        assert!(check(config(0.0, (2.0, 3.0), (1.0, 1.0))).is_ok());
        let error = check(config(0.2, (2.0, 3.0), (1.0, 1.0))).unwrap_err().to_string();
        assert!(error.contains("reference_amplitude_range") && error.contains("low <= 1 <= high"), "{error}");
        let error = check(config(0.2, (0.5, 1.5), (0.2, 0.5))).unwrap_err().to_string();
        assert!(error.contains("reference_frequency_range"), "{error}");
    }
}
