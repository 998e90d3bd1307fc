//! The files of a sweep directory: the journal `runs.csv` (appended as runs finish, a torn
//! last line dropped on resume), `spec.json`, and `results.csv` (sorted by run).

use super::{io, SweepError};
use std::collections::BTreeMap;
use std::fs::{self, OpenOptions};
use std::path::{Path, PathBuf};

/// The journal's rows by run index, after dropping a torn last line.
pub(crate) fn read_journal(
    path: &Path,
    header: &str,
) -> Result<BTreeMap<usize, String>, SweepError> {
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
            return Err(SweepError::File {
                path: path.to_path_buf(),
                line: Some(1),
                found: format!("the header \"{h}\""),
                expected: format!("\"{header}\" (a different sweep)"),
            })
        }
    }
    let columns = header.split(',').count();
    for (n, line) in lines.enumerate() {
        let run = line
            .split(',')
            .next()
            .and_then(|r| r.parse::<usize>().ok())
            .filter(|_| line.split(',').count() == columns)
            .ok_or_else(|| SweepError::File {
                path: path.to_path_buf(),
                line: Some(n + 2),
                found: format!("\"{line}\""),
                expected: format!("a row of {columns} fields"),
            })?;
        rows.insert(run, line.to_string());
    }
    Ok(rows)
}

/// Opens the journal `path` for appending, writing `header` first when the file is new or
/// empty and `rows_read` is false (no row was read back from it).
pub(crate) fn open_journal(
    path: &Path,
    header: &str,
    rows_read: bool,
) -> Result<std::fs::File, SweepError> {
    use std::io::Write;
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| io(path, e))?;
    if !rows_read && file.metadata().map(|m| m.len()).unwrap_or(0) == 0 {
        file.write_all(format!("{header}\n").as_bytes())
            .and_then(|_| file.flush())
            .map_err(|e| io(path, e))?;
    }
    Ok(file)
}

/// Writes `text` to `path` through `path.tmp`, which is removed if writing fails (a full
/// disk must not leave it behind).
pub(crate) fn write_atomic(path: &Path, text: &str) -> Result<(), SweepError> {
    let tmp = path.with_extension("tmp");
    let written = fs::write(&tmp, text)
        .map_err(|e| io(&tmp, e))
        .and_then(|()| fs::rename(&tmp, path).map_err(|e| io(path, e)));
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// The journal, spec and results paths of a sweep directory.
pub fn journal_path(dir: &Path) -> PathBuf {
    dir.join("runs.csv")
}
/// `results.csv` in the sweep directory `dir`.
pub fn results_path(dir: &Path) -> PathBuf {
    dir.join("results.csv")
}
/// The file that identifies a sweep directory (its spec and shard).
pub const SPEC_FILE: &str = "spec.json";

pub(super) fn spec_path(dir: &Path) -> PathBuf {
    dir.join(SPEC_FILE)
}

pub(super) fn write_results<'a>(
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
