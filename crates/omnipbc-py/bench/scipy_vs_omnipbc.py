"""omnipbc.run against a SciPy solve_ivp script doing the same, in one Python process.

The same simulation both ways: scenarios/paper-circle-nominal.toml, the paper's circle
(0.8 m, 30 s, heading ramp 0.32 rad/s from t = 10 s), the passivity law of eq. (11) with
K_p = 20 I sampled every 10 ms with zero-order hold, on the nominal plant of eq. (5), from
[0.8, 0, 0]. The SciPy script below writes eq. (5) and eq. (11) out from Table 1 itself
(not from omnipbc) and integrates each 10 ms sample with `solve_ivp` (RK45, `--rtol`, default 1e-9); omnipbc
integrates with RK4 at its 1 ms step. The script prints how far the two trajectories are
apart (they agree to the integrators' accuracy) and the median wall time of each over
`--repeat` runs, run alternately.

    python crates/omnipbc-py/bench/scipy_vs_omnipbc.py [--repeat 7] [--rtol 1e-9]

Not a test: a measurement (docs/python.md quotes it).
"""

from __future__ import annotations

import argparse
import math
import pathlib
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import omnipbc

REPO = pathlib.Path(__file__).resolve().parents[3]
SCENARIO = REPO / "scenarios" / "paper-circle-nominal.toml"

# Table 1 of the paper (and the scenario file).
MASS, INERTIA, WHEEL_R = 33.0, 1.35, 0.06
L0 = (0.147 + 0.236) / 2
I0, B0, KT, RA, N = 3.15e-5, 1.04e-4, 0.0292, 0.61, 185.7
KB = 60.0 / (2 * math.pi * 328.0)  # back-EMF constant from the speed constant, V s/rad
BETA0 = N * N / WHEEL_R**2 * I0
BETA1 = N * N / WHEEL_R**2 * (B0 + KT * KB / RA)
BETA2 = N * KT / (WHEEL_R * RA)
# Eq. (5): M = diag(m_x, m_x, m_theta), D = diag(d_x, d_x, d_theta), C = c theta' S.
M = np.array([(1.5 * BETA0 + MASS) / BETA2] * 2 + [(3 * BETA0 * L0**2 + INERTIA) / BETA2])
D = np.array([1.5 * BETA1 / BETA2] * 2 + [3 * BETA1 * L0**2 / BETA2])
C_COEF = 1.5 * BETA0 / BETA2
S3 = math.sqrt(3) / 2
B_0 = np.array([[-0.5, -0.5, 1.0], [S3, -S3, 0.0], [L0, L0, L0]])
KP = np.array([20.0, 20.0, 20.0])
DURATION, TS = 30.0, 0.01


def rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def reference(t: float):
    """q_d, q_d', q_d'' of the circle with the heading ramp."""
    w = 2 * math.pi / 30.0
    s, c = math.sin(w * t), math.cos(w * t)
    q = [0.8 * c, 0.8 * s, 0.0]
    qd = [-0.8 * w * s, 0.8 * w * c, 0.0]
    qdd = [-0.8 * w * w * c, -0.8 * w * w * s, 0.0]
    if t >= 10.0:
        q[2], qd[2] = 0.32 * (t - 10.0), 0.32
    return np.array(q), np.array(qd), np.array(qdd)


def coriolis(theta_dot: float) -> np.ndarray:
    w = C_COEF * theta_dot
    return np.array([[0.0, w, 0.0], [-w, 0.0, 0.0], [0.0, 0.0, 0.0]])


def control(q, q_dot, t):
    """Eq. (11): u = B^-1 (M q_d'' + (C + D) q_d' - K_p e)."""
    qr, qr_d, qr_dd = reference(t)
    b = rot(q[2]) @ B_0
    rhs = M * qr_dd + (coriolis(q_dot[2]) + np.diag(D)) @ qr_d - KP * (q - qr)
    return np.linalg.solve(b, rhs)


def plant(_t, x, u):
    """Eq. (5): M q'' = B(theta) u - (C(theta') + D) q'."""
    q, q_dot = x[:3], x[3:]
    q_ddot = (rot(q[2]) @ B_0 @ u - (coriolis(q_dot[2]) + np.diag(D)) @ q_dot) / M
    return np.concatenate([q_dot, q_ddot])


def scipy_run(rtol: float = 1e-9, atol: float = 1e-12) -> np.ndarray:
    """The sampled-data loop: measure, compute u, hold it over the sample (solve_ivp)."""
    steps = round(DURATION / TS)
    x = np.array([0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
    out = np.empty((steps + 1, 3))
    for k in range(steps + 1):
        t = k * TS
        out[k] = x[:3]
        if k == steps:
            break
        u = control(x[:3], x[3:], t)
        sol = solve_ivp(plant, (t, t + TS), x, args=(u,), method="RK45", rtol=rtol, atol=atol)
        x = sol.y[:, -1]
    return out


def omnipbc_run(scenario) -> np.ndarray:
    r = omnipbc.run(scenario)
    return np.column_stack([r.x, r.y, r.theta])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--rtol", type=float, default=1e-9, help="solve_ivp's rtol (atol is 1e-3 of it)")
    args = ap.parse_args()
    scenario = omnipbc.Scenario.load(SCENARIO)
    tol = dict(rtol=args.rtol, atol=1e-3 * args.rtol)
    a, b = omnipbc_run(scenario), scipy_run(**tol)
    diff = np.abs(a - b).max(axis=0)
    print(f"trajectories apart by at most x {diff[0]:.2e} m, y {diff[1]:.2e} m, theta {diff[2]:.2e} rad")
    t_o, t_s = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        omnipbc_run(scenario)
        t_o.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        scipy_run(**tol)
        t_s.append(time.perf_counter() - t0)
    mo, ms = statistics.median(t_o), statistics.median(t_s)
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, scipy {__import__('scipy').__version__}, omnipbc {omnipbc.__version__}")
    print(f"omnipbc.run: median {mo * 1e3:.1f} ms of {args.repeat} (min {min(t_o) * 1e3:.1f}, max {max(t_o) * 1e3:.1f})")
    print(f"SciPy solve_ivp (rtol {args.rtol:g}): median {ms * 1e3:.0f} ms of {args.repeat} (min {min(t_s) * 1e3:.0f}, max {max(t_s) * 1e3:.0f})")
    print(f"ratio (SciPy / omnipbc): {ms / mo:.0f}x")


if __name__ == "__main__":
    main()
