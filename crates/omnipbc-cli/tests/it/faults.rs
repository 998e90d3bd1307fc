//! Faults during a run and physically suspicious inputs (docs/errors.md, "Warnings" and
//! "Faults during a run"): exit 1 with the time and the cause, results kept only in a
//! directory marked partial; warnings on stderr whose thresholds come from closed forms.

use crate::common;

use common::{edit, listing, paper, run_text, stderr};
use std::path::Path;

/// The paper robot's derived model from Table 1 and eq. (5), computed here from the
/// parameters of scenarios/paper-circle-nominal.toml: `(M_x, D_x, M_theta)`.
fn paper_model() -> (f64, f64, f64) {
    let (m, iv, r, l0) = (33.0, 1.35, 0.06, (0.147 + 0.236) / 2.0);
    let (i0, b0, kt, ra, n) = (3.15e-5, 1.04e-4, 0.0292, 0.61, 185.7);
    let kb = 60.0 / (2.0 * std::f64::consts::PI * 328.0);
    let beta0 = n * n / (r * r) * i0;
    let beta1 = n * n / (r * r) * (b0 + kt * kb / ra);
    let beta2 = n * kt / (r * ra);
    (
        (1.5 * beta0 + m) / beta2,
        1.5 * beta1 / beta2,
        (3.0 * beta0 * l0 * l0 + iv) / beta2,
    )
}

/// The number that follows `marker` in `text` (up to the next space).
fn number_after(text: &str, marker: &str) -> f64 {
    text.split(marker)
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no number after `{marker}` in {text}"))
}

/// Checks a failed run: exit 1, no `out`, `out.partial` marked partial and consistent.
fn assert_partial(dir: &Path, o: &std::process::Output, duration: f64) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(listing(dir), ["out.partial", "s.toml"], "{err}");
    let part = dir.join("out.partial");
    let mut files = listing(&part);
    files.sort();
    assert_eq!(
        files,
        [
            "PARTIAL.txt",
            "metrics.json",
            "report.html",
            "timeseries.csv"
        ]
    );
    // The time in the message, in PARTIAL.txt, in metrics.json and on the last CSV row agree.
    let t_msg = number_after(&err, "the run failed at t = ");
    assert!(t_msg >= 0.0 && t_msg < duration, "{t_msg}");
    let note = std::fs::read_to_string(part.join("PARTIAL.txt")).expect("PARTIAL.txt");
    assert!(note.starts_with("PARTIAL RESULTS"), "{note}");
    assert!(
        note.contains(&format!("t = {t_msg} s of {duration} s")),
        "{note}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(part.join("metrics.json")).expect("json"))
            .expect("metrics.json parses");
    assert_eq!(m["complete"], serde_json::Value::Bool(false));
    assert_eq!(m["failure"]["t"].as_f64(), Some(t_msg));
    let cause = m["failure"]["cause"].as_str().expect("cause");
    assert!(err.contains(cause), "{err} vs {cause}");
    let mut rdr = csv::Reader::from_path(part.join("timeseries.csv")).expect("csv");
    let last = rdr.records().last().expect("rows").expect("row");
    assert_eq!(last[0].parse::<f64>().ok(), Some(t_msg));
}

#[test]
fn paper_scenario_has_no_warning_and_a_complete_output() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &paper(), &[]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(stderr(&o), "", "the paper scenario should not warn");
    assert_eq!(listing(tmp.path()), ["out", "s.toml"]);
}

#[test]
fn unstable_sampled_loop_warns_then_fails_with_partial_output() {
    // K_p = 1e5 V/m held for 0.1 s: the sampled loop of every axis is unstable.
    let text = edit(
        &edit(&paper(), "kp = ", "kp = [1e5, 1e5, 1e5]"),
        "sample_time = ",
        "sample_time = 0.1",
    );
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &text, &[]);
    let err = stderr(&o);
    assert_eq!(
        err.matches("has spectral radius").count(),
        3,
        "one warning per axis: {err}"
    );
    // And 0.1 s is longer than the plant's slow time constant (the plausibility warning).
    assert_eq!(err.matches("warning: ").count(), 4, "{err}");
    assert!(
        err.contains("longer than the theta axis' slow time constant"),
        "{err}"
    );
    assert!(err.contains("controller.sample_time: found 0.1 s with kp[0] = 100000"));
    assert!(err.contains("the state diverged"), "{err}");
    assert_partial(tmp.path(), &o, 30.0);

    // A later successful run into the same --out with --force removes the stale partial
    // output (without --force it is kept: tests/outdir.rs).
    let o = run_text(tmp.path(), &paper(), &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(listing(tmp.path()), ["out", "s.toml"]);
}

#[test]
fn rk4_step_beyond_its_stability_limit_warns_then_fails() {
    // Continuous controller, K_p = 1e5: the heading axis' closed-loop poles are complex with
    // |s| = sqrt(K_p / M_theta) (M s^2 + D s + K_p with D^2 < 4 M K_p), far beyond 2.785 / h.
    let (_, _, m_theta) = paper_model();
    let kp = 1e5;
    let pole = (kp / m_theta).sqrt();
    let h = 0.01;
    assert!(pole * h > 2.785);
    let text = edit(
        &edit(
            &edit(&paper(), "kp = ", "kp = [1e5, 1e5, 1e5]"),
            "sample_time = ",
            "sample_time = 0.0",
        ),
        "step = ",
        "step = 0.01",
    );
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &text, &[]);
    let err = stderr(&o);
    let shown = number_after(
        &err,
        "closed-loop pole (continuous controller) of magnitude |s| = ",
    );
    assert!((shown - pole).abs() < 1e-4 * pole, "{shown} vs {pole}");
    assert!(
        err.contains("plant.step: found 0.01 s, so |s| h = "),
        "{err}"
    );
    assert_partial(tmp.path(), &o, 30.0);
}

#[test]
fn voltage_warning_threshold_is_the_closed_form_feedforward_peak() {
    // Circle of radius R, angular rate w, constant heading 0: M q_d'' + D q_d' is a planar
    // force of constant magnitude R w sqrt(M^2 w^2 + D^2) turning once per period, and
    // B_0^-1 = B_0^T diag(2/3, 2/3, ..) gives u_i = (2/3) F . n_i with unit n_i, so the peak
    // over a full period is (2/3) R w sqrt(M^2 w^2 + D^2).
    let (m, d, _) = paper_model();
    let (r, w) = (0.8, 2.0 * std::f64::consts::PI / 30.0);
    let peak = 2.0 / 3.0 * r * w * (m * m * w * w + d * d).sqrt();
    let base = paper().replace(
        "kind = \"ramp\"\nstart = 10.0\nrate = 0.32",
        "kind = \"constant\"\nvalue = 0.0",
    );
    assert!(base.contains("kind = \"constant\""));
    let with_limit = |v: f64| {
        edit(
            &base,
            "gear_ratio = ",
            &format!("gear_ratio = 185.7\nvoltage_limit = {v}"),
        )
    };
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &with_limit(0.99 * peak), &[]);
    assert_eq!(o.status.code(), Some(0));
    let err = stderr(&o);
    let shown = number_after(&err, "the reference needs ");
    // Sampled every 10 ms over one period: the sampled peak is within 1 - cos(pi / 3000).
    assert!((shown - peak).abs() < 1e-4 * peak, "{shown} vs {peak}");
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &with_limit(1.01 * peak), &[]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(stderr(&o), "");
}

#[test]
fn long_run_along_a_line_is_not_cut_short_far_from_the_origin() {
    // 10 m/s for 1100 s ends 11 km from the origin, beyond the old 1e4 m distance limit; the
    // divergence limits are on the tracking error, which stays small here.
    let text = paper()
        .replace(
            "kind = \"circle\"\nradius = 0.8\nperiod = 30.0",
            "kind = \"line\"\nstart = [0.0, 0.0]\nvelocity = [10.0, 0.0]",
        )
        .replace(
            "kind = \"ramp\"\nstart = 10.0\nrate = 0.32",
            "kind = \"constant\"",
        )
        .replace("duration = 30.0", "duration = 1100.0")
        .replace("sample_time = 0.01", "sample_time = 0.1")
        .replace("step = 0.001", "step = 0.01")
        .replace("pose = [0.8, 0.0, 0.0]", "pose = [0.0, 0.0, 0.0]")
        .replace(
            "[[0.0, 10.0], [10.0, 30.0]]",
            "[[0.0, 10.0], [10.0, 1100.0]]",
        );
    assert!(text.contains("duration = 1100.0") && text.contains("kind = \"line\""));
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = run_text(tmp.path(), &text, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut rdr = csv::Reader::from_path(tmp.path().join("out/timeseries.csv")).expect("csv");
    let last = rdr.records().last().expect("rows").expect("row");
    // x_d(1100) = 10 * 1100 m; the robot is there to well within a metre.
    let (t, x): (f64, f64) = (last[0].parse().expect("t"), last[1].parse().expect("x"));
    assert_eq!(t, 1100.0);
    assert!((x - 11_000.0).abs() < 1.0, "x = {x}");
}

#[test]
fn force_replaces_a_non_empty_out_only_with_a_complete_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    std::fs::create_dir(tmp.path().join("out")).expect("mkdir");
    std::fs::write(tmp.path().join("out/old.txt"), "old").expect("write");
    // An earlier omnipbc output (its marker): --force may replace only such a directory.
    std::fs::write(tmp.path().join("out").join(common::MARKER), "").expect("marker");
    // A failing run with --force leaves the old directory as it was.
    let unstable = edit(
        &edit(&paper(), "kp = ", "kp = [1e5, 1e5, 1e5]"),
        "sample_time = ",
        "sample_time = 0.1",
    );
    let o = run_text(tmp.path(), &unstable, &["--force"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(listing(&tmp.path().join("out")), ["old.txt"]);
    assert_eq!(listing(tmp.path()), ["out", "out.partial", "s.toml"]);
    // A complete run with --force replaces it (and removes the stale partial output).
    let o = run_text(tmp.path(), &paper(), &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(listing(tmp.path()), ["out", "s.toml"]);
    assert_eq!(
        listing(&tmp.path().join("out")),
        ["metrics.json", "report.html", "timeseries.csv"]
    );
}

/// Found by the extended fuzz run (OMNIPBC_FUZZ_SEED=6, run 360): an absurd viscous friction
/// (1e15 N m s/rad) makes the state non-finite after two steps, and the plotting library
/// overflowed on the partial data's axis range, killing the process and leaving a temporary
/// directory behind. Plotting is now guarded: the run still ends with exit 1, the partial
/// data are kept (with a note that the plots are missing), and nothing else is left.
#[test]
fn partial_output_survives_a_plotting_failure() {
    let scenarios = common::scenarios_dir();
    let text =
        std::fs::read_to_string(scenarios.join("paper-circle-noise.toml")).expect("noise scenario");
    let text = edit(&text, "viscous_friction = ", "viscous_friction = 1e15");
    let text = edit(&text, "duration = ", "duration = 0.5");
    let text = edit(&text, "windows = ", "windows = [[0.0, 0.2], [0.2, 0.5]]");
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, &text).expect("write");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_omnipbc"))
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(tmp.path().join("out"))
        .output()
        .expect("run");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(listing(tmp.path()), ["out.partial", "s.toml"], "{err}");
    let part = tmp.path().join("out.partial");
    for f in ["PARTIAL.txt", "metrics.json", "timeseries.csv"] {
        assert!(part.join(f).is_file(), "{f}");
    }
}

/// Found by the extended fuzz run after the merge: the paper's experiment (stiction,
/// backlash, dead zone) with the heading ramp starting at t = 1e-6 s chattered at the event
/// tolerance (the guard then stopped it: exit 1). The cause was a wheel whose rolling turns
/// it back to its contact transition from either side, which the plant now holds there
/// (issue 10, defect 7; crates/omnipbc-sim/tests/it/chatter.rs). The run completes, at the
/// default step and at a hundred times smaller one. The guard itself is tested on a plant
/// that does chatter (`chattering_guard_stops_a_zeno_plant_and_says_the_step_does_not_help`).
#[test]
fn experiment_that_chattered_completes_at_any_step() {
    let text = std::fs::read_to_string(common::scenarios_dir().join("paper-experiment.toml"))
        .expect("experiment scenario");
    let text = edit(&text, "duration = ", "duration = 0.5");
    let text = edit(&text, "start = ", "start = 1e-6");
    let text = edit(&text, "windows = ", "windows = [[0.0, 0.2], [0.2, 0.5]]");
    for step in ["0.001", "1e-5"] {
        let text = edit(&text, "step = ", &format!("step = {step}"));
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = run_text(tmp.path(), &text, &[]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(0), "step {step}: {err}");
        assert!(!err.contains("chattering"), "{err}");
        assert_eq!(listing(tmp.path()), ["out", "s.toml"], "{err}");
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(tmp.path().join("out/metrics.json")).expect("json"),
        )
        .expect("metrics.json parses");
        assert_eq!(m["complete"], serde_json::Value::Bool(true));
    }
}
