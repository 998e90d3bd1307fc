//! Scenario keys of the controller kinds, the `[sensor]` noise, and the comparison's metrics.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use nalgebra::Vector3;
use omnipbc_core::Model;
use omnipbc_sim::compare;
use omnipbc_sim::report;
use omnipbc_sim::scenario::{Law, Scenario, KINDS};

fn paper() -> String {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios/paper-circle-nominal.toml"),
    )
    .unwrap()
}

/// The paper's scenario with its `[controller]` table replaced by `table`, plus `extra`.
fn with_controller(table: &str, extra: &str) -> String {
    let text = paper();
    let start = text.find("[controller]").unwrap();
    let end = text.find("[plant]").unwrap();
    format!("{}{table}\n{}{extra}\n", &text[..start], &text[end..])
}

fn error_key(text: &str) -> String {
    match Scenario::parse(text, "t.toml") {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("t.toml: "), "{msg}");
            e.key().to_string()
        }
    }
}

#[test]
fn every_kind_parses_with_its_keys() {
    let tables = [
        "[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]",
        "[controller]\nkind = \"pd-plus\"\nkp = [20.0, 20.0, 20.0]\nkd = [1.0, 1.0, 1.0]",
        "[controller]\nkind = \"computed-torque\"\nkp = [4.0, 4.0, 4.0]\nkd = [4.0, 4.0, 4.0]",
        "[controller]\nkind = \"p-regulator\"\nkp = [20.0, 20.0, 20.0]",
        "[controller]\nkind = \"kinematic\"\nkp = [0.5, 0.5, 1.0]\nkv = 5.8\nki = 3.0\nintegral_limit = 4.0",
        "[controller]\nkind = \"contact-aware\"\nkp = [20.0, 20.0, 20.0]",
        "[controller]\nkind = \"adaptive\"\nkp = [20.0, 20.0, 20.0]\ngamma = [200.0, 200.0, 200.0]\nlambda = 1.0",
    ];
    assert_eq!(tables.len(), KINDS.len());
    for (t, kind) in tables.iter().zip(KINDS) {
        let (s, _) = Scenario::parse(&with_controller(t, ""), "t.toml").unwrap();
        assert_eq!(s.controller.law.name(), kind.name);
    }
    let (s, _) = Scenario::parse(&with_controller(tables[4], ""), "t.toml").unwrap();
    let Law::Kinematic(k) = s.controller.law else {
        panic!("{:?}", s.controller.law)
    };
    assert_eq!((k.kv, k.ki, k.kff, k.integral_limit), (5.8, 3.0, None, 4.0));
}

/// lambda above the bound 4 K_p D / (D^2 + 4 K_p M) (0.544 1/s on x, y for the paper's robot
/// and K_p = 20: 4 * 20 * 145.25 / (145.25^2 + 80 * 3.278)) warns; below it does not.
#[test]
fn adaptive_lambda_bound_warns() {
    let t = |l: f64| {
        with_controller(
            &format!("[controller]\nkind = \"adaptive\"\nkp = [20.0, 20.0, 20.0]\ngamma = [1.0, 1.0, 1.0]\nlambda = {l}"),
            "",
        )
    };
    let (_, w) = Scenario::parse(&t(0.5), "t").unwrap();
    assert!(w.is_empty(), "{w:?}");
    let (_, w) = Scenario::parse(&t(0.6), "t").unwrap();
    assert_eq!(w.len(), 1);
    assert_eq!(w[0].key, "controller.lambda");
    assert!(
        w[0].message.contains("x") && !w[0].message.contains("theta"),
        "{}",
        w[0].message
    );
}

#[test]
fn controller_errors_name_the_key() {
    let cases = [
        ("[controller]\nkind = \"lqr\"\nkp = [1.0, 1.0, 1.0]", "controller.kind"),
        (
            "[controller]\nkind = \"kinematic\"\nkp = [1.0, 1.0, 1.0]\nkv = 1.0\nki = 1.0\nkd = [1.0, 1.0, 1.0]",
            "controller.kd",
        ),
        ("[controller]\nkind = \"computed-torque\"\nkp = [1.0, 1.0, 1.0]", "controller.kd"),
        (
            "[controller]\nkind = \"computed-torque\"\nkp = [1.0, 1.0, 1.0]\nkd = [1.0, 0.0, 1.0]",
            "controller.kd[1]",
        ),
        ("[controller]\nkind = \"kinematic\"\nkp = [1.0, 1.0, 1.0]\nki = 1.0", "controller.kv"),
        (
            "[controller]\nkind = \"kinematic\"\nkp = [1.0, 1.0, 1.0]\nkv = 1.0\nki = 1.0\nsample_time = 0.0",
            "controller.sample_time",
        ),
        ("[controller]\nkind = \"adaptive\"\nkp = [1.0, 1.0, 1.0]\nlambda = 1.0", "controller.gamma"),
        (
            "[controller]\nkind = \"passivity\"\nkp = [1.0, 1.0, 1.0]\ngamma = [1.0, 1.0, 1.0]",
            "controller.gamma",
        ),
        ("[controller]\nkind = \"p-regulator\"\nkp = [1.0, -1.0, 1.0]", "controller.kp[1]"),
    ];
    for (table, key) in cases {
        assert_eq!(error_key(&with_controller(table, "")), key, "{table}");
    }
}

#[test]
fn compare_and_sensor_errors_name_the_key() {
    let base = "[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]";
    let cases = [
        ("[compare.lqr]\nkp = [1.0, 1.0, 1.0]", "compare.lqr"),
        (
            "[compare.pd-plus]\nkp = [1.0, 1.0, 1.0]",
            "compare.pd-plus.kd",
        ),
        (
            "[compare.passivity]\nkp = [1.0, 1.0, 1.0]\nkv = 2.0",
            "compare.passivity.kv",
        ),
        (
            "[sensor]\npose_noise = [0.001, -0.001, 0.0]",
            "sensor.pose_noise[1]",
        ),
    ];
    for (extra, key) in cases {
        assert_eq!(error_key(&with_controller(base, extra)), key, "{extra}");
    }
    // A typo in [sensor] is an error (deny_unknown_fields), not ignored.
    assert!(error_key(&with_controller(
        base,
        "[sensor]\npose_nosie = [0.0, 0.0, 0.0]"
    ))
    .starts_with("sensor"));
    // Noise with a continuous-time controller: drawn per sample, so refused.
    let cont = "[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]\nsample_time = 0.0";
    assert_eq!(
        error_key(&with_controller(
            cont,
            "[sensor]\nvelocity_noise = [0.01, 0.0, 0.0]"
        )),
        "controller.sample_time"
    );
    let (s, _) = Scenario::parse(
        &with_controller(
            base,
            "[compare.pd-plus]\nkp = [30.0, 30.0, 30.0]\nkd = [5.0, 5.0, 1.0]",
        ),
        "t.toml",
    )
    .unwrap();
    let pd = s.compare["pd-plus"];
    let Law::PdPlus(g) = pd.law else {
        panic!("{:?}", pd.law)
    };
    assert_eq!(
        (g.kp, g.kd, pd.timing),
        (
            [30.0; 3],
            [5.0, 5.0, 1.0],
            omnipbc_sim::sim::Timing::sampled(0.01)
        )
    );
}

/// Issue 18: the tracking errors of every kind with a linear closed loop (p-regulator
/// excepted: it has no feedforward, so its error is not the loop's free response), pinned to
/// the closed form, on the paper's circle with the controller in continuous time. Over
/// [0, 10 s] theta = 0, C = 0 and e_x = 0, and the y error is the y axis' free response
/// `m e'' + c e' + k e = 0` from `e = 0`, `e' = -q_d'(0) = -0.8 (2 pi / 30)`; at 10 s the heading
/// ramp starts, `e_theta'` jumps to -0.32 rad/s and `e_theta` is the theta axis' response (C
/// acts on x and y only). The closed forms come from the kind's poles (`poles()` of its
/// linear equivalent) and are sampled on the rows' 10 ms grid. Dropping a feedforward term or
/// a wrong gain shows here as a mismatch, not only as a threshold crossed.
#[test]
fn linear_kinds_track_the_paper_circle_as_their_closed_form() {
    // RK4 at 0.1 ms: the theta axis' fast pole (D/M) is stiff for the file's 1 ms step.
    let text = paper()
        .replace("sample_time = 0.01", "sample_time = 0.0")
        .replace("step = 0.001", "step = 0.0001");
    let (s, _) = Scenario::parse(&text, "paper").unwrap();
    let model = Model::new(s.robot).unwrap();
    let free = |a: &omnipbc_sim::analysis::AxisLoop, v0: f64, t: f64| {
        let p = a.poles();
        let (s1, s2) = (p.slow, p.fast);
        let r = if s1.im != 0.0 {
            (s1.re * t).exp() * (s1.im * t).sin() / s1.im
        } else if s1.re == s2.re {
            t * (s1.re * t).exp()
        } else {
            ((s1.re * t).exp() - (s2.re * t).exp()) / (s1.re - s2.re)
        };
        v0 * r
    };
    let mut checked = 0;
    for kind in KINDS.iter().filter(|k| k.name != "p-regulator") {
        let (spec, _) = compare::spec_for(&s, &model, kind);
        let sc = compare::with_controller(&s, spec);
        let Ok(eq) = omnipbc_sim::checks::linear_equivalent(&sc, &model) else {
            continue;
        };
        let run = report::run(&sc);
        assert!(run.failure.is_none(), "{}", kind.name);
        let v0 = 0.8 * 2.0 * std::f64::consts::PI / 30.0;
        let (mut worst_y, mut peak_y, mut worst_h, mut peak_h) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for r in &run.records {
            let e = r.q - r.reference.q;
            if r.t < 10.0 - 1e-9 {
                let ey = free(&eq.axes[1], -v0, r.t);
                worst_y = worst_y.max((e.y - ey).abs()).max(e.x.abs());
                peak_y = peak_y.max(ey.abs());
            } else {
                let eh = free(&eq.axes[2], -0.32, r.t - 10.0);
                worst_h = worst_h.max((e.z - eh).abs());
                peak_h = peak_h.max(eh.abs());
            }
        }
        eprintln!(
            "{}: [0, 10 s] e_y peak {peak_y:.4e} m, deviation {worst_y:.1e}; [10, 30 s] e_theta peak {peak_h:.4e} rad, deviation {worst_h:.1e}",
            kind.name
        );
        assert!(
            worst_y <= 1e-5 * peak_y,
            "{}: {worst_y:e} of {peak_y:e}",
            kind.name
        );
        // The heading's deviation is first order in the step (4.8e-5 rad at 1 ms, 4.8e-6 rad
        // at 0.1 ms on passivity: 7.6e-4 of the peak). Probable source, not yet confirmed:
        // the last RK4 stage of the step that ends at the ramp's start evaluates the
        // reference at t = 10 s, where it is right-continuous (already ramping), an O(h)
        // error. The bound is 2e-3 of the peak, far below what a wrong pole or a dropped
        // term gives.
        assert!(
            worst_h <= 2e-3 * peak_h,
            "{}: {worst_h:e} of {peak_h:e}",
            kind.name
        );
        // And the report's metrics are those peaks.
        let m = run.metrics();
        assert!((m.windows[0].metrics.max_translation_error_m - peak_y).abs() <= 1e-5 * peak_y);
        assert!((m.windows[1].metrics.max_heading_error_rad - peak_h).abs() <= 2e-3 * peak_h);
        checked += 1;
    }
    assert!(checked >= 3, "{checked} kinds with a linear equivalent");
}

/// Every kind with its matched default gains tracks the paper's circle on the nominal plant
/// with an ideal sensor (p-regulator excepted: Remark 4 is a regulator and lags a moving
/// reference by design).
#[test]
fn every_kind_tracks_the_paper_circle() {
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    let model = Model::new(s.robot).unwrap();
    for kind in KINDS {
        let (spec, _) = compare::spec_for(&s, &model, kind);
        let run = report::run(&compare::with_controller(&s, spec));
        assert!(run.failure.is_none(), "{}", kind.name);
        let m = run.metrics();
        let e = m.whole.max_translation_error_m;
        if kind.name == "p-regulator" {
            assert!(e > 0.1, "p-regulator lags the circle: {e}");
        } else {
            assert!(e < 6e-3, "{}: max translation error {e} m", kind.name);
            assert!(m.whole.max_heading_error_rad < 1e-2, "{}", kind.name);
        }
    }
}

/// The velocity-step peak against a dense grid of the simulated-free closed form, in the
/// overdamped (the paper's), critically damped and underdamped cases; and the matched
/// computed-torque rate reproduces the passivity law's peak, 1 / (e w).
#[test]
fn matched_computed_torque_peak() {
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    let model = Model::new(s.robot).unwrap();
    let (m, d) = (model.mass_diag().x, model.damping_diag().x);
    // Integrate m e'' + d e' + k e = 0 from e = 0, e' = 1 with small RK4 steps; take the max.
    let grid_peak = |m: f64, d: f64, k: f64, t_end: f64| {
        let f = |x: [f64; 2]| [x[1], -(d * x[1] + k * x[0]) / m];
        let (mut x, h, mut best) = ([0.0, 1.0], t_end / 200_000.0, 0.0f64);
        for _ in 0..200_000 {
            let k1 = f(x);
            let k2 = f([x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]]);
            let k3 = f([x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]]);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]]);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            best = best.max(x[0]);
        }
        best
    };
    for (mm, dd, kk, t_end) in [
        (m, d, 20.0, 1.0),
        (1.0, 4.0, 4.0, 5.0),
        (1.0, 1.0, 4.0, 5.0),
    ] {
        let a = compare::velocity_step_peak(mm, dd, kk);
        let b = grid_peak(mm, dd, kk, t_end);
        assert!((a - b).abs() < 1e-6 * b, "{a} vs {b}");
    }
    let peak = compare::velocity_step_peak(m, d, 20.0);
    let w = compare::matched_computed_torque_rate(&model, &[20.0; 3]);
    assert!((1.0 / (std::f64::consts::E * w[0]) - peak).abs() < 1e-6 * peak);
}

/// Seeded noise: same seed, same bits; another seed, other bits; sample standard deviation
/// within 5 % of the configured sigma (3001 samples: standard error about 1.3 %).
#[test]
fn sensor_noise_is_seeded_gaussian() {
    let extra = |seed: u64| {
        format!("[sensor]\npose_noise = [0.002, 0.0, 0.0]\nvelocity_noise = [0.0, 0.05, 0.0]\nseed = {seed}")
    };
    let base = "[controller]\nkind = \"passivity\"\nkp = [20.0, 20.0, 20.0]";
    let run_seed = |seed| {
        let (s, _) = Scenario::parse(&with_controller(base, &extra(seed)), "t").unwrap();
        report::run(&s)
    };
    let a = run_seed(7);
    let b = run_seed(7);
    let c = run_seed(8);
    let meas = |r: &report::Run| -> Vec<[f64; 4]> {
        r.records
            .iter()
            .map(|x| {
                let n = x.measurement.q - x.q;
                let v = x.measurement.q_dot - x.q_dot;
                [n.x, n.y, v.x, v.y]
            })
            .collect()
    };
    assert_eq!(meas(&a), meas(&b));
    assert_ne!(meas(&a), meas(&c));
    let na = meas(&a);
    let n = na.len() as f64;
    let sd = |i: usize| (na.iter().map(|r| r[i] * r[i]).sum::<f64>() / n).sqrt();
    assert!((sd(0) - 0.002).abs() < 0.05 * 0.002, "{}", sd(0));
    assert_eq!(sd(1), 0.0);
    assert_eq!(sd(2), 0.0);
    assert!((sd(3) - 0.05).abs() < 0.05 * 0.05, "{}", sd(3));
}

/// At constant velocity along a line with constant heading and an exact start, passivity's
/// voltage is constant, u = B^-1 D q_d' (eq. (11) with e = 0, q_d'' = 0, C = 0): the effort over
/// [0, T] is |u|^2 T and the ripple is zero.
#[test]
fn effort_and_ripple_of_a_constant_voltage() {
    let text = paper()
        .replace(
            "kind = \"circle\"\nradius = 0.8\nperiod = 30.0",
            "kind = \"line\"\nstart = [0.0, 0.0]\nvelocity = [0.1, -0.05]",
        )
        .replace(
            "kind = \"ramp\"\nstart = 10.0\nrate = 0.32",
            "kind = \"constant\"\nvalue = 0.3",
        )
        .replace(
            "pose = [0.8, 0.0, 0.0]",
            "pose = [0.0, 0.0, 0.3]\nvelocity = [0.1, -0.05, 0.0]",
        );
    let (s, _) = Scenario::parse(&text, "line").unwrap();
    let run = report::run(&s);
    let model = run.model;
    let u = model.input_inverse(0.3) * (model.damping() * Vector3::new(0.1, -0.05, 0.0));
    // The scenario's windows are [0, 10] and [10, 30].
    let row = window_row(&compare::rows(&run.metrics()), 0.0, 10.0);
    let expected = u.norm_squared() * 10.0;
    assert!((row.control_effort_v2s - expected).abs() < 1e-9 * expected);
    assert!(row.voltage_ripple_v < 1e-12);
    // The whole run, [0, 30]: three times the effort.
    let whole = window_row(&compare::rows(&run.metrics()), 0.0, 30.0);
    assert!((whole.control_effort_v2s - 3.0 * expected).abs() < 3e-9 * expected);
}

/// The comparison row over `[start, end]`.
fn window_row(rows: &[compare::CompareRow], start: f64, end: f64) -> compare::CompareRow {
    rows.iter()
        .find(|r| r.start == start && r.end == end)
        .unwrap_or_else(|| panic!("no row over [{start}, {end}] in {rows:?}"))
        .clone()
}

/// The ripple filter at the Nyquist frequency: u_k = (-1)^k passes with the gain of
/// H(z) = a (1 - z^-1) / (1 - a z^-1) at z = -1, 2a / (1 + a).
#[test]
fn high_pass_gain_at_nyquist() {
    let (s, _) = Scenario::parse(&paper(), "paper").unwrap();
    let mut run = report::run(&s);
    for (k, r) in run.records.iter_mut().enumerate() {
        r.u = Vector3::repeat(if k % 2 == 0 { 1.0 } else { -1.0 });
    }
    let y = compare::high_pass(&run.records, compare::RIPPLE_CUTOFF_HZ);
    let tau = 1.0 / (std::f64::consts::TAU * compare::RIPPLE_CUTOFF_HZ);
    let a = tau / (tau + 0.01);
    let gain = 2.0 * a / (1.0 + a);
    let last = y.last().unwrap().x.abs();
    assert!((last - gain).abs() < 1e-9, "{last} vs {gain}");
}

/// The paper's argument, measured (docs/comparison.md section 5.2): on the noisy scenario,
/// with matched gains, passivity's voltage ripple in [10, 30] s is well below pd-plus's and
/// computed torque's while its RMS tracking error is comparable (within a factor 2 of the
/// best of the three). The noise-free ripple is the floor all three share.
#[test]
fn passivity_has_the_least_ripple_under_noise() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/paper-circle-noise.toml");
    let (s, _) = Scenario::load(&path).unwrap();
    let model = Model::new(s.robot).unwrap();
    let row = |name: &str| {
        let kind = omnipbc_sim::scenario::Descriptor::find(name).unwrap();
        let (spec, _) = compare::spec_for(&s, &model, kind);
        let run = report::run(&compare::with_controller(&s, spec));
        window_row(&compare::rows(&run.metrics()), 10.0, 30.0)
    };
    let p = row("passivity");
    let d = row("pd-plus");
    let c = row("computed-torque");
    assert!(p.voltage_ripple_v < 0.5 * d.voltage_ripple_v, "{p:?} {d:?}");
    assert!(p.voltage_ripple_v < 0.5 * c.voltage_ripple_v, "{p:?} {c:?}");
    let best = d.rms_translation_error_m.min(c.rms_translation_error_m);
    assert!(p.rms_translation_error_m < 2.0 * best, "{p:?} {d:?} {c:?}");
}
