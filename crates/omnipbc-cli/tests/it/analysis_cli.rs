//! CLI tests of the design sheet, the damping analysis, and sweeps (killed and
//! resumed, sharded and merged).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const PAPER: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scenarios/paper-circle-nominal.toml"
);

fn omnipbc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnipbc"))
}

fn ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("runs");
    assert!(
        out.status.success(),
        "{:?}: {}",
        cmd,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn issue5_model_json_design_sheet() {
    let out = ok(omnipbc().args(["model", PAPER, "--json", "--target-damping-ratio", "1"]));
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["design"]["needs_damping_injection"], false);
    // t_s = ln(50) / sigma_slow, sigma_slow the slow root of M s^2 + D s + K_p.
    let m = v["M"][0].as_f64().expect("M");
    let d = v["D"][0].as_f64().expect("D");
    let sigma = (d - (d * d - 4.0 * m * 20.0).sqrt()) / (2.0 * m);
    let ts = v["design"]["axes"]["x"]["settling_time_s"]
        .as_f64()
        .expect("t_s");
    assert!((ts - 50f64.ln() / sigma).abs() < 1e-9 * ts, "{ts}");
    // A 5 s settling time cannot come from K_d on this overdamped robot: raise K_p.
    let out = ok(omnipbc().args(["model", PAPER, "--json", "--target-settling-time", "5"]));
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["design"]["axes"]["x"]["verdict"]["kind"], "raise_kp");
    let bad = omnipbc()
        .args(["model", PAPER, "--target-damping-ratio", "-1"])
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn issue5_analyze_damping_csv_matches_remark_1() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("d");
    ok(omnipbc()
        .args([
            "analyze",
            "damping",
            PAPER,
            "--gear-ratio",
            "5..185.7",
            "--points",
            "3",
            "--out",
        ])
        .arg(&out));
    let mut rd = csv::Reader::from_path(out.join("damping_gear_ratio.csv")).expect("csv");
    let h = rd.headers().expect("header").clone();
    let col = |name: &str| h.iter().position(|x| x == name).expect(name);
    let rows: Vec<csv::StringRecord> = rd.records().map(|r| r.expect("row")).collect();
    assert_eq!(rows.len(), 3);
    // Remark 1 with the paper's constants: D_x = (3/2) n R_a / (r k_t) (b_0 + k_t k_b / R_a).
    let kb = 60.0 / (2.0 * std::f64::consts::PI * 328.0);
    for r in &rows {
        let n: f64 = r[col("gear_ratio")].parse().expect("n");
        let d: f64 = r[col("D_x")].parse().expect("D");
        let expected = 1.5 * n * 0.61 / (0.06 * 0.0292) * (1.04e-4 + 0.0292 * kb / 0.61);
        assert!(
            (d - expected).abs() < 1e-9 * expected,
            "n = {n}: {d} vs {expected}"
        );
    }
    assert_eq!(&rows[0][col("energy_shaping_enough")], "false"); // n = 5
    assert_eq!(&rows[2][col("energy_shaping_enough")], "true"); // n = 185.7
    assert!(out.join("damping_gear_ratio.png").exists());
}

fn short_scenario(dir: &Path, step: f64) -> PathBuf {
    let text = std::fs::read_to_string(PAPER)
        .expect("paper")
        .replace("step = 0.001", &format!("step = {step}"));
    let p = dir.join("paper.toml");
    std::fs::write(&p, text).expect("write");
    p
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = omnipbc();
    c.arg("sweep")
        .arg(file)
        .args([
            "--sample",
            "plant.true.mass=30..36",
            "--sample",
            "controller.kp[0]=10..30",
        ])
        .args(["--runs", "12", "--seed", "3", "--no-plots", "--out"])
        .arg(out)
        .args(extra);
    c
}

/// A sweep process killed after a few rows, then resumed, gives the rows of an
/// uninterrupted sweep; its shards merged give them too.
#[test]
fn issue5_sweep_killed_resumed_and_merged() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = short_scenario(dir.path(), 0.0002);
    let whole = dir.path().join("whole");
    ok(&mut sweep(&file, &whole, &["--threads", "2"]));
    let reference = std::fs::read_to_string(whole.join("results.csv")).expect("results");
    assert_eq!(reference.lines().count(), 13);

    let cut = dir.path().join("cut");
    let mut child = sweep(&file, &cut, &["--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let journal = cut.join("runs.csv");
    let start = Instant::now();
    let rows_at_kill = loop {
        let n = std::fs::read_to_string(&journal)
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        if n >= 3 || start.elapsed() > Duration::from_secs(60) {
            child.kill().expect("kill");
            break n;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    child.wait().expect("wait");
    assert!(
        (3..12).contains(&rows_at_kill),
        "killed at {rows_at_kill} rows"
    );
    assert!(!cut.join("results.csv").exists());
    let out = ok(&mut sweep(&file, &cut, &["--threads", "2"]));
    assert!(out.contains("resumed"), "{out}");
    assert_eq!(
        std::fs::read_to_string(cut.join("results.csv")).expect("results"),
        reference
    );

    let shards: Vec<PathBuf> = (0..2).map(|i| dir.path().join(format!("s{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        ok(&mut sweep(&file, s, &["--shard", &format!("{i}/2")]));
    }
    let merged = dir.path().join("merged");
    ok(omnipbc()
        .arg("sweep-merge")
        .args(&shards)
        .arg("--out")
        .arg(&merged)
        .arg("--no-plots"));
    assert_eq!(
        std::fs::read_to_string(merged.join("results.csv")).expect("results"),
        reference
    );
}

#[test]
fn issue5_sweep_rejects_a_typo_key() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = omnipbc()
        .args(["sweep", PAPER, "--set", "robot.mas=30..36:3", "--out"])
        .arg(dir.path().join("x"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mas"), "{err}");
}

/// A plant heavier than the controller's model: `omnipbc run` notes on stderr that the
/// eq. (12) residual exceeds round-off; the nominal scenario does not.
#[test]
fn issue5_run_notes_a_residual_above_round_off() {
    let dir = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(PAPER).expect("paper") + "\n[plant.true]\nmass = 40.0\n";
    let file = dir.path().join("heavy.toml");
    std::fs::write(&file, text).expect("write");
    for (f, noted) in [(file.as_path(), true), (Path::new(PAPER), false)] {
        let out = omnipbc()
            .arg("run")
            .arg(f)
            .arg("--out")
            .arg(dir.path().join(if noted { "heavy" } else { "nominal" }))
            .arg("--no-plots")
            .output()
            .expect("runs");
        assert!(out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            err.contains("note:") && err.contains("eq. (12)"),
            noted,
            "{err}"
        );
    }
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("heavy/metrics.json")).expect("metrics"),
    )
    .expect("json");
    assert_eq!(m["stability"]["identity_holds"], false);
    assert_eq!(m["passivity"]["inequality_holds"], true);
}

#[test]
fn model_reports_the_motion_limits_and_the_profile_arrival_time() {
    let profile = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/profile.toml");
    let j: serde_json::Value =
        serde_json::from_str(&ok(omnipbc().args(["model", profile, "--json"]))).expect("json");
    // The closed forms (docs/model.md) from the printed M, D and L_0 at U = 12 V.
    let f = |v: &serde_json::Value| v.as_f64().expect("number");
    let (mx, dx, mz, dz, l0) = (
        f(&j["M"][0]),
        f(&j["D"][0]),
        f(&j["M"][2]),
        f(&j["D"][2]),
        f(&j["l0_m"]),
    );
    let l = &j["motion_limits"];
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b;
    assert!(close(f(&l["speed_any_direction_m_s"]), 18.0 / dx));
    assert!(close(
        f(&l["speed_best_direction_m_s"]),
        3f64.sqrt() * 12.0 / dx
    ));
    assert!(close(f(&l["acceleration_any_direction_m_s2"]), 18.0 / mx));
    assert!(close(f(&l["angular_rate_rad_s"]), 36.0 * l0 / dz));
    assert!(close(f(&l["angular_acceleration_rad_s2"]), 36.0 * l0 / mz));
    // The profile's limits are within them: M_x a + D_x v <= 3U/2 and likewise in rotation.
    assert!(mx * 0.5 + dx * 0.1 <= 18.0 && mz * 1.0 + dz * 0.5 <= 36.0 * l0);
    // Four 1 m segments (d/v + v/(2a) + v/(2 a_dec)) and two quarter turns (phi/w + w/alpha).
    let arrival = 4.0 * (10.0 + 0.1 + 0.2) + 2.0 * (std::f64::consts::FRAC_PI_2 / 0.5 + 0.5);
    assert!((f(&j["reference_arrival_time_s"]) - arrival).abs() < 1e-9);
    let text = ok(omnipbc().args(["model", profile]));
    assert!(
        text.contains("rotation on the spot: rate 0.6471 rad/s"),
        "{text}"
    );
    assert!(
        text.contains("arrives at its last pose at t = 48.483185 s"),
        "{text}"
    );
    // Without a voltage limit and with an analytic reference, neither is reported.
    let j: serde_json::Value =
        serde_json::from_str(&ok(omnipbc().args(["model", PAPER, "--json"]))).expect("json");
    assert!(j.get("motion_limits").is_none() && j.get("reference_arrival_time_s").is_none());
}

/// A sweep's report prints each column's minimum, mean and maximum and the runs holding
/// them as results.csv has them (computed here from the file with the csv crate), lists
/// every run of a small sweep, and says that a heat map of a grid wider than its 100 blocks
/// shows blocks of several points.
#[test]
fn sweep_report_statistics_are_those_of_results_csv_and_its_heat_map_says_its_blocks() {
    let dir = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(PAPER)
        .expect("paper")
        .replace("duration = 30.0", "duration = 0.5")
        .replace("[[0.0, 10.0], [10.0, 30.0]]", "[[0.0, 0.2]]");
    let file = dir.path().join("short.toml");
    std::fs::write(&file, text).expect("write");
    let out = dir.path().join("grid");
    ok(omnipbc()
        .arg("sweep")
        .arg(&file)
        .args([
            "--set",
            "controller.kp[0]=5..40:201",
            "--set",
            "controller.kp[1]=10..30:2",
            "--out",
        ])
        .arg(&out));
    let page = std::fs::read_to_string(out.join("report.html")).expect("report");
    assert!(
        page.contains(
            "The heat map shows the 201 x 2 grid in 67 x 2 blocks of 3 x 1 points, each \
coloured by the largest max translation error [m] of its runs."
        ),
        "no block note"
    );
    let svg = std::fs::read_to_string(out.join("heatmap.svg")).expect("svg");
    assert!(svg.contains("blocks of 3 x 1 points, each its largest"));

    let mut csv = csv::Reader::from_path(out.join("results.csv")).expect("csv");
    let header: Vec<String> = csv
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.expect("row")).collect();
    assert_eq!(rows.len(), 402);
    for name in [
        "max_translation_error_m",
        "max_abs_voltage_v",
        "controller.kp[0]",
    ] {
        let j = header.iter().position(|h| h == name).expect("column");
        let v: Vec<f64> = rows.iter().map(|r| r[j].parse().expect("number")).collect();
        let (mut imin, mut imax) = (0, 0);
        for (i, x) in v.iter().enumerate() {
            if *x < v[imin] {
                imin = i;
            }
            if *x > v[imax] {
                imax = i;
            }
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let row = format!(
            "<tr><td>{name}</td><td>402</td><td>{:.6}</td><td>{imin}</td><td>{mean:.6}</td>\
<td>{:.6}</td><td>{imax}</td></tr>",
            v[imin], v[imax]
        );
        assert!(page.contains(&row), "{name}: no row {row}");
    }
    let results = &page[page.find("id=\"results\"").expect("results table")..];
    assert_eq!(results.matches("<tr>").count(), 1 + 402);
    // Seeds (64-bit integers) are listed as results.csv writes them, and not summarised.
    let seed = header.iter().position(|h| h == "seed").expect("seed");
    for r in [&rows[0], &rows[401]] {
        assert!(
            results.contains(&format!("<td>{}</td>", &r[seed])),
            "{}",
            &r[seed]
        );
    }
    assert!(!page.contains("<tr><td>seed</td>"));
}
