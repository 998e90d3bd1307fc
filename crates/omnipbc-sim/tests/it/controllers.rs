//! The controllers beside eq. (11) in closed loop on the nominal plant, against closed forms.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use nalgebra::{SVector, Vector3};
use omnipbc_core::{
    AdaptiveBias, ComputedTorque, Controller, EnergyShaping, Heading, Kinematic, Model, PRegulator,
    Path, Reference, RobotParams, Trajectory,
};
use omnipbc_sim::plant::{NominalPlant, Plant};
use omnipbc_sim::sim::{
    IdealSensor, Integrator, Record, SimConfig, Simulator, Timing, VoltageLimit,
};

fn model() -> Model<f64> {
    Model::new(RobotParams::paper()).unwrap()
}

fn continuous(duration: f64) -> SimConfig {
    SimConfig {
        duration,
        timing: Timing::Continuous {
            output_interval: 0.01,
        },
        integrator: Integrator::Dopri5 {
            rtol: 1e-11,
            atol: 1e-13,
            max_step: 0.01,
        },
        max_distance: 1e4,
        max_speed: 1e3,
    }
}

fn sampled(duration: f64) -> SimConfig {
    SimConfig {
        duration,
        timing: Timing::sampled(0.01),
        integrator: Integrator::Rk4 { step: 0.001 },
        max_distance: 1e4,
        max_speed: 1e3,
    }
}

fn circle_spinning() -> Reference<f64> {
    Reference {
        path: Path::Circle {
            radius: 0.8,
            period: 30.0,
            center: [0.0, 0.0],
            phase: 0.0,
        },
        heading: Heading::Ramp {
            start: 0.0,
            rate: 0.32,
            initial: 0.0,
            smoothing: 0.0,
        },
    }
}

fn run<P: Plant, C: Controller<f64>>(
    plant: &P,
    c: &mut C,
    reference: &Reference<f64>,
    q0: Vector3<f64>,
    v0: Vector3<f64>,
    cfg: &SimConfig,
) -> Vec<Record> {
    let o = Simulator {
        plant,
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::clamp(None),
        config: *cfg,
    }
    .run(c, reference, &q0, &v0);
    assert!(o.failure.is_none(), "{:?}", o.failure);
    o.records
}

/// Computed torque on eq. (5), continuous time, on a circle with the heading turning at
/// 0.32 rad/s from t = 0 (so C != 0): every axis obeys e'' + kd e' + kp e = 0. With kp = 4,
/// kd = 2 (zeta = 1/2, omega_n = 2) the closed form is
/// e(t) = exp(-t) (e0 cos(wt) + (v0 + e0) / w sin(wt)), w = sqrt(3).
#[test]
fn computed_torque_error_is_the_closed_form() {
    let m = model();
    let reference = circle_spinning();
    let e0 = Vector3::new(0.05, -0.03, 0.1);
    let v0 = Vector3::new(-0.02, 0.04, 0.05);
    let r0 = reference.sample(0.0);
    let mut c = ComputedTorque::new(m, Vector3::repeat(4.0), Vector3::repeat(2.0));
    let rec = run(
        &NominalPlant { model: m },
        &mut c,
        &reference,
        r0.q + e0,
        r0.q_dot + v0,
        &continuous(8.0),
    );
    let w = 3f64.sqrt();
    let mut worst: f64 = 0.0;
    for r in &rec {
        let t = r.t;
        let expected = (e0 * (w * t).cos() + (v0 + e0) * ((w * t).sin() / w)) * (-t).exp();
        worst = worst.max(((r.q - r.reference.q) - expected).amax());
    }
    assert!(worst < 1e-8, "deviation from the closed form {worst:e}");
}

/// Remark 4's regulator drives the robot to a held pose. With no heading error, theta stays
/// put, C = 0, and each translational axis obeys m e'' + d e' + k e = 0: an overdamped
/// closed form with the roots of the quadratic.
#[test]
fn p_regulator_converges_to_the_hold_pose() {
    let m = model();
    let hold = [0.5, -0.2, 0.3];
    let reference = Reference {
        path: Path::Hold { pose: hold },
        heading: Heading::Constant { value: 0.0 },
    };
    let kp = 20.0;
    let e0 = Vector3::new(0.1, -0.05, 0.0);
    let mut c = PRegulator::new(m, Vector3::repeat(kp));
    let rec = run(
        &NominalPlant { model: m },
        &mut c,
        &reference,
        Vector3::from(hold) + e0,
        Vector3::zeros(),
        &continuous(60.0),
    );
    let (mm, d) = (m.mass_diag().x, m.damping_diag().x);
    let disc = (d * d - 4.0 * mm * kp).sqrt();
    let (s1, s2) = ((-d + disc) / (2.0 * mm), (-d - disc) / (2.0 * mm));
    // e(0) = e0, e'(0) = 0: e = e0 (s2 exp(s1 t) - s1 exp(s2 t)) / (s2 - s1).
    let mut worst: f64 = 0.0;
    for r in &rec {
        let f = (s2 * (s1 * r.t).exp() - s1 * (s2 * r.t).exp()) / (s2 - s1);
        worst = worst.max(((r.q - Vector3::from(hold)) - e0 * f).amax());
    }
    assert!(worst < 1e-8, "deviation from the closed form {worst:e}");
    let last = rec.last().unwrap();
    let final_error = (last.q - Vector3::from(hold)).amax();
    // exp(s1 60) with s1 ~ -0.138 1/s: about 2.5e-4 of the initial 0.1 m.
    assert!(final_error < 1e-4 * 0.3, "final error {final_error:e}");
}

/// The plant of eq. (5) with a constant unknown voltage per wheel added at the motors:
/// M q'' + (C + D) q' = B (u + delta).
struct BiasedPlant {
    inner: NominalPlant,
    delta: Vector3<f64>,
}

impl Plant for BiasedPlant {
    type State = SVector<f64, 6>;
    type Mode = ();
    fn initial_state(&self, q0: &Vector3<f64>, v0: &Vector3<f64>) -> Self::State {
        self.inner.initial_state(q0, v0)
    }
    fn mode(&self, _x: &Self::State) {}
    fn derivative(&self, t: f64, x: &Self::State, _m: (), u: &Vector3<f64>) -> Self::State {
        self.inner.derivative(t, x, (), &(u + self.delta))
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        self.inner.pose(x)
    }
    fn velocity(&self, x: &Self::State) -> Vector3<f64> {
        self.inner.velocity(x)
    }
    fn acceleration(&self, t: f64, x: &Self::State, _m: (), u: &Vector3<f64>) -> Vector3<f64> {
        self.inner.acceleration(t, x, (), &(u + self.delta))
    }
}

fn max_error_after(rec: &[Record], t0: f64) -> f64 {
    rec.iter()
        .filter(|r| r.t >= t0)
        .map(|r| (r.q - r.reference.q).xy().norm())
        .fold(0.0, f64::max)
}

/// A constant wheel bias the controller does not know: passivity keeps an error of the order
/// of |K_p^-1 B delta| (less, since B delta turns with the heading and the slow poles
/// average it); the adaptive law learns delta (the estimate converges to the value injected,
/// up to the sampling) and removes the error.
#[test]
fn adaptive_learns_a_constant_wheel_bias() {
    let m = model();
    let delta = Vector3::new(0.6, -0.4, 0.3);
    let plant = BiasedPlant {
        inner: NominalPlant { model: m },
        delta,
    };
    let reference = circle_spinning();
    let r0 = reference.sample(0.0);
    let kp = Vector3::repeat(20.0);
    let cfg = sampled(120.0);
    let mut pbc = EnergyShaping::passivity(m, kp);
    let rec_p = run(&plant, &mut pbc, &reference, r0.q, r0.q_dot, &cfg);
    let mut ad = AdaptiveBias::new(m, kp, Vector3::repeat(200.0), 0.5, 2.0, 0.01);
    let rec_a = run(&plant, &mut ad, &reference, r0.q, r0.q_dot, &cfg);
    // The static error |K_p^-1 B delta| in the plane, for scale.
    let static_err = (m.input(0.0) * delta / 20.0).xy().norm();
    let ep = max_error_after(&rec_p, 90.0);
    let ea = max_error_after(&rec_a, 90.0);
    assert!(ep > 0.2 * static_err, "passivity error {ep:e}");
    assert!(ea < 1e-3 * ep, "adaptive error {ea:e} vs passivity {ep:e}");
    assert!(
        (ad.estimate() - delta).amax() < 0.05 * delta.amax(),
        "{}",
        ad.estimate()
    );
}

/// The kinematic controller on eq. (5) with kff = beta1 r / beta2: a straight line at constant
/// velocity is an equilibrium (e = 0, I = 0), and from an offset start the error decays.
#[test]
fn kinematic_tracks_a_line() {
    let m = model();
    let reference = Reference {
        path: Path::Line {
            start: [0.0, 0.0],
            velocity: [0.2, -0.1],
        },
        heading: Heading::Constant { value: 0.4 },
    };
    let kff = Kinematic::model_feedforward(&m);
    let mk = || Kinematic::new(&m, Vector3::repeat(1.0), kff, 2.0, kff, 5.0, 0.01);
    let r0 = reference.sample(0.0);
    let plant = NominalPlant { model: m };
    let rec = run(&plant, &mut mk(), &reference, r0.q, r0.q_dot, &sampled(5.0));
    let on = rec
        .iter()
        .map(|r| (r.q - r.reference.q).amax())
        .fold(0.0, f64::max);
    assert!(on < 1e-12, "on the reference the error stays zero: {on:e}");
    let e0 = Vector3::new(0.05, 0.05, -0.05);
    let rec = run(
        &plant,
        &mut mk(),
        &reference,
        r0.q + e0,
        r0.q_dot,
        &sampled(20.0),
    );
    let last = rec.last().unwrap();
    assert!((last.q - last.reference.q).amax() < 1e-3 * e0.amax());
}

/// The simulator's eq. (11) takes the measured heading's `sin_cos` through the one its plant
/// shares (`EnergyShaping::update_rotated`): its voltages equal the core controller's own
/// `update` bit for bit at every record of the paper's nominal run, with the ideal sensor
/// (the measured heading is the plant's) and with pose noise (it is not), each record asked
/// twice (the second time the shared value is the measured heading's).
#[test]
fn the_simulators_eq_11_is_the_core_controllers_bit_for_bit() {
    let paper = include_str!("../../../../scenarios/paper-circle-nominal.toml");
    let noisy = format!("{paper}\n[sensor]\npose_noise = [0.001, 0.001, 0.002]\nseed = 7\n");
    for (text, noise) in [(paper.to_string(), false), (noisy, true)] {
        let s = omnipbc_sim::scenario::Scenario::parse(&text, "paper.toml")
            .unwrap()
            .0;
        let run = omnipbc_sim::report::run(&s);
        assert!(run.failure.is_none());
        let mut any = s.controller.build(s.model);
        assert!(matches!(
            any,
            omnipbc_sim::controllers::AnyController::EnergyShaping(_)
        ));
        let mut core = EnergyShaping::passivity(s.model, Vector3::new(20.0, 20.0, 20.0));
        let mut noisy_rows = 0;
        for r in &run.records {
            noisy_rows += usize::from(r.measurement.q.z != r.q.z);
            let expected = core.update(&r.measurement, &r.reference).u;
            for _ in 0..2 {
                let got = any.update(&r.measurement, &r.reference).u;
                assert_eq!(
                    got.map(f64::to_bits),
                    expected.map(f64::to_bits),
                    "t = {}",
                    r.t
                );
            }
        }
        // With noise the measured heading is another than the plant's at (almost) every row.
        assert_eq!(noisy_rows > 2900, noise, "{noisy_rows}");
        assert!(noise || noisy_rows == 0, "{noisy_rows}");
    }
}
