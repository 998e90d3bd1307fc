//! The excitation experiment (`omnipbc excite`): voltages per direction as WPILib's SysId
//! runs them, quasistatic ramps and dynamic steps, forwards and backwards, then a held-out
//! block of random multi-level steps in all directions at once for validation.
//!
//! Directions are body-frame: the wheel voltages `u = B_0^-1 e_d` for `d` = x, y, rotation,
//! scaled so that the largest wheel voltage is the amplitude. Every segment's length follows
//! the robot file's time constants `M_ii / D_ii` (eq. 5), so a ramp is slow against the
//! robot (quasistatic) and a step lasts until the speed has settled.

use super::log::{Log, Motion};
use crate::report;
use crate::rng::SplitMix64;
use crate::scenario::Scenario;
use crate::sim::Timing;
use nalgebra::Vector3;
use omnipbc_core::{ControlOutput, Controller, Measurement, RefSample};
use serde::Serialize;

/// The experiment's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Design {
    /// The largest wheel voltage as a fraction of the voltage limit (0 < f <= 1).
    pub amplitude_fraction: f64,
    /// Seed of the validation block's levels and durations.
    pub seed: u64,
}

impl Default for Design {
    fn default() -> Self {
        Design {
            amplitude_fraction: 0.5,
            seed: 1,
        }
    }
}

/// One named part of the experiment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Segment {
    /// `ramp +x`, `step -rotation`, `validation`, ...
    pub name: String,
    /// s.
    pub start: f64,
    /// s.
    pub end: f64,
}

/// A voltage sequence, one value per sample, held (zero-order hold).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Experiment {
    /// s, the sample time.
    pub sample_time: f64,
    /// s, the total length.
    pub duration: f64,
    /// V, the largest wheel voltage.
    pub amplitude: f64,
    /// V, the voltage limit the amplitude is a fraction of.
    pub voltage_limit: f64,
    /// s, where the validation block starts.
    pub validation_start: f64,
    /// The fraction of the duration the validation block takes (`identify --holdout`).
    pub holdout: f64,
    /// The parts.
    pub segments: Vec<Segment>,
    /// s, per sample.
    #[serde(skip)]
    pub t: Vec<f64>,
    /// V, per sample.
    #[serde(skip)]
    pub u: Vec<[f64; 3]>,
}

/// The voltage limit assumed when the robot file gives none, V.
pub const DEFAULT_VOLTAGE_LIMIT: f64 = 12.0;
/// The sample time used when the robot file's controller is continuous, s.
pub const DEFAULT_SAMPLE_TIME: f64 = 0.01;

/// Designs the experiment for the scenario's robot.
pub fn design(s: &Scenario, d: &Design) -> Experiment {
    let dt = s.controller.timing.period().unwrap_or(DEFAULT_SAMPLE_TIME);
    let limit = s.voltage_limit.unwrap_or(DEFAULT_VOLTAGE_LIMIT);
    let amp = d.amplitude_fraction * limit;
    let model = s.model;
    let (md, dd) = (model.mass_diag(), model.damping_diag());
    let tau = [md.x / dd.x, md.y / dd.y, md.z / dd.z];
    let inv = model.input_inverse(0.0);
    let dirs: [Vector3<f64>; 3] = core::array::from_fn(|i| {
        let v = inv.column(i).into_owned();
        v / v.amax()
    });
    let names = ["x", "y", "rotation"];
    let mut levels: Vec<(usize, Vector3<f64>)> = Vec::new(); // (samples, voltage)
    let mut segments = Vec::new();
    let mut now = 0usize;
    let samples = |secs: f64| ((secs / dt).ceil() as usize).max(2);
    let mut push =
        |name: String, vals: Vec<Vector3<f64>>, segs: &mut Vec<Segment>, now: &mut usize| {
            let n = vals.len();
            segs.push(Segment {
                name,
                start: *now as f64 * dt,
                end: (*now + n) as f64 * dt,
            });
            for v in vals {
                levels.push((1, v));
            }
            *now += n;
        };
    for (i, dir) in dirs.iter().enumerate() {
        let (t_ramp, t_step, t_rest) = (
            (20.0 * tau[i]).max(2.0),
            (10.0 * tau[i]).max(1.0),
            (6.0 * tau[i]).max(0.5),
        );
        for sign in [1.0, -1.0] {
            let sg = if sign > 0.0 { "+" } else { "-" };
            let nr = samples(t_ramp);
            let ramp: Vec<_> = (0..nr)
                .map(|k| dir * (sign * amp * (k as f64 + 1.0) / nr as f64))
                .collect();
            push(
                format!("ramp {sg}{}", names[i]),
                ramp,
                &mut segments,
                &mut now,
            );
            push(
                format!("rest after ramp {sg}{}", names[i]),
                vec![Vector3::zeros(); samples(t_rest)],
                &mut segments,
                &mut now,
            );
            push(
                format!("step {sg}{}", names[i]),
                vec![dir * (sign * amp); samples(t_step)],
                &mut segments,
                &mut now,
            );
            push(
                format!("rest after step {sg}{}", names[i]),
                vec![Vector3::zeros(); samples(t_rest)],
                &mut segments,
                &mut now,
            );
        }
    }
    // The validation block: random levels in all directions, 3 to 15 slow time constants each,
    // until it is 3/7 of the estimation part (30 % of the whole).
    let holdout = 0.3;
    let est = now;
    let slow = tau.iter().fold(0.0f64, |a, t| a.max(*t));
    let mut rng = SplitMix64::new(d.seed);
    let mut val = Vec::new();
    while (val.len() as f64) < est as f64 * holdout / (1.0 - holdout) {
        let mix = Vector3::new(
            2.0 * rng.next_f64() - 1.0,
            2.0 * rng.next_f64() - 1.0,
            2.0 * rng.next_f64() - 1.0,
        );
        let u = dirs[0] * mix.x + dirs[1] * mix.y + dirs[2] * mix.z;
        let u = u * (amp * rng.next_f64() / u.amax().max(1e-12));
        let hold = samples((3.0 + 12.0 * rng.next_f64()) * slow.max(0.05));
        val.extend(std::iter::repeat_n(u, hold));
    }
    push("validation".into(), val, &mut segments, &mut now);
    push(
        "final rest".into(),
        vec![Vector3::zeros(); samples((6.0 * slow).max(0.5))],
        &mut segments,
        &mut now,
    );
    let u: Vec<[f64; 3]> = levels.iter().map(|(_, v)| (*v).into()).collect();
    // One more row at the end (the last sample holds zero).
    let mut u = u;
    u.push([0.0; 3]);
    let t: Vec<f64> = (0..u.len()).map(|k| k as f64 * dt).collect();
    let duration = (u.len() - 1) as f64 * dt;
    let validation_start = segments
        .iter()
        .find(|s| s.name == "validation")
        .map_or(0.0, |s| s.start);
    Experiment {
        sample_time: dt,
        duration,
        amplitude: amp,
        voltage_limit: limit,
        validation_start,
        holdout: 1.0 - validation_start / duration,
        segments,
        t,
        u,
    }
}

impl Experiment {
    /// Writes `t, u1, u2, u3` as CSV.
    pub fn write_csv(&self, w: impl std::io::Write) -> csv::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(["t", "u1", "u2", "u3"])?;
        for (t, u) in self.t.iter().zip(&self.u) {
            out.write_record([*t, u[0], u[1], u[2]].iter().map(|v| v.to_string()))?;
        }
        out.flush()?;
        Ok(())
    }
}

/// Plays a voltage sequence, one value per sample, whatever it measures.
#[derive(Clone, Debug)]
pub struct Playback {
    /// s.
    pub sample_time: f64,
    /// V, per sample.
    pub u: Vec<[f64; 3]>,
}

impl Controller<f64> for Playback {
    fn update(&mut self, meas: &Measurement<f64>, _: &RefSample<f64>) -> ControlOutput<f64> {
        let k = ((meas.t / self.sample_time).round() as usize).min(self.u.len() - 1);
        let z = Vector3::zeros();
        ControlOutput {
            u: Vector3::from(self.u[k]),
            u_ff_acc: z,
            u_ff_vel: z,
            u_shaping: z,
            u_damping: z,
        }
    }
}

/// Simulates the experiment on the scenario's plant (its `[plant]`, `[driver]`,
/// `[measurement]` and `[sensor]`), open loop from rest at the initial pose, and returns the
/// log a robot would record: the commanded voltages and the measured pose. `Err` with the
/// simulator's reason when the run fails.
pub fn simulate(s: &Scenario, e: &Experiment) -> Result<Log, String> {
    let mut sc = s.clone();
    sc.duration = e.duration;
    // Without an actuation delay: the log's voltages are the ones applied.
    sc.controller.timing = Timing::sampled(e.sample_time);
    sc.initial_velocity = [0.0; 3];
    let mut play = Playback {
        sample_time: e.sample_time,
        u: e.u.clone(),
    };
    let (records, _, failure, _, _) = report::simulate_with(&sc, &mut play);
    if let Some(f) = failure {
        return Err(format!("at t = {} s: {}", f.t, f.cause));
    }
    Ok(Log {
        t: records.iter().map(|r| r.t).collect(),
        u: records.iter().map(|r| r.command.u.into()).collect(),
        motion: Motion::Pose(records.iter().map(|r| r.measurement.q.into()).collect()),
        lines: (2..records.len() as u64 + 2).collect(),
    })
}
