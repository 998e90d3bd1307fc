//! The output-directory policy (docs/errors.md, "Output directories"): no flag makes omnipbc
//! delete a file it did not write. Each test names the failure it was written for: the
//! failures were reproduced on the code before the policy (a `--force` with `--out .`
//! emptied the working directory).

use crate::common;

use common::{edit, listing, paper, stderr, BIN, MARKER};
use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A directory the user cares about: a scenario, notes and a sub-folder.
fn users_tree(dir: &Path) {
    fs::create_dir_all(dir.join("sub")).expect("mkdir");
    fs::write(dir.join("s.toml"), paper()).expect("scenario");
    fs::write(dir.join("notes.txt"), "my notes").expect("notes");
    fs::write(dir.join("sub/y"), "y").expect("sub/y");
}

fn assert_users_tree(dir: &Path) {
    assert_eq!(
        fs::read_to_string(dir.join("notes.txt")).ok().as_deref(),
        Some("my notes")
    );
    assert_eq!(
        fs::read_to_string(dir.join("sub/y")).ok().as_deref(),
        Some("y")
    );
    assert_eq!(
        fs::read_to_string(dir.join("s.toml")).ok(),
        Some(paper()),
        "the scenario"
    );
}

/// `omnipbc ARGS` run in `cwd` with `HOME` set to `home`.
fn omnipbc(cwd: &Path, home: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(cwd)
        .env("HOME", home)
        .args(args)
        .output()
        .expect("run omnipbc")
}

fn exit(o: &Output) -> Option<i32> {
    o.status.code()
}

/// The first line of stderr.
fn message(o: &Output) -> String {
    stderr(o).lines().next().unwrap_or("").to_string()
}

/// The paper scenario made slow (RK4 at 2e-6 s: 1.5e7 steps, about 3 s with the test
/// profile), so that a test can act while it runs; at 1e-5 s (0.75 s) a second command
/// started under CI's load sometimes found the first already finished.
fn slow_paper() -> String {
    edit(&paper(), "step = ", "step = 0.000002")
}

/// Waits until `p` exists (the command has claimed its output directory).
fn wait_for(p: &Path, child: &mut std::process::Child) {
    let start = Instant::now();
    while !p.exists() {
        if let Ok(Some(status)) = child.try_wait() {
            panic!(
                "the command ended ({status}) before {} appeared",
                p.display()
            );
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{}", p.display());
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn spawn(cwd: &Path, args: &[&str]) -> std::process::Child {
    Command::new(BIN)
        .current_dir(cwd)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn omnipbc")
}

/// Found: `--force` with `--out .` or `..` emptied that directory; `compare` too.
#[test]
fn force_with_dot_or_dot_dot_is_refused_and_deletes_nothing() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let parent = tmp.path().join("parent");
    let work = parent.join("work");
    users_tree(&work);
    fs::write(parent.join("thesis.tex"), "chapter 1").expect("thesis");
    for cmd in ["run", "compare"] {
        for out in [".", "..", "./", "../work", "sub/.."] {
            let o = omnipbc(
                &work,
                tmp.path(),
                &[cmd, "s.toml", "--out", out, "--force", "--no-plots"],
            );
            assert_eq!(exit(&o), Some(2), "{cmd} --out {out}: {}", stderr(&o));
            let m = message(&o);
            assert!(
                m.contains("found the working directory")
                    || m.contains("found a directory that holds the working directory"),
                "{cmd} --out {out}: {m}"
            );
            assert!(m.contains("expected a directory of its own"), "{m}");
            assert_users_tree(&work);
            assert_eq!(listing(&work), ["notes.txt", "s.toml", "sub"]);
            assert_eq!(listing(&parent), ["thesis.tex", "work"]);
        }
    }
    // The documented message, word for word.
    let o = omnipbc(
        &work,
        tmp.path(),
        &["run", "s.toml", "--out", ".", "--force"],
    );
    assert_eq!(message(&o), documented("out-dot"));
}

/// Found, the `/` case: a temporary tree stands for `/` (never the real one). Its root
/// is an ancestor of the working directory and of the home directory.
#[test]
fn force_on_a_root_an_ancestor_or_home_is_refused() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let root = tmp.path().join("root");
    let home = root.join("home/user");
    let work = home.join("work");
    users_tree(&work);
    fs::write(root.join("etc-passwd"), "root:x:0:0").expect("file");
    let elsewhere = root.join("elsewhere");
    fs::create_dir_all(&elsewhere).expect("mkdir");
    let scenario = work.join("s.toml");
    let scenario = scenario.to_str().expect("utf-8 path");
    for (cwd, out) in [
        (&work, root.clone()),
        (&work, root.join("home")),
        (&work, home.clone()),
        // The home directory is refused also from elsewhere.
        (&elsewhere, home.clone()),
        (&elsewhere, root.join("home")),
    ] {
        let o = omnipbc(
            cwd,
            &home,
            &[
                "run",
                scenario,
                "--out",
                out.to_str().expect("utf-8"),
                "--force",
            ],
        );
        assert_eq!(exit(&o), Some(2), "--out {}: {}", out.display(), stderr(&o));
        assert!(
            message(&o).contains("expected a directory of its own"),
            "{}",
            message(&o)
        );
        assert_users_tree(&work);
        assert!(root.join("etc-passwd").is_file());
    }
}

/// Found: `--force` deleted whatever DIR held; `--out` the scenario's own directory with
/// `--force` deleted the scenario.
#[test]
fn force_replaces_only_a_directory_omnipbc_wrote() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let work = tmp.path().join("work");
    users_tree(&work);
    let out = work.join("thesis");
    fs::create_dir_all(out.join("data")).expect("mkdir");
    fs::write(out.join("thesis.tex"), "chapter 1").expect("write");
    fs::write(out.join("data/run1.csv"), "1,2").expect("write");
    let o = omnipbc(
        &work,
        tmp.path(),
        &["run", "s.toml", "--out", "thesis", "--force", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert_eq!(
        message(&o),
        documented("out-foreign-force").replace("--out out", "--out thesis")
    );
    assert_eq!(listing(&out), ["data", "thesis.tex"]);
    assert_eq!(
        fs::read_to_string(out.join("data/run1.csv"))
            .ok()
            .as_deref(),
        Some("1,2")
    );

    // The scenario's own directory, from elsewhere: refused whatever it holds.
    let o = omnipbc(
        tmp.path(),
        tmp.path().join("nohome").as_path(),
        &["run", "work/s.toml", "--out", "work", "--force"],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert!(
        message(&o).contains("found a directory that holds the input work/s.toml"),
        "{}",
        message(&o)
    );
    assert_users_tree(&work);
    // Even when the scenario was put into an earlier omnipbc output.
    let o = omnipbc(
        &work,
        tmp.path(),
        &["run", "s.toml", "--out", "out", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert!(work.join("out").join(MARKER).is_file(), "the marker");
    fs::copy(work.join("s.toml"), work.join("out/mine.toml")).expect("copy");
    let o = omnipbc(
        &work,
        tmp.path(),
        &[
            "run",
            "out/mine.toml",
            "--out",
            "out",
            "--force",
            "--no-plots",
        ],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert!(work.join("out/mine.toml").is_file());

    // An earlier omnipbc output: refused without --force, replaced with it.
    fs::remove_file(work.join("out/mine.toml")).expect("rm");
    let o = omnipbc(
        &work,
        tmp.path(),
        &["run", "s.toml", "--out", "out", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert_eq!(message(&o), documented("out-ours"));
    let o = omnipbc(
        &work,
        tmp.path(),
        &["run", "s.toml", "--out", "out", "--force", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert_eq!(
        listing(&work.join("out")),
        ["metrics.json", "report.html", "timeseries.csv"]
    );
    assert_eq!(
        listing(&work),
        ["notes.txt", "out", "s.toml", "sub", "thesis"]
    );
}

/// Found: a failed run replaced an existing `DIR.partial/` without `--force`.
#[test]
fn a_failed_run_keeps_an_earlier_partial_output_without_force() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let unstable = edit(
        &edit(&paper(), "kp = ", "kp = [1e5, 1e5, 1e5]"),
        "sample_time = ",
        "sample_time = 0.1",
    );
    fs::write(tmp.path().join("s.toml"), &unstable).expect("write");
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "s.toml", "--out", "out", "--no-plots"];
        args.extend_from_slice(extra);
        omnipbc(tmp.path(), tmp.path(), &args)
    };
    let o = run(&[]);
    assert_eq!(exit(&o), Some(1), "{}", stderr(&o));
    assert_eq!(listing(tmp.path()), ["out.partial", "s.toml"]);
    fs::write(tmp.path().join("out.partial/my-analysis.txt"), "keep").expect("write");
    let o = run(&[]);
    assert_eq!(exit(&o), Some(1), "{}", stderr(&o));
    let pid_dir = listing(tmp.path())
        .into_iter()
        .find(|n| n.starts_with("out.partial-"))
        .unwrap_or_else(|| panic!("no out.partial-PID: {:?}", listing(tmp.path())));
    assert!(stderr(&o).contains(&pid_dir), "{}", stderr(&o));
    assert!(tmp.path().join("out.partial/my-analysis.txt").is_file());
    assert!(tmp.path().join(&pid_dir).join("PARTIAL.txt").is_file());
    // With --force, an omnipbc partial output is replaced.
    let o = run(&["--force"]);
    assert_eq!(exit(&o), Some(1), "{}", stderr(&o));
    assert!(!tmp.path().join("out.partial/my-analysis.txt").exists());
    assert!(tmp.path().join("out.partial/PARTIAL.txt").is_file());
    // A complete run keeps the stale partial output without --force, with a note.
    fs::write(tmp.path().join("s.toml"), paper()).expect("write");
    let o = run(&[]);
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("still in out.partial"),
        "{}",
        stderr(&o)
    );
    assert!(tmp.path().join("out.partial/PARTIAL.txt").is_file());
}

/// Found: the emptiness check came before the run and the replacement after it, so a
/// file written into DIR during the run was deleted.
#[test]
fn a_file_written_into_dir_during_the_run_is_kept() {
    let tmp = tempfile::tempdir().expect("tempdir");
    fs::write(tmp.path().join("s.toml"), slow_paper()).expect("write");
    let mut child = spawn(tmp.path(), &["run", "s.toml", "--out", "out", "--no-plots"]);
    wait_for(&tmp.path().join("out.omnipbc-lock"), &mut child);
    // The lock appears just before the claim's own check of `out` (microseconds); the run
    // itself takes seconds (1.5e7 RK4 steps; 3 s in the test build). Write the user's file
    // well inside the run: 100 ms leaves the check a thousand times its time and most of the
    // run after it (the assertion below says so if a faster build ever ends the run first).
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        child.try_wait().expect("poll").is_none(),
        "the run ended before the user's file was written"
    );
    fs::create_dir_all(tmp.path().join("out")).expect("mkdir");
    fs::write(tmp.path().join("out/thesis.tex"), "chapter 1").expect("write");
    let o = child.wait_with_output().expect("wait");
    assert_eq!(exit(&o), Some(1), "{}", stderr(&o));
    assert_eq!(listing(&tmp.path().join("out")), ["thesis.tex"]);
    let kept = listing(tmp.path())
        .into_iter()
        .find(|n| n.starts_with("out.results-"))
        .unwrap_or_else(|| panic!("no out.results-PID: {:?}", listing(tmp.path())));
    assert!(stderr(&o).contains(&kept), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("it changed during the run"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        listing(&tmp.path().join(&kept)),
        ["metrics.json", "report.html", "timeseries.csv"]
    );
    assert_eq!(
        listing(tmp.path()),
        vec!["out".to_string(), kept, "s.toml".into()]
    );
}

/// Found: two runs into one DIR both exited 0 and the later replaced the
/// earlier. The second is now refused while the first holds the lock.
#[test]
fn a_second_command_on_the_same_dir_is_refused_while_the_first_runs() {
    let tmp = tempfile::tempdir().expect("tempdir");
    fs::write(tmp.path().join("s.toml"), slow_paper()).expect("write");
    fs::write(tmp.path().join("fast.toml"), paper()).expect("write");
    let mut first = spawn(tmp.path(), &["run", "s.toml", "--out", "out", "--no-plots"]);
    let lock = tmp.path().join("out.omnipbc-lock");
    wait_for(&lock, &mut first);
    for args in [
        vec!["run", "fast.toml", "--out", "out", "--no-plots", "--force"],
        vec!["compare", "fast.toml", "--out", "out", "--no-plots"],
        vec![
            "sweep",
            "fast.toml",
            "--set",
            "controller.kp[0]=10..20:2",
            "--out",
            "out",
            "--no-plots",
        ],
    ] {
        let second = omnipbc(tmp.path(), tmp.path(), &args);
        assert_eq!(exit(&second), Some(2), "{args:?}: {}", stderr(&second));
        assert_eq!(message(&second), documented("out-locked"), "{args:?}");
    }
    let o = first.wait_with_output().expect("wait");
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert!(!lock.exists(), "the lock is removed at the end");
    let m: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(tmp.path().join("out/metrics.json")).expect("metrics"),
    )
    .expect("json");
    assert_eq!(m["complete"], serde_json::Value::Bool(true));
}

/// Found: a killed run left `DIR.tmp-PID` that later runs never cleaned. A killed run's
/// staging directory (named `DIR.omnipbc-tmp-PID`, with the marker) and its lock file no
/// longer stand in the way and are removed by the next run on the same DIR.
#[test]
fn leftovers_of_a_killed_run_are_cleaned_by_the_next_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    fs::write(tmp.path().join("s.toml"), slow_paper()).expect("write");
    fs::write(tmp.path().join("fast.toml"), paper()).expect("write");
    let mut child = spawn(tmp.path(), &["run", "s.toml", "--out", "out", "--no-plots"]);
    wait_for(&tmp.path().join("out.omnipbc-lock"), &mut child);
    child.kill().expect("kill -9");
    let _ = child.wait();
    // What a kill during the write phase leaves: a marked staging directory.
    let staging = tmp.path().join("out.omnipbc-tmp-4000000");
    fs::create_dir(&staging).expect("mkdir");
    fs::write(staging.join(MARKER), "").expect("marker");
    fs::write(staging.join("timeseries.csv"), "t\n0\n").expect("csv");
    // A directory of the user's that merely looks similar is not touched.
    let lookalike = tmp.path().join("out.omnipbc-tmp-notes");
    fs::create_dir(&lookalike).expect("mkdir");
    let o = omnipbc(
        tmp.path(),
        tmp.path(),
        &["run", "fast.toml", "--out", "out", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert_eq!(
        listing(tmp.path()),
        ["fast.toml", "out", "out.omnipbc-tmp-notes", "s.toml"]
    );
}

/// Found: a dangling symbolic link as `--out` simulated first and failed at the end.
#[cfg(unix)]
#[test]
fn a_symbolic_link_as_out_is_refused_before_the_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    fs::write(tmp.path().join("s.toml"), slow_paper()).expect("write");
    std::os::unix::fs::symlink(tmp.path().join("nowhere"), tmp.path().join("out"))
        .expect("symlink");
    let o = omnipbc(
        tmp.path(),
        tmp.path(),
        &["run", "s.toml", "--out", "out", "--force"],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert_eq!(message(&o), documented("out-link"));
    // Refused before the 3e6-step simulation: nothing was written, not even the lock.
    assert_eq!(listing(tmp.path()), ["out", "s.toml"]);
    assert!(fs::symlink_metadata(tmp.path().join("out"))
        .expect("link")
        .file_type()
        .is_symlink());
}

/// Found: resuming a sweep with the scenario spelled differently (relative or absolute)
/// was refused as "a different sweep"; `sweep-merge` wrote into a non-empty DIR.
#[test]
fn a_sweep_resumes_whatever_the_spelling_of_its_file_and_merge_follows_the_policy() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let short = edit(
        &edit(&paper(), "duration = ", "duration = 1.0"),
        "windows = ",
        "windows = [[0.0, 1.0]]",
    );
    fs::write(tmp.path().join("s.toml"), &short).expect("write");
    let abs = tmp.path().join("s.toml");
    let sweep = |file: &str, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            file,
            "--set",
            "controller.kp[0]=10..20:3",
            "--out",
            "sw",
            "--no-plots",
        ];
        args.extend_from_slice(extra);
        omnipbc(tmp.path(), tmp.path(), &args)
    };
    let o = sweep("s.toml", &[]);
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    let first = fs::read_to_string(tmp.path().join("sw/results.csv")).expect("results");
    let o = sweep(abs.to_str().expect("utf-8"), &[]);
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("(3 resumed, 0 run now)"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let o = sweep("./s.toml", &[]);
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert_eq!(
        fs::read_to_string(tmp.path().join("sw/results.csv")).expect("results"),
        first
    );
    assert!(tmp.path().join("sw").join(MARKER).is_file());
    // A sweep into a user's directory is refused, with or without --force.
    fs::create_dir(tmp.path().join("mine")).expect("mkdir");
    fs::write(tmp.path().join("mine/a.txt"), "a").expect("write");
    for force in [false, true] {
        let mut args = vec![
            "sweep",
            "s.toml",
            "--set",
            "controller.kp[0]=10..20:3",
            "--out",
            "mine",
            "--no-plots",
        ];
        if force {
            args.push("--force");
        }
        let o = omnipbc(tmp.path(), tmp.path(), &args);
        assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
        assert_eq!(listing(&tmp.path().join("mine")), ["a.txt"]);
    }
    // sweep-merge: into a user's directory refused; its inputs protected.
    let o = omnipbc(
        tmp.path(),
        tmp.path(),
        &[
            "sweep-merge",
            "sw",
            "--out",
            "mine",
            "--force",
            "--no-plots",
        ],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert_eq!(listing(&tmp.path().join("mine")), ["a.txt"]);
    let o = omnipbc(
        tmp.path(),
        tmp.path(),
        &["sweep-merge", "sw", "--out", "sw", "--force", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert!(
        message(&o).contains("found the input sw"),
        "{}",
        message(&o)
    );
    let o = omnipbc(
        tmp.path(),
        tmp.path(),
        &["sweep-merge", "sw", "--out", "merged", "--no-plots"],
    );
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert_eq!(
        fs::read_to_string(tmp.path().join("merged/results.csv")).expect("merged"),
        first
    );
}

/// `analyze damping` wrote into DIR directly; it now follows the same policy.
#[test]
fn analyze_damping_follows_the_policy() {
    let tmp = tempfile::tempdir().expect("tempdir");
    users_tree(tmp.path());
    let damping = |out: &str, force: bool| {
        let mut args = vec![
            "analyze",
            "damping",
            "s.toml",
            "--gear-ratio",
            "10..300",
            "--points",
            "5",
            "--out",
            out,
        ];
        if force {
            args.push("--force");
        }
        omnipbc(tmp.path(), tmp.path(), &args)
    };
    let o = damping(".", true);
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert_users_tree(tmp.path());
    let o = damping("sub", true);
    assert_eq!(exit(&o), Some(2), "{}", stderr(&o));
    assert_users_tree(tmp.path());
    let o = damping("d", false);
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
    assert!(tmp.path().join("d").join(MARKER).is_file());
    assert!(tmp.path().join("d/damping_gear_ratio.csv").is_file());
    let o = damping("d", true);
    assert_eq!(exit(&o), Some(0), "{}", stderr(&o));
}

/// The row `id` of the table in docs/errors.md, "Output directories".
fn documented(id: &str) -> String {
    let doc =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/errors.md"))
            .expect("docs/errors.md");
    let start = doc
        .find("## Output directories")
        .expect("the section on output directories");
    doc[start..]
        .lines()
        .find(|l| l.starts_with(&format!("| `{id}` |")))
        .and_then(|l| l.rsplit(" | ").next())
        .map(|m| {
            m.trim_end_matches(" |")
                .trim()
                .trim_matches('`')
                .trim()
                .replace("\\|", "|")
        })
        .unwrap_or_else(|| panic!("docs/errors.md has no row `{id}` under Output directories"))
}
