//! One parse function per table of a scenario file: each takes its raw serde struct (and
//! what it depends on from tables parsed before it) and returns validated types or an error
//! naming the key. `validate` in the module above calls them in the order of the file.

use super::*;
use crate::sim::Timing;

/// `[trajectory]` and `[trajectory.heading]`: the reference of eq. (11).
pub(super) fn trajectory(
    t: &RawTrajectory,
    ctx: &Ctx<'_>,
) -> Result<ScenarioReference, ScenarioError> {
    let present = trajectory_keys(t);
    if let Some(r) = super::tabulated::trajectory(t, &present, ctx)? {
        return Ok(r);
    }
    let center = |ctx: &Ctx<'_>| -> Result<[f64; 2], ScenarioError> {
        ctx.finite_all("trajectory.center", t.center.unwrap_or([0.0, 0.0]))
    };
    let path = match t.kind.as_str() {
        "circle" => {
            ctx.unused(
                "trajectory",
                "circle",
                &present,
                &["radius", "period", "center", "phase"],
            )?;
            Path::Circle {
                radius: ctx.positive(
                    "trajectory.radius",
                    ctx.required("trajectory.radius", t.radius, "the circle's radius in m")?,
                )?,
                period: ctx.positive(
                    "trajectory.period",
                    ctx.required("trajectory.period", t.period, "the period in s")?,
                )?,
                center: center(ctx)?,
                phase: ctx.finite("trajectory.phase", t.phase.unwrap_or(0.0))?,
            }
        }
        "lemniscate" => {
            ctx.unused(
                "trajectory",
                "lemniscate",
                &present,
                &["size", "period", "center"],
            )?;
            Path::Lemniscate {
                size: ctx.positive(
                    "trajectory.size",
                    ctx.required("trajectory.size", t.size, "the size a in m")?,
                )?,
                period: ctx.positive(
                    "trajectory.period",
                    ctx.required("trajectory.period", t.period, "the period in s")?,
                )?,
                center: center(ctx)?,
            }
        }
        "line" => {
            ctx.unused("trajectory", "line", &present, &["start", "velocity"])?;
            Path::Line {
                start: ctx.finite_all(
                    "trajectory.start",
                    ctx.required("trajectory.start", t.start, "[x, y] in m")?,
                )?,
                velocity: ctx.finite_all(
                    "trajectory.velocity",
                    ctx.required("trajectory.velocity", t.velocity, "[vx, vy] in m/s")?,
                )?,
            }
        }
        "hold" => {
            ctx.unused("trajectory", "hold", &present, &["pose"])?;
            Path::Hold {
                pose: ctx.finite_all(
                    "trajectory.pose",
                    ctx.required("trajectory.pose", t.pose, "[x, y, theta] in m, m, rad")?,
                )?,
            }
        }
        other => {
            return Err(ctx.invalid(
                "trajectory.kind",
                describe(&other),
                "one of \"circle\", \"lemniscate\", \"line\", \"hold\", \"waypoints\", \"file\", \"profile\"",
            ))
        }
    };
    let heading = match &t.heading {
        None => Heading::Constant { value: 0.0 },
        Some(h) => {
            let present = [
                ("start", h.start.is_some()),
                ("rate", h.rate.is_some()),
                ("initial", h.initial.is_some()),
                ("smoothing", h.smoothing.is_some()),
                ("value", h.value.is_some()),
            ];
            match h.kind.as_str() {
                "ramp" => {
                    ctx.unused(
                        "trajectory.heading",
                        "ramp",
                        &present,
                        &["start", "rate", "initial", "smoothing"],
                    )?;
                    let smoothing = h.smoothing.unwrap_or(0.0);
                    if !(smoothing.is_finite() && smoothing >= 0.0) {
                        return Err(ctx.invalid(
                            "trajectory.heading.smoothing",
                            smoothing,
                            "a finite number >= 0 (s)",
                        ));
                    }
                    let start = ctx.finite(
                        "trajectory.heading.start",
                        ctx.required(
                            "trajectory.heading.start",
                            h.start,
                            "the ramp's start time in s",
                        )?,
                    )?;
                    if start < 0.0 {
                        return Err(ctx.invalid(
                            "trajectory.heading.start",
                            start,
                            "a time >= 0 s",
                        ));
                    }
                    Heading::Ramp {
                        start,
                        rate: ctx.finite(
                            "trajectory.heading.rate",
                            ctx.required(
                                "trajectory.heading.rate",
                                h.rate,
                                "the ramp's rate in rad/s",
                            )?,
                        )?,
                        initial: ctx
                            .finite("trajectory.heading.initial", h.initial.unwrap_or(0.0))?,
                        smoothing,
                    }
                }
                "constant" => {
                    ctx.unused("trajectory.heading", "constant", &present, &["value"])?;
                    Heading::Constant {
                        value: ctx.finite("trajectory.heading.value", h.value.unwrap_or(0.0))?,
                    }
                }
                other => {
                    return Err(ctx.invalid(
                        "trajectory.heading.kind",
                        describe(&other),
                        "one of \"ramp\", \"constant\"",
                    ))
                }
            }
        }
    };
    let reference = Reference { path, heading };
    Ok(reference.into())
}

/// Which keys of `[trajectory]` (but `kind` and the `heading` table) are present.
fn trajectory_keys(t: &RawTrajectory) -> [(&'static str, bool); 20] {
    [
        ("radius", t.radius.is_some()),
        ("period", t.period.is_some()),
        ("center", t.center.is_some()),
        ("phase", t.phase.is_some()),
        ("size", t.size.is_some()),
        ("start", t.start.is_some()),
        ("velocity", t.velocity.is_some()),
        ("pose", t.pose.is_some()),
        ("points", t.points.is_some()),
        ("poses", t.poses.is_some()),
        ("file", t.file.is_some()),
        ("ends", t.ends.is_some()),
        ("start_velocity", t.start_velocity.is_some()),
        ("end_velocity", t.end_velocity.is_some()),
        ("max_speed", t.max_speed.is_some()),
        ("max_acceleration", t.max_acceleration.is_some()),
        ("max_deceleration", t.max_deceleration.is_some()),
        ("max_angular_rate", t.max_angular_rate.is_some()),
        (
            "max_angular_acceleration",
            t.max_angular_acceleration.is_some(),
        ),
        ("start_time", t.start_time.is_some()),
    ]
}

/// `[controller]` and every `[compare.<kind>]` table, with the kinds' own warnings.
pub(super) fn controllers(
    raw: &RawScenario,
    robot: &RobotParams<f64>,
    ctx: &Ctx<'_>,
    warnings: &mut Vec<Warning>,
) -> Result<(ControllerSpec, BTreeMap<&'static str, ControllerSpec>), ScenarioError> {
    let c = &raw.controller;
    let kind = kinds::parse_kind(ctx, "controller.kind", &c.kind)?;
    let mut controller =
        kinds::validate_controller(ctx, "controller", kind, &c.gains(), c.sample_time)?;
    controller.timing = actuation_delay(ctx, controller.timing, c.actuation_delay)?;
    let timing = controller.timing;
    let sample_time = timing.sample_time();
    let mut compare = BTreeMap::new();
    for (name, g) in &raw.compare {
        let k = kinds::parse_kind(ctx, &format!("compare.{name}"), name)?;
        let mut spec =
            kinds::validate_controller(ctx, &format!("compare.{name}"), k, g, Some(sample_time))?;
        // The delay is the robot's link, the same whichever law runs.
        spec.timing = timing;
        compare.insert(k.name, spec);
    }
    warnings.extend(controller.law.spec().warnings("controller", robot));
    for (name, spec) in &compare {
        warnings.extend(spec.law.spec().warnings(&format!("compare.{name}"), robot));
    }
    Ok((controller, compare))
}

/// `controller.actuation_delay` (s, default 0) onto the controller's timing: finite,
/// `>= 0`, at most [`crate::sim::MAX_DELAY_SAMPLES`] sample times, and only for a sampled
/// controller (a continuous one has no instant the delay counts from).
fn actuation_delay(
    ctx: &Ctx<'_>,
    timing: Timing,
    delay: Option<f64>,
) -> Result<Timing, ScenarioError> {
    const KEY: &str = "controller.actuation_delay";
    let Some(delay) = delay else {
        return Ok(timing);
    };
    if !(delay.is_finite() && delay >= 0.0) {
        return Err(ctx.invalid(KEY, num(delay), "a finite number >= 0 (s)"));
    }
    match timing {
        Timing::Continuous { .. } if delay > 0.0 => Err(ctx.invalid(
            KEY,
            format!(
                "{} s with a continuous controller (sample_time = 0)",
                num(delay)
            ),
            "no delay, or a sample_time > 0: the delay counts from the sample instant at which \
             the measurement is taken",
        )),
        Timing::Continuous { .. } => Ok(timing),
        Timing::Sampled { period, .. } => {
            let max = crate::sim::MAX_DELAY_SAMPLES;
            if delay > max * period * (1.0 + 1e-12) {
                return Err(ctx.invalid(
                    KEY,
                    format!(
                        "{} s ({} samples of {} s)",
                        num(delay),
                        num(delay / period),
                        num(period)
                    ),
                    format!(
                        "at most {} samples ({} s): the sampled-loop check gives the delayed loop \
                         one state per sample of delay",
                        num(max),
                        num(max * period)
                    ),
                ));
            }
            Ok(Timing::Sampled { period, delay })
        }
    }
}

/// `[sensor]`: measurement noise (a sampled controller only).
pub(super) fn sensor(
    raw: &RawSensor,
    timing: Timing,
    ctx: &Ctx<'_>,
) -> Result<SensorSpec, ScenarioError> {
    let sensor = SensorSpec {
        pose_noise: nonnegative_all(ctx, "sensor.pose_noise", raw.pose_noise.unwrap_or([0.0; 3]))?,
        velocity_noise: nonnegative_all(
            ctx,
            "sensor.velocity_noise",
            raw.velocity_noise.unwrap_or([0.0; 3]),
        )?,
        seed: raw.seed.unwrap_or(0),
    };
    if sensor.is_noisy() && !timing.is_sampled() {
        return Err(ctx.invalid(
            "controller.sample_time",
            "0 (continuous time) with a noisy [sensor]",
            "a sample time > 0: noise is drawn once per sample",
        ));
    }
    Ok(sensor)
}

/// `[plant]`: the plant model (nominal or per-wheel, with its options) and the integrator.
pub(super) fn plant(
    raw: &RawScenario,
    robot: &RobotParams<f64>,
    timing: Timing,
    ctx: &Ctx<'_>,
) -> Result<PlantSpec, ScenarioError> {
    let p = &raw.plant;
    let m = &raw.robot.motor;
    let sample_time = timing.sample_time();
    let model = match p.model.as_deref().unwrap_or("nominal") {
        "nominal" => {
            ctx.absent(
                "plant",
                &[
                    ("contact", p.contact.is_some()),
                    ("switch_angle", p.switch_angle.is_some()),
                    ("contact_phase", p.contact_phase.is_some()),
                    ("disturbance", p.disturbance.is_some()),
                    ("friction", p.friction.is_some()),
                    ("backlash", p.backlash.is_some()),
                ],
                "a value with model = \"nominal\"",
                "no contact, disturbance, friction or backlash keys: they apply to model = \"wheels\" only",
            )?;
            if m.armature_inductance.is_some() {
                return Err(ctx.invalid(
                    "robot.motor.armature_inductance",
                    "a value with plant.model = \"nominal\"",
                    "no armature_inductance: it applies to model = \"wheels\" only",
                ));
            }
            PlantModel::Nominal
        }
        "wheels" => hardware::wheels_model(
            ctx,
            // The simulated wheels switch between the TRUE plant's radii ([plant.true] if
            // it gives them); the controller keeps the nominal L_0.
            &raw.plant.truth.as_ref().map(|o| o.over(&raw.robot)).map_or(
                raw.robot
                    .contact_radius_inner
                    .zip(raw.robot.contact_radius_outer),
                |t| t.contact_radius_inner.zip(t.contact_radius_outer),
            ),
            p.contact.as_deref(),
            p.switch_angle,
            p.contact_phase,
            m.armature_inductance,
            p.disturbance.as_ref(),
            p.friction.as_ref(),
            p.backlash.as_ref(),
            robot,
        )?,
        other => {
            return Err(ctx.invalid(
                "plant.model",
                describe(&other),
                "one of \"nominal\", \"wheels\"",
            ))
        }
    };
    let integrator = match p.integrator.as_deref().unwrap_or("rk4") {
        name @ ("rk4" | "held-gauss") => {
            ctx.absent(
                "plant",
                &[
                    ("rtol", p.rtol.is_some()),
                    ("atol", p.atol.is_some()),
                    ("max_step", p.max_step.is_some()),
                ],
                &format!("a value with integrator = \"{name}\""),
                &format!(
                    "no tolerance keys: they apply to integrator = \"dopri5\" ({name} takes step)"
                ),
            )?;
            let held = name == "held-gauss";
            if held && !matches!(model, PlantModel::Nominal) {
                return Err(ctx.invalid(
                    "plant.integrator",
                    "\"held-gauss\" with plant.model = \"wheels\"",
                    "\"rk4\" or \"dopri5\": held-gauss solves eq. (5) of the nominal plant only",
                ));
            }
            if held && !timing.is_sampled() {
                return Err(ctx.invalid(
                    "plant.integrator",
                    "\"held-gauss\" with a continuous controller (no controller.sample_time)",
                    "\"rk4\" or \"dopri5\": held-gauss integrates a voltage held between samples",
                ));
            }
            // held-gauss: one step per sample unless the file asks for more.
            let default = if held {
                timing.row_interval()
            } else {
                DEFAULT_STEP
            };
            let step = ctx.positive("plant.step", p.step.unwrap_or(default))?;
            let grid = timing.row_interval();
            let ratio = grid / step;
            if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 * ratio.max(1.0) {
                let what = if timing.is_sampled() {
                    format!("controller.sample_time = {sample_time} s")
                } else {
                    format!("the continuous controller's output interval {CONTINUOUS_OUTPUT_INTERVAL} s")
                };
                return Err(ctx.invalid(
                    "plant.step",
                    format!("{step} s ({what} is {ratio:.6} steps)"),
                    "a step that divides the sample time a whole number of times",
                ));
            }
            if held {
                Integrator::HeldGauss { step }
            } else {
                hardware::check_stiff_step(ctx, &model, step, robot)?;
                Integrator::Rk4 { step }
            }
        }
        "dopri5" => {
            if p.step.is_some() {
                return Err(ctx.invalid(
                    "plant.step",
                    "a value with integrator = \"dopri5\"",
                    "no step: dopri5 is adaptive (use rtol, atol, max_step)",
                ));
            }
            Integrator::Dopri5 {
                rtol: {
                    let rtol = ctx.positive("plant.rtol", p.rtol.unwrap_or(1e-9))?;
                    if rtol < MIN_RTOL {
                        return Err(ctx.invalid(
                            "plant.rtol",
                            num(rtol),
                            format!("a relative tolerance >= {MIN_RTOL:e} (100 machine epsilons)"),
                        ));
                    }
                    rtol
                },
                atol: ctx.positive("plant.atol", p.atol.unwrap_or(1e-12))?,
                max_step: ctx.positive("plant.max_step", p.max_step.unwrap_or(0.01))?,
            }
        }
        other => {
            return Err(ctx.invalid(
                "plant.integrator",
                describe(&other),
                "one of \"rk4\", \"dopri5\", \"held-gauss\"",
            ))
        }
    };
    let plant = PlantSpec { model, integrator };
    Ok(plant)
}

/// `duration` against the timing: a whole number of rows, at least one.
pub(super) fn rows(duration: f64, timing: Timing, ctx: &Ctx<'_>) -> Result<(), ScenarioError> {
    let row = timing.row_interval();
    // A whole number of samples, at least one (a sample time of 1e6 times the duration
    // made 1e-6 samples, which a tolerance relative to the count let through). The
    // tolerance covers the round-off of `duration / row` (a few ulps) and nothing more.
    let rows = duration / row;
    if rows.round() < 1.0 || (rows - rows.round()).abs() > 1e-9 * rows.max(1.0) {
        return Err(ctx.invalid(
            "duration",
            format!("{} s ({} samples of {} s)", num(duration), num(rows), num(row)),
            "a whole multiple (at least 1) of the sample time, so that the last row is at t = duration",
        ));
    }
    Ok(())
}

/// `[initial]`: the initial pose (`None`: the reference's at t = 0) and velocity.
pub(super) fn initial(
    raw: &RawInitial,
    ctx: &Ctx<'_>,
) -> Result<(Option<[f64; 3]>, [f64; 3]), ScenarioError> {
    let initial_pose = match raw.pose {
        Some(p) => Some(ctx.finite_all("initial.pose", p)?),
        None => None,
    };
    let initial_velocity = ctx.finite_all("initial.velocity", raw.velocity.unwrap_or([0.0; 3]))?;
    Ok((initial_pose, initial_velocity))
}

/// `[metrics]`: the windows, inside the run.
pub(super) fn windows(
    raw: &RawMetrics,
    duration: f64,
    ctx: &Ctx<'_>,
) -> Result<Vec<[f64; 2]>, ScenarioError> {
    let windows = raw.windows.clone().unwrap_or_default();
    for (i, w) in windows.iter().enumerate() {
        window(ctx, &format!("metrics.windows[{i}]"), w, duration)?;
    }
    Ok(windows)
}

/// A window `[start, end]` at `key` inside the run: `0 <= start < end <= duration`.
pub(super) fn window(
    ctx: &Ctx<'_>,
    key: &str,
    w: &[f64; 2],
    duration: f64,
) -> Result<(), ScenarioError> {
    if !(w[0].is_finite()
        && w[1].is_finite()
        && 0.0 <= w[0]
        && w[0] < w[1]
        && w[1] <= duration + 1e-9)
    {
        return Err(ctx.invalid(
            key,
            describe(w),
            format!("[start, end] with 0 <= start < end <= duration = {duration}"),
        ));
    }
    Ok(())
}
