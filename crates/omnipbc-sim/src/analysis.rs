//! Design and damping analysis of the closed loop of eq. (8) at constant heading (`C = 0`):
//! per axis `M s^2 + (D + K_d) s + K_p = 0`, with `M`, `D`, `K_p`, `K_d` diagonal.
//!
//! Definitions used throughout (docs/analysis.md):
//! - damping ratio `zeta = (D + K_d) / (2 sqrt(K_p M))`, natural frequency `omega_n = sqrt(K_p / M)`;
//! - slow pole: the root with the larger real part, `sigma = -Re(s_slow)`;
//! - settling time (2 %): `t_s = ln(1 / 0.02) / sigma`, the time in which the envelope
//!   `exp(-sigma t)` of the slow mode falls to 2 % of its initial value.

use omnipbc_core::{model::axis_poles, AxisPoles, BackEmf, Model, ParamError, RobotParams};

/// A controller kind's closed loop on the nominal plant of eq. (5) at constant heading
/// (`C = 0`, `B B^-1 = I`, so the axes decouple), written as a linear system per axis. Each
/// kind that has one derives it from its law (`scenario::kinds`); the load-time checks and
/// `omnipbc model` read the poles and the sampled loop from it, never from raw gains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearEquivalent {
    /// The error dynamics, as `omnipbc model` prints them (e.g. `M e'' + D e' + K_p e = 0`).
    pub equation: &'static str,
    /// `x`, `y`, `theta`.
    pub axes: [AxisLoop; 3],
}

/// One axis of a [`LinearEquivalent`], in two forms derived from the same law:
///
/// - continuous time: `m e'' + c e' + k e = 0` (the law's own coefficients, so that a
///   computed-torque `s^2 + 120 s + 3600` has its double root at -60 exactly);
/// - sampled: the plant axis `plant_m e'' + plant_d e' = tau` (eq. 5) with the law's command
///   evaluated at `t_k` and held, which in error coordinates is the state feedback
///   `tau_k = -(held_kp e_k + held_kd e'_k)` (the reference's own motion within a sample is
///   a forcing term and does not change stability). [`sampled_spectral_radius`] gives the
///   exact one-sample map's spectral radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisLoop {
    /// The coefficient of `e''` in the continuous-time loop.
    pub m: f64,
    /// The coefficient of `e'` in the continuous-time loop.
    pub c: f64,
    /// The coefficient of `e` in the continuous-time loop.
    pub k: f64,
    /// diag entries of eq. (5)'s `M` and `D` for this axis.
    pub plant_m: f64,
    /// diag entry of eq. (5)'s `D` for this axis.
    pub plant_d: f64,
    /// The held command's gains on `e_k` and `e'_k`, in eq. (5)'s units (V/m, V s/m; V/rad,
    /// V s/rad on theta).
    pub held_kp: f64,
    /// The held command's gain on `e'_k` (V s/m; V s/rad on theta).
    pub held_kd: f64,
}

impl AxisLoop {
    /// An eq. (11)-shaped law, `tau = M q_d'' + (C + D) q_d' - K_p e - K_d e'`:
    /// `M e'' + (D + K_d) e' + K_p e = 0`, held command `-K_p e_k - K_d e'_k`.
    pub fn energy_shaping(plant_m: f64, plant_d: f64, kp: f64, kd: f64) -> AxisLoop {
        AxisLoop {
            m: plant_m,
            c: plant_d + kd,
            k: kp,
            plant_m,
            plant_d,
            held_kp: kp,
            held_kd: kd,
        }
    }

    /// Computed torque, `tau = M (q_d'' - k_d e' - k_p e) + (C + D) q'` (gains in 1/s^2 and
    /// 1/s): `e'' + k_d e' + k_p e = 0`. Held, the term `D q'_k` cancels the plant's damping
    /// only at `t_k`, so the held command in error coordinates is
    /// `-(M k_p) e_k - (M k_d - D) e'_k`.
    pub fn computed_torque(plant_m: f64, plant_d: f64, kp: f64, kd: f64) -> AxisLoop {
        AxisLoop {
            m: 1.0,
            c: kd,
            k: kp,
            plant_m,
            plant_d,
            held_kp: plant_m * kp,
            held_kd: plant_m * kd - plant_d,
        }
    }

    /// The continuous-time poles, slow first.
    pub fn poles(&self) -> AxisPoles<f64> {
        axis_poles(self.m, self.c, self.k)
    }

    /// The spectral radius of the exact one-sample map under a zero-order hold of `ts` s.
    pub fn sampled_spectral_radius(&self, ts: f64) -> f64 {
        sampled_spectral_radius(self.plant_m, self.plant_d, self.held_kp, self.held_kd, ts)
    }

    /// The same with the command arriving `whole * ts + fraction` s after it was computed
    /// ([`delayed_map`]); with no delay, [`AxisLoop::sampled_spectral_radius`].
    pub fn delayed_spectral_radius(&self, ts: f64, whole: usize, fraction: f64) -> f64 {
        if whole == 0 && fraction == 0.0 {
            return self.sampled_spectral_radius(ts);
        }
        spectral_radius(&delayed_map(
            self.plant_m,
            self.plant_d,
            self.held_kp,
            self.held_kd,
            ts,
            whole,
            fraction,
        ))
    }
}

impl LinearEquivalent {
    /// Every axis an eq. (11)-shaped law with `K_p`, `K_d` on `model`.
    pub fn energy_shaping(
        equation: &'static str,
        model: &Model<f64>,
        kp: &[f64; 3],
        kd: &[f64; 3],
    ) -> LinearEquivalent {
        let (m, d) = (model.mass_diag(), model.damping_diag());
        LinearEquivalent {
            equation,
            axes: core::array::from_fn(|i| AxisLoop::energy_shaping(m[i], d[i], kp[i], kd[i])),
        }
    }

    /// The continuous-time poles per axis.
    pub fn poles(&self) -> [AxisPoles<f64>; 3] {
        self.axes.map(|a| a.poles())
    }

    /// The sampled loop's spectral radius per axis under a zero-order hold of `ts` s.
    pub fn sampled_spectral_radius(&self, ts: f64) -> [f64; 3] {
        self.axes.map(|a| a.sampled_spectral_radius(ts))
    }

    /// The sampled loop's spectral radius per axis with the actuation delay of `timing`
    /// ([`AxisLoop::delayed_spectral_radius`]); `None` for a continuous controller.
    pub fn timed_spectral_radius(&self, timing: &crate::sim::Timing) -> Option<[f64; 3]> {
        let ts = timing.period()?;
        let (whole, fraction) = timing.delay_split();
        Some(
            self.axes
                .map(|a| a.delayed_spectral_radius(ts, whole, fraction)),
        )
    }
}

/// The spectral radius of one axis' exact sampled-data loop: plant `m e'' + d e' = tau`
/// (eq. 5 at constant heading, where `B B^-1 = I` makes the axes independent), `tau` held on
/// each sample of length `ts` at `-kp e_k - kd e'_k`. With `a = d / m`, `E = exp(-a ts)`,
/// the one-sample map of `[e, e']` is
/// `[[1 - kp g, (1 - E)/a - kd g], [-kp h, E - kd h]]`, `g = (ts - (1 - E)/a) / d`,
/// `h = (1 - E) / d`. The loop is stable iff the result is `< 1`. `kp`, `kd` are the held
/// command's gains ([`AxisLoop`]: eq. (11)'s `K_p`, `K_d` for the energy-shaping laws).
pub fn sampled_spectral_radius(m: f64, d: f64, kp: f64, kd: f64, ts: f64) -> f64 {
    let a = d / m;
    let e = (-a * ts).exp();
    let one_minus_e = -(-a * ts).exp_m1();
    let g = (ts - one_minus_e / a) / d;
    let h = one_minus_e / d;
    let p11 = 1.0 - kp * g;
    let p12 = one_minus_e / a - kd * g;
    let p21 = -kp * h;
    let p22 = e - kd * h;
    let tr = p11 + p22;
    let det = p11 * p22 - p12 * p21;
    let disc = tr * tr / 4.0 - det;
    if disc >= 0.0 {
        let sq = disc.sqrt();
        (tr / 2.0 + sq).abs().max((tr / 2.0 - sq).abs())
    } else {
        det.sqrt()
    }
}

/// The exact one-sample map of `[e, e']` of [`sampled_spectral_radius`]'s loop, as a matrix
/// (the same entries): `[[1 - kp g, (1 - E)/a - kd g], [-kp h, E - kd h]]`.
pub fn sampled_map(m: f64, d: f64, kp: f64, kd: f64, ts: f64) -> nalgebra::Matrix2<f64> {
    let a = d / m;
    let e = (-a * ts).exp();
    let one_minus_e = -(-a * ts).exp_m1();
    let g = (ts - one_minus_e / a) / d;
    let h = one_minus_e / d;
    nalgebra::Matrix2::new(1.0 - kp * g, one_minus_e / a - kd * g, -kp * h, e - kd * h)
}

/// One axis `m e'' + d e' = tau` over `s` seconds with `tau` constant: `[e, e']` goes to
/// `Phi(s) [e, e'] + Gamma(s) tau`, `Phi = [[1, (1 - E)/a], [0, E]]`,
/// `Gamma = [(s - (1 - E)/a) / d, (1 - E) / d]`, `a = d / m`, `E = exp(-a s)`.
fn hold_over(m: f64, d: f64, s: f64) -> (nalgebra::Matrix2<f64>, nalgebra::Vector2<f64>) {
    let a = d / m;
    let e = (-a * s).exp();
    let one_minus_e = -(-a * s).exp_m1();
    (
        nalgebra::Matrix2::new(1.0, one_minus_e / a, 0.0, e),
        nalgebra::Vector2::new((s - one_minus_e / a) / d, one_minus_e / d),
    )
}

/// The exact one-sample map of [`sampled_map`]'s loop when the command computed at `t_k`
/// reaches the motors `whole * ts + fraction` later (`0 <= fraction < ts`;
/// [`crate::sim::Timing::delay_split`]). The state is `[e_k, e'_k, tau_{k-1}, ..., tau_{k-L}]`
/// with the `L = whole + (fraction > 0)` commands computed but not yet all applied,
/// `tau_j = -kp e_j - kd e'_j`. Over `[t_k, t_k + fraction)` the motors hold
/// `tau_{k-whole-1}`, over the rest of the sample `tau_{k-whole}`, so
/// `[e, e']_{k+1} = Phi(ts) [e, e']_k + Phi(ts - fraction) Gamma(fraction) tau_{k-whole-1}
/// + Gamma(ts - fraction) tau_{k-whole}` ([`hold_over`]'s `Phi`, `Gamma`). With no delay it is
/// [`sampled_map`]; with one whole sample its eigenvalues are the roots of
/// `det(z (z I - Phi) + Gamma K) = 0`, `K = [kp, kd]`.
#[allow(clippy::too_many_arguments)]
pub fn delayed_map(
    m: f64,
    d: f64,
    kp: f64,
    kd: f64,
    ts: f64,
    whole: usize,
    fraction: f64,
) -> nalgebra::DMatrix<f64> {
    let lags = whole + usize::from(fraction > 0.0);
    let n = 2 + lags;
    let mut a = nalgebra::DMatrix::zeros(n, n);
    let (phi, _) = hold_over(m, d, ts);
    a.view_mut((0, 0), (2, 2)).copy_from(&phi);
    // `tau_{k-lag}` enters the error rows through `v`: the current command is `-K z_k`, an
    // older one is a state.
    let mut add = |lag: usize, v: nalgebra::Vector2<f64>| {
        if lag == 0 {
            for r in 0..2 {
                a[(r, 0)] -= v[r] * kp;
                a[(r, 1)] -= v[r] * kd;
            }
        } else {
            for r in 0..2 {
                a[(r, 1 + lag)] += v[r];
            }
        }
    };
    if fraction > 0.0 {
        let (phi_rest, gamma_rest) = hold_over(m, d, ts - fraction);
        let (_, gamma_first) = hold_over(m, d, fraction);
        add(whole + 1, phi_rest * gamma_first);
        add(whole, gamma_rest);
    } else {
        add(whole, hold_over(m, d, ts).1);
    }
    if lags > 0 {
        // The queue shifts: tau_k enters, tau_{k-L} leaves.
        a[(2, 0)] = -kp;
        a[(2, 1)] = -kd;
        for i in 1..lags {
            a[(2 + i, 1 + i)] = 1.0;
        }
    }
    a
}

/// The spectral radius of a one-sample map such as [`delayed_map`]'s (the largest eigenvalue
/// modulus).
pub fn spectral_radius(a: &nalgebra::DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// The fraction of the settling-time definition (2 %).
pub const SETTLING_FRACTION: f64 = 0.02;

/// The axis names, in the order of `q = [x, y, theta]`.
pub const AXES: [&str; 3] = ["x", "y", "theta"];

/// `t_s = ln(1/0.02) / sigma_slow`, s (infinite for a pole at or right of the origin).
pub fn settling_time(p: &AxisPoles<f64>) -> f64 {
    let sigma = -p.slow.re;
    if sigma > 0.0 {
        -SETTLING_FRACTION.ln() / sigma
    } else {
        f64::INFINITY
    }
}

/// `sigma` such that [`settling_time`] is `t_s`.
pub fn decay_rate_for_settling_time(t_s: f64) -> f64 {
    -SETTLING_FRACTION.ln() / t_s
}

/// What the design is asked to meet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// `zeta >= value`.
    DampingRatio(f64),
    /// `t_s <= value` (s), the 2 % settling time of the slow pole.
    SettlingTime(f64),
}

/// The answer for one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// The robot's own damping `D` meets the target with the given `K_p`: no injection.
    Enough,
    /// Inject `kd` (>= 0); with it the target is met exactly.
    Inject {
        /// `K_d` to inject (V s/m; V s/rad on theta).
        kd: f64,
    },
    /// No `K_d >= 0` meets the target with this `K_p`; `kp` and `kd` meet it (the smallest
    /// `K_p` that does, with the `K_d` it then needs, possibly 0).
    RaiseKp {
        /// The smallest `K_p` that meets the target.
        kp: f64,
        /// The `K_d` that `kp` then needs (possibly 0).
        kd: f64,
    },
}

/// One axis of the design sheet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisDesign {
    /// diag entries of M, D (eq. 5), and the gains.
    pub m: f64,
    /// diag entry of eq. (5)'s `D`.
    pub d: f64,
    /// The scenario's `K_p` on this axis.
    pub kp: f64,
    /// The scenario's `K_d` on this axis.
    pub kd: f64,
    /// Poles with the scenario's `K_d` and their 2 % settling time.
    pub poles: AxisPoles<f64>,
    /// 2 % settling time of `poles`, s.
    pub settling_time_s: f64,
    /// Poles with `K_d = 0` (the robot's own damping only).
    pub poles_own: AxisPoles<f64>,
    /// 2 % settling time of `poles_own`, s.
    pub settling_time_own_s: f64,
    /// The recommendation for this axis.
    pub verdict: Verdict,
    /// Poles and settling time after the recommended change.
    pub poles_designed: AxisPoles<f64>,
    /// 2 % settling time of `poles_designed`, s.
    pub settling_time_designed_s: f64,
}

impl AxisDesign {
    /// True if the recommendation injects damping (`K_d > 0`).
    pub fn needs_injection(&self) -> bool {
        self.designed_gains().1 > 0.0
    }
    /// `(K_p, K_d)` after the recommendation.
    pub fn designed_gains(&self) -> (f64, f64) {
        match self.verdict {
            Verdict::Enough => (self.kp, 0.0),
            Verdict::Inject { kd } => (self.kp, kd),
            Verdict::RaiseKp { kp, kd } => (kp, kd),
        }
    }
}

/// Design for one axis `m s^2 + (d + K_d) s + k_p`.
///
/// Damping ratio target `zeta*`: `K_d = max(0, 2 zeta* sqrt(k_p m) - d)`.
///
/// Settling-time target `t_s*`, `sigma* = ln 50 / t_s*`: the slow decay rate as a function of
/// the total damping `c` is `c / 2m` up to critical damping (`c = 2 sqrt(k_p m)`, where it is
/// `omega_n`), and falls beyond it, so `sigma_slow >= sigma*` holds for
/// `c in [2 m sigma*, (m sigma*^2 + k_p) / sigma*]` (empty if `sigma* > omega_n`):
/// - `d` inside: enough; `d` below: `K_d = 2 m sigma* - d`;
/// - `d` above (too much damping) or `sigma* > omega_n`: no `K_d` helps; the smallest
///   `K_p` is `d sigma* - m sigma*^2` if `d >= 2 m sigma*` (with `K_d = 0`), otherwise
///   `m sigma*^2` with `K_d = 2 m sigma* - d` (critical damping at `sigma*`).
pub fn design_axis(m: f64, d: f64, kp: f64, kd: f64, target: Target) -> AxisDesign {
    let poles = axis_poles(m, d + kd, kp);
    let poles_own = axis_poles(m, d, kp);
    let verdict = match target {
        Target::DampingRatio(zeta) => {
            let c = 2.0 * zeta * (kp * m).sqrt();
            if d >= c {
                Verdict::Enough
            } else {
                Verdict::Inject { kd: c - d }
            }
        }
        Target::SettlingTime(ts) => {
            let sigma = decay_rate_for_settling_time(ts);
            let lower = 2.0 * m * sigma;
            let upper = (m * sigma * sigma + kp) / sigma;
            if sigma * sigma <= kp / m && d >= lower && d <= upper {
                Verdict::Enough
            } else if sigma * sigma <= kp / m && d < lower {
                Verdict::Inject { kd: lower - d }
            } else if d >= lower {
                Verdict::RaiseKp {
                    kp: d * sigma - m * sigma * sigma,
                    kd: 0.0,
                }
            } else {
                Verdict::RaiseKp {
                    kp: m * sigma * sigma,
                    kd: lower - d,
                }
            }
        }
    };
    let mut a = AxisDesign {
        m,
        d,
        kp,
        kd,
        poles,
        settling_time_s: settling_time(&poles),
        poles_own,
        settling_time_own_s: settling_time(&poles_own),
        verdict,
        poles_designed: poles_own,
        settling_time_designed_s: 0.0,
    };
    let (kp2, kd2) = a.designed_gains();
    a.poles_designed = axis_poles(m, d + kd2, kp2);
    a.settling_time_designed_s = settling_time(&a.poles_designed);
    a
}

/// The design sheet of a robot: one [`AxisDesign`] per axis of `q = [x, y, theta]`.
pub fn design(model: &Model<f64>, kp: &[f64; 3], kd: &[f64; 3], target: Target) -> [AxisDesign; 3] {
    let m = model.mass_diag();
    let d = model.damping_diag();
    core::array::from_fn(|i| design_axis(m[i], d[i], kp[i], kd[i], target))
}

/// The motion the robot can hold at its voltage limit `U`, from eq. (5) at constant heading
/// (`C = 0`, since `C` is proportional to `theta'`).
///
/// Translation at speed `v` and acceleration `a` along the body direction `psi` needs
/// `B u = M q'' + D q'`, and `B_0^-1 = B_0^T diag(2/3, 2/3, 1 / (3 L_0^2))` gives wheel `i`
/// (driving along the unit vector `n_i` at 0, 120 and 240 degrees) the voltage
/// `u_i = (2/3) (M_x a + D_x v) cos(psi - phi_i)` for `a` parallel to `v`. The largest
/// `|cos(psi - phi_i)|` over the wheels lies between `cos 30 deg = sqrt(3)/2` (between two
/// wheel axes) and 1 (along a wheel axis), so at `|u_i| <= U`:
/// - in every direction: `M_x a + D_x v <= 3 U / 2`, i.e. speed `3 U / (2 D_x)` and
///   acceleration from rest `3 U / (2 M_x)`;
/// - in the best directions (midway between wheel axes): `M_x a + D_x v <= sqrt(3) U`.
///
/// Rotation on the spot: `u_i = (M_theta alpha + D_theta omega) / (3 L_0)` on every wheel,
/// so `M_theta alpha + D_theta omega <= 3 L_0 U`: rate `3 L_0 U / D_theta`, acceleration from
/// rest `3 L_0 U / M_theta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// V, the limit `U` these are for.
    pub voltage_limit: f64,
    /// m/s held in every direction: `3 U / (2 D_x)`.
    pub speed_any_direction: f64,
    /// m/s held midway between wheel axes: `sqrt(3) U / D_x`.
    pub speed_best_direction: f64,
    /// m/s^2 from rest in every direction: `3 U / (2 M_x)`.
    pub acceleration_any_direction: f64,
    /// m/s^2 from rest midway between wheel axes: `sqrt(3) U / M_x`.
    pub acceleration_best_direction: f64,
    /// rad/s held on the spot: `3 L_0 U / D_theta`.
    pub angular_rate: f64,
    /// rad/s^2 from rest on the spot: `3 L_0 U / M_theta`.
    pub angular_acceleration: f64,
}

/// [`MotionLimits`] of `model` at the voltage limit `u_max` (V).
pub fn motion_limits(model: &Model<f64>, u_max: f64) -> MotionLimits {
    let (m, d) = (model.mass_diag(), model.damping_diag());
    let l0 = model.l0();
    let sqrt3 = 3f64.sqrt();
    MotionLimits {
        voltage_limit: u_max,
        speed_any_direction: 1.5 * u_max / d.x,
        speed_best_direction: sqrt3 * u_max / d.x,
        acceleration_any_direction: 1.5 * u_max / m.x,
        acceleration_best_direction: sqrt3 * u_max / m.x,
        angular_rate: 3.0 * l0 * u_max / d.z,
        angular_acceleration: 3.0 * l0 * u_max / m.z,
    }
}

/// D's two parts per unit of `n^2 / r^2` (Remark 1): viscous friction `b_0` and the back-EMF
/// term `k_t k_b / R_a`, both N m s/rad at the motor shaft.
pub fn damping_parts(p: &RobotParams<f64>) -> (f64, f64) {
    let kb = p.motor().back_emf().volt_second_per_rad();
    (
        p.motor().viscous_friction(),
        p.motor().torque_constant() * kb / p.motor().armature_resistance(),
    )
}

/// The robot with another gear ratio and wheel radius (everything else equal), validated
/// again.
pub fn with_drive(
    p: &RobotParams<f64>,
    gear_ratio: f64,
    wheel_radius: f64,
) -> Result<RobotParams<f64>, ParamError> {
    let mut q = p.spec();
    q.motor.gear_ratio = gear_ratio;
    q.wheel_radius = wheel_radius;
    RobotParams::try_from(q)
}

/// The robot with another back-EMF constant, validated again.
pub fn with_back_emf(
    p: &RobotParams<f64>,
    back_emf: BackEmf<f64>,
) -> Result<RobotParams<f64>, ParamError> {
    let mut q = p.spec();
    q.motor.back_emf = back_emf;
    RobotParams::try_from(q)
}

/// One point of the damping analysis (Remark 1): the robot with gear ratio `n` and wheel
/// radius `r`, energy shaping only (`K_d = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingPoint {
    /// `n`, the gear reduction ratio.
    pub gear_ratio: f64,
    /// `r`, m.
    pub wheel_radius_m: f64,
    /// diag(D), eq. (5) / Remark 1.
    pub d: [f64; 3],
    /// The viscous-friction part of diag(D) (the rest is back-EMF).
    pub d_viscous: [f64; 3],
    /// `zeta_i` per axis with `K_d = 0`.
    pub damping_ratio: [f64; 3],
    /// The slow pole's real part, 1/s (a real pole when `zeta >= 1`).
    pub slow_pole: [f64; 3],
    /// 2 % settling time per axis, s.
    pub settling_time_s: [f64; 3],
    /// `zeta_i >= target` on every axis: energy shaping alone is enough.
    pub enough: bool,
}

/// Evaluates [`DampingPoint`] for the robot `p` with `n` and `r` replaced.
pub fn damping_point(
    p: &RobotParams<f64>,
    kp: &[f64; 3],
    gear_ratio: f64,
    wheel_radius: f64,
    target_zeta: f64,
) -> Option<DampingPoint> {
    let q = with_drive(p, gear_ratio, wheel_radius).ok()?;
    let model = Model::new(q).ok()?;
    let (visc, emf) = damping_parts(&q);
    let d = model.damping_diag();
    let poles = model.closed_loop_poles(&nalgebra::Vector3::from(*kp), &nalgebra::Vector3::zeros());
    let zeta: [f64; 3] = core::array::from_fn(|i| poles[i].damping_ratio);
    Some(DampingPoint {
        gear_ratio,
        wheel_radius_m: wheel_radius,
        d: [d.x, d.y, d.z],
        d_viscous: core::array::from_fn(|i| d[i] * visc / (visc + emf)),
        damping_ratio: zeta,
        slow_pole: core::array::from_fn(|i| poles[i].slow.re),
        settling_time_s: core::array::from_fn(|i| settling_time(&poles[i])),
        enough: zeta.iter().all(|z| *z >= target_zeta),
    })
}

/// The value of a drive parameter at which axis `axis`'s damping ratio crosses
/// `target_zeta`, by bisection on `[lo, hi]` (`zeta` rises monotonically with `n`, since
/// `zeta^2 = a^2 n^3 / (4 K_p (c_1 n^2 + c_0))`, and falls with `r`); `None` if it does not
/// cross inside. `vary_gear_ratio`: `n` varies (at `r`), otherwise `r` varies (at `n`).
pub fn damping_crossing(
    p: &RobotParams<f64>,
    kp: &[f64; 3],
    axis: usize,
    target_zeta: f64,
    vary_gear_ratio: bool,
    lo: f64,
    hi: f64,
) -> Option<f64> {
    let f = |x: f64| -> Option<f64> {
        let (n, r) = if vary_gear_ratio {
            (x, p.wheel_radius())
        } else {
            (p.motor().gear_ratio(), x)
        };
        Some(damping_point(p, kp, n, r, target_zeta)?.damping_ratio[axis] - target_zeta)
    };
    let (mut a, mut b) = (lo, hi);
    let (fa, fb) = (f(a)?, f(b)?);
    if fa == 0.0 {
        return Some(a);
    }
    if fa.signum() == fb.signum() {
        return None;
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let fm = f(m)?;
        if fm.signum() == fa.signum() {
            a = m;
        } else {
            b = m;
        }
        if (b - a).abs() <= 1e-14 * b.abs().max(a.abs()) {
            break;
        }
    }
    Some(0.5 * (a + b))
}
