"""Safety figures (issue 12): how still a stop holds, whether playback survives a loaded
host, and how fast the programs end when their terminal goes or they are told to.

1. Drift of the held pose over 10 s after each stop cause, on the nominal plant and on
   one 15 % heavier than the parameter file (the scenarios of tests/arm/test_stops.py).
2. Executions of each demo in the app, in real time, with two busy loops (`yes >
   /dev/null`) beside it: underruns and the worst gap between two host cycles. On the
   simulated arm of `make run` (worker, screen and device in one process), and on the
   emulator (a device process of its own, which runs on through the app's gaps, as a real
   arm does). ``BENCH_SAFETY_RUNS`` executions of each demo (default 20; 15 min each).
3. Seconds from the terminal closing (the app under a make-like parent in a real pty)
   to the app's end, idle and mid-execution; seconds from SIGTERM to the emulator's end.

Run: .venv-bench/bin/python bench/bench_safety.py [holds] [ending] [load] [load-emulator]
(or make bench)
"""

from __future__ import annotations

import asyncio
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [
    str(ROOT / "tests" / "apps"),
    str(ROOT / "tests"),
]  # the stop scenarios (tests/arm, a package for its helpers) and the terminal helpers of the tests

import test_app  # noqa: E402
from _util import end, size  # noqa: E402
from _util import start_busy_loops as busy_loops  # noqa: E402
from arm import test_stops as S  # noqa: E402

from manip import Robot  # noqa: E402
from manip.sim.plant import Mismatch  # noqa: E402
from manip_apps.tui.commands import Execute, Reset  # noqa: E402

# --------------------------------------------------------------------------- 1. holds


def holds(robot: Robot) -> None:
    print(
        "\n1. Holds after each stop cause [mrad], column / shoulder / elbow: the largest sag in"
        "\n   the first 2 s, then the drift over the next 10 s (target, issue 24: < 2 mrad)"
    )
    plants = (
        ("nominal plant", Mismatch(), False),
        ("plant mass x1.15", Mismatch(mass=1.15), False),
        ("plant mass x0.85", Mismatch(mass=0.85), False),
        ("plant mass x1.15, its own gravity as HOLD_MODEL (a profile; target < 0.5 mrad)", Mismatch(mass=1.15), True),
        ("plant mass x0.85, its own gravity as HOLD_MODEL (a profile; target < 0.5 mrad)", Mismatch(mass=0.85), True),
    )
    for label, mismatch, profile in size(plants, plants[:1]):
        print(f"  {label}:")
        for cause in size(S.HOLD_CAUSES, S.HOLD_CAUSES[:2]):
            d, alive = S.stop_by(cause, robot, mismatch, S.true_gravity(robot, mismatch) if profile else None)
            if cause != "enable":
                S.run_until_held(d, host_alive=alive)
            held_at = d.time
            sag = S.drift_over(d, size(2.0, 0.5), host_alive=alive)
            drift = S.drift_over(d, size(10.0, 0.5), host_alive=alive)
            print(
                f"    {cause:<20} sag "
                + " / ".join(f"{v * 1e3:6.3f}" for v in sag)
                + "   drift "
                + " / ".join(f"{v * 1e3:6.3f}" for v in drift)
                + f"   (held {held_at:.2f} s into the run)"
            )


# --------------------------------------------------------------------------- 2. underruns


def executions_under_load(runs: int, separate_device: bool) -> None:
    """``separate_device``: the app on the emulator (a device process of its own, as a real
    arm is), rather than on the in-process simulated arm that freezes with the app."""
    import manip_apps.tui.worker as worker_module
    from manip_apps.tui.app import build

    outcomes = []
    original = worker_module.play_movement

    def recording(*args, **kwargs):
        outcome = original(*args, **kwargs)
        outcomes.append(outcome)
        return outcome

    worker_module.play_movement = recording
    demos = ("demo_square", "demo_pick_place", "demo_wave")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["MANIP_LOGS"] = str(Path(tmp) / "logs")
        emulator = None
        if separate_device:
            emulator = subprocess.Popen(
                [sys.executable, "-m", "manip_apps.cli", "emulator"],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
        app = build(
            emulator.stdout.readline().strip() if emulator else None, library=str(Path(tmp) / "lib"), realtime=True
        )
        loads = busy_loops()
        started = time.perf_counter()

        async def scenario():
            async with app.run_test(size=(150, 42)) as pilot:
                worker = app.worker
                while worker.snapshot.message != "ready":
                    await pilot.pause(0.05)
                await pilot.press("e")  # the Execute view, its charts drawing as a user sees them
                for _ in range(runs):
                    for name in demos:
                        before = len(outcomes)
                        if worker.arm.read_state().stopped:  # a stop ended the last run: reset, as a user would
                            worker.post(Reset())
                        worker.post(Execute(app.library.load(name)))
                        while len(outcomes) == before or worker.snapshot.busy:
                            await pilot.pause(0.05)
                        print(f"  {name}: {outcomes[-1].result.cause or 'completed'}", file=sys.stderr, flush=True)

        try:
            asyncio.run(scenario())
        finally:
            end(loads + ([emulator] if emulator else []))
            worker_module.play_movement = original
    minutes = (time.perf_counter() - started) / 60
    arm = "the emulator (a separate device process)" if separate_device else "the in-process simulated arm (make run)"
    print(f"\n2. Executions in the app on {arm}, two busy loops beside it ({runs} of each demo, {minutes:.1f} min)")
    for name in demos:
        mine = [o.result for o in outcomes if o.movement == name]
        underruns = sum("ran dry" in r.cause or "UNDERRUN" in r.cause for r in mine)
        failed = [r.cause for r in mine if not r.completed]
        gaps = [max(r.periods) for r in mine if r.periods]
        print(
            f"  {name:<16} {len(mine)} executions: {underruns} underruns, {len(failed)} not completed; "
            f"worst host gap {max(gaps) * 1e3:.0f} ms (median of the worst per run {statistics.median(gaps) * 1e3:.0f} ms)"
        )
        for cause in sorted(set(failed)):
            print(f"    {cause}")


# --------------------------------------------------------------------------- 3. ending


def app_exit_after_terminal_closes(execute: bool, emulator_port: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        env = {"MANIP_LOGS": str(Path(tmp) / "logs"), "MANIP_LIBRARY": str(Path(tmp) / "lib")}
        pid, master = test_app._app_in_a_terminal("--port", emulator_port, env=env)
        try:
            test_app._read_until(master, b"ready")
            os.write(master, b"\x12")  # ctrl+r: the previous round left the arm held by a stop
            time.sleep(0.5)
            if execute:
                os.write(master, b"e")
                time.sleep(0.5)
                os.write(master, b"\r")
                test_app._read_until(master, b"executing")
                time.sleep(0.5)
        finally:
            closed = time.perf_counter()
            os.close(master)
        while os.waitpid(pid, os.WNOHANG) == (0, 0):
            time.sleep(0.001)
        return time.perf_counter() - closed


def emulator_exit_after_sigterm() -> float:
    p = subprocess.Popen(
        [sys.executable, "-m", "manip_apps.cli", "emulator"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    p.stdout.readline()
    time.sleep(0.5)
    sent = time.perf_counter()
    p.send_signal(signal.SIGTERM)
    p.wait()
    return time.perf_counter() - sent


def ending(repeat: int = 5) -> None:
    print("\n3. Seconds to end (median / max of 5)")
    for loaded in (False, True):
        loads = busy_loops() if loaded else []
        try:
            emulator = subprocess.Popen(
                [sys.executable, "-m", "manip_apps.cli", "emulator"],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
            port = emulator.stdout.readline().strip()
            rows = {
                "app, terminal closed while idle": [app_exit_after_terminal_closes(False, port) for _ in range(repeat)],
                "app, terminal closed mid-execution": [
                    app_exit_after_terminal_closes(True, port) for _ in range(repeat)
                ],
                "emulator after SIGTERM": [emulator_exit_after_sigterm() for _ in range(repeat)],
            }
            emulator.terminate()
            emulator.wait()
        finally:
            end(loads)
        print(f"  {'with two busy loops' if loaded else 'idle machine'}:")
        for what, times in rows.items():
            print(f"    {what:<36} {statistics.median(times):6.3f} / {max(times):6.3f} s")


if __name__ == "__main__":
    parts = sys.argv[1:] or size(["holds", "ending", "load", "load-emulator"], ["holds"])
    if "holds" in parts:
        holds(Robot.load("manip3"))
    if "ending" in parts:
        ending()
    for separate in (False, True):
        if ("load-emulator" if separate else "load") in parts:
            executions_under_load(int(os.environ.get("BENCH_SAFETY_RUNS", "20")), separate)
