"""Plain-Python peer: the paper's nominal model, eq. (5), under eq. (11) with a zero-order hold,
integrated by classical RK4 at the scenario's `plant.step` (1 ms: 10 steps per 10 ms sample).

No NumPy: floats, tuples and `math` only, as a plain script would be written. From the paper
(Ren, Sun, Ma), with every matrix carrying its factor 1/beta2:

    M = diag(3/2 beta0 + m, 3/2 beta0 + m, 3 beta0 L_0^2 + I_v) / beta2
    C = (3/2 beta0 / beta2) theta' [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]
    D = diag(3/2 beta1, 3/2 beta1, 3 beta1 L_0^2) / beta2
    B(theta) = R(theta) B_0                                  (eqs. 1, 3, 5)
    M q'' + (C + D) q' = B u                                  (eq. 5, D acting on q')
    u = B^-1 (M q_d'' + (C + D) q_d' - K_p e),  e = q - q_d   (eq. 11, C at the measured theta')

B^-1 = B_0^-1 R^T with B_0^-1 = B_0^T diag(2/3, 2/3, 1 / (3 L_0^2)), since the rows of B_0 are
orthogonal with squared lengths 3/2, 3/2 and 3 L_0^2.

Run with `python3 bench/peers/nominal_rk4.py FILE.toml`: prints the metrics as JSON.
"""

from __future__ import annotations

import math
import sys

if __package__ in (None, ""):
    import scenario as scn
else:
    from . import scenario as scn

SQRT3_2 = math.sqrt(3.0) / 2.0


def run(sc: scn.Scenario) -> dict:
    """Simulates the scenario and returns its metrics (the contract's keys, with windows)."""
    if sc.model != "nominal":
        raise scn.ScenarioError(
            f"{sc.path}: key `plant.model` is {sc.model!r}; this peer models 'nominal' (eq. 5) only"
        )
    b0, b1, b2 = sc.beta0, sc.beta1, sc.beta2
    l0 = sc.contact_radius
    m_xy = (1.5 * b0 + sc.mass) / b2
    m_th = (3.0 * b0 * l0 * l0 + sc.inertia) / b2
    d_xy = 1.5 * b1 / b2
    d_th = 3.0 * b1 * l0 * l0 / b2
    c0 = 1.5 * b0 / b2
    kx, ky, kth = sc.kp
    ts = sc.sample_time
    substeps = round(ts / sc.step)
    if substeps < 1 or abs(substeps * sc.step - ts) > 1e-9 * ts:
        raise scn.ScenarioError(
            f"{sc.path}: key `plant.step` is {sc.step}, expected a whole fraction of "
            f"controller.sample_time = {ts}"
        )
    h = ts / substeps
    inv_3l2 = 1.0 / (3.0 * l0 * l0)
    hh = 0.5 * h
    h6 = h / 6.0

    def accel(th, v, f):
        """eq. (5): q'' = M^-1 (B u - (C + D) q') at heading th, velocity v = q', F = B_0 u."""
        xd, yd, thd = v
        fx, fy, fth = f
        c, s = math.cos(th), math.sin(th)
        bux = c * fx - s * fy
        buy = s * fx + c * fy
        xdd = (bux - c0 * thd * yd - d_xy * xd) / m_xy
        ydd = (buy + c0 * thd * xd - d_xy * yd) / m_xy
        thdd = (fth - d_th * thd) / m_th
        return xdd, ydd, thdd

    x, y, th = sc.pose0
    xd, yd, thd = sc.velocity0
    ref = sc.reference
    rows = []
    n = sc.samples
    for k in range(n + 1):
        t = k * ts
        (xr, yr, thr), (xrd, yrd, thrd), (xrdd, yrdd, thrdd) = ref.sample(t)
        ex, ey, eth = x - xr, y - yr, th - thr
        # eq. (11): tau = M q_d'' + (C(theta') + D) q_d' - K_p e, C at the measured theta'.
        tx = m_xy * xrdd + c0 * thd * yrd + d_xy * xrd - kx * ex
        ty = m_xy * yrdd - c0 * thd * xrd + d_xy * yrd - ky * ey
        tth = m_th * thrdd + d_th * thrd - kth * eth
        # u = B_0^-1 R^T tau
        c, s = math.cos(th), math.sin(th)
        g0 = (c * tx + s * ty) * (2.0 / 3.0)
        g1 = (-s * tx + c * ty) * (2.0 / 3.0)
        g2 = tth * inv_3l2
        u1 = -0.5 * g0 + SQRT3_2 * g1 + l0 * g2
        u2 = -0.5 * g0 - SQRT3_2 * g1 + l0 * g2
        u3 = g0 + l0 * g2
        rows.append((t, ex, ey, eth, u1, u2, u3))
        if k == n:
            break
        # F = B_0 u, held over [t_k, t_k+1) (zero-order hold)
        fx = -0.5 * (u1 + u2) + u3
        fy = SQRT3_2 * (u1 - u2)
        fth = l0 * (u1 + u2 + u3)
        f = (fx, fy, fth)
        for _ in range(substeps):
            v1 = (xd, yd, thd)
            a1 = accel(th, v1, f)
            v2 = (xd + hh * a1[0], yd + hh * a1[1], thd + hh * a1[2])
            a2 = accel(th + hh * v1[2], v2, f)
            v3 = (xd + hh * a2[0], yd + hh * a2[1], thd + hh * a2[2])
            a3 = accel(th + hh * v2[2], v3, f)
            v4 = (xd + h * a3[0], yd + h * a3[1], thd + h * a3[2])
            a4 = accel(th + h * v3[2], v4, f)
            x += h6 * (xd + 2.0 * v2[0] + 2.0 * v3[0] + v4[0])
            y += h6 * (yd + 2.0 * v2[1] + 2.0 * v3[1] + v4[1])
            th += h6 * (thd + 2.0 * v2[2] + 2.0 * v3[2] + v4[2])
            xd += h6 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
            yd += h6 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
            thd += h6 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
    return scn.metrics(sc, rows)


if __name__ == "__main__":
    sys.exit(scn.cli(sys.argv, run))
