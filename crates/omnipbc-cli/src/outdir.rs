//! The output-directory policy of every command that writes a directory (`run`, `compare`,
//! `analyze damping`, `sweep`, `sweep-merge`, `export-c`); docs/errors.md, "Output directories", states
//! it for users. In one place so that no command can lose a user's file:
//!
//! 1. `--out` must name a directory of its own: never the working directory or one of its
//!    ancestors (`.`, `..`, `/`), the home directory or one of its ancestors, or a directory
//!    that holds one of the command's input files (the scenario, a shard); never a symbolic
//!    link or a file. Refused before anything runs (exit 2).
//! 2. Every directory omnipbc creates holds the marker file [`MARKER`]. An existing non-empty
//!    `--out` is refused without `--force`; with `--force` it is replaced only if it holds
//!    the marker (an earlier omnipbc output), anything else is refused (exit 2).
//! 3. A lock (`DIR.omnipbc-lock`, beside DIR, held with the operating system's file lock,
//!    so a killed process releases it) is taken for the whole command: a second omnipbc
//!    writing the same DIR is refused (exit 2) instead of racing it.
//! 4. Results are written into a staging sibling `DIR.omnipbc-tmp-PID` and renamed into place
//!    at the end ("rename and check"): DIR is first renamed aside, checked again (it may have
//!    changed during the run), and put back untouched if it is no longer replaceable; the
//!    results then stay in `DIR.results-PID` and the command says so (exit 1).
//! 5. Staging directories left by a killed run (they hold the marker) are removed by the next
//!    command on the same DIR, under the lock.

use crate::Failure;
use omnipbc_sim::text::quoted_path;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// The file that marks a directory as written by omnipbc.
pub const MARKER: &str = ".omnipbc-output";

const MARKER_TEXT: &str = "This directory was written by omnipbc. `--force` replaces only \
directories that hold this file (docs/errors.md, \"Output directories\").\n";

/// A claimed output directory: checked, locked, leftovers cleaned.
pub struct OutDir {
    /// The path as the user gave it (for messages).
    shown: PathBuf,
    /// The absolute path, parents resolved.
    abs: PathBuf,
    force: bool,
    mode: Mode,
    _lock: Lock,
}

/// How a command uses its directory.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Results written into a staging directory and placed at the end.
    Replace,
    /// Written in place as the command goes, and resumed by the next command on the same
    /// directory (a sweep): an earlier omnipbc output holding `resume_file` is resumed
    /// without `--force`.
    Resume { resume_file: &'static str },
}

/// A staging directory; removed on drop unless placed.
pub struct Staging {
    path: PathBuf,
    placed: bool,
}

impl Staging {
    /// Where to write the results.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.placed {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

/// What a path holds, as far as the policy is concerned.
#[derive(Debug, PartialEq, Eq)]
enum State {
    Absent,
    Empty,
    /// A non-empty directory holding the marker.
    Ours,
    /// A non-empty directory without the marker.
    Foreign,
    Link,
    File,
}

fn state(p: &Path) -> std::io::Result<State> {
    let meta = match fs::symlink_metadata(p) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(State::Absent),
        Err(e) => return Err(e),
    };
    if meta.file_type().is_symlink() {
        return Ok(State::Link);
    }
    if !meta.is_dir() {
        return Ok(State::File);
    }
    if fs::read_dir(p)?.next().is_none() {
        return Ok(State::Empty);
    }
    Ok(if p.join(MARKER).is_file() {
        State::Ours
    } else {
        State::Foreign
    })
}

/// `p` with `.` and `..` resolved lexically (`p` absolute).
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// `p` (absolute, normalised) with its longest existing prefix resolved by the file system.
fn resolve(p: &Path) -> PathBuf {
    let mut head = p.to_path_buf();
    let mut tail = Vec::new();
    loop {
        if let Ok(c) = fs::canonicalize(&head) {
            let mut r = c;
            for t in tail.iter().rev() {
                r.push(t);
            }
            return r;
        }
        match (head.file_name().map(|n| n.to_os_string()), head.parent()) {
            (Some(n), Some(parent)) => {
                tail.push(n);
                head = parent.to_path_buf();
            }
            _ => return p.to_path_buf(),
        }
    }
}

/// Why `abs` may not be an output directory, if it may not: it is, or contains, one of the
/// `protected` paths (each with what it is, for the message). Pure, so that the `/` case can
/// be tested on a tree that stands for `/`.
fn refusal(abs: &Path, protected: &[(PathBuf, String)]) -> Option<String> {
    if abs.parent().is_none() {
        return Some("the root directory".into());
    }
    protected
        .iter()
        .find(|(p, _)| p.starts_with(abs))
        .map(|(p, what)| {
            if p == abs {
                what.clone()
            } else {
                format!("a directory that holds {what} ({})", p.display())
            }
        })
}

fn input(shown: &Path, msg: impl std::fmt::Display) -> Failure {
    Failure::Input(format!("--out {}: {msg}", quoted_path(shown)))
}

fn io_failure(p: &Path, e: impl std::fmt::Display) -> Failure {
    Failure::Run(format!("{}: {e}", quoted_path(p)))
}

impl OutDir {
    /// Checks `out` against the policy, takes its lock and cleans the leftovers of killed
    /// runs. `inputs` are the command's input files and directories, which `out` must not
    /// hold.
    pub fn claim(out: &Path, force: bool, mode: Mode, inputs: &[&Path]) -> Result<OutDir, Failure> {
        let cwd = std::env::current_dir().map_err(|e| input(out, e))?;
        let abs = resolve(&normalize(&cwd.join(out)));
        let mut protected = vec![(resolve(&cwd), "the working directory".to_string())];
        if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty()) {
            protected.push((
                resolve(&normalize(&cwd.join(home))),
                "the home directory".into(),
            ));
        }
        for i in inputs {
            protected.push((
                resolve(&normalize(&cwd.join(i))),
                format!("the input {}", quoted_path(i)),
            ));
        }
        if let Some(why) = refusal(&abs, &protected) {
            return Err(input(
                out,
                format!(
                    "found {why}, expected a directory of its own for the results (omnipbc never replaces a directory that holds the working directory, the home directory or an input)"
                ),
            ));
        }
        match state(&abs).map_err(|e| input(out, e))? {
            State::Link => {
                return Err(input(
                    out,
                    "found a symbolic link, expected a directory (or a path that does not exist)",
                ))
            }
            State::File => {
                return Err(input(
                    out,
                    "found a file, expected a directory (or a path that does not exist)",
                ))
            }
            _ => {}
        }
        let (parent, name) = match (abs.parent(), abs.file_name()) {
            (Some(p), Some(n)) => (p.to_path_buf(), n.to_string_lossy().into_owned()),
            _ => return Err(input(out, "found no directory name")),
        };
        fs::create_dir_all(&parent).map_err(|e| io_failure(&parent, e))?;
        let shown_name = out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| name.clone());
        let lock = Lock::take(
            &parent.join(format!("{name}.omnipbc-lock")),
            &out.with_file_name(format!("{shown_name}.omnipbc-lock")),
            out,
        )?;
        let dir = OutDir {
            shown: out.to_path_buf(),
            abs,
            force,
            mode,
            _lock: lock,
        };
        dir.check_replaceable(&dir.abs, &dir.shown)?;
        dir.clean_leftovers(&parent, &name);
        Ok(dir)
    }

    /// Exit 2 unless `p` may be written into or replaced under this claim.
    fn check_replaceable(&self, p: &Path, shown: &Path) -> Result<(), Failure> {
        match state(p).map_err(|e| input(shown, e))? {
            State::Absent | State::Empty => Ok(()),
            State::Ours if self.force => Ok(()),
            State::Ours
                if matches!(self.mode, Mode::Resume { resume_file } if p.join(resume_file).is_file()) =>
            {
                Ok(())
            }
            State::Ours => Err(input(
                shown,
                "found a non-empty directory (an earlier omnipbc output), expected a new or empty one (pass --force to replace it)",
            )),
            State::Foreign if self.force => Err(input(
                shown,
                format!(
                    "found a non-empty directory that omnipbc did not write (no {MARKER} file in it), expected an earlier omnipbc output: --force replaces only those; choose another --out"
                ),
            )),
            State::Foreign => Err(input(
                shown,
                "found a non-empty directory, expected a new or empty one (pass --force to replace an earlier omnipbc output)",
            )),
            State::Link => Err(input(shown, "found a symbolic link, expected a directory")),
            State::File => Err(input(shown, "found a file, expected a directory")),
        }
    }

    /// Removes staging and set-aside directories of killed runs on the same DIR: they are
    /// named `DIR.omnipbc-tmp-PID` / `DIR.omnipbc-old-PID` and hold the marker; the lock says
    /// that no live command owns them.
    fn clean_leftovers(&self, parent: &Path, name: &str) {
        let Ok(entries) = fs::read_dir(parent) else {
            return;
        };
        let prefixes = [
            format!("{name}.omnipbc-tmp-"),
            format!("{name}.omnipbc-old-"),
        ];
        for e in entries.flatten() {
            let file_name = e.file_name().to_string_lossy().into_owned();
            let ours = prefixes.iter().any(|p| {
                file_name
                    .strip_prefix(p.as_str())
                    .is_some_and(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
            });
            if ours && state(&e.path()).is_ok_and(|s| s == State::Ours || s == State::Empty) {
                let _ = fs::remove_dir_all(e.path());
            }
        }
    }

    fn sibling(&self, suffix: &str) -> PathBuf {
        let name = self
            .abs
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.abs.with_file_name(format!("{name}{suffix}"))
    }

    fn shown_sibling(&self, suffix: &str) -> PathBuf {
        let name = self
            .shown
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| {
                self.abs
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            });
        self.shown.with_file_name(format!("{name}{suffix}"))
    }

    /// A new, marked staging directory for results placed at the end.
    pub fn staging(&self) -> Result<Staging, Failure> {
        let path = self.sibling(&format!(".omnipbc-tmp-{}", std::process::id()));
        let _ = fs::remove_dir_all(&path);
        fs::create_dir(&path).map_err(|e| io_failure(&path, e))?;
        let staging = Staging {
            path,
            placed: false,
        };
        mark(&staging.path).map_err(|e| io_failure(&staging.path, e))?;
        Ok(staging)
    }

    /// The output directory itself, created and marked, for commands that write into it as
    /// they go ([`Mode::Resume`]): with `--force` an earlier omnipbc output is emptied first.
    pub fn in_place(&self) -> Result<&Path, Failure> {
        if self.force && state(&self.abs).is_ok_and(|s| s == State::Ours) {
            fs::remove_dir_all(&self.abs).map_err(|e| io_failure(&self.shown, e))?;
        }
        fs::create_dir_all(&self.abs).map_err(|e| io_failure(&self.shown, e))?;
        if !self.abs.join(MARKER).is_file() {
            mark(&self.abs).map_err(|e| io_failure(&self.shown, e))?;
        }
        Ok(&self.abs)
    }

    /// Moves the finished `staging` into DIR (see the module's rule 4). On refusal the
    /// results stay in `DIR.results-PID` and the error says so.
    pub fn place(&self, staging: Staging) -> Result<(), Failure> {
        self.place_at(staging, &self.abs, &self.shown).map(|_| ())
    }

    /// Moves the staging directory of a failed run into `DIR.partial` (replacing an earlier
    /// partial output only with `--force`), or, when that is not free, into
    /// `DIR.partial-PID`. Returns where the results are, as shown to the user.
    pub fn place_partial(&self, staging: Staging) -> Result<PathBuf, String> {
        let target = self.sibling(".partial");
        let shown = self.shown_sibling(".partial");
        match state(&target) {
            Ok(State::Absent | State::Empty) => {}
            Ok(State::Ours) if self.force => {}
            _ => {
                let alt = self.sibling(&format!(".partial-{}", std::process::id()));
                let alt_shown = self.shown_sibling(&format!(".partial-{}", std::process::id()));
                return self
                    .place_at(staging, &alt, &alt_shown)
                    .map(|_| alt_shown)
                    .map_err(failure_text);
            }
        }
        self.place_at(staging, &target, &shown)
            .map(|_| shown)
            .map_err(failure_text)
    }

    /// After a complete run: an earlier partial output of the same DIR is stale. It is
    /// removed with `--force` (if omnipbc wrote it); without, a note says it is kept.
    pub fn stale_partial(&self) -> Option<String> {
        let p = self.sibling(".partial");
        let shown = self.shown_sibling(".partial");
        if state(&p).ok()? != State::Ours || !p.join("PARTIAL.txt").is_file() {
            return None;
        }
        if self.force {
            let _ = fs::remove_dir_all(&p);
            None
        } else {
            Some(format!(
                "note: the partial output of an earlier failed run is still in {} (pass --force to remove it with the next run, or delete it)",
                quoted_path(&shown)
            ))
        }
    }

    fn place_at(&self, mut staging: Staging, target: &Path, shown: &Path) -> Result<(), Failure> {
        let keep = |staging: &mut Staging, why: String| -> Failure {
            let kept = self.sibling(&format!(".results-{}", std::process::id()));
            let kept_shown = self.shown_sibling(&format!(".results-{}", std::process::id()));
            match fs::rename(&staging.path, &kept) {
                Ok(()) => {
                    staging.placed = true;
                    Failure::Run(format!(
                        "{why}; the results are in {} instead",
                        quoted_path(&kept_shown)
                    ))
                }
                Err(e) => Failure::Run(format!("{why}; the results could not be kept: {e}")),
            }
        };
        // Set the present target aside, then check what it is: it may have changed since the
        // claim (a user's file written into it during the run).
        let aside = self.sibling(&format!(".omnipbc-old-{}", std::process::id()));
        let set_aside = match fs::symlink_metadata(target) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
            Err(e) => return Err(keep(&mut staging, format!("{}: {e}", shown.display()))),
            Ok(_) => {
                let _ = fs::remove_dir_all(&aside);
                fs::rename(target, &aside).map_err(|e| {
                    keep(
                        &mut staging,
                        format!("{}: cannot replace: {e}", quoted_path(shown)),
                    )
                })?;
                true
            }
        };
        if set_aside {
            if let Err(Failure::Input(why) | Failure::Run(why)) =
                self.check_replaceable(&aside, shown)
            {
                let back = fs::rename(&aside, target);
                let why = match back {
                    Ok(()) => format!("{why} (it changed during the run; left as it is)"),
                    Err(e) => format!(
                        "{why} (it changed during the run; it is now in {}: {e})",
                        aside.display()
                    ),
                };
                return Err(keep(&mut staging, why));
            }
        }
        if let Err(e) = fs::rename(&staging.path, target) {
            if set_aside {
                let _ = fs::rename(&aside, target);
            }
            return Err(keep(
                &mut staging,
                format!(
                    "{}: cannot move the results into place: {e}",
                    quoted_path(shown)
                ),
            ));
        }
        staging.placed = true;
        if set_aside {
            let _ = fs::remove_dir_all(&aside);
        }
        Ok(())
    }
}

fn failure_text(f: Failure) -> String {
    match f {
        Failure::Input(s) | Failure::Run(s) => s,
    }
}

/// Writes the marker into `dir`.
pub fn mark(dir: &Path) -> std::io::Result<()> {
    fs::write(dir.join(MARKER), MARKER_TEXT)
}

/// The lock beside DIR, removed when dropped.
struct Lock {
    path: PathBuf,
    file: File,
}

impl Lock {
    fn take(path: &Path, lock_shown: &Path, shown: &Path) -> Result<Lock, Failure> {
        // The file at `path` may be removed by its holder between our open and our lock: the
        // lock then guards nothing, so check that the locked file is still the one at `path`.
        for _ in 0..100 {
            let mut file = OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(path)
                .map_err(|e| io_failure(path, e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(fs::TryLockError::WouldBlock) => {
                    return Err(input(
                        shown,
                        format!(
                            "found another omnipbc command writing it (the lock {} is held), expected one command at a time per output directory",
                            quoted_path(lock_shown)
                        ),
                    ))
                }
                Err(fs::TryLockError::Error(e)) => return Err(io_failure(path, e)),
            }
            if same_file(&file, path) {
                let _ = file.set_len(0);
                let _ = writeln!(file, "{}", std::process::id());
                return Ok(Lock {
                    path: path.to_path_buf(),
                    file,
                });
            }
        }
        Err(io_failure(path, "could not take the lock"))
    }
}

#[cfg(unix)]
fn same_file(f: &File, p: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (f.metadata(), fs::metadata(p)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &File, p: &Path) -> bool {
    p.exists()
}

impl Drop for Lock {
    fn drop(&mut self) {
        // Remove while still holding the lock; a waiter that opened the old file sees that it
        // is no longer the one at the path and retries.
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A temporary tree stands for `/`: `root/home/user` is the home directory and
    /// `root/home/user/work` the working directory, `root/home/user/work/s.toml` the scenario.
    fn protected(root: &Path) -> Vec<(PathBuf, String)> {
        vec![
            (root.join("home/user/work"), "the working directory".into()),
            (root.join("home/user"), "the home directory".into()),
            (root.join("home/user/work/s.toml"), "the input".into()),
        ]
    }

    #[test]
    fn ancestors_of_the_working_directory_home_and_inputs_are_refused() {
        let root = Path::new("/standing-for-root");
        let p = protected(root);
        for refused in [
            root.to_path_buf(),
            root.join("home"),
            root.join("home/user"),
            root.join("home/user/work"),
        ] {
            assert!(refusal(&refused, &p).is_some(), "{}", refused.display());
        }
        // The real root has no parent: refused whatever the protected paths.
        assert_eq!(
            refusal(Path::new("/"), &[]).as_deref(),
            Some("the root directory")
        );
        for allowed in [
            root.join("home/user/work/out"),
            root.join("home/other"),
            root.join("tmp"),
            root.join("home/user/work/s.toml.d"),
        ] {
            assert_eq!(refusal(&allowed, &p), None, "{}", allowed.display());
        }
    }

    #[test]
    fn dot_and_dot_dot_normalise_to_the_directories_they_name() {
        let cwd = Path::new("/a/b");
        assert_eq!(normalize(&cwd.join(".")), Path::new("/a/b"));
        assert_eq!(normalize(&cwd.join("..")), Path::new("/a"));
        assert_eq!(normalize(&cwd.join("../../..")), Path::new("/"));
        assert_eq!(normalize(&cwd.join("x/../y/./z")), Path::new("/a/b/y/z"));
    }
}
