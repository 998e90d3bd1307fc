//! The passivity inequality of the open-loop plant (eqs. 5, 6, 9) along a run.
//!
//! Along eq. (5), `dH_0/dt = q'^T tau - q'^T D q'` with `H_0 = 1/2 q'^T M q'` (eq. 9) and
//! `tau = B(theta) u`, so for every `t`
//!
//! ```text
//! H_0(t) - H_0(0) = S(t) - W_D(t) <= S(t),   S(t) = int_0^t q'^T tau,   W_D(t) = int_0^t q'^T D q' >= 0
//! ```
//!
//! (output strict passivity from `tau` to `q'`). The integrals are evaluated from the run's
//! rows by the trapezoidal rule, with the voltage held on each interval for a sampled
//! controller; the balance residual `H_0(t) - H_0(0) - S(t) + W_D(t)` is then the quadrature
//! error, `O(dt^2)`, not round-off.

use crate::sim::Record;
use nalgebra::Vector3;
use omnipbc_core::{energy, Model};
use serde::Serialize;

/// The passivity balance at one row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivitySample {
    /// `H_0(t)`, eq. (9).
    pub storage: f64,
    /// `S(t) = int_0^t q'^T tau`.
    pub supplied: f64,
    /// `W_D(t) = int_0^t q'^T D q'`.
    pub dissipated: f64,
}

fn power(plant: &Model<f64>, q: &Vector3<f64>, q_dot: &Vector3<f64>, u: &Vector3<f64>) -> f64 {
    q_dot.dot(&(plant.input(q.z) * u)) // q'^T tau, tau = B(theta) u (eq. 5)
}

fn dissipation(plant: &Model<f64>, q_dot: &Vector3<f64>) -> f64 {
    q_dot.dot(&q_dot.component_mul(&plant.damping_diag())) // q'^T D q'
}

/// The balance at every row, with the true plant's `M`, `D` and `B`. `held`: the voltage of
/// row k is held on `[t_k, t_k+1)` (sampled control); otherwise it is continuous in time.
pub fn passivity_samples(
    plant: &Model<f64>,
    records: &[Record],
    held: bool,
) -> Vec<PassivitySample> {
    let mut out = Vec::with_capacity(records.len());
    let (mut supplied, mut dissipated) = (0.0, 0.0);
    for (k, r) in records.iter().enumerate() {
        if k > 0 {
            let a = &records[k - 1];
            let u_right = if held { &a.u } else { &r.u };
            let dt = r.t - a.t;
            supplied += 0.5
                * dt
                * (power(plant, &a.q, &a.q_dot, &a.u) + power(plant, &r.q, &r.q_dot, u_right));
            dissipated += 0.5 * dt * (dissipation(plant, &a.q_dot) + dissipation(plant, &r.q_dot));
        }
        out.push(PassivitySample {
            storage: energy::kinetic_energy(plant, &r.q_dot),
            supplied,
            dissipated,
        });
    }
    out
}

/// Summary of the passivity check for `metrics.json` (key `passivity`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PassivityCheck {
    /// `H_0` at the first and last row, and its change.
    pub storage_initial: f64,
    /// `H_0` at the last row.
    pub storage_final: f64,
    /// `H_0(T) - H_0(0)`.
    pub storage_change: f64,
    /// `S(T)`, the energy supplied through `tau = B u`.
    pub supplied_energy: f64,
    /// `W_D(T)`, the energy dissipated by `D` (>= 0).
    pub dissipated_energy: f64,
    /// `min_t [S(t) - (H_0(t) - H_0(0))]`: >= 0 when the inequality holds at every row.
    pub min_margin: f64,
    /// `max_t |H_0(t) - H_0(0) - S(t) + W_D(t)|`: the quadrature error of the balance.
    pub balance_residual_max_abs: f64,
    /// That residual over `max(|S|, W_D, max H_0)`.
    pub balance_residual_relative: f64,
    /// True if `H_0(t) - H_0(0) <= S(t)` at every row, to the quadrature error.
    pub inequality_holds: bool,
}

/// Summarises the eq. (9) balance along `samples`; `None` if there are none.
pub fn passivity_check(samples: &[PassivitySample]) -> Option<PassivityCheck> {
    let first = samples.first()?;
    let last = samples.last()?;
    let h0 = first.storage;
    let (mut margin, mut res, mut scale) = (f64::INFINITY, 0.0f64, 0.0f64);
    for s in samples {
        let change = s.storage - h0;
        margin = margin.min(s.supplied - change);
        res = res.max((change - s.supplied + s.dissipated).abs());
        scale = scale.max(s.supplied.abs()).max(s.dissipated).max(s.storage);
    }
    Some(PassivityCheck {
        storage_initial: h0,
        storage_final: last.storage,
        storage_change: last.storage - h0,
        supplied_energy: last.supplied,
        dissipated_energy: last.dissipated,
        min_margin: margin,
        balance_residual_max_abs: res,
        balance_residual_relative: if scale > 0.0 { res / scale } else { 0.0 },
        inequality_holds: margin >= -res,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics;
    use crate::plant::NominalPlant;
    use crate::report;
    use crate::scenario::Scenario;
    use crate::sim::{self, IdealSensor, VoltageLimit};
    use omnipbc_core::{EnergyShaping, RobotParams};

    const PAPER: &str = include_str!("../../../scenarios/paper-circle-nominal.toml");

    /// The paper's scenario, 12 s (the heading ramp starts at 10 s), continuous control.
    fn continuous_paper() -> Scenario {
        let text = PAPER
            .replace("duration = 30.0", "duration = 12.0")
            .replace("sample_time = 0.01", "sample_time = 0.0")
            .replace("windows = [[0.0, 10.0], [10.0, 30.0]]", "windows = []");
        Scenario::parse(&text, "paper-continuous.toml")
            .expect("valid")
            .0
    }

    /// Eq. (12) on the nominal plant with continuous control: dV/dt = -e'^T D e' at every
    /// row to round-off, and the passivity balance closes to the quadrature error.
    #[test]
    fn nominal_continuous_run_holds_eq_12_to_round_off() {
        let run = report::run(&continuous_paper());
        assert!(run.failure.is_none());
        let st = metrics::stability_check(&run.lyapunov).expect("rows");
        assert!(st.identity_holds, "{st:?}");
        assert!(st.rate_residual_relative < 1e-12, "{st:?}");
        let p = passivity_check(&passivity_samples(&run.model, &run.records, false)).expect("rows");
        assert!(p.inequality_holds, "{p:?}");
        assert!(p.dissipated_energy > 0.0);
        assert!(p.balance_residual_relative < 1e-4, "{p:?}");
    }

    /// A plant heavier than the controller's model (m = 40 kg against 33 kg): the residual of
    /// eq. (12) is, per row, `e'^T (M - M') q''` (M' the plant's), derived from eq. (5) of the
    /// plant and eq. (11): the controller's `C` does not depend on m, so only M differs.
    #[test]
    fn heavier_plant_gives_the_expected_residual() {
        let s = continuous_paper();
        let nominal = Model::new(s.robot).expect("valid");
        let mut heavy = RobotParams::paper();
        heavy.mass = 40.0;
        let plant = Model::new(heavy).expect("valid");
        let kp = Vector3::from(s.controller.law.spec().kp());
        let mut ctrl = EnergyShaping::passivity(nominal, kp);
        let q0 = Vector3::from(s.initial_pose.expect("pose"));
        let out = sim::Simulator {
            plant: &NominalPlant { model: plant },
            sensor: &mut IdealSensor,
            actuator: &mut VoltageLimit { limit: None },
            config: report::sim_config(&s),
        }
        .run(&mut ctrl, &s.reference, &q0, &Vector3::zeros());
        assert!(out.failure.is_none());
        let lyap = metrics::lyapunov_samples(&nominal, &kp, &Vector3::zeros(), &out.records);
        let dm = nominal.mass_diag() - plant.mass_diag();
        assert!(dm.x < 0.0 && dm.z == 0.0);
        let mut biggest: f64 = 0.0;
        for (r, l) in out.records.iter().zip(&lyap) {
            let e_dot = r.q_dot - r.reference.q_dot;
            let expected = e_dot.dot(&dm.component_mul(&r.q_ddot));
            let got = l.rate_direct - l.rate_identity;
            assert!(
                (got - expected).abs() <= 1e-12 + 1e-7 * expected.abs(),
                "t = {}: residual {got}, expected {expected}",
                r.t
            );
            biggest = biggest.max(expected.abs());
        }
        let st = metrics::stability_check(&lyap).expect("rows");
        assert!(!st.identity_holds, "{st:?}");
        assert!(st.rate_residual_max_abs > 1e3 * f64::EPSILON * st.lyapunov_max);
        assert!((st.rate_residual_max_abs - biggest).abs() <= 1e-7 * biggest);
        // The plant is still passive: its own balance holds.
        let p = passivity_check(&passivity_samples(&plant, &out.records, false)).expect("rows");
        assert!(p.inequality_holds, "{p:?}");
    }
}
