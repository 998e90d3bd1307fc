//! `p-regulator`: Remark 4, `u = -B^-1 K_p e` (the paper prints `tau = -B^-1 K_p e`;
//! `u = B^-1 tau` is meant).

use super::{Table, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError};
use nalgebra::Vector3;
use omnipbc_core::{Model, PRegulator};

/// `K_p = diag(kp)` (V/m, V/m, V/rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// V/m, V/m, V/rad.
    pub kp: [f64; 3],
}

impl Kind for Gains {
    const NAME: &'static str = "p-regulator";
    const KEYS: &'static [&'static str] = &[];
    /// A regulator: it lags a moving reference by design, so `compare` runs it only on request.
    const COMPARED_BY_DEFAULT: bool = false;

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
        AnyController::PRegulator(PRegulator::new(model, Vector3::from(self.kp)))
    }
    /// On a held pose the law is eq. (11) and eq. (12) its energy; on a moving reference the
    /// check reports `identity_holds = false`, as it should.
    fn eq12_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    fn eq11_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    /// `M q'' + D q' = -K_p e` at constant heading: with `e = q - q_d`,
    /// `M e'' + D e' + K_p e = -(M q_d'' + D q_d')`. The homogeneous part, which decides
    /// stability, is passivity's; the right-hand side (zero on a held pose) is the lag.
    fn linear_equivalent(
        &self,
        model: &Model<f64>,
        _plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        Ok(LinearEquivalent::energy_shaping(
            "M e'' + D e' + K_p e = -(M q_d'' + D q_d') (zero on a held pose)",
            model,
            &self.kp,
            &[0.0; 3],
        ))
    }
}
