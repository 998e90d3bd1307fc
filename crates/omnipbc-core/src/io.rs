//! The robot's input and output as a firmware and the simulator both implement them: small
//! traits with one required method and `&mut T` blanket impls, as embedded-hal does. A
//! board implements [`Sensor`] over its encoders and odometry and [`Actuator`] over its PWM
//! outputs; the simulator implements them over its plant. Both then run the very same
//! [`sample`]: measure at `t_k`, compute `u_k`, apply it (docs/simulator.md, "One sample").

use crate::controller::{ControlOutput, Controller, Measurement};
use crate::trajectory::RefSample;
use crate::Real;
use nalgebra::Vector3;

/// What the controller reads at a sample instant.
pub trait Sensor<T: Real> {
    /// The measurement at time `t` (s).
    fn measure(&mut self, t: T) -> Measurement<T>;
}

/// What turns the controller's voltages into the voltages at the motor terminals (a limit,
/// a driver's PWM and dead zone); returns what reaches the motors.
pub trait Actuator<T: Real> {
    /// Applies the command `u` (V) and returns the voltages that reach the motors.
    fn apply(&mut self, u: &Vector3<T>) -> Vector3<T>;
}

impl<T: Real, S: Sensor<T> + ?Sized> Sensor<T> for &mut S {
    fn measure(&mut self, t: T) -> Measurement<T> {
        (**self).measure(t)
    }
}

impl<T: Real, A: Actuator<T> + ?Sized> Actuator<T> for &mut A {
    fn apply(&mut self, u: &Vector3<T>) -> Vector3<T> {
        (**self).apply(u)
    }
}

/// Each `u_i` clamped to `+-limit` on its own (the scenario's `voltage_limit`); no limit
/// passes `u` through.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VoltageLimit<T: Real> {
    /// V; `None` = no limit.
    pub limit: Option<T>,
}

impl<T: Real> Actuator<T> for VoltageLimit<T> {
    fn apply(&mut self, u: &Vector3<T>) -> Vector3<T> {
        match self.limit {
            Some(l) => u.map(|v| nalgebra::RealField::clamp(v, -l, l)),
            None => *u,
        }
    }
}

/// What one sample produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<T: Real> {
    /// What the controller read.
    pub measurement: Measurement<T>,
    /// What it asked for, with its parts.
    pub command: ControlOutput<T>,
    /// What reached the motors (held until the next sample).
    pub u: Vector3<T>,
}

/// One sample of the sampled-data loop at `t` with the reference sample `reference`:
/// `y = sensor.measure(t)`, `c = controller.update(y, reference)`, `u = actuator.apply(c.u)`.
pub fn sample<T, S, C, A>(
    t: T,
    reference: &RefSample<T>,
    sensor: &mut S,
    controller: &mut C,
    actuator: &mut A,
) -> Sample<T>
where
    T: Real,
    S: Sensor<T> + ?Sized,
    C: Controller<T> + ?Sized,
    A: Actuator<T> + ?Sized,
{
    let measurement = sensor.measure(t);
    let command = controller.update(&measurement, reference);
    let u = actuator.apply(&command.u);
    Sample {
        measurement,
        command,
        u,
    }
}
