//! The sampled-data checks: `V` along the rows, eq. (12) at the sub-steps, the discrete-time
//! certificate.

use nalgebra::{Matrix2, Vector3};
use omnipbc_core::Trajectory;
use omnipbc_sim::analysis::LinearEquivalent;
use omnipbc_sim::report;
use omnipbc_sim::sampled::*;
use omnipbc_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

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
    let p =
        discrete_lyapunov(&Matrix2::new(0.5, 0.0, 0.0, 0.5), &Matrix2::identity()).expect("stable");
    assert!((p - Matrix2::identity() * (4.0 / 3.0)).amax() < 1e-15);
    let phi = Matrix2::new(0.9, 0.2, -0.3, 0.7);
    let p = discrete_lyapunov(&phi, &Matrix2::identity()).expect("stable");
    let res = phi.transpose() * p * phi - p + Matrix2::identity();
    assert!(res.amax() < 1e-12, "{res}");
    assert!(discrete_lyapunov(&Matrix2::new(1.1, 0.0, 0.0, 0.5), &Matrix2::identity()).is_none());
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
            !(t0 < 10.0 && run.records[k].t >= 10.0)
                && v[k] > v[k - 1] * (1.0 + RISE_RELATIVE) + RISE_ABSOLUTE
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
    let eq = omnipbc_sim::checks::linear_equivalent(&s, &run.model).expect("linear");
    let ps: Vec<Matrix2<f64>> = eq
        .axes
        .iter()
        .map(|a| {
            let phi = omnipbc_sim::analysis::sampled_map(
                a.plant_m, a.plant_d, a.held_kp, a.held_kd, 0.01,
            );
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
    let a = omnipbc_sim::analysis::delayed_map(m, d, 20.0, 0.0, 0.01, 1, 0.003);
    let p = discrete_lyapunov_any(&a).expect("stable");
    let res = a.transpose() * &p * &a - &p + nalgebra::DMatrix::identity(4, 4);
    assert!(res.amax() < 1e-9 * p.amax(), "{res}");
    let unstable = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.01, 0.5]));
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
    let eq = omnipbc_sim::checks::linear_equivalent(&s, &s.model).expect("linear");
    let ps: Vec<nalgebra::DMatrix<f64>> = eq
        .axes
        .iter()
        .map(|a| {
            let m =
                omnipbc_sim::analysis::delayed_map(a.plant_m, a.plant_d, 20.0, 0.0, 0.01, 1, 0.003);
            discrete_lyapunov_any(&m).expect("stable")
        })
        .collect();
    let r = &run.records;
    let z = |k: usize, i: usize| {
        let tau = |j: Option<usize>| j.map_or(0.0, |j| -20.0 * (r[j].q[i] - r[j].reference.q[i]));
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
    let eq = omnipbc_sim::checks::linear_equivalent(&s, &s.model).expect("linear");
    let run = report::run(&s);
    let cert = delayed_certificate(&eq, 0.01, 2, 0.0, &s.reference, &run.records);
    assert!(cert.p.is_none() && !cert.holds);
}
