"""Run every bench/bench_*.py in turn (``make bench``; ``--smoke``: ``make bench-smoke``).

Each benchmark runs in a process of its own, in its own process group: one that fails to
measure does not stop the others, and whatever it started (emulators, busy loops, QEMU) ends
with it, even when it is killed at its time limit. The run ends with a line per benchmark and
exits non-zero when any could not measure.

    python bench/run_all.py [--smoke] [NAME ...]   (NAME: part of a file name, e.g. serial)
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
LIMIT_S = {"smoke": 300.0, "full": 3600.0}  #: [s] per benchmark


def run(path: Path, smoke: bool) -> tuple[bool, float, str]:
    """(measured, seconds, why not) for one benchmark."""
    env = dict(os.environ, PYTHONPATH=str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if smoke:
        env["MANIP_BENCH_SMOKE"] = "1"
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(path)], env=env, start_new_session=True)
    try:
        code = proc.wait(timeout=LIMIT_S["smoke" if smoke else "full"])
        why = "" if code == 0 else f"exit {code}"
    except subprocess.TimeoutExpired:
        why = f"over its {LIMIT_S['smoke' if smoke else 'full']:.0f} s limit"
    except KeyboardInterrupt:
        why = "interrupted"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the benchmark and all it started
        except ProcessLookupError:
            pass
        proc.wait()
    return not why, time.perf_counter() - start, why


def main() -> int:
    args = sys.argv[1:]
    smoke = "--smoke" in args
    only = [a for a in args if not a.startswith("--")]
    results = []
    for path in sorted(HERE.glob("bench_*.py")):
        if only and not any(name in path.stem for name in only):
            continue
        print(f"== {path.name}", flush=True)
        results.append((path.name, *run(path, smoke)))
    print(f"\n== {'smoke run' if smoke else 'benchmarks'}: {len(results)}")
    for name, ok, seconds, why in results:
        print(f"  {name:<26} {'ok' if ok else 'FAILED':<7} {seconds:7.1f} s  {why}")
    failed = [name for name, ok, _, _ in results if not ok]
    print(f"benchmarks: {len(results) - len(failed)} ran to their end, {len(failed)} could not measure")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
