//! The checks and `omnipbc model` use the closed loop of the controller kind actually
//! used, not its `kp`/`kd` read as eq. (11)'s gains.

use crate::common;

use common::{listing, paper, run_text, stderr, BIN};
use std::process::Command;

/// The paper scenario with a computed-torque `[controller]` (the same `kp`, `kd` per axis).
fn computed_torque(kp: f64, kd: f64) -> String {
    with_controller(&format!(
        "[controller]\nkind = \"computed-torque\"\nkp = [{kp:?}, {kp:?}, {kp:?}]\nkd = [{kd:?}, {kd:?}, {kd:?}]\nsample_time = 0.01"
    ))
}

fn with_controller(table: &str) -> String {
    let text = paper();
    let start = text.find("[controller]").expect("[controller]");
    let end = text.find("[plant]").expect("[plant]");
    format!("{}{table}\n\n{}", &text[..start], &text[end..])
}

fn omnipbc(dir: &std::path::Path, text: &str, args: &[&str]) -> std::process::Output {
    let file = dir.join("s.toml");
    std::fs::write(&file, text).expect("write scenario");
    Command::new(BIN)
        .args(args)
        .arg(&file)
        .output()
        .expect("run omnipbc")
}

/// Computed torque held over `T` on the axis `M e'' + D e' = tau` (`a = D/M`): the law's
/// command at `t_k`, `tau_k = M (q_d'' - kd e'_k - kp e_k) + D q'_k`, is in error coordinates
/// `w = tau/M - q_d'' + a q_d' = -kp e_k - (kd - a) e'_k`, and `e'' + a e' = w` gives, with
/// `E = exp(-a T)`, `h = (1 - E)/a`, `g = (T - h)/a`, the one-sample map
/// `[[1 - kp g, h - (kd - a) g], [-kp h, E - (kd - a) h]]`. Returns its spectral radius.
fn computed_torque_radius(m: f64, d: f64, kp: f64, kd: f64, t: f64) -> f64 {
    let a = d / m;
    let e = (-a * t).exp();
    let h = (1.0 - e) / a;
    let g = (t - h) / a;
    let (p11, p12, p21, p22) = (1.0 - kp * g, h - (kd - a) * g, -kp * h, e - (kd - a) * h);
    let (tr, det) = (p11 + p22, p11 * p22 - p12 * p21);
    let disc = tr * tr / 4.0 - det;
    if disc >= 0.0 {
        (tr / 2.0).abs() + disc.sqrt()
    } else {
        det.sqrt()
    }
}

/// The issue's case, `kp = 3600`, `kd = 120` at 10 ms: `s^2 + 120 s + 3600 = (s + 60)^2`, so
/// `omnipbc model` reports a double pole at -60 on every axis (not -17.2 and -63.7), and the
/// sampled loop's spectral radius of the closed form above (0.5981 on x, y), not eq. (11)'s
/// 3.9121. `M`, `D` are the model's (the plant the map is of).
#[test]
fn issue9_model_reports_the_computed_torque_poles_and_sampled_radius() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = computed_torque(3600.0, 120.0);
    let o = omnipbc(tmp.path(), &text, &["model", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stderr(&o), "", "no warning for a stable sampled loop");
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    for axis in ["x", "y", "theta"] {
        for pole in ["slow", "fast"] {
            assert_eq!(
                j["poles"][axis][pole],
                serde_json::json!([-60.0, 0.0]),
                "{axis} {pole}: {}",
                j["poles"]
            );
        }
        assert_eq!(j["poles"][axis]["damping_ratio"], 1.0);
    }
    for i in 0..3 {
        let (m, d) = (
            j["M"][i].as_f64().expect("M"),
            j["D"][i].as_f64().expect("D"),
        );
        let expected = computed_torque_radius(m, d, 3600.0, 120.0, 0.01);
        let got = j["sampled_spectral_radius"][i].as_f64().expect("radius");
        assert!(
            (got - expected).abs() < 1e-12,
            "axis {i}: {got} vs {expected}"
        );
        assert!(expected < 1.0);
    }
    assert_eq!(j["design"], serde_json::Value::Null);
    let o = omnipbc(tmp.path(), &text, &["model"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        out.matches("poles -60.0000, -60.0000 1/s").count(),
        3,
        "{out}"
    );
    assert!(out.contains("e'' + K_d e' + K_p e = 0"), "{out}");
}

/// A flag that is false, then true: the warning and the divergence both follow the closed
/// form's radius. `kp = 3600, kd = 120` (radius 0.598): no warning, the run completes.
/// `kp = 40000, kd = 400` (double pole at -200, radius 3.196 at 10 ms): one warning per axis,
/// and the run diverges (exit 1, partial output).
#[test]
fn issue9_divergence_warning_follows_the_law_actually_used() {
    let m_d = [(3.2777, 145.2467), (0.2332, 10.653)];
    for (kp, kd) in [(3600.0, 120.0), (40000.0, 400.0)] {
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = run_text(tmp.path(), &computed_torque(kp, kd), &[]);
        let err = stderr(&o);
        let unstable = m_d
            .iter()
            .any(|(m, d)| computed_torque_radius(*m, *d, kp, kd, 0.01) >= 1.0);
        let warned = err.contains("controller.sample_time: found 0.01 s");
        let diverged = o.status.code() == Some(1) && err.contains("the state diverged");
        assert_eq!(warned, unstable, "kp = {kp}: {err}");
        assert_eq!(diverged, unstable, "kp = {kp}: {err}");
        if unstable {
            assert_eq!(err.matches("warning: ").count(), 3, "{err}");
            assert_eq!(listing(tmp.path()), ["out.partial", "s.toml"]);
        } else {
            assert_eq!(o.status.code(), Some(0), "{err}");
            assert_eq!(err, "");
        }
    }
}

/// A kind without a linear equivalent: `omnipbc model` says so, gives no poles, and notes
/// the skipped check; `analyze damping` refuses a kind whose `kp` is not eq. (11)'s.
#[test]
fn kinds_without_an_equivalent_are_skipped_with_a_note() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let adaptive = with_controller(
        "[controller]\nkind = \"adaptive\"\nkp = [20.0, 20.0, 20.0]\ngamma = [200.0, 200.0, 200.0]\nlambda = 0.5",
    );
    let o = omnipbc(tmp.path(), &adaptive, &["model"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("no linear equivalent: "), "{out}");
    assert!(out.contains("note: controller.sample_time: "), "{out}");
    assert!(!out.contains("poles -"), "{out}");
    let o = omnipbc(tmp.path(), &adaptive, &["model", "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(j["poles"], serde_json::Value::Null);
    assert_eq!(j["sampled_spectral_radius"], serde_json::Value::Null);
    assert!(j["no_linear_equivalent"].is_string());
    assert_eq!(j["skipped_checks"][0]["key"], "controller.sample_time");

    let ct = computed_torque(3600.0, 120.0);
    let out_dir = tmp.path().join("d");
    let o = Command::new(BIN)
        .args(["analyze", "damping"])
        .arg(tmp.path().join("s.toml"))
        .args(["--gear-ratio", "10..300", "--out"])
        .arg(&out_dir)
        .output()
        .expect("run");
    // s.toml is still the adaptive scenario: eq. (11)'s K_p, so it runs.
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::write(tmp.path().join("s.toml"), ct).expect("write");
    let o = Command::new(BIN)
        .args(["analyze", "damping"])
        .arg(tmp.path().join("s.toml"))
        .args(["--gear-ratio", "10..300", "--out"])
        .arg(tmp.path().join("e"))
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains(
            "controller.kind: found \"computed-torque\", whose kp is not eq. (11)'s K_p, expected"
        ),
        "{err}"
    );
    assert!(!tmp.path().join("e").exists());
}
