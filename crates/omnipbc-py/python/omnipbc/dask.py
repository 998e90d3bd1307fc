"""Sweeps as Dask tasks: the runs of an omnipbc sweep, in chunks, on any
``distributed.Client``.

>>> from distributed import Client
>>> import omnipbc, omnipbc.dask
>>> client = Client("tcp://scheduler:8786")          # or Client(LocalCluster(...))
>>> rows = omnipbc.dask.sweep("s.toml", sample={"plant.true.mass": (30, 36)}, runs=1000,
...                           client=client)

The sweep is checked, and every run's scenario validated, here before anything is sent.
Each task gets the sweep's spec (the base scenario's text, the axes, the seed: a few
kilobytes, sent once to every worker) and a range of run indices; a run's values and seed
depend on its index only, so the rows equal those of :func:`omnipbc.sweep` and of
``omnipbc sweep``, whatever the chunks and the workers. The workers need ``omnipbc``
installed (the same version).
"""

from __future__ import annotations

import math
import uuid
from typing import Any, List, Optional, Union

from . import GridAxes, PathLike, SampledAxes, Scenario, SweepResult, _native, _prepare

__all__ = ["sweep"]


def _chunk(spec_json: str, start: int, stop: int, threads: Optional[int]) -> List[str]:
    """One task: the CSV rows of runs ``start..stop`` (runs on a worker)."""
    return _native.sweep_rows(spec_json, start, stop, threads)


def _workers(client: Any) -> int:
    try:
        return max(1, len(client.scheduler_info()["workers"]))
    except Exception:  # an unusual client: one chunk per four runs' worth of workers
        return 1


def sweep(
    scenario: Union[Scenario, PathLike],
    set: Optional[GridAxes] = None,
    sample: Optional[SampledAxes] = None,
    runs: Optional[int] = None,
    seed: int = 1,
    seed_key: Optional[str] = None,
    *,
    client: Any,
    chunk_size: Optional[int] = None,
    threads_per_task: Optional[int] = 1,
) -> SweepResult:
    """The rows of :func:`omnipbc.sweep` (same arguments), computed as Dask tasks.

    ``client`` is a ``distributed.Client``. The runs are split into contiguous chunks of
    ``chunk_size`` runs (default: about four chunks per worker, so that a slow chunk does
    not hold up the end), one task each; a task runs its chunk on ``threads_per_task``
    threads (default 1: Dask's worker threads give the parallelism; None: all the worker
    machine's cores). The rows come back in run order.
    """
    spec_json, header, total = _prepare(scenario, set, sample, runs, seed, seed_key)
    if chunk_size is None:
        chunk_size = max(1, math.ceil(total / (4 * _workers(client))))
    if isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1:
        raise ValueError(f"chunk_size: found {chunk_size!r}, expected a whole number >= 1")
    if threads_per_task is not None and (int(threads_per_task) != threads_per_task or threads_per_task < 1):
        raise ValueError(
            f"threads_per_task: found {threads_per_task!r}, expected a whole number >= 1 or None"
        )
    chunk_size = int(chunk_size)
    [spec] = client.scatter([spec_json], broadcast=True)
    token = uuid.uuid4().hex
    futures = [
        client.submit(
            _chunk,
            spec,
            start,
            min(start + chunk_size, total),
            threads_per_task,
            key=f"omnipbc-sweep-{token}-{start}",
            pure=False,
        )
        for start in range(0, total, chunk_size)
    ]
    chunks = client.gather(futures)
    rows = [row for chunk in chunks for row in chunk]
    return SweepResult(header, rows)
