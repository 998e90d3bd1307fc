//! Tabulated references (the cubic spline and the minimum-time profile) and the voltage
//! limit's two modes. Expected values from closed forms: the spline's defining conditions,
//! the exact error of central differences on a cubic, Hall and Meyer's interpolation bounds,
//! and the bang-bang profile's arrival times.
// Axis loops index several arrays (x, y, theta) at once.
#![allow(clippy::needless_range_loop)]

use omnipbc_core::trajectory::{
    cubic_spline, min_time_profile, profile::knots_needed, unwrap_headings, Ends, Limits, Piece,
    Piecewise, ProfileError, TableError,
};
use omnipbc_core::{LimitMode, Trajectory, Vector3, VoltageLimit};
use std::f64::consts::PI;

fn spline(times: &[f64], values: &[[f64; 3]], ends: Ends<f64>) -> Vec<Piece<f64>> {
    let mut scratch = vec![0.0; 2 * times.len()];
    let mut pieces = vec![[[0.0; 4]; 3]; times.len()];
    cubic_spline(times, values, ends, &mut scratch, &mut pieces).expect("valid table");
    pieces
}

/// Uneven times and poses, heading already unwrapped.
fn table() -> (Vec<f64>, Vec<[f64; 3]>) {
    let times = vec![0.0, 0.7, 1.5, 1.9, 3.2, 4.0, 5.5];
    let values = vec![
        [0.0, 0.0, 0.0],
        [0.3, 0.1, 0.2],
        [0.9, -0.2, 0.5],
        [1.0, 0.0, 0.4],
        [0.4, 0.8, -0.3],
        [-0.2, 0.5, -0.1],
        [0.0, 0.0, 0.0],
    ];
    (times, values)
}

fn ends_both() -> [Ends<f64>; 2] {
    [
        Ends::Natural,
        Ends::Clamped {
            start: [0.1, -0.2, 0.05],
            end: [0.0, 0.3, -0.1],
        },
    ]
}

#[test]
fn spline_reproduces_every_waypoint_exactly() {
    let (times, values) = table();
    for ends in ends_both() {
        let pieces = spline(&times, &values, ends);
        let p = Piecewise::new(&times, &pieces).expect("valid");
        for (t, v) in times.iter().zip(&values) {
            let q = p.sample(*t).q;
            assert_eq!([q.x, q.y, q.z], *v, "{ends:?} at t = {t}");
        }
        // Before the first and after the last knot: the end poses at rest.
        let before = p.sample(-1.0);
        assert_eq!(before.q, Vector3::from(values[0]));
        assert_eq!(before.q_dot, Vector3::zeros());
        let after = p.sample(100.0);
        assert_eq!(after.q, Vector3::from(values[6]));
        assert_eq!(after.q_ddot, Vector3::zeros());
    }
}

/// Evaluates piece `i` at `s` by the power series (independently of the library's Horner).
fn left_limit(pieces: &[Piece<f64>], i: usize, s: f64) -> [[f64; 3]; 3] {
    let c = &pieces[i];
    let mut out = [[0.0; 3]; 3];
    for j in 0..3 {
        let a = c[j];
        out[0][j] = a[0] + a[1] * s + a[2] * s * s + a[3] * s * s * s;
        out[1][j] = a[1] + 2.0 * a[2] * s + 3.0 * a[3] * s * s;
        out[2][j] = 2.0 * a[2] + 6.0 * a[3] * s;
    }
    out
}

#[test]
fn spline_is_twice_continuously_differentiable_with_its_end_conditions() {
    let (times, values) = table();
    for ends in ends_both() {
        let pieces = spline(&times, &values, ends);
        let p = Piecewise::new(&times, &pieces).expect("valid");
        let n = times.len() - 1;
        for i in 1..=n {
            let h = times[i] - times[i - 1];
            let left = left_limit(&pieces, i - 1, h);
            // The value at the knot from the right is the data; q' and q'' from the right are
            // the next piece's (for i = n the data value only).
            for j in 0..3 {
                assert!(
                    (left[0][j] - values[i][j]).abs() < 1e-12,
                    "{ends:?} knot {i}: value"
                );
            }
            if i < n {
                let right = p.sample(times[i]);
                for j in 0..3 {
                    assert!((left[1][j] - right.q_dot[j]).abs() < 1e-11, "knot {i}: q'");
                    assert!(
                        (left[2][j] - right.q_ddot[j]).abs() < 1e-10,
                        "knot {i}: q''"
                    );
                }
            }
        }
        let end_left = left_limit(&pieces, n - 1, times[n] - times[n - 1]);
        let start = p.sample(times[0]);
        match ends {
            Ends::Natural => {
                for j in 0..3 {
                    assert!(start.q_ddot[j].abs() < 1e-12);
                    assert!(end_left[2][j].abs() < 1e-10);
                }
            }
            Ends::Clamped { start: v0, end: vn } => {
                for j in 0..3 {
                    assert!((start.q_dot[j] - v0[j]).abs() < 1e-12);
                    assert!((end_left[1][j] - vn[j]).abs() < 1e-11);
                }
            }
        }
    }
}

#[test]
fn spline_derivatives_match_central_differences_within_their_exact_error() {
    // For a cubic, the central difference (q(t+d) - q(t-d)) / 2d = q'(t) + d^2 q'''/6 =
    // q'(t) + d^2 c3 exactly, and (q(t+d) - 2 q(t) + q(t-d)) / d^2 = q''(t) exactly; rounding
    // adds at most 2 eps max|q| / (2 d) and 4 eps max|q| / d^2.
    let (times, values) = table();
    let d = 1e-4;
    let eps = f64::EPSILON;
    let qmax = 2.0; // above every |q| of the table's spline
    for ends in ends_both() {
        let pieces = spline(&times, &values, ends);
        let p = Piecewise::new(&times, &pieces).expect("valid");
        for i in 0..times.len() - 1 {
            for frac in [0.1, 0.37, 0.5, 0.81] {
                let t = times[i] + frac * (times[i + 1] - times[i]);
                let (a, b, c) = (p.sample(t - d), p.sample(t), p.sample(t + d));
                for j in 0..3 {
                    let c3 = pieces[i][j][3].abs();
                    let fd1 = (c.q[j] - a.q[j]) / (2.0 * d);
                    let tol1 = d * d * c3 + 4.0 * eps * qmax / d;
                    assert!(
                        (fd1 - b.q_dot[j]).abs() <= tol1,
                        "piece {i} axis {j}: {fd1} vs {}",
                        b.q_dot[j]
                    );
                    let fd2 = (c.q[j] - 2.0 * b.q[j] + a.q[j]) / (d * d);
                    let tol2 = 8.0 * eps * qmax / (d * d);
                    assert!(
                        (fd2 - b.q_ddot[j]).abs() <= tol2,
                        "piece {i} axis {j}: {fd2} vs {}",
                        b.q_ddot[j]
                    );
                }
            }
        }
    }
}

/// The clamped spline of `x = r cos(w t)`, `y = r sin(w t)` at `n + 1` even knots over one
/// period, with the circle's exact end velocities.
fn circle_spline(r: f64, w: f64, n: usize) -> (Vec<f64>, Vec<Piece<f64>>) {
    let period = 2.0 * PI / w;
    let times: Vec<f64> = (0..=n).map(|k| period * k as f64 / n as f64).collect();
    let values: Vec<[f64; 3]> = times
        .iter()
        .map(|t| [r * (w * t).cos(), r * (w * t).sin(), 0.0])
        .collect();
    let v = |t: f64| [-r * w * (w * t).sin(), r * w * (w * t).cos(), 0.0];
    let ends = Ends::Clamped {
        start: v(0.0),
        end: v(period),
    };
    let pieces = spline(&times, &values, ends);
    (times, pieces)
}

#[test]
fn clamped_spline_of_a_circle_is_within_hall_meyer_bounds() {
    // Hall and Meyer (1976): |s - f| <= 5/384 h^4 |f''''|, |s' - f'| <= 1/24 h^3 |f''''|,
    // |s'' - f''| <= 3/8 h^2 |f''''|, with |x''''|, |y''''| <= r w^4.
    let (r, w) = (0.8, 2.0 * PI / 30.0);
    for n in [12, 60, 300] {
        let (times, pieces) = circle_spline(r, w, n);
        let p = Piecewise::new(&times, &pieces).expect("valid");
        let h = times[1] - times[0];
        let f4 = r * w.powi(4);
        let bound = [
            5.0 / 384.0 * h.powi(4) * f4,
            h.powi(3) / 24.0 * f4,
            3.0 / 8.0 * h * h * f4,
        ];
        let mut worst = [0.0f64; 3];
        let samples = 20 * n;
        for k in 0..samples {
            let t = times[n] * k as f64 / samples as f64;
            let s = p.sample(t);
            let (sn, cs) = (w * t).sin_cos();
            let exact = [
                [r * cs, r * sn],
                [-r * w * sn, r * w * cs],
                [-r * w * w * cs, -r * w * w * sn],
            ];
            let got = [s.q, s.q_dot, s.q_ddot];
            for o in 0..3 {
                for j in 0..2 {
                    worst[o] = worst[o].max((got[o][j] - exact[o][j]).abs());
                }
            }
        }
        for o in 0..3 {
            // Rounding allowance: 1e-14 of the circle's size in each order.
            assert!(
                worst[o] <= bound[o] + 1e-14,
                "n = {n}, derivative {o}: {} above {}",
                worst[o],
                bound[o]
            );
        }
        // The bound is not vacuous: the position error is within a factor 20 of it.
        assert!(
            worst[0] > bound[0] / 20.0,
            "n = {n}: {worst:?} vs {bound:?}"
        );
    }
}

#[test]
fn natural_ends_on_a_circle_break_the_clamped_bound_near_the_ends() {
    // The circle's x'' = -r w^2 at t = 0 is not 0, so natural ends err by O(h^2) there: the
    // O(h^4) bound of the clamped spline does not hold for them (the bound test can fail).
    let (r, w, n) = (0.8, 2.0 * PI / 30.0, 60);
    let period = 2.0 * PI / w;
    let times: Vec<f64> = (0..=n).map(|k| period * k as f64 / n as f64).collect();
    let values: Vec<[f64; 3]> = times
        .iter()
        .map(|t| [r * (w * t).cos(), r * (w * t).sin(), 0.0])
        .collect();
    let pieces = spline(&times, &values, Ends::Natural);
    let p = Piecewise::new(&times, &pieces).expect("valid");
    let h = times[1];
    let bound = 5.0 / 384.0 * h.powi(4) * r * w.powi(4);
    let t = 0.5 * h;
    let e = (p.sample(t).q.x - r * (w * t).cos()).abs();
    assert!(e > 10.0 * bound, "{e} vs {bound}");
}

#[test]
fn every_knot_is_the_next_breakpoint_and_none_follows_the_last() {
    let (times, values) = table();
    let pieces = spline(&times, &values, Ends::Natural);
    let p = Piecewise::new(&times, &pieces).expect("valid");
    assert_eq!(p.next_breakpoint(-5.0), Some(0.0));
    for i in 0..times.len() - 1 {
        assert_eq!(p.next_breakpoint(times[i]), Some(times[i + 1]));
        let mid = 0.5 * (times[i] + times[i + 1]);
        assert_eq!(p.next_breakpoint(mid), Some(times[i + 1]));
    }
    assert_eq!(p.next_breakpoint(times[times.len() - 1]), None);
}

#[test]
fn bad_tables_are_refused_with_the_row() {
    let mut scratch = [0.0; 8];
    let mut pieces = [[[0.0; 4]; 3]; 4];
    let v = [[0.0; 3]; 4];
    let mut run = |t: &[f64], v: &[[f64; 3]]| {
        let n = t.len();
        cubic_spline(t, v, Ends::Natural, &mut scratch[..2 * n], &mut pieces[..n])
    };
    assert_eq!(
        run(&[0.0, 1.0, 1.0, 2.0], &v),
        Err(TableError::NotIncreasing { index: 2 })
    );
    assert_eq!(
        run(&[0.0, 2.0, 1.0, 3.0], &v),
        Err(TableError::NotIncreasing { index: 2 })
    );
    assert_eq!(
        run(&[0.0, f64::NAN, 1.0, 3.0], &v),
        Err(TableError::NotIncreasing { index: 1 })
    );
    let mut nan = v;
    nan[3][1] = f64::NAN;
    assert_eq!(
        run(&[0.0, 1.0, 2.0, 3.0], &nan),
        Err(TableError::NotFinite { index: 3 })
    );
    assert_eq!(run(&[0.0], &v[..1]), Err(TableError::TooFew { knots: 1 }));
    assert_eq!(run(&[0.0, 1.0, 2.0, 3.0], &v), Ok(()));
}

#[test]
fn headings_unwrap_the_short_way() {
    let mut v = [
        [0.0, 0.0, 3.0],
        [0.0, 0.0, -3.0],
        [0.0, 0.0, -2.5],
        [0.0, 0.0, 0.5],
    ];
    unwrap_headings(&mut v);
    let expect = [3.0, 2.0 * PI - 3.0, 2.0 * PI - 2.5, 0.5 + 2.0 * PI];
    for (a, b) in v.iter().zip(expect) {
        assert!((a[2] - b).abs() < 1e-12, "{} vs {b}", a[2]);
    }
}

#[test]
fn spline_in_f32_reproduces_its_waypoints() {
    let times = [0.0f32, 1.0, 2.5];
    let values = [[0.0f32, 0.0, 0.0], [1.0, 0.5, 0.25], [2.0, 0.0, -0.5]];
    let mut scratch = [0.0f32; 6];
    let mut pieces = [[[0.0f32; 4]; 3]; 3];
    cubic_spline(&times, &values, Ends::Natural, &mut scratch, &mut pieces).expect("valid");
    let p = Piecewise::new(&times, &pieces).expect("valid");
    for (t, v) in times.iter().zip(&values) {
        let q = p.sample(*t).q;
        assert_eq!([q.x, q.y, q.z], *v);
    }
}

// ------------------------------------------------------------------ minimum-time profiles

fn profile(poses: &[[f64; 3]], limits: &Limits<f64>) -> (Vec<f64>, Vec<Piece<f64>>) {
    let cap = knots_needed(poses.len());
    let mut knots = vec![0.0; cap];
    let mut pieces = vec![[[0.0; 4]; 3]; cap];
    let used = min_time_profile(poses, limits, 0.0, &mut knots, &mut pieces).expect("valid");
    knots.truncate(used);
    pieces.truncate(used);
    (knots, pieces)
}

fn linear(speed: f64, acceleration: f64) -> Limits<f64> {
    Limits {
        speed,
        acceleration,
        deceleration: None,
        angular_rate: None,
        angular_acceleration: None,
    }
}

/// The largest speed, acceleration, heading rate and heading acceleration over dense samples.
fn peaks(p: &Piecewise<'_, f64>) -> [f64; 4] {
    let mut out = [0.0f64; 4];
    let n = 20_000;
    for k in 0..=n {
        let t = p.end() * k as f64 / n as f64;
        let s = p.sample(t);
        out[0] = out[0].max(s.q_dot.x.hypot(s.q_dot.y));
        out[1] = out[1].max(s.q_ddot.x.hypot(s.q_ddot.y));
        out[2] = out[2].max(s.q_dot.z.abs());
        out[3] = out[3].max(s.q_ddot.z.abs());
    }
    out
}

#[test]
fn single_segment_arrives_at_the_closed_form_time() {
    let (v, a) = (0.5, 1.0);
    // Trapezoidal: d > v^2 / a; t = d / v + v / a.
    let d = 2.0;
    let (k, pc) = profile(&[[0.0, 0.0, 0.0], [d * 0.6, d * 0.8, 0.0]], &linear(v, a));
    let p = Piecewise::new(&k, &pc).expect("valid");
    let t = d / v + v / a;
    assert!((p.end() - t).abs() < 1e-12, "{} vs {t}", p.end());
    assert_eq!(k.len(), 4, "accelerate, cruise, brake");
    // Triangular: d < v^2 / a; t = 2 sqrt(d / a).
    let d = 0.1;
    let (k, pc) = profile(&[[1.0, 1.0, 0.0], [1.0 - d, 1.0, 0.0]], &linear(v, a));
    let p = Piecewise::new(&k, &pc).expect("valid");
    let t = 2.0 * (d / a).sqrt();
    assert!((p.end() - t).abs() < 1e-12, "{} vs {t}", p.end());
    assert_eq!(k.len(), 3, "accelerate, brake");
    // Asymmetric: t = d / v + v / (2 a) + v / (2 a_dec).
    let (d, dec) = (3.0, 0.25);
    let lim = Limits {
        deceleration: Some(dec),
        ..linear(v, a)
    };
    let (k, pc) = profile(&[[0.0, 0.0, 0.0], [d, 0.0, 0.0]], &lim);
    let p = Piecewise::new(&k, &pc).expect("valid");
    let t = d / v + v / (2.0 * a) + v / (2.0 * dec);
    assert!((p.end() - t).abs() < 1e-12, "{} vs {t}", p.end());
    // The braking phase lasts v / dec.
    assert!((k[3] - k[2] - v / dec).abs() < 1e-12);
}

#[test]
fn profile_holds_its_limits_and_stops_exactly_at_every_pose() {
    let poses = [
        [0.0, 0.0, 0.0],
        [1.5, 0.0, 0.0],
        [1.5, 1.0, PI / 2.0],
        [1.5, 1.0, PI],
        [0.0, 0.2, PI],
    ];
    let lim = Limits {
        speed: 0.6,
        acceleration: 0.8,
        deceleration: Some(0.5),
        angular_rate: Some(1.0),
        angular_acceleration: Some(2.0),
    };
    let (k, pc) = profile(&poses, &lim);
    let p = Piecewise::new(&k, &pc).expect("valid");
    let [v, a, w, al] = peaks(&p);
    let tol = 1.0 + 1e-12;
    assert!(v <= lim.speed * tol, "speed {v}");
    assert!(a <= lim.acceleration * tol, "acceleration {a}");
    assert!(w <= 1.0 * tol, "rate {w}");
    assert!(al <= 2.0 * tol, "angular acceleration {al}");
    // The limits bind: the profile is not slower than it must be.
    assert!(
        v > 0.999 * lim.speed && w > 0.999 && al > 1.999,
        "{v} {w} {al}"
    );
    // Every pose is reached at rest, exactly at a knot; the last one held after the end.
    let mut at = 0;
    for pose in &poses[1..] {
        let i = (at + 1..k.len())
            .find(|&i| {
                let q = p.sample(k[i]).q;
                (q - Vector3::from(*pose)).norm() < 1e-12
            })
            .expect("the pose is a knot");
        let s = p.sample(k[i]);
        assert!(s.q_dot.norm() < 1e-12, "at rest at pose {pose:?}");
        at = i;
    }
    assert_eq!(at, k.len() - 1);
    assert_eq!(p.sample(p.end()).q, Vector3::from(poses[4]));
    // The pure turn of pi/2 under rate 1 and acceleration 2 (three pieces before the last
    // segment's three): trapezoidal, pi/2 / 1 + 1 / 2.
    let turn = k[k.len() - 4] - k[k.len() - 7];
    assert!((turn - (PI / 2.0 + 0.5)).abs() < 1e-12, "turn {turn}");
}

#[test]
fn profile_refuses_a_repeated_pose_and_an_unbounded_turn() {
    let mut knots = [0.0; 7];
    let mut pieces = [[[0.0; 4]; 3]; 7];
    let lim = linear(1.0, 1.0);
    let r = min_time_profile(
        &[[0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        &lim,
        0.0,
        &mut knots,
        &mut pieces,
    );
    assert_eq!(r, Err(ProfileError::Repeated { index: 2 }));
    let r = min_time_profile(
        &[[0.0; 3], [0.0, 0.0, 1.0]],
        &lim,
        0.0,
        &mut knots,
        &mut pieces,
    );
    assert_eq!(r, Err(ProfileError::TurnUnlimited { index: 1 }));
    let r = min_time_profile(&[[0.0; 3]], &lim, 0.0, &mut knots, &mut pieces);
    assert_eq!(r, Err(ProfileError::TooFew));
}

// ------------------------------------------------------------------ voltage limit modes

#[test]
fn scale_keeps_the_direction_and_clamp_does_not() {
    let u = Vector3::new(30.0f64, -6.0, 12.0);
    let scaled = VoltageLimit::scale(Some(12.0)).limit(&u);
    assert!((scaled.amax() - 12.0).abs() < 1e-12);
    assert!((scaled.normalize() - u.normalize()).norm() < 1e-12);
    let clamped = VoltageLimit::clamp(Some(12.0)).limit(&u);
    assert_eq!(clamped, Vector3::new(12.0, -6.0, 12.0));
    assert!((clamped.normalize() - u.normalize()).norm() > 0.1);
    // Within the limit both leave u alone; no limit passes it through.
    let small = Vector3::new(11.0, -12.0, 3.0);
    for mode in [LimitMode::Clamp, LimitMode::Scale] {
        let l = VoltageLimit {
            limit: Some(12.0),
            mode,
        };
        assert_eq!(l.limit(&small), small);
        let none = VoltageLimit { limit: None, mode };
        assert_eq!(none.limit(&u), u);
    }
}
