//! # omnipbc-core
//!
//! The model and the controller of Ren, Sun and Ma, "Passivity-based control of an
//! omnidirectional mobile robot", written for a microcontroller: `#![no_std]`, no allocation,
//! generic over `f32` and `f64` through the small [`Real`] trait.
//!
//! | paper | item |
//! | --- | --- |
//! | eq. (1) `R(theta)` | [`Model::world_from_body`] |
//! | eq. (3) `M_0, C_0, B_0` | [`Model::body_mass`], [`Model::body_coriolis`], [`Model::body_input`] |
//! | eq. (5) `M, C, D, B` | [`Model::mass`], [`Model::coriolis`], [`Model::damping`], [`Model::input`] |
//! | `B^-1` in closed form | [`Model::input_inverse`] |
//! | eq. (5) solved for `q''` | [`Model::acceleration`] |
//! | eq. (7) / (11) | [`controller::EnergyShaping`] (kind `passivity`) |
//! | eq. (11), PD+ (Paden and Panja) | [`controller::EnergyShaping`] (kind `pd-plus`) |
//! | computed torque (feedback linearisation) | [`computed_torque::ComputedTorque`] |
//! | Remark 4 `u = -B^-1 K_p e` | [`computed_torque::PRegulator`] |
//! | kinematic control + per-wheel PI | [`kinematic::Kinematic`] |
//! | eq. (5) with per-wheel `L_i` | [`contact::PerWheelModel`] |
//! | eq. (11) with per-wheel `L_i` | [`contact_aware::ContactAware`] |
//! | eq. (11) + adaptive wheel bias | [`adaptive::AdaptiveBias`] |
//! | eq. (10) / (12) | [`energy::lyapunov`], [`energy::lyapunov_rate`] |
//! | Table 1 `beta0, beta1, beta2` | [`Model::beta0`] and siblings |
//! | a reference through waypoints (C2 cubic spline) | [`trajectory::cubic_spline`], [`Piecewise`] |
//! | a minimum-time profile under speed and acceleration limits | [`trajectory::min_time_profile`] |
//! | the voltage limit, per wheel or scaling the vector | [`io::VoltageLimit`], [`io::LimitMode`] |
//! | one sample: measure, compute, apply | [`io::sample`] over [`io::Sensor`] and [`io::Actuator`] |
//!
//! ```
//! use omnipbc_core::{params::RobotParams, Model};
//! let model = Model::new(RobotParams::<f64>::paper()).unwrap();
//! let d = model.damping();
//! assert!((d[(0, 0)] - 145.25).abs() < 0.01);
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

pub mod adaptive;
pub mod computed_torque;
pub mod contact;
pub mod contact_aware;
pub mod controller;
pub mod energy;
pub mod io;
pub mod kinematic;
pub mod model;
pub mod params;
pub mod real;
pub mod trajectory;

pub use adaptive::AdaptiveBias;
pub use computed_torque::{ComputedTorque, PRegulator};
pub use contact::PerWheelModel;
pub use contact_aware::ContactAware;
pub use controller::{ControlOutput, Controller, EnergyShaping, Measurement};
pub use io::{sample, Actuator, LimitMode, Sample, Sensor, VoltageLimit};
pub use kinematic::Kinematic;
pub use model::{AxisPoles, Model};
pub use params::{
    BackEmf, ContactRadius, MotorParams, MotorSpec, ParamError, RobotParams, RobotSpec,
};
pub use real::Real;
pub use trajectory::{Heading, Path, Piecewise, RefSample, Reference, Trajectory};

pub use nalgebra::{Matrix3, Vector3};
