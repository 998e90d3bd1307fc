//! Plants: what the simulator integrates. The model (parameters) is the plant value; the
//! state is a plain `Copy` vector owned by the simulator.

use crate::ode::{rk4_step, OdeState};
use nalgebra::{SVector, Vector3};
use omnipbc_core::Model;

/// A robot the simulator can integrate. `Mode` is the discrete part of the plant (which
/// contact radius each wheel has); smooth plants use `()`. The mode is a function of the
/// continuous state ([`Plant::mode`]), and the simulator locates the instants where it
/// changes as events, so `derivative` is only ever evaluated with the mode held fixed.
pub trait Plant {
    /// The continuous state the integrator advances.
    type State: OdeState;
    /// The discrete mode (`()` for smooth plants).
    type Mode: Copy + PartialEq + core::fmt::Debug;

    /// The state for pose `q0` and world-frame velocity `q_dot0`.
    fn initial_state(&self, q0: &Vector3<f64>, q_dot0: &Vector3<f64>) -> Self::State;
    /// The mode the plant is in at `x` (right-continuous in time).
    fn mode(&self, x: &Self::State) -> Self::Mode;
    /// The mode after `current` at `(t, x)` under the voltage `u`. Plants whose discrete
    /// state has memory or depends on the input (stick-slip friction) override this; the
    /// simulator locates its changes as events too. Default: [`Plant::mode`].
    fn next_mode(
        &self,
        _t: f64,
        x: &Self::State,
        _u: &Vector3<f64>,
        _current: Self::Mode,
    ) -> Self::Mode {
        self.mode(x)
    }
    /// For locating an event faster than by bisection: a function of the state that is
    /// continuous through the mode change between `lo` (in mode `mode`) and `hi` (where
    /// [`Plant::next_mode`] differs), negative on `lo`'s side and zero where the change
    /// happens, evaluated at `x` (a state of the same step between the two). `None` (the
    /// default) when the plant has no such function for this change: the simulator bisects.
    /// The simulator decides every bracket by the mode alone, so a residual only guides
    /// where it looks, and a poor one costs steps, never the instant's accuracy.
    fn event_residual(
        &self,
        _lo: &Self::State,
        _hi: &Self::State,
        _mode: Self::Mode,
        _x: &Self::State,
    ) -> Option<f64> {
        None
    }
    /// `x' = f(t, x, mode, u)`, `u` the voltages at the motor terminals.
    fn derivative(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
    ) -> Self::State;
    /// One classical RK4 step of length `h` from `(t, x)` under the voltage `u` held over the
    /// whole step, in mode `mode`: exactly [`rk4_step`] on [`Plant::derivative`] (the
    /// default). A plant may override it to reuse work between the four stages (the nominal
    /// plant computes `B_0 u` once and one `sin_cos`); it must compute the same step to
    /// round-off, which `tests/it/plants.rs` checks against the default.
    fn rk4_held(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
        h: f64,
    ) -> Self::State {
        rk4_step(&mut |tt, xx| self.derivative(tt, xx, mode, u), t, x, h)
    }
    /// The pose `q = [x, y, theta]`.
    fn pose(&self, x: &Self::State) -> Vector3<f64>;
    /// The world-frame velocity `q'`.
    fn velocity(&self, x: &Self::State) -> Vector3<f64>;
    /// The world-frame acceleration `q''` at `x` under `u`.
    fn acceleration(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
    ) -> Vector3<f64>;
}

/// The paper's nominal model, eq. (5), with state `[q, q']` in the world frame.
#[derive(Clone, Copy, Debug)]
pub struct NominalPlant {
    /// The model whose eq. (5) is integrated.
    pub model: Model<f64>,
}

impl Plant for NominalPlant {
    type State = SVector<f64, 6>;
    type Mode = ();

    fn initial_state(&self, q0: &Vector3<f64>, q_dot0: &Vector3<f64>) -> Self::State {
        SVector::<f64, 6>::new(q0.x, q0.y, q0.z, q_dot0.x, q_dot0.y, q_dot0.z)
    }
    fn mode(&self, _x: &Self::State) {}
    #[inline]
    fn derivative(&self, _t: f64, x: &Self::State, _mode: (), u: &Vector3<f64>) -> Self::State {
        let q = x.fixed_rows::<3>(0).into_owned();
        let q_dot = x.fixed_rows::<3>(3).into_owned();
        let q_ddot = self.model.acceleration(&q, &q_dot, u); // eq. (5)
        SVector::<f64, 6>::new(q_dot.x, q_dot.y, q_dot.z, q_ddot.x, q_ddot.y, q_ddot.z)
    }
    fn rk4_held(
        &self,
        _t: f64,
        x: &Self::State,
        _mode: (),
        u: &Vector3<f64>,
        h: f64,
    ) -> Self::State {
        let m = &self.model;
        let body_u = m.body_input() * u; // B_0 u, constant over the step
        let (s0, c0) = x[2].sin_cos();
        // Eq. (5) at a stage with velocity `v` whose heading is theta_0 + delta: sin and cos
        // of it from those of theta_0 by the angle-sum formulas, with sin(delta), cos(delta)
        // from their series. The pose enters eq. (5) only through the heading, so the stages'
        // positions are never formed.
        let accel = |v: &Vector3<f64>, delta: f64| -> Vector3<f64> {
            let (s, c) = stage_sin_cos(s0, c0, delta);
            m.acceleration_rotated(s, c, v, &body_u) // eq. (5)
        };
        let v1 = Vector3::new(x[3], x[4], x[5]);
        let a1 = accel(&v1, 0.0);
        let v2 = v1 + a1 * (0.5 * h);
        let a2 = accel(&v2, 0.5 * h * v1.z);
        let v3 = v1 + a2 * (0.5 * h);
        let a3 = accel(&v3, 0.5 * h * v2.z);
        let v4 = v1 + a3 * h;
        let a4 = accel(&v4, h * v3.z);
        // x + h/6 k1 + h/3 k2 + h/3 k3 + h/6 k4, k_i = (v_i, a_i), summed in that order.
        let (w1, w2) = (h / 6.0, h / 3.0);
        let q = Vector3::new(x[0], x[1], x[2]) + v1 * w1 + v2 * w2 + v3 * w2 + v4 * w1;
        let v = v1 + a1 * w1 + a2 * w2 + a3 * w2 + a4 * w1;
        SVector::<f64, 6>::new(q.x, q.y, q.z, v.x, v.y, v.z)
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        x.fixed_rows::<3>(0).into_owned()
    }
    fn velocity(&self, x: &Self::State) -> Vector3<f64> {
        x.fixed_rows::<3>(3).into_owned()
    }
    fn acceleration(&self, _t: f64, x: &Self::State, _mode: (), u: &Vector3<f64>) -> Vector3<f64> {
        self.model.acceleration(&self.pose(x), &self.velocity(x), u)
    }
}

/// `(sin(theta_0 + delta), cos(theta_0 + delta))` from `s0 = sin theta_0`, `c0 = cos theta_0`
/// by the angle-sum formulas, with [`small_sin_cos`] of `delta`: the heading of an RK4 stage
/// from the step's initial one, without a `sin_cos` per stage.
#[inline]
pub(crate) fn stage_sin_cos(s0: f64, c0: f64, delta: f64) -> (f64, f64) {
    if delta == 0.0 {
        (s0, c0)
    } else {
        let (sd, cd) = small_sin_cos(delta);
        (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
    }
}

/// `(sin d, cos d)`. For `|d| <= 0.01` rad (a stage's heading change: 0.01 rad in 1 ms is
/// 10 rad/s) from the Taylor series to `d^7` and `d^8`, whose remainders are below
/// `d^9 / 9! < 3e-24` (far below one unit in the last place of the result); else from
/// `sin_cos`.
#[inline]
pub fn small_sin_cos(d: f64) -> (f64, f64) {
    if d.abs() > 0.01 {
        return d.sin_cos();
    }
    let d2 = d * d;
    // The coefficients as products by reciprocals (a division costs several multiplications).
    let sin = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0))));
    let cos = 1.0
        - d2 * 0.5
            * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0))));
    (sin, cos)
}
