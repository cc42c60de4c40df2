//! Snapshots of a run: everything that evolves (the rest is derived from the configuration),
//! serialised with postcard, and restored only after every part has been checked.

use super::closed_loop::Evolving;
use super::{ClosedLoop, InitialWeights};
use crate::codec::{seal, unseal};
use crate::config::Config;
use crate::error::{check_finite, check_length, EngineError, Result};
use crate::plant::{Plant, Reference, Vector};
use crate::randomness::{Generator, WienerGenerator};
use crate::report::{Divergence, Totals};
use crate::scenario::Scenario;

/// Format version of a snapshot; bumped whenever the layout changes.
pub const SNAPSHOT_VERSION: u32 = 14;

/// Everything that evolves in a run, in the form a snapshot serialises. The configuration
/// carries the plant's parameters (its variant of `PlantParameters`); the vectors have the plant's dimension.
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct Snapshot {
    version: u32,
    pub(super) config: Config,
    step: usize,
    x: Vec<f64>,
    x_desired_integrated: Vec<f64>,
    previous_u: Option<Vec<f64>>,
    theta: Vec<f64>,
    theta_sq: f64,
    noise: WienerGenerator,
    bridge: Generator,
    divergence: Option<Divergence>,
    totals: Totals,
    off_trajectory_weights: Option<Vec<f64>>,
    off_trajectory_taken: bool,
    scenario: Scenario,
    /// `e_D` of the augmented-error anti-windup.
    augmented_error: Vec<f64>,
}

fn bad(reason: String) -> EngineError {
    EngineError::BadSnapshot { reason }
}

/// Decodes snapshot bytes and checks the format version and the configuration.
pub(super) fn decode(bytes: &[u8]) -> Result<Snapshot> {
    let snapshot: Snapshot = postcard::from_bytes(unseal(bytes)?).map_err(|e| bad(format!("cannot decode ({e})")))?;
    if snapshot.version != SNAPSHOT_VERSION {
        return Err(bad(format!("version {} (this engine reads {SNAPSHOT_VERSION})", snapshot.version)));
    }
    snapshot.config.validate()?;
    Ok(snapshot)
}

impl<const N: usize, P: Plant<N>, R: Reference<N>> ClosedLoop<N, P, R> {
    /// The run as snapshot bytes.
    pub(super) fn to_snapshot(&self) -> Vec<u8> {
        let state = self.evolving();
        let snapshot = Snapshot {
            version: SNAPSHOT_VERSION,
            config: self.config().clone(),
            step: state.step,
            x: state.x.as_slice().to_vec(),
            x_desired_integrated: state.x_desired_integrated.as_slice().to_vec(),
            previous_u: state.previous_u.map(|u| u.as_slice().to_vec()),
            theta: self.weights().to_vec(),
            theta_sq: state.theta_sq,
            noise: state.noise,
            bridge: state.bridge,
            divergence: state.divergence,
            totals: state.totals,
            off_trajectory_weights: state.off_trajectory_weights,
            off_trajectory_taken: state.off_trajectory_taken,
            scenario: state.scenario,
            augmented_error: state.augmented_error.as_slice().to_vec(),
        };
        seal(postcard::to_allocvec(&snapshot).expect("serialising plain data into a Vec cannot fail"))
    }

    /// The run a decoded snapshot describes (sizes, finiteness and step range checked).
    pub(super) fn restore(s: Snapshot) -> Result<Self> {
        let vector = |field: &'static str, v: &[f64]| -> Result<Vector<N>> {
            check_length(field, v, N)?;
            check_finite(field, v)?;
            Ok(Vector::<N>::from_column_slice(v))
        };
        let x = vector("x", &s.x)?;
        let x_desired_integrated = vector("x_desired_integrated", &s.x_desired_integrated)?;
        let previous_u = s.previous_u.as_deref().map(|u| vector("previous_u", u)).transpose()?;
        let augmented_error = vector("augmented_error", &s.augmented_error)?;
        let scenario = s.scenario;
        if !scenario.fits(N) {
            return Err(bad("the scenario's vectors do not match the plant's dimension or are not finite".into()));
        }
        let mut run = Self::new(s.config, 0, InitialWeights::Explicit(s.theta), Some(&s.x))?;
        if s.step > run.total_steps() {
            return Err(bad(format!("step {} beyond the run's {} steps", s.step, run.total_steps())));
        }
        let p = run.parameter_count();
        if let Some(w) = &s.off_trajectory_weights {
            check_length("off_trajectory_weights", w, p)?;
            check_finite("off_trajectory_weights", w)?;
        }
        if run.has_off_trajectory_buffer() != s.off_trajectory_weights.is_some() {
            return Err(bad("off-trajectory buffer does not match the configuration".into()));
        }
        if !s.theta_sq.is_finite() {
            return Err(bad(format!("theta_sq = {} is not finite", s.theta_sq)));
        }
        let noise_stream = run.config().numerics.noise_stream;
        if s.noise.kind() != noise_stream {
            return Err(bad(format!(
                "a {:?} noise generator under noise_stream = \"{}\"",
                s.noise.kind(),
                noise_stream.name()
            )));
        }
        run.resume(Evolving {
            step: s.step,
            x,
            x_desired_integrated,
            previous_u,
            theta_sq: s.theta_sq,
            noise: s.noise,
            bridge: s.bridge,
            divergence: s.divergence,
            totals: s.totals,
            off_trajectory_weights: s.off_trajectory_weights,
            off_trajectory_taken: s.off_trajectory_taken,
            scenario,
            augmented_error,
        });
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Case;
    use crate::plant::paper::{PaperPlant, PaperReference};
    use crate::robust::AntiWindup;
    use std::sync::atomic::AtomicBool;

    /// The augmented error's filter state `e_D` survives a snapshot: nonzero after a saturated
    /// transient, and the restored run holds the same bits.
    #[test]
    fn the_augmented_error_is_part_of_the_snapshot() {
        let mut config = {
            let mut changed = Config::paper();
            changed.numerics.t_f = 0.1;
            changed.robust.anti_windup = AntiWindup::Augmented;
            changed
        };
        config.scenario.saturation.u_max = 150.0;
        let mut run =
            ClosedLoop::<5, PaperPlant, PaperReference>::new(config, 1, InitialWeights::Kaiming, None).unwrap();
        let interval = run.advance(300, &Case::S2.action(0.3), None, &mut (), &AtomicBool::new(false)).unwrap();
        assert!(interval.totals.saturated_steps > 0);
        assert!(run.evolving().augmented_error.norm() > 0.0);
        let restored =
            ClosedLoop::<5, PaperPlant, PaperReference>::restore(decode(&run.to_snapshot()).unwrap()).unwrap();
        assert_eq!(restored.evolving().augmented_error, run.evolving().augmented_error);
    }
}
