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
    if norms.iter().any(|n| *n == 0.0) {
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
    Some(Fit {
        p,
        cov,
        cov_white,
        condition,
        rows,
        residual_std: s2.sqrt(),
    })
}
