//! What the paper's robot controller reads: the pose from odometry (its "Experimental setup"
//! section), from incremental encoders on the motor shafts.
//!
//! At every sample `t_k` (period `T`), with `dphi_k` the wheel angle increments since `t_k-1`
//! as the encoders report them:
//!
//! ```text
//! v_k      = r dphi_k / T                      rim speeds from count differences
//! V_k      = B_0(L_0)^-T v_k                   body velocity, nominal L_0 (inverse of v = B_0^T V)
//! q_hat_k  = q_hat_k-1 + T R(theta_hat_k-1) V_k    Euler's method (eq. 2), as on the MCU
//! ```
//!
//! and the controller reads `q = q_hat_k`, `q' = R(theta_hat_k-1) V_k`. At `t_0` the estimate
//! is the true initial pose and the velocity estimate is 0 (no count difference yet).

use crate::hardware::EncoderSpec;
use crate::noise::NoisySensor;
use crate::plant::Plant;
use crate::sim::Sensor;
use crate::wheels::{WheelsPlant, WheelsState};
use nalgebra::{Matrix3, Vector3};
use omnipbc_core::{Measurement, Model};

pub use crate::rng::Gaussian;

/// Three incremental encoders: the count is `floor(phi N / (2 pi) + phase + noise)`, `N`
/// counts per wheel revolution, `phase` the encoder's start within a count, `noise` Gaussian
/// with the given standard deviation in counts (edge jitter), drawn once per reading.
#[derive(Clone, Copy, Debug)]
pub struct Encoders {
    counts_per_rad: f64,
    noise_counts: f64,
    phase: [f64; 3],
    rng: Gaussian,
}

impl Encoders {
    /// Encoders per `spec` on motors behind a gear of ratio `gear_ratio`, the noise seeded with
    /// `spec.seed`.
    pub fn new(spec: &EncoderSpec, gear_ratio: f64) -> Self {
        Encoders {
            counts_per_rad: spec.counts_per_wheel_revolution(gear_ratio) / core::f64::consts::TAU,
            noise_counts: spec.noise_counts,
            phase: spec.phase,
            rng: Gaussian::new(spec.seed),
        }
    }
    /// The counts of the three encoders at wheel angles `phi`.
    pub fn counts(&mut self, phi: &Vector3<f64>) -> [i64; 3] {
        core::array::from_fn(|i| {
            let noise = if self.noise_counts > 0.0 {
                self.noise_counts * self.rng.sample()
            } else {
                0.0
            };
            (phi[i] * self.counts_per_rad + self.phase[i] + noise).floor() as i64
        })
    }
    /// The wheel angles the counts stand for, rad.
    pub fn angles(&self, counts: &[i64; 3]) -> Vector3<f64> {
        Vector3::from_fn(|i, _| counts[i] as f64 / self.counts_per_rad)
    }
}

/// Euler odometry at the sample time with the nominal `L_0` (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct Odometry {
    period: f64,
    wheel_radius: f64,
    /// `B_0(L_0)^-T`: body velocity from rim speeds.
    body_from_rim: Matrix3<f64>,
    encoders: Option<Encoders>,
    q_hat: Vector3<f64>,
    last_phi: Vector3<f64>,
    started: bool,
}

impl Odometry {
    /// Odometry with `model`'s `r`, `L_0` and gear ratio, every `period` s, from `encoder`
    /// (exact wheel angles when `None`).
    pub fn new(model: &Model<f64>, encoder: Option<&EncoderSpec>, period: f64) -> Self {
        Odometry {
            period,
            wheel_radius: model.params().wheel_radius(),
            body_from_rim: model.input_inverse(0.0).transpose(),
            encoders: encoder.map(|e| Encoders::new(e, model.params().motor().gear_ratio())),
            q_hat: Vector3::zeros(),
            last_phi: Vector3::zeros(),
            started: false,
        }
    }

    fn read_angles(&mut self, plant: &WheelsPlant, x: &WheelsState) -> Vector3<f64> {
        // The encoders sit on the motor shafts: with backlash they see the motor side.
        let phi = plant.encoder_angles(x);
        match &mut self.encoders {
            None => phi,
            Some(e) => {
                let c = e.counts(&phi);
                e.angles(&c)
            }
        }
    }
}

impl Sensor<WheelsPlant> for Odometry {
    fn measure(&mut self, t: f64, plant: &WheelsPlant, x: &WheelsState) -> Measurement<f64> {
        let phi = self.read_angles(plant, x);
        if !self.started {
            self.started = true;
            self.last_phi = phi;
            self.q_hat = plant.pose(x);
            return Measurement::new(t, self.q_hat, Vector3::zeros());
        }
        let rim = (phi - self.last_phi) * (self.wheel_radius / self.period);
        self.last_phi = phi;
        let v_body = self.body_from_rim * rim;
        let q_dot = Model::world_from_body(self.q_hat.z) * v_body; // eq. (2) at theta_hat_k-1
        self.q_hat += q_dot * self.period; // Euler
        Measurement::new(t, self.q_hat, q_dot)
    }
}

/// What the controller of a wheels run reads (`[measurement] kind`), as one sensor type.
#[derive(Clone, Copy, Debug)]
///
/// Either way the measurement also carries each wheel's present contact radius, as the
/// paper's prototype reads it with its absolute encoders (only the contact-aware controller
/// uses it).
pub enum WheelsSensor {
    /// The true state, plus the `[sensor]` noise if any.
    Ideal(NoisySensor),
    /// Euler odometry from the wheel angles ([`Odometry`]).
    Odometry(Odometry),
}

impl Sensor<WheelsPlant> for WheelsSensor {
    fn measure(&mut self, t: f64, plant: &WheelsPlant, x: &WheelsState) -> Measurement<f64> {
        let mut m = match self {
            WheelsSensor::Ideal(s) => s.measure(t, plant, x),
            WheelsSensor::Odometry(o) => o.measure(t, plant, x),
        };
        m.contact_radii = Some(plant.contact_radii(plant.contact_mode(x)));
        m
    }
}
