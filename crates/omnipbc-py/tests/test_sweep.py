"""Sweeps: rows equal to `omnipbc sweep`'s results.csv; with_values equals a sweep's run;
the GIL is released while a sweep runs."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import omnipbc
from conftest import read_csv, run_cli, same_bits, short_text

WHOLE_RUN = [
    "max_translation_error_m",
    "rms_translation_error_m",
    "max_heading_error_rad",
    "rms_heading_error_rad",
    "final_translation_error_m",
    "final_heading_error_rad",
    "max_abs_voltage_v",
]


@pytest.fixture
def base(tmp_path):
    f = tmp_path / "base.toml"
    f.write_text(short_text())
    return f


def test_grid_rows_equal_the_cli_and_with_values_runs(cli, tmp_path, base):
    out = tmp_path / "sweep"
    run_cli(cli, "sweep", base, "--set", "controller.kp[0]=10..30:3",
            "--set", "plant.true.mass=30..36:2", "--out", out, "--no-plots")
    s = omnipbc.Scenario.load(base)
    sw = omnipbc.sweep(s, set={"controller.kp[0]": (10, 30, 3), "plant.true.mass": (30, 36, 2)})
    cli_lines = (out / "results.csv").read_text().splitlines()
    assert sw.to_csv().splitlines() == cli_lines
    header, rows = read_csv(out / "results.csv")
    assert sw.header == header and len(rows) == 6 == sw.runs
    assert list(sw["run"]) == list(range(6))
    for k, row in enumerate(rows):
        values = {"controller.kp[0]": float(row[2]), "plant.true.mass": float(row[3])}
        r = omnipbc.run(s.with_values(values))
        for name in WHOLE_RUN:
            j = header.index(name)
            assert same_bits(np.array([r.metrics[name]]), np.array([float(row[j])])), name
            assert sw[name][k] == float(row[j])
        assert sw["complete"][k] == (row[header.index("complete")] == "true") == r.complete
    # The grid's values as --set spaces them: the first key slowest.
    assert list(sw["controller.kp[0]"]) == [10, 10, 20, 20, 30, 30]
    assert list(sw["plant.true.mass"]) == [30, 36] * 3


def test_latin_hypercube_rows_equal_the_cli(cli, tmp_path, base):
    out = tmp_path / "lhs"
    run_cli(cli, "sweep", base, "--sample", "plant.true.mass=30..36", "--sample",
            "controller.kp[2]=10..30", "--runs", "5", "--seed", "7", "--out", out,
            "--no-plots", "--threads", "2")
    sw = omnipbc.sweep(base, sample={"plant.true.mass": (30, 36), "controller.kp[2]": (10, 30)},
                       runs=5, seed=7, threads=1)
    assert sw.to_csv() == (out / "results.csv").read_text()
    assert sw["seed"].dtype == np.uint64 and sw["complete"].dtype == bool
    # One point per fifth of each interval (a Latin hypercube).
    strata = np.floor((sw["plant.true.mass"] - 30) / 6 * 5).astype(int)
    assert sorted(strata) == [0, 1, 2, 3, 4]


def test_to_pandas_has_every_column(base):
    pd = pytest.importorskip("pandas")
    sw = omnipbc.sweep(base, set={"controller.kp[0]": (10, 30, 2)})
    df = sw.to_pandas()
    assert list(df.columns) == sw.header and len(df) == 2


def spin_while(call) -> "tuple[float, float]":
    """Runs `call` in another thread while this one spins; returns the call's duration and
    the longest time this thread went without running a Python line meanwhile."""
    done = threading.Event()
    took = []

    def work():
        t0 = time.perf_counter()
        call()
        took.append(time.perf_counter() - t0)
        done.set()

    t = threading.Thread(target=work)
    last = time.perf_counter()
    longest = 0.0
    t.start()
    while not done.is_set():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    t.join()
    return took[0], longest


def test_the_gil_is_released_while_a_sweep_runs(tmp_path):
    """While the sweep's Rust code runs in another thread, this thread keeps running Python:
    held, the GIL would stop it for the whole call (the sort below shows it does)."""
    f = tmp_path / "s.toml"
    f.write_text(short_text(duration=10.0))
    # The sweep is made longer until it lasts long enough for the check to mean something;
    # its length is not a test of speed.
    runs = 40
    while True:
        spec, header, total = omnipbc._prepare(
            f, {"controller.kp[0]": (10, 30, runs)}, None, None, 1, None)
        took, longest = spin_while(lambda: omnipbc._native.sweep_rows(spec, 0, total, 1))
        if took > 0.2 or runs >= 40 * 4**4:
            break
        runs *= 4
    assert took > 0.2, (runs, took)
    assert longest < 0.5 * took, (longest, took)
    # The check itself: a C call that holds the GIL (sorting a long list) stops the loop.
    data = np.random.default_rng(1).random(2_000_000).tolist()
    took, longest = spin_while(lambda: sorted(data))
    assert longest > 0.5 * took, (longest, took)
