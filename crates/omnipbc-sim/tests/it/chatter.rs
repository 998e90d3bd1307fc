//! Issue 10, defect 7: the experiment scenario chattered at fine steps. The cause was a
//! sliding motion on a contact transition of the switched MY wheel-II (the rolling on either
//! side turns the wheel back to the transition), which the plant did not resolve; the plant
//! now holds such a wheel at the transition (`WheelsMode::pinned`). These tests check the
//! held wheel against the physics, the stick-slip logic against a closed form, the
//! experiment's convergence with the step, and the chattering guard on a plant that does
//! chatter.

use nalgebra::{Matrix3, SVector, Vector3};
use omnipbc_core::{
    ControlOutput, Controller, Heading, Measurement, Model, Path, RefSample, Reference,
};
use omnipbc_sim::plant::Plant;
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::sim::{self, IdealSensor, Integrator, Outcome, SimConfig, Timing, VoltageLimit};
use omnipbc_sim::wheels::{
    Backlash, Contact, ContactMode, CoulombFriction, WheelFriction, WheelsMode, WheelsOptions,
    WheelsPlant,
};
use proptest::prelude::*;

const EXPERIMENT: &str = include_str!("../../../../scenarios/paper-experiment.toml");

// The paper's parameters and Table 1, as the per-wheel plant's tests spell them.
use crate::wheels::{betas, params, D_IN, D_OUT, IV, KT, M, N, R, RA};
const PI: f64 = std::f64::consts::PI;

/// Wheel `i`'s column of `A` from the geometry: drive directions 120, 240 and 0 degrees,
/// contact radius `l`.
fn column(i: usize, l: f64) -> Vector3<f64> {
    let (s, c) = [120.0f64, 240.0, 0.0][i].to_radians().sin_cos();
    Vector3::new(c, s, l)
}

fn plant(contact: Contact, options: WheelsOptions) -> WheelsPlant {
    WheelsPlant::new(Model::new(params()).expect("valid"), contact, options)
}

fn switched(phase: [f64; 3]) -> Contact {
    Contact::Switched {
        inner: D_IN,
        outer: D_OUT,
        switch_angle: PI,
        phase,
    }
}

struct Constant(Vector3<f64>);

impl Controller<f64> for Constant {
    fn update(&mut self, _m: &Measurement<f64>, _r: &RefSample<f64>) -> ControlOutput<f64> {
        ControlOutput::from_parts(Vector3::zeros(), Vector3::zeros(), self.0, Vector3::zeros())
    }
}

/// An open-loop run from the world-frame velocity `q_dot0` at the origin (wheel angles 0).
fn open_loop(
    plant: &WheelsPlant,
    u: Vector3<f64>,
    q_dot0: Vector3<f64>,
    duration: f64,
    (period, step): (f64, f64),
) -> Outcome<WheelsMode> {
    let reference = Reference {
        path: Path::Hold {
            pose: [0.0, 0.0, 0.0],
        },
        heading: Heading::Constant { value: 0.0 },
    };
    let cfg = SimConfig {
        duration,
        timing: Timing::sampled(period),
        integrator: Integrator::Rk4 { step },
        max_distance: 1e4,
        max_speed: 1e3,
    };
    sim::Simulator {
        plant,
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::default(),
        config: cfg,
    }
    .run(&mut Constant(u), &reference, &Vector3::zeros(), &q_dot0)
}

fn world_from_body(theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn state(theta: f64, vb: Vector3<f64>, phi: [f64; 3]) -> SVector<f64, 18> {
    let mut x = SVector::<f64, 18>::zeros();
    x[2] = theta;
    let qd = world_from_body(theta) * vb;
    for i in 0..3 {
        x[3 + i] = qd[i];
        x[6 + i] = phi[i];
    }
    x
}

/// The body-frame acceleration in a state derivative.
fn body_accel(theta: f64, vb: &Vector3<f64>, dx: &SVector<f64, 18>) -> Vector3<f64> {
    // q'' = R V' + theta' [-y', x', 0]  =>  V' = R^T (q'' - theta' [-y', x', 0]).
    let qd = world_from_body(theta) * vb;
    let w = vb.z;
    let qdd = Vector3::new(dx[3] + w * qd.y, dx[4] - w * qd.x, dx[5]);
    world_from_body(theta).transpose() * qdd
}

// ----------------------------------------------------------------------------------------
// The wheel held at a contact transition.

/// A wheel reaching its transition in the sliding condition, open loop. Wheel 3 starts on its
/// transition (phi_3 = 0, phase 0) with `V_x + D_in w < 0 < V_x + D_out w` (wheel 3 drives
/// along the body x axis): rolling on D_in would turn it down into D_out, rolling on D_out
/// back up into D_in, so it is held there.
///
/// Held, wheel 3 does not turn: its rotor adds no inertia and no damping, and its force
/// `beta2 u_3` acts at `L_eff = -V_x / w`. The body and rotors 1 and 2 (both on D_in;
/// phases pi/2 keep them away from their transitions) then obey
/// `(diag(m, m, I_v) + beta0 sum_{j=1,2} a_j a_j^T) V' + Cor(V) V = sum_{j=1,2} a_j (beta2 u_j -
/// beta1 a_j.V) + a_3(L_eff) beta2 u_3`, integrated here independently (RK4 at 1e-5 s, the
/// columns from the wheel geometry). Wheel 3 is released when the sliding condition fails,
/// at the first zero of `V_x + D_in w` or `V_x + D_out w`, found here by bisection on that
/// integration.
///
/// The voltages are those that would keep `V_0` (turning about `L_eff = L_0`) steady, with
/// wheel 3's lowered by 0.2 % of the largest, so that the wheel is held for about 0.1 s.
///
/// Before the fix the run stopped at t = 8e-9 s with 10,001 mode changes (the contact of
/// wheel 3 flipped every 1e-12 s).
#[test]
fn wheel_is_held_at_its_transition_until_the_sliding_condition_fails() {
    let (beta0, beta1, beta2) = betas();
    let w0 = 0.4;
    let vb0 = Vector3::new(-0.5 * (D_IN + D_OUT) * w0, 0.0, w0);
    // The independent reduced model: state (theta, V).
    let a12 = [column(0, D_IN), column(1, D_IN)];
    // The voltages that would keep V = V_0 steady (held wheel at L_mid), with wheel 3's
    // lowered so that the instantaneous centre drifts and the wheel is released after a while.
    let cor0 = Vector3::new(-M * vb0.z * vb0.y, M * vb0.z * vb0.x, 0.0);
    let drive = Matrix3::from_columns(&[a12[0], a12[1], column(2, -vb0.x / vb0.z)]) * beta2;
    let damping: Vector3<f64> = a12.iter().map(|a| a * (beta1 * a.dot(&vb0))).sum();
    let u_steady = drive.try_inverse().expect("independent") * (damping + cor0);
    let u = u_steady - Vector3::new(0.0, 0.0, 0.002 * u_steady.amax());
    eprintln!("voltages {u:?} (steady {u_steady:?})");
    let mut mass = Matrix3::from_diagonal(&Vector3::new(M, M, IV));
    for a in &a12 {
        mass += a * a.transpose() * beta0;
    }
    let mass_inv = mass.try_inverse().expect("positive definite");
    let f = |y: &SVector<f64, 4>| -> SVector<f64, 4> {
        let v = Vector3::new(y[1], y[2], y[3]);
        let cor = Vector3::new(-M * v.z * v.y, M * v.z * v.x, 0.0);
        let mut rhs = column(2, -v.x / v.z) * (beta2 * u[2]) - cor;
        for (j, a) in a12.iter().enumerate() {
            rhs += a * (beta2 * u[j] - beta1 * a.dot(&v));
        }
        let dv = mass_inv * rhs;
        SVector::<f64, 4>::new(v.z, dv.x, dv.y, dv.z)
    };
    let rk4 = |y: &SVector<f64, 4>, h: f64| {
        let k1 = f(y);
        let k2 = f(&(y + k1 * (h / 2.0)));
        let k3 = f(&(y + k2 * (h / 2.0)));
        let k4 = f(&(y + k3 * h));
        y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    };
    let held = |y: &SVector<f64, 4>| y[1] + D_IN * y[3] < 0.0 && 0.0 < y[1] + D_OUT * y[3];
    let (h, period) = (1e-5, 1e-3);
    let mut y = SVector::<f64, 4>::new(0.0, vb0.x, vb0.y, vb0.z);
    let mut k = 0usize;
    let mut samples = vec![y];
    let release = 'outer: loop {
        // 100 steps per sample, from the sample's start (no accumulated time).
        let mut ys = y;
        for i in 0..100 {
            let next = rk4(&ys, h);
            if !held(&next) {
                let (mut lo, mut hi) = (0.0, h);
                while hi - lo > 1e-15 {
                    let mid = 0.5 * (lo + hi);
                    if held(&rk4(&ys, mid)) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                break 'outer k as f64 * period + i as f64 * h + hi;
            }
            ys = next;
        }
        y = ys;
        k += 1;
        samples.push(y);
        assert!(k < 20_000, "the sliding condition never failed");
    };
    eprintln!(
        "independent model: wheel 3 held until t = {release:.12} s ({} samples)",
        samples.len()
    );
    assert!(samples.len() > 10, "held for a few samples only: {release}");

    let p = plant(
        switched([PI / 2.0, PI / 2.0, 0.0]),
        WheelsOptions::default(),
    );
    for step in [2e-4, 1e-4] {
        let o = open_loop(&p, u, vb0, release + 0.005, (period, step));
        assert!(o.failure.is_none(), "{:?}", o.failure);
        // Two mode changes: held at once (the crossing is located within 1e-12 s), released
        // when the condition fails.
        let e: Vec<_> = o.events.iter().map(|e| (e.t, e.after.pinned)).collect();
        assert_eq!(o.events.len(), 2, "step {step}: {e:?}");
        assert!(o.events[0].t <= 1e-11, "{e:?}");
        assert_eq!(o.events[0].after.pinned, [false, false, true]);
        assert_eq!(o.events[1].after.pinned, [false; 3]);
        // While held the wheel's angle stands still and the body follows the reduced model:
        // RK4 at 2e-4 s and 1e-4 s against 1e-5 s, with poles of ~0.02 s: (h / tau)^4 ~ 1e-8
        // relative at most.
        let mut worst = 0.0f64;
        for (rec, ys) in o.records.iter().zip(&samples) {
            let qd = world_from_body(ys[0]) * Vector3::new(ys[1], ys[2], ys[3]);
            worst = worst
                .max((rec.q.z - ys[0]).abs())
                .max((rec.q_dot - qd).amax() / w0);
        }
        let x_end = o.records[samples.len() - 1].q;
        eprintln!(
            "step {step}: released at {:.12} s, max deviation {worst:.2e}, pose {x_end:?}",
            o.events[1].t
        );
        assert!(worst < 1e-8, "step {step}: {worst:e}");
        // The release instant: within 1e-9 s of the independent bisection.
        assert!(
            (o.events[1].t - release).abs() < 1e-9,
            "{} vs {release}",
            o.events[1].t
        );
    }
}

proptest! {
    /// The held wheel in its backlash gap is Filippov's sliding mode of the switched model:
    /// the state derivative is the convex combination `alpha f_above + (1 - alpha) f_below`
    /// of the two contact modes' derivatives (computed with the plant's ordinary modes), with
    /// `alpha` the weight for which the wheel's angle stands still. In the gap the wheel
    /// transmits no force, so the two agree exactly (to round-off).
    #[test]
    fn held_wheel_in_its_gap_is_the_filippov_sliding_mode(
        theta in -3.0..3.0f64, w in 0.05..2.0f64, frac in 0.01..0.99f64, vy in -1.0..1.0f64,
        u1 in -24.0..24.0f64, u2 in -24.0..24.0f64, u3 in -24.0..24.0f64,
        d1 in -0.004..0.004f64, d2 in -0.004..0.004f64,
        vm1 in -1.0..1.0f64, vm2 in -1.0..1.0f64, vm3 in -1.0..1.0f64,
    ) {
        let p = plant(
            switched([PI / 2.0, PI / 2.0, 0.0]),
            WheelsOptions {
                backlash: Some(Backlash { width: 0.01745 * R, stiffness: 1e4 / (R * R), damping: 30.0 / (R * R) }),
                ..Default::default()
            },
        );
        // Wheel 3 at its transition phi_3 = 0, L_eff = D_in + frac (D_out - D_in).
        let l_eff = D_IN + frac * (D_OUT - D_IN);
        let vb = Vector3::new(-l_eff * w, vy, w);
        let mut x = state(theta, vb, [0.3, -0.2, 0.0]);
        let half = 0.5 * 0.01745 * R;
        // Wheels 1 and 2 anywhere (d in the gap or engaged), wheel 3 inside its gap.
        x[15] = d1;
        x[16] = d2;
        x[17] = 0.3 * half;
        x[12] = vm1;
        x[13] = vm2;
        x[14] = vm3;
        let gap = |d: f64| if d >= half { 1 } else if d <= -half { -1 } else { 0 };
        let mut mode = WheelsMode::from(ContactMode(0)); // phi_3 = 0: above the transition, D_in
        mode.gap = [gap(d1), gap(d2), 0];
        let u = Vector3::new(u1, u2, u3);
        let above = p.derivative(0.0, &x, mode, &u);
        let below = p.derivative(0.0, &x, WheelsMode { contact: ContactMode(4), ..mode }, &u);
        let held = p.derivative(0.0, &x, WheelsMode { pinned: [false, false, true], ..mode }, &u);
        // The rim speeds on either side, from the geometry.
        let t3 = vb.x;
        let (v_above, v_below) = (t3 + D_IN * w, t3 + D_OUT * w);
        prop_assert!(v_above < 0.0 && v_below > 0.0);
        let alpha = v_below / (v_below - v_above);
        let filippov = above * alpha + below * (1.0 - alpha);
        prop_assert!(held[8] == 0.0, "the held wheel turns: {}", held[8]);
        // (alpha v_above + (1 - alpha) v_below) / r vanishes to the round-off of the rim
        // speeds, which are computed from the world-frame velocity.
        prop_assert!(filippov[8].abs() <= 8.0 * f64::EPSILON * vb.abs().sum() / R);
        for k in 0..18 {
            let scale = 1.0 + above[k].abs() + below[k].abs();
            if k != 8 {
                prop_assert!((held[k] - filippov[k]).abs() <= 1e-12 * scale,
                    "component {k}: held {} vs Filippov {}", held[k], filippov[k]);
            }
        }
        // L_eff = -t_3 / theta': the rim speed t_3 carries the round-off of the frame change
        // (a few eps |v_b|), which the division by theta' amplifies.
        let bound = 8.0 * f64::EPSILON * (vb.abs().sum() / w.abs() + l_eff.abs());
        prop_assert!((p.pinned_radius(&x, 2) - l_eff).abs() <= bound,
            "{} vs {l_eff} (bound {bound})", p.pinned_radius(&x, 2));
    }

    /// A held wheel without backlash: its rim speed is 0, its rotor does not turn (no
    /// inertia), and its force acts at `L_eff`, where the ground does not move along the
    /// drive direction, so it does no work: with the kinetic energy of the body and of the
    /// turning rotors, `E = V^T diag(m, m, I_v) V / 2 + beta0 sum_{j turning} v_j^2 / 2`,
    /// `dE/dt = sum_{j turning} (beta2 u_j v_j - beta1 v_j^2)` (rim speeds from the geometry).
    #[test]
    fn held_wheel_does_no_work(
        theta in -3.0..3.0f64, w in -2.0..2.0f64, frac in 0.01..0.99f64, vy in -1.0..1.0f64,
        u1 in -24.0..24.0f64, u2 in -24.0..24.0f64, u3 in -24.0..24.0f64,
        contact in 0u8..4, held_wheel in 0usize..3,
    ) {
        prop_assume!(w.abs() > 1e-3);
        let (beta0, beta1, beta2) = betas();
        let p = plant(switched([0.0; 3]), WheelsOptions::default());
        let l_eff = D_IN + frac * (D_OUT - D_IN);
        // A velocity with v = 0 at L_eff of the held wheel: t_i + L_eff w = 0 with t_i the
        // translational part; pick V_y, solve for V_x (wheel i's drive direction has a
        // non-zero x part for every i).
        let a_held = column(held_wheel, l_eff);
        let vx = -(a_held.y * vy + l_eff * w) / a_held.x;
        let vb = Vector3::new(vx, vy, w);
        let x = state(theta, vb, [0.0; 3]);
        let mut mode = WheelsMode::from(ContactMode(contact));
        mode.pinned[held_wheel] = true;
        prop_assert!((p.pinned_radius(&x, held_wheel) - l_eff).abs() <= 1e-12);
        let u = Vector3::new(u1, u2, u3);
        let dx = p.derivative(0.0, &x, mode, &u);
        prop_assert!(dx[6 + held_wheel] == 0.0);
        let vd = body_accel(theta, &vb, &dx);
        let mut de_dt = M * (vb.x * vd.x + vb.y * vd.y) + IV * vb.z * vd.z;
        let mut power = 0.0;
        let mut scale = 1.0;
        for j in (0..3).filter(|j| *j != held_wheel) {
            let l = if ContactMode(contact).outer(j) { D_OUT } else { D_IN };
            let a = column(j, l);
            let v = a.dot(&vb);
            de_dt += beta0 * v * a.dot(&vd);
            power += beta2 * u[j] * v - beta1 * v * v;
            scale += (beta2 * u[j] * v).abs() + beta1 * v * v;
        }
        scale += (beta2 * u[held_wheel] * a_held.norm() * vb.norm()).abs();
        prop_assert!((de_dt - power).abs() <= 1e-11 * scale, "{de_dt} vs {power}");
    }
}

// ----------------------------------------------------------------------------------------
// Stick-slip against a closed form.

/// A voltage on wheel 1 alone, robot at rest, contact average, stiction on every wheel.
///
/// Below breakaway: while all wheels are held, V' = 0 and the holding forces are
/// `lambda = -f` (`A` invertible), so wheel 1 holds its stall force `beta2 u_1`: for
/// `beta2 u_1 <= F_s` nothing moves and no mode changes.
///
/// Above: wheel 1 breaks away at t = 0 and wheels 2 and 3 stay held, so `V = s d` with `d`
/// normal to their columns `a_2, a_3` (`d = a_2 x a_3`). Projected on `d` (the holding forces
/// and, `Cor(V)` being skew, the Coriolis force drop out; the held rotors do not turn):
/// `mu s' = g (beta2 u_1 - F_c - beta1 g s)`, `g = a_1.d`, `mu = m (d_x^2 + d_y^2) + I_v d_z^2 +
/// beta0 g^2`, so `s = s_inf (1 - exp(-t / tau))`, `s_inf = (beta2 u_1 - F_c) / (beta1 g)`,
/// `tau = mu / (beta1 g^2)`. The holding forces of wheels 2 and 3 follow from the full
/// equation; they stay below breakaway here (checked), so there is exactly one mode change.
#[test]
fn stick_slip_follows_the_closed_form() {
    let (beta0, beta1, beta2) = betas();
    let (tau_c, tau_s) = (0.003, 0.0045); // the experiment's friction, N m at the motor
    let (fc, fs) = (tau_c * N / R, tau_s * N / R);
    let p = plant(
        Contact::Average,
        WheelsOptions {
            friction: Some(CoulombFriction {
                coulomb: fc,
                breakaway: fs,
            }),
            ..Default::default()
        },
    );
    let u_star = fs / beta2; // = tau_s R_a / k_t
    assert!((u_star - tau_s * RA / KT).abs() < 1e-12);

    let below = open_loop(
        &p,
        Vector3::new(0.999 * u_star, 0.0, 0.0),
        Vector3::zeros(),
        2.0,
        (0.01, 1e-3),
    );
    assert!(below.failure.is_none());
    assert!(below.events.is_empty(), "{:?}", below.events);
    for r in &below.records {
        // At rest to round-off: V' = M^-1 (A f + A lambda) with lambda = -f.
        assert!(r.q.amax() <= 1e-15, "moved at t = {}: {:?}", r.t, r.q);
        assert!(
            r.q_dot.amax() <= 1e-15,
            "moved at t = {}: {:?}",
            r.t,
            r.q_dot
        );
    }

    let u1 = 1.2 * u_star;
    let l0 = 0.5 * (D_IN + D_OUT);
    let (a1, a2, a3) = (column(0, l0), column(1, l0), column(2, l0));
    let d = a2.cross(&a3);
    let g = a1.dot(&d);
    assert!(g > 0.0);
    let mu = M * (d.x * d.x + d.y * d.y) + IV * d.z * d.z + beta0 * g * g;
    let s_inf = (beta2 * u1 - fc) / (beta1 * g);
    let tau = mu / (beta1 * g * g);
    let s = |t: f64| s_inf * (1.0 - (-t / tau).exp());
    let theta = |t: f64| d.z * s_inf * (t - tau * (1.0 - (-t / tau).exp()));
    // The holding forces of wheels 2 and 3: (diag(m, m, I_v) + beta0 a_1 a_1^T) V' + Cor(V) V
    // = a_1 (beta2 u_1 - F_c - beta1 v_1) + a_2 lambda_2 + a_3 lambda_3.
    let body = Matrix3::from_diagonal(&Vector3::new(M, M, IV)) + a1 * a1.transpose() * beta0;
    let mut worst_hold = 0.0f64;
    for k in 0..=2000 {
        let t = 1e-3 * k as f64;
        let v = d * s(t);
        let vd = d * (g * (beta2 * u1 - fc - beta1 * g * s(t)) / mu);
        let cor = Vector3::new(-M * v.z * v.y, M * v.z * v.x, 0.0);
        let rhs = body * vd + cor - a1 * (beta2 * u1 - fc - beta1 * a1.dot(&v));
        let b = nalgebra::Matrix3x2::from_columns(&[a2, a3]);
        let lambda = (b.transpose() * b).try_inverse().expect("independent") * b.transpose() * rhs;
        assert!(
            (b * lambda - rhs).amax() < 1e-9 * (1.0 + rhs.amax()),
            "inconsistent"
        );
        worst_hold = worst_hold.max(lambda.amax());
    }
    assert!(
        worst_hold < fs,
        "the closed form breaks wheel 2 or 3 away too: {worst_hold} > {fs}"
    );

    let above = open_loop(
        &p,
        Vector3::new(u1, 0.0, 0.0),
        Vector3::zeros(),
        2.0,
        (0.01, 1e-4),
    );
    assert!(above.failure.is_none());
    assert_eq!(above.events.len(), 1, "{:?}", above.events);
    let e = &above.events[0];
    assert_eq!(e.t, 0.0);
    assert_eq!(e.before.friction, [WheelFriction::Stuck; 3]);
    assert_eq!(
        e.after.friction,
        [
            WheelFriction::Slip(1),
            WheelFriction::Stuck,
            WheelFriction::Stuck
        ]
    );
    // RK4 at 1e-4 s on a pole of tau ~ 0.02 s: (h / tau)^4 / 120 ~ 1e-12 relative per tau.
    let mut worst = 0.0f64;
    for r in &above.records {
        let qd = world_from_body(theta(r.t)) * d * s(r.t);
        worst = worst
            .max((r.q.z - theta(r.t)).abs() / (d.z * s_inf * tau))
            .max((r.q_dot - qd).amax() / (s_inf * d.amax()));
    }
    eprintln!(
        "stick-slip: tau = {tau:.4} s, s_inf = {s_inf:.4e}, max hold {worst_hold:.3} N of {fs:.3} N, max relative deviation {worst:.2e}"
    );
    assert!(worst < 1e-9, "{worst:e}");
}

// ----------------------------------------------------------------------------------------
// The experiment.

fn experiment(step: &str, duration: &str) -> String {
    let mut s = EXPERIMENT.to_string();
    for (a, b) in [
        ("step = 0.001", format!("step = {step}")),
        ("duration = 30.0", format!("duration = {duration}")),
        (
            "windows = [[0.0, 10.0], [10.0, 30.0]]",
            "windows = []".to_string(),
        ),
    ] {
        assert!(s.contains(a), "{a} not in the scenario");
        s = s.replace(a, &b);
    }
    s
}

fn run(text: &str) -> report::Run {
    let (s, _) = Scenario::parse(text, "experiment.toml").expect("valid");
    report::run(&s)
}

/// The paper's experiment for 0.5 s (the start-up, where wheels 2 and 3 are held at their
/// transitions for a few microseconds as the robot starts to turn) at h = 1e-3, 1e-4 and 1e-5 s.
/// Before the fix h = 1e-5 stopped at t = 0.0138 s with 10,001 mode changes. Now every step
/// completes with the same sequence of mode changes, and the results converge at RK4's
/// fourth order: the change from 1e-4 to 1e-5 is at most 10^-4 of the change from 1e-3 to
/// 1e-4 (the ratio (h2 / h1)^4 for a tenfold step), with a safety factor of 10, plus a floor
/// of 1e-11 (m, rad, s) for the event location (1e-12 s per event) and round-off.
#[test]
fn experiment_converges_as_the_step_shrinks() {
    let runs: Vec<_> = ["1e-3", "1e-4", "1e-5"]
        .iter()
        .map(|h| run(&experiment(h, "0.5")))
        .collect();
    for (r, h) in runs.iter().zip(["1e-3", "1e-4", "1e-5"]) {
        assert!(r.failure.is_none(), "h = {h}: {:?}", r.failure);
        assert_eq!(r.records.len(), 51);
    }
    let diff = |a: &report::Run, b: &report::Run| {
        let mut d = 0.0f64;
        for (ra, rb) in a.records.iter().zip(&b.records) {
            d = d
                .max((ra.q - rb.q).amax())
                .max((ra.q_dot - rb.q_dot).amax());
        }
        let ca = a.contact.as_ref().expect("wheels");
        let cb = b.contact.as_ref().expect("wheels");
        assert_eq!(ca.mode_changes, cb.mode_changes);
        for i in 0..3 {
            assert_eq!(ca.switch_times[i].len(), cb.switch_times[i].len());
            for (ta, tb) in ca.switch_times[i].iter().zip(&cb.switch_times[i]) {
                d = d.max((ta - tb).abs());
            }
        }
        d
    };
    let coarse = diff(&runs[0], &runs[1]);
    let fine = diff(&runs[1], &runs[2]);
    let bound = 10.0 * 1e-4 * coarse + 1e-11;
    eprintln!("experiment 0.5 s: |h=1e-3 - h=1e-4| = {coarse:.2e}, |h=1e-4 - h=1e-5| = {fine:.2e} (bound {bound:.2e})");
    assert!(fine <= bound, "{fine:e} > {bound:e}");
    let m = |r: &report::Run| {
        let c = r.contact.as_ref().expect("wheels");
        (c.mode_changes, c.friction_events, c.backlash_events)
    };
    assert_eq!(m(&runs[0]), m(&runs[2]));
}

// ----------------------------------------------------------------------------------------
// The chattering guard.

/// A plant that does chatter: `x' = -1` for `x >= 0`, `+1` below, with the sign as its mode.
/// From `x = 0.0123` it reaches 0 at t = 0.0123 s, where the mode flips at every located
/// event (1e-12 s apart) without end: the run stops there with the chattering fault (the
/// failure instant within 1e-8 s of 0.0123 s), whatever the step, and the message says
/// that a smaller step does not help.
struct Zeno;

impl Plant for Zeno {
    type State = SVector<f64, 1>;
    type Mode = bool;
    fn initial_state(&self, q0: &Vector3<f64>, _q_dot0: &Vector3<f64>) -> Self::State {
        SVector::<f64, 1>::new(q0.x)
    }
    fn mode(&self, x: &Self::State) -> bool {
        x[0] >= 0.0
    }
    fn derivative(&self, _t: f64, _x: &Self::State, mode: bool, _u: &Vector3<f64>) -> Self::State {
        SVector::<f64, 1>::new(if mode { -1.0 } else { 1.0 })
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        Vector3::new(x[0], 0.0, 0.0)
    }
    fn velocity(&self, _x: &Self::State) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn acceleration(&self, _t: f64, _x: &Self::State, _m: bool, _u: &Vector3<f64>) -> Vector3<f64> {
        Vector3::zeros()
    }
}

#[test]
fn chattering_guard_stops_a_zeno_plant_and_says_the_step_does_not_help() {
    let reference = Reference {
        path: Path::Hold {
            pose: [0.0123, 0.0, 0.0],
        },
        heading: Heading::Constant { value: 0.0 },
    };
    for step in [1e-3, 1e-5] {
        let cfg = SimConfig {
            duration: 0.05,
            timing: Timing::sampled(0.01),
            integrator: Integrator::Rk4 { step },
            max_distance: 1e4,
            max_speed: 1e3,
        };
        let o = sim::Simulator {
            plant: &Zeno,
            sensor: &mut IdealSensor,
            actuator: &mut VoltageLimit::default(),
            config: cfg,
        }
        .run(
            &mut Constant(Vector3::zeros()),
            &reference,
            &Vector3::new(0.0123, 0.0, 0.0),
            &Vector3::zeros(),
        );
        let f = o.failure.expect("the guard stops the run");
        assert!((f.t - 0.0123).abs() < 1e-8, "{}", f.t);
        assert!(o.events.len() > sim::MAX_EVENTS_PER_INTERVAL);
        assert!(
            f.cause.contains("the plant's discrete mode changed"),
            "{}",
            f.cause
        );
        assert!(f.cause.contains("chattering"), "{}", f.cause);
        assert!(
            f.cause.contains("a smaller plant.step does not help"),
            "{}",
            f.cause
        );
        assert!(!f.cause.contains("try a smaller plant.step"), "{}", f.cause);
        // The last row is the sample before the fault.
        assert_eq!(o.records.last().map(|r| r.t), Some(0.01));
    }
}
