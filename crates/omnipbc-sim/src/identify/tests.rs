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

#[test]
fn explore() {
    for (text, bw) in [
        (paper_robot(500, 0.1, 1), 20.0),
        (paper_robot(500, 0.1, 1), 44.0),
        (small_robot(100, 0.3, 1), 7.0),
    ] {
        let s = load(&text);
        let e = excite::design(&s, &Design::default());
        let log = excite::simulate(&s, &e).expect("simulates");
        let id = identify(
            &log,
            &s,
            &text,
            "log.csv",
            &Options {
                holdout: e.holdout,
                bandwidth: Some(bw),
                ..Options::default()
            },
        )
        .expect("identifies");
        let md = s.model.mass_diag();
        let dd = s.model.damping_diag();
        let truth = [md.x, dd.x, md.z, dd.z];
        eprintln!(
            "duration {} bw {} lags {}",
            e.duration, id.filter_bandwidth, id.lags
        );
        for (est, tr) in id.estimates.iter().zip(truth) {
            let v = est.value.unwrap_or(f64::NAN);
            let se = est.std_error.unwrap_or(f64::NAN);
            eprintln!(
                "{} {v:.6} truth {tr:.6} rel {:.2e} se {:.2e} z {:.2} sew {:.2e}",
                est.name,
                v / tr - 1.0,
                se / tr,
                (v - tr) / se,
                est.std_error_white.unwrap_or(0.0) / tr
            );
        }
        eprintln!("fit {:?} groups {:?}", id.fit_percent, id.groups);
    }
}
