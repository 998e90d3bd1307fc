//! The per-wheel first-principles plant (`model = "wheels"`).
//!
//! Each wheel `i` has its own contact radius `L_i`. With `A` the matrix whose column `i` is
//! column `i` of `B_0` (eq. 3) with `L_i` as its third entry:
//!
//! ```text
//! rim speeds           v = A^T V                      V = [V_x, V_y, theta'] (body frame)
//! wheel angles         phi_i' = v_i / r
//! wheel force          f_i = beta2 u_i - beta1 v_i - beta0 v_i'      (motor + gear, Table 1)
//! body                 (diag(m, m, I_v) + beta0 A A^T) V' + (beta1 A A^T + Cor(V)) V = beta2 A u
//!                      Cor(V) V = m theta' [-V_y, V_x, 0]             (rotating frame)
//! ```
//!
//! With every `L_i = L_0`, `A = B_0` and `B_0 B_0^T = diag(3/2, 3/2, 3 L_0^2)`; dividing by
//! `beta2` gives eq. (3) term by term. The state keeps the world-frame pose and velocity of
//! eq. (5) (`q`, `q'`), so that the same integrator sees the same variables as for the
//! nominal plant; `V = R(theta)^T q'` and `q'' = R V' + theta' [-y', x', 0]` (eqs. 1, 2).
//!
//! State (18, `Copy`): `[q (3), q' (3), phi (3), i_a (3), v_m (3), delta (3)]`. The armature
//! currents `i_a` are an electrical state only when an armature inductance `L_a` is given;
//! then the wheel force is `f_i = (n k_t / r) i_i - (n^2 b_0 / r^2) v_i - beta0 v_i'` and
//! `L_a i_i' = u_i - R_a i_i - k_b n v_i / r`. Without it they stay 0.
//!
//! Switched contact: a wheel whose angle reaches a transition where the rolling on either
//! radius would turn it back (`t_i + L_above theta' < 0 < t_i + L_below theta'`, `t_i` the
//! translation along its drive direction: Filippov's sliding condition) is held there
//! (`WheelsMode::pinned`) until the condition fails. Held, it does not turn: its rim speed is
//! 0 in every term, its rotor adds no inertia, and its force acts at
//! `L_eff = -t_i / theta'`, the point of its axis that does not move along the drive
//! direction (so it does no work).
//!
//! Gear backlash (optional) separates the motor side from the wheel: `v_m` is the motor's
//! speed referred to the rim, `delta` the gap (motor minus wheel, m at the rim). All of the
//! rotor inertia `beta0` is on the motor side. The gear transmits the dead-band spring-damper
//! force `F_i = k dz(delta_i) + c (v_m,i - v_i)` while engaged (`|delta_i| >= width / 2`),
//! nothing inside the gap (Nordin and Gutman's dead-zone model):
//!
//! ```text
//! beta0 v_m' = beta2 u - beta1 v_m - F          (motor and gear, Table 1)
//! diag(m, m, I_v) V' + Cor(V) V = A F           (body)
//! delta' = v_m - v
//! ```

use crate::ode::rk4_step;
use crate::plant::{heading_sin_cos, rk4_heading_velocity, stage_sin_cos, Plant};
use nalgebra::{Matrix3, SVector, Vector3};
use omnipbc_core::Model;

/// The state of the wheels plant, 18 numbers at the offsets of [`state`]: pose, world-frame
/// velocity, wheel angles, armature currents, motor speeds and backlash gaps.
pub type WheelsState = SVector<f64, 18>;

/// Where each quantity sits in a [`WheelsState`] (wheel `i` at `OFFSET + i`).
pub mod state {
    /// `x, y, theta` (m, m, rad).
    pub const POSE: usize = 0;
    /// The heading `theta`, rad.
    pub const THETA: usize = 2;
    /// World-frame `x', y', theta'` (m/s, m/s, rad/s).
    pub const VELOCITY: usize = 3;
    /// `theta'`, rad/s.
    pub const THETA_DOT: usize = 5;
    /// Wheel angles `phi_i`, rad.
    pub const WHEEL_ANGLE: usize = 6;
    /// Armature currents `i_i`, A (integrated with `armature_inductance`).
    pub const CURRENT: usize = 9;
    /// Motor-side speeds at the rim, m/s (integrated with `[plant.backlash]`).
    pub const MOTOR_SPEED: usize = 12;
    /// Backlash gaps `delta_i` at the rim, m.
    pub const GAP: usize = 15;
}
use state::{CURRENT, GAP, MOTOR_SPEED, POSE, THETA, THETA_DOT, VELOCITY, WHEEL_ANGLE};

/// Where each wheel touches the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Contact {
    /// Every wheel at `L_0` (the paper's model).
    Average,
    /// MY wheel-II: wheel `i` at `inner` while `floor((phi_i + phase_i) / switch_angle)` is
    /// even, else at `outer`.
    Switched {
        /// `D_in`, m.
        inner: f64,
        /// `D_out`, m.
        outer: f64,
        /// rad of wheel rotation between contact changes.
        switch_angle: f64,
        /// rad, per wheel.
        phase: [f64; 3],
    },
}

/// An external force and torque on the body, from `start` on (0: constant).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Disturbance {
    /// World-frame force `[F_x, F_y]`, N.
    pub force: [f64; 2],
    /// Torque about the vertical axis, N m.
    pub torque: f64,
    /// s; the disturbance acts for `t >= start`.
    pub start: f64,
}

/// Coulomb friction with stiction at each wheel, as rim forces (a torque `tau` at the motor
/// shaft is the rim force `n tau / r`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoulombFriction {
    /// Sliding (Coulomb) force, N: `-coulomb sign(v_i)` while the wheel turns.
    pub coulomb: f64,
    /// Breakaway force, N (>= `coulomb`): a wheel at rest stays at rest while the force
    /// needed to hold it is at most this.
    pub breakaway: f64,
}

/// Gear backlash as a dead band with a stiff spring-damper at engagement, all at the rim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Backlash {
    /// Total play, m at the rim (`r` times the play in rad at the wheel).
    pub width: f64,
    /// N/m at the rim while engaged.
    pub stiffness: f64,
    /// N s/m at the rim while engaged.
    pub damping: f64,
}

/// Optional physics of the wheels plant (each off when `None`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct WheelsOptions {
    /// `L_a`, H: makes the armature currents a state.
    pub armature_inductance: Option<f64>,
    /// An external force and torque on the body.
    pub disturbance: Option<Disturbance>,
    /// Coulomb friction with stiction at each wheel.
    pub friction: Option<CoulombFriction>,
    /// Gear backlash at each wheel.
    pub backlash: Option<Backlash>,
}

/// The friction state of one wheel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WheelFriction {
    /// No friction model.
    #[default]
    Free,
    /// At rest, held by static friction (the constraint `v_i' = 0`).
    Stuck,
    /// Turning in direction `+1` or `-1`; the Coulomb force opposes it.
    Slip(i8),
}

/// The discrete state of the wheels plant: contact radii and friction state per wheel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct WheelsMode {
    /// Which contact radius each wheel is on.
    pub contact: ContactMode,
    /// The friction state of each wheel.
    pub friction: [WheelFriction; 3],
    /// Backlash: `+1` / `-1` engaged on that side, `0` inside the gap (always 0 without it).
    pub gap: [i8; 3],
    /// Switched contact: the wheel is held at a contact transition (both contacts on the
    /// ground, the wheel not turning) because the rolling on either side would turn it back
    /// towards the transition; see [`WheelsPlant::pinned_radius`]. `contact` keeps the side
    /// its angle is on.
    pub pinned: [bool; 3],
}

impl From<ContactMode> for WheelsMode {
    fn from(contact: ContactMode) -> Self {
        WheelsMode {
            contact,
            friction: [WheelFriction::Free; 3],
            gap: [0; 3],
            pinned: [false; 3],
        }
    }
}

/// Which radius each wheel is on: bit `i` set = wheel `i + 1` on the outer radius.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ContactMode(pub u8);

impl ContactMode {
    /// Wheel `i` (0-based) on the outer radius.
    pub fn outer(self, i: usize) -> bool {
        self.0 >> i & 1 == 1
    }
}

/// The wheels plant. Everything that depends only on the parameters and the contact mode
/// (the eight matrices `A` and `(diag(m, m, I_v) + beta0 A A^T)^-1`) is computed once here.
#[derive(Clone, Copy, Debug)]
pub struct WheelsPlant {
    model: Model<f64>,
    contact: Contact,
    options: WheelsOptions,
    /// `A` per mode (index = `ContactMode.0`).
    a: [Matrix3<f64>; 8],
    /// `(diag(m, m, I_v) + beta0 A A^T)^-1` per mode.
    mass_inv: [Matrix3<f64>; 8],
    /// `diag(m, m, I_v) + beta0 A A^T` per mode.
    mass: [Matrix3<f64>; 8],
    /// `beta2 M^-1 A` per mode (`M` the mode's mass matrix): the body acceleration per volt
    /// of a plain mode ([`WheelsPlant::is_plain`]).
    drive: [Matrix3<f64>; 8],
    /// `beta1 M^-1 A A^T` per mode: the body deceleration per body velocity of the wheels'
    /// damping, in a plain mode.
    damping: [Matrix3<f64>; 8],
    /// `L_i` per mode.
    radii: [[f64; 3]; 8],
    /// `diag(1/m, 1/m, 1/I_v)`: the body alone (with backlash).
    body_inv: Matrix3<f64>,
    /// `n^2 b_0 / r^2`: the mechanical part of beta1 (used with inductance).
    beta1_mech: f64,
    /// `n k_t / r`: rim force per ampere.
    force_per_amp: f64,
    /// `k_b n / r`: back EMF per rim speed, V s/m.
    emf_per_speed: f64,
}

impl WheelsPlant {
    /// The plant for `model` with the contact law `contact` and the optional physics `options`.
    pub fn new(model: Model<f64>, contact: Contact, options: WheelsOptions) -> Self {
        let p = *model.params();
        let body = Matrix3::from_diagonal(&Vector3::new(p.mass(), p.mass(), p.inertia()));
        let b0 = model.body_input();
        let l0 = model.l0();
        let mut a = [Matrix3::zeros(); 8];
        let mut mass = [Matrix3::zeros(); 8];
        let mut mass_inv = [Matrix3::zeros(); 8];
        let mut drive = [Matrix3::zeros(); 8];
        let mut damping = [Matrix3::zeros(); 8];
        let mut radii = [[l0; 3]; 8];
        for k in 0..8 {
            let mode = ContactMode(k as u8);
            if let Contact::Switched { inner, outer, .. } = contact {
                for (i, l) in radii[k].iter_mut().enumerate() {
                    *l = if mode.outer(i) { outer } else { inner };
                }
            }
            let mut ak = b0;
            for i in 0..3 {
                ak[(2, i)] = radii[k][i];
            }
            a[k] = ak;
            mass[k] = body + ak * ak.transpose() * model.beta0();
            // Symmetric positive definite (m, I_v > 0 and beta0 A A^T >= 0): invertible.
            mass_inv[k] = match mass[k].try_inverse() {
                Some(m) => m,
                None => unreachable!("the wheels plant's mass matrix is positive definite"),
            };
            drive[k] = mass_inv[k] * ak * model.beta2();
            damping[k] = mass_inv[k] * ak * ak.transpose() * model.beta1();
        }
        let m = p.motor();
        let r = p.wheel_radius();
        let n = m.gear_ratio();
        WheelsPlant {
            model,
            contact,
            options,
            a,
            mass_inv,
            mass,
            drive,
            damping,
            radii,
            body_inv: Matrix3::from_diagonal(&Vector3::new(
                1.0 / p.mass(),
                1.0 / p.mass(),
                1.0 / p.inertia(),
            )),
            beta1_mech: n * n * m.viscous_friction() / (r * r),
            force_per_amp: n * m.torque_constant() / r,
            emf_per_speed: model.back_emf_constant() * n / r,
        }
    }

    /// The nominal model the plant was built from.
    pub fn model(&self) -> &Model<f64> {
        &self.model
    }
    /// The contact law.
    pub fn contact(&self) -> Contact {
        self.contact
    }
    /// The optional physics.
    pub fn options(&self) -> WheelsOptions {
        self.options
    }

    /// `L_i` (m) of each wheel in `mode`.
    pub fn contact_radii(&self, mode: ContactMode) -> [f64; 3] {
        self.radii[mode.0 as usize & 7]
    }

    /// `A` of `mode`: column `i` = column `i` of `B_0` with `L_i` as third entry.
    pub fn wheel_matrix(&self, mode: ContactMode) -> Matrix3<f64> {
        self.a[mode.0 as usize & 7]
    }

    /// `diag(m, m, I_v) + beta0 A A^T` of `mode`: the kinetic energy is `V^T M V / 2`.
    pub fn body_mass(&self, mode: ContactMode) -> Matrix3<f64> {
        self.mass[mode.0 as usize & 7]
    }

    /// The body-frame velocity `V = R(theta)^T q'` (eq. 2).
    pub fn body_velocity(x: &WheelsState) -> Vector3<f64> {
        Self::body_velocity_sc(x, x[THETA].sin_cos())
    }

    /// [`Self::body_velocity`] with `(sin theta, cos theta)` given (computed once per
    /// evaluation of the derivative, which needs them several times).
    fn body_velocity_sc(x: &WheelsState, (s, c): (f64, f64)) -> Vector3<f64> {
        Vector3::new(
            c * x[VELOCITY] + s * x[VELOCITY + 1],
            -s * x[VELOCITY] + c * x[VELOCITY + 1],
            x[THETA_DOT],
        )
    }

    /// The rim speeds `v = A^T V`, m/s.
    pub fn rim_speeds(&self, x: &WheelsState, mode: ContactMode) -> Vector3<f64> {
        self.wheel_matrix(mode).transpose() * Self::body_velocity(x)
    }

    /// [`Self::rim_speeds`] with `(sin theta, cos theta)` given.
    fn rim_speeds_sc(&self, x: &WheelsState, mode: ContactMode, sc: (f64, f64)) -> Vector3<f64> {
        self.wheel_matrix(mode).transpose() * Self::body_velocity_sc(x, sc)
    }

    /// The wheel angles `phi`, rad.
    pub fn wheel_angles(x: &WheelsState) -> Vector3<f64> {
        x.fixed_rows::<3>(WHEEL_ANGLE).into_owned()
    }

    /// The motor-side speeds (m/s at the rim) and gaps (m) of the backlash.
    pub fn motor_speeds(x: &WheelsState) -> Vector3<f64> {
        x.fixed_rows::<3>(MOTOR_SPEED).into_owned()
    }

    /// The speeds the motors turn at (rim-referred): `v_m` with backlash, else `v`.
    pub fn driven_speeds(&self, x: &WheelsState, mode: ContactMode) -> Vector3<f64> {
        match self.options.backlash {
            Some(_) => Self::motor_speeds(x),
            None => self.rim_speeds(x, mode),
        }
    }

    /// What encoders on the motor shafts see, as wheel angles: `phi + delta / r`.
    pub fn encoder_angles(&self, x: &WheelsState) -> Vector3<f64> {
        let r = self.model.params().wheel_radius();
        Vector3::from_fn(|i, _| x[WHEEL_ANGLE + i] + x[GAP + i] / r)
    }

    /// The armature currents, A (zero without inductance).
    pub fn currents(x: &WheelsState) -> Vector3<f64> {
        x.fixed_rows::<3>(CURRENT).into_owned()
    }

    /// The body-frame force and torque of the disturbance at `t`.
    fn disturbance_body(&self, t: f64, theta: f64) -> Vector3<f64> {
        match self.options.disturbance {
            Some(d) if t >= d.start => {
                let (s, c) = theta.sin_cos();
                let [fx, fy] = d.force;
                Vector3::new(c * fx + s * fy, -s * fx + c * fy, d.torque)
            }
            _ => Vector3::zeros(),
        }
    }
}

impl WheelsPlant {
    /// The contact radii's mode at `x` (a function of the wheel angles).
    pub fn contact_mode(&self, x: &WheelsState) -> ContactMode {
        match self.contact {
            Contact::Average => ContactMode(0),
            Contact::Switched {
                switch_angle,
                phase,
                ..
            } => {
                let mut bits = 0u8;
                for i in 0..3 {
                    if floor_is_odd(cell(x, i, switch_angle, &phase)) {
                        bits |= 1 << i;
                    }
                }
                ContactMode(bits)
            }
        }
    }

    /// The translational part `t_i = A_0i V_x + A_1i V_y` of wheel `i`'s rim speed (the same
    /// for every contact radius: `v_i = t_i + L_i theta'`).
    fn translational_rim_speed(&self, vb: &Vector3<f64>, i: usize) -> f64 {
        let a = &self.a[0];
        a[(0, i)] * vb.x + a[(1, i)] * vb.y
    }

    /// The radii on either side of the contact transition that wheel `i`'s angle is at (to
    /// the residual of a located event), `(above, below)` in the direction of increasing
    /// `phi_i`; `contact` gives the side the angle is on. `None` without switched contact.
    fn transition_radii(
        &self,
        x: &WheelsState,
        i: usize,
        contact: ContactMode,
    ) -> Option<(f64, f64)> {
        let Contact::Switched {
            inner,
            outer,
            switch_angle,
            phase,
        } = self.contact
        else {
            return None;
        };
        let s = cell(x, i, switch_angle, &phase);
        let (here, there) = if contact.outer(i) {
            (outer, inner)
        } else {
            (inner, outer)
        };
        // Just above the transition floor(s) = round(s); just below, floor(s) = round(s) - 1.
        Some(if s.floor() == s.round() {
            (here, there)
        } else {
            (there, here)
        })
    }

    /// Filippov's sliding condition on the switching surface of wheel `i`: rolling on the
    /// radius above the transition would turn the wheel back down (`v_above < 0`) and rolling
    /// on the one below would turn it back up (`v_below > 0`), so that the wheel can leave the
    /// transition on neither side.
    fn held_at_transition(&self, x: &WheelsState, i: usize, contact: ContactMode) -> bool {
        let Some((above, below)) = self.transition_radii(x, i, contact) else {
            return false;
        };
        let vb = Self::body_velocity(x);
        let t = self.translational_rim_speed(&vb, i);
        t + above * vb.z < 0.0 && 0.0 < t + below * vb.z
    }

    /// `L_eff` of a wheel held at a contact transition: the point of its axis between the two
    /// contacts whose velocity along the drive direction is zero, `t_i + L_eff theta' = 0`
    /// (the equivalent contact radius of the sliding mode: the wheel does not turn, and the
    /// ground takes the wheel's force there). Clamped to the two radii.
    pub fn pinned_radius(&self, x: &WheelsState, i: usize) -> f64 {
        let (inner, outer) = match self.contact {
            Contact::Switched { inner, outer, .. } => (inner, outer),
            Contact::Average => return self.model.l0(),
        };
        let (lo, hi) = (inner.min(outer), inner.max(outer));
        let vb = Self::body_velocity(x);
        if vb.z == 0.0 {
            return 0.5 * (lo + hi);
        }
        (-self.translational_rim_speed(&vb, i) / vb.z).clamp(lo, hi)
    }

    /// `A` in `mode` at `x`: the contact mode's, with the column of a pinned wheel at its
    /// [`Self::pinned_radius`].
    fn mode_wheel_matrix(&self, x: &WheelsState, mode: WheelsMode) -> Matrix3<f64> {
        let mut a = self.a[mode.contact.0 as usize & 7];
        for i in 0..3 {
            if mode.pinned[i] {
                a[(2, i)] = self.pinned_radius(x, i);
            }
        }
        a
    }

    /// The rim speeds in `mode`: `A^T V`, exactly 0 for a pinned wheel.
    fn mode_rim_speeds(&self, x: &WheelsState, mode: WheelsMode, sc: (f64, f64)) -> Vector3<f64> {
        let mut v = self.rim_speeds_sc(x, mode.contact, sc);
        for i in 0..3 {
            if mode.pinned[i] {
                v[i] = 0.0;
            }
        }
        v
    }

    /// The speeds the motors turn at in `mode` (rim-referred): `v_m` with backlash, else the
    /// rim speeds (0 for a pinned wheel).
    fn mode_driven_speeds(
        &self,
        x: &WheelsState,
        mode: WheelsMode,
        sc: (f64, f64),
    ) -> Vector3<f64> {
        match self.options.backlash {
            Some(_) => Self::motor_speeds(x),
            None => self.mode_rim_speeds(x, mode, sc),
        }
    }

    /// The body-frame acceleration `V'` in `mode` and the rim forces `lambda` that static
    /// friction exerts on the stuck wheels to keep `v_i' = 0` (zero for the others):
    /// `M V' = rhs + A_S lambda`, `A_S^T V' = 0`, so
    /// `lambda = -(A_S^T M^-1 A_S)^-1 A_S^T M^-1 rhs`.
    fn body_acceleration(
        &self,
        t: f64,
        x: &WheelsState,
        mode: WheelsMode,
        u: &Vector3<f64>,
        (s, c): (f64, f64),
    ) -> Accel {
        if let Some(b) = self.options.backlash {
            return self.backlash_acceleration(t, x, mode, u, &b, (s, c));
        }
        let k = mode.contact.0 as usize & 7;
        let pinned = mode.pinned.iter().any(|p| *p);
        let a = &if pinned {
            self.mode_wheel_matrix(x, mode)
        } else {
            self.a[k]
        };
        let w = x[THETA_DOT];
        let vb = Vector3::new(
            c * x[VELOCITY] + s * x[VELOCITY + 1],
            -s * x[VELOCITY] + c * x[VELOCITY + 1],
            w,
        );
        let mut v = a.transpose() * vb; // rim speeds
        for i in 0..3 {
            if mode.pinned[i] {
                v[i] = 0.0;
            }
        }
        let p = self.model.params();
        // Wheel forces without the inertial term beta0 v' (that one is in the mass matrix).
        let mut f = match self.options.armature_inductance {
            None => u * self.model.beta2() - v * self.model.beta1(),
            Some(_) => Self::currents(x) * self.force_per_amp - v * self.beta1_mech,
        };
        let mut stuck = [false; 3];
        if let Some(fr) = self.options.friction {
            for i in 0..3 {
                match mode.friction[i] {
                    // A pinned wheel is at rest, held by the contact geometry: its stiction
                    // carries no load.
                    _ if mode.pinned[i] => {}
                    WheelFriction::Slip(sg) => f[i] -= fr.coulomb * f64::from(sg),
                    WheelFriction::Stuck => stuck[i] = true,
                    WheelFriction::Free => {}
                }
            }
        }
        let coriolis = Vector3::new(-p.mass() * w * vb.y, p.mass() * w * vb.x, 0.0);
        let rhs = a * f - coriolis + self.disturbance_body(t, x[THETA]);
        // A pinned wheel's rotor does not turn, so it adds no inertia to the body:
        // diag(m, m, I_v) + beta0 sum over the turning wheels of a_j a_j^T.
        let pinned_inv;
        let m_inv = if pinned {
            let mut mass = Matrix3::from_diagonal(&Vector3::new(p.mass(), p.mass(), p.inertia()));
            for j in 0..3 {
                if !mode.pinned[j] {
                    let aj = a.column(j);
                    mass += aj * aj.transpose() * self.model.beta0();
                }
            }
            // Symmetric positive definite (diag(m, m, I_v) > 0 plus semidefinite terms), so
            // the fallback (the contact mode's matrix) is never taken.
            pinned_inv = mass.try_inverse().unwrap_or(self.mass_inv[k]);
            &pinned_inv
        } else {
            &self.mass_inv[k]
        };
        let free = m_inv * rhs;
        if !stuck.iter().any(|s| *s) {
            return Accel {
                body: free,
                hold: Vector3::zeros(),
                motor: Vector3::zeros(),
            };
        }
        let g = a.transpose() * m_inv * a;
        let b = a.transpose() * free;
        let mut gs = Matrix3::identity();
        let mut bs = Vector3::zeros();
        for i in 0..3 {
            if stuck[i] {
                bs[i] = b[i];
                for j in 0..3 {
                    if stuck[j] {
                        gs[(i, j)] = g[(i, j)];
                    }
                }
            }
        }
        // A is invertible and M positive definite, so every principal block of
        // A^T M^-1 A is positive definite.
        let lambda = match gs.try_inverse() {
            Some(gi) => -(gi * bs),
            None => Vector3::zeros(),
        };
        Accel {
            body: free + m_inv * (a * lambda),
            hold: lambda,
            motor: Vector3::zeros(),
        }
    }

    /// [`Self::body_acceleration`] with backlash: the body sees only the gear forces; the
    /// motors carry beta0, the motor's damping and the friction (a stuck motor is held with
    /// `lambda_i` = minus its net drive, since the motors are decoupled from each other).
    fn backlash_acceleration(
        &self,
        t: f64,
        x: &WheelsState,
        mode: WheelsMode,
        u: &Vector3<f64>,
        b: &Backlash,
        (s, c): (f64, f64),
    ) -> Accel {
        let a = &self.mode_wheel_matrix(x, mode);
        let w = x[THETA_DOT];
        let vb = Vector3::new(
            c * x[VELOCITY] + s * x[VELOCITY + 1],
            -s * x[VELOCITY] + c * x[VELOCITY + 1],
            w,
        );
        let mut v = a.transpose() * vb;
        for i in 0..3 {
            if mode.pinned[i] {
                v[i] = 0.0;
            }
        }
        let vm = Self::motor_speeds(x);
        let p = self.model.params();
        let half = 0.5 * b.width;
        let gear = Vector3::from_fn(|i, _| {
            let d = x[GAP + i];
            match mode.gap[i] {
                1 => b.stiffness * (d - half) + b.damping * (vm[i] - v[i]),
                -1 => b.stiffness * (d + half) + b.damping * (vm[i] - v[i]),
                _ => 0.0,
            }
        });
        let mut drive = match self.options.armature_inductance {
            None => u * self.model.beta2() - vm * self.model.beta1(),
            Some(_) => Self::currents(x) * self.force_per_amp - vm * self.beta1_mech,
        } - gear;
        let mut hold = Vector3::zeros();
        if let Some(fr) = self.options.friction {
            for i in 0..3 {
                match mode.friction[i] {
                    WheelFriction::Slip(sg) => drive[i] -= fr.coulomb * f64::from(sg),
                    WheelFriction::Stuck => {
                        hold[i] = -drive[i];
                        drive[i] = 0.0;
                    }
                    WheelFriction::Free => {}
                }
            }
        }
        let coriolis = Vector3::new(-p.mass() * w * vb.y, p.mass() * w * vb.x, 0.0);
        let rhs = a * gear - coriolis + self.disturbance_body(t, x[THETA]);
        Accel {
            body: self.body_inv * rhs,
            hold,
            motor: drive / self.model.beta0(),
        }
    }

    /// The backlash side each wheel is engaged on at `x` (0 inside the gap).
    fn gap_mode(&self, x: &WheelsState) -> [i8; 3] {
        match self.options.backlash {
            None => [0; 3],
            Some(b) => core::array::from_fn(|i| {
                let d = x[GAP + i];
                if d >= 0.5 * b.width {
                    1
                } else if d <= -0.5 * b.width {
                    -1
                } else {
                    0
                }
            }),
        }
    }
}

impl WheelsPlant {
    /// True without the optional physics and with no wheel held at a transition: then only
    /// the pose, the velocity and the wheel angles move, and the derivative is
    /// [`Self::plain_derivative`].
    fn is_plain(&self, mode: WheelsMode) -> bool {
        let o = &self.options;
        o.armature_inductance.is_none()
            && o.backlash.is_none()
            && o.friction.is_none()
            && o.disturbance.is_none()
            && !mode.pinned.iter().any(|p| *p)
    }

    /// What [`Self::plain_derivative`] takes of a plain mode at `x` under `u`: the contact
    /// index, the world velocity `q'` and `beta2 M^-1 A u` (constant under a held `u`).
    fn plain_inputs(
        &self,
        x: &WheelsState,
        mode: WheelsMode,
        u: &Vector3<f64>,
    ) -> (usize, Vector3<f64>, Vector3<f64>) {
        let k = mode.contact.0 as usize & 7;
        let qd = Vector3::new(x[VELOCITY], x[VELOCITY + 1], x[THETA_DOT]);
        (k, qd, self.drive[k] * u)
    }

    /// `q''` and `phi'` of a plain mode (see [`Self::is_plain`]) with contact index `k`, at
    /// world velocity `qd` and heading `(sin, cos)` `sc`, with `drive = beta2 M^-1 A u`:
    /// `derivative` and `body_acceleration` with every option off, their
    /// `M^-1 (A (beta2 u - beta1 A^T V) - Cor(V) V)` as
    /// `drive - (beta1 M^-1 A A^T) V - M^-1 Cor(V) V` with the products of constant matrices
    /// formed once per mode in `new` (the same to round-off; `tests/it/plants.rs`).
    #[inline]
    fn plain_derivative(
        &self,
        k: usize,
        (s, c): (f64, f64),
        qd: &Vector3<f64>,
        drive: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let a = &self.a[k];
        let m_inv = &self.mass_inv[k];
        let mass = self.model.params().mass();
        let w = qd.z;
        let vb = Vector3::new(c * qd.x + s * qd.y, -s * qd.x + c * qd.y, w);
        // The rim speeds, and M^-1 Cor(V) V with Cor(V) V = m theta' [-V_y, V_x, 0] from
        // two columns of M^-1.
        let v = a.transpose() * vb;
        let mw = mass * w;
        let coriolis = m_inv.column(1) * (mw * vb.x) - m_inv.column(0) * (mw * vb.y);
        let vb_dot = drive - self.damping[k] * vb - coriolis;
        let qdd = Vector3::new(
            c * vb_dot.x - s * vb_dot.y - w * qd.y,
            s * vb_dot.x + c * vb_dot.y + w * qd.x,
            vb_dot.z,
        );
        (qdd, v / self.model.params().wheel_radius())
    }
}

/// Wheel `i`'s contact coordinate `(phi_i + phase_i) / switch_angle`: its contact is the
/// outer one while the floor of this is odd.
#[inline]
fn cell(x: &WheelsState, i: usize, switch_angle: f64, phase: &[f64; 3]) -> f64 {
    (x[WHEEL_ANGLE + i] + phase[i]) / switch_angle
}

/// Whether `floor(s)` is odd; false for NaN and the infinities. This avoids the two calls
/// of the software `floor` that baseline x86-64 makes for `floor(s)` and `floor(s / 2)`, on
/// the path of every step's mode check (three wheels after every step).
///
/// Below `2^51` in magnitude, by one addition: `s + 1.5 * 2^52` lies in `[2^52, 2^53]`,
/// where the doubles are the integers, so the sum is `1.5 * 2^52 + n` with `n` the integer
/// nearest `s` (the even one on a tie), and as `1.5 * 2^52` is even its last bit is the
/// parity of `n`; `n - s` is exact, and `floor(s) = n - 1` (the other parity) where `n > s`.
/// From `2^51` on by the truncating conversion to `i64` (exact for every double below
/// `2^63`), corrected by one below a negative non-integer; every larger double is an even
/// integer.
#[inline]
fn floor_is_odd(s: f64) -> bool {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    if s.abs() < 2_251_799_813_685_248.0 {
        let sum = s + SHIFT;
        let rounded_odd = sum.to_bits() & 1 == 1;
        rounded_odd != (sum - SHIFT > s)
    } else if s.abs() < 9_223_372_036_854_775_808.0 {
        let mut k = s as i64;
        if k as f64 > s {
            k -= 1;
        }
        k & 1 == 1
    } else {
        false
    }
}

/// Accelerations of one evaluation: body `V'`, holding forces of stuck wheels, and (with
/// backlash) the motor-side `v_m'`.
struct Accel {
    body: Vector3<f64>,
    hold: Vector3<f64>,
    motor: Vector3<f64>,
}

impl WheelsPlant {
    /// [`Plant::next_mode`] beyond its common case, from the contact mode at `x`.
    /// Stick-slip transitions: a turning wheel whose rim speed crossed zero sticks if the
    /// force needed to hold it is within breakaway, else turns on; a stuck wheel breaks away
    /// when the holding force exceeds breakaway (the largest excess first).
    #[inline(never)]
    fn next_mode_general(
        &self,
        t: f64,
        x: &WheelsState,
        u: &Vector3<f64>,
        current: WheelsMode,
        contact: ContactMode,
    ) -> WheelsMode {
        let gap = self.gap_mode(x);
        // Contact transitions: a wheel whose angle crossed a transition is held there when the
        // rolling on both sides turns it back (Filippov's sliding condition); a held wheel is
        // released, on the side its angle is on, as soon as the condition fails (the rolling
        // on one side turns it away). Its angle does not change while held, so `contact`
        // stays what it was.
        let mut pinned = current.pinned;
        // Only a wheel that is held or has just crossed is examined. The guard keeps the
        // heading's sin_cos (in `held_at_transition`) off the common path: inside the loop
        // alone, the compiler hoists that call out of it and makes it on every step.
        if contact != current.contact || pinned.iter().any(|p| *p) {
            for (i, p) in pinned.iter_mut().enumerate() {
                *p = if *p || contact.outer(i) != current.contact.outer(i) {
                    self.held_at_transition(x, i, contact)
                } else {
                    false
                };
            }
        }
        let Some(fr) = self.options.friction else {
            return WheelsMode {
                gap,
                pinned,
                ..WheelsMode::from(contact)
            };
        };
        let mut mode = WheelsMode {
            contact,
            friction: current.friction,
            gap,
            pinned,
        };
        let sc = x[THETA].sin_cos();
        let v = self.mode_driven_speeds(x, mode, sc);
        for i in 0..3 {
            match mode.friction[i] {
                // Without backlash a pinned wheel's motor is at rest: it leaves the transition
                // from rest, stuck until its holding force exceeds breakaway.
                _ if pinned[i] && self.options.backlash.is_none() => {
                    mode.friction[i] = WheelFriction::Stuck
                }
                WheelFriction::Slip(s) if f64::from(s) * v[i] < 0.0 => {
                    mode.friction[i] = WheelFriction::Stuck
                }
                WheelFriction::Free => mode.friction[i] = self.mode(x).friction[i],
                _ => {}
            }
        }
        for _ in 0..3 {
            let hold = self.body_acceleration(t, x, mode, u, sc).hold;
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..3 {
                let excess = hold[i].abs() - fr.breakaway;
                if mode.friction[i] == WheelFriction::Stuck
                    && excess > 0.0
                    && worst.is_none_or(|(_, e)| excess > e)
                {
                    worst = Some((i, excess));
                }
            }
            match worst {
                Some((i, _)) => {
                    mode.friction[i] = WheelFriction::Slip(if hold[i] > 0.0 { -1 } else { 1 })
                }
                None => break,
            }
        }
        mode
    }
}

impl Plant for WheelsPlant {
    type State = WheelsState;
    type Mode = WheelsMode;

    fn initial_state(&self, q0: &Vector3<f64>, q_dot0: &Vector3<f64>) -> WheelsState {
        let mut x = WheelsState::zeros();
        x.fixed_rows_mut::<3>(POSE).copy_from(q0);
        x.fixed_rows_mut::<3>(VELOCITY).copy_from(q_dot0);
        if self.options.armature_inductance.is_some() {
            // Start from the steady current of zero voltage (i = -k_b omega / R_a), so that the
            // electrical state agrees with the initial velocity.
            let ra = self.model.params().motor().armature_resistance();
            let v = self.rim_speeds(&x, self.contact_mode(&x));
            for i in 0..3 {
                x[CURRENT + i] = -self.emf_per_speed * v[i] / ra;
            }
        }
        if self.options.backlash.is_some() {
            // The motors turn with their wheels, each in the middle of its gap.
            let v = self.rim_speeds(&x, self.contact_mode(&x));
            x.fixed_rows_mut::<3>(MOTOR_SPEED).copy_from(&v);
        }
        x
    }

    fn mode(&self, x: &WheelsState) -> WheelsMode {
        let contact = self.contact_mode(x);
        let mut mode = WheelsMode::from(contact);
        mode.gap = self.gap_mode(x);
        if self.options.friction.is_some() {
            let v = self.driven_speeds(x, contact);
            for i in 0..3 {
                mode.friction[i] = if v[i] == 0.0 {
                    WheelFriction::Stuck
                } else {
                    WheelFriction::Slip(if v[i] > 0.0 { 1 } else { -1 })
                };
            }
        }
        mode
    }

    /// Contact changes, and with friction stick-slip transitions
    /// ([`WheelsPlant::next_mode_general`]).
    #[inline]
    fn next_mode(
        &self,
        t: f64,
        x: &WheelsState,
        u: &Vector3<f64>,
        current: WheelsMode,
    ) -> WheelsMode {
        let contact = self.contact_mode(x);
        // The common case, asked after every step: without friction and backlash, no wheel
        // held and no contact changed, the mode is `current`'s contact alone (the general
        // rule below gives the same: no gap, nothing pinned, no friction state). Inlined into
        // the loop, without the general rule's frame.
        if contact == current.contact
            && self.options.friction.is_none()
            && self.options.backlash.is_none()
            && !current.pinned.iter().any(|p| *p)
        {
            return WheelsMode::from(contact);
        }
        self.next_mode_general(t, x, u, current, contact)
    }

    /// A contact change of a plain mode (see `rk4_held`; other changes: `None`):
    /// of the wheels whose cell `floor((phi_i + phase_i) / switch_angle)` differs between
    /// `lo` and `hi`, the one whose boundary crossing linear interpolation puts first; its
    /// residual is the signed distance of `(phi_i + phase_i) / switch_angle` past that
    /// boundary (the first one on its way from `lo`), negative before it.
    fn event_residual(
        &self,
        lo: &WheelsState,
        hi: &WheelsState,
        mode: WheelsMode,
        x: &WheelsState,
    ) -> Option<f64> {
        let Contact::Switched {
            switch_angle,
            phase,
            ..
        } = self.contact
        else {
            return None;
        };
        if !self.is_plain(mode) {
            return None;
        }
        let mut first: Option<(f64, usize, f64, f64)> = None; // (fraction, wheel, boundary, direction)
        for i in 0..3 {
            let (a, b) = (
                cell(lo, i, switch_angle, &phase),
                cell(hi, i, switch_angle, &phase),
            );
            if a.floor() == b.floor() || a == b {
                continue;
            }
            let (boundary, dir) = if b > a {
                (a.floor() + 1.0, 1.0)
            } else {
                (a.floor(), -1.0)
            };
            let fraction = (boundary - a) / (b - a);
            if first.is_none_or(|(f, ..)| fraction < f) {
                first = Some((fraction, i, boundary, dir));
            }
        }
        let (_, i, boundary, dir) = first?;
        Some(dir * (cell(x, i, switch_angle, &phase) - boundary))
    }

    #[inline]
    fn derivative(
        &self,
        t: f64,
        x: &WheelsState,
        mode: WheelsMode,
        u: &Vector3<f64>,
    ) -> WheelsState {
        // sin and cos of the heading, once for the whole evaluation.
        let (s, c) = x[THETA].sin_cos();
        let acc = self.body_acceleration(t, x, mode, u, (s, c));
        let vb_dot = acc.body;
        let w = x[THETA_DOT];
        let p = self.model.params();
        let mut dx = WheelsState::zeros();
        let v = self.mode_rim_speeds(x, mode, (s, c));
        let driven = self.mode_driven_speeds(x, mode, (s, c));
        if let Some(la) = self.options.armature_inductance {
            let ra = p.motor().armature_resistance();
            for i in 0..3 {
                dx[CURRENT + i] =
                    (u[i] - ra * x[CURRENT + i] - self.emf_per_speed * driven[i]) / la;
            }
        }
        if self.options.backlash.is_some() {
            for i in 0..3 {
                dx[MOTOR_SPEED + i] = acc.motor[i];
                dx[GAP + i] = driven[i] - v[i];
            }
        }
        // q'' = R V' + theta' [-y', x', 0]  (derivative of eq. 2)
        dx[POSE] = x[VELOCITY];
        dx[POSE + 1] = x[VELOCITY + 1];
        dx[THETA] = w;
        dx[VELOCITY] = c * vb_dot.x - s * vb_dot.y - w * x[VELOCITY + 1];
        dx[VELOCITY + 1] = s * vb_dot.x + c * vb_dot.y + w * x[VELOCITY];
        dx[THETA_DOT] = vb_dot.z;
        let r = p.wheel_radius();
        for i in 0..3 {
            dx[WHEEL_ANGLE + i] = v[i] / r;
        }
        dx
    }

    /// RK4 under the held voltage, as [`rk4_step`] on [`Plant::derivative`]. Without the
    /// optional physics and with no wheel held at a transition (the paper's switched
    /// scenario) only the pose, the velocity and the wheel angles move, 9 of the 18
    /// components, and the derivative depends on the heading and the velocity alone: the
    /// step then integrates those 9 by `plain_derivative`, with `beta2 M^-1 A u`
    /// formed once and each stage's heading from the step's one `sin_cos` by the angle-sum
    /// formulas (as the nominal plant's step). The other components keep their values, as
    /// the general step leaves them (their derivative is 0). Otherwise it is the general
    /// step.
    fn rk4_held(
        &self,
        t: f64,
        x: &WheelsState,
        mode: WheelsMode,
        u: &Vector3<f64>,
        h: f64,
    ) -> WheelsState {
        if !self.is_plain(mode) {
            return rk4_step(&mut |tt, xx| self.derivative(tt, xx, mode, u), t, x, h);
        }
        let (k, v1, drive) = self.plain_inputs(x, mode, u);
        let (s0, c0) = heading_sin_cos(x[THETA]);
        // At a stage with world velocity `qd` and heading theta_0 + delta: q'' and phi'.
        let (q, v, phi) = rk4_heading_velocity(
            &x.fixed_rows::<3>(POSE).into_owned(),
            &v1,
            &x.fixed_rows::<3>(WHEEL_ANGLE).into_owned(),
            h,
            |qd, delta| self.plain_derivative(k, stage_sin_cos(s0, c0, delta), qd, &drive),
        );
        let mut out = *x;
        out.fixed_rows_mut::<3>(POSE).copy_from(&q);
        out.fixed_rows_mut::<3>(VELOCITY).copy_from(&v);
        out.fixed_rows_mut::<3>(WHEEL_ANGLE).copy_from(&phi);
        out
    }

    fn pose(&self, x: &WheelsState) -> Vector3<f64> {
        x.fixed_rows::<3>(POSE).into_owned()
    }
    fn velocity(&self, x: &WheelsState) -> Vector3<f64> {
        x.fixed_rows::<3>(VELOCITY).into_owned()
    }
    fn acceleration(
        &self,
        t: f64,
        x: &WheelsState,
        mode: WheelsMode,
        u: &Vector3<f64>,
    ) -> Vector3<f64> {
        if self.is_plain(mode) {
            let (k, qd, drive) = self.plain_inputs(x, mode, u);
            return self
                .plain_derivative(k, heading_sin_cos(x[THETA]), &qd, &drive)
                .0;
        }
        self.derivative(t, x, mode, u)
            .fixed_rows::<3>(VELOCITY)
            .into_owned()
    }
}
