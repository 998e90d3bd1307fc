//! Helpers shared by the CLI tests: run the binary in a scratch directory and list what it left.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_omnipbc");

/// The repository's scenarios directory.
pub fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// The text of the paper scenario, the base that the error cases edit.
pub fn paper() -> String {
    std::fs::read_to_string(scenarios_dir().join("paper-circle-nominal.toml"))
        .expect("scenarios/paper-circle-nominal.toml")
}

/// `text` with the one line `from` replaced by `to` (`from` must occur exactly once).
pub fn edit(text: &str, from: &str, to: &str) -> String {
    let hits = text
        .lines()
        .filter(|l| l.trim_start().starts_with(from))
        .count();
    assert_eq!(
        hits, 1,
        "`{from}` is not a unique line start in the base scenario"
    );
    text.lines()
        .map(|l| {
            if l.trim_start().starts_with(from) {
                to.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// `omnipbc run FILE --out DIR/out --no-plots` with the scenario `text` written to
/// `DIR/s.toml`.
pub fn run_text(dir: &Path, text: &str, extra: &[&str]) -> Output {
    let file = dir.join("s.toml");
    std::fs::write(&file, text).expect("write scenario");
    run_file(&file, &dir.join("out"), extra)
}

pub fn run_file(file: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(BIN)
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--no-plots")
        .args(extra)
        .output()
        .expect("run omnipbc")
}

/// The marker file omnipbc writes into every output directory (docs/errors.md, "Output
/// directories"), spelled here independently of the code.
pub const MARKER: &str = ".omnipbc-output";

/// The names in `dir`, sorted, without the marker file (tests of the marker look for it
/// themselves).
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n != MARKER)
        .collect();
    v.sort();
    v
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// xorshift64* (Vigna, "An experimental exploration of Marsaglia's xorshift generators",
/// 2016): the fuzzers' seeded generator. `Rng(state)` starts at a given non-zero state.
pub struct Rng(pub u64);

impl Rng {
    /// A generator from any seed (the state made odd, so never zero).
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// The next 64 bits.
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform below `n` (`n = 0` counts as 1).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    /// One of `v`, uniformly.
    pub fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

/// A timeseries.csv: its header and its rows as numbers (an empty cell is NaN).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut rd = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let head = rd
        .headers()
        .expect("a header")
        .iter()
        .map(String::from)
        .collect();
    let rows = rd
        .records()
        .map(|r| {
            r.expect("a row")
                .iter()
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (head, rows)
}
