//! `identify --refine`: output-error refinement by Levenberg-Marquardt.

use super::{load, paper_robot, small_robot, truth, COARSE};
use omnipbc_sim::identify::excite::{self, Design};
use omnipbc_sim::identify::{identify, Options};

/// The default options with the refinement.
fn refine() -> Options {
    Options {
        refine: true,
        ..Options::default()
    }
}

/// A log of eq. (5) with encoder noise and nothing unmodelled (both robots, coarse encoder,
/// two seeds): the refined estimates hold the truth (the robot's eq. (5) coefficients) in
/// their 95 % intervals, and the weighted output error does not grow.
#[test]
fn refinement_converges_to_the_truth_within_its_intervals() {
    for robot in [paper_robot, small_robot] {
        for seed in 1..=2 {
            let text = robot(COARSE.0, COARSE.1, seed);
            let s = load(&text);
            let e = excite::design(&s, &Design::default());
            let log = excite::simulate(&s, &e).expect("simulates");
            let id = identify(&log, &s, &text, "log.csv", &refine()).expect("identifies");
            let r = id.refined.expect("refined");
            assert!(
                r.rms_after <= r.rms_before,
                "{} {}",
                r.rms_after,
                r.rms_before
            );
            assert_eq!(r.estimates.len(), 4);
            for (est, tr) in r.estimates.iter().zip(truth(&s)) {
                assert!(
                    est.ci95[0] <= tr && tr <= est.ci95[1],
                    "{} seed {seed} {}: {} [{}, {}] vs {tr}",
                    s.name,
                    est.name,
                    est.value,
                    est.ci95[0],
                    est.ci95[1]
                );
            }
        }
    }
}

/// On the paper experiment's log (friction, backlash, PWM dead zone, switched contact: the
/// equation-error estimate is a few % off), the refinement lowers the output error and the
/// held-out fit does not drop in any direction and rises in at least one.
#[test]
fn refinement_improves_the_fit_on_the_paper_experiment() {
    let text = include_str!("../../../../../scenarios/paper-experiment.toml");
    let s = load(text);
    let e = excite::design(&s, &Design::default());
    let log = excite::simulate(&s, &e).expect("simulates");
    let id = identify(&log, &s, text, "log.csv", &refine()).expect("identifies");
    let r = id.refined.expect("refined");
    assert!(
        r.rms_after < r.rms_before,
        "{} {}",
        r.rms_after,
        r.rms_before
    );
    let (mut gained, mut lost) = (0.0, 0.0f64);
    for (b, a) in r.fit_percent_before.iter().zip(&r.fit_percent_after) {
        let d = a.expect("moves") - b.expect("moves");
        gained += d.max(0.0);
        lost = lost.max(-d);
    }
    eprintln!(
        "fit {:?} -> {:?}",
        r.fit_percent_before, r.fit_percent_after
    );
    assert!(gained > 0.0 && lost == 0.0, "{r:?}");
}
