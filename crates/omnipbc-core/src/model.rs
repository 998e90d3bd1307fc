//! The dynamic model of eqs. (1) to (5), computed once from the parameters.
//!
//! All matrices of eqs. (3) to (5) carry the paper's factor `1 / beta2`: the equations are
//! written in volts, so `tau = B u` is a "virtual voltage" and `K_p` is in V/m (V/rad).

use crate::params::{ParamError, RobotParams};
use crate::Real;
use nalgebra::{Complex, Matrix3, Vector3};

/// The model of one robot. Immutable; every derived constant is computed in [`Model::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model<T: Real> {
    params: RobotParams<T>,
    beta0: T,
    beta1: T,
    beta2: T,
    l0: T,
    /// `k_b` in V s/rad.
    kb: T,
    /// diag(M) of eq. (5).
    m_diag: Vector3<T>,
    /// diag(D) of eq. (5).
    d_diag: Vector3<T>,
    /// `(3/2) beta0 / beta2`, the coefficient of `theta_dot` in C of eq. (5).
    c_coef: T,
    /// `B_0` of eq. (3) (constant: computed once, as every derived matrix here).
    b0: Matrix3<T>,
    /// `B_0^-1 = B_0^T diag(2/3, 2/3, 1/(3 L_0^2))`.
    b0_inv: Matrix3<T>,
}

/// The two closed-loop poles of one axis of `M s^2 + (D + K_d) s + K_p = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisPoles<T> {
    /// The slower pole (larger real part).
    pub slow: Complex<T>,
    /// The faster pole.
    pub fast: Complex<T>,
    /// `zeta = (D + K_d) / (2 sqrt(K_p M))`.
    pub damping_ratio: T,
    /// `omega_n = sqrt(K_p / M)`, rad/s.
    pub natural_frequency: T,
}

impl<T: Real> Model<T> {
    /// Derives beta0, beta1, beta2 (Table 1) and the matrices of eq. (5). A [`RobotParams`]
    /// is valid by construction, so this returns `Ok` for every value it is given.
    pub fn new(params: RobotParams<T>) -> Result<Self, ParamError> {
        let p = params;
        let m = *p.motor();
        let n = m.gear_ratio();
        let r = p.wheel_radius();
        let kb = m.back_emf_constant();
        let n2_r2 = n * n / (r * r);
        let beta0 = n2_r2 * m.rotor_inertia(); // Table 1
        let beta1 =
            n2_r2 * (m.viscous_friction() + m.torque_constant() * kb / m.armature_resistance()); // Table 1
        let beta2 = n * m.torque_constant() / (r * m.armature_resistance()); // Table 1
        let l0 = p.contact_radius();
        let three = T::lit(3.0);
        let three_halves = T::lit(1.5);
        let m_diag = Vector3::new(
            (three_halves * beta0 + p.mass()) / beta2,
            (three_halves * beta0 + p.mass()) / beta2,
            (three * beta0 * l0 * l0 + p.inertia()) / beta2,
        ); // eq. (5), M
        let d_diag = Vector3::new(
            three_halves * beta1 / beta2,
            three_halves * beta1 / beta2,
            three * beta1 * l0 * l0 / beta2,
        ); // eq. (5), D
        let h = T::lit(0.5);
        let sq = T::lit(3.0).sqrt() * h;
        let b0 = Matrix3::new(-h, -h, T::one(), sq, -sq, T::zero(), l0, l0, l0); // eq. (3), B_0
        let g = Vector3::new(
            T::lit(2.0 / 3.0),
            T::lit(2.0 / 3.0),
            T::one() / (three * l0 * l0),
        );
        let b0_inv = b0.transpose() * Matrix3::from_diagonal(&g);
        Ok(Model {
            params: p,
            b0,
            b0_inv,
            beta0,
            beta1,
            beta2,
            l0,
            kb,
            m_diag,
            d_diag,
            c_coef: three_halves * beta0 / beta2,
        })
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &RobotParams<T> {
        &self.params
    }
    /// `beta0 = n^2 I_0 / r^2` (Table 1), kg.
    pub fn beta0(&self) -> T {
        self.beta0
    }
    /// `beta1 = n^2 / r^2 (b_0 + k_t k_b / R_a)` (Table 1), N s/m.
    pub fn beta1(&self) -> T {
        self.beta1
    }
    /// `beta2 = n k_t / (r R_a)` (Table 1), N/V.
    pub fn beta2(&self) -> T {
        self.beta2
    }
    /// `L_0`, m.
    pub fn l0(&self) -> T {
        self.l0
    }
    /// `k_b`, V s/rad.
    pub fn back_emf_constant(&self) -> T {
        self.kb
    }
    /// diag(M) of eq. (5).
    pub fn mass_diag(&self) -> Vector3<T> {
        self.m_diag
    }
    /// diag(D) of eq. (5).
    pub fn damping_diag(&self) -> Vector3<T> {
        self.d_diag
    }
    /// The C coefficient `c = (3/2) beta0 / beta2`: `C(theta_dot) = c theta_dot J`.
    pub fn coriolis_coefficient(&self) -> T {
        self.c_coef
    }

    /// `R(theta)`, eq. (1): world from body.
    pub fn world_from_body(theta: T) -> Matrix3<T> {
        let (s, c) = theta.sin_cos();
        Self::world_from_body_rotated(s, c)
    }

    /// [`Self::world_from_body`] for `(sin theta, cos theta) = (s, c)` given.
    pub fn world_from_body_rotated(s: T, c: T) -> Matrix3<T> {
        let z = T::zero();
        Matrix3::new(c, -s, z, s, c, z, z, z, T::one())
    }

    /// `M_0` of eq. (3).
    pub fn body_mass(&self) -> Matrix3<T> {
        Matrix3::from_diagonal(&self.m_diag)
    }

    /// `C_0(theta_dot)` of eq. (3).
    pub fn body_coriolis(&self, theta_dot: T) -> Matrix3<T> {
        let d = self.d_diag;
        let w = self.params.mass() * theta_dot / self.beta2;
        let z = T::zero();
        Matrix3::new(d.x, -w, z, w, d.y, z, z, z, d.z)
    }

    /// `B_0` of eq. (3): column i maps wheel i's voltage to body force and torque.
    pub fn body_input(&self) -> Matrix3<T> {
        self.b0
    }

    /// `M` of eq. (5) (equal to `M_0`: its x and y entries are equal, so `R M_0 R^T = M_0`).
    pub fn mass(&self) -> Matrix3<T> {
        Matrix3::from_diagonal(&self.m_diag)
    }

    /// `C(theta_dot)` of eq. (5): skew-symmetric, `c theta_dot [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]`.
    pub fn coriolis(&self, theta_dot: T) -> Matrix3<T> {
        let w = self.c_coef * theta_dot;
        let z = T::zero();
        Matrix3::new(z, w, z, -w, z, z, z, z, z)
    }

    /// `D` of eq. (5).
    pub fn damping(&self) -> Matrix3<T> {
        Matrix3::from_diagonal(&self.d_diag)
    }

    /// `B(theta) = R(theta) B_0` of eq. (5).
    pub fn input(&self, theta: T) -> Matrix3<T> {
        Self::world_from_body(theta) * self.body_input()
    }

    /// [`Self::input`] for `(sin theta, cos theta) = (s, c)` given (the same numbers).
    pub fn input_rotated(&self, s: T, c: T) -> Matrix3<T> {
        Self::world_from_body_rotated(s, c) * self.body_input()
    }

    /// `B(theta)^-1 = B_0^-1 R(theta)^T` in closed form. The rows of `B_0` are orthogonal,
    /// `B_0 B_0^T = diag(3/2, 3/2, 3 L_0^2)`, so `B_0^-1 = B_0^T diag(2/3, 2/3, 1/(3 L_0^2))`
    /// (and `det B_0 = (3 sqrt 3 / 2) L_0`).
    pub fn input_inverse(&self, theta: T) -> Matrix3<T> {
        self.b0_inv * Self::world_from_body(theta).transpose()
    }

    /// `B(theta)^-1 w = B_0^-1 (R(theta)^T w)` for `(sin theta, cos theta) = (s, c)`: a
    /// world-frame force and torque `w` to motor voltages, without forming the matrix (the
    /// controllers apply it to each part of eq. (11) with one `sin_cos`).
    #[inline]
    pub fn voltages_for(&self, s: T, c: T, w: &Vector3<T>) -> Vector3<T> {
        let body = Vector3::new(c * w.x + s * w.y, c * w.y - s * w.x, w.z); // R^T w
        self.b0_inv * body
    }

    /// `det B_0 = (3 sqrt 3 / 2) L_0` (also `det B(theta)`, since `det R = 1`).
    pub fn input_determinant(&self) -> T {
        T::lit(1.5) * T::lit(3.0).sqrt() * self.l0
    }

    /// Eq. (5) solved for the acceleration: `q'' = M^-1 (B(theta) u - (C(theta_dot) + D) q')`.
    pub fn acceleration(&self, q: &Vector3<T>, q_dot: &Vector3<T>, u: &Vector3<T>) -> Vector3<T> {
        let (s, c) = q.z.sin_cos();
        self.acceleration_rotated(s, c, q_dot, &(self.b0 * u))
    }

    /// Eq. (5) with the body-frame input `B_0 u` given and `(sin theta, cos theta) = (s, c)`:
    /// `B(theta) u = R(theta) B_0 u`, and `C + D` applied entry by entry (C is skew with the
    /// one coefficient `c theta'`, D diagonal). Integrators that hold `u` over a step compute
    /// `B_0 u` once and reuse the trigonometry (see `omnipbc_sim::plant`).
    #[inline]
    pub fn acceleration_rotated(
        &self,
        s: T,
        c: T,
        q_dot: &Vector3<T>,
        body_u: &Vector3<T>,
    ) -> Vector3<T> {
        let tau = Vector3::new(
            c * body_u.x - s * body_u.y,
            s * body_u.x + c * body_u.y,
            body_u.z,
        ); // R(theta) B_0 u
        self.acceleration_from_tau(q_dot, &tau)
    }

    /// Eq. (5) with the virtual input `tau = B u` given.
    #[inline]
    pub fn acceleration_from_tau(&self, q_dot: &Vector3<T>, tau: &Vector3<T>) -> Vector3<T> {
        (tau - self.coriolis_damping(q_dot.z, q_dot)).component_div(&self.m_diag)
    }

    /// `(C(theta_dot) + D) v` of eq. (5), entry by entry: `C = c theta_dot [[0, 1, 0], [-1, 0,
    /// 0], [0, 0, 0]]` and `D` diagonal (eq. (5) applies it to `q'`, eq. (11) to `q_d'`).
    #[inline]
    pub fn coriolis_damping(&self, theta_dot: T, v: &Vector3<T>) -> Vector3<T> {
        let w = self.c_coef * theta_dot;
        let d = self.d_diag;
        Vector3::new(d.x * v.x + w * v.y, d.y * v.y - w * v.x, d.z * v.z)
    }

    /// The closed-loop poles of each axis of `M e'' + (D + K_d) e' + K_p e = 0` (eq. 8 with
    /// `C = 0`, i.e. at constant heading; M, D, K_p and K_d diagonal).
    pub fn closed_loop_poles(&self, kp: &Vector3<T>, kd: &Vector3<T>) -> [AxisPoles<T>; 3] {
        core::array::from_fn(|i| axis_poles(self.m_diag[i], self.d_diag[i] + kd[i], kp[i]))
    }
}

/// Roots of `m s^2 + d s + k = 0`, slow root first.
pub fn axis_poles<T: Real>(m: T, d: T, k: T) -> AxisPoles<T> {
    let two = T::lit(2.0);
    let disc = d * d - T::lit(4.0) * m * k;
    let re = -d / (two * m);
    let (slow, fast) = if disc >= T::zero() {
        let sq = disc.sqrt();
        // The numerically stable pair: q = -(d + sqrt(disc)) / 2, s_fast = q / m, s_slow = k / q.
        let q = -(d + sq) / two;
        let fast = q / m;
        let slow = if q != T::zero() { k / q } else { T::zero() };
        (Complex::new(slow, T::zero()), Complex::new(fast, T::zero()))
    } else {
        let im = (-disc).sqrt() / (two * m);
        (Complex::new(re, im), Complex::new(re, -im))
    };
    let wn = (k / m).sqrt();
    AxisPoles {
        slow,
        fast,
        damping_ratio: d / (two * (k * m).sqrt()),
        natural_frequency: wn,
    }
}
