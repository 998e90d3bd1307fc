//! Hardware between the controller and the plant: the motor driver (PWM resolution, dead
//! zone, after the contract's voltage limit) as an actuator, and what the controller reads
//! (ideal, or odometry from quadrature encoders). Their scenario keys are parsed in
//! `scenario::hardware` (reference: docs/plant.md).

use crate::sim::Actuator;
use nalgebra::Vector3;
use omnipbc_core::VoltageLimit;

// ---------------------------------------------------------------- validated types

/// The motor driver: `u -> voltage limit (clamp or scale) -> PWM quantisation -> dead zone`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DriverSpec {
    /// Duty-cycle steps between 0 and full voltage (the PWM's resolution); the voltage step
    /// is `voltage_limit / pwm_levels`.
    pub pwm_levels: Option<u32>,
    /// V: the driver's output is 0 for `|u| <= dead_zone`, else `u - dead_zone sign(u)`.
    pub dead_zone: Option<f64>,
}

/// Incremental encoders on the motor shafts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderSpec {
    /// Lines (pulses per channel) per motor revolution.
    pub counts_per_revolution: u32,
    /// Count every edge of both channels (x4).
    pub quadrature: bool,
    /// Standard deviation of the edge position noise, in counts (0: none).
    pub noise_counts: f64,
    /// Seed of the edge-noise generator.
    pub seed: u64,
    /// Where in its count each encoder starts, in counts (0 <= f < 1): the count is
    /// `floor(phi N / (2 pi) + phase + noise)` (an encoder's position against its edges at
    /// power-up).
    pub phase: [f64; 3],
}

impl EncoderSpec {
    /// Counts per wheel revolution: lines x (4 with quadrature) x gear ratio.
    pub fn counts_per_wheel_revolution(&self, gear_ratio: f64) -> f64 {
        let edges = if self.quadrature { 4.0 } else { 1.0 };
        self.counts_per_revolution as f64 * edges * gear_ratio
    }
}

/// What the controller reads.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum MeasurementSpec {
    /// The true pose and velocity.
    #[default]
    Ideal,
    /// Pose integrated from the wheel angles by Euler's method at the sample time with `L_0`;
    /// the wheel angles from encoders, or exact when `encoder` is `None`.
    Odometry {
        /// The encoders; `None` = exact wheel angles.
        encoder: Option<EncoderSpec>,
    },
}

/// The driver as an [`Actuator`].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Driver {
    /// The voltage limit and its mode: the core's, the one a firmware calls.
    pub limit: VoltageLimit<f64>,
    /// V; quantisation step of the PWM.
    pub pwm_step: Option<f64>,
    /// V.
    pub dead_zone: Option<f64>,
}

impl Driver {
    /// The driver for the scenario's `voltage_limit` (V) and `[driver]` table: PWM step
    /// `limit / pwm_levels` when both are given.
    pub fn new(limit: VoltageLimit<f64>, spec: &DriverSpec) -> Self {
        Driver {
            limit,
            pwm_step: match (limit.limit, spec.pwm_levels) {
                (Some(l), Some(n)) => Some(l / n as f64),
                _ => None,
            },
            dead_zone: spec.dead_zone,
        }
    }

    /// One wheel's voltage through the driver, clamped to the limit on its own.
    pub fn apply_one(&self, u: f64) -> f64 {
        let v = match self.limit.limit {
            Some(l) => u.clamp(-l, l),
            None => u,
        };
        self.after_limit(v)
    }

    /// PWM quantisation and dead zone of a voltage already within the limit.
    fn after_limit(&self, mut v: f64) -> f64 {
        if let Some(q) = self.pwm_step {
            // The duty cycle is an integer number of steps; round to the nearest.
            v = (v / q).round() * q;
        }
        if let Some(d) = self.dead_zone {
            v = if v.abs() <= d {
                0.0
            } else {
                v - d * v.signum()
            };
        }
        v
    }
}

impl Actuator<f64> for Driver {
    fn apply(&mut self, u: &Vector3<f64>) -> Vector3<f64> {
        // The limit is the core's (the one a firmware calls), then the driver's own effects.
        self.limit.limit(u).map(|v| self.after_limit(v))
    }
}
