//! The sweep itself: its axes, how run values are chosen, shards, run seeds and the CSV
//! columns; equal specs give equal rows.

use super::SweepError;
use crate::metrics::ErrorMetrics;
use crate::rng::SplitMix64;
use crate::summary::RunSummary;
use serde::{Deserialize, Serialize};

/// One swept key and its interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The key path, e.g. `robot.motor.gear_ratio` or `controller.kp[0]`.
    pub key: String,
    /// The interval's lower end, in the key's unit.
    pub lo: f64,
    /// The interval's upper end, in the key's unit.
    pub hi: f64,
    /// Grid points (grid sweeps only).
    pub points: usize,
}

impl Axis {
    /// Grid point `k` of the axis: `lo + (hi - lo) k / (points - 1)`, or `lo` for a
    /// one-point axis.
    pub fn grid_value(&self, k: usize) -> f64 {
        if self.points > 1 {
            self.lo + (self.hi - self.lo) * k as f64 / (self.points - 1) as f64
        } else {
            self.lo
        }
    }
}

/// How the run values are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Sampling {
    /// The Cartesian product of the axes' grids, `lo + (hi - lo) k / (points - 1)`; the
    /// first axis varies slowest.
    Grid,
    /// A Latin hypercube of `runs` points from `seed`.
    LatinHypercube {
        /// The number of runs.
        runs: usize,
    },
}

/// A whole sweep; equal specs give equal rows. Equality leaves out `file`, which is only
/// the base scenario's name for messages: a sweep resumed with its file spelled another
/// way (relative, absolute, `./s.toml`) or moved is the same sweep, since `base` holds the
/// text that the runs are made of.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The base scenario's file name (for messages) and text.
    pub file: String,
    /// The base scenario's text (TOML).
    pub base: String,
    /// The swept keys.
    pub axes: Vec<Axis>,
    /// How the run values are chosen.
    pub sampling: Sampling,
    /// The sweep seed: of the Latin hypercube and of each run's seed ([`run_seed`]).
    pub seed: u64,
    /// A key that receives each run's seed (for scenarios with random parts), if any.
    pub seed_key: Option<String>,
}

impl PartialEq for SweepSpec {
    fn eq(&self, other: &Self) -> bool {
        let SweepSpec {
            file: _,
            base,
            axes,
            sampling,
            seed,
            seed_key,
        } = self;
        *base == other.base
            && *axes == other.axes
            && *sampling == other.sampling
            && *seed == other.seed
            && *seed_key == other.seed_key
    }
}

/// Which runs this process does: run `i` belongs to shard `i % count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, `0 <= index < count`.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep as one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };
    /// True if run `run` belongs to this shard.
    pub fn contains(&self, run: usize) -> bool {
        run % self.count == self.index
    }
}

#[derive(Serialize, Deserialize, PartialEq)]
pub(super) struct SpecFile {
    pub(super) spec: SweepSpec,
    pub(super) shard: Shard,
}

/// The seed of run `i`: a function of the sweep seed and `i` only.
pub fn run_seed(seed: u64, run: usize) -> u64 {
    SplitMix64::new(seed ^ SplitMix64::new(run as u64).next_u64()).next_u64()
}

/// A column of the sweep's CSV: its name and how its field is written from a run's summary
/// (an empty field for a check the run does not have).
pub type MetricColumn = (&'static str, fn(&RunSummary) -> String);

/// The contract's whole-run metrics and the stability checks, one column each: the header
/// and every row are built from this table.
pub const METRIC_COLUMNS: &[MetricColumn] = &[
    ("max_translation_error_m", |m| {
        m.whole.max_translation_error_m.to_string()
    }),
    ("rms_translation_error_m", |m| {
        m.whole.rms_translation_error_m.to_string()
    }),
    ("max_heading_error_rad", |m| {
        m.whole.max_heading_error_rad.to_string()
    }),
    ("rms_heading_error_rad", |m| {
        m.whole.rms_heading_error_rad.to_string()
    }),
    ("final_translation_error_m", |m| {
        m.whole.final_translation_error_m.to_string()
    }),
    ("final_heading_error_rad", |m| {
        m.whole.final_heading_error_rad.to_string()
    }),
    ("max_abs_voltage_v", |m| {
        m.whole.max_abs_voltage_v.to_string()
    }),
    ("complete", |m| m.complete.to_string()),
    ("failure_t", |m| {
        m.failure
            .as_ref()
            .map(|f| f.t.to_string())
            .unwrap_or_default()
    }),
    ("eq12_residual_relative", |m| {
        m.stability
            .map(|s| s.rate_residual_relative.to_string())
            .unwrap_or_default()
    }),
    ("eq12_identity_holds", |m| {
        m.stability
            .map(|s| s.identity_holds.to_string())
            .unwrap_or_default()
    }),
    ("passivity_inequality_holds", |m| {
        m.passivity
            .map(|p| p.inequality_holds.to_string())
            .unwrap_or_default()
    }),
    ("dissipated_energy", |m| {
        m.passivity
            .map(|p| p.dissipated_energy.to_string())
            .unwrap_or_default()
    }),
];

/// A per-window column: its name (prefixed `w{j}_` in the header) and its value.
pub type WindowColumn = (&'static str, fn(&ErrorMetrics) -> f64);

/// The metrics repeated for each `[metrics] windows` entry.
pub const WINDOW_COLUMNS: &[WindowColumn] = &[
    ("max_translation_error_m", |m| m.max_translation_error_m),
    ("rms_translation_error_m", |m| m.rms_translation_error_m),
    ("max_heading_error_rad", |m| m.max_heading_error_rad),
    ("rms_heading_error_rad", |m| m.rms_heading_error_rad),
];

/// The metric fields of one run's CSV row, in the order of [`SweepSpec::header`]'s metric
/// columns: [`METRIC_COLUMNS`], then [`WINDOW_COLUMNS`] per window.
pub fn metric_fields(m: &RunSummary) -> impl Iterator<Item = String> + '_ {
    METRIC_COLUMNS
        .iter()
        .map(move |(_, field)| field(m))
        .chain(m.windows.iter().flat_map(|w| {
            WINDOW_COLUMNS
                .iter()
                .map(|(_, v)| v(&w.metrics).to_string())
        }))
}

/// The most runs one sweep may have (all shards together): the run points and, at the
/// end, the index of the journal's rows (where each row is, about 30 bytes a run; the rows
/// themselves stay in the file) are held in memory, so 1e6 runs need some 100 MB. The
/// summary of `omnipbc sweep` (report.html) reads the numeric results of every run.
pub const MAX_RUNS: usize = 1_000_000;

impl SweepSpec {
    /// The number of runs (once the spec is checked, at most [`MAX_RUNS`]).
    pub fn total_runs(&self) -> usize {
        self.checked_runs().unwrap_or(usize::MAX)
    }

    /// The number of runs, `None` if the grid's product overflows.
    fn checked_runs(&self) -> Option<usize> {
        match self.sampling {
            Sampling::Grid => self
                .axes
                .iter()
                .try_fold(1usize, |n, a| n.checked_mul(a.points)),
            Sampling::LatinHypercube { runs } => Some(runs),
        }
    }

    /// The key values of every run, `values[run][axis]`.
    pub fn points(&self) -> Vec<Vec<f64>> {
        self.flat_points()
            .chunks(self.axes.len().max(1))
            .map(<[f64]>::to_vec)
            .collect()
    }

    /// The key values of every run in one array, run after run: `values[run * axes + axis]`
    /// (8 bytes a run and axis).
    pub fn flat_points(&self) -> Vec<f64> {
        let n = self.total_runs();
        let d = self.axes.len();
        match self.sampling {
            Sampling::Grid => {
                let mut v = vec![0.0; n * d];
                for (run, row) in v.chunks_mut(d.max(1)).enumerate() {
                    let mut i = run;
                    for (j, a) in self.axes.iter().enumerate().rev() {
                        row[j] = a.grid_value(i % a.points);
                        i /= a.points;
                    }
                }
                v
            }
            Sampling::LatinHypercube { runs } => {
                let mut rng = SplitMix64::new(self.seed);
                let mut v = vec![0.0; runs * d];
                for (j, a) in self.axes.iter().enumerate() {
                    // One point in each of the `runs` strata, in a random order (Fisher-Yates).
                    let mut perm: Vec<usize> = (0..runs).collect();
                    for i in (1..runs).rev() {
                        let k = (rng.next_u64() % (i as u64 + 1)) as usize;
                        perm.swap(i, k);
                    }
                    for (i, p) in perm.iter().enumerate() {
                        let u = (*p as f64 + rng.next_f64()) / runs as f64;
                        v[i * d + j] = a.lo + (a.hi - a.lo) * u;
                    }
                }
                v
            }
        }
    }

    pub(super) fn check(&self) -> Result<(), SweepError> {
        if self.axes.is_empty() {
            return Err(SweepError::NoAxes);
        }
        for a in &self.axes {
            if !(a.lo.is_finite() && a.hi.is_finite() && a.lo <= a.hi) {
                return Err(SweepError::Range {
                    key: a.key.clone(),
                    lo: a.lo,
                    hi: a.hi,
                });
            }
            if matches!(self.sampling, Sampling::Grid) && a.points == 0 {
                return Err(SweepError::NoPoints { key: a.key.clone() });
            }
        }
        match self.checked_runs() {
            Some(n) if (1..=MAX_RUNS).contains(&n) => Ok(()),
            total => Err(SweepError::RunCount {
                grid: matches!(self.sampling, Sampling::Grid),
                counts: match self.sampling {
                    Sampling::Grid => self.axes.iter().map(|a| a.points).collect(),
                    Sampling::LatinHypercube { runs } => vec![runs],
                },
                total,
            }),
        }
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
        h.extend(METRIC_COLUMNS.iter().map(|(name, _)| name.to_string()));
        for j in 0..self.windows() {
            h.extend(
                WINDOW_COLUMNS
                    .iter()
                    .map(|(name, _)| format!("w{j}_{name}")),
            );
        }
        h
    }
}
