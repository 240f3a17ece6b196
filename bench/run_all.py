"""Run every bench/bench_*.py in turn (``make bench``; ``--smoke``: ``make bench-smoke``).

Each benchmark runs in a process of its own, in its own process group: one that fails to
measure does not stop the others, and whatever it started (emulators, busy loops, QEMU) ends
with it, even when it is killed at its time limit. The run ends with a line per benchmark and
exits non-zero when any could not measure.

    python bench/run_all.py [--smoke] [--jobs N] [NAME ...]   (NAME: part of a file name, e.g. serial)

``--jobs N`` runs N benchmarks at a time, each one's output printed whole when it ends: for a
smoke run, which only shows that each still runs to its end (its figures, measured beside
another benchmark, are not to be quoted).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
LIMIT_S = {"smoke": 300.0, "full": 3600.0}  #: [s] per benchmark


def run(path: Path, smoke: bool, captured: bool = False) -> tuple[bool, float, str]:
    """(measured, seconds, why not) for one benchmark; ``captured``: its output printed whole
    when it ends (beside others running), else as it comes."""
    env = dict(os.environ, PYTHONPATH=str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if smoke:
        env["MANIP_BENCH_SMOKE"] = "1"
    start = time.perf_counter()
    pipe = {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True} if captured else {}
    proc = subprocess.Popen([sys.executable, str(path)], env=env, start_new_session=True, **pipe)
    text, why = "", "interrupted"
    try:
        text, _ = proc.communicate(timeout=LIMIT_S["smoke" if smoke else "full"])
        why = "" if proc.returncode == 0 else f"exit {proc.returncode}"
    except subprocess.TimeoutExpired:
        why = f"over its {LIMIT_S['smoke' if smoke else 'full']:.0f} s limit"
    except KeyboardInterrupt:
        pass
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the benchmark and all it started
        except ProcessLookupError:
            pass
        if proc.returncode is None:  # killed: what it printed until then
            text = (text or "") + (proc.communicate()[0] or "")
    if captured:
        print(f"== {path.name}\n{text}", end="" if text.endswith("\n") else "\n", flush=True)
    return not why, time.perf_counter() - start, why


def main() -> int:
    args = sys.argv[1:]
    smoke = "--smoke" in args
    jobs = int(args[args.index("--jobs") + 1]) if "--jobs" in args else 1
    only = [a for i, a in enumerate(args) if not a.startswith("--") and (i == 0 or args[i - 1] != "--jobs")]
    paths = [p for p in sorted(HERE.glob("bench_*.py")) if not only or any(name in p.stem for name in only)]
    if jobs > 1:
        with ThreadPoolExecutor(jobs) as pool:
            runs = list(pool.map(lambda p: run(p, smoke, captured=True), paths))
        results = [(p.name, *r) for p, r in zip(paths, runs)]
    else:
        results = []
        for path in paths:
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
