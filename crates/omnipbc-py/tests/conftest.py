"""Shared fixtures: the repository, the `omnipbc` binary the results are checked against,
and short scenarios."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
from typing import List

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
SCENARIOS = REPO / "scenarios"


def _cli_path() -> pathlib.Path:
    """`$OMNIPBC_BIN`, else the workspace's debug build of `omnipbc` (built if missing)."""
    env = os.environ.get("OMNIPBC_BIN")
    if env:
        return pathlib.Path(env)
    meta = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=REPO, check=True, capture_output=True, text=True,
    )
    target = pathlib.Path(json.loads(meta.stdout)["target_directory"])
    subprocess.run(["cargo", "build", "-q", "-p", "omnipbc-cli"], cwd=REPO, check=True)
    return target / "debug" / "omnipbc"


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    path = _cli_path()
    assert path.is_file(), f"no omnipbc binary at {path}"
    return path


def run_cli(cli: pathlib.Path, *args: str, expect: int = 0) -> subprocess.CompletedProcess:
    """Runs the CLI; asserts its exit code."""
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert p.returncode == expect, f"exit {p.returncode}: {p.stderr}"
    return p


def short_text(name: str = "paper-circle-nominal.toml", duration: float = 1.0) -> str:
    """A scenario file's text with a shorter duration and windows inside it."""
    text = (SCENARIOS / name).read_text()
    text = text.replace("duration = 30.0", f"duration = {duration}")
    return text.replace(
        "windows = [[0.0, 10.0], [10.0, 30.0]]",
        f"windows = [[0.0, {duration / 2}], [{duration / 2}, {duration}]]",
    )


def read_csv(path: pathlib.Path) -> "tuple[List[str], List[List[str]]]":
    lines = path.read_text().splitlines()
    return lines[0].split(","), [l.split(",") for l in lines[1:]]


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to the last bit (NaN equal to NaN, -0.0 not equal to 0.0)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return False
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(nan | (a.view(np.uint64) == b.view(np.uint64))))
