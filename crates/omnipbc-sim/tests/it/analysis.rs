//! Poles, the design sheet and the damping analysis (Remark 1) against closed forms and a
//! simulated step response.

use nalgebra::Vector3;
use omnipbc_core::{BackEmf, Model, RobotParams};
use omnipbc_sim::analysis::*;
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn damping_ratio_target_gives_the_target_zeta() {
    let (m, d, kp) = (8.0, 4.0, 20.0);
    let a = design_axis(m, d, kp, 0.0, Target::DampingRatio(0.7));
    let Verdict::Inject { kd } = a.verdict else {
        panic!("expected an injection, got {:?}", a.verdict)
    };
    // zeta = (d + kd) / (2 sqrt(kp m)) solved by hand.
    assert!(close(kd, 0.7 * 2.0 * (kp * m).sqrt() - d, 1e-12));
    assert!(close(a.poles_designed.damping_ratio, 0.7, 1e-12));
    // Enough damping: no injection.
    let b = design_axis(m, 100.0, kp, 0.0, Target::DampingRatio(1.0));
    assert_eq!(b.verdict, Verdict::Enough);
}

#[test]
fn settling_time_target_branches() {
    // Underdamped robot, reachable target: t_s* with sigma* < omega_n.
    let (m, kp) = (2.0, 50.0); // omega_n = 5
    let sigma = 2.0;
    let ts = SETTLING_FRACTION.ln().abs() / sigma;
    let a = design_axis(m, 1.0, kp, 0.0, Target::SettlingTime(ts));
    assert_eq!(
        a.verdict,
        Verdict::Inject {
            kd: 2.0 * m * sigma - 1.0
        }
    );
    // The complex pair then has real part -sigma*.
    assert!(close(a.poles_designed.slow.re, -sigma, 1e-12));
    assert!(close(a.settling_time_designed_s, ts, 1e-12));
    // Too much damping: with c = 100, the slow root of 2 s^2 + 100 s + 50 is about -0.5,
    // so K_d cannot help; the K_p that puts a root at -2 solves 2*4 - 200 + k = 0.
    let b = design_axis(m, 100.0, kp, 0.0, Target::SettlingTime(ts));
    assert_eq!(b.verdict, Verdict::RaiseKp { kp: 192.0, kd: 0.0 });
    assert!(close(b.poles_designed.slow.re, -sigma, 1e-9));
    // Faster than omega_n with little damping: critical damping at sigma*.
    let ts_fast = SETTLING_FRACTION.ln().abs() / 8.0;
    let c = design_axis(m, 1.0, kp, 0.0, Target::SettlingTime(ts_fast));
    assert_eq!(
        c.verdict,
        Verdict::RaiseKp {
            kp: 128.0,
            kd: 31.0
        }
    );
    assert!(close(c.poles_designed.damping_ratio, 1.0, 1e-12));
}

/// The paper's robot (n = 185.7): D = diag(144.4, 144.4, 10.6) as printed (with
/// k_b = 330 rpm/V, see `omnipbc model`), and with K_p = 20 I the loop is overdamped, so
/// energy shaping alone meets zeta >= 1: "the damping injection is unnecessary".
#[test]
fn paper_robot_needs_no_damping_injection() {
    let p = with_back_emf(
        &RobotParams::paper(),
        BackEmf::SpeedConstantRpmPerVolt(330.0),
    )
    .expect("330 rpm/V is valid");
    let model = Model::new(p).expect("paper parameters");
    let d = model.damping_diag();
    assert!(
        (d.x - 144.4).abs() < 0.05 && (d.z - 10.6).abs() < 0.05,
        "{d:?}"
    );
    let sheet = design(&model, &[20.0; 3], &[0.0; 3], Target::DampingRatio(1.0));
    for a in &sheet {
        assert_eq!(a.verdict, Verdict::Enough);
    }
}

fn step_scenario(n: f64, kd: [f64; 3], pose: [f64; 3]) -> Scenario {
    let text = format!(
        r#"
name = "kd-check"
duration = 6.0
[robot]
mass = 33.0
inertia = 1.35
wheel_radius = 0.06
contact_radius_inner = 0.147
contact_radius_outer = 0.236
[robot.motor]
rotor_inertia = 3.15e-5
viscous_friction = 1.04e-4
torque_constant = 0.0292
speed_constant = 328.0
armature_resistance = 0.61
gear_ratio = {n}
[trajectory]
kind = "hold"
pose = [0.0, 0.0, 0.0]
[controller]
kind = "pd-plus"
kp = [20.0, 20.0, 20.0]
kd = [{}, {}, {}]
sample_time = 0.0
[plant]
step = 0.0005
[initial]
pose = [{}, {}, {}]
"#,
        kd[0], kd[1], kd[2], pose[0], pose[1], pose[2]
    );
    Scenario::parse(&text, "kd-check.toml").expect("valid").0
}

/// The recommended K_d, simulated: from rest at an offset, the first overshoot of the
/// error gives the damping ratio `zeta = -ln(OS) / sqrt(pi^2 + ln(OS)^2)` (the standard
/// second-order step response), which must equal the target.
#[test]
fn recommended_kd_achieves_the_target_in_simulation() {
    let n = 5.0; // a nearly direct drive: zeta about 0.15 without injection
    let p = with_drive(&RobotParams::paper(), n, 0.06).expect("valid");
    let model = Model::new(p).expect("valid");
    let target = 0.5;
    let sheet = design(&model, &[20.0; 3], &[0.0; 3], Target::DampingRatio(target));
    let kd: [f64; 3] = core::array::from_fn(|i| match sheet[i].verdict {
        Verdict::Inject { kd } => kd,
        v => panic!("axis {i}: expected an injection, got {v:?}"),
    });
    for (axis, pose) in [(0usize, [0.1, 0.0, 0.0]), (2, [0.0, 0.0, 0.2])] {
        let run = report::run(&step_scenario(n, kd, pose));
        assert!(run.failure.is_none());
        let e0 = pose[axis];
        let peak = run
            .records
            .iter()
            .map(|r| r.q[axis] / e0)
            .fold(f64::INFINITY, f64::min);
        let os = -peak;
        assert!(os > 0.0, "axis {axis}: no overshoot");
        let zeta = -os.ln() / (core::f64::consts::PI.powi(2) + os.ln().powi(2)).sqrt();
        assert!(
            (zeta - target).abs() < 2e-4,
            "axis {}: simulated zeta {zeta}, target {target}",
            AXES[axis]
        );
    }
}

/// Remark 1: D = n R_a / (r k_t) (b_0 + k_t k_b / R_a) diag(3/2, 3/2, 3 L_0^2), and the
/// crossing zeta_x = 1 solves the cubic a^2 n^3 - 4 K_p zeta^2 (c_1 n^2 + c_0) = 0 with
/// a = (3/2)(b_0 R_a / k_t + k_b) / r, c_1 = (3/2) I_0 R_a / (r k_t), c_0 = m r R_a / k_t.
#[test]
fn damping_against_remark_1_and_the_crossing_cubic() {
    let p = RobotParams::<f64>::paper();
    let mo = p.motor();
    let kb = mo.back_emf().volt_second_per_rad();
    let l0 = p.contact().mean();
    for (n, r) in [(185.7, 0.06), (10.0, 0.06), (50.0, 0.1), (400.0, 0.03)] {
        let pt = damping_point(&p, &[20.0; 3], n, r, 1.0).expect("valid");
        let k = n * mo.armature_resistance() / (r * mo.torque_constant())
            * (mo.viscous_friction() + mo.torque_constant() * kb / mo.armature_resistance());
        assert!(close(pt.d[0], 1.5 * k, 1e-12));
        assert!(close(pt.d[2], 3.0 * l0 * l0 * k, 1e-12));
    }
    let kp = 20.0;
    let r = p.wheel_radius();
    let ra_kt = mo.armature_resistance() / mo.torque_constant();
    let a = 1.5 * (mo.viscous_friction() * ra_kt + kb) / r;
    let c1 = 1.5 * mo.rotor_inertia() * ra_kt / r;
    let c0 = p.mass() * r * ra_kt;
    let n_star = damping_crossing(&p, &[kp; 3], 0, 1.0, true, 1.0, 185.7).expect("crosses");
    let cubic = a * a * n_star.powi(3) - 4.0 * kp * (c1 * n_star * n_star + c0);
    assert!(
        cubic.abs() < 1e-9 * 4.0 * kp * c0,
        "cubic residual {cubic} at n = {n_star}"
    );
    let below = damping_point(&p, &[kp; 3], 0.99 * n_star, r, 1.0).expect("valid");
    let above = damping_point(&p, &[kp; 3], 1.01 * n_star, r, 1.0).expect("valid");
    assert!(below.damping_ratio[0] < 1.0 && above.damping_ratio[0] > 1.0);
    // Against r at the paper's n: zeta falls with r, so it crosses 1 at a larger r.
    let r_star = damping_crossing(&p, &[kp; 3], 0, 1.0, false, 0.01, 5.0).expect("crosses in r");
    assert!(r_star > r);
}

#[test]
fn motion_limits_are_the_extremes_over_directions_of_b_inverse() {
    // Independently: for each body direction psi, the voltages B^-1 (D v e_psi) of a
    // unit speed (and B^-1 M a e_psi of a unit acceleration from rest) from the core's
    // B^-1; the speed at the limit is U / max_i |u_i|. Its minimum over psi is the "any
    // direction" closed form, its maximum the "best direction" one.
    let model = Model::new(RobotParams::<f64>::paper()).expect("paper");
    let u_max = 12.0;
    let lim = motion_limits(&model, u_max);
    let b_inv = model.input_inverse(0.0);
    let (m, d) = (model.mass_diag(), model.damping_diag());
    let (mut v_lo, mut v_hi, mut a_lo, mut a_hi) = (f64::MAX, 0.0f64, f64::MAX, 0.0f64);
    let n = 36_000;
    for k in 0..n {
        let psi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        let e = Vector3::new(psi.cos(), psi.sin(), 0.0);
        let v = u_max / (b_inv * e.component_mul(&d)).amax();
        let a = u_max / (b_inv * e.component_mul(&m)).amax();
        (v_lo, v_hi) = (v_lo.min(v), v_hi.max(v));
        (a_lo, a_hi) = (a_lo.min(a), a_hi.max(a));
    }
    // The grid has 0 and 30 degrees on it: the extremes are met to rounding.
    assert!(close(v_lo, lim.speed_any_direction, 1e-12), "{v_lo}");
    assert!(close(v_hi, lim.speed_best_direction, 1e-12), "{v_hi}");
    assert!(close(a_lo, lim.acceleration_any_direction, 1e-12), "{a_lo}");
    assert!(
        close(a_hi, lim.acceleration_best_direction, 1e-12),
        "{a_hi}"
    );
    let z = Vector3::new(0.0, 0.0, 1.0);
    let w = u_max / (b_inv * z.component_mul(&d)).amax();
    let al = u_max / (b_inv * z.component_mul(&m)).amax();
    assert!(close(w, lim.angular_rate, 1e-12), "{w}");
    assert!(close(al, lim.angular_acceleration, 1e-12), "{al}");
    // And eq. (5) itself: with u = U on every wheel, the plant is at rest in acceleration
    // exactly at the rotation rate of the closed form.
    let u = Vector3::repeat(u_max);
    let q_dot = Vector3::new(0.0, 0.0, lim.angular_rate);
    let acc = model.acceleration(&Vector3::zeros(), &q_dot, &u);
    assert!(acc.norm() < 1e-9, "{acc}");
}
