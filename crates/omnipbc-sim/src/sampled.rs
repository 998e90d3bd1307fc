//! What eq. (12) says, and what holds of it, under sampled control (issue 18).
//!
//! The paper proves `dV/dt = -e'^T (D + K_d) e' <= 0` for the continuous-time law. A sampled
//! controller holds `u_k` on `[t_k, t_k+1)`, and the identity then holds only at the sample
//! instants `t_k`, where the held voltage is the law's: at those rows it is true by
//! construction (the `stability` key). Three checks say what holds between the samples:
//!
//! - [`MonotonicityCheck`] (key `stability_along_run`): is `V` (eq. 10) non-increasing from
//!   row to row? How many rows does it rise at, and by what largest factor
//!   `max_{t1 <= t2} V(t2) / V(t1)`? Intervals that contain a reference breakpoint are
//!   counted apart (there `e'` jumps with `q_d'`, and the paper's claim is between them).
//! - [`SubstepCheck`] (key `sampled_data.substeps`): the continuous-time rate identity of
//!   eq. (12), `e'^T M e'' + e^T K_p e' = -e'^T (D + K_d) e'` with the plant's `e''` under the
//!   held voltage, evaluated at the integrator's sub-steps inside each sample (nominal plant,
//!   RK4 or held-gauss: the states are reproduced from each row with the simulator's own
//!   method and sub-step grid, and the reproduction of the next row is reported).
//! - [`DiscreteCertificate`] (key `sampled_data.certificate`): the discrete-time Lyapunov
//!   function of the linearised zero-order-hold loop (constant heading, `C = 0`, per axis the
//!   exact one-sample map `Phi` of [`crate::analysis::sampled_map`]), `V_d = sum_i z_i^T P_i
//!   z_i`, `z_i = [e_i, e_i']`, with `Phi^T P Phi - P = -I`. On the linear loop
//!   `V_d(k+1) - V_d(k) = -|z_k|^2` exactly; along the run the reference's motion inside a
//!   sample and the heading's rotation are what the linearisation leaves out, and the check
//!   reports whether `V_d` decreased anyway.

use crate::analysis::LinearEquivalent;
use crate::plant::{NominalPlant, Plant};
use crate::sim::Record;
use nalgebra::{Matrix2, Matrix4, Vector3, Vector4};
use omnipbc_core::{energy, Model, Trajectory};
use serde::Serialize;

/// A rise of `V` from one row to the next counts when `V_{k+1} > V_k (1 + REL) + ABS`: the
/// round-off of `V` itself, far below the rises the checks exist to show.
pub const RISE_RELATIVE: f64 = 1e-9;
/// See [`RISE_RELATIVE`].
pub const RISE_ABSOLUTE: f64 = 1e-18;

/// `V` along the rows of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MonotonicityCheck {
    /// Row-to-row intervals compared (rows - 1).
    pub intervals: usize,
    /// Intervals over which `V` rose, outside the intervals that contain a reference
    /// breakpoint.
    pub increases: usize,
    /// The first such interval's start, s (NaN when none).
    pub first_increase_t: f64,
    /// Intervals that contain a reference breakpoint, and how many of them `V` rose over.
    pub breakpoint_intervals: usize,
    /// How many of the breakpoint intervals `V` rose over.
    pub breakpoint_increases: usize,
    /// `max_{t1 <= t2} V(t2) / V(t1)` over the whole run, breakpoints included (1 when `V`
    /// never rises), and the two times.
    pub largest_rise_ratio: f64,
    /// Where that rise starts, s.
    pub largest_rise_from_t: f64,
    /// Where it ends, s.
    pub largest_rise_to_t: f64,
    /// The same largest factor with both times on the same side of every breakpoint, and
    /// the two times.
    pub largest_rise_ratio_between_breakpoints: f64,
    /// Where that rise starts, s.
    pub between_breakpoints_from_t: f64,
    /// Where it ends, s.
    pub between_breakpoints_to_t: f64,
    /// True if `V` rose over no interval free of breakpoints: the paper's "V is
    /// non-increasing", row by row.
    pub non_increasing: bool,
}

fn rises(a: f64, b: f64) -> bool {
    b > a * (1.0 + RISE_RELATIVE) + RISE_ABSOLUTE
}

/// `V` (`v[k]` at `t[k]`) checked for monotonicity; `reference` gives the breakpoints.
/// `None` for fewer than one row or a NaN `V` (a law without eq. (12)).
pub fn monotonicity<R: Trajectory<f64>>(
    t: &[f64],
    v: &[f64],
    reference: &R,
) -> Option<MonotonicityCheck> {
    if v.is_empty() || v.iter().any(|x| x.is_nan()) || t.len() != v.len() {
        return None;
    }
    let (mut increases, mut first, mut bp, mut bp_inc) = (0, f64::NAN, 0, 0);
    // Running minimum for the largest factor, over the run and since the last breakpoint.
    let (mut min_all, mut min_all_k) = (v[0], 0);
    let (mut min_seg, mut min_seg_k) = (v[0], 0);
    let (mut seg_from, mut seg_to) = (t[0], t[0]);
    let (mut ratio, mut from, mut to) = (1.0f64, t[0], t[0]);
    let mut ratio_seg = 1.0f64;
    for k in 1..v.len() {
        let crosses = reference
            .next_breakpoint(t[k - 1])
            .is_some_and(|b| b <= t[k] + 1e-12);
        if crosses {
            bp += 1;
            bp_inc += usize::from(rises(v[k - 1], v[k]));
            min_seg = v[k];
            min_seg_k = k;
        } else if rises(v[k - 1], v[k]) {
            increases += 1;
            if first.is_nan() {
                first = t[k - 1];
            }
        }
        if min_all > 0.0 && v[k] / min_all > ratio {
            ratio = v[k] / min_all;
            from = t[min_all_k];
            to = t[k];
        }
        if min_seg > 0.0 && v[k] / min_seg > ratio_seg {
            ratio_seg = v[k] / min_seg;
            seg_from = t[min_seg_k];
            seg_to = t[k];
        }
        if v[k] < min_all {
            min_all = v[k];
            min_all_k = k;
        }
        if v[k] < min_seg {
            min_seg = v[k];
            min_seg_k = k;
        }
    }
    Some(MonotonicityCheck {
        intervals: v.len() - 1,
        increases,
        first_increase_t: first,
        breakpoint_intervals: bp,
        breakpoint_increases: bp_inc,
        largest_rise_ratio: ratio,
        largest_rise_from_t: from,
        largest_rise_to_t: to,
        largest_rise_ratio_between_breakpoints: ratio_seg,
        between_breakpoints_from_t: seg_from,
        between_breakpoints_to_t: seg_to,
        non_increasing: increases == 0,
    })
}

/// The rate identity of eq. (12) at the integrator's sub-steps inside the samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SubstepCheck {
    /// Sub-step instants evaluated: the interior ones and the left limit at each `t_k+1`.
    pub substeps: usize,
    /// `max |dV/dt (definition) - dV/dt (identity)|` over them, and where.
    pub rate_residual_max_abs: f64,
    /// Where the largest residual is, s.
    pub rate_residual_max_t: f64,
    /// The residual over the size of the terms it is the difference of.
    pub rate_residual_relative: f64,
    /// True if the relative residual is at round-off ([`crate::metrics::ROUND_OFF_RELATIVE`]).
    pub identity_holds: bool,
    /// Sub-step instants at which `dV/dt > 0` (V rising), by the definition's rate.
    pub rate_positive: usize,
    /// `max_k |x(t_k+1) reproduced - x(t_k+1) recorded|`: how exactly the sub-steps are the
    /// simulator's (0 when they are its own arithmetic).
    pub reproduction_error_max: f64,
}

/// Eq. (12) between the samples of a sampled run on the nominal plant `plant` integrated by
/// `integrator` (`None` for Dormand-Prince, whose steps are not reproduced); `model`, `kp`,
/// `kd` are the controller's (V's) as in [`crate::metrics::lyapunov_samples`].
#[allow(clippy::too_many_arguments)]
pub fn substep_check<R: Trajectory<f64>>(
    plant: &Model<f64>,
    model: &Model<f64>,
    kp: &Vector3<f64>,
    kd: &Vector3<f64>,
    reference: &R,
    records: &[Record],
    integrator: &crate::scenario::Integrator,
) -> Option<SubstepCheck> {
    let p = NominalPlant { model: *plant };
    // The simulator's own step, method and grid.
    let (step, mut method) = crate::sim::FixedStep::of(integrator)?;
    let (mut n_eval, mut res, mut res_t, mut scale, mut positive, mut repro) =
        (0, 0.0f64, f64::NAN, 0.0f64, 0, 0.0f64);
    for w in records.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let (t0, t1) = (a.t, b.t);
        // The simulator's grid: n = ceil((t1 - t0) / step), points t0 + (t1 - t0) i / n.
        let n = ((t1 - t0) / step - 1e-9).ceil().max(1.0);
        let mut x = p.initial_state(&a.q, &a.q_dot);
        let mut t = t0;
        let mut i = 1.0;
        while i <= n {
            let target = if i >= n { t1 } else { t0 + (t1 - t0) * i / n };
            x = method.take(&p, t, &x, (), &a.u, target - t);
            t = target;
            // The state at `t` (the left limit at t1), voltage u_k still held.
            let q = p.pose(&x);
            let q_dot = p.velocity(&x);
            let q_ddot = p.acceleration(t, &x, (), &a.u);
            let r = reference.sample(t);
            let e = q - r.q;
            let e_dot = q_dot - r.q_dot;
            let e_ddot = q_ddot - r.q_ddot;
            let direct = energy::lyapunov_rate_direct(model, kp, &e, &e_dot, &e_ddot);
            let identity =
                energy::lyapunov_rate(model, &e_dot) - e_dot.dot(&e_dot.component_mul(kd));
            let d = (direct - identity).abs();
            if d > res {
                res = d;
                res_t = t;
            }
            scale = scale.max(direct.abs()).max(identity.abs());
            positive += usize::from(direct > 0.0);
            n_eval += 1;
            i += 1.0;
        }
        repro = repro
            .max((p.pose(&x) - b.q).amax())
            .max((p.velocity(&x) - b.q_dot).amax());
    }
    if n_eval == 0 {
        return None;
    }
    let rel = if scale > 0.0 { res / scale } else { 0.0 };
    Some(SubstepCheck {
        substeps: n_eval,
        rate_residual_max_abs: res,
        rate_residual_max_t: res_t,
        rate_residual_relative: rel,
        identity_holds: rel <= crate::metrics::ROUND_OFF_RELATIVE,
        rate_positive: positive,
        reproduction_error_max: repro,
    })
}

/// `P` with `Phi^T P Phi - P = -Q` (discrete Lyapunov equation), from the 4x4 linear system
/// `(I - Phi^T (x) Phi^T) vec(P) = vec(Q)`. `None` if it is singular or `P` is not positive
/// definite (the map is not Schur stable).
pub fn discrete_lyapunov(phi: &Matrix2<f64>, q: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let a = phi.transpose();
    let kron = a.kronecker(&a);
    let lhs = Matrix4::identity() - kron;
    let rhs = Vector4::new(q[(0, 0)], q[(1, 0)], q[(0, 1)], q[(1, 1)]);
    let x = lhs.lu().solve(&rhs)?;
    let p = Matrix2::new(x[0], x[2], x[1], x[3]);
    let p = 0.5 * (p + p.transpose());
    (p[(0, 0)] > 0.0 && p.determinant() > 0.0 && p.iter().all(|v| v.is_finite())).then_some(p)
}

/// `P` with `A^T P A - P = -I` for a map of any size (the delayed loop's
/// [`crate::analysis::delayed_map`]), by the doubling iteration `P <- P + A^T P A`,
/// `A <- A^2`, which sums `sum_j (A^T)^j A^j`. `None` when it does not converge (the map is
/// not Schur stable).
pub fn discrete_lyapunov_any(a: &nalgebra::DMatrix<f64>) -> Option<nalgebra::DMatrix<f64>> {
    let n = a.nrows();
    let mut p = nalgebra::DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    for _ in 0..64 {
        let step = ak.transpose() * &p * &ak;
        p += &step;
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        if step.amax() <= 1e-15 * p.amax() {
            let p = 0.5 * (&p + p.transpose());
            return p.clone().cholesky().map(|_| p);
        }
        ak = &ak * &ak;
    }
    None
}

/// The certificate with an actuation delay: per axis the state `[e_k, e'_k, tau_{k-1}, ...,
/// tau_{k-L}]` of [`crate::analysis::delayed_map`], the held commands rebuilt from the
/// errors of the earlier rows (`tau_j = -kp e_j - kd e'_j`, 0 before the first row), and
/// `P` of [`discrete_lyapunov_any`]; `p` reports each axis' `[e, e']` block of `P`.
pub fn delayed_certificate<R: Trajectory<f64>>(
    eq: &LinearEquivalent,
    ts: f64,
    whole: usize,
    fraction: f64,
    reference: &R,
    records: &[Record],
) -> DiscreteCertificate {
    let ps: Option<Vec<nalgebra::DMatrix<f64>>> = eq
        .axes
        .iter()
        .map(|a| {
            discrete_lyapunov_any(&crate::analysis::delayed_map(
                a.plant_m, a.plant_d, a.held_kp, a.held_kd, ts, whole, fraction,
            ))
        })
        .collect();
    let Some(ps) = ps else {
        return NO_CERTIFICATE;
    };
    let errors: Vec<(Vector3<f64>, Vector3<f64>)> = records
        .iter()
        .map(|r| (r.q - r.reference.q, r.q_dot - r.reference.q_dot))
        .collect();
    let vd: Vec<f64> = (0..records.len())
        .map(|k| {
            (0..3)
                .map(|i| {
                    let p = &ps[i];
                    let n = p.nrows();
                    let a = &eq.axes[i];
                    let z = nalgebra::DVector::from_fn(n, |j, _| match j {
                        0 => errors[k].0[i],
                        1 => errors[k].1[i],
                        lag => k.checked_sub(lag - 1).map_or(0.0, |r| {
                            -a.held_kp * errors[r].0[i] - a.held_kd * errors[r].1[i]
                        }),
                    });
                    z.dot(&(p * &z))
                })
                .sum()
        })
        .collect();
    let blocks = core::array::from_fn(|i| [ps[i][(0, 0)], ps[i][(0, 1)], ps[i][(1, 1)]]);
    certificate_along(blocks, &vd, reference, records)
}

/// The sampled-data certificate along a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DiscreteCertificate {
    /// Per axis `x`, `y`, `theta`: `P = [[p11, p12], [p12, p22]]` as `[p11, p12, p22]`, or
    /// absent when the linearised sampled loop is not Schur stable (then no certificate
    /// exists and `holds` is false).
    pub p: Option<[[f64; 3]; 3]>,
    /// `V_d` at the first row.
    pub initial: f64,
    /// The largest `V_d` along the run.
    pub max: f64,
    /// Row-to-row intervals over which `V_d` rose (breakpoint intervals apart), as for `V`.
    pub along_run: Option<MonotonicityCheck>,
    /// True if `P` exists and `V_d` rose over no breakpoint-free interval.
    pub holds: bool,
}

/// The certificate of the linearised loop `eq` sampled every `ts` s, checked on `records`.
pub fn discrete_certificate<R: Trajectory<f64>>(
    eq: &LinearEquivalent,
    ts: f64,
    reference: &R,
    records: &[Record],
) -> DiscreteCertificate {
    let ps: Option<Vec<Matrix2<f64>>> = eq
        .axes
        .iter()
        .map(|a| {
            let phi = crate::analysis::sampled_map(a.plant_m, a.plant_d, a.held_kp, a.held_kd, ts);
            discrete_lyapunov(&phi, &Matrix2::identity())
        })
        .collect();
    let Some(ps) = ps else {
        return NO_CERTIFICATE;
    };
    let vd: Vec<f64> = records.iter().map(|r| certificate_value(&ps, r)).collect();
    let blocks = core::array::from_fn(|i| [ps[i][(0, 0)], ps[i][(0, 1)], ps[i][(1, 1)]]);
    certificate_along(blocks, &vd, reference, records)
}

/// The certificate from `P`'s `[e, e']` blocks and `V_d` on every row.
fn certificate_along<R: Trajectory<f64>>(
    p: [[f64; 3]; 3],
    vd: &[f64],
    reference: &R,
    records: &[Record],
) -> DiscreteCertificate {
    let t: Vec<f64> = records.iter().map(|r| r.t).collect();
    let along = monotonicity(&t, vd, reference);
    DiscreteCertificate {
        p: Some(p),
        initial: vd.first().copied().unwrap_or(f64::NAN),
        max: vd.iter().copied().fold(f64::NAN, f64::max),
        along_run: along,
        holds: along.is_some_and(|m| m.non_increasing),
    }
}

/// No certificate: the linearised sampled loop is not Schur stable.
const NO_CERTIFICATE: DiscreteCertificate = DiscreteCertificate {
    p: None,
    initial: f64::NAN,
    max: f64::NAN,
    along_run: None,
    holds: false,
};

/// `V_d = sum_i z_i^T P_i z_i`, `z_i = [e_i, e_i']`, `e = q - q_d` unwrapped.
pub fn certificate_value(ps: &[Matrix2<f64>], r: &Record) -> f64 {
    let e = r.q - r.reference.q;
    let e_dot = r.q_dot - r.reference.q_dot;
    (0..3)
        .map(|i| {
            let z = nalgebra::Vector2::new(e[i], e_dot[i]);
            z.dot(&(ps[i] * z))
        })
        .sum()
}

/// The sampled-data report (`metrics.json` key `sampled_data`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SampledDataCheck {
    /// Eq. (12)'s identity at the integrator's sub-steps; absent on the wheels plant, with
    /// Dormand-Prince (whose steps are not reproduced) and with an actuation delay that
    /// has a fraction of a sample.
    pub substeps: Option<SubstepCheck>,
    /// The discrete-time certificate; absent for a kind without a linear equivalent.
    pub certificate: Option<DiscreteCertificate>,
}

/// The checks of this module for a run: `V` along the rows (any law with eq. (12)), and the
/// sampled-data report (sampled control only).
pub fn for_run(run: &crate::report::Run) -> (Option<MonotonicityCheck>, Option<SampledDataCheck>) {
    let s = &run.scenario;
    let Some((kp, kd)) = s.controller.law.spec().eq12_gains() else {
        return (None, None);
    };
    let t: Vec<f64> = run.records.iter().map(|r| r.t).collect();
    let v: Vec<f64> = run.lyapunov.iter().map(|l| l.v).collect();
    let along = monotonicity(&t, &v, &s.reference);
    let Some(ts) = s.controller.timing.period() else {
        return (along, None);
    };
    let (whole, fraction) = s.controller.timing.delay_split();
    let delayed = whole > 0 || fraction > 0.0;
    let plant = Some(s.plant_model);
    let substeps = match (s.plant.model, s.plant.integrator, plant) {
        // The sub-steps are rebuilt with the row's voltage held over the whole interval,
        // which a delay with a fraction of a sample changes inside it.
        _ if fraction > 0.0 => None,
        (crate::scenario::PlantModel::Nominal, integrator, Some(p)) => substep_check(
            &p,
            &run.model,
            &Vector3::from(kp),
            &Vector3::from(kd),
            &s.reference,
            &run.records,
            &integrator,
        ),
        _ => None,
    };
    let certificate = crate::checks::linear_equivalent(s, &run.model)
        .ok()
        .map(|eq| {
            if delayed {
                delayed_certificate(&eq, ts, whole, fraction, &s.reference, &run.records)
            } else {
                discrete_certificate(&eq, ts, &s.reference, &run.records)
            }
        });
    (
        along,
        Some(SampledDataCheck {
            substeps,
            certificate,
        }),
    )
}
