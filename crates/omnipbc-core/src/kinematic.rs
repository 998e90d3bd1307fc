//! The controller most deployed omni robots run: a kinematic outer loop and a speed loop per
//! wheel (as in the ros2_controllers omni wheel drive controller, whose wheel speed commands
//! a motor driver then tracks with a PI loop on the encoder speed).

use crate::controller::{ControlOutput, Controller, Measurement};
use crate::trajectory::RefSample;
use crate::{Model, Real};
use nalgebra::{Matrix3, Vector3};

/// Kinematic control with a per-wheel PI voltage loop.
///
/// ```text
/// v_ref     = q_d' - K e                          world-frame velocity: feedforward + P (K = diag(kp), 1/s)
/// w_ref     = B_0^T R(theta)^T v_ref / r          inverse kinematics: wheel speeds, rad/s
/// w         = B_0^T R(theta)^T q' / r             measured wheel speeds (from the measured body velocity)
/// I        += ki (w_ref - w) T_s,  |I_i| <= I_max  integral, clamped (anti-windup)
/// u         = kff w_ref + kv (w_ref - w) + I      volts per wheel
/// ```
///
/// `kff` is the steady-state voltage per wheel speed (V s/rad); [`Kinematic::model_feedforward`]
/// gives the nominal model's `beta1 r / beta2`. The wheel speeds come from the measured
/// world-frame velocity; with encoder speeds they are what the encoders read.
///
/// Parts: `u_ff_vel = (kff + kv) w(q_d')`, `u_shaping = (kff + kv) w(-K e) + I` (position P
/// correction and integral), `u_damping = -kv w` (the speed feedback), `u_ff_acc = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematic<T: Real> {
    /// `B_0^T / r`: wheel speeds from a body velocity.
    wheels_from_body: Matrix3<T>,
    kp: Vector3<T>,
    kv: T,
    ki: T,
    kff: T,
    integral_limit: T,
    sample_time: T,
    /// The integral term `I`, V.
    integral: Vector3<T>,
}

impl<T: Real> Kinematic<T> {
    /// `kp` position gains (1/s), `kv` (V s/rad), `ki` (V/rad), `kff` (V s/rad), the integral
    /// clamp `integral_limit` (V) and the sample time `sample_time` (s, > 0) at which
    /// [`Controller::update`] is called.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &Model<T>,
        kp: Vector3<T>,
        kv: T,
        ki: T,
        kff: T,
        integral_limit: T,
        sample_time: T,
    ) -> Self {
        let r = model.params().wheel_radius();
        Kinematic {
            wheels_from_body: model.body_input().transpose() / r,
            kp,
            kv,
            ki,
            kff,
            integral_limit,
            sample_time,
            integral: Vector3::zeros(),
        }
    }
    /// `beta1 r / beta2`: the voltage that holds a wheel at 1 rad/s against back-EMF and
    /// viscous friction in the nominal model (eq. (5)'s `D` per wheel).
    pub fn model_feedforward(model: &Model<T>) -> T {
        model.beta1() * model.params().wheel_radius() / model.beta2()
    }
    /// The integral term `I`, V.
    pub fn integral(&self) -> Vector3<T> {
        self.integral
    }
    /// Wheel speeds (rad/s) of a world-frame velocity at heading `theta`.
    pub fn wheel_speeds(&self, theta: T, q_dot: &Vector3<T>) -> Vector3<T> {
        let r_t: Matrix3<T> = Model::world_from_body(theta).transpose();
        self.wheels_from_body * (r_t * q_dot)
    }
}

impl<T: Real> Controller<T> for Kinematic<T> {
    fn update(&mut self, meas: &Measurement<T>, r: &RefSample<T>) -> ControlOutput<T> {
        let th = meas.q.z;
        let e = meas.q - r.q;
        let w_ff = self.wheel_speeds(th, &r.q_dot);
        let w_p = self.wheel_speeds(th, &(-e.component_mul(&self.kp)));
        let w_ref = w_ff + w_p;
        let w = self.wheel_speeds(th, &meas.q_dot);
        let lim = self.integral_limit;
        self.integral = (self.integral + (w_ref - w) * (self.ki * self.sample_time))
            .map(|v| v.clamp(-lim, lim));
        let g = self.kff + self.kv;
        let u_ff_vel = w_ff * g;
        let u_shaping = w_p * g + self.integral;
        let u_damping = -(w * self.kv);
        ControlOutput::from_parts(Vector3::zeros(), u_ff_vel, u_shaping, u_damping)
    }
    fn state(&self) -> Option<Vector3<T>> {
        Some(self.integral)
    }
}
