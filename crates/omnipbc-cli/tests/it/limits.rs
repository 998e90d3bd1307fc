//! Counts and magnitudes are bounded before anything is allocated (docs/errors.md, "Limits"):
//! found `sweep --runs 100000000000`
//! aborting on a 2.4 TB allocation (exit 134), `analyze damping --points 100000000000`
//! aborting after creating DIR, and a grid whose size overflows wrapping to 5 runs.

use crate::common;

use common::{listing, paper, stderr, BIN};
use std::process::Command;

fn omnipbc(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::fs::write(dir.join("s.toml"), paper()).expect("scenario");
    Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run omnipbc")
}

#[test]
fn counts_beyond_the_limits_are_refused_before_allocating() {
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "sweep",
                "s.toml",
                "--sample",
                "plant.true.mass=30..36",
                "--runs",
                "100000000000",
                "--out",
                "out",
            ],
            "error: --runs: found 100000000000 runs, expected 1 to 1000000",
        ),
        (
            // 3 x 6148914691236517207 = 2^64 + 5: wrapped to 5 runs before.
            &[
                "sweep",
                "s.toml",
                "--set",
                "controller.kp[0]=1..2:3",
                "--set",
                "controller.kp[1]=1..2:6148914691236517207",
                "--out",
                "out",
            ],
            "error: --set: found 3 x 6148914691236517207 runs, more than a 64-bit count holds, expected 1 to 1000000",
        ),
        (
            &[
                "sweep",
                "s.toml",
                "--set",
                "controller.kp[0]=1..2:1001",
                "--set",
                "controller.kp[1]=1..2:1000",
                "--out",
                "out",
            ],
            "error: --set: found 1001 x 1000 = 1001000 runs, expected 1 to 1000000",
        ),
        (
            &[
                "analyze",
                "damping",
                "s.toml",
                "--gear-ratio",
                "1..300",
                "--points",
                "100000000000",
                "--out",
                "out",
            ],
            "error: --points: found 100000000000, expected 2 to 1000000",
        ),
    ];
    for (args, msg) in cases {
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = omnipbc(tmp.path(), args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with(msg), "{args:?}: {err}");
        assert_eq!(listing(tmp.path()), ["s.toml"], "{args:?}: nothing written");
    }
    // A count inside the limits runs (one run: the lower end of 1 to 1e6).
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = omnipbc(
        tmp.path(),
        &[
            "sweep",
            "s.toml",
            "--set",
            "controller.kp[0]=20..20:1",
            "--out",
            "out",
            "--no-plots",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// Found: numbers in messages printed in fixed notation with hundreds of digits
/// ("spectral radius 18773971801532953823...0000", "kp[0] = 0.000000000001").
#[test]
fn numbers_in_messages_are_compact() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = common::edit(
        &common::edit(&paper(), "kp = ", "kp = [1e12, 1e12, 1e-12]"),
        "sample_time = ",
        "sample_time = 0.1",
    );
    std::fs::write(tmp.path().join("s.toml"), text).expect("write");
    let o = Command::new(BIN)
        .current_dir(tmp.path())
        .args(["run", "s.toml", "--out", "out", "--no-plots"])
        .output()
        .expect("run");
    let err = stderr(&o);
    assert!(err.contains("spectral radius"), "{err}");
    assert!(
        err.contains("kp[0] = 1000000000000,") || err.contains("kp[0] = 1e12,"),
        "{err}"
    );
    // The longest run of digits in any message: a 1e12 gain (13 digits) at most.
    let longest = err
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(longest <= 13, "a number of {longest} digits in: {err}");
    // The radius itself in scientific form: `spectral radius 1.2345e56;`.
    let radius = err
        .split("spectral radius ")
        .nth(1)
        .and_then(|r| r.split(';').next())
        .expect("a radius");
    assert!(radius.contains('e') && radius.len() <= 12, "{radius}");
}

/// The gain bound holds for the scalar gains too (kinematic `kv`, `ki`, `kff`; adaptive
/// `lambda`), not only for the vectors.
#[test]
fn scalar_gains_beyond_the_bound_are_refused() {
    let kinematic = |extra: &str| {
        common::edit(
            &paper(),
            "kind = \"passivity\"",
            &format!("kind = \"kinematic\"\nkv = 1.0\nki = 1.0\n{extra}"),
        )
    };
    let cases = [
        (
            kinematic("").replace("kv = 1.0", "kv = 2e12"),
            "controller.kv",
        ),
        (
            kinematic("").replace("ki = 1.0", "ki = 2e12"),
            "controller.ki",
        ),
        (kinematic("kff = 2e12"), "controller.kff"),
        (
            common::edit(
                &paper(),
                "kind = \"passivity\"",
                "kind = \"adaptive\"\ngamma = [1.0, 1.0, 1.0]\nlambda = 2e12",
            ),
            "controller.lambda",
        ),
    ];
    for (text, key) in cases {
        let tmp = tempfile::tempdir().expect("tempdir");
        std::fs::write(tmp.path().join("s.toml"), &text).expect("write");
        let o = Command::new(BIN)
            .current_dir(tmp.path())
            .args(["run", "s.toml", "--out", "out", "--no-plots"])
            .output()
            .expect("run");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(
            err.contains(&format!(
                "{key}: found 2000000000000, expected a gain of at most 1e12"
            )),
            "{key}: {err}"
        );
    }
}
