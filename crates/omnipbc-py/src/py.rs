//! The Python bindings: the native module `omnipbc._native`, which the pure-Python package
//! `omnipbc` (python/omnipbc/) wraps. Arguments and results are converted here, the GIL is
//! released while Rust simulates, and every entry point runs inside [`glue::guard`], so a
//! panic becomes `omnipbc.InternalError` instead of crossing into Python.

use crate::glue::{self, RunOutput, SaveError, Source};
use numpy::PyArray1;
use omnipbc_sim::scenario::ScenarioError as SimScenarioError;
use omnipbc_sim::sweep::SweepError;
use pyo3::create_exception;
use pyo3::exceptions::{PyFileExistsError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;

create_exception!(
    _native,
    ScenarioError,
    PyValueError,
    "An invalid scenario: the message names the file, the key, what was found and what is expected (the CLI's words)."
);
create_exception!(
    _native,
    RunError,
    PyRuntimeError,
    "A run that stopped early; `result` holds the partial result."
);
create_exception!(
    _native,
    InternalError,
    PyRuntimeError,
    "A bug in omnipbc (a Rust panic caught at the Python boundary)."
);

fn scenario_err(e: SimScenarioError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

fn sweep_err(e: SweepError) -> PyErr {
    match e {
        SweepError::Scenario { source } => scenario_err(source),
        SweepError::Key { .. } => ScenarioError::new_err(e.to_string()),
        SweepError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Runs `f` with panics turned into `InternalError`.
fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    glue::guard(f).unwrap_or_else(|m| Err(InternalError::new_err(m)))
}

/// A validated scenario and its TOML text.
#[pyclass(frozen, module = "omnipbc._native", name = "Scenario")]
struct PyScenario {
    src: Source,
}

#[pymethods]
impl PyScenario {
    /// Reads and validates a scenario file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyScenario> {
        guarded(|| {
            Source::load(&path)
                .map(|src| PyScenario { src })
                .map_err(scenario_err)
        })
    }

    /// Parses and validates TOML text; `name` names it in errors.
    #[staticmethod]
    fn from_toml(text: String, name: String) -> PyResult<PyScenario> {
        guarded(|| {
            Source::parse(text, name)
                .map(|src| PyScenario { src })
                .map_err(scenario_err)
        })
    }

    /// A scenario from a JSON document of the TOML file's tables and keys.
    #[staticmethod]
    fn from_json(json: String, name: String) -> PyResult<PyScenario> {
        guarded(|| {
            Source::from_json(&json, name)
                .map(|src| PyScenario { src })
                .map_err(scenario_err)
        })
    }

    /// The scenario with numbers set at sweep key paths, re-validated.
    fn with_values(&self, values: Vec<(String, f64)>) -> PyResult<PyScenario> {
        guarded(|| {
            self.src
                .with_values(&values)
                .map(|src| PyScenario { src })
                .map_err(scenario_err)
        })
    }

    /// The TOML text.
    fn to_toml(&self) -> String {
        self.src.text.clone()
    }

    /// The scenario's `name`.
    #[getter]
    fn name(&self) -> String {
        self.src.scenario.name.clone()
    }

    /// The file's name in messages.
    #[getter]
    fn file(&self) -> String {
        self.src.file.clone()
    }

    /// The load-time warnings.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.src.warnings.clone()
    }

    /// s.
    #[getter]
    fn duration(&self) -> f64 {
        self.src.scenario.duration
    }
}

/// A finished (or partial) run, kept for `save`.
#[pyclass(frozen, module = "omnipbc._native", name = "Run")]
struct PyRun {
    out: RunOutput,
    file: String,
}

#[pymethods]
impl PyRun {
    /// Writes the CLI's files into `dir` (see `omnipbc.Result.save`).
    fn save(&self, py: Python<'_>, dir: PathBuf, overwrite: bool) -> PyResult<()> {
        guarded(|| {
            py.detach(|| {
                glue::run_files(&self.out.run, &self.file)
                    .and_then(|files| glue::save(&dir, &files, overwrite))
            })
            .map_err(|e| match e {
                SaveError::Exists(_) => PyFileExistsError::new_err(e.to_string()),
                SaveError::Io(..) => PyOSError::new_err(e.to_string()),
                SaveError::Format(_) => PyRuntimeError::new_err(e.to_string()),
            })
        })
    }

    /// `timeseries.csv` as text.
    fn timeseries_csv(&self) -> PyResult<String> {
        guarded(|| {
            let mut csv = Vec::new();
            self.out
                .run
                .write_timeseries(&mut csv)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            String::from_utf8(csv).map_err(|e| PyRuntimeError::new_err(e.to_string()))
        })
    }
}

/// `(run, columns, metrics_json, failure)`: the columns a dict of NumPy arrays (the
/// vectors moved into NumPy, not copied), `failure` `None` or `(t, message)`.
fn run_tuple<'py>(py: Python<'py>, out: RunOutput, file: &str) -> PyResult<Bound<'py, PyTuple>> {
    let cols = PyDict::new(py);
    let mut out = out;
    for (name, values) in std::mem::take(&mut out.columns) {
        cols.set_item(name, PyArray1::from_vec(py, values))?;
    }
    let metrics = out.metrics_json.clone();
    let failure = out
        .failure
        .as_ref()
        .map(|f| (f.t, glue::failure_message(file, f)));
    let run = Bound::new(
        py,
        PyRun {
            out,
            file: file.to_string(),
        },
    )?;
    (run, cols, metrics, failure).into_pyobject(py)
}

/// Simulates a scenario (GIL released).
#[pyfunction]
fn run<'py>(py: Python<'py>, scenario: &PyScenario) -> PyResult<Bound<'py, PyTuple>> {
    guarded(|| {
        let out = py
            .detach(|| glue::guard(|| glue::run(&scenario.src.scenario)))
            .map_err(InternalError::new_err)?
            .map_err(PyRuntimeError::new_err)?;
        run_tuple(py, out, &scenario.src.file)
    })
}

/// The derived model and closed loop, as JSON.
#[pyfunction]
fn model(scenario: &PyScenario) -> PyResult<String> {
    guarded(|| Ok(glue::model(&scenario.src.scenario).to_string()))
}

/// Runs under several kinds (GIL released): `(runs, rows_json)`.
#[pyfunction]
fn compare<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    controllers: Vec<String>,
) -> PyResult<(Bound<'py, PyList>, String)> {
    guarded(|| {
        let kinds = glue::compare_kinds(&controllers).map_err(PyValueError::new_err)?;
        let (outs, rows) = py
            .detach(|| glue::guard(|| glue::compare(&scenario.src.scenario, &kinds)))
            .map_err(InternalError::new_err)?
            .map_err(PyRuntimeError::new_err)?;
        let list = PyList::empty(py);
        for out in outs {
            list.append(run_tuple(py, out, &scenario.src.file)?)?;
        }
        Ok((list, serde_json::Value::from(rows).to_string()))
    })
}

/// A checked sweep: `(spec_json, header, total_runs)`; every run's scenario is validated.
#[pyfunction]
#[pyo3(signature = (scenario, grid, sampled, runs, seed, seed_key))]
fn sweep_spec(
    py: Python<'_>,
    scenario: &PyScenario,
    grid: Vec<(String, f64, f64, usize)>,
    sampled: Vec<(String, f64, f64)>,
    runs: Option<usize>,
    seed: u64,
    seed_key: Option<String>,
) -> PyResult<(String, Vec<String>, usize)> {
    guarded(|| {
        let prep = py
            .detach(|| {
                glue::guard(|| glue::sweep_spec(&scenario.src, grid, sampled, runs, seed, seed_key))
            })
            .map_err(InternalError::new_err)?
            .map_err(sweep_err)?;
        let json = serde_json::to_string(&prep.spec)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((json, prep.spec.header(), prep.spec.total_runs()))
    })
}

/// The CSV rows of runs `start..stop` of the sweep `spec_json` (GIL released).
#[pyfunction]
#[pyo3(signature = (spec_json, start, stop, threads=None))]
fn sweep_rows(
    py: Python<'_>,
    spec_json: String,
    start: usize,
    stop: usize,
    threads: Option<usize>,
) -> PyResult<Vec<String>> {
    guarded(|| {
        if threads == Some(0) {
            return Err(PyValueError::new_err(
                "threads: found 0, expected at least 1 (or None: all cores)",
            ));
        }
        py.detach(|| {
            glue::guard(|| {
                let prep = glue::prepared(&spec_json, threads)?;
                glue::sweep_rows(&prep, start, stop, threads)
            })
        })
        .map_err(InternalError::new_err)?
        .map_err(sweep_err)
    })
}

/// The kinds `omnipbc compare` compares by default.
#[pyfunction]
fn default_controllers() -> Vec<String> {
    omnipbc_sim::compare::default_controllers()
        .split(',')
        .map(str::to_string)
        .collect()
}

/// Panics inside the boundary's guard (for the test that no panic reaches Python).
#[pyfunction]
fn _panic_for_test(py: Python<'_>, in_worker_thread: bool) -> PyResult<()> {
    guarded(|| {
        if in_worker_thread {
            py.detach(|| {
                glue::guard(|| {
                    use rayon::prelude::*;
                    (0..4).into_par_iter().for_each(|i| {
                        if i == 3 {
                            panic!("a deliberate panic in a worker thread");
                        }
                    })
                })
            })
            .map_err(InternalError::new_err)
        } else {
            panic!("a deliberate panic")
        }
    })
}

/// The native part of the `omnipbc` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add(
        "COLUMNS",
        omnipbc_sim::report::COLUMNS
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>(),
    )?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyRun>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(model, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(default_controllers, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_spec, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_rows, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    Ok(())
}
