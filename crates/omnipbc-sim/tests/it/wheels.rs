//! The per-wheel plant: reduction to eq. (5), energy balance, contact switching.

use nalgebra::Vector3;
use omnipbc_core::{
    BackEmf, ContactRadius, ControlOutput, Controller, Measurement, Model, MotorParams, MotorSpec,
    RefSample, RobotParams,
};
use omnipbc_core::{Heading, Path, Reference};
use omnipbc_sim::plant::Plant;
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::sim::{self, IdealSensor, Integrator, SimConfig, Timing, VoltageLimit};
use omnipbc_sim::wheels::{
    Backlash, Contact, ContactMode, CoulombFriction, Disturbance, WheelFriction, WheelsMode,
    WheelsOptions, WheelsPlant,
};
use proptest::prelude::*;

const NOMINAL: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

// The paper's "Simulations" parameters.
pub(crate) const M: f64 = 33.0;
pub(crate) const IV: f64 = 1.35;
pub(crate) const R: f64 = 0.06;
pub(crate) const D_IN: f64 = 0.147;
pub(crate) const D_OUT: f64 = 0.236;
pub(crate) const I0: f64 = 3.15e-5;
pub(crate) const KT: f64 = 0.0292;
pub(crate) const KN: f64 = 328.0;
pub(crate) const N: f64 = 185.7;
pub(crate) const B0: f64 = 1.04e-4;
pub(crate) const RA: f64 = 0.61;

/// The paper's parameters (Table 1), shared by the per-wheel plant's test modules.
pub(crate) fn params() -> RobotParams<f64> {
    RobotParams::new(
        M,
        IV,
        R,
        ContactRadius::Dual {
            inner: D_IN,
            outer: D_OUT,
        },
        MotorParams::new(MotorSpec {
            rotor_inertia: I0,
            viscous_friction: B0,
            torque_constant: KT,
            back_emf: BackEmf::SpeedConstantRpmPerVolt(KN),
            armature_resistance: RA,
            gear_ratio: N,
        })
        .expect("the paper's motor is valid"),
    )
    .expect("the paper's parameters are valid")
}

/// Table 1, computed here from the parameters.
pub(crate) fn betas() -> (f64, f64, f64) {
    let kb = 60.0 / (2.0 * std::f64::consts::PI * KN);
    let beta0 = N * N * I0 / (R * R);
    let beta1 = N * N / (R * R) * (B0 + KT * kb / RA);
    let beta2 = N * KT / (R * RA);
    (beta0, beta1, beta2)
}

fn switched(phase: [f64; 3]) -> Contact {
    Contact::Switched {
        inner: D_IN,
        outer: D_OUT,
        switch_angle: std::f64::consts::PI,
        phase,
    }
}

fn wheels(contact: Contact) -> WheelsPlant {
    let model = Model::new(params()).expect("valid");
    WheelsPlant::new(model, contact, WheelsOptions::default())
}

fn state(q: [f64; 3], q_dot: [f64; 3]) -> <WheelsPlant as Plant>::State {
    let mut x = <WheelsPlant as Plant>::State::zeros();
    for i in 0..3 {
        x[i] = q[i];
        x[3 + i] = q_dot[i];
    }
    x
}

/// The body velocity V = R^T q' and its derivative V' = R^T q'' + (R^T)' q' (eq. 2), from the
/// state's q' and the plant's q''.
fn body_rates(
    theta: f64,
    q_dot: [f64; 3],
    dx: &<WheelsPlant as Plant>::State,
) -> ([f64; 3], [f64; 3]) {
    let (s, c) = theta.sin_cos();
    let [xd, yd, wd] = q_dot;
    let vb = [c * xd + s * yd, -s * xd + c * yd, wd];
    let vb_dot = [
        c * dx[3] + s * dx[4] + wd * (-s * xd + c * yd),
        -s * dx[3] + c * dx[4] + wd * (-c * xd - s * yd),
        dx[5],
    ];
    (vb, vb_dot)
}

proptest! {
    /// With all L_i = L_0 the per-wheel acceleration is eq. (5)'s, for any state and input.
    #[test]
    fn average_contact_derivative_is_eq5(
        theta in -10.0..10.0f64, xd in -2.0..2.0f64, yd in -2.0..2.0f64, wd in -3.0..3.0f64,
        u1 in -30.0..30.0f64, u2 in -30.0..30.0f64, u3 in -30.0..30.0f64,
    ) {
        let plant = wheels(Contact::Average);
        let model = *plant.model();
        let x = state([0.3, -0.2, theta], [xd, yd, wd]);
        let u = Vector3::new(u1, u2, u3);
        let a = plant.acceleration(0.0, &x, ContactMode(0).into(), &u);
        let q = Vector3::new(0.3, -0.2, theta);
        let b = model.acceleration(&q, &Vector3::new(xd, yd, wd), &u);
        let scale = 1.0 + b.amax();
        prop_assert!((a - b).amax() <= 1e-12 * scale, "wheels {a:?} vs eq. (5) {b:?}");
    }

    /// d/dt of the kinetic energy (body + rotors) equals beta2 u.v - beta1 |v|^2 (+ the
    /// disturbance's power), to round-off, in every contact mode. The kinetic energy and
    /// the rim speeds are computed here from the wheel geometry (drive directions at
    /// 120, 240 and 0 degrees, contact radius L_i), not from the plant's matrices.
    #[test]
    fn energy_balance_to_round_off(
        theta in -10.0..10.0f64, xd in -2.0..2.0f64, yd in -2.0..2.0f64, wd in -3.0..3.0f64,
        u1 in -30.0..30.0f64, u2 in -30.0..30.0f64, u3 in -30.0..30.0f64,
        mode in 0u8..8, fx in -20.0..20.0f64, fy in -20.0..20.0f64, tz in -5.0..5.0f64,
    ) {
        let (beta0, beta1, beta2) = betas();
        let model = Model::new(params()).expect("valid");
        let dist = Disturbance { force: [fx, fy], torque: tz, start: 0.0 };
        let plant = WheelsPlant::new(
            model,
            switched([0.0; 3]),
            WheelsOptions { disturbance: Some(dist), ..Default::default() },
        );
        let mode = ContactMode(mode);
        let x = state([0.1, 0.2, theta], [xd, yd, wd]);
        let u = Vector3::new(u1, u2, u3);
        let dx = plant.derivative(0.0, &x, mode.into(), &u);
        let (vb, vb_dot) = body_rates(theta, [xd, yd, wd], &dx);
        let dirs = [120.0f64, 240.0, 0.0].map(f64::to_radians);
        let mut de_dt = M * (vb[0] * vb_dot[0] + vb[1] * vb_dot[1]) + IV * vb[2] * vb_dot[2];
        let mut power = fx * xd + fy * yd + tz * wd;
        let mut scale = power.abs();
        for i in 0..3 {
            let l = if mode.outer(i) { D_OUT } else { D_IN };
            let (sd, cd) = dirs[i].sin_cos();
            let v = cd * vb[0] + sd * vb[1] + l * vb[2];
            let v_dot = cd * vb_dot[0] + sd * vb_dot[1] + l * vb_dot[2];
            de_dt += beta0 * v * v_dot;
            power += beta2 * u[i] * v - beta1 * v * v;
            scale += (beta2 * u[i] * v).abs() + beta1 * v * v;
            // The wheel angle integrates the rim speed.
            prop_assert!((dx[6 + i] - v / R).abs() <= 1e-12 * (1.0 + (v / R).abs()));
        }
        prop_assert!((de_dt - power).abs() <= 1e-12 * scale, "dE/dt {de_dt} vs power {power}");
    }
}

/// The whole paper run on the wheels plant with contact = "average" equals the run on the
/// nominal plant (eq. 5) to 1e-12, row by row.
#[test]
fn average_wheels_run_equals_nominal_run() {
    let (nominal, _) = Scenario::parse(NOMINAL, "nominal").expect("valid");
    let text = NOMINAL.replace(
        "model = \"nominal\"",
        "model = \"wheels\"\ncontact = \"average\"",
    );
    let (wheels, _) = Scenario::parse(&text, "wheels").expect("valid");
    let a = report::run(&nominal);
    let b = report::run(&wheels);
    assert!(a.failure.is_none() && b.failure.is_none());
    assert_eq!(a.records.len(), 3001);
    assert_eq!(a.records.len(), b.records.len());
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.records.iter().zip(&b.records) {
        worst = worst
            .max((ra.q - rb.q).amax())
            .max((ra.q_dot - rb.q_dot).amax())
            .max((ra.u - rb.u).amax() / 10.0);
    }
    eprintln!("wheels (average) vs nominal: largest difference {worst:e}");
    assert!(worst <= 1e-12, "largest difference {worst:e}");
    assert!(b.event_times.is_empty());
}

/// A constant voltage per wheel, whatever the measurement.
struct Constant(Vector3<f64>);

impl Controller<f64> for Constant {
    fn update(&mut self, _m: &Measurement<f64>, _r: &RefSample<f64>) -> ControlOutput<f64> {
        let u = self.0;
        let z = Vector3::zeros();
        ControlOutput {
            u,
            u_ff_acc: z,
            u_ff_vel: z,
            u_shaping: u,
            u_damping: z,
        }
    }
}

fn open_loop_events(plant: &WheelsPlant, u0: f64, duration: f64, step: f64) -> Vec<f64> {
    let o = open_loop(plant, Vector3::repeat(u0), duration, step);
    o.events.iter().map(|e| e.t).collect()
}

fn open_loop(
    plant: &WheelsPlant,
    u: Vector3<f64>,
    duration: f64,
    step: f64,
) -> sim::Outcome<WheelsMode> {
    let reference = Reference {
        path: Path::Hold {
            pose: [0.0, 0.0, 0.0],
        },
        heading: Heading::Constant { value: 0.0 },
    };
    let cfg = SimConfig {
        duration,
        timing: Timing::sampled(0.01),
        integrator: Integrator::Rk4 { step },
        max_distance: 1e4,
        max_speed: 1e3,
    };
    let o = sim::Simulator {
        plant,
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::default(),
        config: cfg,
    }
    .run(
        &mut Constant(u),
        &reference,
        &Vector3::zeros(),
        &Vector3::zeros(),
    );
    assert!(o.failure.is_none());
    o
}

/// Pure rotation under equal voltages, every wheel in the same mode: the heading rate obeys
/// (I_v + 3 beta0 L^2) w' + 3 beta1 L^2 w = 3 beta2 L u0 with L alternating between D_in and
/// D_out each time phi = L theta / r crosses a multiple of pi. Closed form per segment,
/// switch instants by an independent bisection on it.
fn closed_form_switches(u0: f64, duration: f64) -> Vec<f64> {
    let (beta0, beta1, beta2) = betas();
    let alpha = std::f64::consts::PI;
    let (mut t, mut w) = (0.0f64, 0.0f64);
    let mut out = Vec::new();
    for j in 0.. {
        let l = if j % 2 == 0 { D_IN } else { D_OUT };
        let inertia = IV + 3.0 * beta0 * l * l;
        let damping = 3.0 * beta1 * l * l;
        let w_inf = 3.0 * beta2 * l * u0 / damping;
        let tau = inertia / damping;
        // phi gained after s seconds in this segment.
        let gain = |s: f64| l / R * (w_inf * s + (w - w_inf) * tau * (1.0 - (-s / tau).exp()));
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        while gain(hi) < alpha {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if gain(mid) < alpha {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let s = 0.5 * (lo + hi);
        if t + s > duration {
            break;
        }
        t += s;
        w = w_inf + (w - w_inf) * (-s / tau).exp();
        out.push(t);
    }
    out
}

#[test]
fn switch_instants_agree_with_independent_bisection() {
    let plant = wheels(switched([0.0; 3]));
    let exact = closed_form_switches(12.0, 8.0);
    assert!(exact.len() >= 4, "{exact:?}");
    let mut errors = Vec::new();
    for step in [2e-3, 1e-3, 5e-4] {
        let got = open_loop_events(&plant, 12.0, 8.0, step);
        assert_eq!(got.len(), exact.len(), "step {step}: {got:?} vs {exact:?}");
        let err = got
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        errors.push(err);
    }
    eprintln!(
        "switch instants vs closed form at h = 2, 1, 0.5 ms: {errors:?} ({} switches)",
        exact.len()
    );
    // At every step the instants agree with the closed form to the order of the event
    // tolerance (1e-12 s: measured 1.3e-13, 1.7e-12, 4.2e-12 s), not to the integrator's
    // error: the open-loop response between switches is smooth and RK4 at these steps is
    // far more accurate than the bisection. So no convergence with the step can be shown
    // (issue 18: the old clause passed only through an `|| errors[2] < 1e-11` fallback);
    // what is asserted is the agreement, at each step, to 10 event tolerances.
    for (step, err) in [2e-3, 1e-3, 5e-4].iter().zip(&errors) {
        assert!(
            *err <= 10.0 * omnipbc_sim::sim::EVENT_TOLERANCE,
            "h = {step}: error {err:e} s (errors {errors:?})"
        );
    }
}

/// With phases apart the wheels switch at different instants and the translation couples in;
/// the closed-loop paper run's switch instants converge as the RK4 step shrinks.
#[test]
fn switched_paper_run_converges_with_step() {
    let base = NOMINAL.replace(
        "model = \"nominal\"",
        "model = \"wheels\"\ncontact = \"switched\"\ncontact_phase = [0.0, 1.0, 2.0]",
    );
    let times = |step: &str| {
        let text = base.replace("step = 0.001", &format!("step = {step}"));
        let (s, _) = Scenario::parse(&text, "switched").expect("valid");
        let run = report::run(&s);
        assert!(run.failure.is_none());
        run.event_times
    };
    let a = times("0.002");
    let b = times("0.001");
    let c = times("0.0005");
    assert!(a.len() > 20, "{} switches", a.len());
    assert_eq!(a.len(), b.len());
    assert_eq!(b.len(), c.len());
    let diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    let (d1, d2) = (diff(&a, &b), diff(&b, &c));
    eprintln!(
        "{} switches; |t(2 ms) - t(1 ms)| = {d1:e}, |t(1 ms) - t(0.5 ms)| = {d2:e}",
        a.len()
    );
    assert!(d2 < d1 / 4.0 || d2 < 1e-10, "differences {d1:e}, {d2:e}");
    assert!(d2 < 1e-8, "differences {d1:e}, {d2:e}");
}

/// Nominal plant check that the test helpers agree with the foundation (sanity of betas()).
#[test]
fn betas_match_table_1() {
    let m = Model::new(params()).expect("valid");
    let (b0, b1, b2) = betas();
    assert!((m.beta0() - b0).abs() < 1e-9 * b0);
    assert!((m.beta1() - b1).abs() < 1e-9 * b1);
    assert!((m.beta2() - b2).abs() < 1e-9 * b2);
}

fn with_friction(coulomb_torque: f64, breakaway_torque: f64) -> WheelsPlant {
    let model = Model::new(params()).expect("valid");
    WheelsPlant::new(
        model,
        switched([0.0, 1.0, 2.0]),
        WheelsOptions {
            friction: Some(CoulombFriction {
                coulomb: coulomb_torque * N / R,
                breakaway: breakaway_torque * N / R,
            }),
            ..Default::default()
        },
    )
}

/// A voltage on wheel 1 alone, robot at rest. While all wheels are held, V' = 0 and the
/// holding forces are lambda = -A^-1 A f = -f: wheel 1 must hold its stall force beta2 u1 =
/// n k_t u1 / (r R_a), the others nothing. So the robot stays exactly at rest (no event, no
/// chatter; to round-off, 1e-15) for k_t u1 / R_a below the breakaway torque and moves above it.
#[test]
fn stiction_holds_a_loaded_wheel_below_breakaway() {
    let (tau_c, tau_s) = (0.006, 0.01);
    let plant = with_friction(tau_c, tau_s);
    let u_star = tau_s * RA / KT;
    let below = open_loop(&plant, Vector3::new(0.95 * u_star, 0.0, 0.0), 2.0, 1e-3);
    for r in &below.records {
        assert!(
            r.q.amax() <= 1e-15 && r.q_dot.amax() <= 1e-15,
            "moved at t = {}: {:?}",
            r.t,
            r.q
        );
    }
    assert!(below.events.is_empty(), "{:?}", below.events);
    let above = open_loop(&plant, Vector3::new(1.05 * u_star, 0.0, 0.0), 2.0, 1e-3);
    let last = above.records.last().expect("records");
    eprintln!(
        "above breakaway: {} friction events, final pose {:?}",
        above.events.len(),
        last.q
    );
    assert!(last.q.amax() > 0.0);
    // Breakaway at t = 0, then a bounded number of transitions (no chatter).
    assert!(above.events.first().map(|e| e.t) == Some(0.0));
    assert!(above.events.len() < 20, "{} events", above.events.len());
}

proptest! {
    /// Turning wheels: dE/dt = beta2 u.v - beta1 |v|^2 - F_c sum |v_i| (the friction work).
    /// Stuck wheels: the constraint v_i' = 0 holds, whatever the state.
    #[test]
    fn friction_power_and_stuck_constraint(
        theta in -10.0..10.0f64, xd in -2.0..2.0f64, yd in -2.0..2.0f64, wd in -3.0..3.0f64,
        u1 in -30.0..30.0f64, u2 in -30.0..30.0f64, u3 in -30.0..30.0f64,
        contact in 0u8..8, stuck in 0u8..8,
    ) {
        let (beta0, beta1, beta2) = betas();
        let fc = 0.006 * N / R;
        let plant = with_friction(0.006, 0.01);
        let x = state([0.1, 0.2, theta], [xd, yd, wd]);
        let u = Vector3::new(u1, u2, u3);
        let vb = body_rates(theta, [xd, yd, wd], &Default::default()).0;
        let dirs = [120.0f64, 240.0, 0.0].map(f64::to_radians);
        let cm = ContactMode(contact);
        let rim = |vb: &[f64; 3], i: usize| {
            let l = if cm.outer(i) { D_OUT } else { D_IN };
            let (sd, cd) = dirs[i].sin_cos();
            cd * vb[0] + sd * vb[1] + l * vb[2]
        };
        let mut mode = WheelsMode::from(cm);
        for i in 0..3 {
            let v = rim(&vb, i);
            mode.friction[i] = if stuck >> i & 1 == 1 {
                WheelFriction::Stuck
            } else {
                WheelFriction::Slip(if v >= 0.0 { 1 } else { -1 })
            };
        }
        let dx = plant.derivative(0.0, &x, mode, &u);
        let vb_dot = body_rates(theta, [xd, yd, wd], &dx).1;
        let mut scale = 1.0;
        for i in 0..3 {
            let v_dot = rim(&vb_dot, i);
            if mode.friction[i] == WheelFriction::Stuck {
                prop_assert!(v_dot.abs() < 1e-9, "stuck wheel {i} accelerates: {v_dot:e}");
            }
            scale += (beta2 * u[i]).abs() + beta1 * rim(&vb, i).abs();
        }
        if stuck == 0 {
            let mut de_dt = M * (vb[0] * vb_dot[0] + vb[1] * vb_dot[1]) + IV * vb[2] * vb_dot[2];
            let mut power = 0.0;
            for i in 0..3 {
                let v = rim(&vb, i);
                de_dt += beta0 * v * rim(&vb_dot, i);
                power += beta2 * u[i] * v - beta1 * v * v - fc * v.abs();
            }
            prop_assert!((de_dt - power).abs() <= 1e-12 * scale * 10.0, "{de_dt} vs {power}");
        }
    }
}

proptest! {
    /// With the armature inductance the stored energy includes L_a |i|^2 / 2 and the balance
    /// is dE/dt = u.i - R_a |i|^2 - (n^2 b_0 / r^2) |v|^2 + (k_t - k_b) omega i (electrical
    /// input, copper loss, viscous loss, and the mismatch of the paper's k_t = 0.0292 N m/A
    /// and k_b = 60 / (2 pi 328) = 0.02911 V s/rad, omega = n v / r), to round-off.
    #[test]
    fn energy_balance_with_inductance(
        theta in -10.0..10.0f64, xd in -2.0..2.0f64, yd in -2.0..2.0f64, wd in -3.0..3.0f64,
        u1 in -30.0..30.0f64, u2 in -30.0..30.0f64, u3 in -30.0..30.0f64,
        i1 in -5.0..5.0f64, i2 in -5.0..5.0f64, i3 in -5.0..5.0f64,
    ) {
        let (beta0, _, _) = betas();
        let la = 1e-4;
        let model = Model::new(params()).expect("valid");
        let plant = WheelsPlant::new(
            model,
            Contact::Average,
            WheelsOptions { armature_inductance: Some(la), ..Default::default() },
        );
        let mut x = state([0.1, 0.2, theta], [xd, yd, wd]);
        let cur = [i1, i2, i3];
        for k in 0..3 {
            x[9 + k] = cur[k];
        }
        let u = Vector3::new(u1, u2, u3);
        let dx = plant.derivative(0.0, &x, ContactMode(0).into(), &u);
        let (vb, vb_dot) = body_rates(theta, [xd, yd, wd], &dx);
        let dirs = [120.0f64, 240.0, 0.0].map(f64::to_radians);
        let l0 = 0.5 * (D_IN + D_OUT);
        let mut de_dt = M * (vb[0] * vb_dot[0] + vb[1] * vb_dot[1]) + IV * vb[2] * vb_dot[2];
        let mut power = 0.0;
        let mut scale = 1.0;
        for k in 0..3 {
            let (sd, cd) = dirs[k].sin_cos();
            let v = cd * vb[0] + sd * vb[1] + l0 * vb[2];
            let v_dot = cd * vb_dot[0] + sd * vb_dot[1] + l0 * vb_dot[2];
            de_dt += beta0 * v * v_dot + la * cur[k] * dx[9 + k];
            let viscous = N * N * B0 / (R * R) * v * v;
            let kb = 60.0 / (2.0 * std::f64::consts::PI * KN);
            let mismatch = (KT - kb) * (N * v / R) * cur[k];
            power += u[k] * cur[k] - RA * cur[k] * cur[k] - viscous + mismatch;
            scale += (u[k] * cur[k]).abs() + RA * cur[k] * cur[k] + viscous;
        }
        prop_assert!((de_dt - power).abs() <= 1e-11 * scale, "{de_dt} vs {power}");
    }
}

/// As L_a -> 0 the electrical state follows u = R_a i + k_b n v / r and the run approaches
/// the one without inductance (singular perturbation; the electrical time constant
/// L_a / R_a = 16 us here, so the difference is of the order of that times the speed).
#[test]
fn small_inductance_approaches_the_resistive_motor() {
    let short = NOMINAL
        .replace("model = \"nominal\"", "model = \"wheels\"")
        .replace("duration = 30.0", "duration = 1.0")
        .replace("windows = [[0.0, 10.0], [10.0, 30.0]]", "windows = []")
        .replace("step = 0.001", "step = 0.00001");
    let with_la = short.replace(
        "gear_ratio = 185.7 ",
        "gear_ratio = 185.7\narmature_inductance = 1e-5 ",
    );
    let run = |t: &str| {
        let (s, _) = Scenario::parse(t, "la.toml").expect("valid");
        let r = report::run(&s);
        assert!(r.failure.is_none());
        r
    };
    let (a, b) = (run(&short), run(&with_la));
    let worst = a
        .records
        .iter()
        .zip(&b.records)
        .map(|(p, q)| (p.q - q.q).amax())
        .fold(0.0, f64::max);
    eprintln!("L_a = 10 uH vs none over 1 s: largest pose difference {worst:e}");
    assert!(worst > 0.0 && worst < 1e-5, "{worst:e}");
}

fn with_backlash(width_rad: f64, stiffness: f64, damping: f64) -> WheelsPlant {
    let model = Model::new(params()).expect("valid");
    WheelsPlant::new(
        model,
        Contact::Average,
        WheelsOptions {
            backlash: Some(Backlash {
                width: R * width_rad,
                stiffness: stiffness / (R * R),
                damping: damping / (R * R),
            }),
            ..Default::default()
        },
    )
}

proptest! {
    /// With backlash the stored energy is the body's, the motors' beta0 v_m^2 / 2 and the
    /// engaged springs' k dz(delta)^2 / 2; it changes by beta2 u.v_m - beta1 |v_m|^2 minus
    /// the gear damping c (v_m - v)^2 of engaged wheels, to round-off.
    #[test]
    fn energy_balance_with_backlash(
        theta in -10.0..10.0f64, xd in -2.0..2.0f64, yd in -2.0..2.0f64, wd in -3.0..3.0f64,
        u1 in -30.0..30.0f64, u2 in -30.0..30.0f64, u3 in -30.0..30.0f64,
        vm in proptest::array::uniform3(-2.0..2.0f64), delta in proptest::array::uniform3(-2e-3..2e-3f64),
    ) {
        let (beta0, beta1, beta2) = betas();
        let (width, k, c_d) = (0.02, 1e4, 5.0);
        let plant = with_backlash(width, k, c_d);
        let (kr, cr, half) = (k / (R * R), c_d / (R * R), 0.5 * R * width);
        let mut x = state([0.1, 0.2, theta], [xd, yd, wd]);
        let mut mode = WheelsMode::from(ContactMode(0));
        for i in 0..3 {
            x[12 + i] = vm[i];
            x[15 + i] = delta[i];
            mode.gap[i] = if delta[i] >= half { 1 } else if delta[i] <= -half { -1 } else { 0 };
        }
        let u = Vector3::new(u1, u2, u3);
        let dx = plant.derivative(0.0, &x, mode, &u);
        let (vb, vb_dot) = body_rates(theta, [xd, yd, wd], &dx);
        let dirs = [120.0f64, 240.0, 0.0].map(f64::to_radians);
        let l0 = 0.5 * (D_IN + D_OUT);
        let mut de_dt = M * (vb[0] * vb_dot[0] + vb[1] * vb_dot[1]) + IV * vb[2] * vb_dot[2];
        let mut power = 0.0;
        let mut scale = 1.0;
        for i in 0..3 {
            let (sd, cd) = dirs[i].sin_cos();
            let v = cd * vb[0] + sd * vb[1] + l0 * vb[2];
            let dz = if delta[i] >= half { delta[i] - half } else if delta[i] <= -half { delta[i] + half } else { 0.0 };
            de_dt += beta0 * vm[i] * dx[12 + i] + kr * dz * dx[15 + i];
            let damping = if mode.gap[i] != 0 { cr * (vm[i] - v).powi(2) } else { 0.0 };
            power += beta2 * u[i] * vm[i] - beta1 * vm[i] * vm[i] - damping;
            scale += (beta2 * u[i] * vm[i]).abs() + beta1 * vm[i] * vm[i] + damping
                + (kr * dz * dx[15 + i]).abs();
            // The gap opens at the speed difference.
            prop_assert!((dx[15 + i] - (vm[i] - v)).abs() <= 1e-12 * (1.0 + v.abs()));
        }
        prop_assert!((de_dt - power).abs() <= 1e-11 * scale, "{de_dt} vs {power}");
    }
}

/// Equal voltages from rest with the motors in the middle of their gaps: the motors spin up
/// freely, beta0 v_m' = beta2 u0 - beta1 v_m, so delta(t) = v_inf (t - tau (1 - e^(-t/tau))),
/// v_inf = beta2 u0 / beta1, tau = beta0 / beta1; the body stays exactly at rest until
/// delta = width / 2, where all three gears engage (one event).
#[test]
fn backlash_dead_band_delays_the_body() {
    let (beta0, beta1, beta2) = betas();
    let width = 0.02; // rad at the wheel
    let plant = with_backlash(width, 1e4, 5.0);
    let u0 = 6.0;
    let (v_inf, tau) = (beta2 * u0 / beta1, beta0 / beta1);
    let delta = |t: f64| v_inf * (t - tau * (1.0 - (-t / tau).exp()));
    let target = 0.5 * R * width;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if delta(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t_star = 0.5 * (lo + hi);
    let o = open_loop(&plant, Vector3::repeat(u0), 0.1, 1e-4);
    let first = o.events.first().expect("an engagement event");
    eprintln!(
        "backlash engagement at {} s, closed form {t_star} s",
        first.t
    );
    assert_eq!(first.after.gap, [1, 1, 1]);
    assert!((first.t - t_star).abs() < 1e-9, "{} vs {t_star}", first.t);
    for r in o.records.iter().filter(|r| r.t < t_star) {
        assert!(
            r.q_dot.amax() == 0.0 && r.q.amax() == 0.0,
            "moved at {}",
            r.t
        );
    }
    assert!(o.records.last().expect("rows").q.z > 0.0);
}

/// A step disturbance on the robot at rest with zero voltage: nothing moves before `start`;
/// after it the velocity settles where the motors' damping balances it,
/// beta1 A A^T V = [F_body, tau], i.e. x' = F_x / (3/2 beta1), theta' = tau / (3 beta1 L_0^2)
/// (average contact; the time constant M / D is about 23 ms, so 1.5 s after the step the
/// transient is below 1e-20 of the final value).
#[test]
fn step_disturbance_settles_at_the_damping_balance() {
    let (_, beta1, _) = betas();
    let model = Model::new(params()).expect("valid");
    let (fx, tz, start) = (10.0, 0.5, 0.5);
    let plant = WheelsPlant::new(
        model,
        Contact::Average,
        WheelsOptions {
            disturbance: Some(Disturbance {
                force: [fx, 0.0],
                torque: tz,
                start,
            }),
            ..Default::default()
        },
    );
    let o = open_loop(&plant, Vector3::zeros(), 2.0, 1e-3);
    for r in o.records.iter().filter(|r| r.t < start - 1e-9) {
        assert!(
            r.q.amax() == 0.0 && r.q_dot.amax() == 0.0,
            "moved at {}",
            r.t
        );
    }
    let l0 = 0.5 * (D_IN + D_OUT);
    let last = o.records.last().expect("rows");
    let w = tz / (3.0 * beta1 * l0 * l0);
    // The body rotates, so the world-frame velocity is the body-frame balance turned by theta:
    // in the body frame V = R^T q' must be [F_body_x, F_body_y] / (3/2 beta1) with F_body = R^T F.
    let (s, c) = last.q.z.sin_cos();
    let v_body = [
        c * last.q_dot.x + s * last.q_dot.y,
        -s * last.q_dot.x + c * last.q_dot.y,
    ];
    let f_body = [c * fx, -s * fx];
    // Quasi-static: the rotating frame adds a Coriolis term m theta' V, small against beta1.
    let tol = 1e-2 * fx / (1.5 * beta1);
    eprintln!("theta' = {} (expected {w}), V = {v_body:?}", last.q_dot.z);
    assert!((last.q_dot.z - w).abs() < 1e-9 * w.abs().max(1e-12) + 1e-15);
    assert!((v_body[0] - f_body[0] / (1.5 * beta1)).abs() < tol);
    assert!((v_body[1] - f_body[1] / (1.5 * beta1)).abs() < tol);
}
