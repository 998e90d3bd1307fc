//! The controller of eq. (11) and the trajectories.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use approx::assert_relative_eq;
use nalgebra::Vector3;
use omnipbc_core::{
    Controller, EnergyShaping, Heading, Measurement, Model, Path, RefSample, Reference,
    RobotParams, Trajectory,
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

/// B u reproduces the virtual input of eq. (7), and each part is its term of eq. (11).
#[test]
fn virtual_input_is_eq_7() {
    let m = model();
    let kp = Vector3::new(20.0, 25.0, 30.0);
    let (meas, r) = sample();
    let out = EnergyShaping::passivity(m, kp).update(&meas, &r);
    let tau = m.input(meas.q.z) * out.u;
    let e = meas.q - r.q;
    let expected = m.mass() * r.q_ddot + (m.coriolis(meas.q_dot.z) + m.damping()) * r.q_dot
        - kp.component_mul(&e);
    assert_relative_eq!(tau, expected, epsilon = 1e-12);
    // Each part is its term of eq. (11) through B (u is their sum by construction, so the
    // sum is not asserted: issue 18).
    let b = m.input(meas.q.z);
    assert_relative_eq!(b * out.u_ff_acc, m.mass() * r.q_ddot, epsilon = 1e-12);
    assert_relative_eq!(
        b * out.u_ff_vel,
        (m.coriolis(meas.q_dot.z) + m.damping()) * r.q_dot,
        epsilon = 1e-12
    );
    assert_relative_eq!(b * out.u_shaping, -kp.component_mul(&e), epsilon = 1e-12);
    assert_eq!(out.u_damping, Vector3::zeros());
}

/// Energy shaping reads no translational velocity: changing x', y' leaves u unchanged.
#[test]
fn passivity_reads_only_theta_dot() {
    let m = model();
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let (mut meas, r) = sample();
    let a = EnergyShaping::passivity(m, kp).update(&meas, &r).u;
    meas.q_dot.x += 1.0;
    meas.q_dot.y -= 2.0;
    let b = EnergyShaping::passivity(m, kp).update(&meas, &r).u;
    assert_eq!(a, b);
    meas.q_dot.z += 0.1;
    let c = EnergyShaping::passivity(m, kp).update(&meas, &r).u;
    assert_ne!(a, c);
}

/// PD+ adds exactly -K_d e' to the virtual input.
#[test]
fn pd_plus_adds_damping() {
    let m = model();
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let kd = Vector3::new(5.0, 6.0, 0.5);
    let (meas, r) = sample();
    let a = EnergyShaping::passivity(m, kp).update(&meas, &r);
    let b = EnergyShaping::pd_plus(m, kp, kd).update(&meas, &r);
    let dtau = m.input(meas.q.z) * (b.u - a.u);
    assert_relative_eq!(
        dtau,
        -kd.component_mul(&(meas.q_dot - r.q_dot)),
        epsilon = 1e-12
    );
}

/// The f32 controller (what a microcontroller runs) agrees with f64 to f32 precision.
#[test]
fn f32_agrees_with_f64() {
    let kp = Vector3::new(20.0, 20.0, 20.0);
    let (meas, r) = sample();
    let u64 = EnergyShaping::passivity(model(), kp).update(&meas, &r).u;
    let m32 = Model::new(RobotParams::<f32>::paper()).unwrap();
    let meas32 = Measurement {
        t: meas.t as f32,
        q: meas.q.cast::<f32>(),
        q_dot: meas.q_dot.cast::<f32>(),
        contact_radii: None,
    };
    let r32 = RefSample {
        q: r.q.cast::<f32>(),
        q_dot: r.q_dot.cast::<f32>(),
        q_ddot: r.q_ddot.cast::<f32>(),
    };
    let u32 = EnergyShaping::passivity(m32, kp.cast::<f32>())
        .update(&meas32, &r32)
        .u;
    for i in 0..3 {
        assert!(
            (u32[i] as f64 - u64[i]).abs() < 1e-4 * (1.0 + u64[i].abs()),
            "{u32} vs {u64}"
        );
    }
}

fn refs() -> Vec<Reference<f64>> {
    let ramp = Heading::Ramp {
        start: 10.0,
        rate: 0.32,
        initial: 0.1,
        smoothing: 0.0,
    };
    let smooth = Heading::Ramp {
        start: 10.0,
        rate: 0.32,
        initial: 0.1,
        smoothing: 2.0,
    };
    vec![
        Reference {
            path: Path::Circle {
                radius: 0.8,
                period: 30.0,
                center: [0.1, -0.2],
                phase: 0.3,
            },
            heading: ramp,
        },
        Reference {
            path: Path::Lemniscate {
                size: 1.2,
                period: 20.0,
                center: [0.0, 0.5],
            },
            heading: smooth,
        },
        Reference {
            path: Path::Line {
                start: [1.0, 2.0],
                velocity: [0.1, -0.3],
            },
            heading: Heading::Constant { value: 0.4 },
        },
    ]
}

/// Velocity and acceleration are the derivatives of position (central differences), away
/// from breakpoints.
#[test]
fn trajectory_derivatives_are_consistent() {
    let h = 1e-5;
    for r in refs() {
        for &t in &[0.5, 3.0, 9.0, 10.7, 11.3, 17.0, 29.0] {
            let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
            let v = (c.q - a.q) / (2.0 * h);
            let acc = (c.q_dot - a.q_dot) / (2.0 * h);
            assert_relative_eq!(v, b.q_dot, epsilon = 1e-7);
            assert_relative_eq!(acc, b.q_ddot, epsilon = 1e-6);
        }
    }
}

/// The paper's circle: x_d = 0.8 cos(pi t / 15), y_d = 0.8 sin(pi t / 15); theta_d = 0.32 (t - 10)
/// after 10 s; right-continuous at the ramp's start with no acceleration impulse.
#[test]
fn paper_reference() {
    let r = Reference::<f64>::paper(0.0);
    let t: f64 = 7.3;
    let s = r.sample(t);
    assert_relative_eq!(
        s.q.x,
        0.8 * (std::f64::consts::PI * t / 15.0).cos(),
        epsilon = 1e-15
    );
    assert_relative_eq!(
        s.q.y,
        0.8 * (std::f64::consts::PI * t / 15.0).sin(),
        epsilon = 1e-15
    );
    assert_eq!(s.q.z, 0.0);
    let at = r.sample(10.0);
    assert_eq!((at.q.z, at.q_dot.z, at.q_ddot.z), (0.0, 0.32, 0.0));
    let before = r.sample(10.0 - 1e-9);
    assert_eq!(before.q_dot.z, 0.0);
    assert_relative_eq!(r.sample(25.0).q.z, 0.32 * 15.0, epsilon = 1e-14);
    assert_eq!(r.next_breakpoint(3.0), Some(10.0));
    assert_eq!(r.next_breakpoint(10.0), None);
}

/// The smoothed ramp is C2 at both ends of the blend and lags the sharp ramp by T_s / 2.
#[test]
fn smoothed_ramp_is_twice_differentiable() {
    let h: Heading<f64> = Heading::Ramp {
        start: 10.0,
        rate: 0.32,
        initial: 0.0,
        smoothing: 2.0,
    };
    for t0 in [10.0, 12.0] {
        let (a, b) = (h.eval(t0 - 1e-9), h.eval(t0 + 1e-9));
        assert!(
            (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-8 && (a.2 - b.2).abs() < 1e-8,
            "{a:?} {b:?}"
        );
    }
    assert_relative_eq!(h.eval(20.0).0, 0.32 * (20.0 - 10.0 - 1.0), epsilon = 1e-14);
}
