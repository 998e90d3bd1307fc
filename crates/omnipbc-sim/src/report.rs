//! Building a run from a scenario, and writing its CSV and JSON.

use crate::hardware::{Driver, MeasurementSpec};
use crate::metrics::{self, ErrorMetrics, LyapunovSample, StabilityCheck};
use crate::noise::NoisySensor;
use crate::odometry::{Odometry, WheelsSensor};
use crate::plant::NominalPlant;
use crate::scenario::{Integrator, PlantModel, Scenario, CONTINUOUS_OUTPUT_INTERVAL};
use crate::sim::{self, IntegratorConfig, Record, SimConfig, Stats, Timing};
use crate::stability::{self, PassivityCheck, PassivitySample};
use crate::wheels::WheelsPlant;
use crate::wheels_report::{self, ContactLog, EstimateDoc};
use nalgebra::Vector3;
use omnipbc_core::{Model, Trajectory};
use serde::Serialize;
use std::io::Write;

/// A finished (or failed) run of a scenario.
#[derive(Clone, Debug)]
pub struct Run {
    pub scenario: Scenario,
    pub model: Model<f64>,
    pub records: Vec<Record>,
    pub lyapunov: Vec<LyapunovSample>,
    /// The passivity balance of the plant (eq. 9) at every row.
    pub passivity: Vec<PassivitySample>,
    /// Times of mode changes (contact switches).
    pub event_times: Vec<f64>,
    pub failure: Option<sim::Failure>,
    pub stats: Stats,
    /// Per-wheel contact radii per record and the switch times (wheels plant).
    pub contact: Option<ContactLog>,
}

/// The simulator settings a scenario implies.
pub fn sim_config(s: &Scenario) -> SimConfig {
    SimConfig {
        duration: s.duration,
        timing: if s.controller.sample_time > 0.0 {
            Timing::Sampled {
                period: s.controller.sample_time,
            }
        } else {
            Timing::Continuous {
                output_interval: CONTINUOUS_OUTPUT_INTERVAL,
            }
        },
        integrator: match s.plant.integrator {
            Integrator::Rk4 { step } => IntegratorConfig::Rk4 { step },
            Integrator::Dopri5 {
                rtol,
                atol,
                max_step,
            } => IntegratorConfig::Dopri5 {
                rtol,
                atol,
                max_step,
            },
        },
        max_distance: sim::MAX_TRACKING_ERROR_M,
        max_speed: sim::MAX_VELOCITY_ERROR,
    }
}

/// Simulates a validated scenario.
pub fn run(s: &Scenario) -> Run {
    // The robot parameters were validated when the scenario was loaded.
    let model =
        Model::new(s.robot).unwrap_or_else(|e| unreachable!("validated parameters rejected: {e}"));
    let mut controller = s.controller.build(model);
    let mut sensor = NoisySensor::new(s.sensor);
    let q0 = match s.initial_pose {
        Some(p) => Vector3::from(p),
        None => s.reference.sample(0.0).q,
    };
    let v0 = Vector3::from(s.initial_velocity);
    let cfg = sim_config(s);
    let mut actuator = Driver::new(s.voltage_limit, &s.driver);
    let mut contact = None;
    // The simulated plant: the controller's model, or `[plant.true]` where it differs.
    let plant_model = match s.true_robot {
        Some(p) => {
            Model::new(p).unwrap_or_else(|e| unreachable!("validated parameters rejected: {e}"))
        }
        None => model,
    };
    let (records, event_times, failure, stats) = match s.plant.model {
        PlantModel::Nominal => {
            let plant = NominalPlant { model: plant_model };
            let o = sim::simulate(
                &plant,
                &mut controller,
                &s.reference,
                &mut sensor,
                &mut actuator,
                &q0,
                &v0,
                &cfg,
            );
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
                    s.controller.sample_time,
                )),
            };
            let o = sim::simulate(
                &plant,
                &mut controller,
                &s.reference,
                &mut sensor,
                &mut actuator,
                &q0,
                &v0,
                &cfg,
            );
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
    let held = s.controller.sample_time > 0.0;
    let passivity = stability::passivity_samples(&plant_model, &records, held);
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

/// The JSON document `metrics.json`.
#[derive(Clone, Debug, Serialize)]
pub struct MetricsDoc {
    pub scenario: String,
    #[serde(flatten)]
    pub whole: ErrorMetrics,
    pub windows: Vec<WindowMetrics>,
    pub stability: Option<StabilityCheck>,
    /// The passivity inequality of the plant (eq. 9), see [`stability`].
    pub passivity: Option<PassivityCheck>,
    /// `V` (eq. 10) row by row: rises counted (issue 18), see [`crate::sampled`].
    pub stability_along_run: Option<crate::sampled::MonotonicityCheck>,
    /// Sampled control: eq. (12) at the integrator's sub-steps and the discrete-time
    /// certificate of the zero-order-hold loop, see [`crate::sampled`].
    pub sampled_data: Option<crate::sampled::SampledDataCheck>,
    pub controller: &'static str,
    pub sample_time_s: f64,
    pub duration_s: f64,
    /// False for a partial run.
    pub complete: bool,
    pub failure: Option<FailureDoc>,
    pub contact_switches: usize,
    pub derivative_evaluations: u64,
    /// Per-wheel switch counts and times (wheels plant).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact: Option<wheels_report::ContactDoc>,
    /// The same metrics against the pose the controller read (odometry), and the drift of
    /// that estimate from the true pose; absent when the controller reads the true pose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate: Option<EstimateDoc>,
}

#[derive(Clone, Debug, Serialize)]
pub struct WindowMetrics {
    pub start: f64,
    pub end: f64,
    #[serde(flatten)]
    pub metrics: ErrorMetrics,
}

#[derive(Clone, Debug, Serialize)]
pub struct FailureDoc {
    pub t: f64,
    pub cause: String,
}

impl Run {
    /// The metrics of this run.
    pub fn metrics(&self) -> MetricsDoc {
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
        let whole = metrics::error_metrics(&self.records, 0.0, end).unwrap_or(empty);
        let windows = self
            .scenario
            .windows
            .iter()
            .map(|w| WindowMetrics {
                start: w[0],
                end: w[1],
                metrics: metrics::error_metrics(&self.records, w[0], w[1]).unwrap_or(empty),
            })
            .collect();
        let (stability_along_run, sampled_data) = crate::sampled::for_run(self);
        MetricsDoc {
            scenario: self.scenario.name.clone(),
            whole,
            windows,
            stability: if self.scenario.controller.law.spec().eq12_gains().is_some() {
                metrics::stability_check(&self.lyapunov)
            } else {
                None
            },
            passivity: stability::passivity_check(&self.passivity),
            stability_along_run,
            sampled_data,
            controller: self.scenario.controller.law.name(),
            sample_time_s: self.scenario.controller.sample_time,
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
                MeasurementSpec::Ideal => None,
                MeasurementSpec::Odometry { .. } => Some(wheels_report::estimate(
                    &self.records,
                    &self.scenario.windows,
                    empty,
                )),
            },
        }
    }

    /// Writes `timeseries.csv`.
    pub fn write_timeseries(&self, w: impl Write) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        let mut header: Vec<String> = [
            "t",
            "x",
            "y",
            "theta",
            "x_d",
            "y_d",
            "theta_d",
            "e_x",
            "e_y",
            "e_theta",
            "u1",
            "u2",
            "u3",
            "x_dot",
            "y_dot",
            "theta_dot",
            "x_d_dot",
            "y_d_dot",
            "theta_d_dot",
            "lyapunov",
            "lyapunov_rate",
            "x_hat",
            "y_hat",
            "theta_hat",
            "L1",
            "L2",
            "L3",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for part in ["cmd", "ff_acc", "ff_vel", "shaping", "damping"] {
            for i in 1..=3 {
                header.push(format!("u{i}_{part}"));
            }
        }
        out.write_record(&header)?;
        let mut row: Vec<String> = Vec::with_capacity(header.len());
        for (k, (r, l)) in self.records.iter().zip(&self.lyapunov).enumerate() {
            row.clear();
            let radii = match &self.contact {
                Some(c) => c.radii.get(k).copied().unwrap_or([f64::NAN; 3]),
                None => [self.model.l0(); 3],
            };
            let e = metrics::tracking_error(r);
            let vals = [
                r.t,
                r.q.x,
                r.q.y,
                r.q.z,
                r.reference.q.x,
                r.reference.q.y,
                r.reference.q.z,
                e.x,
                e.y,
                e.z,
                r.u.x,
                r.u.y,
                r.u.z,
                r.q_dot.x,
                r.q_dot.y,
                r.q_dot.z,
                r.reference.q_dot.x,
                r.reference.q_dot.y,
                r.reference.q_dot.z,
                l.v,
                l.rate_direct,
                r.measurement.q.x,
                r.measurement.q.y,
                r.measurement.q.z,
                radii[0],
                radii[1],
                radii[2],
            ];
            row.extend(vals.iter().map(|v| v.to_string()));
            let c = &r.command;
            for part in [c.u, c.u_ff_acc, c.u_ff_vel, c.u_shaping, c.u_damping] {
                row.extend(part.iter().map(|v| v.to_string()));
            }
            out.write_record(&row)?;
        }
        out.flush()?;
        Ok(())
    }
}
