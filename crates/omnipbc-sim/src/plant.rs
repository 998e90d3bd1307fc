//! Plants: what the simulator integrates. The model (parameters) is the plant value; the
//! state is a plain `Copy` vector owned by the simulator.

use crate::ode::{rk4_step, OdeState};
use nalgebra::{Complex, Matrix3, SVector, Vector3};
use omnipbc_core::Model;

/// A robot the simulator can integrate. `Mode` is the discrete part of the plant (which
/// contact radius each wheel has); smooth plants use `()`. The mode is a function of the
/// continuous state ([`Plant::mode`]), and the simulator locates the instants where it
/// changes as events, so `derivative` is only ever evaluated with the mode held fixed.
pub trait Plant {
    /// The continuous state the integrator advances.
    type State: OdeState;
    /// The discrete mode (`()` for smooth plants).
    type Mode: Copy + PartialEq + core::fmt::Debug;

    /// The state for pose `q0` and world-frame velocity `q_dot0`.
    fn initial_state(&self, q0: &Vector3<f64>, q_dot0: &Vector3<f64>) -> Self::State;
    /// The mode the plant is in at `x` (right-continuous in time).
    fn mode(&self, x: &Self::State) -> Self::Mode;
    /// The mode after `current` at `(t, x)` under the voltage `u`. Plants whose discrete
    /// state has memory or depends on the input (stick-slip friction) override this; the
    /// simulator locates its changes as events too. Default: [`Plant::mode`].
    fn next_mode(
        &self,
        _t: f64,
        x: &Self::State,
        _u: &Vector3<f64>,
        _current: Self::Mode,
    ) -> Self::Mode {
        self.mode(x)
    }
    /// For locating an event faster than by bisection: a function of the state that is
    /// continuous through the mode change between `lo` (in mode `mode`) and `hi` (where
    /// [`Plant::next_mode`] differs), negative on `lo`'s side and zero where the change
    /// happens, evaluated at `x` (a state of the same step between the two). `None` (the
    /// default) when the plant has no such function for this change: the simulator bisects.
    /// The simulator decides every bracket by the mode alone, so a residual only guides
    /// where it looks, and a poor one costs steps, never the instant's accuracy.
    fn event_residual(
        &self,
        _lo: &Self::State,
        _hi: &Self::State,
        _mode: Self::Mode,
        _x: &Self::State,
    ) -> Option<f64> {
        None
    }
    /// `x' = f(t, x, mode, u)`, `u` the voltages at the motor terminals.
    fn derivative(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
    ) -> Self::State;
    /// One classical RK4 step of length `h` from `(t, x)` under the voltage `u` held over the
    /// whole step, in mode `mode`: exactly [`rk4_step`] on [`Plant::derivative`] (the
    /// default). A plant may override it to reuse work between the four stages (the nominal
    /// plant computes `B_0 u` once and one `sin_cos`); it must compute the same step to
    /// round-off, which `tests/it/plants.rs` checks against the default.
    fn rk4_held(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
        h: f64,
    ) -> Self::State {
        rk4_step(&mut |tt, xx| self.derivative(tt, xx, mode, u), t, x, h)
    }
    /// One step of length `h` of the held-voltage integrator (`integrator = "held-gauss"`)
    /// from `(t, x)` under the voltage `u` held over it; `cache` keeps the coefficients
    /// that depend on `h` alone between calls. The nominal plant solves its heading in closed
    /// form and its translation by Gauss-Legendre collocation
    /// ([`NominalPlant::held_gauss_step`]). The default, for a plant without such a step, is
    /// [`Plant::rk4_held`] (scenarios refuse `held-gauss` on those plants, so that a run
    /// never takes RK4 when the file asks for another method).
    #[allow(clippy::too_many_arguments)]
    fn held_step(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
        h: f64,
        cache: &mut Option<HeldGauss>,
    ) -> Self::State {
        let _ = cache;
        self.rk4_held(t, x, mode, u, h)
    }
    /// The pose `q = [x, y, theta]`.
    fn pose(&self, x: &Self::State) -> Vector3<f64>;
    /// The world-frame velocity `q'`.
    fn velocity(&self, x: &Self::State) -> Vector3<f64>;
    /// The world-frame acceleration `q''` at `x` under `u`.
    fn acceleration(
        &self,
        t: f64,
        x: &Self::State,
        mode: Self::Mode,
        u: &Vector3<f64>,
    ) -> Vector3<f64>;
}

/// The paper's nominal model, eq. (5), with state `[q, q']` in the world frame.
#[derive(Clone, Copy, Debug)]
pub struct NominalPlant {
    /// The model whose eq. (5) is integrated.
    pub model: Model<f64>,
}

impl Plant for NominalPlant {
    type State = SVector<f64, 6>;
    type Mode = ();

    fn initial_state(&self, q0: &Vector3<f64>, q_dot0: &Vector3<f64>) -> Self::State {
        SVector::<f64, 6>::new(q0.x, q0.y, q0.z, q_dot0.x, q_dot0.y, q_dot0.z)
    }
    fn mode(&self, _x: &Self::State) {}
    #[inline]
    fn derivative(&self, _t: f64, x: &Self::State, _mode: (), u: &Vector3<f64>) -> Self::State {
        let q = x.fixed_rows::<3>(0).into_owned();
        let q_dot = x.fixed_rows::<3>(3).into_owned();
        let q_ddot = self.model.acceleration(&q, &q_dot, u); // eq. (5)
        SVector::<f64, 6>::new(q_dot.x, q_dot.y, q_dot.z, q_ddot.x, q_ddot.y, q_ddot.z)
    }
    fn rk4_held(
        &self,
        _t: f64,
        x: &Self::State,
        _mode: (),
        u: &Vector3<f64>,
        h: f64,
    ) -> Self::State {
        let m = &self.model;
        let body_u = m.body_input() * u; // B_0 u, constant over the step
        let (s0, c0) = heading_sin_cos(x[2]);
        // Eq. (5) depends on the pose only through the heading.
        let (q, v, _) = rk4_heading_velocity(
            &Vector3::new(x[0], x[1], x[2]),
            &Vector3::new(x[3], x[4], x[5]),
            &SVector::<f64, 0>::zeros(),
            h,
            |v, delta| {
                let (s, c) = stage_sin_cos(s0, c0, delta);
                (m.acceleration_rotated(s, c, v, &body_u), SVector::zeros()) // eq. (5)
            },
        );
        SVector::<f64, 6>::new(q.x, q.y, q.z, v.x, v.y, v.z)
    }
    fn held_step(
        &self,
        _t: f64,
        x: &Self::State,
        _mode: (),
        u: &Vector3<f64>,
        h: f64,
        cache: &mut Option<HeldGauss>,
    ) -> Self::State {
        // The coefficients are rebuilt only for another step length or model.
        if !matches!(cache, Some(c) if c.fits(&self.model, h)) {
            *cache = None;
        }
        let c = cache.get_or_insert_with(|| HeldGauss::new(&self.model, h));
        self.held_gauss_step(c, x, u)
    }
    fn pose(&self, x: &Self::State) -> Vector3<f64> {
        x.fixed_rows::<3>(0).into_owned()
    }
    fn velocity(&self, x: &Self::State) -> Vector3<f64> {
        x.fixed_rows::<3>(3).into_owned()
    }
    fn acceleration(&self, _t: f64, x: &Self::State, _mode: (), u: &Vector3<f64>) -> Vector3<f64> {
        // Model::acceleration (eq. 5), with the heading's sin_cos shared with the step that
        // starts from the same state.
        let (s, c) = heading_sin_cos(x[2]);
        let m = &self.model;
        m.acceleration_rotated(s, c, &self.velocity(x), &(m.body_input() * u))
    }
}

/// `theta.sin_cos()`, remembered for the last `theta` on this thread. In a sampled run the
/// simulator asks for the plant's acceleration at `(t_k, x_k)` (the row) and then steps from
/// the same `x_k`, and an event's trial steps all start from the same state: one `sin_cos`
/// serves them (the nominal plant, and the per-wheel plant without its optional physics).
/// The memory is keyed by the exact bits, so the result is always `theta.sin_cos()` itself.
#[inline]
pub(crate) fn heading_sin_cos(theta: f64) -> (f64, f64) {
    use core::cell::Cell;
    thread_local! {
        // sin_cos(+0.0) = (0, 1) exactly.
        static LAST: Cell<(u64, f64, f64)> = const { Cell::new((0, 0.0, 1.0)) };
    }
    LAST.with(|last| {
        let (bits, s, c) = last.get();
        if bits == theta.to_bits() {
            (s, c)
        } else {
            let (s, c) = theta.sin_cos();
            last.set((theta.to_bits(), s, c));
            (s, c)
        }
    })
}

impl NominalPlant {
    /// One step of the held-voltage integrator with the coefficients `c` (for the step
    /// length `c.step()`), from `x` under the voltage `u` held over the step.
    ///
    /// Eq. (5) with `M = diag(m, m, m_theta)`, `D = diag(d, d, d_theta)`, `C = c theta' J`
    /// and `B(theta) = R(theta) B_0` splits under a held voltage:
    /// - the heading, `m_theta theta'' + d_theta theta' = (B_0 u)_theta`, is linear with
    ///   constant coefficients and solved in closed form: with `a = d_theta / m_theta`,
    ///   `w_inf = (B_0 u)_theta / d_theta` and `delta = theta'_0 - w_inf`,
    ///   `theta'(s) = w_inf + delta e^(-a s)` and
    ///   `theta(s) = theta_0 + w_inf s + delta (1 - e^(-a s)) / a`;
    /// - the translation, as the complex velocity `w = x' + i y'`, is
    ///   `w' = -(d / m) w + i (c / m) theta'(s) w + e^(i theta(s)) F` with `F` the body-frame
    ///   force `(B_0 u)_x + i (B_0 u)_y` over `m`. In the frame turned by
    ///   `gamma Dtheta(s)`, `gamma = c / m`, `w = e^(i gamma Dtheta(s)) z`, the coupling drops
    ///   out: `z' = -(d / m) z + e^(i theta_0) F e^(i (1 - gamma) Dtheta(s))`, a linear
    ///   equation with a constant coefficient and a known forcing, and the position follows
    ///   from `p' = e^(i gamma Dtheta(s)) z`. This pair is integrated by three-stage
    ///   Gauss-Legendre collocation (order 6, A-stable), whose stage equations are linear
    ///   with a matrix fixed by `h` and `d / m` alone ([`HeldGauss`] keeps its inverse).
    ///
    /// The heading is exact, the translation of order 6: on the paper's robot one step per
    /// 10 ms sample gives the run's metrics within 1.2e-9 of RK4 at 0.1 ms
    /// (docs/simulator.md).
    pub fn held_gauss_step(
        &self,
        c: &HeldGauss,
        x: &SVector<f64, 6>,
        u: &Vector3<f64>,
    ) -> SVector<f64, 6> {
        // B_0 u, and the heading in closed form at the three nodes and the end.
        let body_u = self.model.body_input() * u;
        let w_inf = body_u.z * c.inv_d_theta;
        let delta = x[5] - w_inf;
        let dtheta: [f64; 4] = core::array::from_fn(|i| w_inf * c.s[i] + delta * c.psi[i]);
        let omega_h = w_inf + delta * c.decay_h;
        // The translation: z' = lambda z + G g(s), p' = rho(s) z.
        let (s0, c0) = heading_sin_cos(x[2]);
        let (fx, fy) = (body_u.x * c.inv_m, body_u.y * c.inv_m);
        let g_force = Complex::new(c0 * fx - s0 * fy, s0 * fx + c0 * fy); // e^(i theta_0) F
        let g: [Complex<f64>; 3] = core::array::from_fn(|i| rotation(c.kappa * dtheta[i]));
        let z0 = Complex::new(x[3], x[4]);
        let mut p = Complex::new(x[0], x[1]);
        let mut gsum = Complex::new(0.0, 0.0);
        for (i, gi) in g.iter().enumerate() {
            let qg = g[0] * c.q[i][0] + g[1] * c.q[i][1] + g[2] * c.q[i][2];
            let stage = z0 * c.p1[i] + g_force * qg; // Z_i
            p += rotation(c.gamma * dtheta[i]) * stage * c.hb[i];
            gsum += gi * c.end_g[i];
        }
        let z_h = z0 * c.end_z0 + g_force * gsum;
        let w_h = rotation(c.gamma * dtheta[3]) * z_h;
        SVector::<f64, 6>::new(p.re, p.im, x[2] + dtheta[3], w_h.re, w_h.im, omega_h)
    }
}

/// `e^(i d) = cos d + i sin d`, by [`small_sin_cos`].
#[inline]
fn rotation(d: f64) -> Complex<f64> {
    let (s, c) = small_sin_cos(d);
    Complex::new(c, s)
}

/// The coefficients of [`NominalPlant::held_gauss_step`] for one model and step length `h`:
/// everything in the step that depends on them alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldGauss {
    /// The model's `m`, `m_theta`, `d`, `d_theta` and `c`, to tell whether these
    /// coefficients are its.
    key: [f64; 5],
    /// `c_i h` for the three Gauss nodes, and `h` (the step).
    s: [f64; 4],
    /// `(1 - e^(-a s)) / a` at those instants (`a = d_theta / m_theta`).
    psi: [f64; 4],
    /// `e^(-a h)`.
    decay_h: f64,
    inv_d_theta: f64,
    inv_m: f64,
    gamma: f64,
    kappa: f64,
    /// With `P = (I + (d / m) h A)^-1` (A the Gauss matrix): the stage values are
    /// `Z = (P 1) z_0 + (h P A) g G`.
    p1: [f64; 3],
    q: [[f64; 3]; 3],
    /// `h b_i`, the weights.
    hb: [f64; 3],
    /// `z(h) = end_z0 z_0 + (end_g . g) G`, from `z(h) = z_0 + h sum b_i (lambda Z_i + G g_i)`.
    end_z0: f64,
    end_g: [f64; 3],
}

impl HeldGauss {
    /// The coefficients for `model` and the step length `h` (s).
    pub fn new(model: &Model<f64>, h: f64) -> Self {
        let (m, d) = (model.mass_diag(), model.damping_diag());
        let lambda = -d.x / m.x;
        let a = d.z / m.z;
        let gamma = model.coriolis_coefficient() / m.x;
        let r15 = 15f64.sqrt();
        let nodes = [0.5 - r15 / 10.0, 0.5, 0.5 + r15 / 10.0];
        let ga = Matrix3::new(
            5.0 / 36.0,
            2.0 / 9.0 - r15 / 15.0,
            5.0 / 36.0 - r15 / 30.0,
            5.0 / 36.0 + r15 / 24.0,
            2.0 / 9.0,
            5.0 / 36.0 - r15 / 24.0,
            5.0 / 36.0 + r15 / 30.0,
            2.0 / 9.0 + r15 / 15.0,
            5.0 / 36.0,
        );
        let b = [5.0 / 18.0, 4.0 / 9.0, 5.0 / 18.0];
        // I - h lambda A is invertible for every h lambda <= 0 (Gauss is A-stable); a
        // non-finite model or step gives non-finite coefficients, which the run reports.
        let pm = (Matrix3::identity() - ga * (h * lambda))
            .try_inverse()
            .unwrap_or(Matrix3::from_element(f64::NAN));
        let qm = pm * ga * h;
        let p1v = pm * Vector3::new(1.0, 1.0, 1.0);
        let s = [nodes[0] * h, nodes[1] * h, nodes[2] * h, h];
        let psi = s.map(|si| -(-a * si).exp_m1() / a);
        let hb = b.map(|bi| h * bi);
        let end_z0 = 1.0 + lambda * (hb[0] * p1v[0] + hb[1] * p1v[1] + hb[2] * p1v[2]);
        let end_g: [f64; 3] = core::array::from_fn(|j| {
            hb[j] + lambda * (hb[0] * qm[(0, j)] + hb[1] * qm[(1, j)] + hb[2] * qm[(2, j)])
        });
        HeldGauss {
            key: Self::key(model),
            s,
            psi,
            decay_h: (-a * h).exp(),
            inv_d_theta: 1.0 / d.z,
            inv_m: 1.0 / m.x,
            gamma,
            kappa: 1.0 - gamma,
            p1: [p1v[0], p1v[1], p1v[2]],
            q: core::array::from_fn(|i| [qm[(i, 0)], qm[(i, 1)], qm[(i, 2)]]),
            hb,
            end_z0,
            end_g,
        }
    }

    /// The step length these coefficients are for, s.
    pub fn step(&self) -> f64 {
        self.s[3]
    }

    /// True if these are the coefficients of `model` for a step of `h`: the same model
    /// parameters and a step within 1e-12 relative. A step of the sample grid, `t_k+1 - t_k`
    /// from times up to the run's duration, differs from the nominal step by the times'
    /// round-off (a few units in the last place of `t`, 4e-13 of a 10 ms step at t = 30 s);
    /// such a step is taken with the nominal step's coefficients, the length the grid stands
    /// for.
    pub fn fits(&self, model: &Model<f64>, h: f64) -> bool {
        self.key == Self::key(model) && (h - self.step()).abs() <= 1e-12 * self.step()
    }

    fn key(model: &Model<f64>) -> [f64; 5] {
        let (m, d) = (model.mass_diag(), model.damping_diag());
        [m.x, m.z, d.x, d.z, model.coriolis_coefficient()]
    }
}

/// One classical RK4 step of length `h` of `q' = v`, `v' = a`, `y' = b` for a plant whose
/// derivative depends on its velocity `v` and heading alone (not on `q` or `y` otherwise):
/// `(a, b) = stage(v, delta)` at a stage of velocity `v` whose heading is the step's initial
/// one plus `delta` (the heading's rate is `v.z`). Returns `(q, v, y)` after the step, each
/// `x + h/6 k1 + h/3 k2 + h/3 k3 + h/6 k4` summed in that order, as [`rk4_step`] sums it:
/// the plants' own steps ([`Plant::rk4_held`]) are RK4 on their derivatives to round-off.
#[inline]
pub(crate) fn rk4_heading_velocity<const N: usize>(
    q0: &Vector3<f64>,
    v1: &Vector3<f64>,
    y0: &SVector<f64, N>,
    h: f64,
    stage: impl Fn(&Vector3<f64>, f64) -> (Vector3<f64>, SVector<f64, N>),
) -> (Vector3<f64>, Vector3<f64>, SVector<f64, N>) {
    let v1 = *v1;
    let (a1, b1) = stage(&v1, 0.0);
    let v2 = v1 + a1 * (0.5 * h);
    let (a2, b2) = stage(&v2, 0.5 * h * v1.z);
    let v3 = v1 + a2 * (0.5 * h);
    let (a3, b3) = stage(&v3, 0.5 * h * v2.z);
    let v4 = v1 + a3 * h;
    let (a4, b4) = stage(&v4, h * v3.z);
    let (w1, w2) = (h / 6.0, h / 3.0);
    (
        q0 + v1 * w1 + v2 * w2 + v3 * w2 + v4 * w1,
        v1 + a1 * w1 + a2 * w2 + a3 * w2 + a4 * w1,
        y0 + b1 * w1 + b2 * w2 + b3 * w2 + b4 * w1,
    )
}

/// `(sin(theta_0 + delta), cos(theta_0 + delta))` from `s0 = sin theta_0`, `c0 = cos theta_0`
/// by the angle-sum formulas, with [`small_sin_cos`] of `delta`: the heading of an RK4 stage
/// from the step's initial one, without a `sin_cos` per stage.
#[inline]
pub(crate) fn stage_sin_cos(s0: f64, c0: f64, delta: f64) -> (f64, f64) {
    if delta == 0.0 {
        (s0, c0)
    } else {
        let (sd, cd) = small_sin_cos(delta);
        (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
    }
}

/// `(sin d, cos d)`. For `|d| <= 0.01` rad (a stage's heading change: 0.01 rad in 1 ms is
/// 10 rad/s) from the Taylor series to `d^7` and `d^8`, whose remainders are below
/// `d^9 / 9! < 3e-24` (far below one unit in the last place of the result); else from
/// `sin_cos`.
#[inline]
pub fn small_sin_cos(d: f64) -> (f64, f64) {
    if d.abs() > 0.01 {
        return d.sin_cos();
    }
    let d2 = d * d;
    // The coefficients as products by reciprocals (a division costs several multiplications).
    let sin = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0))));
    let cos = 1.0
        - d2 * 0.5
            * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0))));
    (sin, cos)
}
