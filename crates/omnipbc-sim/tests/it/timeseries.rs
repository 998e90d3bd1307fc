//! `timeseries.csv` is formatted in chunks on two threads and written as it goes
//! (`Run::write_timeseries`). Checked against the file written the plain way: the header
//! from `COLUMNS`, then every value of `column_values` as std's `{}` prints it, row by row;
//! and a writer that fails part way gets the error back (the second thread stops too).

use omnipbc_sim::report::{self, COLUMNS, ROWS_PER_CHUNK};
use omnipbc_sim::scenario::Scenario;
use std::io::Write;

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

/// The paper's scenario cut to `duration` seconds (one record per 10 ms sample).
fn run(duration: &str) -> report::Run {
    let text = PAPER.replace("duration = 30.0", &format!("duration = {duration}"));
    let text = text.replace(
        "windows = [[0.0, 10.0], [10.0, 30.0]]",
        &format!("windows = [[0.0, {duration}]]"),
    );
    let s = Scenario::parse(&text, "s.toml").expect("valid").0;
    let run = report::run(&s);
    assert!(run.failure.is_none());
    run
}

fn plain_csv(run: &report::Run) -> String {
    let names: Vec<&str> = COLUMNS.iter().map(|(n, _)| *n).collect();
    let mut out = names.join(",") + "\n";
    let cols = run.column_values();
    for k in 0..run.records.len() {
        let row: Vec<String> = cols.iter().map(|c| format!("{}", c[k])).collect();
        out += &row.join(",");
        out.push('\n');
    }
    out
}

#[test]
fn streamed_csv_is_the_plain_csv_across_chunk_boundaries() {
    // 2.55 s: 256 records, two whole chunks; 2.56 s: 257, a third chunk of one row; 0.5 s:
    // fewer rows than a chunk (the one-thread path).
    for (duration, records) in [("2.55", 256), ("2.56", 257), ("0.5", 51)] {
        let run = run(duration);
        assert_eq!(run.records.len(), records, "{duration} s");
        let mut csv = Vec::new();
        run.write_timeseries(&mut csv).expect("csv");
        let got = String::from_utf8(csv).expect("utf-8");
        let want = plain_csv(&run);
        assert_eq!(got.lines().count(), records + 1);
        assert!(got == want, "{duration} s: the streamed CSV differs");
    }
    assert_eq!(
        ROWS_PER_CHUNK, 128,
        "the durations above are chosen for 128-row chunks"
    );
}

/// Accepts `left` bytes, then fails every write.
struct FailsAfter {
    left: usize,
}

impl Write for FailsAfter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            return Err(std::io::Error::other("disk full"));
        }
        let n = buf.len().min(self.left);
        self.left -= n;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_failed_write_returns_its_error() {
    let run = run("12.0");
    // In the header, in the first chunk, in a chunk of the second thread, near the end.
    for left in [10, 5_000, 150_000, 600_000] {
        let err = run
            .write_timeseries(FailsAfter { left })
            .expect_err("the writer fails");
        assert_eq!(err.to_string(), "disk full", "after {left} bytes");
    }
    let mut whole = Vec::new();
    run.write_timeseries(&mut whole).expect("csv");
    assert!(whole.len() > 600_000, "the last case fails before the end");
}
