//! Identification of the model of eq. (5) from a robot's log (`omnipbc identify`), and the
//! excitation experiment that produces such a log (`omnipbc excite`). docs/identify.md
//! writes the regression out.
//!
//! In the body frame (eq. 3, `V = R(theta)^T q'`) the model of eq. (5) splits into
//!
//! ```text
//! M11 V_x' + D11 V_x - c theta' V_y = (B_0 u)_x        c = m / beta2 (known: mass and beta2)
//! M11 V_y' + D11 V_y + c theta' V_x = (B_0 u)_y
//! M33 theta'' + D33 theta'          = (B_0 u)_theta = L_0 (u1 + u2 + u3)
//! ```
//!
//! with `M11 = M22 = (m + 3/2 beta0) / beta2`, `D11 = D22 = 3/2 beta1 / beta2`,
//! `M33 = (I_v + 3 beta0 L_0^2) / beta2`, `D33 = 3 beta1 L_0^2 / beta2` (Table 1). The
//! equations are in volts: the input gain `beta2` is not identifiable from voltages and motion
//! alone (scaling M, C, D and beta2 together leaves the motion unchanged); it is taken from the
//! robot file, with `m` and `L_0`. The regression is linear in (M11, D11) and (M33, D33),
//! optionally with a Coulomb voltage `k_S` per wheel (`u_i - k_S sgn(rim speed i)`, SysId's
//! `kS`), solved on signals passed through the state-variable filter of [`filter`].

pub mod excite;
pub mod filter;
pub mod log;
pub mod refine;
pub mod regress;

use crate::scenario::Scenario;
use crate::text::num;
use filter::{Hold, Svf};
use log::{Log, Motion};
use nalgebra::{Matrix3, Vector3};
use omnipbc_core::Model;
use regress::Series;
use serde::Serialize;

/// Settings of one identification.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// The fraction of the log, at its end, held out for validation (0 <= f < 1).
    pub holdout: f64,
    /// The filter bandwidth, rad/s; `None`: twice the robot file's fastest pole `D/M`, at most
    /// half the Nyquist frequency.
    pub bandwidth: Option<f64>,
    /// Estimate a Coulomb voltage `k_S` per group.
    pub coulomb: bool,
    /// Subtract the estimator's own bias (the filter's and the interpolation's), estimated by
    /// re-running the estimator on the identified model's noise-free simulated log.
    pub bias_correction: bool,
    /// Accept a log that identifies one group only (translation or rotation): the other keeps
    /// the robot file's values. Without it such a log is an error.
    pub partial: bool,
    /// Newey-West lags; `None`: `2 (16 / w) / h` (twice the filter's settling time in rows).
    pub lags: Option<usize>,
    /// Refine the estimates by output error ([`refine`]).
    pub refine: bool,
    /// How a logged pose is turned into body-frame increments; `None`: from the robot file
    /// ([`PoseHeading::for_robot`]).
    pub pose_heading: Option<PoseHeading>,
}

/// The heading with which a logged pose's increment `q_k - q_k-1` is rotated into the body
/// frame (eq. 3, `V = R(theta)^T q'`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PoseHeading {
    /// `theta_k-1`: the exact inverse of Euler odometry (`q_k = q_k-1 + R(theta_k-1) V T`, as
    /// `[measurement] kind = "odometry"` computes it and the paper's robot did).
    Previous,
    /// `(theta_k-1 + theta_k) / 2`: second order for a pose sampled from a continuous path
    /// (motion capture, the simulator's true pose).
    Midpoint,
}

impl PoseHeading {
    /// [`PoseHeading::Previous`] for a robot file whose pose comes from Euler odometry
    /// (`[measurement] kind = "odometry"`), else [`PoseHeading::Midpoint`].
    pub fn for_robot(robot: &Scenario) -> PoseHeading {
        match robot.measurement {
            crate::hardware::MeasurementSpec::Odometry { .. } => PoseHeading::Previous,
            crate::hardware::MeasurementSpec::Ideal => PoseHeading::Midpoint,
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            holdout: 0.3,
            bandwidth: None,
            coulomb: false,
            bias_correction: true,
            partial: false,
            lags: None,
            refine: false,
            pose_heading: None,
        }
    }
}

/// A failure of the identification as a whole (no group could be estimated).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}: {place}: found {found}, expected {expected}")]
pub struct IdentifyError {
    /// The log file.
    pub file: String,
    /// Where.
    pub place: String,
    /// What was found.
    pub found: String,
    /// What is needed.
    pub expected: String,
}

/// One estimated parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// `M11`, `D11`, `M33`, `D33`, `kS_translation`, `kS_rotation`.
    pub name: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// The estimate; `None` when not identifiable from this log.
    pub value: Option<f64>,
    /// Standard error (Newey-West); `None` with the value.
    pub std_error: Option<f64>,
    /// The 95 % interval `value +- t std_error`, `t` the 97.5 % quantile of Student's t with
    /// `dof` degrees of freedom (1.96 for many).
    pub ci95: Option<[f64; 2]>,
    /// The effective degrees of freedom of `std_error` (see `regress::Fit::dof`).
    pub dof: Option<f64>,
    /// The standard error under white equation errors, for comparison.
    pub std_error_white: Option<f64>,
    /// The estimator's own bias at this estimate, subtracted from `value`: the estimator run on
    /// the noise-free log of the identified model under the same voltages and time stamps,
    /// minus that model's value (`None` when not applied).
    pub bias_correction: Option<f64>,
    /// The value the robot file's parameters give (the prior).
    pub robot_file: f64,
}

/// One group of the regression (translation rows x and y, or the rotation row).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    /// `translation` or `rotation`.
    pub name: &'static str,
    /// Regression rows used.
    pub rows: usize,
    /// The RMS of the filtered input of this group, V.
    pub input_rms: f64,
    /// The condition number of the (column-normalised) regressor matrix.
    pub condition_number: Option<f64>,
    /// The residual standard deviation, V.
    pub residual_std: Option<f64>,
    /// Whether its parameters are reported.
    pub identifiable: bool,
    /// Why not, when not.
    pub reason: Option<String>,
}

/// A Table 1 quantity derived from the estimates.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Derived {
    /// The scenario key (`robot.motor.rotor_inertia`).
    pub key: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// The value from the estimates; `None` when not determined.
    pub value: Option<f64>,
    /// Its standard error (linear propagation).
    pub std_error: Option<f64>,
    /// The value written into the identified scenario.
    pub in_scenario: f64,
    /// Where `in_scenario` comes from.
    pub source: String,
}

/// What happened to the samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleCounts {
    /// Rows in the log.
    pub rows: usize,
    /// Rows with a commanded voltage at or beyond the voltage limit.
    pub saturated: usize,
    /// Intervals longer than 5 median intervals (missing rows).
    pub gaps: usize,
    /// Rows left out of the regression (start, after saturation or a gap, the filter's
    /// settling time).
    pub excluded: usize,
    /// Rows of the estimation part used.
    pub estimation: usize,
    /// Rows of the held-out part.
    pub validation: usize,
    /// s, where the held-out part starts.
    pub validation_start: f64,
    /// s, the median interval.
    pub median_interval: f64,
}

/// One row of the held-out comparison: measured and simulated body-frame velocities (mean
/// over the interval from this row to the next).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ValidationRow {
    /// s.
    pub t: f64,
    /// Measured `[V_x, V_y, theta']`.
    pub measured: [f64; 3],
    /// Simulated by the identified model.
    pub simulated: [f64; 3],
}

/// The result of `identify`.
#[derive(Clone, Debug, Serialize)]
pub struct Identification {
    /// The estimates.
    pub estimates: Vec<Estimate>,
    /// The two regression groups.
    pub groups: Vec<Group>,
    /// Table 1 quantities.
    pub table1: Vec<Derived>,
    /// Sample bookkeeping.
    pub samples: SampleCounts,
    /// The filter: `w^3 / (s + w)^3` with this bandwidth, rad/s.
    pub filter_bandwidth: f64,
    /// s, the filter's settling time excluded after the start and every gap or saturation.
    pub filter_settling: f64,
    /// Newey-West lags.
    pub lags: usize,
    /// The heading a logged pose was rotated with into the body frame; `None` for a log of
    /// wheel angles.
    pub pose_heading: Option<PoseHeading>,
    /// NRMSE fit % on the held-out part (MATLAB `compare`), per `[V_x, V_y, theta']`; `None`
    /// where the held-out part does not move that direction.
    pub fit_percent: [Option<f64>; 3],
    /// The held-out comparison.
    #[serde(skip)]
    pub validation: Vec<ValidationRow>,
    /// The identified scenario (TOML).
    #[serde(skip)]
    pub scenario_toml: String,
    /// Plausibility warnings about the robot file (the values the log cannot determine).
    pub warnings: Vec<String>,
    /// `sqrt(D33 / (2 D11))`: the contact radius the two damping estimates imply (eq. 5
    /// makes it `L_0`), m.
    pub implied_contact_radius: Option<f64>,
    /// The output-error refinement (with [`Options::refine`]); `None` without it, or when
    /// the model's simulation fails at the start.
    pub refined: Option<refine::Refinement>,
}

/// A regression group: name, parameter names and units, and the robot file's (M, D).
type GroupSpec = (&'static str, [&'static str; 3], [&'static str; 3], [f64; 2]);

/// The body-frame path `s` (its derivative is `[V_x, V_y, theta']`) at each row; a pose's
/// increments are rotated by the heading `heading` says.
pub fn body_path(log: &Log, model: &Model<f64>, heading: PoseHeading) -> Vec<Vector3<f64>> {
    let mut s = vec![Vector3::zeros()];
    match &log.motion {
        Motion::Pose(p) => {
            for k in 1..p.len() {
                let d = |i: usize| p[k][i] - p[k - 1][i];
                let dth = wrap(d(2));
                let at = match heading {
                    PoseHeading::Previous => p[k - 1][2],
                    PoseHeading::Midpoint => p[k - 1][2] + dth / 2.0,
                };
                let (sn, cs) = at.sin_cos();
                let step = Vector3::new(cs * d(0) + sn * d(1), -sn * d(0) + cs * d(1), dth);
                s.push(s[k - 1] + step);
            }
        }
        Motion::WheelAngles(phi) => {
            // v = B_0^T V (rim speeds), so V = B_0^-T v = diag(2/3, 2/3, 1/(3 L0^2)) B_0 v.
            let l0 = model.l0();
            let g =
                Matrix3::from_diagonal(&Vector3::new(2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * l0 * l0)));
            let map = g * model.body_input() * model.params().wheel_radius();
            for k in 1..phi.len() {
                let d = Vector3::from_fn(|i, _| phi[k][i] - phi[k - 1][i]);
                s.push(s[k - 1] + map * d);
            }
        }
    }
    s
}

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    a - tau * ((a + std::f64::consts::PI) / tau).floor()
}

fn sgn(v: f64, eps: f64) -> f64 {
    if v > eps {
        1.0
    } else if v < -eps {
        -1.0
    } else {
        0.0
    }
}

/// The body-frame model the estimates stand for, for simulation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BodyModel {
    m: [f64; 3],
    d: [f64; 3],
    c: f64,
    ks: [f64; 2],
    b0: Matrix3<f64>,
}

impl BodyModel {
    fn accel(&self, v: &Vector3<f64>, tau: &Vector3<f64>, eps: f64) -> Vector3<f64> {
        let w = self.b0.transpose() * v;
        let fric = self.b0 * Vector3::from_fn(|i, _| (w[i] / eps).tanh());
        let f = Vector3::new(
            tau.x - self.d[0] * v.x + self.c * v.z * v.y - self.ks[0] * fric.x,
            tau.y - self.d[1] * v.y - self.c * v.z * v.x - self.ks[0] * fric.y,
            tau.z - self.d[2] * v.z - self.ks[1] * fric.z,
        );
        Vector3::new(f.x / self.m[0], f.y / self.m[1], f.z / self.m[2])
    }

    /// Simulates from velocity `v0` under held voltages `u`; the mean velocity over each
    /// interval.
    fn simulate(&self, t: &[f64], u: &[[f64; 3]], v0: Vector3<f64>, eps: f64) -> Vec<[f64; 3]> {
        let tc = (self.m[0] / self.d[0]).min(self.m[2] / self.d[2]).max(1e-9);
        let slow = (self.m[0] / self.d[0]).max(self.m[2] / self.d[2]);
        let mut v = v0;
        let mut out = Vec::with_capacity(t.len());
        for k in 0..t.len().saturating_sub(1) {
            let dt = t[k + 1] - t[k];
            // After 50 slow time constants the velocity has settled (to e^-50); the rest of a
            // longer interval (a gap in the log) moves at that velocity.
            let active = dt.min(50.0 * slow);
            // Steps of 0.02 tc, at most 2000 per interval (RK4 stays stable up to 2.8 tc, so to
            // a time constant of 1/5000 of the interval; a model faster than that, from a
            // nonsensical estimate, may diverge, and its non-finite signals are reported).
            let n = (active / (0.02 * tc)).ceil().clamp(1.0, 2000.0) as usize;
            let h = active / n as f64;
            let tau = self.b0 * Vector3::from(u[k]);
            let mut disp = Vector3::zeros();
            for _ in 0..n {
                let k1 = self.accel(&v, &tau, eps);
                let k2 = self.accel(&(v + k1 * (h / 2.0)), &tau, eps);
                let k3 = self.accel(&(v + k2 * (h / 2.0)), &tau, eps);
                let k4 = self.accel(&(v + k3 * h), &tau, eps);
                // Displacement by Simpson's rule on the same stages.
                let vm = v + (k1 + k2) * (h / 4.0);
                let vn = v + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                disp += (v + vm * 4.0 + vn) * (h / 6.0);
                v = vn;
            }
            disp += v * (dt - active);
            out.push((disp / dt).into());
        }
        out
    }
}

/// Filtered signals per body axis: `[F v, s F v, s^2 F v]` at each row.
type Filtered = Vec<Vec<[f64; 3]>>;

/// The parts of the regression that do not depend on the measured path: time stamps, applied
/// voltages, the filter, the rows used and the robot file's values.
struct Regression<'a> {
    t: &'a [f64],
    u: &'a [[f64; 3]],
    b0: Matrix3<f64>,
    /// The body-frame Coriolis coefficient `m / beta2` (known).
    c: f64,
    md: Vector3<f64>,
    dd: Vector3<f64>,
    svf: Svf,
    /// Contiguous runs of estimation rows `[a, b)`.
    runs: Vec<(usize, usize)>,
    est_rows: Vec<bool>,
    np: usize,
    lags: usize,
    coulomb: bool,
}

/// One run of the estimator on a body path.
struct Estimated {
    /// The mean body velocity over each interval (the last row repeats the one before).
    vbar: Vec<Vector3<f64>>,
    /// The rim speed below which `sgn` is 0, m/s.
    eps: f64,
    /// The final instrumental-variable fits of translation and rotation.
    fits: [Option<regress::Fit>; 2],
    /// The RMS of each group's filtered input, V.
    input_rms: [f64; 2],
}

/// `[[M11, D11, kS_translation], [M33, D33, kS_rotation]]` of two fits (NaN where absent).
fn params(fits: &[Option<regress::Fit>; 2]) -> [[f64; 3]; 2] {
    core::array::from_fn(|g| {
        core::array::from_fn(|j| {
            fits[g]
                .as_ref()
                .and_then(|f| f.p.get(j).copied())
                .unwrap_or(f64::NAN)
        })
    })
}

impl Regression<'_> {
    fn chan(&self, f: impl Fn(usize) -> f64, hold: Hold) -> Vec<[f64; 3]> {
        let v: Vec<f64> = (0..self.t.len()).map(f).collect();
        self.svf.apply(self.t, &v, hold)
    }

    /// The body model of the estimates `p`, the robot file's value for any that is not a
    /// positive number.
    fn body(&self, p: &[[f64; 3]; 2]) -> BodyModel {
        let pos = |v: f64, prior: f64| if v.is_finite() && v > 0.0 { v } else { prior };
        let ks = |v: f64| if v.is_finite() { v.max(0.0) } else { 0.0 };
        BodyModel {
            m: [
                pos(p[0][0], self.md.x),
                pos(p[0][0], self.md.y),
                pos(p[1][0], self.md.z),
            ],
            d: [
                pos(p[0][1], self.dd.x),
                pos(p[0][1], self.dd.y),
                pos(p[1][1], self.dd.z),
            ],
            c: self.c,
            ks: [ks(p[0][2]), ks(p[1][2])],
            b0: self.b0,
        }
    }

    /// The regression series of body axis `axis` (0, 1: translation; 2: rotation) with the
    /// regressand `f`, and the instruments when given.
    fn series(
        &self,
        axis: usize,
        sf: &Filtered,
        cf: &Filtered,
        f: &[[f64; 3]],
        inst: Option<&(Filtered, Filtered)>,
    ) -> Vec<Series> {
        self.runs
            .iter()
            .map(|&(a, b)| {
                let mut ser = Series::default();
                for k in a..b {
                    let mut row = vec![sf[axis][k][2], sf[axis][k][1]];
                    if self.coulomb {
                        row.push(cf[axis][k][0]);
                    }
                    ser.x.push(row);
                    ser.y.push(f[k][0]);
                    if let Some((zi, zc)) = inst {
                        let mut z = vec![zi[axis][k][2], zi[axis][k][1]];
                        if self.coulomb {
                            z.push(zc[axis][k][0]);
                        }
                        ser.z.push(z);
                    }
                }
                ser
            })
            .collect()
    }

    /// The filtered path and Coulomb columns of a body path `s` with mean velocities `v`.
    fn filtered(&self, s: &[Vector3<f64>], v: &[Vector3<f64>], eps: f64) -> (Filtered, Filtered) {
        let sf = (0..3)
            .map(|i| self.chan(|k| s[k][i], Hold::Linear))
            .collect();
        let fric: Vec<Vector3<f64>> = v
            .iter()
            .map(|v| {
                let w = self.b0.transpose() * v;
                self.b0 * Vector3::from_fn(|i, _| sgn(w[i], eps))
            })
            .collect();
        let cf = (0..3)
            .map(|i| self.chan(|k| fric[k][i], Hold::Zero))
            .collect();
        (sf, cf)
    }

    /// The noise-free body path of the model `body` under the applied voltages, from the
    /// velocity `v0`, and its mean velocity over each interval.
    fn simulated_path(
        &self,
        body: &BodyModel,
        v0: Vector3<f64>,
        eps: f64,
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let n = self.t.len();
        let v = body.simulate(self.t, self.u, v0, eps);
        let mut path = vec![Vector3::zeros(); n];
        for k in 1..n {
            path[k] = path[k - 1] + Vector3::from(v[k - 1]) * (self.t[k] - self.t[k - 1]);
        }
        let vk = (0..n).map(|k| Vector3::from(v[k.min(n - 2)])).collect();
        (path, vk)
    }

    /// Least squares, then three refinements by instrumental variables (the model of the last
    /// estimate simulated under the voltages, its path filtered like the measured one), on the
    /// body path `s`.
    fn run(&self, s: &[Vector3<f64>]) -> Estimated {
        let (t, n, b0, c) = (self.t, self.t.len(), self.b0, self.c);
        let vbar: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let k = k.min(n - 2);
                (s[k + 1] - s[k]) / (t[k + 1] - t[k])
            })
            .collect();
        let wmax = vbar
            .iter()
            .map(|v| (b0.transpose() * v).amax())
            .fold(0.0, f64::max);
        let eps = 0.01 * wmax.max(1e-12);
        let tau: Vec<Vector3<f64>> = self.u.iter().map(|u| b0 * Vector3::from(*u)).collect();
        let fx = self.chan(|k| tau[k].x + c * vbar[k].z * vbar[k].y, Hold::Zero);
        let fy = self.chan(|k| tau[k].y - c * vbar[k].z * vbar[k].x, Hold::Zero);
        let fz = self.chan(|k| tau[k].z, Hold::Zero);
        let (sf, cf) = self.filtered(s, &vbar, eps);
        let fit = |inst: Option<&(Filtered, Filtered)>| -> [Option<regress::Fit>; 2] {
            let trans = [
                self.series(0, &sf, &cf, &fx, inst),
                self.series(1, &sf, &cf, &fy, inst),
            ]
            .concat();
            [
                regress::fit(&trans, self.np, self.lags),
                regress::fit(&self.series(2, &sf, &cf, &fz, inst), self.np, self.lags),
            ]
        };
        let mut fits = fit(None);
        for _ in 0..3 {
            let (path, v) = self.simulated_path(&self.body(&params(&fits)), vbar[0], eps);
            let z = self.filtered(&path, &v, eps);
            fits = fit(Some(&z));
        }
        let rms = |f: &[&[[f64; 3]]]| -> f64 {
            let mut acc = 0.0;
            let mut cnt = 0usize;
            for k in (0..n).filter(|k| self.est_rows[*k]) {
                for g in f {
                    acc += g[k][0] * g[k][0];
                }
                cnt += 1;
            }
            if cnt == 0 {
                0.0
            } else {
                (acc / cnt as f64).sqrt()
            }
        };
        Estimated {
            vbar,
            eps,
            fits,
            input_rms: [rms(&[&fx, &fy]), rms(&[&fz])],
        }
    }
}

/// The estimator's own bias at the estimates of `est` (a parametric bootstrap without noise):
/// the identified model (the robot file's value where an estimate is not positive) simulated
/// under the same voltages and time stamps gives a noise-free path, the estimator is run on it,
/// and its estimates minus that model's parameters are the bias, per group
/// `[M, D, kS]` (NaN where a fit is missing). What remains after subtracting it is the
/// change of the bias between the bootstrap model and the truth: second order.
fn own_bias(reg: &Regression<'_>, est: &Estimated) -> [[f64; 3]; 2] {
    let body = reg.body(&params(&est.fits));
    let model = [
        [body.m[0], body.d[0], body.ks[0]],
        [body.m[2], body.d[2], body.ks[1]],
    ];
    let (path, _) = reg.simulated_path(&body, est.vbar[0], est.eps);
    let again = params(&reg.run(&path).fits);
    core::array::from_fn(|g| core::array::from_fn(|j| again[g][j] - model[g][j]))
}

/// NRMSE fit in %, MATLAB `compare`: `100 (1 - |y - y_sim| / |y - mean(y)|)`; `None` when `y`
/// does not vary.
pub fn nrmse_fit(y: &[f64], y_sim: &[f64]) -> Option<f64> {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let den: f64 = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>().sqrt();
    let num: f64 = y
        .iter()
        .zip(y_sim)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let scale = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    (den > 1e-6 * scale.max(1e-300) && den > 0.0).then(|| 100.0 * (1.0 - num / den))
}

/// Identifies the model of eq. (5) from `log` for the robot of `robot` (its `[robot]`, voltage
/// limit and name); `robot_text` is the robot file's text (the identified scenario is that file
/// with `[robot]` updated), `file` names the log in errors.
pub fn identify(
    log: &Log,
    robot: &Scenario,
    robot_text: &str,
    file: &str,
    opts: &Options,
) -> Result<Identification, IdentifyError> {
    let err = |place: &str, found: String, expected: &str| IdentifyError {
        file: file.to_string(),
        place: place.to_string(),
        found,
        expected: expected.to_string(),
    };
    let model = robot.model;
    let n = log.t.len();
    let t = &log.t;
    let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(f64::total_cmp);
    let dt_med = dts[dts.len() / 2];
    let b0 = model.body_input();
    let l0 = model.l0();
    let beta2 = model.beta2();
    let mass = robot.robot.mass();
    let c = mass / beta2;
    let md = model.mass_diag();
    let dd = model.damping_diag();

    // Saturation: the applied voltage is the clipped command; the rows it touches are left out.
    let limit = robot.voltage_limit;
    let saturated: Vec<bool> = log
        .u
        .iter()
        .map(|u| limit.is_some_and(|l| u.iter().any(|v| v.abs() >= l * (1.0 - 1e-9))))
        .collect();
    let u: Vec<[f64; 3]> = log
        .u
        .iter()
        .map(|u| u.map(|v| limit.map_or(v, |l| v.clamp(-l, l))))
        .collect();
    let n_sat = saturated.iter().filter(|s| **s).count();
    if n_sat == n {
        return Err(err(
            "columns u1, u2, u3",
            format!(
                "every one of the {n} rows saturated (|u_i| >= the voltage limit {} V)",
                num(limit.unwrap_or(f64::NAN))
            ),
            "rows below the voltage limit (saturated rows are left out of the regression)",
        ));
    }
    let gap: Vec<bool> = (0..n)
        .map(|k| k + 1 < n && t[k + 1] - t[k] > 5.0 * dt_med)
        .collect();

    let pole = (dd.x / md.x).max(dd.z / md.z);
    let w = opts
        .bandwidth
        .unwrap_or_else(|| (2.0 * pole).min(0.5 * std::f64::consts::PI / dt_med));
    let nyquist = std::f64::consts::PI / dt_med;
    if w > nyquist {
        return Err(err(
            "--filter-bandwidth",
            format!("{} rad/s", num(w)),
            &format!(
                "at most the Nyquist frequency pi / h = {} rad/s of the log's median interval h = {} s",
                num(nyquist),
                num(dt_med)
            ),
        ));
    }
    let svf = Svf { bandwidth: w };
    let settle = svf.settling_time();
    let split = t[0] + (1.0 - opts.holdout) * (t[n - 1] - t[0]);

    // Excluded rows: the start, and the settling time after each saturated row or gap.
    let mut bad_until = t[0] + settle;
    let mut excluded = vec![false; n];
    for k in 0..n {
        if saturated[k] || gap[k] {
            bad_until = bad_until.max(t[(k + 1).min(n - 1)] + settle);
        }
        excluded[k] = saturated[k] || t[k] < bad_until;
    }
    let lags = opts
        .lags
        .unwrap_or_else(|| (2.0 * settle / dt_med).ceil() as usize)
        .max(1);
    let np = if opts.coulomb { 3 } else { 2 };
    let est_rows: Vec<bool> = (0..n).map(|k| !excluded[k] && t[k] < split).collect();
    // Contiguous runs of estimation rows.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut k = 0;
    while k < n {
        if est_rows[k] {
            let a = k;
            while k < n && est_rows[k] {
                k += 1;
            }
            runs.push((a, k));
        } else {
            k += 1;
        }
    }
    let reg = Regression {
        t,
        u: &u,
        b0,
        c,
        md,
        dd,
        svf,
        runs,
        est_rows,
        np,
        lags,
        coulomb: opts.coulomb,
    };
    let heading = opts
        .pose_heading
        .unwrap_or_else(|| PoseHeading::for_robot(robot));
    let est = reg.run(&body_path(log, &model, heading));
    let (vbar, eps) = (&est.vbar, est.eps);
    let bias = if opts.bias_correction {
        own_bias(&reg, &est)
    } else {
        [[0.0; 3]; 2]
    };
    let u_scale = u.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    let n_est = reg.est_rows.iter().filter(|e| **e).count();
    let mut groups = Vec::new();
    let mut estimates = Vec::new();
    let specs: [GroupSpec; 2] = [
        (
            "translation",
            ["M11", "D11", "kS_translation"],
            ["V s^2/m", "V s/m", "V"],
            [md.x, dd.x],
        ),
        (
            "rotation",
            ["M33", "D33", "kS_rotation"],
            ["V s^2/rad", "V s/rad", "V"],
            [md.z, dd.z],
        ),
    ];
    let mut values: [[Option<(f64, f64)>; 3]; 2] = [[None; 3]; 2];
    for (gi, (name, names, units, prior)) in specs.into_iter().enumerate() {
        let fit = est.fits[gi].clone();
        let input_rms = est.input_rms[gi];
        let mut reason = None;
        if input_rms <= 1e-3 * u_scale.max(1e-300) {
            reason = Some(format!(
                "not excited: its filtered input's RMS is {} V, the log's largest voltage {} V",
                num(input_rms),
                num(u_scale)
            ));
        }
        if reason.is_none() {
            match &fit {
                None => reason = Some(format!("{} rows, too few", n_est)),
                Some(f) if f.condition.is_nan() => {
                    reason = Some(
                        "its filtered signals are not finite numbers (values in the log too large to compute with)"
                            .to_string(),
                    )
                }
                Some(f) if f.condition >= 1e6 => {
                    reason = Some(format!(
                        "collinear regressors: condition number {}",
                        num(f.condition)
                    ))
                }
                Some(f) => {
                    for (j, name) in names.iter().enumerate().take(2) {
                        let se = f.cov[(j, j)].sqrt();
                        if se.is_nan()
                            || se >= 0.5 * f.p[j].abs()
                            || f.p[j].is_nan()
                            || f.p[j] <= 0.0
                        {
                            reason = Some(format!(
                                "{} = {} with standard error {}: not resolved (positive, relative error below 50 % needed)",
                                name,
                                num(f.p[j]),
                                num(se)
                            ));
                            break;
                        }
                    }
                }
            }
        }
        let ok = reason.is_none();
        groups.push(Group {
            name,
            rows: fit.as_ref().map_or(0, |f| f.rows),
            input_rms,
            condition_number: fit.as_ref().map(|f| f.condition).filter(|c| c.is_finite()),
            residual_std: fit
                .as_ref()
                .map(|f| f.residual_std)
                .filter(|c| c.is_finite()),
            identifiable: ok,
            reason,
        });
        for j in 0..np {
            let b = Some(bias[gi][j]).filter(|b| b.is_finite() && ok && fit.is_some());
            let (value, se, sew, dof) = match (&fit, ok) {
                (Some(f), true) => (
                    Some(f.p[j] - b.unwrap_or(0.0)),
                    Some(f.cov[(j, j)].sqrt()),
                    Some(f.cov_white[(j, j)].sqrt()),
                    Some(f.dof[j]),
                ),
                _ => (None, None, None, None),
            };
            let tq = regress::t_quantile(0.975, dof.unwrap_or(f64::INFINITY));
            if let (Some(v), Some(e)) = (value, se) {
                values[gi][j] = Some((v, e));
            }
            estimates.push(Estimate {
                name: names[j],
                unit: units[j],
                value,
                std_error: se,
                ci95: value.zip(se).map(|(v, e)| [v - tq * e, v + tq * e]),
                dof: dof.filter(|d| d.is_finite()),
                std_error_white: sew,
                bias_correction: b,
                robot_file: if j < 2 { prior[j] } else { 0.0 },
            });
        }
    }
    if groups.iter().all(|g| !g.identifiable) {
        let why = groups
            .iter()
            .map(|g| format!("{}: {}", g.name, g.reason.clone().unwrap_or_default()))
            .collect::<Vec<_>>()
            .join("; ");
        return Err(err(
            "rows",
            format!("no direction identifiable ({why})"),
            "a log that moves the robot in translation or rotation with varying voltages (omnipbc excite writes one)",
        ));
    }
    if !opts.partial {
        if let Some((gi, g)) = groups.iter().enumerate().find(|(_, g)| !g.identifiable) {
            let names: Vec<&str> = estimates[gi * np..(gi + 1) * np]
                .iter()
                .map(|e| e.name)
                .collect();
            return Err(err(
                "rows",
                format!(
                    "{} not identifiable ({}: {})",
                    g.name,
                    names.join(", "),
                    g.reason.clone().unwrap_or_default()
                ),
                &format!(
                    "a log that also excites {} with varying voltages (omnipbc excite writes one), or --partial to identify the rest and keep the robot file's values for {}",
                    g.name,
                    names.join(", ")
                ),
            ));
        }
    }

    // The identified body model (robot-file values where not identified).
    let get = |g: usize, j: usize, prior: f64| values[g][j].map_or(prior, |v| v.0);
    let body = BodyModel {
        m: [get(0, 0, md.x), get(0, 0, md.y), get(1, 0, md.z)],
        d: [get(0, 1, dd.x), get(0, 1, dd.y), get(1, 1, dd.z)],
        c,
        ks: [get(0, 2, 0.0), get(1, 2, 0.0)],
        b0,
    };
    let v0 = vbar[0];
    let sim = body.simulate(t, &u, v0, eps);
    let val: Vec<ValidationRow> = (0..n - 1)
        .filter(|k| t[*k] >= split)
        .map(|k| ValidationRow {
            t: t[k],
            measured: vbar[k].into(),
            simulated: sim[k],
        })
        .collect();
    let fit_percent = core::array::from_fn(|i| {
        if val.len() < 2 {
            return None;
        }
        let y: Vec<f64> = val.iter().map(|r| r.measured[i]).collect();
        let ys: Vec<f64> = val.iter().map(|r| r.simulated[i]).collect();
        nrmse_fit(&y, &ys)
    });

    let refined = if opts.refine {
        refine_output_error(
            &body,
            &values,
            np,
            t,
            &u,
            vbar,
            eps,
            &saturated,
            split,
            &estimates,
            fit_percent,
            &val,
        )
    } else {
        None
    };

    let (table1, scenario_toml) = table1(robot, robot_text, &values)?;
    let implied_contact_radius = match (values[0][1], values[1][1]) {
        (Some(d11), Some(d33)) if d33.0 > 0.0 => Some((d33.0 / (2.0 * d11.0)).sqrt()),
        _ => None,
    };
    let _ = l0;
    let warnings = plausibility(robot);
    Ok(Identification {
        warnings,
        estimates,
        groups,
        table1,
        samples: SampleCounts {
            rows: n,
            saturated: n_sat,
            gaps: gap.iter().filter(|g| **g).count(),
            excluded: excluded.iter().filter(|e| **e).count(),
            estimation: n_est,
            validation: val.len(),
            validation_start: split,
            median_interval: dt_med,
        },
        filter_bandwidth: w,
        filter_settling: settle,
        lags,
        fit_percent,
        validation: val,
        scenario_toml,
        implied_contact_radius,
        refined,
        pose_heading: matches!(log.motion, Motion::Pose(_)).then_some(heading),
    })
}

/// The output-error refinement of [`refine`] from the identified body model `body`: the
/// parameters of the identified groups are free, the rows compared are those of the
/// estimation part that are not saturated, each axis weighted by 1 / the RMS of its measured
/// velocity there; the held-out fit before and after on the rows of `val`.
#[allow(clippy::too_many_arguments)]
fn refine_output_error(
    body: &BodyModel,
    values: &[[Option<(f64, f64)>; 3]; 2],
    np: usize,
    t: &[f64],
    u: &[[f64; 3]],
    vbar: &[Vector3<f64>],
    eps: f64,
    saturated: &[bool],
    split: f64,
    estimates: &[Estimate],
    fit_before: [Option<f64>; 3],
    val: &[ValidationRow],
) -> Option<refine::Refinement> {
    let n = t.len();
    let mut slots = Vec::new();
    let mut start = Vec::new();
    let mut names = Vec::new();
    for (g, group) in values.iter().enumerate() {
        for (j, v) in group.iter().enumerate().take(np) {
            if let Some((p, _)) = v {
                slots.push((g, j));
                // kS may be near zero: its scale is at least 1 mV.
                start.push(if j == 2 {
                    p.abs().max(1e-3).copysign(*p)
                } else {
                    *p
                });
                names.push(estimates[g * np + j].name);
            }
        }
    }
    let rows: Vec<usize> = (0..n - 1)
        .filter(|&k| t[k] < split && !saturated[k])
        .collect();
    let weight: [f64; 3] = core::array::from_fn(|a| {
        let ms = rows.iter().map(|&k| vbar[k][a].powi(2)).sum::<f64>() / rows.len().max(1) as f64;
        if ms > 0.0 && ms.is_finite() {
            1.0 / ms.sqrt()
        } else {
            0.0
        }
    });
    let m = slots.len();
    let problem = refine::OutputError {
        base: *body,
        slots,
        start: start.clone(),
        x: nalgebra::DVector::from_element(m, 1.0),
        t,
        u,
        v0: vbar[0],
        eps,
        vbar,
        rows,
        weight,
    };
    let (problem, cov, rms_before, rms_after, evaluations, termination) =
        refine::minimise(problem)?;
    let sim = problem.simulate(&problem.x);
    let fit_after = core::array::from_fn(|i| {
        if val.len() < 2 {
            return None;
        }
        let y: Vec<f64> = val.iter().map(|r| r.measured[i]).collect();
        let idx: Vec<usize> = (0..n - 1).filter(|k| t[*k] >= split).collect();
        let ys: Vec<f64> = idx.iter().map(|&k| sim[k][i]).collect();
        nrmse_fit(&y, &ys)
    });
    let estimates = (0..m)
        .map(|i| {
            let value = start[i] * problem.x[i];
            let se = start[i].abs() * cov[(i, i)].sqrt();
            let p0 = values[problem.slots[i].0][problem.slots[i].1].map_or(f64::NAN, |v| v.0);
            refine::Refined {
                name: names[i],
                start: p0,
                value,
                std_error: se,
                ci95: [value - 1.96 * se, value + 1.96 * se],
            }
        })
        .collect();
    Some(refine::Refinement {
        estimates,
        rms_before,
        rms_after,
        fit_percent_before: fit_before,
        fit_percent_after: fit_after,
        evaluations,
        termination,
    })
}

/// How far `k_t` (N m/A) and `k_b` (V s/rad) may differ before the robot file's units are
/// suspect: in SI they are one constant of an ideal DC motor; datasheets differ by a few %.
pub const KT_KB_TOLERANCE: f64 = 0.25;

/// Checks of the robot file's values that the log cannot determine but the Table 1 conversion
/// uses: `k_t` against `k_b` (a torque constant in mN m/A, or a speed constant taken for a
/// back-EMF constant, shows as a factor of about 1000 or 100).
pub fn plausibility(robot: &Scenario) -> Vec<String> {
    let kt = robot.robot.motor().torque_constant();
    let kb = robot.model.back_emf_constant();
    let mut out = Vec::new();
    if (kt / kb - 1.0).abs() > KT_KB_TOLERANCE {
        out.push(format!(
            "robot.motor: the torque constant k_t = {} N m/A and the back-EMF constant k_b = {} V s/rad differ by a factor {}; in SI units they are equal for a DC motor (within a few %): check their units (N m/A, not mN m/A; rpm/V for speed_constant, V s/rad for back_emf_constant), which beta2 and b_0 depend on",
            num(kt),
            num(kb),
            crate::text::fixed(kt / kb, 3)
        ));
    }
    out
}

/// The Table 1 quantities and the identified scenario. With `m`, `L_0`, `r`, `n`, `k_t`, `R_a`
/// and `k_b` from the robot file (so `beta2` and `c = m / beta2` fixed):
/// `I_0 = r^2 / n^2 (beta2 M11 - m) / (3/2)`, `b_0 = r^2 / n^2 beta2 D11 / (3/2) - k_t k_b / R_a`,
/// `I_v = beta2 M33 - 2 L_0^2 (beta2 M11 - m)`. D33 is not used (the Table 1 robot has
/// `D33 = 2 L_0^2 D11`).
fn table1(
    robot: &Scenario,
    robot_text: &str,
    values: &[[Option<(f64, f64)>; 3]; 2],
) -> Result<(Vec<Derived>, String), IdentifyError> {
    let p = &robot.robot;
    let model = robot.model;
    let (r, nr) = (p.wheel_radius(), p.motor().gear_ratio());
    let beta2 = model.beta2();
    let l0 = model.l0();
    let kb = model.back_emf_constant();
    let emf = p.motor().torque_constant() * kb / p.motor().armature_resistance();
    let g = r * r / (nr * nr) * beta2 / 1.5;
    let m11 = values[0][0];
    let d11 = values[0][1];
    let m33 = values[1][0];
    let mut out = Vec::new();
    let mut derived =
        |key: &'static str, unit, v: Option<(f64, f64)>, file_value: f64, what: &str| {
            let (in_scenario, source) = match v {
                Some((x, _)) if x > 0.0 => (x, "identified".to_string()),
                Some((x, _)) => (
                    file_value,
                    format!("robot file (the identified value {} is not > 0)", num(x)),
                ),
                None => (
                    file_value,
                    format!("robot file ({what} not identifiable from this log)"),
                ),
            };
            out.push(Derived {
                key,
                unit,
                value: v.map(|v| v.0),
                std_error: v.map(|v| v.1),
                in_scenario,
                source,
            });
            in_scenario
        };
    let i0 = derived(
        "robot.motor.rotor_inertia",
        "kg m^2",
        m11.map(|(m, se)| (g * (beta2 * m - p.mass()) / beta2, g * se)),
        p.motor().rotor_inertia(),
        "M11",
    );
    let b0 = derived(
        "robot.motor.viscous_friction",
        "N m s/rad",
        d11.map(|(d, se)| (g * d - emf, g * se)),
        p.motor().viscous_friction(),
        "D11",
    );
    let beta0_used = nr * nr / (r * r) * i0;
    let iv = derived(
        "robot.inertia",
        "kg m^2",
        m33.map(|(m, se)| {
            let se_m11 = m11.map_or(0.0, |v| v.1);
            (
                beta2 * m - 3.0 * beta0_used * l0 * l0,
                ((beta2 * se).powi(2) + (2.0 * l0 * l0 * beta2 * se_m11).powi(2)).sqrt(),
            )
        }),
        p.inertia(),
        "M33",
    );
    let mut doc: toml::Table = robot_text
        .parse()
        .map_err(|e: toml::de::Error| IdentifyError {
            file: "robot file".into(),
            place: "(syntax)".into(),
            found: e.message().to_string(),
            expected: "valid TOML".into(),
        })?;
    let name = doc
        .get("name")
        .and_then(|v| v.as_str())
        .unwrap_or("robot")
        .to_string();
    doc.insert(
        "name".into(),
        toml::Value::String(format!("{name}-identified")),
    );
    if let Some(toml::Value::Table(rt)) = doc.get_mut("robot") {
        rt.insert("inertia".into(), toml::Value::Float(iv));
        if let Some(toml::Value::Table(mt)) = rt.get_mut("motor") {
            mt.insert("rotor_inertia".into(), toml::Value::Float(i0));
            mt.insert("viscous_friction".into(), toml::Value::Float(b0));
        }
    }
    let text = format!(
        "# {name} with the robot identified by `omnipbc identify` (docs/identify.md): rotor_inertia\n\
         # from M11, viscous_friction from D11, inertia from M33; mass, wheel_radius, contact radii,\n\
         # torque_constant, back-EMF, armature_resistance and gear_ratio are the robot file's\n\
         # (the log determines only their combinations). identified.json has the intervals.\n{}",
        toml::to_string(&doc).unwrap_or_default()
    );
    Ok((out, text))
}
