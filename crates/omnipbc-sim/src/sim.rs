//! The simulation loop.
//!
//! # One sample of the sampled-data loop
//!
//! ```text
//! k = 0; x = x0
//! loop:
//!     t_k  = k * T_s                      (computed from k, never accumulated)
//!     y_k  = sensor.measure(t_k, x)       (state at t_k)
//!     r_k  = reference.sample(t_k)        (right-continuous at breakpoints)
//!     c_k  = controller.update(y_k, r_k)  (command and its parts)
//!     u_k  = actuator.apply(c_k.u)        (voltage limit, per wheel)
//!     a_k  = u_k, or with a delay d = m T_s + f (0 <= f < T_s) the voltage that arrives:
//!            u_{k-m-1} on [t_k, t_k + f) and u_{k-m} on [t_k + f, t_k+1)
//!            (u_j = 0 V for j < 0: nothing has arrived yet)
//!     record(t_k, x, r_k, c_k, a_k)       (row k: the state at t_k and the voltage applied
//!                                          just after t_k)
//!     if k == N: stop                     (N = duration / T_s)
//!     x = integrate x' = f(t, x, mode, a_k) over [t_k, t_k+1]   (a_k held: zero-order hold;
//!           with a fraction f, two segments with a stop at t_k + f exactly)
//!           in sub-steps of h (RK4) or adaptive steps (Dormand-Prince), stopping exactly
//!           at every mode change (event) found inside a step; the mode is tracked across
//!           steps (Plant::next_mode), and a change at a step's start (the new u_k breaks a
//!           wheel away) is an event at that instant
//!     k = k + 1
//! ```
//!
//! With a continuous-time controller (`sample_time = 0`), the controller is evaluated inside
//! every integrator stage, with the exact reference at that instant; rows are written every
//! `output_interval` and integration also stops at every reference breakpoint.

use crate::ode::{rk4_step, Dopri5, IntegrationError, OdeState};
use crate::plant::{HeldGauss, Plant};
use nalgebra::Vector3;
use omnipbc_core::{ControlOutput, Controller, Measurement, RefSample, Trajectory};

/// A simulated sensor: it maps the true plant state to a measurement. [`AtState`] binds it
/// to the state at a sample instant, which makes it the core's [`omnipbc_core::Sensor`], the
/// trait a firmware implements over its encoders.
pub trait Sensor<P: Plant> {
    /// The measurement at `t` of the plant in state `x`.
    fn measure(&mut self, t: f64, plant: &P, x: &P::State) -> Measurement<f64>;
}

impl<P: Plant, S: Sensor<P> + ?Sized> Sensor<P> for &mut S {
    fn measure(&mut self, t: f64, plant: &P, x: &P::State) -> Measurement<f64> {
        (**self).measure(t, plant, x)
    }
}

/// A simulated sensor bound to the plant's state at one instant: the core's sensor trait.
pub struct AtState<'a, S, P: Plant> {
    /// The simulated sensor.
    pub sensor: &'a mut S,
    /// The plant.
    pub plant: &'a P,
    /// Its state at the instant measured.
    pub x: &'a P::State,
}

impl<S: Sensor<P>, P: Plant> omnipbc_core::Sensor<f64> for AtState<'_, S, P> {
    fn measure(&mut self, t: f64) -> Measurement<f64> {
        self.sensor.measure(t, self.plant, self.x)
    }
}

/// Reads the true pose and velocity.
#[derive(Clone, Copy, Debug, Default)]
pub struct IdealSensor;

impl<P: Plant> Sensor<P> for IdealSensor {
    fn measure(&mut self, t: f64, plant: &P, x: &P::State) -> Measurement<f64> {
        Measurement::new(t, plant.pose(x), plant.velocity(x))
    }
}

/// What stands between the controller's command and the motor terminals: the core's trait,
/// which a firmware implements over its PWM outputs.
pub use omnipbc_core::Actuator;

/// Each `u_i` clamped to `+-limit` on its own (the contract's `voltage_limit`): the core's.
pub type VoltageLimit = omnipbc_core::VoltageLimit<f64>;

/// How the plant is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Integrator {
    /// Classical RK4 with this step (s); intervals are split into whole sub-steps.
    Rk4 {
        /// s.
        step: f64,
    },
    /// The held-voltage integrator with this step (s), intervals split as for RK4: the
    /// plant's [`Plant::held_step`] (nominal plant: the heading in closed form, the
    /// translation by three-stage Gauss-Legendre collocation). Sampled control only.
    HeldGauss {
        /// s.
        step: f64,
    },
    /// Dormand-Prince 5(4), adaptive.
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
        /// The longest step, s.
        max_step: f64,
    },
}

/// When the controller runs: parsed once from the scenario's `controller.sample_time` (0 =
/// continuous), so that nothing downstream tests a 0.0 sentinel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Timing {
    /// Every `period` s, output held (zero-order hold); the voltage computed at `t_k`
    /// reaches the motors at `t_k + delay` (the scenario's `controller.actuation_delay`).
    Sampled {
        /// s, > 0.
        period: f64,
        /// Measurement-to-actuation delay, s, `0 <= delay <= MAX_DELAY_SAMPLES * period`.
        delay: f64,
    },
    /// Inside the integrator; rows every `output_interval` s.
    Continuous {
        /// s, > 0.
        output_interval: f64,
    },
}

impl Timing {
    /// The time between output rows (and between the updates of a stateful law), s.
    pub fn row_interval(&self) -> f64 {
        match *self {
            Timing::Sampled { period, .. } => period,
            Timing::Continuous { output_interval } => output_interval,
        }
    }

    /// The sample period, if the controller is sampled.
    pub fn period(&self) -> Option<f64> {
        match *self {
            Timing::Sampled { period, .. } => Some(period),
            Timing::Continuous { .. } => None,
        }
    }

    /// True for a sampled controller (zero-order hold).
    pub fn is_sampled(&self) -> bool {
        matches!(self, Timing::Sampled { .. })
    }

    /// The scenario's `sample_time` (s; 0 for a continuous controller), as outputs report it.
    pub fn sample_time(&self) -> f64 {
        self.period().unwrap_or(0.0)
    }

    /// A sampled controller with no delay.
    pub fn sampled(period: f64) -> Timing {
        Timing::Sampled { period, delay: 0.0 }
    }

    /// The measurement-to-actuation delay, s (0 for a continuous controller).
    pub fn delay(&self) -> f64 {
        match *self {
            Timing::Sampled { delay, .. } => delay,
            Timing::Continuous { .. } => 0.0,
        }
    }

    /// The delay split into whole samples and a fraction: `delay = whole * period + fraction`
    /// with `0 <= fraction < period` (a fraction within 1e-9 of a sample counts as a whole
    /// sample, so that `0.02` at `0.01` is two samples and not one and 0.99999...).
    /// `(0, 0.0)` for a continuous controller.
    pub fn delay_split(&self) -> (usize, f64) {
        match *self {
            Timing::Sampled { period, delay } => {
                let ratio = delay / period;
                let near = ratio.round();
                if (ratio - near).abs() <= 1e-9 * near.max(1.0) {
                    (near as usize, 0.0)
                } else {
                    let whole = ratio.floor();
                    (whole as usize, delay - whole * period)
                }
            }
            Timing::Continuous { .. } => (0, 0.0),
        }
    }
}

/// The longest measurement-to-actuation delay, in sample times: the stability check of the
/// sampled loop ([`crate::analysis::delayed_map`]) gives the delayed loop one state per
/// sample of delay, and a delay of more than a second on a 10 ms loop is no longer a link.
pub const MAX_DELAY_SAMPLES: f64 = 100.0;

/// The voltages computed but not yet all applied: the queue between the controller and the
/// motors of a delayed sampled loop (`whole` samples and a `fraction` of one, from
/// [`Timing::delay_split`]). Before the first computed voltage arrives, the motors get 0 V.
struct DelayLine {
    whole: usize,
    fraction: f64,
    /// `u_{k-len+1} ..= u_k`, the last `whole + 2` voltages computed.
    queue: std::collections::VecDeque<Vector3<f64>>,
}

impl DelayLine {
    fn new(timing: &Timing) -> DelayLine {
        let (whole, fraction) = timing.delay_split();
        DelayLine {
            whole,
            fraction,
            queue: std::collections::VecDeque::with_capacity(whole + 2),
        }
    }

    /// `u_{k-back}` with `u_k` the voltage pushed last (0 V before the first one).
    fn back(&self, back: usize) -> Vector3<f64> {
        let n = self.queue.len();
        if back < n {
            self.queue[n - 1 - back]
        } else {
            Vector3::zeros()
        }
    }

    /// Takes `u_k`, computed at `t_k`, and returns the voltages applied over
    /// `[t_k, t_k+1]`: `(first, Some((fraction, second)))` when the delay has a fraction of a
    /// sample (`first = u_{k-whole-1}` on `[t_k, t_k + fraction)`, `second = u_{k-whole}`
    /// after), else `(u_{k-whole}, None)` for the whole interval.
    fn push(&mut self, u: Vector3<f64>) -> (Vector3<f64>, Option<(f64, Vector3<f64>)>) {
        if self.whole == 0 && self.fraction == 0.0 {
            return (u, None); // no delay: nothing is queued
        }
        self.queue.push_back(u);
        while self.queue.len() > self.whole + 2 {
            self.queue.pop_front();
        }
        if self.fraction > 0.0 {
            (
                self.back(self.whole + 1),
                Some((self.fraction, self.back(self.whole))),
            )
        } else {
            (self.back(self.whole), None)
        }
    }
}

/// The run's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// s.
    pub duration: f64,
    /// When the controller runs and when rows are written.
    pub timing: Timing,
    /// How the plant is integrated.
    pub integrator: Integrator,
    /// A translation tracking error `hypot(e_x, e_y)` above this (m) counts as divergence and
    /// stops the run (see [`MAX_TRACKING_ERROR_M`]). The error, not the distance from the
    /// origin, so that long runs along a line are not cut short.
    pub max_distance: f64,
    /// A velocity error `|q' - q_d'|` (any component, m/s or rad/s) above this counts as
    /// divergence (see [`MAX_VELOCITY_ERROR`]).
    pub max_speed: f64,
}

impl SimConfig {
    /// The number of intervals; rows are `0..=intervals()`.
    pub fn intervals(&self) -> usize {
        (self.duration / self.timing.row_interval() + 1e-9).floor() as usize
    }
    /// The time between rows.
    pub fn row_interval(&self) -> f64 {
        self.timing.row_interval()
    }
}

/// The default divergence limit on the translation tracking error, m. A stable closed loop
/// keeps `V = 1/2 e'^T M e' + 1/2 e^T K_p e` from growing (eq. 12), so `|e|` stays near its
/// initial value; a kilometre of error means the loop has lost stability (or the scenario
/// asks for the impossible), and stopping there keeps every number in the output finite.
pub const MAX_TRACKING_ERROR_M: f64 = 1e3;
/// The default divergence limit on each component of the velocity error, m/s or rad/s.
pub const MAX_VELOCITY_ERROR: f64 = 1e3;

/// One output row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// s.
    pub t: f64,
    /// True pose and velocity.
    pub q: Vector3<f64>,
    /// The true world-frame velocity `q'`.
    pub q_dot: Vector3<f64>,
    /// The true acceleration just after `t` under the applied voltage.
    pub q_ddot: Vector3<f64>,
    /// The reference at `t`.
    pub reference: RefSample<f64>,
    /// What the controller read.
    pub measurement: Measurement<f64>,
    /// What the controller asked for, with its parts.
    pub command: ControlOutput<f64>,
    /// What reached the motors just after `t`: the command through the actuator, or with an
    /// actuation delay the earlier command that has arrived by then (0 V before the first).
    pub u: Vector3<f64>,
    /// The controller's own state after this sample's update ([`Controller::state`]), if
    /// it has one.
    pub controller_state: Option<Vector3<f64>>,
    /// `sin` and `cos` of `q.z`, formed once for the checks after the run (the passivity
    /// balance's `B(theta)`).
    pub heading_sin_cos: HeadingSinCos,
}

/// `(sin theta, cos theta)` with the bits of the `theta` they are of. A record copied with
/// another pose (`Record { q, ..*r }`) carries a pair of the old heading; [`Self::of`] sees
/// that by the bits and computes the new one, so the pair read is always `theta.sin_cos()`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingSinCos {
    bits: u64,
    sin: f64,
    cos: f64,
}

impl HeadingSinCos {
    /// The pair of `theta`, through the plants' shared `sin_cos` (`plant::heading_sin_cos`:
    /// after the plant's acceleration at the same state, no second one).
    pub fn new(theta: f64) -> Self {
        let (sin, cos) = crate::plant::heading_sin_cos(theta);
        Self {
            bits: theta.to_bits(),
            sin,
            cos,
        }
    }

    /// `theta.sin_cos()`: the pair held if it is `theta`'s, else computed.
    #[inline]
    pub fn of(&self, theta: f64) -> (f64, f64) {
        if self.bits == theta.to_bits() {
            (self.sin, self.cos)
        } else {
            theta.sin_cos()
        }
    }
}

/// A mode change located inside the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event<M> {
    /// s, the located instant.
    pub t: f64,
    /// The mode before `t`.
    pub before: M,
    /// The mode from `t` on.
    pub after: M,
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// s, when the run stopped.
    pub t: f64,
    /// The reason, as text.
    pub cause: String,
}

/// Counts of the work done.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Evaluations of the plant's derivative.
    pub derivative_evaluations: u64,
    /// Integrator steps accepted.
    pub accepted_steps: u64,
    /// Integrator steps rejected (adaptive integrator only).
    pub rejected_steps: u64,
}

/// Everything a run produced.
#[derive(Clone, Debug)]
pub struct Outcome<M> {
    /// One row per output time from t = 0.
    pub records: Vec<Record>,
    /// The located mode changes, in time order.
    pub events: Vec<Event<M>>,
    /// Why the run stopped early; `None` if it ran to the end.
    pub failure: Option<Failure>,
    /// The work done.
    pub stats: Stats,
}

// One per run, on the stack: the held-gauss coefficients inline rather than behind a Box.
#[allow(clippy::large_enum_variant)]
enum Stepper {
    /// A fixed step; intervals are split into whole sub-steps.
    Fixed {
        step: f64,
        method: FixedStep,
    },
    Dopri5(Dopri5),
}

/// A fixed-step method's step under a held voltage, as the simulator takes it (and as the
/// sub-step check of eq. (12), `crate::sampled`, rebuilds it), with what the method keeps
/// between steps.
#[allow(clippy::large_enum_variant)]
pub(crate) enum FixedStep {
    /// The plant's RK4 step, [`Plant::rk4_held`].
    Rk4,
    /// The plant's held-voltage step, [`Plant::held_step`], and its coefficients.
    HeldGauss(Option<HeldGauss>),
}

impl Stepper {
    /// The stepper of `integrator`, before its first step.
    fn new(integrator: &Integrator) -> Stepper {
        match *integrator {
            Integrator::Rk4 { step } => Stepper::Fixed {
                step,
                method: FixedStep::Rk4,
            },
            Integrator::HeldGauss { step } => Stepper::Fixed {
                step,
                method: FixedStep::HeldGauss(None),
            },
            Integrator::Dopri5 {
                rtol,
                atol,
                max_step,
            } => Stepper::Dopri5(Dopri5::new(rtol, atol, max_step)),
        }
    }
}

impl FixedStep {
    /// The step (s) and the method of a fixed-step `integrator`, as the simulator starts
    /// them; `None` for Dormand-Prince.
    pub(crate) fn of(integrator: &Integrator) -> Option<(f64, FixedStep)> {
        match Stepper::new(integrator) {
            Stepper::Fixed { step, method } => Some((step, method)),
            Stepper::Dopri5(_) => None,
        }
    }

    /// One step of length `h` from `(t, x)` in mode `mode` under the held voltage `u`.
    pub(crate) fn take<P: Plant>(
        &mut self,
        plant: &P,
        t: f64,
        x: &P::State,
        mode: P::Mode,
        u: &Vector3<f64>,
        h: f64,
    ) -> P::State {
        match self {
            FixedStep::Rk4 => plant.rk4_held(t, x, mode, u, h),
            FixedStep::HeldGauss(cache) => plant.held_step(t, x, mode, u, h, cache),
        }
    }

    /// The derivative evaluations one step counts (held-gauss evaluates none).
    fn evaluations(&self) -> u64 {
        match self {
            FixedStep::Rk4 => 4,
            FixedStep::HeldGauss(_) => 0,
        }
    }
}

/// More mode changes than this within one sample (or output) interval stop the run as
/// chattering (exit 1).
pub const MAX_EVENTS_PER_INTERVAL: usize = 10_000;

/// Event location tolerance, s.
pub const EVENT_TOLERANCE: f64 = 1e-12;

/// Event location: at most this many Illinois guesses per event before midpoints only.
const ILLINOIS_TRIALS: usize = 24;

struct Integrate<'a, P: Plant> {
    plant: &'a P,
    stepper: Stepper,
    stats: Stats,
}

impl<P: Plant> Integrate<'_, P> {
    /// One trial step of length `h` from `(t, x)` in mode `mode`; `held`: `u_of` returns
    /// one voltage for the whole step (zero-order hold), so that the plant's own
    /// [`Plant::rk4_held`] can take it.
    fn trial(
        &mut self,
        u_of: &mut impl FnMut(f64, &P::State) -> Vector3<f64>,
        held: bool,
        mode: P::Mode,
        t: f64,
        x: &P::State,
        h: f64,
    ) -> P::State {
        let plant = self.plant;
        if let (Stepper::Fixed { method, .. }, true) = (&mut self.stepper, held) {
            self.stats.derivative_evaluations += method.evaluations();
            return method.take(plant, t, x, mode, &u_of(t, x), h);
        }
        let evals = &mut self.stats.derivative_evaluations;
        let mut f = |tt: f64, xx: &P::State| {
            *evals += 1;
            let u = u_of(tt, xx);
            plant.derivative(tt, xx, mode, &u)
        };
        match &self.stepper {
            // A voltage that is not held (validation refuses held-gauss there) takes RK4.
            Stepper::Fixed { .. } => rk4_step(&mut f, t, x, h),
            Stepper::Dopri5(_) => crate::ode::dopri5_step(&mut f, t, x, h).0,
        }
    }

    /// Advances `x` from `(t0, x)` to exactly `t1` from mode `mode`, in place, locating every
    /// mode change ([`Plant::next_mode`]) as an event; `x` and `mode` are the state and the
    /// mode at `t1` on return (on an error, where it stopped). `held`: the
    /// voltage `u_of` returns does not depend on `(t, x)` (a sampled controller's hold).
    /// `start`: what [`Plant::next_mode`] gives at `(t0, x)` from `mode` under that held
    /// voltage, where the caller has asked already (the loop does, for its row); `None`
    /// when the voltage is not held.
    #[allow(clippy::too_many_arguments)]
    fn advance(
        &mut self,
        u_of: &mut impl FnMut(f64, &P::State) -> Vector3<f64>,
        held: bool,
        t0: f64,
        x: &mut P::State,
        t1: f64,
        mode: &mut P::Mode,
        mut start: Option<P::Mode>,
        events: &mut Vec<Event<P::Mode>>,
    ) -> Result<(), IntegrationError> {
        debug_assert!(
            held || start.is_none(),
            "a start mode without a held voltage"
        );
        let mut t = t0;
        let n_rk4 = match self.stepper {
            Stepper::Fixed { step, .. } => ((t1 - t0) / step - 1e-9).ceil().max(1.0),
            Stepper::Dopri5(_) => 0.0,
        };
        let plant = self.plant;
        // The mode that (t, x) leads to from `current`.
        let next =
            |u_of: &mut dyn FnMut(f64, &P::State) -> Vector3<f64>,
             tt: f64,
             xx: &P::State,
             current: P::Mode| plant.next_mode(tt, xx, &u_of(tt, xx), current);
        // RK4: the index of the next grid point t0 + (t1 - t0) i / n; after an event the
        // remainder of the sub-step to that grid point is taken in the new mode.
        let mut i = 1.0;
        let events_before = events.len();
        // Under a held voltage `next` is a function of (t, x, mode) alone, so a step that ended
        // without a change has already answered the next step's start check.
        let mut checked = false;
        while t < t1 {
            // Mode changes without end inside one interval (a Zeno-like chatter) would stall
            // the run: stop it with a fault instead.
            if events.len() - events_before > MAX_EVENTS_PER_INTERVAL {
                return Err(IntegrationError::Chattering {
                    t,
                    events: events.len() - events_before,
                });
            }
            // A change at the start of a step (the input jumped: a wheel breaks away). With a
            // controller inside the loop `u_of` runs the law (which may keep state), so it is
            // asked again rather than reused.
            if !(held && checked) {
                let now = match start.take() {
                    Some(now) => now,
                    None => next(u_of, t, x, *mode),
                };
                if now != *mode {
                    events.push(Event {
                        t,
                        before: *mode,
                        after: now,
                    });
                    *mode = now;
                }
            }
            checked = false;
            let mode_c = *mode;
            // The step's end and the state there (the state written once, not through a pair).
            let t_new;
            let x_new = match &mut self.stepper {
                Stepper::Fixed { .. } => {
                    t_new = if i >= n_rk4 {
                        t1
                    } else {
                        t0 + (t1 - t0) * i / n_rk4
                    };
                    let h = t_new - t;
                    self.stats.accepted_steps += 1;
                    self.trial(u_of, held, mode_c, t, x, h)
                }
                Stepper::Dopri5(d) => {
                    let evals = &mut self.stats.derivative_evaluations;
                    let mut f = |tt: f64, xx: &P::State| {
                        *evals += 1;
                        let u = u_of(tt, xx);
                        plant.derivative(tt, xx, mode_c, &u)
                    };
                    let (t_end, x_end) = d.step(&mut f, t, x, t1)?;
                    self.stats.accepted_steps = d.accepted;
                    self.stats.rejected_steps = d.rejected;
                    t_new = t_end;
                    x_end
                }
            };
            if !x_new.is_finite() {
                return Err(IntegrationError::NonFinite { t: t_new });
            }
            if next(u_of, t_new, &x_new, mode_c) == mode_c {
                t = t_new;
                *x = x_new;
                i += 1.0;
                checked = true;
                continue;
            }
            // A mode change inside (t, t_new]: narrow the bracket [lo, hi] of step lengths
            // (the old mode at lo, another at hi) down to EVENT_TOLERANCE for the first
            // instant at which the mode differs, integrating in the old mode. Each trial
            // length is the Illinois (modified regula falsi) guess from the plant's event
            // residual where it has one and the guess lies inside the bracket, else the
            // midpoint; after ILLINOIS_TRIALS guesses, or once a residual is missing or of the
            // wrong sign, only midpoints: never more trials than about twice bisection's.
            let (mut lo, mut hi) = (0.0, t_new - t);
            let mut x_hi = x_new;
            let residual = |xx: &P::State| plant.event_residual(x, &x_new, mode_c, xx);
            let mut r_lo = residual(x);
            let mut r_hi = residual(&x_new);
            let mut guesses = 0;
            let mut kept = 0i8; // -1: lo kept by the last trial, +1: hi kept
            while hi - lo > EVENT_TOLERANCE {
                let guess = match (r_lo, r_hi) {
                    (Some(a), Some(b)) if guesses < ILLINOIS_TRIALS && a < 0.0 && b > 0.0 => {
                        let g = lo + (hi - lo) * (a / (a - b));
                        (g > lo && g < hi).then_some(g)
                    }
                    _ => None,
                };
                guesses += usize::from(guess.is_some());
                let mid = guess.unwrap_or(0.5 * (lo + hi));
                let x_mid = self.trial(u_of, held, mode_c, t, x, mid);
                let r_mid = residual(&x_mid);
                if next(u_of, t + mid, &x_mid, mode_c) == mode_c {
                    lo = mid;
                    r_lo = r_mid;
                    // hi kept twice in a row: halve its residual (Illinois), so that the
                    // next guess moves towards it and the bracket closes from both sides.
                    if kept == 1 {
                        r_hi = r_hi.map(|v| 0.5 * v);
                    }
                    kept = 1;
                } else {
                    hi = mid;
                    x_hi = x_mid;
                    r_hi = r_mid;
                    if kept == -1 {
                        r_lo = r_lo.map(|v| 0.5 * v);
                    }
                    kept = -1;
                }
            }
            let after = next(u_of, t + hi, &x_hi, mode_c);
            events.push(Event {
                t: t + hi,
                before: mode_c,
                after,
            });
            *mode = after;
            if t + hi >= t_new {
                t = t_new;
                i += 1.0;
            } else {
                t += hi;
            }
            *x = x_hi;
        }
        Ok(())
    }
}

/// The simulator: a plant with the sensor the controller reads it through, the actuator
/// between the controller and its motors, and how the loop runs (timing, integrator,
/// divergence limits). The plant is borrowed (a model is immutable, MuJoCo's mjModel); the
/// state lives in each [`Simulator::run`].
pub struct Simulator<'p, P, S, A> {
    /// The plant integrated.
    pub plant: &'p P,
    /// What the controller reads.
    pub sensor: S,
    /// What stands between the command and the motor terminals.
    pub actuator: A,
    /// Duration, timing, integrator and divergence limits.
    pub config: SimConfig,
}

impl<P, S, A> Simulator<'_, P, S, A>
where
    P: Plant,
    S: Sensor<P>,
    A: Actuator<f64>,
{
    /// Runs `controller` tracking `reference` from the pose `q0` and the velocity `q_dot0`
    /// (the loop in the module's docs).
    pub fn run<C, R>(
        &mut self,
        controller: &mut C,
        reference: &R,
        q0: &Vector3<f64>,
        q_dot0: &Vector3<f64>,
    ) -> Outcome<P::Mode>
    where
        C: Controller<f64>,
        R: Trajectory<f64>,
    {
        let plant = self.plant;
        let sensor = &mut self.sensor;
        let actuator = &mut self.actuator;
        let cfg = &self.config;
        let n = cfg.intervals();
        let dt = cfg.row_interval();
        let mut records = Vec::with_capacity(n + 1);
        let mut events = Vec::new();
        let mut failure = None;
        let stepper = Stepper::new(&cfg.integrator);
        let mut integ = Integrate {
            plant,
            stepper,
            stats: Stats::default(),
        };
        let mut x = plant.initial_state(q0, q_dot0);
        let mut mode = plant.mode(&x);
        let continuous = matches!(cfg.timing, Timing::Continuous { .. });
        let mut line = DelayLine::new(&cfg.timing);
        for k in 0..=n {
            let t = k as f64 * dt;
            let r = reference.sample(t);
            let omnipbc_core::Sample {
                measurement: meas,
                command,
                u,
            } = omnipbc_core::sample(
                t,
                &r,
                &mut AtState {
                    sensor: &mut *sensor,
                    plant,
                    x: &x,
                },
                controller,
                actuator,
            );
            // What reaches the motors over this interval: `u` itself, or with a delay an
            // earlier voltage, and from `t + fraction` on the next one in the queue.
            let (u, then) = if continuous { (u, None) } else { line.push(u) };
            // The mode the held voltage leads to (recorded as an event when advancing, which
            // takes it from here instead of asking again).
            let mode_now = plant.next_mode(t, &x, &u, mode);
            let q = plant.pose(&x);
            let q_dot = plant.velocity(&x);
            let q_ddot = plant.acceleration(t, &x, mode_now, &u);
            records.push(Record {
                t,
                q,
                q_dot,
                q_ddot,
                reference: r,
                measurement: meas,
                command,
                u,
                controller_state: controller.state(),
                heading_sin_cos: HeadingSinCos::new(q.z),
            });
            if let Some(cause) = divergence(&q, &q_dot, &u, &r, cfg) {
                failure = Some(Failure { t, cause });
                break;
            }
            if k == n {
                break;
            }
            let t_next = (k + 1) as f64 * dt;
            let result = if continuous {
                // The controller inside the loop, stopping at reference breakpoints.
                let mut ta = t;
                let mut res = Ok(());
                while ta < t_next {
                    let tb = match reference.next_breakpoint(ta) {
                        // The trait's rule is "strictly after t": a breakpoint at or before
                        // `ta` (or NaN) would not advance time and the loop would never end.
                        Some(b) if b.is_nan() || b <= ta => {
                            res = Err(IntegrationError::BadBreakpoint {
                                t: ta,
                                breakpoint: b,
                            });
                            break;
                        }
                        Some(b) if b < t_next - 1e-12 => b,
                        _ => t_next,
                    };
                    let mut u_of = |tt: f64, xx: &P::State| {
                        let rr = reference.sample(tt);
                        let mut at = AtState {
                            sensor: &mut *sensor,
                            plant,
                            x: xx,
                        };
                        omnipbc_core::sample(tt, &rr, &mut at, &mut *controller, &mut *actuator).u
                    };
                    res = integ.advance(
                        &mut u_of,
                        false,
                        ta,
                        &mut x,
                        tb,
                        &mut mode,
                        None,
                        &mut events,
                    );
                    match res {
                        Ok(()) => ta = tb,
                        Err(_) => break,
                    }
                }
                res
            } else if let Some((fraction, second)) = then {
                // The delayed voltage changes inside the interval: the integrator stops at
                // the arrival exactly, as it does at the sample instants.
                let tb = t + fraction;
                let mut first = |_t: f64, _x: &P::State| u;
                let start = Some(mode_now);
                integ
                    .advance(
                        &mut first,
                        true,
                        t,
                        &mut x,
                        tb,
                        &mut mode,
                        start,
                        &mut events,
                    )
                    .and_then(|()| {
                        let mut after = |_t: f64, _x: &P::State| second;
                        integ.advance(
                            &mut after,
                            true,
                            tb,
                            &mut x,
                            t_next,
                            &mut mode,
                            None,
                            &mut events,
                        )
                    })
            } else {
                let mut u_of = |_t: f64, _x: &P::State| u;
                let start = Some(mode_now);
                integ.advance(
                    &mut u_of,
                    true,
                    t,
                    &mut x,
                    t_next,
                    &mut mode,
                    start,
                    &mut events,
                )
            };
            match result {
                Ok(()) => {}
                Err(e) => {
                    failure = Some(Failure {
                        t: match e {
                            IntegrationError::NonFinite { t }
                            | IntegrationError::StepTooSmall { t, .. }
                            | IntegrationError::Chattering { t, .. }
                            | IntegrationError::BadBreakpoint { t, .. } => t,
                        },
                        cause: e.to_string(),
                    });
                    break;
                }
            }
        }
        Outcome {
            records,
            events,
            failure,
            stats: integ.stats,
        }
    }
}

fn divergence(
    q: &Vector3<f64>,
    q_dot: &Vector3<f64>,
    u: &Vector3<f64>,
    r: &RefSample<f64>,
    cfg: &SimConfig,
) -> Option<String> {
    // `v * 0` is 0 for a finite `v` and NaN for an infinite or NaN one, and a sum of zeros
    // cannot overflow: the sum is 0 exactly when all nine are finite, without a branch each.
    let zeros = (q * 0.0 + q_dot * 0.0 + u * 0.0).sum();
    if zeros != 0.0 {
        return Some("the state or the voltage became non-finite (NaN or infinity)".into());
    }
    let (ex, ey) = (q.x - r.q.x, q.y - r.q.y);
    // hypot only near or past the limit: the decision is hypot's, at a fraction of the cost.
    let dist = if ex * ex + ey * ey > 0.98 * cfg.max_distance * cfg.max_distance {
        ex.hypot(ey)
    } else {
        0.0
    };
    if dist > cfg.max_distance {
        return Some(format!(
            "the state diverged: the translation error hypot(e_x, e_y) reached {dist:.3e} m (limit {:.3e} m)",
            cfg.max_distance
        ));
    }
    let speed = (q_dot - r.q_dot).amax();
    if speed > cfg.max_speed {
        return Some(format!(
            "the state diverged: a component of the velocity error q' - q_d' reached {speed:.3e} (limit {:.3e} m/s or rad/s)",
            cfg.max_speed
        ));
    }
    None
}
