//! `[plant.true]` reaches the per-wheel plant's switched contact: with both true radii equal
//! to L_0 the switched plant is the nominal model of eq. (5) (the per-wheel model reduces to
//! eq. (3) when every L_i = L_0), so the run must reproduce the nominal run.
#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use omnipbc_sim::report;
use omnipbc_sim::scenario::Scenario;

fn load(name: &str, extra: &str) -> Scenario {
    let path = format!("{}/../../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).unwrap() + extra;
    Scenario::parse(&text, name).unwrap().0
}

#[test]
fn true_contact_radii_reach_the_switched_wheels_plant() {
    let l0 = (0.147 + 0.236) / 2.0;
    let switched = load(
        "paper-circle.toml",
        &format!("\n[plant.true]\ncontact_radius_inner = {l0}\ncontact_radius_outer = {l0}\n"),
    );
    let nominal = load("paper-circle-nominal.toml", "");
    let a = report::run(&switched);
    let b = report::run(&nominal);
    assert!(a.failure.is_none() && b.failure.is_none());
    assert_eq!(a.records.len(), b.records.len());
    let worst = a
        .records
        .iter()
        .zip(&b.records)
        .map(|(x, y)| (x.q - y.q).amax())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9,
        "switched plant with equal true radii vs nominal: {worst:e}"
    );
    // And without the override the same plant switches between 0.147 and 0.236 m and departs.
    let c = report::run(&load("paper-circle.toml", ""));
    let dev = c
        .records
        .iter()
        .zip(&b.records)
        .map(|(x, y)| (x.q - y.q).amax())
        .fold(0.0, f64::max);
    assert!(dev > 1e-3, "{dev}");
}
