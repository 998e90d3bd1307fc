//! The load-time checks: the zero-order-hold spectral radius and the RK4 limit against closed
//! forms.

use nalgebra::{Matrix2, Matrix3};
use omnipbc_sim::checks::*;

/// The same map from the matrix exponential of the augmented system
/// `d/dt [e, e', tau] = [[0, 1, 0], [0, -a, 1/m], [0, 0, 0]] [e, e', tau]` (an independent
/// computation: nalgebra's Pade exponential instead of the closed form).
fn radius_by_expm(m: f64, d: f64, kp: f64, kd: f64, ts: f64) -> f64 {
    let aug = Matrix3::new(0.0, 1.0, 0.0, 0.0, -d / m, 1.0 / m, 0.0, 0.0, 0.0) * ts;
    let x = aug.exp();
    let ad = Matrix2::new(x[(0, 0)], x[(0, 1)], x[(1, 0)], x[(1, 1)]);
    let bd = nalgebra::Vector2::new(x[(0, 2)], x[(1, 2)]);
    let k = nalgebra::RowVector2::new(kp, kd);
    let phi = ad - bd * k;
    phi.complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

#[test]
fn spectral_radius_matches_matrix_exponential() {
    // The paper's x axis (M = 3.2777, D = 145.2467) and theta axis, several gains.
    for &(m, d) in &[(3.2777, 145.2467), (0.2332, 10.653), (1.0, 0.5)] {
        for &kp in &[0.1, 20.0, 500.0, 5e4] {
            for &kd in &[0.0, 3.0] {
                for &ts in &[1e-3, 0.01, 0.1] {
                    let a = sampled_spectral_radius(m, d, kp, kd, ts);
                    let b = radius_by_expm(m, d, kp, kd, ts);
                    assert!(
                        (a - b).abs() < 1e-9 * b.max(1.0),
                        "{m} {d} {kp} {kd} {ts}: {a} vs {b}"
                    );
                }
            }
        }
    }
}

#[test]
fn spectral_radius_limits() {
    // kp -> 0, kd = 0: eigenvalues 1 and E (a free integrator and the plant pole).
    let r = sampled_spectral_radius(2.0, 4.0, 1e-12, 0.0, 0.1);
    assert!((r - 1.0).abs() < 1e-9);
    // Small ts: the continuous loop is stable for kp > 0, so the radius is below 1.
    assert!(sampled_spectral_radius(3.2777, 145.2467, 20.0, 0.0, 1e-4) < 1.0);
}

#[test]
fn rk4_limit_is_the_real_axis_stability_bound() {
    // R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24; |R(-2.785)| <= 1 < |R(-2.79)|.
    let r = |z: f64| 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
    assert!(r(-RK4_STABILITY_LIMIT).abs() <= 1.0);
    assert!(r(-2.79).abs() > 1.0);
}
