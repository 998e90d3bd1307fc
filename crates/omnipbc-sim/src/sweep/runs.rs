//! A prepared sweep: the base scenario parsed once, each run's scenario built by patching
//! its keys and re-validated, and one run turned into a CSV row.

use super::keys::set_key;
use super::spec::{metric_fields, run_seed, SweepSpec};
use super::SweepError;
use crate::reference::ReferenceSamples;
use crate::report;
use crate::scenario::{checks, Scenario};
use rayon::prelude::*;

/// A spec with its base scenario parsed and every run's scenario validated.
pub struct Prepared {
    /// The sweep spec.
    pub spec: SweepSpec,
    base: toml::Value,
    /// Every run's key values, run after run (`SweepSpec::flat_points`).
    points: Vec<f64>,
    /// Run 0's reference at its rows, read by every run with the same reference.
    reference: Option<ReferenceSamples>,
}

impl Prepared {
    /// Validates the spec and every run's scenario (an error names the run and its values:
    /// the first failing run in run order). The runs are validated in parallel on the
    /// current rayon pool: call it inside [`super::with_threads`] to keep it to a sweep's
    /// thread count.
    pub fn new(spec: SweepSpec) -> Result<Prepared, SweepError> {
        spec.check()?;
        let base: toml::Value = toml::from_str(&spec.base).map_err(|e| SweepError::Key {
            context: spec.file.clone(),
            message: format!("not a TOML document: {e}"),
        })?;
        let points = spec.flat_points();
        let mut p = Prepared {
            spec,
            base,
            points,
            reference: None,
        };
        if p.spec.total_runs() == 0 {
            return Ok(p);
        }
        // Run 0 with every check; the others share its check of the reference over the run
        // where they can (a sweep of gains or of the robot leaves the reference as it is).
        let first = p.scenario(0)?;
        let first_error = (1..p.spec.total_runs())
            .into_par_iter()
            .find_map_first(|i| p.checked(i, Some(&first)).err());
        match first_error {
            Some(e) => Err(e),
            None => {
                // One run reads its reference once: nothing to share.
                if p.spec.total_runs() > 1 {
                    p.reference = report::reference_samples(&first);
                }
                Ok(p)
            }
        }
    }

    /// Run `i`'s values, one per axis.
    pub fn point(&self, i: usize) -> &[f64] {
        let d = self.spec.axes.len();
        &self.points[i * d..(i + 1) * d]
    }

    /// The scenario of run `i`, validated.
    pub fn scenario(&self, i: usize) -> Result<Scenario, SweepError> {
        self.checked(i, None)
    }

    /// The scenario of run `i` with the whole-run checks, the reference's shared with
    /// `passed` (a scenario that passed them) where [`checks::shares_reference_check`].
    fn checked(&self, i: usize, passed: Option<&Scenario>) -> Result<Scenario, SweepError> {
        let s = self.build(i)?;
        let reference = passed.is_none_or(|p| !checks::shares_reference_check(&s, p));
        s.whole_run_checks(&self.context(i), reference)
            .map_err(|source| SweepError::Scenario { source })?;
        Ok(s)
    }

    /// How errors name run `i`: the file and the run's values.
    fn context(&self, i: usize) -> String {
        let kv: Vec<String> = self
            .spec
            .axes
            .iter()
            .zip(self.point(i))
            .map(|(a, x)| format!("{} = {x}", a.key))
            .collect();
        format!("{} (sweep run {i}: {})", self.spec.file, kv.join(", "))
    }

    /// The scenario of run `i` with its keys validated, without the whole-run checks
    /// (which [`Prepared::new`] runs before the first run).
    fn build(&self, i: usize) -> Result<Scenario, SweepError> {
        let mut v = self.base.clone();
        let vals = self.point(i);
        let context = || self.context(i);
        for (a, x) in self.spec.axes.iter().zip(vals) {
            set_key(&mut v, &a.key, *x).map_err(|m| SweepError::Key {
                context: format!("{}: {}", context(), a.key),
                message: m,
            })?;
        }
        if let Some(k) = &self.spec.seed_key {
            // Seeds are written as TOML integers (exact below 2^63).
            let seed = (run_seed(self.spec.seed, i) >> 1) as i64;
            set_key(&mut v, k, 0.0).map_err(|m| SweepError::Key {
                context: k.clone(),
                message: m,
            })?;
            set_seed(&mut v, k, seed);
        }
        // A `file` trajectory's path is relative to the base scenario's file.
        let dir = std::path::Path::new(&self.spec.file).parent();
        Scenario::from_document(v, &context(), dir)
            .map_err(|source| SweepError::Scenario { source })
    }

    /// Simulates run `i` and formats its CSV row.
    pub fn run_row(&self, i: usize) -> Result<String, SweepError> {
        // `new` ran the whole-run checks of run i's scenario.
        let s = self.build(i)?;
        let run = report::run_sharing(&s, self.reference.as_ref());
        let mut f: Vec<String> = vec![i.to_string(), run_seed(self.spec.seed, i).to_string()];
        f.extend(self.point(i).iter().map(|x| x.to_string()));
        // The row reads only what its columns report (`metrics_for_row`).
        f.extend(metric_fields(&run.metrics_for_row()));
        Ok(f.join(","))
    }
}

fn set_seed(root: &mut toml::Value, key: &str, seed: i64) {
    let mut cur = root;
    let segs: Vec<&str> = key.split('.').collect();
    for seg in &segs[..segs.len() - 1] {
        match cur.get_mut(*seg) {
            Some(v) => cur = v,
            None => return,
        }
    }
    if let Some(t) = cur.as_table_mut() {
        t.insert(segs[segs.len() - 1].to_string(), toml::Value::Integer(seed));
    }
}
