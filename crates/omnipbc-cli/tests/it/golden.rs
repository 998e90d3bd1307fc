//! Golden outputs: every scenario in scenarios/ gives, byte for byte, the `timeseries.csv` and
//! `metrics.json` that `omnipbc run FILE --out DIR --no-plots` wrote before the restructure
//! (commit 4b877bf, the files in tests/golden/ were made by that commit's binary).
//!
//! `tests/golden/<scenario>/metrics.json` is that file. Each `timeseries.csv` is about 2 MB, so
//! `tests/golden/<scenario>/timeseries.csv.sha256` keeps its SHA-256, its row count, its header
//! line and the SHA-256 of each column (the column's fields joined by `\n`), so that a failure
//! names the columns that changed. The new file may have more columns than the golden one only
//! if they are listed in [`NEW_COLUMNS`]; they are dropped before comparing.

use crate::common;

use common::{run_file, scenarios_dir};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Columns that `timeseries.csv` may have beyond the golden files' (for example the
/// controllers' recorded state). The comparison drops them from the new file, then
/// wants the golden bytes. Add a column here only together with its row in the column table of
/// docs/scenario.md (the test checks that the name appears there); a column that a golden
/// header already has cannot be listed, since dropping it would hide a change.
const NEW_COLUMNS: &[&str] = &["ctrl_state1", "ctrl_state2", "ctrl_state3"];

/// Keys that `metrics.json` may have beyond the golden files' (dotted paths; issue 18's
/// checks). The comparison removes them from the new file and then wants every other key and
/// value of the golden file, exactly (as JSON values: the same numbers, strings, nesting), and
/// the golden bytes when nothing is listed. Each must be described in docs/scenario.md (the
/// test checks that its last component appears there in backticks); a key that a golden file
/// already has cannot be listed, since removing it would hide a change.
const NEW_METRICS_KEYS: &[&str] = &[
    "passivity.min_margin_t",
    "passivity.inequality_tolerance",
    "stability_along_run",
    "sampled_data",
];

/// `json` without the keys in `drop` (dotted paths into objects).
fn without_keys(mut json: serde_json::Value, drop: &[&str]) -> serde_json::Value {
    for path in drop {
        let parts: Vec<&str> = path.split('.').collect();
        let (last, parents) = parts.split_last().expect("non-empty path");
        let mut at = Some(&mut json);
        for p in parents {
            at = at.and_then(|v| v.get_mut(*p));
        }
        if let Some(obj) = at.and_then(|v| v.as_object_mut()) {
            obj.remove(*last);
        }
    }
    json
}

/// Whether a dotted path names a key present in `json`.
fn has_key(json: &serde_json::Value, path: &str) -> bool {
    let mut at = json;
    for p in path.split('.') {
        match at.get(p) {
            Some(v) => at = v,
            None => return false,
        }
    }
    true
}

/// The differences between the new `metrics.json` and the golden one, after removing
/// [`NEW_METRICS_KEYS`] from the new one; empty when the old keys are the golden ones.
fn metrics_differences(new: &str, golden: &str) -> Vec<String> {
    if new == golden {
        return Vec::new();
    }
    let parse = |t: &str| serde_json::from_str::<serde_json::Value>(t).expect("valid JSON");
    let (n, g) = (parse(new), parse(golden));
    let mut diffs = Vec::new();
    for k in NEW_METRICS_KEYS {
        if has_key(&g, k) {
            diffs.push(format!("NEW_METRICS_KEYS: `{k}` is in the golden file"));
        }
    }
    if without_keys(n, NEW_METRICS_KEYS) != g {
        diffs.push(format!(
            "differs from the golden file beyond NEW_METRICS_KEYS: {}",
            first_difference(new, golden)
        ));
    }
    diffs
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// What tests/golden/<scenario>/timeseries.csv.sha256 says about the golden file.
struct GoldenCsv {
    sha256: String,
    rows: usize,
    header: String,
    columns: Vec<(String, String)>,
}

fn read_golden_csv(path: &Path) -> GoldenCsv {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut g = GoldenCsv {
        sha256: String::new(),
        rows: 0,
        header: String::new(),
        columns: Vec::new(),
    };
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let (key, value) = line
            .split_once(' ')
            .unwrap_or_else(|| panic!("{}: bad line {line:?}", path.display()));
        match key {
            "sha256" => g.sha256 = value.to_string(),
            "rows" => g.rows = value.parse().expect("rows is a number"),
            "header" => g.header = value.to_string(),
            "column" => {
                let (name, hash) = value.split_once(' ').expect("column NAME SHA256");
                g.columns.push((name.to_string(), hash.to_string()));
            }
            _ => panic!("{}: unknown key {key:?}", path.display()),
        }
    }
    assert_eq!(g.sha256.len(), 64, "{}: sha256", path.display());
    assert!(g.rows > 0, "{}: rows", path.display());
    let names: Vec<&str> = g.columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names.join(","),
        g.header,
        "{}: one column line per header name",
        path.display()
    );
    g
}

/// `csv` without the columns named in `drop`, every other byte kept. The simulator writes
/// plain numbers (no quoting), so fields split at commas.
fn without_columns(csv: &str, drop: &[&str]) -> String {
    assert!(
        !csv.contains('"'),
        "timeseries.csv has a quoted field; the comparison assumes plain numbers"
    );
    let header: Vec<&str> = csv.lines().next().unwrap_or("").split(',').collect();
    let keep: Vec<bool> = header.iter().map(|h| !drop.contains(h)).collect();
    csv.split('\n')
        .map(|line| {
            if line.is_empty() {
                return String::new();
            }
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), header.len(), "row {line:?}: field count");
            fields
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(f, _)| *f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The differences between `csv` (with [`NEW_COLUMNS`] dropped) and the golden description;
/// empty when the bytes are the golden ones.
fn csv_differences(csv: &str, golden: &GoldenCsv) -> Vec<String> {
    let header = csv.lines().next().unwrap_or("");
    let unknown: Vec<&str> = header
        .split(',')
        .filter(|h| !NEW_COLUMNS.contains(h) && !golden.header.split(',').any(|g| g == *h))
        .collect();
    let old = without_columns(csv, NEW_COLUMNS);
    if sha256_hex(old.as_bytes()) == golden.sha256 && unknown.is_empty() {
        return Vec::new();
    }
    let mut diffs = Vec::new();
    if !unknown.is_empty() {
        diffs.push(format!(
            "columns {unknown:?} are not in the golden header nor in NEW_COLUMNS"
        ));
    }
    let old_header = old.lines().next().unwrap_or("");
    if old_header != golden.header {
        diffs.push(format!(
            "header (after dropping NEW_COLUMNS)\n  is   {old_header}\n  was  {}",
            golden.header
        ));
    }
    let rows: Vec<Vec<&str>> = old
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    if rows.len() != golden.rows {
        diffs.push(format!("{} rows, golden {}", rows.len(), golden.rows));
    }
    let names: Vec<&str> = old_header.split(',').collect();
    let mut changed = Vec::new();
    for (name, hash) in &golden.columns {
        let Some(i) = names.iter().position(|n| n == name) else {
            changed.push(format!("{name} (missing)"));
            continue;
        };
        let column: Vec<&str> = rows.iter().map(|r| r[i]).collect();
        if sha256_hex(column.join("\n").as_bytes()) != *hash {
            changed.push(name.clone());
        }
    }
    if !changed.is_empty() {
        diffs.push(format!(
            "columns whose values changed: {}",
            changed.join(", ")
        ));
    }
    if diffs.is_empty() {
        diffs.push("the bytes differ (line endings or the final newline)".to_string());
    }
    diffs
}

/// The first line where `new` and `old` differ, for the failure message.
fn first_difference(new: &str, old: &str) -> String {
    let (mut a, mut b) = (new.lines(), old.lines());
    for line in 1.. {
        match (a.next(), b.next()) {
            (None, None) => return "the final newline differs".to_string(),
            (x, y) if x == y => continue,
            (x, y) => return format!("line {line}\n  is   {x:?}\n  was  {y:?}"),
        }
    }
    unreachable!()
}

/// The stems of the files in `dir` with extension `ext` (or of its subdirectories), sorted.
fn stems(dir: &Path, ext: Option<&str>) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("entry").path())
        .filter(|p| match ext {
            Some(ext) => p.extension().is_some_and(|x| x == ext),
            None => p.is_dir(),
        })
        .map(|p| p.file_stem().expect("stem").to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Runs `scenarios/<stem>.toml` into a scratch directory; returns (timeseries.csv,
/// metrics.json) and the directory, which must live as long as they are needed.
fn run_scenario(stem: &str) -> (String, String, tempfile::TempDir) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out");
    let o = run_file(&scenarios_dir().join(format!("{stem}.toml")), &out, &[]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stem}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let read = |name: &str| {
        std::fs::read_to_string(out.join(name)).unwrap_or_else(|e| panic!("{stem}/{name}: {e}"))
    };
    (read("timeseries.csv"), read("metrics.json"), tmp)
}

#[test]
fn every_scenario_has_golden_outputs() {
    assert_eq!(
        stems(&scenarios_dir(), Some("toml")),
        stems(&golden_dir(), None),
        "scenarios/*.toml and tests/golden/*/ must match one to one; a new scenario needs \
         golden files written by the code before the change under test (see tests/golden/README.md)"
    );
}

#[test]
fn every_scenario_reproduces_its_golden_timeseries_and_metrics() {
    let docs = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/scenario.md"),
    )
    .expect("docs/scenario.md");
    for c in NEW_COLUMNS {
        assert!(
            docs.contains(&format!("`{c}`")),
            "NEW_COLUMNS: `{c}` is not described in docs/scenario.md"
        );
    }
    for k in NEW_METRICS_KEYS {
        let last = k.rsplit('.').next().expect("non-empty");
        assert!(
            docs.contains(&format!("`{last}`")),
            "NEW_METRICS_KEYS: `{k}` is not described in docs/scenario.md"
        );
    }
    let stems = stems(&golden_dir(), None);
    assert!(stems.len() >= 4, "golden scenarios: {stems:?}");
    let mut failures = Vec::new();
    for stem in &stems {
        let dir = golden_dir().join(stem);
        let golden = read_golden_csv(&dir.join("timeseries.csv.sha256"));
        for c in NEW_COLUMNS {
            assert!(
                !golden.header.split(',').any(|h| h == *c),
                "NEW_COLUMNS: `{c}` is in the golden header of {stem}; listing it would hide a change"
            );
        }
        let golden_metrics = std::fs::read_to_string(dir.join("metrics.json")).expect("golden");
        let (csv, metrics, _tmp) = run_scenario(stem);
        for d in csv_differences(&csv, &golden) {
            failures.push(format!("{stem}/timeseries.csv: {d}"));
        }
        for d in metrics_differences(&metrics, &golden_metrics) {
            failures.push(format!("{stem}/metrics.json: {d}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// The comparison itself: a change of one digit in one column of a real output is caught and
/// named, and the unchanged output passes.
#[test]
fn a_changed_digit_is_caught_and_its_column_named() {
    let stem = "paper-circle-nominal";
    let golden = read_golden_csv(&golden_dir().join(stem).join("timeseries.csv.sha256"));
    let (csv, _, _tmp) = run_scenario(stem);
    assert_eq!(csv_differences(&csv, &golden), Vec::<String>::new());

    // Row 2 (t = 0.01), column e_y: its last digit changed by one.
    let lines: Vec<&str> = csv.lines().collect();
    let names: Vec<&str> = lines[0].split(',').collect();
    let e_y = names.iter().position(|n| *n == "e_y").expect("e_y");
    let mut fields: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    let last = fields[e_y]
        .pop()
        .and_then(|c| c.to_digit(10))
        .expect("a digit");
    fields[e_y].push(char::from_digit((last + 1) % 10, 10).expect("digit"));
    let mut changed: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    changed[2] = fields.join(",");
    let changed = changed.join("\n") + "\n";
    assert_eq!(
        csv_differences(&changed, &golden),
        ["columns whose values changed: e_y"]
    );

    // A column that is not in NEW_COLUMNS is refused, even with every old byte intact.
    let extra: String = csv
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l},extra\n")
            } else {
                format!("{l},0\n")
            }
        })
        .collect();
    let d = csv_differences(&extra, &golden);
    assert!(
        d.first()
            .is_some_and(|m| m.contains("[\"extra\"] are not in the golden header")),
        "{d:?}"
    );
}

#[test]
fn dropping_listed_columns_keeps_every_other_byte() {
    let csv = "t,x,new,y\n0,1,9,-0\n0.01,1.5,8,2.5e-7\n";
    assert_eq!(
        without_columns(csv, &["new"]),
        "t,x,y\n0,1,-0\n0.01,1.5,2.5e-7\n"
    );
    assert_eq!(without_columns(csv, &[]), csv);
    assert_eq!(without_columns(csv, &["t", "y"]), "x,new\n1,9\n1.5,8\n");
}

/// The metrics comparison: a changed old value is caught, an unlisted new key is caught, a
/// listed new key is allowed.
#[test]
fn metrics_comparison_allows_only_listed_keys() {
    let golden = r#"{"a": 1.5, "passivity": {"inequality_holds": true}}"#;
    assert!(metrics_differences(golden, golden).is_empty());
    let listed = r#"{"a": 1.5, "passivity": {"inequality_holds": true, "min_margin_t": 0.0}, "sampled_data": null}"#;
    assert!(metrics_differences(listed, golden).is_empty());
    let changed = r#"{"a": 1.5, "passivity": {"inequality_holds": false}}"#;
    assert_eq!(metrics_differences(changed, golden).len(), 1);
    let unlisted = r#"{"a": 1.5, "b": 2, "passivity": {"inequality_holds": true}}"#;
    assert_eq!(metrics_differences(unlisted, golden).len(), 1);
    let digit = r#"{"a": 1.6, "passivity": {"inequality_holds": true}}"#;
    assert_eq!(metrics_differences(digit, golden).len(), 1);
}

#[test]
fn sha256_is_the_standard_one() {
    // FIPS 180-2, appendix B.1.
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}
