//! Sweeps: the rows and their window columns, the grid and Latin-hypercube points, key
//! patching, resuming, threads, shards and merging, the atomic results file.

use omnipbc_sim::sweep::*;
use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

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

/// A sweep whose results could not be written leaves no `results.tmp` behind. A target
/// that cannot be replaced (a non-empty directory in the place of `results.csv`) stands for
/// the failing write.
#[test]
fn a_failed_atomic_write_leaves_no_temporary_file() {
    let tmp = std::env::temp_dir().join(format!("omnipbc-atomic-{}", std::process::id()));
    let _ = fs::remove_dir_all(&tmp);
    let target = results_path(&tmp);
    fs::create_dir_all(target.join("in-the-way")).expect("mkdir");
    let prep = Prepared::new(lhs(2)).expect("valid");
    assert!(execute(&prep, &tmp, &opts(Shard::ALL, 1, None)).is_err());
    assert!(!tmp.join("results.tmp").exists());
    assert!(target.join("in-the-way").is_dir());
    let _ = fs::remove_dir_all(&tmp);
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
        let p = prep.point(i).to_vec();
        assert_eq!(s.true_robot.expect("plant.true").mass(), p[0]);
        assert_eq!(s.robot.mass(), 33.0);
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

/// A one-axis grid of `points` values of `key` from `lo` to `hi` on the short base.
fn grid(key: &str, lo: f64, hi: f64, points: usize) -> SweepSpec {
    let mut spec = lhs(1);
    spec.sampling = Sampling::Grid;
    spec.axes = vec![Axis {
        key: key.into(),
        lo,
        hi,
        points,
    }];
    spec
}

/// The runs are validated in parallel, and the error is still the first failing run's in run
/// order: on a grid of durations from 0.5 s to 8e9 s (runs 1 to 8 make more rows than the
/// size limit), on 2 threads, it names run 1 whichever thread saw a failure first.
#[test]
fn the_first_invalid_run_in_run_order_is_reported() {
    let spec = grid("duration", 0.5, 8e9, 9);
    for _ in 0..5 {
        let e = with_threads(Some(2), || Prepared::new(spec.clone()))
            .expect("a pool")
            .err()
            .expect("rejected")
            .to_string();
        assert!(e.contains("(sweep run 1: duration = 1000000000."), "{e}");
    }
}

/// Runs whose reference is run 0's share its check of the reference over the run; a run
/// with another reference gets its own: a radius of 1e12 m in run 1 is refused by it.
#[test]
fn a_run_with_another_reference_has_it_checked() {
    let spec = grid("trajectory.radius", 0.8, 1e12, 2);
    let e = Prepared::new(spec).err().expect("rejected").to_string();
    assert!(
        e.contains("sweep run 1: trajectory.radius = 1000000000000)"),
        "{e}"
    );
    assert!(
        e.contains("found a reference with q_d = [1000000000000, 0, 0]"),
        "{e}"
    );
}

/// A sweep's row reads a summary without what no column reports (`metrics_for_row`): its
/// fields are those of the full summary, on the nominal plant, the switched per-wheel plant
/// and the experiment with odometry; and what it leaves out is really left out.
#[test]
fn a_row_summary_has_every_column_of_the_full_one() {
    use omnipbc_sim::report;
    use omnipbc_sim::scenario::Scenario;
    use omnipbc_sim::summary::VoltageMetrics;
    let files = [
        ("paper-circle-nominal", PAPER),
        (
            "paper-circle",
            include_str!("../../../../scenarios/paper-circle.toml"),
        ),
        (
            "paper-experiment",
            include_str!("../../../../scenarios/paper-experiment.toml"),
        ),
    ];
    for (name, text) in files {
        let s = Scenario::parse(text, name).expect("valid").0;
        let run = report::run(&s);
        let (full, row) = (run.metrics(), run.metrics_for_row());
        let fields = |m| metric_fields(m).collect::<Vec<String>>();
        assert_eq!(fields(&full), fields(&row), "{name}");
        // The full summary has the voltage metrics (and the experiment its estimate).
        assert!(full.whole_voltage.control_effort_v2s > 0.0, "{name}");
        assert!(full
            .windows
            .iter()
            .all(|w| w.voltage.voltage_ripple_v > 0.0));
        assert_eq!(full.estimate.is_some(), name == "paper-experiment");
        assert!(full.sampled_data.is_some(), "{name}");
        // The row's are not computed.
        assert!(row.whole_voltage.control_effort_v2s.is_nan(), "{name}");
        assert!(row
            .windows
            .iter()
            .all(|w| w.voltage.voltage_ripple_v.is_nan()));
        assert_eq!(
            row.whole_voltage.voltage_ripple_v.to_bits(),
            VoltageMetrics::NOT_COMPUTED.voltage_ripple_v.to_bits()
        );
        assert!(
            row.estimate.is_none() && row.sampled_data.is_none(),
            "{name}"
        );
    }
}
