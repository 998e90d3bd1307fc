//! Building a run from a scenario, and writing its CSV and JSON.

use crate::hardware::{Driver, MeasurementSpec};
use crate::metrics::{self, LyapunovSample};
use crate::noise::NoisySensor;
use crate::odometry::{Odometry, WheelsSensor};
use crate::plant::NominalPlant;
use crate::reference::{ReferenceSamples, Shared};
use crate::scenario::{PlantModel, Scenario};
use crate::sim::{self, Record, SimConfig, Stats};
use crate::stability::{self, PassivitySample};
use crate::wheels::WheelsPlant;
use crate::wheels_report::ContactLog;
use nalgebra::Vector3;
use omnipbc_core::{Model, Trajectory};
use std::io::Write;
use std::sync::mpsc;

/// A finished (or failed) run of a scenario.
#[derive(Clone, Debug)]
pub struct Run {
    /// The scenario that was run.
    pub scenario: Scenario,
    /// The model built from the scenario's robot.
    pub model: Model<f64>,
    /// One row per output time.
    pub records: Vec<Record>,
    /// Eq. (12) at every row (NaN for a law without eq. (12) gains).
    pub lyapunov: Vec<LyapunovSample>,
    /// The passivity balance of the plant (eq. 9) at every row.
    pub passivity: Vec<PassivitySample>,
    /// Times of mode changes (contact switches).
    pub event_times: Vec<f64>,
    /// Why the run stopped early; `None` if it completed.
    pub failure: Option<sim::Failure>,
    /// The work the integrator did.
    pub stats: Stats,
    /// Per-wheel contact radii per record and the switch times (wheels plant).
    pub contact: Option<ContactLog>,
}

/// The simulator settings a scenario implies.
pub fn sim_config(s: &Scenario) -> SimConfig {
    SimConfig {
        duration: s.duration,
        timing: s.controller.timing,
        integrator: s.plant.integrator,
        max_distance: sim::MAX_TRACKING_ERROR_M,
        max_speed: sim::MAX_VELOCITY_ERROR,
    }
}

/// Simulates a validated scenario.
pub fn run(s: &Scenario) -> Run {
    run_sharing(s, None)
}

/// The samples of `s`'s reference that its run reads (one per row), to share with other
/// runs of the same reference through [`run_sharing`]; `None` for a run too long to keep
/// them ([`ReferenceSamples::MAX_SAMPLES`]).
pub fn reference_samples(s: &Scenario) -> Option<ReferenceSamples> {
    let cfg = sim_config(s);
    ReferenceSamples::new(&s.reference, cfg.row_interval(), cfg.intervals())
}

/// Simulates a validated scenario as [`run`] does, reading its reference from `samples`
/// where they hold it ([`ReferenceSamples`]: the same numbers, formed once for many runs).
pub fn run_sharing(s: &Scenario, samples: Option<&ReferenceSamples>) -> Run {
    let model = s.model;
    let mut controller = s.controller.build(model);
    let (records, event_times, failure, stats, contact) =
        simulate_on(s, &mut controller, &Shared::new(&s.reference, samples));
    let lyapunov = if let Some((kp, kd)) = s.controller.law.spec().eq12_gains() {
        metrics::lyapunov_samples(&model, &Vector3::from(kp), &Vector3::from(kd), &records)
    } else {
        // Eq. (12) is not this law's Lyapunov function: NaN columns, no stability summary.
        let nan = LyapunovSample {
            v: f64::NAN,
            rate_identity: f64::NAN,
            rate_direct: f64::NAN,
        };
        vec![nan; records.len()]
    };
    let held = s.controller.timing.is_sampled();
    let passivity = stability::passivity_samples(&s.plant_model, &records, held);
    Run {
        scenario: s.clone(),
        model,
        records,
        lyapunov,
        passivity,
        event_times,
        failure,
        stats,
        contact,
    }
}

/// What [`simulate_with`] returns: the records, the contact-switch times, the failure, the
/// work done and the contact log (wheels plant).
pub type Simulated = (
    Vec<Record>,
    Vec<f64>,
    Option<sim::Failure>,
    Stats,
    Option<ContactLog>,
);

/// Simulates the scenario's plant, sensor and actuator under `controller` instead of the
/// scenario's own law (`omnipbc excite --simulate` plays a voltage sequence this way).
pub fn simulate_with<C: omnipbc_core::Controller<f64>>(
    s: &Scenario,
    controller: &mut C,
) -> Simulated {
    simulate_on(s, controller, &Shared::new(&s.reference, None))
}

/// [`simulate_with`], the reference read through `reference`.
fn simulate_on<C: omnipbc_core::Controller<f64>>(
    s: &Scenario,
    controller: &mut C,
    reference: &Shared<'_>,
) -> Simulated {
    let model = s.model;
    let mut sensor = NoisySensor::new(s.sensor);
    let q0 = match s.initial_pose {
        Some(p) => Vector3::from(p),
        None => s.reference.sample(0.0).q,
    };
    let v0 = Vector3::from(s.initial_velocity);
    let cfg = sim_config(s);
    let mut actuator = Driver::new(s.voltage_limiter(), &s.driver);
    let mut contact = None;
    // The simulated plant: the controller's model, or `[plant.true]` where it differs.
    let plant_model = s.plant_model;
    let (records, event_times, failure, stats) = match s.plant.model {
        PlantModel::Nominal => {
            let plant = NominalPlant { model: plant_model };
            let o = sim::Simulator {
                plant: &plant,
                sensor: &mut sensor,
                actuator: &mut actuator,
                config: cfg,
            }
            .run(&mut *controller, reference, &q0, &v0);
            (
                o.records,
                o.events.iter().map(|e| e.t).collect(),
                o.failure,
                o.stats,
            )
        }
        PlantModel::Wheels {
            contact: c,
            options,
        } => {
            let plant = WheelsPlant::new(plant_model, c, options);
            let mut sensor = match &s.measurement {
                MeasurementSpec::Ideal => WheelsSensor::Ideal(NoisySensor::new(s.sensor)),
                MeasurementSpec::Odometry { encoder } => WheelsSensor::Odometry(Odometry::new(
                    &model,
                    encoder.as_ref(),
                    s.controller.timing.row_interval(),
                )),
            };
            let o = sim::Simulator {
                plant: &plant,
                sensor: &mut sensor,
                actuator: &mut actuator,
                config: cfg,
            }
            .run(&mut *controller, reference, &q0, &v0);
            contact = Some(ContactLog::new(&plant, &q0, &v0, &o.records, &o.events));
            (
                o.records,
                o.events
                    .iter()
                    .filter(|e| e.before.contact != e.after.contact)
                    .map(|e| e.t)
                    .collect(),
                o.failure,
                o.stats,
            )
        }
    };
    (records, event_times, failure, stats, contact)
}

/// What a column of `timeseries.csv` reads from one row.
pub struct RowView<'a> {
    /// The record.
    pub r: &'a Record,
    /// `V` of eq. (12) and its rate at the record.
    pub l: &'a LyapunovSample,
    /// The tracking error `q - q_d`, heading wrapped.
    pub e: Vector3<f64>,
    /// The contact radius of each wheel, m.
    pub radii: [f64; 3],
    /// The controller's own state per wheel (NaN for the laws without state).
    pub state: Vector3<f64>,
}

/// A column: its name and how its value is read from a row.
pub type Column = (&'static str, fn(&RowView<'_>) -> f64);

/// The columns of `timeseries.csv`, defined once: the header and every row are built from
/// this table (docs/scenario.md documents each). The contract's columns come first; new
/// columns are appended at the end.
pub const COLUMNS: &[Column] = &[
    ("t", |v| v.r.t),
    ("x", |v| v.r.q.x),
    ("y", |v| v.r.q.y),
    ("theta", |v| v.r.q.z),
    ("x_d", |v| v.r.reference.q.x),
    ("y_d", |v| v.r.reference.q.y),
    ("theta_d", |v| v.r.reference.q.z),
    ("e_x", |v| v.e.x),
    ("e_y", |v| v.e.y),
    ("e_theta", |v| v.e.z),
    ("u1", |v| v.r.u.x),
    ("u2", |v| v.r.u.y),
    ("u3", |v| v.r.u.z),
    ("x_dot", |v| v.r.q_dot.x),
    ("y_dot", |v| v.r.q_dot.y),
    ("theta_dot", |v| v.r.q_dot.z),
    ("x_d_dot", |v| v.r.reference.q_dot.x),
    ("y_d_dot", |v| v.r.reference.q_dot.y),
    ("theta_d_dot", |v| v.r.reference.q_dot.z),
    ("lyapunov", |v| v.l.v),
    ("lyapunov_rate", |v| v.l.rate_direct),
    ("x_hat", |v| v.r.measurement.q.x),
    ("y_hat", |v| v.r.measurement.q.y),
    ("theta_hat", |v| v.r.measurement.q.z),
    ("L1", |v| v.radii[0]),
    ("L2", |v| v.radii[1]),
    ("L3", |v| v.radii[2]),
    ("u1_cmd", |v| v.r.command.u.x),
    ("u2_cmd", |v| v.r.command.u.y),
    ("u3_cmd", |v| v.r.command.u.z),
    ("u1_ff_acc", |v| v.r.command.u_ff_acc.x),
    ("u2_ff_acc", |v| v.r.command.u_ff_acc.y),
    ("u3_ff_acc", |v| v.r.command.u_ff_acc.z),
    ("u1_ff_vel", |v| v.r.command.u_ff_vel.x),
    ("u2_ff_vel", |v| v.r.command.u_ff_vel.y),
    ("u3_ff_vel", |v| v.r.command.u_ff_vel.z),
    ("u1_shaping", |v| v.r.command.u_shaping.x),
    ("u2_shaping", |v| v.r.command.u_shaping.y),
    ("u3_shaping", |v| v.r.command.u_shaping.z),
    ("u1_damping", |v| v.r.command.u_damping.x),
    ("u2_damping", |v| v.r.command.u_damping.y),
    ("u3_damping", |v| v.r.command.u_damping.z),
    // The law's own state per wheel, V (`Controller::state`): the kinematic law's integral
    // term, the adaptive law's bias estimate; NaN for the laws without state.
    ("ctrl_state1", |v| v.state.x),
    ("ctrl_state2", |v| v.state.y),
    ("ctrl_state3", |v| v.state.z),
];

impl Run {
    /// `metrics.json` as the CLI writes it: the run's summary ([`Run::metrics`]) as
    /// pretty-printed JSON and a final newline.
    pub fn metrics_json(&self) -> serde_json::Result<String> {
        crate::summary::metrics_json(&self.metrics())
    }

    /// Every column of [`COLUMNS`] over the run, in that order: `timeseries.csv` as numbers.
    pub fn column_values(&self) -> Vec<Vec<f64>> {
        let mut cols = vec![Vec::with_capacity(self.records.len()); COLUMNS.len()];
        for k in 0..self.records.len() {
            let view = self.row_view(k);
            for (col, (_, value)) in cols.iter_mut().zip(COLUMNS) {
                col.push(value(&view));
            }
        }
        cols
    }

    /// What the columns read from row `k`.
    fn row_view(&self, k: usize) -> RowView<'_> {
        const NO_LYAPUNOV: LyapunovSample = LyapunovSample {
            v: f64::NAN,
            rate_identity: f64::NAN,
            rate_direct: f64::NAN,
        };
        let r = &self.records[k];
        RowView {
            r,
            // A `Run` built by hand may hold fewer eq. (12) samples than rows.
            l: self.lyapunov.get(k).unwrap_or(&NO_LYAPUNOV),
            e: metrics::tracking_error(r),
            radii: match &self.contact {
                Some(c) => c.radii.get(k).copied().unwrap_or([f64::NAN; 3]),
                None => [self.model.l0(); 3],
            },
            state: r.controller_state.unwrap_or(Vector3::repeat(f64::NAN)),
        }
    }

    /// Writes `timeseries.csv`: one row per record, the columns of [`COLUMNS`] in order, each
    /// number as `{}` prints it ([`crate::text::DisplayWriter`]); no field needs CSV quoting
    /// (the header's names are fixed identifiers, the fields numbers).
    ///
    /// The rows go out in chunks of [`ROWS_PER_CHUNK`]: with more than one core, this thread
    /// formats the even chunks and a second (scoped) thread the odd ones, each chunk written
    /// in order as soon as it is ready and its buffer then reused. The text held in memory is
    /// three chunks (about 300 kB) however long the run, and those pages are touched once,
    /// where a whole file formatted first costs a fresh page (a page fault) every 4 kB.
    pub fn write_timeseries(&self, mut w: impl Write) -> std::io::Result<()> {
        let header: Vec<&str> = COLUMNS.iter().map(|(name, _)| *name).collect();
        w.write_all(header.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        let n = self.records.len();
        let chunks = n.div_ceil(ROWS_PER_CHUNK);
        let new_writer =
            || crate::text::DisplayWriter::new(COLUMNS.len(), ROWS_PER_CHUNK * COLUMNS.len() * 20);
        let format = |chunk: usize, out: &mut crate::text::DisplayWriter| {
            out.clear();
            for k in chunk * ROWS_PER_CHUNK..((chunk + 1) * ROWS_PER_CHUNK).min(n) {
                let view = self.row_view(k);
                for (i, (_, value)) in COLUMNS.iter().enumerate() {
                    if i > 0 {
                        out.push_byte(b',');
                    }
                    out.push_f64(i, value(&view));
                }
                out.push_byte(b'\n');
            }
        };
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        if cores < 2 || chunks < 2 {
            let mut out = new_writer();
            for c in 0..chunks {
                format(c, &mut out);
                w.write_all(out.bytes())?;
            }
            return w.flush();
        }
        std::thread::scope(|scope| -> std::io::Result<()> {
            // The second thread's formatted chunks come here in order (a channel that holds
            // one) and go back as spare buffers once written. Both channels end
            // with this closure, so an early return (a failed write) also ends that thread.
            let (done_tx, done_rx) = mpsc::sync_channel(1);
            let (spare_tx, spare_rx) = mpsc::channel();
            for _ in 0..2 {
                let _ = spare_tx.send(new_writer());
            }
            let format = &format;
            scope.spawn(move || {
                for c in (1..chunks).step_by(2) {
                    let Ok(mut out) = spare_rx.recv() else { break };
                    format(c, &mut out);
                    if done_tx.send(out).is_err() {
                        break;
                    }
                }
            });
            let mut mine = new_writer();
            for c in (0..chunks).step_by(2) {
                format(c, &mut mine);
                w.write_all(mine.bytes())?;
                if c + 1 < chunks {
                    let theirs = done_rx.recv().map_err(|_| {
                        std::io::Error::other("the thread formatting timeseries.csv stopped")
                    })?;
                    w.write_all(theirs.bytes())?;
                    let _ = spare_tx.send(theirs);
                }
            }
            Ok(())
        })?;
        w.flush()
    }
}

/// The rows of one chunk of [`Run::write_timeseries`] (about 100 kB of text).
pub const ROWS_PER_CHUNK: usize = 128;
