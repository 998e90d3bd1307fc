//! A fuzzer over malformed logs: truncated rows, random text in fields, NaN, infinities and
//! huge or tiny values, unsorted or repeated time stamps, missing or renamed columns, rows
//! removed (gaps), time stamps scaled far out. Reading and identifying never panics; a log
//! that cannot be used is an error naming the file, the place, what was found and what is
//! expected; an identification that succeeds reports finite numbers only.

use omnipbc_sim::identify::log::Log;
use omnipbc_sim::identify::{identify, Options};
use omnipbc_sim::scenario::Scenario;
use proptest::prelude::*;
use std::sync::OnceLock;

const ROBOT: &str = include_str!("../../../../../scenarios/paper-experiment.toml");

fn robot() -> &'static Scenario {
    static S: OnceLock<Scenario> = OnceLock::new();
    S.get_or_init(|| Scenario::parse(ROBOT, "robot.toml").expect("valid robot").0)
}

/// A good log of 200 rows at 10 ms from the closed-form response of eq. (5) under held
/// voltages: 100 rows of translation along x (`u = a [-1, -1, 2]`: no torque; at rest for the
/// last 40), then 100 of rotation (`u = b [1, 1, 1]`: no force), each axis `M v' + D v = F`:
/// `v(h) = F/D + (v0 - F/D) e^(-h/T)`, `s(h) = s0 + F/D h + (v0 - F/D) T (1 - e^(-h/T))`.
fn good_log() -> String {
    let m = robot().model;
    let (md, dd, l0) = (m.mass_diag(), m.damping_diag(), m.l0());
    let h = 0.01;
    let (mut x, mut vx, mut th, mut w) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let step = |s: &mut f64, v: &mut f64, f: f64, mm: f64, d: f64| {
        let (tc, vs) = (mm / d, f / d);
        let e = (-h / tc).exp();
        *s += vs * h + (*v - vs) * tc * (1.0 - e);
        *v = vs + (*v - vs) * e;
    };
    let mut out = String::from("t,u1,u2,u3,x,y,theta\n");
    for k in 0..200usize {
        // The translation rests from row 60 on, so that it has stopped (to e^-18) when the
        // rotation starts.
        let level = if (60..100).contains(&k) {
            0.0
        } else {
            [0.0, 2.0, 1.0, 3.0, 0.5][(k / 13) % 5]
        };
        let u = if k < 100 {
            [-level, -level, 2.0 * level]
        } else {
            [level; 3]
        };
        out.push_str(&format!(
            "{},{},{},{},{x},0,{th}\n",
            k as f64 * h,
            u[0],
            u[1],
            u[2]
        ));
        if k < 100 {
            step(&mut x, &mut vx, 3.0 * level, md.x, dd.x);
        } else {
            step(&mut th, &mut w, 3.0 * l0 * level, md.z, dd.z);
        }
    }
    out
}

const ODD: &[&str] = &[
    "NaN", "nan", "inf", "-inf", "1e308", "-1e308", "1e300", "5e-324", "1e20", "-0", "0x10", "1,5",
    "", " ", "\"3\"", "1e", "--1", "∞", "١",
];

/// One mutation: `(kind, a, b, text)`, `a` and `b` positions, `text` random characters.
fn mutate(log: &str, m: &(u8, usize, usize, String)) -> String {
    let (kind, a, b, text) = (m.0, m.1, m.2, &m.3);
    let mut lines: Vec<String> = log.lines().map(str::to_string).collect();
    let n = lines.len();
    let row = 1 + a % (n - 1).max(1);
    let set_field = |line: &str, col: usize, v: &str| -> String {
        let mut f: Vec<&str> = line.split(',').collect();
        let i = col % f.len();
        f[i] = v;
        f.join(",")
    };
    match kind % 10 {
        // A row cut short.
        0 => {
            let l = &lines[row];
            let cut = b % (l.len() + 1);
            lines[row] = l.chars().take(cut).collect();
        }
        // Random text in a field.
        1 => lines[row] = set_field(&lines[row], b, text),
        // An odd number in a field.
        2 => lines[row] = set_field(&lines[row], b, ODD[b % ODD.len()]),
        // Two rows swapped (unsorted t), or a row repeated.
        3 => {
            let other = 1 + b % (n - 1).max(1);
            lines.swap(row, other);
        }
        4 => {
            let l = lines[row].clone();
            lines.insert(row, l);
        }
        // A header column removed, renamed or repeated.
        5 => {
            let mut h: Vec<String> = lines[0].split(',').map(str::to_string).collect();
            let i = b % h.len();
            match a % 3 {
                0 => {
                    h.remove(i);
                }
                1 => h[i] = text.clone(),
                _ => {
                    let d = h[i].clone();
                    h.push(d);
                }
            }
            lines[0] = h.join(",");
        }
        // Rows removed: a gap, or too few rows left.
        6 => {
            let end = (row + b % n).min(n);
            lines.drain(row..end);
        }
        // Time stamps scaled far out (huge, or tiny).
        7 => {
            let scale = [1e300, 1e-300, 1e15, -1.0][b % 4];
            for l in lines.iter_mut().skip(1) {
                let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
                if let Some(t) = f.first().and_then(|t| t.parse::<f64>().ok()) {
                    f[0] = format!("{}", t * scale);
                }
                *l = f.join(",");
            }
        }
        // One column of every row set to a huge value.
        8 => {
            let v = ["1e300", "-1e300", "1e150", "1e30"][a % 4];
            for l in lines.iter_mut().skip(1) {
                *l = set_field(l, b, v);
            }
        }
        // Random text as a whole line.
        _ => lines[row] = text.clone(),
    }
    lines.join("\n") + "\n"
}

/// `FILE: PLACE: found FOUND, expected EXPECTED`.
fn clear(msg: &str) -> bool {
    msg.starts_with("log.csv: ") && msg.contains(": found ") && msg.contains(", expected ")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn malformed_logs_give_clear_errors_or_finite_results(
        muts in prop::collection::vec(
            (any::<u8>(), any::<usize>(), any::<usize>(), "\\PC{0,12}"),
            1..4,
        ),
        partial in any::<bool>(),
        coulomb in any::<bool>(),
    ) {
        let text = muts.iter().fold(good_log(), |t, m| mutate(&t, m));
        match Log::parse(&text, "log.csv") {
            Err(e) => prop_assert!(clear(&e.to_string()), "{e}"),
            Ok(log) => {
                let opts = Options { partial, coulomb, ..Options::default() };
                match identify(&log, robot(), ROBOT, "log.csv", &opts) {
                    Err(e) => prop_assert!(clear(&e.to_string()), "{e}"),
                    Ok(id) => {
                        for e in &id.estimates {
                            for v in [e.value, e.std_error].into_iter().flatten() {
                                prop_assert!(v.is_finite(), "{}: {v}", e.name);
                            }
                        }
                        for d in &id.table1 {
                            prop_assert!(d.in_scenario.is_finite(), "{}", d.key);
                        }
                    }
                }
            }
        }
    }
}

/// The unmutated log identifies both groups (so the fuzzer starts from a usable log).
#[test]
fn the_fuzzers_good_log_identifies_both_groups() {
    let log = Log::parse(&good_log(), "log.csv").expect("parses");
    let id = identify(&log, robot(), ROBOT, "log.csv", &Options::default()).expect("identifies");
    let (md, dd) = (robot().model.mass_diag(), robot().model.damping_diag());
    for (e, tr) in id.estimates.iter().zip([md.x, dd.x, md.z, dd.z]) {
        let v = e.value.expect("identified");
        assert!((v / tr - 1.0).abs() < 1e-3, "{}: {v} vs {tr}", e.name);
    }
}
