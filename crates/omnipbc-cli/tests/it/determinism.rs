//! The same scenario gives bit-identical timeseries.csv and metrics.json on every run.

use crate::common;

use common::{run_file, scenarios_dir};
use std::path::Path;

fn same_bytes(file: &Path) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for out in [&a, &b] {
        let o = run_file(file, out, &[]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    for name in ["timeseries.csv", "metrics.json"] {
        let x = std::fs::read(a.join(name)).expect("first");
        let y = std::fs::read(b.join(name)).expect("second");
        assert!(!x.is_empty());
        assert!(
            x == y,
            "{}: {name} differs between two runs",
            file.display()
        );
    }
}

#[test]
fn paper_scenario_is_bit_identical_across_runs() {
    same_bytes(&scenarios_dir().join("paper-circle-nominal.toml"));
}

#[test]
fn dopri5_and_continuous_seeds_are_bit_identical_across_runs() {
    let seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/seeds");
    same_bytes(&seeds.join("lemniscate-pdplus-dopri5.toml"));
    same_bytes(&seeds.join("line-continuous.toml"));
}
