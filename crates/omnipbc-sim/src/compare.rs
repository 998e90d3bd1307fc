//! `omnipbc compare`: the same scenario under several controllers, gains matched, and the
//! table of errors, voltage, control effort and voltage ripple per window.
//!
//! # Default gains: matched dominant closed-loop pole
//!
//! Without a `[compare.<kind>]` table, each kind gets gains that give the nominal plant of
//! eq. (5), at constant heading, the same slowest closed-loop pole `-a_i` per axis as the
//! passivity law with the reference gains `K_p` (the `[compare.passivity]` table, else the
//! `[controller]` table if it is `passivity`, else the paper's `K_p = 20 I`).
//! `a_i` is the slow root of `M_i s^2 + D_i s + K_p,i` (about 0.138 1/s on x, y and 1.96 1/s
//! on theta for the paper's robot). docs/comparison.md justifies the choice.

use crate::metrics::{error_metrics, tracking_error};
use crate::report::Run;
use crate::scenario::kinds::{passivity, Descriptor, Kind, Matched, KINDS};
use crate::scenario::{ControllerSpec, Scenario};
use crate::sim::Record;
use crate::sim::Timing;
use nalgebra::Vector3;
use omnipbc_core::Model;
use serde::Serialize;

pub use crate::scenario::kinds::adaptive::{DEFAULT_GAMMA, DEFAULT_LAMBDA};
pub use crate::scenario::kinds::computed_torque::{
    matched_computed_torque_rate, velocity_step_peak,
};

/// The paper's `K_p`.
pub const PAPER_KP: [f64; 3] = [20.0; 3];
/// Cut-off of the first-order high-pass filter that defines voltage ripple, Hz.
pub const RIPPLE_CUTOFF_HZ: f64 = 5.0;

/// The kinds compared when `--controllers` is not given, comma-separated: those of the
/// registry marked so (every kind but `p-regulator`, a regulator).
pub fn default_controllers() -> String {
    KINDS
        .iter()
        .filter(|d| d.compared_by_default)
        .map(|d| d.name)
        .collect::<Vec<_>>()
        .join(",")
}

/// The reference passivity gains for matching.
pub fn reference_kp(s: &Scenario) -> [f64; 3] {
    let passivity = <passivity::Gains as Kind>::NAME;
    if let Some(p) = s.compare.get(passivity) {
        p.law.spec().kp()
    } else if s.controller.law.name() == passivity {
        s.controller.law.spec().kp()
    } else {
        PAPER_KP
    }
}

/// `a_i`: minus the slow closed-loop pole of the passivity law, per axis.
pub fn dominant_rate(model: &Model<f64>, kp: &[f64; 3]) -> [f64; 3] {
    let poles = model.closed_loop_poles(&Vector3::from(*kp), &Vector3::zeros());
    core::array::from_fn(|i| -poles[i].slow.re)
}

/// The matched default gains of `kind` (see the module docs; each kind's
/// `Kind::matched_default` holds its rule).
pub fn default_spec(
    kind: &Descriptor,
    model: &Model<f64>,
    kp_ref: [f64; 3],
    timing: Timing,
) -> ControllerSpec {
    let m = Matched {
        model,
        kp_ref,
        rate: dominant_rate(model, &kp_ref),
    };
    kind.matched_default(&m, timing)
}

/// Where a compared kind's gains come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainSource {
    /// A `[compare.<kind>]` table.
    CompareTable,
    /// The matched defaults.
    MatchedDefault,
}

/// The spec `kind` runs with in a comparison of `s`.
pub fn spec_for(
    s: &Scenario,
    model: &Model<f64>,
    kind: &Descriptor,
) -> (ControllerSpec, GainSource) {
    match s.compare.get(kind.name) {
        Some(spec) => (*spec, GainSource::CompareTable),
        None => (
            default_spec(kind, model, reference_kp(s), s.controller.timing),
            GainSource::MatchedDefault,
        ),
    }
}

/// One kind's run in a comparison.
#[derive(Clone, Debug)]
pub struct Compared {
    /// The spec the kind ran with.
    pub spec: ControllerSpec,
    /// Where its gains come from.
    pub source: GainSource,
    /// The run.
    pub run: Run,
}

/// Runs `s` under each of `kinds` (in parallel; the runs do not depend on one another) and
/// builds the table: rows grouped by window (the whole run first, see [`windows`]), then in
/// the order of `kinds`.
pub fn run_all(s: &Scenario, kinds: &[&Descriptor]) -> (Vec<Compared>, Vec<CompareRow>) {
    use rayon::prelude::*;
    let runs: Vec<Compared> = kinds
        .par_iter()
        .map(|k| {
            let (spec, source) = spec_for(s, &s.model, k);
            let run = crate::report::run(&with_controller(s, spec));
            Compared { spec, source, run }
        })
        .collect();
    let windows = windows(s);
    let mut table: Vec<CompareRow> = runs.iter().flat_map(|c| rows(&c.run, &windows)).collect();
    // A stable sort: within a window, the order of `kinds`.
    table.sort_by(|a, b| a.start.total_cmp(&b.start).then(a.end.total_cmp(&b.end)));
    (runs, table)
}

/// The scenario with its controller replaced.
pub fn with_controller(s: &Scenario, spec: ControllerSpec) -> Scenario {
    let mut out = s.clone();
    out.controller = spec;
    out
}

/// One row of the comparison table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CompareRow {
    /// The controller kind (`kind` in the scenario).
    pub controller: &'static str,
    /// s, the window's start.
    pub start: f64,
    /// s, the window's end.
    pub end: f64,
    /// max of `hypot(e_x, e_y)` over the window, m.
    pub max_translation_error_m: f64,
    /// RMS of `hypot(e_x, e_y)` over the window, m.
    pub rms_translation_error_m: f64,
    /// max of `|e_theta|` (wrapped) over the window, rad.
    pub max_heading_error_rad: f64,
    /// RMS of `e_theta` (wrapped) over the window, rad.
    pub rms_heading_error_rad: f64,
    /// max of `|u_i|` over the window and the three wheels, V.
    pub max_abs_voltage_v: f64,
    /// `integral of u^T u dt` over the window, V^2 s.
    pub control_effort_v2s: f64,
    /// RMS over the window and the three wheels of the high-passed `u`, V.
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

/// The table rows of one run over `windows`.
pub fn rows(run: &Run, windows: &[[f64; 2]]) -> Vec<CompareRow> {
    let hp = high_pass(&run.records, RIPPLE_CUTOFF_HZ);
    let tol = 1e-9;
    windows
        .iter()
        .map(|w| {
            let m = error_metrics(&run.records, w[0], w[1]);
            let (mut effort, mut sum2, mut n) = (0.0, 0.0, 0usize);
            for (k, r) in run.records.iter().enumerate() {
                if r.t < w[0] - tol || r.t > w[1] + tol {
                    continue;
                }
                // u_k is held on [t_k, t_k+1): the effort of row k is u_k^T u_k (t_k+1 - t_k).
                if r.t < w[1] - tol {
                    if let Some(next) = run.records.get(k + 1) {
                        effort += r.u.norm_squared() * (next.t - r.t);
                    }
                }
                sum2 += hp[k].norm_squared();
                n += 1;
            }
            let nan = f64::NAN;
            CompareRow {
                controller: run.scenario.controller.law.name(),
                start: w[0],
                end: w[1],
                max_translation_error_m: m.map_or(nan, |m| m.max_translation_error_m),
                rms_translation_error_m: m.map_or(nan, |m| m.rms_translation_error_m),
                max_heading_error_rad: m.map_or(nan, |m| m.max_heading_error_rad),
                rms_heading_error_rad: m.map_or(nan, |m| m.rms_heading_error_rad),
                max_abs_voltage_v: m.map_or(nan, |m| m.max_abs_voltage_v),
                control_effort_v2s: effort,
                voltage_ripple_v: if n > 0 {
                    (sum2 / (3 * n) as f64).sqrt()
                } else {
                    nan
                },
            }
        })
        .collect()
}

/// The windows a comparison reports: the scenario's, and the whole run first.
pub fn windows(s: &Scenario) -> Vec<[f64; 2]> {
    let mut w = vec![[0.0, s.duration]];
    w.extend(
        s.windows
            .iter()
            .copied()
            .filter(|x| *x != [0.0, s.duration]),
    );
    w
}

/// Translational error norm per record (for plots).
pub fn translation_error(r: &Record) -> f64 {
    tracking_error(r).xy().norm()
}
