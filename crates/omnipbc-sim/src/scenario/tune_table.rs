//! `[tune]`: what `omnipbc tune` chooses (gains of the scenario's controller kind, with
//! bounds), what it minimises (weighted window metrics), under which constraints (the
//! voltage limit, the linear equivalent's damping or settling time) and over which plants
//! (a Latin hypercube over sweep-style keys). docs/tune.md; the optimiser is `crate::tune`.

use super::kinds::{Descriptor, RawGains, MAX_GAIN};
use super::{describe, num, Ctx, ScenarioError};
use serde::Deserialize;
use std::collections::BTreeMap;

/// The `[tune]` table as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTune {
    budget: Option<usize>,
    #[serde(default)]
    gains: Vec<RawTunedGain>,
    #[serde(default)]
    objective: Vec<RawTerm>,
    #[serde(default)]
    constraints: RawConstraints,
    uncertainty: Option<RawUncertainty>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTunedGain {
    key: String,
    axes: Option<Vec<usize>>,
    min: f64,
    max: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTerm {
    metric: String,
    window: Option<[f64; 2]>,
    weight: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawConstraints {
    within_voltage_limit: Option<bool>,
    min_damping_ratio: Option<f64>,
    max_settling_time: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUncertainty {
    samples: usize,
    seed: Option<u64>,
    quantile: Option<f64>,
    keys: BTreeMap<String, [f64; 2]>,
}

/// The default budget of cost evaluations.
pub const DEFAULT_BUDGET: usize = 60;
/// The most cost evaluations one tune may ask for.
pub const MAX_BUDGET: usize = 100_000;
/// The most plants in an uncertainty set.
pub const MAX_SAMPLES: usize = 10_000;

/// One tuned parameter: one number written into the listed entries of a gain key.
#[derive(Clone, Debug, PartialEq)]
pub struct TunedGain {
    /// The controller key (`kp`, `kd`, or another key of the kind).
    pub key: String,
    /// The entries of an array key that take the value (`None`: a scalar key).
    pub axes: Option<Vec<usize>>,
    /// The lower bound, in the key's unit.
    pub min: f64,
    /// The upper bound, in the key's unit.
    pub max: f64,
    /// The scenario's own value (of the first listed entry): where the search starts.
    pub start: f64,
}

impl TunedGain {
    /// The key paths this parameter sets (`controller.kp[0]`, `controller.kv`).
    pub fn paths(&self) -> Vec<String> {
        match &self.axes {
            Some(a) => a
                .iter()
                .map(|i| format!("controller.{}[{i}]", self.key))
                .collect(),
            None => vec![format!("controller.{}", self.key)],
        }
    }
    /// A column name: `kp[0,1]`, `kv`.
    pub fn label(&self) -> String {
        match &self.axes {
            Some(a) => format!(
                "{}[{}]",
                self.key,
                a.iter().map(usize::to_string).collect::<Vec<_>>().join(";")
            ),
            None => self.key.clone(),
        }
    }
}

/// A metric an objective term weighs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TuneMetric {
    /// max of `hypot(e_x, e_y)`, m.
    MaxTranslation,
    /// RMS of `hypot(e_x, e_y)`, m.
    RmsTranslation,
    /// max of `|e_theta|`, rad.
    MaxHeading,
    /// RMS of `e_theta`, rad.
    RmsHeading,
    /// `integral of u^T u dt`, V^2 s.
    ControlEffort,
    /// RMS of the high-passed voltage, V.
    VoltageRipple,
}

/// The metric names of `[[tune.objective]] metric`, in docs/tune.md's order.
pub const TUNE_METRICS: &[(&str, TuneMetric)] = &[
    ("max_translation_error_m", TuneMetric::MaxTranslation),
    ("rms_translation_error_m", TuneMetric::RmsTranslation),
    ("max_heading_error_rad", TuneMetric::MaxHeading),
    ("rms_heading_error_rad", TuneMetric::RmsHeading),
    ("control_effort_v2s", TuneMetric::ControlEffort),
    ("voltage_ripple_v", TuneMetric::VoltageRipple),
];

/// One weighted term of the objective.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TuneTerm {
    /// What it measures.
    pub metric: TuneMetric,
    /// Over `[start, end]`, s.
    pub window: [f64; 2],
    /// Its weight (> 0).
    pub weight: f64,
}

/// The constraints a tuned point must meet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TuneConstraints {
    /// The commanded voltage stays within `robot.motor.voltage_limit` on every plant.
    pub within_voltage_limit: bool,
    /// The linear equivalent's damping ratio is at least this on every axis.
    pub min_damping_ratio: Option<f64>,
    /// The linear equivalent's 2 % settling time is at most this on every axis, s.
    pub max_settling_time: Option<f64>,
}

/// The uncertainty set: the scenario as written, plus a Latin hypercube over `keys`.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneUncertainty {
    /// Scenario key paths (as `omnipbc sweep`'s) and their intervals.
    pub keys: Vec<(String, f64, f64)>,
    /// Latin-hypercube points (the set holds these plus the scenario as written).
    pub samples: usize,
    /// The hypercube's seed.
    pub seed: u64,
    /// The cost over the set is this quantile of the plants' costs (1 = the worst case).
    pub quantile: f64,
}

/// The validated `[tune]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneTable {
    /// The most cost evaluations.
    pub budget: usize,
    /// The tuned parameters.
    pub gains: Vec<TunedGain>,
    /// The objective's terms, summed.
    pub objective: Vec<TuneTerm>,
    /// The constraints.
    pub constraints: TuneConstraints,
    /// The plants the cost is taken over; `None`: the scenario as written only.
    pub uncertainty: Option<TuneUncertainty>,
}

/// Validates `[tune]` for the controller kind `kind` with the gains `written`.
pub(crate) fn tune(
    raw: &RawTune,
    ctx: &Ctx<'_>,
    kind: &Descriptor,
    written: &RawGains,
    duration: f64,
    voltage_limit: Option<f64>,
) -> Result<TuneTable, ScenarioError> {
    let budget = raw.budget.unwrap_or(DEFAULT_BUDGET);
    if !(1..=MAX_BUDGET).contains(&budget) {
        return Err(ctx.invalid(
            "tune.budget",
            budget,
            format!("a number of cost evaluations from 1 to {MAX_BUDGET}"),
        ));
    }
    if raw.gains.is_empty() {
        return Err(ctx.invalid(
            "tune.gains",
            "no gain to tune",
            "at least one [[tune.gains]] with key, min and max",
        ));
    }
    let values = serde_json::to_value(written).unwrap_or_default();
    let mut gains = Vec::new();
    let mut taken: Vec<(String, Option<usize>)> = Vec::new();
    for (j, g) in raw.gains.iter().enumerate() {
        let at = |k: &str| format!("tune.gains[{j}].{k}");
        let allowed: Vec<&str> = std::iter::once("kp")
            .chain(kind.keys.iter().copied())
            .collect();
        if !allowed.contains(&g.key.as_str()) {
            return Err(ctx.invalid(
                &at("key"),
                describe(&g.key),
                format!("a key of kind \"{}\": {}", kind.name, allowed.join(", ")),
            ));
        }
        let start = match (&values[g.key.as_str()], &g.axes) {
            (serde_json::Value::Null, _) => {
                return Err(ctx.invalid(
                    &at("key"),
                    format!("\"{}\", which [controller] does not set", g.key),
                    format!(
                        "a key that [controller] sets (write controller.{} first)",
                        g.key
                    ),
                ))
            }
            (serde_json::Value::Array(a), axes) => {
                let axes = axes.clone().unwrap_or_else(|| vec![0, 1, 2]);
                if axes.is_empty() || axes.iter().any(|i| *i > 2) {
                    return Err(ctx.invalid(
                        &at("axes"),
                        describe(&axes),
                        "a non-empty list of entries 0, 1, 2 (x, y, theta)",
                    ));
                }
                let first = a[axes[0]].as_f64().unwrap_or(f64::NAN);
                if let Some(&i) = axes.iter().find(|&&i| a[i].as_f64() != Some(first)) {
                    return Err(ctx.invalid(
                        &at("axes"),
                        format!(
                            "{}[{}] = {} and {}[{i}] = {} tied together",
                            g.key,
                            axes[0],
                            num(first),
                            g.key,
                            num(a[i].as_f64().unwrap_or(f64::NAN))
                        ),
                        "entries that are equal in [controller] (they take one tuned value), or one [[tune.gains]] each",
                    ));
                }
                first
            }
            (v, Some(_)) => {
                return Err(ctx.invalid(
                    &at("axes"),
                    format!("axes for the number {}.{} = {v}", "controller", g.key),
                    "no axes (the key is one number)",
                ))
            }
            (v, None) => v.as_f64().unwrap_or(f64::NAN),
        };
        let axes = match &values[g.key.as_str()] {
            serde_json::Value::Array(_) => Some(g.axes.clone().unwrap_or_else(|| vec![0, 1, 2])),
            _ => None,
        };
        for entry in axes
            .clone()
            .map_or(vec![None], |a| a.into_iter().map(Some).collect())
        {
            let slot = (g.key.clone(), entry);
            if taken.contains(&slot) {
                return Err(ctx.invalid(
                    &at("key"),
                    format!(
                        "{}{} tuned twice",
                        g.key,
                        entry.map(|i| format!("[{i}]")).unwrap_or_default()
                    ),
                    "each gain entry in at most one [[tune.gains]]",
                ));
            }
            taken.push(slot);
        }
        if !(g.min.is_finite() && g.min > 0.0) {
            return Err(ctx.invalid(&at("min"), num(g.min), "a finite number > 0"));
        }
        if !(g.max.is_finite() && g.max > g.min && g.max <= MAX_GAIN) {
            return Err(ctx.invalid(
                &at("max"),
                num(g.max),
                format!(
                    "a number above min = {} and at most {MAX_GAIN:e}",
                    num(g.min)
                ),
            ));
        }
        if !(g.min <= start && start <= g.max) {
            return Err(ctx.invalid(
                &at("min"),
                format!(
                    "bounds [{}, {}] without the scenario's {} = {}",
                    num(g.min),
                    num(g.max),
                    g.key,
                    num(start)
                ),
                "bounds that hold the scenario's gain (the search starts there)",
            ));
        }
        gains.push(TunedGain {
            key: g.key.clone(),
            axes,
            min: g.min,
            max: g.max,
            start,
        });
    }
    if raw.objective.is_empty() {
        return Err(ctx.invalid(
            "tune.objective",
            "no objective term",
            "at least one [[tune.objective]] with a metric",
        ));
    }
    let mut objective = Vec::new();
    for (j, t) in raw.objective.iter().enumerate() {
        let at = |k: &str| format!("tune.objective[{j}].{k}");
        let metric = TUNE_METRICS
            .iter()
            .find(|(n, _)| *n == t.metric)
            .map(|(_, m)| *m)
            .ok_or_else(|| {
                let names: Vec<String> = TUNE_METRICS
                    .iter()
                    .map(|(n, _)| format!("\"{n}\""))
                    .collect();
                ctx.invalid(
                    &at("metric"),
                    describe(&t.metric),
                    format!("one of {}", names.join(", ")),
                )
            })?;
        let window = t.window.unwrap_or([0.0, duration]);
        super::tables::window(ctx, &at("window"), &window, duration)?;
        let weight = t.weight.unwrap_or(1.0);
        if !(weight.is_finite() && weight > 0.0) {
            return Err(ctx.invalid(&at("weight"), num(weight), "a finite number > 0"));
        }
        objective.push(TuneTerm {
            metric,
            window,
            weight,
        });
    }
    let c = &raw.constraints;
    if c.within_voltage_limit == Some(true) && voltage_limit.is_none() {
        return Err(ctx.invalid(
            "tune.constraints.within_voltage_limit",
            "true without robot.motor.voltage_limit",
            "a voltage limit to stay within (set robot.motor.voltage_limit)",
        ));
    }
    if let Some(z) = c.min_damping_ratio {
        if !(z.is_finite() && z > 0.0) {
            return Err(ctx.invalid(
                "tune.constraints.min_damping_ratio",
                num(z),
                "a finite number > 0",
            ));
        }
    }
    if let Some(t) = c.max_settling_time {
        if !(t.is_finite() && t > 0.0) {
            return Err(ctx.invalid(
                "tune.constraints.max_settling_time",
                num(t),
                "a finite number > 0 (s)",
            ));
        }
    }
    let constraints = TuneConstraints {
        within_voltage_limit: c.within_voltage_limit.unwrap_or(voltage_limit.is_some()),
        min_damping_ratio: c.min_damping_ratio,
        max_settling_time: c.max_settling_time,
    };
    let uncertainty = match &raw.uncertainty {
        None => None,
        Some(u) => {
            if !(1..=MAX_SAMPLES).contains(&u.samples) {
                return Err(ctx.invalid(
                    "tune.uncertainty.samples",
                    u.samples,
                    format!("a number of plants from 1 to {MAX_SAMPLES}"),
                ));
            }
            let quantile = u.quantile.unwrap_or(1.0);
            if !(quantile > 0.0 && quantile <= 1.0) {
                return Err(ctx.invalid(
                    "tune.uncertainty.quantile",
                    num(quantile),
                    "a number in (0, 1] (1 = the worst case)",
                ));
            }
            if u.keys.is_empty() {
                return Err(ctx.invalid(
                    "tune.uncertainty.keys",
                    "no key",
                    "at least one key = [lo, hi] (e.g. \"plant.true.mass\" = [30.0, 36.0])",
                ));
            }
            let mut keys = Vec::new();
            for (k, [lo, hi]) in &u.keys {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(ctx.invalid(
                        &format!("tune.uncertainty.keys.{k}"),
                        describe(&[*lo, *hi]),
                        "[lo, hi], finite numbers with lo <= hi",
                    ));
                }
                keys.push((k.clone(), *lo, *hi));
            }
            Some(TuneUncertainty {
                keys,
                samples: u.samples,
                seed: u.seed.unwrap_or(1),
                quantile,
            })
        }
    };
    Ok(TuneTable {
        budget,
        gains,
        objective,
        constraints,
        uncertainty,
    })
}
