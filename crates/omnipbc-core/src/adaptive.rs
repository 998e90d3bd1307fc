//! An adaptive extension of eq. (11): a per-wheel voltage bias, estimated on line without
//! measuring it, compensates unmodelled friction and (part of) the contact-radius error (the
//! paper's stated future work, "Conclusions").

use crate::controller::{ControlOutput, Controller, Measurement};
use crate::trajectory::RefSample;
use crate::{EnergyShaping, Model, Real};
use nalgebra::{Matrix3, Vector3};

/// Eq. (11) minus an estimated per-wheel voltage bias `delta_hat`:
///
/// ```text
/// u            = B^-1 (M q_d'' + (C + D) q_d' - K_p e) - delta_hat
/// delta_hat'   = Gamma B(theta)^T (e' + lambda e),   projected onto |delta_hat_i| <= delta_max
/// ```
///
/// The plant is taken to be `M q'' + (C + D) q' = B (u + delta)` with `delta` an unknown,
/// constant (or slowly varying) voltage per wheel: Coulomb friction and the load a wrong
/// lever arm puts on each motor both appear there. With `V_a = 1/2 e'^T M e' + 1/2 e^T K_p e
/// + lambda e^T M e' + 1/2 delta~^T Gamma^-1 delta~` the update cancels every `delta~` term
/// and leaves `V_a' = -e'^T (D - lambda M) e' - lambda e^T K_p e - lambda e^T (C + D) e'`,
/// negative definite in `(e, e')` for small `lambda`; docs/comparison.md states the bounds.
///
/// Velocity-free: `B^T e' = d/dt(B^T e) - theta' (dB/dtheta)^T e`, so the law is implemented as
/// `delta_hat = z + Gamma B^T e` with `z' = Gamma (lambda B^T e - theta' (R J B_0)^T e)`,
/// integrated by forward Euler at the sample time. It reads the pose and `theta'` only, like
/// eq. (11). The estimate starts at zero.
///
/// Parts as for [`EnergyShaping`], with `-delta_hat` added to `u_shaping` (it is feedback on
/// the pose error and its integral).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveBias<T: Real> {
    law: EnergyShaping<T>,
    gamma: Vector3<T>,
    lambda: T,
    bias_limit: T,
    sample_time: T,
    /// `z = delta_hat - Gamma B^T e`; `None` before the first sample.
    z: Option<Vector3<T>>,
    delta_hat: Vector3<T>,
}

impl<T: Real> AdaptiveBias<T> {
    /// `kp` as eq. (11) (V/m, V/rad); `gamma` the adaptation gain per wheel (V/m:
    /// `delta_hat' = Gamma B^T (e' + lambda e)` with `B^T e'` in m/s); `lambda` (1/s) the
    /// weight of `e` in the update; `bias_limit` the projection bound (V); `sample_time`
    /// (s, > 0), the interval between calls of [`Controller::update`].
    pub fn new(
        model: Model<T>,
        kp: Vector3<T>,
        gamma: Vector3<T>,
        lambda: T,
        bias_limit: T,
        sample_time: T,
    ) -> Self {
        AdaptiveBias {
            law: EnergyShaping::passivity(model, kp),
            gamma,
            lambda,
            bias_limit,
            sample_time,
            z: None,
            delta_hat: Vector3::zeros(),
        }
    }
    /// The current estimate `delta_hat` (V per wheel).
    pub fn estimate(&self) -> Vector3<T> {
        self.delta_hat
    }
}

impl<T: Real> Controller<T> for AdaptiveBias<T> {
    fn update(&mut self, meas: &Measurement<T>, r: &RefSample<T>) -> ControlOutput<T> {
        let mut out = self.law.update(meas, r);
        let model = self.law.model();
        let th = meas.q.z;
        let e = meas.q - r.q;
        let b = model.input(th);
        let bt_e = b.transpose() * e;
        let g_bt_e = self.gamma.component_mul(&bt_e);
        let lim = self.bias_limit;
        let z = *self.z.get_or_insert(-g_bt_e); // delta_hat(0) = 0
        let delta_hat = (z + g_bt_e).map(|v| v.clamp(-lim, lim));
        // dB/dtheta = R J B_0, J = [[0,-1,0],[1,0,0],[0,0,0]].
        let zero = T::zero();
        let j = Matrix3::new(
            zero,
            -T::one(),
            zero,
            T::one(),
            zero,
            zero,
            zero,
            zero,
            zero,
        );
        let db = Model::world_from_body(th) * j * model.body_input();
        let z_dot = self
            .gamma
            .component_mul(&(bt_e * self.lambda - db.transpose() * e * meas.q_dot.z));
        // Projection: keep the estimate that the next sample sees inside the box.
        let next = (delta_hat + z_dot * self.sample_time).map(|v| v.clamp(-lim, lim));
        self.z = Some(next - g_bt_e);
        self.delta_hat = delta_hat;
        out.u_shaping -= delta_hat;
        out.u -= delta_hat;
        out
    }
    fn state(&self) -> Option<Vector3<T>> {
        Some(self.estimate())
    }
}
