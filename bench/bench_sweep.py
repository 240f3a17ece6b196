"""Sweeps on every core (issue 18): ``manip experiment arm`` with 100 runs per controller
(200 closed-loop simulations of the 6 s comparison movement) on 1 and on 2 worker
processes, and on a local Dask cluster of 2 when Dask is installed. The numbers are the
same on each (tests/analysis/test_sweep.py); the speed-up is the figure. Medians of 3.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from manip.analysis import experiments
from manip.analysis.sweep import cores

RUNS = 100
ARTIFACT = Path(__file__).resolve().parents[1] / "artifacts" / "bench_sweep.png"


def timed(workers: int, engine: str = "processes", repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        experiments.run(experiments.ARM, runs=RUNS, workers=workers, engine=engine)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    experiments.run(experiments.ARM, runs=2)  # load the kernels once
    rows = [("1 process", timed(1)), ("2 processes", timed(2))]
    try:
        import dask.distributed  # noqa: F401

        rows.append(("local Dask cluster, 2 workers (its start included)", timed(2, "dask", repeat=1)))
    except ImportError:
        pass
    base = rows[0][1]
    print(f"\nexperiment arm, {RUNS} runs x 2 controllers ({2 * RUNS} simulations), {cores()} cores")
    for label, seconds in rows:
        print(f"  {label:<52} {seconds:6.2f} s  speed-up x{base / seconds:.2f}")
    from manip.analysis.plotting import pyplot, save

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
    ax.barh([label for label, _ in rows][::-1], [base / s for _, s in rows][::-1], color="#4C78A8")
    ax.axvline(1.0, color="grey", linewidth=0.8)
    ax.set_xlabel("speed-up against 1 process")
    ax.set_title(f"manip experiment arm, {2 * RUNS} simulations, {cores()} cores", fontsize=10)
    print(f"  figure: {save(fig, ARTIFACT)}")


if __name__ == "__main__":
    main()
