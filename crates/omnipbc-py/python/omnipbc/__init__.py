"""omnipbc from Python: passivity-based control of an omnidirectional mobile robot.

The simulator of Ren, Sun & Ma, "Passivity-based control of an omnidirectional mobile
robot", as a Python module. Scenario files are the ``omnipbc`` command line's TOML files;
results are NumPy arrays; the numbers are the command line's to the last digit.

>>> import omnipbc
>>> s = omnipbc.Scenario.load("scenarios/paper-circle.toml")
>>> r = omnipbc.run(s)
>>> r.t, r["e_x"], r.metrics["max_translation_error_m"]

Sweeps run on all cores with the GIL released (:func:`sweep`), or as Dask tasks on any
``distributed.Client`` (:func:`omnipbc.dask.sweep`). See docs/python.md.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import InternalError, RunError, ScenarioError

__all__ = [
    "COLUMNS",
    "Comparison",
    "InternalError",
    "Result",
    "RunError",
    "Scenario",
    "ScenarioError",
    "SweepResult",
    "compare",
    "model",
    "run",
    "sweep",
]

__version__: str = _native.VERSION

#: The columns of ``timeseries.csv``, in order (docs/scenario.md describes each).
COLUMNS: Tuple[str, ...] = tuple(_native.COLUMNS)

PathLike = Union[str, "os.PathLike[str]"]


class Scenario:
    """A validated scenario and the TOML text it was made from.

    Build one with :meth:`load`, :meth:`from_toml` or :meth:`from_dict`; an invalid scenario
    raises :class:`ScenarioError` with the command line's message (file, key, what was found,
    what is expected). Scenarios are immutable: :meth:`with_values` returns a new one.
    """

    __slots__ = ("_native",)

    def __init__(self, native: "_native.Scenario") -> None:
        """Wraps a native scenario; use :meth:`load`, :meth:`from_toml` or :meth:`from_dict`."""
        self._native = native

    @classmethod
    def load(cls, path: PathLike) -> "Scenario":
        """Reads and validates a scenario file (what ``omnipbc run FILE`` reads)."""
        return cls(_native.Scenario.load(os.fspath(path)))

    @classmethod
    def from_toml(cls, text: str, name: str = "<string>") -> "Scenario":
        """Parses and validates scenario text; ``name`` stands for the file in messages."""
        return cls(_native.Scenario.from_toml(text, name))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], name: str = "<dict>") -> "Scenario":
        """A scenario from a dict of the TOML file's tables and keys.

        ``{"name": "s", "duration": 5.0, "robot": {...}, "controller": {"kind": ...}}``:
        nested dicts are tables, lists are arrays; ints stay integers, floats numbers.
        """
        try:
            text = json.dumps(d, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ScenarioError(
                f"{name}: (document): found a value TOML cannot hold ({e}), "
                "expected a dict of tables, numbers, strings, booleans and lists"
            ) from None
        return cls(_native.Scenario.from_json(text, name))

    def with_values(self, values: Mapping[str, float]) -> "Scenario":
        """The scenario with numbers set at the sweep's key paths, re-validated.

        Keys are those of ``omnipbc sweep --set``: ``"controller.kp[0]"``,
        ``"plant.true.mass"``, ``"robot.motor.gear_ratio"``. The result is the scenario a
        sweep run with these values simulates.
        """
        pairs = [(str(k), float(v)) for k, v in values.items()]
        return Scenario(self._native.with_values(pairs))

    def to_toml(self) -> str:
        """The scenario's TOML text (the file's text, or the patched tree after
        :meth:`with_values`)."""
        return self._native.to_toml()

    @property
    def name(self) -> str:
        """The scenario's ``name``."""
        return self._native.name

    @property
    def file(self) -> str:
        """How messages name the scenario's file."""
        return self._native.file

    @property
    def duration(self) -> float:
        """The simulated time, s."""
        return self._native.duration

    @property
    def warnings(self) -> List[str]:
        """The load-time warnings (``key: message``), which the CLI prints."""
        return list(self._native.warnings)

    def __repr__(self) -> str:
        return f"omnipbc.Scenario(name={self.name!r}, file={self.file!r})"


def _scenario(s: Union[Scenario, PathLike]) -> Scenario:
    if isinstance(s, Scenario):
        return s
    if isinstance(s, (str, os.PathLike)):
        return Scenario.load(s)
    raise TypeError(f"found {type(s).__name__}, expected an omnipbc.Scenario or a path")


def _need(module: str, what: str) -> Any:
    """Imports an optional dependency, or says which call needs it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"{what} needs {module}: pip install {module}") from e


class _Columns(Mapping[str, np.ndarray]):
    """A read-only mapping of named NumPy columns, convertible to DataFrames."""

    _columns: Dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    def to_pandas(self) -> "Any":
        """The columns as a ``pandas.DataFrame`` (needs pandas)."""
        pd = _need("pandas", f"{type(self).__name__}.to_pandas")
        return pd.DataFrame(self._columns, copy=False)

    def to_polars(self) -> "Any":
        """The columns as a ``polars.DataFrame`` (needs polars)."""
        return _need("polars", f"{type(self).__name__}.to_polars").DataFrame(self._columns)


class Result(_Columns):
    """A run's results: every ``timeseries.csv`` column as a NumPy array, and the metrics.

    ``result.t``, ``result["e_x"]``, ``result.metrics["max_translation_error_m"]``. The
    arrays hold the very numbers the command line writes (the CSV prints each in its
    shortest round-trip form, so parsing the CSV gives the same ``float64``).
    """

    def __init__(
        self,
        native: "_native.Run",
        columns: Dict[str, np.ndarray],
        metrics_json: str,
        scenario: Scenario,
    ) -> None:
        """Built by :func:`run` and :func:`compare`."""
        self._native = native
        self._columns = columns
        #: ``metrics.json`` as a dict (its JSON ``null``, for a metric without samples, is None).
        self.metrics: Dict[str, Any] = json.loads(metrics_json)
        #: The scenario that was run.
        self.scenario = scenario

    @property
    def complete(self) -> bool:
        """False for a run that stopped early."""
        return bool(self.metrics["complete"])

    @property
    def failure(self) -> Optional[Dict[str, Any]]:
        """``{"t": ..., "cause": ...}`` for a partial run, else None."""
        return self.metrics.get("failure")

    def __getattr__(self, name: str) -> np.ndarray:
        columns = self.__dict__.get("_columns")
        if columns is not None and name in columns:
            return columns[name]
        raise AttributeError(f"omnipbc.Result has no column or attribute {name!r}")

    def __dir__(self) -> List[str]:
        return sorted(set(super().__dir__()) | set(self._columns))

    def __repr__(self) -> str:
        n = len(self._columns["t"])
        state = "complete" if self.complete else f"partial, stopped at t = {self.failure['t']} s"
        return f"<omnipbc.Result {self.scenario.name!r}: {n} rows, {state}>"

    def timeseries_csv(self) -> str:
        """``timeseries.csv`` as text, byte for byte the command line's."""
        return self._native.timeseries_csv()

    def save(self, dir: PathLike, overwrite: bool = False) -> None:
        """Writes the command line's files into ``dir``: ``timeseries.csv``,
        ``metrics.json`` and, for a partial run, ``PARTIAL.txt`` (no plots: see
        :meth:`plot`).

        ``dir`` is created if missing. Each file is written under a temporary name and
        renamed into place, so no file is ever half-written. An existing file of one of
        these names raises ``FileExistsError`` before anything is written, unless
        ``overwrite``; no other file in ``dir`` is touched.
        """
        self._native.save(os.fspath(dir), bool(overwrite))

    def plot(self, path: Optional[PathLike] = None) -> "Any":
        """Plots the run with matplotlib: the path against the reference, the tracking
        errors, the voltages and eq. (12)'s V. Returns the figure; saves it to ``path`` if
        given (any format matplotlib writes)."""
        try:
            import matplotlib

            if path is not None and os.environ.get("MPLBACKEND") is None:
                matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt
        except ImportError as e:
            raise ImportError("Result.plot needs matplotlib: pip install matplotlib") from e
        c = self._columns
        fig, ax = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
        ax[0, 0].plot(c["x_d"], c["y_d"], "k--", lw=1, label="reference")
        ax[0, 0].plot(c["x"], c["y"], lw=1.2, label="robot")
        ax[0, 0].set(xlabel="x [m]", ylabel="y [m]", title="path")
        ax[0, 0].set_aspect("equal", adjustable="datalim")
        ax[0, 0].legend(loc="best")
        ax[0, 1].plot(c["t"], 1e3 * c["e_x"], label="e_x [mm]")
        ax[0, 1].plot(c["t"], 1e3 * c["e_y"], label="e_y [mm]")
        ax[0, 1].plot(c["t"], 1e3 * c["e_theta"], label="e_theta [mrad]")
        ax[0, 1].set(xlabel="t [s]", title="tracking error")
        ax[0, 1].legend(loc="best")
        for i in (1, 2, 3):
            ax[1, 0].plot(c["t"], c[f"u{i}"], lw=0.8, label=f"u{i}")
        ax[1, 0].set(xlabel="t [s]", ylabel="V", title="wheel voltages")
        ax[1, 0].legend(loc="best")
        ax[1, 1].plot(c["t"], c["lyapunov"])
        ax[1, 1].set(xlabel="t [s]", ylabel="J", title="V of eq. (12)")
        fig.suptitle(self.scenario.name)
        if path is not None:
            fig.savefig(os.fspath(path))
        return fig


def _result(t: Tuple[Any, Dict[str, np.ndarray], str, Any], scenario: Scenario) -> Result:
    native, columns, metrics_json, _failure = t
    return Result(native, columns, metrics_json, scenario)


def run(scenario: Union[Scenario, PathLike], *, partial_ok: bool = False) -> Result:
    """Simulates a scenario (the GIL is released meanwhile) and returns its :class:`Result`.

    A run that stops early (a diverging loop, a tracking error past the simulator's
    limits) raises :class:`RunError` with the command line's message; its ``result``
    attribute holds the partial result. With ``partial_ok`` the partial result is returned
    instead (``result.complete`` is False).
    """
    s = _scenario(scenario)
    t = _native.run(s._native)
    result = _result(t, s)
    failure = t[3]
    if failure is not None and not partial_ok:
        err = RunError(failure[1])
        err.result = result  # type: ignore[attr-defined]
        raise err
    return result


def model(scenario: Union[Scenario, PathLike]) -> Dict[str, Any]:
    """The derived model and the closed loop, as ``omnipbc model --json`` prints them.

    Keys: ``beta0``, ``beta1``, ``beta2`` (eq. 5's constants), ``M``, ``D`` (diagonals),
    ``B_inv`` (``B(0)^-1``, 3x3 nested lists), ``l0_m``, ``c_coefficient``, ``det_b``,
    ``controller``, ``kp``, ``kd``, ``closed_loop_equation`` (or ``no_linear_equivalent``),
    ``poles`` per axis (``slow``, ``fast`` as ``[re, im]``, ``damping_ratio``,
    ``natural_frequency_rad_s``), ``settling_time_s``, ``sample_time_s``,
    ``sampled_spectral_radius``.
    """
    return json.loads(_native.model(_scenario(scenario)._native))


class Comparison:
    """One scenario under several controllers: ``rows`` (``comparison.csv``'s rows as
    dicts: controller, window, errors, peak voltage, effort, ripple) and ``runs`` (each
    kind's :class:`Result`)."""

    def __init__(self, rows: List[Dict[str, Any]], runs: Dict[str, Result]) -> None:
        """Built by :func:`compare`."""
        #: ``comparison.csv``'s rows, in its order.
        self.rows = rows
        #: Each kind's run.
        self.runs = runs

    def to_pandas(self) -> "Any":
        """The rows as a ``pandas.DataFrame`` (needs pandas)."""
        return _need("pandas", "Comparison.to_pandas").DataFrame(self.rows)

    def __repr__(self) -> str:
        return f"<omnipbc.Comparison of {', '.join(self.runs)}: {len(self.rows)} rows>"


def compare(
    scenario: Union[Scenario, PathLike], controllers: Optional[Sequence[str]] = None
) -> Comparison:
    """Runs the scenario under each kind in ``controllers`` (default: those
    ``omnipbc compare`` compares), with gains from ``[compare.<kind>]`` tables or the
    matched defaults, as the command line does (docs/comparison.md). Runs in parallel, the
    GIL released."""
    s = _scenario(scenario)
    kinds = list(controllers) if controllers is not None else None
    if kinds is None:
        kinds = _native.default_controllers()
    if isinstance(kinds, str):
        raise TypeError("controllers: found a string, expected a list of kinds")
    runs, rows_json = _native.compare(s._native, kinds)
    results = {}
    for t in runs:
        r = _result(t, s)
        results[r.metrics["controller"]] = r
    return Comparison(json.loads(rows_json), results)


_BOOL_COLUMNS = ("complete", "eq12_identity_holds", "passivity_inequality_holds")


class SweepResult(_Columns):
    """A sweep's rows (those of ``omnipbc sweep``'s ``results.csv``) as NumPy columns.

    ``run`` (int64), ``seed`` (uint64), the swept keys, the metrics and per metrics window
    ``w{j}_...`` (float64; an empty CSV field is NaN); ``complete`` (bool),
    ``eq12_identity_holds`` and ``passivity_inequality_holds`` (bool, or object arrays with
    None where a law has no such check). ``rows`` holds the CSV lines themselves.
    """

    def __init__(self, header: List[str], rows: List[str]) -> None:
        """Built by :func:`sweep` and :func:`omnipbc.dask.sweep`."""
        #: The CSV header's names.
        self.header = list(header)
        #: The CSV rows, in run order.
        self.rows = list(rows)
        fields = [r.split(",") for r in self.rows]
        for k, f in enumerate(fields):
            if len(f) != len(self.header):
                raise InternalError(
                    f"sweep row {k}: found {len(f)} fields, expected {len(self.header)}"
                )
        cols: Dict[str, np.ndarray] = {}
        for j, name in enumerate(self.header):
            raw = [f[j] for f in fields]
            if name == "run":
                cols[name] = np.array([int(x) for x in raw], dtype=np.int64)
            elif name == "seed":
                cols[name] = np.array([int(x) for x in raw], dtype=np.uint64)
            elif name in _BOOL_COLUMNS:
                vals = [None if x == "" else x == "true" for x in raw]
                if any(v is None for v in vals):
                    cols[name] = np.array(vals, dtype=object)
                else:
                    cols[name] = np.array(vals, dtype=bool)
            else:
                cols[name] = np.array(
                    [math.nan if x == "" else float(x) for x in raw], dtype=np.float64
                )
        self._columns = cols

    @property
    def runs(self) -> int:
        """The number of runs (rows)."""
        return len(self.rows)

    def to_csv(self) -> str:
        """The rows as ``results.csv`` holds them (header and rows)."""
        return "\n".join([",".join(self.header), *self.rows]) + "\n"

    def __repr__(self) -> str:
        return f"<omnipbc.SweepResult: {len(self.rows)} runs, {len(self.header)} columns>"


GridAxes = Mapping[str, Tuple[float, float, int]]
SampledAxes = Mapping[str, Tuple[float, float]]


def _prepare(
    scenario: Union[Scenario, PathLike],
    set: Optional[GridAxes],
    sample: Optional[SampledAxes],
    runs: Optional[int],
    seed: int,
    seed_key: Optional[str],
) -> Tuple[str, List[str], int]:
    """Checks a sweep and validates every run's scenario: ``(spec_json, header, runs)``."""
    s = _scenario(scenario)
    if set and sample:
        raise ValueError("found both set and sample, expected one kind of sweep")
    if not set and not sample:
        raise ValueError("found neither set nor sample, expected at least one swept key")
    if sample and runs is None:
        raise ValueError("sample: found no runs=N, expected the number of Latin-hypercube runs")
    if set and runs is not None:
        raise ValueError(
            "runs: found it with set, expected runs only with sample (a grid has N1 x N2 x .. runs)"
        )
    grid = []
    for key, axis in (set or {}).items():
        if len(axis) != 3:
            raise ValueError(f"set: {key}: found {axis!r}, expected (lo, hi, points)")
        lo, hi, n = axis
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"set: {key}: found {n!r} points, expected a whole number >= 1")
        grid.append((str(key), float(lo), float(hi), int(n)))
    sampled = []
    for key, axis in (sample or {}).items():
        if len(axis) != 2:
            raise ValueError(f"sample: {key}: found {axis!r}, expected (lo, hi)")
        lo, hi = axis
        sampled.append((str(key), float(lo), float(hi)))
    if runs is not None and (isinstance(runs, bool) or int(runs) != runs or runs < 1):
        raise ValueError(f"runs: found {runs!r}, expected a whole number >= 1")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**64:
        raise ValueError(f"seed: found {seed!r}, expected a whole number 0 <= seed < 2^64")
    return _native.sweep_spec(
        s._native, grid, sampled, None if runs is None else int(runs), seed, seed_key
    )


def sweep(
    scenario: Union[Scenario, PathLike],
    set: Optional[GridAxes] = None,
    sample: Optional[SampledAxes] = None,
    runs: Optional[int] = None,
    seed: int = 1,
    seed_key: Optional[str] = None,
    threads: Optional[int] = None,
) -> SweepResult:
    """Runs a sweep on this machine and returns its rows (those of ``omnipbc sweep``).

    A grid: ``set={"controller.kp[0]": (5.0, 40.0, 8)}`` (``--set KEY=A..B:N``; several keys
    make the product grid, the first varying slowest). A Latin hypercube:
    ``sample={"plant.true.mass": (30.0, 36.0)}, runs=200`` (``--sample``, ``--runs``).
    ``seed`` and ``seed_key`` as ``--seed`` and ``--seed-key``. Every run's scenario is
    validated before any runs (a bad key raises :class:`ScenarioError`). The runs go to
    ``threads`` worker threads (default: all cores, or ``RAYON_NUM_THREADS``), with the GIL
    released.
    """
    spec_json, header, total = _prepare(scenario, set, sample, runs, seed, seed_key)
    rows = _native.sweep_rows(spec_json, 0, total, threads)
    return SweepResult(header, rows)
