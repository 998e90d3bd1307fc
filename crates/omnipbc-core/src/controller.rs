//! Controllers: a measurement and a reference sample in, three motor voltages out.

use crate::trajectory::RefSample;
use crate::{Model, Real};
use nalgebra::Vector3;

/// What the robot's controller reads at a sample instant (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<T: Real> {
    /// s.
    pub t: T,
    /// Measured or estimated pose `[x, y, theta]` (m, m, rad).
    pub q: Vector3<T>,
    /// Measured or estimated velocity `q'`. The passivity controller reads only
    /// `q_dot.z = theta'`, as the paper says.
    pub q_dot: Vector3<T>,
    /// Each wheel's present contact radius `L_i` (m), where the robot measures it (the
    /// paper's prototype has absolute encoders for this); `None` where it does not. Only the
    /// contact-aware controller reads it.
    pub contact_radii: Option<[T; 3]>,
}

impl<T: Real> Measurement<T> {
    /// A measurement of pose and velocity only.
    pub fn new(t: T, q: Vector3<T>, q_dot: Vector3<T>) -> Self {
        Measurement {
            t,
            q,
            q_dot,
            contact_radii: None,
        }
    }
}

/// A command and its parts, each already mapped to motor voltages, so that plots can show
/// what each term contributes. `u` is the sum of the parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput<T: Real> {
    /// Motor voltages, V.
    pub u: Vector3<T>,
    /// `B^-1 M q_d''`: feedforward of the desired acceleration.
    pub u_ff_acc: Vector3<T>,
    /// `B^-1 (C + D) q_d'`: feedforward of the desired velocity.
    pub u_ff_vel: Vector3<T>,
    /// `-B^-1 K_p e`: energy shaping.
    pub u_shaping: Vector3<T>,
    /// `-B^-1 K_d e'`: damping injection (zero for `passivity`).
    pub u_damping: Vector3<T>,
}

impl<T: Real> ControlOutput<T> {
    /// The command from its parts (voltages); `u` is their sum by construction.
    pub fn from_parts(
        u_ff_acc: Vector3<T>,
        u_ff_vel: Vector3<T>,
        u_shaping: Vector3<T>,
        u_damping: Vector3<T>,
    ) -> Self {
        ControlOutput {
            u: u_ff_acc + u_ff_vel + u_shaping + u_damping,
            u_ff_acc,
            u_ff_vel,
            u_shaping,
            u_damping,
        }
    }
}

/// A controller. `&mut self` so that controllers with internal state (integrators, filters)
/// fit the same trait; the paper's law has none.
pub trait Controller<T: Real> {
    /// The command for this sample.
    fn update(&mut self, meas: &Measurement<T>, reference: &RefSample<T>) -> ControlOutput<T>;

    /// The law's own state after the last update, per wheel, V, for laws that have one (the
    /// kinematic law's integral term, the adaptive law's bias estimate), so that a run can
    /// record it; `None` for the memoryless laws.
    fn state(&self) -> Option<Vector3<T>> {
        None
    }
}

impl<T: Real, C: Controller<T> + ?Sized> Controller<T> for &mut C {
    fn update(&mut self, meas: &Measurement<T>, reference: &RefSample<T>) -> ControlOutput<T> {
        (**self).update(meas, reference)
    }
    fn state(&self) -> Option<Vector3<T>> {
        (**self).state()
    }
}

/// The paper's law, eq. (11): `u = B^-1 (M q_d'' + (C(theta') + D) q_d' - K_p e)`, and with a
/// non-zero `K_d` the PD+ law of Paden and Panja, `... - K_d e'`.
///
/// With `kd = 0` (kind `passivity`) it reads only the pose and `theta'`: `C` is evaluated at
/// the measured `theta'`, and no other velocity enters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyShaping<T: Real> {
    model: Model<T>,
    kp: Vector3<T>,
    kd: Vector3<T>,
}

impl<T: Real> EnergyShaping<T> {
    /// Eq. (11) with gain `K_p = diag(kp)` (V/m, V/m, V/rad).
    pub fn passivity(model: Model<T>, kp: Vector3<T>) -> Self {
        EnergyShaping {
            model,
            kp,
            kd: Vector3::zeros(),
        }
    }
    /// PD+: eq. (11) plus damping injection `- K_d e'`, `K_d = diag(kd)`.
    pub fn pd_plus(model: Model<T>, kp: Vector3<T>, kd: Vector3<T>) -> Self {
        EnergyShaping { model, kp, kd }
    }
    /// The model the controller uses.
    pub fn model(&self) -> &Model<T> {
        &self.model
    }
    /// diag(K_p).
    pub fn kp(&self) -> Vector3<T> {
        self.kp
    }
    /// diag(K_d).
    pub fn kd(&self) -> Vector3<T> {
        self.kd
    }
    /// [`Controller::update`] with `(s, c) = (sin theta, cos theta)` of the measured heading
    /// `meas.q.z` given, for a caller that has formed them already (the simulator, whose
    /// plant takes the same `sin_cos` at the same state). `update` is this with
    /// `meas.q.z.sin_cos()`: the same numbers.
    #[inline]
    pub fn update_rotated(
        &self,
        meas: &Measurement<T>,
        r: &RefSample<T>,
        s: T,
        c: T,
    ) -> ControlOutput<T> {
        let m = &self.model;
        let e = meas.q - r.q;
        let u_ff_acc = m.voltages_for(s, c, &r.q_ddot.component_mul(&m.mass_diag())); // eq. (11), M q_d''
        let u_ff_vel = m.voltages_for(s, c, &m.coriolis_damping(meas.q_dot.z, &r.q_dot)); // eq. (11), (C + D) q_d'
        let u_shaping = -m.voltages_for(s, c, &e.component_mul(&self.kp)); // eq. (11), -K_p e
        let u_damping = if self.kd == Vector3::zeros() {
            Vector3::zeros()
        } else {
            let e_dot = meas.q_dot - r.q_dot;
            -m.voltages_for(s, c, &e_dot.component_mul(&self.kd))
        };
        ControlOutput::from_parts(u_ff_acc, u_ff_vel, u_shaping, u_damping)
    }
}

impl<T: Real> Controller<T> for EnergyShaping<T> {
    #[inline]
    fn update(&mut self, meas: &Measurement<T>, r: &RefSample<T>) -> ControlOutput<T> {
        // B^-1 = B_0^-1 R(theta)^T with one sin_cos, applied to each world-frame part.
        let (s, c) = meas.q.z.sin_cos();
        self.update_rotated(meas, r, s, c)
    }
}
