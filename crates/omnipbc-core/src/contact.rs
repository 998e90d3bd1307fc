//! The model of eq. (5) rebuilt from the contact radius each wheel has at this instant.
//!
//! The paper's `B_0` of eq. (3) has the third row `[L_0, L_0, L_0]`. A MY wheel-II touches the
//! ground at `D_in` or `D_out`, so wheel i really has the lever arm `L_i`, and
//! `A = [[-1/2, -1/2, 1], [sqrt3/2, -sqrt3/2, 0], [L_1, L_2, L_3]]` replaces `B_0`. The
//! per-wheel body equation is
//!
//! ```text
//! (diag(m, m, I_v) + beta0 A A^T) V' + (beta1 A A^T + Cor(V)) V = beta2 A u,
//! Cor(V) V = m theta' [-V_y, V_x, 0]   (Cor = m theta' J, J = [[0,-1,0],[1,0,0],[0,0,0]]),
//! ```
//!
//! and, with `q' = R V`, `R' = theta' R J`, `V' = R^T q'' - theta' J R^T q'`, pre-multiplying by
//! `R / beta2` gives the world-frame form of eq. (5) with
//!
//! ```text
//! M(theta)         = R M_b R^T / beta2,                     M_b = diag(m, m, I_v) + beta0 A A^T
//! C(theta, theta') = theta' R (m J - M_b J) R^T / beta2
//! D(theta)         = beta1 R A A^T R^T / beta2
//! B(theta)         = R A
//! ```
//!
//! `M' - 2C = theta' R (J M_b + M_b J - 2 m J) R^T / beta2` is skew-symmetric (J is skew,
//! M_b symmetric), which is the passivity property the Lyapunov argument of eq. (12) needs.
//! With `L_1 = L_2 = L_3 = L_0`, `A A^T = diag(3/2, 3/2, 3 L_0^2)` and all four reduce to the
//! paper's matrices of eq. (5). The derivation is written out in docs/comparison.md.

use crate::{Model, Real};
use nalgebra::{Matrix3, Vector3};

/// The matrices of eq. (5) for one set of per-wheel contact radii.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerWheelModel<T: Real> {
    /// `A`: `B_0` with third row `[L_1, L_2, L_3]`.
    a: Matrix3<T>,
    /// `A^-1`.
    a_inv: Matrix3<T>,
    /// `M_b / beta2` (body frame).
    mass_body: Matrix3<T>,
    /// `beta1 A A^T / beta2` (body frame).
    damping_body: Matrix3<T>,
    /// `(m J - M_b J) / beta2` (body frame), so that `C = theta' R (this) R^T`.
    coriolis_body: Matrix3<T>,
}

/// `J = [[0, -1, 0], [1, 0, 0], [0, 0, 0]]`: `dR/dtheta = R J`.
fn j_matrix<T: Real>() -> Matrix3<T> {
    let z = T::zero();
    let o = T::one();
    Matrix3::new(z, -o, z, o, z, z, z, z, z)
}

impl<T: Real> PerWheelModel<T> {
    /// The model for contact radii `l` (m). `None` if a radius is not finite and positive
    /// (then `A` is singular or meaningless).
    pub fn new(model: &Model<T>, l: [T; 3]) -> Option<Self> {
        if !l.iter().all(|li| li.is_finite() && *li > T::zero()) {
            return None;
        }
        let h = T::lit(0.5);
        let s = T::lit(3.0).sqrt() * h;
        let a = Matrix3::new(-h, -h, T::one(), s, -s, T::zero(), l[0], l[1], l[2]);
        let a_inv = a.try_inverse()?;
        let p = model.params();
        let inv_b2 = T::one() / model.beta2();
        let aat = a * a.transpose();
        let rigid = Matrix3::from_diagonal(&Vector3::new(p.mass(), p.mass(), p.inertia()));
        let mb = rigid + aat * model.beta0(); // M_b
        let j = j_matrix::<T>();
        Some(PerWheelModel {
            a,
            a_inv,
            mass_body: mb * inv_b2,
            damping_body: aat * (model.beta1() * inv_b2),
            coriolis_body: (j * p.mass() - mb * j) * inv_b2,
        })
    }

    /// The paper's model: all three radii `L_0`.
    pub fn nominal(model: &Model<T>) -> Self {
        let l0 = model.l0();
        // L_0 > 0 is validated by RobotParams, so A is invertible (det A = (sqrt3/2) 3 L_0).
        Self::new(model, [l0, l0, l0]).unwrap_or_else(|| unreachable!("L_0 > 0 is validated"))
    }

    /// `A`, the per-wheel `B_0`.
    pub fn body_input(&self) -> Matrix3<T> {
        self.a
    }
    /// `M_b / beta2`, the body-frame inertia.
    pub fn body_mass(&self) -> Matrix3<T> {
        self.mass_body
    }
    /// `dM/dt = theta' R (J M_b - M_b J) R^T / beta2`.
    pub fn mass_rate(&self, theta: T, theta_dot: T) -> Matrix3<T> {
        let r = Model::world_from_body(theta);
        let j = j_matrix::<T>();
        r * (j * self.mass_body - self.mass_body * j) * r.transpose() * theta_dot
    }
    /// The Lyapunov function of eq. (12) on this model,
    /// `V = 1/2 e'^T M(theta) e' + 1/2 e^T K_p e` (`K_p = diag(kp)`).
    pub fn lyapunov(&self, theta: T, kp: &Vector3<T>, e: &Vector3<T>, e_dot: &Vector3<T>) -> T {
        let half = T::lit(0.5);
        half * e_dot.dot(&(self.mass(theta) * e_dot)) + half * e.dot(&e.component_mul(kp))
    }
    /// `dV/dt` from its definition, `e'^T M e'' + 1/2 e'^T M' e' + e^T K_p e'`, for any `e''`;
    /// along the contact-aware closed loop in a fixed mode it equals `-e'^T D(theta) e'`.
    pub fn lyapunov_rate_direct(
        &self,
        theta: T,
        theta_dot: T,
        kp: &Vector3<T>,
        e: &Vector3<T>,
        e_dot: &Vector3<T>,
        e_ddot: &Vector3<T>,
    ) -> T {
        e_dot.dot(&(self.mass(theta) * e_ddot))
            + T::lit(0.5) * e_dot.dot(&(self.mass_rate(theta, theta_dot) * e_dot))
            + e.dot(&e_dot.component_mul(kp))
    }
    /// `M(theta) = R M_b R^T / beta2`.
    pub fn mass(&self, theta: T) -> Matrix3<T> {
        let r = Model::world_from_body(theta);
        r * self.mass_body * r.transpose()
    }
    /// `C(theta, theta') = theta' R (m J - M_b J) R^T / beta2`.
    pub fn coriolis(&self, theta: T, theta_dot: T) -> Matrix3<T> {
        let r = Model::world_from_body(theta);
        r * self.coriolis_body * r.transpose() * theta_dot
    }
    /// `D(theta) = beta1 R A A^T R^T / beta2`.
    pub fn damping(&self, theta: T) -> Matrix3<T> {
        let r = Model::world_from_body(theta);
        r * self.damping_body * r.transpose()
    }
    /// `B(theta) = R A`.
    pub fn input(&self, theta: T) -> Matrix3<T> {
        Model::world_from_body(theta) * self.a
    }
    /// `B(theta)^-1 = A^-1 R^T`.
    pub fn input_inverse(&self, theta: T) -> Matrix3<T> {
        self.a_inv * Model::world_from_body(theta).transpose()
    }
    /// `q'' = M^-1 (B u - (C + D) q')`: the per-wheel plant's world-frame acceleration.
    /// `None` if `M` is singular (it never is for positive parameters).
    pub fn acceleration(
        &self,
        q: &Vector3<T>,
        q_dot: &Vector3<T>,
        u: &Vector3<T>,
    ) -> Option<Vector3<T>> {
        let th = q.z;
        let rhs = self.input(th) * u - (self.coriolis(th, q_dot.z) + self.damping(th)) * q_dot;
        self.mass(th).try_inverse().map(|mi| mi * rhs)
    }
}
