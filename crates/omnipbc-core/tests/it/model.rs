//! The model of eqs. (1) to (5) against the paper's printed values and independent derivations.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use approx::assert_relative_eq;
use nalgebra::{Matrix3, Vector3};
use omnipbc_core::params::BackEmf;
use omnipbc_core::{Model, RobotParams};
use proptest::prelude::*;

fn paper_model(speed_constant: f64) -> Model<f64> {
    let mut p = RobotParams::<f64>::paper().spec();
    p.motor.back_emf = BackEmf::SpeedConstantRpmPerVolt(speed_constant);
    Model::new(RobotParams::try_from(p).expect("paper parameters are valid")).unwrap()
}

/// The paper prints D = diag(144.4, 144.4, 10.6); with its k_b = 328 rpm/V the formulas give
/// diag(145.25, 145.25, 10.653); 330 rpm/V reproduces the print.
#[test]
fn damping_matches_the_paper_and_the_discrepancy_is_the_speed_constant() {
    let d = paper_model(328.0).damping_diag();
    assert!((d.x - 145.25).abs() < 0.005, "D_xx = {}", d.x);
    assert!((d.y - 145.25).abs() < 0.005, "D_yy = {}", d.y);
    assert!((d.z - 10.653).abs() < 0.0005, "D_thth = {}", d.z);
    let d = paper_model(330.0).damping_diag();
    // The paper's one decimal.
    assert!((d.x - 144.4).abs() < 0.05, "D_xx = {}", d.x);
    assert!((d.z - 10.6).abs() < 0.05, "D_thth = {}", d.z);
}

/// Remark 1: D = n R_a / (r k_t) (b_0 + k_t k_b / R_a) diag(3/2, 3/2, 3 L_0^2), written out
/// here from the datasheet values, independently of Model's beta route.
#[test]
fn damping_equals_remark_1() {
    let (n, ra, r, kt, b0) = (185.7, 0.61, 0.06, 0.0292, 1.04e-4);
    let kb = 60.0 / (2.0 * std::f64::consts::PI * 328.0);
    let l0: f64 = (0.147 + 0.236) / 2.0;
    let f = n * ra / (r * kt) * (b0 + kt * kb / ra);
    let d = paper_model(328.0).damping_diag();
    assert_relative_eq!(d.x, 1.5 * f, max_relative = 1e-13);
    assert_relative_eq!(d.z, 3.0 * l0 * l0 * f, max_relative = 1e-13);
}

#[test]
fn back_emf_constant_forms_agree() {
    let kb = 60.0 / (2.0 * std::f64::consts::PI * 328.0);
    let mut p = RobotParams::<f64>::paper().spec();
    p.motor.back_emf = BackEmf::VoltSecondPerRad(kb);
    let a = Model::new(RobotParams::try_from(p).unwrap())
        .unwrap()
        .damping_diag();
    let b = paper_model(328.0).damping_diag();
    assert_relative_eq!(a, b, max_relative = 1e-14);
}

/// det B_0 = (3 sqrt 3 / 2) L_0, against nalgebra's LU determinant.
#[test]
fn determinant_closed_form() {
    let m = paper_model(328.0);
    let det = m.body_input().determinant();
    assert_relative_eq!(det, 1.5 * 3f64.sqrt() * m.l0(), max_relative = 1e-14);
    assert_relative_eq!(
        m.input(0.7).determinant(),
        m.input_determinant(),
        max_relative = 1e-13
    );
}

/// Eq. (5) from eq. (3) by the change of frame the paper describes: with q' = R V,
/// M = R M_0 R^T and C = R (M_0 dR^T/dt + C_0 R^T), and D the symmetric part of that C
/// (C_0 holds D's terms too). dR^T/dt by central differences.
#[test]
fn world_frame_matrices_follow_from_the_body_frame() {
    let m = paper_model(328.0);
    for &(theta, theta_dot) in &[(0.0, 0.0), (0.3, 0.32), (2.5, -1.1), (-4.0, 3.0)] {
        let r = Model::<f64>::world_from_body(theta);
        let h = 1e-6;
        let rt_dot = (Model::<f64>::world_from_body(theta + h * theta_dot).transpose()
            - Model::<f64>::world_from_body(theta - h * theta_dot).transpose())
            / (2.0 * h);
        let m_world = r * m.body_mass() * r.transpose();
        let c_world = r * (m.body_mass() * rt_dot + m.body_coriolis(theta_dot) * r.transpose());
        assert_relative_eq!(m_world, m.mass(), epsilon = 1e-12);
        assert_relative_eq!(c_world, m.coriolis(theta_dot) + m.damping(), epsilon = 1e-7);
        // C is skew-symmetric (the step of eq. 12 that removes e'^T C e').
        let c = m.coriolis(theta_dot);
        assert_relative_eq!(c + c.transpose(), Matrix3::zeros(), epsilon = 1e-15);
        // B = R B_0.
        assert_relative_eq!(m.input(theta), r * m.body_input(), epsilon = 1e-15);
    }
}

/// The paper's B(theta) written out entry by entry (eq. 5).
#[test]
fn input_matrix_matches_the_printed_form() {
    let m = paper_model(328.0);
    let s3 = 3f64.sqrt();
    for &th in &[0.0, 0.4, 1.9, -2.2] {
        let (s, c) = f64::sin_cos(th);
        let l = m.l0();
        let printed = Matrix3::new(
            0.5 * (-c - s3 * s),
            0.5 * (-c + s3 * s),
            c,
            0.5 * (-s + s3 * c),
            0.5 * (-s - s3 * c),
            s,
            l,
            l,
            l,
        );
        assert_relative_eq!(m.input(th), printed, epsilon = 1e-15);
    }
}

proptest! {
    /// B(theta) B^-1(theta) = I for any heading and contact radius.
    #[test]
    fn b_times_b_inverse_is_identity(theta in -50.0f64..50.0, l0 in 0.01f64..2.0) {
        let mut p = RobotParams::<f64>::paper().spec();
        p.contact = omnipbc_core::ContactRadius::Single(l0);
        let m = Model::new(RobotParams::try_from(p).unwrap()).unwrap();
        let i = m.input(theta) * m.input_inverse(theta);
        prop_assert!((i - Matrix3::identity()).amax() < 1e-12, "B B^-1 - I = {}", i - Matrix3::identity());
        let i = m.input_inverse(theta) * m.input(theta);
        prop_assert!((i - Matrix3::identity()).amax() < 1e-12);
    }

    /// The same in f32, to f32 round-off.
    #[test]
    fn b_times_b_inverse_is_identity_f32(theta in -50.0f32..50.0) {
        let m = Model::new(RobotParams::<f32>::paper()).unwrap();
        let i = m.input(theta) * m.input_inverse(theta);
        prop_assert!((i - Matrix3::identity()).amax() < 1e-5);
    }
}

/// The closed-loop poles are the roots of m s^2 + d s + k on each axis.
#[test]
fn poles_are_roots_of_the_characteristic_polynomial() {
    let m = paper_model(328.0);
    let kp = Vector3::new(20.0, 20.0, 20.0);
    for kd in [
        Vector3::zeros(),
        Vector3::new(0.0, 0.0, 50.0),
        Vector3::new(-140.0, -140.0, -10.0),
    ] {
        let poles = m.closed_loop_poles(&kp, &kd);
        for (i, p) in poles.iter().enumerate() {
            let (mm, dd, kk) = (m.mass_diag()[i], m.damping_diag()[i] + kd[i], kp[i]);
            for s in [p.slow, p.fast] {
                let res = s * s * mm + s * dd + nalgebra::Complex::new(kk, 0.0);
                let sn = s.re.hypot(s.im);
                assert!(
                    res.re.hypot(res.im) < 1e-9 * (kk + dd.abs() * sn + mm * sn * sn),
                    "axis {i}: residual {res}"
                );
            }
            assert_relative_eq!(
                p.damping_ratio,
                dd / (2.0 * (kk * mm).sqrt()),
                max_relative = 1e-14
            );
        }
    }
    // The slow pole of the translational axes near -0.14 1/s (strongly overdamped).
    let p = m.closed_loop_poles(&kp, &Vector3::zeros());
    assert!((p[0].slow.re + 0.138).abs() < 0.001, "{}", p[0].slow);
}
