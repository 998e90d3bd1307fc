//! Gains by design (`omnipbc tune`, docs/tune.md): Nelder-Mead (`argmin`) over the
//! `[tune]` table's gains, in normalised log coordinates, minimising the worst case (or a
//! quantile) of a weighted objective over an uncertainty set of plants, under the voltage
//! limit and the linear equivalent's damping or settling time.
//!
//! Files in the tune directory:
//! - `tune.json`: the scenario text the tune is made of; a resumed tune must match.
//! - `evals.csv`: the journal, one row per cost evaluation in evaluation order, flushed as
//!   each finishes. Nelder-Mead is deterministic, so a resumed tune asks for the same points
//!   in the same order and reads their costs back from the journal (a torn last line is
//!   dropped): the result is the same byte for byte.

mod eval;
mod journal;
mod text;

pub use eval::{Evaluation, PlantCost, Tuner, INFEASIBLE};
pub use journal::{header, journal_path, TUNE_FILE};
pub use text::tuned_text;

use crate::scenario::ScenarioError;
use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// A tune that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// The scenario has no `[tune]` table.
    #[error("{file}: tune: found no [tune] table, expected one (docs/tune.md)")]
    NoTable {
        /// The scenario file.
        file: String,
    },
    /// A constraint on the linear equivalent for a kind that has none.
    #[error("{file}: tune.constraints.{key}: found kind \"{kind}\", which has no linear equivalent ({reason}), expected a kind with one or no {key}")]
    NoEquivalent {
        /// The scenario file.
        file: String,
        /// The constraint's key.
        key: &'static str,
        /// The controller kind.
        kind: &'static str,
        /// Why the kind has none.
        reason: &'static str,
    },
    /// A plant of the set or a candidate's scenario is invalid.
    #[error("{source}")]
    Scenario {
        #[source]
        /// The scenario error (its file names the plant and the values).
        source: ScenarioError,
    },
    /// A key of the set that cannot be set in the scenario.
    #[error("{context}: {message}")]
    Key {
        /// The plant and key.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// The directory holds another tune.
    #[error("{}: found a different tune (other scenario text), expected the same tune to resume", dir.display())]
    DifferentTune {
        /// The tune directory.
        dir: PathBuf,
    },
    /// A tune file that does not read as one (the journal's errors are a sweep journal's).
    #[error("{source}")]
    File {
        #[source]
        /// What is wrong with the file, and where.
        source: crate::sweep::SweepError,
    },
    /// Reading or writing the tune's files failed.
    #[error("{path}: {message}")]
    Io {
        /// The file or directory.
        path: String,
        /// The I/O error, as text.
        message: String,
    },
    /// The optimiser failed for a reason other than the budget.
    #[error("the optimiser: {0}")]
    Optimiser(String),
}

pub(crate) fn io(path: &Path, e: impl std::fmt::Display) -> TuneError {
    TuneError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Options of [`execute`].
pub struct Options<'a> {
    /// Called after each evaluation with its index and the best merit so far.
    pub on_eval: &'a (dyn Fn(usize, f64) + Sync),
    /// Stop once this many new evaluations were made (an interruption, for tests).
    pub stop_after: Option<usize>,
    /// Discard an existing tune in the directory instead of resuming it.
    pub restart: bool,
}

/// What [`execute`] found.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Every evaluation, in order.
    pub evals: Vec<Evaluation>,
    /// The index of the best one (lowest merit, the first of equals).
    pub best: usize,
    /// Read back from the journal.
    pub resumed: usize,
    /// False if [`Options::stop_after`] stopped the tune before it finished.
    pub complete: bool,
}

/// Why the cost function stopped the optimiser.
#[derive(Debug, thiserror::Error)]
enum Stop {
    #[error("the budget of evaluations is spent")]
    Budget,
    #[error("interrupted")]
    Interrupted,
    #[error("{0}")]
    Failed(String),
}

struct Problem<'a> {
    tuner: &'a Tuner,
    journal: Mutex<journal::Journal>,
    evals: Mutex<Vec<Evaluation>>,
    fresh: Mutex<usize>,
    error: Mutex<Option<TuneError>>,
    opt: &'a Options<'a>,
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, s: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let mut evals = self.evals.lock().unwrap_or_else(|p| p.into_inner());
        let k = evals.len();
        if k >= self.tuner.table.budget {
            return Err(Stop::Budget.into());
        }
        let mut journal = self.journal.lock().unwrap_or_else(|p| p.into_inner());
        let e = match journal.recorded(k, s) {
            Some(e) => e,
            None => {
                let mut fresh = self.fresh.lock().unwrap_or_else(|p| p.into_inner());
                if self.opt.stop_after.is_some_and(|n| *fresh >= n) {
                    return Err(Stop::Interrupted.into());
                }
                let e = match self.tuner.evaluate(s).and_then(|e| {
                    journal.append(k, &e)?;
                    Ok(e)
                }) {
                    Ok(e) => e,
                    Err(err) => {
                        let text = err.to_string();
                        *self.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(err);
                        return Err(Stop::Failed(text).into());
                    }
                };
                *fresh += 1;
                e
            }
        };
        let merit = e.merit;
        evals.push(e);
        let best = evals.iter().map(|e| e.merit).fold(f64::INFINITY, f64::min);
        (self.opt.on_eval)(k, best);
        Ok(merit)
    }
}

/// The first simplex vertex's offset in normalised coordinates (a quarter of each gain's
/// log range).
pub const SIMPLEX_STEP: f64 = 0.25;
/// Nelder-Mead stops when the standard deviation of the simplex's costs falls below this.
pub const SD_TOLERANCE: f64 = 1e-9;

/// Runs (or resumes) the tune in `dir`.
pub fn execute(tuner: &Tuner, dir: &Path, opt: &Options<'_>) -> Result<Outcome, TuneError> {
    let journal = journal::Journal::open(dir, tuner, opt.restart)?;
    let resumed = journal.len();
    let x0 = tuner.start();
    let mut simplex = vec![x0.clone()];
    for i in 0..x0.len() {
        let mut v = x0.clone();
        v[i] = if v[i] + SIMPLEX_STEP <= 1.0 {
            v[i] + SIMPLEX_STEP
        } else {
            v[i] - SIMPLEX_STEP
        };
        simplex.push(v);
    }
    let problem = Problem {
        tuner,
        journal: Mutex::new(journal),
        evals: Mutex::new(Vec::new()),
        fresh: Mutex::new(0),
        error: Mutex::new(None),
        opt,
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(SD_TOLERANCE)
        .map_err(|e| TuneError::Optimiser(e.to_string()))?;
    let run = Executor::new(&problem, solver)
        .configure(|state| state.max_iters(tuner.table.budget as u64))
        .run()
        .map(|_| ());
    if let Some(e) = problem
        .error
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .take()
    {
        return Err(e);
    }
    let complete = match run {
        Ok(()) => true,
        Err(e) => match e.downcast_ref::<Stop>() {
            Some(Stop::Budget) => true,
            Some(Stop::Interrupted) => false,
            _ => return Err(TuneError::Optimiser(e.to_string())),
        },
    };
    let evals = problem
        .evals
        .into_inner()
        .unwrap_or_else(|p| p.into_inner());
    let best = (0..evals.len())
        .min_by(|a, b| evals[*a].merit.total_cmp(&evals[*b].merit).then(a.cmp(b)))
        .unwrap_or(0);
    Ok(Outcome {
        evals,
        best,
        resumed,
        complete,
    })
}

impl<'a> CostFunction for &Problem<'a> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, s: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        (**self).cost(s)
    }
}
