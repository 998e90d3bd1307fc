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

/// The 97.5 % quantiles of Student's t against the tables (Abramowitz and Stegun, Table 26.10;
/// 1.959964 the normal one), including non-integer degrees of freedom between table rows.
#[test]
fn t_quantiles_match_the_tables() {
    use omnipbc_sim::identify::regress::t_quantile;
    for (nu, t) in [
        (1.0, 12.7062),
        (2.0, 4.3027),
        (3.0, 3.1824),
        (5.0, 2.5706),
        (10.0, 2.2281),
        (30.0, 2.0423),
        (120.0, 1.9799),
        (f64::INFINITY, 1.95996),
    ] {
        let q = t_quantile(0.975, nu);
        assert!((q - t).abs() < 1e-4, "nu {nu}: {q} vs {t}");
    }
    let q = t_quantile(0.975, 7.5);
    assert!(
        q < t_quantile(0.975, 7.0) && q > t_quantile(0.975, 8.0),
        "{q}"
    );
}

/// The effective degrees of freedom of the line above: with the noise known, the exact
/// Satterthwaite value over blocks of `L + 1` rows is `(sum_b v_b)^2 / sum_b v_b^2`,
/// `v_b = sigma^2 sum_(k in b) g_k^2` and `g = ((X^T X)^-1 X^T)` row 0; the estimate from the
/// residuals comes within 15 % of it (about 660 blocks).
#[test]
fn the_effective_degrees_of_freedom_follow_the_block_variances() {
    let mut g = Gaussian::new(5);
    let mut s = Series::default();
    let (n, lags) = (4000usize, 5usize);
    for k in 0..n {
        let a = (k as f64 * 0.37).sin();
        let b = (k as f64 * 0.011).cos();
        s.x.push(vec![a, b]);
        s.y.push(2.0 * a - 0.5 * b + 0.1 * g.sample());
    }
    let f = fit(&[s.clone()], 2, lags).expect("fit");
    let x = nalgebra::DMatrix::from_fn(n, 2, |r, c| s.x[r][c]);
    let gm = (x.transpose() * &x).try_inverse().expect("invertible") * x.transpose();
    let v: Vec<f64> = (0..n)
        .step_by(lags + 1)
        .map(|a| (a..(a + lags + 1).min(n)).map(|k| gm[(0, k)].powi(2)).sum())
        .collect();
    let exact = v.iter().sum::<f64>().powi(2) / v.iter().map(|b| b * b).sum::<f64>();
    assert!(
        (f.dof[0] / exact - 1.0).abs() < 0.15,
        "{} vs {exact}",
        f.dof[0]
    );
    assert!(exact > 500.0 && exact <= 667.0, "{exact}");
}
