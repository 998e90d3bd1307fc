//! Fuzzing of the output-directory options (docs/errors.md, "Output directories" and
//! "Fuzzing"): seeded random commands (`run`, `compare`, `analyze damping`, `sweep`,
//! `sweep-merge`) with random `--out` spellings (`.`, `..`, a user's directory, a file, a
//! symbolic link, a dangling link, an ancestor, the scenario's directory, an earlier
//! output), with and without `--force`, with random counts, one at a time or two at once on
//! the same directory. After each, every file of the user's (all files outside directories
//! omnipbc marked as its own) must be there unchanged, the exit status must be 0, 1 or 2,
//! and no staging directory or lock may be left.
//!
//! `OMNIPBC_FUZZ_DIRS` sets the number of cases (default 60), `OMNIPBC_FUZZ_SEED` the seed.

use crate::common;

use common::{paper, stderr, Rng, BIN, MARKER};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn env_count(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The short paper scenario: 1 s, so that a case takes milliseconds.
fn short() -> String {
    common::edit(
        &common::edit(&paper(), "duration = ", "duration = 1.0"),
        "windows = ",
        "windows = [[0.0, 1.0]]",
    )
}

/// The user's tree: `root/home` is the home directory, `root/home/work` the working
/// directory; an earlier omnipbc output `work/old` and a finished sweep `work/sweep`.
fn make_tree(root: &Path) {
    let work = root.join("home/work");
    fs::create_dir_all(work.join("sub/deep")).expect("mkdir");
    fs::write(root.join("thesis.tex"), "chapter 1").expect("write");
    fs::write(root.join("home/.bashrc"), "alias ll='ls -l'").expect("write");
    fs::write(work.join("s.toml"), short()).expect("write");
    fs::write(work.join("notes.txt"), "notes").expect("write");
    fs::write(work.join("afile"), "a file").expect("write");
    fs::write(work.join("sub/y"), "y").expect("write");
    fs::write(work.join("sub/deep/z"), "z").expect("write");
    fs::create_dir_all(work.join("empty")).expect("mkdir");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(work.join("sub"), work.join("link")).expect("link");
        std::os::unix::fs::symlink(work.join("nowhere"), work.join("dangling")).expect("link");
    }
    let o = Command::new(BIN)
        .current_dir(&work)
        .args(["run", "s.toml", "--out", "old", "--no-plots"])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = Command::new(BIN)
        .current_dir(&work)
        .args([
            "sweep",
            "s.toml",
            "--set",
            "controller.kp[0]=10..20:2",
            "--out",
            "sweep",
            "--no-plots",
        ])
        .output()
        .expect("sweep");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// Every file under `root` that is not inside a directory holding the marker, with its
/// content (links by their target).
fn users_files(root: &Path) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join(MARKER).is_file() {
            continue;
        }
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let meta = fs::symlink_metadata(&p).expect("metadata");
            if meta.file_type().is_symlink() {
                let t = fs::read_link(&p).expect("link");
                out.insert(p, format!("-> {}", t.display()));
            } else if meta.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.clone(), fs::read_to_string(&p).unwrap_or_default());
            }
        }
    }
    out
}

/// Names that only a running or killed omnipbc command leaves.
fn leftovers(root: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.contains(".omnipbc-tmp-")
                || name.contains(".omnipbc-old-")
                || name.ends_with(".omnipbc-lock")
                || name.ends_with(".tmp")
            {
                found.push(e.path());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(e.path());
            }
        }
    }
    found
}

fn command(rng: &mut Rng, root: &Path) -> Vec<String> {
    let work = root.join("home/work");
    let outs: Vec<String> = vec![
        ".".into(),
        "..".into(),
        "./".into(),
        "../..".into(),
        "sub".into(),
        "sub/..".into(),
        "sub/deep/..".into(),
        "old".into(),
        "old/".into(),
        "new".into(),
        "new/".into(),
        "sub/new".into(),
        "empty".into(),
        "afile".into(),
        "notes.txt".into(),
        "link".into(),
        "dangling".into(),
        "sweep".into(),
        "../work".into(),
        root.display().to_string(),
        root.join("home").display().to_string(),
        work.display().to_string(),
        work.join("new2").display().to_string(),
        "s.toml".into(),
    ];
    let counts = [
        "0",
        "1",
        "2",
        "3",
        "1000001",
        "100000000000",
        "18446744073709551615",
        "-1",
    ];
    let out = rng.pick(&outs).clone();
    let mut args: Vec<String> = match rng.below(5) {
        0 => vec!["run".into(), "s.toml".into()],
        1 => vec![
            "compare".into(),
            "s.toml".into(),
            "--controllers".into(),
            "passivity,pd-plus".into(),
        ],
        2 => vec![
            "analyze".into(),
            "damping".into(),
            "s.toml".into(),
            "--gear-ratio".into(),
            "10..300".into(),
            "--points".into(),
            rng.pick(&counts).to_string(),
        ],
        3 => {
            if rng.below(2) == 0 {
                vec![
                    "sweep".into(),
                    "s.toml".into(),
                    "--set".into(),
                    format!("controller.kp[0]=10..20:{}", rng.pick(&counts)),
                    "--set".into(),
                    format!("controller.kp[1]=10..20:{}", rng.pick(&counts)),
                ]
            } else {
                vec![
                    "sweep".into(),
                    "s.toml".into(),
                    "--sample".into(),
                    "plant.true.mass=30..36".into(),
                    "--runs".into(),
                    rng.pick(&counts).to_string(),
                ]
            }
        }
        _ => vec!["sweep-merge".into(), "sweep".into()],
    };
    args.push("--out".into());
    args.push(out);
    args.push("--no-plots".into());
    if rng.below(2) == 0 {
        args.push("--force".into());
    }
    args
}

fn run_in(work: &Path, home: &Path, args: &[String]) -> std::process::Child {
    Command::new(BIN)
        .current_dir(work)
        .env("HOME", home)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

#[test]
fn output_directory_options_never_lose_a_users_file() {
    let cases = env_count("OMNIPBC_FUZZ_DIRS", 60);
    let seed = env_count("OMNIPBC_FUZZ_SEED", 6) as u64;
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ seed.wrapping_mul(0x1000_0000_01b3));
    let mut codes = [0usize; 3];
    let mut concurrent = 0;
    for i in 0..cases {
        let tmp = tempfile::tempdir().expect("tempdir");
        let root = tmp.path().join("root");
        make_tree(&root);
        let work = root.join("home/work");
        let home = root.join("home");
        let before = users_files(&root);
        let first = command(&mut rng, &root);
        let mut commands = vec![first.clone()];
        // A quarter of the cases start a second command on the same --out at once.
        if rng.below(4) == 0 {
            let mut second = command(&mut rng, &root);
            let at = second.iter().position(|a| a == "--out").expect("--out") + 1;
            second[at] = first[first.iter().position(|a| a == "--out").expect("--out") + 1].clone();
            commands.push(second);
            concurrent += 1;
        }
        let children: Vec<_> = commands.iter().map(|c| run_in(&work, &home, c)).collect();
        let outputs: Vec<Output> = children
            .into_iter()
            .map(|c| c.wait_with_output().expect("wait"))
            .collect();
        for (c, o) in commands.iter().zip(&outputs) {
            let ctx = format!(
                "case {i} (OMNIPBC_FUZZ_SEED={seed}): omnipbc {}\nexit {:?}\n{}",
                c.join(" "),
                o.status.code(),
                stderr(o)
            );
            let code = o
                .status
                .code()
                .unwrap_or_else(|| panic!("killed by a signal: {ctx}"));
            assert!((0..=2).contains(&code), "{ctx}");
            assert!(!stderr(o).contains("panicked"), "{ctx}");
            codes[code as usize] += 1;
        }
        let after = users_files(&root);
        for (p, content) in &before {
            // Only files inside a directory omnipbc wrote may change (and they are not in
            // `before`): every other file is where it was, as it was.
            assert_eq!(
                after.get(p),
                Some(content),
                "case {i} (OMNIPBC_FUZZ_SEED={seed}): {} lost or changed by {:?}",
                p.display(),
                commands
            );
        }
        assert_eq!(
            leftovers(&root),
            Vec::<PathBuf>::new(),
            "case {i}: {commands:?}"
        );
    }
    eprintln!(
        "fuzz output directories: {cases} cases ({concurrent} with two commands at once), {} exit 0, {} exit 1, {} exit 2, no user file lost",
        codes[0], codes[1], codes[2]
    );
}
