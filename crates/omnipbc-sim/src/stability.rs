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
//!
//! The inequality is checked from two independent quantities: the storage `H_0` evaluated
//! from the state at each row, and the supply `S` integrated from the power `q'^T B u`. The
//! dissipated energy `W_D` is the margin the paper's statement predicts, and it does not
//! enter the check: `inequality_holds` is `H_0(t) - H_0(0) <= S(t) + tol` at every row, with
//! `tol` = [`PASSIVITY_RELATIVE_TOLERANCE`] times the size of the energies exchanged
//! (`int |q'^T B u| dt` and `max H_0`), a bound on the quadrature error that does not come
//! from the balance itself. A plant with an energy source (negative damping) or a record in
//! which the storage rises with nothing supplied fails it.

use crate::sim::Record;
use nalgebra::{Matrix3, Vector3};
use omnipbc_core::{energy, Model};
use serde::Serialize;

/// The passivity balance at one row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivitySample {
    /// s.
    pub t: f64,
    /// `H_0(t)`, eq. (9).
    pub storage: f64,
    /// `S(t) = int_0^t q'^T tau`.
    pub supplied: f64,
    /// `W_D(t) = int_0^t q'^T D q'`.
    pub dissipated: f64,
    /// `int_0^t |q'^T tau|`, the energy exchanged through the input in either direction
    /// (the scale of the quadrature error of `S`).
    pub exchanged: f64,
}

/// `q'^T tau` with `tau = B(theta) u` (eq. 5), `b` = `B(theta)`.
fn power(b: &Matrix3<f64>, q_dot: &Vector3<f64>, u: &Vector3<f64>) -> f64 {
    q_dot.dot(&(b * u))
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
    let (mut supplied, mut dissipated, mut exchanged) = (0.0, 0.0, 0.0);
    // B(theta) and q'^T D q' of the previous row, kept for its left end (one B and one
    // dissipation a row; B from the heading's sin_cos the record keeps).
    let mut prev = None;
    for (k, r) in records.iter().enumerate() {
        let (s, c) = r.heading_sin_cos.of(r.q.z);
        let b = plant.input_rotated(s, c);
        let d_b = dissipation(plant, &r.q_dot);
        if let Some((b_a, d_a)) = prev {
            let a = &records[k - 1];
            let u_right = if held { &a.u } else { &r.u };
            let dt = r.t - a.t;
            let (p_a, p_b) = (power(&b_a, &a.q_dot, &a.u), power(&b, &r.q_dot, u_right));
            supplied += 0.5 * dt * (p_a + p_b);
            exchanged += 0.5 * dt * (p_a.abs() + p_b.abs());
            dissipated += 0.5 * dt * (d_a + d_b);
        }
        prev = Some((b, d_b));
        out.push(PassivitySample {
            t: r.t,
            storage: energy::kinetic_energy(plant, &r.q_dot),
            supplied,
            dissipated,
            exchanged,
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
    /// True if `H_0(t) - H_0(0) <= S(t) + inequality_tolerance` at every row: the storage
    /// (from the state) never rose by more than the energy supplied (from the input), the
    /// paper's eq. (9) statement. It does not use `W_D` nor the balance residual.
    pub inequality_holds: bool,
    /// The time of `min_margin`, s.
    pub min_margin_t: f64,
    /// The tolerance of `inequality_holds`, J: [`PASSIVITY_RELATIVE_TOLERANCE`] times
    /// `max(int |q'^T B u| dt, max H_0)`.
    pub inequality_tolerance: f64,
}

/// The tolerance of the passivity inequality relative to the energies exchanged: the
/// trapezoidal rule on the rows' power is accurate to about 1e-5 of them on the paper's runs
/// (the balance residual), so 1e-3 leaves room for coarser rows and still fails a storage
/// rise of a thousandth of the exchanged energy that nothing supplied.
pub const PASSIVITY_RELATIVE_TOLERANCE: f64 = 1e-3;

/// Summarises the eq. (9) balance along `samples`; `None` if there are none.
pub fn passivity_check(samples: &[PassivitySample]) -> Option<PassivityCheck> {
    let first = samples.first()?;
    let last = samples.last()?;
    let h0 = first.storage;
    let (mut margin, mut res, mut scale) = (f64::INFINITY, 0.0f64, 0.0f64);
    let (mut margin_k, mut exchange_scale) = (0, 0.0f64);
    for (k, s) in samples.iter().enumerate() {
        let change = s.storage - h0;
        if s.supplied - change < margin {
            margin = s.supplied - change;
            margin_k = k;
        }
        res = res.max((change - s.supplied + s.dissipated).abs());
        scale = scale.max(s.supplied.abs()).max(s.dissipated).max(s.storage);
        exchange_scale = exchange_scale.max(s.exchanged).max(s.storage);
    }
    let tol = PASSIVITY_RELATIVE_TOLERANCE * exchange_scale;
    Some(PassivityCheck {
        storage_initial: h0,
        storage_final: last.storage,
        storage_change: last.storage - h0,
        supplied_energy: last.supplied,
        dissipated_energy: last.dissipated,
        min_margin: margin,
        balance_residual_max_abs: res,
        balance_residual_relative: if scale > 0.0 { res / scale } else { 0.0 },
        inequality_holds: margin >= -tol,
        min_margin_t: samples[margin_k].t,
        inequality_tolerance: tol,
    })
}
