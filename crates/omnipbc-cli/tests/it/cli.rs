//! The `omnipbc` binary: every example scenario runs and meets the output contract, the
//! metrics agree with a recomputation from the CSV, and invalid input exits 2.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnipbc"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const CONTRACT_COLUMNS: [&str; 13] = [
    "t", "x", "y", "theta", "x_d", "y_d", "theta_d", "e_x", "e_y", "e_theta", "u1", "u2", "u3",
];
const CONTRACT_METRICS: [&str; 7] = [
    "max_translation_error_m",
    "rms_translation_error_m",
    "max_heading_error_rad",
    "rms_heading_error_rad",
    "final_translation_error_m",
    "final_heading_error_rad",
    "max_abs_voltage_v",
];

fn column(headers: &csv::StringRecord, name: &str) -> usize {
    headers
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("column {name} missing"))
}

/// Recomputes the contract's metrics from the CSV over [a, b] (an independent reading of
/// the written data) and compares with metrics.json.
fn check_metrics(
    rows: &[Vec<f64>],
    headers: &csv::StringRecord,
    m: &serde_json::Value,
    a: f64,
    b: f64,
) {
    let (t, ex, ey, eth) = (
        column(headers, "t"),
        column(headers, "e_x"),
        column(headers, "e_y"),
        column(headers, "e_theta"),
    );
    let us = [
        column(headers, "u1"),
        column(headers, "u2"),
        column(headers, "u3"),
    ];
    let inside: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| r[t] >= a - 1e-9 && r[t] <= b + 1e-9)
        .collect();
    let n = inside.len() as f64;
    let tr: Vec<f64> = inside.iter().map(|r| r[ex].hypot(r[ey])).collect();
    let max_tr = tr.iter().cloned().fold(0.0, f64::max);
    let rms_tr = (tr.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let max_h = inside.iter().map(|r| r[eth].abs()).fold(0.0, f64::max);
    let rms_h = (inside.iter().map(|r| r[eth] * r[eth]).sum::<f64>() / n).sqrt();
    let max_u = inside
        .iter()
        .flat_map(|r| us.iter().map(move |&i| r[i].abs()))
        .fold(0.0, f64::max);
    let last = inside.last().unwrap();
    for (key, expected) in [
        ("max_translation_error_m", max_tr),
        ("rms_translation_error_m", rms_tr),
        ("max_heading_error_rad", max_h),
        ("rms_heading_error_rad", rms_h),
        ("final_translation_error_m", last[ex].hypot(last[ey])),
        ("final_heading_error_rad", last[eth].abs()),
        ("max_abs_voltage_v", max_u),
    ] {
        let got = m[key].as_f64().unwrap_or_else(|| panic!("{key} missing"));
        assert!(
            (got - expected).abs() <= 1e-12 * expected.abs().max(1e-300),
            "{key}: {got} vs {expected}"
        );
    }
}

#[test]
fn every_example_scenario_runs_and_meets_the_contract() {
    let dir = tempfile::tempdir().unwrap();
    let mut count = 0;
    for entry in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        count += 1;
        let out = dir.path().join(path.file_stem().unwrap());
        let o = bin()
            .arg("run")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{}: {}",
            path.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        for f in [
            "timeseries.csv",
            "metrics.json",
            "trajectory.png",
            "errors.png",
            "voltages.png",
            "energy.png",
            "pose.png",
            "velocities.png",
            "trajectory.svg",
            "errors.svg",
            "voltages.svg",
            "energy.svg",
            "pose.svg",
            "velocities.svg",
            "report.html",
        ] {
            let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
            assert!(len > 100, "{}: {f} missing or empty", path.display());
        }
        let mut rdr = csv::Reader::from_path(out.join("timeseries.csv")).unwrap();
        let headers = rdr.headers().unwrap().clone();
        let names: Vec<&str> = headers.iter().collect();
        assert_eq!(
            &names[..13],
            &CONTRACT_COLUMNS,
            "contract columns first, in order"
        );
        let rows: Vec<Vec<f64>> = rdr
            .records()
            .map(|r| {
                r.unwrap()
                    .iter()
                    .map(|v| v.parse::<f64>().unwrap())
                    .collect()
            })
            .collect();
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        let duration = m["duration_s"].as_f64().unwrap();
        let dt = match m["sample_time_s"].as_f64().unwrap() {
            x if x > 0.0 => x,
            _ => 0.01,
        };
        assert_eq!(
            rows.len(),
            (duration / dt).round() as usize + 1,
            "rows from 0 to duration inclusive"
        );
        assert_eq!(rows[0][0], 0.0);
        assert!((rows.last().unwrap()[0] - duration).abs() < 1e-9);
        // e = q - q_d, e_theta wrapped to (-pi, pi].
        for r in &rows {
            assert!((r[7] - (r[1] - r[4])).abs() < 1e-12);
            assert!(r[9] > -std::f64::consts::PI && r[9] <= std::f64::consts::PI);
        }
        assert!(m["scenario"].is_string());
        for k in CONTRACT_METRICS {
            assert!(m[k].is_number(), "{k}");
        }
        check_metrics(&rows, &headers, &m, 0.0, duration);
        for w in m["windows"].as_array().unwrap() {
            check_metrics(
                &rows,
                &headers,
                w,
                w["start"].as_f64().unwrap(),
                w["end"].as_f64().unwrap(),
            );
        }
    }
    assert!(count >= 1);
}

/// The paper's scenario on the nominal model: the translational error is the few millimetres
/// of the initial velocity mismatch in [0, 10] and stays small while rotating; eq. (12) holds.
#[test]
fn paper_nominal_behaviour() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = bin()
        .args([
            "run",
            "scenarios/paper-circle-nominal.toml",
            "--no-plots",
            "--out",
        ])
        .arg(&out)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let w0 = &m["windows"][0];
    let w1 = &m["windows"][1];
    assert_eq!(
        (w0["start"].as_f64(), w0["end"].as_f64()),
        (Some(0.0), Some(10.0))
    );
    // Peak of e0' (exp(s1 t) - exp(s2 t)) / (s1 - s2) with e0' = 0.8 pi / 15: about 3.7 mm.
    let peak = w0["max_translation_error_m"].as_f64().unwrap();
    assert!(peak > 3.0e-3 && peak < 4.0e-3, "{peak}");
    assert!(
        w0["max_heading_error_rad"].as_f64().unwrap() < 1e-12,
        "no rotation in [0, 10]"
    );
    assert!(w1["max_translation_error_m"].as_f64().unwrap() < 1e-3);
    assert_eq!(
        m["stability"]["identity_holds"],
        serde_json::Value::Bool(true)
    );
}

#[test]
fn model_prints_both_damping_values_and_the_poles() {
    let o = bin()
        .args(["model", "scenarios/paper-circle-nominal.toml"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("D = diag(145.2467, 145.2467, 10.6530)"),
        "{text}"
    );
    assert!(text.contains("144.428"), "{text}");
    assert!(text.contains("poles"), "{text}");
    let o = bin()
        .args(["model", "--json", "scenarios/paper-circle-nominal.toml"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success());
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((j["D"][0].as_f64().unwrap() - 145.25).abs() < 0.005);
    assert!(
        (j["paper_comparison"]["D_at_330_rpm_per_v"][2]
            .as_f64()
            .unwrap()
            - 10.6)
            .abs()
            < 0.05
    );
    let slow = j["poles"]["x"]["slow"][0].as_f64().unwrap();
    assert!((slow + 0.138).abs() < 1e-3, "{slow}");
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn invalid_input_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(repo().join("scenarios/paper-circle-nominal.toml")).unwrap();
    let cases = [
        (
            "typo.toml",
            good.replace("mass = 33.0", "masss = 33.0"),
            "robot",
            "masss",
        ),
        (
            "neg.toml",
            good.replace("mass = 33.0", "mass = -33.0"),
            "robot.mass",
            "found -33",
        ),
        (
            "kp.toml",
            good.replace("kp = [20.0, 20.0, 20.0]", "kp = [20.0, 0.0, 20.0]"),
            "controller.kp[1]",
            "found 0",
        ),
        (
            "kind.toml",
            good.replace("kind = \"circle\"", "kind = \"square\""),
            "trajectory.kind",
            "\"square\"",
        ),
    ];
    for (name, text, key, found) in cases {
        let f = write(dir.path(), name, &text);
        let out = dir.path().join(format!("out-{name}"));
        let o = bin()
            .arg("run")
            .arg(&f)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(name) && err.contains(key) && err.contains(found),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}: output written");
        // Nothing else appeared beside it either (no temporary directory left).
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains("out-"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
    // A non-empty output directory without --force.
    let out = dir.path().join("full");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "x").unwrap();
    let o = bin()
        .args(["run", "scenarios/paper-circle-nominal.toml", "--out"])
        .arg(&out)
        .current_dir(repo())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(out.join("keep.txt").exists());
}

/// A reader that has gone (`omnipbc model FILE | head -1`): the write fails with a broken
/// pipe, and the command ends quietly with status 0 instead of panicking. The pipe's read end
/// is closed before the command starts, so its first write fails, whatever the timing.
#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let o = std::process::Command::new(crate::common::BIN)
        .arg("model")
        .arg(crate::common::scenarios_dir().join("paper-circle-nominal.toml"))
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("run omnipbc");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(o.status.code(), Some(0), "{stderr}");
}
