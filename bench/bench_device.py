"""The one device, the firmware's C core, wherever it runs on this machine (issue 36).

- ``manip emulator`` (the core in-process behind a pseudo-terminal) and a real-time
  ``SimArm``: device time over wall time, windows of 30 s (target >= 0.99, beside two busy
  loops: ``--load 2`` starts them and ends them);
- an idle ``manip emulator``, ``manip app`` (on it, and on its own simulated arm) and
  ``manip preview`` (with its meshcat server): each one's share of a core over 10 s
  (target <= 2 %);
- ``manip play demo_wave`` on the simulated arm: runs that end completed, no stale setpoint,
  no NaN (target 20 of 20, beside two busy loops);
- Enter on each demo in the app (Textual's Pilot, the real-time simulated arm as ``manip
  app`` runs it): runs that end done (target 20 of 20, the demos in turn).

A smoke run (make bench-smoke): each at a size that takes seconds. Every process it starts
ends with it, whatever happens.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import time

import numpy as np
from _util import busy_loops, size

MANIP = [sys.executable, "-m", "manip_apps.cli"]


@contextlib.contextmanager
def emulator():
    """A ``manip emulator`` process: (its port, its pid), SIGTERM and a wait on leaving."""
    proc = subprocess.Popen([*MANIP, "emulator"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = proc.stdout.readline().strip()
        if not port.startswith("/dev/"):
            raise RuntimeError("manip emulator did not start")
        yield port, proc.pid
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] a process has used."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def process_tree(pid: int) -> list[int]:
    """``pid`` and every process below it (a preview's meshcat server)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            with contextlib.suppress(OSError):
                parent = int(open(f"/proc/{entry}/stat").read().rsplit(")", 1)[1].split()[1])
                children.setdefault(parent, []).append(int(entry))
    tree, todo = [], [pid]
    while todo:
        tree.append(todo.pop())
        todo += children.get(tree[-1], [])
    return tree


def tree_cpu_seconds(pids: list[int]) -> float:
    """CPU time [s] of the processes ``pids`` (those still there)."""
    total = 0.0
    for pid in pids:
        with contextlib.suppress(OSError):
            total += cpu_seconds(pid)
    return total


def idle_share(command: list[str], start_s: float, idle_s: float) -> float:
    """The share of a core [1] that ``command`` (and its children) costs while idle: started
    on a pseudo-terminal of 150 x 42 (an app draws there; what it writes is read and
    dropped), given ``start_s`` to come up, then measured over ``idle_s``. Ended with its
    process group, whatever happens."""
    import pty
    import select

    master, slave = pty.openpty()
    env = dict(os.environ, TERM="xterm-256color", COLUMNS="150", LINES="42")
    proc = subprocess.Popen(command, stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True)
    os.close(slave)

    def drain(seconds: float) -> None:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if select.select([master], [], [], 0.1)[0]:
                with contextlib.suppress(OSError):
                    os.read(master, 65536)

    try:
        drain(start_s)
        pids = process_tree(proc.pid)
        before, start = tree_cpu_seconds(pids), time.perf_counter()
        drain(idle_s)
        return (tree_cpu_seconds(pids) - before) / (time.perf_counter() - start)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        os.close(master)


def real_time_ratio(read_time, window: float, poll: float | None = None) -> float:
    """Device time over wall time across ``window`` [s], ``read_time()`` the device's clock;
    ``poll`` [s]: read it that often meanwhile (a SimArm runs only when called, as a host
    streaming to it calls it)."""
    start_wall, start_device = time.perf_counter(), read_time()
    if poll is None:
        time.sleep(window)
    else:
        while time.perf_counter() - start_wall < window:
            read_time()
            time.sleep(poll)
    return (read_time() - start_device) / (time.perf_counter() - start_wall)


def app_runs(count: int, library: str) -> tuple[int, list[str]]:
    """Enter on the shipped demos in turn, ``count`` runs in all, in the app as ``manip app``
    builds it (the real-time simulated arm): (runs done, why the others were not)."""
    import asyncio

    from manip_apps.tui.app import build

    demos = ["demo_wave", "demo_square", "demo_pick_place"]
    done, failures = 0, []

    async def one(name: str) -> str:
        app = build(library=library)
        async with app.run_test(size=(150, 42)) as pilot:
            worker = app.worker
            loop = asyncio.get_running_loop()

            async def until(predicate, seconds):
                end = loop.time() + seconds
                while not predicate() and loop.time() < end:
                    await pilot.pause(0.05)
                return predicate()

            await until(lambda: worker.snapshot.message == "ready", 60)
            await pilot.press("e")
            table = app.query_one("#run-list")
            table.move_cursor(row=[str(k.value) for k in table.rows].index(name))
            await pilot.press("enter")
            await until(lambda: worker.snapshot.busy.startswith("executing"), 30)
            await until(lambda: not worker.snapshot.busy, 120)
            result = worker.snapshot.result or worker.snapshot.message
            await pilot.press("ctrl+q")
            return result

    for k in range(count):
        name = demos[k % len(demos)]
        result = asyncio.run(one(name))
        if f"{name}: done" in result:
            done += 1
        else:
            failures.append(f"{name}: {result}")
    return done, failures


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--load", type=int, default=0, help="busy loops beside the measurements")
    args, _ = parser.parse_known_args()
    window, windows, plays, idle_s, app_count = size((30.0, 3, 20, 10.0, 20), (2.0, 1, 1, 2.0, 1))
    fast = size([], ["--fast"])  # the smoke run keeps the benchmark alive, in seconds

    from manip.arm.serial_arm import SerialArm
    from manip.arm.simulated import SimArm
    from manip.model.params import load_params

    params = load_params("manip3")
    print(f"\nthe one device (beside {args.load} busy loops; windows of {window:g} s)")
    with busy_loops(args.load):
        with emulator() as (port, pid):
            with SerialArm(port, params) as arm:
                ratios = [real_time_ratio(lambda: arm.read_state().time, window) for _ in range(windows)]
            print(f"  manip emulator, device / wall time: {', '.join(f'{r:.3f}' for r in ratios)} (target >= 0.99)")
            before = cpu_seconds(pid)
            time.sleep(idle_s)
            share = (cpu_seconds(pid) - before) / idle_s
            print(f"  manip emulator idle: {share * 100:.1f} % of a core (target <= 2 %)")
            start_s = size(20.0, 8.0)
            app = idle_share([*MANIP, "app", "--port", port], start_s, idle_s)
            print(f"  manip app on it, idle: {app * 100:.1f} % of a core (target <= 2 %)")
        app = idle_share([*MANIP, "app"], start_s, idle_s)
        print(f"  manip app on its simulated arm, idle (the arm's simulation included): {app * 100:.1f} % of a core")
        preview = idle_share([*MANIP, "preview", "--no-browser"], start_s, idle_s)
        print(
            f"  manip preview --no-browser, idle, with its meshcat server: {preview * 100:.1f} % of a core (target <= 2 %)"
        )
        with SimArm(params, realtime=True) as sim:
            ratios = [real_time_ratio(lambda: sim.read_state().time, window, poll=0.002) for _ in range(windows)]
            print(
                f"  real-time SimArm, device / wall time: {', '.join(f'{r:.3f}' for r in ratios)} "
                f"(target >= 0.99; frozen {sim.frozen:.3f} s)"
            )
        completed, rms = 0, []
        for _ in range(plays):
            out = subprocess.run([*MANIP, "play", "demo_wave", *fast], capture_output=True, text=True, timeout=300)
            ok = out.returncode == 0 and "nan" not in out.stdout and "refused" not in out.stdout
            completed += ok
            if not ok:
                print("    " + (out.stdout.strip().splitlines() or [out.stderr.strip()])[-1])
            for line in out.stdout.splitlines():
                if "RMS" in line:
                    rms.append(line.strip())
        how = "as fast as it goes" if fast else "real time"
        print(f"  manip play demo_wave on the simulated arm ({how}): {completed} of {plays} to the end (target all)")
        if rms:
            print(f"    last: {rms[-1]}")
        import tempfile

        with tempfile.TemporaryDirectory() as library:
            os.environ.setdefault("MANIP_LOGS", os.path.join(library, "logs"))
            done, failures = app_runs(app_count, library)
        print(f"  Enter on the demos in the app (real time): {done} of {app_count} done (target all)")
        for failure in failures[:3]:
            print(f"    {failure}")
    if not np.isfinite(ratios).all():
        sys.exit(1)


if __name__ == "__main__":
    main()
