//! `omnipbc compare`: files, table shape, atomic output, and bad input exits 2.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnipbc"))
}

fn paper() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-circle-nominal.toml")
}

#[test]
fn compare_writes_the_table_and_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let st = bin()
        .arg("compare")
        .arg(paper())
        .args(["--controllers", "passivity,computed-torque", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for f in [
        "comparison.md",
        "comparison.csv",
        "comparison.json",
        "errors.png",
        "errors.svg",
        "voltages.png",
        "voltages.svg",
        "report.html",
        "passivity/timeseries.csv",
        "computed-torque/metrics.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Windows: the whole run plus the scenario's two, times two controllers.
    let mut rd = csv::Reader::from_path(out.join("comparison.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = rd.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 6);
    let h = rd.headers().unwrap().clone();
    for key in [
        "control_effort_v2s",
        "voltage_ripple_v",
        "max_abs_voltage_v",
    ] {
        assert!(h.iter().any(|x| x == key), "{key}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("comparison.json")).unwrap())
            .unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), 6);
    assert_eq!(json["controllers"][1]["source"], "matched-default");
    // The per-controller metrics agree with the table's whole-run row.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("passivity/metrics.json")).unwrap())
            .unwrap();
    let row = json["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["controller"] == "passivity" && r["end"] == 30.0 && r["start"] == 0.0)
        .unwrap();
    assert_eq!(row["max_translation_error_m"], m["max_translation_error_m"]);
}

#[test]
fn compare_rejects_bad_input_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    for list in ["passivity,lqr", "passivity,passivity"] {
        let st = bin()
            .arg("compare")
            .arg(paper())
            .args(["--controllers", list, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(st.status.code(), Some(2));
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(err.contains("--controllers"), "{err}");
        assert!(!out.exists());
    }
    // A non-empty --out without --force is refused.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep"), "x").unwrap();
    let st = bin()
        .arg("compare")
        .arg(paper())
        .args(["--controllers", "passivity", "--no-plots", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(out.join("keep").exists());
}
