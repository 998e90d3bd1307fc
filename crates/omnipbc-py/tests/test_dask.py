"""The Dask door: a sweep's runs as tasks on a distributed.LocalCluster of two worker
processes on loopback; the rows equal the local sweep's, row for row."""

from __future__ import annotations

import os

import numpy as np
import pytest

import omnipbc
from conftest import short_text

if os.environ.get("OMNIPBC_TEST_DASK") == "1":
    import distributed  # CI: the test must run, not skip
else:
    distributed = pytest.importorskip("distributed")

import omnipbc.dask


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=40,
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_sweep_equals_the_local_sweep(client):
    s = omnipbc.Scenario.from_toml(short_text(duration=0.5), "base.toml")
    axes = {"plant.true.mass": (30.0, 36.0), "controller.kp[0]": (10.0, 30.0)}
    local = omnipbc.sweep(s, sample=axes, runs=7, seed=11)
    # Uneven chunks (3, 3, 1) spread over both workers.
    remote = omnipbc.dask.sweep(s, sample=axes, runs=7, seed=11, client=client, chunk_size=3)
    assert remote.rows == local.rows
    assert remote.header == local.header
    for name in local:
        a, b = local[name], remote[name]
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    # The default chunking, and a grid.
    g_local = omnipbc.sweep(s, set={"controller.kp[1]": (10.0, 30.0, 5)})
    g_remote = omnipbc.dask.sweep(s, set={"controller.kp[1]": (10.0, 30.0, 5)}, client=client)
    assert g_remote.rows == g_local.rows


def test_dask_sweep_checks_before_sending(client):
    s = omnipbc.Scenario.from_toml(short_text(duration=0.5), "base.toml")
    with pytest.raises(omnipbc.ScenarioError, match=r"robot\.mas\b"):
        omnipbc.dask.sweep(s, set={"robot.mas": (30.0, 36.0, 2)}, client=client)
    with pytest.raises(ValueError, match="chunk_size"):
        omnipbc.dask.sweep(s, set={"robot.mass": (30.0, 36.0, 2)}, client=client, chunk_size=0)
