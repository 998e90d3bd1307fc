//! The derived model and the closed loop of a scenario as JSON: the part of
//! `omnipbc model --json` that the Python module's `omnipbc.model` returns too.

use crate::analysis;
use crate::checks;
use crate::scenario::Scenario;
use omnipbc_core::AxisPoles;
use serde_json::{json, Value};

/// One axis's closed-loop poles: `slow` and `fast` as `[re, im]`, the damping ratio and the
/// natural frequency (rad/s).
pub fn pole_json(p: &AxisPoles<f64>) -> Value {
    json!({
        "slow": [p.slow.re, p.slow.im],
        "fast": [p.fast.re, p.fast.im],
        "damping_ratio": p.damping_ratio,
        "natural_frequency_rad_s": p.natural_frequency,
    })
}

/// Eq. (5)'s constants and matrices for the scenario's robot (`beta0..2`, `l0_m`, the
/// back-EMF constant, the diagonals `M` and `D`, the Coriolis coefficient `c`, `det B`), the
/// law and its gains, and the closed loop of the law actually used (its linear equivalent's
/// equation, poles per axis and 2 % settling times, the sampled loop's spectral radius), or
/// why the law has none.
pub fn model_json(s: &Scenario) -> serde_json::Map<String, Value> {
    let model = s.model;
    let law = s.controller.law;
    let gains = law.spec().values(&model);
    let equivalent = checks::linear_equivalent(s, &model);
    let poles = equivalent.as_ref().ok().map(|eq| eq.poles());
    let radius = match (&equivalent, s.controller.timing.period()) {
        (Ok(eq), Some(period)) => Some(eq.sampled_spectral_radius(period)),
        _ => None,
    };
    let settling: Option<Vec<f64>> = poles.map(|p| p.iter().map(analysis::settling_time).collect());
    let m = model.mass_diag();
    let d = model.damping_diag();
    let doc = json!({
        "scenario": s.name,
        "beta0": model.beta0(),
        "beta1": model.beta1(),
        "beta2": model.beta2(),
        "l0_m": model.l0(),
        "back_emf_constant_v_s_per_rad": model.back_emf_constant(),
        "M": [m.x, m.y, m.z],
        "D": [d.x, d.y, d.z],
        "c_coefficient": model.coriolis_coefficient(),
        "det_b": model.input_determinant(),
        "controller": law.name(),
        "gains": gains,
        "kp": gains.kp,
        "kd": gains.kd,
        "closed_loop_equation": equivalent.as_ref().ok().map(|eq| eq.equation),
        "no_linear_equivalent": equivalent.as_ref().err().map(|e| e.reason),
        "poles": poles.map(|p| json!({
            "x": pole_json(&p[0]),
            "y": pole_json(&p[1]),
            "theta": pole_json(&p[2]),
        })),
        "settling_time_s": settling,
        "sample_time_s": s.controller.timing.sample_time(),
        "sampled_spectral_radius": radius,
    });
    match doc {
        Value::Object(map) => map,
        _ => serde_json::Map::new(),
    }
}
