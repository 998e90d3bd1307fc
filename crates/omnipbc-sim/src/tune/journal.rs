//! The files of a tune directory: `tune.json` (the scenario text) and the journal
//! `evals.csv`, one row per evaluation in evaluation order (a torn last line dropped on
//! resume, as a sweep's `runs.csv`).

use super::{io, Evaluation, TuneError, Tuner};
use crate::sweep::{open_journal, read_journal_text, write_atomic, SweepError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The file that identifies a tune directory.
pub const TUNE_FILE: &str = "tune.json";

/// `evals.csv` in the tune directory `dir`.
pub fn journal_path(dir: &Path) -> PathBuf {
    dir.join("evals.csv")
}

#[derive(Serialize, Deserialize, PartialEq)]
struct TuneFile {
    /// The scenario text the tune is made of.
    scenario: String,
}

/// The journal's header for `tuner`: eval, the point's coordinates, the gains, then the
/// evaluation's fields.
pub fn header(tuner: &Tuner) -> String {
    let mut h = vec!["eval".to_string()];
    let n = tuner.table.gains.len();
    h.extend((0..n).map(|i| format!("s{i}")));
    h.extend(tuner.table.gains.iter().map(|g| g.label()));
    h.extend(
        [
            "objective",
            "worst_plant",
            "peak_command_v",
            "damping_ratio",
            "settling_time_s",
            "violation",
            "merit",
        ]
        .map(str::to_string),
    );
    h.join(",")
}

fn row(k: usize, e: &Evaluation) -> String {
    let mut f = vec![k.to_string()];
    f.extend(e.point.iter().map(f64::to_string));
    f.extend(e.gains.iter().map(f64::to_string));
    f.push(e.objective.to_string());
    f.push(e.worst_plant.to_string());
    for x in [
        e.peak_command_v,
        e.damping_ratio,
        e.settling_time_s,
        e.violation,
        e.merit,
    ] {
        f.push(x.to_string());
    }
    f.join(",")
}

fn parse_row(line: &str, n: usize) -> Option<Evaluation> {
    let f: Vec<&str> = line.split(',').collect();
    let num = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok());
    let point = (1..=n).map(num).collect::<Option<Vec<_>>>()?;
    let gains = (n + 1..=2 * n).map(num).collect::<Option<Vec<_>>>()?;
    let b = 2 * n + 1;
    Some(Evaluation {
        point,
        gains,
        objective: num(b)?,
        worst_plant: f.get(b + 1)?.parse().ok()?,
        peak_command_v: num(b + 2)?,
        damping_ratio: num(b + 3)?,
        settling_time_s: num(b + 4)?,
        violation: num(b + 5)?,
        merit: num(b + 6)?,
    })
}

/// The open journal: the rows read back and the file appended to.
pub(super) struct Journal {
    rows: BTreeMap<usize, String>,
    file: File,
    path: PathBuf,
    n: usize,
}

fn sweep_error(source: SweepError) -> TuneError {
    TuneError::File { source }
}

impl Journal {
    /// Opens the journal of `dir` for `tuner` (writing `tune.json` on a new tune).
    pub(super) fn open(dir: &Path, tuner: &Tuner, restart: bool) -> Result<Journal, TuneError> {
        fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let tp = dir.join(TUNE_FILE);
        let jp = journal_path(dir);
        if restart {
            for p in [&tp, &jp] {
                if p.exists() {
                    fs::remove_file(p).map_err(|e| io(p, e))?;
                }
            }
        }
        let me = TuneFile {
            scenario: tuner.text.clone(),
        };
        match fs::read_to_string(&tp) {
            Ok(t) => {
                let old: TuneFile = serde_json::from_str(&t).map_err(|e| {
                    sweep_error(SweepError::File {
                        path: tp.clone(),
                        line: None,
                        found: format!("text that is not a tune's file ({e})"),
                        expected: "the tune.json an omnipbc tune wrote".into(),
                    })
                })?;
                if old != me {
                    return Err(TuneError::DifferentTune {
                        dir: dir.to_path_buf(),
                    });
                }
            }
            Err(_) => {
                let json = serde_json::to_string_pretty(&me).map_err(|e| io(&tp, e))?;
                write_atomic(&tp, &(json + "\n")).map_err(sweep_error)?;
            }
        }
        let header = header(tuner);
        let rows = read_journal_text(&jp, &header).map_err(sweep_error)?;
        let file = open_journal(&jp, &header, !rows.is_empty()).map_err(sweep_error)?;
        Ok(Journal {
            rows,
            file,
            path: jp,
            n: tuner.table.gains.len(),
        })
    }

    /// Rows read back.
    pub(super) fn len(&self) -> usize {
        self.rows.len()
    }

    /// Evaluation `k` as the journal holds it, if it holds it at the point `point`.
    pub(super) fn recorded(&self, k: usize, point: &[f64]) -> Option<Evaluation> {
        let e = parse_row(self.rows.get(&k)?, self.n)?;
        (e.point == point).then_some(e)
    }

    /// Appends evaluation `k` and flushes it.
    pub(super) fn append(&mut self, k: usize, e: &Evaluation) -> Result<(), TuneError> {
        let line = row(k, e);
        self.file
            .write_all(format!("{line}\n").as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(|e| io(&self.path, e))?;
        self.rows.insert(k, line);
        Ok(())
    }
}
