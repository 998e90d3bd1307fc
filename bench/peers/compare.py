"""omnipbc side by side with its Python peers: times both and checks they computed the same thing.

Run as `bench/peers/run.sh [--quick] [--repeat N] [--json FILE]` (README.md beside this file).
For each scenario it

- times omnipbc as a sweep of identical runs on one thread without plots (wall time divided
  by the number of runs; median over `--repeat` sweeps) and as one whole `omnipbc run ...
  --no-plots` process (median over `--process-runs`);
- times each peer in this process (time.perf_counter; median over `--repeat`), each repeat
  right after one of omnipbc's sweeps, so that both sides of a ratio share the machine's state;
- compares the peer's metrics with omnipbc's metrics.json: every contract metric at the top
  level and in every window, with a tolerance per peer; for the switched plant also the number
  of contact switches, the switches per wheel and their instants.

The ratios are reported (and whether they meet the claimed factor) but never asserted: speed
is not a pass/fail criterion. The exit status is 1 when a metric disagrees (or omnipbc or a
peer fails), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import scenario as scn  # noqa: E402

# The contract's metrics (docs/scenario.md), compared at the top level and in every window.
CONTRACT_KEYS = (
    "max_translation_error_m",
    "rms_translation_error_m",
    "max_heading_error_rad",
    "rms_heading_error_rad",
    "final_translation_error_m",
    "final_heading_error_rad",
    "max_abs_voltage_v",
)
HEADLINE_KEYS = ("max_translation_error_m", "max_heading_error_rad")
# Metrics smaller than this (m, rad, V) are left out of the reported worst relative difference.
SIGNIFICANT = 1e-6


@dataclass(frozen=True)
class Tolerance:
    """A metric agrees when |peer - omnipbc| <= rel max(|peer|, |omnipbc|) + abs_ (SI units).

    `switch_time_s` bounds the difference of each located contact switch instant.
    """

    rel: float
    abs_: float
    switch_time_s: float = 0.0
    why: str = ""


# Same method and step as omnipbc (RK4 at plant.step): only round-off separates the two.
SAME_METHOD = Tolerance(
    rel=1e-9,
    abs_=1e-12,
    why="the same RK4 at the same step: round-off only (measured: 9.1e-12 relative at most)",
)
# An accurate reference against omnipbc's RK4 at 1 ms: omnipbc's truncation error dominates.
ACCURATE = Tolerance(
    rel=1e-6,
    abs_=1e-11,
    switch_time_s=1e-8,
    why=(
        "DOP853 at rtol 1e-10 is within 1.5e-10 of itself at rtol 1e-13; omnipbc's RK4 at 1 ms "
        "is 4.8e-9 (nominal) and 4.2e-9 (switched) from it and converges to it at fourth order "
        "(bench/peers/tolerance.py), so 1e-6 leaves a margin of 200 over the largest difference"
    ),
)


@dataclass
class Peer:
    """One peer of a scenario: its name, what it is, how to run it and its claimed factor."""

    name: str
    method: str
    module: str
    tolerance: Tolerance
    claim: float  # omnipbc is claimed to be at least this many times faster


@dataclass
class Case:
    """A scenario file and its peers."""

    file: str
    peers: list[Peer] = field(default_factory=list)


CASES = (
    Case(
        "scenarios/paper-circle-nominal.toml",
        [
            Peer(
                "plain-python-rk4",
                "eq. (5), RK4 at plant.step (1 ms), floats and math only",
                "nominal_rk4",
                SAME_METHOD,
                100.0,
            ),
            Peer(
                "scipy-dop853",
                "eq. (5), solve_ivp DOP853 per sample, rtol 1e-10, atol 1e-12",
                "nominal_scipy",
                ACCURATE,
                300.0,
            ),
        ],
    ),
    Case(
        "scenarios/paper-circle.toml",
        [
            Peer(
                "scipy-dop853-events",
                "per-wheel switched plant, DOP853 with terminal events, rtol 1e-10, atol 1e-12",
                "switched_scipy",
                ACCURATE,
                300.0,
            ),
        ],
    ),
)


def relative_difference(a: float, b: float) -> float:
    """|a - b| / max(|a|, |b|), 0 when both are 0."""
    scale = max(abs(a), abs(b))
    return 0.0 if scale == 0.0 else abs(a - b) / scale


def compare_metrics(reference: dict, peer: dict, tol: Tolerance) -> dict:
    """Compares a peer's metrics with omnipbc's metrics.json; returns the rows and `agree`.

    Every contract key at the top level and in every window (`samples` must be equal); with
    contact switches, their number, the count per wheel and each instant.
    """
    rows = []
    problems = []

    def number(where: str, key: str, ref: float, got: float):
        diff = abs(got - ref)
        ok = diff <= tol.rel * max(abs(ref), abs(got)) + tol.abs_
        rows.append(
            {
                "metric": f"{where}{key}",
                "omnipbc": ref,
                "peer": got,
                "rel_diff": relative_difference(ref, got),
                "abs_diff": diff,
                "agree": ok,
            }
        )
        if not ok:
            problems.append(f"{where}{key}: omnipbc {ref!r}, peer {got!r}")

    def exact(where: str, key: str, ref, got):
        ok = ref == got
        rows.append({"metric": f"{where}{key}", "omnipbc": ref, "peer": got, "agree": ok})
        if not ok:
            problems.append(f"{where}{key}: omnipbc {ref!r}, peer {got!r}")

    blocks = [("", reference, peer)]
    ref_windows = reference.get("windows", [])
    peer_windows = peer.get("windows", [])
    exact("", "windows", len(ref_windows), len(peer_windows))
    for j, (rw, pw) in enumerate(zip(ref_windows, peer_windows)):
        blocks.append((f"windows[{j}].", rw, pw))
    for where, ref, got in blocks:
        exact(where, "samples", ref["samples"], got["samples"])
        for key in CONTRACT_KEYS:
            number(where, key, ref[key], got[key])

    if "contact" in peer or "contact" in reference:
        exact(
            "", "contact_switches", reference.get("contact_switches"), peer.get("contact_switches")
        )
        ref_c = reference.get("contact") or {}
        got_c = peer.get("contact") or {}
        exact("contact.", "switch_count", ref_c.get("switch_count"), got_c.get("switch_count"))
        worst = 0.0
        for rt, pt in zip(ref_c.get("switch_times_s", []), got_c.get("switch_times_s", [])):
            for a, b in zip(rt, pt):
                worst = max(worst, abs(a - b))
        ok = worst <= tol.switch_time_s
        rows.append(
            {
                "metric": "contact.switch_times_s",
                "omnipbc": None,
                "peer": None,
                "abs_diff": worst,
                "agree": ok,
            }
        )
        if not ok:
            problems.append(f"contact.switch_times_s: instants differ by up to {worst} s")

    return {"agree": not problems, "problems": problems, "rows": rows}


def worst_relative_difference(rows: list[dict], floor: float = SIGNIFICANT) -> float:
    """The largest relative difference among the metrics of size `floor` or more.

    Smaller metrics are round-off values (the heading error while the heading is held is
    1e-17 rad): their relative difference means nothing, and the tolerance's absolute part
    judges them.
    """
    diffs = [
        r["rel_diff"]
        for r in rows
        if "rel_diff" in r and max(abs(r["omnipbc"]), abs(r["peer"])) >= floor
    ]
    return max(diffs, default=0.0)


def meets_claim(ratio: float, claim: float) -> bool:
    """Whether a measured ratio (peer time / omnipbc time) reaches the claimed factor."""
    return math.isfinite(ratio) and ratio >= claim


# Equal accuracy (the performance issue's definition): the timed run's headline metrics within
# 1e-6 relative of the same run at a step ten times finer.
EQUAL_ACCURACY_REL = 1e-6
# Candidate steps for the timed runs (held-gauss, then RK4): sample_time / n, coarsest first,
# so that every sample instant stays a step boundary.
STEP_DIVISORS = (1, 2, 4, 5, 10)


def with_step(
    text: str, step: float, file: str = "scenario", integrator: str | None = None
) -> str:
    """The scenario text with its `[plant]` table's `step = ...` line set to `step`, and with
    `integrator` its `integrator = ...` line set to that method (added after the step line
    when the table has none).

    Raises ValueError when the `[plant]` table has no such step line (a dopri5 scenario, or a
    step written another way), or more than one integrator line, naming the file.
    """
    lines = text.splitlines(keepends=True)
    table = None
    steps, methods = [], []
    for i, line in enumerate(lines):
        bare = line.split("#", 1)[0].strip()
        key = bare.split("=", 1)[0].strip() if "=" in bare else None
        if bare.startswith("["):
            table = bare.strip("[] ")
        elif table == "plant" and key == "step":
            lines[i] = f"step = {step!r}\n"
            steps.append(i)
        elif table == "plant" and key == "integrator":
            methods.append(i)
    if len(steps) != 1:
        raise ValueError(f"{file}: found {len(steps)} `step = ...` lines in [plant], expected 1")
    if integrator is not None:
        if len(methods) > 1:
            raise ValueError(f"{file}: found {len(methods)} `integrator = ...` lines in [plant]")
        line = f"integrator = {json.dumps(integrator)}\n"
        if methods:
            lines[methods[0]] = line
        else:
            lines.insert(steps[0] + 1, line)
    return "".join(lines)


def headline_differences(a: dict, b: dict) -> dict:
    """The relative differences of the headline metrics (top level) of two metrics.json."""
    return {k: relative_difference(a[k], b[k]) for k in HEADLINE_KEYS}


def step_candidates(sc: scn.Scenario) -> list[tuple[str, float]]:
    """The (integrator, step) pairs choose_step tries, cheapest first: on the nominal plant
    `held-gauss` (one closed-form-heading step per held voltage, omnipbc's method for sampled
    control) at sample_time / n, then RK4 at sample_time / n no finer than the file's step."""
    held = [("held-gauss", sc.sample_time / n) for n in STEP_DIVISORS]
    rk4 = [
        ("rk4", sc.sample_time / n)
        for n in STEP_DIVISORS
        if sc.sample_time / n >= sc.step * (1.0 - 1e-9)
    ]
    return (held if sc.model == "nominal" else []) + rk4


def choose_step(binary: str, file: str, sc: scn.Scenario, work: Path) -> dict:
    """The cheapest integrator and step (step_candidates) at equal accuracy.

    For each candidate in turn, `omnipbc run` at the step h and at h / 10 with that
    integrator; the first whose headline metrics agree with those at h / 10 within
    EQUAL_ACCURACY_REL is chosen. The file as it is is the fallback (then `equal_accuracy` is
    false). Returns the chosen integrator and step, its scenario file, its metrics, and every
    candidate tried with its differences.
    """
    text = Path(file).read_text()
    tried = []

    def metrics_at(method: str, step: float, tag: str) -> tuple[Path, dict]:
        path = work / f"{sc.name}-step-{tag}.toml"
        path.write_text(with_step(text, step, file, method))
        out = work / f"{sc.name}-step-{tag}-out"
        _timed_process([binary, "run", str(path), "--no-plots", "--out", str(out)])
        return path, json.loads((out / "metrics.json").read_text())

    for i, (method, h) in enumerate(step_candidates(sc)):
        try:
            path, coarse = metrics_at(method, h, f"{i}")
        except RuntimeError as err:
            # A binary from before held-gauss refuses the key (exit 2): time it with RK4.
            if method == "rk4" or "plant.integrator" not in str(err):
                raise
            tried.append({"integrator": method, "step_s": h, "ok": False, "refused": str(err)})
            continue
        _, fine = metrics_at(method, h / 10.0, f"{i}-fine")
        diffs = headline_differences(coarse, fine)
        ok = all(d <= EQUAL_ACCURACY_REL for d in diffs.values())
        tried.append(
            {
                "integrator": method,
                "step_s": h,
                "fine_step_s": h / 10.0,
                "rel_diff": diffs,
                "ok": ok,
            }
        )
        if ok:
            return {
                "integrator": method,
                "step_s": h,
                "file": str(path),
                "metrics": coarse,
                "equal_accuracy": True,
                "tried": tried,
            }
    return {
        "integrator": sc.integrator,
        "step_s": sc.step,
        "file": file,
        "metrics": None,
        "equal_accuracy": False,
        "tried": tried,
    }


def _timed_process(cmd: list[str]) -> tuple[float, float]:
    """Runs cmd; returns (wall s, CPU s of the child: user + system). Raises on failure."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"`{' '.join(cmd)}` exited {proc.returncode}:\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def time_omnipbc(
    binary: str,
    file: str,
    sc: scn.Scenario,
    args,
    work: Path,
    timed: dict | None = None,
    between=None,
) -> dict:
    """Times `omnipbc sweep` (identical runs, one thread, no plots) and `omnipbc run`.

    The sweep runs `timed["file"]` (the scenario at the step chosen for equal accuracy, see
    choose_step), or `file` itself without `timed`; `omnipbc run` always runs `file` as it
    is. `between(i)`, if given, runs after the i-th sweep: the peers' i-th repeat, so that
    both sides of a ratio see the machine as it was at the same time (a shared machine's
    speed drifts over minutes). Returns the timings and the metrics.json of that run. The
    sweep's rows must all equal the metrics of its scenario (the runs are identical), else
    RuntimeError.
    """
    sweep_file = timed["file"] if timed and timed["equal_accuracy"] else file
    kp0 = sc.kp[0]
    sweep_walls, sweep_cpus = [], []
    for i in range(args.repeat):
        out = work / f"{sc.name}-sweep-{i}"
        wall, cpu = _timed_process(
            [
                binary,
                "sweep",
                sweep_file,
                "--set",
                f"controller.kp[0]={kp0!r}..{kp0!r}:{args.sweep_runs}",
                "--threads",
                "1",
                "--no-plots",
                "--out",
                str(out),
            ]
        )
        sweep_walls.append(wall / args.sweep_runs)
        sweep_cpus.append(cpu / args.sweep_runs)
        if between is not None:
            between(i)
    run_walls, run_cpus = [], []
    for i in range(args.process_runs):
        out = work / f"{sc.name}-run-{i}"
        wall, cpu = _timed_process([binary, "run", file, "--no-plots", "--out", str(out)])
        run_walls.append(wall)
        run_cpus.append(cpu)
    metrics = json.loads((work / f"{sc.name}-run-0" / "metrics.json").read_text())
    swept = timed["metrics"] if sweep_file != file else metrics
    results = (work / f"{sc.name}-sweep-0" / "results.csv").read_text().splitlines()
    header = results[0].split(",")
    col = header.index("max_translation_error_m")
    values = {float(line.split(",")[col]) for line in results[1:]}
    if len(results) - 1 != args.sweep_runs or values != {swept["max_translation_error_m"]}:
        raise RuntimeError(
            f"{sweep_file}: the sweep's {len(results) - 1} rows do not all hold the run's "
            f"max_translation_error_m {swept['max_translation_error_m']!r}: {sorted(values)}"
        )
    return {
        "sweep_step_s": timed["step_s"] if sweep_file != file else sc.step,
        "sweep_integrator": timed["integrator"] if sweep_file != file else sc.integrator,
        "sweep_metrics": swept,
        "sweep_runs": args.sweep_runs,
        "sweep_per_run_s": statistics.median(sweep_walls),
        "sweep_per_run_all_s": sweep_walls,
        "sweep_per_run_cpu_s": statistics.median(sweep_cpus),
        "run_process_s": statistics.median(run_walls),
        "run_process_all_s": run_walls,
        "run_process_cpu_s": statistics.median(run_cpus),
        "metrics": metrics,
    }


class PeerError(Exception):
    """A peer failed (or refused the scenario) while it was being timed."""

    def __init__(self, peer: Peer, err: Exception):
        super().__init__(str(err))
        self.peer = peer


class PeerTimes:
    """The repeats of one peer in this process: wall and CPU times, and its metrics."""

    def __init__(self, peer: Peer, sc: scn.Scenario):
        self.peer, self.sc = peer, sc
        self.module = __import__(peer.module)
        self.walls, self.cpus, self.result = [], [], None

    def once(self) -> None:
        """One timed run of the peer; PeerError if it fails."""
        try:
            c0, w0 = time.process_time(), time.perf_counter()
            self.result = self.module.run(self.sc)
            self.walls.append(time.perf_counter() - w0)
            self.cpus.append(time.process_time() - c0)
        except (scn.ScenarioError, RuntimeError) as err:
            raise PeerError(self.peer, err) from err

    def summary(self) -> dict:
        """Median wall and CPU time of the repeats, every wall time, and the metrics."""
        return {
            "time_s": statistics.median(self.walls),
            "time_all_s": self.walls,
            "cpu_s": statistics.median(self.cpus),
            "metrics": self.result,
        }


def versions() -> dict:
    """Python, NumPy and SciPy versions of this run."""
    out = {"python": platform.python_version()}
    for name in ("numpy", "scipy"):
        try:
            out[name] = __import__(name).__version__
        except ImportError:
            out[name] = None
    return out


def _fmt_time(s: float) -> str:
    return f"{s * 1e3:.2f} ms" if s < 1.0 else f"{s:.3f} s"


def table(report: dict) -> str:
    """The report as a Markdown table (one row per peer)."""
    lines = [
        "| scenario | peer | omnipbc step timed (rel. diff to step / 10) | omnipbc per run "
        "(sweep) | omnipbc `run` process | peer | ratio (CPU ratio; median of the repeats' "
        "own ratios) | claim | rel. diff "
        "max_translation / max_heading: at the file's step; at the timed step | worst rel. diff "
        "(metrics >= 1e-6) | agree |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for case in report["cases"]:
        o = case["omnipbc"]
        choice = case.get("step_choice")
        step = f"{o['sweep_integrator']} {o['sweep_step_s'] * 1e3:g} ms"
        if choice and choice["tried"] and "rel_diff" in choice["tried"][-1]:
            last = choice["tried"][-1]
            d = last["rel_diff"]
            step += f" ({d[HEADLINE_KEYS[0]]:.1e} / {d[HEADLINE_KEYS[1]]:.1e})"
        for p in case["peers"]:
            rel = {r["metric"]: r.get("rel_diff") for r in p["agreement"]["rows"]}
            timed = p["timed_step_rel_diff"]
            worst = worst_relative_difference(p["agreement"]["rows"])
            claim = f">= {p['claim']:g}x ({'met' if p['meets_claim'] else 'NOT met'})"
            lines.append(
                f"| {case['scenario']} | {p['peer']} | {step} | {_fmt_time(o['sweep_per_run_s'])} | "
                f"{_fmt_time(o['run_process_s'])} | {_fmt_time(p['time_s'])} | "
                f"{p['ratio']:.0f}x ({p['cpu_ratio']:.0f}x; "
                f"{statistics.median(p['paired_ratios']):.0f}x) | {claim} | "
                f"{rel[HEADLINE_KEYS[0]]:.1e} / {rel[HEADLINE_KEYS[1]]:.1e}; "
                f"{timed[HEADLINE_KEYS[0]]:.1e} / {timed[HEADLINE_KEYS[1]]:.1e} | {worst:.1e} | "
                f"{'yes' if p['agreement']['agree'] else 'NO'} |"
            )
    return "\n".join(lines)


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--omnipbc", required=True, help="the omnipbc binary to time")
    ap.add_argument("--repeat", type=int, default=3, help="sweeps and peer runs; median (3)")
    ap.add_argument("--sweep-runs", type=int, default=40, help="identical runs per sweep (40)")
    ap.add_argument(
        "--process-runs", type=int, default=5, help="whole `omnipbc run` processes; median (5)"
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="CI: 1 repeat, 4 sweep runs, 1 process run (still checks agreement)",
    )
    ap.add_argument("--json", metavar="FILE", help="also write the report as JSON to FILE")
    ap.add_argument(
        "--step",
        choices=("auto", "file"),
        default="auto",
        help="the integrator and step of the timed sweeps: auto, the cheapest of held-gauss "
        "(nominal plant) and RK4 at the coarsest sample_time / n at equal accuracy (headline "
        "metrics within 1e-6 of a ten times finer step); file, the scenario's own (auto)",
    )
    ap.add_argument(
        "--scenario",
        action="append",
        metavar="NAME",
        help="only this scenario (file stem, e.g. paper-circle); repeatable",
    )
    args = ap.parse_args(argv)
    if args.quick:
        args.repeat, args.sweep_runs, args.process_runs = 1, 4, 1
    for key in ("repeat", "sweep_runs", "process_runs"):
        if getattr(args, key) < 1:
            ap.error(f"--{key.replace('_', '-')} must be at least 1, found {getattr(args, key)}")
    return args


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    if not os.access(args.omnipbc, os.X_OK):
        print(f"compare.py: --omnipbc {args.omnipbc}: not an executable file", file=sys.stderr)
        return 2
    cases = [c for c in CASES if not args.scenario or Path(c.file).stem in args.scenario]
    if args.scenario and len(cases) != len(set(args.scenario)):
        known = ", ".join(Path(c.file).stem for c in CASES)
        print(f"compare.py: --scenario {args.scenario}: expected some of {known}", file=sys.stderr)
        return 2
    report = {
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_before": list(os.getloadavg()),
        "versions": versions(),
        "omnipbc": args.omnipbc,
        "repeat": args.repeat,
        "cases": [],
    }
    with tempfile.TemporaryDirectory(prefix="omnipbc-peers-") as tmp:
        for case in cases:
            file = str(ROOT / case.file)
            try:
                sc = scn.load(file)
            except scn.ScenarioError as err:
                print(f"compare.py: {err}", file=sys.stderr)
                return 2
            print(f"== {case.file}: omnipbc and {len(case.peers)} peer(s)", file=sys.stderr)
            peer_times = [PeerTimes(peer, sc) for peer in case.peers]

            def between(_i: int, peer_times=peer_times) -> None:
                for pt in peer_times:
                    pt.once()

            try:
                timed = None
                if args.step == "auto":
                    timed = choose_step(args.omnipbc, file, sc, Path(tmp))
                o = time_omnipbc(args.omnipbc, file, sc, args, Path(tmp), timed, between)
            except PeerError as err:
                print(f"compare.py: {err.peer.name} on {case.file}: {err}", file=sys.stderr)
                return 1
            except (RuntimeError, OSError, ValueError, KeyError) as err:
                print(f"compare.py: omnipbc on {case.file}: {err}", file=sys.stderr)
                return 1
            entry = {
                "scenario": sc.name,
                "file": case.file,
                "omnipbc": o,
                "step_choice": timed,
                "peers": [],
            }
            for peer, pt in zip(case.peers, peer_times):
                p = pt.summary()
                agreement = compare_metrics(o["metrics"], p["metrics"], peer.tolerance)
                # Equal accuracy of the timed runs: against an accurate peer, the headline
                # metrics of the swept scenario (its chosen step) within EQUAL_ACCURACY_REL.
                timed_diff = headline_differences(o["sweep_metrics"], p["metrics"])
                if peer.tolerance is ACCURATE:
                    for key, d in timed_diff.items():
                        if d > EQUAL_ACCURACY_REL:
                            agreement["agree"] = False
                            agreement["problems"].append(
                                f"{key} at the timed step {o['sweep_step_s']!r} s: relative "
                                f"difference {d:.2e} > {EQUAL_ACCURACY_REL:g} (equal accuracy)"
                            )
                ratio = p["time_s"] / o["sweep_per_run_s"]
                entry["peers"].append(
                    {
                        "peer": peer.name,
                        "method": peer.method,
                        "time_s": p["time_s"],
                        "time_all_s": p["time_all_s"],
                        "cpu_s": p["cpu_s"],
                        "ratio": ratio,
                        # Each repeat's peer time over the sweep just before it.
                        "paired_ratios": [
                            a / b for a, b in zip(p["time_all_s"], o["sweep_per_run_all_s"])
                        ],
                        "cpu_ratio": p["cpu_s"] / o["sweep_per_run_cpu_s"],
                        "ratio_vs_process": p["time_s"] / o["run_process_s"],
                        "claim": peer.claim,
                        "meets_claim": meets_claim(ratio, peer.claim),
                        "tolerance": {
                            "rel": peer.tolerance.rel,
                            "abs": peer.tolerance.abs_,
                            "switch_time_s": peer.tolerance.switch_time_s,
                            "why": peer.tolerance.why,
                        },
                        "agreement": agreement,
                        "timed_step_rel_diff": timed_diff,
                        "worst_rel_diff": worst_relative_difference(agreement["rows"]),
                        "metrics": p["metrics"],
                    }
                )
            report["cases"].append(entry)
    report["load_average_after"] = list(os.getloadavg())
    report["agree"] = all(p["agreement"]["agree"] for c in report["cases"] for p in c["peers"])

    print(table(report))
    la0, la1 = report["load_average_before"], report["load_average_after"]
    print(
        f"\nload average (1, 5, 15 min): before {la0[0]:.2f} {la0[1]:.2f} {la0[2]:.2f}, "
        f"after {la1[0]:.2f} {la1[1]:.2f} {la1[2]:.2f}; {report['cpus']} CPUs; "
        f"repeat {args.repeat}, sweep of {args.sweep_runs} runs, {args.process_runs} process runs; "
        + ", ".join(f"{k} {v}" for k, v in report["versions"].items())
    )
    if args.json:
        # Written beside the target and renamed: the file is complete or absent.
        target = Path(args.json)
        partial = target.with_name(target.name + ".tmp-peers")
        partial.write_text(json.dumps(report, indent=2) + "\n")
        partial.replace(target)
    for case in report["cases"]:
        for p in case["peers"]:
            for problem in p["agreement"]["problems"]:
                print(f"DISAGREE {case['scenario']} {p['peer']}: {problem}", file=sys.stderr)
    if not report["agree"]:
        return 1
    print("metrics agree: every peer within its tolerance (bench/peers/README.md)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
