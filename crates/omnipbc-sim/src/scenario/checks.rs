//! Load-time checks that need the derived model: limits on the size of a run (errors) and
//! physically suspicious values (warnings).
//!
//! Errors (the scenario is refused, exit 2):
//! - the derived model of Table 1 / eq. (5) is not finite and positive (e.g. a gear ratio
//!   so large that `n^2` overflows);
//! - the reference is not finite somewhere in the run;
//! - more than [`MAX_ROWS`] output rows, or more than [`MAX_STEPS`] integrator steps (for
//!   dopri5, the steps its stability alone forces);
//! - an initial pose or velocity already beyond the simulator's divergence limits.
//!
//! Warnings (printed, the run goes ahead):
//! - the feedforward voltage of eq. (11) along the reference, `B^-1 (M q_d'' + (C + D) q_d')`,
//!   exceeds `voltage_limit` somewhere in the run ([`feedforward_peak`]);
//! - the RK4 step is outside RK4's stability interval for the fastest pole the integrator
//!   sees (`|s| h > 2.785`, [`RK4_STABILITY_LIMIT`]);
//! - the sampled loop with zero-order hold is unstable: the spectral radius of the exact
//!   one-sample map of an axis is `>= 1` ([`sampled_spectral_radius`]).
//!
//! The last two (and the dopri5 step limit with a continuous controller) read the closed loop
//! from the controller kind's linear equivalent (`scenario::kinds`, [`LinearEquivalent`]):
//! the law actually used, never raw gains read as eq. (11)'s. Kinds without one (kinematic,
//! adaptive, contact-aware on switched radii) skip them; [`skipped`] says which and why.

pub use crate::analysis::sampled_spectral_radius;
use crate::analysis::LinearEquivalent;
use crate::scenario::kinds::NoEquivalent;
use crate::scenario::{num, Integrator, Scenario, Warning};
use crate::sim::{MAX_TRACKING_ERROR_M, MAX_VELOCITY_ERROR};
use crate::text::fixed;
use nalgebra::Vector3;
use omnipbc_core::{Controller, EnergyShaping, Measurement, Model, RobotParams, Trajectory};

/// The most output rows a run may have (each row is kept in memory, about 0.4 kB, and
/// written to `timeseries.csv`, about 0.8 kB): 2e6 rows are about 1 h at 2 ms.
pub const MAX_ROWS: f64 = 2e6;
/// The most integrator steps a run may take (a minute or two of computing): RK4 steps, or
/// for Dormand-Prince the steps its stability alone forces, `duration / min(max_step,
/// 3.3 / |s_fast|)`.
pub const MAX_STEPS: f64 = 5e8;
/// Dormand-Prince 5(4)'s stability interval on the negative real axis (about 3.3).
pub const DOPRI5_STABILITY_LIMIT: f64 = 3.3;
/// RK4's stability interval on the negative real axis: `|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`
/// for `z in [-2.785, 0]`.
pub const RK4_STABILITY_LIMIT: f64 = 2.785;
/// The largest heading, rad, that a reference or an initial pose may reach: f64 resolves
/// angles near 1e6 rad to 1.2e-10 rad, far below any tracking error a run reports; at 1e300
/// rad the heading error `theta - theta_d` is all round-off (a robot that never moved was
/// reported with zero error).
pub const MAX_ANGLE_RAD: f64 = 1e6;
/// The largest distance from the origin, m, that a reference may reach (likewise: 1e9 m
/// resolves to 1.2e-7 m).
pub const MAX_POSITION_M: f64 = 1e9;
/// The most samples of the reference the voltage check evaluates.
const MAX_VOLTAGE_SAMPLES: usize = 100_000;

/// A check that refuses the scenario: key path, value found, what is expected.
#[derive(Clone, Debug, PartialEq)]
pub struct Issue {
    /// The key path.
    pub key: String,
    /// The value found.
    pub found: String,
    /// What is expected.
    pub expected: String,
}

const AXES: [&str; 3] = ["x", "y", "theta"];

/// Runs every check on a scenario whose keys and derived models are valid.
pub fn check(s: &Scenario) -> Result<Vec<Warning>, Issue> {
    let model = s.model;
    size_limits(s, &model)?;
    reference_finite(s)?;
    initial_error(s)?;
    let mut warnings = Vec::new();
    if let Some(limit) = s.voltage_limit {
        let (t, u) = feedforward_peak(s, &model);
        if u > limit {
            warnings.push(Warning {
                key: "robot.motor.voltage_limit".into(),
                message: format!(
                    "found {} V, but the reference needs {} V of feedforward alone \
                     (B^-1 (M q_d'' + (C + D) q_d') of eq. (11), at t = {} s); expected a \
                     limit >= {} V, or a slower trajectory: the motors will saturate",
                    num(limit),
                    fixed(u, 4),
                    num(t),
                    fixed(u, 4)
                ),
            });
        }
    }
    let equivalent = linear_equivalent(s, &model);
    if let (Integrator::Rk4 { step }, Some((axis, pole))) =
        (s.plant.integrator, fastest_integrated_pole(s, &model))
    {
        if pole * step > RK4_STABILITY_LIMIT {
            let which = if s.controller.timing.is_sampled() {
                "open-loop plant pole -D/M (the voltage is held between samples)"
            } else {
                "closed-loop pole (continuous controller)"
            };
            warnings.push(Warning {
                key: "plant.step".into(),
                message: format!(
                    "found {} s, so |s| h = {} for the {axis} axis' {which} of magnitude |s| = {} 1/s; \
                     expected |s| h <= {RK4_STABILITY_LIMIT} (RK4's stability limit), i.e. a step \
                     <= {:.3e} s: the integration itself will blow up",
                    num(step),
                    fixed(pole * step, 3),
                    fixed(pole, 4),
                    RK4_STABILITY_LIMIT / pole
                ),
            });
        }
    }
    let timing = s.controller.timing;
    if let (Some(ts), Some(radii)) = (
        timing.period(),
        equivalent
            .as_ref()
            .ok()
            .and_then(|eq| eq.timed_spectral_radius(&timing)),
    ) {
        let kp = s.controller.law.spec().kp();
        let delay = timing.delay();
        for (i, rho) in radii.into_iter().enumerate() {
            if rho.is_nan() || rho >= 1.0 {
                let message = if delay > 0.0 {
                    format!(
                        "found {} s with kp[{i}] = {} and actuation_delay = {} s, for which the \
                         sampled loop of the {} axis (zero-order hold, the delayed commands as \
                         states, constant heading) has spectral radius {}; expected < 1: the \
                         run will diverge (lower the delay, sample_time or kp)",
                        num(ts),
                        num(kp[i]),
                        num(delay),
                        AXES[i],
                        fixed(rho, 4)
                    )
                } else {
                    format!(
                        "found {} s with kp[{i}] = {}, for which the sampled loop of the {} axis \
                         (zero-order hold, constant heading) has spectral radius {}; expected \
                         < 1: the run will diverge (lower sample_time or kp)",
                        num(ts),
                        num(kp[i]),
                        AXES[i],
                        fixed(rho, 4)
                    )
                };
                warnings.push(Warning {
                    key: "controller.sample_time".into(),
                    message,
                });
            }
        }
    }
    Ok(warnings)
}

/// The controller's closed loop on the nominal plant at constant heading, as its kind derives
/// it (or why it has none).
pub fn linear_equivalent(
    s: &Scenario,
    model: &Model<f64>,
) -> Result<LinearEquivalent, NoEquivalent> {
    s.controller
        .law
        .spec()
        .linear_equivalent(model, &s.plant.model)
}

/// A load-time check that does not apply to the scenario's controller kind.
#[derive(Clone, Debug, PartialEq)]
pub struct Skipped {
    /// The key the check would warn about.
    pub key: &'static str,
    /// Which check is skipped and why.
    pub message: String,
}

/// The checks that [`check`] skips for this scenario, and why: those that need the closed
/// loop, when the controller kind has no linear equivalent.
pub fn skipped(s: &Scenario, model: &Model<f64>) -> Vec<Skipped> {
    let Err(none) = linear_equivalent(s, model) else {
        return Vec::new();
    };
    let name = s.controller.law.name();
    let why = format!(
        "kind \"{name}\" has no linear closed-loop equivalent: {}",
        none.reason
    );
    let mut out = Vec::new();
    if s.controller.timing.is_sampled() {
        out.push(Skipped {
            key: "controller.sample_time",
            message: format!(
                "the zero-order-hold stability check (spectral radius of the sampled loop) is skipped: {why}"
            ),
        });
    } else {
        let (key, what) = match s.plant.integrator {
            Integrator::Rk4 { .. } => ("plant.step", "the RK4 stability check of the step"),
            Integrator::Dopri5 { .. } => (
                "plant.integrator",
                "the dopri5 step-count limit from the closed-loop poles",
            ),
        };
        out.push(Skipped {
            key,
            message: format!("{what} is skipped: {why}"),
        });
    }
    out
}

/// The derived model of eq. (5) of the parameters at `key` (`robot`, `plant.true`), which
/// must be finite and positive (a gear ratio so large that `n^2` overflows is refused).
pub(crate) fn derived_model(robot: &RobotParams<f64>, key: &str) -> Result<Model<f64>, Issue> {
    let model = Model::new(*robot).map_err(|e| Issue {
        key: key.into(),
        found: e.to_string(),
        expected: "valid parameters".into(),
    })?;
    let (m, d) = (model.mass_diag(), model.damping_diag());
    let derived = [
        ("beta0", model.beta0()),
        ("beta1", model.beta1()),
        ("beta2", model.beta2()),
        ("M_x", m.x),
        ("M_theta", m.z),
        ("D_x", d.x),
        ("D_theta", d.z),
    ];
    for (name, v) in derived {
        if !(v.is_finite() && v > 0.0) {
            return Err(Issue {
                key: key.into(),
                found: format!("parameters for which {name} = {v} (Table 1, eq. 5)"),
                expected:
                    "parameters whose derived beta0, beta1, beta2, M and D are finite and > 0"
                        .into(),
            });
        }
    }
    Ok(model)
}

fn size_limits(s: &Scenario, model: &Model<f64>) -> Result<(), Issue> {
    let row = s.controller.timing.row_interval();
    let rows = s.duration / row + 1.0;
    if rows > MAX_ROWS {
        return Err(Issue {
            key: "duration".into(),
            found: format!(
                "{} s, which makes {rows:.4e} output rows of {} s",
                num(s.duration),
                num(row)
            ),
            expected: format!(
                "at most {MAX_ROWS:e} rows (a shorter duration or a longer sample_time)"
            ),
        });
    }
    if let Integrator::Rk4 { step } = s.plant.integrator {
        let steps = s.duration / step;
        if steps > MAX_STEPS {
            return Err(Issue {
                key: "plant.step".into(),
                found: format!(
                    "{} s, which makes {steps:.4e} RK4 steps over {} s",
                    num(step),
                    num(s.duration)
                ),
                expected: format!("at most {MAX_STEPS:e} steps (a longer step)"),
            });
        }
    }
    if let (Integrator::Dopri5 { max_step, .. }, Some((axis, pole))) =
        (s.plant.integrator, fastest_integrated_pole(s, model))
    {
        let h = max_step.min(DOPRI5_STABILITY_LIMIT / pole);
        let steps = s.duration / h;
        if steps > MAX_STEPS {
            return Err(Issue {
                key: "plant.integrator".into(),
                found: format!(
                    "\"dopri5\" on a stiff plant: the {axis} axis' pole |s| = {:.4e} 1/s forces steps <= {:.4e} s, {steps:.4e} steps over {} s",
                    pole,
                    h,
                    num(s.duration)
                ),
                expected: format!(
                    "at most {MAX_STEPS:e} steps (check the motor parameters: D_i / M_i of eq. (5) is the plant's pole)"
                ),
            });
        }
    }
    Ok(())
}

/// The initial state must start inside the divergence limits of the run, or the run would
/// stop at t = 0.
fn initial_error(s: &Scenario) -> Result<(), Issue> {
    let r0 = s.reference.sample(0.0);
    if let Some(p) = s.initial_pose.filter(|p| p[2].abs() > MAX_ANGLE_RAD) {
        return Err(Issue {
            key: "initial.pose".into(),
            found: format!("a heading of {} rad", num(p[2])),
            expected: format!(
                "a heading within {MAX_ANGLE_RAD:e} rad (where the arithmetic still resolves a heading error)"
            ),
        });
    }
    if let Some(p) = s.initial_pose {
        let e = (p[0] - r0.q.x).hypot(p[1] - r0.q.y);
        if e.is_nan() || e > MAX_TRACKING_ERROR_M {
            return Err(Issue {
                key: "initial.pose".into(),
                found: format!("{p:?}, {} m from the reference at t = 0", num(e)),
                expected: format!(
                    "a pose within {MAX_TRACKING_ERROR_M:e} m of the reference (the divergence limit)"
                ),
            });
        }
    }
    let v = s.initial_velocity;
    let e = (0..3)
        .map(|i| (v[i] - r0.q_dot[i]).abs())
        .fold(0.0, f64::max);
    if e.is_nan() || e > MAX_VELOCITY_ERROR {
        return Err(Issue {
            key: "initial.velocity".into(),
            found: format!(
                "{v:?}, {} m/s (or rad/s) from the reference's velocity at t = 0",
                num(e)
            ),
            expected: format!(
                "a velocity within {MAX_VELOCITY_ERROR:e} of the reference's (the divergence limit)"
            ),
        });
    }
    Ok(())
}

/// The fastest pole the integrator sees, as `(axis, |s|)`: with a sampled controller the
/// plant runs open loop between samples (poles `0` and `-D_i / M_i`); with a continuous one,
/// the closed-loop poles of the kind's linear equivalent (constant heading), `None` if it has
/// none.
pub fn fastest_integrated_pole(s: &Scenario, model: &Model<f64>) -> Option<(&'static str, f64)> {
    let mut best = ("x", 0.0);
    if s.controller.timing.is_sampled() {
        let (m, d) = (model.mass_diag(), model.damping_diag());
        for i in 0..3 {
            let p = d[i] / m[i];
            if p > best.1 {
                best = (AXES[i], p);
            }
        }
    } else {
        let poles = linear_equivalent(s, model).ok()?.poles();
        for (i, p) in poles.iter().enumerate() {
            let mag = p.fast.norm();
            if mag > best.1 {
                best = (AXES[i], mag);
            }
        }
    }
    Some(best)
}

/// The instants the checks sample the reference at: the controller's instants (or every
/// output interval), at most 100 000 of them spread evenly over the run.
fn check_times(s: &Scenario) -> impl Iterator<Item = f64> + '_ {
    let row = s.controller.timing.row_interval();
    let rows = ((s.duration / row + 1e-9).floor() as usize).max(1);
    let n = rows.min(MAX_VOLTAGE_SAMPLES);
    (0..=n).map(move |k| s.duration * k as f64 / n as f64)
}

/// The reference `q_d, q_d', q_d''` must stay finite over the run (a period of 1e-300 s makes
/// `q_d''` infinite).
fn reference_finite(s: &Scenario) -> Result<(), Issue> {
    for t in check_times(s) {
        let r = s.reference.sample(t);
        if r.q.x.abs().max(r.q.y.abs()) > MAX_POSITION_M || r.q.z.abs() > MAX_ANGLE_RAD {
            return Err(Issue {
                key: "trajectory".into(),
                found: format!(
                    "a reference with q_d = [{}, {}, {}] at t = {} s",
                    num(r.q.x),
                    num(r.q.y),
                    num(r.q.z),
                    num(t)
                ),
                expected: format!(
                    "a reference within {MAX_POSITION_M:e} m of the origin and a heading within {MAX_ANGLE_RAD:e} rad, where the arithmetic still resolves errors (check radius, size, velocity, heading value and rate)"
                ),
            });
        }
        let parts = [("q_d", r.q), ("q_d'", r.q_dot), ("q_d''", r.q_ddot)];
        if let Some((name, v)) = parts.iter().find(|(_, v)| !v.iter().all(|x| x.is_finite())) {
            return Err(Issue {
                key: "trajectory".into(),
                found: format!(
                    "a reference with {name} = [{}, {}, {}] at t = {t} s",
                    num(v.x),
                    num(v.y),
                    num(v.z)
                ),
                expected: "a reference whose position, velocity and acceleration stay finite (check period, radius, size, velocity, rate)".into(),
            });
        }
    }
    Ok(())
}

/// The peak over the run of the feedforward voltage of eq. (11) along the reference,
/// `max_t max_i |(B^-1(theta_d) (M q_d'' + (C(theta_d') + D) q_d'))_i|`, and the time it is
/// reached. It is eq. (11)'s command with zero error (measurement = reference), sampled at
/// the controller's instants (or every output interval), at most 100 000 of them: the voltage
/// the nominal plant needs to follow the reference exactly, whatever the controller kind
/// (the gains multiply a zero error, so none are used).
pub fn feedforward_peak(s: &Scenario, model: &Model<f64>) -> (f64, f64) {
    let mut ctl = EnergyShaping::passivity(*model, Vector3::zeros());
    let mut peak = (0.0, 0.0);
    for t in check_times(s) {
        let r = s.reference.sample(t);
        let meas = Measurement::new(t, r.q, r.q_dot);
        let u = ctl.update(&meas, &r).u.amax();
        if u > peak.1 || u.is_nan() {
            peak = (t, u);
        }
    }
    peak
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix3};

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
}
