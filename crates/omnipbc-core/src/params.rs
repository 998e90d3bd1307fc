//! Robot and motor parameters (the paper's Table 1), validated once on construction.

use crate::Real;
use core::fmt;

/// The motor's back-EMF constant `k_b`, given either way a datasheet gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BackEmf<T> {
    /// A speed constant in rpm/V (Maxon datasheets): `k_b = 60 / (2 pi k_n)` V s/rad.
    SpeedConstantRpmPerVolt(T),
    /// The back-EMF constant itself in V s/rad.
    VoltSecondPerRad(T),
}

impl<T: Real> BackEmf<T> {
    /// `k_b` in V s/rad.
    pub fn volt_second_per_rad(self) -> T {
        match self {
            BackEmf::SpeedConstantRpmPerVolt(kn) => T::lit(60.0) / (T::two_pi() * kn),
            BackEmf::VoltSecondPerRad(kb) => kb,
        }
    }
}

/// Where each wheel touches the ground, as a distance from the robot's centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactRadius<T> {
    /// Ordinary omni wheels: one contact radius `L_0`.
    Single(T),
    /// A MY wheel-II: an inner and an outer contact radius `D_in`, `D_out`; the model uses
    /// their mean `L_0 = (D_in + D_out) / 2`.
    Dual {
        /// `D_in`, m: the inner contact radius.
        inner: T,
        /// `D_out`, m: the outer contact radius.
        outer: T,
    },
}

impl<T: Real> ContactRadius<T> {
    /// `L_0`, the radius the paper's model uses.
    pub fn mean(self) -> T {
        match self {
            ContactRadius::Single(l) => l,
            ContactRadius::Dual { inner, outer } => (inner + outer) / T::lit(2.0),
        }
    }
}

/// DC motor with gear, referred to the motor shaft (Table 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorParams<T> {
    /// `I_0`, kg m^2: motor, gear train and wheel referred to the motor shaft.
    pub rotor_inertia: T,
    /// `b_0`, N m s/rad.
    pub viscous_friction: T,
    /// `k_t`, N m/A.
    pub torque_constant: T,
    /// `k_b`.
    pub back_emf: BackEmf<T>,
    /// `R_a`, ohm.
    pub armature_resistance: T,
    /// `n`, the gear reduction ratio.
    pub gear_ratio: T,
}

/// The robot: body, wheels, motors. Build it with [`RobotParams::new`], which validates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotParams<T> {
    /// `m`, kg.
    pub mass: T,
    /// `I_v`, kg m^2, about the mass centre.
    pub inertia: T,
    /// `r`, m.
    pub wheel_radius: T,
    /// `L_0` or `D_in`, `D_out`, m.
    pub contact: ContactRadius<T>,
    /// The three identical motors.
    pub motor: MotorParams<T>,
}

/// A parameter that is not physical. `name` is the parameter's scenario key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamError {
    /// Must be a finite number greater than zero.
    NotPositive {
        /// The parameter's scenario key.
        name: &'static str,
        /// The value found.
        value: f64,
    },
    /// Must be a finite number greater than or equal to zero.
    Negative {
        /// The parameter's scenario key.
        name: &'static str,
        /// The value found.
        value: f64,
    },
    /// `contact_radius_inner` must not exceed `contact_radius_outer`.
    InnerAboveOuter {
        /// `contact_radius_inner`, m.
        inner: f64,
        /// `contact_radius_outer`, m.
        outer: f64,
    },
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::NotPositive { name, value } => {
                write!(f, "{name}: found {value}, expected a finite number > 0")
            }
            ParamError::Negative { name, value } => {
                write!(f, "{name}: found {value}, expected a finite number >= 0")
            }
            ParamError::InnerAboveOuter { inner, outer } => write!(
                f,
                "contact_radius_inner: found {inner} > contact_radius_outer = {outer}, expected inner <= outer"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ParamError {}

fn positive<T: Real>(name: &'static str, v: T) -> Result<(), ParamError> {
    let x = v.to_f64();
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(ParamError::NotPositive { name, value: x })
    }
}

impl<T: Real> RobotParams<T> {
    /// Validates and returns the parameters: every quantity finite and positive (viscous
    /// friction may be zero), `D_in <= D_out`.
    pub fn new(
        mass: T,
        inertia: T,
        wheel_radius: T,
        contact: ContactRadius<T>,
        motor: MotorParams<T>,
    ) -> Result<Self, ParamError> {
        positive("robot.mass", mass)?;
        positive("robot.inertia", inertia)?;
        positive("robot.wheel_radius", wheel_radius)?;
        match contact {
            ContactRadius::Single(l) => positive("robot.contact_radius", l)?,
            ContactRadius::Dual { inner, outer } => {
                positive("robot.contact_radius_inner", inner)?;
                positive("robot.contact_radius_outer", outer)?;
                if inner > outer {
                    return Err(ParamError::InnerAboveOuter {
                        inner: inner.to_f64(),
                        outer: outer.to_f64(),
                    });
                }
            }
        }
        positive("robot.motor.rotor_inertia", motor.rotor_inertia)?;
        let b0 = motor.viscous_friction.to_f64();
        if !(b0.is_finite() && b0 >= 0.0) {
            return Err(ParamError::Negative {
                name: "robot.motor.viscous_friction",
                value: b0,
            });
        }
        positive("robot.motor.torque_constant", motor.torque_constant)?;
        match motor.back_emf {
            BackEmf::SpeedConstantRpmPerVolt(k) => positive("robot.motor.speed_constant", k)?,
            BackEmf::VoltSecondPerRad(k) => positive("robot.motor.back_emf_constant", k)?,
        }
        positive("robot.motor.armature_resistance", motor.armature_resistance)?;
        positive("robot.motor.gear_ratio", motor.gear_ratio)?;
        Ok(RobotParams {
            mass,
            inertia,
            wheel_radius,
            contact,
            motor,
        })
    }

    /// The parameters of the paper's prototype ("Simulations" section): m = 33 kg,
    /// I_v = 1.35 kg m^2, r = 0.06 m, D_in = 0.147 m, D_out = 0.236 m, I_0 = 3.15e-5 kg m^2,
    /// k_t = 0.0292 N m/A, k_b = 328 rpm/V, n = 185.7, b_0 = 1.04e-4 N m s/rad, R_a = 0.61 ohm.
    pub fn paper() -> Self {
        RobotParams {
            mass: T::lit(33.0),
            inertia: T::lit(1.35),
            wheel_radius: T::lit(0.06),
            contact: ContactRadius::Dual {
                inner: T::lit(0.147),
                outer: T::lit(0.236),
            },
            motor: MotorParams {
                rotor_inertia: T::lit(3.15e-5),
                viscous_friction: T::lit(1.04e-4),
                torque_constant: T::lit(0.0292),
                back_emf: BackEmf::SpeedConstantRpmPerVolt(T::lit(328.0)),
                armature_resistance: T::lit(0.61),
                gear_ratio: T::lit(185.7),
            },
        }
    }
}
