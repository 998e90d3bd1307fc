//! A scenario's controller: one type over every core law, so that the simulator loop is
//! monomorphised once. Each kind builds its variant from its validated table
//! (`scenario::kinds`, `ControllerSpec::build`).

use omnipbc_core::{
    AdaptiveBias, ComputedTorque, ContactAware, ControlOutput, Controller, EnergyShaping,
    Kinematic, Measurement, PRegulator, RefSample,
};

/// Any of the controller kinds. One value per run, so the size difference between variants
/// (the contact-aware law carries its per-wheel model) costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyController {
    /// Eq. (11): kinds `passivity` and `pd-plus`.
    EnergyShaping(EnergyShaping<f64>),
    /// Computed torque (feedback linearisation): kind `computed-torque`.
    ComputedTorque(ComputedTorque<f64>),
    /// Remark 4, `u = -B^-1 K_p e`: kind `p-regulator`.
    PRegulator(PRegulator<f64>),
    /// Kinematic control with a per-wheel PI voltage loop: kind `kinematic`.
    Kinematic(Kinematic<f64>),
    /// Eq. (11) with the measured per-wheel contact radii: kind `contact-aware`.
    ContactAware(ContactAware<f64>),
    /// Eq. (11) minus an adaptive per-wheel voltage bias: kind `adaptive`.
    Adaptive(AdaptiveBias<f64>),
}

impl Controller<f64> for AnyController {
    fn update(&mut self, meas: &Measurement<f64>, r: &RefSample<f64>) -> ControlOutput<f64> {
        match self {
            // The heading's sin_cos through the one the plant shares at the same state
            // (the same numbers as `update`'s own).
            AnyController::EnergyShaping(c) => {
                let (s, cos) = crate::plant::heading_sin_cos(meas.q.z);
                c.update_rotated(meas, r, s, cos)
            }
            AnyController::ComputedTorque(c) => c.update(meas, r),
            AnyController::PRegulator(c) => c.update(meas, r),
            AnyController::Kinematic(c) => c.update(meas, r),
            AnyController::ContactAware(c) => c.update(meas, r),
            AnyController::Adaptive(c) => c.update(meas, r),
        }
    }
    fn state(&self) -> Option<omnipbc_core::Vector3<f64>> {
        match self {
            AnyController::EnergyShaping(c) => c.state(),
            AnyController::ComputedTorque(c) => c.state(),
            AnyController::PRegulator(c) => c.state(),
            AnyController::Kinematic(c) => c.state(),
            AnyController::ContactAware(c) => c.state(),
            AnyController::Adaptive(c) => c.state(),
        }
    }
}
