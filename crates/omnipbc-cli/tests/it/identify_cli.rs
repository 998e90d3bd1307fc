//! `omnipbc excite --simulate` then `omnipbc identify` on the paper's nominal robot: the
//! estimates against the robot's own eq. (5) coefficients (from `Model`, not from the
//! estimator), the files, the identified scenario loading in `model`, and an unexcited
//! direction: an error, or with `--partial` reported as not identifiable.

use crate::common::{listing, scenarios_dir, BIN};
use omnipbc_core::{Model, RobotParams};
use std::process::Command;

fn omnipbc(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(BIN).args(args).output().expect("run omnipbc")
}

/// `omnipbc excite ROBOT --out DIR/ex --simulate`: the experiment's directory.
fn simulated(dir: &std::path::Path, robot: &std::path::Path) -> std::path::PathBuf {
    let ex = dir.join("ex");
    let o = omnipbc(&[
        "excite".as_ref(),
        robot.as_os_str(),
        "--out".as_ref(),
        ex.as_os_str(),
        "--simulate".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    ex
}

/// `omnipbc identify LOG --robot ROBOT --out OUT EXTRA...`, which must succeed.
fn identify(
    log: &std::path::Path,
    robot: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "identify".as_ref(),
        log.as_os_str(),
        "--robot".as_ref(),
        robot.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    let o = omnipbc(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn a_simulated_log_is_identified_and_its_scenario_loads() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let robot = scenarios_dir().join("paper-circle-nominal.toml");
    let ex = simulated(tmp.path(), &robot);
    assert_eq!(
        listing(&ex),
        ["excitation.csv", "experiment.json", "log.csv"]
    );
    let id = tmp.path().join("id");
    identify(&ex.join("log.csv"), &robot, &id, &[]);
    for f in [
        "identified.json",
        "identified.toml",
        "validation.csv",
        "validation.png",
    ] {
        assert!(id.join(f).is_file(), "{f} missing: {:?}", listing(&id));
    }
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(id.join("identified.json")).expect("json"))
            .expect("valid JSON");
    let model = Model::new(RobotParams::<f64>::paper()).expect("paper model");
    let (md, dd) = (model.mass_diag(), model.damping_diag());
    let truth = [("M11", md.x), ("D11", dd.x), ("M33", md.z), ("D33", dd.z)];
    for (name, tr) in truth {
        let e = doc["estimates"]
            .as_array()
            .expect("estimates")
            .iter()
            .find(|e| e["name"] == name)
            .expect("estimate");
        let v = e["value"].as_f64().expect("identified");
        // A noise-free log of eq. (5): the estimator's own floor, well below 1e-4.
        assert!(((v - tr) / tr).abs() < 1e-4, "{name}: {v} vs {tr}");
    }
    for f in doc["fit_percent"].as_array().expect("fit") {
        assert!(f.as_f64().expect("moves") > 99.0, "{f}");
    }
    let o = omnipbc(&["model".as_ref(), id.join("identified.toml").as_os_str()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // --refine: the output-error estimates in identified.json and the summary, also within
    // 1e-4 of the truth on this noise-free log.
    let refined = tmp.path().join("refined");
    let o = identify(
        &ex.join("log.csv"),
        &robot,
        &refined,
        &["--no-plots", "--refine"],
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("output-error refinement"));
    let doc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(refined.join("identified.json")).expect("json"),
    )
    .expect("valid JSON");
    let est = doc["refined"]["estimates"].as_array().expect("refined");
    for (e, (name, tr)) in est.iter().zip(truth) {
        assert_eq!(e["name"], name);
        let v = e["value"].as_f64().expect("value");
        assert!(((v - tr) / tr).abs() < 1e-4, "{name}: {v} vs {tr}");
    }
}

/// A log that only translates (the rotation's voltages sum to zero): without `--partial`, exit 2
/// naming M33 and D33 and why, nothing written; with it, rotation reported as not identifiable,
/// translation identified, exit 0, the scenario keeping the file's inertia.
#[test]
fn an_unexcited_rotation_is_reported_not_identifiable() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let robot = scenarios_dir().join("paper-circle-nominal.toml");
    let ex = simulated(tmp.path(), &robot);
    // Keep only the x segments (ramps and steps of +x and -x): the first part of the log.
    let log = std::fs::read_to_string(ex.join("log.csv")).expect("log");
    let exp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ex.join("experiment.json")).expect("json"))
            .expect("JSON");
    let end_x = exp["segments"]
        .as_array()
        .expect("segments")
        .iter()
        .find(|s| s["name"] == "ramp +y")
        .expect("the y ramp")["start"]
        .as_f64()
        .expect("start");
    let kept: Vec<&str> = log
        .lines()
        .enumerate()
        .filter(|(i, l)| {
            *i == 0 || l.split(',').next().and_then(|t| t.parse::<f64>().ok()) < Some(end_x)
        })
        .map(|(_, l)| l)
        .collect();
    std::fs::write(tmp.path().join("x.csv"), kept.join("\n") + "\n").expect("write");
    let id = tmp.path().join("id");
    let args: [std::ffi::OsString; 7] = [
        "identify".into(),
        tmp.path().join("x.csv").into_os_string(),
        "--robot".into(),
        robot.clone().into_os_string(),
        "--out".into(),
        id.clone().into_os_string(),
        "--no-plots".into(),
    ];
    let strict: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    let o = omnipbc(&strict);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("x.csv: rows: found rotation not identifiable (M33, D33: not excited")
            && err.contains("or --partial to identify the rest"),
        "{err}"
    );
    assert!(!id.exists(), "nothing may be written on exit 2");
    let mut partial = strict.clone();
    partial.push("--partial".as_ref());
    let o = omnipbc(&partial);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(id.join("identified.json")).expect("json"))
            .expect("JSON");
    let groups = doc["groups"].as_array().expect("groups");
    assert_eq!(groups[0]["identifiable"], true);
    assert_eq!(groups[1]["identifiable"], false);
    assert!(groups[1]["reason"]
        .as_str()
        .expect("reason")
        .starts_with("not excited"));
    let m33 = doc["estimates"]
        .as_array()
        .expect("estimates")
        .iter()
        .find(|e| e["name"] == "M33")
        .expect("M33");
    assert!(m33["value"].is_null());
    let iv = doc["table1"]
        .as_array()
        .expect("table1")
        .iter()
        .find(|d| d["key"] == "robot.inertia")
        .expect("inertia");
    assert_eq!(iv["in_scenario"].as_f64(), Some(1.35));
}

/// Malformed logs through the binary (`omnipbc_sim`'s proptest `identify::fuzz` covers many more
/// at the library level): a translation-only log (`errors::translation_only_log`) with rows cut
/// short, fields of NaN, infinity, huge numbers or bytes that are not UTF-8, rows swapped or
/// repeated, a column removed, the time stamps scaled out. Every run exits 0 or 2 (never a
/// panic), and on 2 says `error: FILE: ... found ..., expected ...` and writes nothing.
#[test]
fn malformed_logs_exit_2_with_a_clear_message() {
    let robot = scenarios_dir().join("paper-experiment.toml");
    let base = crate::errors::translation_only_log();
    let mut rng = crate::common::Rng::new(11);
    for case in 0..16 {
        let mut lines: Vec<Vec<u8>> = base.lines().map(|l| l.as_bytes().to_vec()).collect();
        for _ in 0..1 + rng.below(3) {
            let n = lines.len();
            let row = 1 + rng.below(n - 1);
            let mut fields: Vec<Vec<u8>> = lines[row]
                .split(|b| *b == b',')
                .map(<[u8]>::to_vec)
                .collect();
            let col = rng.below(fields.len());
            match rng.below(8) {
                0 => {
                    let cut = rng.below(lines[row].len() + 1);
                    lines[row].truncate(cut);
                }
                1 => {
                    fields[col] = rng
                        .pick(&["NaN", "inf", "-1e308", "1e300", "x"])
                        .as_bytes()
                        .into();
                    lines[row] = fields.join(&b',');
                }
                2 => {
                    fields[col] = vec![0xff, 0xfe, b'1'];
                    lines[row] = fields.join(&b',');
                }
                3 => lines.swap(row, 1 + rng.below(n - 1)),
                4 => {
                    let l = lines[row].clone();
                    lines.insert(row, l);
                }
                5 => {
                    let mut h: Vec<Vec<u8>> =
                        lines[0].split(|b| *b == b',').map(<[u8]>::to_vec).collect();
                    h.remove(rng.below(h.len()));
                    lines[0] = h.join(&b',');
                }
                6 => {
                    for l in lines.iter_mut().skip(1) {
                        let text = String::from_utf8_lossy(l).to_string();
                        let mut f: Vec<String> = text.split(',').map(str::to_string).collect();
                        if let Ok(t) = f[0].parse::<f64>() {
                            f[0] = format!("{}", t * 1e300);
                        }
                        *l = f.join(",").into_bytes();
                    }
                }
                _ => {
                    let end = (row + rng.below(n)).min(n);
                    lines.drain(row..end);
                }
            }
        }
        let tmp = tempfile::tempdir().expect("tempdir");
        let file = tmp.path().join("log.csv");
        std::fs::write(&file, lines.join(&b'\n')).expect("write");
        let out = tmp.path().join("id");
        let o = omnipbc(&[
            "identify".as_ref(),
            file.as_os_str(),
            "--robot".as_ref(),
            robot.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--no-plots".as_ref(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        match o.status.code() {
            Some(0) => assert!(out.join("identified.json").is_file(), "case {case}"),
            Some(2) => {
                assert!(
                    err.starts_with(&format!("error: {}: ", file.display()))
                        && err.contains("found ")
                        && err.contains(", expected "),
                    "case {case}: {err}"
                );
                assert!(!out.exists(), "case {case}: written on exit 2");
            }
            code => panic!("case {case}: exit {code:?}: {err}"),
        }
    }
}

/// The heading that turns the logged pose into body increments: `midpoint` by default for a
/// robot file without odometry, `previous` when asked (and recorded in identified.json); a
/// value other than the two is refused.
#[test]
fn the_pose_heading_is_chosen_and_reported() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let robot = scenarios_dir().join("paper-circle-nominal.toml");
    let ex = simulated(tmp.path(), &robot);
    let heading = |out: &str, extra: &[&str]| {
        let id = tmp.path().join(out);
        identify(
            &ex.join("log.csv"),
            &robot,
            &id,
            &[&["--no-plots"], extra].concat(),
        );
        let doc: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(id.join("identified.json")).expect("json"),
        )
        .expect("valid JSON");
        doc["pose_heading"].as_str().map(str::to_string)
    };
    assert_eq!(heading("a", &[]).as_deref(), Some("midpoint"));
    assert_eq!(
        heading("b", &["--pose-heading", "previous"]).as_deref(),
        Some("previous")
    );
    let o = omnipbc(&[
        "identify".as_ref(),
        ex.join("log.csv").as_os_str(),
        "--robot".as_ref(),
        robot.as_os_str(),
        "--out".as_ref(),
        tmp.path().join("c").as_os_str(),
        "--pose-heading".as_ref(),
        "euler".as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("euler"));
    assert!(!tmp.path().join("c").exists());
}
