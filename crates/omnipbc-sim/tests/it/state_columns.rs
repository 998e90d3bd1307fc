//! The controllers' own state is recorded (`ctrl_state1..3` in timeseries.csv): the value in
//! each row is the state after that row's update. Checked by replaying the recorded
//! measurements and reference samples into a fresh controller of the same kind, built from
//! the scenario, and reading its state through the core's `state()` after each update.

use omnipbc_core::{Controller, Model};
use omnipbc_sim::compare;
use omnipbc_sim::report;
use omnipbc_sim::scenario::kinds::Descriptor;
use omnipbc_sim::scenario::Scenario;

const PAPER: &str = include_str!("../../../../scenarios/paper-circle-nominal.toml");

/// The paper's scenario (12 s) under `kind` with its matched default gains (the gains
/// `omnipbc compare` uses).
fn scenario(kind: &str) -> Scenario {
    let text = PAPER.replace("duration = 30.0", "duration = 12.0").replace(
        "windows = [[0.0, 10.0], [10.0, 30.0]]",
        "windows = [[0.0, 12.0]]",
    );
    let base = Scenario::parse(&text, "s.toml").expect("valid").0;
    let model = Model::new(base.robot).expect("valid");
    let descriptor = Descriptor::find(kind).expect("a kind");
    let (spec, _) = compare::spec_for(&base, &model, descriptor);
    compare::with_controller(&base, spec)
}

#[test]
fn recorded_state_is_the_state_after_each_update() {
    for kind in ["kinematic", "adaptive"] {
        let s = scenario(kind);
        let run = report::run(&s);
        assert!(run.failure.is_none(), "{kind}");
        let mut replay = s.controller.build(Model::new(s.robot).expect("valid"));
        let mut moved = 0.0f64;
        for r in &run.records {
            let _ = replay.update(&r.measurement, &r.reference);
            let want = replay.state().expect("a stateful law");
            let got = r.controller_state.expect("recorded");
            assert_eq!(got, want, "{kind} at t = {}", r.t);
            moved = moved.max(got.amax());
        }
        // The state really moves (a column of zeros would pass the equality trivially).
        assert!(moved > 1e-6, "{kind}: state stays at {moved}");
    }
    // A memoryless law records none, and its CSV columns are NaN.
    let run = report::run(&scenario("passivity"));
    assert!(run.records.iter().all(|r| r.controller_state.is_none()));
    let mut csv = Vec::new();
    run.write_timeseries(&mut csv).expect("csv");
    let text = String::from_utf8(csv).expect("utf-8");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "ctrl_state1")
        .expect("ctrl_state1");
    let first: Vec<&str> = lines.next().expect("row").split(',').collect();
    assert_eq!(first[col], "NaN");
}
