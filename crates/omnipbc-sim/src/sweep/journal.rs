//! The files of a sweep directory: the journal `runs.csv` (appended as runs finish, a torn
//! last line dropped on resume), `spec.json`, and `results.csv` (sorted by run).

use super::{io, SweepError};
use std::collections::BTreeMap;
use std::fs::{self, OpenOptions};
use std::path::{Path, PathBuf};

/// Where a row is: its file (an index into the caller's list of files), its byte offset
/// and its length (without the newline). A sweep keeps these instead of the rows' text, so
/// that its memory does not grow with the rows' contents (16 bytes per run, 24 with the
/// run, in the index instead of the row's several hundred).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct RowAt {
    /// The row's first byte.
    pub offset: u64,
    /// Which file of the caller's list.
    pub file: u32,
    /// The row's length in bytes, newline excluded.
    pub len: u32,
}

/// The journal's rows by run index (located in file `file` of the caller's list), after
/// dropping a torn last line; read line by line.
pub(crate) fn read_journal(
    path: &Path,
    header: &str,
    file: usize,
) -> Result<BTreeMap<usize, RowAt>, SweepError> {
    use std::io::BufRead;
    let mut rows = BTreeMap::new();
    let f = match fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(rows),
        Err(e) => return Err(io(path, e)),
    };
    let mut reader = std::io::BufReader::new(f);
    let columns = header.split(',').count();
    let mut line = Vec::new();
    let mut offset = 0u64;
    let mut n = 0usize;
    loop {
        line.clear();
        let got = reader
            .read_until(b'\n', &mut line)
            .map_err(|e| io(path, e))?;
        if got == 0 {
            break;
        }
        if line.last() != Some(&b'\n') {
            // A run killed while writing its row: drop the torn line.
            let f = OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| io(path, e))?;
            f.set_len(offset).map_err(|e| io(path, e))?;
            break;
        }
        let text = String::from_utf8_lossy(&line[..line.len() - 1]);
        let text = text.strip_suffix('\r').unwrap_or(&text);
        n += 1;
        if n == 1 {
            if text != header {
                return Err(SweepError::File {
                    path: path.to_path_buf(),
                    line: Some(1),
                    found: format!("the header \"{text}\""),
                    expected: format!("\"{header}\" (a different sweep)"),
                });
            }
        } else {
            let run = text
                .split(',')
                .next()
                .and_then(|r| r.parse::<usize>().ok())
                .filter(|_| text.split(',').count() == columns)
                .ok_or_else(|| SweepError::File {
                    path: path.to_path_buf(),
                    line: Some(n),
                    found: format!("\"{text}\""),
                    expected: format!("a row of {columns} fields"),
                })?;
            let at = u32::try_from(file)
                .ok()
                .zip(u32::try_from(text.len()).ok())
                .map(|(file, len)| RowAt { offset, file, len })
                .ok_or_else(|| SweepError::File {
                    path: path.to_path_buf(),
                    line: Some(n),
                    found: format!("a row of {} bytes", text.len()),
                    expected: format!("rows of at most {} bytes", u32::MAX),
                })?;
            rows.insert(run, at);
        }
        offset += got as u64;
    }
    Ok(rows)
}

/// [`read_journal`] with each row's text, for journals small enough to hold (a tuning run's).
pub(crate) fn read_journal_text(
    path: &Path,
    header: &str,
) -> Result<BTreeMap<usize, String>, SweepError> {
    let rows = read_journal(path, header, 0)?;
    if rows.is_empty() {
        return Ok(BTreeMap::new());
    }
    let bytes = fs::read(path).map_err(|e| io(path, e))?;
    Ok(rows
        .into_iter()
        .map(|(run, r)| {
            let start = r.offset as usize;
            let text = bytes.get(start..start + r.len as usize).unwrap_or_default();
            (run, String::from_utf8_lossy(text).into_owned())
        })
        .collect())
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

pub(super) fn write_results(
    path: &Path,
    header: &str,
    files: &[PathBuf],
    rows: impl Iterator<Item = RowAt>,
) -> Result<(), SweepError> {
    use std::io::{Read, Seek, SeekFrom, Write};
    let tmp = path.with_extension("tmp");
    let written = (|| -> Result<(), SweepError> {
        let mut sources = files
            .iter()
            .map(|p| fs::File::open(p).map_err(|e| io(p, e)))
            .collect::<Result<Vec<_>, _>>()?;
        let out = fs::File::create(&tmp).map_err(|e| io(&tmp, e))?;
        let mut out = std::io::BufWriter::new(out);
        writeln!(out, "{header}").map_err(|e| io(&tmp, e))?;
        let mut row = Vec::new();
        for r in rows {
            let src = &mut sources[r.file as usize];
            row.resize(r.len as usize, 0);
            src.seek(SeekFrom::Start(r.offset))
                .and_then(|_| src.read_exact(&mut row))
                .map_err(|e| io(&files[r.file as usize], e))?;
            out.write_all(&row)
                .and_then(|()| out.write_all(b"\n"))
                .map_err(|e| io(&tmp, e))?;
        }
        out.flush().map_err(|e| io(&tmp, e))?;
        fs::rename(&tmp, path).map_err(|e| io(path, e))
    })();
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// One field of `results.csv` as a number: booleans as 0/1, empty or other fields as NaN.
fn field_value(f: &str) -> f64 {
    match f {
        "true" => 1.0,
        "false" => 0.0,
        x => x.parse().unwrap_or(f64::NAN),
    }
}

/// `results.csv` of a finished sweep, read row by row: the header, then one item per row
/// with its numeric fields (booleans as 0/1, empty fields as NaN). It holds one line at a
/// time, so reading a sweep of any size takes the same memory.
pub struct Results {
    path: PathBuf,
    header: Vec<String>,
    lines: std::io::Lines<std::io::BufReader<fs::File>>,
}

impl Results {
    /// Opens `results.csv` in the sweep directory `dir` and reads its header.
    pub fn open(dir: &Path) -> Result<Results, SweepError> {
        use std::io::BufRead;
        let path = results_path(dir);
        let f = fs::File::open(&path).map_err(|e| io(&path, e))?;
        let mut lines = std::io::BufReader::new(f).lines();
        let header = match lines.next() {
            Some(l) => l
                .map_err(|e| io(&path, e))?
                .split(',')
                .map(str::to_string)
                .collect(),
            None => vec![String::new()],
        };
        Ok(Results {
            path,
            header,
            lines,
        })
    }

    /// The column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The next row as text (fields separated by commas), for the fields a number would
    /// round (`seed`, a 64-bit integer); [`Results::values`] gives its numbers.
    pub fn next_line(&mut self) -> Option<Result<String, SweepError>> {
        let line = self.lines.next()?;
        Some(line.map_err(|e| io(&self.path, e)))
    }

    /// The numeric fields of a row's text: booleans as 0/1, empty or other fields as NaN.
    pub fn values(line: &str) -> Vec<f64> {
        line.split(',').map(field_value).collect()
    }
}

impl Iterator for Results {
    type Item = Result<Vec<f64>, SweepError>;

    fn next(&mut self) -> Option<Self::Item> {
        Some(self.next_line()?.map(|l| Results::values(&l)))
    }
}
