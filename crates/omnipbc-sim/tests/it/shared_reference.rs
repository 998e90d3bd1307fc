//! The reference's samples formed once and shared by the runs of a sweep or a tune
//! (`ReferenceSamples`): a stored sample is the reference's own value, and it is read only at
//! the exact instants it was formed at and only by a run of the same reference.

use omnipbc_core::Trajectory;
use omnipbc_sim::reference::{ReferenceSamples, Shared};
use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;
use omnipbc_sim::sweep::{Axis, Prepared, Sampling, SweepSpec};

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");
const WAYPOINTS: &str = include_str!("../../../../scenarios/waypoints.toml");

fn parse(text: &str) -> Scenario {
    Scenario::parse(text, "s.toml").expect("valid").0
}

#[test]
fn stored_samples_are_the_reference_at_exact_instants_only() {
    // An analytic reference (the circle with its heading ramp) and a tabulated one.
    for text in [PAPER, WAYPOINTS] {
        let s = parse(text);
        let (dt, n) = (0.01, 3000);
        let samples = ReferenceSamples::new(&s.reference, dt, n).expect("formed");
        for k in 0..=n {
            let t = k as f64 * dt;
            assert_eq!(samples.stored(t), Some(&s.reference.sample(t)), "t = {t}");
        }
        // Between the instants, one ulp off, past the end, before the start: not stored.
        for t in [
            0.5 * dt,
            7.0 * dt + dt / 3.0,
            f64::from_bits((25.0 * dt).to_bits() + 1),
            f64::from_bits((25.0 * dt).to_bits() - 1),
            (n + 1) as f64 * dt,
            -dt,
            -0.0,
            f64::NAN,
            f64::INFINITY,
        ] {
            assert!(samples.stored(t).is_none(), "t = {t}");
        }
        // Read through `Shared`, off the instants too, it is the reference.
        let shared = Shared::new(&s.reference, Some(&samples));
        for t in [0.0, 0.5 * dt, 12.345, 30.0] {
            assert_eq!(shared.sample(t), s.reference.sample(t), "t = {t}");
        }
    }
}

#[test]
fn samples_are_formed_for_a_positive_step_and_a_bounded_count() {
    let s = parse(PAPER);
    assert!(ReferenceSamples::new(&s.reference, 0.0, 10).is_none());
    assert!(ReferenceSamples::new(&s.reference, -0.01, 10).is_none());
    assert!(ReferenceSamples::new(&s.reference, f64::NAN, 10).is_none());
    assert!(ReferenceSamples::new(&s.reference, 0.01, ReferenceSamples::MAX_SAMPLES).is_none());
    let last = ReferenceSamples::MAX_SAMPLES - 1;
    let most = ReferenceSamples::new(&s.reference, 1e-4, last).expect("the most kept");
    assert!(most.stored(last as f64 * 1e-4).is_some());
}

#[test]
fn only_a_run_of_the_same_reference_reads_them() {
    let a = parse(PAPER);
    let b = parse(&PAPER.replace("radius = 0.8", "radius = 0.9"));
    let samples = report::reference_samples(&a).expect("formed");
    assert!(samples.of(&a.reference).is_some());
    assert!(samples.of(&b.reference).is_none());
    // Given a's samples, b's run is its own run, with its own radius.
    let shared = report::run_sharing(&b, Some(&samples));
    assert_eq!(shared.records, report::run(&b).records);
    assert_eq!(shared.records[0].reference.q.x, 0.9);
    // And a's run through them is a's run, number for number.
    assert_eq!(
        report::run_sharing(&a, Some(&samples)).records,
        report::run(&a).records
    );
}

/// A sweep's rows are the runs' own: a grid over a gain (the reference shared) and over the
/// radius (run 0's samples not the others'), each row against a row of a run on its own.
#[test]
fn sweep_rows_are_the_runs_alone() {
    let base = PAPER.replace("duration = 30.0", "duration = 2.0").replace(
        "windows = [[0.0, 10.0], [10.0, 30.0]]",
        "windows = [[0.0, 2.0]]",
    );
    for (key, lo, hi) in [
        ("controller.kp[0]", 10.0, 30.0),
        ("trajectory.radius", 0.8, 1.0),
    ] {
        let spec = SweepSpec {
            file: "s.toml".into(),
            base: base.clone(),
            axes: vec![Axis {
                key: key.into(),
                lo,
                hi,
                points: 3,
            }],
            sampling: Sampling::Grid,
            seed: 1,
            seed_key: None,
        };
        let prep = Prepared::new(spec).expect("valid");
        for i in 0..3 {
            let s = prep.scenario(i).expect("valid");
            let alone = report::run(&s).metrics_for_row();
            let row = prep.run_row(i).expect("runs");
            let h = prep.spec.header();
            let f: Vec<&str> = row.split(',').collect();
            let col = |name: &str| f[h.iter().position(|x| x == name).expect(name)];
            let want = alone.whole.max_translation_error_m.to_string();
            assert_eq!(col("max_translation_error_m"), want, "{key} run {i}");
            let want = alone.whole.rms_heading_error_rad.to_string();
            assert_eq!(col("rms_heading_error_rad"), want, "{key} run {i}");
        }
    }
}
