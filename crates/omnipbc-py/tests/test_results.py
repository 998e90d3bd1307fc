"""Python results against the command line's files, to the last digit."""

from __future__ import annotations

import json
import math
import pathlib
import tomllib

import numpy as np
import pytest

import omnipbc
from conftest import SCENARIOS, read_csv, run_cli, same_bits, short_text

ALL = sorted(p.name for p in SCENARIOS.glob("*.toml"))


@pytest.mark.parametrize("name", ALL)
def test_every_column_and_metric_equals_the_cli_files(cli, tmp_path, name):
    src = SCENARIOS / name
    out = tmp_path / "out"
    run_cli(cli, "run", src, "--out", out, "--no-plots")
    r = omnipbc.run(omnipbc.Scenario.load(src))
    header, rows = read_csv(out / "timeseries.csv")
    assert header == list(omnipbc.COLUMNS) == list(r)
    assert len(rows) == len(r.t) > 100
    for j, col in enumerate(header):
        # The CSV holds each number's shortest round-trip form: parsing it gives the f64.
        parsed = np.array([float(row[j]) for row in rows])
        assert same_bits(r[col], parsed), col
    assert r.metrics == json.loads((out / "metrics.json").read_text(), parse_constant=str)
    # The text too, byte for byte; and save() writes the CLI's files.
    assert r.timeseries_csv() == (out / "timeseries.csv").read_text()
    mine = tmp_path / "mine"
    r.save(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["metrics.json", "timeseries.csv"]
    for f in ("metrics.json", "timeseries.csv"):
        assert (mine / f).read_bytes() == (out / f).read_bytes(), f


def test_columns_are_attributes_and_numpy_arrays():
    r = omnipbc.run(omnipbc.Scenario.from_toml(short_text()))
    assert isinstance(r.t, np.ndarray) and r.t.dtype == np.float64
    assert r.e_x is r["e_x"]
    assert r.t[0] == 0.0 and r.t[-1] == pytest.approx(1.0)
    # e = q - q_d, column by column (eq. 11's error), as the CSV defines it.
    assert np.array_equal(r.e_x, r.x - r.x_d)
    with pytest.raises(AttributeError):
        r.no_such_column
    assert r.complete and r.failure is None


def test_to_pandas_has_every_column():
    pd = pytest.importorskip("pandas")
    r = omnipbc.run(omnipbc.Scenario.from_toml(short_text()))
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == list(omnipbc.COLUMNS)
    assert same_bits(df["u1"].to_numpy(), r.u1)


def test_to_polars_has_every_column():
    pl = pytest.importorskip("polars")
    r = omnipbc.run(omnipbc.Scenario.from_toml(short_text()))
    df = r.to_polars()
    assert df.columns == list(omnipbc.COLUMNS)
    assert same_bits(df["u1"].to_numpy(), r.u1)


def test_plot_draws_the_run(tmp_path):
    pytest.importorskip("matplotlib")
    r = omnipbc.run(omnipbc.Scenario.from_toml(short_text()))
    fig = r.plot(tmp_path / "run.png")
    assert (tmp_path / "run.png").stat().st_size > 10_000
    line = fig.axes[1].get_lines()[0]
    assert same_bits(line.get_ydata(), 1e3 * r.e_x)


def test_from_dict_and_to_toml_give_the_same_run():
    text = short_text()
    a = omnipbc.run(omnipbc.Scenario.from_toml(text))
    b = omnipbc.run(omnipbc.Scenario.from_dict(tomllib.loads(text)))
    c = omnipbc.run(omnipbc.Scenario.from_toml(omnipbc.Scenario.from_toml(text).to_toml()))
    for col in omnipbc.COLUMNS:
        assert same_bits(a[col], b[col]) and same_bits(a[col], c[col]), col


def test_model_equals_omnipbc_model_json(cli):
    src = SCENARIOS / "paper-circle.toml"
    cli_doc = json.loads(run_cli(cli, "model", src, "--json").stdout)
    m = omnipbc.model(src)
    for key in m:
        if key != "B_inv":
            assert m[key] == cli_doc[key], key
    # B(0)^-1 against B_0 of eq. (3), written out here: B_inv B_0 = I.
    l0 = (0.147 + 0.236) / 2
    s = math.sqrt(3) / 2
    b0 = np.array([[-0.5, -0.5, 1.0], [s, -s, 0.0], [l0, l0, l0]])
    assert np.allclose(np.array(m["B_inv"]) @ b0, np.eye(3), rtol=0, atol=1e-12)
    # Eq. (5)'s beta0 from Table 1: n^2 I_0 / r^2.
    assert m["beta0"] == pytest.approx(185.7**2 * 3.15e-5 / 0.06**2, rel=1e-12)


def test_compare_rows_and_runs_equal_omnipbc_compare(cli, tmp_path):
    src = tmp_path / "s.toml"
    src.write_text(short_text("paper-circle.toml", 2.0))
    kinds = ["passivity", "computed-torque", "kinematic"]
    out = tmp_path / "cmp"
    run_cli(cli, "compare", src, "--controllers", ",".join(kinds), "--out", out, "--no-plots")
    c = omnipbc.compare(omnipbc.Scenario.load(src), kinds)
    assert list(c.runs) == kinds
    header, rows = read_csv(out / "comparison.csv")
    assert len(rows) == len(c.rows) == 3 * len(kinds)
    for row, mine in zip(rows, c.rows):
        for name, field in zip(header, row):
            if name == "controller":
                assert mine[name] == field
            else:
                assert same_bits(np.array([mine[name]]), np.array([float(field)])), name
    for kind in kinds:
        assert c.runs[kind].timeseries_csv() == (out / kind / "timeseries.csv").read_text()
