//! A plant's own held-input RK4 step ([`Plant::rk4_held`]) against the definition: classical
//! RK4 ([`rk4_step`]) on the plant's derivative with the voltage held.

use nalgebra::{SVector, Vector3};
use omnipbc_core::{Model, RobotParams};
use omnipbc_sim::ode::rk4_step;
use omnipbc_sim::plant::{small_sin_cos, NominalPlant, Plant};
use omnipbc_sim::wheels::{
    state, Contact, ContactMode, WheelsMode, WheelsOptions, WheelsPlant, WheelsState,
};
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

/// The paper's robot on its switched contacts (0.147 and 0.236 m), no optional physics.
fn switched_wheels(switch_angle: f64) -> WheelsPlant {
    let model = Model::new(RobotParams::<f64>::paper()).expect("paper robot");
    WheelsPlant::new(
        model,
        Contact::Switched {
            inner: 0.147,
            outer: 0.236,
            switch_angle,
            phase: [0.0, 0.0, 0.0],
        },
        WheelsOptions::default(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// The per-wheel plant's own step (9 of its 18 components, one `sin_cos`) is RK4 on its
    /// derivative, in every contact mode; the components it does not integrate keep their
    /// values exactly, as RK4 leaves a component whose derivative is 0.
    #[test]
    fn the_wheels_held_step_is_rk4_on_its_derivative(
        q in prop::array::uniform3(-10.0f64..10.0),
        v in prop::array::uniform3(-2.0f64..2.0),
        phi in prop::array::uniform3(-50.0f64..50.0),
        u in prop::array::uniform3(-24.0f64..24.0),
        bits in 0u8..8,
        h in 1e-5f64..1e-2,
    ) {
        let p = switched_wheels(std::f64::consts::PI);
        let mut x = WheelsState::zeros();
        for i in 0..3 {
            x[state::POSE + i] = q[i];
            x[state::VELOCITY + i] = v[i];
            x[state::WHEEL_ANGLE + i] = phi[i];
        }
        let mode = WheelsMode::from(ContactMode(bits));
        let u = Vector3::from(u);
        let fast = p.rk4_held(0.0, &x, mode, &u, h);
        let mut f = |t: f64, xx: &WheelsState| p.derivative(t, xx, mode, &u);
        let reference = rk4_step(&mut f, 0.0, &x, h);
        for i in 0..18 {
            let scale = x[i].abs().max(reference[i].abs()).max(1.0);
            prop_assert!(
                (fast[i] - reference[i]).abs() <= 1e-14 * scale,
                "component {}: {} vs {}", i, fast[i], reference[i]
            );
        }
        prop_assert_eq!(fast.fixed_rows::<9>(9).into_owned(), x.fixed_rows::<9>(9).into_owned());
        // Its acceleration is the derivative's q'' rows, to the round-off of the terms they
        // sum: the drive term alone reaches beta2 |M^-1 A| 24 V, some hundreds of m/s^2 and
        // rad/s^2 (bounded here by 1e3).
        let acc = p.acceleration(0.0, &x, mode, &u);
        let dx = p.derivative(0.0, &x, mode, &u);
        for i in 0..3 {
            let d = dx[state::VELOCITY + i];
            prop_assert!(
                (acc[i] - d).abs() <= 1e-15 * (d.abs() + 1e3),
                "q''[{}]: {} vs {}", i, acc[i], d
            );
        }
    }
}

/// With an option that moves the other components (armature inductance: the currents), the
/// step is the general one, bit for bit.
#[test]
fn the_wheels_step_with_inductance_is_the_general_step() {
    let model = Model::new(RobotParams::<f64>::paper()).expect("paper robot");
    let p = WheelsPlant::new(
        model,
        Contact::Average,
        WheelsOptions {
            armature_inductance: Some(1e-3),
            ..WheelsOptions::default()
        },
    );
    let x = p.initial_state(&Vector3::new(0.8, 0.0, 0.1), &Vector3::new(0.1, -0.2, 0.3));
    let mode = p.mode(&x);
    let u = Vector3::new(5.0, -3.0, 2.0);
    let fast = p.rk4_held(0.0, &x, mode, &u, 1e-4);
    let mut f = |t: f64, xx: &WheelsState| p.derivative(t, xx, mode, &u);
    assert_eq!(fast, rk4_step(&mut f, 0.0, &x, 1e-4));
    assert!(
        fast[state::CURRENT] != x[state::CURRENT],
        "the current moved"
    );
}

/// The contract's rule by `f64::floor` and `rem_euclid`: outer while the floor is odd,
/// inner for NaN and the infinities (which have no floor).
fn floor_is_odd(s: f64) -> bool {
    let k = s.floor();
    k.is_finite() && k.rem_euclid(2.0) == 1.0
}

/// Wheel 1's contact at the wheel angle `s` (switch angle 1 rad, so the cell is `s` itself).
fn wheel_1_outer(p: &WheelsPlant, s: f64) -> bool {
    let mut x = WheelsState::zeros();
    x[state::WHEEL_ANGLE] = s;
    p.contact_mode(&x).outer(0)
}

/// The contact rule of the contract, `floor((phi_i + phase_i) / switch_angle)` odd = outer,
/// against `f64::floor` and `rem_euclid` at the edges: integers, either side of them, -0, the
/// largest odd doubles, the neighbours of 2^51 (where the doubles stop holding halves and the
/// plant's parity by rounding ends), 2^52 and 2^53, beyond 2^63, NaN and the infinities (on
/// neither: inner).
#[test]
fn the_contact_rule_is_the_parity_of_the_floor() {
    let p = switched_wheels(1.0);
    let two53 = 9_007_199_254_740_992.0f64;
    let mut near = Vec::new();
    for e in [51, 52, 53] {
        let (mut below, mut above) = (2f64.powi(e), 2f64.powi(e));
        for _ in 0..4 {
            below = f64::from_bits(below.to_bits() - 1);
            above = f64::from_bits(above.to_bits() + 1);
            near.extend([below, above, -below, -above]);
        }
    }
    let values = [
        0.0,
        -0.0,
        0.5,
        1.0,
        1.0 - f64::EPSILON,
        -0.5,
        -1.0,
        -1.0 - 2.0 * f64::EPSILON,
        -2.5,
        4.0 - 2.0 * f64::EPSILON,
        1e15 + 1.0,
        two53 - 1.0,
        -(two53 - 1.0),
        two53,
        9.3e18,
        -9.3e18,
        f64::MAX,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        5e-324,
        -5e-324,
    ];
    for s in values.into_iter().chain(near) {
        assert_eq!(wheel_1_outer(&p, s), floor_is_odd(s), "phi = {s:e}");
    }
}

proptest! {
    /// The same over any double, and over the wheel angles of runs.
    #[test]
    fn the_contact_rule_is_the_parity_of_the_floor_anywhere(
        a in any::<f64>(), b in -1e3..1e3f64, c in -1e17..1e17f64,
    ) {
        let p = switched_wheels(1.0);
        for s in [a, b, c] {
            prop_assert_eq!(wheel_1_outer(&p, s), floor_is_odd(s), "phi = {:e}", s);
        }
    }
}
