//! The robot's control loop as a microcontroller runs it (issue 12): read the encoder counts,
//! estimate the pose by Euler odometry, compute the passivity-based voltages of eq. (11) with
//! `omnipbc-core` in `f32`, saturate, write PWM duty cycles; once per 10 ms tick.
//!
//! Board independent. A board provides
//!
//! - [`Encoders`]: its three quadrature counters (embedded-hal has no encoder trait);
//! - three `embedded_hal::pwm::SetDutyCycle` channels and three `embedded_hal::digital::OutputPin`
//!   direction pins, one pair per H-bridge (the paper's LMD18200 takes PWM and DIR);
//! - a 10 ms tick (a timer interrupt) that calls [`ControlLoop::tick`].
//!
//! [`EncoderOdometry`] is the core's [`Sensor`] over [`Encoders`], [`HBridges`] the core's
//! [`Actuator`] over the PWM channels, and [`ControlLoop::tick`] is the core's
//! [`omnipbc_core::sample`], the very sample the simulator runs (docs/simulator.md).
#![no_std]

use embedded_hal::digital::OutputPin;
use embedded_hal::pwm::SetDutyCycle;
use omnipbc_core::{
    sample, Actuator, EnergyShaping, LimitMode, Matrix3, Measurement, Model, Reference, Sample,
    Sensor, Trajectory, Vector3, VoltageLimit,
};

/// Three incremental encoders: the raw counter values, in counts (wrapping). One required
/// method, as embedded-hal's traits; `&mut E` implements it too.
pub trait Encoders {
    /// The three counters now.
    fn counts(&mut self) -> [i32; 3];
}

impl<E: Encoders + ?Sized> Encoders for &mut E {
    fn counts(&mut self) -> [i32; 3] {
        (**self).counts()
    }
}

/// Euler odometry at the sample time with the nominal `L_0`, as on the paper's MCU; the same
/// estimate as the simulator's `omnipbc_sim::odometry::Odometry`, in `f32`:
///
/// ```text
/// v_k      = r dphi_k / T                      rim speeds from count differences
/// V_k      = B_0(L_0)^-T v_k                   body velocity (inverse of v = B_0^T V)
/// q_hat_k  = q_hat_k-1 + T R(theta_hat_k-1) V_k    Euler's method (eq. 2)
/// ```
///
/// The controller reads `q = q_hat_k`, `q' = R(theta_hat_k-1) V_k`; at the first sample the
/// estimate is the initial pose and the velocity 0.
pub struct EncoderOdometry<E> {
    encoders: E,
    period: f32,
    /// `r / (T N_rad)`: rim speed (m/s) per count of difference, `N_rad` counts per rad.
    rim_per_count: f32,
    /// `B_0(L_0)^-T`.
    body_from_rim: Matrix3<f32>,
    q_hat: Vector3<f32>,
    last: [i32; 3],
    started: bool,
}

impl<E: Encoders> EncoderOdometry<E> {
    /// `counts_per_wheel_revolution`: encoder counts per turn of the wheel (through the gear);
    /// `q0`: the pose at the first sample; `period`: the sample time (s).
    pub fn new(
        model: &Model<f32>,
        encoders: E,
        counts_per_wheel_revolution: f32,
        period: f32,
        q0: Vector3<f32>,
    ) -> Self {
        let counts_per_rad = counts_per_wheel_revolution / core::f32::consts::TAU;
        EncoderOdometry {
            encoders,
            period,
            rim_per_count: model.params().wheel_radius() / (period * counts_per_rad),
            body_from_rim: model.input_inverse(0.0).transpose(),
            q_hat: q0,
            last: [0; 3],
            started: false,
        }
    }
}

impl<E: Encoders> Sensor<f32> for EncoderOdometry<E> {
    fn measure(&mut self, t: f32) -> Measurement<f32> {
        let c = self.encoders.counts();
        if !self.started {
            self.started = true;
            self.last = c;
            return Measurement::new(t, self.q_hat, Vector3::zeros());
        }
        // Count differences are exact integers; wrapping, as hardware counters do.
        let rim =
            Vector3::from_fn(|i, _| c[i].wrapping_sub(self.last[i]) as f32) * self.rim_per_count;
        self.last = c;
        let v_body = self.body_from_rim * rim;
        let q_dot = Model::world_from_body(self.q_hat.z) * v_body; // eq. (2) at theta_hat_k-1
        self.q_hat += q_dot * self.period; // Euler
        Measurement::new(t, self.q_hat, q_dot)
    }
}

/// Three H-bridges, each a PWM channel (duty = |u| / supply) and a direction pin (high for
/// u >= 0): the core's [`Actuator`]. The command is first brought within `+-limit` (the
/// scenario's `voltage_limit`) by the core's [`VoltageLimit`], each wheel clamped (the
/// default) or the vector scaled ([`HBridges::with_mode`]); `apply` returns the voltage the
/// quantized duty stands for.
pub struct HBridges<P, D> {
    pwm: [P; 3],
    dir: [D; 3],
    supply: f32,
    limit: VoltageLimit<f32>,
    /// HAL errors seen (a real board may want to stop the motors on the first).
    pub faults: u32,
}

impl<P: SetDutyCycle, D: OutputPin> HBridges<P, D> {
    /// `supply`: the bridge's supply voltage (V); `limit`: the command limit (V), at most
    /// `supply`.
    pub fn new(pwm: [P; 3], dir: [D; 3], supply: f32, limit: f32) -> Self {
        HBridges {
            pwm,
            dir,
            supply,
            limit: VoltageLimit::clamp(Some(limit.min(supply))),
            faults: 0,
        }
    }
    /// The same bridges with the limit applied in `mode` (the scenario's
    /// `voltage_limit_mode`).
    pub fn with_mode(mut self, mode: LimitMode) -> Self {
        self.limit.mode = mode;
        self
    }
    /// The limit the command is brought within (V).
    pub fn limit(&self) -> f32 {
        self.limit.limit.unwrap_or(self.supply)
    }
    /// Bridge `i`'s PWM channel and direction pin.
    pub fn channel(&self, i: usize) -> (&P, &D) {
        (&self.pwm[i], &self.dir[i])
    }
}

impl<P: SetDutyCycle, D: OutputPin> Actuator<f32> for HBridges<P, D> {
    fn apply(&mut self, u: &Vector3<f32>) -> Vector3<f32> {
        let mut applied = Vector3::zeros();
        let limited = self.limit.limit(u); // saturate: the core's, as the simulator's
        for i in 0..3 {
            let v = limited[i];
            let max = self.pwm[i].max_duty_cycle();
            // Rounded to the nearest duty step; |v| <= supply keeps it within 0..=max.
            let duty = ((v.abs() / self.supply) * f32::from(max) + 0.5) as u16;
            let duty = duty.min(max);
            let dir = if v >= 0.0 {
                self.dir[i].set_high()
            } else {
                self.dir[i].set_low()
            };
            if dir.is_err() || self.pwm[i].set_duty_cycle(duty).is_err() {
                self.faults = self.faults.saturating_add(1);
            }
            let sign = if v >= 0.0 { 1.0 } else { -1.0 };
            applied[i] = sign * f32::from(duty) / f32::from(max) * self.supply;
        }
        applied
    }
}

/// One robot's loop: the controller of eq. (11), its reference, the odometry and the bridges.
pub struct ControlLoop<E, P, D> {
    pub controller: EnergyShaping<f32>,
    pub reference: Reference<f32>,
    pub sensor: EncoderOdometry<E>,
    pub actuator: HBridges<P, D>,
    period: f32,
    k: u32,
}

impl<E: Encoders, P: SetDutyCycle, D: OutputPin> ControlLoop<E, P, D> {
    pub fn new(
        controller: EnergyShaping<f32>,
        reference: Reference<f32>,
        sensor: EncoderOdometry<E>,
        actuator: HBridges<P, D>,
        period: f32,
    ) -> Self {
        ControlLoop {
            controller,
            reference,
            sensor,
            actuator,
            period,
            k: 0,
        }
    }

    /// The 10 ms tick: `t_k = k T` (from `k`, never accumulated), measure, eq. (11),
    /// saturate, write the duty cycles. Returns what was read, computed and applied; the
    /// saturated command is `clamp(c.u, +-limit)`.
    #[inline(never)]
    pub fn tick(&mut self) -> Sample<f32> {
        let t = self.k as f32 * self.period;
        self.k = self.k.wrapping_add(1);
        let r = self.reference.sample(t);
        sample(
            t,
            &r,
            &mut self.sensor,
            &mut self.controller,
            &mut self.actuator,
        )
    }
}
