//! The outputs of wheels runs beyond the contract: the contact log (radius of each wheel at
//! every row, switch times per wheel) and the metrics against the odometry estimate.

use crate::metrics::WindowMetrics;
use crate::metrics::{self, wrap_angle, ErrorMetrics};
use crate::plant::Plant;
use crate::sim::{Event, Record};
use crate::wheels::{Contact, WheelsMode, WheelsPlant};
use nalgebra::Vector3;
use serde::Serialize;

/// The contact radii along a run.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactLog {
    /// True for `contact = "switched"`.
    pub switched: bool,
    /// `L_i` (m) at each record (the mode just after the record's time).
    pub radii: Vec<[f64; 3]>,
    /// The instants (s) at which each wheel changed radius.
    pub switch_times: [Vec<f64>; 3],
    /// Located mode changes (several wheels may switch at one).
    pub mode_changes: usize,
    /// Mode changes of the stick-slip friction (breakaway, sticking, reversal).
    pub friction_events: usize,
    /// Backlash engagements and releases.
    pub backlash_events: usize,
}

/// `metrics.json` key `contact`.
#[derive(Clone, Debug, Serialize)]
pub struct ContactDoc {
    /// `switched` or `average`: the contact law.
    pub model: &'static str,
    /// Switches per wheel.
    pub switch_count: [usize; 3],
    /// Switch instants per wheel, s.
    pub switch_times_s: [Vec<f64>; 3],
    /// Stick-slip transitions located (0 without friction).
    pub friction_events: usize,
    /// Backlash engagements and releases located (0 without backlash).
    pub backlash_events: usize,
}

impl ContactLog {
    /// The contact radii at every record and the switch times from `events`; `q0`, `v0`
    /// are the run's initial pose and world-frame velocity.
    pub fn new(
        plant: &WheelsPlant,
        q0: &Vector3<f64>,
        v0: &Vector3<f64>,
        records: &[Record],
        events: &[Event<WheelsMode>],
    ) -> Self {
        let mut switch_times: [Vec<f64>; 3] = Default::default();
        for e in events {
            for (i, times) in switch_times.iter_mut().enumerate() {
                if e.before.contact.outer(i) != e.after.contact.outer(i) {
                    times.push(e.t);
                }
            }
        }
        let mut mode = plant.mode(&plant.initial_state(q0, v0));
        let mut next = 0;
        let radii = records
            .iter()
            .map(|r| {
                while next < events.len() && events[next].t <= r.t + 1e-12 {
                    mode = events[next].after;
                    next += 1;
                }
                plant.contact_radii(mode.contact)
            })
            .collect();
        ContactLog {
            switched: matches!(plant.contact(), Contact::Switched { .. }),
            radii,
            switch_times,
            mode_changes: events.len(),
            friction_events: events
                .iter()
                .filter(|e| e.before.friction != e.after.friction)
                .count(),
            backlash_events: events
                .iter()
                .filter(|e| e.before.gap != e.after.gap)
                .count(),
        }
    }

    /// The `metrics.json` document.
    pub fn doc(&self) -> ContactDoc {
        ContactDoc {
            model: if self.switched { "switched" } else { "average" },
            switch_count: core::array::from_fn(|i| self.switch_times[i].len()),
            switch_times_s: self.switch_times.clone(),
            friction_events: self.friction_events,
            backlash_events: self.backlash_events,
        }
    }
}

/// How far the estimate the controller read is from the true pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DriftDoc {
    /// max over samples of hypot(x_hat - x, y_hat - y), m.
    pub max_position_drift_m: f64,
    /// hypot(x_hat - x, y_hat - y) at the last sample, m.
    pub final_position_drift_m: f64,
    /// max of abs(theta_hat - theta) (wrapped), rad.
    pub max_heading_drift_rad: f64,
    /// abs(theta_hat - theta) (wrapped) at the last sample, rad.
    pub final_heading_drift_rad: f64,
}

/// `metrics.json` key `estimate`: the contract metrics with `e = q_hat - q_d`.
#[derive(Clone, Debug, Serialize)]
pub struct EstimateDoc {
    #[serde(flatten)]
    /// The metrics over the whole run (flattened into the key's top level).
    pub whole: ErrorMetrics,
    /// The metrics over each window.
    pub windows: Vec<WindowMetrics>,
    /// The drift of the estimate.
    pub drift: DriftDoc,
}

/// The drift of the measured pose from the true one.
pub fn drift(records: &[Record]) -> DriftDoc {
    let mut d = DriftDoc {
        max_position_drift_m: 0.0,
        final_position_drift_m: 0.0,
        max_heading_drift_rad: 0.0,
        final_heading_drift_rad: 0.0,
    };
    for r in records {
        let e = r.measurement.q - r.q;
        let p = e.x.hypot(e.y);
        let h = wrap_angle(e.z).abs();
        d.max_position_drift_m = d.max_position_drift_m.max(p);
        d.max_heading_drift_rad = d.max_heading_drift_rad.max(h);
        d.final_position_drift_m = p;
        d.final_heading_drift_rad = h;
    }
    d
}

/// The metrics of the records as the controller saw them (`q` replaced by the estimate).
pub fn estimate(records: &[Record], windows: &[[f64; 2]], empty: ErrorMetrics) -> EstimateDoc {
    let seen: Vec<Record> = records
        .iter()
        .map(|r| Record {
            q: r.measurement.q,
            ..*r
        })
        .collect();
    let end = seen.last().map(|r| r.t).unwrap_or(0.0);
    EstimateDoc {
        whole: metrics::error_metrics(&seen, 0.0, end).unwrap_or(empty),
        windows: windows
            .iter()
            .map(|w| WindowMetrics {
                start: w[0],
                end: w[1],
                metrics: metrics::error_metrics(&seen, w[0], w[1]).unwrap_or(empty),
            })
            .collect(),
        drift: drift(records),
    }
}
