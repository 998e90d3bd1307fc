//! Reported quantities pinned to the paper's formulas and closed forms, not to the code's own
//! consistency (issue 18, item 5: the mutants that survived the derivative-agreement tests).
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use approx::assert_relative_eq;
use nalgebra::Vector3;
use omnipbc_core::model::axis_poles;
use omnipbc_core::{energy, Heading, Model, Path, Reference, RobotParams, Trajectory};

fn model() -> Model<f64> {
    Model::new(RobotParams::paper()).unwrap()
}

/// Eq. (10): `V = 1/2 e'^T M e' + 1/2 e^T K_p e`, evaluated by hand with `M`'s diagonal.
/// One term at a time (so that a sign between the terms, or either 1/2, is seen) and both.
#[test]
fn lyapunov_is_eq_10_term_by_term() {
    let m = model();
    let md = m.mass_diag();
    let kp = Vector3::new(20.0, 25.0, 30.0);
    let e = Vector3::new(0.01, -0.02, 0.03);
    let ed = Vector3::new(0.2, -0.1, 0.5);
    let kinetic = 0.5 * (md.x * 0.04 + md.y * 0.01 + md.z * 0.25);
    let potential = 0.5 * (20.0 * 1e-4 + 25.0 * 4e-4 + 30.0 * 9e-4);
    let z = Vector3::zeros();
    assert_relative_eq!(
        energy::lyapunov(&m, &kp, &z, &ed),
        kinetic,
        max_relative = 1e-14
    );
    assert_relative_eq!(
        energy::lyapunov(&m, &kp, &e, &z),
        potential,
        max_relative = 1e-14
    );
    assert_relative_eq!(
        energy::lyapunov(&m, &kp, &e, &ed),
        kinetic + potential,
        max_relative = 1e-14
    );
    // H_0 of eq. (9) is the kinetic term.
    assert_relative_eq!(
        energy::kinetic_energy(&m, &ed),
        kinetic,
        max_relative = 1e-14
    );
}

/// Eq. (12): `dV/dt = -e'^T D e' <= 0`, and the definition's rate
/// `e'^T M e'' + e^T K_p e'` term by term.
#[test]
fn lyapunov_rates_are_eq_12() {
    let m = model();
    let (md, dd) = (m.mass_diag(), m.damping_diag());
    let kp = Vector3::new(20.0, 25.0, 30.0);
    let e = Vector3::new(0.01, -0.02, 0.03);
    let ed = Vector3::new(0.2, -0.1, 0.5);
    let edd = Vector3::new(-1.0, 2.0, 0.5);
    let rate = -(dd.x * 0.04 + dd.y * 0.01 + dd.z * 0.25);
    assert!(rate < 0.0);
    assert_relative_eq!(energy::lyapunov_rate(&m, &ed), rate, max_relative = 1e-14);
    let inertial = -(md.x * 0.2) - md.y * 0.1 * 2.0 + md.z * 0.5 * 0.5; // e_dot . (M e_ddot)
    let elastic = 20.0 * 0.01 * 0.2 + 25.0 * -0.02 * -0.1 + 30.0 * 0.03 * 0.5;
    let z = Vector3::zeros();
    assert_relative_eq!(
        energy::lyapunov_rate_direct(&m, &kp, &z, &ed, &edd),
        inertial,
        max_relative = 1e-14
    );
    assert_relative_eq!(
        energy::lyapunov_rate_direct(&m, &kp, &e, &ed, &z),
        elastic,
        max_relative = 1e-14
    );
    assert_relative_eq!(
        energy::lyapunov_rate_direct(&m, &kp, &e, &ed, &edd),
        inertial + elastic,
        max_relative = 1e-14
    );
}

/// `m s^2 + d s + k`: underdamped `s^2 + 2 s + 5` has the conjugate pair `-1 +- 2i`,
/// `omega_n = sqrt(5)`, `zeta = 1 / sqrt(5)`; overdamped `2 s^2 + 10 s + 8` has the roots -1
/// (slow) and -4, `omega_n = 2`, `zeta = 1.25`; a mass other than 1 separates `sqrt(k / m)`
/// from `sqrt(k m)`.
#[test]
fn axis_poles_are_the_quadratic_roots() {
    let p = axis_poles(1.0, 2.0, 5.0);
    assert_relative_eq!(p.slow.re, -1.0, epsilon = 1e-14);
    assert_relative_eq!(p.fast.re, -1.0, epsilon = 1e-14);
    assert_relative_eq!(p.slow.im, 2.0, epsilon = 1e-14);
    assert_relative_eq!(p.fast.im, -2.0, epsilon = 1e-14);
    assert_relative_eq!(p.natural_frequency, 5f64.sqrt(), epsilon = 1e-14);
    assert_relative_eq!(p.damping_ratio, 1.0 / 5f64.sqrt(), epsilon = 1e-14);
    let p = axis_poles(4.0, 8.0, 20.0); // the same roots, m = 4
    assert_relative_eq!(p.slow.re, -1.0, epsilon = 1e-14);
    assert_relative_eq!(p.slow.im, 2.0, epsilon = 1e-14);
    assert_relative_eq!(p.fast.im, -2.0, epsilon = 1e-14);
    assert_relative_eq!(p.natural_frequency, 5f64.sqrt(), epsilon = 1e-14);
    assert_relative_eq!(p.damping_ratio, 1.0 / 5f64.sqrt(), epsilon = 1e-14);
    let p = axis_poles(2.0, 10.0, 8.0);
    assert_relative_eq!(p.slow.re, -1.0, epsilon = 1e-14);
    assert_relative_eq!(p.fast.re, -4.0, epsilon = 1e-14);
    assert_eq!((p.slow.im, p.fast.im), (0.0, 0.0));
    assert_relative_eq!(p.natural_frequency, 2.0, epsilon = 1e-14);
    assert_relative_eq!(p.damping_ratio, 1.25, epsilon = 1e-14);
    // The roots satisfy the polynomial (an independent check of both).
    for (m, d, k) in [
        (1.0f64, 2.0f64, 5.0f64),
        (33.0, 150.0, 20.0),
        (2.0, 10.0, 8.0),
    ] {
        let p = axis_poles(m, d, k);
        for s in [p.slow, p.fast] {
            // m s^2 + d s + k with s = a + b i, real and imaginary parts.
            let (a, b) = (s.re, s.im);
            let re = m * (a * a - b * b) + d * a + k;
            let im = m * 2.0 * a * b + d * b;
            let size = k + d * a.hypot(b) + m * (a * a + b * b);
            assert!(re.hypot(im) <= 1e-10 * size, "{re} + {im} i");
        }
    }
}

fn on_path(path: Path<f64>, t: f64) -> [f64; 6] {
    let r = Reference {
        path,
        heading: Heading::Constant { value: 0.0 },
    }
    .sample(t);
    [r.q.x, r.q.y, r.q_dot.x, r.q_dot.y, r.q_ddot.x, r.q_ddot.y]
}

/// The circle of the scenario docs: `x_d = cx + R cos(2 pi t / T + phase)`,
/// `y_d = cy + R sin(2 pi t / T + phase)` (counter-clockwise), and its derivatives, written out.
#[test]
fn circle_is_the_documented_formula() {
    let (r, period, c, phase) = (0.8, 30.0, [0.1, -0.2], 0.3);
    let path = Path::Circle {
        radius: r,
        period,
        center: c,
        phase,
    };
    let w = 2.0 * std::f64::consts::PI / period;
    for t in [0.0, 1.3, 7.5, 22.0] {
        let a = w * t + phase;
        let expected = [
            c[0] + r * a.cos(),
            c[1] + r * a.sin(),
            -r * w * a.sin(),
            r * w * a.cos(),
            -r * w * w * a.cos(),
            -r * w * w * a.sin(),
        ];
        let got = on_path(path, t);
        for (g, e) in got.iter().zip(&expected) {
            assert_relative_eq!(g, e, epsilon = 1e-14);
        }
    }
}

/// The lemniscate of the scenario docs: `x_d = cx + a sin(2 pi t / T)`,
/// `y_d = cy + (a / 2) sin(4 pi t / T)`, and its derivatives, written out.
#[test]
fn lemniscate_is_the_documented_formula() {
    let (a, period, c) = (1.2, 20.0, [0.0, 0.5]);
    let path = Path::Lemniscate {
        size: a,
        period,
        center: c,
    };
    let w = 2.0 * std::f64::consts::PI / period;
    for t in [0.0, 1.3, 7.5, 16.0] {
        let expected = [
            c[0] + a * (w * t).sin(),
            c[1] + 0.5 * a * (2.0 * w * t).sin(),
            a * w * (w * t).cos(),
            a * w * (2.0 * w * t).cos(),
            -a * w * w * (w * t).sin(),
            -2.0 * a * w * w * (2.0 * w * t).sin(),
        ];
        let got = on_path(path, t);
        for (g, e) in got.iter().zip(&expected) {
            assert_relative_eq!(g, e, epsilon = 1e-13);
        }
    }
}

/// The line of the scenario docs: `p_d = start + velocity t`, constant velocity, no
/// acceleration.
#[test]
fn line_is_the_documented_formula() {
    let path = Path::Line {
        start: [1.0, 2.0],
        velocity: [0.1, -0.3],
    };
    for t in [0.0, 1.5, 10.0] {
        let expected = [1.0 + 0.1 * t, 2.0 - 0.3 * t, 0.1, -0.3, 0.0, 0.0];
        let got = on_path(path, t);
        for (g, e) in got.iter().zip(&expected) {
            assert_relative_eq!(g, e, epsilon = 1e-14);
        }
    }
}

/// The per-wheel model (contact.rs): V on it is `1/2 e'^T M(theta) e' + 1/2 e^T K_p e` with
/// `M(theta) = R M_b R^T / beta2`, `M_b = diag(m, m, I_v) + beta0 A A^T`, built here from the
/// definition; with all radii `L_0` it is eq. (10) on the paper's diagonal `M`.
#[test]
fn per_wheel_lyapunov_is_eq_10_on_its_mass_matrix() {
    use nalgebra::Matrix3;
    use omnipbc_core::contact::PerWheelModel;
    let m = model();
    let p = m.params();
    let kp = Vector3::new(20.0, 25.0, 30.0);
    let e = Vector3::new(0.01, -0.02, 0.03);
    let ed = Vector3::new(0.2, -0.1, 0.5);
    let nominal = PerWheelModel::nominal(&m);
    assert_relative_eq!(
        nominal.lyapunov(0.7, &kp, &e, &ed),
        energy::lyapunov(&m, &kp, &e, &ed),
        max_relative = 1e-12
    );
    let l = [0.147, 0.236, 0.147];
    let pw = PerWheelModel::new(&m, l).unwrap();
    let s3 = 3f64.sqrt() / 2.0;
    let a = Matrix3::new(-0.5, -0.5, 1.0, s3, -s3, 0.0, l[0], l[1], l[2]);
    let mb = Matrix3::from_diagonal(&Vector3::new(p.mass(), p.mass(), p.inertia()))
        + a * a.transpose() * m.beta0();
    let theta: f64 = 0.7;
    let (s, c) = theta.sin_cos();
    let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let mass = r * mb * r.transpose() / m.beta2();
    let z = Vector3::zeros();
    let kinetic = 0.5 * ed.dot(&(mass * ed));
    let potential = 0.5 * (20.0 * 1e-4 + 25.0 * 4e-4 + 30.0 * 9e-4);
    assert_relative_eq!(
        pw.lyapunov(theta, &kp, &z, &ed),
        kinetic,
        max_relative = 1e-12
    );
    assert_relative_eq!(
        pw.lyapunov(theta, &kp, &e, &z),
        potential,
        max_relative = 1e-12
    );
    assert_relative_eq!(
        pw.lyapunov(theta, &kp, &e, &ed),
        kinetic + potential,
        max_relative = 1e-12
    );
}

/// `dM/dt` and `dV/dt` of the per-wheel model against central differences along
/// `theta(t) = theta_0 + theta' t`, `e(t) = e_0 + e'_0 t + e'' t^2 / 2`.
#[test]
fn per_wheel_rates_are_the_derivatives() {
    use omnipbc_core::contact::PerWheelModel;
    let m = model();
    let pw = PerWheelModel::new(&m, [0.147, 0.236, 0.147]).unwrap();
    let kp = Vector3::new(20.0, 25.0, 30.0);
    let (theta0, theta_dot) = (0.7, 0.32);
    let e0 = Vector3::new(0.01, -0.02, 0.03);
    let ed0 = Vector3::new(0.2, -0.1, 0.5);
    let edd = Vector3::new(-1.0, 2.0, 0.5);
    let h = 1e-5;
    let dm = (pw.mass(theta0 + theta_dot * h) - pw.mass(theta0 - theta_dot * h)) / (2.0 * h);
    let got = pw.mass_rate(theta0, theta_dot);
    assert!((got - dm).amax() <= 1e-8 * dm.amax(), "{got} vs {dm}");
    let v = |t: f64| {
        pw.lyapunov(
            theta0 + theta_dot * t,
            &kp,
            &(e0 + ed0 * t + edd * (0.5 * t * t)),
            &(ed0 + edd * t),
        )
    };
    let dv = (v(h) - v(-h)) / (2.0 * h);
    let rate = pw.lyapunov_rate_direct(theta0, theta_dot, &kp, &e0, &ed0, &edd);
    assert!((rate - dv).abs() <= 1e-7 * dv.abs(), "{rate} vs {dv}");
}

/// A reference borrowed (`&R`, the blanket impl) has the same breakpoints as the reference:
/// the paper's ramp starts at 10 s, so the first breakpoint after 0 is 10 and there is none
/// after it.
#[test]
fn a_borrowed_reference_keeps_its_breakpoints() {
    let r = Reference {
        path: Path::Circle {
            radius: 0.8,
            period: 30.0,
            center: [0.0, 0.0],
            phase: 0.0,
        },
        heading: Heading::Ramp {
            start: 10.0,
            rate: 0.32,
            initial: 0.0,
            smoothing: 0.0,
        },
    };
    assert_eq!(r.next_breakpoint(0.0), Some(10.0));
    let borrowed = &r;
    assert_eq!(Trajectory::next_breakpoint(&borrowed, 0.0), Some(10.0));
    assert_eq!(Trajectory::next_breakpoint(&borrowed, 10.0), None);
}

/// The smoothed ramp of docs/scenario.md: on the blend `theta_d = initial + rate T_s (s^3 -
/// s^4 / 2)`, `theta_d' = rate (3 s^2 - 2 s^3)`, `theta_d'' = 6 rate s (1 - s) / T_s`; after it
/// `theta_d = initial + rate (t - start - T_s / 2)`. A hold ignores the heading table.
#[test]
fn smoothed_ramp_and_hold_are_the_documented_formulas() {
    let ramp = Heading::Ramp {
        start: 10.0,
        rate: 0.32,
        initial: 0.1,
        smoothing: 2.0,
    };
    let (th, w, a) = ramp.eval(11.0); // s = 1/2
    assert_relative_eq!(
        th,
        0.1 + 0.32 * 2.0 * (0.125 - 0.0625 / 2.0),
        epsilon = 1e-14
    );
    assert_relative_eq!(w, 0.32 * (0.75 - 0.25), epsilon = 1e-14);
    assert_relative_eq!(a, 6.0 * 0.32 * 0.25 / 2.0, epsilon = 1e-14);
    let (th, w, a) = ramp.eval(13.0);
    assert_relative_eq!(th, 0.1 + 0.32 * (13.0 - 10.0 - 1.0), epsilon = 1e-14);
    assert_relative_eq!(w, 0.32, epsilon = 1e-14);
    assert_eq!(a, 0.0);
    let hold = Reference {
        path: Path::Hold {
            pose: [0.2, -0.1, 0.4],
        },
        heading: ramp,
    };
    let r = hold.sample(20.0);
    assert_eq!((r.q.x, r.q.y, r.q.z), (0.2, -0.1, 0.4));
    assert_eq!(r.q_dot, Vector3::zeros());
    assert_eq!(hold.next_breakpoint(0.0), None);
}

/// The breakpoints of a heading ramp (docs/scenario.md, docs/simulator.md: the continuous-time
/// loop stops there, because `theta_d'` or `theta_d''` has a kink): its start, and with a
/// smoothing `T_s` the blend's end `start + T_s`; none after. Each one strictly after `t`.
#[test]
fn ramp_breakpoints_are_its_start_and_the_blend_end() {
    let circle = Path::Circle {
        radius: 0.8,
        period: 30.0,
        center: [0.0, 0.0],
        phase: 0.0,
    };
    let smoothed = Reference {
        path: circle,
        heading: Heading::Ramp {
            start: 10.0,
            rate: 0.32,
            initial: 0.0,
            smoothing: 2.0,
        },
    };
    for (t, next) in [
        (0.0, Some(10.0)),
        (9.999, Some(10.0)),
        (10.0, Some(12.0)),
        (11.0, Some(12.0)),
        (12.0, None),
        (13.0, None),
    ] {
        assert_eq!(smoothed.next_breakpoint(t), next, "smoothed ramp, t = {t}");
    }
    let sharp = Reference {
        path: circle,
        heading: Heading::Ramp {
            start: 10.0,
            rate: 0.32,
            initial: 0.0,
            smoothing: 0.0,
        },
    };
    for (t, next) in [(0.0, Some(10.0)), (10.0, None), (10.5, None)] {
        assert_eq!(
            sharp.next_breakpoint(t),
            next,
            "ramp without smoothing, t = {t}"
        );
    }
}
