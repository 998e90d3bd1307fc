//! Contact-aware control on a switched per-wheel plant built in this test: each wheel's
//! contact radius jumps between D_in and D_out on a fixed schedule (a stand-in for the
//! wheel-angle rule of the per-wheel plant), and the sensor reports the radii, as the
//! paper's absolute encoders would.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use nalgebra::{SVector, Vector3};
use omnipbc_core::{
    ContactAware, Controller, EnergyShaping, Measurement, Model, PerWheelModel, Reference,
    RobotParams, Trajectory,
};
use omnipbc_sim::plant::Plant;
use omnipbc_sim::sim::{Integrator, Record, Sensor, SimConfig, Simulator, Timing, VoltageLimit};

const D_IN: f64 = 0.147;
const D_OUT: f64 = 0.236;
/// s between contact changes.
const PERIOD: f64 = 0.37;

/// State `[q, q', t]`; mode k = floor(t / PERIOD) picks the radii from the bits of 5k mod 8.
struct SwitchedPlant {
    model: Model<f64>,
}

impl SwitchedPlant {
    fn radii(mode: u8) -> [f64; 3] {
        core::array::from_fn(|i| if (mode >> i) & 1 == 1 { D_OUT } else { D_IN })
    }
}

impl Plant for SwitchedPlant {
    type State = SVector<f64, 7>;
    type Mode = u8;
    fn initial_state(&self, q0: &Vector3<f64>, v0: &Vector3<f64>) -> Self::State {
        SVector::<f64, 7>::from_column_slice(&[q0.x, q0.y, q0.z, v0.x, v0.y, v0.z, 0.0])
    }
    fn mode(&self, x: &Self::State) -> u8 {
        (((x[6] / PERIOD).floor() as u64 * 5) % 8) as u8
    }
    fn derivative(&self, _t: f64, x: &Self::State, mode: u8, u: &Vector3<f64>) -> Self::State {
        let a = self.acceleration(0.0, x, mode, u);
        SVector::<f64, 7>::from_column_slice(&[x[3], x[4], x[5], a.x, a.y, a.z, 1.0])
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        Vector3::new(x[0], x[1], x[2])
    }
    fn velocity(&self, x: &Self::State) -> Vector3<f64> {
        Vector3::new(x[3], x[4], x[5])
    }
    fn acceleration(&self, _t: f64, x: &Self::State, mode: u8, u: &Vector3<f64>) -> Vector3<f64> {
        PerWheelModel::new(&self.model, Self::radii(mode))
            .unwrap()
            .acceleration(&self.pose(x), &self.velocity(x), u)
            .unwrap()
    }
}

/// Reads the true state and the true radii.
struct RadiiSensor;

impl Sensor<SwitchedPlant> for RadiiSensor {
    fn measure(&mut self, t: f64, p: &SwitchedPlant, x: &SVector<f64, 7>) -> Measurement<f64> {
        let mut m = Measurement::new(t, p.pose(x), p.velocity(x));
        m.contact_radii = Some(SwitchedPlant::radii(p.mode(x)));
        m
    }
}

fn run<C: Controller<f64>>(c: &mut C, timing: Timing) -> (Vec<Record>, usize) {
    run_from(c, timing, Vector3::zeros())
}

/// As `run`, starting at `q_d(0) + e0`.
fn run_from<C: Controller<f64>>(
    c: &mut C,
    timing: Timing,
    e0: Vector3<f64>,
) -> (Vec<Record>, usize) {
    let model = Model::new(RobotParams::paper()).unwrap();
    let reference = Reference::paper(2.0);
    let r0 = reference.sample(0.0);
    let cfg = SimConfig {
        duration: 30.0,
        timing,
        integrator: Integrator::Dopri5 {
            rtol: 1e-10,
            atol: 1e-12,
            max_step: 0.01,
        },
        max_distance: 1e4,
        max_speed: 1e3,
    };
    let o = Simulator {
        plant: &SwitchedPlant { model },
        sensor: &mut RadiiSensor,
        actuator: &mut VoltageLimit::clamp(None),
        config: cfg,
    }
    .run(c, &reference, &(r0.q + e0), &r0.q_dot);
    assert!(o.failure.is_none(), "{:?}", o.failure);
    (o.records, o.events.len())
}

fn max_errors(rec: &[Record], t0: f64) -> (f64, f64) {
    rec.iter()
        .filter(|r| r.t >= t0)
        .fold((0.0, 0.0), |(a, b), r| {
            let e = r.q - r.reference.q;
            (f64::max(a, e.xy().norm()), f64::max(b, e.z.abs()))
        })
}

/// From an exact start on a C^2 reference, contact-aware control with the true radii keeps
/// e = 0 through every contact switch (in each mode the closed loop is eq. (8) on the
/// per-wheel model, and with e = e' = 0 at a switch nothing jumps); the passivity law with
/// L_0 does not. Continuous-time control, so that sampling adds no error of its own.
#[test]
fn contact_aware_tracks_exactly_through_switches() {
    let model = Model::new(RobotParams::paper()).unwrap();
    let kp = Vector3::repeat(20.0);
    let cont = Timing::Continuous {
        output_interval: 0.01,
    };
    let (rec_c, events) = run(&mut ContactAware::new(model, kp), cont);
    let (rec_p, _) = run(&mut EnergyShaping::passivity(model, kp), cont);
    assert!(events > 50, "{events} contact switches");
    let (ec, hc) = max_errors(&rec_c, 10.0);
    let (ep, hp) = max_errors(&rec_p, 10.0);
    assert!(
        ec < 1e-7 && hc < 1e-7,
        "contact-aware: {ec:e} m, {hc:e} rad"
    );
    assert!(ep > 1e-4 && hp > 1e-4, "passivity: {ep:e} m, {hp:e} rad");
}

/// With 10 ms sampling (zero-order hold) contact-aware is no longer exact but its maximum
/// errors in [10, 30] s stay well below the passivity law's.
#[test]
fn contact_aware_beats_passivity_sampled() {
    let model = Model::new(RobotParams::paper()).unwrap();
    let kp = Vector3::repeat(20.0);
    let sampled = Timing::sampled(0.01);
    let (rec_c, _) = run(&mut ContactAware::new(model, kp), sampled);
    let (rec_p, _) = run(&mut EnergyShaping::passivity(model, kp), sampled);
    let (ec, hc) = max_errors(&rec_c, 10.0);
    let (ep, hp) = max_errors(&rec_p, 10.0);
    eprintln!(
        "[10, 30] s, max translation / heading error: passivity {:.3} mm / {:.3} mrad, contact-aware {:.3} mm / {:.3} mrad",
        1e3 * ep,
        1e3 * hp,
        1e3 * ec,
        1e3 * hc
    );
    assert!(ec < 0.2 * ep && hc < 0.2 * hp);
}

/// The energy check on the switched plant: from an offset start, at every output sample
/// (each inside one contact mode) `dV/dt` computed from its definition with the plant's true
/// `e''` equals `-e'^T D_L e'` to round-off relative to its largest value (the stability
/// check's measure; section 2 of docs/comparison.md), and over the run `V`
/// falls by orders of magnitude although it may jump at switches.
#[test]
fn contact_aware_energy_check() {
    let model = Model::new(RobotParams::paper()).unwrap();
    let kp = Vector3::repeat(20.0);
    let e0 = Vector3::new(0.05, -0.03, 0.1);
    let cont = Timing::Continuous {
        output_interval: 0.01,
    };
    let (rec, _) = run_from(&mut ContactAware::new(model, kp), cont, e0);
    let plant = SwitchedPlant { model };
    let (mut worst, mut scale): (f64, f64) = (0.0, 0.0);
    let mut v = Vec::new();
    for r in &rec {
        // Output samples that fall on a switch instant (t = 0.37 k) are ambiguous between
        // the two modes (the plant's clock state is t up to round-off): skip them.
        let phase = r.t / PERIOD;
        if (phase - phase.round()).abs() < 1e-9 {
            continue;
        }
        let x = plant.initial_state(&r.q, &r.q_dot);
        let mut x = x;
        x[6] = r.t;
        let pw = PerWheelModel::new(&model, SwitchedPlant::radii(plant.mode(&x))).unwrap();
        let th = r.q.z;
        let e = r.q - r.reference.q;
        let ed = r.q_dot - r.reference.q_dot;
        let edd = r.q_ddot - r.reference.q_ddot;
        let direct = pw.lyapunov_rate_direct(th, r.q_dot.z, &kp, &e, &ed, &edd);
        let identity = -ed.dot(&(pw.damping(th) * ed));
        worst = worst.max((direct - identity).abs());
        scale = scale.max(identity.abs());
        v.push(pw.lyapunov(th, &kp, &e, &ed));
    }
    assert!(worst < 1e-9 * scale, "residual {worst:e} of {scale:e}");
    assert!(
        v.last().unwrap() < &(1e-3 * v[0]),
        "V from {} to {}",
        v[0],
        v.last().unwrap()
    );
}

/// The comparison on the real per-wheel plant (`scenarios/paper-circle.toml`: switched MY wheel-II
/// contact from the wheel angles, 10 ms sampling): the contact-aware law, fed the radii the
/// absolute encoders read, cuts the maximum errors in [10, 30] s well below passivity's.
#[test]
fn contact_aware_beats_passivity_on_the_switched_wheels_plant() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/paper-circle.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let metrics = |kind: &str| {
        let t = text.replace("kind = \"passivity\"", &format!("kind = \"{kind}\""));
        let (s, _) = omnipbc_sim::scenario::Scenario::parse(&t, "paper-circle").unwrap();
        let run = omnipbc_sim::report::run(&s);
        assert!(run.failure.is_none());
        let m = run.metrics();
        assert!(m.contact_switches > 20, "the plant switches");
        let w = m.windows.iter().find(|w| w.start == 10.0).unwrap().metrics;
        (w.max_translation_error_m, w.max_heading_error_rad)
    };
    let (tp, hp) = metrics("passivity");
    let (tc, hc) = metrics("contact-aware");
    eprintln!("[10, 30] s: passivity {tp:.4} m {hp:.4} rad; contact-aware {tc:.4} m {hc:.4} rad");
    assert!(
        tc < 0.2 * tp,
        "translation: contact-aware {tc} vs passivity {tp}"
    );
    assert!(
        hc < 0.3 * hp,
        "heading: contact-aware {hc} vs passivity {hp}"
    );
}
