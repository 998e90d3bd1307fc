//! `omnipbc model`: the derived model of a scenario's robot.

use crate::out::load;
use crate::Failure;
use nalgebra::Vector3;
use omnipbc_core::params::BackEmf;
use omnipbc_core::{Model, RobotParams};
use omnipbc_sim::analysis::{self, AxisDesign, Target, Verdict, AXES};
use omnipbc_sim::checks;
use omnipbc_sim::model_doc::pole_json;
use omnipbc_sim::scenario::RawGains;
use serde_json::{json, Value};
use std::path::Path;

fn fmt_pole(c: nalgebra::Complex<f64>) -> String {
    if c.im == 0.0 {
        format!("{:.4}", c.re)
    } else {
        format!(
            "{:.4} {} {:.4}i",
            c.re,
            if c.im < 0.0 { '-' } else { '+' },
            c.im.abs()
        )
    }
}

/// True if `r` is the paper's robot apart from its back-EMF constant.
fn is_paper_robot(r: &RobotParams<f64>) -> bool {
    let p = RobotParams::<f64>::paper();
    let (rm, pm) = (r.motor(), p.motor());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    close(r.mass(), p.mass())
        && close(r.inertia(), p.inertia())
        && close(r.wheel_radius(), p.wheel_radius())
        && close(r.contact_radius(), p.contact_radius())
        && close(rm.rotor_inertia(), pm.rotor_inertia())
        && close(rm.viscous_friction(), pm.viscous_friction())
        && close(rm.torque_constant(), pm.torque_constant())
        && close(rm.armature_resistance(), pm.armature_resistance())
        && close(rm.gear_ratio(), pm.gear_ratio())
}

/// D at another speed constant, everything else equal.
fn damping_at_speed_constant(r: &RobotParams<f64>, rpm_per_v: f64) -> Option<Vector3<f64>> {
    let p = analysis::with_back_emf(r, BackEmf::SpeedConstantRpmPerVolt(rpm_per_v)).ok()?;
    Model::new(p).ok().map(|m| m.damping_diag())
}

fn verdict_json(v: &Verdict) -> Value {
    match v {
        Verdict::Enough => json!({"kind": "enough"}),
        Verdict::Inject { kd } => json!({"kind": "inject", "kd": kd}),
        Verdict::RaiseKp { kp, kd } => json!({"kind": "raise_kp", "kp": kp, "kd": kd}),
    }
}

fn design_json(target: Target, sheet: &[AxisDesign; 3]) -> Value {
    let (kind, value) = match target {
        Target::DampingRatio(z) => ("damping_ratio", z),
        Target::SettlingTime(t) => ("settling_time_s", t),
    };
    let axes: serde_json::Map<String, Value> = AXES
        .iter()
        .zip(sheet)
        .map(|(name, a)| {
            let (kp, kd) = a.designed_gains();
            (
                name.to_string(),
                json!({
                    "settling_time_s": a.settling_time_s,
                    "own_damping": pole_json(&a.poles_own),
                    "settling_time_own_s": a.settling_time_own_s,
                    "needs_damping_injection": a.needs_injection(),
                    "verdict": verdict_json(&a.verdict),
                    "designed_kp": kp,
                    "designed_kd": kd,
                    "designed": pole_json(&a.poles_designed),
                    "settling_time_designed_s": a.settling_time_designed_s,
                }),
            )
        })
        .collect();
    json!({
        "target": {"kind": kind, "value": value},
        "settling_time_definition": "2 %: t_s = ln(1/0.02) / sigma, sigma = -Re(slow pole)",
        "needs_damping_injection": sheet.iter().any(|a| a.needs_injection()),
        "axes": axes,
    })
}

fn print_design(target: Target, sheet: &[AxisDesign; 3]) {
    match target {
        Target::DampingRatio(z) => outln!(
            "does this robot need damping injection? target: damping ratio >= {z} on every axis"
        ),
        Target::SettlingTime(t) => outln!(
            "does this robot need damping injection? target: 2 % settling time <= {t} s on every axis"
        ),
    }
    outln!(
        "  (t_s = ln(1/0.02) / sigma, sigma = -Re(slow pole); poles of M s^2 + (D + K_d) s + K_p)"
    );
    for (name, a) in AXES.iter().zip(sheet) {
        let own = format!(
            "own damping D = {:.4}: zeta {:.3}, t_s {:.3} s",
            a.d, a.poles_own.damping_ratio, a.settling_time_own_s
        );
        let answer = match a.verdict {
            Verdict::Enough => "no: energy shaping alone meets the target (K_d = 0)".to_string(),
            Verdict::Inject { kd } => format!(
                "yes: inject K_d = {kd:.4} -> zeta {:.3}, t_s {:.3} s",
                a.poles_designed.damping_ratio, a.settling_time_designed_s
            ),
            Verdict::RaiseKp { kp, kd } => format!(
                "no K_d >= 0 meets it with K_p = {}: use K_p >= {kp:.4} with K_d = {kd:.4} -> zeta {:.3}, t_s {:.3} s",
                a.kp, a.poles_designed.damping_ratio, a.settling_time_designed_s
            ),
        };
        outln!("  {name:>5}: {own}; {answer}");
    }
}

pub fn model(
    file: &Path,
    as_json: bool,
    target_damping_ratio: Option<f64>,
    target_settling_time: Option<f64>,
) -> Result<(), Failure> {
    let target = match (target_damping_ratio, target_settling_time) {
        (Some(z), None) if z.is_finite() && z > 0.0 => Target::DampingRatio(z),
        (None, Some(t)) if t.is_finite() && t > 0.0 => Target::SettlingTime(t),
        (None, None) => Target::DampingRatio(1.0),
        (Some(z), None) => {
            return Err(Failure::Input(format!(
                "--target-damping-ratio: found {z}, expected a finite number > 0"
            )))
        }
        (None, Some(t)) => {
            return Err(Failure::Input(format!(
                "--target-settling-time: found {t}, expected a finite number of seconds > 0"
            )))
        }
        (Some(_), Some(_)) => return Err(Failure::Input(
            "--target-damping-ratio and --target-settling-time: found both, expected at most one"
                .into(),
        )),
    };
    let s = load(file)?;
    let model = s.model;
    let law = s.controller.law;
    let name = law.name();
    let gains = law.spec().values(&model);
    // The closed loop of the law actually used (its kind's linear equivalent), or why none.
    let equivalent = checks::linear_equivalent(&s, &model);
    let poles = equivalent.as_ref().ok().map(|eq| eq.poles());
    let ts = s.controller.timing.sample_time();
    let radius = match (&equivalent, s.controller.timing.period()) {
        (Ok(eq), Some(period)) => Some(eq.sampled_spectral_radius(period)),
        _ => None,
    };
    let settling: Option<Vec<f64>> = poles.map(|p| p.iter().map(analysis::settling_time).collect());
    let skipped = checks::skipped(&s, &model);
    let m = model.mass_diag();
    let d = model.damping_diag();
    // D's parts (Remark 1): viscous friction b_0 versus back-EMF k_t k_b / R_a.
    let (viscous_part, back_emf_part) = analysis::damping_parts(&s.robot);
    let viscous_share = viscous_part / (viscous_part + back_emf_part);
    // The damping-injection design is about eq. (11)'s K_p: only for eq. (11)-shaped laws.
    let sheet = law
        .spec()
        .eq11_gains()
        .map(|(kp, kd)| analysis::design(&model, &kp, &kd, target));
    let design_skipped = format!(
        "kind \"{name}\" is not eq. (11)'s energy shaping (its kp is not eq. (11)'s K_p): the damping-injection design does not apply"
    );
    let paper = is_paper_robot(&s.robot).then(|| {
        (
            damping_at_speed_constant(&s.robot, 328.0),
            damping_at_speed_constant(&s.robot, 330.0),
        )
    });
    let limits = s.voltage_limit.map(|u| analysis::motion_limits(&model, u));
    let arrival = s.reference.arrival_time();
    if as_json {
        let mut doc = Value::Object(omnipbc_sim::model_doc::model_json(&s));
        doc["damping_viscous_share"] = json!(viscous_share);
        doc["skipped_checks"] = skipped
            .iter()
            .map(|k| json!({"key": k.key, "message": k.message}))
            .collect();
        doc["D_viscous"] = json!((d * (viscous_share)).iter().copied().collect::<Vec<_>>());
        doc["D_back_emf"] = json!((d * (1.0 - viscous_share))
            .iter()
            .copied()
            .collect::<Vec<_>>());
        doc["design"] = json!(sheet.as_ref().map(|sheet| design_json(target, sheet)));
        if sheet.is_none() {
            doc["design_skipped"] = json!(design_skipped);
        }
        if let Some(l) = &limits {
            doc["motion_limits"] = motion_limits_json(l);
        }
        if let Some(t) = arrival {
            doc["reference_arrival_time_s"] = json!(t);
        }
        if let Some((d328, d330)) = paper {
            doc["paper_comparison"] = json!({
                "paper_prints_D": [144.4, 144.4, 10.6],
                "D_at_328_rpm_per_v": d328.map(|d| [d.x, d.y, d.z]),
                "D_at_330_rpm_per_v": d330.map(|d| [d.x, d.y, d.z]),
            });
        }
        outln!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
        return Ok(());
    }
    outln!(
        "model of {} ({})",
        omnipbc_sim::text::quoted(&s.name),
        omnipbc_sim::text::quoted_path(file)
    );
    outln!(
        "  beta0 = n^2 I_0 / r^2             = {:.6} kg",
        model.beta0()
    );
    outln!(
        "  beta1 = n^2/r^2 (b_0 + k_t k_b/R_a) = {:.6} N s/m",
        model.beta1()
    );
    outln!(
        "  beta2 = n k_t / (r R_a)           = {:.6} N/V",
        model.beta2()
    );
    outln!(
        "  L_0 = {:.6} m, k_b = {:.6} V s/rad",
        model.l0(),
        model.back_emf_constant()
    );
    outln!("  M = diag({:.4}, {:.4}, {:.4})   (eq. 5)", m.x, m.y, m.z);
    outln!("  D = diag({:.4}, {:.4}, {:.4})   (eq. 5)", d.x, d.y, d.z);
    outln!(
        "      of which viscous friction b_0: {:.1} %, back-EMF k_t k_b / R_a: {:.1} %  (Remark 1)",
        100.0 * viscous_share,
        100.0 * (1.0 - viscous_share)
    );
    outln!(
        "  C(theta_dot) = c theta_dot [[0, 1, 0], [-1, 0, 0], [0, 0, 0]], c = (3/2) beta0 / beta2 = {:.6}",
        model.coriolis_coefficient()
    );
    outln!(
        "  det B(0) = (3 sqrt 3 / 2) L_0 = {:.6} m",
        model.input_determinant()
    );
    if let Some((d328, d330)) = paper {
        outln!("  the paper prints D = diag(144.4, 144.4, 10.6):");
        if let Some(d) = d328 {
            outln!(
                "    with k_b = 328 rpm/V (the paper's value): D = diag({:.3}, {:.3}, {:.3})",
                d.x,
                d.y,
                d.z
            );
        }
        if let Some(d) = d330 {
            outln!(
                "    with k_b = 330 rpm/V (reproduces the print): D = diag({:.3}, {:.3}, {:.3})",
                d.x,
                d.y,
                d.z
            );
        }
    }
    if let Some(l) = &limits {
        print_motion_limits(l);
    }
    if let Some(t) = arrival {
        outln!("the profile reference arrives at its last pose at t = {t:.6} s");
    }
    outln!(
        "closed loop, {name} with {}, at constant heading (docs/analysis.md):",
        gains_text(&gains)
    );
    match (&equivalent, &poles, &settling) {
        (Ok(eq), Some(poles), Some(settling)) => {
            outln!("  {}", eq.equation);
            for ((name, p), t_s) in AXES.iter().zip(poles).zip(settling) {
                outln!(
                    "  {name:>5}: poles {}, {} 1/s; damping ratio {:.3}; natural frequency {:.3} rad/s; slow time constant {:.3} s; settling time (2 %) {:.3} s",
                    fmt_pole(p.slow),
                    fmt_pole(p.fast),
                    p.damping_ratio,
                    p.natural_frequency,
                    -1.0 / p.slow.re,
                    t_s
                );
            }
        }
        (Err(none), _, _) => outln!("  no linear equivalent: {}", none.reason),
        _ => {}
    }
    if let Some(r) = radius {
        outln!(
            "sampled loop, zero-order hold of {ts} s (exact one-sample map): spectral radius x {:.4}, y {:.4}, theta {:.4} ({})",
            r[0],
            r[1],
            r[2],
            if r.iter().all(|r| *r < 1.0) {
                "all < 1: stable"
            } else {
                "some >= 1: the sampled loop diverges"
            }
        );
    }
    for k in &skipped {
        outln!("note: {}: {}", k.key, k.message);
    }
    match &sheet {
        Some(sheet) => print_design(target, sheet),
        None => outln!("does this robot need damping injection? not asked: {design_skipped}"),
    }
    Ok(())
}

fn motion_limits_json(l: &analysis::MotionLimits) -> Value {
    json!({
        "voltage_limit_v": l.voltage_limit,
        "speed_any_direction_m_s": l.speed_any_direction,
        "speed_best_direction_m_s": l.speed_best_direction,
        "acceleration_any_direction_m_s2": l.acceleration_any_direction,
        "acceleration_best_direction_m_s2": l.acceleration_best_direction,
        "angular_rate_rad_s": l.angular_rate,
        "angular_acceleration_rad_s2": l.angular_acceleration,
    })
}

fn print_motion_limits(l: &analysis::MotionLimits) {
    outln!(
        "at the voltage limit of {} V (eq. 5 at constant heading, docs/model.md):",
        l.voltage_limit
    );
    outln!(
        "  straight line, every direction: speed {:.4} m/s = 3 U / (2 D_x), acceleration from rest {:.4} m/s^2 = 3 U / (2 M_x), together M_x a + D_x v <= 3 U / 2",
        l.speed_any_direction, l.acceleration_any_direction
    );
    outln!(
        "  straight line, midway between wheel axes: speed {:.4} m/s = sqrt(3) U / D_x, acceleration from rest {:.4} m/s^2 = sqrt(3) U / M_x",
        l.speed_best_direction, l.acceleration_best_direction
    );
    outln!(
        "  rotation on the spot: rate {:.4} rad/s = 3 L_0 U / D_theta, acceleration from rest {:.4} rad/s^2 = 3 L_0 U / M_theta",
        l.angular_rate, l.angular_acceleration
    );
}

/// The kind's keys and values, `kp = [20, 20, 20], ...`, as the closed-loop header prints them.
fn gains_text(g: &RawGains) -> String {
    g.written()
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}
