//! Piecewise-cubic references over borrowed tables: the splines of the `waypoints` and `file`
//! kinds and the velocity profiles of the `profile` kind ([`super::profile`]).
//!
//! # Why borrowed slices
//!
//! A logged run or a planner's output may have thousands of rows, which no fixed-capacity
//! type of the core can hold without reserving the worst case on every target. The core
//! therefore owns no table: [`Piecewise`] reads a knot slice and a coefficient slice that its
//! caller owns (a `static` table in a firmware, a `Vec` in the simulator), and the routines
//! that fill them ([`cubic_spline`], [`super::profile::min_time_profile`]) write into
//! caller-provided buffers. Nothing allocates; evaluation is a binary search and a Horner
//! step per axis.
//!
//! # The spline
//!
//! [`cubic_spline`] is the interpolating cubic spline: one cubic per interval, equal to the
//! data at every knot, twice continuously differentiable (C2) across the knots, with either
//! **clamped** ends (given end velocities, default at rest) or **natural** ends
//! (`q'' = 0` at both ends). Its first and second derivatives are the analytic derivatives of
//! the cubics, so eq. (11)'s feedforward `M q_d'' + (C + D) q_d'` is exact for the spline. For a
//! smooth `f` sampled at knots at most `h` apart, the clamped spline with the exact end
//! velocities satisfies (Hall and Meyer, J. Approx. Theory 16, 1976)
//! `|s - f| <= 5/384 h^4 max|f''''|`, `|s' - f'| <= 1/24 h^3 max|f''''|`,
//! `|s'' - f''| <= 3/8 h^2 max|f''''|`.
//!
//! Outside the knots the reference holds the end pose at rest: `q_d = q(t_0)` before the
//! first knot and `q(t_n)` after the last, with zero velocity and acceleration. The tables
//! hold one piece per knot: `pieces[i]` on `[t_i, t_i+1)` for `i < n`, and `pieces[n]` the pose
//! held from `t_n` on (its constant coefficients; the rest are zero), so that the last
//! waypoint is reproduced exactly rather than as the last cubic evaluated at its end. Every knot is
//! a breakpoint ([`Trajectory::next_breakpoint`]): the third derivative jumps there, so an
//! integrator stops on it.

use super::{RefSample, Trajectory};
use crate::Real;
use nalgebra::Vector3;

/// One cubic per axis on `[t_i, t_i+1)`: `q_j(t) = c[j][0] + c[j][1] s + c[j][2] s^2 +
/// c[j][3] s^3`, `s = t - t_i`, axes `x, y, theta` (m, m, rad).
pub type Piece<T> = [[T; 4]; 3];

/// A table that cannot be a piecewise reference, or a spline that cannot be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableError {
    /// Fewer than two knots (a spline needs at least one interval).
    TooFew {
        /// The number of knots given.
        knots: usize,
    },
    /// Knot `index` is not finite, or not strictly after the one before it.
    NotIncreasing {
        /// The index of the offending knot (0-based).
        index: usize,
    },
    /// A value (pose or end velocity) is not finite: row `index`.
    NotFinite {
        /// The row (0-based).
        index: usize,
    },
    /// The slices' lengths do not fit (`pieces = knots`, the scratch `2 knots`).
    Length {
        /// The length needed.
        needed: usize,
        /// The length given.
        given: usize,
    },
}

impl core::fmt::Display for TableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TableError::TooFew { knots } => {
                write!(f, "found {knots} rows, expected at least 2")
            }
            TableError::NotIncreasing { index } => write!(
                f,
                "time of row {index} is not finite or not strictly after the row before"
            ),
            TableError::NotFinite { index } => write!(f, "row {index} is not finite"),
            TableError::Length { needed, given } => {
                write!(f, "a buffer of length {given}, expected {needed}")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for TableError {}

/// A piecewise-cubic reference over borrowed knots and pieces (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piecewise<'a, T> {
    knots: &'a [T],
    pieces: &'a [Piece<T>],
}

fn check_knots<T: Real>(knots: &[T]) -> Result<(), TableError> {
    if knots.len() < 2 {
        return Err(TableError::TooFew { knots: knots.len() });
    }
    for (i, k) in knots.iter().enumerate() {
        let finite = k.to_f64().is_finite();
        if !finite || (i > 0 && *k <= knots[i - 1]) {
            return Err(TableError::NotIncreasing { index: i });
        }
    }
    Ok(())
}

impl<'a, T: Real> Piecewise<'a, T> {
    /// The reference of `pieces[i]` on `[knots[i], knots[i+1])` and the pose of
    /// `pieces[n]` held from the last knot on; knots strictly increasing and finite,
    /// `pieces.len() == knots.len()`.
    pub fn new(knots: &'a [T], pieces: &'a [Piece<T>]) -> Result<Self, TableError> {
        check_knots(knots)?;
        if pieces.len() != knots.len() {
            return Err(TableError::Length {
                needed: knots.len(),
                given: pieces.len(),
            });
        }
        Ok(Piecewise { knots, pieces })
    }

    /// The reference over tables already checked by [`Piecewise::new`] (or built by
    /// [`cubic_spline`] or [`super::profile::min_time_profile`]): only the lengths are
    /// checked here (O(1), for a caller that keeps the tables and views them at every
    /// sample). Knots that are not increasing give a meaningless reference, never a panic.
    pub fn from_parts(knots: &'a [T], pieces: &'a [Piece<T>]) -> Option<Self> {
        (knots.len() >= 2 && pieces.len() == knots.len()).then_some(Piecewise { knots, pieces })
    }

    /// The first knot, s.
    pub fn start(&self) -> T {
        self.knots[0]
    }

    /// The last knot, s: where the reference comes to its final pose (a `profile`'s
    /// arrival time).
    pub fn end(&self) -> T {
        self.knots[self.knots.len() - 1]
    }

    /// The knots, s.
    pub fn knots(&self) -> &'a [T] {
        self.knots
    }

    /// The pieces.
    pub fn pieces(&self) -> &'a [Piece<T>] {
        self.pieces
    }

    /// The pose at knot `i` (the constant coefficients of `pieces[i]`).
    fn pose_at_knot(&self, i: usize) -> Vector3<T> {
        let c = &self.pieces[i];
        Vector3::new(c[0][0], c[1][0], c[2][0])
    }
}

/// Position, velocity and acceleration of one piece at `s` (Horner).
fn eval<T: Real>(c: &Piece<T>, s: T) -> (Vector3<T>, Vector3<T>, Vector3<T>) {
    let two = T::lit(2.0);
    let three = T::lit(3.0);
    let six = T::lit(6.0);
    let axis = |a: &[T; 4]| {
        (
            a[0] + s * (a[1] + s * (a[2] + s * a[3])),
            a[1] + s * (two * a[2] + s * three * a[3]),
            two * a[2] + six * a[3] * s,
        )
    };
    let (x, y, z) = (axis(&c[0]), axis(&c[1]), axis(&c[2]));
    (
        Vector3::new(x.0, y.0, z.0),
        Vector3::new(x.1, y.1, z.1),
        Vector3::new(x.2, y.2, z.2),
    )
}

impl<T: Real> Trajectory<T> for Piecewise<'_, T> {
    fn sample(&self, t: T) -> RefSample<T> {
        let n = self.knots.len() - 1;
        let at_rest = |q: Vector3<T>| RefSample {
            q,
            q_dot: Vector3::zeros(),
            q_ddot: Vector3::zeros(),
        };
        if t < self.knots[0] {
            return at_rest(self.pose_at_knot(0));
        }
        if t >= self.knots[n] {
            return at_rest(self.pose_at_knot(n));
        }
        // The piece whose interval holds t (right-continuous at the knots).
        let i = (self.knots.partition_point(|k| *k <= t))
            .saturating_sub(1)
            .min(n - 1);
        let (q, q_dot, q_ddot) = eval(&self.pieces[i], t - self.knots[i]);
        RefSample { q, q_dot, q_ddot }
    }

    fn next_breakpoint(&self, t: T) -> Option<T> {
        let i = self.knots.partition_point(|k| *k <= t);
        self.knots.get(i).copied()
    }
}

/// The end conditions of a cubic spline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ends<T> {
    /// `q'' = 0` at both ends.
    Natural,
    /// The velocity at the first and at the last knot (`[x', y', theta']`), e.g. zero: the
    /// robot starts and stops at rest.
    Clamped {
        /// m/s, m/s, rad/s at the first knot.
        start: [T; 3],
        /// m/s, m/s, rad/s at the last knot.
        end: [T; 3],
    },
}

/// The interpolating cubic spline of the poses `values` at `times` with the end conditions
/// `ends`, written into `pieces` (length `times.len()`: the last holds the final pose). `scratch` (length at least
/// `2 times.len()`) holds the tridiagonal solve. No allocation; O(n).
///
/// The spline is computed from its second derivatives `m_i` at the knots (the "moments"):
/// for interior knots `h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = 6 (d_i - d_{i-1})`
/// with `d_i = (y_{i+1} - y_i) / h_i`; clamped ends `2 h_0 m_0 + h_0 m_1 = 6 (d_0 - v_0)` and
/// `h_{n-1} m_{n-1} + 2 h_{n-1} m_n = 6 (v_n - d_{n-1})`; natural ends `m_0 = m_n = 0`. The
/// system is strictly diagonally dominant, so the Thomas algorithm needs no pivoting. Each
/// piece starts with the data value itself (`c[j][0] = y_i`), so the spline reproduces every
/// knot exactly.
pub fn cubic_spline<T: Real>(
    times: &[T],
    values: &[[T; 3]],
    ends: Ends<T>,
    scratch: &mut [T],
    pieces: &mut [Piece<T>],
) -> Result<(), TableError> {
    check_knots(times)?;
    let n1 = times.len();
    let n = n1 - 1;
    if values.len() != n1 {
        return Err(TableError::Length {
            needed: n1,
            given: values.len(),
        });
    }
    if pieces.len() != n1 {
        return Err(TableError::Length {
            needed: n1,
            given: pieces.len(),
        });
    }
    if scratch.len() < 2 * n1 {
        return Err(TableError::Length {
            needed: 2 * n1,
            given: scratch.len(),
        });
    }
    for (i, v) in values.iter().enumerate() {
        if !v.iter().all(|x| x.to_f64().is_finite()) {
            return Err(TableError::NotFinite { index: i });
        }
    }
    if let Ends::Clamped { start, end } = ends {
        if !start
            .iter()
            .chain(end.iter())
            .all(|x| x.to_f64().is_finite())
        {
            return Err(TableError::NotFinite { index: 0 });
        }
    }
    let (cp, rest) = scratch.split_at_mut(n1);
    let dp = &mut rest[..n1];
    let zero = T::zero();
    let two = T::lit(2.0);
    let six = T::lit(6.0);
    let h = |i: usize| times[i + 1] - times[i];
    for axis in 0..3 {
        let y = |i: usize| values[i][axis];
        let slope = |i: usize| (y(i + 1) - y(i)) / h(i);
        // Row i: a_i m_{i-1} + b_i m_i + c_i m_{i+1} = r_i.
        let row = |i: usize| -> (T, T, T, T) {
            if i == 0 {
                match ends {
                    Ends::Natural => (zero, T::one(), zero, zero),
                    Ends::Clamped { start, .. } => {
                        (zero, two * h(0), h(0), six * (slope(0) - start[axis]))
                    }
                }
            } else if i == n {
                match ends {
                    Ends::Natural => (zero, T::one(), zero, zero),
                    Ends::Clamped { end, .. } => (
                        h(n - 1),
                        two * h(n - 1),
                        zero,
                        six * (end[axis] - slope(n - 1)),
                    ),
                }
            } else {
                (
                    h(i - 1),
                    two * (h(i - 1) + h(i)),
                    h(i),
                    six * (slope(i) - slope(i - 1)),
                )
            }
        };
        // Forward sweep.
        for i in 0..n1 {
            let (a, b, c, r) = row(i);
            if i == 0 {
                cp[0] = c / b;
                dp[0] = r / b;
            } else {
                let denom = b - a * cp[i - 1];
                cp[i] = c / denom;
                dp[i] = (r - a * dp[i - 1]) / denom;
            }
        }
        // Back substitution: the moments overwrite dp.
        for i in (0..n).rev() {
            let next = dp[i + 1];
            dp[i] -= cp[i] * next;
        }
        pieces[n][axis] = [y(n), zero, zero, zero];
        for (i, p) in pieces[..n].iter_mut().enumerate() {
            let (m0, m1, hi) = (dp[i], dp[i + 1], h(i));
            p[axis] = [
                y(i),
                slope(i) - hi * (two * m0 + m1) / six,
                m0 / two,
                (m1 - m0) / (six * hi),
            ];
        }
    }
    Ok(())
}

/// Unwraps headings in place: each `theta_i` (index 2) is replaced by the angle equal to it
/// modulo `2 pi` that is nearest to `theta_{i-1}`, so that a table that wraps at `+-pi` turns
/// the short way. A turn of more than half a revolution between two rows needs rows between.
pub fn unwrap_headings<T: Real>(values: &mut [[T; 3]]) {
    let two_pi = T::two_pi();
    for i in 1..values.len() {
        let prev = values[i - 1][2];
        let d = values[i][2] - prev;
        let wrapped = d - two_pi * (d / two_pi).round();
        values[i][2] = prev + wrapped;
    }
}
