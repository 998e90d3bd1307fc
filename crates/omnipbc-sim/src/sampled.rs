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
//!   RK4: the states are reproduced from each row with the simulator's own sub-step grid, and
//!   the reproduction of the next row is reported).
//! - [`DiscreteCertificate`] (key `sampled_data.certificate`): the discrete-time Lyapunov
//!   function of the linearised zero-order-hold loop (constant heading, `C = 0`, per axis the
//!   exact one-sample map `Phi` of [`crate::analysis::sampled_map`]), `V_d = sum_i z_i^T P_i
//!   z_i`, `z_i = [e_i, e_i']`, with `Phi^T P Phi - P = -I`. On the linear loop
//!   `V_d(k+1) - V_d(k) = -|z_k|^2` exactly; along the run the reference's motion inside a
//!   sample and the heading's rotation are what the linearisation leaves out, and the check
//!   reports whether `V_d` decreased anyway.

use crate::analysis::LinearEquivalent;
use crate::ode::rk4_step;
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
/// RK4 with `step`; `model`, `kp`, `kd` are the controller's (V's) as in
/// [`crate::metrics::lyapunov_samples`].
#[allow(clippy::too_many_arguments)]
pub fn substep_check<R: Trajectory<f64>>(
    plant: &Model<f64>,
    model: &Model<f64>,
    kp: &Vector3<f64>,
    kd: &Vector3<f64>,
    reference: &R,
    records: &[Record],
    step: f64,
) -> Option<SubstepCheck> {
    let p = NominalPlant { model: *plant };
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
            let mut f = |tt: f64, xx: &_| p.derivative(tt, xx, (), &a.u);
            x = rk4_step(&mut f, t, &x, target - t);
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
fn delayed_certificate<R: Trajectory<f64>>(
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
        (
            crate::scenario::PlantModel::Nominal,
            crate::scenario::Integrator::Rk4 { step },
            Some(p),
        ) => substep_check(
            &p,
            &run.model,
            &Vector3::from(kp),
            &Vector3::from(kd),
            &s.reference,
            &run.records,
            step,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report;
    use crate::scenario::Scenario;

    const PAPER: &str = include_str!("../../../scenarios/paper-circle-nominal.toml");

    struct NoBreakpoints;
    impl Trajectory<f64> for NoBreakpoints {
        fn sample(&self, _t: f64) -> omnipbc_core::RefSample<f64> {
            omnipbc_core::RefSample {
                q: Vector3::zeros(),
                q_dot: Vector3::zeros(),
                q_ddot: Vector3::zeros(),
            }
        }
    }

    /// Counts and the largest factor on a sequence worked by hand.
    #[test]
    fn monotonicity_of_a_hand_worked_sequence() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let v = [1.0, 0.5, 0.75, 0.2, 0.6];
        let m = monotonicity(&t, &v, &NoBreakpoints).expect("rows");
        assert_eq!((m.intervals, m.increases), (4, 2));
        assert_eq!(m.first_increase_t, 1.0);
        assert!((m.largest_rise_ratio - 3.0).abs() < 1e-15); // 0.6 / 0.2
        assert_eq!((m.largest_rise_from_t, m.largest_rise_to_t), (3.0, 4.0));
        assert!(!m.non_increasing);
        let m = monotonicity(&t, &[1.0, 0.5, 0.5, 0.2, 0.1], &NoBreakpoints).expect("rows");
        assert!(m.non_increasing && m.increases == 0 && m.largest_rise_ratio == 1.0);
    }

    /// `Phi = diag(1/2, 1/2)`: `P - P/4 = I`, so `P = 4/3 I`; for a coupled `Phi` the
    /// equation's own residual is at round-off; an unstable `Phi` has no certificate.
    #[test]
    fn discrete_lyapunov_solves_its_equation() {
        let p = discrete_lyapunov(&Matrix2::new(0.5, 0.0, 0.0, 0.5), &Matrix2::identity())
            .expect("stable");
        assert!((p - Matrix2::identity() * (4.0 / 3.0)).amax() < 1e-15);
        let phi = Matrix2::new(0.9, 0.2, -0.3, 0.7);
        let p = discrete_lyapunov(&phi, &Matrix2::identity()).expect("stable");
        let res = phi.transpose() * p * phi - p + Matrix2::identity();
        assert!(res.amax() < 1e-12, "{res}");
        assert!(
            discrete_lyapunov(&Matrix2::new(1.1, 0.0, 0.0, 0.5), &Matrix2::identity()).is_none()
        );
    }

    /// Issue 18, item 2: on paper-circle-nominal the old check reports eq. (12) holding
    /// (at the sample instants, by construction under the hold) while V, computed here from
    /// eq. (10) itself, rises at 541 rows after t = 10 s; the sub-step identity and the
    /// discrete certificate both fail.
    #[test]
    fn issue18_paper_circle_nominal_shows_the_rises_of_v() {
        let s = Scenario::parse(PAPER, "paper-circle-nominal.toml")
            .expect("valid")
            .0;
        let run = report::run(&s);
        assert!(run.failure.is_none());
        let m = run.metrics();
        assert!(m.stability.expect("eq. 12").identity_holds);
        // V = 1/2 e'^T M e' + 1/2 e^T K_p e, M = diag(m_x, m_x, m_theta), K_p = 20 I.
        let mm = run.model.mass_diag();
        let v: Vec<f64> = run
            .records
            .iter()
            .map(|r| {
                let (e, ed) = (r.q - r.reference.q, r.q_dot - r.reference.q_dot);
                0.5 * ed.dot(&mm.component_mul(&ed)) + 10.0 * e.dot(&e)
            })
            .collect();
        let rises: Vec<f64> = (1..v.len())
            .filter(|&k| {
                let t0 = run.records[k - 1].t;
                !(t0 < 10.0 && run.records[k].t >= 10.0) && rises(v[k - 1], v[k])
            })
            .map(|k| run.records[k - 1].t)
            .collect();
        let along = m.stability_along_run.expect("eq. 12");
        assert_eq!(rises.len(), 541);
        assert_eq!(along.increases, rises.len());
        assert!(rises.iter().all(|&t| t > 10.0));
        assert!(!along.non_increasing);
        assert_eq!(along.breakpoint_intervals, 1);
        assert!(
            along.largest_rise_ratio_between_breakpoints > 1.4,
            "{along:?}"
        );
        let sd = m.sampled_data.expect("sampled");
        let sub = sd.substeps.expect("nominal, rk4");
        assert!(
            !sub.identity_holds && sub.rate_residual_relative > 0.1,
            "{sub:?}"
        );
        assert_eq!(sub.substeps, 3000 * 10);
        assert_eq!(sub.reproduction_error_max, 0.0);
        let cert = sd.certificate.expect("linear equivalent");
        assert!(cert.p.is_some() && !cert.holds, "{cert:?}");
    }

    /// The paper's nominal scenario turned into 3 s of regulation from (0.05, -0.03, 0) m to
    /// the origin at constant heading.
    fn regulation() -> String {
        PAPER
            .replace("duration = 30.0", "duration = 3.0")
            .replace(
                "kind = \"circle\"\nradius = 0.8\nperiod = 30.0",
                "kind = \"hold\"\npose = [0.0, 0.0, 0.0]",
            )
            .replace(
                "[trajectory.heading]\nkind = \"ramp\"\nstart = 10.0\nrate = 0.32\n",
                "",
            )
            .replace("pose = [0.8, 0.0, 0.0]", "pose = [0.05, -0.03, 0.0]")
            .replace("windows = [[0.0, 10.0], [10.0, 30.0]]", "windows = []")
    }

    /// Regulation to a pose at constant heading: the linearised loop is the loop (C = 0, no
    /// reference motion), so `V_d(k) - V_d(k+1) = z_k^T z_k` (Q = I) exactly, the certificate
    /// holds, and V itself decreases; the sub-step identity still fails (the held voltage is
    /// not the law's between samples). At rest on the set point it holds (u = 0 = the law).
    #[test]
    fn issue18_certificate_holds_on_linear_regulation() {
        let text = regulation();
        let s = Scenario::parse(&text, "hold.toml").expect("valid").0;
        let run = report::run(&s);
        assert!(run.failure.is_none());
        let m = run.metrics();
        assert!(m.stability_along_run.expect("eq. 12").non_increasing);
        let sd = m.sampled_data.expect("sampled");
        let cert = sd.certificate.expect("linear");
        assert!(cert.holds, "{cert:?}");
        let eq = crate::checks::linear_equivalent(&s, &run.model).expect("linear");
        let ps: Vec<Matrix2<f64>> = eq
            .axes
            .iter()
            .map(|a| {
                let phi =
                    crate::analysis::sampled_map(a.plant_m, a.plant_d, a.held_kp, a.held_kd, 0.01);
                discrete_lyapunov(&phi, &Matrix2::identity()).expect("stable")
            })
            .collect();
        for w in run.records.windows(2).take(50) {
            let (a, b) = (&w[0], &w[1]);
            let z2 =
                (a.q - a.reference.q).norm_squared() + (a.q_dot - a.reference.q_dot).norm_squared();
            let drop = certificate_value(&ps, a) - certificate_value(&ps, b);
            assert!(
                (drop - z2).abs() <= 1e-6 * z2,
                "t = {}: {drop} vs {z2}",
                a.t
            );
        }
        assert!(!sd.substeps.expect("rk4").identity_holds);
        // At rest on the set point.
        let rest = text.replace("pose = [0.05, -0.03, 0.0]", "pose = [0.0, 0.0, 0.0]");
        let s = Scenario::parse(&rest, "rest.toml").expect("valid").0;
        let sub = report::run(&s)
            .metrics()
            .sampled_data
            .expect("sampled")
            .substeps;
        assert!(sub.expect("rk4").identity_holds);
    }

    /// The doubling solution of the discrete Lyapunov equation: on a 2x2 map it is the
    /// Kronecker solution; on the 4x4 delayed map its own residual `A^T P A - P + I` is at
    /// round-off; an unstable map has none.
    #[test]
    fn discrete_lyapunov_any_solves_its_equation() {
        let phi = Matrix2::new(0.9, 0.2, -0.3, 0.7);
        let p2 = discrete_lyapunov(&phi, &Matrix2::identity()).expect("stable");
        let a = nalgebra::DMatrix::from_fn(2, 2, |i, j| phi[(i, j)]);
        let p = discrete_lyapunov_any(&a).expect("stable");
        assert!((p.fixed_view::<2, 2>(0, 0) - p2).amax() < 1e-12 * p2.amax());
        let model = omnipbc_core::Model::new(omnipbc_core::RobotParams::paper()).expect("valid");
        let (m, d) = (model.mass_diag().x, model.damping_diag().x);
        let a = crate::analysis::delayed_map(m, d, 20.0, 0.0, 0.01, 1, 0.003);
        let p = discrete_lyapunov_any(&a).expect("stable");
        let res = a.transpose() * &p * &a - &p + nalgebra::DMatrix::identity(4, 4);
        assert!(res.amax() < 1e-9 * p.amax(), "{res}");
        let unstable =
            nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.01, 0.5]));
        assert!(discrete_lyapunov_any(&unstable).is_none());
    }

    /// With `actuation_delay = 13 ms` (one sample and 3 ms) the regulation run's certificate
    /// is that of the delayed loop and holds; with computed torque (`kp = 3600`, `kd = 120`)
    /// and 20 ms of delay the delayed loop is not Schur stable, and there is no certificate.
    /// The sub-step identity is not reported with a fraction of a sample.
    #[test]
    fn delayed_certificate_holds_on_regulation_and_is_absent_when_unstable() {
        let text = regulation();
        let delayed = text.replace(
            "sample_time = 0.01",
            "sample_time = 0.01\nactuation_delay = 0.013",
        );
        let s = Scenario::parse(&delayed, "hold.toml").expect("valid").0;
        let run = report::run(&s);
        assert!(run.failure.is_none());
        let sd = run.metrics().sampled_data.expect("sampled");
        assert!(sd.substeps.is_none());
        let cert = sd.certificate.expect("linear");
        assert!(cert.holds && cert.p.is_some(), "{cert:?}");
        // On the exact linear loop V_d(k) - V_d(k+1) = |z_k|^2 (Q = I), with z built here
        // from the rows: the heading stays 0, so per axis the held command is eq. (11)'s
        // -K_p e (K_d = 0) and z = [e_k, e'_k, tau_{k-1}, tau_{k-2}].
        let eq = crate::checks::linear_equivalent(&s, &s.model).expect("linear");
        let ps: Vec<nalgebra::DMatrix<f64>> = eq
            .axes
            .iter()
            .map(|a| {
                let m =
                    crate::analysis::delayed_map(a.plant_m, a.plant_d, 20.0, 0.0, 0.01, 1, 0.003);
                discrete_lyapunov_any(&m).expect("stable")
            })
            .collect();
        let r = &run.records;
        let z = |k: usize, i: usize| {
            let tau =
                |j: Option<usize>| j.map_or(0.0, |j| -20.0 * (r[j].q[i] - r[j].reference.q[i]));
            nalgebra::DVector::from_vec(vec![
                r[k].q[i] - r[k].reference.q[i],
                r[k].q_dot[i] - r[k].reference.q_dot[i],
                tau(k.checked_sub(1)),
                tau(k.checked_sub(2)),
            ])
        };
        let vd = |k: usize| {
            (0..3)
                .map(|i| z(k, i).dot(&(&ps[i] * z(k, i))))
                .sum::<f64>()
        };
        assert!((vd(0) - cert.initial).abs() <= 1e-12 * vd(0));
        for k in 0..50 {
            let z2: f64 = (0..3).map(|i| z(k, i).norm_squared()).sum();
            let drop = vd(k) - vd(k + 1);
            assert!((drop - z2).abs() <= 1e-6 * z2, "k = {k}: {drop} vs {z2}");
        }
        // On the paper circle (reference motion, rotation) the delayed certificate exists
        // and fails, as the undelayed one does.
        let circle = PAPER.replace(
            "sample_time = 0.01",
            "sample_time = 0.01\nactuation_delay = 0.013",
        );
        let s_c = Scenario::parse(&circle, "c.toml").expect("valid").0;
        let c = report::run(&s_c)
            .metrics()
            .sampled_data
            .expect("sampled")
            .certificate
            .expect("linear");
        assert!(c.p.is_some() && !c.holds, "{c:?}");
        let ct = delayed
            .replace("actuation_delay = 0.013", "actuation_delay = 0.02")
            .replace(
                "kind = \"passivity\"\nkp = [20.0, 20.0, 20.0]",
                "kind = \"computed-torque\"\nkp = [3600.0, 3600.0, 3600.0]\nkd = [120.0, 120.0, 120.0]",
            );
        let s = Scenario::parse(&ct, "ct.toml").expect("valid").0;
        let eq = crate::checks::linear_equivalent(&s, &s.model).expect("linear");
        let run = report::run(&s);
        let cert = delayed_certificate(&eq, 0.01, 2, 0.0, &s.reference, &run.records);
        assert!(cert.p.is_none() && !cert.holds);
    }

    /// A gain for which the zero-order-hold loop is unstable (spectral radius >= 1) has no
    /// certificate: `p` is absent and `holds` is false.
    #[test]
    fn issue18_no_certificate_for_an_unstable_sampled_loop() {
        let s = Scenario::parse(PAPER, "paper.toml").expect("valid").0;
        let run = report::run(&s);
        let model = run.model;
        let kp = [1e5, 1e5, 1e5];
        let eq = LinearEquivalent::energy_shaping("", &model, &kp, &[0.0; 3]);
        assert!(eq.sampled_spectral_radius(0.01).iter().any(|&r| r >= 1.0));
        let cert = discrete_certificate(&eq, 0.01, &s.reference, &run.records);
        assert!(cert.p.is_none() && !cert.holds);
    }
}
