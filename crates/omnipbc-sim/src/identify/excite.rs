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

/// The signal of the estimation part.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Signal {
    /// Quasistatic ramps and dynamic steps per direction, forwards and backwards (SysId).
    #[default]
    Steps,
    /// A maximum-length pseudo-random binary sequence in each direction at once, the same
    /// sequence shifted by a third of its period between directions.
    Prbs,
    /// A random-phase multisine in each direction at once, on interleaved harmonics (x on
    /// `1, 4, 7, ...`, y on `2, 5, 8, ...`, rotation on `3, 6, 9, ...` of `1 / period`).
    Multisine,
}

/// The experiment's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Design {
    /// The largest wheel voltage as a fraction of the voltage limit (0 < f <= 1).
    pub amplitude_fraction: f64,
    /// Seed of the validation block's levels and durations, and of the multisine's phases and
    /// the PRBS's start.
    pub seed: u64,
    /// The estimation part's signal.
    pub signal: Signal,
}

impl Default for Design {
    fn default() -> Self {
        Design {
            amplitude_fraction: 0.5,
            seed: 1,
            signal: Signal::Steps,
        }
    }
}

/// How often the PRBS or multisine period repeats (the first one holds the start-up).
pub const REPEATS: usize = 3;

/// `(order, tap)` of maximum-length Fibonacci shift registers `x^order + x^tap + 1`.
const TAPS: [(u32, u32); 10] = [
    (5, 3),
    (6, 5),
    (7, 6),
    (9, 5),
    (10, 7),
    (11, 9),
    (15, 14),
    (17, 14),
    (18, 11),
    (20, 17),
];

/// The maximum-length sequence (`2^order - 1` values of +-1) of the shift register
/// `x^order + x^tap + 1` started at `state` (nonzero, taken modulo `2^order`); `None` for an
/// order without a listed tap.
pub fn max_length_sequence(order: u32, state: u64) -> Option<Vec<f64>> {
    let &(n, m) = TAPS.iter().find(|(n, _)| *n == order)?;
    let mask = (1u64 << n) - 1;
    let mut s = (state & mask).max(1);
    Some(
        (0..mask)
            .map(|_| {
                let bit = ((s >> (n - 1)) ^ (s >> (m - 1))) & 1;
                s = ((s << 1) | bit) & mask;
                if bit == 1 {
                    1.0
                } else {
                    -1.0
                }
            })
            .collect(),
    )
}

/// The broadband part: per sample, the body-direction signals (each of peak about 1), its
/// period and band (Hz).
fn broadband(
    signal: Signal,
    dt: f64,
    fast_pole: f64,
    slow_tc: f64,
    seed: u64,
) -> (Vec<Vector3<f64>>, f64, [f64; 2]) {
    let f_hi = (2.0 * fast_pole / core::f64::consts::TAU).min(0.25 / dt);
    let mut rng = SplitMix64::new(seed ^ 0x6d75_6c74_6973_696e);
    match signal {
        Signal::Prbs => {
            // A bit lasts `m` samples: the held sequence's spectrum `sinc^2(pi f T_b)` stays
            // within 3 dB up to 0.44 / T_b >= f_hi.
            let m = ((0.44 / (f_hi * dt)).floor() as usize).max(1);
            let tb = m as f64 * dt;
            let want = (10.0f64).max(100.0 * slow_tc) / tb;
            let &(order, _) = TAPS
                .iter()
                .find(|(n, _)| ((1u64 << n) - 1) as f64 >= want)
                .unwrap_or(&TAPS[TAPS.len() - 1]);
            let seq = max_length_sequence(order, rng.next_u64()).unwrap_or_default();
            let n = seq.len();
            let period = (n * m) as f64 * dt;
            let one: Vec<Vector3<f64>> = (0..n * m)
                .map(|j| {
                    let b = j / m;
                    Vector3::from_fn(|d, _| seq[(b + d * n / 3) % n])
                })
                .collect();
            (one, period, [1.0 / period, 0.44 / tb])
        }
        Signal::Multisine | Signal::Steps => {
            let samples = ((10.0f64).max(100.0 * slow_tc) / dt).ceil() as usize;
            let period = samples as f64 * dt;
            let top = (f_hi * period).floor() as usize;
            let phases: Vec<f64> = (0..=top)
                .map(|_| core::f64::consts::TAU * rng.next_f64())
                .collect();
            let one: Vec<Vector3<f64>> = (0..samples)
                .map(|j| {
                    let t = j as f64 * dt;
                    let mut v = Vector3::zeros();
                    for (k, ph) in phases.iter().enumerate().skip(1) {
                        let w = core::f64::consts::TAU * k as f64 / period;
                        v[(k - 1) % 3] += (w * t + ph).cos();
                    }
                    v
                })
                .collect();
            (one, period, [1.0 / period, top as f64 / period])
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
    /// The estimation part's signal.
    pub signal: Signal,
    /// s, the period of the PRBS or multisine (repeated [`REPEATS`] times); `None` for steps.
    pub period: Option<f64>,
    /// Hz, the band the PRBS or multisine covers: `[1 / period, f_hi]`, `f_hi` twice the
    /// fastest pole `D/M` (at most a quarter of the sample rate); for the PRBS the upper end is
    /// `0.44 / T_b`, where the held sequence's spectrum is 3 dB down.
    pub band: Option<[f64; 2]>,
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
    let mut broad = None;
    if d.signal != Signal::Steps {
        let fast = (dd.x / md.x).max(dd.z / md.z);
        let slow = tau.iter().fold(0.0f64, |a, t| a.max(*t));
        let (one, period, band) = broadband(d.signal, dt, fast, slow, d.seed);
        // Wheel voltages, scaled so that the largest is the amplitude.
        let u: Vec<Vector3<f64>> = one
            .iter()
            .map(|b| dirs[0] * b.x + dirs[1] * b.y + dirs[2] * b.z)
            .collect();
        let peak = u.iter().fold(0.0f64, |a, v| a.max(v.amax())).max(1e-300);
        let vals: Vec<Vector3<f64>> = (0..REPEATS)
            .flat_map(|_| u.iter().map(|v| v * (amp / peak)))
            .collect();
        let name = if d.signal == Signal::Prbs {
            "prbs"
        } else {
            "multisine"
        };
        push(name.into(), vals, &mut segments, &mut now);
        broad = Some((period, band));
    }
    for (i, dir) in dirs
        .iter()
        .enumerate()
        .filter(|_| d.signal == Signal::Steps)
    {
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
        signal: d.signal,
        period: broad.map(|b| b.0),
        band: broad.map(|b| b.1),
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
