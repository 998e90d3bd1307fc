//! The per-wheel scenarios through the binary, and the files they write.

use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .and_then(Path::parent)
        .expect("workspace")
}

fn run(scenario: &str, out: &Path, plots: bool) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_omnipbc"));
    cmd.arg("run")
        .arg(root().join(scenario))
        .arg("--out")
        .arg(out);
    if !plots {
        cmd.arg("--no-plots");
    }
    cmd.output().expect("the binary runs")
}

fn metrics(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("metrics.json")).expect("metrics.json");
    serde_json::from_str(&text).expect("json")
}

#[test]
fn issue3_paper_circle_writes_contact_outputs_and_panel() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("circle");
    let o = run("scenarios/paper-circle.toml", &out, true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = metrics(&out);
    let counts: Vec<u64> = m["contact"]["switch_count"]
        .as_array()
        .expect("contact.switch_count")
        .iter()
        .map(|v| v.as_u64().expect("count"))
        .collect();
    let times = m["contact"]["switch_times_s"]
        .as_array()
        .expect("switch_times_s");
    for (i, c) in counts.iter().enumerate() {
        let t = times[i].as_array().expect("per wheel");
        assert_eq!(t.len() as u64, *c);
        // Sorted, inside the run.
        let t: Vec<f64> = t.iter().map(|v| v.as_f64().expect("t")).collect();
        assert!(t.windows(2).all(|w| w[0] < w[1]) && t.iter().all(|v| (0.0..=30.0).contains(v)));
    }
    // Several wheels may switch at one located instant, never fewer switches than instants.
    let instants = m["contact_switches"].as_u64().expect("contact_switches");
    assert!(instants > 0 && counts.iter().sum::<u64>() >= instants);
    assert!(
        m.get("estimate").is_none(),
        "ideal measurement has no estimate"
    );
    let mut csv = csv::Reader::from_path(out.join("timeseries.csv")).expect("csv");
    let header = csv.headers().expect("header").clone();
    for col in [
        "t",
        "x",
        "u1",
        "L1",
        "L2",
        "L3",
        "x_hat",
        "y_hat",
        "theta_hat",
    ] {
        assert!(header.iter().any(|h| h == col), "column {col}");
    }
    // The contact radii in the CSV are the two MY wheel-II radii.
    let l1 = header.iter().position(|h| h == "L1").expect("L1");
    for row in csv.records() {
        let v: f64 = row.expect("row")[l1].parse().expect("number");
        assert!(v == 0.147 || v == 0.236, "{v}");
    }
    for f in ["errors.png", "errors.svg", "voltages.png", "trajectory.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
}

#[test]
fn issue3_paper_experiment_reports_the_estimate_apart() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("exp");
    let o = run("scenarios/paper-experiment.toml", &out, false);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = metrics(&out);
    let est = &m["estimate"];
    for key in [
        "max_translation_error_m",
        "max_heading_error_rad",
        "windows",
        "drift",
    ] {
        assert!(est.get(key).is_some(), "estimate.{key}");
    }
    // Issue 18: the drift and the voltage recomputed from timeseries.csv's columns
    // (theta_hat - theta, hypot of the position estimate's error, max |u_i|) equal the
    // reported ones, and the figures docs/validation.md quotes are these.
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (x, y, th) = (col("x"), col("y"), col("theta"));
    let (xh, yh, thh) = (col("x_hat"), col("y_hat"), col("theta_hat"));
    let us = [col("u1"), col("u2"), col("u3")];
    let (mut heading, mut position, mut u_max) = (0.0f64, 0.0f64, 0.0f64);
    for line in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|f| f.parse().expect("number"))
            .collect();
        heading = heading.max((v[thh] - v[th]).abs());
        position = position.max((v[xh] - v[x]).hypot(v[yh] - v[y]));
        for &i in &us {
            u_max = u_max.max(v[i].abs());
        }
    }
    let drift = &est["drift"];
    // Equal to the last ulps: the CSV holds the exact f64 values, and the metric is the same
    // difference, possibly formed in another order.
    let close = |reported: Option<f64>, recomputed: f64| {
        reported.is_some_and(|r| (r - recomputed).abs() <= 4.0 * f64::EPSILON * recomputed.abs())
    };
    assert!(
        close(drift["max_heading_drift_rad"].as_f64(), heading),
        "{drift} vs {heading}"
    );
    assert!(
        close(drift["max_position_drift_m"].as_f64(), position),
        "{drift} vs {position}"
    );
    assert_eq!(m["max_abs_voltage_v"].as_f64(), Some(u_max));
    // The 24 V limit is not reached on this run (22.06 V).
    assert!(u_max < 24.0 && u_max > 20.0, "{u_max}");
    let doc = std::fs::read_to_string(root().join("docs/validation.md")).expect("docs");
    for quoted in [
        format!("{heading:.3} rad, {position:.3} m"),
        format!(
            "{:.1} mm",
            1e3 * est["windows"][1]["max_translation_error_m"]
                .as_f64()
                .expect("window")
        ),
    ] {
        assert!(
            doc.contains(&quoted),
            "docs/validation.md does not quote {quoted:?}"
        );
    }
}

#[test]
fn issue3_bad_backlash_key_is_exit_2_and_named() {
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(root().join("scenarios/paper-experiment.toml"))
        .expect("scenario")
        .replace("stiffness = 1.0e4", "stifness = 1.0e4");
    let file = tmp.path().join("bad.toml");
    std::fs::write(&file, text).expect("write");
    let out = tmp.path().join("never");
    let o = Command::new(env!("CARGO_BIN_EXE_omnipbc"))
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("plant.backlash"),
        "{err}"
    );
    assert!(!out.exists());
}
