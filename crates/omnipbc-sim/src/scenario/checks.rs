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
//!   exceeds `voltage_limit` somewhere in the run ([`feedforward_peak`]: the peak, its time
//!   and wheel, and the first time and wheel above the limit);
//! - values that look like unit slips ([`plausibility`]): `k_t` and `k_b` more than 5 %
//!   apart, a wheel radius above 0.5 m or a contact radius above 5 m, a sample time longer
//!   than the slow time constant `M_i / D_i`;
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

/// Runs every check on a scenario whose keys and derived models are valid; `reference`
/// false leaves out the reference's check over the run, for a scenario that
/// [`shares_reference_check`] with one that passed it.
pub fn check(s: &Scenario, reference: bool) -> Result<Vec<Warning>, Issue> {
    let model = s.model;
    size_limits(s, &model)?;
    if reference {
        reference_finite(s)?;
    }
    initial_error(s)?;
    let mut warnings = Vec::new();
    if let Some(limit) = s.voltage_limit {
        let need = feedforward_peak(s, &model, limit);
        if need.volts > limit {
            let first = need
                .first_above
                .map(|(t, w)| {
                    format!(
                        "; first above the limit at t = {} s on wheel {}",
                        num(t),
                        w + 1
                    )
                })
                .unwrap_or_default();
            warnings.push(Warning {
                key: "robot.motor.voltage_limit".into(),
                message: format!(
                    "found {} V, but the reference needs {} V of feedforward alone \
                     (B^-1 (M q_d'' + (C + D) q_d') of eq. (11), at t = {} s on wheel {}{first}); \
                     expected a limit >= {} V, or a slower trajectory: the motors will saturate",
                    num(limit),
                    fixed(need.volts, 4),
                    num(need.t),
                    need.wheel + 1,
                    fixed(need.volts, 4)
                ),
            });
        }
    }
    warnings.extend(plausibility(s, &model));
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
            // Refused with a continuous controller; A-stable, it has no step check.
            Integrator::HeldGauss { .. } => (
                "plant.integrator",
                "the held-gauss step's check (it has none: A-stable)",
            ),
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
    if let Integrator::Rk4 { step } | Integrator::HeldGauss { step } = s.plant.integrator {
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

/// Whether `a` and `b` get the same outcome from the reference's check over the run: it
/// reads their reference at [`check_times`], which depend on the duration and the row
/// interval alone.
pub(crate) fn shares_reference_check(a: &Scenario, b: &Scenario) -> bool {
    a.reference == b.reference
        && a.duration == b.duration
        && a.controller.timing.row_interval() == b.controller.timing.row_interval()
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

/// The voltage the reference needs: the peak over the run of the feedforward of eq. (11),
/// where it is reached, and where it first exceeds a limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeedforwardPeak {
    /// s, when the peak is reached.
    pub t: f64,
    /// The wheel (0-based) whose `|u_i|` is the peak.
    pub wheel: usize,
    /// V, the peak `max_t max_i |u_i|`.
    pub volts: f64,
    /// The first sample time (s) and wheel (0-based) where `|u_i|` exceeds the limit given.
    pub first_above: Option<(f64, usize)>,
}

/// The peak over the run of the feedforward voltage of eq. (11) along the reference,
/// `max_t max_i |(B^-1(theta_d) (M q_d'' + (C(theta_d') + D) q_d'))_i|`, the time and the
/// wheel where it is reached, and where it first exceeds `limit`. It is eq. (11)'s command
/// with zero error (measurement = reference), sampled at the controller's instants (or every
/// output interval), at most 100 000 of them: the voltage the nominal plant needs to follow
/// the reference exactly, whatever the controller kind (the gains multiply a zero error, so
/// none are used).
pub fn feedforward_peak(s: &Scenario, model: &Model<f64>, limit: f64) -> FeedforwardPeak {
    let mut ctl = EnergyShaping::passivity(*model, Vector3::zeros());
    let mut peak = FeedforwardPeak {
        t: 0.0,
        wheel: 0,
        volts: 0.0,
        first_above: None,
    };
    for t in check_times(s) {
        let r = s.reference.sample(t);
        let meas = Measurement::new(t, r.q, r.q_dot);
        let u = ctl.update(&meas, &r).u;
        let (wheel, volts) = (u.iamax(), u.amax());
        if volts > peak.volts || volts.is_nan() {
            (peak.t, peak.wheel, peak.volts) = (t, wheel, volts);
        }
        if peak.first_above.is_none() && volts > limit {
            peak.first_above = Some((t, wheel));
        }
    }
    peak
}

/// A length above which a value in metres is taken for millimetres typed as metres (the
/// paper's wheel radius is 0.06 m, its contact radius 0.147 m to 0.236 m).
pub const MAX_PLAUSIBLE_WHEEL_RADIUS_M: f64 = 0.5;
/// Likewise for the contact radius `L_0` (the robot's half width), m.
pub const MAX_PLAUSIBLE_CONTACT_RADIUS_M: f64 = 5.0;
/// The largest relative difference between `k_t` (N m/A) and `k_b` (V s/rad), which are the
/// same constant in SI for an ideal DC motor: the paper's 0.0292 N m/A against
/// 60 / (2 pi 328) = 0.02911 V s/rad differ by 0.3 %.
pub const MAX_TORQUE_BACK_EMF_MISMATCH: f64 = 0.05;

/// Warnings about values that look like unit slips (the key named in each): `k_t` against
/// `k_b` in SI, lengths in millimetres typed as metres, and a sample time longer than the
/// plant's slow (mechanical) time constant `M_i / D_i` of eq. (5). Every read of the robot's
/// parameters by the checks is here.
pub fn plausibility(s: &Scenario, model: &Model<f64>) -> Vec<Warning> {
    let mut out = Vec::new();
    let kt = s.robot.motor().torque_constant();
    let wheel_radius = s.robot.wheel_radius();
    let kb = model.back_emf_constant();
    let mismatch = (kt - kb).abs() / kt.max(kb);
    if mismatch > MAX_TORQUE_BACK_EMF_MISMATCH {
        out.push(Warning {
            key: "robot.motor.torque_constant".into(),
            message: format!(
                "found k_t = {} N m/A against k_b = {} V s/rad (from the back-EMF key), {} % apart; \
                 expected them within {} % (the same constant in SI units): check the units \
                 (k_t in N m/A, not mN m/A; speed_constant in rpm/V, back_emf_constant in V s/rad)",
                num(kt),
                fixed(kb, 6),
                fixed(100.0 * mismatch, 1),
                num(100.0 * MAX_TORQUE_BACK_EMF_MISMATCH)
            ),
        });
    }
    let lengths = [
        (
            "robot.wheel_radius",
            wheel_radius,
            MAX_PLAUSIBLE_WHEEL_RADIUS_M,
        ),
        (
            "robot.contact_radius",
            model.l0(),
            MAX_PLAUSIBLE_CONTACT_RADIUS_M,
        ),
    ];
    for (key, v, max) in lengths {
        if v > max {
            out.push(Warning {
                key: key.into(),
                message: format!(
                    "found {} m; expected at most {} m for a mobile robot: a length in \
                     millimetres typed as metres? (30 mm is 0.03 m)",
                    num(v),
                    num(max)
                ),
            });
        }
    }
    if let Some(ts) = s.controller.timing.period() {
        let (m, d) = (model.mass_diag(), model.damping_diag());
        if let Some((i, tau)) = (0..3)
            .map(|i| (i, m[i] / d[i]))
            .filter(|(_, tau)| ts > *tau)
            .min_by(|a, b| a.1.total_cmp(&b.1))
        {
            out.push(Warning {
                key: "controller.sample_time".into(),
                message: format!(
                    "found {} s, longer than the {} axis' slow time constant M / D = {} s of \
                     eq. (5) (the motors' mechanical time constant); expected a sample time \
                     below it (a sample time in milliseconds typed as seconds?)",
                    num(ts),
                    AXES[i],
                    fixed(tau, 4)
                ),
            });
        }
    }
    out
}
