//! `computed-torque`: feedback linearisation, `u = B^-1 (M (q_d'' - K_d e' - K_p e) +
//! (C + D) q')`, named in the paper's "Control design" section.

use super::{Table, required_kd, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::{AxisLoop, LinearEquivalent};
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError};
use nalgebra::Vector3;
use omnipbc_core::{ComputedTorque, Model};

/// `kp` (1/s^2) and `kd > 0` (1/s): each axis has the poles of `s^2 + kd s + kp`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// 1/s^2 per axis (x, y, theta).
    pub kp: [f64; 3],
    /// 1/s per axis (x, y, theta).
    pub kd: [f64; 3],
}

impl Kind for Gains {
    const NAME: &'static str = "computed-torque";
    const KEYS: &'static [&'static str] = &["kd"];
    const KP_EXPECTED: &'static str = "a finite number > 0 (1/s^2: the poles of s^2 + kd s + kp)";

    fn parse(
        ctx: &Ctx<'_>,
        table: &Table<'_>,
        kp: [f64; 3],
        g: &RawGains,
    ) -> Result<Self, ScenarioError> {
        let kd = required_kd(ctx, table, Self::NAME, g, Some("a finite number > 0 (1/s)"))?;
        Ok(Gains { kp, kd })
    }

    /// Critically damped, `s^2 + 2 w s + w^2`, with `w` chosen so that the peak error after a
    /// step in the velocity error equals the passivity law's (matched tracking).
    fn matched_default(m: &Matched<'_>) -> Self {
        let w = matched_computed_torque_rate(m.model, &m.kp_ref);
        Gains {
            kp: w.map(|wi| wi * wi),
            kd: w.map(|wi| 2.0 * wi),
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
        AnyController::ComputedTorque(ComputedTorque::new(
            model,
            Vector3::from(self.kp),
            Vector3::from(self.kd),
        ))
    }
    /// Its error dynamics are `e'' + K_d e' + K_p e = 0`, not eq. (12)'s energy balance.
    fn eq12_gains(&self) -> Option<ShapingGains> {
        None
    }
    /// Its `kp` is in 1/s^2, not eq. (11)'s V/m.
    fn eq11_gains(&self) -> Option<ShapingGains> {
        None
    }
    /// On eq. (5) the law cancels `C + D` with the measured velocity: `e'' + K_d e' + K_p e
    /// = 0` per axis. Under a zero-order hold it cancels `D q'` only at `t_k`: the held
    /// command is `M q_d''_k + D q'_k - M K_p e_k - M K_d e'_k`, i.e. in error coordinates
    /// `tau_k = -(M K_p) e_k - (M K_d - D) e'_k` ([`AxisLoop::computed_torque`]).
    fn linear_equivalent(
        &self,
        model: &Model<f64>,
        _plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        let (m, d) = (model.mass_diag(), model.damping_diag());
        Ok(LinearEquivalent {
            equation: "e'' + K_d e' + K_p e = 0 per axis (M, C and D cancelled)",
            axes: core::array::from_fn(|i| {
                AxisLoop::computed_torque(m[i], d[i], self.kp[i], self.kd[i])
            }),
        })
    }
}

/// `max_t e(t) / v0` for the error `e` of `m e'' + d e' + k e = 0` after a unit step in the
/// velocity error (`e(0) = 0`, `e'(0) = v0`), in s. Real roots `s1 != s2`:
/// `e = v0 (exp(s1 t) - exp(s2 t)) / (s1 - s2)`, maximal at `t* = ln(s2 / s1) / (s1 - s2)`;
/// a double root `s`: `e = v0 t exp(s t)`, `t* = -1 / s`; complex roots `sigma +- i w`:
/// `e = v0 exp(sigma t) sin(w t) / w`, first maximum at `t* = atan2(w, -sigma) / w`.
pub fn velocity_step_peak(m: f64, d: f64, k: f64) -> f64 {
    let p = omnipbc_core::model::axis_poles(m, d, k);
    let (s1, s2) = (p.slow, p.fast);
    if s1.im != 0.0 {
        let (sigma, w) = (s1.re, s1.im.abs());
        let t = w.atan2(-sigma) / w;
        (sigma * t).exp() * (w * t).sin() / w
    } else if (s1.re - s2.re).abs() <= 1e-12 * s2.re.abs() {
        let t = -1.0 / s1.re;
        t * (s1.re * t).exp()
    } else {
        let (a, b) = (s1.re, s2.re);
        let t = (b / a).ln() / (a - b);
        ((a * t).exp() - (b * t).exp()) / (a - b)
    }
}

/// Computed torque's critically damped rate `w` per axis whose velocity-step peak,
/// `1 / (e w)` (from `e(t) = v0 t exp(-w t)`), equals the passivity law's.
pub fn matched_computed_torque_rate(model: &Model<f64>, kp: &[f64; 3]) -> [f64; 3] {
    let m = model.mass_diag();
    let d = model.damping_diag();
    core::array::from_fn(|i| 1.0 / (std::f64::consts::E * velocity_step_peak(m[i], d[i], kp[i])))
}
