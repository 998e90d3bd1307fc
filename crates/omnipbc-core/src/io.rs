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

/// How a command beyond the voltage limit is brought back within it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LimitMode {
    /// Each `u_i` clamped to `+-limit` on its own (the default): the wheels that are within
    /// the limit keep their voltage, so the direction of the command `B u` may turn.
    #[default]
    Clamp,
    /// The whole vector scaled by `limit / max_i |u_i|` when that is below 1: the largest
    /// `|u_i|` meets the limit and `B u` keeps its direction (docs/controllers.md,
    /// "Saturation").
    Scale,
}

/// The scenario's `voltage_limit` with its `voltage_limit_mode`; no limit passes `u`
/// through.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VoltageLimit<T: Real> {
    /// V; `None` = no limit.
    pub limit: Option<T>,
    /// Clamp each wheel, or scale the vector.
    pub mode: LimitMode,
}

impl<T: Real> VoltageLimit<T> {
    /// Each wheel clamped to `+-limit` (`None`: no limit).
    pub fn clamp(limit: Option<T>) -> Self {
        VoltageLimit {
            limit,
            mode: LimitMode::Clamp,
        }
    }
    /// The vector scaled so that its largest entry meets `+-limit` (`None`: no limit).
    pub fn scale(limit: Option<T>) -> Self {
        VoltageLimit {
            limit,
            mode: LimitMode::Scale,
        }
    }
    /// `u` within the limit: `clamp(u_i, -l, l)` per wheel, or `u min(1, l / max_i |u_i|)`.
    pub fn limit(&self, u: &Vector3<T>) -> Vector3<T> {
        let Some(l) = self.limit else {
            return *u;
        };
        match self.mode {
            LimitMode::Clamp => u.map(|v| nalgebra::RealField::clamp(v, -l, l)),
            LimitMode::Scale => {
                let peak = u.amax();
                if peak > l {
                    u * (l / peak)
                } else if peak <= l {
                    *u
                } else {
                    // NaN in u: clamp what can be clamped, as the per-wheel mode does.
                    u.map(|v| nalgebra::RealField::clamp(v, -l, l))
                }
            }
        }
    }
}

impl<T: Real> Actuator<T> for VoltageLimit<T> {
    fn apply(&mut self, u: &Vector3<T>) -> Vector3<T> {
        self.limit(u)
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
