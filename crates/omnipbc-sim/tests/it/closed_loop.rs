//! The simulated closed loop against closed-form solutions, eq. (12), and the sampled-data
//! loop's order of operations.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use nalgebra::{DMatrix, SVector, Vector3};
use omnipbc_core::{ControlOutput, Controller, Measurement, RefSample, Trajectory};
use omnipbc_sim::ode::{rk4_step, Dopri5};
use omnipbc_sim::plant::Plant;
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::sim::{IdealSensor, Integrator, SimConfig, Simulator, Timing, VoltageLimit};

/// The paper's scenario with a continuous-time controller (sample_time = 0).
fn paper_continuous(duration: f64, plant_table: &str) -> Scenario {
    let text = format!(
        r#"
name = "continuous"
duration = {duration}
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
gear_ratio = 185.7
[trajectory]
kind = "circle"
radius = 0.8
period = 30.0
[trajectory.heading]
kind = "ramp"
start = 10.0
rate = 0.32
[controller]
kind = "passivity"
kp = [20.0, 20.0, 20.0]
sample_time = 0.0
[plant]
{plant_table}
"#
    );
    Scenario::parse(&text, "inline").expect("valid").0
}

/// Over the first 10 s theta stays 0, C = 0, and the error obeys the linear ODE
/// M e'' + D e' + K_p e = 0 with e(0) = 0, e'(0) = -q_d'(0) = [0, -0.8 pi / 15, 0]. Its
/// solution on the y axis is e_y(t) = e0' (exp(s1 t) - exp(s2 t)) / (s1 - s2), with s1, s2 the
/// roots of m s^2 + d s + k (computed here from the quadratic formula).
#[test]
fn error_matches_the_closed_form_over_the_first_10_s() {
    let s = paper_continuous(10.0, "integrator = \"rk4\"\nstep = 0.0005");
    let run = report::run(&s);
    assert!(run.failure.is_none());
    let (m, d, k) = (run.model.mass_diag().y, run.model.damping_diag().y, 20.0);
    let disc = (d * d - 4.0 * m * k).sqrt();
    let (s1, s2) = ((-d + disc) / (2.0 * m), (-d - disc) / (2.0 * m));
    let e0 = -0.8 * std::f64::consts::PI / 15.0;
    let mut worst: f64 = 0.0;
    for r in &run.records {
        let ey = e0 * ((s1 * r.t).exp() - (s2 * r.t).exp()) / (s1 - s2);
        let e = r.q - r.reference.q;
        worst = worst.max((e.y - ey).abs()).max(e.x.abs()).max(e.z.abs());
    }
    assert!(
        worst < 1e-9,
        "max deviation from the closed form {worst:e} m"
    );
    // The error is the few millimetres the slow pole lets decay over seconds.
    let peak = run
        .records
        .iter()
        .map(|r| (r.q.y - r.reference.q.y).abs())
        .fold(0.0, f64::max);
    assert!(peak > 3e-3 && peak < 4e-3, "peak {peak}");
}

/// Eq. (12): dV/dt computed from its definition with the plant's true e'' equals -e'^T D e'
/// at every sample, and V never increases between reference breakpoints (here t = 10 s).
#[test]
fn lyapunov_identity_and_monotone_energy() {
    let s = paper_continuous(30.0, "integrator = \"dopri5\"\nrtol = 1e-10\natol = 1e-13");
    let run = report::run(&s);
    assert!(run.failure.is_none());
    let m = run.model.mass_diag();
    let d = run.model.damping_diag();
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let mut prev: Option<(f64, f64)> = None;
    for r in &run.records {
        let e = r.q - r.reference.q;
        let ed = r.q_dot - r.reference.q_dot;
        let edd = r.q_ddot - r.reference.q_ddot;
        let direct = ed.dot(&m.component_mul(&edd)) + e.dot(&kp.component_mul(&ed));
        let identity = -ed.dot(&d.component_mul(&ed));
        let scale =
            ed.dot(&m.component_mul(&edd)).abs() + e.dot(&kp.component_mul(&ed)).abs() + 1e-300;
        assert!(
            (direct - identity).abs() <= 1e-10 * scale,
            "t = {}: {direct} vs {identity}",
            r.t
        );
        let v = 0.5 * ed.dot(&m.component_mul(&ed)) + 0.5 * e.dot(&kp.component_mul(&e));
        if let Some((tp, vp)) = prev {
            let crosses_breakpoint = tp < 10.0 && r.t >= 10.0;
            if !crosses_breakpoint {
                assert!(
                    v <= vp * (1.0 + 1e-9) + 1e-18,
                    "V rose from {vp:e} to {v:e} on [{tp}, {}]",
                    r.t
                );
            }
        }
        prev = Some((r.t, v));
    }
    // The report's own check agrees.
    let check = run.metrics().stability.unwrap();
    assert!(check.identity_holds, "{check:?}");
}

/// The poles from M, D and K_p equal the eigenvalues of the first-order error system
/// [[0, I], [-M^-1 K_p, -M^-1 D]] (computed by nalgebra's Schur decomposition).
#[test]
fn poles_match_the_state_matrix_eigenvalues() {
    let s = paper_continuous(1.0, "integrator = \"rk4\"");
    let model = omnipbc_core::Model::new(s.robot).unwrap();
    let kp = Vector3::new(20.0, 35.0, 5.0);
    let kd = Vector3::zeros();
    let mut a = DMatrix::<f64>::zeros(6, 6);
    for i in 0..3 {
        a[(i, i + 3)] = 1.0;
        a[(i + 3, i)] = -kp[i] / model.mass_diag()[i];
        a[(i + 3, i + 3)] = -model.damping_diag()[i] / model.mass_diag()[i];
    }
    let mut eig: Vec<f64> = a.complex_eigenvalues().iter().map(|c| c.re).collect();
    let mut ours: Vec<f64> = model
        .closed_loop_poles(&kp, &kd)
        .iter()
        .flat_map(|p| [p.slow.re, p.fast.re])
        .collect();
    eig.sort_by(f64::total_cmp);
    ours.sort_by(f64::total_cmp);
    for (x, y) in eig.iter().zip(&ours) {
        assert!(
            (x - y).abs() < 1e-8 * x.abs().max(1.0),
            "{eig:?} vs {ours:?}"
        );
    }
}

type S2 = SVector<f64, 2>;

fn oscillator(_t: f64, x: &S2) -> S2 {
    S2::new(x[1], -x[0])
}

/// RK4's global error falls 16-fold when the step halves (fourth order), on x'' = -x.
#[test]
fn rk4_is_fourth_order() {
    let err = |n: usize| {
        let h = 2.0 / n as f64;
        let mut x = S2::new(1.0, 0.0);
        let mut f = oscillator;
        for i in 0..n {
            x = rk4_step(&mut f, i as f64 * h, &x, h);
        }
        ((x[0] - 2f64.cos()).powi(2) + (x[1] + 2f64.sin()).powi(2)).sqrt()
    };
    let (e1, e2, e3) = (err(20), err(40), err(80));
    for (a, b) in [(e1, e2), (e2, e3)] {
        let order = (a / b).log2();
        assert!((order - 4.0).abs() < 0.15, "observed order {order}");
    }
}

/// Dormand-Prince meets its tolerance on x'' = -x over 10 s, and a tighter tolerance gives a
/// smaller error.
#[test]
fn dopri5_meets_its_tolerance() {
    let mut errs = Vec::new();
    for tol in [1e-6, 1e-9] {
        let mut d = Dopri5::new(tol, tol * 1e-2, 1.0);
        let mut f = oscillator;
        let x = d.integrate(&mut f, 0.0, &S2::new(1.0, 0.0), 10.0).unwrap();
        let e = ((x[0] - 10f64.cos()).powi(2) + (x[1] + 10f64.sin()).powi(2)).sqrt();
        assert!(e < 10.0 * tol, "tol {tol}: error {e}");
        errs.push(e);
    }
    assert!(errs[1] < errs[0] * 1e-2);
}

/// A plant x' = u (per axis) and a controller that outputs the sample index: the loop must
/// measure at t_k, hold u_k on [t_k, t_k+1) and record row k with the state at t_k, so that
/// x(t_k) = T_s (0 + 1 + ... + (k-1)) = T_s k (k - 1) / 2 exactly as RK4 integrates constants.
pub(crate) struct Integrator3;
impl Plant for Integrator3 {
    type State = SVector<f64, 3>;
    type Mode = ();
    fn initial_state(&self, q0: &Vector3<f64>, _: &Vector3<f64>) -> Self::State {
        *q0
    }
    fn mode(&self, _: &Self::State) {}
    fn derivative(&self, _: f64, _: &Self::State, _: (), u: &Vector3<f64>) -> Self::State {
        *u
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        *x
    }
    fn velocity(&self, _: &Self::State) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn acceleration(&self, _: f64, _: &Self::State, _: (), _: &Vector3<f64>) -> Vector3<f64> {
        Vector3::zeros()
    }
}

pub(crate) struct Counter {
    pub(crate) calls: Vec<(f64, f64)>,
}
impl Controller<f64> for Counter {
    fn update(&mut self, m: &Measurement<f64>, _r: &RefSample<f64>) -> ControlOutput<f64> {
        let k = self.calls.len() as f64;
        self.calls.push((m.t, m.q.x));
        let u = Vector3::new(k, 0.0, 0.0);
        ControlOutput {
            u,
            u_ff_acc: u,
            u_ff_vel: Vector3::zeros(),
            u_shaping: Vector3::zeros(),
            u_damping: Vector3::zeros(),
        }
    }
}

pub(crate) struct Still;
impl Trajectory<f64> for Still {
    fn sample(&self, _t: f64) -> RefSample<f64> {
        RefSample {
            q: Vector3::zeros(),
            q_dot: Vector3::zeros(),
            q_ddot: Vector3::zeros(),
        }
    }
}

#[test]
fn sampled_loop_order_zero_order_hold() {
    let ts = 0.01;
    let cfg = SimConfig {
        duration: 0.2,
        timing: Timing::sampled(ts),
        integrator: Integrator::Rk4 { step: 0.0025 },
        max_distance: 1e9,
        max_speed: 1e9,
    };
    let mut c = Counter { calls: Vec::new() };
    let out = Simulator {
        plant: &Integrator3,
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::clamp(Some(5.5)),
        config: cfg,
    }
    .run(&mut c, &Still, &Vector3::zeros(), &Vector3::zeros());
    assert_eq!(out.records.len(), 21);
    assert_eq!(c.calls.len(), 21, "one controller call per sample");
    let mut applied_sum = 0.0;
    for (k, r) in out.records.iter().enumerate() {
        let kf = k as f64;
        assert_eq!(r.t, kf * ts, "t_k = k T_s");
        assert_eq!(c.calls[k].0, r.t, "measured at t_k");
        assert_eq!(c.calls[k].1, r.q.x, "the measurement is the state at t_k");
        assert!(
            (r.q.x - ts * applied_sum).abs() < 1e-12,
            "k = {k}: x = {} vs {}",
            r.q.x,
            ts * applied_sum
        );
        // The limit clamps what is applied and recorded, not the command.
        assert_eq!(r.u.x, kf.min(5.5));
        assert_eq!(r.command.u.x, kf);
        applied_sum += kf.min(5.5);
    }
}

/// Issue 18, item 6: a trajectory whose `next_breakpoint(t)` returns `t` itself (breaking
/// the trait's "strictly after t" rule) made the continuous-time loop integrate to `t`
/// forever. The run now stops with a failure that names the rule, at the first instant.
#[test]
fn issue18_breakpoint_not_after_t_fails_instead_of_hanging() {
    struct StuckBreakpoint;
    impl Trajectory<f64> for StuckBreakpoint {
        fn sample(&self, _t: f64) -> RefSample<f64> {
            RefSample {
                q: Vector3::zeros(),
                q_dot: Vector3::zeros(),
                q_ddot: Vector3::zeros(),
            }
        }
        fn next_breakpoint(&self, t: f64) -> Option<f64> {
            Some(t) // not strictly after t
        }
    }
    let model = omnipbc_core::Model::new(omnipbc_core::RobotParams::paper()).unwrap();
    let mut ctrl = omnipbc_core::EnergyShaping::passivity(model, Vector3::new(20.0, 20.0, 20.0));
    let cfg = SimConfig {
        duration: 1.0,
        timing: Timing::Continuous {
            output_interval: 0.01,
        },
        integrator: Integrator::Rk4 { step: 0.001 },
        max_distance: 1e3,
        max_speed: 1e3,
    };
    let out = Simulator {
        plant: &omnipbc_sim::plant::NominalPlant { model },
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::clamp(None),
        config: cfg,
    }
    .run(
        &mut ctrl,
        &StuckBreakpoint,
        &Vector3::new(0.1, 0.0, 0.0),
        &Vector3::zeros(),
    );
    let f = out
        .failure
        .expect("a failure, not a hang nor a complete run");
    assert_eq!(f.t, 0.0);
    assert!(f.cause.contains("strictly after t"), "{}", f.cause);
    assert_eq!(out.records.len(), 1);
}
