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

use crate::metrics::{tracking_error, ErrorMetrics};
use crate::report::Run;
use crate::scenario::kinds::{passivity, Descriptor, Kind, Matched, KINDS};
use crate::scenario::{ControllerSpec, Scenario};
use crate::sim::Record;
use crate::sim::Timing;
use crate::summary::{RunSummary, VoltageMetrics};
use nalgebra::Vector3;
use omnipbc_core::Model;
use serde::Serialize;

pub use crate::scenario::kinds::adaptive::{DEFAULT_GAMMA, DEFAULT_LAMBDA};
pub use crate::scenario::kinds::computed_torque::{
    matched_computed_torque_rate, velocity_step_peak,
};

pub use crate::summary::{high_pass, RIPPLE_CUTOFF_HZ};

/// The paper's `K_p`.
pub const PAPER_KP: [f64; 3] = [20.0; 3];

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
    /// Its summary (`metrics.json`), from which its rows come.
    pub summary: RunSummary,
}

/// Runs `s` under each of `kinds` (in parallel; the runs do not depend on one another) and
/// builds the table: rows grouped by window (the whole run first, see [`rows`]), then in
/// the order of `kinds`.
pub fn run_all(s: &Scenario, kinds: &[&Descriptor]) -> (Vec<Compared>, Vec<CompareRow>) {
    use rayon::prelude::*;
    let runs: Vec<Compared> = kinds
        .par_iter()
        .map(|k| {
            let (spec, source) = spec_for(s, &s.model, k);
            let run = crate::report::run(&with_controller(s, spec));
            let summary = run.metrics();
            Compared {
                spec,
                source,
                run,
                summary,
            }
        })
        .collect();
    let mut table: Vec<CompareRow> = runs.iter().flat_map(|c| rows(&c.summary)).collect();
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

impl CompareRow {
    /// The row of `controller` over `[start, end]`.
    fn new(
        controller: &'static str,
        start: f64,
        end: f64,
        m: &ErrorMetrics,
        v: &VoltageMetrics,
    ) -> Self {
        CompareRow {
            controller,
            start,
            end,
            max_translation_error_m: m.max_translation_error_m,
            rms_translation_error_m: m.rms_translation_error_m,
            max_heading_error_rad: m.max_heading_error_rad,
            rms_heading_error_rad: m.rms_heading_error_rad,
            max_abs_voltage_v: m.max_abs_voltage_v,
            control_effort_v2s: v.control_effort_v2s,
            voltage_ripple_v: v.voltage_ripple_v,
        }
    }
}

/// The table rows of one run, read from its summary: the whole run `[0, duration]` first,
/// then each of the scenario's windows (but one equal to the whole run).
pub fn rows(summary: &RunSummary) -> Vec<CompareRow> {
    let name = summary.controller;
    let whole = [0.0, summary.duration_s];
    let mut out = vec![CompareRow::new(
        name,
        whole[0],
        whole[1],
        &summary.whole,
        &summary.whole_voltage,
    )];
    out.extend(
        summary
            .windows
            .iter()
            .filter(|w| [w.start, w.end] != whole)
            .map(|w| CompareRow::new(name, w.start, w.end, &w.metrics, &w.voltage)),
    );
    out
}

/// Translational error norm per record (for plots).
pub fn translation_error(r: &Record) -> f64 {
    tracking_error(r).xy().norm()
}
