//! One cost evaluation: the candidate gains written into the scenario's TOML tree, every
//! plant of the set run (in parallel), the objective per plant, its worst case or quantile
//! over the set, and the constraints.

use super::TuneError;
use crate::analysis::settling_time;
use crate::metrics::error_metrics;
use crate::report::{self, Run};
use crate::scenario::checks::linear_equivalent;
use crate::scenario::tune_table::{TuneMetric, TuneTable};
use crate::scenario::Scenario;
use crate::summary::{high_pass, VoltageMetrics, RIPPLE_CUTOFF_HZ};
use crate::sweep::{set_key, Axis, Sampling, SweepSpec};
use rayon::prelude::*;

/// A prepared tune: the scenario's tree, its `[tune]` table and the plants of the set.
pub struct Tuner {
    /// The scenario file, for messages.
    pub file: String,
    /// The scenario text.
    pub text: String,
    /// The validated `[tune]` table.
    pub table: TuneTable,
    base: toml::Value,
    /// Per plant, the keys and values it sets; plant 0 is the scenario as written.
    plants: Vec<Vec<(String, f64)>>,
    /// The reference at the rows, read by every evaluation with the same reference (a tune
    /// sets gains and plant keys, which leave it as it is).
    reference: Option<crate::reference::ReferenceSamples>,
}

/// One plant's part of an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantCost {
    /// The weighted objective on this plant.
    pub objective: f64,
    /// max over the run of the commanded `|u_i|`, V.
    pub peak_command_v: f64,
    /// The run reached its end.
    pub complete: bool,
}

/// One cost evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The optimiser's point (normalised log coordinates, possibly outside `[0, 1]`).
    pub point: Vec<f64>,
    /// The gains run (the point clamped into the bounds), one per `[[tune.gains]]`.
    pub gains: Vec<f64>,
    /// The objective over the set: its quantile (1: the worst case).
    pub objective: f64,
    /// The plant whose objective is that quantile (0: the scenario as written).
    pub worst_plant: usize,
    /// max over the set of the commanded `|u_i|`, V.
    pub peak_command_v: f64,
    /// The smallest damping ratio of the nominal linear equivalent (NaN without one).
    pub damping_ratio: f64,
    /// The largest 2 % settling time of the nominal linear equivalent, s (NaN without one).
    pub settling_time_s: f64,
    /// The summed relative violation of the constraints (0: feasible).
    pub violation: f64,
    /// What the optimiser minimises: the objective if feasible, else
    /// [`INFEASIBLE`] `+ violation`, plus the penalty for a point outside the bounds.
    pub merit: f64,
}

/// The merit of every infeasible point starts here, so that (for objectives below it) a
/// feasible point always ranks better: Nelder-Mead only compares merits.
pub const INFEASIBLE: f64 = 1e6;

impl Tuner {
    /// Prepares the tune of the scenario `text` (`file` names it): its `[tune]` table, the
    /// Latin hypercube of the set, and every plant's scenario validated once.
    pub fn new(text: &str, file: &str) -> Result<Tuner, TuneError> {
        let (s, _) =
            Scenario::parse(text, file).map_err(|source| TuneError::Scenario { source })?;
        let table = s.tune.clone().ok_or_else(|| TuneError::NoTable {
            file: file.to_string(),
        })?;
        let base: toml::Value = toml::from_str(text).map_err(|e| TuneError::Key {
            context: file.to_string(),
            message: format!("not a TOML document: {e}"),
        })?;
        let c = &table.constraints;
        if let Err(n) = linear_equivalent(&s, &s.model) {
            for (key, on) in [
                ("min_damping_ratio", c.min_damping_ratio.is_some()),
                ("max_settling_time", c.max_settling_time.is_some()),
            ] {
                if on {
                    return Err(TuneError::NoEquivalent {
                        file: file.to_string(),
                        key,
                        kind: s.controller.law.name(),
                        reason: n.reason,
                    });
                }
            }
        }
        let mut plants = vec![Vec::new()];
        if let Some(u) = &table.uncertainty {
            let spec = SweepSpec {
                file: file.to_string(),
                base: text.to_string(),
                axes: u
                    .keys
                    .iter()
                    .map(|(key, lo, hi)| Axis {
                        key: key.clone(),
                        lo: *lo,
                        hi: *hi,
                        points: 0,
                    })
                    .collect(),
                sampling: Sampling::LatinHypercube { runs: u.samples },
                seed: u.seed,
                seed_key: None,
            };
            for p in spec.points() {
                plants.push(u.keys.iter().map(|(k, _, _)| k.clone()).zip(p).collect());
            }
        }
        let mut t = Tuner {
            file: file.to_string(),
            text: text.to_string(),
            table,
            base,
            plants,
            reference: None,
        };
        let start = t.start_gains();
        for i in 0..t.plants.len() {
            let s = t.scenario(&start, i)?;
            if i == 0 {
                t.reference = report::reference_samples(&s);
            }
        }
        Ok(t)
    }

    /// The plants of the set: per plant, the keys and values it sets.
    pub fn plants(&self) -> &[Vec<(String, f64)>] {
        &self.plants
    }

    /// The scenario's own gains, one per `[[tune.gains]]`.
    pub fn start_gains(&self) -> Vec<f64> {
        self.table.gains.iter().map(|g| g.start).collect()
    }

    /// Where the search starts, in normalised log coordinates.
    pub fn start(&self) -> Vec<f64> {
        self.table
            .gains
            .iter()
            .map(|g| (g.start / g.min).ln() / (g.max / g.min).ln())
            .collect()
    }

    /// The gains of a point (clamped into the bounds) and how far outside them it lies.
    pub fn gains_of(&self, point: &[f64]) -> (Vec<f64>, f64) {
        let mut outside = 0.0;
        let g = self
            .table
            .gains
            .iter()
            .zip(point)
            .zip(self.start())
            .map(|((g, s), s0)| {
                let c = s.clamp(0.0, 1.0);
                outside += (s - c).abs();
                // The start point runs the scenario's own gain exactly (no log round trip).
                if c == s0 {
                    g.start
                } else {
                    g.min * (g.max / g.min).powf(c)
                }
            })
            .collect();
        (g, outside)
    }

    /// The scenario of plant `plant` with `gains`; its file names the plant.
    pub fn scenario(&self, gains: &[f64], plant: usize) -> Result<Scenario, TuneError> {
        let mut v = self.base.clone();
        let mut parts = Vec::new();
        for (g, x) in self.table.gains.iter().zip(gains) {
            for p in g.paths() {
                set_key(&mut v, &p, *x).map_err(|m| TuneError::Key {
                    context: format!("{}: {p}", self.file),
                    message: m,
                })?;
            }
        }
        for (k, x) in &self.plants[plant] {
            parts.push(format!("{k} = {x}"));
            set_key(&mut v, k, *x).map_err(|m| TuneError::Key {
                context: format!("{} (tune plant {plant}): {k}", self.file),
                message: m,
            })?;
        }
        let context = if parts.is_empty() {
            self.file.clone()
        } else {
            format!("{} (tune plant {plant}: {})", self.file, parts.join(", "))
        };
        let text = toml::to_string(&v).map_err(|e| TuneError::Key {
            context: context.clone(),
            message: format!("cannot write TOML: {e}"),
        })?;
        Scenario::parse(&text, &context)
            .map(|(s, _)| s)
            .map_err(|source| TuneError::Scenario { source })
    }

    /// The objective and peak command of one run.
    pub fn plant_cost(&self, run: &Run) -> PlantCost {
        let hp = high_pass(&run.records, RIPPLE_CUTOFF_HZ);
        let mut objective = 0.0;
        for t in &self.table.objective {
            let [a, b] = t.window;
            let value = match t.metric {
                TuneMetric::ControlEffort => {
                    VoltageMetrics::over(&run.records, &hp, a, b).control_effort_v2s
                }
                TuneMetric::VoltageRipple => {
                    VoltageMetrics::over(&run.records, &hp, a, b).voltage_ripple_v
                }
                m => match error_metrics(&run.records, a, b) {
                    Some(e) => match m {
                        TuneMetric::MaxTranslation => e.max_translation_error_m,
                        TuneMetric::RmsTranslation => e.rms_translation_error_m,
                        TuneMetric::MaxHeading => e.max_heading_error_rad,
                        _ => e.rms_heading_error_rad,
                    },
                    None => f64::NAN,
                },
            };
            objective += t.weight * value;
        }
        let peak = run
            .records
            .iter()
            .map(|r| r.command.u.amax())
            .fold(0.0, f64::max);
        PlantCost {
            objective,
            peak_command_v: peak,
            complete: run.failure.is_none(),
        }
    }

    /// Every plant's cost with `gains`, in plant order (run in parallel).
    pub fn plant_costs(&self, gains: &[f64]) -> Result<Vec<PlantCost>, TuneError> {
        (0..self.plants.len())
            .into_par_iter()
            .map(|i| match self.scenario(gains, i) {
                Ok(s) => Ok(self.plant_cost(&report::run_sharing(&s, self.reference.as_ref()))),
                // Gains that the scenario's load-time checks refuse (e.g. RK4 unstable for a
                // continuous law's fast poles): an infeasible plant, not a failed tune.
                Err(TuneError::Scenario { .. }) => Ok(PlantCost {
                    objective: f64::NAN,
                    peak_command_v: f64::NAN,
                    complete: false,
                }),
                Err(e) => Err(e),
            })
            .collect()
    }

    /// The evaluation of the optimiser's point `point`.
    pub fn evaluate(&self, point: &[f64]) -> Result<Evaluation, TuneError> {
        let (gains, outside) = self.gains_of(point);
        let costs = self.plant_costs(&gains)?;
        let c = &self.table.constraints;
        let mut violation = 0.0;
        // A failed run or a NaN objective counts as a violation of its own.
        let mut order: Vec<usize> = (0..costs.len()).collect();
        order.sort_by(|a, b| {
            let (x, y) = (costs[*a].objective, costs[*b].objective);
            x.total_cmp(&y).then(a.cmp(b))
        });
        for p in &costs {
            if !p.complete || !p.objective.is_finite() {
                violation += 1.0;
            }
        }
        let q = self.table.uncertainty.as_ref().map_or(1.0, |u| u.quantile);
        let rank = ((q * costs.len() as f64).ceil() as usize).clamp(1, costs.len()) - 1;
        let worst_plant = order[rank];
        let objective = costs[worst_plant].objective;
        let peak = costs.iter().map(|p| p.peak_command_v).fold(0.0, f64::max);
        let nominal = self.scenario(&gains, 0).ok();
        if c.within_voltage_limit {
            if let Some(limit) = nominal.as_ref().and_then(|s| s.voltage_limit) {
                violation += (peak / limit - 1.0).max(0.0);
            }
        }
        let (mut zeta, mut ts) = (f64::NAN, f64::NAN);
        if let Some(Ok(le)) = nominal.as_ref().map(|s| linear_equivalent(s, &s.model)) {
            let poles = le.poles();
            zeta = poles
                .iter()
                .map(|p| p.damping_ratio)
                .fold(f64::INFINITY, f64::min);
            ts = poles.iter().map(settling_time).fold(0.0, f64::max);
            if let Some(z) = c.min_damping_ratio {
                violation += ((z - zeta) / z).max(0.0);
            }
            if let Some(t) = c.max_settling_time {
                violation += (ts / t - 1.0).max(0.0);
            }
        }
        let base = if violation > 0.0 || !objective.is_finite() {
            INFEASIBLE + violation
        } else {
            objective
        };
        let merit = base + outside * (1.0 + base.abs());
        Ok(Evaluation {
            point: point.to_vec(),
            gains,
            objective,
            worst_plant,
            peak_command_v: peak,
            damping_ratio: zeta,
            settling_time_s: ts,
            violation,
            merit,
        })
    }
}
