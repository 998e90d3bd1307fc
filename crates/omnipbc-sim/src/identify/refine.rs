//! Output-error refinement (`omnipbc identify --refine`): the identified model is simulated over
//! the log's voltages from the first measured velocity, and its parameters are moved to
//! minimise the difference between the simulated and the measured body velocities (the mean
//! over each interval) on the estimation part, by Levenberg-Marquardt (the `levenberg-marquardt`
//! crate, a port of MINPACK's `lmder`). The equation-error estimate is the start; the
//! intervals are `(J^T J)^-1 s^2` with `J` the Jacobian of the weighted residuals at the
//! optimum and `s^2 = |r|^2 / (m - n)`, which assumes uncorrelated output errors.

use super::BodyModel;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn, Vector3};
use serde::Serialize;

/// One refined parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Refined {
    /// `M11`, `D11`, `M33`, `D33`, `kS_translation`, `kS_rotation`.
    pub name: &'static str,
    /// The equation-error estimate the refinement started from.
    pub start: f64,
    /// The output-error estimate.
    pub value: f64,
    /// `sqrt((J^T J)^-1 s^2)`.
    pub std_error: f64,
    /// `value +- 1.96 std_error`.
    pub ci95: [f64; 2],
}

/// The refinement's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Refinement {
    /// The refined parameters (those of the identified groups).
    pub estimates: Vec<Refined>,
    /// The RMS of the weighted output error on the estimation part, before and after.
    pub rms_before: f64,
    /// After.
    pub rms_after: f64,
    /// The held-out fit (NRMSE %) of the equation-error estimate, per `[V_x, V_y, theta']`.
    pub fit_percent_before: [Option<f64>; 3],
    /// The held-out fit of the refined model.
    pub fit_percent_after: [Option<f64>; 3],
    /// Simulations of the residuals (without the Jacobian's).
    pub evaluations: usize,
    /// Why Levenberg-Marquardt stopped.
    pub termination: String,
}

/// Where each free parameter sits in the body model: `(group, index)` with index 0 `M`, 1 `D`,
/// 2 `kS`.
pub(super) type Slot = (usize, usize);

/// The problem: parameters relative to their start (`x_i = p_i / p0_i`, so all are near 1).
pub(super) struct OutputError<'a> {
    pub(super) base: BodyModel,
    pub(super) slots: Vec<Slot>,
    pub(super) start: Vec<f64>,
    pub(super) x: DVector<f64>,
    pub(super) t: &'a [f64],
    pub(super) u: &'a [[f64; 3]],
    pub(super) v0: Vector3<f64>,
    pub(super) eps: f64,
    /// The measured mean velocities.
    pub(super) vbar: &'a [Vector3<f64>],
    /// The rows compared.
    pub(super) rows: Vec<usize>,
    /// Per axis, 1 / the RMS of the measured velocity over the rows (0: axis left out).
    pub(super) weight: [f64; 3],
}

impl OutputError<'_> {
    /// The body model at relative parameters `x`.
    pub(super) fn model(&self, x: &DVector<f64>) -> BodyModel {
        let mut b = self.base;
        for (i, &(g, j)) in self.slots.iter().enumerate() {
            let p = self.start[i] * x[i];
            match (g, j) {
                (0, 0) => b.m = [p, p, b.m[2]],
                (0, 1) => b.d = [p, p, b.d[2]],
                (1, 0) => b.m[2] = p,
                (1, 1) => b.d[2] = p,
                (g, _) => b.ks[g] = p,
            }
        }
        b
    }

    /// The simulated mean velocities of the model at `x`.
    pub(super) fn simulate(&self, x: &DVector<f64>) -> Vec<[f64; 3]> {
        self.model(x).simulate(self.t, self.u, self.v0, self.eps)
    }

    fn residuals_at(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        // Inertias and dampings stay positive (kS may take either sign).
        let bad = |(i, v): (usize, &f64)| !v.is_finite() || (self.slots[i].1 < 2 && *v <= 0.0);
        if x.iter().enumerate().any(bad) {
            return None;
        }
        let sim = self.simulate(x);
        let axes: Vec<usize> = (0..3).filter(|a| self.weight[*a] > 0.0).collect();
        let r = DVector::from_iterator(
            self.rows.len() * axes.len(),
            self.rows.iter().flat_map(|&k| {
                let s = sim[k];
                let vb = self.vbar[k];
                axes.iter()
                    .map(move |&a| (s[a] - vb[a]) * self.weight[a])
                    .collect::<Vec<_>>()
            }),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for OutputError<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals_at(&self.x)
    }

    /// Central differences, step 1e-5 of each (relative) parameter.
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let h = 1e-5;
        let cols: Option<Vec<DVector<f64>>> = (0..self.x.len())
            .map(|i| {
                let mut a = self.x.clone();
                let mut b = self.x.clone();
                a[i] += h;
                b[i] -= h;
                Some((self.residuals_at(&a)? - self.residuals_at(&b)?) / (2.0 * h))
            })
            .collect();
        Some(DMatrix::from_columns(&cols?))
    }
}

/// Minimises the output error from the problem's start; `None` when the residuals cannot be
/// computed at the start. Returns the relative optimum, its covariance (relative), the RMS
/// before and after, the evaluations and the termination.
pub(super) fn minimise(
    problem: OutputError<'_>,
) -> Option<(OutputError<'_>, DMatrix<f64>, f64, f64, usize, String)> {
    let r0 = problem.residuals()?;
    let m = r0.len() as f64;
    let rms_before = (r0.norm_squared() / m).sqrt();
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    let r = problem.residuals()?;
    let j = problem.jacobian()?;
    let n = problem.x.len() as f64;
    let s2 = r.norm_squared() / (m - n).max(1.0);
    let cov = (j.transpose() * &j).try_inverse()? * s2;
    let rms_after = (r.norm_squared() / m).sqrt();
    Some((
        problem,
        cov,
        rms_before,
        rms_after,
        report.number_of_evaluations,
        format!("{:?}", report.termination),
    ))
}
