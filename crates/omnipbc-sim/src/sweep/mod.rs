//! Sweeps and Monte Carlo over any numeric scenario key (docs/analysis.md).
//!
//! A sweep is a base scenario text plus, for run `i`, values of some key paths (`robot.mass`,
//! `controller.kp[0]`, `plant.true.robot...`): each run's scenario is the base `toml::Value`
//! tree with those keys set, re-validated by [`crate::scenario::Scenario::parse`], so a typo or an invalid value
//! is an error before anything runs.
//!
//! Files in the sweep directory:
//! - `spec.json`: the sweep (base text, axes, seed) and the shard; a resumed sweep must match.
//! - `runs.csv`: the journal. A header, then one row per finished run, appended and flushed
//!   as runs finish (in completion order). A resumed sweep reads it, drops a torn last line,
//!   and runs only what is missing.
//! - `results.csv`: when every run of the shard is in the journal, its rows sorted by run.

mod journal;
mod keys;
mod runs;
mod spec;

pub use journal::{journal_path, results_path, Results, SPEC_FILE};
pub use keys::set_key;
pub use runs::Prepared;
pub use spec::{
    metric_fields, run_seed, Axis, MetricColumn, Sampling, Shard, SweepSpec, WindowColumn,
    MAX_RUNS, METRIC_COLUMNS, WINDOW_COLUMNS,
};

use crate::scenario::ScenarioError;
pub(crate) use journal::{open_journal, read_journal, read_journal_text, write_atomic};
use journal::{spec_path, write_results};
use rayon::prelude::*;
use spec::SpecFile;
use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// A sweep that cannot be run. Each variant carries what a caller needs to word it; the
/// messages here name no command-line flag (the CLI adds `--set`, `--shard`, `--force`, ...
/// where the user typed them).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// No swept key.
    #[error("found no swept key, expected at least one")]
    NoAxes,
    /// An axis whose interval is not finite or not ordered.
    #[error("{key}: found {lo}..{hi}, expected finite numbers lo <= hi")]
    Range {
        /// The swept key.
        key: String,
        /// The interval's lower end.
        lo: f64,
        /// The interval's upper end.
        hi: f64,
    },
    /// A grid axis with no points.
    #[error("{key}: found 0 points, expected at least 1")]
    NoPoints {
        /// The swept key.
        key: String,
    },
    /// Too many runs (or none): `counts` are the grid's points per axis, or the sampled
    /// runs; `total` is `None` when their product overflows.
    #[error("found {} runs{}, expected 1 to {MAX_RUNS}", run_count_text(counts, *total), if total.is_none() { format!(", more than a {}-bit count holds", usize::BITS) } else { String::new() })]
    RunCount {
        /// True for a grid sweep, false for a sampled one.
        grid: bool,
        /// Grid points per axis, or the sampled runs.
        counts: Vec<usize>,
        /// Their product; `None` when it overflows.
        total: Option<usize>,
    },
    /// A shard outside `0 <= index < count`.
    #[error("found shard {index}/{count}, expected i/N with 0 <= i < N")]
    Shard {
        /// The shard index `i`.
        index: usize,
        /// The shard count `N`.
        count: usize,
    },
    /// The worker pool could not be built.
    #[error("{threads} threads: {message}")]
    Threads {
        /// The worker threads asked for.
        threads: usize,
        /// The pool's error.
        message: String,
    },
    /// The directory holds another sweep (base, keys, ranges, seed or shard differ).
    #[error("{}: found a different sweep (other base, keys, ranges, seed or shard), expected the same sweep to resume", dir.display())]
    DifferentSweep {
        /// The sweep directory.
        dir: PathBuf,
    },
    /// A sweep file that does not read as one (`spec.json`, `runs.csv`, `results.csv`).
    #[error("{}{}: found {found}, expected {expected}", path.display(), line.map(|l| format!(": line {l}")).unwrap_or_default())]
    File {
        /// The file.
        path: PathBuf,
        /// The line, if the error is on one.
        line: Option<usize>,
        /// What was found.
        found: String,
        /// What is expected.
        expected: String,
    },
    /// The base scenario or a run's patched scenario cannot be built (`context` names the
    /// run and its values).
    #[error("{context}: {message}")]
    Key {
        /// The base scenario's file, or the run and its values.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// Shards that do not make one whole sweep.
    #[error("{0}")]
    Shards(String),
    /// A run's scenario is invalid (the message's file names the run and its values).
    #[error("{source}")]
    Scenario {
        #[source]
        /// The scenario error.
        source: ScenarioError,
    },
    /// Reading or writing the sweep's files failed.
    #[error("{path}: {message}")]
    Io {
        /// The file or directory.
        path: String,
        /// The I/O error, as text.
        message: String,
    },
}

fn run_count_text(counts: &[usize], total: Option<usize>) -> String {
    let product = counts
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(" x ");
    match total {
        Some(n) if counts.len() > 1 => format!("{product} = {n}"),
        Some(_) => product,
        None => product,
    }
}

fn not_a_spec(path: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::File {
        path: path.to_path_buf(),
        line: None,
        found: format!("text that is not a sweep's spec ({e})"),
        expected: "the spec.json an omnipbc sweep wrote".into(),
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// What [`execute`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// Runs of the shard.
    pub shard_runs: usize,
    /// Found in the journal when the sweep started.
    pub resumed: usize,
    /// Run now.
    pub ran: usize,
    /// True if every run of the shard is done (and `results.csv` written).
    pub complete: bool,
}

/// Options of [`execute`].
pub struct Options<'a> {
    /// Which runs this process does.
    pub shard: Shard,
    /// Worker threads; `None` = rayon's default (all cores, or `RAYON_NUM_THREADS`).
    pub threads: Option<usize>,
    /// Called after each row is written.
    pub on_row: &'a (dyn Fn() + Sync),
    /// Stop starting new runs once this many rows were written (an interruption, for tests
    /// and for batch schedulers with a run budget).
    pub stop_after: Option<usize>,
    /// Discard an existing sweep in the directory instead of resuming it.
    pub restart: bool,
}

/// Runs `work` on a pool of `threads` worker threads, or on rayon's global pool (all cores,
/// or `RAYON_NUM_THREADS`) for `None`: how a sweep's runs are spread.
pub fn with_threads<R: Send>(
    threads: Option<usize>,
    work: impl FnOnce() -> R + Send,
) -> Result<R, SweepError> {
    match threads {
        Some(n) => Ok(rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| SweepError::Threads {
                threads: n,
                message: e.to_string(),
            })?
            .install(work)),
        None => Ok(work()),
    }
}

/// Runs (or resumes) the shard of a sweep in `dir`.
pub fn execute(prep: &Prepared, dir: &Path, opt: &Options<'_>) -> Result<Progress, SweepError> {
    let shard = opt.shard;
    if shard.count == 0 || shard.index >= shard.count {
        return Err(SweepError::Shard {
            index: shard.index,
            count: shard.count,
        });
    }
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let spec_file = SpecFile {
        spec: prep.spec.clone(),
        shard,
    };
    let sp = spec_path(dir);
    let jp = journal_path(dir);
    if opt.restart {
        for p in [&sp, &jp, &results_path(dir)] {
            if p.exists() {
                fs::remove_file(p).map_err(|e| io(p, e))?;
            }
        }
    }
    match fs::read_to_string(&sp) {
        Ok(t) => {
            let old: SpecFile = serde_json::from_str(&t).map_err(|e| not_a_spec(&sp, e))?;
            if old != spec_file {
                return Err(SweepError::DifferentSweep {
                    dir: dir.to_path_buf(),
                });
            }
        }
        Err(_) => {
            let json = serde_json::to_string_pretty(&spec_file).map_err(|e| io(&sp, e))?;
            write_atomic(&sp, &(json + "\n"))?;
        }
    }
    let header = prep.spec.header().join(",");
    let done = read_journal(&jp, &header, 0)?;
    let mine = || (0..prep.spec.total_runs()).filter(|i| shard.contains(*i));
    let pending: Vec<usize> = mine().filter(|i| !done.contains_key(i)).collect();
    let resumed = done.len();
    // The index is read again once the runs are done; it is not held meanwhile.
    drop(done);
    let journal = Mutex::new(open_journal(&jp, &header, resumed > 0)?);
    let written = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let first_error: Mutex<Option<SweepError>> = Mutex::new(None);
    let work = || {
        pending.par_iter().for_each(|&i| {
            if stop.load(Ordering::SeqCst) {
                return;
            }
            let result = prep.run_row(i).and_then(|row| {
                let mut f = journal.lock().unwrap_or_else(|p| p.into_inner());
                if stop.load(Ordering::SeqCst) {
                    return Ok(());
                }
                f.write_all(format!("{row}\n").as_bytes())
                    .and_then(|_| f.flush())
                    .map_err(|e| io(&jp, e))?;
                let n = written.fetch_add(1, Ordering::SeqCst) + 1;
                if opt.stop_after.is_some_and(|s| n >= s) {
                    stop.store(true, Ordering::SeqCst);
                }
                Ok(())
            });
            match result {
                Ok(()) => (opt.on_row)(),
                Err(e) => {
                    stop.store(true, Ordering::SeqCst);
                    first_error
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .get_or_insert(e);
                }
            }
        })
    };
    with_threads(opt.threads, work)?;
    if let Some(e) = first_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let ran = written.load(Ordering::SeqCst);
    let rows = read_journal(&jp, &header, 0)?;
    let complete = mine().all(|i| rows.contains_key(&i));
    if complete {
        write_results(
            &results_path(dir),
            &header,
            std::slice::from_ref(&jp),
            rows.values().copied(),
        )?;
    }
    Ok(Progress {
        shard_runs: mine().count(),
        resumed,
        ran,
        complete,
    })
}

/// Merges the finished shards in `dirs` into `out` (`spec.json` as an unsharded sweep and
/// `results.csv`): they must be the shards `0..N` of one sweep, each complete.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SweepSpec, SweepError> {
    let mut spec: Option<SweepSpec> = None;
    let mut count = None;
    let mut seen = vec![];
    let mut rows = BTreeMap::new();
    let mut files = Vec::new();
    for d in dirs {
        let sp = spec_path(d);
        let t = fs::read_to_string(&sp).map_err(|e| io(&sp, e))?;
        let f: SpecFile = serde_json::from_str(&t).map_err(|e| not_a_spec(&sp, e))?;
        match &spec {
            None => spec = Some(f.spec.clone()),
            Some(s) if *s != f.spec => {
                return Err(SweepError::Shards(format!(
                    "{}: found a different sweep than {}, expected shards of one sweep",
                    d.display(),
                    dirs[0].display()
                )))
            }
            Some(_) => {}
        }
        if *count.get_or_insert(f.shard.count) != f.shard.count || seen.contains(&f.shard.index) {
            return Err(SweepError::Shards(format!(
                "{}: found shard {}/{}, expected each shard of one split exactly once",
                d.display(),
                f.shard.index,
                f.shard.count
            )));
        }
        seen.push(f.shard.index);
        let header = f.spec.header().join(",");
        let rp = results_path(d);
        if !rp.exists() {
            return Err(SweepError::Shards(format!(
                "{}: found no results.csv, expected a finished shard (resume it first)",
                d.display()
            )));
        }
        files.push(rp.clone());
        for (i, r) in read_journal(&rp, &header, files.len() - 1)? {
            if !f.shard.contains(i) {
                return Err(SweepError::Shards(format!(
                    "{}: found run {i}, which is not in shard {}/{}",
                    rp.display(),
                    f.shard.index,
                    f.shard.count
                )));
            }
            rows.insert(i, r);
        }
    }
    let spec = spec.ok_or_else(|| SweepError::Shards("found no shard directories".into()))?;
    let n = count.unwrap_or(1);
    if seen.len() != n {
        return Err(SweepError::Shards(format!(
            "found {} of the {n} shards, expected all of them",
            seen.len()
        )));
    }
    if rows.len() != spec.total_runs() {
        return Err(SweepError::Shards(format!(
            "found {} runs, expected {}",
            rows.len(),
            spec.total_runs()
        )));
    }
    fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let json = serde_json::to_string_pretty(&SpecFile {
        spec: spec.clone(),
        shard: Shard::ALL,
    })
    .map_err(|e| io(&spec_path(out), e))?;
    write_atomic(&spec_path(out), &(json + "\n"))?;
    write_results(
        &results_path(out),
        &spec.header().join(","),
        &files,
        rows.values().copied(),
    )?;
    Ok(spec)
}
