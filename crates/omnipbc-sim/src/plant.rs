//! Plants: what the simulator integrates. The model (parameters) is the plant value; the
//! state is a plain `Copy` vector owned by the simulator.

use crate::ode::OdeState;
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
    /// `x' = f(t, x, mode, u)`, `u` the voltages at the motor terminals.
    fn derivative(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
    ) -> Self::State;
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
