//! `pd-plus`: eq. (11) with damping injection, `u = B^-1 (M q_d'' + (C + D) q_d' - K_p e -
//! K_d e')`, Paden and Panja's PD+ (the paper's ref. \[20\]).

use super::{Table, required_kd, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError};
use nalgebra::Vector3;
use omnipbc_core::{EnergyShaping, Model};

/// `K_p = diag(kp)` (V/m, V/m, V/rad), `K_d = diag(kd) >= 0` (V s/m, V s/m, V s/rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// V/m, V/m, V/rad.
    pub kp: [f64; 3],
    /// V s/m, V s/m, V s/rad.
    pub kd: [f64; 3],
}

impl Kind for Gains {
    const NAME: &'static str = "pd-plus";
    const KEYS: &'static [&'static str] = &["kd"];

    fn parse(
        ctx: &Ctx<'_>,
        table: &Table<'_>,
        kp: [f64; 3],
        g: &RawGains,
    ) -> Result<Self, ScenarioError> {
        let kd = required_kd(ctx, table, Self::NAME, g, None)?;
        Ok(Gains { kp, kd })
    }

    /// `K_d = D` (as much damping injected as the robot has); `K_p` re-solved so that `-a`
    /// stays a root of `M s^2 + (D + K_d) s + K_p`: `K_p = 2 D a - M a^2`.
    fn matched_default(m: &Matched<'_>) -> Self {
        let (mass, d, a) = (m.model.mass_diag(), m.model.damping_diag(), m.rate);
        Gains {
            kp: core::array::from_fn(|i| 2.0 * d[i] * a[i] - mass[i] * a[i] * a[i]),
            kd: d.into(),
        }
    }
}

impl Spec for Gains {
    fn kp(&self) -> [f64; 3] {
        self.kp
    }
    fn values(&self, _model: &Model<f64>) -> RawGains {
        RawGains {
            kp: Some(self.kp),
            kd: Some(self.kd),
            ..RawGains::default()
        }
    }
    fn build(&self, model: Model<f64>, _sample_time: f64) -> AnyController {
        AnyController::EnergyShaping(EnergyShaping::pd_plus(
            model,
            Vector3::from(self.kp),
            Vector3::from(self.kd),
        ))
    }
    fn eq12_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, self.kd))
    }
    fn eq11_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, self.kd))
    }
    /// Eq. (8) with `C = 0` and the injected damping: `M e'' + (D + K_d) e' + K_p e = 0`;
    /// held, `tau_k = -K_p e_k - K_d e'_k`.
    fn linear_equivalent(
        &self,
        model: &Model<f64>,
        _plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        Ok(LinearEquivalent::energy_shaping(
            "M e'' + (D + K_d) e' + K_p e = 0",
            model,
            &self.kp,
            &self.kd,
        ))
    }
}
