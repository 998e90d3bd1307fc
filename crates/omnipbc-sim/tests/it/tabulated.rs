//! Tabulated references in whole runs, the reference feasibility check and the plausibility
//! warnings. Expected values from closed forms (the error dynamics of eq. (11), Hall and
//! Meyer's spline bound, the bang-bang profile's times, B^-1 along a wheel axis).

use omnipbc_core::Trajectory;
use omnipbc_sim::report;
use omnipbc_sim::scenario::{Scenario, Warning};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The paper scenario, whose `[robot]` tables the scenarios here take.
const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

/// `[robot]` and `[robot.motor]` of the paper scenario, each line starting with an edit's
/// `from` replaced by its `to`.
fn robot_with(edits: &[(&str, &str)]) -> String {
    let (a, b) = (
        PAPER.find("[robot]").expect("[robot]"),
        PAPER.find("[trajectory]").expect("[trajectory]"),
    );
    let mut out = String::new();
    for line in PAPER[a..b].lines() {
        match edits.iter().find(|(from, _)| line.starts_with(from)) {
            Some((_, to)) => out.push_str(to),
            None => out.push_str(line),
        }
        out.push('\n');
    }
    for (from, _) in edits {
        assert!(PAPER[a..b].lines().any(|l| l.starts_with(from)), "{from}");
    }
    out
}

fn scenario(
    trajectory: &str,
    extra_motor: &str,
    sample_time: f64,
    tail: &str,
    dir: Option<&Path>,
) -> (Scenario, Vec<Warning>) {
    let text = format!(
        "name = \"t\"\nduration = 20.0\n{}{extra_motor}\n[trajectory]\n{trajectory}\n\
         [controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]\nsample_time = {sample_time}\n\
         [plant]\nmodel = \"nominal\"\nintegrator = \"rk4\"\nstep = 0.001\n{tail}",
        robot_with(&[])
    );
    Scenario::parse_in(&text, "t.toml", dir).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

#[test]
fn file_circle_tracks_like_the_analytic_circle_within_the_spline_bound() {
    // With the nominal plant equal to the model and a continuous controller, eq. (11) makes
    // the error obey M e'' + (C(theta') + D) e' + K_p e = 0 whatever the reference; with the
    // heading reference 0 in both runs theta' = e_theta', so both runs' errors solve the same
    // ODE from the same start (the spline passes through the circle's pose at t = 0 and has its
    // velocity there). Hence e_file(t) = e_circle(t) up to the integrator, and the robots'
    // poses differ by the reference difference, |s - f| <= 5/384 h^4 r w^4 per axis.
    let (r, period, h) = (0.8, 30.0, 0.25);
    let w = 2.0 * PI / period;
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut csv = String::from("t,x,y,theta\n");
    for k in 0..=120 {
        let t = h * k as f64;
        csv.push_str(&format!(
            "{t},{},{},0\n",
            r * (w * t).cos(),
            r * (w * t).sin()
        ));
    }
    std::fs::write(tmp.path().join("c.csv"), csv).expect("write");
    let v = r * w;
    let initial = "[initial]\npose = [0.85, 0.03, 0.05]\n";
    let (file, _) = scenario(
        &format!(
            "kind = \"file\"\nfile = \"c.csv\"\nstart_velocity = [0.0, {v}, 0.0]\nend_velocity = [0.0, {v}, 0.0]\n"
        ),
        "",
        0.0,
        initial,
        Some(tmp.path()),
    );
    let (circle, _) = scenario(
        &format!("kind = \"circle\"\nradius = {r}\nperiod = {period}\n[trajectory.heading]\nkind = \"constant\"\n"),
        "",
        0.0,
        initial,
        None,
    );
    let (a, b) = (report::run(&file), report::run(&circle));
    assert!(a.failure.is_none() && b.failure.is_none());
    assert_eq!(a.records.len(), b.records.len());
    let spline_bound = 5.0 / 384.0 * h.powi(4) * r * w.powi(4);
    let integrator = 1e-9;
    let (mut de, mut dq) = (0.0f64, 0.0f64);
    for (x, y) in a.records.iter().zip(&b.records) {
        assert_eq!(x.t, y.t);
        let ex = x.q - x.reference.q;
        let ey = y.q - y.reference.q;
        de = de.max((ex - ey).amax());
        dq = dq.max((x.q - y.q).amax());
    }
    assert!(de <= integrator, "tracking errors differ by {de}");
    assert!(dq <= spline_bound + integrator, "{dq} vs {spline_bound}");
    // The initial offset makes the errors themselves large compared with these differences.
    let e0 = (a.records[0].q - a.records[0].reference.q).amax();
    assert!(e0 > 1e5 * (de + spline_bound), "{e0}");
}

#[test]
fn profile_run_holds_its_limits_arrives_on_time_and_stays_within_the_voltage_limit() {
    let (s, warnings) = Scenario::load(&repo().join("scenarios/profile.toml")).expect("loads");
    assert!(warnings.is_empty(), "{warnings:?}");
    // The closed form per segment (docs/scenario.md): translations of 1 m at v = 0.1,
    // a = 0.5, a_dec = 0.25: d/v + v/(2a) + v/(2 a_dec) = 10.3 s; quarter turns at
    // omega = 0.5, alpha = 1: (pi/2)/omega + omega/alpha = pi + 0.5 s. Four and two of them.
    let expected = 4.0 * (10.0 + 0.1 + 0.2) + 2.0 * (PI + 0.5);
    let arrival = s.reference.arrival_time().expect("a profile");
    assert!((arrival - expected).abs() < 1e-9, "{arrival} vs {expected}");
    let run = report::run(&s);
    assert!(run.failure.is_none());
    let tol = 1.0 + 1e-9;
    let limit = s.voltage_limit.expect("a limit");
    for rec in &run.records {
        let r = &rec.reference;
        assert!(
            r.q_dot.x.hypot(r.q_dot.y) <= 0.1 * tol,
            "speed at {}",
            rec.t
        );
        let acc = r.q_ddot.x.hypot(r.q_ddot.y);
        assert!(acc <= 0.5 * tol, "acceleration at {}", rec.t);
        assert!(r.q_dot.z.abs() <= 0.5 * tol, "rate at {}", rec.t);
        assert!(
            r.q_ddot.z.abs() <= 1.0 * tol,
            "angular acceleration at {}",
            rec.t
        );
        // The command itself, before the limit, stays within it.
        assert!(rec.command.u.amax() <= limit, "command at {}", rec.t);
    }
    // The goal is reached at the reported time and held.
    let goal = nalgebra::Vector3::new(0.0, 0.0, PI);
    assert!((s.reference.sample(arrival).q - goal).norm() < 1e-15);
    let before = s.reference.sample(arrival - 0.05).q;
    assert!((before - goal).norm() > 1e-6);
    let last = run.records.last().expect("rows");
    assert!((last.q - goal).amax() < 1e-3, "{:?}", last.q);
    assert!(run.metrics().reference_arrival_time_s == Some(arrival));
}

fn messages(w: &[Warning], key: &str) -> Vec<String> {
    w.iter()
        .filter(|w| w.key == key)
        .map(|w| w.message.clone())
        .collect()
}

const CIRCLE: &str = "kind = \"circle\"\nradius = 0.8\nperiod = 30.0\n";

#[test]
fn feasibility_warning_names_the_wheel_and_the_first_time_above_the_limit() {
    // A profile along the body x axis (wheel 3's axis, theta = 0): B^-1 gives wheel 3
    // u_3 = (2/3)(M_x a + D_x v(t)) and wheels 1, 2 half of it with the other sign. While
    // accelerating, v = a t, so u_3 first exceeds U at t* = (3U/2 - M_x a) / (D_x a).
    let model = omnipbc_core::Model::new(omnipbc_core::RobotParams::<f64>::paper()).unwrap();
    let (m, d) = (model.mass_diag().x, model.damping_diag().x);
    let (u, a, v) = (12.0, 0.05, 0.2);
    let t_star = (1.5 * u - m * a) / (d * a);
    assert!(t_star > 0.5 && t_star < v / a, "{t_star}");
    let traj = format!(
        "kind = \"profile\"\nposes = [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]\nmax_speed = {v}\nmax_acceleration = {a}\n"
    );
    let (_, w) = scenario(&traj, &format!("voltage_limit = {u}\n"), 0.01, "", None);
    let msg = messages(&w, "robot.motor.voltage_limit");
    assert_eq!(msg.len(), 1, "{w:?}");
    let first = (t_star / 0.01).ceil() * 0.01;
    let shown = msg[0]
        .split("first above the limit at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse::<f64>().ok())
        .expect("a first time");
    assert!(
        (shown - first).abs() < 0.0101,
        "{shown} vs {first}: {}",
        msg[0]
    );
    assert!(msg[0].contains("s on wheel 3);"), "{}", msg[0]);
    // The peak over the check's 10 ms instants: (2/3)(M_x a + D_x a t) while accelerating
    // (t < v/a), (2/3) D_x v when cruising.
    let peak = (0..=2000)
        .map(|k| 20.0 * k as f64 / 2000.0)
        .map(|t| {
            if t < v / a {
                2.0 / 3.0 * (m * a + d * a * t)
            } else {
                2.0 / 3.0 * d * v
            }
        })
        .fold(0.0, f64::max);
    let shown_peak: f64 = msg[0]
        .split("the reference needs ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .expect("a peak");
    assert!((shown_peak - peak).abs() < 1e-3, "{shown_peak} vs {peak}");
    // At a speed the motors hold in every direction, 3U / (2 D_x) less the acceleration's
    // share, there is no warning.
    let v_ok = (1.5 * u - m * a) / d * 0.99;
    let traj = traj.replace(&format!("max_speed = {v}"), &format!("max_speed = {v_ok}"));
    let (_, w) = scenario(&traj, &format!("voltage_limit = {u}\n"), 0.01, "", None);
    assert!(
        messages(&w, "robot.motor.voltage_limit").is_empty(),
        "{w:?}"
    );
}

#[test]
fn torque_and_back_emf_constants_warn_only_beyond_a_few_per_cent() {
    // The paper's own 0.0292 N m/A against 60 / (2 pi 328) = 0.029114 V s/rad: 0.3 % apart.
    let (_, w) = scenario(CIRCLE, "", 0.01, "", None);
    assert!(w.is_empty(), "{w:?}");
    // k_t in mN m/A typed as N m/A: 1000 times too large; or a speed constant 10 times off.
    for edit in [
        ("torque_constant = ", "torque_constant = 29.2"),
        ("speed_constant = ", "speed_constant = 32.8"),
        ("torque_constant = ", "torque_constant = 0.0307"),
    ] {
        let w = robot_edit_warnings(&[edit], 0.01);
        let m = messages(&w, "robot.motor.torque_constant");
        assert_eq!(m.len(), 1, "{edit:?}: {w:?}");
        assert!(m[0].contains("% apart"), "{}", m[0]);
    }
    // 4.9 % apart does not warn: 0.029114 * 1.049.
    let w = robot_edit_warnings(&[("torque_constant = ", "torque_constant = 0.03054")], 0.01);
    assert!(
        messages(&w, "robot.motor.torque_constant").is_empty(),
        "{w:?}"
    );
}

fn robot_edit_warnings(edits: &[(&str, &str)], sample_time: f64) -> Vec<Warning> {
    let text = robot_with(edits);
    let duration = 50.0 * sample_time;
    let full = format!(
        "name = \"t\"\nduration = {duration}\n{text}\n[trajectory]\n{CIRCLE}\n[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]\nsample_time = {sample_time}\n"
    );
    Scenario::parse(&full, "t.toml").expect("valid").1
}

#[test]
fn lengths_in_millimetres_typed_as_metres_warn() {
    let w = robot_edit_warnings(&[("wheel_radius = ", "wheel_radius = 60.0")], 0.01);
    let m = messages(&w, "robot.wheel_radius");
    assert_eq!(m.len(), 1, "{w:?}");
    assert!(m[0].contains("millimetres"), "{}", m[0]);
    let w = robot_edit_warnings(
        &[
            ("contact_radius_inner = ", "contact_radius = 191.5"),
            ("contact_radius_outer = ", ""),
        ],
        0.01,
    );
    assert_eq!(messages(&w, "robot.contact_radius").len(), 1, "{w:?}");
    // A large but plausible robot does not warn.
    let w = robot_edit_warnings(&[("wheel_radius = ", "wheel_radius = 0.4")], 0.01);
    assert!(messages(&w, "robot.wheel_radius").is_empty(), "{w:?}");
    let w = robot_edit_warnings(&[], 0.01);
    assert!(w.is_empty(), "{w:?}");
}

#[test]
fn sample_time_longer_than_the_slow_time_constant_warns() {
    // The paper's robot: M / D = 3.2777 / 145.2467 = 0.02257 s (x, y), 0.2332 / 10.653 =
    // 0.02189 s (theta): 10 ms is below both, 25 ms above both (the theta axis is named, the
    // shorter), 22 ms between them (theta only).
    let model = omnipbc_core::Model::new(omnipbc_core::RobotParams::<f64>::paper()).unwrap();
    let (m, d) = (model.mass_diag(), model.damping_diag());
    let tau_theta = m.z / d.z;
    let tau_x = m.x / d.x;
    assert!(tau_theta < 0.022 && 0.022 < tau_x, "{tau_theta} {tau_x}");
    for (ts, warns) in [(0.01, false), (0.022, true), (0.025, true), (0.021, false)] {
        let w = robot_edit_warnings(&[], ts);
        let m = messages(&w, "controller.sample_time");
        let slow: Vec<&String> = m
            .iter()
            .filter(|m| m.contains("slow time constant"))
            .collect();
        assert_eq!(!slow.is_empty(), warns, "{ts}: {w:?}");
        if warns {
            assert!(slow[0].contains("theta axis"), "{}", slow[0]);
        }
    }
}

#[test]
fn scale_mode_applies_the_command_scaled_and_clamp_mode_each_wheel_clamped() {
    // The paper's circle at 12 V, where the command exceeds the limit most of the time: the
    // voltages that reach the motors are, row by row, the command times
    // min(1, 12 / max_i |u_i|) (scale) or the command clamped per wheel (clamp).
    for (file, scale) in [
        ("scenarios/paper-circle-12v-scale.toml", true),
        ("scenarios/paper-circle-12v-clamp.toml", false),
    ] {
        let (s, _) = Scenario::load(&repo().join(file)).expect("loads");
        let run = report::run(&s);
        let mut saturated = 0;
        for rec in &run.records {
            let c = rec.command.u;
            let peak = c.amax();
            let expected = if scale {
                c * (12.0 / peak).min(1.0)
            } else {
                c.map(|v| v.clamp(-12.0, 12.0))
            };
            assert!((rec.u - expected).amax() < 1e-12, "{file} at {}", rec.t);
            if peak > 12.0 {
                saturated += 1;
            }
        }
        assert!(saturated > run.records.len() / 2, "{file}: {saturated}");
    }
}
