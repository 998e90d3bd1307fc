//! `omnipbc tune`: its outputs, the same bytes on a second run and on a resumed one, and its
//! refusals (docs/tune.md, docs/errors.md "omnipbc tune").

use crate::common::{edit, listing, paper, stderr, BIN};
use std::path::Path;
use std::process::{Command, Output};

fn tune(file: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(BIN)
        .arg("tune")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run omnipbc")
}

/// The paper's nominal scenario, 3 s long, with a small tune over two plants.
fn small(budget: usize) -> String {
    let t = edit(&paper(), "duration = ", "duration = 3.0");
    let t = edit(&t, "windows = ", "windows = [[0.0, 3.0]]");
    format!(
        "{t}\n[tune]\nbudget = {budget}\n\n[[tune.gains]]\nkey = \"kp\"\naxes = [0, 1]\nmin = 5.0\nmax = 200.0\n\n\
         [[tune.objective]]\nmetric = \"max_translation_error_m\"\n\n\
         [tune.uncertainty]\nsamples = 2\nseed = 3\nkeys = {{ \"plant.true.mass\" = [30.0, 36.0] }}\n"
    )
}

const FILES: &[&str] = &[
    "comparison.csv",
    "evals.csv",
    "history.csv",
    "result.json",
    "tune.json",
    "tuned.toml",
];

fn read_all(dir: &Path) -> Vec<String> {
    FILES
        .iter()
        .map(|f| std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect()
}

#[test]
fn a_tune_writes_its_outputs_and_repeats_and_resumes_to_the_same_bytes() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, small(6)).expect("write");
    let a = tmp.path().join("a");
    let o = tune(&file, &a, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut want: Vec<String> = FILES.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(listing(&a), want);
    let first = read_all(&a);
    // 6 evaluations and a header.
    assert_eq!(first[1].lines().count(), 7, "{}", first[1]);
    // The tuned scenario is a valid scenario that runs.
    let o = Command::new(BIN)
        .arg("run")
        .arg(a.join("tuned.toml"))
        .arg("--out")
        .arg(tmp.path().join("run"))
        .arg("--no-plots")
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Again into another directory: the same bytes.
    let b = tmp.path().join("b");
    let o = tune(&file, &b, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(read_all(&b), first);
    // Resumed with its journal cut to 2 rows and a torn third: the same bytes.
    let journal = &first[1];
    let kept: Vec<&str> = journal.lines().take(3).collect();
    std::fs::write(b.join("evals.csv"), kept.join("\n") + "\n2,0.5").expect("cut");
    let o = tune(&file, &b, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("(2 resumed)"), "{}", stderr(&o));
    assert_eq!(read_all(&b), first);
}

#[test]
fn tune_refuses_a_scenario_without_a_tune_table_and_another_tunes_directory() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, paper()).expect("write");
    let o = tune(&file, &tmp.path().join("out"), &["--no-plots"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        stderr(&o)
            .lines()
            .next()
            .unwrap_or("")
            .replace(&format!("{}/", tmp.path().display()), ""),
        "error: s.toml: tune: found no [tune] table, expected one (docs/tune.md)"
    );
    assert_eq!(listing(tmp.path()), ["s.toml"]);
    // A directory holding another tune is not resumed.
    std::fs::write(&file, small(2)).expect("write");
    let out = tmp.path().join("out");
    assert_eq!(tune(&file, &out, &["--no-plots"]).status.code(), Some(0));
    std::fs::write(&file, small(3)).expect("write");
    let o = tune(&file, &out, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("found a different tune (other scenario text), expected the same tune to resume (pass --force to start over)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        tune(&file, &out, &["--no-plots", "--force"]).status.code(),
        Some(0)
    );
}

/// A constraint on the linear equivalent with a kind that has none is refused before
/// anything runs.
#[test]
fn tune_refuses_a_damping_constraint_for_a_kind_without_a_linear_equivalent() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("s.toml");
    let t = small(2).replace(
        "[tune.uncertainty]",
        "[tune.constraints]\nmin_damping_ratio = 0.7\n\n[tune.uncertainty]",
    );
    let t = edit(
        &t,
        "kind = \"passivity\"",
        "kind = \"adaptive\"\ngamma = [1.0, 1.0, 1.0]\nlambda = 1.0",
    );
    std::fs::write(&file, t).expect("write");
    let o = tune(&file, &tmp.path().join("out"), &["--no-plots"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("tune.constraints.min_damping_ratio: found kind \"adaptive\""),
        "{}",
        stderr(&o)
    );
    assert_eq!(listing(tmp.path()), ["s.toml"]);
}

/// The worked example of docs/tune.md is a scenario `omnipbc run` takes as it is (its
/// `[tune]` table checked and otherwise ignored), within its 12 V limit with K_p = 20 I.
#[test]
fn the_worked_example_runs_within_its_voltage_limit() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = crate::common::scenarios_dir().join("tune/paper-circle-12v.toml");
    let out = tmp.path().join("out");
    let o = crate::common::run_file(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The commanded voltage (before the driver's clamp), from timeseries.csv.
    let ts = std::fs::read_to_string(out.join("timeseries.csv")).expect("timeseries.csv");
    let mut lines = ts.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let cols: Vec<usize> = ["u1_cmd", "u2_cmd", "u3_cmd"]
        .iter()
        .map(|c| header.iter().position(|h| h == c).expect("column"))
        .collect();
    let mut peak = 0.0f64;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        for &c in &cols {
            peak = peak.max(f[c].parse::<f64>().expect("number").abs());
        }
    }
    assert!(peak > 9.0 && peak < 12.0, "peak {peak}");
}
