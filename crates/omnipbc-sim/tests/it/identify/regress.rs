//! `identify::regress`.

use omnipbc_sim::identify::regress::*;
use omnipbc_sim::rng::Gaussian;

/// Known line, white noise: the estimate is close and both covariances agree with the
/// closed form `sigma^2 (X^T X)^-1`.
#[test]
fn a_line_is_recovered_with_the_closed_form_variance() {
    let mut g = Gaussian::new(3);
    let mut s = Series::default();
    let n = 4000;
    for k in 0..n {
        let a = (k as f64 * 0.37).sin();
        let b = (k as f64 * 0.011).cos();
        s.x.push(vec![a, b]);
        s.y.push(2.0 * a - 0.5 * b + 0.1 * g.sample());
    }
    let f = fit(&[s.clone()], 2, 5).expect("fit");
    assert!(
        (f.p[0] - 2.0).abs() < 0.02 && (f.p[1] + 0.5).abs() < 0.02,
        "{:?}",
        f.p
    );
    let sxx: f64 = s.x.iter().map(|r| r[0] * r[0]).sum();
    let se_closed = 0.1 / sxx.sqrt();
    let se_white = f.cov_white[(0, 0)].sqrt();
    let se_hac = f.cov[(0, 0)].sqrt();
    assert!(
        (se_white / se_closed - 1.0).abs() < 0.1,
        "{se_white} {se_closed}"
    );
    assert!(
        (se_hac / se_closed - 1.0).abs() < 0.2,
        "{se_hac} {se_closed}"
    );
    assert!(f.condition < 3.0);
}

/// Two equal columns: the condition number is infinite or huge.
#[test]
fn collinear_columns_show_in_the_condition_number() {
    let mut s = Series::default();
    for k in 0..100 {
        let a = (k as f64).sin();
        s.x.push(vec![a, 2.0 * a]);
        s.y.push(a);
    }
    let f = fit(&[s], 2, 2).map_or(f64::INFINITY, |f| f.condition);
    assert!(f > 1e12, "{f}");
}
