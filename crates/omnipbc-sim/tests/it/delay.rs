//! The measurement-to-actuation delay (`controller.actuation_delay`) against hand-computed
//! sequences, against a run whose controller is fed earlier samples, and against the delayed
//! loop's exact one-sample map.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use crate::closed_loop::{Counter, Integrator3, Still};
use nalgebra::{Matrix2, Vector2, Vector3};
use omnipbc_core::{
    ControlOutput, Controller, EnergyShaping, Measurement, Model, RefSample, Reference, RobotParams,
};
use omnipbc_sim::analysis::{delayed_map, sampled_map, spectral_radius};
use omnipbc_sim::plant::NominalPlant;
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::sim::{IdealSensor, Integrator, SimConfig, Simulator, Timing, VoltageLimit};
use std::collections::VecDeque;

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

/// Plant `x' = u`, the controller outputs its call count `k` (clamped to 5.5 V). With a delay
/// `d = w T + f` the motors hold `u_{k-w-1}` on `[t_k, t_k + f)` and `u_{k-w}` after (0 V
/// before the first command arrives), so `x_k = sum_{j<k} f u_{j-w-1} + (T - f) u_{j-w}`
/// exactly (RK4 integrates a constant exactly, and a step that straddled the arrival would
/// mix the two voltages). The record shows the voltage applied just after `t_k`; the command
/// column is still `k`.
#[test]
fn a_delayed_voltage_arrives_whole_and_fractional_samples_later() {
    let ts = 0.01;
    // (delay, RK4 step, whole samples, fraction) with the split worked by hand.
    let cases = [
        (0.0, 0.01, 0i64, 0.0),
        (0.003, 0.01, 0, 0.003),
        (0.013, 0.0025, 1, 0.003),
        (0.02, 0.01, 2, 0.0),
        (0.0275, 0.005, 2, 0.0075),
    ];
    for (delay, step, w, f) in cases {
        let timing = Timing::Sampled { period: ts, delay };
        let (whole, fraction) = timing.delay_split();
        assert_eq!(whole as i64, w, "delay {delay}");
        assert!((fraction - f).abs() < 1e-15, "delay {delay}: {fraction}");
        let mut c = Counter { calls: Vec::new() };
        let out = Simulator {
            plant: &Integrator3,
            sensor: &mut IdealSensor,
            actuator: &mut VoltageLimit::clamp(Some(5.5)),
            config: SimConfig {
                duration: 0.2,
                timing,
                integrator: Integrator::Rk4 { step },
                max_distance: 1e9,
                max_speed: 1e9,
            },
        }
        .run(&mut c, &Still, &Vector3::zeros(), &Vector3::zeros());
        assert!(out.failure.is_none());
        assert_eq!(out.records.len(), 21);
        let u = |i: i64| if i < 0 { 0.0 } else { (i as f64).min(5.5) };
        let mut x = 0.0;
        for (k, r) in out.records.iter().enumerate() {
            let k = k as i64;
            assert!(
                (r.q.x - x).abs() < 1e-12,
                "delay {delay}, k = {k}: x = {} vs {x}",
                r.q.x
            );
            let applied = if f > 0.0 { u(k - w - 1) } else { u(k - w) };
            assert_eq!(r.u.x, applied, "delay {delay}, k = {k}: recorded voltage");
            assert_eq!(
                r.command.u.x, k as f64,
                "the command is the controller's own"
            );
            x += f * u(k - w - 1) + (ts - f) * u(k - w);
        }
    }
}

/// A controller that returns what `inner` would have computed `lag` samples earlier (zero
/// before that): the delay built into the law instead of the loop.
struct Lagged<C> {
    inner: C,
    lag: usize,
    past: VecDeque<(Measurement<f64>, RefSample<f64>)>,
}

impl<C: Controller<f64>> Controller<f64> for Lagged<C> {
    fn update(&mut self, m: &Measurement<f64>, r: &RefSample<f64>) -> ControlOutput<f64> {
        self.past.push_back((*m, *r));
        if self.past.len() > self.lag {
            let (m0, r0) = self.past.pop_front().unwrap();
            self.inner.update(&m0, &r0)
        } else {
            let z = Vector3::zeros();
            ControlOutput {
                u: z,
                u_ff_acc: z,
                u_ff_vel: z,
                u_shaping: z,
                u_damping: z,
            }
        }
    }
}

/// A delay of one (and of three) whole samples equals the undelayed loop whose controller is
/// fed the measurement and reference of one (three) samples before, row for row and bit for
/// bit: the paper's passivity law (memoryless) on the nominal plant, paper circle with the
/// heading ramp at 10 s, 24 V limit.
#[test]
fn a_delay_of_whole_samples_equals_a_controller_fed_earlier_samples() {
    let model = Model::new(RobotParams::paper()).unwrap();
    let plant = NominalPlant { model };
    let reference = Reference::paper(0.0);
    let law = || EnergyShaping::passivity(model, Vector3::new(20.0, 20.0, 20.0));
    let q0 = Vector3::new(0.8, 0.0, 0.0);
    let run = |timing: Timing, ctrl: &mut dyn Controller<f64>| {
        Simulator {
            plant: &plant,
            sensor: &mut IdealSensor,
            actuator: &mut VoltageLimit::clamp(Some(24.0)),
            config: SimConfig {
                duration: 12.0,
                timing,
                integrator: Integrator::Rk4 { step: 0.001 },
                max_distance: 1e3,
                max_speed: 1e3,
            },
        }
        .run(&mut &mut *ctrl, &reference, &q0, &Vector3::zeros())
    };
    for lag in [1usize, 3] {
        let delayed = run(
            Timing::Sampled {
                period: 0.01,
                delay: 0.01 * lag as f64,
            },
            &mut law(),
        );
        let mut lagged_law = Lagged {
            inner: law(),
            lag,
            past: VecDeque::new(),
        };
        let lagged = run(Timing::sampled(0.01), &mut lagged_law);
        assert!(delayed.failure.is_none() && lagged.failure.is_none());
        assert_eq!(delayed.records.len(), 1201);
        for (a, b) in delayed.records.iter().zip(&lagged.records) {
            assert_eq!(
                (a.q, a.q_dot, a.u),
                (b.q, b.q_dot, b.u),
                "lag {lag}, t = {}",
                a.t
            );
        }
        // And the delay does change the run.
        let undelayed = run(Timing::sampled(0.01), &mut law());
        let diff = delayed
            .records
            .iter()
            .zip(&undelayed.records)
            .map(|(a, b)| (a.q - b.q).amax())
            .fold(0.0, f64::max);
        assert!(diff > 1e-5, "lag {lag}: {diff}");
    }
}

/// One axis `m e'' + d e' = tau` held over `s`: `Phi`, `Gamma` written out here from the
/// solution of the linear ODE (independently of the crate's own helper).
fn by_hand(m: f64, d: f64, s: f64) -> (Matrix2<f64>, Vector2<f64>) {
    let a = d / m;
    let e = (-a * s).exp();
    let phi = Matrix2::new(1.0, (1.0 - e) / a, 0.0, e);
    let gamma = Vector2::new((s - (1.0 - e) / a) / d, (1.0 - e) / d);
    (phi, gamma)
}

/// The delayed loop's map: with no delay it is `sampled_map`; with one whole sample its
/// three eigenvalues are roots of `det(z (z I - Phi) + Gamma K) = 0` (the z-transform of
/// `x_{k+1} = Phi x_k - Gamma K x_{k-1}`); and the simulator's regulation run on the nominal
/// plant from 0.1 m of error, delay 13 ms (one sample and 3 ms), follows `z_{k+1} = A z_k`
/// with `z = [e, e', tau_{k-1}, tau_{k-2}]`.
#[test]
fn the_delayed_map_is_the_simulated_delayed_loop() {
    let model = Model::new(RobotParams::paper()).unwrap();
    let (m, d) = (model.mass_diag().x, model.damping_diag().x);
    let (kp, kd, ts) = (20.0, 0.0, 0.01);
    let a0 = delayed_map(m, d, kp, kd, ts, 0, 0.0);
    assert!((a0.fixed_view::<2, 2>(0, 0) - sampled_map(m, d, kp, kd, ts)).amax() < 1e-15);
    assert_eq!(a0.nrows(), 2);

    let (phi, gamma) = by_hand(m, d, ts);
    let k = nalgebra::RowVector2::new(kp, kd);
    let a1 = delayed_map(m, d, kp, kd, ts, 1, 0.0);
    assert_eq!(a1.nrows(), 3);
    let eig = a1.complex_eigenvalues();
    let c = |x: f64| nalgebra::Complex::new(x, 0.0);
    for z in eig.iter() {
        let phi_c = phi.map(c);
        let gk = (gamma * k).map(c);
        let mat = (Matrix2::identity().map(c) * *z - phi_c) * *z + gk;
        let det = mat[(0, 0)] * mat[(1, 1)] - mat[(0, 1)] * mat[(1, 0)];
        assert!(det.norm() < 1e-12, "z = {z}: det = {det}");
    }

    // The simulator against z_{k+1} = A z_k.
    let (whole, fraction) = (1, 0.003);
    let a = delayed_map(m, d, kp, kd, ts, whole, fraction);
    assert_eq!(a.nrows(), 4);
    let plant = NominalPlant { model };
    let mut ctrl = EnergyShaping::passivity(model, Vector3::new(kp, kp, kp));
    let out = Simulator {
        plant: &plant,
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::clamp(None),
        config: SimConfig {
            duration: 3.0,
            timing: Timing::Sampled {
                period: ts,
                delay: 0.013,
            },
            integrator: Integrator::Rk4 { step: 0.0005 },
            max_distance: 1e3,
            max_speed: 1e3,
        },
    }
    .run(
        &mut ctrl,
        &Still,
        &Vector3::new(0.1, 0.0, 0.0),
        &Vector3::zeros(),
    );
    assert!(out.failure.is_none());
    let mut z = nalgebra::DVector::from_vec(vec![0.1, 0.0, 0.0, 0.0]);
    let mut worst = 0.0f64;
    for r in &out.records {
        worst = worst
            .max((r.q.x - z[0]).abs())
            .max((r.q_dot.x - z[1]).abs() * ts);
        assert_eq!((r.q.y, r.q.z), (0.0, 0.0), "the other axes stay at rest");
        z = &a * &z;
    }
    assert!(worst < 1e-10, "worst deviation {worst}");
    // The run decays, as the map's spectral radius below 1 says.
    let rho = spectral_radius(&a);
    assert!(rho < 1.0, "{rho}");
    assert!(out.records.last().unwrap().q.x.abs() < 0.1);
}

/// The loader: `controller.actuation_delay` reaches the timing (also of the `[compare]`
/// kinds), and the load-time check of the sampled loop takes it into account: computed
/// torque with `kp = 3600`, `kd = 120` at 10 ms is stable without a delay (radius 0.598, no
/// warning) and with 20 ms of delay its delayed map has radius > 1: warned, and the run
/// diverges.
#[test]
fn the_delay_key_reaches_the_timing_and_the_sampled_loop_check() {
    let with = |table: &str| PAPER.replace("sample_time = 0.01", table);
    let (s, _) =
        Scenario::parse(&with("sample_time = 0.01\nactuation_delay = 0.005"), "d").unwrap();
    assert_eq!(
        s.controller.timing,
        Timing::Sampled {
            period: 0.01,
            delay: 0.005
        }
    );
    // metrics.json echoes the delay, and only when there is one.
    let short = |t: &str| {
        t.replace("duration = 30.0", "duration = 0.1")
            .replace("windows = [[0.0, 10.0], [10.0, 30.0]]", "windows = []")
    };
    let json = |s: &Scenario| serde_json::to_value(report::run(s).metrics()).unwrap();
    let (d, _) = Scenario::parse(
        &short(&with("sample_time = 0.01\nactuation_delay = 0.005")),
        "d",
    )
    .unwrap();
    assert_eq!(json(&d)["actuation_delay_s"], serde_json::json!(0.005));
    let (plain, _) = Scenario::parse(&short(PAPER), "p").unwrap();
    assert!(json(&plain).get("actuation_delay_s").is_none());
    let ct = |delay: f64| {
        with(&format!("sample_time = 0.01\nactuation_delay = {delay:?}")).replace(
            "kind = \"passivity\"\nkp = [20.0, 20.0, 20.0]",
            "kind = \"computed-torque\"\nkp = [3600.0, 3600.0, 3600.0]\nkd = [120.0, 120.0, 120.0]",
        )
    };
    let model = Model::new(RobotParams::paper()).unwrap();
    let (m, dd) = (model.mass_diag().x, model.damping_diag().x);
    for delay in [0.0, 0.02] {
        let (s, warnings) = Scenario::parse(&ct(delay), "ct").unwrap();
        // Computed torque's held command: M kp on e, M kd - D on e'.
        let rho = spectral_radius(&delayed_map(
            m,
            dd,
            m * 3600.0,
            m * 120.0 - dd,
            0.01,
            (delay / 0.01).round() as usize,
            0.0,
        ));
        let warned = warnings.iter().any(|w| w.key == "controller.sample_time");
        assert_eq!(
            warned,
            rho >= 1.0,
            "delay {delay}: radius {rho}, {warnings:?}"
        );
        assert_eq!(warned, delay > 0.0, "delay {delay}: radius {rho}");
        let run = report::run(&s);
        assert_eq!(
            run.failure.is_some(),
            warned,
            "delay {delay}: {:?}",
            run.failure
        );
    }
}
