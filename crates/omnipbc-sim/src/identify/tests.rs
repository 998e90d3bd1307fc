//! Identification of simulator logs from known robots: the truth is the robot the log was
//! simulated from (its eq. (5) coefficients from `Model`), never the estimator.

use super::excite::{self, Design};
use super::{identify, Options};
use crate::scenario::Scenario;

/// The paper's robot (Table 1) on the per-wheel plant with the contact radius at its mean
/// (eq. 5 exactly), its pose from Euler odometry of quantised, jittered encoders.
pub(crate) fn paper_robot(counts: u32, noise_counts: f64, seed: u64) -> String {
    format!(
        r#"name = "paper-robot"
duration = 1.0

[robot]
mass = 33.0
inertia = 1.35
wheel_radius = 0.06
contact_radius_inner = 0.147
contact_radius_outer = 0.236

[robot.motor]
rotor_inertia = 3.15e-5
viscous_friction = 1.04e-4
torque_constant = 0.0292
speed_constant = 328.0
armature_resistance = 0.61
gear_ratio = 185.7
voltage_limit = 24.0

[trajectory]
kind = "hold"
pose = [0.0, 0.0, 0.0]

[controller]
kind = "passivity"
kp = [20.0, 20.0, 20.0]
sample_time = 0.01

[plant]
model = "wheels"
integrator = "rk4"
step = 0.001

[measurement]
kind = "odometry"

[measurement.encoder]
counts_per_revolution = {counts}
quadrature = true
noise_counts = {noise_counts}
seed = {seed}
"#
    )
}

/// A robot far from the paper's: 4 kg, a 19:1 gear, 12 V, its inertia dominated by the body
/// rather than the rotors (translation pole 7 1/s against the paper's 44 1/s).
pub(crate) fn small_robot(counts: u32, noise_counts: f64, seed: u64) -> String {
    paper_robot(counts, noise_counts, seed)
        .replace("name = \"paper-robot\"", "name = \"small-robot\"")
        .replace("mass = 33.0", "mass = 4.0")
        .replace("inertia = 1.35", "inertia = 0.05")
        .replace("wheel_radius = 0.06", "wheel_radius = 0.03")
        .replace(
            "contact_radius_inner = 0.147\ncontact_radius_outer = 0.236",
            "contact_radius = 0.1",
        )
        .replace("rotor_inertia = 3.15e-5", "rotor_inertia = 1.0e-6")
        .replace("viscous_friction = 1.04e-4", "viscous_friction = 1.0e-6")
        .replace("torque_constant = 0.0292", "torque_constant = 0.01")
        .replace("speed_constant = 328.0", "speed_constant = 900.0")
        .replace("armature_resistance = 0.61", "armature_resistance = 2.0")
        .replace("gear_ratio = 185.7", "gear_ratio = 19.0")
        .replace("voltage_limit = 24.0", "voltage_limit = 12.0")
}

pub(crate) fn load(text: &str) -> Scenario {
    Scenario::parse(text, "robot.toml").expect("valid robot").0
}

/// The truth: eq. (5)'s coefficients of the robot the log was simulated from.
fn truth(s: &Scenario) -> [f64; 4] {
    let (md, dd) = (s.model.mass_diag(), s.model.damping_diag());
    [md.x, dd.x, md.z, dd.z]
}

/// One simulated experiment identified: (estimate, standard error, white standard error) per
/// parameter, and the held-out fit.
type Once = ([(f64, f64, f64); 4], [Option<f64>; 3], Scenario, String);

fn run_once(text: &str) -> Once {
    let s = load(text);
    let e = excite::design(&s, &Design::default());
    let log = excite::simulate(&s, &e).expect("simulates");
    let id = identify(&log, &s, text, "log.csv", &Options::default()).expect("identifies");
    let est = core::array::from_fn(|j| {
        let e = &id.estimates[j];
        (
            e.value.expect("identified"),
            e.std_error.expect("identified"),
            e.std_error_white.expect("identified"),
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
            for ((v, se, _), tr) in est.iter().zip(truth(&s)) {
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
/// 1 mrad (measured: 6 um and 17 urad for the paper robot, 0.12 mm and 0.27 mrad for the small one).
#[test]
fn the_identified_scenario_reproduces_the_true_trajectory() {
    use super::excite::Playback;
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
            crate::report::simulate_with(&sc, &mut play).0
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

/// The coverage of the 95 % intervals over 100 encoder-noise seeds, for both robots, at the
/// coarse encoder and at the paper's (500 lines, quadrature, 0.1 count jitter); the figures in
/// docs/identify.md. Slow in a debug build:
/// `cargo test --release -p omnipbc-sim --lib identify::tests::interval_coverage -- --ignored --nocapture`.
#[test]
#[ignore]
fn interval_coverage_over_100_seeds() {
    let names = ["M11", "D11", "M33", "D33"];
    let mut failures = Vec::new();
    for (encoder, must_hold) in [(COARSE, true), ((500, 0.1), false)] {
        for robot in [paper_robot, small_robot] {
            let seeds = 100;
            let mut hits = [0usize; 4];
            let mut hits_white = [0usize; 4];
            let mut name = String::new();
            for seed in 1..=seeds {
                let text = robot(encoder.0, encoder.1, seed);
                let (est, _, s, _) = run_once(&text);
                name = s.name.clone();
                for (j, ((v, se, sew), tr)) in est.iter().zip(truth(&s)).enumerate() {
                    hits[j] += usize::from((v - tr).abs() <= 1.96 * se);
                    hits_white[j] += usize::from((v - tr).abs() <= 1.96 * sew);
                }
            }
            for j in 0..4 {
                let c = hits[j] as f64 / seeds as f64;
                eprintln!(
                    "{name} encoder {encoder:?}: {} coverage {:.2} (white intervals {:.2})",
                    names[j],
                    c,
                    hits_white[j] as f64 / seeds as f64
                );
                if must_hold && c < 0.9 {
                    failures.push(format!("{name} {}: {c}", names[j]));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
