//! A plant's own held-input RK4 step ([`Plant::rk4_held`]) against the definition: classical
//! RK4 ([`rk4_step`]) on the plant's derivative with the voltage held.

use nalgebra::{SVector, Vector3};
use omnipbc_core::{Model, RobotParams};
use omnipbc_sim::ode::rk4_step;
use omnipbc_sim::plant::{small_sin_cos, NominalPlant, Plant};
use proptest::prelude::*;

fn plant() -> NominalPlant {
    NominalPlant {
        model: Model::new(RobotParams::<f64>::paper()).expect("paper robot"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn the_nominal_held_step_is_rk4_on_eq_5(
        q in prop::array::uniform3(-10.0f64..10.0),
        v in prop::array::uniform3(-2.0f64..2.0),
        u in prop::array::uniform3(-24.0f64..24.0),
        h in 1e-5f64..5e-3,
    ) {
        let p = plant();
        let x = SVector::<f64, 6>::new(q[0], q[1], q[2], v[0], v[1], v[2]);
        let u = Vector3::from(u);
        let fast = p.rk4_held(0.0, &x, (), &u, h);
        let mut f = |t: f64, xx: &SVector<f64, 6>| p.derivative(t, xx, (), &u);
        let reference = rk4_step(&mut f, 0.0, &x, h);
        // Round-off only: the two differ in the order of operations, not in the method.
        for i in 0..6 {
            let scale = x[i].abs().max(reference[i].abs()).max(1.0);
            prop_assert!(
                (fast[i] - reference[i]).abs() <= 1e-14 * scale,
                "component {}: {} vs {}", i, fast[i], reference[i]
            );
        }
    }

    #[test]
    fn small_sin_cos_is_sin_cos(d in -0.05f64..0.05) {
        let (s, c) = small_sin_cos(d);
        let (s_ref, c_ref) = d.sin_cos();
        prop_assert!((s - s_ref).abs() <= 2.0 * f64::EPSILON * s_ref.abs(), "{} {}", s, s_ref);
        prop_assert!((c - c_ref).abs() <= 2.0 * f64::EPSILON, "{} {}", c, c_ref);
    }
}

/// A step whose heading changes by more than the series' range still takes the exact
/// trigonometry (theta' = 40 rad/s over 1 ms: 0.04 rad per stage).
#[test]
fn a_fast_turn_takes_the_exact_trigonometry() {
    let p = plant();
    let x = SVector::<f64, 6>::new(0.0, 0.0, 1.0, 0.5, -0.3, 40.0);
    let u = Vector3::new(5.0, -3.0, 2.0);
    let fast = p.rk4_held(0.0, &x, (), &u, 1e-3);
    let mut f = |t: f64, xx: &SVector<f64, 6>| p.derivative(t, xx, (), &u);
    let reference = rk4_step(&mut f, 0.0, &x, 1e-3);
    assert!((fast - reference).amax() <= 1e-13, "{fast} {reference}");
}
