//! Fuzzing the scenario loader and `omnipbc run` with a seeded mutator over valid files
//! (scenarios/*.toml, tests/seeds/*.toml, tests/corpus/*.toml): delete, duplicate, swap and
//! insert lines, flip characters, change numbers to NaN / infinite / negative / huge, drop
//! keys, swap kinds, truncate. No input may panic; every rejection must name the file and say
//! what was found and what is expected; the binary must leave nothing behind on exit 2.
//!
//! `OMNIPBC_FUZZ_CASES` (default 20 000) inputs for the loader, `OMNIPBC_FUZZ_RUNS` (default
//! 200) for the binary, `OMNIPBC_FUZZ_SEED` (default 6) to vary them. The full run:
//! `OMNIPBC_FUZZ_CASES=100000 OMNIPBC_FUZZ_RUNS=1000 cargo test -p omnipbc-cli --test it fuzz:: -- --nocapture`.
//! Files in tests/corpus/ start with `# expect: KEY` and are regression tests.

use crate::common;

use common::{listing, run_text, scenarios_dir, stderr, Rng};
use omnipbc_sim::checks;
use omnipbc_sim::scenario::{Integrator, Scenario};
use std::path::{Path, PathBuf};

/// xorshift64* (Vigna): small, seedable, the same sequence everywhere.
const NUMBERS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "-1.0",
    "0",
    "0.0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "1e15",
    "1e9",
    "99999999999999999999",
    "1e400",
    "0.5",
    "3",
    "-3",
    "1e-9",
    "0.0001",
    "2.5",
    "\"x\"",
    "[]",
    "[1.0]",
    "[1.0, 2.0, 3.0, 4.0]",
    "true",
    "{}",
];

const LINES: &[&str] = &[
    "kd = [1.0, 1.0, 1.0]",
    "kd = [-1.0, 0.0, 1.0]",
    "contact_radius = 0.2",
    "back_emf_constant = 0.03",
    "speed_constant = 300.0",
    "voltage_limit = 5.0",
    "voltage_limit = 1e-3",
    "smoothing = 0.5",
    "rtol = 1e-6",
    "atol = 1e-300",
    "max_step = 0.1",
    "size = 1.0",
    "value = 1.0",
    "radius = 2.0",
    "period = 0.01",
    "switch_angle = 3.14",
    "contact_phase = [0.0, 0.0, 0.0]",
    "contact = \"switched\"",
    "model = \"wheels\"",
    "[plant]",
    "[initial]",
    "[metrics]",
    "[robot.motor]",
    "[trajectory.heading]",
    "[[metrics]]",
    "windows = [[0.0, 0.5]]",
    "windows = []",
    "sample_time = 0.0",
    "sample_time = 0.002",
    "sample_time = 0.25",
    "step = 0.0005",
    "step = 0.01",
    "integrator = \"dopri5\"",
    "integrator = \"rk4\"",
    "pose = [0.0, 0.0, 0.0]",
    "pose = [1e3, 0.0, 0.0]",
    "velocity = [1.0, 0.0, 0.0]",
    "velocity = [0.5, 0.5]",
    "start = [0.0, 0.0]",
    "start = 1.0",
    "center = [1.0, 1.0]",
    "kind = \"pd-plus\"",
    "kind = \"line\"",
    "kind = \"hold\"",
    "kind = \"lemniscate\"",
    "kind = \"constant\"",
    "kind = \"ramp\"",
    "name = \"\"",
    "duration = 1e7",
    "kp = [1e6, 1e6, 1e6]",
    "kp = [1e-12, 1e-12, 1e-12]",
    "mass = 1e-300",
    "gear_ratio = 1e160",
    "=",
    "[",
    "\"",
    "a.b.c = 1",
];

const KINDS: &[&str] = &[
    "circle",
    "lemniscate",
    "line",
    "hold",
    "ramp",
    "constant",
    "passivity",
    "pd-plus",
    "nominal",
    "wheels",
    "rk4",
    "dopri5",
    "held-gauss",
    "average",
    "switched",
    "",
    "CIRCLE",
];

const CHARS: &[char] = &[
    '[', ']', '{', '}', '"', '\'', '=', '.', ',', '#', '-', '+', '_', ' ', '\n', '\t', '0', '1',
    '9', 'e', 'E', 'a', 'z', '\\', 'é', '\u{0}', '∞',
];

/// The byte spans of the numbers in `line`.
fn number_spans(line: &str) -> Vec<(usize, usize)> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        if starts && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let s = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit()
                    || b[i] == b'.'
                    || b[i] == b'e'
                    || (b[i] == b'-' && b[i - 1] == b'e'))
            {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// One random edit of `lines`.
fn mutate(rng: &mut Rng, lines: &mut Vec<String>) {
    if lines.is_empty() {
        lines.push(rng.pick(LINES).to_string());
        return;
    }
    let n = lines.len();
    let i = rng.below(n);
    match rng.below(10) {
        0 => {
            lines.remove(i);
        }
        1 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        2 => {
            let mut chars: Vec<char> = lines[i].chars().collect();
            let c = CHARS[rng.below(CHARS.len())];
            if chars.is_empty() {
                chars.push(c);
            } else {
                let j = rng.below(chars.len());
                chars[j] = c;
            }
            lines[i] = chars.into_iter().collect();
        }
        3 | 4 => {
            // A number somewhere in the file, changed.
            let with_numbers: Vec<usize> = (0..n)
                .filter(|&k| !number_spans(&lines[k]).is_empty())
                .collect();
            if let Some(&k) = with_numbers.get(rng.below(with_numbers.len())) {
                let spans = number_spans(&lines[k]);
                let (s, e) = spans[rng.below(spans.len())];
                let new = rng.pick(NUMBERS);
                lines[k].replace_range(s..e, new);
            }
        }
        5 => {
            let j = rng.below(n);
            lines.swap(i, j);
        }
        6 => {
            let l = rng.pick(LINES).to_string();
            lines.insert(i, l);
        }
        7 => {
            // Another kind (or model, integrator, contact).
            let with_kind: Vec<usize> = (0..n)
                .filter(|&k| {
                    let t = lines[k].trim_start();
                    ["kind", "model", "integrator", "contact "]
                        .iter()
                        .any(|p| t.starts_with(p))
                })
                .collect();
            if let Some(&k) = with_kind.get(rng.below(with_kind.len())) {
                let key = lines[k]
                    .split('=')
                    .next()
                    .unwrap_or("kind")
                    .trim()
                    .to_string();
                lines[k] = format!("{key} = \"{}\"", rng.pick(KINDS));
            }
        }
        8 => {
            // Truncate the file inside line i.
            lines.truncate(i + 1);
            let chars: Vec<char> = lines[i].chars().collect();
            let cut = rng.below(chars.len() + 1);
            lines[i] = chars[..cut].iter().collect();
        }
        _ => {
            // A key of another table (or a misspelt one).
            if let Some((_, value)) = lines[i].clone().split_once('=') {
                let other = rng.pick(LINES);
                let key = other.split('=').next().unwrap_or("x").trim();
                lines[i] = format!("{key} ={value}");
            }
        }
    }
}

fn env_count(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn tests_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests")
}

/// The valid files the mutator starts from.
fn seeds() -> Vec<String> {
    let mut files = toml_files(&scenarios_dir());
    files.extend(toml_files(&tests_dir().join("seeds")));
    let v: Vec<String> = files
        .iter()
        .map(|p| std::fs::read_to_string(p).expect("seed"))
        .collect();
    assert!(v.len() >= 4, "seeds: {files:?}");
    for (t, p) in v.iter().zip(&files) {
        // A `file` trajectory's CSV is beside its scenario (mutants run elsewhere and are
        // refused for the missing file, which the fuzzers accept as a clear error).
        assert!(
            Scenario::parse_in(t, "seed.toml", p.parent()).is_ok(),
            "{}: a seed must be valid",
            p.display()
        );
    }
    v
}

/// Plausible values, so that more mutants load and run (and some diverge).
const MILD: &[&str] = &[
    "0.5", "2.0", "5.0", "1e3", "1e5", "0.001", "0.02", "0.1", "1e-6",
];

/// Input `i` of a fuzz run: a seed with one to three edits; `mild` inputs only change
/// numbers to plausible values or swap kinds.
fn generate(seeds: &[String], seed: u64, i: usize, mild: bool) -> String {
    let mut rng = Rng::new(seed ^ (i as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    let mut lines: Vec<String> = seeds[rng.below(seeds.len())]
        .lines()
        .map(str::to_string)
        .collect();
    for _ in 0..1 + rng.below(3) {
        if mild {
            mutate_mild(&mut rng, &mut lines);
        } else {
            mutate(&mut rng, &mut lines);
        }
    }
    lines.join("\n") + "\n"
}

fn mutate_mild(rng: &mut Rng, lines: &mut [String]) {
    let with_numbers: Vec<usize> = (0..lines.len())
        .filter(|&k| !number_spans(&lines[k]).is_empty() && !lines[k].starts_with("duration"))
        .collect();
    if let Some(&k) = with_numbers.get(rng.below(with_numbers.len())) {
        let spans = number_spans(&lines[k]);
        let (s, e) = spans[rng.below(spans.len())];
        let new = rng.pick(MILD);
        lines[k].replace_range(s..e, new);
    }
}

#[test]
fn loader_never_panics_and_every_rejection_says_found_and_expected() {
    let cases = env_count("OMNIPBC_FUZZ_CASES", 20_000);
    let seed = env_count("OMNIPBC_FUZZ_SEED", 6) as u64;
    let seeds = seeds();
    let (mut accepted, mut rejected) = (0usize, 0usize);
    let mut panics = Vec::new();
    let mut bad_messages = Vec::new();
    let mut by_key = std::collections::BTreeMap::new();
    for i in 0..cases {
        let text = generate(&seeds, seed, i, i % 4 == 3);
        match std::panic::catch_unwind(|| Scenario::parse(&text, "fuzz.toml")) {
            Err(_) => panics.push((i, text)),
            Ok(Ok(_)) => accepted += 1,
            Ok(Err(e)) => {
                rejected += 1;
                let table = e.key().split(['.', '[']).next().unwrap_or("").to_string();
                *by_key.entry(table).or_insert(0usize) += 1;
                let msg = e.to_string();
                if !(msg.starts_with("fuzz.toml: ")
                    && msg.contains("found ")
                    && msg.contains(", expected ")
                    && !e.key().is_empty())
                {
                    bad_messages.push((i, msg));
                }
            }
        }
    }
    eprintln!(
        "fuzz loader: {cases} inputs (seed {seed}), {accepted} accepted, {rejected} rejected, {} panics, {} unclear messages",
        panics.len(),
        bad_messages.len()
    );
    let mut top: Vec<(usize, String)> = by_key.iter().map(|(k, n)| (*n, k.clone())).collect();
    top.sort_by(|a, b| b.cmp(a));
    eprintln!(
        "fuzz loader: {} distinct first key segments rejected; most often {:?}",
        top.len(),
        &top[..top.len().min(8)]
    );
    if let Some((i, text)) = panics.first() {
        panic!(
            "{} panics; first: input {i} (OMNIPBC_FUZZ_SEED={seed}):\n{text}",
            panics.len()
        );
    }
    assert!(
        bad_messages.is_empty(),
        "messages without file/found/expected: {:?}",
        &bad_messages[..bad_messages.len().min(5)]
    );
    // The mutator reaches both sides.
    assert!(
        accepted * 50 > cases && rejected * 5 > cases,
        "{accepted} / {rejected}"
    );
}

/// Seeds shortened to half a second, so that the binary runs stay short.
fn short_seeds() -> Vec<String> {
    seeds()
        .iter()
        .map(|t| {
            t.lines()
                .map(|l| {
                    if l.starts_with("duration = ") {
                        "duration = 0.5".to_string()
                    } else if l.starts_with("windows = ") {
                        "windows = [[0.0, 0.2], [0.2, 0.5]]".to_string()
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
                + "\n"
        })
        .collect()
}

#[test]
fn binary_on_mutated_scenarios_exits_0_1_or_2_and_leaves_nothing_behind_on_error() {
    let runs = env_count("OMNIPBC_FUZZ_RUNS", 200);
    let seed = env_count("OMNIPBC_FUZZ_SEED", 6) as u64 + 1;
    let seeds = short_seeds();
    let mut counts = [0usize; 3];
    let mut skipped = 0;
    for i in 0..runs {
        let text = generate(&seeds, seed, i, i % 2 == 1);
        let parsed = Scenario::parse(&text, "s.toml");
        if let Ok((s, _)) = &parsed {
            // Only short runs here (the size limits themselves are tested in errors.rs).
            let row = s.controller.timing.row_interval();
            let steps = match s.plant.integrator {
                Integrator::Rk4 { step } | Integrator::HeldGauss { step } => s.duration / step,
                Integrator::Dopri5 { max_step, .. } => {
                    // The steps Dormand-Prince's stability alone forces (checks.rs).
                    let model = omnipbc_core::Model::new(s.robot).expect("validated");
                    // No known pole (a kind without a linear equivalent): max_step only.
                    let pole = checks::fastest_integrated_pole(s, &model).map_or(0.0, |p| p.1);
                    s.duration / max_step.min(checks::DOPRI5_STABILITY_LIMIT / pole)
                }
            };
            if s.duration / row > 20_000.0 || steps > 1e6 {
                skipped += 1;
                continue;
            }
        }
        let tmp = tempfile::tempdir().expect("tempdir");
        // Every tenth run also draws the plots.
        let extra: &[&str] = if i % 10 == 0 { &[] } else { &["--no-plots"] };
        let o = if extra.is_empty() {
            let file = tmp.path().join("s.toml");
            std::fs::write(&file, &text).expect("write");
            std::process::Command::new(common::BIN)
                .arg("run")
                .arg(&file)
                .arg("--out")
                .arg(tmp.path().join("out"))
                .output()
                .expect("run")
        } else {
            run_text(tmp.path(), &text, &[])
        };
        let left = listing(tmp.path());
        let code = o.status.code();
        let ctx = format!(
            "run {i} (OMNIPBC_FUZZ_SEED={}): exit {code:?}, left {left:?}\n{}\n{text}",
            seed - 1,
            stderr(&o)
        );
        match (&parsed, code) {
            (Err(_), Some(2)) => {
                assert_eq!(left, ["s.toml"], "{ctx}");
                counts[2] += 1;
            }
            (Ok(_), Some(0)) => {
                assert_eq!(left, ["out", "s.toml"], "{ctx}");
                let m = std::fs::read_to_string(tmp.path().join("out/metrics.json"))
                    .expect("metrics.json");
                assert!(m.contains("\"complete\": true"), "{ctx}");
                counts[0] += 1;
            }
            (Ok(_), Some(1)) => {
                assert_eq!(left, ["out.partial", "s.toml"], "{ctx}");
                assert!(
                    tmp.path().join("out.partial/PARTIAL.txt").is_file(),
                    "{ctx}"
                );
                assert!(stderr(&o).contains("the run failed at t = "), "{ctx}");
                counts[1] += 1;
            }
            _ => panic!("unexpected outcome: {ctx}"),
        }
    }
    eprintln!(
        "fuzz binary: {runs} inputs, {} exit 0, {} exit 1, {} exit 2, {skipped} skipped as long runs",
        counts[0], counts[1], counts[2]
    );
}

#[test]
fn corpus_cases_are_rejected_with_their_key() {
    let files = toml_files(&tests_dir().join("corpus"));
    assert!(files.len() >= 10, "corpus: {files:?}");
    for f in files {
        let text = std::fs::read_to_string(&f).expect("corpus file");
        let key = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: first line must be `# expect: KEY`", f.display()))
            .trim()
            .to_string();
        let r = std::panic::catch_unwind(|| Scenario::parse(&text, "c.toml"));
        match r {
            Err(_) => panic!("{}: panics", f.display()),
            Ok(Ok(_)) => panic!("{}: accepted, expected an error at {key}", f.display()),
            Ok(Err(e)) => assert_eq!(e.key(), key, "{}: {e}", f.display()),
        }
        let tmp = tempfile::tempdir().expect("tempdir");
        let o = run_text(tmp.path(), &text, &[]);
        assert_eq!(o.status.code(), Some(2), "{}", f.display());
        assert!(
            stderr(&o).contains(&format!(": {key}: found ")),
            "{}",
            stderr(&o)
        );
        assert_eq!(listing(tmp.path()), ["s.toml"]);
    }
}
