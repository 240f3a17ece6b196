"""Sweeps of independent simulations over every core, or over a cluster.

A sweep is a list of tasks (a top-level function and its picklable arguments) whose
results come back in order. ``workers=1`` runs them here, one after the other;
``workers=W`` in a pool of W processes (the numba kernels load from their on-disk cache
in each, so a worker starts in about a second); ``engine="dask"`` on a Dask cluster
(``pip install 'manip[cluster]'``; ``address`` its scheduler, or a local cluster of
``workers`` processes when there is none) — for the sweeps that outgrow one machine.

Each task must be deterministic in its arguments (its seed among them), so that a sweep
gives the same numbers on one core, on two, and on a cluster.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from manip.errors import InputError

ENGINES = ("processes", "dask")


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class Progress:
    """``done / total`` on one terminal line (stderr), only when it is a terminal."""

    def __init__(self, label: str, total: int, stream=None):
        self.label, self.total, self.done = label, total, 0
        self.stream = sys.stderr if stream is None else stream
        self.live = hasattr(self.stream, "isatty") and self.stream.isatty()

    def step(self) -> None:
        self.done += 1
        if self.live:
            end = "\n" if self.done == self.total else ""
            self.stream.write(f"\r{self.label}: {self.done}/{self.total}{end}")
            self.stream.flush()


def run_tasks(
    function: Callable[..., Any],
    arguments: Sequence[tuple],
    workers: int = 1,
    engine: str = "processes",
    address: str | None = None,
    progress: Progress | None = None,
) -> list:
    """``[function(*a) for a in arguments]``, in order, on ``workers`` processes or Dask."""
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    if workers < 1:
        raise InputError(f"workers must be at least 1, got {workers}")
    tick = progress.step if progress is not None else (lambda: None)
    if engine == "dask":
        return _run_dask(function, arguments, workers, address, tick)
    if workers == 1 or len(arguments) <= 1:
        out = []
        for args in arguments:
            out.append(function(*args))
            tick()
        return out
    with ProcessPoolExecutor(max_workers=min(workers, len(arguments))) as pool:
        futures = [pool.submit(function, *args) for args in arguments]
        results = []
        for future in futures:  # in order; the progress moves as each in turn is done
            results.append(future.result())
            tick()
        return results


def _run_dask(function, arguments, workers: int, address: str | None, tick) -> list:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError("the dask engine needs Dask: pip install 'manip[cluster]'") from None
    cluster = None
    address = address or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if address is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(address or cluster)
    try:
        futures = [client.submit(function, *args, pure=False) for args in arguments]
        for _ in as_completed(futures):
            tick()
        return client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
