//! Measurement noise: the `[sensor]` table. A seeded Gaussian error on the measured pose and
//! velocity, drawn once per controller sample, stands in for encoder quantization and
//! noise until an encoder model replaces it ([`NoisySensor`] is an ordinary [`Sensor`]).

use crate::plant::Plant;
use crate::rng::SplitMix64;
use crate::sim::Sensor;
use nalgebra::Vector3;
use omnipbc_core::Measurement;

/// The `[sensor]` table: standard deviations of independent zero-mean Gaussian errors.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SensorSpec {
    /// On `[x, y, theta]`: m, m, rad.
    pub pose_noise: [f64; 3],
    /// On `[x', y', theta']` (world frame): m/s, m/s, rad/s.
    pub velocity_noise: [f64; 3],
    /// Seed of the generator: the same seed gives the same noise, bit for bit.
    pub seed: u64,
}

impl SensorSpec {
    /// True if any standard deviation is positive.
    pub fn is_noisy(&self) -> bool {
        self.pose_noise
            .iter()
            .chain(&self.velocity_noise)
            .any(|s| *s > 0.0)
    }
}

/// The true state plus the `[sensor]` noise. With no noise it is exactly the ideal sensor.
#[derive(Clone, Copy, Debug)]
pub struct NoisySensor {
    spec: SensorSpec,
    rng: SplitMix64,
}

impl NoisySensor {
    /// The sensor for the `[sensor]` table `spec`, its generator seeded with `spec.seed`.
    pub fn new(spec: SensorSpec) -> Self {
        NoisySensor {
            spec,
            rng: SplitMix64::new(spec.seed),
        }
    }
    fn draw(&mut self, sigma: &[f64; 3]) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            if sigma[i] > 0.0 {
                sigma[i] * self.rng.next_gaussian()
            } else {
                0.0
            }
        })
    }
}

impl<P: Plant> Sensor<P> for NoisySensor {
    fn measure(&mut self, t: f64, plant: &P, x: &P::State) -> Measurement<f64> {
        let q = plant.pose(x);
        let q_dot = plant.velocity(x);
        if !self.spec.is_noisy() {
            return Measurement::new(t, q, q_dot);
        }
        let nq = self.draw(&self.spec.pose_noise.clone());
        let nv = self.draw(&self.spec.velocity_noise.clone());
        Measurement::new(t, q + nq, q_dot + nv)
    }
}
