//! The held-voltage integrator (`integrator = "held-gauss"`): the heading in closed form, the
//! translation by three-stage Gauss-Legendre collocation. Its expected values come from
//! classical RK4 on eq. (5) at a step a thousand times finer (an independent computation of the
//! same equation, whose own error is far below the tolerances), and from the method's order.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use nalgebra::{SVector, Vector3};
use omnipbc_core::{Model, RobotParams};
use omnipbc_sim::ode::rk4_step;
use omnipbc_sim::plant::{HeldGauss, NominalPlant, Plant};
use omnipbc_sim::report;
use omnipbc_sim::scenario::{Integrator, Scenario};

type State = SVector<f64, 6>;

fn plant() -> NominalPlant {
    NominalPlant {
        model: Model::new(RobotParams::<f64>::paper()).expect("paper robot"),
    }
}

/// Eq. (5) under the held `u` over `h`, by RK4 in `n` steps.
fn fine(p: &NominalPlant, x: &State, u: &Vector3<f64>, h: f64, n: usize) -> State {
    let mut f = |t: f64, xx: &State| p.derivative(t, xx, (), u);
    let mut y = *x;
    for i in 0..n {
        y = rk4_step(&mut f, i as f64 * h / n as f64, &y, h / n as f64);
    }
    y
}

/// A state that moves and turns, and a voltage whose heading torque differs from the one
/// that holds its turn rate, so that both the translation and the heading have a transient.
fn moving() -> (State, Vector3<f64>) {
    (
        State::new(0.4, -0.3, 1.1, 0.3, -0.2, 2.0),
        Vector3::new(6.0, -4.0, 9.0),
    )
}

#[test]
fn the_heading_is_exact_and_the_translation_of_order_six() {
    let p = plant();
    let (x, u) = moving();
    let mut errors = Vec::new();
    for h in [0.02, 0.01, 0.005] {
        let mut cache = None;
        let y = p.held_step(0.0, &x, (), &u, h, &mut cache);
        let r = fine(&p, &x, &u, h, 4000);
        // The heading and its rate: closed form, so round-off against the fine RK4.
        assert!(
            (y[2] - r[2]).abs() < 1e-13,
            "h {h}: theta {} vs {}",
            y[2],
            r[2]
        );
        assert!(
            (y[5] - r[5]).abs() < 1e-12,
            "h {h}: theta' {} vs {}",
            y[5],
            r[5]
        );
        let e = [0, 1, 3, 4]
            .iter()
            .map(|&i| (y[i] - r[i]).abs())
            .fold(0.0, f64::max);
        errors.push(e);
    }
    // Local error of an order-6 method: O(h^7), 128 times smaller per halving as h -> 0
    // (85 and 104 here, at |d / m| h = 0.88 and 0.44 on the way there); an order-5 step
    // would give at most 64.
    let ratios: Vec<f64> = errors.windows(2).map(|w| w[0] / w[1]).collect();
    assert!(
        ratios[0] > 64.0 && ratios[1] > ratios[0] && ratios[1] < 140.0,
        "error ratios per halving {ratios:?} ({errors:?}): not the h^7 of an order-6 step"
    );
}

#[test]
fn the_step_reuses_its_coefficients_only_where_they_fit() {
    let p = plant();
    let (x, u) = moving();
    let mut cache = Some(HeldGauss::new(&p.model, 0.005));
    // A step of another length must not run on the cached coefficients.
    let y = p.held_step(0.0, &x, (), &u, 0.01, &mut cache);
    let z = p.held_step(0.0, &x, (), &u, 0.01, &mut None);
    assert_eq!(y, z);
    assert_eq!(cache.map(|c| c.step()), Some(0.01));
    // Nor on another robot's.
    let mut spec = RobotParams::<f64>::paper().spec();
    spec.mass *= 2.0;
    let heavy = NominalPlant {
        model: Model::new(RobotParams::try_from(spec).unwrap()).unwrap(),
    };
    let a = heavy.held_step(0.0, &x, (), &u, 0.01, &mut cache);
    let b = heavy.held_step(0.0, &x, (), &u, 0.01, &mut None);
    assert_eq!(a, b);
    assert_ne!(a, y);
}

/// `scenarios/paper-circle-nominal.toml` with `edit` (from, to) applied and its `[plant]`
/// table replaced by `plant_table`.
fn paper_nominal_text(plant_table: &str, edit: Option<(&str, &str)>) -> String {
    let path = format!(
        "{}/../../scenarios/paper-circle-nominal.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut text = std::fs::read_to_string(path).unwrap();
    if let Some((from, to)) = edit {
        text = text.replace(from, to);
    }
    let start = text.find("[plant]").unwrap();
    let end = start + text[start..].find("\n[initial]").unwrap();
    format!("{}{plant_table}{}", &text[..start], &text[end..])
}

fn paper_nominal(plant_table: &str) -> Scenario {
    Scenario::parse(
        &paper_nominal_text(plant_table, None),
        "paper-circle-nominal.toml",
    )
    .unwrap()
    .0
}

#[test]
fn one_step_per_sample_reproduces_the_paper_run() {
    // The default step of held-gauss is the sample time: one step per 10 ms.
    let held = paper_nominal("[plant]\nmodel = \"nominal\"\nintegrator = \"held-gauss\"\n");
    assert!(matches!(held.plant.integrator, Integrator::HeldGauss { step } if step == 0.01));
    // RK4 at 0.5 ms is within 1e-10 of the converged metrics (docs/simulator.md's ladder).
    let rk4 = paper_nominal("[plant]\nmodel = \"nominal\"\nintegrator = \"rk4\"\nstep = 0.0005\n");
    let (a, b) = (report::run(&held), report::run(&rk4));
    assert!(a.failure.is_none() && b.failure.is_none());
    let worst = |f: fn(&omnipbc_sim::Record) -> Vector3<f64>| {
        a.records
            .iter()
            .zip(&b.records)
            .map(|(x, y)| (f(x) - f(y)).amax())
            .fold(0.0, f64::max)
    };
    let (dq, dv) = (worst(|r| r.q), worst(|r| r.q_dot));
    // The largest difference is the first sample's transient: the robot starts at rest,
    // 0.17 m/s behind the reference. Gauss' stability function is the (3, 3) Pade
    // approximant of e^z, off by (3!)^2 / (6! 7!) |z|^7 = 3.2e-8 relative at z = -(d / m) h
    // = -0.44, so about 3.2e-8 x 0.17 m/s = 5e-9 m/s, and h times that in the pose.
    assert!(
        dv < 1e-8,
        "held-gauss at 10 ms vs RK4 at 0.5 ms: velocity {dv:e}"
    );
    assert!(
        dq < 2e-10,
        "held-gauss at 10 ms vs RK4 at 0.5 ms: pose {dq:e}"
    );
    // The sub-step check of eq. (12) rebuilds held-gauss's own steps (one per sample, so
    // the left limit at each t_k+1), and finds what it finds with RK4: between the samples
    // of this run the held voltage is not the law's, so the identity does not hold there.
    let (_, sampled) = omnipbc_sim::sampled::for_run(&a);
    let sub = sampled.unwrap().substeps.unwrap();
    assert_eq!(sub.reproduction_error_max, 0.0, "{sub:?}");
    assert_eq!(sub.substeps, 3000);
    let (_, sampled) = omnipbc_sim::sampled::for_run(&b);
    let rk4_sub = sampled.unwrap().substeps.unwrap();
    assert!(!sub.identity_holds && !rk4_sub.identity_holds);
}

fn error(plant_table: &str, text_edit: Option<(&str, &str)>) -> (String, String) {
    let text = paper_nominal_text(plant_table, text_edit);
    match Scenario::parse(&text, "bad.toml") {
        Ok(_) => panic!("accepted: {plant_table}"),
        Err(e) => (e.key().to_string(), e.to_string()),
    }
}

#[test]
fn held_gauss_is_refused_where_it_does_not_apply() {
    let (key, msg) = error(
        "[plant]\nmodel = \"wheels\"\nintegrator = \"held-gauss\"\n",
        None,
    );
    assert_eq!(key, "plant.integrator", "{msg}");
    assert!(msg.contains("nominal plant only"), "{msg}");
    let (key, msg) = error(
        "[plant]\nmodel = \"nominal\"\nintegrator = \"held-gauss\"\n",
        Some(("sample_time = 0.01\n", "sample_time = 0.0\n")),
    );
    assert_eq!(key, "plant.integrator", "{msg}");
    assert!(msg.contains("continuous controller"), "{msg}");
    let (key, msg) = error(
        "[plant]\nmodel = \"nominal\"\nintegrator = \"held-gauss\"\nstep = 0.003\n",
        None,
    );
    assert_eq!(key, "plant.step", "{msg}");
    let (key, msg) = error(
        "[plant]\nmodel = \"nominal\"\nintegrator = \"held-gauss\"\nrtol = 1e-9\n",
        None,
    );
    assert_eq!(key, "plant.rtol", "{msg}");
    assert!(msg.contains("held-gauss takes step"), "{msg}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
    /// Over random states, voltages and steps up to one 10 ms sample: the heading to
    /// round-off, the translation within the bound of its stability function. Gauss' (3, 3)
    /// Pade approximant of e^z is off by (3!)^2 / (6! 7!) |z|^7 <= 3.2e-8 at |z| = (d / m) h
    /// <= 0.44, applied to the velocity's transient, whose size is at most |v_0| + |v_inf|
    /// (v_inf: the held voltage's steady speed, |B_0 u| / d); the bound allows three times
    /// that, and h times it in the position.
    #[test]
    fn the_held_gauss_step_follows_eq_5(
        q in proptest::prelude::prop::array::uniform3(-10.0f64..10.0),
        v in proptest::prelude::prop::array::uniform3(-1.0f64..1.0),
        u in proptest::prelude::prop::array::uniform3(-24.0f64..24.0),
        h in 1e-4f64..0.01,
    ) {
        let p = plant();
        let x = State::new(q[0], q[1], q[2], v[0], v[1], v[2]);
        let u = Vector3::from(u);
        let y = p.held_step(0.0, &x, (), &u, h, &mut None);
        let r = fine(&p, &x, &u, h, 2000);
        let body = p.model.body_input() * u;
        let d = p.model.damping_diag();
        let transient = v[0].hypot(v[1]) + body.x.hypot(body.y) / d.x;
        let speed_bound = 1e-7 * transient + 1e-13;
        proptest::prop_assert!((y[2] - r[2]).abs() <= 1e-13 * (1.0 + r[2].abs()));
        proptest::prop_assert!((y[5] - r[5]).abs() <= 1e-12 * (1.0 + r[5].abs()));
        for i in [3, 4] {
            proptest::prop_assert!(
                (y[i] - r[i]).abs() <= speed_bound,
                "velocity {}: {} vs {} (bound {:e})", i, y[i], r[i], speed_bound
            );
        }
        for i in [0, 1] {
            proptest::prop_assert!(
                (y[i] - r[i]).abs() <= speed_bound * h + 1e-14 * (1.0 + r[i].abs()),
                "position {}: {} vs {}", i, y[i], r[i]
            );
        }
    }
}
