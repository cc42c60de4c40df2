//! # lylatherm-core
//!
//! A pure-Rust engine for the LyLA-Therm adaptive controller: a plant under a Lyapunov-based
//! deep-network controller whose weights follow the Langevin-type update law eq. (Developed
//! Lb-ThNN), stepped by Euler-Maruyama exactly as `docs/model.md` describes it.
//!
//! - [`error`]: the one error type, [`EngineError`], each variant naming the offending field.
//! - [`math`]: the elementary functions (`sin`, `exp`, `tanh`, ...), the platform's libm or a
//!   portable one (`math_library`).
//! - [`plant`]: the [`plant::Plant`] and [`plant::Reference`] traits; the paper's plant and
//!   trajectory, and the Lorenz system.
//! - [`network`]: the Lb-DNN of eq. (DNN), `Phi'^T e` by one reverse pass, the Jacobian.
//! - [`kernels`]: its inner loops at the paper's layer sizes, in explicit two-lane SIMD.
//! - [`law`]: the temperature-law family and the actions (`kT`, law coefficients).
//! - [`numerics`]: the `numerics` block: the step `dt`, the run's length, the Wiener
//!   increments' generator, the math library, the divergence bound.
//! - [`update_law`]: the `law` block: the update law's gains and conventions (eq. controller,
//!   eq. Developed Lb-ThNN).
//! - [`projection`]: Krstic projection with boundary layer, the published radial shrink.
//! - [`fields`], [`config`]: every field in one table, the "paper" and "published-code" presets.
//! - [`simulation`]: the stepper ([`Simulation::advance`]).
//! - [`codec`]: the sealed (checksummed) bytes of snapshots.
//! - [`report`]: what the stepper produces: interval sums, divergence, step records.
//! - [`shield`]: the shield, the certificate's margins and the per-interval report
//!   ([`Shield::advance`]).
//! - [`batch`]: many steppable runs advanced together across threads.
//! - [`run`]: whole runs with metrics and recordings, batches across threads.
//! - [`certificate`]: the gain-condition and discrete-step margins, admissible `kT`.
//! - [`randomness`]: the fixed, documented generators; the lanes stream's vector kernels.
//! - [`cpu`]: which vector instructions run (every level gives the same bits).
//! - [`scenario`]: sensor noise, actuator limits, disturbances, plant changes, switching
//!   references, random initial conditions.
//! - [`robust`]: anti-windup, the dead zone and the e-modification of the update law.
//! - [`published`]: the published initial weights the crate ships.
//! - [`expression`]: the expression language of plants declared without Rust: parser, tape,
//!   derivative of the reference, interval bounds.

pub mod batch;
pub mod certificate;
pub mod codec;
pub mod config;
pub mod cpu;
pub mod error;
pub mod expression;
pub mod fields;
pub mod kernels;
pub mod law;
pub mod math;
pub mod network;
pub mod numerics;
pub mod plant;
pub mod projection;
pub mod published;
pub mod randomness;
pub mod report;
pub mod robust;
pub mod run;
pub mod scenario;
pub mod shield;
pub mod simulation;
pub mod update_law;

pub use batch::SimulationBatch;
pub use certificate::{certify, Certificate};
pub use config::{Config, Preset};
pub use error::{EngineError, Result};
pub use law::{Action, Case, TemperatureLaw};
pub use network::{Activation, Network, NetworkShape};
pub use plant::PlantKind;
pub use projection::ProjectionKind;
pub use report::{Divergence, DivergenceReason};
pub use run::{run, run_batch, RunMetrics, RunResult, RunSpec};
pub use shield::{IntervalReport, Shield};
pub use simulation::{InitialWeights, Simulation};
pub use update_law::Feedforward;
