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

/// The plain data of a [`MotorParams`]: every field public, nothing checked. Turn it into
/// parameters with [`MotorParams::new`] (or `try_from`), which validates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorSpec<T> {
    /// `I_0`, kg m^2: motor, gear train and wheel referred to the motor shaft.
    pub rotor_inertia: T,
    /// `b_0`, N m s/rad.
    pub viscous_friction: T,
    /// `k_t`, N m/A.
    pub torque_constant: T,
    /// `k_b`, as the datasheet gives it.
    pub back_emf: BackEmf<T>,
    /// `R_a`, ohm.
    pub armature_resistance: T,
    /// `n`, the gear reduction ratio.
    pub gear_ratio: T,
}

/// DC motor with gear, referred to the motor shaft (Table 1). Validated on construction
/// ([`MotorParams::new`]): its fields are private, so every value of this type is physical.
///
/// A struct literal does not compile outside the crate:
///
/// ```compile_fail,E0451
/// use omnipbc_core::{BackEmf, MotorParams};
/// let m = MotorParams {
///     rotor_inertia: -1.0,
///     viscous_friction: 0.0,
///     torque_constant: 0.03,
///     back_emf: BackEmf::VoltSecondPerRad(0.03),
///     armature_resistance: 0.6,
///     gear_ratio: 100.0,
/// };
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorParams<T> {
    rotor_inertia: T,
    viscous_friction: T,
    torque_constant: T,
    back_emf: BackEmf<T>,
    armature_resistance: T,
    gear_ratio: T,
}

/// The plain data of a [`RobotParams`]: every field public, nothing checked. Turn it into
/// parameters with `RobotParams::try_from`, which validates; [`RobotParams::spec`] gives
/// the data of existing parameters back, to change a field and validate again.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSpec<T> {
    /// `m`, kg.
    pub mass: T,
    /// `I_v`, kg m^2, about the mass centre.
    pub inertia: T,
    /// `r`, m.
    pub wheel_radius: T,
    /// `L_0` or `D_in`, `D_out`, m.
    pub contact: ContactRadius<T>,
    /// The three identical motors.
    pub motor: MotorSpec<T>,
}

/// The robot: body, wheels, motors. Built only by [`RobotParams::new`],
/// `RobotParams::try_from(RobotSpec)` and [`RobotParams::paper`], which validate: its
/// fields are private, so every value of this type is physical.
///
/// A struct literal does not compile outside the crate:
///
/// ```compile_fail,E0451
/// use omnipbc_core::{ContactRadius, RobotParams};
/// let p: RobotParams<f64> = RobotParams {
///     mass: -33.0,
///     inertia: 1.35,
///     wheel_radius: 0.06,
///     contact: ContactRadius::Single(0.2),
///     motor: *RobotParams::<f64>::paper().motor(),
/// };
/// ```
///
/// Nor does writing a field:
///
/// ```compile_fail,E0616
/// let mut p = omnipbc_core::RobotParams::<f64>::paper();
/// p.mass = -1.0;
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotParams<T> {
    mass: T,
    inertia: T,
    wheel_radius: T,
    contact: ContactRadius<T>,
    motor: MotorParams<T>,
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

/// `m`, `I_v`, `r` finite and positive, the contact radii too, `D_in <= D_out`.
fn check_body<T: Real>(
    mass: T,
    inertia: T,
    wheel_radius: T,
    contact: ContactRadius<T>,
) -> Result<(), ParamError> {
    positive("robot.mass", mass)?;
    positive("robot.inertia", inertia)?;
    positive("robot.wheel_radius", wheel_radius)?;
    match contact {
        ContactRadius::Single(l) => positive("robot.contact_radius", l),
        ContactRadius::Dual { inner, outer } => {
            positive("robot.contact_radius_inner", inner)?;
            positive("robot.contact_radius_outer", outer)?;
            if inner > outer {
                return Err(ParamError::InnerAboveOuter {
                    inner: inner.to_f64(),
                    outer: outer.to_f64(),
                });
            }
            Ok(())
        }
    }
}

impl<T: Real> MotorParams<T> {
    /// Validates and returns the motor: every quantity finite and positive, the viscous
    /// friction `b_0` finite and `>= 0`.
    pub fn new(spec: MotorSpec<T>) -> Result<Self, ParamError> {
        positive("robot.motor.rotor_inertia", spec.rotor_inertia)?;
        let b0 = spec.viscous_friction.to_f64();
        if !(b0.is_finite() && b0 >= 0.0) {
            return Err(ParamError::Negative {
                name: "robot.motor.viscous_friction",
                value: b0,
            });
        }
        positive("robot.motor.torque_constant", spec.torque_constant)?;
        match spec.back_emf {
            BackEmf::SpeedConstantRpmPerVolt(k) => positive("robot.motor.speed_constant", k)?,
            BackEmf::VoltSecondPerRad(k) => positive("robot.motor.back_emf_constant", k)?,
        }
        positive("robot.motor.armature_resistance", spec.armature_resistance)?;
        positive("robot.motor.gear_ratio", spec.gear_ratio)?;
        Ok(MotorParams {
            rotor_inertia: spec.rotor_inertia,
            viscous_friction: spec.viscous_friction,
            torque_constant: spec.torque_constant,
            back_emf: spec.back_emf,
            armature_resistance: spec.armature_resistance,
            gear_ratio: spec.gear_ratio,
        })
    }

    /// The plain data of these parameters (to change a field and validate again).
    pub fn spec(&self) -> MotorSpec<T> {
        MotorSpec {
            rotor_inertia: self.rotor_inertia,
            viscous_friction: self.viscous_friction,
            torque_constant: self.torque_constant,
            back_emf: self.back_emf,
            armature_resistance: self.armature_resistance,
            gear_ratio: self.gear_ratio,
        }
    }

    /// `I_0` (Table 1), kg m^2: motor, gear train and wheel referred to the motor shaft.
    pub fn rotor_inertia(&self) -> T {
        self.rotor_inertia
    }
    /// `b_0` (Table 1), N m s/rad: viscous friction of motor, gear and wheel shaft (`>= 0`).
    pub fn viscous_friction(&self) -> T {
        self.viscous_friction
    }
    /// `k_t` (Table 1), N m/A: the motor torque constant.
    pub fn torque_constant(&self) -> T {
        self.torque_constant
    }
    /// `k_b` (Table 1) as it was given: a speed constant in rpm/V or the constant in V s/rad.
    pub fn back_emf(&self) -> BackEmf<T> {
        self.back_emf
    }
    /// `k_b` (Table 1), V s/rad: the back-EMF constant, converted if it was given in rpm/V.
    pub fn back_emf_constant(&self) -> T {
        self.back_emf.volt_second_per_rad()
    }
    /// `R_a` (Table 1), ohm: the armature resistance.
    pub fn armature_resistance(&self) -> T {
        self.armature_resistance
    }
    /// `n` (Table 1), dimensionless: the gear reduction ratio.
    pub fn gear_ratio(&self) -> T {
        self.gear_ratio
    }
}

impl<T: Real> TryFrom<MotorSpec<T>> for MotorParams<T> {
    type Error = ParamError;
    /// [`MotorParams::new`].
    fn try_from(spec: MotorSpec<T>) -> Result<Self, ParamError> {
        MotorParams::new(spec)
    }
}

impl<T: Real> RobotParams<T> {
    /// Validates and returns the parameters: every quantity finite and positive,
    /// `D_in <= D_out`. The motor was validated when it was built.
    pub fn new(
        mass: T,
        inertia: T,
        wheel_radius: T,
        contact: ContactRadius<T>,
        motor: MotorParams<T>,
    ) -> Result<Self, ParamError> {
        check_body(mass, inertia, wheel_radius, contact)?;
        Ok(RobotParams {
            mass,
            inertia,
            wheel_radius,
            contact,
            motor,
        })
    }

    /// The plain data of these parameters (to change a field and validate again with
    /// `RobotParams::try_from`).
    pub fn spec(&self) -> RobotSpec<T> {
        RobotSpec {
            mass: self.mass,
            inertia: self.inertia,
            wheel_radius: self.wheel_radius,
            contact: self.contact,
            motor: self.motor.spec(),
        }
    }

    /// `m` (Table 1), kg: the robot's mass.
    pub fn mass(&self) -> T {
        self.mass
    }
    /// `I_v` (Table 1), kg m^2: the robot's moment of inertia about its mass centre.
    pub fn inertia(&self) -> T {
        self.inertia
    }
    /// `r` (Table 1), m: the wheel radius.
    pub fn wheel_radius(&self) -> T {
        self.wheel_radius
    }
    /// `L_0`, or `D_in` and `D_out` (Table 1), m: where the wheels touch the ground.
    pub fn contact(&self) -> ContactRadius<T> {
        self.contact
    }
    /// `L_0 = (D_in + D_out) / 2` (Table 1), m: the contact radius the model uses.
    pub fn contact_radius(&self) -> T {
        self.contact.mean()
    }
    /// The three identical motors (`I_0`, `b_0`, `k_t`, `k_b`, `R_a`, `n` of Table 1).
    pub fn motor(&self) -> &MotorParams<T> {
        &self.motor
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

impl<T: Real> TryFrom<RobotSpec<T>> for RobotParams<T> {
    type Error = ParamError;
    /// Validates the body (as [`RobotParams::new`]), then the motor ([`MotorParams::new`]).
    fn try_from(spec: RobotSpec<T>) -> Result<Self, ParamError> {
        check_body(spec.mass, spec.inertia, spec.wheel_radius, spec.contact)?;
        Ok(RobotParams {
            mass: spec.mass,
            inertia: spec.inertia,
            wheel_radius: spec.wheel_radius,
            contact: spec.contact,
            motor: MotorParams::new(spec.motor)?,
        })
    }
}
