"""SciPy peer: the paper's nominal model, eq. (5), under eq. (11) with a zero-order hold,
integrated by `scipy.integrate.solve_ivp(method="DOP853")` over each sample interval.

The matrices are built as the paper prints them (NumPy arrays, each with its 1/beta2):

    M = diag(3/2 beta0 + m, 3/2 beta0 + m, 3 beta0 L_0^2 + I_v) / beta2
    C(theta') = (3/2 beta0 / beta2) theta' [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]
    D = diag(3/2 beta1, 3/2 beta1, 3 beta1 L_0^2) / beta2
    B(theta) = R(theta) B_0                           (eqs. 1, 3; printed after eq. 5)
    q'' = M^-1 (B(theta) u - (C(theta') + D) q')      (eq. 5, D acting on q')
    u = B^-1 (M q_d'' + (C(theta') + D) q_d' - K_p e) (eq. 11, solved with numpy.linalg.solve)

At t_k = k T_s the controller reads the state, u_k is held while solve_ivp integrates from t_k
to t_k+1 (one call per interval, so no step straddles a voltage jump).

Run with `python3 bench/peers/nominal_scipy.py FILE.toml [RTOL [ATOL]]`: prints the metrics.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from scipy.integrate import solve_ivp

if __package__ in (None, ""):
    import scenario as scn
else:
    from . import scenario as scn

RTOL = 1e-10
ATOL = 1e-12

J = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def body_input(l0: float) -> np.ndarray:
    """B_0 of eq. (3): wheel drive directions at 120, 240 and 0 degrees, moment arm L_0."""
    s3 = math.sqrt(3.0) / 2.0
    return np.array([[-0.5, -0.5, 1.0], [s3, -s3, 0.0], [l0, l0, l0]])


def world_from_body(theta: float) -> np.ndarray:
    """R(theta) of eq. (1)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class Controller:
    """eq. (11) on the nominal model: u = B^-1 (M q_d'' + (C(theta') + D) q_d' - K_p e).

    C is evaluated at the measured theta' (the only velocity the law reads); B^-1 by
    numpy.linalg.solve. The per-wheel peer uses the same law (Remark 3: it knows only L_0).
    """

    def __init__(self, sc: scn.Scenario):
        b0, b1, b2 = sc.beta0, sc.beta1, sc.beta2
        l0 = sc.contact_radius
        self.m = np.diag([1.5 * b0 + sc.mass, 1.5 * b0 + sc.mass, 3.0 * b0 * l0**2 + sc.inertia])
        self.m /= b2
        self.d = np.diag([1.5 * b1, 1.5 * b1, 3.0 * b1 * l0**2]) / b2
        self.c_coef = 1.5 * b0 / b2
        self.b_body = body_input(l0)
        self.kp = np.diag(sc.kp)
        self.reference = sc.reference

    def coriolis_damping(self, theta_dot: float) -> np.ndarray:
        """C(theta') + D of eq. (5)."""
        return self.c_coef * theta_dot * J + self.d

    def update(self, t: float, q: np.ndarray, theta_dot: float):
        """(e, u) at t_k from the measured pose q and rate theta'."""
        q_d, q_d_dot, q_d_ddot = (np.array(v) for v in self.reference.sample(t))
        e = q - q_d
        tau = self.m @ q_d_ddot + self.coriolis_damping(theta_dot) @ q_d_dot - self.kp @ e
        return e, np.linalg.solve(world_from_body(q[2]) @ self.b_body, tau)


def run(sc: scn.Scenario, rtol: float = RTOL, atol: float = ATOL) -> dict:
    """Simulates the scenario and returns its metrics (the contract's keys, with windows)."""
    if sc.model != "nominal":
        raise scn.ScenarioError(
            f"{sc.path}: key `plant.model` is {sc.model!r}; this peer models 'nominal' (eq. 5) only"
        )
    ctrl = Controller(sc)
    m_diag = np.diag(ctrl.m).copy()
    b_body = ctrl.b_body

    def rhs(_t, s, u):
        qd = s[3:]
        bu = world_from_body(s[2]) @ (b_body @ u)
        return np.concatenate((qd, (bu - ctrl.coriolis_damping(qd[2]) @ qd) / m_diag))

    s = np.array([*sc.pose0, *sc.velocity0], dtype=float)
    ts = sc.sample_time
    n = sc.samples
    rows = []
    for k in range(n + 1):
        t = k * ts
        e, u = ctrl.update(t, s[:3], s[5])
        rows.append((t, e[0], e[1], e[2], u[0], u[1], u[2]))
        if k == n:
            break
        sol = solve_ivp(rhs, (t, (k + 1) * ts), s, method="DOP853", rtol=rtol, atol=atol, args=(u,))
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp failed on [{t}, {(k + 1) * ts}]: {sol.message}")
        s = sol.y[:, -1]
    return scn.metrics(sc, [tuple(float(v) for v in r) for r in rows])


if __name__ == "__main__":
    sys.exit(scn.cli(sys.argv, run))
