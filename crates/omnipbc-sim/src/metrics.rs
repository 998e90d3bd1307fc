//! Tracking metrics (the contract's `metrics.json` keys) and the stability check of eq. (12).

use crate::sim::Record;
use nalgebra::Vector3;
use omnipbc_core::{energy, Model};
use serde::Serialize;
use std::f64::consts::PI;

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    // Inside (-3, 3) the formula below gives `a` itself, bit for bit: `(a + pi) / 2 pi`
    // lies in (0.02, 0.98), whose floor is 0, and `a - 0` is `a`. Most tracking errors are
    // there, and the floor (a call on baseline x86-64) is skipped.
    if a.abs() < 3.0 {
        return a;
    }
    let r = a - 2.0 * PI * ((a + PI) / (2.0 * PI)).floor();
    if r <= -PI {
        r + 2.0 * PI
    } else {
        r
    }
}

/// `e = q - q_d` with `e_theta` wrapped to `(-pi, pi]`.
pub fn tracking_error(r: &Record) -> Vector3<f64> {
    let e = r.q - r.reference.q;
    Vector3::new(e.x, e.y, wrap_angle(e.z))
}

/// The contract's metrics over a set of samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorMetrics {
    /// max of `hypot(e_x, e_y)` over the samples, m.
    pub max_translation_error_m: f64,
    /// RMS of `hypot(e_x, e_y)` over the samples, m.
    pub rms_translation_error_m: f64,
    /// max of `|e_theta|` over the samples, rad.
    pub max_heading_error_rad: f64,
    /// RMS of `e_theta` over the samples, rad.
    pub rms_heading_error_rad: f64,
    /// `hypot(e_x, e_y)` at the last sample, m.
    pub final_translation_error_m: f64,
    /// `|e_theta|` at the last sample, rad.
    pub final_heading_error_rad: f64,
    /// max of `|u_i|` over the samples and the three wheels, V.
    pub max_abs_voltage_v: f64,
    /// How many samples the metrics are over.
    pub samples: usize,
}

/// Metrics over the records with `start <= t <= end` (both ends included; a tolerance of
/// 1e-9 s absorbs the rounding of `k * sample_time`). `None` if no sample falls inside.
/// For several windows of one run, [`ErrorRows`] forms each row's errors once.
pub fn error_metrics(records: &[Record], start: f64, end: f64) -> Option<ErrorMetrics> {
    let (first, past) = window_rows(records, start, end);
    ErrorRows::new(&records[first..past]).window(start, end)
}

/// The rows `first..past` with `start <= t <= end` (the rows are in time order: a window is
/// one slice of them).
pub(crate) fn window_rows(records: &[Record], start: f64, end: f64) -> (usize, usize) {
    let tol = 1e-9;
    let first = records.partition_point(|r| r.t < start - tol);
    let past = first + records[first..].partition_point(|r| r.t <= end + tol);
    (first, past)
}

/// Each row's tracking errors, formed once for the metrics of any number of windows: the
/// translation error `hypot(e_x, e_y)`, the wrapped heading error and the largest `|u_i|`.
pub struct ErrorRows<'a> {
    records: &'a [Record],
    translation: Vec<f64>,
    heading: Vec<f64>,
    voltage: Vec<f64>,
}

impl<'a> ErrorRows<'a> {
    /// The errors of every row of `records`.
    pub fn new(records: &'a [Record]) -> Self {
        let (mut translation, mut heading, mut voltage) = (
            Vec::with_capacity(records.len()),
            Vec::with_capacity(records.len()),
            Vec::with_capacity(records.len()),
        );
        for r in records {
            let e = tracking_error(r);
            translation.push(e.x.hypot(e.y));
            heading.push(e.z);
            voltage.push(r.u.amax());
        }
        ErrorRows {
            records,
            translation,
            heading,
            voltage,
        }
    }

    /// The metrics over the rows with `start <= t <= end`, as [`error_metrics`].
    pub fn window(&self, start: f64, end: f64) -> Option<ErrorMetrics> {
        let (first, past) = window_rows(self.records, start, end);
        if first == past {
            return None;
        }
        let n = (past - first) as f64;
        let (mut max_tr, mut sum_tr2, mut max_h, mut sum_h2, mut max_u) =
            (0.0f64, 0.0, 0.0f64, 0.0, 0.0f64);
        for k in first..past {
            let (tr, eh) = (self.translation[k], self.heading[k]);
            max_tr = max_tr.max(tr);
            sum_tr2 += tr * tr;
            max_h = max_h.max(eh.abs());
            sum_h2 += eh * eh;
            max_u = max_u.max(self.voltage[k]);
        }
        Some(ErrorMetrics {
            max_translation_error_m: max_tr,
            rms_translation_error_m: (sum_tr2 / n).sqrt(),
            max_heading_error_rad: max_h,
            rms_heading_error_rad: (sum_h2 / n).sqrt(),
            final_translation_error_m: self.translation[past - 1],
            final_heading_error_rad: self.heading[past - 1].abs(),
            max_abs_voltage_v: max_u,
            samples: past - first,
        })
    }
}

/// Eq. (12) along a run, per sample: `V`, its rate from the identity `-e'^T (D + K_d) e'`, and
/// its rate from the definition `e'^T M e'' + e^T K_p e'` with the plant's true `e''`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovSample {
    /// `V = 1/2 e'^T M e' + 1/2 e^T K_p e` (eq. 12).
    pub v: f64,
    /// `dV/dt` from the identity `-e'^T (D + K_d) e'`.
    pub rate_identity: f64,
    /// `dV/dt` from the definition `e'^T M e'' + e^T K_p e'`.
    pub rate_direct: f64,
}

/// Evaluates eq. (12) at every record with the controller's nominal model, gains `kp`, `kd`.
/// `e = q - q_d` unwrapped (the Lyapunov function is not periodic in the heading).
pub fn lyapunov_samples(
    model: &Model<f64>,
    kp: &Vector3<f64>,
    kd: &Vector3<f64>,
    records: &[Record],
) -> Vec<LyapunovSample> {
    records
        .iter()
        .map(|r| {
            let e = r.q - r.reference.q;
            let e_dot = r.q_dot - r.reference.q_dot;
            let e_ddot = r.q_ddot - r.reference.q_ddot;
            LyapunovSample {
                v: energy::lyapunov(model, kp, &e, &e_dot),
                rate_identity: energy::lyapunov_rate(model, &e_dot)
                    - e_dot.dot(&e_dot.component_mul(kd)),
                rate_direct: energy::lyapunov_rate_direct(model, kp, &e, &e_dot, &e_ddot),
            }
        })
        .collect()
}

/// Summary of the eq. (12) check for `metrics.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StabilityCheck {
    /// V at the first and last sample.
    pub lyapunov_initial: f64,
    /// V at the last sample.
    pub lyapunov_final: f64,
    /// max of V over the samples.
    pub lyapunov_max: f64,
    /// max |rate_direct - rate_identity| over samples.
    pub rate_residual_max_abs: f64,
    /// The residual relative to the size of the terms it is the difference of.
    pub rate_residual_relative: f64,
    /// True if the relative residual is at round-off (below 1e-9): the run satisfies
    /// dV/dt = -e'^T D e' at every sample.
    pub identity_holds: bool,
}

/// Relative residual below which eq. (12) is said to hold to round-off.
pub const ROUND_OFF_RELATIVE: f64 = 1e-9;

/// Summarises eq. (12) along `samples`; `None` if there are none.
pub fn stability_check(samples: &[LyapunovSample]) -> Option<StabilityCheck> {
    let first = samples.first()?;
    let last = samples.last()?;
    let mut res: f64 = 0.0;
    let mut scale: f64 = 0.0;
    let mut vmax: f64 = 0.0;
    for s in samples {
        res = res.max((s.rate_direct - s.rate_identity).abs());
        scale = scale.max(s.rate_direct.abs().max(s.rate_identity.abs()));
        vmax = vmax.max(s.v);
    }
    let rel = if scale > 0.0 { res / scale } else { 0.0 };
    Some(StabilityCheck {
        lyapunov_initial: first.v,
        lyapunov_final: last.v,
        lyapunov_max: vmax,
        rate_residual_max_abs: res,
        rate_residual_relative: rel,
        identity_holds: rel <= ROUND_OFF_RELATIVE,
    })
}

/// The tracking metrics over one `[metrics] windows` entry `[start, end]` (s).
#[derive(Clone, Debug, Serialize)]
pub struct WindowMetrics {
    /// s.
    pub start: f64,
    /// s.
    pub end: f64,
    /// The metrics over the window.
    #[serde(flatten)]
    pub metrics: ErrorMetrics,
}
