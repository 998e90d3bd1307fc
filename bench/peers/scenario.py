"""The scenario file as the peers read it: plain Python (tomllib and math only).

Written from the scenario contract (docs/scenario.md) and the paper's Table 1, not from
omnipbc's loader. Only the part of the format the peers model is accepted: anything else (a
voltage limit, another controller, a hardware effect) is refused with an error naming the
file and the key, so that a peer never silently computes something else than omnipbc.
"""

from __future__ import annotations

import json
import math
import sys
import tomllib
from dataclasses import dataclass


class ScenarioError(Exception):
    """A scenario the peers cannot read or do not model (names the file and the key)."""


# Keys each table may hold; a table that is itself a dict of keys is listed by its path.
_KNOWN = {
    "": {"name", "duration", "robot", "trajectory", "controller", "plant", "initial", "metrics"},
    "robot": {
        "mass",
        "inertia",
        "wheel_radius",
        "contact_radius",
        "contact_radius_inner",
        "contact_radius_outer",
        "motor",
    },
    "robot.motor": {
        "rotor_inertia",
        "viscous_friction",
        "torque_constant",
        "speed_constant",
        "back_emf_constant",
        "armature_resistance",
        "gear_ratio",
    },
    "trajectory": {"kind", "radius", "period", "center", "phase", "heading"},
    "trajectory.heading": {"kind", "start", "rate", "initial", "value"},
    "controller": {"kind", "kp", "sample_time"},
    # integrator, step, rtol, atol, max_step choose omnipbc's integrator: each peer has its own
    # (the plain-Python RK4 peer uses `step`, the SciPy peers their own tolerances).
    "plant": {
        "model",
        "contact",
        "switch_angle",
        "contact_phase",
        "integrator",
        "step",
        "rtol",
        "atol",
        "max_step",
    },
    "initial": {"pose", "velocity"},
    "metrics": {"windows"},
}


@dataclass(frozen=True)
class Reference:
    """The circle of the contract with a ramp or constant heading: q_d, q_d', q_d''."""

    radius: float
    period: float
    center: tuple[float, float]
    phase: float
    heading_start: float
    heading_rate: float
    heading_initial: float

    def sample(self, t: float):
        """(q_d, q_d', q_d'') at t, each a 3-tuple [x, y, theta].

        The ramp theta_d = initial + rate max(0, t - start) is right-continuous: at and after
        `start` its rate is `rate`, and its second derivative is 0 everywhere (the impulse at
        the kink is not applied, as the contract says).
        """
        w = 2.0 * math.pi / self.period
        a = w * t + self.phase
        c, s = math.cos(a), math.sin(a)
        rad = self.radius
        ramp_on = t >= self.heading_start
        th = self.heading_initial + self.heading_rate * max(0.0, t - self.heading_start)
        th_dot = self.heading_rate if ramp_on else 0.0
        q_d = (self.center[0] + rad * c, self.center[1] + rad * s, th)
        q_d_dot = (-rad * w * s, rad * w * c, th_dot)
        q_d_ddot = (-rad * w * w * c, -rad * w * w * s, 0.0)
        return q_d, q_d_dot, q_d_ddot


@dataclass(frozen=True)
class Scenario:
    """The parameters of one scenario file, derived once (SI units, angles in rad)."""

    path: str
    name: str
    duration: float
    # Table 1
    mass: float
    inertia: float
    wheel_radius: float
    contact_inner: float  # D_in (equal to D_out for ordinary omni wheels)
    contact_outer: float  # D_out
    rotor_inertia: float
    viscous_friction: float
    torque_constant: float
    back_emf: float  # k_b in V s/rad
    armature_resistance: float
    gear_ratio: float
    # controller
    kp: tuple[float, float, float]
    sample_time: float
    reference: Reference
    # plant
    model: str  # "nominal" | "wheels"
    contact: str  # "average" | "switched"
    switch_angle: float
    contact_phase: tuple[float, float, float]
    step: float  # omnipbc's RK4 step (the plain-Python RK4 peer takes the same)
    integrator: str  # omnipbc's integrator: "rk4", "dopri5" or "held-gauss"
    # initial state
    pose0: tuple[float, float, float]
    velocity0: tuple[float, float, float]  # world frame
    windows: tuple[tuple[float, float], ...]

    @property
    def contact_radius(self) -> float:
        """L_0 = (D_in + D_out) / 2, the average contact radius of the nominal model."""
        return 0.5 * (self.contact_inner + self.contact_outer)

    @property
    def beta0(self) -> float:
        """Table 1: beta0 = n^2 I_0 / r^2."""
        n, r = self.gear_ratio, self.wheel_radius
        return n * n * self.rotor_inertia / (r * r)

    @property
    def beta1(self) -> float:
        """Table 1: beta1 = n^2 / r^2 (b_0 + k_t k_b / R_a)."""
        n, r = self.gear_ratio, self.wheel_radius
        return (
            n
            * n
            / (r * r)
            * (
                self.viscous_friction
                + self.torque_constant * self.back_emf / self.armature_resistance
            )
        )

    @property
    def beta2(self) -> float:
        """Table 1: beta2 = n k_t / (r R_a)."""
        return (
            self.gear_ratio * self.torque_constant / (self.wheel_radius * self.armature_resistance)
        )

    @property
    def samples(self) -> int:
        """N: the run has the rows k = 0..N at t_k = k T_s."""
        n = round(self.duration / self.sample_time)
        return n


def _check_keys(path: str, table: dict, where: str) -> None:
    known = _KNOWN[where]
    for key, value in table.items():
        full = f"{where}.{key}" if where else key
        if key not in known:
            raise ScenarioError(
                f"{path}: key `{full}` is not modelled by the peers "
                f"(expected one of: {', '.join(sorted(known))})"
            )
        if isinstance(value, dict):
            _check_keys(path, value, full)


def _number(path: str, table: dict, key: str, where: str, default=None) -> float:
    full = f"{where}.{key}" if where else key
    if key not in table:
        if default is None:
            raise ScenarioError(f"{path}: key `{full}` is missing (expected a number)")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{path}: key `{full}` is {value!r}, expected a finite number")
    return float(value)


def _vector(path: str, table: dict, key: str, where: str, n: int, default=None) -> tuple:
    full = f"{where}.{key}" if where else key
    if key not in table:
        if default is None:
            raise ScenarioError(f"{path}: key `{full}` is missing (expected {n} numbers)")
        return tuple(float(v) for v in default)
    value = table[key]
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"{path}: key `{full}` is {value!r}, expected {n} numbers")
    return tuple(_number(path, {key: v}, key, where) for v in value)


def _choice(path: str, table: dict, key: str, where: str, allowed: tuple, default=None) -> str:
    full = f"{where}.{key}" if where else key
    value = table.get(key, default)
    if value not in allowed:
        raise ScenarioError(
            f"{path}: key `{full}` is {value!r}; "
            f"the peers model only {', '.join(map(repr, allowed))}"
        )
    return value


def load(path: str) -> Scenario:
    """Reads and checks a scenario file; raises ScenarioError naming the file and the key."""
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read the file: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from err
    _check_keys(path, doc, "")

    robot = doc.get("robot", {})
    motor = robot.get("motor", {})
    if "contact_radius" in robot:
        inner = outer = _number(path, robot, "contact_radius", "robot")
    else:
        inner = _number(path, robot, "contact_radius_inner", "robot")
        outer = _number(path, robot, "contact_radius_outer", "robot")
    if ("speed_constant" in motor) == ("back_emf_constant" in motor):
        raise ScenarioError(
            f"{path}: exactly one of `robot.motor.speed_constant` and "
            "`robot.motor.back_emf_constant` is expected"
        )
    if "speed_constant" in motor:
        # Table 1 gives k_b as a speed constant in rpm/V: k_b = 60 / (2 pi k_n) V s/rad.
        k_b = 60.0 / (2.0 * math.pi * _number(path, motor, "speed_constant", "robot.motor"))
    else:
        k_b = _number(path, motor, "back_emf_constant", "robot.motor")

    traj = doc.get("trajectory", {})
    _choice(path, traj, "kind", "trajectory", ("circle",))
    heading = traj.get("heading", {"kind": "constant"})
    hkind = _choice(path, heading, "kind", "trajectory.heading", ("ramp", "constant"))
    if hkind == "ramp":
        h_start = _number(path, heading, "start", "trajectory.heading")
        h_rate = _number(path, heading, "rate", "trajectory.heading")
        h_initial = _number(path, heading, "initial", "trajectory.heading", 0.0)
    else:
        h_start, h_rate = 0.0, 0.0
        h_initial = _number(path, heading, "value", "trajectory.heading", 0.0)
    reference = Reference(
        radius=_number(path, traj, "radius", "trajectory"),
        period=_number(path, traj, "period", "trajectory"),
        center=_vector(path, traj, "center", "trajectory", 2, (0.0, 0.0)),
        phase=_number(path, traj, "phase", "trajectory", 0.0),
        heading_start=h_start,
        heading_rate=h_rate,
        heading_initial=h_initial,
    )

    ctrl = doc.get("controller", {})
    _choice(path, ctrl, "kind", "controller", ("passivity",))
    sample_time = _number(path, ctrl, "sample_time", "controller", 0.01)
    if sample_time <= 0.0:
        raise ScenarioError(
            f"{path}: key `controller.sample_time` is {sample_time}; the peers model sampled "
            "control only (expected > 0)"
        )

    plant = doc.get("plant", {})
    model = _choice(path, plant, "model", "plant", ("nominal", "wheels"), "nominal")
    contact = _choice(path, plant, "contact", "plant", ("average", "switched"), "average")
    initial = doc.get("initial", {})
    metrics = doc.get("metrics", {})
    windows = tuple(
        _vector(path, {"windows": w}, "windows", "metrics", 2) for w in metrics.get("windows", [])
    )
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{path}: key `name` is {name!r}, expected a non-empty string")

    scenario = Scenario(
        path=path,
        name=name,
        duration=_number(path, doc, "duration", ""),
        mass=_number(path, robot, "mass", "robot"),
        inertia=_number(path, robot, "inertia", "robot"),
        wheel_radius=_number(path, robot, "wheel_radius", "robot"),
        contact_inner=inner,
        contact_outer=outer,
        rotor_inertia=_number(path, motor, "rotor_inertia", "robot.motor"),
        viscous_friction=_number(path, motor, "viscous_friction", "robot.motor"),
        torque_constant=_number(path, motor, "torque_constant", "robot.motor"),
        back_emf=k_b,
        armature_resistance=_number(path, motor, "armature_resistance", "robot.motor"),
        gear_ratio=_number(path, motor, "gear_ratio", "robot.motor"),
        kp=_vector(path, ctrl, "kp", "controller", 3),
        sample_time=sample_time,
        reference=reference,
        model=model,
        contact=contact,
        switch_angle=_number(path, plant, "switch_angle", "plant", math.pi),
        contact_phase=_vector(path, plant, "contact_phase", "plant", 3, (0.0, 0.0, 0.0)),
        step=_number(path, plant, "step", "plant", 0.001),
        integrator=str(plant.get("integrator", "rk4")),
        pose0=_vector(path, initial, "pose", "initial", 3, reference.sample(0.0)[0]),
        velocity0=_vector(path, initial, "velocity", "initial", 3, (0.0, 0.0, 0.0)),
        windows=windows,
    )
    if abs(scenario.samples * sample_time - scenario.duration) > 1e-9 * scenario.duration:
        raise ScenarioError(
            f"{path}: key `duration` is {scenario.duration}, expected a whole multiple of "
            f"controller.sample_time = {sample_time}"
        )
    return scenario


def wrap_angle(a: float) -> float:
    """a wrapped to (-pi, pi], as the contract reports e_theta."""
    w = math.remainder(a, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if w == -math.pi else w


def metrics(scenario: Scenario, rows) -> dict:
    """The contract's metrics of metrics.json from the rows (t, e_x, e_y, e_theta, u1, u2, u3).

    `e_theta` is the unwrapped error; it is wrapped here. Rows are the sample instants t_k,
    k = 0..N; a window [start, end] includes both ends (a row within 1e-9 T_s of an end counts
    as on it, so that t_k = k T_s computed in floating point is not lost at the boundary).
    """

    def block(sel):
        trans = [math.hypot(r[1], r[2]) for r in sel]
        head = [wrap_angle(r[3]) for r in sel]
        volts = [max(abs(r[4]), abs(r[5]), abs(r[6])) for r in sel]
        n = len(sel)
        return {
            "max_translation_error_m": max(trans),
            "rms_translation_error_m": math.sqrt(sum(x * x for x in trans) / n),
            "max_heading_error_rad": max(abs(h) for h in head),
            "rms_heading_error_rad": math.sqrt(sum(h * h for h in head) / n),
            "final_translation_error_m": trans[-1],
            "final_heading_error_rad": abs(head[-1]),
            "max_abs_voltage_v": max(volts),
            "samples": n,
        }

    out = {"scenario": scenario.name, **block(rows)}
    eps = 1e-9 * scenario.sample_time
    out["windows"] = []
    for start, end in scenario.windows:
        sel = [r for r in rows if start - eps <= r[0] <= end + eps]
        out["windows"].append({"start": start, "end": end, **block(sel)})
    return out


def cli(argv: list[str], run, errors: tuple = ()) -> int:
    """A peer's command line: `peer.py FILE.toml [RTOL [ATOL]]` prints its metrics as JSON.

    RTOL and ATOL are passed to `run` for the peers that take tolerances; exit status 2 with
    the message on stderr for a scenario the peers cannot read (or any of `errors`).
    """
    if not 2 <= len(argv) <= 4:
        print(f"usage: {argv[0]} FILE.toml [RTOL [ATOL]]", file=sys.stderr)
        return 2
    try:
        tolerances = [float(a) for a in argv[2:]]
    except ValueError as err:
        print(f"{argv[0]}: RTOL and ATOL must be numbers: {err}", file=sys.stderr)
        return 2
    try:
        print(json.dumps(run(load(argv[1]), *tolerances), indent=2))
    except (ScenarioError, *errors) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
