//! Linear least squares with standard errors that allow for the filter's correlation.
//!
//! `y = X p + e`. Without instruments the estimate is ordinary least squares (columns scaled
//! to unit norm, solved by SVD). With instruments `Z` (same shape as `X`, correlated with the
//! noise-free regressors but not with the noise) it is the instrumental-variable estimate
//! `p = (Z^T X)^-1 Z^T y`, which stays consistent when the regressors themselves carry noise
//! (here: the filtered derivatives of a quantised position), where least squares is biased
//! towards zero. Two covariances are computed (for IV with `Z^T X` in place of `X^T X` and
//! `z_k e_k` in place of `x_k e_k`):
//!
//! - `white`: `s^2 (X^T X)^-1` with `s^2 = |e|^2 / (n - p)`, which assumes uncorrelated
//!   equation errors of equal variance. On filtered signals the errors are the measurement
//!   noise passed through the filter and are correlated over the filter's memory, so this
//!   understates the uncertainty; it is reported for comparison only.
//! - `hac` (used for the intervals): the Newey-West estimator
//!   `(X^T X)^-1 S (X^T X)^-1`, `S = sum_l w_l sum_k (x_k e_k)(x_k-l e_k-l)^T` (both signs of
//!   `l`) with Bartlett weights `w_l = 1 - |l| / (L + 1)` up to `L` lags, within each
//!   contiguous series of rows. It assumes the errors are stationary within a series and
//!   uncorrelated beyond `L` rows, which holds when `L` covers the filter's memory.

use nalgebra::{DMatrix, DVector};

/// One series of consecutive rows (lags are taken within a series only).
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// The regressor rows.
    pub x: Vec<Vec<f64>>,
    /// The regressand.
    pub y: Vec<f64>,
    /// The instruments, one row per regressor row; empty for least squares.
    pub z: Vec<Vec<f64>>,
}

/// A least-squares fit.
#[derive(Clone, Debug)]
pub struct Fit {
    /// The estimates.
    pub p: Vec<f64>,
    /// Newey-West covariance.
    pub cov: DMatrix<f64>,
    /// `s^2 (X^T X)^-1`.
    pub cov_white: DMatrix<f64>,
    /// The condition number of X with unit-norm columns (inf when a column is zero).
    pub condition: f64,
    /// Rows used.
    pub rows: usize,
    /// The standard deviation of the residual.
    pub residual_std: f64,
    /// Per parameter, the effective degrees of freedom of its Newey-West variance
    /// (Satterthwaite, over blocks of `L + 1` rows: their number when they contribute alike,
    /// fewer when a few carry the variance; infinite when the residuals are zero).
    pub dof: Vec<f64>,
}

/// Fits `y = X p` over all series; `lags` is Newey-West's `L`. `None` with fewer rows than
/// twice the parameters.
pub fn fit(series: &[Series], n_params: usize, lags: usize) -> Option<Fit> {
    let rows: usize = series.iter().map(|s| s.y.len()).sum();
    if rows < 2 * n_params.max(1) {
        return None;
    }
    let mut x = DMatrix::zeros(rows, n_params);
    let mut y = DVector::zeros(rows);
    let mut r = 0;
    for s in series {
        for (xr, yr) in s.x.iter().zip(&s.y) {
            for j in 0..n_params {
                x[(r, j)] = xr[j];
            }
            y[r] = *yr;
            r += 1;
        }
    }
    let unusable = |condition: f64| Fit {
        p: vec![f64::NAN; n_params],
        cov: DMatrix::from_element(n_params, n_params, f64::NAN),
        cov_white: DMatrix::from_element(n_params, n_params, f64::NAN),
        condition,
        rows,
        residual_std: f64::NAN,
        dof: vec![f64::NAN; n_params],
    };
    // Not finite numbers (a log's values too large to compute with): no estimate, NaN
    // condition (and no SVD, which need not terminate on NaN).
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(x.as_slice())
        || !finite(y.as_slice())
        || series.iter().any(|s| s.z.iter().any(|z| !finite(z)))
    {
        return Some(unusable(f64::NAN));
    }
    let norms: Vec<f64> = (0..n_params).map(|j| x.column(j).norm()).collect();
    if norms.iter().any(|n| !n.is_finite()) {
        return Some(unusable(f64::NAN));
    }
    if norms.contains(&0.0) {
        return Some(unusable(f64::INFINITY));
    }
    let mut xs = x.clone();
    for (j, norm) in norms.iter().enumerate() {
        xs.column_mut(j).scale_mut(1.0 / norm);
    }
    let svd = xs.clone().svd(true, true);
    let sv = &svd.singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    let ps = svd.solve(&y, smax * 1e-14).ok()?;
    let p: Vec<f64> = (0..n_params).map(|j| ps[j] / norms[j]).collect();
    let iv = series
        .iter()
        .all(|s| s.z.len() == s.y.len() && !s.y.is_empty());
    let zm = if iv {
        let mut z = DMatrix::zeros(rows, n_params);
        let mut r = 0;
        for s in series {
            for zr in &s.z {
                for j in 0..n_params {
                    z[(r, j)] = zr[j];
                }
                r += 1;
            }
        }
        z
    } else {
        x.clone()
    };
    let p = if iv {
        let a = zm.transpose() * &x;
        let sol = a.clone().lu().solve(&(zm.transpose() * &y))?;
        sol.iter().copied().collect()
    } else {
        p
    };
    let e = &y - &x * DVector::from_vec(p.clone());
    let dof = (rows - n_params) as f64;
    let s2 = e.norm_squared() / dof;
    let a = zm.transpose() * &x;
    let a_inv = a.try_inverse()?;
    let ztz = zm.transpose() * &zm;
    let cov_white = &a_inv * ztz * a_inv.transpose() * s2;
    let x = zm;
    // Newey-West's S, series by series.
    let mut s = DMatrix::zeros(n_params, n_params);
    let mut start = 0;
    for ser in series {
        let n = ser.y.len();
        let h: Vec<DVector<f64>> = (0..n)
            .map(|k| {
                DVector::from_iterator(n_params, (0..n_params).map(|j| x[(start + k, j)]))
                    * e[start + k]
            })
            .collect();
        for l in 0..=lags.min(n.saturating_sub(1)) {
            let w = 1.0 - l as f64 / (lags as f64 + 1.0);
            let mut g = DMatrix::zeros(n_params, n_params);
            for k in l..n {
                g += &h[k] * h[k - l].transpose();
            }
            if l == 0 {
                s += g * w;
            } else {
                s += (&g + g.transpose()) * w;
            }
        }
        start += n;
    }
    // Small-sample correction n / (n - p), as for the white covariance.
    let cov = &a_inv * s * a_inv.transpose() * (rows as f64 / dof);
    // The effective degrees of freedom (Satterthwaite): the estimate's deviation is the sum
    // of the contributions `c_k = (A^-1 z_k e_k)_j`; summed over blocks of `L + 1` rows (the
    // span of their correlation) they are nearly independent, and the variance estimate
    // `sum_b C_b^2` has `2 (sum_b sigma_b^2)^2 / sum_b 2 sigma_b^4` degrees of freedom, with
    // `sigma_b^4` estimated by `C_b^4 / 3` (normal block sums): `3 (sum C^2)^2 / sum C^4`,
    // the number of blocks when they are alike, fewer when a few carry the variance.
    let mut c2 = vec![0.0; n_params];
    let mut c4 = vec![0.0; n_params];
    let mut start = 0;
    for ser in series {
        let n = ser.y.len();
        for a in (0..n).step_by(lags + 1) {
            let mut block = DVector::zeros(n_params);
            for k in a..(a + lags + 1).min(n) {
                let zk = DVector::from_iterator(n_params, (0..n_params).map(|j| x[(start + k, j)]));
                block += zk * e[start + k];
            }
            let cb = &a_inv * block;
            for j in 0..n_params {
                c2[j] += cb[j] * cb[j];
                c4[j] += cb[j].powi(4);
            }
        }
        start += n;
    }
    let dof_eff = (0..n_params)
        .map(|j| {
            if c4[j] > 0.0 {
                3.0 * c2[j] * c2[j] / c4[j]
            } else {
                f64::INFINITY
            }
        })
        .collect();
    Some(Fit {
        p,
        cov,
        cov_white,
        condition,
        rows,
        residual_std: s2.sqrt(),
        dof: dof_eff,
    })
}

/// The `p` quantile (`0.5 < p < 1`) of Student's t distribution with `nu` degrees of freedom
/// (real, clamped to at least 1; the normal quantile for infinite `nu`), by bisection on
/// `1 - F(t) = I_{nu / (nu + t^2)}(nu / 2, 1 / 2) / 2`.
pub fn t_quantile(p: f64, nu: f64) -> f64 {
    let tail = 1.0 - p;
    let nu = nu.max(1.0);
    let upper = |t: f64| 0.5 * inc_beta(nu / 2.0, 0.5, nu / (nu + t * t));
    if !nu.is_finite() {
        return normal_quantile(p);
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while upper(hi) > tail && hi < 1e12 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if upper(mid) > tail {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The standard normal `p` quantile (`0.5 < p < 1`), by bisection on `erfc`.
fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 0.5 * libm::erfc(mid / std::f64::consts::SQRT_2) > 1.0 - p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The regularised incomplete beta function `I_x(a, b)` (continued fraction, modified Lentz;
/// Press et al., Numerical Recipes, 6.4).
fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front =
        libm::lgamma(a + b) - libm::lgamma(a) - libm::lgamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let clamp = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / clamp(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..=500 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / clamp(1.0 + aa * d);
        c = clamp(1.0 + aa / c);
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / clamp(1.0 + aa * d);
        c = clamp(1.0 + aa / c);
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}
