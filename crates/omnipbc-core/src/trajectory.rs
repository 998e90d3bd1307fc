//! Reference trajectories with analytic position, velocity and acceleration (the contract's
//! `[trajectory]` table). The reference is right-continuous at breakpoints; at a velocity jump
//! the impulse in the acceleration is not applied (`q_ddot` is 0 there).

use crate::Real;
use nalgebra::Vector3;

pub mod piecewise;
pub mod profile;

pub use piecewise::{cubic_spline, unwrap_headings, Ends, Piece, Piecewise, TableError};
pub use profile::{min_time_profile, Limits, ProfileError};

/// One sample of the reference: `q_d`, `q_d'`, `q_d''` in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefSample<T: Real> {
    /// `q_d = [x, y, theta]`: m, m, rad.
    pub q: Vector3<T>,
    /// `q_d'`: m/s, m/s, rad/s.
    pub q_dot: Vector3<T>,
    /// `q_d''`: m/s^2, m/s^2, rad/s^2 (0 at a velocity jump).
    pub q_ddot: Vector3<T>,
}

/// Something that gives the desired pose and its derivatives at time `t` (s).
pub trait Trajectory<T: Real> {
    /// The reference at `t`.
    fn sample(&self, t: T) -> RefSample<T>;
    /// The first instant strictly after `t` where the reference is not smooth (an integrator
    /// should stop there), if any.
    fn next_breakpoint(&self, _t: T) -> Option<T> {
        None
    }
}

impl<T: Real, R: Trajectory<T> + ?Sized> Trajectory<T> for &R {
    fn sample(&self, t: T) -> RefSample<T> {
        (**self).sample(t)
    }
    fn next_breakpoint(&self, t: T) -> Option<T> {
        (**self).next_breakpoint(t)
    }
}

/// The path of the robot's centre in the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Path<T> {
    /// `x = cx + radius cos(2 pi t / period + phase)`, `y = cy + radius sin(..)`.
    Circle {
        /// m.
        radius: T,
        /// s, one revolution.
        period: T,
        /// `[cx, cy]`, m.
        center: [T; 2],
        /// rad, the angle at t = 0.
        phase: T,
    },
    /// `x = cx + a sin(2 pi t / T)`, `y = cy + (a/2) sin(4 pi t / T)`.
    Lemniscate {
        /// `a`, m: the amplitude along x.
        size: T,
        /// `T`, s: one pass of the figure eight.
        period: T,
        /// `[cx, cy]`, m.
        center: [T; 2],
    },
    /// `p = start + velocity t`.
    Line {
        /// `[x, y]` at t = 0, m.
        start: [T; 2],
        /// `[x', y']`, m/s.
        velocity: [T; 2],
    },
    /// A fixed pose (regulation, Remark 4); overrides the heading.
    Hold {
        /// `[x, y, theta]`: m, m, rad.
        pose: [T; 3],
    },
}

/// The heading law `theta_d(t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Heading<T> {
    /// `theta_d = value`.
    Constant {
        /// rad.
        value: T,
    },
    /// `theta_d = initial + rate max(0, t - start)` (the paper: start 10 s, rate 0.32 rad/s).
    /// With `smoothing = T_s > 0` the rate rises from 0 to `rate` over `[start, start + T_s]`
    /// along `3 s^2 - 2 s^3` (s = (t - start) / T_s), so that `theta_d` is twice continuously
    /// differentiable, and afterwards `theta_d = initial + rate (t - start - T_s / 2)`.
    Ramp {
        /// s, when the ramp begins.
        start: T,
        /// rad/s, the final rate.
        rate: T,
        /// rad, `theta_d` up to `start`.
        initial: T,
        /// `T_s`, s (0: the rate steps at `start`).
        smoothing: T,
    },
}

/// A path and a heading: the full reference `q_d(t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T> {
    /// The path of the centre, `x_d(t)`, `y_d(t)`.
    pub path: Path<T>,
    /// The heading `theta_d(t)` (ignored with [`Path::Hold`]).
    pub heading: Heading<T>,
}

impl<T: Real> Path<T> {
    /// Position, velocity and acceleration of the path at `t`: `([x, y], [x', y'], [x'', y''])`.
    fn eval(&self, t: T) -> ([T; 2], [T; 2], [T; 2]) {
        match *self {
            Path::Circle {
                radius,
                period,
                center,
                phase,
            } => {
                let w = T::two_pi() / period;
                let (s, c) = (w * t + phase).sin_cos();
                (
                    [center[0] + radius * c, center[1] + radius * s],
                    [-radius * w * s, radius * w * c],
                    [-radius * w * w * c, -radius * w * w * s],
                )
            }
            Path::Lemniscate {
                size,
                period,
                center,
            } => {
                let w = T::two_pi() / period;
                let half = size / T::lit(2.0);
                let (s1, c1) = (w * t).sin_cos();
                let w2 = w + w;
                let (s2, c2) = (w2 * t).sin_cos();
                (
                    [center[0] + size * s1, center[1] + half * s2],
                    [size * w * c1, half * w2 * c2],
                    [-size * w * w * s1, -half * w2 * w2 * s2],
                )
            }
            Path::Line { start, velocity } => (
                [start[0] + velocity[0] * t, start[1] + velocity[1] * t],
                velocity,
                [T::zero(), T::zero()],
            ),
            Path::Hold { pose } => ([pose[0], pose[1]], [T::zero(); 2], [T::zero(); 2]),
        }
    }
}

impl<T: Real> Heading<T> {
    /// `(theta_d, theta_d', theta_d'')` at `t`.
    pub fn eval(&self, t: T) -> (T, T, T) {
        match *self {
            Heading::Constant { value } => (value, T::zero(), T::zero()),
            Heading::Ramp {
                start,
                rate,
                initial,
                smoothing,
            } => {
                if t < start {
                    (initial, T::zero(), T::zero())
                } else if smoothing > T::zero() && t < start + smoothing {
                    let s = (t - start) / smoothing;
                    let s2 = s * s;
                    let two = T::lit(2.0);
                    let three = T::lit(3.0);
                    (
                        initial + rate * smoothing * (s2 * s - s2 * s2 / two),
                        rate * (three * s2 - two * s2 * s),
                        rate * T::lit(6.0) * s * (T::one() - s) / smoothing,
                    )
                } else {
                    // Right-continuous: at t = start the rate is already `rate`, and the
                    // impulse in theta_d'' is not applied.
                    let lag = if smoothing > T::zero() {
                        smoothing / T::lit(2.0)
                    } else {
                        T::zero()
                    };
                    (initial + rate * (t - start - lag), rate, T::zero())
                }
            }
        }
    }

    fn next_breakpoint(&self, t: T) -> Option<T> {
        match *self {
            Heading::Constant { .. } => None,
            Heading::Ramp {
                start, smoothing, ..
            } => {
                if t < start {
                    Some(start)
                } else if smoothing > T::zero() && t < start + smoothing {
                    Some(start + smoothing)
                } else {
                    None
                }
            }
        }
    }
}

impl<T: Real> Reference<T> {
    /// The paper's reference ("Simulations" section): the circle
    /// `x_d = 0.8 cos(pi t / 15)`, `y_d = 0.8 sin(pi t / 15)` (radius 0.8 m, period 30 s), and
    /// the heading `theta_d = 0` for `t < 10 s`, `0.32 (t - 10)` rad after, with the ramp's
    /// start blended over `smoothing` s (0: the paper's velocity jump).
    pub fn paper(smoothing: T) -> Self {
        Reference {
            path: Path::Circle {
                radius: T::lit(0.8),
                period: T::lit(30.0),
                center: [T::zero(), T::zero()],
                phase: T::zero(),
            },
            heading: Heading::Ramp {
                start: T::lit(10.0),
                rate: T::lit(0.32),
                initial: T::zero(),
                smoothing,
            },
        }
    }
}

impl<T: Real> Trajectory<T> for Reference<T> {
    fn sample(&self, t: T) -> RefSample<T> {
        let (p, v, a) = self.path.eval(t);
        let (th, thd, thdd) = match self.path {
            Path::Hold { pose } => (pose[2], T::zero(), T::zero()),
            _ => self.heading.eval(t),
        };
        RefSample {
            q: Vector3::new(p[0], p[1], th),
            q_dot: Vector3::new(v[0], v[1], thd),
            q_ddot: Vector3::new(a[0], a[1], thdd),
        }
    }

    fn next_breakpoint(&self, t: T) -> Option<T> {
        match self.path {
            Path::Hold { .. } => None,
            _ => self.heading.next_breakpoint(t),
        }
    }
}
