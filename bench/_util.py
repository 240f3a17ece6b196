"""Shared helpers for the benchmarks: medians of repeated timings, and a table printer."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def per_call(fn: Callable[[], object], number: int, repeat: int = 15) -> float:
    """Median over ``repeat`` runs of the time of one call [s], each run ``number`` calls."""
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
