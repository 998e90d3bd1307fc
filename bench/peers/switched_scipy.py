"""SciPy peer with event location: the per-wheel plant with the MY wheel-II's switched contact
radius under eq. (11) with a zero-order hold, integrated by `solve_ivp(method="DOP853")` with
terminal events at every contact switch (the integration restarts at the located instant in the
new mode).

The plant, written from Newton-Euler in the body frame and the motor equations of Table 1:

- body velocity V = [V_x, V_y, theta'] (eq. 2: q' = R(theta) V); wheel i drives along
  n_i = (cos a_i, sin a_i), a_i = 120, 240, 0 degrees (the columns of B_0 in eq. 3), at its own
  contact radius L_i, so its column of A is [n_i; L_i] and its rim speed is v_i = A_i^T V;
- the rim force of motor, gear and wheel i is f_i = beta2 u_i - beta1 v_i - beta0 v_i'
  (armature current (u_i - k_b n v_i / r) / R_a, torque k_t i, viscous b_0, rotor I_0,
  all referred to the rim through n / r);
- Newton-Euler in the rotating body frame:
  diag(m, m, I_v) V' + m theta' [-V_y, V_x, 0] = A f, i.e.
  (diag(m, m, I_v) + beta0 A A^T) V' = beta2 A u - beta1 A A^T V - m theta' [-V_y, V_x, 0];
- wheel angles phi_i' = v_i / r, phi_i(0) = 0.

With every L_i = L_0 this is eq. (3) multiplied by beta2. Contact (the scenario contract):
wheel i is on contact_radius_inner while floor((phi_i + contact_phase_i) / switch_angle) is
even, else on contact_radius_outer. Each wheel's current cell [k a - p, (k + 1) a - p) gives two
directional events, the lower boundary crossed downwards and the upper one upwards, so that
restarting on a boundary never re-detects the crossing just made.

A wheel whose rim speed in the new mode points back across the boundary it has just crossed
would chatter (a sliding motion); this peer does not model a wheel held at its transition and
stops with an error if that happens.

The controller (eq. 11) is the nominal one: it knows only L_0 (Remark 3) and reads q and theta'.

Run with `python3 bench/peers/switched_scipy.py FILE.toml [RTOL [ATOL]]`: prints the metrics
with `contact_switches` and the switch instants per wheel.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from scipy.integrate import solve_ivp

if __package__ in (None, ""):
    import nominal_scipy as nom
    import scenario as scn
else:
    from . import nominal_scipy as nom
    from . import scenario as scn

RTOL = 1e-10
ATOL = 1e-12
# Switches of different wheels this close together are one mode change of the plant.
SIMULTANEOUS_S = 1e-9
# More located switches than this in one sample interval is chattering: stop.
MAX_SWITCHES_PER_SAMPLE = 100

# Drive directions n_i of the wheels: the first two rows of B_0 in eq. (3), column by column
# (120, 240 and 0 degrees).
DRIVE_DIRECTIONS = ((-0.5, math.sqrt(3.0) / 2.0), (-0.5, -math.sqrt(3.0) / 2.0), (1.0, 0.0))


class SlidingError(RuntimeError):
    """A wheel reached its contact transition in the sliding condition (not modelled here)."""


def run(sc: scn.Scenario, rtol: float = RTOL, atol: float = ATOL) -> dict:
    """Simulates the scenario; returns its metrics with the located contact switches."""
    if sc.model != "wheels" or sc.contact != "switched":
        raise scn.ScenarioError(
            f"{sc.path}: key `plant.contact` is {sc.contact!r} with model {sc.model!r}; "
            "this peer models the 'wheels' plant with 'switched' contact only"
        )
    b0, b1, b2 = sc.beta0, sc.beta1, sc.beta2
    r = sc.wheel_radius
    mass = sc.mass
    alpha = sc.switch_angle
    phase = sc.contact_phase
    dirs = DRIVE_DIRECTIONS
    body_mass = np.diag([mass, mass, sc.inertia])

    # The eight contact modes: A, M^-1, M^-1 beta1 A A^T, M^-1 beta2 A (computed once).
    modes = {}
    for code in range(8):
        radii = [sc.contact_outer if (code >> i) & 1 else sc.contact_inner for i in range(3)]
        a_mat = np.array([[dirs[i][0] for i in range(3)], [dirs[i][1] for i in range(3)], radii])
        m_inv = np.linalg.inv(body_mass + b0 * a_mat @ a_mat.T)
        modes[code] = (a_mat, m_inv, b1 * m_inv @ a_mat @ a_mat.T, b2 * m_inv @ a_mat)

    def mode_code(cells):
        return sum((c & 1) << i for i, c in enumerate(cells))  # odd cell: outer contact

    def rhs(_t, s, a_mat, m_inv, k_damp, drive):
        c, sn = math.cos(s[2]), math.sin(s[2])
        vx, vy, w = s[3], s[4], s[5]
        v = s[3:6]
        v_dot = drive - k_damp @ v - m_inv @ np.array([-mass * w * vy, mass * w * vx, 0.0])
        q_dot = np.array([c * vx - sn * vy, sn * vx + c * vy, w])
        return np.concatenate((q_dot, v_dot, (a_mat.T @ v) / r))

    def events_for(cells):
        evs = []
        for i in range(3):
            lo = cells[i] * alpha - phase[i]
            hi = lo + alpha

            def below(_t, s, *_args, i=i, lo=lo):
                return s[6 + i] - lo

            def above(_t, s, *_args, i=i, hi=hi):
                return s[6 + i] - hi

            below.terminal, below.direction = True, -1.0
            above.terminal, above.direction = True, 1.0
            evs += [below, above]
        return evs

    ctrl = nom.Controller(sc)  # eq. (11) on the nominal model (L_0)

    th0 = sc.pose0[2]
    v0 = nom.world_from_body(th0).T @ np.array(sc.velocity0)
    s = np.array([*sc.pose0, *v0, 0.0, 0.0, 0.0])
    cells = [math.floor((0.0 + phase[i]) / alpha) for i in range(3)]
    switch_times = [[], [], []]
    ts = sc.sample_time
    n = sc.samples
    rows = []
    for k in range(n + 1):
        t = k * ts
        e, u = ctrl.update(t, s[:3], s[5])  # theta' = V[2]
        rows.append((t, e[0], e[1], e[2], u[0], u[1], u[2]))
        if k == n:
            break
        t0, t1 = t, (k + 1) * ts
        for _ in range(MAX_SWITCHES_PER_SAMPLE + 1):
            a_mat, m_inv, k_damp, drive_u = modes[mode_code(cells)]
            sol = solve_ivp(
                rhs,
                (t0, t1),
                s,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                args=(a_mat, m_inv, k_damp, drive_u @ u),
                events=events_for(cells),
            )
            if sol.status == 0:
                s = sol.y[:, -1]
                break
            if sol.status != 1:
                raise RuntimeError(f"solve_ivp failed on [{t0}, {t1}]: {sol.message}")
            j = next(j for j, te in enumerate(sol.t_events) if len(te))
            wheel, up = divmod(j, 2)
            t0, s = float(sol.t_events[j][0]), sol.y_events[j][0]
            cells[wheel] += 1 if up else -1
            switch_times[wheel].append(t0)
            radius = sc.contact_outer if cells[wheel] & 1 else sc.contact_inner
            rim = dirs[wheel][0] * s[3] + dirs[wheel][1] * s[4] + radius * s[5]
            if (up and rim < 0.0) or (not up and rim > 0.0):
                raise SlidingError(
                    f"{sc.path}: wheel {wheel + 1} reached its contact transition at "
                    f"t = {t0} s in the sliding condition (rim speed {rim} m/s on the new "
                    "contact points back); this peer does not model a wheel held there"
                )
            if t0 >= t1:
                break
        else:
            raise RuntimeError(
                f"{sc.path}: more than {MAX_SWITCHES_PER_SAMPLE} contact switches in "
                f"[{t}, {t1}] s: chattering"
            )
    out = scn.metrics(sc, [tuple(float(v) for v in row) for row in rows])
    instants = sorted(t for ts_i in switch_times for t in ts_i)
    changes = 0
    last = -math.inf
    for t in instants:
        if t - last > SIMULTANEOUS_S:
            changes += 1
        last = t
    out["contact_switches"] = changes
    out["contact"] = {
        "switch_count": [len(v) for v in switch_times],
        "switch_times_s": switch_times,
    }
    return out


if __name__ == "__main__":
    sys.exit(scn.cli(sys.argv, run, (SlidingError,)))
