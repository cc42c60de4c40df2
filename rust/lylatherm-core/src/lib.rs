//! # lylatherm-core
//!
//! A pure-Rust engine for the LyLA-Therm adaptive controller: the paper's five-dimensional plant
//! under a Lyapunov-based deep-network controller whose weights follow the Langevin-type update
//! law eq. (Developed Lb-ThNN), stepped by Euler-Maruyama exactly as `SPEC.md` defines it.
//!
//! - [`plant`]: `f(x)`, `x_d(t)`, `x_d'(t)`.
//! - [`network`]: the Lb-DNN of eq. (DNN), `Phi'^T e` by one reverse pass, the Jacobian.
//! - [`kernels`]: its inner loops at the paper's layer sizes, in explicit two-lane SIMD.
//! - [`law`]: the temperature-law family and the actions (`kT`, law coefficients).
//! - [`projection`]: Krstic projection with boundary layer, the published radial shrink.
//! - [`config`]: every gain and convention, the "paper" and "published-code" presets.
//! - [`simulation`]: the stepper ([`Simulation::advance`]).
//! - [`batch`]: many steppable runs advanced together across threads.
//! - [`run`]: whole runs with metrics and recordings, batches across threads.
//! - [`certificate`]: the gain-condition and discrete-step margins, admissible `kT`.
//! - [`randomness`]: the fixed, documented generators.

pub mod batch;
pub mod certificate;
pub mod config;
pub mod error;
pub mod kernels;
pub mod law;
pub mod network;
pub mod plant;
pub mod projection;
pub mod randomness;
pub mod run;
pub mod simulation;

pub use batch::SimulationBatch;
pub use certificate::{certify, Certificate};
pub use config::{Config, Feedforward, Preset};
pub use error::{EngineError, Result};
pub use law::{Action, Case, TemperatureLaw};
pub use network::{Activation, Network, NetworkShape};
pub use projection::ProjectionKind;
pub use run::{run, run_batch, RunMetrics, RunResult, RunSpec};
pub use simulation::{Divergence, DivergenceReason, InitialWeights, Simulation};
