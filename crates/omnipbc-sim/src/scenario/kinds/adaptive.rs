//! `adaptive`: eq. (11) minus a per-wheel voltage bias estimate, `delta_hat' = Gamma B^T
//! (e' + lambda e)`, projected onto `|delta_hat_i| <= bias_limit` (docs/comparison.md
//! section 3).

use super::{bounded, Table, positive_all, Kind, Matched, NoEquivalent, RawGains, ShapingGains, Spec};
use crate::analysis::LinearEquivalent;
use crate::controllers::AnyController;
use crate::scenario::{Ctx, PlantModel, ScenarioError, Warning};
use nalgebra::Vector3;
use omnipbc_core::{AdaptiveBias, Model, RobotParams};

/// Default projection bound of the estimate, V.
pub const DEFAULT_BIAS_LIMIT: f64 = 2.0;
/// Matched default adaptation gain, V/m.
pub const DEFAULT_GAMMA: f64 = 200.0;
/// Matched default `lambda`, 1/s: below the bound `4 K_p D / (D^2 + 4 K_p M)` = 0.544 1/s of
/// the paper's robot (docs/comparison.md).
pub const DEFAULT_LAMBDA: f64 = 0.5;

/// Eq. (11)'s `K_p` and the update law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// `K_p = diag(kp)` (V/m, V/m, V/rad).
    pub kp: [f64; 3],
    /// Adaptation gains per wheel, V/m.
    pub gamma: [f64; 3],
    /// Weight of `e` in the update, 1/s.
    pub lambda: f64,
    /// Projection bound, V.
    pub bias_limit: f64,
}

impl Kind for Gains {
    const NAME: &'static str = "adaptive";
    const KEYS: &'static [&'static str] = &["gamma", "lambda", "bias_limit"];
    const NEEDS_SAMPLE_TIME: bool = true;

    fn parse(
        ctx: &Ctx<'_>,
        table: &Table<'_>,
        kp: [f64; 3],
        g: &RawGains,
    ) -> Result<Self, ScenarioError> {
        let gamma = ctx.required(&table.key("gamma"), g.gamma, "gamma = [.., .., ..] in V/m")?;
        positive_all(ctx, &table.key("gamma"), gamma, "a finite number > 0 (V/m)")?;
        let lambda = ctx.positive(
            &table.key("lambda"),
            ctx.required(&table.key("lambda"), g.lambda, "lambda in 1/s")?,
        )?;
        bounded(ctx, &table.key("lambda"), lambda)?;
        let bias_limit = ctx.positive(
            &table.key("bias_limit"),
            g.bias_limit.unwrap_or(DEFAULT_BIAS_LIMIT),
        )?;
        Ok(Gains {
            kp,
            gamma,
            lambda,
            bias_limit,
        })
    }

    /// The reference `K_p`, `Gamma = 200 I` V/m, `lambda = 0.5` 1/s.
    fn matched_default(m: &Matched<'_>) -> Self {
        Gains {
            kp: m.kp_ref,
            gamma: [DEFAULT_GAMMA; 3],
            lambda: DEFAULT_LAMBDA,
            bias_limit: DEFAULT_BIAS_LIMIT,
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
            gamma: Some(self.gamma),
            lambda: Some(self.lambda),
            bias_limit: Some(self.bias_limit),
            ..RawGains::default()
        }
    }
    fn build(&self, model: Model<f64>, sample_time: f64) -> AnyController {
        AnyController::Adaptive(AdaptiveBias::new(
            model,
            Vector3::from(self.kp),
            Vector3::from(self.gamma),
            self.lambda,
            self.bias_limit,
            sample_time,
        ))
    }
    /// Its Lyapunov function adds the estimate's error (docs/comparison.md section 3).
    fn eq12_gains(&self) -> Option<ShapingGains> {
        None
    }
    fn eq11_gains(&self) -> Option<ShapingGains> {
        Some((self.kp, [0.0; 3]))
    }
    fn linear_equivalent(
        &self,
        _model: &Model<f64>,
        _plant: &PlantModel,
    ) -> Result<LinearEquivalent, NoEquivalent> {
        Err(NoEquivalent {
            reason: "its bias estimate is a further state, updated once per sample and projected onto |delta_hat_i| <= bias_limit (nonlinear); the checks do not model it",
        })
    }
    /// A warning when `lambda` breaks the bounds of docs/comparison.md section 3 on some
    /// axis: `lambda^2 M < K_p` and `lambda < 4 K_p D / (D^2 + 4 K_p M)`.
    fn warnings(&self, table: &str, robot: &RobotParams<f64>) -> Vec<Warning> {
        let Ok(model) = Model::new(*robot) else {
            return Vec::new();
        };
        let lambda = self.lambda;
        let (m, d) = (model.mass_diag(), model.damping_diag());
        let axes = ["x", "y", "theta"];
        let bad: Vec<String> = (0..3)
            .filter_map(|i| {
                let kp = self.kp[i];
                let bound =
                    (4.0 * kp * d[i] / (d[i] * d[i] + 4.0 * kp * m[i])).min((kp / m[i]).sqrt());
                (lambda >= bound).then(|| format!("{} (bound {bound:.4} 1/s)", axes[i]))
            })
            .collect();
        if bad.is_empty() {
            return Vec::new();
        }
        vec![Warning {
            key: format!("{table}.lambda"),
            message: format!(
                "{lambda} 1/s is above the Lyapunov bound on {}: the stability argument of docs/comparison.md does not cover it",
                bad.join(", ")
            ),
        }]
    }
}
