//! What a finished sweep's report shows, read in one pass over `results.csv` that keeps only
//! what is bounded: each column's exact minimum, maximum and mean over its finite values, and
//! the rows the page lists (at most [`MAX_LISTED`] taken every k-th, plus the last row and
//! the rows holding each column's minimum and maximum). Its memory does not grow with the
//! number of runs. The `seed` column (64-bit integers, which a number would round) has no
//! statistics, and the listed rows keep its text.

use omnipbc_sim::sweep::{Results, SweepError};
use std::path::Path;

/// The most rows the page lists by stride (every k-th, k chosen from the sweep's runs); the
/// last row and each column's extreme rows are listed besides.
pub const MAX_LISTED: usize = 2000;

/// One column's statistics over the rows where it has a finite value.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnStats {
    /// Rows with a finite value.
    pub count: usize,
    /// The smallest value and its row (the first such row), if any.
    pub min: Option<(f64, usize)>,
    /// The largest value and its row (the first such row), if any.
    pub max: Option<(f64, usize)>,
    /// The sum of the finite values, in row order.
    pub sum: f64,
}

impl ColumnStats {
    /// The mean of the finite values (NaN if there are none).
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum / self.count as f64
        }
    }
}

/// The column that identifies a run's random stream: its values are 64-bit integers, which
/// an f64 would round, so it gets no statistics and is listed as written.
pub const SEED: &str = "seed";

/// A listed row: its position in results.csv, its numbers, and its `seed` field as written.
pub struct Listed {
    /// The row (0 for the first after the header).
    pub row: usize,
    /// Its numeric fields.
    pub values: Vec<f64>,
    /// Its `seed` field, as written.
    pub seed: String,
}

/// The summary of a finished sweep's `results.csv`.
pub struct Summary {
    /// The column names.
    pub header: Vec<String>,
    /// The rows of results.csv.
    pub rows: usize,
    /// Each column's statistics (`None` for [`SEED`]).
    pub columns: Vec<Option<ColumnStats>>,
    /// The stride of the listed rows (1: every row is listed).
    pub stride: usize,
    /// The listed rows, in row order.
    pub listed: Vec<Listed>,
}

/// Reads `results.csv` in `dir`, a sweep of `total` runs (which sets the stride).
pub fn read(dir: &Path, total: usize) -> Result<Summary, SweepError> {
    let mut results = Results::open(dir)?;
    let header = results.header().to_vec();
    let seed = header.iter().position(|h| h == SEED);
    let stride = total.div_ceil(MAX_LISTED).max(1);
    let mut columns: Vec<Option<ColumnStats>> = (0..header.len())
        .map(|j| {
            (Some(j) != seed).then_some(ColumnStats {
                count: 0,
                min: None,
                max: None,
                sum: 0.0,
            })
        })
        .collect();
    // Per column, the row holding its current minimum and maximum.
    let mut extremes: Vec<[Option<Listed>; 2]> = (0..header.len()).map(|_| [None, None]).collect();
    let mut listed = Vec::new();
    let mut last = None;
    let mut rows = 0;
    while let Some(line) = results.next_line() {
        let line = line?;
        let values = Results::values(&line);
        let row = rows;
        rows += 1;
        let make = || Listed {
            row,
            values: values.clone(),
            seed: seed
                .and_then(|j| line.split(',').nth(j))
                .unwrap_or_default()
                .to_string(),
        };
        for (j, (c, x)) in columns.iter_mut().zip(&values).enumerate() {
            let Some(c) = c.as_mut().filter(|_| x.is_finite()) else {
                continue;
            };
            c.count += 1;
            c.sum += x;
            if c.min.is_none_or(|(m, _)| *x < m) {
                c.min = Some((*x, row));
                extremes[j][0] = Some(make());
            }
            if c.max.is_none_or(|(m, _)| *x > m) {
                c.max = Some((*x, row));
                extremes[j][1] = Some(make());
            }
        }
        if row % stride == 0 {
            listed.push(make());
        } else {
            last = Some(make());
        }
    }
    listed.extend(last);
    listed.extend(extremes.into_iter().flatten().flatten());
    listed.sort_by_key(|l| l.row);
    listed.dedup_by_key(|l| l.row);
    Ok(Summary {
        header,
        rows,
        columns,
        stride,
        listed,
    })
}

impl Summary {
    /// The statistics of the column `name`, if there is one.
    pub fn column(&self, name: &str) -> Option<&ColumnStats> {
        let j = self.header.iter().position(|h| h == name)?;
        self.columns.get(j)?.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::{read, MAX_LISTED};
    use std::fmt::Write as _;

    /// A results.csv of `n` rows: `run` = i, `a` = (i * 37) % n (a permutation: min 0, max
    /// n - 1, mean (n - 1) / 2), `b` = 1 except a planted -5 at row `n / 3` and 9 at row
    /// `2 n / 3`, `c` empty except every 10th row where it is i, `ok` true except row 7.
    fn results(n: usize) -> (tempfile::TempDir, String) {
        let dir = tempfile::tempdir().unwrap();
        let mut text = String::from("run,seed,a,b,c,ok\n");
        for i in 0..n {
            let b = if i == n / 3 {
                -5.0
            } else if i == 2 * n / 3 {
                9.0
            } else {
                1.0
            };
            let c = if i % 10 == 0 {
                i.to_string()
            } else {
                String::new()
            };
            let ok = i != 7;
            let seed = u64::MAX - i as u64;
            let _ = writeln!(text, "{i},{seed},{},{b},{c},{ok}", (i * 37) % n);
        }
        std::fs::write(dir.path().join("results.csv"), &text).unwrap();
        (dir, text)
    }

    #[test]
    fn statistics_are_the_exact_ones_of_every_row() {
        let n = 10_001; // prime to 37: `a` is a permutation
        let (dir, text) = results(n);
        let s = read(dir.path(), n).unwrap();
        assert_eq!(s.rows, n);
        assert_eq!(s.header, ["run", "seed", "a", "b", "c", "ok"]);
        // Seeds (which an f64 rounds) get no statistics.
        assert!(s.column("seed").is_none());
        let a = s.column("a").unwrap();
        assert_eq!(a.count, n);
        assert_eq!(a.min, Some((0.0, 0)));
        // The row where `a` is n - 1.
        let imax = (0..n).find(|i| (i * 37) % n == n - 1).unwrap();
        assert_eq!(a.max, Some(((n - 1) as f64, imax)));
        assert_eq!(a.mean(), (n - 1) as f64 / 2.0);
        let b = s.column("b").unwrap();
        assert_eq!(b.min, Some((-5.0, n / 3)));
        assert_eq!(b.max, Some((9.0, 2 * n / 3)));
        assert_eq!(b.mean(), ((n - 2) as f64 + 4.0) / n as f64);
        let c = s.column("c").unwrap();
        let tens = n.div_ceil(10);
        assert_eq!(c.count, tens);
        assert_eq!(c.max, Some((((tens - 1) * 10) as f64, (tens - 1) * 10)));
        assert_eq!(c.mean(), 5.0 * (tens - 1) as f64);
        let ok = s.column("ok").unwrap();
        assert_eq!(ok.min, Some((0.0, 7)));
        assert_eq!(ok.mean(), (n - 1) as f64 / n as f64);
        // The same statistics computed from the text here, with the csv crate.
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let mut sum = 0.0;
        let mut count = 0;
        for rec in r.records() {
            if let Ok(x) = rec.unwrap()[4].parse::<f64>() {
                sum += x;
                count += 1;
            }
        }
        assert_eq!((c.count, c.sum), (count, sum));
    }

    #[test]
    fn listed_rows_are_bounded_and_keep_the_first_last_and_extreme_rows() {
        let n = 10_001;
        let (dir, _) = results(n);
        let s = read(dir.path(), n).unwrap();
        let stride = n.div_ceil(MAX_LISTED);
        assert_eq!(s.stride, stride);
        let rows: Vec<usize> = s.listed.iter().map(|l| l.row).collect();
        let imax = (0..n).find(|i| (i * 37) % n == n - 1).unwrap();
        for must in [0, n - 1, n / 3, 2 * n / 3, 7, imax] {
            assert!(rows.contains(&must), "row {must} not listed");
        }
        assert!(rows.windows(2).all(|w| w[0] < w[1]), "not in row order");
        assert!(rows.len() <= MAX_LISTED + 2 * 5 + 1, "{} rows", rows.len());
        // Every listed row is the file's row (its `run` column is its index), with its seed
        // as written.
        for l in &s.listed {
            assert_eq!(l.values[0], l.row as f64);
            assert_eq!(l.seed, (u64::MAX - l.row as u64).to_string());
        }
        // A small sweep lists every row.
        let (dir, _) = results(101);
        let s = read(dir.path(), 101).unwrap();
        assert_eq!(s.stride, 1);
        assert_eq!(s.listed.len(), 101);
    }
}
