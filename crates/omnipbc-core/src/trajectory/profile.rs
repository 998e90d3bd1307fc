//! Minimum-time motion through waypoints under velocity and acceleration limits (the
//! `profile` kind), in the manner of the bang-bang trajectories of RoboCup small-size robots.
//!
//! The path joins consecutive waypoints `[x, y, theta]` by straight segments in the pose
//! space and stops at each waypoint. Along segment `k` the pose is
//! `q(t) = q_k + (q_k+1 - q_k) sigma(t)` with one path parameter `sigma` from 0 to 1, so
//! the translation and the rotation start and arrive together. With `d` the segment's length
//! in the plane and `phi = |theta_k+1 - theta_k|`:
//!
//! - speed `|(x', y')| = d sigma' <= v_max`, rate `|theta'| = phi sigma' <= omega_max`, so
//!   `sigma' <= V = min(v_max / d, omega_max / phi)`;
//! - acceleration `d sigma'' <= a_max` and `phi sigma'' <= alpha_max` while speeding up,
//!   `d |sigma''| <= a_dec` and `phi |sigma''| <= alpha_max` while slowing down: `sigma'' <= A`,
//!   `-sigma'' <= A_dec`.
//!
//! The fastest rest-to-rest motion of `sigma` under these bounds is bang-bang in the
//! acceleration (Pontryagin): full acceleration `A`, cruise at `V` if it is reached, full
//! deceleration `A_dec`. Triangular (`V` not reached) when `V^2 (1/A + 1/A_dec) / 2 >= 1`,
//! peak `sqrt(2 A A_dec / (A + A_dec))`, duration `sqrt(2 (A + A_dec) / (A A_dec))`
//! (`2 sqrt(d / a)` when `A = A_dec = a / d`); trapezoidal otherwise, duration
//! `1/V + V/(2 A) + V/(2 A_dec)` (`d/v + v/a` when symmetric). Every switch of the
//! acceleration is a knot of the [`Piecewise`](super::Piecewise) result, hence a breakpoint an integrator stops
//! at. The arrival time is the last knot ([`Piecewise::end`](super::Piecewise::end)).

use super::piecewise::{Piece, TableError};
use crate::Real;

/// The limits of a `profile`: speed and acceleration in the plane (norms of `(x', y')` and
/// `(x'', y'')`) and, optionally, the deceleration and the heading's rate and acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<T> {
    /// m/s, > 0.
    pub speed: T,
    /// m/s^2 while speeding up, > 0.
    pub acceleration: T,
    /// m/s^2 while slowing down (`None`: `acceleration`).
    pub deceleration: Option<T>,
    /// rad/s (`None`: the heading follows the translation's profile unlimited).
    pub angular_rate: Option<T>,
    /// rad/s^2 (`None`: unlimited).
    pub angular_acceleration: Option<T>,
}

/// Why a profile cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProfileError {
    /// Fewer than two waypoints.
    TooFew,
    /// Waypoint `index` is not finite.
    NotFinite {
        /// 0-based.
        index: usize,
    },
    /// Waypoint `index` equals the one before it (a segment of zero length and no turn).
    Repeated {
        /// 0-based.
        index: usize,
    },
    /// Segment ending at waypoint `index` only turns, and no angular limit bounds it.
    TurnUnlimited {
        /// 0-based.
        index: usize,
    },
    /// The knot and piece buffers are too short: `needed` entries each.
    Capacity {
        /// Knots (and pieces) needed.
        needed: usize,
    },
    /// The times computed are not strictly increasing (limits so large or small that the
    /// arithmetic fails).
    Table(TableError),
}

impl core::fmt::Display for ProfileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ProfileError::TooFew => write!(f, "fewer than 2 waypoints"),
            ProfileError::NotFinite { index } => write!(f, "waypoint {index} is not finite"),
            ProfileError::Repeated { index } => {
                write!(f, "waypoint {index} repeats the one before it")
            }
            ProfileError::TurnUnlimited { index } => write!(
                f,
                "the segment to waypoint {index} only turns, and no angular limit bounds it"
            ),
            ProfileError::Capacity { needed } => write!(f, "buffers for {needed} knots needed"),
            ProfileError::Table(e) => write!(f, "{e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ProfileError {}

/// At most three pieces per segment: the knots a profile of `waypoints` points needs.
pub const fn knots_needed(waypoints: usize) -> usize {
    if waypoints < 2 {
        0
    } else {
        3 * (waypoints - 1) + 1
    }
}

/// The 1-D rest-to-rest bang-bang profile of `sigma` from 0 to 1: `(t_acc, t_cruise, t_dec,
/// peak rate)` under `sigma' <= v`, `sigma'' <= a`, `-sigma'' <= dec`.
pub fn unit_profile<T: Real>(v: T, a: T, dec: T) -> (T, T, T, T) {
    let two = T::lit(2.0);
    // sigma covered by accelerating to v and braking from it.
    let ramps = v * v * (T::one() / a + T::one() / dec) / two;
    if ramps >= T::one() {
        let peak = (two * a * dec / (a + dec)).sqrt();
        (peak / a, T::zero(), peak / dec, peak)
    } else {
        (v / a, (T::one() - ramps) / v, v / dec, v)
    }
}

/// Writes the minimum-time profile through `waypoints` (starting at rest at `start`, s)
/// into `knots` and `pieces`, and returns how many knots it used (and pieces: the last holds
/// the final waypoint exactly). The buffers need [`knots_needed`] entries each; headings are
/// taken as given (unwrap them first).
pub fn min_time_profile<T: Real>(
    waypoints: &[[T; 3]],
    limits: &Limits<T>,
    start: T,
    knots: &mut [T],
    pieces: &mut [Piece<T>],
) -> Result<usize, ProfileError> {
    if waypoints.len() < 2 {
        return Err(ProfileError::TooFew);
    }
    let needed = knots_needed(waypoints.len());
    if knots.len() < needed || pieces.len() < needed {
        return Err(ProfileError::Capacity { needed });
    }
    for (i, w) in waypoints.iter().enumerate() {
        if !w.iter().all(|x| x.to_f64().is_finite()) {
            return Err(ProfileError::NotFinite { index: i });
        }
    }
    let zero = T::zero();
    let two = T::lit(2.0);
    let dec_lin = limits.deceleration.unwrap_or(limits.acceleration);
    let mut t = start;
    let mut k = 0;
    knots[0] = t;
    for (j, pair) in waypoints.windows(2).enumerate() {
        let (p, q) = (pair[0], pair[1]);
        let delta = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let d = (delta[0] * delta[0] + delta[1] * delta[1]).sqrt();
        let phi = delta[2].abs();
        if d == zero && phi == zero {
            return Err(ProfileError::Repeated { index: j + 1 });
        }
        // The bounds on sigma', sigma'' and -sigma'' from every limit that applies.
        let mut v = None::<T>;
        let mut a = None::<T>;
        let mut dec = None::<T>;
        let tighten = |slot: &mut Option<T>, bound: T| {
            *slot = Some(match *slot {
                Some(s) if s <= bound => s,
                _ => bound,
            });
        };
        if d > zero {
            tighten(&mut v, limits.speed / d);
            tighten(&mut a, limits.acceleration / d);
            tighten(&mut dec, dec_lin / d);
        }
        if phi > zero {
            if let Some(w) = limits.angular_rate {
                tighten(&mut v, w / phi);
            }
            if let Some(al) = limits.angular_acceleration {
                tighten(&mut a, al / phi);
                tighten(&mut dec, al / phi);
            }
        }
        let (Some(a), Some(dec)) = (a, dec) else {
            return Err(ProfileError::TurnUnlimited { index: j + 1 });
        };
        // Without a rate bound (a pure turn with only an angular acceleration limit) the
        // profile is triangular: any V above its peak.
        let v = v.unwrap_or_else(|| (two * a * dec / (a + dec)).sqrt() * two);
        let (t1, t2, t3, peak) = unit_profile(v, a, dec);
        // sigma, sigma', sigma''/2 at the start of each phase.
        let s1 = a * t1 * t1 / two;
        let s2 = s1 + peak * t2;
        let phases = [
            (t1, zero, zero, a / two),
            (t2, s1, peak, zero),
            (t3, s2, peak, -dec / two),
        ];
        for (dur, s0, sd0, half_acc) in phases {
            if dur <= zero {
                continue;
            }
            let piece = core::array::from_fn(|axis| {
                [
                    p[axis] + delta[axis] * s0,
                    delta[axis] * sd0,
                    delta[axis] * half_acc,
                    zero,
                ]
            });
            pieces[k] = piece;
            t += dur;
            k += 1;
            knots[k] = t;
        }
        // The segment ends exactly at its waypoint: the next piece starts from it.
    }
    let last = waypoints[waypoints.len() - 1];
    pieces[k] = core::array::from_fn(|axis| [last[axis], zero, zero, zero]);
    let used = k + 1;
    super::piecewise::Piecewise::new(&knots[..used], &pieces[..used])
        .map_err(ProfileError::Table)?;
    Ok(used)
}
