//! The controllers beside eq. (11) and the per-wheel model: identities derived by hand.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use approx::assert_relative_eq;
use nalgebra::{Matrix3, Vector3};
use omnipbc_core::{
    AdaptiveBias, ComputedTorque, ContactAware, Controller, EnergyShaping, Kinematic, Measurement,
    Model, PRegulator, PerWheelModel, RefSample, RobotParams,
};

fn model() -> Model<f64> {
    Model::new(RobotParams::paper()).unwrap()
}

fn sample() -> (Measurement<f64>, RefSample<f64>) {
    (
        Measurement {
            t: 12.0,
            q: Vector3::new(0.31, -0.52, 0.71),
            q_dot: Vector3::new(0.05, -0.12, 0.29),
            contact_radii: None,
        },
        RefSample {
            q: Vector3::new(0.3, -0.5, 0.64),
            q_dot: Vector3::new(0.06, -0.1, 0.32),
            q_ddot: Vector3::new(-0.01, 0.02, 0.0),
        },
    )
}

fn rot(th: f64) -> Matrix3<f64> {
    Model::world_from_body(th)
}

fn j() -> Matrix3<f64> {
    Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
}

/// With every L_i = L_0 the per-wheel matrices are the paper's M, C, D, B of eq. (5).
#[test]
fn per_wheel_model_reduces_to_eq_5() {
    let m = model();
    let pw = PerWheelModel::nominal(&m);
    for th in [0.0, 0.7, -2.1] {
        assert_relative_eq!(pw.mass(th), m.mass(), epsilon = 1e-12);
        assert_relative_eq!(pw.damping(th), m.damping(), epsilon = 1e-10);
        assert_relative_eq!(pw.coriolis(th, 0.4), m.coriolis(0.4), epsilon = 1e-12);
        assert_relative_eq!(pw.input(th), m.input(th), epsilon = 1e-14);
        assert_relative_eq!(pw.input_inverse(th), m.input_inverse(th), epsilon = 1e-12);
    }
}

/// The world-frame per-wheel model against the body equation integrated by hand:
/// V = R^T q', V' = M_b^-1 (beta2 A u - (beta1 A A^T + m theta' J) V), q'' = R V' + theta' R J V.
#[test]
fn per_wheel_model_matches_the_body_equation() {
    let m = model();
    let p = m.params();
    let l = [0.147, 0.236, 0.147];
    let pw = PerWheelModel::new(&m, l).unwrap();
    let q = Vector3::new(0.2, -0.1, 1.3);
    let q_dot = Vector3::new(0.11, -0.07, 0.4);
    let u = Vector3::new(3.0, -1.5, 2.2);
    let h = 0.5;
    let s = 3f64.sqrt() / 2.0;
    let a = Matrix3::new(-h, -h, 1.0, s, -s, 0.0, l[0], l[1], l[2]);
    let mb = Matrix3::from_diagonal(&Vector3::new(p.mass(), p.mass(), p.inertia()))
        + a * a.transpose() * m.beta0();
    let v = rot(q.z).transpose() * q_dot;
    let rhs = a * u * m.beta2() - (a * a.transpose() * m.beta1() + j() * (p.mass() * q_dot.z)) * v;
    let v_dot = mb.try_inverse().unwrap() * rhs;
    let q_ddot = rot(q.z) * v_dot + rot(q.z) * j() * v * q_dot.z;
    assert_relative_eq!(
        pw.acceleration(&q, &q_dot, &u).unwrap(),
        q_ddot,
        epsilon = 1e-10
    );
}

/// `dM/dt - 2 C` is skew-symmetric for unequal radii (dM/dt by central differences in theta).
#[test]
fn per_wheel_model_keeps_the_passivity_property() {
    let m = model();
    let pw = PerWheelModel::new(&m, [0.236, 0.147, 0.2]).unwrap();
    let (th, th_dot, h) = (0.9, 0.35, 1e-6);
    let m_dot = (pw.mass(th + h) - pw.mass(th - h)) / (2.0 * h) * th_dot;
    let n = m_dot - pw.coriolis(th, th_dot) * 2.0;
    assert_relative_eq!(n + n.transpose(), Matrix3::zeros(), epsilon = 1e-7);
    // and A A^T is no longer diagonal, so the test is not the trivial case
    assert!(pw.body_mass()[(0, 2)].abs() > 1e-3);
}

/// Contact-aware with L_1 = L_2 = L_3 = L_0 (or no radii measured) is the passivity law.
#[test]
fn contact_aware_with_l0_is_passivity() {
    let m = model();
    let kp = Vector3::new(20.0, 25.0, 30.0);
    let (mut meas, r) = sample();
    let pbc = EnergyShaping::passivity(m, kp).update(&meas, &r);
    let none = ContactAware::new(m, kp).update(&meas, &r);
    assert_eq!(none, ContactAware::new(m, kp).update(&meas, &r));
    assert_relative_eq!(none.u, pbc.u, epsilon = 1e-12);
    meas.contact_radii = Some([m.l0(); 3]);
    let l0 = ContactAware::new(m, kp).update(&meas, &r);
    assert_relative_eq!(l0.u, pbc.u, epsilon = 1e-12);
    assert_relative_eq!(l0.u_ff_vel, pbc.u_ff_vel, epsilon = 1e-12);
    assert_relative_eq!(l0.u_shaping, pbc.u_shaping, epsilon = 1e-12);
    // A radius that is not positive falls back to L_0.
    meas.contact_radii = Some([0.0, 0.2, 0.2]);
    let bad = ContactAware::new(m, kp).update(&meas, &r);
    assert_relative_eq!(bad.u, pbc.u, epsilon = 1e-12);
}

/// Contact-aware with unequal radii: B_L u is the virtual input of eq. (7) on the per-wheel model.
#[test]
fn contact_aware_is_eq_7_on_the_per_wheel_model() {
    let m = model();
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let (mut meas, r) = sample();
    let l = [0.147, 0.236, 0.236];
    meas.contact_radii = Some(l);
    let out = ContactAware::new(m, kp).update(&meas, &r);
    let pw = PerWheelModel::new(&m, l).unwrap();
    let th = meas.q.z;
    let e = meas.q - r.q;
    let tau = pw.mass(th) * r.q_ddot + (pw.coriolis(th, meas.q_dot.z) + pw.damping(th)) * r.q_dot
        - kp.component_mul(&e);
    assert_relative_eq!(pw.input(th) * out.u, tau, epsilon = 1e-10);
    let pbc = EnergyShaping::passivity(m, kp).update(&meas, &r);
    assert!((out.u - pbc.u).norm() > 1e-3);
}

/// Computed torque: B u = M (q_d'' - K_d e' - K_p e) + (C + D) q', and the parts add up.
#[test]
fn computed_torque_is_feedback_linearisation() {
    let m = model();
    let kp = Vector3::new(4.0, 5.0, 6.0);
    let kd = Vector3::new(2.0, 3.0, 1.0);
    let (meas, r) = sample();
    let out = ComputedTorque::new(m, kp, kd).update(&meas, &r);
    let e = meas.q - r.q;
    let ed = meas.q_dot - r.q_dot;
    let v = r.q_ddot - kd.component_mul(&ed) - kp.component_mul(&e);
    let tau = m.mass() * v + (m.coriolis(meas.q_dot.z) + m.damping()) * meas.q_dot;
    assert_relative_eq!(m.input(meas.q.z) * out.u, tau, epsilon = 1e-10);
    // Each part is its term (u is their sum by construction: issue 18).
    let b = m.input(meas.q.z);
    assert_relative_eq!(b * out.u_ff_acc, m.mass() * r.q_ddot, epsilon = 1e-10);
    assert_relative_eq!(
        b * out.u_ff_vel,
        (m.coriolis(meas.q_dot.z) + m.damping()) * meas.q_dot,
        epsilon = 1e-10
    );
    assert_relative_eq!(
        b * out.u_shaping,
        -(m.mass() * kp.component_mul(&e)),
        epsilon = 1e-10
    );
    assert_relative_eq!(
        b * out.u_damping,
        -(m.mass() * kd.component_mul(&ed)),
        epsilon = 1e-10
    );
    // Through eq. (5) the acceleration is exactly the commanded one.
    assert_relative_eq!(
        m.acceleration(&meas.q, &meas.q_dot, &out.u),
        v,
        epsilon = 1e-10
    );
    let cd = ComputedTorque::critically_damped(m, Vector3::new(2.0, 2.0, 3.0));
    assert_eq!(cd.kp(), Vector3::new(4.0, 4.0, 9.0));
    assert_eq!(cd.kd(), Vector3::new(4.0, 4.0, 6.0));
}

/// Remark 4: B u = -K_p e; no velocity and no reference derivative enters.
#[test]
fn p_regulator_is_remark_4() {
    let m = model();
    let kp = Vector3::new(20.0, 20.0, 10.0);
    let (mut meas, mut r) = sample();
    let a = PRegulator::new(m, kp).update(&meas, &r);
    assert_relative_eq!(
        m.input(meas.q.z) * a.u,
        -kp.component_mul(&(meas.q - r.q)),
        epsilon = 1e-12
    );
    meas.q_dot = Vector3::new(5.0, 5.0, 5.0);
    r.q_dot = Vector3::new(1.0, 2.0, 3.0);
    r.q_ddot = Vector3::new(1.0, 2.0, 3.0);
    assert_eq!(PRegulator::new(m, kp).update(&meas, &r).u, a.u);
}

/// Wheel kinematics by hand: wheel 3 drives along body x, wheels 1 and 2 at +-120 degrees;
/// a spin at 1 rad/s turns every wheel at L_0 / r.
#[test]
fn kinematic_wheel_speeds() {
    let m = model();
    let r = m.params().wheel_radius();
    let k = Kinematic::new(&m, Vector3::new(1.0, 1.0, 1.0), 0.0, 0.0, 1.0, 10.0, 0.01);
    let spin = k.wheel_speeds(0.3, &Vector3::new(0.0, 0.0, 1.0));
    assert_relative_eq!(spin, Vector3::repeat(m.l0() / r), epsilon = 1e-12);
    // Body x at heading 0.5 rad: world velocity (cos 0.5, sin 0.5) * 0.2 m/s.
    let w = k.wheel_speeds(
        0.5,
        &Vector3::new(0.2 * 0.5f64.cos(), 0.2 * 0.5f64.sin(), 0.0),
    );
    assert_relative_eq!(
        w,
        Vector3::new(-0.1 / r, -0.1 / r, 0.2 / r),
        epsilon = 1e-12
    );
}

/// Kinematic: on the reference with the measured speed equal to the desired one, u = kff w_d,
/// and B u = D q_d' when kff = beta1 r / beta2 (the nominal steady state); the integral is
/// clamped at its limit under a persistent error (anti-windup).
#[test]
fn kinematic_feedforward_and_anti_windup() {
    let m = model();
    let kff = Kinematic::model_feedforward(&m);
    let mut k = Kinematic::new(&m, Vector3::new(0.5, 0.5, 0.5), 2.0, 5.0, kff, 3.0, 0.01);
    let q_d_dot = Vector3::new(0.1, -0.05, 0.2);
    let r = RefSample {
        q: Vector3::new(0.1, 0.2, 0.4),
        q_dot: q_d_dot,
        q_ddot: Vector3::zeros(),
    };
    let meas = Measurement::new(0.0, r.q, q_d_dot);
    let out = k.update(&meas, &r);
    assert_relative_eq!(
        m.input(r.q.z) * out.u,
        m.damping() * q_d_dot,
        epsilon = 1e-10
    );
    assert_eq!(k.integral(), Vector3::zeros());
    // A robot held still while the reference moves: the integral saturates at 3 V.
    let still = Measurement::new(0.0, r.q, Vector3::zeros());
    for _ in 0..10_000 {
        k.update(&still, &r);
    }
    let i = k.integral();
    let w_d = k.wheel_speeds(r.q.z, &q_d_dot);
    for n in 0..3 {
        assert_relative_eq!(i[n], 3.0 * w_d[n].signum(), epsilon = 1e-12);
    }
    // The parts by their definitions: on the reference (e = 0) and still (w = 0), the
    // feedforward is (kff + kv) w(q_d'), the shaping part is the clamped integral alone, the
    // speed feedback is zero (u is their sum by construction: issue 18).
    let out = k.update(&still, &r);
    assert_eq!(out.u_ff_acc, Vector3::zeros());
    assert_relative_eq!(out.u_ff_vel, w_d * (kff + 2.0), epsilon = 1e-12);
    assert_relative_eq!(out.u_shaping, k.integral(), epsilon = 1e-12);
    assert_relative_eq!(out.u_shaping, i, epsilon = 1e-12);
    assert_eq!(out.u_damping, Vector3::zeros());
}

/// Adaptive: the first command is eq. (11) (the estimate starts at zero), and the estimate
/// stays inside the projection box.
#[test]
fn adaptive_starts_at_eq_11_and_respects_the_box() {
    let m = model();
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let (meas, r) = sample();
    let mut a = AdaptiveBias::new(m, kp, Vector3::repeat(50.0), 1.0, 0.4, 0.01);
    let first = a.update(&meas, &r);
    assert_relative_eq!(
        first.u,
        EnergyShaping::passivity(m, kp).update(&meas, &r).u,
        epsilon = 1e-12
    );
    for _ in 0..2000 {
        a.update(&meas, &r);
        assert!(a.estimate().amax() <= 0.4 + 1e-12);
    }
    assert!(
        a.estimate().amax() > 0.39,
        "a constant error drives the estimate to the box"
    );
}

/// f32 and f64 agree to single precision on every law.
#[test]
fn f32_and_f64_agree() {
    let m64 = model();
    let m32 = Model::new(RobotParams::<f32>::paper()).unwrap();
    let (meas, r) = sample();
    let meas32 = Measurement {
        t: meas.t as f32,
        q: meas.q.cast::<f32>(),
        q_dot: meas.q_dot.cast::<f32>(),
        contact_radii: Some([0.147, 0.236, 0.147]),
    };
    let meas64 = Measurement {
        contact_radii: Some([0.147, 0.236, 0.147]),
        ..meas
    };
    let r32 = RefSample {
        q: r.q.cast::<f32>(),
        q_dot: r.q_dot.cast::<f32>(),
        q_ddot: r.q_ddot.cast::<f32>(),
    };
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let kd = Vector3::new(4.0, 4.0, 2.0);
    let pairs: [(Vector3<f32>, Vector3<f64>); 5] = [
        (
            ComputedTorque::new(m32, kp.cast(), kd.cast())
                .update(&meas32, &r32)
                .u,
            ComputedTorque::new(m64, kp, kd).update(&meas64, &r).u,
        ),
        (
            PRegulator::new(m32, kp.cast()).update(&meas32, &r32).u,
            PRegulator::new(m64, kp).update(&meas64, &r).u,
        ),
        (
            Kinematic::new(&m32, kd.cast(), 2.0, 5.0, 5.8, 3.0, 0.01)
                .update(&meas32, &r32)
                .u,
            Kinematic::new(&m64, kd, 2.0, 5.0, 5.8, 3.0, 0.01)
                .update(&meas64, &r)
                .u,
        ),
        (
            ContactAware::new(m32, kp.cast()).update(&meas32, &r32).u,
            ContactAware::new(m64, kp).update(&meas64, &r).u,
        ),
        (
            AdaptiveBias::new(m32, kp.cast(), Vector3::repeat(50.0), 1.0, 1.0, 0.01)
                .update(&meas32, &r32)
                .u,
            AdaptiveBias::new(m64, kp, Vector3::repeat(50.0), 1.0, 1.0, 0.01)
                .update(&meas64, &r)
                .u,
        ),
    ];
    for (a, b) in pairs {
        let scale = b.amax().max(1.0);
        assert!((a.cast::<f64>() - b).amax() < 1e-4 * scale, "{a} vs {b}");
    }
}
