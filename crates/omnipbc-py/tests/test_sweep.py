"""Sweeps: rows equal to `omnipbc sweep`'s results.csv; with_values equals a sweep's run;
the GIL is released while a sweep runs."""

from __future__ import annotations

import threading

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


def test_the_gil_is_released_while_a_sweep_runs(base):
    """While the sweep runs in another thread, this thread keeps running Python: with the
    GIL held the loop below could not run until the sweep returned."""
    done = threading.Event()
    result = {}

    def work():
        result["sw"] = omnipbc.sweep(base, set={"controller.kp[0]": (10, 30, 8)}, threads=1)
        done.set()

    t = threading.Thread(target=work)
    ticks = 0
    t.start()
    while not done.is_set():
        ticks += 1
        done.wait(0.001)
    t.join()
    assert result["sw"].runs == 8
    assert ticks > 20, ticks
