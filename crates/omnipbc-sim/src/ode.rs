//! Integrators: fixed-step classical Runge-Kutta (RK4) and adaptive Dormand-Prince 5(4).

use nalgebra::SVector;

/// A state an integrator can advance: a vector space with a norm for error control.
pub trait OdeState: Copy {
    /// `self + a x`.
    fn axpy(&self, a: f64, x: &Self) -> Self;
    /// The RMS of `err_i / (atol + rtol max(|y0_i|, |y1_i|))` (Hairer, Norsett, Wanner II.4).
    fn error_norm(&self, y1: &Self, err: &Self, rtol: f64, atol: f64) -> f64;
    /// Every component finite.
    fn is_finite(&self) -> bool;
}

impl<const N: usize> OdeState for SVector<f64, N> {
    #[inline]
    fn axpy(&self, a: f64, x: &Self) -> Self {
        self + x * a
    }
    fn error_norm(&self, y1: &Self, err: &Self, rtol: f64, atol: f64) -> f64 {
        let mut acc = 0.0;
        for i in 0..N {
            let sc = atol + rtol * self[i].abs().max(y1[i].abs());
            let r = err[i] / sc;
            acc += r * r;
        }
        (acc / N.max(1) as f64).sqrt()
    }
    fn is_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// One classical RK4 step of `x' = f(t, x)` from `(t, x)` with step `h`.
#[inline]
pub fn rk4_step<S: OdeState>(f: &mut impl FnMut(f64, &S) -> S, t: f64, x: &S, h: f64) -> S {
    let k1 = f(t, x);
    let k2 = f(t + 0.5 * h, &x.axpy(0.5 * h, &k1));
    let k3 = f(t + 0.5 * h, &x.axpy(0.5 * h, &k2));
    let k4 = f(t + h, &x.axpy(h, &k3));
    x.axpy(h / 6.0, &k1)
        .axpy(h / 3.0, &k2)
        .axpy(h / 3.0, &k3)
        .axpy(h / 6.0, &k4)
}

// Dormand-Prince 5(4) coefficients (Dormand and Prince 1980; Hairer, Norsett, Wanner, Table 5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients: fifth-order weights minus the embedded fourth-order ones.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// One Dormand-Prince step: the fifth-order solution and the error estimate.
pub fn dopri5_step<S: OdeState>(f: &mut impl FnMut(f64, &S) -> S, t: f64, x: &S, h: f64) -> (S, S) {
    let k1 = f(t, x);
    let k2 = f(t + C2 * h, &x.axpy(h * A21, &k1));
    let k3 = f(t + C3 * h, &x.axpy(h * A31, &k1).axpy(h * A32, &k2));
    let k4 = f(
        t + C4 * h,
        &x.axpy(h * A41, &k1).axpy(h * A42, &k2).axpy(h * A43, &k3),
    );
    let k5 = f(
        t + C5 * h,
        &x.axpy(h * A51, &k1)
            .axpy(h * A52, &k2)
            .axpy(h * A53, &k3)
            .axpy(h * A54, &k4),
    );
    let k6 = f(
        t + h,
        &x.axpy(h * A61, &k1)
            .axpy(h * A62, &k2)
            .axpy(h * A63, &k3)
            .axpy(h * A64, &k4)
            .axpy(h * A65, &k5),
    );
    let y = x
        .axpy(h * B1, &k1)
        .axpy(h * B3, &k3)
        .axpy(h * B4, &k4)
        .axpy(h * B5, &k5)
        .axpy(h * B6, &k6);
    let k7 = f(t + h, &y);
    let zero = x.axpy(-1.0, x);
    let err = zero
        .axpy(h * E1, &k1)
        .axpy(h * E3, &k3)
        .axpy(h * E4, &k4)
        .axpy(h * E5, &k5)
        .axpy(h * E6, &k6)
        .axpy(h * E7, &k7);
    (y, err)
}

/// The integrator failed to advance.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum IntegrationError {
    #[error(
        "step size {h:e} s fell below the minimum at t = {t} s (stiff or non-smooth dynamics)"
    )]
    /// The step size fell below the minimum (stiff or non-smooth dynamics).
    StepTooSmall {
        /// s, where the integrator stopped.
        t: f64,
        /// s, the step size that fell below the minimum.
        h: f64,
    },
    #[error("the state became non-finite at t = {t} s")]
    /// The state became NaN or infinite.
    NonFinite {
        /// s, where the integrator stopped.
        t: f64,
    },
    #[error(
        "the plant's discrete mode changed {events} times within one sample interval, up to t = {t} s \
         (chattering: the mode switches back and forth at the event tolerance of 1e-12 s, a \
         sliding motion between friction, backlash or contact modes that the plant model does \
         not resolve; a smaller plant.step does not help. This is a modelling gap: please \
         report the scenario; other friction, backlash or contact parameters may avoid it)"
    )]
    /// The plant's mode changed too often within one sample interval (chattering).
    Chattering {
        /// s, up to which the mode changes were located.
        t: f64,
        /// Mode changes within the interval.
        events: usize,
    },
    /// A reference whose `next_breakpoint(t)` is not strictly after `t` (the trait's rule):
    /// integrating to it would not advance time, so the run would never end.
    #[error(
        "the reference's next breakpoint after t = {t} s is {breakpoint} s, not strictly after t \
         (Trajectory::next_breakpoint must return a time > t)"
    )]
    BadBreakpoint {
        /// s, the time asked about.
        t: f64,
        /// s, what the reference returned.
        breakpoint: f64,
    },
}

/// Adaptive Dormand-Prince 5(4) with the standard step-size controller. It keeps its last
/// accepted step size between calls, so consecutive intervals reuse it.
#[derive(Clone, Copy, Debug)]
pub struct Dopri5 {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step, s.
    pub h_max: f64,
    h: f64,
    /// Accepted steps so far.
    pub accepted: u64,
    /// Rejected steps so far.
    pub rejected: u64,
}

impl Dopri5 {
    /// An integrator with these tolerances; the first step is `min(h_max, 1e-3)` s.
    pub fn new(rtol: f64, atol: f64, h_max: f64) -> Self {
        Dopri5 {
            rtol,
            atol,
            h_max,
            h: h_max.min(1e-3),
            accepted: 0,
            rejected: 0,
        }
    }

    /// One accepted step from `(t, x)` towards `t_end` (never past it): returns the new time
    /// and state. Rejected trial steps are retried inside.
    pub fn step<S: OdeState>(
        &mut self,
        f: &mut impl FnMut(f64, &S) -> S,
        t: f64,
        x: &S,
        t_end: f64,
    ) -> Result<(f64, S), IntegrationError> {
        let span = t_end - t;
        let h_min = 1e-14 * t_end.abs().max(1.0);
        loop {
            let mut h = self.h.min(self.h_max);
            let last = t + h >= t_end - 1e-12 * span.abs().max(1e-300);
            if last {
                h = t_end - t;
            }
            let (y, err) = dopri5_step(f, t, x, h);
            let en = x.error_norm(&y, &err, self.rtol, self.atol);
            if !en.is_finite() {
                if h <= h_min {
                    return Err(IntegrationError::NonFinite { t });
                }
                self.h = h * 0.1;
                self.rejected += 1;
                continue;
            }
            // Step-size factor 0.9 en^(-1/5), limited to [0.2, 5].
            let fac = if en == 0.0 {
                5.0
            } else {
                (0.9 * en.powf(-0.2)).clamp(0.2, 5.0)
            };
            if en <= 1.0 {
                self.accepted += 1;
                // A last step shortened to hit `t_end` must not shrink the next one.
                if !last || fac < 1.0 {
                    self.h = (h * fac).min(self.h_max);
                }
                return Ok((if last { t_end } else { t + h }, y));
            }
            self.rejected += 1;
            self.h = h * fac.min(1.0);
            if self.h < h_min {
                return Err(IntegrationError::StepTooSmall { t, h: self.h });
            }
        }
    }

    /// Integrates from `(t0, x0)` to exactly `t1`.
    pub fn integrate<S: OdeState>(
        &mut self,
        f: &mut impl FnMut(f64, &S) -> S,
        t0: f64,
        x0: &S,
        t1: f64,
    ) -> Result<S, IntegrationError> {
        let mut t = t0;
        let mut x = *x0;
        while t < t1 {
            (t, x) = self.step(f, t, &x, t1)?;
        }
        Ok(x)
    }
}
