"""Errors: the CLI's messages as exceptions, partial results, no panic into Python."""

from __future__ import annotations

import pathlib
import tomllib

import pytest

import omnipbc
from conftest import SCENARIOS, read_csv, run_cli, same_bits, short_text

import numpy as np

BASE = short_text()

# Invalid scenarios, one per kind of mistake: (what is changed, the replacement).
BAD = [
    ("mass = 33.0", "mass = -33.0"),  # out of range
    ("mass = 33.0", "mas = 33.0"),  # a typo: an unknown key
    ('kind = "passivity"', 'kind = "pasivity"'),  # an unknown kind
    ("kp = [20.0, 20.0, 20.0]", "kp = [20.0, 20.0]"),  # a wrong length
    ("radius = 0.8", "radius = \"wide\""),  # a wrong type
    ("[robot]", "[robot"),  # TOML syntax
]


@pytest.mark.parametrize("old,new", BAD)
def test_invalid_scenario_raises_the_cli_message(cli, tmp_path, old, new):
    assert old in BASE
    f = tmp_path / "s.toml"
    f.write_text(BASE.replace(old, new, 1))
    p = run_cli(cli, "run", f, "--out", tmp_path / "out", expect=2)
    with pytest.raises(omnipbc.ScenarioError) as e:
        omnipbc.Scenario.load(f)
    assert p.stderr.splitlines()[-1] == f"error: {e.value}"
    assert isinstance(e.value, ValueError)
    # The same text given as a string names the string instead of the file.
    with pytest.raises(omnipbc.ScenarioError) as e2:
        omnipbc.Scenario.from_toml(f.read_text(), name=str(f))
    assert str(e2.value) == str(e.value)


def test_a_missing_file_is_a_scenario_error(cli, tmp_path):
    f = tmp_path / "nothing.toml"
    p = run_cli(cli, "run", f, "--out", tmp_path / "out", expect=2)
    with pytest.raises(omnipbc.ScenarioError) as e:
        omnipbc.Scenario.load(f)
    assert p.stderr.splitlines()[-1] == f"error: {e.value}"


def test_with_values_rejects_unknown_and_invalid_keys():
    s = omnipbc.Scenario.from_toml(BASE, "base.toml")
    with pytest.raises(omnipbc.ScenarioError, match=r"robot\.mas\b"):
        s.with_values({"robot.mas": 30.0})
    with pytest.raises(omnipbc.ScenarioError, match=r"robot\.mass.*found -1"):
        s.with_values({"robot.mass": -1.0})
    with pytest.raises(omnipbc.ScenarioError, match=r"index 5 is outside"):
        s.with_values({"controller.kp[5]": 1.0})


def test_from_dict_rejects_what_toml_cannot_hold():
    d = tomllib.loads(BASE)
    d["robot"]["mass"] = None
    with pytest.raises(omnipbc.ScenarioError, match="cannot hold"):
        omnipbc.Scenario.from_dict(d)
    d["robot"]["mass"] = float("nan")
    with pytest.raises(omnipbc.ScenarioError, match="cannot hold"):
        omnipbc.Scenario.from_dict(d)


def diverging_text() -> str:
    """An absurd viscous friction makes the wheels plant's integration blow up: a run
    that stops early (the CLI exits 1 and keeps `out.partial`)."""
    text = short_text("paper-circle-noise.toml", 0.5)
    assert "viscous_friction = 1.04e-4" in text
    return text.replace("viscous_friction = 1.04e-4", "viscous_friction = 1e15")


def test_a_failed_run_raises_run_error_with_the_partial_result(cli, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(diverging_text())
    p = run_cli(cli, "run", f, "--out", tmp_path / "out", "--no-plots", expect=1)
    with pytest.raises(omnipbc.RunError) as e:
        omnipbc.run(omnipbc.Scenario.load(f))
    err = p.stderr.splitlines()[-1]
    cli_head = err.removeprefix("error: ").split("; the results up to then")[0]
    assert str(e.value).split("; the results up to then")[0] == cli_head
    r = e.value.result
    assert not r.complete and 0.0 <= r.failure["t"] < 0.5
    part = tmp_path / "out.partial"
    header, rows = read_csv(part / "timeseries.csv")
    assert len(rows) == len(r.t)
    for j, col in enumerate(header):
        assert same_bits(r[col], np.array([float(x[j]) for x in rows])), col
    # save() writes the CLI's partial files, PARTIAL.txt included.
    r.save(tmp_path / "mine")
    for name in ("timeseries.csv", "metrics.json"):
        assert (tmp_path / "mine" / name).read_bytes() == (part / name).read_bytes()
    assert (tmp_path / "mine" / "PARTIAL.txt").read_text().startswith("PARTIAL RESULTS")
    # partial_ok returns it instead.
    assert not omnipbc.run(omnipbc.Scenario.load(f), partial_ok=True).complete


def test_save_never_replaces_a_file_unless_asked(tmp_path):
    r = omnipbc.run(omnipbc.Scenario.from_toml(BASE))
    (tmp_path / "metrics.json").write_text("my notes")
    (tmp_path / "other.txt").write_text("mine")
    with pytest.raises(FileExistsError):
        r.save(tmp_path)
    assert (tmp_path / "metrics.json").read_text() == "my notes"
    assert not (tmp_path / "timeseries.csv").exists()
    r.save(tmp_path, overwrite=True)
    assert (tmp_path / "metrics.json").read_text().startswith("{")
    assert (tmp_path / "other.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "metrics.json", "other.txt", "timeseries.csv"
    ]


@pytest.mark.parametrize("in_worker_thread", [False, True])
def test_a_rust_panic_becomes_internal_error(in_worker_thread):
    with pytest.raises(omnipbc.InternalError, match="deliberate panic") as e:
        omnipbc._native._panic_for_test(in_worker_thread)
    # An ordinary exception (pyo3's own PanicException derives from BaseException).
    assert isinstance(e.value, Exception)
    # The module still works afterwards.
    assert omnipbc.run(omnipbc.Scenario.from_toml(BASE)).complete


def test_bad_sweep_arguments_are_errors():
    s = omnipbc.Scenario.from_toml(BASE)
    for kwargs, words in [
        ({}, "expected at least one"),
        ({"sample": {"robot.mass": (30.0, 36.0)}}, "no runs=N"),
        ({"set": {"robot.mass": (30.0, 36.0, 2)}, "runs": 3}, "runs only with sample"),
        ({"set": {"robot.mass": (30.0, 36.0, 0)}}, "points"),
        ({"set": {"robot.mass": (36.0, 30.0, 2)}}, "lo <= hi"),
    ]:
        with pytest.raises(ValueError, match=words) as e:
            omnipbc.sweep(s, **kwargs)
        assert type(e.value) is ValueError, kwargs
    with pytest.raises(omnipbc.ScenarioError, match=r"sweep run 0.*robot\.mas\b"):
        omnipbc.sweep(s, set={"robot.mas": (30.0, 36.0, 2)})
