//! The environment's per-interval report, for one run (`IntervalReport`, scalars) and for a
//! batch (`BatchReport`, one array entry per slot). Both classes are generated from the one
//! table below, so their fields cannot drift apart: code written against a report's
//! attributes (the Python task's reward and observation) works on either.

use crate::run::{divergence, PyDivergence};
use lylatherm_core::certificate::Level;
use lylatherm_core::report::Totals;
use lylatherm_core::shield::{IntervalReport, Margins};
use lylatherm_core::{Action, Simulation};
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;

/// The state of a run's scenario ingredients after an interval.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScenarioRow {
    /// `|d|`, the disturbance's size.
    pub disturbance_norm: f64,
    /// The changing plant parameter's value (NaN when none changes).
    pub plant_parameter: f64,
    /// The reference's amplitude factor.
    pub reference_amplitude: f64,
    /// The reference's frequency factor.
    pub reference_frequency: f64,
}

impl ScenarioRow {
    fn of(run: &Simulation) -> Self {
        let s = run.scenario();
        let (reference_amplitude, reference_frequency) = s.reference_factors();
        Self {
            disturbance_norm: s.disturbance_norm(),
            plant_parameter: s.plant_parameter(),
            reference_amplitude,
            reference_frequency,
        }
    }
}

/// One interval of one run: the core's report and the run's state after it.
#[derive(Debug, Clone)]
pub struct ReportRow {
    /// Whether the run was stepped (false for the slots a batch left alone).
    pub stepped: bool,
    /// The core's report (zeros and NaN margins when not stepped).
    pub report: IntervalReport,
    /// `t` after the interval (s).
    pub time: f64,
    /// `|theta|` after the interval.
    pub theta_norm: f64,
    /// The scenario ingredients after the interval.
    pub scenario: ScenarioRow,
    /// The run's sums since its start (the episode so far).
    pub episode: Totals,
}

impl ReportRow {
    /// The row of a stepped run.
    pub fn new(report: IntervalReport, run: &Simulation) -> Self {
        Self {
            stepped: true,
            report,
            time: run.time(),
            theta_norm: run.weight_norm(),
            scenario: ScenarioRow::of(run),
            episode: *run.totals(),
        }
    }

    /// The row of a slot the batch did not step (its current time and weight norm, if any).
    pub fn idle(run: Option<&Simulation>) -> Self {
        let nan = f64::NAN;
        let report = IntervalReport {
            k_t_requested: 0.0,
            action: Action::default(),
            shielded: false,
            margins: Margins {
                gain_margin: nan,
                step_margin: nan,
                step_margin_measured: nan,
                admissible: false,
                covered: false,
                ultimate_error_bound: nan,
                level: Level::Inadmissible,
            },
            totals: Totals::default(),
            divergence: None,
            finished: false,
        };
        Self {
            stepped: false,
            report,
            time: run.map_or(0.0, |r| r.time()),
            theta_norm: run.map_or(0.0, |r| r.weight_norm()),
            scenario: run.map(ScenarioRow::of).unwrap_or_default(),
            episode: run.map(|r| *r.totals()).unwrap_or_default(),
        }
    }
}

/// The Python annotations of a report column type: as a scalar, and as a batch array.
pub trait Column: numpy::Element + Copy + for<'py> IntoPyObject<'py> {
    /// `float`, `int` or `bool`.
    const SCALAR: &'static str;
    /// The NumPy array annotation.
    const ARRAY: &'static str;
}

impl Column for f64 {
    const SCALAR: &'static str = "float";
    const ARRAY: &'static str = "npt.NDArray[np.float64]";
}

impl Column for bool {
    const SCALAR: &'static str = "bool";
    const ARRAY: &'static str = "npt.NDArray[np.bool_]";
}

impl Column for i64 {
    const SCALAR: &'static str = "int";
    const ARRAY: &'static str = "npt.NDArray[np.int64]";
}

/// The report's fields: `name: type = |row| value, meaning`. Both report classes come from it.
macro_rules! report_fields {
    ($callback:ident) => {
        $callback! {
            time: f64 = |r| r.time, "Simulated time t at the end of the interval (s).";
            theta_norm: f64 = |r| r.theta_norm, "|theta| at the end of the interval.";
            k_t_requested: f64 = |r| r.report.k_t_requested, "The kT that was asked for.";
            k_t: f64 = |r| r.report.action.k_t, "The kT that acted (after the shield).";
            c0: f64 = |r| r.report.action.law.c0, "The law coefficient c0 that acted.";
            cx: f64 = |r| r.report.action.law.cx, "The law coefficient cx that acted.";
            ctheta: f64 = |r| r.report.action.law.ctheta, "The law coefficient ctheta that acted.";
            ce: f64 = |r| r.report.action.law.ce, "The law coefficient ce that acted.";
            shielded: bool = |r| r.report.shielded, "Whether the shield lowered kT.";
            gain_margin: f64 = |r| r.report.margins.gain_margin, "b0 - b2 of the gain condition for the applied action (holds when > 0).";
            step_margin: f64 = |r| r.report.margins.step_margin, "1 - dt g with the law coefficient at its a-priori bound (holds when > 0).";
            step_margin_measured: f64 = |r| r.report.margins.step_margin_measured, "1 - dt g with the largest law coefficient measured over the interval.";
            admissible: bool = |r| r.report.margins.admissible, "Both a-priori conditions hold: the applied action is in the shield's admissible set (the necessary part of the gain condition; no guarantee by itself).";
            certificate_level: i64 = |r| r.report.margins.level.code(), "Which level of the theorem holds for the applied action: 0 inadmissible, 1 necessary-only (nothing is guaranteed), 2 certified (docs/model.md section 3.2).";
            steps: i64 = |r| r.report.totals.steps as i64, "Inner steps committed in the interval.";
            finished: bool = |r| r.report.finished, "The run has reached t_f.";
            diverged: bool = |r| r.report.divergence.is_some(), "The run diverged in this interval.";
            divergence_step: i64 = |r| r.report.divergence.map_or(-1, |d| d.step as i64), "The inner step at which it diverged (-1 when it did not).";
            divergence_time: f64 = |r| r.report.divergence.map_or(f64::NAN, |d| d.time), "The time at which it diverged (NaN when it did not).";
            sum_e_sq: f64 = |r| r.report.totals.sum_e_sq, "sum_k |e_k|^2 over the interval.";
            sum_f_sq: f64 = |r| r.report.totals.sum_f_sq, "sum_k |f(x_k) - Phi(x_k, theta_k)|^2.";
            sum_u_sq: f64 = |r| r.report.totals.sum_u_sq, "sum_k |u_k|^2 (control effort).";
            sum_du_sq: f64 = |r| r.report.totals.sum_du_sq, "sum_k |u_k - u_(k-1)|^2 (chatter).";
            sum_temperature: f64 = |r| r.report.totals.sum_temperature, "sum_k T_k.";
            max_temperature: f64 = |r| r.report.totals.max_temperature, "max_k T_k (0 when no step was committed).";
            max_law_coefficient: f64 = |r| r.report.totals.max_law_coefficient, "max_k c_k, the measured law coefficient.";
            projected_steps: i64 = |r| r.report.totals.projected_steps as i64, "Steps in which a projection acted.";
            clamps: i64 = |r| r.report.totals.clamps as i64, "Post-step clamps.";
            split_steps: i64 = |r| r.report.totals.split_steps as i64, "Inner steps the adaptive step split into sub-steps.";
            substeps: i64 = |r| r.report.totals.substeps as i64, "Sub-steps taken by the split steps.";
            max_theta_norm: f64 = |r| r.report.totals.max_theta_norm, "max |theta| over the interval.";
            max_e_norm: f64 = |r| r.report.totals.max_e_norm, "max |e| (the true error) over the interval's steps.";
            max_f_norm: f64 = |r| r.report.totals.max_f_norm, "max |f - Phi| over the interval's steps.";
            covered: bool = |r| r.report.margins.covered, "The extended certificate covers every active scenario ingredient and modification (docs/model.md section 8.4).";
            ultimate_error_bound: f64 = |r| r.report.margins.ultimate_error_bound, "sqrt(2 alpha2 b1_known / b2): the extended certificate's ultimate bound of |e| is at least this.";
            saturated_fraction: f64 = |r| r.report.totals.mean(r.report.totals.saturated_steps as f64), "Fraction of the interval's steps in which the actuator limit cut u.";
            disturbance_norm: f64 = |r| r.scenario.disturbance_norm, "|d|, the plant disturbance at the end of the interval.";
            plant_parameter: f64 = |r| r.scenario.plant_parameter, "The changing plant parameter's value at the end of the interval (NaN when none changes).";
            reference_amplitude: f64 = |r| r.scenario.reference_amplitude, "The switching reference's amplitude factor at the end of the interval.";
            reference_frequency: f64 = |r| r.scenario.reference_frequency, "The switching reference's frequency factor at the end of the interval.";
            rms_e: f64 = |r| r.report.totals.rms_e(), "sqrt(mean |e|^2) over the interval's steps.";
            rms_f: f64 = |r| r.report.totals.rms_f(), "sqrt(mean |f - Phi|^2) over the interval's steps.";
            mean_e_sq: f64 = |r| r.report.totals.mean(r.report.totals.sum_e_sq), "mean |e|^2 over the interval's steps.";
            mean_f_sq: f64 = |r| r.report.totals.mean(r.report.totals.sum_f_sq), "mean |f - Phi|^2.";
            mean_u_sq: f64 = |r| r.report.totals.mean(r.report.totals.sum_u_sq), "mean |u|^2.";
            mean_du_sq: f64 = |r| r.report.totals.mean(r.report.totals.sum_du_sq), "mean |u_k - u_(k-1)|^2.";
            mean_temperature: f64 = |r| r.report.totals.mean(r.report.totals.sum_temperature), "mean T over the interval's steps.";
            episode_rms_e: f64 = |r| r.episode.rms_e(), "sqrt(mean |e|^2) over the run's steps so far (the episode).";
            episode_rms_f: f64 = |r| r.episode.rms_f(), "sqrt(mean |f - Phi|^2) over the run's steps so far.";
        }
    };
}

/// One run's interval report, with the run's state `x`, `x_d` after it.
#[pyclass(module = "lylatherm_env._core", name = "IntervalReport", frozen)]
pub struct PyIntervalReport {
    pub row: ReportRow,
    pub x: Vec<f64>,
    pub x_d: Vec<f64>,
    pub x_measured: Vec<f64>,
}

/// Every slot's interval report as arrays (one entry per slot, in slot order), with the
/// slots' states `x`, `x_d` (N, n) after it.
#[pyclass(module = "lylatherm_env._core", name = "BatchReport", frozen)]
pub struct PyBatchReport {
    pub rows: Vec<ReportRow>,
    pub dimension: usize,
    pub x: Vec<f64>,
    pub x_d: Vec<f64>,
    pub x_measured: Vec<f64>,
}

macro_rules! interval_report_class {
    ($($name:ident: $ty:ty = |$r:ident| $expr:expr, $doc:literal;)*) => {
        #[pymethods]
        impl PyIntervalReport {
            $(
                #[doc = $doc]
                #[getter]
                fn $name(&self) -> $ty {
                    let $r = &self.row;
                    $expr
                }
            )*

            /// The plant state x at the end of the interval (n,).
            #[getter]
            fn x<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
                self.x.clone().into_pyarray(py)
            }

            /// The desired state x_d at the end of the interval (n,).
            #[getter]
            fn x_d<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
                self.x_d.clone().into_pyarray(py)
            }

            /// The state the controller measures at the end of the interval (x + n under sensor
            /// noise, else x) (n,).
            #[getter]
            fn x_measured<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
                self.x_measured.clone().into_pyarray(py)
            }

            /// When and why the run diverged in this interval, or None.
            #[getter]
            fn divergence(&self) -> Option<PyDivergence> {
                divergence(self.row.report.divergence)
            }

            /// The field names (the report is also a read-only mapping of them).
            fn keys(&self) -> Vec<&'static str> {
                vec![$(stringify!($name)),*]
            }

            fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
                match key {
                    $(stringify!($name) => {
                        let $r = &self.row;
                        pyo3::IntoPyObjectExt::into_bound_py_any($expr, py)
                    })*
                    _ => Err(pyo3::exceptions::PyKeyError::new_err(key.to_owned())),
                }
            }

            /// Why the run diverged in this interval, or None.
            #[getter]
            fn divergence_reason(&self) -> Option<&'static str> {
                self.row.report.divergence.map(|d| d.reason.name())
            }
        }

        impl PyIntervalReport {
            /// Every field's Python annotation (for the stub test).
            pub const ANNOTATIONS: &'static [(&'static str, &'static str)] =
                &[$((stringify!($name), <$ty as Column>::SCALAR),)*];
        }
    };
}

macro_rules! batch_report_class {
    ($($name:ident: $ty:ty = |$r:ident| $expr:expr, $doc:literal;)*) => {
        #[pymethods]
        impl PyBatchReport {
            $(
                #[doc = $doc]
                #[getter]
                fn $name<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<$ty>> {
                    self.rows.iter().map(|$r| -> $ty { $expr }).collect::<Vec<$ty>>().into_pyarray(py)
                }
            )*

            /// Whether each slot was stepped in this call.
            #[getter]
            fn stepped<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<bool>> {
                self.rows.iter().map(|r| r.stepped).collect::<Vec<bool>>().into_pyarray(py)
            }

            /// The slots' plant states x at the end of the interval (N, n).
            #[getter]
            fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
                self.x.clone().into_pyarray(py).reshape([self.rows.len(), self.dimension])
            }

            /// The slots' desired states x_d at the end of the interval (N, n).
            #[getter]
            fn x_d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
                self.x_d.clone().into_pyarray(py).reshape([self.rows.len(), self.dimension])
            }

            /// The slots' measured states at the end of the interval (N, n).
            #[getter]
            fn x_measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
                self.x_measured.clone().into_pyarray(py).reshape([self.rows.len(), self.dimension])
            }

            /// Each slot's divergence in this interval, or None.
            #[getter]
            fn divergence(&self) -> Vec<Option<PyDivergence>> {
                self.rows.iter().map(|r| divergence(r.report.divergence)).collect()
            }

            /// Why each slot diverged in this interval, or None.
            #[getter]
            fn divergence_reason(&self) -> Vec<Option<&'static str>> {
                self.rows.iter().map(|r| r.report.divergence.map(|d| d.reason.name())).collect()
            }

            fn __len__(&self) -> usize {
                self.rows.len()
            }
        }

        impl PyBatchReport {
            /// Every field's Python annotation (for the stub test).
            pub const ANNOTATIONS: &'static [(&'static str, &'static str)] =
                &[$((stringify!($name), <$ty as Column>::ARRAY),)*];
        }
    };
}

report_fields!(interval_report_class);
report_fields!(batch_report_class);
