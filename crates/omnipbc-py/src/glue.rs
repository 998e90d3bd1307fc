//! What the Python module does, without Python: scenarios kept with their TOML text, runs
//! turned into columns and files, the model's numbers, comparisons and sweep rows. The
//! `python` feature's bindings (`crate::py`) only convert arguments and results; everything
//! here is tested by `cargo test` with no Python installed.
//!
//! The simulator is used through its public API only: `Scenario::parse`, `report::run`,
//! `Run::column_values`, `Run::metrics_json`, `Run::write_timeseries` (the functions the CLI
//! writes its files with), `compare::spec_for`, and `sweep::Prepared::run_row` (the row the
//! CLI's sweep writes).

use omnipbc_sim::compare;
use omnipbc_sim::report::{self, Run};
use omnipbc_sim::scenario::{Descriptor, Scenario, ScenarioError};
use omnipbc_sim::sweep::{self, Axis, Prepared, Sampling, SweepError, SweepSpec};
use rayon::prelude::*;
use serde_json::{json, Value};
use std::fmt;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// A validated scenario with the TOML text it was made from (which `with_values` patches and
/// `to_toml` returns) and the name its errors give the file.
#[derive(Clone, Debug)]
pub struct Source {
    /// The TOML text.
    pub text: String,
    /// The file's name in messages (quoted as the CLI quotes it).
    pub file: String,
    /// The validated scenario.
    pub scenario: Scenario,
    /// The load-time warnings, `key: message`.
    pub warnings: Vec<String>,
    /// The directory relative paths in it (`trajectory.file`) start from: the scenario
    /// file's for a loaded file, else the current directory (`None`).
    pub dir: Option<PathBuf>,
}

impl Source {
    /// Parses and validates `text`; `file` names it in errors; relative paths in it start
    /// from the current directory.
    pub fn parse(text: String, file: String) -> Result<Source, ScenarioError> {
        Source::parse_in(text, file, None)
    }

    /// Parses and validates `text` whose relative paths start from `dir`.
    pub fn parse_in(
        text: String,
        file: String,
        dir: Option<PathBuf>,
    ) -> Result<Source, ScenarioError> {
        let (scenario, warnings) = Scenario::parse_in(&text, &file, dir.as_deref())?;
        Ok(Source {
            text,
            file,
            scenario,
            warnings: warnings.iter().map(ToString::to_string).collect(),
            dir,
        })
    }

    /// Reads and validates a scenario file: what `Scenario::load` does (the CLI's loader,
    /// the same messages), keeping the text.
    pub fn load(path: &Path) -> Result<Source, ScenarioError> {
        let file = omnipbc_sim::text::quoted_path(path);
        let text = fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        Source::parse_in(text, file, path.parent().map(Path::to_path_buf))
    }

    /// A scenario from a JSON document of the same tables and keys as the TOML file.
    pub fn from_json(json: &str, file: String) -> Result<Source, ScenarioError> {
        let invalid = |found: String| ScenarioError::Invalid {
            file: file.clone(),
            key: "(document)".into(),
            found,
            expected:
                "a dict of tables, numbers, strings, booleans and lists (no None, NaN or infinity)"
                    .into(),
        };
        let value: serde_json::Value = serde_json::from_str(json)
            .map_err(|e| invalid(format!("a value TOML cannot hold ({e})")))?;
        let tree = toml::Value::try_from(value)
            .map_err(|e| invalid(format!("a value TOML cannot hold ({e})")))?;
        let text = toml::to_string(&tree).map_err(|e| invalid(e.to_string()))?;
        Source::parse(text, file)
    }

    /// The scenario with numbers set at sweep key paths (`controller.kp[0]`,
    /// `plant.true.mass`), re-validated: the same patching as a sweep's runs
    /// ([`sweep::set_key`], then [`Scenario::parse`] of the patched tree).
    pub fn with_values(&self, values: &[(String, f64)]) -> Result<Source, ScenarioError> {
        let context = {
            let kv: Vec<String> = values.iter().map(|(k, x)| format!("{k} = {x}")).collect();
            format!("{} (with {})", self.file, kv.join(", "))
        };
        let invalid = |key: &str, found: String, expected: &str| ScenarioError::Invalid {
            file: context.clone(),
            key: key.to_string(),
            found,
            expected: expected.to_string(),
        };
        let mut tree: toml::Value = toml::from_str(&self.text)
            .map_err(|e| invalid("(syntax)", e.to_string(), "a TOML document"))?;
        for (key, x) in values {
            sweep::set_key(&mut tree, key, *x).map_err(|m| ScenarioError::Parse {
                file: context.clone(),
                key: key.clone(),
                message: m,
            })?;
        }
        let text = toml::to_string(&tree)
            .map_err(|e| invalid("(document)", e.to_string(), "a TOML document"))?;
        let mut out = Source::parse_in(text, context, self.dir.clone())?;
        // Later errors (a run's failure) name the original file.
        out.file = self.file.clone();
        Ok(out)
    }
}

/// `metrics.json`'s `failure`: when and why a run stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct Stop {
    /// s.
    pub t: f64,
    /// The cause, as text.
    pub cause: String,
}

/// A run with everything Python reads from it.
pub struct RunOutput {
    /// The run itself (for `save`).
    pub run: Run,
    /// Every `timeseries.csv` column, named as in [`report::COLUMNS`].
    pub columns: Vec<(&'static str, Vec<f64>)>,
    /// `metrics.json`, as the CLI writes it.
    pub metrics_json: String,
    /// `Some` for a partial run.
    pub failure: Option<Stop>,
}

/// Simulates a scenario and extracts its columns and metrics.
pub fn run(s: &Scenario) -> Result<RunOutput, String> {
    let run = report::run(s);
    output(run)
}

fn output(run: Run) -> Result<RunOutput, String> {
    let columns = report::COLUMNS
        .iter()
        .map(|(name, _)| *name)
        .zip(run.column_values())
        .collect();
    let metrics_json = run
        .metrics_json()
        .map_err(|e| format!("metrics.json: {e}"))?;
    let failure = run.failure.as_ref().map(|f| Stop {
        t: f.t,
        cause: f.cause.clone(),
    });
    Ok(RunOutput {
        run,
        columns,
        metrics_json,
        failure,
    })
}

/// The message of a failed run, as the CLI words it (less the CLI's output directory).
pub fn failure_message(file: &str, stop: &Stop) -> String {
    format!(
        "{file}: the run failed at t = {} s: {}; the results up to then are in the error's `result` (marked partial)",
        stop.t, stop.cause
    )
}

/// Why [`save`] did not write.
#[derive(Debug)]
pub enum SaveError {
    /// A file it would write exists, and `overwrite` is off.
    Exists(PathBuf),
    /// Creating or writing failed.
    Io(PathBuf, std::io::Error),
    /// A file's content could not be made.
    Format(String),
}

impl fmt::Display for SaveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SaveError::Exists(p) => write!(
                f,
                "{}: found an existing file, expected none (pass overwrite=True to replace it)",
                omnipbc_sim::text::quoted_path(p)
            ),
            SaveError::Io(p, e) => write!(f, "{}: {e}", omnipbc_sim::text::quoted_path(p)),
            SaveError::Format(m) => f.write_str(m),
        }
    }
}

/// The files of a run, as `omnipbc run` writes them: `timeseries.csv`, `metrics.json` and,
/// for a partial run, `PARTIAL.txt` (the plots are the CLI's; Python has `Result.plot`).
pub fn run_files(run: &Run, file: &str) -> Result<Vec<(&'static str, Vec<u8>)>, SaveError> {
    let mut csv = Vec::new();
    run.write_timeseries(&mut csv)
        .map_err(|e| SaveError::Format(format!("timeseries.csv: {e}")))?;
    let json = run
        .metrics_json()
        .map_err(|e| SaveError::Format(format!("metrics.json: {e}")))?;
    let mut files = vec![("timeseries.csv", csv), ("metrics.json", json.into_bytes())];
    if let Some(f) = &run.failure {
        files.push((
            "PARTIAL.txt",
            format!(
                "PARTIAL RESULTS: the run of {file} stopped at t = {} s of {} s.\nCause: {}\n",
                f.t, run.scenario.duration, f.cause
            )
            .into_bytes(),
        ));
    }
    Ok(files)
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `files` into `dir` (created if missing). Each file is written under a temporary
/// name of its own (created new, never an existing file) and renamed into place, so that no
/// reader ever sees half a file. Without `overwrite`, an existing file of the same name is an
/// error before anything is written; nothing else in `dir` is touched.
pub fn save(dir: &Path, files: &[(&str, Vec<u8>)], overwrite: bool) -> Result<(), SaveError> {
    fs::create_dir_all(dir).map_err(|e| SaveError::Io(dir.to_path_buf(), e))?;
    if !overwrite {
        if let Some((name, _)) = files.iter().find(|(n, _)| dir.join(n).exists()) {
            return Err(SaveError::Exists(dir.join(name)));
        }
    }
    for (name, bytes) in files {
        let target = dir.join(name);
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
        let written = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()))
            .and_then(|_| fs::rename(&tmp, &target));
        if let Err(e) = written {
            // Only the temporary file this call created, if it did.
            let _ = fs::remove_file(&tmp);
            return Err(SaveError::Io(target, e));
        }
    }
    Ok(())
}

/// The derived model of eq. (5) and the closed loop of the scenario's law: the keys of
/// `omnipbc model --json` that [`omnipbc_sim::model_doc::model_json`] gives, and `B_inv`,
/// `B(0)^-1` row by row.
pub fn model(s: &Scenario) -> Value {
    let mut doc = omnipbc_sim::model_doc::model_json(s);
    let b_inv = s.model.input_inverse(0.0);
    let rows: Vec<[f64; 3]> = (0..3)
        .map(|i| [b_inv[(i, 0)], b_inv[(i, 1)], b_inv[(i, 2)]])
        .collect();
    doc.insert("B_inv".into(), json!(rows));
    Value::Object(doc)
}

/// The kinds to compare: known names, each once (the CLI's `--controllers` rules).
pub fn compare_kinds(names: &[String]) -> Result<Vec<&'static Descriptor>, String> {
    let mut kinds: Vec<&'static Descriptor> = Vec::new();
    for name in names {
        let k = Descriptor::find(name.trim()).ok_or_else(|| {
            format!(
                "controllers: found \"{name}\", expected a list of {}",
                Descriptor::expected_list()
            )
        })?;
        if kinds.iter().any(|d| d.name == k.name) {
            return Err(format!(
                "controllers: found \"{name}\" twice, expected each kind once"
            ));
        }
        kinds.push(k);
    }
    Ok(kinds)
}

/// One scenario under several kinds, as `omnipbc compare` runs it: each kind's run and the
/// rows of `comparison.csv` (as JSON objects) in its order; the runs in the order of `kinds`.
pub fn compare(
    s: &Scenario,
    kinds: &[&'static Descriptor],
) -> Result<(Vec<RunOutput>, Vec<Value>), String> {
    let (runs, table) = compare::run_all(s, kinds);
    let rows = table
        .iter()
        .map(serde_json::to_value)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let outputs = runs
        .into_iter()
        .map(|c| output(c.run))
        .collect::<Result<_, _>>()?;
    Ok((outputs, rows))
}

/// A sweep over `src`: grid axes (`key`, lo, hi, points) or sampled axes (`key`, lo, hi) with
/// `runs` Latin-hypercube runs, checked and with every run's scenario validated.
pub fn sweep_spec(
    src: &Source,
    grid: Vec<(String, f64, f64, usize)>,
    sampled: Vec<(String, f64, f64)>,
    runs: Option<usize>,
    seed: u64,
    seed_key: Option<String>,
) -> Result<Prepared, SweepError> {
    let key_error = |message: &str| SweepError::Key {
        context: src.file.clone(),
        message: message.to_string(),
    };
    let (axes, sampling) = match (grid.is_empty(), sampled.is_empty(), runs) {
        (false, true, None) => (
            grid.into_iter()
                .map(|(key, lo, hi, points)| Axis { key, lo, hi, points })
                .collect(),
            Sampling::Grid,
        ),
        (true, false, Some(runs)) => (
            sampled
                .into_iter()
                .map(|(key, lo, hi)| Axis {
                    key,
                    lo,
                    hi,
                    points: 0,
                })
                .collect(),
            Sampling::LatinHypercube { runs },
        ),
        (true, false, None) => {
            return Err(key_error(
                "sample: found no runs=N, expected the number of Latin-hypercube runs",
            ))
        }
        (false, true, Some(_)) => {
            return Err(key_error(
                "runs: found it with set, expected runs only with sample (a grid has N1 x N2 x .. runs)",
            ))
        }
        (false, false, _) => {
            return Err(key_error(
                "found both set and sample, expected one kind of sweep",
            ))
        }
        (true, true, _) => return Err(SweepError::NoAxes),
    };
    Prepared::new(SweepSpec {
        file: src.file.clone(),
        base: src.text.clone(),
        axes,
        sampling,
        seed,
        seed_key,
    })
}

/// The last sweep [`prepared`] built: its spec's JSON and the prepared sweep.
type PreparedCache = Mutex<Option<(String, Arc<Prepared>)>>;
static LAST_PREPARED: PreparedCache = Mutex::new(None);

/// The sweep of `spec_json` (a [`SweepSpec`] as JSON), prepared (every run's scenario
/// validated) once per process for consecutive calls with the same spec: a Dask worker
/// running several chunks of one sweep validates its runs once, not once per chunk.
pub fn prepared(spec_json: &str, threads: Option<usize>) -> Result<Arc<Prepared>, SweepError> {
    let mut last = LAST_PREPARED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((json, prep)) = last.as_ref() {
        if json == spec_json {
            return Ok(Arc::clone(prep));
        }
    }
    let spec: SweepSpec = serde_json::from_str(spec_json).map_err(|e| SweepError::Key {
        context: "the sweep's spec".into(),
        message: format!("found text that is not a sweep spec ({e}), expected the JSON of one"),
    })?;
    // Validated on the threads the runs will have.
    let prep = Arc::new(sweep::with_threads(threads, || Prepared::new(spec))??);
    *last = Some((spec_json.to_string(), Arc::clone(&prep)));
    Ok(prep)
}

/// The rows (CSV lines, as the CLI's `results.csv` holds them) of runs `start..stop`, in run
/// order, on `threads` worker threads (`None`: rayon's default, as the CLI).
pub fn sweep_rows(
    prep: &Prepared,
    start: usize,
    stop: usize,
    threads: Option<usize>,
) -> Result<Vec<String>, SweepError> {
    let stop = stop.min(prep.spec.total_runs());
    let work = || {
        (start..stop)
            .into_par_iter()
            .map(|i| prep.run_row(i))
            .collect::<Result<Vec<_>, _>>()
    };
    sweep::with_threads(threads, work)?
}

/// Runs `f`, turning a panic into an error message: no panic crosses into Python.
pub fn guard<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| {
        let what = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        format!("omnipbc internal error (a bug, please report it): {what}")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../scenarios/paper-circle-nominal.toml");

    fn short() -> Source {
        let text = PAPER.replace("duration = 30.0", "duration = 0.3").replace(
            "windows = [[0.0, 10.0], [10.0, 30.0]]",
            "windows = [[0.0, 0.1], [0.1, 0.3]]",
        );
        Source::parse(text, "\"short.toml\"".into()).expect("valid")
    }

    #[test]
    fn columns_are_the_csv_parsed() {
        let src = short();
        let out = run(&src.scenario).expect("runs");
        let mut csv = Vec::new();
        out.run.write_timeseries(&mut csv).expect("csv");
        let text = String::from_utf8(csv).expect("utf-8");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let names: Vec<&str> = out.columns.iter().map(|(n, _)| *n).collect();
        assert_eq!(header, names);
        let mut n = 0;
        for (k, line) in lines.enumerate() {
            for (j, field) in line.split(',').enumerate() {
                let parsed: f64 = field.parse().expect("number");
                let v = out.columns[j].1[k];
                assert!(
                    parsed.to_bits() == v.to_bits() || (parsed.is_nan() && v.is_nan()),
                    "{} row {k}: {field} vs {v}",
                    names[j]
                );
            }
            n += 1;
        }
        assert_eq!(n, out.columns[0].1.len());
        assert!(n > 10);
    }

    #[test]
    fn with_values_equals_the_sweep_run() {
        let src = short();
        let prep = sweep_spec(
            &src,
            vec![("controller.kp[0]".into(), 30.0, 30.0, 1)],
            vec![],
            None,
            1,
            None,
        )
        .expect("valid");
        let patched = src
            .with_values(&[("controller.kp[0]".into(), 30.0)])
            .expect("valid");
        assert_eq!(patched.scenario, prep.scenario(0).expect("valid"));
        assert_eq!(patched.scenario.controller.law.spec().kp()[0], 30.0);
        assert_ne!(patched.scenario, src.scenario);
    }

    #[test]
    fn a_bad_key_names_the_key() {
        let e = short()
            .with_values(&[("robot.mas".into(), 3.0)])
            .expect_err("rejected")
            .to_string();
        assert!(e.contains("robot.mas") && e.contains("short.toml"), "{e}");
    }

    #[test]
    fn save_refuses_an_existing_file_and_keeps_others() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let d = tmp.path();
        fs::write(d.join("metrics.json"), "mine").expect("write");
        fs::write(d.join("notes.txt"), "mine too").expect("write");
        let files = vec![
            ("timeseries.csv", b"a\n".to_vec()),
            ("metrics.json", b"{}\n".to_vec()),
        ];
        let e = save(d, &files, false).expect_err("exists");
        assert!(matches!(e, SaveError::Exists(_)), "{e}");
        assert_eq!(
            fs::read_to_string(d.join("metrics.json")).expect("r"),
            "mine"
        );
        assert!(!d.join("timeseries.csv").exists());
        save(d, &files, true).expect("overwrites");
        assert_eq!(
            fs::read_to_string(d.join("metrics.json")).expect("r"),
            "{}\n"
        );
        assert_eq!(
            fs::read_to_string(d.join("notes.txt")).expect("r"),
            "mine too"
        );
        let mut names: Vec<String> = fs::read_dir(d)
            .expect("ls")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["metrics.json", "notes.txt", "timeseries.csv"]);
    }

    #[test]
    fn guard_turns_a_panic_into_an_error() {
        let e = guard(|| -> u8 { panic!("boom") }).expect_err("caught");
        assert!(e.contains("boom") && e.contains("internal error"), "{e}");
        assert_eq!(guard(|| 3), Ok(3));
    }

    #[test]
    fn a_spec_is_prepared_once_for_consecutive_chunks() {
        let src = short();
        let prep = sweep_spec(
            &src,
            vec![("controller.kp[1]".into(), 10.0, 30.0, 3)],
            vec![],
            None,
            1,
            None,
        )
        .expect("valid");
        let json = serde_json::to_string(&prep.spec).expect("json");
        let a = prepared(&json, None).expect("valid");
        let b = prepared(&json, Some(1)).expect("valid");
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(
            sweep_rows(&a, 0, 3, Some(1)).expect("runs"),
            sweep_rows(&prep, 0, 3, Some(1)).expect("runs")
        );
        assert!(prepared("{}", None).is_err());
    }

    #[test]
    fn sweep_rows_in_chunks_equal_one_pass() {
        let src = short();
        let prep = sweep_spec(
            &src,
            vec![],
            vec![("plant.true.mass".into(), 30.0, 36.0)],
            Some(5),
            3,
            None,
        )
        .expect("valid");
        let whole = sweep_rows(&prep, 0, 5, Some(2)).expect("runs");
        let mut parts = sweep_rows(&prep, 0, 2, Some(1)).expect("runs");
        parts.extend(sweep_rows(&prep, 2, 5, None).expect("runs"));
        assert_eq!(whole, parts);
        assert_eq!(whole.len(), 5);
        assert!(whole[3].starts_with("3,"));
    }
}
