//! Eq. (12) and the passivity balance of eq. (9) along runs.

use nalgebra::Vector3;
use omnipbc_core::Model;
use omnipbc_core::{EnergyShaping, RobotParams};
use omnipbc_sim::metrics;
use omnipbc_sim::plant::NominalPlant;
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::sim::{self, IdealSensor, VoltageLimit};
use omnipbc_sim::stability::*;

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

/// The paper's scenario, 12 s (the heading ramp starts at 10 s), continuous control.
fn continuous_paper() -> Scenario {
    let text = PAPER
        .replace("duration = 30.0", "duration = 12.0")
        .replace("sample_time = 0.01", "sample_time = 0.0")
        .replace("windows = [[0.0, 10.0], [10.0, 30.0]]", "windows = []");
    Scenario::parse(&text, "paper-continuous.toml")
        .expect("valid")
        .0
}

/// Eq. (12) on the nominal plant with continuous control: dV/dt = -e'^T D e' at every
/// row to round-off, and the passivity balance closes to the quadrature error.
#[test]
fn nominal_continuous_run_holds_eq_12_to_round_off() {
    let run = report::run(&continuous_paper());
    assert!(run.failure.is_none());
    let st = metrics::stability_check(&run.lyapunov).expect("rows");
    assert!(st.identity_holds, "{st:?}");
    assert!(st.rate_residual_relative < 1e-12, "{st:?}");
    let p = passivity_check(&passivity_samples(&run.model, &run.records, false)).expect("rows");
    assert!(p.inequality_holds, "{p:?}");
    assert!(p.dissipated_energy > 0.0);
    assert!(p.balance_residual_relative < 1e-4, "{p:?}");
}

/// A plant heavier than the controller's model (m = 40 kg against 33 kg): the residual of
/// eq. (12) is, per row, `e'^T (M - M') q''` (M' the plant's), derived from eq. (5) of the
/// plant and eq. (11): the controller's `C` does not depend on m, so only M differs.
#[test]
fn heavier_plant_gives_the_expected_residual() {
    let s = continuous_paper();
    let nominal = Model::new(s.robot).expect("valid");
    let mut heavy = RobotParams::paper().spec();
    heavy.mass = 40.0;
    let plant = Model::new(RobotParams::try_from(heavy).expect("valid")).expect("valid");
    let kp = Vector3::from(s.controller.law.spec().kp());
    let mut ctrl = EnergyShaping::passivity(nominal, kp);
    let q0 = Vector3::from(s.initial_pose.expect("pose"));
    let out = sim::Simulator {
        plant: &NominalPlant { model: plant },
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::clamp(None),
        config: report::sim_config(&s),
    }
    .run(&mut ctrl, &s.reference, &q0, &Vector3::zeros());
    assert!(out.failure.is_none());
    let lyap = metrics::lyapunov_samples(&nominal, &kp, &Vector3::zeros(), &out.records);
    let dm = nominal.mass_diag() - plant.mass_diag();
    assert!(dm.x < 0.0 && dm.z == 0.0);
    let mut biggest: f64 = 0.0;
    for (r, l) in out.records.iter().zip(&lyap) {
        let e_dot = r.q_dot - r.reference.q_dot;
        let expected = e_dot.dot(&dm.component_mul(&r.q_ddot));
        let got = l.rate_direct - l.rate_identity;
        assert!(
            (got - expected).abs() <= 1e-12 + 1e-7 * expected.abs(),
            "t = {}: residual {got}, expected {expected}",
            r.t
        );
        biggest = biggest.max(expected.abs());
    }
    let st = metrics::stability_check(&lyap).expect("rows");
    assert!(!st.identity_holds, "{st:?}");
    assert!(st.rate_residual_max_abs > 1e3 * f64::EPSILON * st.lyapunov_max);
    assert!((st.rate_residual_max_abs - biggest).abs() <= 1e-7 * biggest);
    // The plant is still passive: its own balance holds.
    let p = passivity_check(&passivity_samples(&plant, &out.records, false)).expect("rows");
    assert!(p.inequality_holds, "{p:?}");
}

/// Issue 18, item 1: a record in which the storage rises from 0 to 100 J with nothing
/// supplied. The old flag (`min_margin >= -residual`) held here by construction.
#[test]
fn issue18_storage_rising_with_nothing_supplied_fails() {
    let samples: Vec<PassivitySample> = (0..=10)
        .map(|k| PassivitySample {
            t: k as f64,
            storage: 10.0 * k as f64,
            supplied: 0.0,
            dissipated: 0.0,
            exchanged: 0.0,
        })
        .collect();
    let p = passivity_check(&samples).expect("rows");
    assert!(!p.inequality_holds, "{p:?}");
    assert_eq!(p.min_margin, -100.0);
    assert_eq!(p.min_margin_t, 10.0);
    assert_eq!(p.inequality_tolerance, 100.0 * PASSIVITY_RELATIVE_TOLERANCE);
    // The same storage, supplied: it holds, with zero margin.
    let supplied: Vec<PassivitySample> = samples
        .iter()
        .map(|s| PassivitySample {
            supplied: s.storage,
            exchanged: s.storage,
            ..*s
        })
        .collect();
    assert!(passivity_check(&supplied).expect("rows").inequality_holds);
}

/// The plant of eq. (5) with its damping reversed, `M q'' = B u - C q' + D q'`: an energy
/// source. Along it `H_0(t) - H_0(0) = S(t) + int q'^T D q'`, so the storage exceeds the
/// supply by the (positive) `W_D` that the nominal balance would dissipate: the check
/// must fail, with the final margin `S - Delta H_0 = -W_D` to the quadrature error
/// (-307.7 J against W_D = 328.2 J over 0.1 s).
#[test]
fn issue18_negative_damping_plant_is_not_passive() {
    use nalgebra::SVector;
    use omnipbc_sim::plant::Plant;
    struct Source(NominalPlant);
    impl Plant for Source {
        type State = SVector<f64, 6>;
        type Mode = ();
        fn initial_state(&self, q0: &Vector3<f64>, v0: &Vector3<f64>) -> Self::State {
            self.0.initial_state(q0, v0)
        }
        fn mode(&self, _x: &Self::State) {}
        fn derivative(&self, t: f64, x: &Self::State, _m: (), u: &Vector3<f64>) -> Self::State {
            let a = self.acceleration(t, x, (), u);
            let v = self.velocity(x);
            SVector::<f64, 6>::new(v.x, v.y, v.z, a.x, a.y, a.z)
        }
        fn pose(&self, x: &Self::State) -> Vector3<f64> {
            self.0.pose(x)
        }
        fn velocity(&self, x: &Self::State) -> Vector3<f64> {
            self.0.velocity(x)
        }
        fn acceleration(&self, t: f64, x: &Self::State, _m: (), u: &Vector3<f64>) -> Vector3<f64> {
            let m = self.0.model;
            let v = self.velocity(x);
            // + 2 M^-1 D q' turns -D q' into +D q'.
            self.0.acceleration(t, x, (), u)
                + 2.0
                    * m.damping_diag()
                        .component_mul(&v)
                        .component_div(&m.mass_diag())
        }
    }
    let s = continuous_paper();
    let model = Model::new(s.robot).expect("valid");
    let kp = Vector3::from(s.controller.law.spec().kp());
    let mut ctrl = EnergyShaping::passivity(model, kp);
    let mut cfg = report::sim_config(&s);
    cfg.duration = 0.1;
    let out = sim::Simulator {
        plant: &Source(NominalPlant { model }),
        sensor: &mut IdealSensor,
        actuator: &mut VoltageLimit::clamp(None),
        config: cfg,
    }
    .run(
        &mut ctrl,
        &s.reference,
        &Vector3::from(s.initial_pose.expect("pose")),
        &Vector3::zeros(),
    );
    assert!(out.failure.is_none(), "{:?}", out.failure);
    let samples = passivity_samples(&model, &out.records, false);
    let p = passivity_check(&samples).expect("rows");
    assert!(!p.inequality_holds, "{p:?}");
    assert!(p.min_margin < -10.0 * p.inequality_tolerance, "{p:?}");
    let last = samples.last().expect("rows");
    let final_margin = last.supplied - (last.storage - samples[0].storage);
    assert!(
        // The run grows like exp(D t / M): the trapezoid on its rows is good to ~6 %.
        (final_margin + last.dissipated).abs() <= 0.1 * last.dissipated,
        "margin {final_margin}, W_D {}",
        last.dissipated
    );
}

/// The inequality holds on every scenario of the paper, and the margin it leaves,
/// `S - Delta H_0`, is the dissipated energy `W_D` (eq. 9's balance) to the quadrature error.
#[test]
fn issue18_passivity_holds_on_the_paper_runs_with_w_d_as_margin() {
    for text in [
        PAPER,
        include_str!("../../../../scenarios/paper-circle.toml"),
        include_str!("../../../../scenarios/paper-circle-noise.toml"),
        include_str!("../../../../scenarios/paper-experiment.toml"),
    ] {
        let s = Scenario::parse(text, "paper.toml").expect("valid").0;
        let run = report::run(&s);
        assert!(run.failure.is_none(), "{}", s.name);
        let p = run.metrics().passivity.expect("rows");
        assert!(p.inequality_holds, "{}: {p:?}", s.name);
        // On the nominal plant the balance closes to the quadrature error; on the wheels
        // plant (switched contact radii) M, D and B are the nominal ones and it closes to
        // about 1 % (the switched radii change them).
        let closes = if matches!(s.plant.model, omnipbc_sim::scenario::PlantModel::Nominal) {
            1e-4
        } else {
            2e-2
        };
        let margin = p.supplied_energy - p.storage_change;
        assert!(margin > 0.0 && p.min_margin > -p.inequality_tolerance);
        assert!(
            (margin - p.dissipated_energy).abs() <= closes * p.dissipated_energy,
            "{}: margin {margin}, W_D {}",
            s.name,
            p.dissipated_energy
        );
        eprintln!("{}: {p:?}", s.name);
    }
}

/// The heading's `sin_cos` a record keeps for the passivity balance is `q.z.sin_cos()` bit
/// for bit, on the nominal plant (whose step shares it) and on the switched per-wheel plant;
/// a record copied with another pose (`Record { q, ..*r }`, as the odometry estimate and the
/// plots do) gets its own heading's pair, not the stale one it carries.
#[test]
fn a_records_heading_sin_cos_is_its_own_headings() {
    let switched = include_str!("../../../../scenarios/paper-circle.toml");
    for (name, text) in [("nominal", PAPER), ("switched", switched)] {
        let s = Scenario::parse(text, "paper.toml").expect("valid").0;
        let run = report::run(&s);
        assert!(run.failure.is_none(), "{name}");
        let bits = |(a, b): (f64, f64)| (a.to_bits(), b.to_bits());
        for r in &run.records {
            let held = r.heading_sin_cos.of(r.q.z);
            assert_eq!(bits(held), bits(r.q.z.sin_cos()), "{name} t = {}", r.t);
            let moved = sim::Record {
                q: r.q + Vector3::new(0.0, 0.0, 0.25),
                ..*r
            };
            let theirs = moved.heading_sin_cos.of(moved.q.z);
            assert_eq!(
                bits(theirs),
                bits(moved.q.z.sin_cos()),
                "{name} t = {}",
                r.t
            );
        }
    }
}
