"""Shared helpers for the benchmarks: medians of repeated timings, a table printer, and the
smoke run's switch (``make bench-smoke``: MANIP_BENCH_SMOKE=1, every benchmark at a size that
takes seconds, to keep it alive; its figures are no measurement)."""

from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import time
from collections.abc import Callable

#: a smoke run: every benchmark at a size that takes seconds (make bench-smoke)
SMOKE = os.environ.get("MANIP_BENCH_SMOKE") == "1"


def size(full, smoke):
    """``full`` in a measurement, ``smoke`` in a smoke run."""
    return smoke if SMOKE else full


def per_call(fn: Callable[[], object], number: int, repeat: int = 15) -> float:
    """Median over ``repeat`` runs of the time of one call [s], each run ``number`` calls (a
    smoke run: a few calls)."""
    if SMOKE:
        number, repeat = max(1, number // 100), min(repeat, 2)
    fn()  # warm-up
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - start) / number)
    return statistics.median(runs)


def fmt(seconds: float) -> str:
    if seconds < 1e-6:
        return f"{seconds * 1e9:8.1f} ns"
    if seconds < 1e-3:
        return f"{seconds * 1e6:8.2f} us"
    if seconds < 1:
        return f"{seconds * 1e3:8.2f} ms"
    return f"{seconds:8.2f} s "


def report(title: str, rows: list[tuple[str, float, str]]) -> None:
    """Print rows of (what, median seconds, note) under a title."""
    print(f"\n{title}")
    for what, seconds, note in rows:
        print(f"  {what:<52} {fmt(seconds)}  {note}")


def start_busy_loops(count: int = 2) -> list[subprocess.Popen]:
    """``count`` processes spinning a core each (``yes > /dev/null``): a loaded machine."""
    return [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(count)]


def end(processes: list[subprocess.Popen]) -> None:
    """Terminate ``processes`` and wait for each."""
    for p in processes:
        p.terminate()
        p.wait()


@contextlib.contextmanager
def busy_loops(count: int = 2):
    """:func:`start_busy_loops` for the ``with`` block, ended on leaving it, whatever happens."""
    processes = start_busy_loops(count)
    try:
        yield processes
    finally:
        end(processes)
