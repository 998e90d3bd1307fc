//! Identification of simulator logs from known robots: the truth is the robot the log was
//! simulated from (its eq. (5) coefficients from `Model`), never the estimator.

use omnipbc_sim::identify::excite::{self, Design};
use omnipbc_sim::identify::{identify, Options};
use omnipbc_sim::scenario::Scenario;

/// `text` without the table `[name]` (its header and keys, up to the next table).
fn drop_table(text: &str, name: &str) -> String {
    let mut skip = false;
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with('[') {
            skip = line.trim() == format!("[{name}]");
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// `text` with each line whose key is in `keys` replaced by `key = value` (dropped when the
/// value is empty).
fn with_keys(text: &str, keys: &[(&str, String)]) -> String {
    text.lines()
        .filter_map(|l| {
            let key = l.split(" =").next().unwrap_or("").trim();
            match keys.iter().find(|(k, _)| *k == key) {
                Some((_, v)) if v.is_empty() => None,
                Some((k, v)) => Some(format!("{k} = {v}")),
                None => Some(l.to_string()),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The paper's robot (Table 1, `scenarios/paper-experiment.toml` without its friction,
/// backlash and driver) on the per-wheel plant with the contact radius at its mean (eq. 5
/// exactly), its pose from Euler odometry of quantised, jittered encoders.
fn paper_robot(counts: u32, noise_counts: f64, seed: u64) -> String {
    let text = include_str!("../../../../../scenarios/paper-experiment.toml");
    let text = ["plant.friction", "plant.backlash", "driver"]
        .iter()
        .fold(text.to_string(), |t, name| drop_table(&t, name));
    with_keys(
        &text,
        &[
            ("name", "\"paper-robot\"".into()),
            ("contact", "\"average\"".into()),
            ("switch_angle", String::new()),
            ("contact_phase", String::new()),
            ("counts_per_revolution", counts.to_string()),
            ("noise_counts", noise_counts.to_string()),
            ("seed", seed.to_string()),
        ],
    )
}

/// A robot far from the paper's: 4 kg, a 19:1 gear, 12 V, its inertia dominated by the body
/// rather than the rotors (translation pole 7 1/s against the paper's 44 1/s).
fn small_robot(counts: u32, noise_counts: f64, seed: u64) -> String {
    let keys: Vec<(&str, String)> = [
        ("name", "\"small-robot\""),
        ("mass", "4.0"),
        ("inertia", "0.05"),
        ("wheel_radius", "0.03"),
        ("contact_radius_inner", "0.1"),
        ("contact_radius_outer", "0.1"),
        ("rotor_inertia", "1.0e-6"),
        ("viscous_friction", "1.0e-6"),
        ("torque_constant", "0.01"),
        ("speed_constant", "900.0"),
        ("armature_resistance", "2.0"),
        ("gear_ratio", "19.0"),
        ("voltage_limit", "12.0"),
    ]
    .iter()
    .map(|(k, v)| (*k, v.to_string()))
    .collect();
    with_keys(&paper_robot(counts, noise_counts, seed), &keys)
}

fn load(text: &str) -> Scenario {
    Scenario::parse(text, "robot.toml").expect("valid robot").0
}

/// The truth: eq. (5)'s coefficients of the robot the log was simulated from.
fn truth(s: &Scenario) -> [f64; 4] {
    let (md, dd) = (s.model.mass_diag(), s.model.damping_diag());
    [md.x, dd.x, md.z, dd.z]
}

/// One simulated experiment identified: (estimate, standard error, white standard error) per
/// parameter, and the held-out fit.
type Once = (
    [(f64, f64, f64, [f64; 2]); 4],
    [Option<f64>; 3],
    Scenario,
    String,
);

fn run_once(text: &str) -> Once {
    run_signal(text, excite::Signal::Steps)
}

/// [`run_once`] with the experiment's estimation part driven by `signal`.
fn run_signal(text: &str, signal: excite::Signal) -> Once {
    let s = load(text);
    let d = Design {
        signal,
        ..Design::default()
    };
    let e = excite::design(&s, &d);
    let log = excite::simulate(&s, &e).expect("simulates");
    let id = identify(&log, &s, text, "log.csv", &Options::default()).expect("identifies");
    let est = core::array::from_fn(|j| {
        let e = &id.estimates[j];
        (
            e.value.expect("identified"),
            e.std_error.expect("identified"),
            e.std_error_white.expect("identified"),
            e.ci95.expect("identified"),
        )
    });
    (est, id.fit_percent, s, id.scenario_toml)
}

/// A coarse encoder: 16 lines, no quadrature (the noise then dominates the estimator's own
/// bias floor, see docs/identify.md), edge jitter 0.3 count.
const COARSE: (u32, f64) = (16, 0.3);

#[test]
fn paper_and_small_robots_are_identified_within_their_intervals() {
    for robot in [paper_robot, small_robot] {
        for seed in 1..=2 {
            let text = robot(COARSE.0, COARSE.1, seed);
            let (est, fit, s, _) = run_once(&text);
            for ((v, se, _, _), tr) in est.iter().zip(truth(&s)) {
                // |z| < 4: a fixed-seed check of the scale of the intervals (coverage is
                // measured over 100 seeds in `interval_coverage_over_100_seeds`).
                assert!(
                    ((v - tr) / se).abs() < 4.0,
                    "{}: {v} vs {tr} (se {se})",
                    s.name
                );
                assert!(((v - tr) / tr).abs() < 0.01, "{}: {v} vs {tr}", s.name);
            }
            for f in fit {
                // The measured velocities are count differences: at 304 counts per wheel turn
                // (small robot) their noise alone keeps the fit below 100 %.
                assert!(f.expect("moves") > 90.0, "{}: fit {fit:?}", s.name);
            }
        }
    }
}

/// The identified scenario, run open loop on the validation voltages, follows the true robot:
/// the largest pose difference over the whole experiment (35 s and 48 s) stays below 1 mm and
/// 1 mrad (measured: 3.7 um and 12 urad for the paper robot, 0.12 mm and 0.26 mrad for the small one).
#[test]
fn the_identified_scenario_reproduces_the_true_trajectory() {
    use omnipbc_sim::identify::excite::Playback;
    for robot in [paper_robot, small_robot] {
        let text = robot(COARSE.0, COARSE.1, 7);
        let (_, _, truth_s, identified) = run_once(&text);
        let id_s = load(&identified);
        let e = excite::design(&truth_s, &Design::default());
        let traj = |s: &Scenario| {
            let mut sc = s.clone();
            sc.duration = e.duration;
            let mut play = Playback {
                sample_time: e.sample_time,
                u: e.u.clone(),
            };
            omnipbc_sim::report::simulate_with(&sc, &mut play).0
        };
        let (a, b) = (traj(&truth_s), traj(&id_s));
        assert_eq!(a.len(), b.len());
        let mut worst = (0.0f64, 0.0f64);
        for (ra, rb) in a.iter().zip(&b) {
            let d = ra.q - rb.q;
            worst.0 = worst.0.max(d.xy().norm());
            worst.1 = worst.1.max(d.z.abs());
        }
        eprintln!(
            "{}: worst position {} m, heading {} rad",
            truth_s.name, worst.0, worst.1
        );
        assert!(
            worst.0 < 1e-3 && worst.1 < 1e-3,
            "{}: {worst:?}",
            truth_s.name
        );
    }
}

/// `text` with the encoders' start within a count drawn from `seed` (a golden-ratio sequence,
/// uniform on [0, 1)): an encoder's position against its edges at power-up.
fn with_encoder_phase(text: &str, seed: u64) -> String {
    let phase: Vec<String> = (0..3u64)
        .map(|i| {
            format!(
                "{}",
                ((3 * seed + i) as f64 * 0.618_033_988_749_895).fract()
            )
        })
        .collect();
    text.replace(
        "[measurement.encoder]\n",
        &format!("[measurement.encoder]\nphase = [{}]\n", phase.join(", ")),
    )
}

/// The coverage of the 95 % intervals over 100 experiments, for both robots, at the coarse
/// encoder and at the paper's (500 lines, quadrature, 0.1 count jitter), with the default
/// steps and with the PRBS; the figures in docs/identify.md. Each experiment has its own
/// edge-jitter seed and its own encoder phase (with 0.1 count of jitter the quantisation error
/// is nearly a fixed function of the path, so the seeds alone would repeat one realisation of
/// it). Every interval must cover the truth in at least 90 % of the experiments, except the
/// steps' `M33`, whose coverage is about 0.90 (0.89 to 0.92 over 100 and 200 experiments,
/// docs/identify.md) and is held to 0.85 here. Slow in a debug build:
/// `cargo test --release -p omnipbc-sim --test it identify::interval_coverage -- --ignored --nocapture`
/// (`OMNIPBC_COVERAGE_SEEDS=N` for more than 100 experiments per case: a coverage of 0.9 is
/// known to +-0.03 from 100; `OMNIPBC_COVERAGE_ONLY=steps-paper-16,prbs-small-500` for some
/// cases only).
#[test]
#[ignore]
fn interval_coverage_over_100_seeds() {
    use excite::Signal;
    let names = ["M11", "D11", "M33", "D33"];
    let seeds: u64 = std::env::var("OMNIPBC_COVERAGE_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n >= 100)
        .unwrap_or(100);
    let only = std::env::var("OMNIPBC_COVERAGE_ONLY").unwrap_or_default();
    type Robot = fn(u32, f64, u64) -> String;
    let mut cases: Vec<(String, Signal, (u32, f64), Robot)> = Vec::new();
    for (sig_name, signal) in [("steps", Signal::Steps), ("prbs", Signal::Prbs)] {
        for encoder in [COARSE, (500, 0.1)] {
            for (label, robot) in [("paper", paper_robot as Robot), ("small", small_robot)] {
                let case = format!("{sig_name}-{label}-{}", encoder.0);
                if only.is_empty() || only.split(',').any(|c| c == case) {
                    cases.push((case, signal, encoder, robot));
                }
            }
        }
    }
    // One thread per case (they are independent); each prints its lines when it ends.
    let failures: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(case, signal, encoder, robot)| {
                scope.spawn(move || {
                    let mut hits = [0usize; 4];
                    let mut hits_white = [0usize; 4];
                    let mut hits_normal = [0usize; 4];
                    let mut z: [Vec<f64>; 4] = Default::default();
                    for seed in 1..=seeds {
                        let text = with_encoder_phase(&robot(encoder.0, encoder.1, seed), seed);
                        let (est, _, s, _) = run_signal(&text, *signal);
                        for (j, ((v, se, sew, ci), tr)) in est.iter().zip(truth(&s)).enumerate() {
                            hits[j] += usize::from(ci[0] <= tr && tr <= ci[1]);
                            hits_normal[j] += usize::from((v - tr).abs() <= 1.96 * se);
                            hits_white[j] += usize::from((v - tr).abs() <= 1.96 * sew);
                            z[j].push((v - tr) / se);
                        }
                    }
                    let mut lines = String::new();
                    let mut failed = Vec::new();
                    for j in 0..4 {
                        let c = hits[j] as f64 / seeds as f64;
                        let n = z[j].len() as f64;
                        let mean = z[j].iter().sum::<f64>() / n;
                        let sd = (z[j].iter().map(|v| (v - mean).powi(2)).sum::<f64>()
                            / (n - 1.0))
                            .sqrt();
                        lines.push_str(&format!(
                            "{case}: {} coverage {c:.2} (normal quantile {:.2}, white intervals {:.2}); (estimate - truth) / std_error: mean {mean:.2}, standard deviation {sd:.2}\n",
                            names[j],
                            hits_normal[j] as f64 / seeds as f64,
                            hits_white[j] as f64 / seeds as f64
                        ));
                        let floor = if *signal == Signal::Steps && names[j] == "M33" {
                            0.85
                        } else {
                            0.90
                        };
                        if c < floor {
                            failed.push(format!("{case} {}: {c} < {floor}", names[j]));
                        }
                    }
                    eprint!("{lines}");
                    failed
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a case panicked"))
            .collect()
    });
    assert!(failures.is_empty(), "{failures:?}");
}

/// Wheel angles map to the body path through `v = B_0^T V`: a pure translation `d` along x
/// turns the wheels by `[-d/2, -d/2, d] / r`, a rotation `a` each by `L_0 a / r`.
#[test]
fn wheel_angles_give_the_body_path() {
    let s = load(&paper_robot(500, 0.0, 1));
    let (r, l0) = (s.robot.wheel_radius(), s.model.l0());
    let (d, a) = (0.3, 0.7);
    let log = omnipbc_sim::identify::log::Log {
        t: vec![0.0, 1.0, 2.0],
        u: vec![[0.0; 3]; 3],
        motion: omnipbc_sim::identify::log::Motion::WheelAngles(vec![
            [0.0; 3],
            [-d / 2.0 / r, -d / 2.0 / r, d / r],
            [
                -d / 2.0 / r + l0 * a / r,
                -d / 2.0 / r + l0 * a / r,
                d / r + l0 * a / r,
            ],
        ]),
        lines: vec![2, 3, 4],
    };
    let path = omnipbc_sim::identify::body_path(
        &log,
        &s.model,
        omnipbc_sim::identify::PoseHeading::Midpoint,
    );
    assert!(
        (path[1] - nalgebra::Vector3::new(d, 0.0, 0.0)).norm() < 1e-12,
        "{}",
        path[1]
    );
    assert!(
        (path[2] - nalgebra::Vector3::new(d, 0.0, a)).norm() < 1e-12,
        "{}",
        path[2]
    );
}

/// A pose from Euler odometry, `q_k = q_k-1 + R(theta_k-1) ds_k`, turned back into body
/// increments: with the previous heading exactly `ds_k`; with the midpoint heading `ds_k`
/// rotated by `-dtheta_k / 2` (the error an odometry log would leave in a PRBS experiment,
/// where the robot turns while it translates).
#[test]
fn euler_odometry_is_inverted_with_the_previous_heading() {
    use omnipbc_sim::identify::{body_path, log, PoseHeading};
    let s = load(&paper_robot(500, 0.0, 1));
    let steps = [
        [0.02, -0.01, 0.3],
        [-0.015, 0.025, -0.2],
        [0.01, 0.01, 0.25],
    ];
    let mut q: Vec<[f64; 3]> = vec![[0.1, -0.2, 0.4]];
    for ds in &steps {
        let p = *q.last().expect("a pose");
        let (sn, cs) = p[2].sin_cos();
        q.push([
            p[0] + cs * ds[0] - sn * ds[1],
            p[1] + sn * ds[0] + cs * ds[1],
            p[2] + ds[2],
        ]);
    }
    let lg = log::Log {
        t: vec![0.0, 1.0, 2.0, 3.0],
        u: vec![[0.0; 3]; 4],
        motion: log::Motion::Pose(q),
        lines: vec![2, 3, 4, 5],
    };
    for (heading, rotated) in [
        (PoseHeading::Previous, false),
        (PoseHeading::Midpoint, true),
    ] {
        let path = body_path(&lg, &s.model, heading);
        for (k, ds) in steps.iter().enumerate() {
            let got = path[k + 1] - path[k];
            let a = if rotated { -ds[2] / 2.0 } else { 0.0 };
            let (sn, cs) = f64::sin_cos(a);
            let want =
                nalgebra::Vector3::new(cs * ds[0] - sn * ds[1], sn * ds[0] + cs * ds[1], ds[2]);
            assert!(
                (got - want).norm() < 1e-14,
                "{heading:?} step {k}: {got} vs {want}"
            );
        }
    }
}

/// The default heading follows the robot file's measurement: Euler odometry is inverted with
/// the previous heading, a pose from the true path with the midpoint.
#[test]
fn the_default_pose_heading_follows_the_measurement() {
    use omnipbc_sim::identify::PoseHeading;
    let odometry = load(&paper_robot(500, 0.1, 1));
    assert_eq!(PoseHeading::for_robot(&odometry), PoseHeading::Previous);
    let ideal = load(&drop_table(
        &drop_table(&paper_robot(500, 0.1, 1), "measurement.encoder"),
        "measurement",
    ));
    assert_eq!(PoseHeading::for_robot(&ideal), PoseHeading::Midpoint);
}

/// With Coulomb friction at the motor shafts (and no other unmodelled effect), `--coulomb`
/// finds `kS = tau_c R_a / k_t` (the voltage the friction torque costs) and the damping of
/// eq. (5) within 0.5 %; without the term the damping absorbs it.
#[test]
fn coulomb_friction_appears_as_k_s() {
    let tau_c = 0.003;
    let text = paper_robot(500, 0.1, 1)
        + &format!("\n[plant.friction]\ncoulomb_torque = {tau_c}\nbreakaway_torque = {tau_c}\n");
    let s = load(&text);
    let e = excite::design(&s, &Design::default());
    let log = excite::simulate(&s, &e).expect("simulates");
    let ks_true = tau_c * s.robot.motor().armature_resistance() / s.robot.motor().torque_constant();
    let d_true = s.model.damping_diag().x;
    let with = identify(
        &log,
        &s,
        &text,
        "log.csv",
        &Options {
            coulomb: true,
            ..Options::default()
        },
    )
    .expect("identifies");
    let value = |id: &omnipbc_sim::identify::Identification, name: &str| {
        id.estimates
            .iter()
            .find(|e| e.name == name)
            .and_then(|e| e.value)
            .expect("identified")
    };
    for name in ["kS_translation", "kS_rotation"] {
        let ks = value(&with, name);
        assert!((ks / ks_true - 1.0).abs() < 0.1, "{name} {ks} vs {ks_true}");
    }
    assert!((value(&with, "D11") / d_true - 1.0).abs() < 0.005);
    let without = identify(&log, &s, &text, "log.csv", &Options::default()).expect("identifies");
    assert!(
        value(&without, "D11") > d_true * 1.005,
        "{}",
        value(&without, "D11")
    );
}

/// Saturated rows (commands beyond the 24 V limit written over 21 rows of a good log) and a
/// gap (50 rows removed) are detected and left out: the estimates stay within 0.1 % of the
/// truth; the untouched log has neither.
#[test]
fn saturated_rows_and_gaps_are_left_out() {
    let text = paper_robot(500, 0.1, 1);
    let s = load(&text);
    let e = excite::design(&s, &Design::default());
    let mut log = excite::simulate(&s, &e).expect("simulates");
    let clean = identify(&log, &s, &text, "log.csv", &Options::default()).expect("identifies");
    assert_eq!((clean.samples.saturated, clean.samples.gaps), (0, 0));
    for u in &mut log.u[500..521] {
        *u = [30.0, -30.0, 30.0];
    }
    log.t.drain(800..850);
    log.u.drain(800..850);
    log.lines.drain(800..850);
    if let omnipbc_sim::identify::log::Motion::Pose(p) = &mut log.motion {
        p.drain(800..850);
    }
    let id = identify(&log, &s, &text, "log.csv", &Options::default()).expect("identifies");
    assert_eq!((id.samples.saturated, id.samples.gaps), (21, 1));
    assert!(id.samples.excluded > clean.samples.excluded + 21);
    for (est, tr) in id.estimates.iter().zip(truth(&s)) {
        let v = est.value.expect("identified");
        assert!((v / tr - 1.0).abs() < 1e-3, "{}: {v} vs {tr}", est.name);
    }
}

/// `k_t` against `k_b`: the paper's (0.0292 N m/A, 0.02911 V s/rad) and the small robot's pass;
/// a torque constant written in mN m/A is flagged.
#[test]
fn a_torque_constant_in_the_wrong_unit_is_flagged() {
    assert!(omnipbc_sim::identify::plausibility(&load(&paper_robot(500, 0.1, 1))).is_empty());
    assert!(omnipbc_sim::identify::plausibility(&load(&small_robot(500, 0.1, 1))).is_empty());
    let wrong = with_keys(
        &paper_robot(500, 0.1, 1),
        &[("torque_constant", "29.2".into())],
    );
    let w = omnipbc_sim::identify::plausibility(&load(&wrong));
    assert_eq!(w.len(), 1);
    // 29.2 N m/A against 60 / (2 pi 328) V s/rad: 29.2 * 2 pi * 328 / 60 = 1002.964.
    assert!(w[0].contains("factor 1002.964"), "{}", w[0]);
}

mod filter;
mod fuzz;
mod log;
mod refine;
mod regress;
mod signals;
