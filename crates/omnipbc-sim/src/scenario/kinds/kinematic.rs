//! `kinematic`: the controller most deployed omni robots run (the ros2_controllers omni wheel
//! drive controller + a motor driver's PI loop): `v = q_d' - K e`, wheel speeds
//! `w_ref = B_0^T R^T v / r`, per-wheel PI voltage loop on `w = B_0^T R^T q' / r`.

use super::{bounded, Table, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError};
use nalgebra::Vector3;
use omnipbc_core::{Kinematic, Model};

/// Default clamp of the integral term, V.
pub const DEFAULT_INTEGRAL_LIMIT: f64 = 6.0;

/// The outer P gain and the speed loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// `K` of `v = q_d' - K e`, 1/s.
    pub kp: [f64; 3],
    /// Speed-loop proportional gain, V s/rad.
    pub kv: f64,
    /// Speed-loop integral gain, V/rad.
    pub ki: f64,
    /// Speed feedforward, V s/rad; `None` = the nominal model's `beta1 r / beta2`.
    pub kff: Option<f64>,
    /// Clamp of each wheel's integral term, V.
    pub integral_limit: f64,
}

impl Kind for Gains {
    const NAME: &'static str = "kinematic";
    const KEYS: &'static [&'static str] = &["kv", "ki", "kff", "integral_limit"];
    const KP_EXPECTED: &'static str = "a finite number > 0 (1/s: the position correction gain)";
    const NEEDS_SAMPLE_TIME: bool = true;

    fn parse(
        ctx: &Ctx<'_>,
        table: &Table<'_>,
        kp: [f64; 3],
        g: &RawGains,
    ) -> Result<Self, ScenarioError> {
        let kv = ctx.required(&table.key("kv"), g.kv, "the speed-loop gain kv in V s/rad")?;
        let ki = ctx.required(&table.key("ki"), g.ki, "the speed-loop integral gain ki in V/rad")?;
        for (k, v) in [("kv", kv), ("ki", ki)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ctx.invalid(&table.key(k), v, "a finite number >= 0"));
            }
            bounded(ctx, &table.key(k), v)?;
        }
        let kff = match g.kff {
            Some(v) if !(v.is_finite() && v >= 0.0) => {
                return Err(ctx.invalid(&table.key("kff"), v, "a finite number >= 0 (V s/rad)"))
            }
            other => other,
        };
        if let Some(v) = kff {
            bounded(ctx, &table.key("kff"), v)?;
        }
        let integral_limit = ctx.positive(
            &table.key("integral_limit"),
            g.integral_limit.unwrap_or(DEFAULT_INTEGRAL_LIMIT),
        )?;
        Ok(Gains {
            kp,
            kv,
            ki,
            kff,
            integral_limit,
        })
    }

    /// Outer P gain `a`; `kv = kff` (injected damping equal to `D`, as for pd-plus);
    /// `ki = 4 kff a_xy`, so that the translational loop has roots `-a` and `-2a` (besides the
    /// fast one near `-2 D / M`); docs/comparison.md derives it.
    fn matched_default(m: &Matched<'_>) -> Self {
        let kff = Kinematic::model_feedforward(m.model);
        Gains {
            kp: m.rate,
            kv: kff,
            ki: 4.0 * kff * m.rate[0],
            kff: None,
            integral_limit: DEFAULT_INTEGRAL_LIMIT,
        }
    }
}

impl Spec for Gains {
    fn kp(&self) -> [f64; 3] {
        self.kp
    }
    fn values(&self, model: &Model<f64>) -> RawGains {
        RawGains {
            kp: Some(self.kp),
            kv: Some(self.kv),
            ki: Some(self.ki),
            kff: Some(self.kff.unwrap_or_else(|| Kinematic::model_feedforward(model))),
            integral_limit: Some(self.integral_limit),
            ..RawGains::default()
        }
    }
    fn build(&self, model: Model<f64>, sample_time: f64) -> AnyController {
        let kff = self
            .kff
            .unwrap_or_else(|| Kinematic::model_feedforward(&model));
        AnyController::Kinematic(Kinematic::new(
            &model,
            Vector3::from(self.kp),
            self.kv,
            self.ki,
            kff,
            self.integral_limit,
            sample_time,
        ))
    }
    fn eq12_gains(&self) -> Option<ShapingGains> {
        None
    }
    /// Its `kp` is a velocity correction in 1/s, not eq. (11)'s V/m.
    fn eq11_gains(&self) -> Option<ShapingGains> {
        None
    }
    fn linear_equivalent(
        &self,
        _model: &Model<f64>,
        _plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        Err(NoEquivalent {
            reason: "its per-wheel PI speed loop adds an integral state per wheel, integrated once per sample and clamped (anti-windup); the checks do not model it",
        })
    }
}
