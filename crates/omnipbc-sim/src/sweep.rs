//! Sweeps and Monte Carlo over any numeric scenario key (docs/analysis.md).
//!
//! A sweep is a base scenario text plus, for run `i`, values of some key paths (`robot.mass`,
//! `controller.kp[0]`, `plant.true.robot...`): each run's scenario is the base `toml::Value`
//! tree with those keys set, re-validated by [`Scenario::parse`], so a typo or an invalid value
//! is an error before anything runs.
//!
//! Files in the sweep directory:
//! - `spec.json`: the sweep (base text, axes, seed) and the shard; a resumed sweep must match.
//! - `runs.csv`: the journal. A header, then one row per finished run, appended and flushed
//!   as runs finish (in completion order). A resumed sweep reads it, drops a torn last line,
//!   and runs only what is missing.
//! - `results.csv`: when every run of the shard is in the journal, its rows sorted by run.

use crate::report;
use crate::scenario::{Scenario, ScenarioError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// A sweep that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Bad input: a key, a value, a spec; nothing was run.
    #[error("{0}")]
    Input(String),
    /// A run's scenario is invalid (the message's file names the run and its values).
    #[error("{source}")]
    Scenario {
        #[source]
        source: ScenarioError,
    },
    /// Reading or writing the sweep's files failed.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

fn io(path: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// One swept key and its interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The key path, e.g. `robot.motor.gear_ratio` or `controller.kp[0]`.
    pub key: String,
    pub lo: f64,
    pub hi: f64,
    /// Grid points (grid sweeps only).
    pub points: usize,
}

/// How the run values are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Sampling {
    /// The Cartesian product of the axes' grids, `lo + (hi - lo) k / (points - 1)`; the
    /// first axis varies slowest.
    Grid,
    /// A Latin hypercube of `runs` points from `seed`.
    LatinHypercube { runs: usize },
}

/// A whole sweep; equal specs give equal rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The base scenario's file name (for messages) and text.
    pub file: String,
    pub base: String,
    pub axes: Vec<Axis>,
    pub sampling: Sampling,
    pub seed: u64,
    /// A key that receives each run's seed (for scenarios with random parts), if any.
    pub seed_key: Option<String>,
}

/// Which runs this process does: run `i` belongs to shard `i % count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };
    pub fn contains(&self, run: usize) -> bool {
        run % self.count == self.index
    }
}

#[derive(Serialize, Deserialize, PartialEq)]
struct SpecFile {
    spec: SweepSpec,
    shard: Shard,
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small, well-mixed, portable generator.
#[derive(Clone, Copy, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The seed of run `i`: a function of the sweep seed and `i` only.
pub fn run_seed(seed: u64, run: usize) -> u64 {
    SplitMix64(seed ^ SplitMix64(run as u64).next_u64()).next_u64()
}

/// The contract's whole-run metrics and the stability checks, one column each.
pub const METRIC_COLUMNS: [&str; 13] = [
    "max_translation_error_m",
    "rms_translation_error_m",
    "max_heading_error_rad",
    "rms_heading_error_rad",
    "final_translation_error_m",
    "final_heading_error_rad",
    "max_abs_voltage_v",
    "complete",
    "failure_t",
    "eq12_residual_relative",
    "eq12_identity_holds",
    "passivity_inequality_holds",
    "dissipated_energy",
];

/// The metrics repeated for each `[metrics] windows` entry.
pub const WINDOW_COLUMNS: [&str; 4] = [
    "max_translation_error_m",
    "rms_translation_error_m",
    "max_heading_error_rad",
    "rms_heading_error_rad",
];

fn parse_segment(seg: &str) -> Option<(&str, Option<usize>)> {
    match seg.split_once('[') {
        None => Some((seg, None)),
        Some((name, rest)) => {
            let idx = rest.strip_suffix(']')?.parse().ok()?;
            Some((name, Some(idx)))
        }
    }
}

/// Sets the number at `key` (dotted path, `name[i]` for an array element) in `root`,
/// creating missing tables and leaves (the scenario's validation then rejects keys that do
/// not exist). An existing non-numeric value is an error.
pub fn set_key(root: &mut toml::Value, key: &str, x: f64) -> Result<(), String> {
    let segs: Vec<&str> = key.split('.').collect();
    let mut cur = root;
    for (j, seg) in segs.iter().enumerate() {
        let last = j + 1 == segs.len();
        let (name, index) = parse_segment(seg)
            .filter(|(n, _)| !n.is_empty())
            .ok_or_else(|| format!("\"{seg}\" is not a key name or name[index]"))?;
        let table = cur
            .as_table_mut()
            .ok_or_else(|| format!("\"{}\" is not a table", segs[..j].join(".")))?;
        let numeric =
            |v: &toml::Value| matches!(v, toml::Value::Float(_) | toml::Value::Integer(_));
        match index {
            None if last => {
                if let Some(v) = table.get(name).filter(|v| !numeric(v)) {
                    return Err(format!("found {v} (not a number), expected a numeric key"));
                }
                table.insert(name.to_string(), toml::Value::Float(x));
                return Ok(());
            }
            None => {
                cur = table
                    .entry(name.to_string())
                    .or_insert_with(|| toml::Value::Table(Default::default()));
            }
            Some(i) => {
                let arr = table
                    .get_mut(name)
                    .and_then(|v| v.as_array_mut())
                    .ok_or_else(|| {
                        format!(
                            "\"{name}\" is not an array in the base scenario (set it there first)"
                        )
                    })?;
                let len = arr.len();
                let el = arr
                    .get_mut(i)
                    .ok_or_else(|| format!("index {i} is outside \"{name}\" (length {len})"))?;
                if last {
                    if !numeric(el) {
                        return Err(format!("found {el} (not a number), expected a number"));
                    }
                    *el = toml::Value::Float(x);
                    return Ok(());
                }
                cur = el;
            }
        }
    }
    Err("an empty key".into())
}

impl SweepSpec {
    /// The number of runs.
    pub fn total_runs(&self) -> usize {
        match self.sampling {
            Sampling::Grid => self.axes.iter().map(|a| a.points).product(),
            Sampling::LatinHypercube { runs } => runs,
        }
    }

    /// The key values of every run, `values[run][axis]`.
    pub fn points(&self) -> Vec<Vec<f64>> {
        let n = self.total_runs();
        match self.sampling {
            Sampling::Grid => (0..n)
                .map(|mut i| {
                    let mut v = vec![0.0; self.axes.len()];
                    for (j, a) in self.axes.iter().enumerate().rev() {
                        let k = i % a.points;
                        i /= a.points;
                        v[j] = if a.points > 1 {
                            a.lo + (a.hi - a.lo) * k as f64 / (a.points - 1) as f64
                        } else {
                            a.lo
                        };
                    }
                    v
                })
                .collect(),
            Sampling::LatinHypercube { runs } => {
                let mut rng = SplitMix64(self.seed);
                let mut v = vec![vec![0.0; self.axes.len()]; runs];
                for (j, a) in self.axes.iter().enumerate() {
                    // One point in each of the `runs` strata, in a random order (Fisher-Yates).
                    let mut perm: Vec<usize> = (0..runs).collect();
                    for i in (1..runs).rev() {
                        let k = (rng.next_u64() % (i as u64 + 1)) as usize;
                        perm.swap(i, k);
                    }
                    for (i, row) in v.iter_mut().enumerate() {
                        let u = (perm[i] as f64 + rng.next_f64()) / runs as f64;
                        row[j] = a.lo + (a.hi - a.lo) * u;
                    }
                }
                v
            }
        }
    }

    fn check(&self) -> Result<(), SweepError> {
        if self.axes.is_empty() {
            return Err(SweepError::Input(
                "found no swept key, expected at least one --set or --sample".into(),
            ));
        }
        for a in &self.axes {
            if !(a.lo.is_finite() && a.hi.is_finite() && a.lo <= a.hi) {
                return Err(SweepError::Input(format!(
                    "{}: found {}..{}, expected finite numbers lo <= hi",
                    a.key, a.lo, a.hi
                )));
            }
            if matches!(self.sampling, Sampling::Grid) && a.points == 0 {
                return Err(SweepError::Input(format!(
                    "{}: found 0 points, expected at least 1",
                    a.key
                )));
            }
        }
        if self.total_runs() == 0 {
            return Err(SweepError::Input(
                "found 0 runs, expected at least 1".into(),
            ));
        }
        Ok(())
    }

    /// The number of `[metrics] windows` of the base scenario (keys cannot sweep them).
    fn windows(&self) -> usize {
        toml::from_str::<toml::Value>(&self.base)
            .ok()
            .and_then(|v| {
                v.get("metrics")?
                    .get("windows")?
                    .as_array()
                    .map(|a| a.len())
            })
            .unwrap_or(0)
    }

    /// The CSV header: run, seed, the keys, the metrics, then per metric window `j` the
    /// [`WINDOW_COLUMNS`] prefixed `w{j}_`.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["run".to_string(), "seed".to_string()];
        h.extend(self.axes.iter().map(|a| a.key.clone()));
        h.extend(METRIC_COLUMNS.iter().map(|s| s.to_string()));
        for j in 0..self.windows() {
            h.extend(WINDOW_COLUMNS.iter().map(|c| format!("w{j}_{c}")));
        }
        h
    }
}

/// A spec with its base scenario parsed and every run's scenario validated.
pub struct Prepared {
    pub spec: SweepSpec,
    base: toml::Value,
    points: Vec<Vec<f64>>,
}

impl Prepared {
    /// Validates the spec and every run's scenario (an error names the run and its values).
    pub fn new(spec: SweepSpec) -> Result<Prepared, SweepError> {
        spec.check()?;
        let base: toml::Value = toml::from_str(&spec.base)
            .map_err(|e| SweepError::Input(format!("{}: not a TOML document: {e}", spec.file)))?;
        let points = spec.points();
        let p = Prepared { spec, base, points };
        for i in 0..p.points.len() {
            p.scenario(i)?;
        }
        Ok(p)
    }

    pub fn points(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// The scenario of run `i`.
    pub fn scenario(&self, i: usize) -> Result<Scenario, SweepError> {
        let mut v = self.base.clone();
        let vals = &self.points[i];
        let context = || {
            let kv: Vec<String> = self
                .spec
                .axes
                .iter()
                .zip(vals)
                .map(|(a, x)| format!("{} = {x}", a.key))
                .collect();
            format!("{} (sweep run {i}: {})", self.spec.file, kv.join(", "))
        };
        for (a, x) in self.spec.axes.iter().zip(vals) {
            set_key(&mut v, &a.key, *x)
                .map_err(|m| SweepError::Input(format!("{}: {}: {m}", context(), a.key)))?;
        }
        if let Some(k) = &self.spec.seed_key {
            // Seeds are written as TOML integers (exact below 2^63).
            let seed = (run_seed(self.spec.seed, i) >> 1) as i64;
            set_key(&mut v, k, 0.0).map_err(|m| SweepError::Input(format!("{k}: {m}")))?;
            set_seed(&mut v, k, seed);
        }
        let text = toml::to_string(&v)
            .map_err(|e| SweepError::Input(format!("{}: cannot write TOML: {e}", context())))?;
        Scenario::parse(&text, &context())
            .map(|(s, _)| s)
            .map_err(|source| SweepError::Scenario { source })
    }

    /// Simulates run `i` and formats its CSV row.
    pub fn run_row(&self, i: usize) -> Result<String, SweepError> {
        let s = self.scenario(i)?;
        let run = report::run(&s);
        let m = run.metrics();
        let w = &m.whole;
        let mut f: Vec<String> = vec![i.to_string(), run_seed(self.spec.seed, i).to_string()];
        f.extend(self.points[i].iter().map(|x| x.to_string()));
        let st = m.stability;
        let pa = m.passivity;
        f.extend(
            [
                w.max_translation_error_m,
                w.rms_translation_error_m,
                w.max_heading_error_rad,
                w.rms_heading_error_rad,
                w.final_translation_error_m,
                w.final_heading_error_rad,
                w.max_abs_voltage_v,
            ]
            .iter()
            .map(|x| x.to_string()),
        );
        f.push(m.complete.to_string());
        f.push(m.failure.map(|x| x.t.to_string()).unwrap_or_default());
        f.push(
            st.map(|x| x.rate_residual_relative.to_string())
                .unwrap_or_default(),
        );
        f.push(st.map(|x| x.identity_holds.to_string()).unwrap_or_default());
        f.push(
            pa.map(|x| x.inequality_holds.to_string())
                .unwrap_or_default(),
        );
        f.push(
            pa.map(|x| x.dissipated_energy.to_string())
                .unwrap_or_default(),
        );
        for w in &m.windows {
            let w = &w.metrics;
            f.extend(
                [
                    w.max_translation_error_m,
                    w.rms_translation_error_m,
                    w.max_heading_error_rad,
                    w.rms_heading_error_rad,
                ]
                .iter()
                .map(|x| x.to_string()),
            );
        }
        Ok(f.join(","))
    }
}

fn set_seed(root: &mut toml::Value, key: &str, seed: i64) {
    let mut cur = root;
    let segs: Vec<&str> = key.split('.').collect();
    for seg in &segs[..segs.len() - 1] {
        match cur.get_mut(*seg) {
            Some(v) => cur = v,
            None => return,
        }
    }
    if let Some(t) = cur.as_table_mut() {
        t.insert(segs[segs.len() - 1].to_string(), toml::Value::Integer(seed));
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

/// The journal's rows by run index, after dropping a torn last line.
fn read_journal(path: &Path, header: &str) -> Result<BTreeMap<usize, String>, SweepError> {
    let mut rows = BTreeMap::new();
    let text = match fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(rows),
        Err(e) => return Err(io(path, e)),
    };
    let complete_len = text.rfind('\n').map(|i| i + 1).unwrap_or(0);
    if complete_len < text.len() {
        // A run killed while writing its row: drop the torn line.
        let f = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        f.set_len(complete_len as u64).map_err(|e| io(path, e))?;
    }
    let mut lines = text[..complete_len].lines();
    match lines.next() {
        None => return Ok(rows),
        Some(h) if h == header => {}
        Some(h) => {
            return Err(SweepError::Input(format!(
                "{}: found the header \"{h}\", expected \"{header}\" (a different sweep)",
                path.display()
            )))
        }
    }
    let columns = header.split(',').count();
    for (n, line) in lines.enumerate() {
        let run = line
            .split(',')
            .next()
            .and_then(|r| r.parse::<usize>().ok())
            .filter(|_| line.split(',').count() == columns)
            .ok_or_else(|| {
                SweepError::Input(format!(
                    "{}: line {}: found \"{line}\", expected a row of {columns} fields",
                    path.display(),
                    n + 2
                ))
            })?;
        rows.insert(run, line.to_string());
    }
    Ok(rows)
}

fn write_atomic(path: &Path, text: &str) -> Result<(), SweepError> {
    let tmp = path.with_extension("tmp");
    fs::write(&tmp, text).map_err(|e| io(&tmp, e))?;
    fs::rename(&tmp, path).map_err(|e| io(path, e))
}

/// The journal, spec and results paths of a sweep directory.
pub fn journal_path(dir: &Path) -> PathBuf {
    dir.join("runs.csv")
}
pub fn results_path(dir: &Path) -> PathBuf {
    dir.join("results.csv")
}
fn spec_path(dir: &Path) -> PathBuf {
    dir.join("spec.json")
}

/// Runs (or resumes) the shard of a sweep in `dir`.
pub fn execute(prep: &Prepared, dir: &Path, opt: &Options<'_>) -> Result<Progress, SweepError> {
    let shard = opt.shard;
    if shard.count == 0 || shard.index >= shard.count {
        return Err(SweepError::Input(format!(
            "--shard: found {}/{}, expected i/N with 0 <= i < N",
            shard.index, shard.count
        )));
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
            let old: SpecFile = serde_json::from_str(&t)
                .map_err(|e| SweepError::Input(format!("{}: {e}", sp.display())))?;
            if old != spec_file {
                return Err(SweepError::Input(format!(
                    "{}: found a different sweep (other base, keys, ranges, seed or shard), expected the same sweep to resume (pass --force to start over)",
                    dir.display()
                )));
            }
        }
        Err(_) => {
            let json = serde_json::to_string_pretty(&spec_file)
                .map_err(|e| SweepError::Input(e.to_string()))?;
            write_atomic(&sp, &(json + "\n"))?;
        }
    }
    let header = prep.spec.header().join(",");
    let done = read_journal(&jp, &header)?;
    let mine: Vec<usize> = (0..prep.spec.total_runs())
        .filter(|i| shard.contains(*i))
        .collect();
    let pending: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|i| !done.contains_key(i))
        .collect();
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jp)
        .map_err(|e| io(&jp, e))?;
    if done.is_empty() && file.metadata().map(|m| m.len()).unwrap_or(0) == 0 {
        file.write_all(format!("{header}\n").as_bytes())
            .and_then(|_| file.flush())
            .map_err(|e| io(&jp, e))?;
    }
    let journal = Mutex::new(file);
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
    match opt.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| SweepError::Input(format!("--threads {n}: {e}")))?
            .install(work),
        None => work(),
    }
    if let Some(e) = first_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let ran = written.load(Ordering::SeqCst);
    let rows = read_journal(&jp, &header)?;
    let complete = mine.iter().all(|i| rows.contains_key(i));
    if complete {
        write_results(&results_path(dir), &header, rows.values())?;
    }
    Ok(Progress {
        shard_runs: mine.len(),
        resumed: done.len(),
        ran,
        complete,
    })
}

fn write_results<'a>(
    path: &Path,
    header: &str,
    rows: impl Iterator<Item = &'a String>,
) -> Result<(), SweepError> {
    let mut text = format!("{header}\n");
    for r in rows {
        text.push_str(r);
        text.push('\n');
    }
    write_atomic(path, &text)
}

/// Merges the finished shards in `dirs` into `out` (`spec.json` as an unsharded sweep and
/// `results.csv`): they must be the shards `0..N` of one sweep, each complete.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SweepSpec, SweepError> {
    let mut spec: Option<SweepSpec> = None;
    let mut count = None;
    let mut seen = vec![];
    let mut rows = BTreeMap::new();
    for d in dirs {
        let sp = spec_path(d);
        let t = fs::read_to_string(&sp).map_err(|e| io(&sp, e))?;
        let f: SpecFile = serde_json::from_str(&t)
            .map_err(|e| SweepError::Input(format!("{}: {e}", sp.display())))?;
        match &spec {
            None => spec = Some(f.spec.clone()),
            Some(s) if *s != f.spec => {
                return Err(SweepError::Input(format!(
                    "{}: found a different sweep than {}, expected shards of one sweep",
                    d.display(),
                    dirs[0].display()
                )))
            }
            Some(_) => {}
        }
        if *count.get_or_insert(f.shard.count) != f.shard.count || seen.contains(&f.shard.index) {
            return Err(SweepError::Input(format!(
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
            return Err(SweepError::Input(format!(
                "{}: found no results.csv, expected a finished shard (resume it first)",
                d.display()
            )));
        }
        for (i, r) in read_journal(&rp, &header)? {
            if !f.shard.contains(i) {
                return Err(SweepError::Input(format!(
                    "{}: found run {i}, which is not in shard {}/{}",
                    rp.display(),
                    f.shard.index,
                    f.shard.count
                )));
            }
            rows.insert(i, r);
        }
    }
    let spec = spec.ok_or_else(|| SweepError::Input("found no shard directories".into()))?;
    let n = count.unwrap_or(1);
    if seen.len() != n {
        return Err(SweepError::Input(format!(
            "found {} of the {n} shards, expected all of them",
            seen.len()
        )));
    }
    if rows.len() != spec.total_runs() {
        return Err(SweepError::Input(format!(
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
    .map_err(|e| SweepError::Input(e.to_string()))?;
    write_atomic(&spec_path(out), &(json + "\n"))?;
    write_results(&results_path(out), &spec.header().join(","), rows.values())?;
    Ok(spec)
}

/// Reads `results.csv` of a finished sweep: the header and the numeric columns (booleans
/// as 0/1, empty fields as NaN).
pub fn read_results(dir: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), SweepError> {
    let p = results_path(dir);
    let text = fs::read_to_string(&p).map_err(|e| io(&p, e))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|f| match f {
                    "true" => 1.0,
                    "false" => 0.0,
                    x => x.parse().unwrap_or(f64::NAN),
                })
                .collect()
        })
        .collect();
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../scenarios/paper-circle-nominal.toml");

    fn short_base() -> String {
        PAPER.replace("duration = 30.0", "duration = 0.5").replace(
            "windows = [[0.0, 10.0], [10.0, 30.0]]",
            "windows = [[0.0, 0.2], [0.2, 0.5]]",
        )
    }

    #[test]
    fn rows_carry_the_window_metrics() {
        let prep = Prepared::new(lhs(2)).expect("valid");
        let h = prep.spec.header();
        assert_eq!(
            h.len(),
            2 + 2 + METRIC_COLUMNS.len() + 2 * WINDOW_COLUMNS.len()
        );
        assert_eq!(h[h.len() - 1], "w1_rms_heading_error_rad");
        let row = prep.run_row(1).expect("runs");
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f.len(), h.len());
        // The whole-run maximum is the larger of the two windows' (they cover the run).
        let col = |name: &str| -> f64 {
            f[h.iter().position(|x| x == name).expect(name)]
                .parse()
                .expect("number")
        };
        let whole = col("max_translation_error_m");
        let w = col("w0_max_translation_error_m").max(col("w1_max_translation_error_m"));
        assert_eq!(whole, w);
    }

    fn lhs(runs: usize) -> SweepSpec {
        SweepSpec {
            file: "paper-short.toml".into(),
            base: short_base(),
            axes: vec![
                Axis {
                    key: "plant.true.mass".into(),
                    lo: 30.0,
                    hi: 36.0,
                    points: 0,
                },
                Axis {
                    key: "controller.kp[0]".into(),
                    lo: 10.0,
                    hi: 30.0,
                    points: 0,
                },
            ],
            sampling: Sampling::LatinHypercube { runs },
            seed: 7,
            seed_key: None,
        }
    }

    fn opts(shard: Shard, threads: usize, stop_after: Option<usize>) -> Options<'static> {
        Options {
            shard,
            threads: Some(threads),
            on_row: &|| {},
            stop_after,
            restart: false,
        }
    }

    fn results(dir: &Path) -> String {
        fs::read_to_string(results_path(dir)).expect("results.csv")
    }

    #[test]
    fn latin_hypercube_has_one_point_per_stratum() {
        let spec = lhs(50);
        let pts = spec.points();
        for (j, a) in spec.axes.iter().enumerate() {
            let mut strata: Vec<usize> = pts
                .iter()
                .map(|p| ((p[j] - a.lo) / (a.hi - a.lo) * 50.0).floor() as usize)
                .collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..50).collect::<Vec<_>>());
        }
    }

    #[test]
    fn grid_order_and_values() {
        let mut spec = lhs(1);
        spec.sampling = Sampling::Grid;
        spec.axes[0].points = 3;
        spec.axes[1].points = 2;
        let pts = spec.points();
        assert_eq!(pts.len(), 6);
        assert_eq!(pts[0], vec![30.0, 10.0]);
        assert_eq!(pts[1], vec![30.0, 30.0]);
        assert_eq!(pts[2], vec![33.0, 10.0]);
        assert_eq!(pts[5], vec![36.0, 30.0]);
    }

    #[test]
    fn a_typo_in_a_key_is_an_error_naming_it() {
        let mut spec = lhs(3);
        spec.axes[0].key = "robot.mas".into();
        let e = Prepared::new(spec).err().expect("rejected").to_string();
        assert!(e.contains("mas") && e.contains("sweep run 0"), "{e}");
    }

    #[test]
    fn swept_values_reach_the_run() {
        let prep = Prepared::new(lhs(4)).expect("valid");
        for i in 0..4 {
            let s = prep.scenario(i).expect("valid");
            let p = prep.points()[i].clone();
            assert_eq!(s.true_robot.expect("plant.true").mass, p[0]);
            assert_eq!(s.robot.mass, 33.0);
            assert_eq!(s.controller.law.spec().kp()[0], p[1]);
        }
    }

    /// Interrupted after 7 rows with a torn 8th line (a kill during a write), then resumed:
    /// the same rows as an uninterrupted sweep; 1 and 2 threads give the same rows; shards
    /// merged equal the unsharded sweep.
    #[test]
    fn resume_threads_and_shards_agree() {
        let tmp = std::env::temp_dir().join(format!("omnipbc-sweep-{}", std::process::id()));
        let _ = fs::remove_dir_all(&tmp);
        let prep = Prepared::new(lhs(20)).expect("valid");
        let whole = tmp.join("whole");
        let p = execute(&prep, &whole, &opts(Shard::ALL, 1, None)).expect("runs");
        assert!(p.complete && p.ran == 20);
        let reference = results(&whole);
        assert_eq!(reference.lines().count(), 21);

        let two = tmp.join("two");
        execute(&prep, &two, &opts(Shard::ALL, 2, None)).expect("runs");
        assert_eq!(results(&two), reference);

        let cut = tmp.join("cut");
        let p = execute(&prep, &cut, &opts(Shard::ALL, 2, Some(7))).expect("runs");
        assert!(!p.complete && !results_path(&cut).exists());
        let journal = fs::read_to_string(journal_path(&cut)).expect("journal");
        assert_eq!(journal.lines().count(), 1 + p.ran);
        let mut f = OpenOptions::new()
            .append(true)
            .open(journal_path(&cut))
            .expect("open");
        f.write_all(b"19,1234,31.5").expect("torn line");
        drop(f);
        let q = execute(&prep, &cut, &opts(Shard::ALL, 2, None)).expect("resumes");
        assert_eq!((q.resumed, q.ran), (p.ran, 20 - p.ran));
        assert_eq!(results(&cut), reference);

        let shards: Vec<PathBuf> = (0..3).map(|i| tmp.join(format!("shard{i}"))).collect();
        for (i, d) in shards.iter().enumerate() {
            execute(&prep, d, &opts(Shard { index: i, count: 3 }, 1, None)).expect("runs");
        }
        let merged = tmp.join("merged");
        merge(&shards, &merged).expect("merges");
        assert_eq!(results(&merged), reference);
        assert!(merge(&shards[..2], &tmp.join("bad")).is_err());
        let _ = fs::remove_dir_all(&tmp);
    }
}
