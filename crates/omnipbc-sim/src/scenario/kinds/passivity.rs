//! `passivity`: the paper's law, eq. (11), `u = B^-1 (M q_d'' + (C + D) q_d' - K_p e)`.

use super::{Table, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError};
use nalgebra::Vector3;
use omnipbc_core::{EnergyShaping, Model};

/// Energy shaping only: `K_p = diag(kp)` (V/m, V/m, V/rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// V/m, V/m, V/rad.
    pub kp: [f64; 3],
}

impl Kind for Gains {
    const NAME: &'static str = "passivity";
    const KEYS: &'static [&'static str] = &[];
    const UNUSED_HINTS: &'static [(&'static str, &'static str)] = &[(
        "kd",
        "passivity injects no damping; use kind = \"pd-plus\"",
    )];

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
        AnyController::EnergyShaping(EnergyShaping::passivity(model, Vector3::from(self.kp)))
    }
    fn eq12_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    fn eq11_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    /// Eq. (8) with `C = 0`: `M e'' + D e' + K_p e = 0`; held, `tau_k = -K_p e_k`.
    fn linear_equivalent(
        &self,
        model: &Model<f64>,
        _plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        Ok(LinearEquivalent::energy_shaping(
            "M e'' + D e' + K_p e = 0 (eq. 8 with C = 0)",
            model,
            &self.kp,
            &[0.0; 3],
        ))
    }
}
