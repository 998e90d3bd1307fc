//! A scenario's reference: an analytic [`Reference`] of the core, or a tabulated one (the
//! `waypoints`, `file` and `profile` kinds) whose tables this module owns and lends to the
//! core's [`Piecewise`] at every sample (docs/scenario.md, `[trajectory]`).

use omnipbc_core::trajectory::{
    cubic_spline, min_time_profile, profile, unwrap_headings, Ends, Limits, Piece, Piecewise,
    ProfileError, TableError,
};
use omnipbc_core::{RefSample, Reference, Trajectory};

/// The tables of a piecewise-cubic reference: knots (s) and one cubic per interval and axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    knots: Vec<f64>,
    pieces: Vec<Piece<f64>>,
}

impl Table {
    /// The C2 cubic spline through `rows` (`[t, x, y, theta]`, headings unwrapped first).
    pub fn spline(rows: &[[f64; 4]], ends: Ends<f64>) -> Result<Table, TableError> {
        let knots: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        let mut values: Vec<[f64; 3]> = rows.iter().map(|r| [r[1], r[2], r[3]]).collect();
        unwrap_headings(&mut values);
        let n = rows.len();
        let mut scratch = vec![0.0; 2 * n];
        let mut pieces = vec![[[0.0; 4]; 3]; n];
        cubic_spline(&knots, &values, ends, &mut scratch, &mut pieces)?;
        Ok(Table { knots, pieces })
    }

    /// The minimum-time profile through `poses` (`[x, y, theta]`, headings unwrapped first)
    /// under `limits`, starting at rest at `start` s.
    pub fn profile(
        poses: &[[f64; 3]],
        limits: &Limits<f64>,
        start: f64,
    ) -> Result<Table, ProfileError> {
        let mut values = poses.to_vec();
        unwrap_headings(&mut values);
        let cap = profile::knots_needed(values.len()).max(1);
        let mut knots = vec![0.0; cap];
        let mut pieces = vec![[[0.0; 4]; 3]; cap];
        let used = min_time_profile(&values, limits, start, &mut knots, &mut pieces)?;
        knots.truncate(used);
        pieces.truncate(used);
        Ok(Table { knots, pieces })
    }

    /// The core's view of the tables.
    pub fn view(&self) -> Option<Piecewise<'_, f64>> {
        Piecewise::from_parts(&self.knots, &self.pieces)
    }

    /// The knots, s.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }
}

/// Which `[trajectory] kind` a tabulated reference came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableKind {
    /// `waypoints`: timed poses in the scenario.
    Waypoints,
    /// `file`: timed poses in a CSV file.
    File,
    /// `profile`: poses traversed in minimum time under limits.
    Profile,
}

/// The reference of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioReference {
    /// `circle`, `lemniscate`, `line`, `hold` with a heading law.
    Analytic(Reference<f64>),
    /// `waypoints`, `file`, `profile`.
    Tabulated {
        /// The kind it came from.
        kind: TableKind,
        /// Its tables.
        table: Table,
    },
}

impl ScenarioReference {
    /// A `profile`'s arrival time at its last pose, s (the last knot); `None` for the other
    /// kinds.
    pub fn arrival_time(&self) -> Option<f64> {
        match self {
            ScenarioReference::Tabulated {
                kind: TableKind::Profile,
                table,
            } => table.knots.last().copied(),
            _ => None,
        }
    }
}

impl From<Reference<f64>> for ScenarioReference {
    fn from(r: Reference<f64>) -> Self {
        ScenarioReference::Analytic(r)
    }
}

impl Trajectory<f64> for ScenarioReference {
    fn sample(&self, t: f64) -> RefSample<f64> {
        match self {
            ScenarioReference::Analytic(r) => r.sample(t),
            ScenarioReference::Tabulated { table, .. } => match table.view() {
                Some(p) => p.sample(t),
                // Not reachable: a table is built with matching lengths.
                None => RefSample {
                    q: nalgebra::Vector3::repeat(f64::NAN),
                    q_dot: nalgebra::Vector3::repeat(f64::NAN),
                    q_ddot: nalgebra::Vector3::repeat(f64::NAN),
                },
            },
        }
    }

    fn next_breakpoint(&self, t: f64) -> Option<f64> {
        match self {
            ScenarioReference::Analytic(r) => r.next_breakpoint(t),
            ScenarioReference::Tabulated { table, .. } => {
                table.view().and_then(|p| p.next_breakpoint(t))
            }
        }
    }
}

/// A reference's samples at the instants `k dt`, formed once and read by many runs of the
/// same reference (the runs of a sweep of gains or of the robot, a tuner's evaluations):
/// those runs read the circle's `sin_cos` or the table's cubic from memory instead of
/// evaluating them again at every sample.
///
/// A run reads the same numbers either way: [`Shared::sample`] returns a stored sample
/// only at an instant whose bits are exactly those it was formed at (the simulator's
/// `k as f64 * dt`, the same product), and only for a run whose reference equals the one
/// stored ([`ReferenceSamples::of`]); everywhere else it evaluates the reference.
#[derive(Clone, Debug)]
pub struct ReferenceSamples {
    reference: ScenarioReference,
    dt: f64,
    /// `1 / dt`, to find the index of an instant.
    per_dt: f64,
    samples: Vec<RefSample<f64>>,
}

impl ReferenceSamples {
    /// The most samples kept (7.2 MB): a longer run reads its reference as it goes.
    pub const MAX_SAMPLES: usize = 100_000;

    /// The samples of `reference` at `k dt` for `k = 0..=intervals`; `None` (nothing to
    /// share) when `dt` is not a positive finite number or there would be more than
    /// [`Self::MAX_SAMPLES`].
    pub fn new(reference: &ScenarioReference, dt: f64, intervals: usize) -> Option<Self> {
        if !(dt.is_finite() && dt > 0.0) || intervals >= Self::MAX_SAMPLES {
            return None;
        }
        let samples = (0..=intervals)
            .map(|k| reference.sample(k as f64 * dt))
            .collect();
        Some(ReferenceSamples {
            reference: reference.clone(),
            dt,
            per_dt: 1.0 / dt,
            samples,
        })
    }

    /// These samples if they are `reference`'s (an equal reference: the same kind, numbers
    /// and tables), else `None`.
    pub fn of(&self, reference: &ScenarioReference) -> Option<&Self> {
        (self.reference == *reference).then_some(self)
    }

    /// The stored sample at `t` if `t` is exactly one of the instants `k dt`.
    #[inline]
    pub fn stored(&self, t: f64) -> Option<&RefSample<f64>> {
        // The nearest index (a saturating conversion: NaN and negative `t` give 0, which the
        // comparison of bits then refuses unless `t` is `+0.0`).
        let k = (t * self.per_dt + 0.5) as usize;
        let s = self.samples.get(k)?;
        ((k as f64 * self.dt).to_bits() == t.to_bits()).then_some(s)
    }
}

/// A run's reference, read from [`ReferenceSamples`] where they hold it.
#[derive(Clone, Copy, Debug)]
pub struct Shared<'a> {
    reference: &'a ScenarioReference,
    /// `Some` only for samples of `reference` itself ([`Shared::new`]).
    samples: Option<&'a ReferenceSamples>,
}

impl<'a> Shared<'a> {
    /// `reference`, read from `samples` if they are its own ([`ReferenceSamples::of`]);
    /// samples of another reference are not read.
    pub fn new(reference: &'a ScenarioReference, samples: Option<&'a ReferenceSamples>) -> Self {
        Shared {
            reference,
            samples: samples.and_then(|r| r.of(reference)),
        }
    }
}

impl Trajectory<f64> for Shared<'_> {
    #[inline]
    fn sample(&self, t: f64) -> RefSample<f64> {
        match self.samples.and_then(|s| s.stored(t)) {
            Some(r) => *r,
            None => self.reference.sample(t),
        }
    }

    fn next_breakpoint(&self, t: f64) -> Option<f64> {
        self.reference.next_breakpoint(t)
    }
}
