//! One run summarised once: [`RunSummary`]. `metrics.json` is its serialisation, the rows
//! of `omnipbc compare` ([`crate::compare::rows`]) and of `omnipbc sweep`
//! ([`crate::sweep::METRIC_COLUMNS`]) read their values from it.

use crate::hardware::MeasurementSpec;
use crate::metrics::{self, ErrorMetrics, StabilityCheck};
use crate::report::Run;
use crate::sampled::{MonotonicityCheck, SampledDataCheck};
use crate::sim::Record;
use crate::stability::{self, PassivityCheck};
use crate::wheels_report::{self, ContactDoc, ContactLog, EstimateDoc};
use nalgebra::Vector3;
use serde::Serialize;

/// Cut-off of the first-order high-pass filter that defines voltage ripple, Hz.
pub const RIPPLE_CUTOFF_HZ: f64 = 5.0;

/// A run's summary: `metrics.json` (every serialised field, in this order), and what the
/// `compare` and `sweep` rows read. Built by [`Run::metrics`].
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// The scenario's `name`.
    pub scenario: String,
    #[serde(flatten)]
    /// The metrics over the whole run (flattened into the top level).
    pub whole: ErrorMetrics,
    /// The metrics over each of the scenario's windows.
    pub windows: Vec<WindowSummary>,
    /// The eq. (12) check; `None` for a law without eq. (12) gains.
    pub stability: Option<StabilityCheck>,
    /// The passivity inequality of the plant (eq. 9), see [`stability`].
    pub passivity: Option<PassivityCheck>,
    /// `V` (eq. 10) row by row: rises counted, see [`crate::sampled`].
    pub stability_along_run: Option<MonotonicityCheck>,
    /// Sampled control: eq. (12) at the integrator's sub-steps and the discrete-time
    /// certificate of the zero-order-hold loop, see [`crate::sampled`].
    pub sampled_data: Option<SampledDataCheck>,
    /// The controller kind.
    pub controller: &'static str,
    /// s; 0 for a continuous controller.
    pub sample_time_s: f64,
    /// The measurement-to-actuation delay, s (`controller.actuation_delay`); written only
    /// when it is not 0, so that runs without a delay keep their bytes.
    #[serde(skip_serializing_if = "is_zero")]
    pub actuation_delay_s: f64,
    /// The scenario's duration, s.
    pub duration_s: f64,
    /// False for a partial run.
    pub complete: bool,
    /// Why the run stopped early, if it did.
    pub failure: Option<FailureDoc>,
    /// Located mode changes (contact switches).
    pub contact_switches: usize,
    /// Evaluations of the plant's derivative.
    pub derivative_evaluations: u64,
    /// Per-wheel switch counts and times (wheels plant).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactDoc>,
    /// The same metrics against the pose the controller read (odometry), and the drift of
    /// that estimate from the true pose; absent when the controller reads the true pose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate: Option<EstimateDoc>,
    /// s: when a `profile` reference arrives at its last pose (the end of its last phase);
    /// absent for the other trajectory kinds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_arrival_time_s: Option<f64>,
    /// Control effort and voltage ripple over the whole run (read by `compare`; not written
    /// to `metrics.json`).
    #[serde(skip)]
    pub whole_voltage: VoltageMetrics,
}

/// One `[metrics] windows` entry of a [`RunSummary`]: the tracking metrics (in
/// `metrics.json`) and the voltage metrics `compare` adds (not in `metrics.json`).
#[derive(Clone, Debug, Serialize)]
pub struct WindowSummary {
    /// s.
    pub start: f64,
    /// s.
    pub end: f64,
    /// The metrics over the window.
    #[serde(flatten)]
    pub metrics: ErrorMetrics,
    /// Control effort and voltage ripple over the window.
    #[serde(skip)]
    pub voltage: VoltageMetrics,
}

/// `metrics.json` key `failure`: why a run stopped early.
#[derive(Clone, Debug, Serialize)]
pub struct FailureDoc {
    /// s, when the run stopped.
    pub t: f64,
    /// The reason, as text.
    pub cause: String,
}

/// What `compare` reports about the applied voltage over a window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VoltageMetrics {
    /// `integral of u^T u dt` over the window, `u` held between rows, V^2 s.
    pub control_effort_v2s: f64,
    /// RMS over the window's rows and the three wheels of the high-passed `u`
    /// ([`high_pass`] at [`RIPPLE_CUTOFF_HZ`]), V; NaN for a window without rows.
    pub voltage_ripple_v: f64,
}

/// The first-order high-pass filter `y_k = alpha (y_k-1 + u_k - u_k-1)`,
/// `alpha = tau / (tau + dt)`, `tau = 1 / (2 pi f_c)` (the discretised RC filter), applied to
/// each wheel's applied voltage over the whole run from `y_0 = 0`.
pub fn high_pass(records: &[Record], cutoff_hz: f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::with_capacity(records.len());
    let tau = 1.0 / (std::f64::consts::TAU * cutoff_hz);
    let mut y = Vector3::zeros();
    for (k, r) in records.iter().enumerate() {
        if k > 0 {
            let dt = r.t - records[k - 1].t;
            let alpha = tau / (tau + dt);
            y = (y + r.u - records[k - 1].u) * alpha;
        }
        out.push(y);
    }
    out
}

impl VoltageMetrics {
    /// The value of metrics that were not computed (a sweep's row does not report them:
    /// [`Run::metrics_for_row`]): NaN.
    pub const NOT_COMPUTED: VoltageMetrics = VoltageMetrics {
        control_effort_v2s: f64::NAN,
        voltage_ripple_v: f64::NAN,
    };

    /// Over the rows with `start <= t <= end` (1e-9 s tolerance, as
    /// [`metrics::error_metrics`]); `hp` is [`high_pass`] of `records`.
    pub fn over(records: &[Record], hp: &[Vector3<f64>], start: f64, end: f64) -> Self {
        let tol = 1e-9;
        let (mut effort, mut sum2, mut n) = (0.0, 0.0, 0usize);
        // The rows are in time order: those of the window are one slice of them.
        let (first, past) = metrics::window_rows(records, start, end);
        for (k, r) in records.iter().enumerate().take(past).skip(first) {
            // u_k is held on [t_k, t_k+1): the effort of row k is u_k^T u_k (t_k+1 - t_k).
            if r.t < end - tol {
                if let Some(next) = records.get(k + 1) {
                    effort += r.u.norm_squared() * (next.t - r.t);
                }
            }
            sum2 += hp[k].norm_squared();
            n += 1;
        }
        VoltageMetrics {
            control_effort_v2s: effort,
            voltage_ripple_v: if n > 0 {
                (sum2 / (3 * n) as f64).sqrt()
            } else {
                f64::NAN
            },
        }
    }
}

/// What [`Run::summarise`] computes: everything ([`Run::metrics`]), or what a sweep's row
/// reads ([`Run::metrics_for_row`]).
#[derive(Clone, Copy)]
enum Detail {
    Full,
    Row,
}

impl Run {
    /// The summary of this run (computed on each call: call it once).
    pub fn metrics(&self) -> RunSummary {
        self.summarise(Detail::Full)
    }

    /// The summary a sweep's row reads ([`crate::sweep::METRIC_COLUMNS`] and
    /// [`crate::sweep::WINDOW_COLUMNS`]): [`Run::metrics`] without what no column reports,
    /// which is not computed. The sampled-data checks (`stability_along_run` and
    /// `sampled_data` are `None`: the sub-step check integrates the run a second time), the
    /// control effort and voltage ripple (`whole_voltage` and each window's `voltage` are
    /// [`VoltageMetrics::NOT_COMPUTED`]) and the odometry estimate (`estimate` is `None`).
    pub fn metrics_for_row(&self) -> RunSummary {
        self.summarise(Detail::Row)
    }

    fn summarise(&self, detail: Detail) -> RunSummary {
        let full = matches!(detail, Detail::Full);
        let end = self.records.last().map(|r| r.t).unwrap_or(0.0);
        let empty = ErrorMetrics {
            max_translation_error_m: f64::NAN,
            rms_translation_error_m: f64::NAN,
            max_heading_error_rad: f64::NAN,
            rms_heading_error_rad: f64::NAN,
            final_translation_error_m: f64::NAN,
            final_heading_error_rad: f64::NAN,
            max_abs_voltage_v: f64::NAN,
            samples: 0,
        };
        // The voltage ripple's filtered voltages, for the windows' voltage metrics.
        let hp = if full {
            high_pass(&self.records, RIPPLE_CUTOFF_HZ)
        } else {
            Vec::new()
        };
        let voltage = |start: f64, end: f64| {
            if full {
                VoltageMetrics::over(&self.records, &hp, start, end)
            } else {
                VoltageMetrics::NOT_COMPUTED
            }
        };
        let errors = metrics::ErrorRows::new(&self.records);
        let whole = errors.window(0.0, end).unwrap_or(empty);
        let windows = self
            .scenario
            .windows
            .iter()
            .map(|w| WindowSummary {
                start: w[0],
                end: w[1],
                metrics: errors.window(w[0], w[1]).unwrap_or(empty),
                voltage: voltage(w[0], w[1]),
            })
            .collect();
        let (stability_along_run, sampled_data) = if full {
            crate::sampled::for_run(self)
        } else {
            (None, None)
        };
        let law = self.scenario.controller.law;
        RunSummary {
            scenario: self.scenario.name.clone(),
            whole,
            windows,
            stability: if law.spec().eq12_gains().is_some() {
                metrics::stability_check(&self.lyapunov)
            } else {
                None
            },
            passivity: stability::passivity_check(&self.passivity),
            stability_along_run,
            sampled_data,
            controller: law.name(),
            sample_time_s: self.scenario.controller.timing.sample_time(),
            actuation_delay_s: self.scenario.controller.timing.delay(),
            duration_s: self.scenario.duration,
            complete: self.failure.is_none(),
            failure: self.failure.as_ref().map(|f| FailureDoc {
                t: f.t,
                cause: f.cause.clone(),
            }),
            contact_switches: self.event_times.len(),
            derivative_evaluations: self.stats.derivative_evaluations,
            contact: self.contact.as_ref().map(ContactLog::doc),
            estimate: match self.scenario.measurement {
                MeasurementSpec::Odometry { .. } if full => Some(wheels_report::estimate(
                    &self.records,
                    &self.scenario.windows,
                    empty,
                )),
                _ => None,
            },
            reference_arrival_time_s: self.scenario.reference.arrival_time(),
            whole_voltage: voltage(0.0, end),
        }
    }
}

/// For `skip_serializing_if`: a value of exactly 0.
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// `metrics.json` as the CLI writes it: `summary` as pretty-printed JSON and a final newline.
pub fn metrics_json(summary: &RunSummary) -> serde_json::Result<String> {
    serde_json::to_string_pretty(summary).map(|doc| doc + "\n")
}
