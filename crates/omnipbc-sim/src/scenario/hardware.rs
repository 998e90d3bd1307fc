//! Hardware non-idealities as scenario keys, each off by default (reference: docs/plant.md):
//! the motor driver (`[driver]`: PWM resolution, dead zone, after the contract's voltage
//! limit), the wheels plant's options (`[plant]` contact keys, `[plant.disturbance]`,
//! `[plant.friction]`, `[plant.backlash]`, `robot.motor.armature_inductance`) and the
//! measurement (`[measurement]`: ideal or odometry from quadrature encoders).

use super::{Ctx, PlantModel, ScenarioError};
use crate::hardware::{DriverSpec, EncoderSpec, MeasurementSpec};
use crate::wheels::{Backlash, Contact, CoulombFriction, Disturbance, WheelsOptions};
use omnipbc_core::{ContactRadius, RobotParams};
use serde::Deserialize;

// ---------------------------------------------------------------- raw (serde) structs

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDriver {
    pwm_levels: Option<u32>,
    dead_zone: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDisturbance {
    force: Option<[f64; 2]>,
    torque: Option<f64>,
    start: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFriction {
    coulomb_torque: f64,
    breakaway_torque: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBacklash {
    width: f64,
    stiffness: f64,
    damping: f64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMeasurement {
    kind: Option<String>,
    encoder: Option<RawEncoder>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEncoder {
    counts_per_revolution: u32,
    quadrature: Option<bool>,
    noise_counts: Option<f64>,
    seed: Option<u64>,
    phase: Option<[f64; 3]>,
}

// ---------------------------------------------------------------- validation

#[allow(clippy::too_many_arguments)]
pub(crate) fn wheels_model(
    ctx: &Ctx<'_>,
    dual: &Option<(f64, f64)>,
    contact: Option<&str>,
    switch_angle: Option<f64>,
    contact_phase: Option<[f64; 3]>,
    armature_inductance: Option<f64>,
    disturbance: Option<&RawDisturbance>,
    friction: Option<&RawFriction>,
    backlash: Option<&RawBacklash>,
    robot: &RobotParams<f64>,
) -> Result<PlantModel, ScenarioError> {
    let r = robot.wheel_radius();
    let rim_per_shaft_torque = robot.motor().gear_ratio() / r;
    let contact = match contact.unwrap_or("average") {
        "average" => {
            ctx.absent(
                "plant",
                &[
                    ("switch_angle", switch_angle.is_some()),
                    ("contact_phase", contact_phase.is_some()),
                ],
                "a value with contact = \"average\"",
                "no switching keys: they apply to contact = \"switched\" only",
            )?;
            Contact::Average
        }
        "switched" => {
            let Some((inner, outer)) = *dual else {
                return Err(ctx.invalid(
                    "plant.contact",
                    "\"switched\" with a single robot.contact_radius",
                    "robot.contact_radius_inner and robot.contact_radius_outer (a MY wheel-II) \
                     for contact = \"switched\"",
                ));
            };
            let switch_angle = ctx.positive(
                "plant.switch_angle",
                switch_angle.unwrap_or(core::f64::consts::PI),
            )?;
            let phase = ctx.finite_all("plant.contact_phase", contact_phase.unwrap_or([0.0; 3]))?;
            Contact::Switched {
                inner,
                outer,
                switch_angle,
                phase,
            }
        }
        other => {
            return Err(ctx.invalid(
                "plant.contact",
                format!("{other:?}"),
                "one of \"average\", \"switched\"",
            ))
        }
    };
    let armature_inductance = match armature_inductance {
        Some(l) => Some(ctx.positive("robot.motor.armature_inductance", l)?),
        None => None,
    };
    let disturbance = match disturbance {
        None => None,
        Some(d) => {
            let start = ctx.finite("plant.disturbance.start", d.start.unwrap_or(0.0))?;
            if start < 0.0 {
                return Err(ctx.invalid("plant.disturbance.start", start, "a time >= 0 s"));
            }
            Some(Disturbance {
                force: ctx.finite_all("plant.disturbance.force", d.force.unwrap_or([0.0; 2]))?,
                torque: ctx.finite("plant.disturbance.torque", d.torque.unwrap_or(0.0))?,
                start,
            })
        }
    };
    let friction = match friction {
        None => None,
        Some(f) => {
            let c = f.coulomb_torque;
            if !(c.is_finite() && c >= 0.0) {
                return Err(ctx.invalid(
                    "plant.friction.coulomb_torque",
                    c,
                    "a finite number >= 0 (N m at the motor shaft)",
                ));
            }
            let b = f.breakaway_torque.unwrap_or(c);
            if !(b.is_finite() && b >= c) {
                return Err(ctx.invalid(
                    "plant.friction.breakaway_torque",
                    b,
                    format!("a finite number >= coulomb_torque = {c} (N m at the motor shaft)"),
                ));
            }
            Some(CoulombFriction {
                coulomb: c * rim_per_shaft_torque,
                breakaway: b * rim_per_shaft_torque,
            })
        }
    };
    let backlash = match backlash {
        None => None,
        Some(b) => Some(Backlash {
            width: r * ctx.positive("plant.backlash.width", b.width)?,
            stiffness: ctx.positive("plant.backlash.stiffness", b.stiffness)? / (r * r),
            damping: {
                if !(b.damping.is_finite() && b.damping >= 0.0) {
                    return Err(ctx.invalid(
                        "plant.backlash.damping",
                        b.damping,
                        "a finite number >= 0 (N m s/rad at the wheel)",
                    ));
                }
                b.damping / (r * r)
            },
        }),
    };
    Ok(PlantModel::Wheels {
        contact,
        options: WheelsOptions {
            armature_inductance,
            disturbance,
            friction,
            backlash,
        },
    })
}

/// Classical RK4 is stable for `h |lambda| < 2.78`. The electrical pole is `-R_a / L_a`; the
/// backlash spring's frequency is at most `omega = sqrt(k (1/beta0 + 1/m + L_max^2 / I_v))`
/// (motor inertia against the body as one wheel sees it) and its damping rate
/// `c (1/beta0 + 1/m + L_max^2 / I_v)`. A fixed step longer than the time constant
/// `1 / |lambda|` is refused (dopri5 adapts).
pub(crate) fn check_stiff_step(
    ctx: &Ctx<'_>,
    model: &PlantModel,
    step: f64,
    robot: &RobotParams<f64>,
) -> Result<(), ScenarioError> {
    let PlantModel::Wheels { options, .. } = model else {
        return Ok(());
    };
    if let Some(la) = options.armature_inductance {
        let tau = la / robot.motor().armature_resistance();
        if step > tau {
            return Err(ctx.invalid(
                "plant.step",
                format!("{step} s with armature_inductance (L_a / R_a = {tau:.3e} s)"),
                format!(
                    "a step <= the electrical time constant {tau:.3e} s, or integrator = \"dopri5\""
                ),
            ));
        }
    }
    if let Some(b) = options.backlash {
        let m = robot.motor();
        let r = robot.wheel_radius();
        let beta0 = m.gear_ratio() * m.gear_ratio() * m.rotor_inertia() / (r * r);
        let l_max = match robot.contact() {
            ContactRadius::Single(l) => l,
            ContactRadius::Dual { outer, .. } => outer,
        };
        let inv_mass = 1.0 / beta0 + 1.0 / robot.mass() + l_max * l_max / robot.inertia();
        let rate = (b.stiffness * inv_mass).sqrt().max(b.damping * inv_mass);
        if step * rate > 1.0 {
            return Err(ctx.invalid(
                "plant.step",
                format!("{step} s with [plant.backlash] (its time constant is {:.3e} s)", 1.0 / rate),
                format!(
                    "a step <= {:.3e} s, a softer or less damped backlash, or integrator = \"dopri5\"",
                    1.0 / rate
                ),
            ));
        }
    }
    Ok(())
}

pub(crate) fn driver(
    ctx: &Ctx<'_>,
    raw: &RawDriver,
    voltage_limit: Option<f64>,
) -> Result<DriverSpec, ScenarioError> {
    if let Some(n) = raw.pwm_levels {
        if n == 0 {
            return Err(ctx.invalid("driver.pwm_levels", n, "an integer >= 1"));
        }
        if voltage_limit.is_none() {
            return Err(ctx.invalid(
                "driver.pwm_levels",
                format!("{n} without robot.motor.voltage_limit"),
                "robot.motor.voltage_limit (the supply voltage that 100 % duty gives)",
            ));
        }
    }
    let dead_zone = match raw.dead_zone {
        Some(d) if !(d.is_finite() && d >= 0.0) => {
            return Err(ctx.invalid("driver.dead_zone", d, "a finite number >= 0 (V)"))
        }
        d => d,
    };
    Ok(DriverSpec {
        pwm_levels: raw.pwm_levels,
        dead_zone,
    })
}

pub(crate) fn measurement(
    ctx: &Ctx<'_>,
    raw: &RawMeasurement,
    model: &PlantModel,
    timing: crate::sim::Timing,
) -> Result<MeasurementSpec, ScenarioError> {
    match raw.kind.as_deref().unwrap_or("ideal") {
        "ideal" => {
            if raw.encoder.is_some() {
                return Err(ctx.invalid(
                    "measurement.encoder",
                    "an encoder with kind = \"ideal\"",
                    "no encoder: it applies to kind = \"odometry\" only",
                ));
            }
            Ok(MeasurementSpec::Ideal)
        }
        "odometry" => {
            if !matches!(model, PlantModel::Wheels { .. }) {
                return Err(ctx.invalid(
                    "measurement.kind",
                    "\"odometry\" with plant.model = \"nominal\"",
                    "plant.model = \"wheels\" (odometry reads the wheel angles)",
                ));
            }
            if !timing.is_sampled() {
                return Err(ctx.invalid(
                    "measurement.kind",
                    "\"odometry\" with a continuous controller (sample_time = 0)",
                    "controller.sample_time > 0 (odometry integrates at the sample time)",
                ));
            }
            let encoder = match &raw.encoder {
                None => None,
                Some(e) => {
                    if e.counts_per_revolution == 0 {
                        return Err(ctx.invalid(
                            "measurement.encoder.counts_per_revolution",
                            0,
                            "an integer >= 1 (lines per motor revolution)",
                        ));
                    }
                    let noise = e.noise_counts.unwrap_or(0.0);
                    if !(noise.is_finite() && noise >= 0.0) {
                        return Err(ctx.invalid(
                            "measurement.encoder.noise_counts",
                            noise,
                            "a finite number >= 0 (counts)",
                        ));
                    }
                    let phase = e.phase.unwrap_or([0.0; 3]);
                    for (i, f) in phase.iter().enumerate() {
                        if !(f.is_finite() && (0.0..1.0).contains(f)) {
                            return Err(ctx.invalid(
                                &format!("measurement.encoder.phase[{i}]"),
                                *f,
                                "a fraction 0 <= f < 1 (counts)",
                            ));
                        }
                    }
                    Some(EncoderSpec {
                        counts_per_revolution: e.counts_per_revolution,
                        quadrature: e.quadrature.unwrap_or(true),
                        noise_counts: noise,
                        seed: e.seed.unwrap_or(0),
                        phase,
                    })
                }
            };
            Ok(MeasurementSpec::Odometry { encoder })
        }
        other => Err(ctx.invalid(
            "measurement.kind",
            format!("{other:?}"),
            "one of \"ideal\", \"odometry\"",
        )),
    }
}
