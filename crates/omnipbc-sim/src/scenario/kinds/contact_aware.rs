//! `contact-aware`: eq. (11) with `B, M, C, D` from the measured per-wheel contact radii
//! `L_1, L_2, L_3` (docs/comparison.md section 1); without measured radii it is `passivity`.

use super::{Table, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError};
use crate::wheels::Contact;
use nalgebra::Vector3;
use omnipbc_core::{ContactAware, Model};

/// `K_p = diag(kp)` (V/m, V/m, V/rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// V/m, V/m, V/rad.
    pub kp: [f64; 3],
}

impl Kind for Gains {
    const NAME: &'static str = "contact-aware";
    const KEYS: &'static [&'static str] = &[];

    fn parse(
        _ctx: &Ctx<'_>,
        _table: &Table<'_>,
        kp: [f64; 3],
        _g: &RawGains,
    ) -> Result<Self, ScenarioError> {
        Ok(Gains { kp })
    }

    /// The reference gains themselves.
    fn matched_default(m: &Matched<'_>) -> Self {
        Gains { kp: m.kp_ref }
    }
}

impl Spec for Gains {
    fn kp(&self) -> [f64; 3] {
        self.kp
    }
    fn values(&self, _model: &Model<f64>) -> RawGains {
        RawGains {
            kp: Some(self.kp),
            ..RawGains::default()
        }
    }
    fn build(&self, model: Model<f64>, _sample_time: f64) -> AnyController {
        AnyController::ContactAware(ContactAware::new(model, Vector3::from(self.kp)))
    }
    /// With the radii the plant has, eq. (12) holds with the per-wheel `M`, `D`; the check
    /// uses the nominal ones (exact when the radii do not switch).
    fn eq12_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    fn eq11_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    /// With radii that do not switch (the nominal plant, or the wheels plant with average
    /// contact) every radius is `L_0` and the law is eq. (11): `M e'' + D e' + K_p e = 0`.
    /// On switched radii its `B, M, C, D` switch with the measured radii: a switched system.
    fn linear_equivalent(
        &self,
        model: &Model<f64>,
        plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        if let PlantModel::Wheels {
            contact: Contact::Switched { .. },
            ..
        } = plant
        {
            return Err(NoEquivalent {
                reason: "on switched contact radii its B, M, C and D switch with the measured radii: a switched system, with no single linear equivalent",
            });
        }
        Ok(LinearEquivalent::energy_shaping(
            "M e'' + D e' + K_p e = 0 (every radius L_0: eq. 8 with C = 0)",
            model,
            &self.kp,
            &[0.0; 3],
        ))
    }
}
