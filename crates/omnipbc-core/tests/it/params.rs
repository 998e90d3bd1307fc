//! `RobotParams` and `MotorParams` can only be built valid: every `ParamError` variant comes
//! out of the public constructors, naming the scenario key, and the accessors give back what
//! was validated. (That a struct literal or a field write does not compile is the
//! `compile_fail` doctest on `RobotParams` and `MotorParams`.)
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use omnipbc_core::{
    BackEmf, ContactRadius, MotorParams, MotorSpec, ParamError, RobotParams, RobotSpec,
};

fn paper_spec() -> RobotSpec<f64> {
    // The paper's "Simulations" section, typed in here rather than taken from `paper()`.
    RobotSpec {
        mass: 33.0,
        inertia: 1.35,
        wheel_radius: 0.06,
        contact: ContactRadius::Dual {
            inner: 0.147,
            outer: 0.236,
        },
        motor: MotorSpec {
            rotor_inertia: 3.15e-5,
            viscous_friction: 1.04e-4,
            torque_constant: 0.0292,
            back_emf: BackEmf::SpeedConstantRpmPerVolt(328.0),
            armature_resistance: 0.61,
            gear_ratio: 185.7,
        },
    }
}

#[test]
fn the_paper_values_are_valid_and_paper_builds_them() {
    let p = RobotParams::try_from(paper_spec()).unwrap();
    assert_eq!(p, RobotParams::<f64>::paper());
    assert_eq!(p.spec(), paper_spec());
    let p32 = RobotParams::<f32>::try_from(RobotParams::<f32>::paper().spec()).unwrap();
    assert_eq!(p32, RobotParams::<f32>::paper());
}

#[test]
fn accessors_give_back_the_validated_values() {
    let p = RobotParams::try_from(paper_spec()).unwrap();
    assert_eq!(p.mass(), 33.0);
    assert_eq!(p.inertia(), 1.35);
    assert_eq!(p.wheel_radius(), 0.06);
    assert_eq!(
        p.contact(),
        ContactRadius::Dual {
            inner: 0.147,
            outer: 0.236
        }
    );
    // L_0 = (D_in + D_out) / 2.
    assert_eq!(p.contact_radius(), (0.147 + 0.236) / 2.0);
    let m = p.motor();
    assert_eq!(m.rotor_inertia(), 3.15e-5);
    assert_eq!(m.viscous_friction(), 1.04e-4);
    assert_eq!(m.torque_constant(), 0.0292);
    assert_eq!(m.back_emf(), BackEmf::SpeedConstantRpmPerVolt(328.0));
    // k_b = 60 / (2 pi k_n) V s/rad.
    assert_eq!(
        m.back_emf_constant(),
        60.0 / (2.0 * std::f64::consts::PI * 328.0)
    );
    assert_eq!(m.armature_resistance(), 0.61);
    assert_eq!(m.gear_ratio(), 185.7);
    assert_eq!(m.spec(), paper_spec().motor);
}

/// Each body quantity, set to each non-physical value, is refused as `NotPositive` with its key.
#[test]
fn a_body_quantity_that_is_not_positive_is_refused_with_its_key() {
    type Set = fn(&mut RobotSpec<f64>, f64);
    let fields: [(&str, Set); 6] = [
        ("robot.mass", |s, v| s.mass = v),
        ("robot.inertia", |s, v| s.inertia = v),
        ("robot.wheel_radius", |s, v| s.wheel_radius = v),
        ("robot.contact_radius", |s, v| {
            s.contact = ContactRadius::Single(v)
        }),
        ("robot.contact_radius_inner", |s, v| {
            s.contact = ContactRadius::Dual {
                inner: v,
                outer: 0.236,
            }
        }),
        ("robot.contact_radius_outer", |s, v| {
            s.contact = ContactRadius::Dual {
                inner: 0.147,
                outer: v,
            }
        }),
    ];
    for (name, set) in fields {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut s = paper_spec();
            set(&mut s, bad);
            match RobotParams::try_from(s) {
                Err(ParamError::NotPositive { name: n, value }) => {
                    assert_eq!(n, name);
                    assert!(value == bad || (value.is_nan() && bad.is_nan()));
                }
                other => panic!("{name} = {bad}: {other:?}"),
            }
            // The same through `new`, with a valid motor.
            let r = RobotParams::new(
                s.mass,
                s.inertia,
                s.wheel_radius,
                s.contact,
                MotorParams::new(s.motor).unwrap(),
            );
            assert!(
                matches!(r, Err(ParamError::NotPositive { name: n, .. }) if n == name),
                "{r:?}"
            );
        }
    }
}

#[test]
fn each_motor_quantity_that_is_not_positive_is_refused_with_its_key() {
    type Set = fn(&mut MotorSpec<f64>, f64);
    let fields: [(&str, Set); 6] = [
        ("robot.motor.rotor_inertia", |s, v| s.rotor_inertia = v),
        ("robot.motor.torque_constant", |s, v| s.torque_constant = v),
        ("robot.motor.speed_constant", |s, v| {
            s.back_emf = BackEmf::SpeedConstantRpmPerVolt(v)
        }),
        ("robot.motor.back_emf_constant", |s, v| {
            s.back_emf = BackEmf::VoltSecondPerRad(v)
        }),
        ("robot.motor.armature_resistance", |s, v| {
            s.armature_resistance = v
        }),
        ("robot.motor.gear_ratio", |s, v| s.gear_ratio = v),
    ];
    for (name, set) in fields {
        for bad in [0.0, -2.5, f64::NAN, f64::NEG_INFINITY] {
            let mut s = paper_spec();
            set(&mut s.motor, bad);
            let direct = MotorParams::new(s.motor);
            assert!(
                matches!(direct, Err(ParamError::NotPositive { name: n, .. }) if n == name),
                "{name} = {bad}: {direct:?}"
            );
            // (Compared as text: NaN != NaN.)
            let want = direct.unwrap_err().to_string();
            assert!(want.starts_with(&format!("{name}: found ")), "{want}");
            assert_eq!(RobotParams::try_from(s).unwrap_err().to_string(), want);
            assert_eq!(
                MotorParams::try_from(s.motor).unwrap_err().to_string(),
                want
            );
        }
    }
}

/// `b_0` may be zero (a frictionless motor) but not negative or non-finite: `Negative`.
#[test]
fn viscous_friction_may_be_zero_but_not_negative() {
    let mut s = paper_spec();
    s.motor.viscous_friction = 0.0;
    assert_eq!(
        RobotParams::try_from(s).unwrap().motor().viscous_friction(),
        0.0
    );
    for bad in [-1e-9, f64::NAN, f64::INFINITY] {
        s.motor.viscous_friction = bad;
        let e = RobotParams::try_from(s).unwrap_err();
        assert!(
            matches!(
                e,
                ParamError::Negative {
                    name: "robot.motor.viscous_friction",
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            e.to_string().contains("expected a finite number >= 0"),
            "{e}"
        );
    }
}

/// `D_in > D_out` is `InnerAboveOuter`; `D_in = D_out` is allowed (it is one radius).
#[test]
fn inner_contact_radius_above_outer_is_refused() {
    let mut s = paper_spec();
    s.contact = ContactRadius::Dual {
        inner: 0.3,
        outer: 0.2,
    };
    assert_eq!(
        RobotParams::try_from(s).unwrap_err(),
        ParamError::InnerAboveOuter {
            inner: 0.3,
            outer: 0.2
        }
    );
    s.contact = ContactRadius::Dual {
        inner: 0.2,
        outer: 0.2,
    };
    assert_eq!(RobotParams::try_from(s).unwrap().contact_radius(), 0.2);
}

/// With several bad values the body's is reported first, then the motor's, in the order of
/// the scenario's keys.
#[test]
fn the_first_bad_key_is_reported() {
    let mut s = paper_spec();
    s.mass = -1.0;
    s.motor.gear_ratio = f64::NAN;
    let e = RobotParams::try_from(s).unwrap_err();
    assert!(e.to_string().starts_with("robot.mass: found -1"), "{e}");
    s.mass = 33.0;
    let e = RobotParams::try_from(s).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("robot.motor.gear_ratio: found NaN"),
        "{e}"
    );
}

/// f32 parameters are validated the same way.
#[test]
fn f32_parameters_are_validated_too() {
    let mut s = RobotParams::<f32>::paper().spec();
    s.inertia = -1.35;
    assert!(matches!(
        RobotParams::try_from(s),
        Err(ParamError::NotPositive {
            name: "robot.inertia",
            ..
        })
    ));
}
